//! The classical NMPC against CasADi + IPOPT references (issue 6): same
//! plants (explicit Euler, one substep per control step, default starts and
//! parameters, straight road), same stage cost and bounds, multiple shooting
//! with warm start, J_cl = sum_{k<T} j(x_{k+1}, u_k, u_k - u_{k-1}) with
//! u_{-1} = 0. Ours must land within 1% of each at the same horizon N.
//!
//! The plants here are `FnModel` closures of the Euler maps written out in
//! this file (independently of `qimpc::classical::experiments`, which the
//! last test checks against them).

use qimpc::classical::{ClassicalError, Nmpc, NmpcSettings, closed_loop, experiments::Experiment};
use qimpc::cost::QuadraticCost;
use qimpc::model::{FnModel, Model};

/// Relative tolerance on J_cl against the reference.
const TOL: f64 = 0.01;

/// CasADi + IPOPT references, (id, J_cl at N = 20, J_cl at N = 10).
const REFERENCES: [(&str, f64, f64); 5] = [
    ("tracking", 2.63008, 2.63008),
    ("room", 16.5973, 16.5973),
    ("vehicle", 2.33180, 2.33180),
    ("pendulum", 123.575, 128.322),
    ("double_pendulum", 14.5715, 17.1619),
];

type Map = Box<dyn Fn(&[f64], &[f64]) -> Vec<f64>>;

struct Plant {
    f: Map,
    x0: Vec<f64>,
    u_min: Vec<f64>,
    u_max: Vec<f64>,
    cost: QuadraticCost,
    steps: usize,
}

fn quadratic(target: &[f64], q: &[f64], r: &[f64], rd: &[f64], scale: &[f64]) -> QuadraticCost {
    QuadraticCost {
        target: target.to_vec(),
        q: q.to_vec(),
        r: r.to_vec(),
        rd: rd.to_vec(),
        u_scale: scale.to_vec(),
    }
}

/// The plants of docs/plants.md, explicit Euler at dt = stepSize.
fn plant(id: &str) -> Plant {
    match id {
        "tracking" => Plant {
            f: Box::new(|x, u| (0..3).map(|i| x[i] + 0.1 * (u[i] - x[i])).collect()),
            x0: vec![0.0; 3],
            u_min: vec![-1.0; 3],
            u_max: vec![1.0; 3],
            cost: quadratic(
                &[0.6, -0.4, 0.8],
                &[1.0; 3],
                &[0.0; 3],
                &[0.0; 3],
                &[1.0; 3],
            ),
            steps: 50,
        },
        "room" => Plant {
            f: Box::new(|x, u| {
                (0..3)
                    .map(|i| x[i] + 0.1 * ((15.0 - x[i]) / 0.5 + u[i] + 5.0 + 3.0))
                    .collect()
            }),
            x0: vec![18.0, 20.0, 23.0],
            u_min: vec![0.0; 3],
            u_max: vec![10.0; 3],
            cost: quadratic(&[22.0; 3], &[1.0; 3], &[0.01; 3], &[0.005; 3], &[10.0; 3]),
            steps: 200,
        },
        "vehicle" => Plant {
            f: Box::new(|x, u| {
                let (v, psi) = (x[1], x[3]);
                let drag = 0.5 * 0.3 * 1.225 * 2.5 * v * v.abs();
                let roll = 0.01 * 1500.0 * 9.81 * (v / 0.01).tanh();
                vec![
                    x[0] + 0.1 * v * psi.cos(),
                    v + 0.1 * (u[0] - drag - roll) / 1500.0,
                    x[2] + 0.1 * v * psi.sin(),
                    psi + 0.1 * v * u[1].tan() / 2.5,
                ]
            }),
            x0: vec![0.0, 10.0, 1.0, 0.0],
            u_min: vec![-3000.0, -0.5],
            u_max: vec![3000.0, 0.5],
            cost: quadratic(
                &[0.0; 4],
                &[0.0, 0.0, 1.0, 1.0],
                &[0.1; 2],
                &[0.01; 2],
                &[3000.0, 0.5],
            ),
            steps: 60,
        },
        "pendulum" => Plant {
            f: Box::new(|x, u| {
                vec![
                    x[0] + 0.05 * x[1],
                    x[1] + 0.05 * (-9.81 * x[0].sin() + u[0]),
                ]
            }),
            x0: vec![1.0, 0.0],
            u_min: vec![-2.0],
            u_max: vec![2.0],
            cost: quadratic(&[0.0; 2], &[1.0; 2], &[0.05], &[0.0], &[2.0]),
            steps: 50,
        },
        "double_pendulum" => Plant {
            f: Box::new(|x, u| {
                let g = 9.81;
                let (t1, w1, t2, w2) = (x[0], x[1], x[2], x[3]);
                let (s, c) = ((t1 - t2).sin(), (t1 - t2).cos());
                // M = [[2, c], [c, 1]], rhs = tau - c(q, q').
                let r1 = u[0] - (s * w2 * w2 + 2.0 * g * t1.sin());
                let r2 = u[1] - (-s * w1 * w1 + g * t2.sin());
                let det = 2.0 - c * c;
                let a1 = (r1 - c * r2) / det;
                let a2 = (2.0 * r2 - c * r1) / det;
                vec![
                    t1 + 0.05 * w1,
                    w1 + 0.05 * a1,
                    t2 + 0.05 * w2,
                    w2 + 0.05 * a2,
                ]
            }),
            x0: vec![0.1, 0.0, 0.1, 0.0],
            u_min: vec![-25.0; 2],
            u_max: vec![25.0; 2],
            cost: quadratic(
                &[0.79, 0.0, 0.52, 0.0],
                &[1.0; 4],
                &[0.1; 2],
                &[0.0; 2],
                &[25.0; 2],
            ),
            steps: 50,
        },
        other => panic!("unknown plant {other}"),
    }
}

fn model(p: &Plant) -> FnModel<impl FnMut(&[f64], &[f64]) -> Vec<f64> + '_> {
    let n = p.x0.len();
    let m = p.u_min.len();
    let states: Vec<String> = (0..n).map(|i| format!("x{i}")).collect();
    let controls: Vec<String> = (0..m).map(|i| format!("u{i}")).collect();
    let states: Vec<&str> = states.iter().map(String::as_str).collect();
    let controls: Vec<&str> = controls.iter().map(String::as_str).collect();
    FnModel::new(
        |x: &[f64], u: &[f64]| (p.f)(x, u),
        p.x0.clone(),
        &states,
        &controls,
    )
}

/// Runs the classical mode on one plant at horizon N; returns J_cl after
/// checking that the run completed and every control stayed in bounds.
fn j_cl(id: &str, horizon: usize) -> f64 {
    let p = plant(id);
    let settings = NmpcSettings {
        horizon,
        ..NmpcSettings::default()
    };
    let mut nmpc = Nmpc::new(settings, p.cost.clone(), &p.u_min, &p.u_max).unwrap();
    let (mut plant_model, mut prediction) = (model(&p), model(&p));
    let run = closed_loop(&mut nmpc, &mut plant_model, &mut prediction, p.steps);
    assert!(run.failure.is_none(), "{id}: {:?}", run.failure);
    assert_eq!(run.controls.len(), p.steps, "{id}");
    for u in &run.controls {
        for (j, v) in u.iter().enumerate() {
            assert!(
                p.u_min[j] <= *v && *v <= p.u_max[j],
                "{id}: control {j} = {v} out of bounds"
            );
        }
    }
    // J_cl recomputed here from the trajectory, not taken from the driver.
    let mut cost = 0.0;
    let mut last = vec![0.0; p.u_min.len()];
    for (k, u) in run.controls.iter().enumerate() {
        let x_next = (p.f)(&run.states[k], u);
        assert_eq!(
            x_next,
            run.states[k + 1],
            "{id}: the plant trajectory is not the Euler map"
        );
        let du: Vec<f64> = u.iter().zip(&last).map(|(a, b)| a - b).collect();
        cost += p.cost.stage(&x_next, u, &du);
        last = u.clone();
    }
    assert!(
        (cost - run.cost).abs() <= 1e-9 * cost.abs().max(1.0),
        "{id}"
    );
    cost
}

fn check(horizon: usize, reference: impl Fn(&(&str, f64, f64)) -> f64) {
    let mut report = Vec::new();
    for r in &REFERENCES {
        let (id, want) = (r.0, reference(r));
        let got = j_cl(id, horizon);
        let rel = (got - want) / want;
        report.push(format!(
            "{id}: J_cl {got:.6} vs {want} ({:+.3}%)",
            100.0 * rel
        ));
        assert!(rel.abs() <= TOL, "N = {horizon}: {}", report.join("; "));
    }
    eprintln!("N = {horizon}: {}", report.join("; "));
}

#[test]
fn j_cl_within_one_percent_of_casadi_at_n20() {
    check(20, |r| r.1);
}

#[test]
fn j_cl_within_one_percent_of_casadi_at_n10() {
    check(10, |r| r.2);
}

#[test]
fn experiments_module_matches_these_plants() {
    for r in &REFERENCES {
        let p = plant(r.0);
        let e = Experiment::get(r.0).unwrap();
        assert_eq!(e.x0, p.x0, "{}", r.0);
        assert_eq!(
            (e.u_min.clone(), e.u_max.clone()),
            (p.u_min.clone(), p.u_max.clone())
        );
        assert_eq!(e.cost, p.cost, "{}", r.0);
        assert_eq!(e.steps, p.steps, "{}", r.0);
        let u: Vec<f64> = e
            .u_min
            .iter()
            .zip(&e.u_max)
            .map(|(a, b)| 0.3 * a + 0.7 * b)
            .collect();
        let x: Vec<f64> = e.x0.iter().map(|v| v + 0.2).collect();
        let (a, b) = ((e.f)(&x, &u), (p.f)(&x, &u));
        for (a, b) in a.iter().zip(&b) {
            assert!(
                (a - b).abs() <= 1e-12 * b.abs().max(1.0),
                "{}: {a} vs {b}",
                r.0
            );
        }
    }
}

#[test]
fn prediction_model_is_left_as_found() {
    let p = plant("pendulum");
    let mut nmpc = Nmpc::new(NmpcSettings::default(), p.cost.clone(), &p.u_min, &p.u_max).unwrap();
    let mut m = model(&p);
    m.set_state(&[0.3, -0.2]).unwrap();
    let step = nmpc.control(&mut m, &[1.0, 0.0], &[0.0]).unwrap();
    assert_eq!(m.state().unwrap(), vec![0.3, -0.2]);
    assert!(step.iterations >= 1 && step.cost.is_finite());
    assert!((-2.0..=2.0).contains(&step.u[0]));
}

#[test]
fn bad_settings_and_inputs_are_named_errors() {
    let p = plant("room");
    let zero = NmpcSettings {
        horizon: 0,
        ..NmpcSettings::default()
    };
    let err = Nmpc::new(zero, p.cost.clone(), &p.u_min, &p.u_max).unwrap_err();
    assert!(err.to_string().contains("horizon"), "{err}");
    let err = Nmpc::new(NmpcSettings::default(), p.cost.clone(), &p.u_max, &p.u_min).unwrap_err();
    assert!(err.to_string().contains("u_min <= u_max"), "{err}");
    let err = Nmpc::new(
        NmpcSettings::default(),
        p.cost.clone(),
        &[0.0; 2],
        &[1.0; 2],
    )
    .unwrap_err();
    assert!(err.to_string().contains("cost.r"), "{err}");
    let mut nmpc = Nmpc::new(NmpcSettings::default(), p.cost.clone(), &p.u_min, &p.u_max).unwrap();
    let err = nmpc
        .control(&mut model(&p), &[20.0; 2], &[0.0; 3])
        .unwrap_err();
    assert!(matches!(err, ClassicalError::Invalid(_)) && err.to_string().contains("state"));
}

#[test]
fn model_failure_is_reported_with_its_step_and_keeps_the_data() {
    // A plant that blows up (non-finite state) at its fourth step.
    let p = plant("tracking");
    let mut count = 0;
    let mut plant_model = FnModel::new(
        |x: &[f64], u: &[f64]| {
            count += 1;
            let mut next = (p.f)(x, u);
            if count == 4 {
                next[0] = f64::NAN;
            }
            next
        },
        p.x0.clone(),
        &["a", "b", "c"],
        &["u", "v", "w"],
    );
    let mut nmpc = Nmpc::new(NmpcSettings::default(), p.cost.clone(), &p.u_min, &p.u_max).unwrap();
    let run = closed_loop(&mut nmpc, &mut plant_model, &mut model(&p), 10);
    match &run.failure {
        Some(ClassicalError::Model { step, .. }) => assert_eq!(*step, 3),
        other => panic!("expected a model failure, got {other:?}"),
    }
    assert_eq!(run.controls.len(), 3);
    assert_eq!(run.states.len(), 4);
}

#[test]
fn qp_failure_is_an_error_with_step_and_status() {
    // A model whose sensitivity overflows the QP (B = 1e200: H = inf) at
    // the third control step; the first two steps are ordinary.
    let cost = quadratic(&[0.5], &[1.0], &[0.1], &[0.0], &[1.0]);
    let gain = |x: &[f64]| if x[0] > 0.1 { 1e200 } else { 1.0 };
    let f = move |x: &[f64], u: &[f64]| vec![0.5 * x[0] + 0.1 * gain(x) * u[0]];
    let mut plant = FnModel::new(f, vec![0.0], &["x"], &["u"]);
    let mut prediction = FnModel::new(f, vec![0.0], &["x"], &["u"]);
    let settings = NmpcSettings {
        horizon: 3,
        ..NmpcSettings::default()
    };
    let mut nmpc = Nmpc::new(settings, cost, &[-1.0], &[1.0]).unwrap();
    let run = closed_loop(&mut nmpc, &mut plant, &mut prediction, 5);
    let Some(err @ ClassicalError::Qp { step, status, .. }) = &run.failure else {
        panic!("expected a QP failure, got {:?}", run.failure);
    };
    assert!(*step >= 1, "{err}");
    assert!(status.to_string().contains("not finite"), "{err}");
    let text = err.to_string();
    assert!(text.contains(&format!("control step {step}")) && text.contains("solver status"));
    // The steps before the failure are kept.
    assert_eq!(run.controls.len(), *step);
    assert_eq!(run.states.len(), step + 1);
}
