//! `fmuCheck`-style conformance of the controller FMUs (both kinds) and of
//! a plant: every capability flag they declare exercised
//! (`qimpc_integration::conformance`); the receding controller's variable
//! communication steps (the control sampled at the first communication
//! point at or after each control instant and held through the sub-steps;
//! a step longer than the control step refused with the reason); a controller FMU's resources checked against the
//! run's limits at instantiation (a huge horizon, a 27-qubit policy:
//! fmi2Instantiate returns null and names the file and key, nothing
//! allocated); and the GUID covering every resource file.

mod e2e_support;

use std::path::{Path, PathBuf};

use e2e_support::*;
use fmu::abi::fmi2Status::*;
use qimpc::policy_file::PolicyFile;
use qimpc_integration::conformance::{Probe, assert_declared_capabilities};
use qimpc_integration::controller_library;
use qimpc_integration::hostile::rejected;
use qimpc_integration::raw::{Fmi2, Log};

const STATES: [&str; 3] = ["T1", "T2", "T3"];
const CONTROLS: [&str; 3] = ["P1", "P2", "P3"];

/// Short receding settings, so that the tests stay fast.
const RECEDING: &str = "[receding]\nhorizon = 3\niterations = 2\nwarmup_iterations = 3\n";

/// The room's two controllers from one short training: (policy kind,
/// receding kind), each exported and unpacked; and the policy file.
fn controllers(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let policy = train_online(dir, "room", 2).join("policy.json");
    let room = plant("room");
    let text =
        std::fs::read_to_string(qimpc_integration::workspace_root().join("models/room.toml"))
            .unwrap();
    let head = &text[..text.find("[receding]").expect("a [receding] section")];
    let cfg = dir.join("room.toml");
    std::fs::write(&cfg, format!("{head}{RECEDING}")).unwrap();
    let lib = controller_library();
    let mut out = Vec::new();
    for kind in ["policy", "receding"] {
        let fmu = dir.join(format!("room_{kind}.fmu"));
        let mut args = vec![
            "export-controller",
            "--kind",
            kind,
            "--policy",
            s(&policy),
            "--plant",
            s(&room),
            "--library",
            s(&lib),
            "-o",
            s(&fmu),
        ];
        if kind == "receding" {
            args.extend(["--config", s(&cfg)]);
        }
        run_ok(&args);
        let unpacked = dir.join(kind);
        let mut zip = zip::ZipArchive::new(std::fs::File::open(&fmu).unwrap()).unwrap();
        zip.extract(&unpacked).unwrap();
        out.push(unpacked);
    }
    let receding = out.pop().unwrap();
    (out.pop().unwrap(), receding, policy)
}

/// Room temperatures moving a little from step to step.
fn temperatures(k: usize) -> Vec<f64> {
    let k = k as f64;
    vec![18.5 + 0.1 * k, 20.0 + 0.05 * k, 23.0 - 0.1 * k]
}

/// Heating powers moving a little from step to step.
fn powers(k: usize) -> Vec<f64> {
    let k = k as f64;
    vec![1.0 + 0.5 * k, 2.0, 3.0 - 0.2 * k]
}

#[test]
fn every_declared_capability_of_the_controllers_and_a_plant_holds() {
    let dir = tempdir();
    let (policy_kind, receding_kind, _) = controllers(dir.path());
    let all = [
        "canNotUseMemoryManagementFunctions",
        "needsExecutionTool",
        "canHandleVariableCommunicationStepSize",
        "canGetAndSetFMUstate",
        "canSerializeFMUstate",
        "canBeInstantiatedOnlyOncePerProcess",
        "providesDirectionalDerivative",
        "canInterpolateInputs",
        "maxOutputDerivativeOrder",
    ];
    for (id, f, inputs, outputs, x) in [
        (
            "room_policy",
            Fmi2::load_unpacked(&policy_kind),
            &STATES,
            &CONTROLS,
            &temperatures as &dyn Fn(usize) -> Vec<f64>,
        ),
        (
            "room_receding",
            Fmi2::load_unpacked(&receding_kind),
            &STATES,
            &CONTROLS,
            &temperatures,
        ),
        ("room", Fmi2::plant("room"), &CONTROLS, &STATES, &powers),
    ] {
        let probe = Probe {
            id,
            inputs,
            outputs,
            h: 0.1,
            x,
            steps: 4,
        };
        let checked = assert_declared_capabilities(&f, &probe);
        assert_eq!(checked, all, "{id}: every flag checked");
        eprintln!("{id}: {} capability flags exercised", checked.len());
    }
}

/// Sets the room temperatures `x` on `c`.
fn set_x(f: &Fmi2, c: fmu::abi::fmi2Component, x: &[f64]) {
    for (name, &v) in STATES.iter().zip(x) {
        assert_eq!(f.set(c, name, v), fmi2OK);
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn the_receding_controller_holds_its_control_through_sub_steps_and_refuses_longer_steps() {
    let dir = tempdir();
    let (policy_kind, receding_kind, _) = controllers(dir.path());
    let f = Fmi2::load_unpacked(&receding_kind);
    let log = Log::new();
    // The reference: whole control steps of 0.1 s.
    let whole = f.instantiate("whole", &log);
    f.init(whole);
    let mut at_instants = Vec::new();
    for k in 0..3 {
        set_x(&f, whole, &temperatures(k));
        at_instants.push(bits(&f.get(whole, &CONTROLS)));
        assert_eq!(f.step(whole, 0.1 * k as f64, 0.1), fmi2OK);
    }
    // Sub-steps of 0.05 s (what a checker stepping at its own rate does):
    // between instants the inputs change but the control is held; at the
    // instants the controls are those of the whole steps.
    let sub = f.instantiate("sub", &log);
    f.init(sub);
    let mut t = 0.0;
    for (k, instant) in at_instants.iter().enumerate() {
        set_x(&f, sub, &temperatures(k));
        assert_eq!(&bits(&f.get(sub, &CONTROLS)), instant, "instant {k}");
        assert_eq!(f.step(sub, t, 0.05), fmi2OK, "{:?}", log.take());
        t += 0.05;
        set_x(&f, sub, &[30.0, 30.0, 30.0]);
        assert_eq!(
            &bits(&f.get(sub, &CONTROLS)),
            instant,
            "held after a sub-step"
        );
        assert_eq!(f.step(sub, t, 0.05), fmi2OK, "{:?}", log.take());
        t += 0.05;
    }
    // The Compliance Checker's default: 0.04 s steps on the 0.1 s
    // controller. The control is sampled at the first point at or after
    // each instant: held at 0.04 and 0.08, solved again at 0.12 (past 0.1).
    let c = f.instantiate("checker", &log);
    f.init(c);
    set_x(&f, c, &temperatures(0));
    let u0 = bits(&f.get(c, &CONTROLS));
    assert_eq!(&u0, &at_instants[0]);
    let mut t = 0.0;
    for k in 1..=50 {
        assert_eq!(f.step(c, t, 0.04), fmi2OK, "step {k}: {:?}", log.take());
        t = 0.04 * k as f64;
        set_x(&f, c, &temperatures(k));
        let u = bits(&f.get(c, &CONTROLS));
        match k {
            1 | 2 => assert_eq!(u, u0, "held at t = {t}"),
            3 => assert_ne!(u, u0, "solved again at t = {t}, past the instant 0.1"),
            _ => {}
        }
    }
    // A step longer than the control step would pass an instant unsampled.
    let long = f.instantiate("long", &log);
    f.init(long);
    let m = rejected(
        f.step(long, 0.0, 0.2),
        &log,
        "longer than the control step 0.1",
    );
    assert!(m.contains("h <= 0.1"), "{m}");
    for c in [whole, sub, c, long] {
        f.free(c);
    }

    // The policy kind is a pure function of its inputs: any steps.
    let f = Fmi2::load_unpacked(&policy_kind);
    let c = f.instantiate("any", &log);
    f.init(c);
    set_x(&f, c, &temperatures(1));
    let u = bits(&f.get(c, &CONTROLS));
    let mut t = 0.0;
    for h in [0.04, 0.04, 0.04, 0.3, 1e-3] {
        assert_eq!(f.step(c, t, h), fmi2OK);
        t += h;
        assert_eq!(bits(&f.get(c, &CONTROLS)), u);
    }
    f.free(c);
}

/// `fmi2Instantiate` of the library of the unpacked FMU `unpacked` (its
/// GUID) with the resources of `dir`: null, and the message logged.
fn refused(unpacked: &Path, dir: &Path) -> String {
    let mut g = Fmi2::load_unpacked(unpacked);
    g.resources = std::ffi::CString::new(format!("file://{}/resources", dir.display())).unwrap();
    let log = Log::new();
    let c = g.try_instantiate("x", 1, &g.guid, &log);
    assert!(c.is_null(), "instantiated with edited resources");
    log.last().message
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
    // The libraries stay loaded through the test (each `refused` loads
    // them again: the same handles).
    let _keep = (
        Fmi2::load_unpacked(&policy_kind),
        Fmi2::load_unpacked(&receding_kind),
    );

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
    let edits: Vec<(&str, &Path, Box<dyn Fn(&Path)>)> = vec![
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
