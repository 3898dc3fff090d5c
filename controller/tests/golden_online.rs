//! Reproduces `tests/data/golden/online.json` (PennyLane): ten control steps
//! of `online` mode on each plant and action map, with the plant as an
//! explicit-Euler closure and its sensitivity df/du by finite differences.
//! Every recorded quantity must agree to 1e-6 (absolute).

use std::path::PathBuf;

use fmu::host::Fmu;
use qimpc::cost::QuadraticCost;
use qimpc::fmu_model::{FmuModel, FmuModelOptions};
use qimpc::model::{FnModel, Model};
use qimpc::mpc::{OnlineSettings, Problem, online};
use qimpc::optim::{Clip, OptimizerConfig, Rule, Schedule};
use qimpc::policy::Policy;
use qimpc::sensitivity::FdSettings;
use qimpc::vqc::{ActionMap, VqcConfig, VqcPolicy};
use serde_json::Value;

fn golden() -> Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/data/golden/online.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

type Step = fn(&[f64], &[f64]) -> Vec<f64>;

fn euler(dt: f64, x: &[f64], dx: &[f64]) -> Vec<f64> {
    x.iter().zip(dx).map(|(x, d)| x + dt * d).collect()
}

fn tracking(x: &[f64], u: &[f64]) -> Vec<f64> {
    let d: Vec<f64> = (0..3).map(|i| 0.1 * (u[i] - x[i])).collect();
    euler(1.0, x, &d)
}
fn room(x: &[f64], u: &[f64]) -> Vec<f64> {
    let d: Vec<f64> = (0..3)
        .map(|i| ((15.0 - x[i]) / 0.5 + u[i] + 5.0 + 3.0) / 1.0)
        .collect();
    euler(0.1, x, &d)
}
fn vehicle(x: &[f64], u: &[f64]) -> Vec<f64> {
    let (v, psi) = (x[1], x[3]);
    let (m, l, g, cd, rho, a, cr) = (1500.0, 2.5, 9.81, 0.3, 1.225, 2.5, 0.01);
    let d = [
        v * psi.cos(),
        (u[0] - 0.5 * cd * rho * a * v * v.abs() - cr * m * g * (v / 0.01).tanh()) / m,
        v * psi.sin(),
        v * u[1].tan() / l,
    ];
    euler(0.1, x, &d)
}
fn pendulum(x: &[f64], u: &[f64]) -> Vec<f64> {
    let d = [x[1], -9.81 * x[0].sin() + u[0]];
    euler(0.05, x, &d)
}
fn double_pendulum(x: &[f64], u: &[f64]) -> Vec<f64> {
    let (t1, w1, t2, w2) = (x[0], x[1], x[2], x[3]);
    let (m1, m2, l1, l2, g) = (1.0, 1.0, 1.0, 1.0, 9.81);
    let c12 = (t1 - t2).cos();
    let s12 = (t1 - t2).sin();
    let (a, b, d) = ((m1 + m2) * l1 * l1, m2 * l1 * l2 * c12, m2 * l2 * l2);
    let c1 = m2 * l1 * l2 * s12 * w2 * w2 + (m1 + m2) * g * l1 * t1.sin();
    let c2 = -m2 * l1 * l2 * s12 * w1 * w1 + m2 * g * l2 * t2.sin();
    let (r1, r2) = (u[0] - c1, u[1] - c2);
    let det = a * d - b * b;
    let dd1 = (d * r1 - b * r2) / det;
    let dd2 = (a * r2 - b * r1) / det;
    euler(0.05, x, &[w1, dd1, w2, dd2])
}

struct Plant {
    id: &'static str,
    step: Step,
    states: &'static [&'static str],
    controls: &'static [&'static str],
    cost: QuadraticCost,
}

fn plant(id: &str) -> Plant {
    match id {
        "tracking" => Plant {
            id: "tracking",
            step: tracking,
            states: &["x1", "x2", "x3"],
            controls: &["u1", "u2", "u3"],
            cost: QuadraticCost {
                target: vec![0.6, -0.4, 0.8],
                q: vec![1.0; 3],
                r: vec![0.0; 3],
                rd: vec![0.0; 3],
                u_scale: vec![1.0; 3],
            },
        },
        "room" => Plant {
            id: "room",
            step: room,
            states: &["T1", "T2", "T3"],
            controls: &["P1", "P2", "P3"],
            cost: QuadraticCost {
                target: vec![22.0; 3],
                q: vec![1.0; 3],
                r: vec![0.01; 3],
                rd: vec![0.005; 3],
                u_scale: vec![10.0; 3],
            },
        },
        "vehicle" => Plant {
            id: "vehicle",
            step: vehicle,
            states: &["s", "v", "y", "psi"],
            controls: &["F", "delta"],
            cost: QuadraticCost {
                target: vec![0.0; 4],
                q: vec![0.0, 0.0, 1.0, 1.0],
                r: vec![0.1, 0.1],
                rd: vec![0.01, 0.01],
                u_scale: vec![3000.0, 0.5],
            },
        },
        "pendulum" => Plant {
            id: "pendulum",
            step: pendulum,
            states: &["theta", "omega"],
            controls: &["tau"],
            cost: QuadraticCost {
                target: vec![0.0; 2],
                q: vec![1.0; 2],
                r: vec![0.05],
                rd: vec![0.0],
                u_scale: vec![2.0],
            },
        },
        "double_pendulum" => Plant {
            id: "double_pendulum",
            step: double_pendulum,
            states: &["theta1", "omega1", "theta2", "omega2"],
            controls: &["tau1", "tau2"],
            cost: QuadraticCost {
                target: vec![0.79, 0.0, 0.52, 0.0],
                q: vec![1.0; 4],
                r: vec![0.1, 0.1],
                rd: vec![0.0, 0.0],
                u_scale: vec![25.0, 25.0],
            },
        },
        other => panic!("unknown plant {other}"),
    }
}

fn optimizer(case: &Value) -> OptimizerConfig {
    if case["plant"] == "pendulum" {
        OptimizerConfig {
            rule: Rule::Sgd { momentum: 0.85 },
            schedule: Schedule::Exponential {
                lr: 0.3,
                decay: 0.95,
                floor: 0.01,
            },
            clip: Clip::Value { max: 0.5 },
        }
    } else {
        OptimizerConfig {
            rule: Rule::Adam {
                beta1: 0.9,
                beta2: 0.999,
                eps: 1e-8,
            },
            schedule: Schedule::Constant { lr: 0.05 },
            clip: Clip::None,
        }
    }
}

fn assert_close(what: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= tol,
            "{what}[{i}]: {g} vs {w} (diff {:e})",
            (g - w).abs()
        );
    }
}

#[test]
fn online_mode_reproduces_the_pennylane_golden_trajectories() {
    check_all(&mut |p, x0| {
        (
            FnModel::new(p.step, x0.to_vec(), p.states, p.controls),
            FnModel::new(p.step, x0.to_vec(), p.states, p.controls),
        )
    });
}

/// The plant FMUs of `models/`, packaged into target/fmus/golden.
fn plant_fmus() -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = fmus::target_dir(&root).join("golden");
    fmus::build(&root, &out).expect("building the plant FMUs");
    out
}

#[path = "../../xtask/src/fmus.rs"]
#[allow(dead_code)]
mod fmus;

#[test]
fn online_mode_reproduces_the_golden_trajectories_on_the_plant_fmus() {
    let dir = plant_fmus();
    check_all(&mut |p, x0| {
        let fmu = Fmu::open(dir.join(format!("{}.fmu", p.id))).unwrap();
        let make = |name: &str| {
            let options = FmuModelOptions {
                instance_name: Some(name.into()),
                ..FmuModelOptions::default()
            };
            let mut m = FmuModel::new(&fmu, p.states, p.controls, options).unwrap();
            assert_eq!(m.state().unwrap(), x0, "{}: the FMU's start state", p.id);
            m
        };
        (make("plant"), make("model"))
    });
}

fn check_all<P: Model, M: Model, F: FnMut(&Plant, &[f64]) -> (P, M)>(make: &mut F) {
    let g = golden();
    let cases = g["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 10);
    for case in cases {
        let id = case["id"].as_str().unwrap();
        let p = plant(case["plant"].as_str().unwrap());
        let states: Vec<String> = p.states.iter().map(|s| s.to_string()).collect();
        let encoded: Vec<usize> = case["encoded_states"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| {
                states
                    .iter()
                    .position(|n| n == s.as_str().unwrap())
                    .unwrap()
            })
            .collect();
        let mut cfg = VqcConfig::new(
            case["n_qubits"].as_u64().unwrap() as usize,
            encoded,
            vec_of(&case["u_min"]),
            vec_of(&case["u_max"]),
        );
        cfg.encoding = serde_json::from_value(case["encoding"].clone()).unwrap();
        cfg.offset = vec_of(&case["offset"]);
        cfg.scale = vec_of(&case["scale"]);
        cfg.action_map = if case["action_map"] == "clip" {
            ActionMap::Clip
        } else {
            ActionMap::Scale
        };
        assert_eq!(case["layers"], 2);
        assert_eq!(case["entangler"], "ring");
        let mut policy = VqcPolicy::new(cfg).unwrap();
        let x0 = vec_of(&case["x0"]);
        let (mut plant_model, mut pred_model) = make(&p, &x0);
        let (n, m) = (p.states.len(), p.controls.len());
        let problem = Problem {
            cost: p.cost.clone(),
            u_start: vec_of(&case["u_prev_initial"]),
            steps: 10,
            dt: 0.1,
            t0: 0.0,
            lambda_theta: case["lambda_theta"].as_f64().unwrap(),
            fd: FdSettings::new(n, m),
            scenario: Default::default(),
        };
        let theta0 = vec_of(&case["initial_params"]);
        assert_eq!(theta0.len(), policy.n_params(), "{id}");
        let mut opt = optimizer(case).build(theta0.len());
        let out = online(
            &mut plant_model,
            &mut pred_model,
            &mut policy,
            theta0,
            opt.as_mut(),
            &problem,
            &OnlineSettings::default(),
            &mut |_| {},
        );
        assert!(out.error.is_none(), "{id}: {:?}", out.error);
        let steps = case["steps"].as_array().unwrap();
        assert_eq!(out.records.len(), steps.len(), "{id}");
        for (rec, want) in out.records.iter().zip(steps) {
            let k = rec.step;
            let tol = 1e-6;
            assert_close(
                &format!("{id} step {k} x"),
                &rec.x,
                &vec_of(&want["x"]),
                tol,
            );
            assert_close(
                &format!("{id} step {k} u"),
                &rec.u,
                &vec_of(&want["u"]),
                tol,
            );
            let (u_from_z, _) = policy.map_action(&vec_of(&want["z"]));
            assert_close(&format!("{id} step {k} map(z)"), &rec.u, &u_from_z, tol);
            assert_close(
                &format!("{id} step {k} x_next"),
                &rec.x_next,
                &vec_of(&want["x_next"]),
                tol,
            );
            assert_close(
                &format!("{id} step {k} stage_cost"),
                &[rec.stage_cost, rec.training_loss],
                &[
                    want["stage_cost"].as_f64().unwrap(),
                    want["training_loss"].as_f64().unwrap(),
                ],
                tol,
            );
            assert_close(
                &format!("{id} step {k} grad"),
                &rec.grad,
                &vec_of(&want["grad"]),
                tol,
            );
            assert_close(
                &format!("{id} step {k} params_after"),
                &rec.params_after,
                &vec_of(&want["params_after"]),
                tol,
            );
        }
    }
}
