//! `qimpc::fmu_model::FmuModel` on the foreign C FMU.

mod host_support;

use fmu::desc::Value;
use fmu::host::Fmu;
use host_support::*;
use qimpc::fmu_model::{FmuModel, FmuModelOptions};
use qimpc::model::{Model, ModelError};

fn euler(x: f64, k: f64, u: f64, h: f64) -> f64 {
    x + h * (-k * x + u)
}

fn model(params: &[(&str, Value)]) -> (tempfile::TempDir, FmuModel) {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(foreign_fmu(dir.path())).unwrap();
    let options = FmuModelOptions {
        parameters: params
            .iter()
            .map(|(n, v)| (n.to_string(), v.clone()))
            .collect(),
        ..Default::default()
    };
    let m = FmuModel::new(&fmu, &["x"], &["u"], options).unwrap();
    (dir, m)
}

#[test]
fn steps_saves_restores_and_sets_the_state() {
    let (_dir, mut m) = model(&[("k", Value::Real(0.25))]);
    assert_eq!(m.state_names(), ["x"]);
    assert_eq!(m.control_names(), ["u"]);
    assert_eq!(m.step_size(), 0.1, "from DefaultExperiment");
    assert_eq!(m.control_bounds(), [(-5.0, 5.0)]);
    assert_eq!(m.control_nominals(), [1.0]);
    assert_eq!(m.state().unwrap(), [1.0]);

    let x1 = m.step(&[2.0]).unwrap();
    assert_eq!(x1, [euler(1.0, 0.25, 2.0, 0.1)]);
    let snap = m.save().unwrap();
    let x2 = m.step(&[-1.0]).unwrap();
    assert_eq!(x2, [euler(x1[0], 0.25, -1.0, 0.1)]);
    assert!((m.time() - 0.2).abs() < 1e-15);
    m.restore(&snap).unwrap();
    assert!((m.time() - 0.1).abs() < 1e-15);
    assert_eq!(m.state().unwrap(), x1);
    assert_eq!(m.step(&[-1.0]).unwrap(), x2);

    // set_state goes through fmi2Reset and x_start, keeping k = 0.25.
    assert!(m.can_set_state());
    m.set_state(&[3.0]).unwrap();
    assert_eq!(m.state().unwrap(), [3.0]);
    assert_eq!(m.step(&[0.0]).unwrap(), [euler(3.0, 0.25, 0.0, 0.1)]);

    // A snapshot from before the reset still restores, time included.
    m.restore(&snap).unwrap();
    assert!((m.time() - 0.1).abs() < 1e-15);
    assert_eq!(m.step(&[-1.0]).unwrap(), x2);
    assert!(m.instance_mut().is_stepping());
}

#[test]
fn a_nan_state_is_reported_by_name() {
    let (_dir, mut m) = model(&[
        ("fail_mode", Value::Integer(3)),
        ("fail_time", Value::Real(0.15)),
    ]);
    m.step(&[0.0]).unwrap();
    m.step(&[0.0]).unwrap();
    let e = m.step(&[0.0]).unwrap_err();
    assert!(
        matches!(e, ModelError::NonFinite { ref name, value } if name == "x" && value.is_nan()),
        "{e}"
    );
}

#[test]
fn a_failing_step_names_the_call_and_the_time() {
    let (_dir, mut m) = model(&[
        ("fail_mode", Value::Integer(1)),
        ("fail_time", Value::Real(0.15)),
    ]);
    let snap = m.save().unwrap();
    m.step(&[0.0]).unwrap();
    m.step(&[0.0]).unwrap();
    let e = m.step(&[0.0]).unwrap_err().to_string();
    assert!(
        e.contains("at t = 0.2") && e.contains("fmi2DoStep returned fmi2Error"),
        "{e}"
    );
    assert!(e.contains("injected error at t=0.2 (fail_mode=1)"), "{e}");
    // A failed rollout can be restored.
    m.restore(&snap).unwrap();
    assert_eq!(m.state().unwrap(), [1.0]);
}

#[test]
fn set_state_without_start_parameters_is_unsupported() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(foreign_fmu(dir.path())).unwrap();
    let mut m = FmuModel::new(&fmu, &["y"], &["u"], FmuModelOptions::default()).unwrap();
    assert!(!m.can_set_state());
    let e = m.set_state(&[1.0]).unwrap_err();
    assert!(matches!(e, ModelError::Unsupported(_)), "{e}");
    assert!(e.to_string().contains("no Real parameter y_start"), "{e}");
    let e = FmuModel::new(&fmu, &["u"], &["u"], FmuModelOptions::default()).unwrap_err();
    assert!(
        e.to_string().contains("\"u\" is input, expected output"),
        "{e}"
    );
}
