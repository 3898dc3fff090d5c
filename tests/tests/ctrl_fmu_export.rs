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
    let policy = train_online(d, "room", 2).join("policy.json");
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
    // The names the export once used ($TMPDIR/qimpc-export-<pid>-ThreadId(1),
    // the pid of the process to come among the next few thousand), each
    // planted as a link to a victim folder.
    let tmp = d.join("tmp");
    let victim = d.join("victim");
    std::fs::create_dir_all(&tmp).unwrap();
    std::fs::create_dir(&victim).unwrap();
    let me = std::process::id();
    for pid in me..me + 3000 {
        let link = tmp.join(format!("qimpc-export-{pid}-ThreadId(1)"));
        std::os::unix::fs::symlink(&victim, link).unwrap();
    }
    let out = d.join("room_mpc.fmu");
    let run = std::process::Command::new(cosim())
        .args([
            "export-controller",
            "--kind",
            "receding",
            "--policy",
            s(&policy),
            "--plant",
            s(&plant("room")),
            "--config",
            s(&cfg),
            "--library",
            s(&controller_library()),
            "-o",
            s(&out),
        ])
        .env("TMPDIR", &tmp)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(out.is_file());
    let left: Vec<_> = std::fs::read_dir(&victim).unwrap().collect();
    assert!(left.is_empty(), "the export wrote into a planted folder");
    // Its own folder is gone; the planted links are untouched.
    let entries = std::fs::read_dir(&tmp).unwrap().count();
    assert_eq!(entries, 3000, "left in TMPDIR beside the planted links");
}
