//! Reliability of the policy and the circuit CLI against hostile input
//! (issue 28): a policy whose `scale` has no finite reciprocal is refused
//! at load by name, `VqcPolicy::act` never panics, `circuit --decimals` is
//! bounded and `circuit --case` reads under a size limit.

use std::process::Command;

use qimpc::policy::Policy;
use qimpc::policy_file::{PlantRef, PolicyFile, Trained};
use qimpc::vqc::{VqcConfig, VqcPolicy};

fn policy_file(scale: f64) -> PolicyFile {
    let mut vqc = VqcConfig::new(2, vec![0, 1], vec![-1.0], vec![1.0]);
    vqc.layers = 1;
    vqc.scale = vec![1.0, scale];
    PolicyFile::new(
        PlantRef {
            model_name: "m".into(),
            guid: "{g}".into(),
        },
        &["a".into(), "b".into()],
        &["u".into()],
        &vqc,
        &[0.3; 6],
        Trained {
            mode: "online".into(),
            seed: 0,
        },
    )
}

#[test]
fn a_scale_without_a_finite_reciprocal_is_refused_at_load() {
    for tiny in [1e-308, -4e-320, 5e-324] {
        let text = serde_json::to_string(&policy_file(tiny)).unwrap();
        let e = PolicyFile::parse(&text, "p.json").unwrap_err().to_string();
        assert!(e.starts_with("p.json: "), "{e}");
        assert!(e.contains("`scale`") && e.contains("scale[1]"), "{e}");
        assert!(e.contains("reciprocal"), "{e}");
    }
    let text = serde_json::to_string(&policy_file(1e-300)).unwrap();
    assert!(PolicyFile::parse(&text, "p.json").is_ok());
}

#[test]
fn act_saturates_huge_angles_and_never_panics() {
    // A normal but small scale: a state of 1e10 normalises past f64::MAX.
    let file = policy_file(1e-300);
    let mut pi = VqcPolicy::new(file.vqc.clone()).unwrap();
    let theta = file.parameters.clone();
    let u = pi.act(&[0.5, 1e10], &theta);
    assert!(u[0].is_finite() && (-1.0..=1.0).contains(&u[0]), "{u:?}");
    assert!(pi.take_error().is_none());
    let g = pi.vjp(&[0.5, -1e10], &theta, &[1.0]);
    assert!(g.u[0].is_finite() && g.dtheta.iter().all(|d| d.is_finite()));
    // What cannot be evaluated (a NaN state, a short state vector) gives the
    // neutral controls inside the bounds, and the error on request.
    for x in [vec![f64::NAN, 0.0], vec![0.0]] {
        let u = pi.act(&x, &theta);
        assert_eq!(u, vec![0.0], "{x:?}");
        let e = pi.take_error().expect("the error is kept").to_string();
        assert!(!e.is_empty());
        let g = pi.vjp(&x, &theta, &[1.0]);
        assert_eq!(g.u, vec![0.0]);
        assert!(g.dtheta.iter().all(|&d| d == 0.0));
        assert!(pi.take_error().is_some());
    }
}

fn circuit(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_qimpc-cosim"))
        .arg("circuit")
        .args(args)
        .output()
        .expect("qimpc-cosim runs")
}

#[test]
fn circuit_decimals_are_bounded() {
    let base = ["--qubits", "2", "--x", "1,0", "--readout", "0", "--draw"];
    let out = circuit(&[&base[..], &["--decimals", "1000000"]].concat());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--decimals") && err.contains("0..=17"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let out = circuit(&[&base[..], &["--decimals", "17"]].concat());
    assert!(out.status.success(), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("RY(3.14159265358979312)"));
}

#[test]
fn circuit_case_is_read_under_a_limit() {
    if !std::path::Path::new("/dev/zero").exists() {
        return;
    }
    let out = circuit(&["--case", "/dev/zero"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--case: cannot read /dev/zero")
            && err.contains("larger than the limit of 16 MiB"),
        "{err}"
    );
}
