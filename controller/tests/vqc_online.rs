//! VqcPolicy against the first step of tests/data/golden/online.json: the
//! readouts z and controls u of every case (both action maps), and for the
//! plants whose one Euler step is a line of algebra (tracking, pendulum)
//! the recorded training gradient through the policy's VJP.

use std::path::PathBuf;

use qimpc::circuit::{Encoding, Entangler};
use qimpc::policy::Policy;
use qimpc::vqc::{ActionMap, VqcConfig, VqcPolicy};
use serde::Deserialize;

#[derive(Deserialize)]
struct Step {
    x: Vec<f64>,
    z: Vec<f64>,
    u: Vec<f64>,
    x_next: Vec<f64>,
    grad: Vec<f64>,
}

#[derive(Deserialize)]
struct Case {
    id: String,
    plant: String,
    action_map: ActionMap,
    n_qubits: usize,
    layers: usize,
    encoding: Encoding,
    entangler: Entangler,
    readout_qubits: Vec<usize>,
    encoded_states: Vec<String>,
    offset: Vec<f64>,
    scale: Vec<f64>,
    u_min: Vec<f64>,
    u_max: Vec<f64>,
    initial_params: Vec<f64>,
    steps: Vec<Step>,
}

#[derive(Deserialize)]
struct File {
    cases: Vec<Case>,
}

/// State order of each plant (docs/plants.md).
fn states(plant: &str) -> &'static [&'static str] {
    match plant {
        "tracking" => &["x1", "x2", "x3"],
        "room" => &["T1", "T2", "T3"],
        "vehicle" => &["s", "v", "y", "psi"],
        "pendulum" => &["theta", "omega"],
        "double_pendulum" => &["theta1", "omega1", "theta2", "omega2"],
        p => panic!("unknown plant {p}"),
    }
}

fn load() -> File {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/data/golden/online.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).expect("online.json parses")
}

fn policy(case: &Case) -> VqcPolicy {
    let names = states(&case.plant);
    let encoded = case
        .encoded_states
        .iter()
        .map(|s| names.iter().position(|n| n == s).expect("state name"))
        .collect();
    assert_eq!(
        case.readout_qubits,
        (0..case.u_min.len()).collect::<Vec<_>>()
    );
    let mut cfg = VqcConfig::new(
        case.n_qubits,
        encoded,
        case.u_min.clone(),
        case.u_max.clone(),
    );
    cfg.layers = case.layers;
    cfg.encoding = case.encoding;
    cfg.entangler = case.entangler;
    cfg.offset = case.offset.clone();
    cfg.scale = case.scale.clone();
    cfg.action_map = case.action_map;
    VqcPolicy::new(cfg).unwrap_or_else(|e| panic!("{}: {e}", case.id))
}

#[test]
fn first_step_readouts_and_controls() {
    let file = load();
    assert_eq!(file.cases.len(), 10);
    for case in &file.cases {
        let mut pi = policy(case);
        let s0 = &case.steps[0];
        let z = pi.readouts(&s0.x, &case.initial_params).unwrap();
        let u = pi.act(&s0.x, &case.initial_params);
        for (a, b) in z.iter().zip(&s0.z) {
            assert!((a - b).abs() < 1e-10, "{}: z {a} vs {b}", case.id);
        }
        for (a, b) in u.iter().zip(&s0.u) {
            assert!(
                (a - b).abs() < 1e-10 * b.abs().max(1.0),
                "{}: u {a} vs {b}",
                case.id
            );
        }
        assert_eq!(pi.executions(), 2);
    }
}

#[test]
fn first_step_training_gradient_through_the_vjp() {
    let file = load();
    let mut checked = 0;
    for case in &file.cases {
        let s0 = &case.steps[0];
        // dJ/du of the first stage cost, from the plant's Euler step.
        let dj_du: Vec<f64> = match case.plant.as_str() {
            "tracking" => {
                let target = [0.6, -0.4, 0.8];
                (0..3)
                    .map(|i| 2.0 * (s0.x_next[i] - target[i]) * 0.1)
                    .collect()
            }
            "pendulum" => vec![2.0 * s0.x_next[1] * 0.05 + 0.05 * 2.0 * s0.u[0] / 4.0],
            _ => continue,
        };
        let mut pi = policy(case);
        let g = pi.vjp(&s0.x, &case.initial_params, &dj_du);
        for (a, b) in g.u.iter().zip(&s0.u) {
            assert!((a - b).abs() < 1e-10, "{}: u", case.id);
        }
        let err = g
            .dtheta
            .iter()
            .zip(&s0.grad)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-9, "{}: gradient off by {err}", case.id);
        checked += 1;
    }
    assert_eq!(checked, 4);
}
