//! `export-controller` beyond the happy path:
//!
//! - a controller whose description would be over the 64 MiB every reader
//!   refuses (a policy of 270 000 states) is refused at export, by name,
//!   nothing written;
//! - the receding export's temporary policy goes into a fresh private
//!   folder (the `tempfile` crate): a folder planted under the name the
//!   export once used (`$TMPDIR/qimpc-export-<pid>-ThreadId(N)`, a link to
//!   a victim folder) is left alone.

mod e2e_support;

use e2e_support::*;
use qimpc::export::{ControllerExport, export_controller, spec::Kind};
use qimpc::policy_file::PolicyFile;
use qimpc_integration::controller_library;

#[test]
fn a_description_over_64_mib_is_refused_at_export() {
    let dir = tempdir();
    let d = dir.path();
    let policy = train_online(d, "room", 2).join("policy.json");
    let mut p = PolicyFile::load(&policy).unwrap();
    // States beyond those the circuit encodes: inputs of the controller.
    let pad = "x".repeat(40);
    p.states
        .extend((0..270_000).map(|i| format!("s{i:06}{pad}")));
    let big = d.join("big.json");
    p.save(&big).unwrap();
    let size = std::fs::metadata(&big).unwrap().len();
    assert!(size < qimpc::policy_file::MAX_POLICY_BYTES, "{size}");
    let out = d.join("big.fmu");
    let e = run_code(
        &[
            "export-controller",
            "--policy",
            s(&big),
            "--library",
            s(&controller_library()),
            "-o",
            s(&out),
        ],
        2,
    );
    assert!(
        e.contains("big.json") && e.contains("over the 64 MiB every reader"),
        "{e}"
    );
    assert!(!out.exists(), "nothing written");
}

#[test]
fn the_receding_export_ignores_a_planted_temporary_folder() {
    let dir = tempdir();
    let d = dir.path();
    let policy_path = train_online(d, "room", 2).join("policy.json");
    let policy = PolicyFile::load(&policy_path).unwrap();
    let text =
        std::fs::read_to_string(qimpc_integration::workspace_root().join("models/room.toml"))
            .unwrap();
    let head = &text[..text.find("[receding]").unwrap()];
    let cfg = d.join("room.toml");
    std::fs::write(
        &cfg,
        format!("{head}[receding]\nhorizon = 2\niterations = 1\nwarmup_iterations = 1\n"),
    )
    .unwrap();
    // The name the export once used, planted as a link to a victim folder.
    let victim = d.join("victim");
    std::fs::create_dir(&victim).unwrap();
    let planted = std::env::temp_dir().join(format!(
        "qimpc-export-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    let _ = std::fs::remove_file(&planted);
    std::os::unix::fs::symlink(&victim, &planted).unwrap();
    let room = plant("room");
    let out = d.join("room_mpc.fmu");
    let written = export_controller(
        &ControllerExport {
            policy: &policy,
            origin: "p.json",
            kind: Kind::Receding,
            plant: Some(&room),
            config: Some(&cfg),
            library: Some(&controller_library()),
            search: &[],
        },
        &out,
    );
    let left: Vec<_> = std::fs::read_dir(&victim).unwrap().collect();
    let still = std::fs::symlink_metadata(&planted).is_ok();
    let _ = std::fs::remove_file(&planted);
    written.unwrap();
    assert!(out.is_file());
    assert!(left.is_empty(), "the export wrote into the planted folder");
    assert!(still, "the planted link was not touched");
}
