//! Model Exchange in the host: the hand-written C bouncing ball
//! (tests/fixtures/me_fmu) through `fmu::host::simulate` and the
//! [`MeDriver`] co-simulation view, against the closed form and fmpy.

mod host_support;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use fmu::desc::Value;
use fmu::host::{
    CoSimulation, Error, Fmu, InstanceOptions, Interface, MeDriver, SimulateOptions,
    SimulationResult, Solver, SolverOptions, StepOutcome,
};
use host_support::*;

const BALL_XML: &str = include_str!("../fixtures/me_fmu/modelDescription.xml");
const BALL_SO: &str = env!("BOUNCING_BALL_SO");
const BALL_FOREVER_SO: &str = env!("BOUNCING_BALL_FOREVER_SO");

fn package_ball(dir: &Path, so: &str) -> PathBuf {
    let path = dir.join("bouncing_ball.fmu");
    write_zip(
        &path,
        &[
            (
                "modelDescription.xml",
                Entry::File(BALL_XML.as_bytes().to_vec()),
            ),
            (
                "binaries/linux64/bouncing_ball.so",
                Entry::File(std::fs::read(so).unwrap()),
            ),
        ],
    );
    path
}

/// The bounce times of h0 = 1, g = 9.81, e = 0.7 until the ball rests
/// (rebound speed below v_min = 0.1).
fn closed_form_bounces() -> Vec<f64> {
    let (h0, g, e, v_min) = (1.0f64, 9.81f64, 0.7f64, 0.1f64);
    let t1 = (2.0 * h0 / g).sqrt();
    let v1 = g * t1;
    let mut times = vec![t1];
    let mut v = e * v1;
    while v >= v_min {
        let t = times.last().unwrap() + 2.0 * v / g;
        times.push(t);
        v *= e;
    }
    times
}

fn simulate(
    fmu: &Arc<Fmu>,
    solver: Solver,
    interval: f64,
    rtol: f64,
    stop: f64,
) -> SimulationResult {
    fmu::host::simulate(
        fmu,
        &SimulateOptions {
            stop_time: Some(stop),
            output_interval: Some(interval),
            relative_tolerance: Some(rtol),
            output_variables: Some(vec!["h".into(), "v".into(), "bounces".into()]),
            solver,
            ..Default::default()
        },
    )
    .unwrap()
}

fn real(v: &Value) -> f64 {
    match v {
        Value::Real(x) => *x,
        Value::Integer(i) => *i as f64,
        other => panic!("not a number: {other:?}"),
    }
}

/// The exact (h, v) at time t, from the closed form.
fn exact(t: f64) -> (f64, f64) {
    let (h0, g, e) = (1.0f64, 9.81f64, 0.7f64);
    let times = closed_form_bounces();
    if t < times[0] {
        return (h0 - g * t * t / 2.0, -g * t);
    }
    let v1 = g * times[0];
    let mut vk = v1;
    for (k, &tk) in times.iter().enumerate() {
        vk *= e;
        let next = times.get(k + 1).copied().unwrap_or(f64::INFINITY);
        if t < next {
            if k + 1 == times.len() {
                return (0.0, 0.0);
            }
            let s = t - tk;
            return (vk * s - g * s * s / 2.0, vk - g * s);
        }
    }
    (0.0, 0.0)
}

/// (time, h, v, bounces) rows.
fn rows(r: &SimulationResult) -> Vec<[f64; 4]> {
    assert_eq!(r.names, ["h", "v", "bounces"]);
    r.rows
        .iter()
        .map(|(t, v)| [*t, real(&v[0]), real(&v[1]), real(&v[2])])
        .collect()
}

/// The times at which `bounces` steps up (the row before the event).
fn bounce_times(rows: &[[f64; 4]]) -> Vec<f64> {
    rows.windows(2)
        .filter(|w| w[1][3] > w[0][3])
        .map(|w| w[1][0])
        .collect()
}

/// fmpy's `simulate_fmu` on the same archive, rows as ours.
fn fmpy_rows(fmu: &Path, solver: &str, interval: f64, rtol: f64, stop: f64) -> Vec<[f64; 4]> {
    let script = r#"
import sys, fmpy
path, solver, h, rtol, stop = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5])
r = fmpy.simulate_fmu(path, solver=solver, output_interval=h, step_size=h, relative_tolerance=rtol,
                      stop_time=stop, output=['h', 'v', 'bounces'])
for row in r:
    print(repr(float(row[0])), repr(float(row[1])), repr(float(row[2])), int(row[3]))
"#;
    let out = qimpc_integration::python(
        script,
        &[
            fmu.to_str().unwrap(),
            solver,
            &interval.to_string(),
            &rtol.to_string(),
            &stop.to_string(),
        ],
    );
    out.lines()
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2], v[3]]
        })
        .collect()
}

#[test]
fn description_of_an_me_only_fmu() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(package_ball(dir.path(), BALL_SO)).unwrap();
    let md = fmu.description();
    assert!(md.has_model_exchange && !md.has_co_simulation);
    assert_eq!(md.number_of_continuous_states, 2);
    assert_eq!(md.number_of_event_indicators, Some(1));
    assert!(
        md.model_exchange
            .as_ref()
            .unwrap()
            .needs_completed_integrator_step
    );
    assert_eq!(
        Interface::choose(md, None).unwrap(),
        Interface::ModelExchange
    );
    let err = fmu.instantiate("cs").unwrap_err().to_string();
    assert!(err.contains("no <CoSimulation>"), "{err}");
    let err = Interface::choose(md, Some(Interface::CoSimulation))
        .unwrap_err()
        .to_string();
    assert!(err.contains("--interface me"), "{err}");
}

#[test]
fn a_cs_only_fmu_refuses_model_exchange() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(foreign_fmu(dir.path())).unwrap();
    let err = fmu::host::simulate(
        &fmu,
        &SimulateOptions {
            interface: Some(Interface::ModelExchange),
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("no <ModelExchange> element"), "{err}");
}

#[test]
fn bounce_times_match_the_closed_form() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(package_ball(dir.path(), BALL_SO)).unwrap();
    let expected = closed_form_bounces();
    assert!(expected.len() >= 8, "{expected:?}");
    for solver in [Solver::Tsit45, Solver::Bdf, Solver::Esdirk34] {
        let r = rows(&simulate(&fmu, solver, 0.01, 1e-8, 3.0));
        let got = bounce_times(&r);
        assert_eq!(got.len(), expected.len(), "{solver:?}: {got:?}");
        let worst = got
            .iter()
            .zip(&expected)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{}: {} bounces, worst bounce time error {worst:.3e} s",
            solver.name(),
            got.len()
        );
        assert!(worst < 1e-6, "{solver:?}: {got:?} vs {expected:?}");
    }
}

#[test]
fn euler_matches_fmpy_euler_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let path = package_ball(dir.path(), BALL_SO);
    let fmu = Fmu::open(&path).unwrap();
    let ours = rows(&simulate(&fmu, Solver::Euler, 0.01, 1e-5, 3.0));
    let theirs = fmpy_rows(&path, "Euler", 0.01, 1e-5, 3.0);
    assert_eq!(ours.len(), theirs.len(), "row counts");
    let mut worst = 0.0f64;
    for (a, b) in ours.iter().zip(&theirs) {
        for k in 0..4 {
            worst = worst.max((a[k] - b[k]).abs() / b[k].abs().max(1.0));
        }
    }
    eprintln!(
        "euler vs fmpy Euler: {} rows, worst difference {worst:.3e}",
        ours.len()
    );
    assert!(worst <= 1e-12, "worst {worst}");
    assert!(bounce_times(&ours).len() >= 5);
}

/// At matching tolerances. At rtol 1e-8 CVode is 7.6e-6 off the closed
/// form on this ball (our three solvers below 1e-7), so the comparison runs
/// at 1e-10, where both sides are within 1e-7 of it.
#[test]
fn error_controlled_solvers_match_fmpy_cvode() {
    let dir = tempfile::tempdir().unwrap();
    let path = package_ball(dir.path(), BALL_SO);
    let fmu = Fmu::open(&path).unwrap();
    let (h, rtol, stop) = (0.01, 1e-10, 3.0);
    let theirs = fmpy_rows(&path, "CVode", h, rtol, stop);
    // Output points: the first row at each t_k = k h.
    let at_points = |rows: &[[f64; 4]]| -> Vec<[f64; 4]> {
        let mut out: Vec<[f64; 4]> = vec![];
        for r in rows {
            let k = (r[0] / h).round();
            if (r[0] - k * h).abs() < 1e-9 && out.last().is_none_or(|l| l[0] != r[0]) {
                out.push(*r);
            }
        }
        out
    };
    let theirs = at_points(&theirs);
    assert_eq!(theirs.len(), 301);
    for solver in [Solver::Tsit45, Solver::Bdf, Solver::Esdirk34] {
        let ours = at_points(&rows(&simulate(&fmu, solver, h, rtol, stop)));
        assert_eq!(ours.len(), theirs.len(), "{solver:?}");
        let mut worst = 0.0f64;
        let (mut err_ours, mut err_theirs) = (0.0f64, 0.0f64);
        for (a, b) in ours.iter().zip(&theirs) {
            let (h_exact, v_exact) = exact(a[0]);
            err_ours = err_ours.max((a[1] - h_exact).abs().max((a[2] - v_exact).abs()));
            err_theirs = err_theirs.max((b[1] - h_exact).abs().max((b[2] - v_exact).abs()));
            assert_eq!(a[0], b[0]);
            assert_eq!(a[3], b[3], "{solver:?}: bounce count at t = {}", a[0]);
            for k in 1..3 {
                // Relative, with the states' nominal (1) as the floor.
                worst = worst.max((a[k] - b[k]).abs() / b[k].abs().max(1.0));
            }
        }
        eprintln!(
            "{} vs fmpy CVode (rtol {rtol}): worst relative difference {worst:.3e} at {} output points; worst error against the closed form: ours {err_ours:.3e}, CVode {err_theirs:.3e}",
            solver.name(),
            ours.len()
        );
        assert!(worst <= 1e-6, "{solver:?}: {worst}");
    }
}

fn ball_driver(fmu: &Arc<Fmu>, solver: Solver) -> MeDriver<fmu::host::MeInstance> {
    let me = fmu
        .instantiate_me("ball", &InstanceOptions::default())
        .unwrap();
    let mut d = MeDriver::new(
        me,
        SolverOptions {
            solver,
            relative_tolerance: Some(1e-8),
            fixed_step: Some(1e-3),
        },
    )
    .unwrap();
    d.setup_experiment(None, 0.0, None).unwrap();
    d.enter_initialization_mode().unwrap();
    d.exit_initialization_mode().unwrap();
    d
}

#[test]
fn the_driver_steps_through_bounces_and_restores_states() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(package_ball(dir.path(), BALL_SO)).unwrap();
    let hv = fmu.real_refs(&["h", "v"]).unwrap();
    let bounces = fmu.integer_refs(&["bounces"]).unwrap();
    for solver in [Solver::Euler, Solver::Tsit45, Solver::Bdf] {
        let mut d = ball_driver(&fmu, solver);
        let run = |d: &mut MeDriver<_>, from: usize, n: usize| -> Vec<f64> {
            let mut out = vec![];
            for k in from..from + n {
                assert_eq!(d.do_step(k as f64 * 0.1, 0.1).unwrap(), StepOutcome::Done);
                let mut x = [0.0; 2];
                d.get_real(&hv, &mut x).unwrap();
                out.extend(x);
            }
            out
        };
        run(&mut d, 0, 4);
        let saved = d.get_state().unwrap();
        let bytes = d.serialize_state(&saved).unwrap();
        let first = run(&mut d, 4, 8);
        let mut n = [0];
        d.get_integer(&bounces, &mut n).unwrap();
        assert!(n[0] >= 2, "{solver:?}: {} bounces by t = 1.2", n[0]);
        d.set_state(&saved).unwrap();
        assert_eq!(run(&mut d, 4, 8), first, "{solver:?}: after set_state");
        let back = d.deserialize_state(&bytes).unwrap();
        d.set_state(&back).unwrap();
        assert_eq!(run(&mut d, 4, 8), first, "{solver:?}: after deserialize");
        // A step that does not start at the driver's time is refused.
        let err = d.do_step(0.0, 0.1).unwrap_err().to_string();
        assert!(err.contains("the model is at t = 1.2"), "{err}");
    }
}

#[test]
fn an_event_loop_that_never_settles_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(package_ball(dir.path(), BALL_FOREVER_SO)).unwrap();
    // Already the initial event iteration never ends.
    let err = fmu::host::simulate(&fmu, &SimulateOptions::default()).unwrap_err();
    assert!(matches!(err, Error::Events { .. }), "{err:?}");
    let text = err.to_string();
    assert!(
        text.contains("at t = 0") && text.contains("did not settle") && text.contains("1000"),
        "{text}"
    );
    let me = fmu
        .instantiate_me("ball", &InstanceOptions::default())
        .unwrap();
    let mut d = MeDriver::new(me, SolverOptions::default()).unwrap();
    d.setup_experiment(None, 0.0, None).unwrap();
    d.enter_initialization_mode().unwrap();
    let err = d.exit_initialization_mode().unwrap_err().to_string();
    assert!(err.contains("did not settle"), "{err}");
}
