//! Plants exported as Model Exchange (fmu::export::me) from the same
//! `Plant` tables: the tracking plant's ME variants pass fmpy's validation,
//! simulate as fmpy simulates them, and the controller runs and scores on
//! the ME plant as on the CS one.

mod e2e_support;
mod host_support;

use std::path::{Path, PathBuf};

use fmu::desc::Value;
use fmu::host::{Fmu, Interface, SimulateOptions, SimulationResult, Solver};
use host_support::{Entry, write_zip};

// Links the tracking plant (its fmi2* symbols) into this test binary; the
// descriptions come from the same tables the FMU's library was built from.
use tracking::Tracking;

/// The tracking FMU as Model Exchange (and with `both`, CS too) in `dir`,
/// with the experiment TOML beside it.
fn tracking_me(dir: &Path, both: bool) -> PathBuf {
    let path = dir.join("tracking.fmu");
    let xml = fmu::export::model_description_me::<Tracking>(both);
    let so = qimpc_integration::plant_library("tracking");
    write_zip(
        &path,
        &[
            ("modelDescription.xml", Entry::File(xml.as_bytes().to_vec())),
            (
                "binaries/linux64/tracking.so",
                Entry::File(std::fs::read(so).unwrap()),
            ),
        ],
    );
    let toml = qimpc_integration::fmus().join("tracking.toml");
    std::fs::copy(toml, dir.join("tracking.toml")).unwrap();
    path
}

fn values(r: &SimulationResult) -> Vec<Vec<f64>> {
    r.rows
        .iter()
        .map(|(t, v)| {
            let mut row = vec![*t];
            row.extend(v.iter().map(|x| match x {
                Value::Real(x) => *x,
                other => panic!("{other:?}"),
            }));
            row
        })
        .collect()
}

fn fmpy_rows(fmu: &Path, solver: &str, h: f64, rtol: f64, stop: f64) -> Vec<Vec<f64>> {
    let script = r#"
import sys, fmpy
path, solver, h, rtol, stop = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5])
r = fmpy.simulate_fmu(path, fmi_type='ModelExchange', solver=solver, output_interval=h, step_size=h,
                      relative_tolerance=rtol, stop_time=stop)
for row in r:
    print(' '.join(repr(float(v)) for v in row))
"#;
    qimpc_integration::python(
        script,
        &[
            fmu.to_str().unwrap(),
            solver,
            &h.to_string(),
            &rtol.to_string(),
            &stop.to_string(),
        ],
    )
    .lines()
    .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
    .collect()
}

fn worst_relative(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    assert_eq!(a.len(), b.len(), "row counts");
    let mut worst = 0.0f64;
    for (ra, rb) in a.iter().zip(b) {
        assert_eq!(ra.len(), rb.len());
        for (x, y) in ra.iter().zip(rb) {
            worst = worst.max((x - y).abs() / y.abs().max(1.0));
        }
    }
    worst
}

#[test]
fn me_variants_pass_fmpy_validation() {
    for both in [false, true] {
        let dir = tempfile::tempdir().unwrap();
        let fmu = tracking_me(dir.path(), both);
        let out = qimpc_integration::python(
            "import sys\nfrom fmpy.validation import validate_fmu\nprint(len(validate_fmu(sys.argv[1])))\nfor p in validate_fmu(sys.argv[1]): print(p)",
            &[fmu.to_str().unwrap()],
        );
        assert_eq!(out.lines().next(), Some("0"), "both = {both}: {out}");
        let md = Fmu::open(&fmu).unwrap();
        let md = md.description();
        assert_eq!(md.has_co_simulation, both);
        assert!(md.has_model_exchange);
        assert_eq!(md.number_of_continuous_states, 3);
    }
}

#[test]
fn euler_and_bdf_match_fmpy_on_the_me_plant() {
    let dir = tempfile::tempdir().unwrap();
    let path = tracking_me(dir.path(), false);
    let fmu = Fmu::open(&path).unwrap();
    let (h, stop) = (0.05, 2.0);
    let ours = |solver, rtol| {
        values(
            &fmu::host::simulate(
                &fmu,
                &SimulateOptions {
                    stop_time: Some(stop),
                    output_interval: Some(h),
                    relative_tolerance: Some(rtol),
                    solver,
                    ..Default::default()
                },
            )
            .unwrap(),
        )
    };
    let euler = worst_relative(
        &ours(Solver::Euler, 1e-5),
        &fmpy_rows(&path, "Euler", h, 1e-5, stop),
    );
    eprintln!("tracking ME: euler vs fmpy Euler, worst difference {euler:.3e}");
    assert!(euler <= 1e-12, "{euler}");
    let cvode = fmpy_rows(&path, "CVode", h, 1e-10, stop);
    for solver in [Solver::Tsit45, Solver::Bdf, Solver::Esdirk34] {
        let w = worst_relative(&ours(solver, 1e-10), &cvode);
        eprintln!(
            "tracking ME: {} vs fmpy CVode (rtol 1e-10), worst relative difference {w:.3e}",
            solver.name()
        );
        assert!(w <= 1e-6, "{solver:?}: {w}");
    }
}

#[test]
fn an_fmu_with_both_interfaces_defaults_to_cs() {
    let dir = tempfile::tempdir().unwrap();
    let both = Fmu::open(tracking_me(dir.path(), true)).unwrap();
    let cs = Fmu::open(qimpc_integration::fmu_file("tracking")).unwrap();
    let run = |fmu: &std::sync::Arc<Fmu>, interface| {
        values(
            &fmu::host::simulate(
                fmu,
                &SimulateOptions {
                    stop_time: Some(1.0),
                    output_interval: Some(0.1),
                    interface,
                    // Moving, not at rest: the commands away from 0.
                    start_values: vec![
                        ("u1".into(), "0.5".into()),
                        ("u2".into(), "-0.3".into()),
                        ("u3".into(), "0.2".into()),
                    ],
                    ..Default::default()
                },
            )
            .unwrap(),
        )
    };
    // CS by default: the same numbers as the CS-only FMU.
    assert_eq!(run(&both, None), run(&cs, None));
    assert_eq!(run(&both, Some(Interface::CoSimulation)), run(&cs, None));
    // ME on request: integrated by the host, close to the CS Euler steps.
    let me = run(&both, Some(Interface::ModelExchange));
    let w = worst_relative(&me, &run(&cs, None));
    assert!(w > 0.0 && w < 1e-2, "{w}");
}

/// The CS plant integrates with explicit Euler substeps of `dt`; the ME
/// plant under `--solver euler --solver-step dt` takes the same steps, so
/// the closed loop scores the same.
#[test]
fn the_controller_scores_on_the_me_plant_as_on_cs() {
    use e2e_support::{read_summary, run_ok, s};
    let dir = tempfile::tempdir().unwrap();
    let me = tracking_me(dir.path(), false);
    let cs = qimpc_integration::fmu_file("tracking");
    let dt = match Fmu::open(&cs)
        .unwrap()
        .description()
        .variable("dt")
        .unwrap()
        .start
    {
        Some(Value::Real(x)) => x,
        ref other => panic!("{other:?}"),
    };
    let dt = dt.to_string();
    for mode in ["online", "receding"] {
        let mut summaries = vec![];
        for (fmu, extra) in [
            (&cs, vec![]),
            (&me, vec!["--solver", "euler", "--solver-step", dt.as_str()]),
        ] {
            let out = tempfile::tempdir().unwrap();
            let mut args = vec![
                "--fmu",
                s(fmu),
                "--mode",
                mode,
                "--steps",
                "10",
                "--seeds",
                "1",
                "--layers",
                "2",
                "--qubits",
                "3",
                "--out",
                s(out.path()),
            ];
            if mode == "receding" {
                args.extend(["--horizon", "3", "--iterations", "2", "--warmup", "0"]);
            } else {
                args.extend(["--episodes", "2"]);
            }
            args.extend(extra);
            run_ok(&args);
            summaries.push(read_summary(out.path()));
        }
        let j = |v: &serde_json::Value| v["per_seed"][0]["j_cl"].as_f64();
        let (a, b) = (j(&summaries[0]), j(&summaries[1]));
        eprintln!("tracking {mode}: J on CS {a:?}, on ME {b:?}");
        let (a, b) = (a.expect("j_cl in summary.json"), b.unwrap());
        assert!(
            (a - b).abs() <= 1e-9 * a.abs().max(1.0),
            "{mode}: {a} vs {b}"
        );
    }
}

/// `cargo xtask fmus --interface me`'s packaging: all five plants as Model
/// Exchange FMUs, each validated by fmpy and simulated with fmpy's Euler and
/// ours to 1e-12.
#[test]
fn every_plant_exports_model_exchange_that_fmpy_validates_and_simulates() {
    let dir = tempfile::tempdir().unwrap();
    let script = r#"
import sys, fmpy
from fmpy.validation import validate_fmu
path, h, stop = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
problems = validate_fmu(path)
print(len(problems))
for p in problems: print('#', p)
r = fmpy.simulate_fmu(path, solver='Euler', output_interval=h, step_size=h, stop_time=stop)
for row in r:
    print(' '.join(repr(float(v)) for v in row))
"#;
    for id in qimpc_integration::PLANTS {
        let path =
            fmu::pack::package_me(&qimpc_integration::plant_library(id), dir.path()).unwrap();
        let fmu = Fmu::open(&path).unwrap();
        let md = fmu.description();
        assert!(md.has_model_exchange && !md.has_co_simulation, "{id}");
        let h = md.default_experiment.as_ref().unwrap().step_size.unwrap();
        let stop = 20.0 * h;
        let out = qimpc_integration::python(
            script,
            &[path.to_str().unwrap(), &h.to_string(), &stop.to_string()],
        );
        let mut lines = out.lines();
        assert_eq!(lines.next(), Some("0"), "{id}: fmpy validation: {out}");
        let theirs: Vec<Vec<f64>> = lines
            .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
            .collect();
        let ours = values(
            &fmu::host::simulate(
                &fmu,
                &SimulateOptions {
                    stop_time: Some(stop),
                    output_interval: Some(h),
                    solver: Solver::Euler,
                    ..Default::default()
                },
            )
            .unwrap(),
        );
        let w = worst_relative(&ours, &theirs);
        eprintln!(
            "{id} ME: euler vs fmpy Euler over {} rows: {w:.3e}",
            ours.len()
        );
        assert!(w <= 1e-12, "{id}: {w}");
    }
}

/// `qimpc-cosim simulate` on an FMU declaring both interfaces: CS unless
/// `--interface me`.
#[test]
fn simulate_picks_me_on_an_fmu_with_both_only_when_asked() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = tracking_me(dir.path(), true);
    let run = |extra: &[&str]| -> String {
        let csv = dir.path().join("out.csv");
        let mut args = vec![
            "simulate",
            fmu.to_str().unwrap(),
            "--stop-time",
            "1",
            "--step",
            "0.1",
            "--start-values",
            "u1=0.5",
            "--output-file",
            csv.to_str().unwrap(),
        ];
        args.extend(extra);
        let out = std::process::Command::new(e2e_support::cosim())
            .args(&args)
            .output()
            .unwrap();
        assert!(out.status.success(), "{extra:?}: {out:?}");
        std::fs::read_to_string(&csv).unwrap()
    };
    let default = run(&[]);
    assert_eq!(default, run(&["--interface", "cs"]));
    let me = run(&["--interface", "me", "--solver", "bdf"]);
    assert_ne!(default, me);
    assert_eq!(default.lines().count(), me.lines().count());
}
