//! The controller library (`controller-fmu/`) called through its C symbols
//! on an exported room controller: the hostile calls of the plant
//! libraries (`qimpc_integration::hostile`), instantiation checks
//! (resources, GUID, type), the state machine, value references, outputs
//! equal to the policy u = pi(x; theta) with direct feedthrough and
//! tunable theta, FMU state save/restore/serialize, and logging through
//! the FMI logger.

mod e2e_support;

use std::ffi::{CString, c_int};
use std::path::{Path, PathBuf};
use std::ptr::{null, null_mut};

use e2e_support::*;
use fmu::abi::{fmi2Status::*, *};
use qimpc::policy_file::PolicyFile;
use qimpc::vqc::VqcPolicy;
use qimpc_integration::controller_library;
use qimpc_integration::hostile::{assert_bad_pointers_rejected, rejected};
use qimpc_integration::raw::{Fmi2, Log};

/// Trains the room for 4 steps, exports its controller and unpacks it into
/// `dir/fmu`; returns the unpacked folder and the policy.
fn exported(dir: &Path) -> (PathBuf, PolicyFile) {
    let train = dir.join("train");
    let room = plant("room");
    run_code(
        &[
            "--fmu",
            s(&room),
            "--mode",
            "online",
            "--seeds",
            "1",
            "--steps",
            "4",
            "--out",
            s(&train),
        ],
        0,
    );
    let policy = train.join("policy.json");
    let fmu = dir.join("room_qimpc.fmu");
    let lib = controller_library();
    run_ok(&[
        "export-controller",
        "--policy",
        s(&policy),
        "--plant",
        s(&room),
        "--library",
        s(&lib),
        "-o",
        s(&fmu),
    ]);
    let out = dir.join("fmu");
    let mut zip = zip::ZipArchive::new(std::fs::File::open(&fmu).unwrap()).unwrap();
    zip.extract(&out).unwrap();
    (out, PolicyFile::load(&policy).unwrap())
}

fn ready(f: &Fmi2) -> (Box<Log>, fmi2Component) {
    let log = Log::new();
    let c = f.instantiate("ctrl", &log);
    f.init(c);
    (log, c)
}

fn pi(policy: &PolicyFile, x: &[f64], theta: &[f64]) -> Vec<f64> {
    let mut cfg = policy.vqc.clone();
    cfg.shots = 0;
    VqcPolicy::new(cfg).unwrap().try_act(x, theta).unwrap()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn the_controller_library_passes_the_hostile_calls_and_checks_its_state_machine() {
    let dir = tempdir();
    let (unpacked, policy) = exported(dir.path());
    let f = Fmi2::load_unpacked(&unpacked);
    assert!(
        fmu::pack::missing_entry_points(&unpacked.join("binaries/linux64/qimpc_controller.so"))
            .unwrap()
            .is_empty()
    );
    assert_bad_pointers_rejected(&f, "room_qimpc");

    // Instantiation: type, GUID, resources.
    let log = Log::new();
    let c = f.try_instantiate("x", 0, &f.guid, &log);
    assert!(c.is_null());
    assert!(log.last().message.contains("Co-Simulation FMU only"));
    let c = f.try_instantiate("x", 1, "{not-the-guid}", &log);
    assert!(c.is_null());
    assert!(
        log.last()
            .message
            .contains("GUID {not-the-guid} does not match")
    );
    for (uri, needle) in [
        ("http://example.com/r", "not a file: URI"),
        ("file:///nonexistent/resources", "controller.json"),
    ] {
        let mut g = Fmi2::load_unpacked(&unpacked);
        g.resources = CString::new(uri).unwrap();
        let c = g.try_instantiate("x", 1, &g.guid, &log);
        assert!(c.is_null(), "{uri}");
        let m = log.last().message;
        assert!(m.contains(needle), "{uri}: {m}");
    }
    // Edited resources after packaging: the GUID no longer matches.
    let edited = dir.path().join("edited");
    std::fs::create_dir_all(edited.join("resources")).unwrap();
    let mut p = policy.clone();
    p.parameters[0] += 0.5;
    p.save(&edited.join("resources/policy.json")).unwrap();
    std::fs::copy(
        unpacked.join("resources/controller.json"),
        edited.join("resources/controller.json"),
    )
    .unwrap();
    let mut g = Fmi2::load_unpacked(&unpacked);
    g.resources = CString::new(format!("file://{}/resources", edited.display())).unwrap();
    assert!(g.try_instantiate("x", 1, &g.guid, &log).is_null());
    assert!(
        log.last()
            .message
            .contains("resources edited after packaging")
    );

    // The state machine: no step, no read before initialization; outputs
    // cannot be set.
    let c = f.instantiate("ctrl", &log);
    rejected(
        f.step(c, 0.0, 0.1),
        &log,
        "fmi2DoStep: not allowed in instantiated",
    );
    let vr = [f.vr("P1")];
    let mut v = [0.0];
    // SAFETY: arrays of the length passed.
    unsafe {
        rejected(
            (f.get_real)(c, vr.as_ptr(), 1, v.as_mut_ptr()),
            &log,
            "not allowed in instantiated",
        );
    }
    f.init(c);
    rejected(f.set(c, "P1", 1.0), &log, "`P1` is an output");
    rejected(f.set(c, "T1", f64::NAN), &log, "`T1` cannot be set to NaN");
    let bad = [10_000u32];
    // SAFETY: arrays of the length passed.
    unsafe {
        rejected(
            (f.get_real)(c, bad.as_ptr(), 1, v.as_mut_ptr()),
            &log,
            "unknown value reference 10000",
        );
        let i = [0 as c_int];
        rejected(
            (f.set_integer)(c, vr.as_ptr(), 1, i.as_ptr()),
            &log,
            "no Integer variables",
        );
    }
    rejected(f.step(c, 1.0, 0.1), &log, "is not the FMU's time 0");
    rejected(f.step(c, 0.0, -0.1), &log, "must be positive");
    // SAFETY: a live instance.
    unsafe {
        assert_eq!((f.terminate)(c), fmi2OK);
    }
    rejected(f.step(c, 0.0, 0.1), &log, "not allowed in terminated");
    f.free(c);
}

#[test]
fn outputs_are_the_policy_of_the_inputs_and_states_round_trip() {
    let dir = tempdir();
    let (unpacked, policy) = exported(dir.path());
    let f = Fmi2::load_unpacked(&unpacked);
    let (log, c) = ready(&f);
    let controls: Vec<&str> = policy.controls.iter().map(String::as_str).collect();
    let theta: Vec<f64> = policy.parameters.clone();
    let x = [19.5, 21.0, 23.5];
    for (name, &value) in policy.states.iter().zip(&x) {
        assert_eq!(f.set(c, name, value), fmi2OK);
    }
    // Direct feedthrough: the outputs follow the inputs at once.
    let u = f.get(c, &controls);
    assert_eq!(bits(&u), bits(&pi(&policy, &x, &theta)));
    for (i, (&ui, name)) in u.iter().zip(&controls).enumerate() {
        let (lo, hi) = (policy.vqc.u_min[i], policy.vqc.u_max[i]);
        assert!(
            (lo..=hi).contains(&ui),
            "{name} = {ui} outside [{lo}, {hi}]"
        );
    }
    // theta is tunable in step mode and changes the outputs.
    let mut theta2 = theta.clone();
    theta2[0] += 0.3;
    assert_eq!(f.set(c, "theta[0]", theta2[0]), fmi2OK);
    let u2 = f.get(c, &controls);
    assert_eq!(bits(&u2), bits(&pi(&policy, &x, &theta2)));
    assert_ne!(bits(&u2), bits(&u));
    // A step keeps the outputs a function of the inputs.
    assert_eq!(f.step(c, 0.0, 0.1), fmi2OK);
    assert_eq!(bits(&f.get(c, &controls)), bits(&u2));

    // Save, change, restore: the outputs come back; serialized likewise.
    let mut state: fmi2FMUstate = null_mut();
    // SAFETY: a live instance and a state slot.
    unsafe {
        assert_eq!((f.get_fmu_state)(c, &mut state), fmi2OK);
    }
    assert_eq!(f.set(c, "T1", 30.0), fmi2OK);
    assert_eq!(f.set(c, "theta[0]", theta[0]), fmi2OK);
    assert_ne!(bits(&f.get(c, &controls)), bits(&u2));
    let mut size = 0usize;
    // SAFETY: arrays of the length passed; the state is this instance's.
    unsafe {
        assert_eq!((f.set_fmu_state)(c, state), fmi2OK);
        assert_eq!(bits(&f.get(c, &controls)), bits(&u2));
        assert_eq!((f.serialized_fmu_state_size)(c, state, &mut size), fmi2OK);
        let mut blob = vec![0u8; size];
        assert_eq!(
            (f.serialize_fmu_state)(c, state, blob.as_mut_ptr().cast(), size),
            fmi2OK
        );
        rejected(
            (f.serialize_fmu_state)(c, state, blob.as_mut_ptr().cast(), size - 1),
            &log,
            "see fmi2SerializedFMUstateSize",
        );
        let mut copy: fmi2FMUstate = null_mut();
        rejected(
            (f.de_serialize_fmu_state)(c, blob.as_ptr().cast(), size - 3, &mut copy),
            &log,
            "truncated",
        );
        let mut corrupt = blob.clone();
        corrupt[0] ^= 1;
        rejected(
            (f.de_serialize_fmu_state)(c, corrupt.as_ptr().cast(), size, &mut copy),
            &log,
            "bad magic number",
        );
        assert_eq!(
            (f.de_serialize_fmu_state)(c, blob.as_ptr().cast(), size, &mut copy),
            fmi2OK
        );
        assert_eq!(f.set(c, "T2", 10.0), fmi2OK);
        assert_eq!((f.set_fmu_state)(c, copy), fmi2OK);
        assert_eq!(bits(&f.get(c, &controls)), bits(&u2));
        let mut t = 0.0;
        assert_eq!((f.get_real_status)(c, 2, &mut t), fmi2OK);
        assert_eq!(t, 0.1);
        assert_eq!((f.free_fmu_state)(c, &mut copy), fmi2OK);
        assert!(copy.is_null());
        assert_eq!((f.free_fmu_state)(c, &mut state), fmi2OK);
        assert_eq!((f.reset)(c), fmi2OK);
        rejected(f.step(c, 0.1, 0.1), &log, "not allowed in instantiated");
        // Logging off: a rejected call is silent.
        assert_eq!((f.set_debug_logging)(c, 0, 0, null()), fmi2OK);
        log.take();
        assert_eq!(f.step(c, 0.1, 0.1), fmi2Error);
        assert!(log.take().is_empty());
    }
    f.free(c);
}

#[test]
fn bad_input_to_the_export_and_cosim_commands_names_the_fault() {
    let dir = tempdir();
    let d = dir.path();
    let (_, _) = exported(d);
    let policy = d.join("train/policy.json");
    let lib = controller_library();
    let out = d.join("x.fmu");
    let tracking = plant("tracking");
    let err = run_code(
        &[
            "export-controller",
            "--policy",
            s(&policy),
            "--plant",
            s(&tracking),
            "--library",
            s(&lib),
            "-o",
            s(&out),
        ],
        2,
    );
    assert!(
        err.contains("`states`: [T1, T2, T3] not among the outputs"),
        "{err}"
    );
    let err = run_code(
        &[
            "export-controller",
            "--policy",
            s(&policy),
            "--kind",
            "receding",
            "-o",
            s(&out),
        ],
        2,
    );
    assert!(err.contains("--kind receding needs --plant"), "{err}");
    let err = run_code(
        &[
            "export-controller",
            "--policy",
            s(&policy),
            "--library",
            "/nonexistent/lib.so",
            "-o",
            s(&out),
        ],
        2,
    );
    assert!(
        err.contains("--library /nonexistent/lib.so: no such file"),
        "{err}"
    );
    assert!(!out.exists());
    // A room controller in a loop with the tracking plant.
    let ctrl = d.join("room_qimpc.fmu");
    let err = run_code(
        &[
            "export-system",
            "--plant",
            s(&tracking),
            "--controller",
            s(&ctrl),
            "-o",
            s(&d.join("bad.ssp")),
        ],
        2,
    );
    assert!(
        err.contains("inputs [T1, T2, T3] are not among the plant's outputs"),
        "{err}"
    );
    // Not an SSP archive; a bad step size.
    let err = run_code(&["cosim", s(&ctrl)], 2);
    assert!(err.contains("no SystemStructure.ssd"), "{err}");
    let ssp = d.join("room_loop.ssp");
    run_ok(&[
        "export-system",
        "--plant",
        s(&plant("room")),
        "--controller",
        s(&ctrl),
        "-o",
        s(&ssp),
    ]);
    let err = run_code(&["cosim", s(&ssp), "--step-size", "-1"], 2);
    assert!(
        err.contains("the step size must be positive, not -1"),
        "{err}"
    );
}
