//! The SPSA gradient against PennyLane and against the exact gradient:
//!
//! - every case of tests/data/golden/spsa.json (`qml.gradients.spsa_grad`
//!   with given directions and step, written by bench/golden_spsa.py)
//!   reproduced to 1e-12 in exact mode, the perturbed slots included;
//! - the mean of many seeded estimates equals the adjoint gradient within
//!   its standard error (exact mode), and with shots equals the exact-mode
//!   mean at the same step within their standard errors;
//! - the policy with `gradient = "spsa"`: seeded, 1 + 2 D executions per
//!   gradient, settings checked by name.

mod common;

use common::{golden_dir, max_diff};
use qimpc::circuit::{Circuit, CircuitSpec, Encoding, Entangler, GradientMethod, SpsaSettings};
use qimpc::experiment::Experiment;
use qimpc::policy::Policy;
use qimpc::sim::sample::ShotRng;
use qimpc::vqc::{VqcConfig, VqcPolicy};
use rand::SeedableRng;
use serde::Deserialize;

#[derive(Deserialize)]
struct Case {
    id: String,
    n_qubits: usize,
    layers: usize,
    encoding: Encoding,
    entangler: Entangler,
    reupload: bool,
    readout_qubits: Vec<usize>,
    x: Vec<f64>,
    params: Vec<f64>,
    h: f64,
    directions: Vec<Vec<f64>>,
    expvals: Vec<f64>,
    jacobian_params: Vec<Vec<f64>>,
    jacobian_x: Vec<Vec<f64>>,
}

#[derive(Deserialize)]
struct File {
    tolerance: f64,
    cases: Vec<Case>,
}

#[test]
fn golden_spsa_equals_pennylane_spsa_grad() {
    let path = golden_dir().join("spsa.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let file: File = serde_json::from_str(&text).expect("spsa.json parses");
    assert!(file.cases.len() >= 3, "too few golden SPSA cases");
    assert!(file.tolerance <= 1e-12);
    let mut rng = ShotRng::seed_from_u64(0);
    for case in &file.cases {
        let spec = CircuitSpec {
            n_qubits: case.n_qubits,
            layers: case.layers,
            encoding: case.encoding,
            entangler: case.entangler,
            reupload: case.reupload,
            n_inputs: case.x.len(),
            readout_qubits: case.readout_qubits.clone(),
        };
        let circuit = Circuit::new(&spec).unwrap();
        // the slots spsa_grad perturbed are the ones in the causal cone
        for d in &case.directions {
            let perturbed: Vec<bool> = d.iter().map(|v| *v != 0.0).collect();
            assert_eq!(perturbed, circuit.live_slots(), "{}", case.id);
        }
        let mut ws = circuit.workspace().unwrap();
        let jac = circuit
            .spsa_jacobian(
                &mut ws,
                &case.x,
                &case.params,
                case.h,
                &case.directions,
                0,
                &mut rng,
            )
            .unwrap();
        let dz = jac
            .expvals
            .iter()
            .zip(&case.expvals)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let dp = max_diff(&jac.d_params, &case.jacobian_params);
        let dx = max_diff(&jac.d_x, &case.jacobian_x);
        assert!(
            dz < 1e-12 && dp < 1e-12 && dx < 1e-12,
            "{}: readouts {dz:e}, d/dparams {dp:e}, d/dx {dx:e}",
            case.id
        );
    }
}

fn room_like() -> Circuit {
    Circuit::new(&CircuitSpec {
        n_qubits: 4,
        layers: 2,
        encoding: Encoding::Rxyz,
        entangler: Entangler::Ring,
        reupload: false,
        n_inputs: 3,
        readout_qubits: vec![0, 1, 2],
    })
    .unwrap()
}

/// Mean and standard error of `reps` seeded SPSA Jacobians (flattened:
/// readout-major, params then inputs).
fn spsa_mean(h: f64, shots: u64, reps: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let circuit = room_like();
    let mut ws = circuit.workspace().unwrap();
    ws.set_spsa(SpsaSettings {
        h,
        directions: 1,
        gamma: 0.0,
    })
    .unwrap();
    let x = [0.3, -0.2, 0.7];
    let p: Vec<f64> = (0..circuit.n_params())
        .map(|j| 0.1 * j as f64 - 1.0)
        .collect();
    let mut rng = ShotRng::seed_from_u64(seed);
    let mut sum: Vec<f64> = Vec::new();
    let mut sq: Vec<f64> = Vec::new();
    for _ in 0..reps {
        let jac = circuit
            .jacobian(&mut ws, GradientMethod::Spsa, &x, &p, shots, &mut rng)
            .unwrap();
        let flat: Vec<f64> = jac
            .d_params
            .iter()
            .zip(&jac.d_x)
            .flat_map(|(a, b)| a.iter().chain(b).copied())
            .collect();
        if sum.is_empty() {
            sum = vec![0.0; flat.len()];
            sq = vec![0.0; flat.len()];
        }
        for ((s, q), v) in sum.iter_mut().zip(&mut sq).zip(&flat) {
            *s += v;
            *q += v * v;
        }
    }
    let r = reps as f64;
    let mean: Vec<f64> = sum.iter().map(|s| s / r).collect();
    let se = sq
        .iter()
        .zip(&mean)
        .map(|(q, m)| ((q / r - m * m) * r / (r - 1.0) / r).sqrt())
        .collect();
    (mean, se)
}

#[test]
fn mean_of_seeded_estimates_is_the_exact_gradient_within_its_standard_error() {
    let circuit = room_like();
    let mut ws = circuit.workspace().unwrap();
    let mut rng = ShotRng::seed_from_u64(0);
    let x = [0.3, -0.2, 0.7];
    let p: Vec<f64> = (0..circuit.n_params())
        .map(|j| 0.1 * j as f64 - 1.0)
        .collect();
    let exact = circuit
        .jacobian(&mut ws, GradientMethod::Adjoint, &x, &p, 0, &mut rng)
        .unwrap();
    let exact: Vec<f64> = exact
        .d_params
        .iter()
        .zip(&exact.d_x)
        .flat_map(|(a, b)| a.iter().chain(b).copied())
        .collect();
    // a small step: the O(h^2) bias is far below the standard error
    let (mean, se) = spsa_mean(1e-4, 0, 4000, 7);
    let mut worst: f64 = 0.0;
    for ((m, s), e) in mean.iter().zip(&se).zip(&exact) {
        assert!(*s > 0.0 && *s < 0.1, "standard error {s}");
        worst = worst.max((m - e).abs() / s);
    }
    // 45 components x 3 readouts: all within 4.5 standard errors
    assert!(worst < 4.5, "worst deviation {worst:.2} standard errors");
    // a single estimate is not the gradient (the test could fail)
    let (one, _) = spsa_mean(1e-4, 0, 1, 7);
    let far = one
        .iter()
        .zip(&exact)
        .filter(|(a, b)| (*a - *b).abs() > 0.05)
        .count();
    assert!(
        far > exact.len() / 4,
        "one direction matched {far} components"
    );
}

#[test]
fn with_shots_the_mean_is_that_of_exact_readouts() {
    // shots make the readouts noisy but unbiased: at the same step h the
    // means over directions agree within their standard errors
    let (exact, se0) = spsa_mean(0.2, 0, 3000, 1);
    let (sampled, se1) = spsa_mean(0.2, 1000, 3000, 2);
    let mut worst: f64 = 0.0;
    for (((a, b), s0), s1) in exact.iter().zip(&sampled).zip(&se0).zip(&se1) {
        worst = worst.max((a - b).abs() / (s0 * s0 + s1 * s1).sqrt());
        // the shot noise adds variance: 2 (1 - z^2) / (M (2h)^2) per direction
        assert!(s1 >= &(0.9 * s0));
    }
    assert!(worst < 4.5, "worst deviation {worst:.2} standard errors");
}

fn policy_cfg(shots: u64, directions: usize) -> VqcConfig {
    let mut cfg = VqcConfig::new(4, vec![0, 1, 2], vec![0.0; 3], vec![10.0; 3]);
    cfg.shots = shots;
    cfg.gradient = Some(GradientMethod::Spsa);
    cfg.spsa = SpsaSettings {
        h: 0.2,
        directions,
        gamma: 0.101,
    };
    cfg.seed = 5;
    cfg
}

#[test]
fn spsa_policy_is_seeded_and_counts_its_executions() {
    let theta: Vec<f64> = (0..24).map(|j| 0.05 * j as f64).collect();
    let x = [0.2, -0.4, 0.1];
    let w = [1.0, -0.5, 0.25];
    for shots in [0, 1000] {
        let run = || {
            let mut pi = VqcPolicy::new(policy_cfg(shots, 3)).unwrap();
            let a = pi.vjp(&x, &theta, &w);
            let b = pi.vjp(&x, &theta, &w);
            (a, b, pi.executions())
        };
        let (a, b, execs) = run();
        let (a2, b2, _) = run();
        assert_eq!((a.dtheta.clone(), b.dtheta.clone()), (a2.dtheta, b2.dtheta));
        assert_ne!(a.dtheta, b.dtheta, "each gradient draws new directions");
        assert_eq!(execs, 2 * (1 + 2 * 3));
        assert!(a.u.iter().all(|u| (0.0..=10.0).contains(u)));
    }
}

#[test]
fn spsa_settings_are_checked_by_name() {
    let mut cfg = policy_cfg(0, 0);
    let err = VqcPolicy::new(cfg.clone()).unwrap_err().to_string();
    assert!(err.contains("spsa.directions"), "{err}");
    cfg.spsa.directions = 1;
    cfg.spsa.h = f64::NAN;
    let err = VqcPolicy::new(cfg).unwrap_err().to_string();
    assert!(err.contains("spsa.h"), "{err}");
    let room = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/room.toml");
    let text = std::fs::read_to_string(room).unwrap();
    let good = format!("{text}\n[policy.spsa]\nh = 0.1\ndirections = 4\n");
    let e = Experiment::parse(&good, "room+spsa").unwrap();
    assert_eq!(e.policy.spsa.directions, 4);
    assert_eq!(e.policy.spsa.gamma, 0.0);
    let bad = format!("{text}\n[policy.spsa]\ngamma = -1\n");
    let err = Experiment::parse(&bad, "room+spsa")
        .and_then(|e| e.validate().map(|_| e))
        .unwrap_err()
        .to_string();
    assert!(err.contains("policy.spsa.gamma"), "{err}");
    let typo = format!("{text}\n[policy.spsa]\nsteps = 3\n");
    let err = Experiment::parse(&typo, "room+spsa")
        .unwrap_err()
        .to_string();
    assert!(err.contains("steps"), "{err}");
}
