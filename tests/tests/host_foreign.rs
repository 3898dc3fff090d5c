//! The host drives a foreign FMU written in C (tests/fixtures/foreign_fmu):
//! load, initialize, step, save/restore, serialize.

mod host_support;

use std::sync::Arc;

use fmu::desc::{Causality, Value, VarType};
use fmu::host::{Error, Fmu, StepOutcome};
use host_support::*;

/// Explicit Euler of dx/dt = -k x + u, as the C fixture integrates it.
fn euler(x: f64, k: f64, u: f64, h: f64) -> f64 {
    x + h * (-k * x + u)
}

fn initialized(fmu: &Arc<Fmu>, k: f64) -> fmu::host::Instance {
    let mut inst = fmu.instantiate("tank").unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.set_value("k", &Value::Real(k)).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst
}

#[test]
fn description_of_a_foreign_fmu_is_read_through_the_fallback() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(foreign_fmu(dir.path())).unwrap();
    let md = fmu.description();
    // xmlns:xsi, canHandleMultipleSetPerTimeInstant and <Annotations> are
    // valid FMI 2.0 that fmi-schema 0.8 refuses.
    assert!(md.schema_fallback.is_some());
    assert_eq!(md.model_name, "ForeignTank");
    assert_eq!(md.co_simulation.model_identifier, "foreign_tank");
    assert!(md.co_simulation.can_serialize_fmu_state);
    let u = md.variable("u").unwrap();
    assert_eq!(
        (u.causality, u.min, u.max, u.nominal),
        (Causality::Input, Some(-5.0), Some(5.0), Some(1.0))
    );
    assert_eq!(md.variable("x").unwrap().unit.as_deref(), Some("m3"));
    assert_eq!(
        md.variable("label").unwrap().start,
        Some(Value::String("tank".into()))
    );
    assert_eq!(md.variable("enabled").unwrap().ty, VarType::Boolean);
    assert_eq!(md.default_experiment.as_ref().unwrap().step_size, Some(0.1));
}

#[test]
fn initializes_and_steps_like_explicit_euler() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(foreign_fmu(dir.path())).unwrap();
    let u = fmu.real_refs(&["u"]).unwrap();
    let xy = fmu.real_refs(&["x", "y"]).unwrap();
    let steps = fmu.integer_refs(&["steps"]).unwrap();
    let enabled = fmu.boolean_refs(&["enabled"]).unwrap();
    let mut inst = initialized(&fmu, 0.25);

    let (h, mut x, mut t) = (0.1, 1.0, 0.0);
    let mut out = [0.0; 2];
    for k in 0..10 {
        let uk = 0.5 * k as f64;
        inst.set_real(&u, &[uk]).unwrap();
        assert_eq!(inst.do_step(t, h).unwrap(), StepOutcome::Done);
        t += h;
        x = euler(x, 0.25, uk, h);
        inst.get_real(&xy, &mut out).unwrap();
        assert_eq!(out, [x, 2.0 * x]);
    }
    let mut n = [0];
    inst.get_integer(&steps, &mut n).unwrap();
    assert_eq!(n, [10]);

    // Tunable parameters and inputs can be set after initialization ...
    inst.set_value("gain", &Value::Real(3.0)).unwrap();
    inst.set_boolean(&enabled, &[false]).unwrap();
    inst.do_step(t, h).unwrap();
    x = euler(x, 0.25, 0.0, h);
    inst.get_real(&xy, &mut out).unwrap();
    assert_eq!(out, [x, 3.0 * x]);
    let mut b = [true];
    inst.get_boolean(&enabled, &mut b).unwrap();
    assert_eq!(b, [false]);
    assert_eq!(
        inst.get_value("label").unwrap(),
        Value::String("tank".into())
    );

    // ... fixed ones cannot, and types are checked.
    let e = inst
        .set_value("k", &Value::Real(1.0))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("\"k\" cannot be set") && e.contains("fixed parameter"),
        "{e}"
    );
    let e = inst
        .set_value("fail_mode", &Value::Real(1.0))
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"fail_mode\" is Integer, not Real"), "{e}");
    let e = inst
        .set_value("y", &Value::Real(1.0))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("\"y\" cannot be set: its causality is output"),
        "{e}"
    );
    let e = fmu.real_refs(&["nope"]).unwrap_err().to_string();
    assert!(e.contains("no variable \"nope\""), "{e}");
    let e = inst.set_real(&u, &[1.0, 2.0]).unwrap_err().to_string();
    assert!(e.contains("fmi2SetReal: 2 values for 1 variables"), "{e}");
}

#[test]
fn saves_restores_and_serializes_the_fmu_state() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(foreign_fmu(dir.path())).unwrap();
    let u = fmu.real_refs(&["u"]).unwrap();
    let x = fmu.real_refs(&["x"]).unwrap();
    let mut inst = initialized(&fmu, 0.5);
    inst.set_real(&u, &[1.0]).unwrap();
    for k in 0..3 {
        inst.do_step(k as f64 * 0.1, 0.1).unwrap();
    }
    let mut saved = [0.0];
    inst.get_real(&x, &mut saved).unwrap();
    let state = inst.get_fmu_state().unwrap();
    let bytes = inst.serialize_fmu_state(&state).unwrap();

    for k in 3..8 {
        inst.do_step(k as f64 * 0.1, 0.1).unwrap();
    }
    let mut later = [0.0];
    inst.get_real(&x, &mut later).unwrap();
    assert_ne!(later, saved);

    inst.set_fmu_state(&state).unwrap();
    let mut now = [0.0];
    inst.get_real(&x, &mut now).unwrap();
    assert_eq!(now, saved);

    // The restored state continues exactly like the original run.
    for k in 3..8 {
        inst.do_step(k as f64 * 0.1, 0.1).unwrap();
    }
    inst.get_real(&x, &mut now).unwrap();
    assert_eq!(now, later);

    let copy = inst.deserialize_fmu_state(&bytes).unwrap();
    inst.set_fmu_state(&copy).unwrap();
    inst.get_real(&x, &mut now).unwrap();
    assert_eq!(now, saved);

    // A state of another instance is refused.
    let mut other = initialized(&fmu, 0.5);
    let e = other.set_fmu_state(&state).unwrap_err().to_string();
    assert!(e.contains("FMU state belongs to another"), "{e}");

    // Garbage bytes: the FMU's error and its formatted log line.
    let e = inst.deserialize_fmu_state(b"junk").unwrap_err().to_string();
    assert!(
        e.contains("fmi2DeSerializeFMUstate returned fmi2Error"),
        "{e}"
    );
    assert!(e.contains("4 bytes is not a state"), "{e}");
}

#[test]
fn instances_keep_the_unpacked_fmu_alive() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(foreign_folder(dir.path())).unwrap();
    let unpacked = fmu.dir().to_path_buf();
    assert!(unpacked.join("binaries/linux64/foreign_tank.so").is_file());
    assert_ne!(unpacked, dir.path().join("foreign_tank"), "a private copy");
    let x = fmu.real_refs(&["x"]).unwrap();
    let mut inst = initialized(&fmu, 0.5);
    let state = inst.get_fmu_state().unwrap();
    drop(fmu);
    assert!(unpacked.is_dir());
    inst.do_step(0.0, 0.1).unwrap();
    let mut out = [0.0];
    inst.get_real(&x, &mut out).unwrap();
    assert_eq!(out, [euler(1.0, 0.5, 0.0, 0.1)]);
    drop(inst);
    // The state still holds the instance (and so the FMU).
    assert!(unpacked.is_dir());
    drop(state);
    assert!(
        !unpacked.exists(),
        "the private directory is removed with the last user"
    );
}

#[test]
fn discard_with_terminated_reports_the_last_successful_time() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(foreign_fmu(dir.path())).unwrap();
    let mut inst = initialized(&fmu, 0.5);
    inst.set_value("fail_time", &Value::Real(0.2)).unwrap();
    inst.set_value("fail_mode", &Value::Integer(4)).unwrap();
    assert_eq!(inst.do_step(0.0, 0.1).unwrap(), StepOutcome::Done);
    assert_eq!(inst.do_step(0.1, 0.1).unwrap(), StepOutcome::Done);
    assert_eq!(
        inst.do_step(0.2, 0.1).unwrap(),
        StepOutcome::Terminated {
            last_successful_time: 0.2
        }
    );
    assert!(
        inst.last_log()
            .iter()
            .any(|l| l.contains("stopping at t=0.2 (fail_mode=4)"))
    );
}

#[test]
fn handles_of_another_fmu_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let a = Fmu::open(foreign_fmu(dir.path())).unwrap();
    let b = Fmu::open(foreign_fmu(dir.path())).unwrap();
    let x = a.real_refs(&["x"]).unwrap();
    let mut inst = initialized(&b, 0.5);
    let e = inst.get_real(&x, &mut [0.0]).unwrap_err();
    assert!(matches!(e, Error::Foreign(_)), "{e}");
}

#[test]
fn state_calls_follow_the_capability_flags() {
    let dir = tempfile::tempdir().unwrap();
    let xml = FOREIGN_XML
        .replace(
            "canGetAndSetFMUstate=\"true\"",
            "canGetAndSetFMUstate=\"false\"",
        )
        .replace(
            "canSerializeFMUstate=\"true\"",
            "canSerializeFMUstate=\"false\"",
        );
    let fmu = Fmu::open(package_foreign(dir.path(), "nostate", &xml, FOREIGN_SO)).unwrap();
    let mut inst = initialized(&fmu, 0.5);
    let e = inst.get_fmu_state().unwrap_err();
    assert!(matches!(e, Error::Unsupported(_)), "{e}");
    assert!(
        e.to_string().contains("canGetAndSetFMUstate is false"),
        "{e}"
    );
    let e = inst.deserialize_fmu_state(&[0; 8]).unwrap_err().to_string();
    assert!(e.contains("canSerializeFMUstate is false"), "{e}");
}
