//! `fmuCheck`-style conformance of the controller FMUs (both kinds) and of
//! a plant: every capability flag they declare exercised
//! (`qimpc_integration::conformance`); the receding controller's variable
//! communication steps (the control sampled at the first communication
//! point at or after each control instant and held through the sub-steps;
//! a step longer than the control step refused with the reason). The
//! resources' checks are in `ctrl_fmu_resources`.

mod e2e_support;

use e2e_support::*;
use fmu::abi::fmi2Status::*;
use qimpc_integration::conformance::{Probe, assert_declared_capabilities};
use qimpc_integration::hostile::rejected;
use qimpc_integration::raw::{Fmi2, Log};

const STATES: [&str; 3] = ["T1", "T2", "T3"];
const CONTROLS: [&str; 3] = ["P1", "P2", "P3"];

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
