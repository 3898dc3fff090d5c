//! A controller FMU's resources checked at instantiation: sizes beyond
//! the run's limits (a horizon of 1e8, a 27-qubit policy) make
//! fmi2Instantiate return null naming the file and the key, before
//! anything of that size is built; and the GUID covers every resource
//! file (the policy's offset and scale, the experiment): an edit is
//! refused. Each case is `qimpc-cosim simulate` of the edited FMU folder.

mod e2e_support;

use std::path::{Path, PathBuf};

use e2e_support::*;
use qimpc::policy_file::PolicyFile;

/// `qimpc-cosim simulate` of the unpacked FMU `dir` (its resources
/// edited; `_unpacked` the original): refused, and what it printed. (A
/// process per case: the controller library is loaded and unloaded there.)
fn refused(_unpacked: &Path, dir: &Path) -> String {
    let out = std::process::Command::new(cosim())
        .args(["simulate", s(dir), "--stop-time", "0.1"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "instantiated with edited resources");
    text
}

/// A copy of the unpacked FMU `from` with `edit` applied to its resources.
fn edited(from: &Path, to: &Path, edit: impl FnOnce(&Path)) -> PathBuf {
    let _ = std::fs::remove_dir_all(to);
    std::fs::create_dir_all(to.join("resources")).unwrap();
    std::fs::create_dir_all(to.join("binaries/linux64")).unwrap();
    for sub in ["resources", "binaries/linux64"] {
        for e in std::fs::read_dir(from.join(sub)).unwrap() {
            let e = e.unwrap();
            std::fs::copy(e.path(), to.join(sub).join(e.file_name())).unwrap();
        }
    }
    std::fs::copy(
        from.join("modelDescription.xml"),
        to.join("modelDescription.xml"),
    )
    .unwrap();
    edit(&to.join("resources"));
    to.to_path_buf()
}

#[test]
fn resources_beyond_the_run_limits_or_edited_are_refused_at_instantiation() {
    let dir = tempdir();
    let d = dir.path();
    let (policy_kind, receding_kind, _) = controllers(d);

    // A horizon of 1e8 in experiment.toml: refused by name before
    // anything of that size is built.
    let e = edited(&receding_kind, &d.join("horizon"), |r| {
        let path = r.join("experiment.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let section = text.find("[receding]").expect("a [receding] table");
        let i = section + text[section..].find("\nhorizon = ").expect("the horizon") + 1;
        let end = i + text[i..].find('\n').unwrap();
        let text = format!("{}horizon = 100000000{}", &text[..i], &text[end..]);
        std::fs::write(&path, text).unwrap();
    });
    let m = refused(&receding_kind, &e);
    assert!(
        m.contains("experiment.toml: receding.horizon = 100000000 is above the limit 1000"),
        "{m}"
    );
    // A 27-qubit policy (consistent in itself): refused by name in both
    // kinds, no state vector of 2^27 amplitudes allocated.
    for (from, name) in [
        (&policy_kind, "qubits-policy"),
        (&receding_kind, "qubits-receding"),
    ] {
        let e = edited(from, &d.join(name), |r| {
            let path = r.join("policy.json");
            let mut p = PolicyFile::load(&path).unwrap();
            p.vqc.n_qubits = 27;
            p.circuit = p.vqc.circuit_spec();
            p.parameters = vec![0.1; p.vqc.n_params()];
            p.save(&path).unwrap();
        });
        let m = refused(from, &e);
        assert!(m.contains("27 is above the limit 20"), "{name}: {m}");
        assert!(
            m.contains("policy.json") || m.contains("policy.qubits"),
            "{name}: {m}"
        );
    }
    // The GUID covers every resource: the policy's offset and scale, the
    // experiment (and the prediction model's bytes, hashed alike).
    type Edit = Box<dyn Fn(&Path)>;
    let edits: Vec<(&str, &Path, Edit)> = vec![
        (
            "offset",
            &policy_kind,
            Box::new(|r: &Path| {
                let path = r.join("policy.json");
                let mut p = PolicyFile::load(&path).unwrap();
                p.vqc.offset[0] += 1.0;
                p.save(&path).unwrap();
            }),
        ),
        (
            "scale",
            &receding_kind,
            Box::new(|r: &Path| {
                let path = r.join("policy.json");
                let mut p = PolicyFile::load(&path).unwrap();
                p.vqc.scale[0] *= 2.0;
                p.save(&path).unwrap();
            }),
        ),
        (
            "experiment",
            &receding_kind,
            Box::new(|r: &Path| {
                let path = r.join("experiment.toml");
                let text = std::fs::read_to_string(&path).unwrap();
                std::fs::write(&path, format!("# edited\n{text}")).unwrap();
            }),
        ),
    ];
    for (what, from, edit) in edits {
        let e = edited(from, &d.join(what), edit);
        let m = refused(from, &e);
        assert!(
            m.contains("resources edited after packaging"),
            "{what}: {m}"
        );
    }
}
