//! The `receding` controller FMU (`export-controller --kind receding`):
//! QI-MPC inside the FMU, the plant FMU as its prediction model.
//!
//! - room and tracking: `qimpc-cosim cosim` (default scheme) on plant +
//!   receding controller reproduces `qimpc-cosim --mode receding
//!   --init-policy p.json` with the same settings to 1e-9, every state and
//!   control at every step (room with state constraints, tracking with an
//!   inline reference: the experiment travels in the FMU);
//!   `fmpy validate` finds no problem; `cosim --scheme jacobi` equals
//!   fmpy's `simulate_ssp` on the same archive to 1e-9 (fmpy's master, its
//!   one-step delay);
//! - the hostile calls and the state machine of the plant libraries;
//! - a solve is kept until the inputs change and new inputs re-solve from
//!   the committed state; FMU states (get / step / set / step, serialize
//!   into another instance) carry everything;
//! - bad input to the export names the fault.

mod e2e_support;

use std::ffi::c_int;
use std::path::{Path, PathBuf};
use std::ptr::null_mut;

use e2e_support::*;
use fmu::abi::{fmi2Status::*, *};
use qimpc_controller::Controller;
use qimpc_integration::hostile::{assert_bad_pointers_rejected_stepping, rejected};
use qimpc_integration::raw::{Fmi2, Log};
use qimpc_integration::ssp_check::*;
use qimpc_integration::{assert_fmpy_validates, controller_library};

/// Control steps of the loops compared.
const STEPS: usize = 6;

/// The receding settings of the tests: short, so that the suite stays fast.
const RECEDING: &str = "[receding]\nhorizon = 3\niterations = 2\nwarmup_iterations = 3\n";

/// `models/<id>.toml` with the short receding settings and `extra`
/// sections, written into `dir`.
fn config(dir: &Path, id: &str, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(
        qimpc_integration::workspace_root().join(format!("models/{id}.toml")),
    )
    .unwrap();
    let head = &text[..text.find("[receding]").expect("a [receding] section")];
    let path = dir.join(format!("{id}.toml"));
    std::fs::write(&path, format!("{head}{RECEDING}{extra}")).unwrap();
    path
}

/// Trains plant `id` online for 2 steps and returns its policy.json.
fn train(dir: &Path, id: &str) -> PathBuf {
    train_online(dir, id, 2).join("policy.json")
}

/// Exports the receding controller of `policy` on plant `id` with `cfg`.
fn export(dir: &Path, id: &str, policy: &Path, cfg: &Path) -> PathBuf {
    let ctrl = dir.join(format!("{id}_mpc.fmu"));
    let lib = controller_library();
    run_ok(&[
        "export-controller",
        "--kind",
        "receding",
        "--policy",
        s(policy),
        "--plant",
        s(&plant(id)),
        "--config",
        s(cfg),
        "--library",
        s(&lib),
        "-o",
        s(&ctrl),
    ]);
    ctrl
}

/// The loop of plant + receding controller against the receding run.
fn check_loop(id: &str, extra: &str) {
    let dir = tempdir();
    let d = dir.path();
    let policy = train(d, id);
    let cfg = config(d, id, extra);
    let plant_fmu = plant(id);
    let ctrl = export(d, id, &policy, &cfg);
    assert_fmpy_validates(&ctrl, id);

    let run = d.join("run");
    run_code(
        &[
            "--fmu",
            s(&plant_fmu),
            "--config",
            s(&cfg),
            "--mode",
            "receding",
            "--init-policy",
            s(&policy),
            "--seeds",
            "1",
            "--steps",
            &STEPS.to_string(),
            "--out",
            s(&run),
        ],
        0,
    );
    let t = Trajectory::read(&run);

    let ssp = loop_archive(d, id, &plant_fmu, &ctrl);
    let h = step_size(&plant_fmu);
    let feed = d.join("feed.csv");
    let (stop_text, h_text) = (format!("{:?}", STEPS as f64 * h), format!("{h:?}"));
    let (header, rows) = cosim_csv(&ssp, "feedthrough", &stop_text, &h_text, &feed);
    assert_eq!(rows.len(), STEPS + 1, "{id}: rows t_0..t_N");
    let (worst, moved) = assert_loop_equals(id, (&header, &rows), &t, &policy, STEPS, 1e-9, "run");
    // The loop does something (so that equal trajectories mean something).
    assert!(moved > 1e-3, "{id}: nothing moved ({moved})");
    eprintln!("{id}: cosim (receding controller) vs receding run: max |diff| = {worst:e}");

    // fmpy's master on the same archive: our Jacobi scheme, one-step delay.
    let jac = d.join("jacobi.csv");
    let ours = cosim_csv(&ssp, "jacobi", &stop_text, &h_text, &jac);
    assert_equals_fmpy(
        id,
        &ours,
        &fmpy_simulate_ssp(s(&ssp), &stop_text, &h_text),
        1e-9,
    );
    let (_, ours) = ours;
    assert_ne!(ours, rows, "{id}: the two schemes differ");
}

#[test]
fn room_in_the_loop_is_the_receding_run() {
    check_loop("room", "[constraints]\nbounds = { T3 = { max = 22.8 } }\n");
}

#[test]
fn tracking_in_the_loop_is_the_receding_run() {
    check_loop(
        "tracking",
        "[reference]\ntime = [0.0, 3.0]\nvalues = { x1 = [0.6, 0.2] }\n",
    );
}

/// The room's receding controller, exported and unpacked into `dir/fmu`.
fn room_controller(dir: &Path) -> PathBuf {
    let policy = train(dir, "room");
    let cfg = config(dir, "room", "");
    let fmu = export(dir, "room", &policy, &cfg);
    let out = dir.join("fmu");
    let mut zip = zip::ZipArchive::new(std::fs::File::open(&fmu).unwrap()).unwrap();
    zip.extract(&out).unwrap();
    out
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

const STATES: [&str; 3] = ["T1", "T2", "T3"];
const CONTROLS: [&str; 3] = ["P1", "P2", "P3"];

fn set_x(f: &Fmi2, c: fmi2Component, x: &[f64]) {
    for (name, &v) in STATES.iter().zip(x) {
        assert_eq!(f.set(c, name, v), fmi2OK);
    }
}

#[test]
fn the_receding_controller_passes_the_hostile_calls_and_carries_its_state() {
    let dir = tempdir();
    let unpacked = room_controller(dir.path());
    let f = Fmi2::load_unpacked(&unpacked);
    assert_bad_pointers_rejected_stepping(&f, "room_mpc", 0.1);

    // The state machine.
    let log = Log::new();
    let c = f.instantiate("ctrl", &log);
    rejected(f.step(c, 0.0, 0.1), &log, "not allowed in instantiated");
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
    rejected(
        f.set(c, "T1", f64::INFINITY),
        &log,
        "`T1` cannot be set to inf",
    );
    // theta_0 is fixed once the loop runs.
    rejected(f.set(c, "theta[0]", 0.5), &log, "fixed parameter");
    // SAFETY: arrays of the length passed.
    unsafe {
        let i = [0 as c_int];
        rejected(
            (f.set_integer)(c, vr.as_ptr(), 1, i.as_ptr()),
            &log,
            "no Integer variables",
        );
    }
    rejected(f.step(c, 1.0, 0.1), &log, "is not the FMU's time 0");
    // The prediction runs at the control step: a longer step is refused (an
    // error: that instance is done); shorter ones are sub-steps
    // (ctrl_fmu_conformance).
    let wrong = f.instantiate("wrong", &log);
    f.init(wrong);
    rejected(
        f.step(wrong, 0.0, 0.15),
        &log,
        "longer than the control step 0.1 s",
    );
    f.free(wrong);

    // get state / step / set state / step again: the same outputs.
    let x = [[18.5, 20.0, 23.0], [19.0, 20.5, 22.5], [19.4, 21.0, 22.4]];
    set_x(&f, c, &x[0]);
    let u0 = f.get(c, &CONTROLS);
    assert!(u0.iter().all(|u| (0.0..=10.0).contains(u)), "{u0:?}");
    let mut state: fmi2FMUstate = null_mut();
    // SAFETY: a live instance and a state slot.
    unsafe { assert_eq!((f.get_fmu_state)(c, &mut state), fmi2OK) };
    // Two steps from wherever the instance is, with the inputs of x[1..].
    let run = |c: fmi2Component| -> Vec<Vec<u64>> {
        let mut us = Vec::new();
        for xk in &x[1..] {
            let mut t = 0.0;
            // SAFETY: a live instance (fmi2LastSuccessfulTime).
            unsafe { assert_eq!((f.get_real_status)(c, 2, &mut t), fmi2OK) };
            assert_eq!(f.step(c, t, 0.1), fmi2OK);
            set_x(&f, c, xk);
            us.push(bits(&f.get(c, &CONTROLS)));
        }
        us
    };
    let first = run(c);
    // SAFETY: the state is this instance's.
    unsafe { assert_eq!((f.set_fmu_state)(c, state), fmi2OK) };
    // The solve kept travels in the state: the outputs come back at once.
    assert_eq!(bits(&f.get(c, &CONTROLS)), bits(&u0));
    let again = run(c);
    assert_eq!(first, again, "get state / step / set state / step");
    assert_ne!(first[0], first[1], "the steps differ");

    // Serialized into another instance: it carries on identically.
    let mut size = 0usize;
    let blob = unsafe {
        // SAFETY: the state is this instance's; the buffer is `size` long.
        assert_eq!((f.serialized_fmu_state_size)(c, state, &mut size), fmi2OK);
        let mut blob = vec![0u8; size];
        assert_eq!(
            (f.serialize_fmu_state)(c, state, blob.as_mut_ptr().cast(), size),
            fmi2OK
        );
        assert_eq!((f.free_fmu_state)(c, &mut state), fmi2OK);
        blob
    };
    let other = f.instantiate("other", &log);
    f.init(other);
    let mut copy: fmi2FMUstate = null_mut();
    // SAFETY: a live instance; the blob is `size` bytes.
    unsafe {
        let mut corrupt = blob.clone();
        let n = corrupt.len();
        corrupt[n - 9] ^= 0x40;
        let status = (f.de_serialize_fmu_state)(other, corrupt.as_ptr().cast(), size, &mut copy);
        if status == fmi2OK {
            // A flipped bit inside a number may still be a state: then
            // setting it must not crash, whatever it says.
            let _ = (f.set_fmu_state)(other, copy);
            let _ = (f.free_fmu_state)(other, &mut copy);
        }
        assert_eq!(
            (f.de_serialize_fmu_state)(other, blob.as_ptr().cast(), size, &mut copy),
            fmi2OK
        );
        assert_eq!((f.set_fmu_state)(other, copy), fmi2OK);
        assert_eq!((f.free_fmu_state)(other, &mut copy), fmi2OK);
    }
    assert_eq!(bits(&f.get(other, &CONTROLS)), bits(&u0));
    assert_eq!(run(other), first, "deserialized into another instance");

    // fmi2Reset: back to the start, the same first solve.
    // SAFETY: a live instance.
    unsafe { assert_eq!((f.reset)(other), fmi2OK) };
    f.init(other);
    set_x(&f, other, &x[0]);
    assert_eq!(bits(&f.get(other, &CONTROLS)), bits(&u0));
    f.free(other);
    // SAFETY: a live instance.
    unsafe { assert_eq!((f.terminate)(c), fmi2OK) };
    rejected(f.step(c, 0.0, 0.1), &log, "not allowed in terminated");
    f.free(c);
}

#[test]
fn a_solve_is_kept_until_the_inputs_change_and_new_inputs_solve_from_the_committed_state() {
    let dir = tempdir();
    let unpacked = room_controller(dir.path());
    let mut ctrl = Controller::from_resources(&unpacked.join("resources")).unwrap();
    let theta: Vec<f64> = {
        let p = qimpc::policy_file::PolicyFile::load(&unpacked.join("resources/policy.json"));
        p.unwrap().parameters
    };
    let r = ctrl.receding().expect("a receding controller");
    let (xa, xb) = ([18.5, 20.0, 23.0], [19.5, 20.0, 22.0]);
    let ua = r.control(&xa, &theta).unwrap().to_vec();
    assert_eq!(r.solves(), 1);
    assert_eq!(bits(r.control(&xa, &theta).unwrap()), bits(&ua));
    assert_eq!(r.solves(), 1, "the same inputs: no second optimisation");
    let ub = r.control(&xb, &theta).unwrap().to_vec();
    assert_eq!(r.solves(), 2);
    assert_ne!(bits(&ub), bits(&ua));
    // Back to xa: solved again from the same committed state.
    assert_eq!(bits(r.control(&xa, &theta).unwrap()), bits(&ua));
    assert_eq!(r.solves(), 3);
    assert!(r.last_loss().is_some_and(f64::is_finite));
    // A step commits the solve kept without optimising again.
    r.commit(&xa, &theta, 0.1).unwrap();
    assert_eq!(r.solves(), 3);
    assert_eq!(r.step_index(), 1);
    // The committed state moved on: the same inputs give another control.
    let ua1 = r.control(&xa, &theta).unwrap().to_vec();
    assert_eq!(r.solves(), 4);
    assert_ne!(bits(&ua1), bits(&ua));
    // save / restore as plain numbers, including the solve kept.
    let saved = r.save();
    r.commit(&xa, &theta, 0.1).unwrap();
    r.restore(&saved).unwrap();
    assert_eq!(r.step_index(), 1);
    assert_eq!(bits(r.control(&xa, &theta).unwrap()), bits(&ua1));
    assert_eq!(r.solves(), 4, "restored with its solve");
    let err = r.restore(&saved[..saved.len() - 1]).unwrap_err();
    assert!(err.contains("controller state"), "{err}");
}

#[test]
fn bad_input_to_the_receding_export_names_the_fault() {
    let dir = tempdir();
    let d = dir.path();
    let policy = train(d, "room");
    let lib = controller_library();
    let out = d.join("x.fmu");
    let export = |extra: &[&str]| {
        let mut args = vec![
            "export-controller",
            "--kind",
            "receding",
            "--policy",
            s(&policy),
            "--library",
            s(&lib),
            "-o",
            s(&out),
        ];
        args.extend_from_slice(extra);
        run_code(&args, 2)
    };
    let room = plant("room");
    let e = export(&[]);
    assert!(e.contains("--kind receding needs --plant"), "{e}");
    let cfg = config(d, "room", "[estimation]\nenabled = true\n");
    let e = export(&["--plant", s(&room), "--config", s(&cfg)]);
    assert!(
        e.contains("[estimation] is enabled") && e.contains("room.toml"),
        "{e}"
    );
    let e = run_code(
        &[
            "export-controller",
            "--policy",
            s(&policy),
            "--config",
            s(&config(d, "room", "")),
            "--library",
            s(&lib),
            "-o",
            s(&out),
        ],
        2,
    );
    assert!(e.contains("--config: only --kind receding"), "{e}");
    assert!(!out.exists(), "nothing written");
}
