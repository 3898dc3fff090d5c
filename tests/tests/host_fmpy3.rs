//! FMI 3.0 against fmpy: `fmu::host::simulate` (what `qimpc-cosim
//! simulate` runs) and fmpy's `simulate_fmu` on the same FMI 3.0 FMU give
//! the same table to 1e-12 (the C fixture with arrays and an early return,
//! and the five plants exported as FMI 3.0 with an input table); `info`
//! lists what `fmpy info` lists; and the FMI 3.0 plants step exactly as
//! their FMI 2.0 twins (the same library).

mod e2e_support;
mod host_support;

use std::path::{Path, PathBuf};
use std::process::Command;

use fmu::desc::{Causality, ModelDescription};
use fmu::host::{Fmu, SimulateOptions};
use host_support::{Entry, write_zip};
use qimpc_integration::{PLANTS, assert_fmpy_validates, fmpy_python, fmu_file, fmus3, python};

const SO: &str = env!("ARRAY_TANK3_SO");
const XML: &str = include_str!("../fixtures/fmi3_cs/modelDescription.xml");

fn fixture(dir: &Path) -> PathBuf {
    let path = dir.join("array_tank3.fmu");
    write_zip(
        &path,
        &[
            ("modelDescription.xml", Entry::File(XML.as_bytes().to_vec())),
            (
                "binaries/x86_64-linux/array_tank3.so",
                Entry::File(std::fs::read(SO).unwrap()),
            ),
        ],
    );
    path
}

const FMPY_SCRIPT: &str = r#"
import sys, json
from fmpy import simulate_fmu, read_csv, write_csv
fmu, inp, out, step, stop, starts, outputs, early = sys.argv[1:9]
signals = read_csv(inp) if inp != '-' else None
r = simulate_fmu(fmu, stop_time=float(stop), output_interval=float(step), input=signals,
                 start_values=json.loads(starts), early_return_allowed=early == '1',
                 output=json.loads(outputs))
write_csv(out, r)
"#;

/// Reads a result CSV into (header, rows); an fmpy array cell ("1 2 3")
/// becomes the columns `x[1]`, `x[2]`, ... as the host writes them.
fn read_table(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let names: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|s| s.trim_matches('"').to_string())
        .collect();
    let mut header = None;
    let mut rows = vec![];
    for l in lines {
        let mut row = vec![];
        let mut h = vec![];
        for (name, cell) in names.iter().zip(l.split(',')) {
            let items: Vec<&str> = cell.split(' ').collect();
            for (i, item) in items.iter().enumerate() {
                row.push(match *item {
                    "True" => 1.0,
                    "False" => 0.0,
                    f => f.parse().unwrap(),
                });
                h.push(if items.len() > 1 {
                    format!("{name}[{}]", i + 1)
                } else {
                    name.clone()
                });
            }
        }
        header.get_or_insert(h);
        rows.push(row);
    }
    (header.unwrap_or_default(), rows)
}

/// Simulates with the host and with fmpy (both allowing early return when
/// `early`); asserts equal tables and returns the largest difference.
fn compare(
    fmu_path: &Path,
    input: Option<&Path>,
    step: f64,
    stop: f64,
    starts: &[(&str, &str)],
    outputs: &[&str],
    early: bool,
) -> f64 {
    let dir = tempfile::tempdir().unwrap();
    let ours = dir.path().join("ours.csv");
    let theirs = dir.path().join("fmpy.csv");
    let fmu = Fmu::open(fmu_path).unwrap();
    let options = SimulateOptions {
        stop_time: Some(stop),
        output_interval: Some(step),
        start_values: starts
            .iter()
            .map(|(n, v)| (n.to_string(), v.to_string()))
            .collect(),
        input: input.map(|p| fmu::host::read_csv(p).unwrap()),
        output_variables: (!outputs.is_empty())
            .then(|| outputs.iter().map(|s| s.to_string()).collect()),
        early_return: early,
        ..Default::default()
    };
    let result = fmu::host::simulate(&fmu, &options).unwrap();
    fmu::host::write_csv(std::fs::File::create(&ours).unwrap(), &result).unwrap();

    let json: Vec<String> = starts
        .iter()
        .map(|(n, v)| format!("\"{n}\": {v}"))
        .collect();
    let outs: Vec<String> = outputs.iter().map(|o| format!("\"{o}\"")).collect();
    let out = Command::new(fmpy_python())
        .args(["-c", FMPY_SCRIPT])
        .arg(fmu_path)
        .arg(input.map_or(PathBuf::from("-"), Path::to_path_buf))
        .arg(&theirs)
        .arg(step.to_string())
        .arg(stop.to_string())
        .arg(format!("{{{}}}", json.join(", ")))
        .arg(if outputs.is_empty() {
            "null".to_string()
        } else {
            format!("[{}]", outs.join(", "))
        })
        .arg(if early { "1" } else { "0" })
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "fmpy failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (h1, r1) = read_table(&ours);
    let (h2, r2) = read_table(&theirs);
    assert_eq!(h1, h2, "{}: columns", fmu_path.display());
    assert_eq!(r1.len(), r2.len(), "{}: rows", fmu_path.display());
    assert!(r1.len() > 10);
    let mut worst: f64 = 0.0;
    for (i, (a, b)) in r1.iter().zip(&r2).enumerate() {
        assert_eq!(a.len(), b.len());
        for (j, (x, y)) in a.iter().zip(b).enumerate() {
            let d = (x - y).abs();
            assert!(
                d <= 1e-12 * y.abs().max(1.0),
                "{}: row {i} column {}: {x} vs fmpy {y}",
                fmu_path.display(),
                h1[j]
            );
            worst = worst.max(d);
        }
    }
    worst
}

#[test]
fn the_array_fixture_matches_fmpy_with_its_early_return() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = fixture(dir.path());
    let outputs = ["x", "y", "u", "events", "steps", "above"];
    for early in [true, false] {
        let d = compare(&fmu, None, 0.1, 2.0, &[], &outputs, early);
        eprintln!("array_tank3 (default start, early return {early}): max |host - fmpy| = {d:e}");
    }
    // Asked for, the early return shows as a row off the grid, in both;
    // by default (fmpy's) there is none.
    let times = |early_return| -> Vec<f64> {
        let result = fmu::host::simulate(
            &Fmu::open(&fmu).unwrap(),
            &SimulateOptions {
                stop_time: Some(2.0),
                output_interval: Some(0.1),
                early_return,
                ..Default::default()
            },
        )
        .unwrap();
        result.rows.iter().map(|r| r.0).collect()
    };
    let early = times(true);
    assert!(early.iter().any(|&t| (t - 0.58).abs() < 1e-12), "{early:?}");
    assert_eq!(
        early.len(),
        22,
        "t = 0, 0.1, ..., 2 and the early return at 0.58"
    );
    let grid = times(false);
    assert_eq!(grid.len(), 21, "t = 0, 0.1, ..., 2 only: {grid:?}");
    assert!(
        grid.iter()
            .all(|&t| (t * 10.0 - (t * 10.0).round()).abs() < 1e-9)
    );
    // Arrays set from start values.
    let d = compare(
        &fmu,
        None,
        0.05,
        1.5,
        &[("x_start", "[0.5, 1.0, 1.5]"), ("level", "0.9")],
        &outputs,
        true,
    );
    eprintln!("array_tank3 (x_start, level): max |host - fmpy| = {d:e}");
    // An input table column for an array input is refused by name.
    let e = fmu::host::simulate(
        &Fmu::open(&fmu).unwrap(),
        &SimulateOptions {
            input: Some(fmu::host::InputTable {
                names: vec!["u".into()],
                time: vec![0.0, 1.0],
                columns: vec![vec![1.0, 2.0]],
            }),
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("\"u\" is an FMI 3.0 array of 2 values"), "{e}");
}

#[test]
fn the_fmi3_plants_match_fmpy_and_their_fmi2_twins() {
    let dir = tempfile::tempdir().unwrap();
    for id in PLANTS {
        let fmi3 = fmus3().join(format!("{id}.fmu"));
        let md = ModelDescription::read(&fmi3).unwrap();
        assert!(md.is_fmi3(), "{id}");
        let de = md.default_experiment.clone().unwrap();
        let (stop, step) = (de.stop_time.unwrap(), de.step_size.unwrap());
        // An input table sweeping every input inside [min, max], one event.
        let inputs: Vec<_> = md.variables_with(Causality::Input).collect();
        let mut text = String::from("\"time\"");
        for v in &inputs {
            text.push_str(&format!(",\"{}\"", v.name));
        }
        text.push('\n');
        let n = 7;
        let mut times: Vec<f64> = (0..=n).map(|i| stop * i as f64 / n as f64).collect();
        times.insert(4, times[3]);
        for (r, t) in times.iter().enumerate() {
            text.push_str(&format!("{t:?}"));
            for (j, v) in inputs.iter().enumerate() {
                let (lo, hi) = (v.min.unwrap_or(-1.0), v.max.unwrap_or(1.0));
                let s = 0.5 + 0.45 * ((r * 7 + j * 3) as f64 * 0.9).sin();
                text.push_str(&format!(",{:?}", lo + (hi - lo) * s));
            }
            text.push('\n');
        }
        let csv = dir.path().join(format!("{id}-in.csv"));
        std::fs::write(&csv, text).unwrap();
        let d = compare(&fmi3, Some(&csv), step, stop, &[], &[], false);
        eprintln!("{id} FMI 3.0: max |host - fmpy| = {d:e}");

        // The FMI 2.0 FMU of the same library: the same numbers, exactly.
        let run = |path: &Path| {
            fmu::host::simulate(
                &Fmu::open(path).unwrap(),
                &SimulateOptions {
                    input: Some(fmu::host::read_csv(&csv).unwrap()),
                    ..Default::default()
                },
            )
            .unwrap()
        };
        let (a, b) = (run(&fmi3), run(&fmu_file(id)));
        assert_eq!(a.names, b.names, "{id}");
        assert_eq!(a.rows, b.rows, "{id}: FMI 3.0 and FMI 2.0 differ");
    }
}

#[test]
fn fmpy_validates_the_fmi3_plants_and_the_fixture() {
    let dir = tempfile::tempdir().unwrap();
    let mut fmus: Vec<PathBuf> = PLANTS
        .iter()
        .map(|id| fmus3().join(format!("{id}.fmu")))
        .collect();
    fmus.push(fixture(dir.path()));
    for fmu in fmus {
        assert_fmpy_validates(&fmu, &fmu.display().to_string());
    }
}

/// The variable rows of `fmpy info` / `qimpc-cosim info`: (name, causality, start).
fn variable_rows(text: &str, with_types: bool) -> Vec<(String, String, String)> {
    let mut rows = vec![];
    let mut inside = false;
    for line in text.lines() {
        if line.trim_start().starts_with("Name ") {
            inside = true;
            continue;
        }
        if !inside || line.trim().is_empty() {
            if inside && !rows.is_empty() {
                break;
            }
            continue;
        }
        let w: Vec<&str> = line.split_whitespace().collect();
        let name = w[0].split('[').next().unwrap().to_string();
        let start_at = if with_types { 3 } else { 2 };
        // fmpy and qimpc both print the start value after the causality
        // (qimpc a type first); a missing start leaves the unit there.
        let start = w
            .get(start_at)
            .filter(|s| s.parse::<f64>().is_ok())
            .map(|s| s.to_string())
            .unwrap_or_default();
        rows.push((name, w[1].to_string(), start));
    }
    rows
}

#[test]
fn info_lists_what_fmpy_info_lists() {
    let dir = tempfile::tempdir().unwrap();
    let mut fmus = vec![fixture(dir.path())];
    fmus.extend(PLANTS.iter().map(|id| fmus3().join(format!("{id}.fmu"))));
    for fmu in fmus {
        let theirs = python(
            "import sys; sys.argv = ['fmpy', 'info', sys.argv[1]]; \
             from fmpy.cli import main; main()",
            &[fmu.to_str().unwrap()],
        );
        let out = Command::new(e2e_support::cosim())
            .arg("info")
            .arg(&fmu)
            .output()
            .unwrap();
        assert!(out.status.success(), "{out:?}");
        let ours = String::from_utf8(out.stdout).unwrap();
        for key in [
            "FMI Version",
            "Model Name",
            "Continuous States",
            "Variables",
        ] {
            let field = |text: &str| {
                text.lines()
                    .find(|l| l.trim_start().starts_with(key))
                    .map(|l| l.trim_start()[key.len()..].trim().to_string())
            };
            assert_eq!(field(&ours), field(&theirs), "{}: {key}", fmu.display());
        }
        // fmpy lists inputs and outputs; qimpc parameters too.
        let mine: Vec<_> = variable_rows(&ours, true)
            .into_iter()
            .filter(|r| r.1 == "input" || r.1 == "output")
            .collect();
        let fmpy: Vec<_> = variable_rows(&theirs, false);
        assert_eq!(
            mine.iter().map(|r| (&r.0, &r.1)).collect::<Vec<_>>(),
            fmpy.iter().map(|r| (&r.0, &r.1)).collect::<Vec<_>>(),
            "{}",
            fmu.display()
        );
        assert!(ours.contains("Early Return"), "{ours}");
    }
}

/// The fixture through Model Exchange (the host's MeDriver on the FMI 3.0
/// ME calls), fmpy's `ModelExchange` run with the same solver: x[1..3],
/// events and above at every output point, the state event at x[1] = 1.5
/// included.
fn me_rows(fmu: &Path, solver: &str, h: f64, rtol: f64) -> Vec<Vec<f64>> {
    let script = r#"
import sys, fmpy
path, solver, h, rtol = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
r = fmpy.simulate_fmu(path, fmi_type='ModelExchange', solver=solver, output_interval=h, step_size=h,
                      relative_tolerance=rtol, stop_time=2.0, output=['x', 'events', 'above'])
for row in r:
    print(repr(float(row[0])), ' '.join(repr(float(v)) for v in row[1]), int(row[2]), int(row[3]))
"#;
    python(
        script,
        &[
            fmu.to_str().unwrap(),
            solver,
            &h.to_string(),
            &rtol.to_string(),
        ],
    )
    .lines()
    .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
    .collect()
}

#[test]
fn the_fixture_through_model_exchange_matches_fmpy() {
    use fmu::desc::Value;
    use fmu::host::{Interface, Solver};
    let dir = tempfile::tempdir().unwrap();
    let path = fixture(dir.path());
    let fmu = Fmu::open(&path).unwrap();
    for (solver, ours_solver, rtol, tol) in [
        ("Euler", Solver::Euler, 1e-5, 1e-12),
        ("CVode", Solver::Bdf, 1e-10, 1e-6),
    ] {
        let result = fmu::host::simulate(
            &fmu,
            &SimulateOptions {
                stop_time: Some(2.0),
                output_interval: Some(0.01),
                relative_tolerance: Some(rtol),
                output_variables: Some(vec!["x".into(), "events".into(), "above".into()]),
                interface: Some(Interface::ModelExchange),
                solver: ours_solver,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(result.names, ["x[1]", "x[2]", "x[3]", "events", "above"]);
        let ours: Vec<Vec<f64>> = result
            .rows
            .iter()
            .map(|(t, vals)| {
                let mut row = vec![*t];
                row.extend(vals.iter().map(|v| match v {
                    Value::Real(x) => *x,
                    Value::Integer(i) => *i as f64,
                    Value::Boolean(b) => *b as i32 as f64,
                    other => panic!("{other:?}"),
                }));
                row
            })
            .collect();
        let theirs = me_rows(&path, solver, 0.01, rtol);
        assert_eq!(ours.len(), theirs.len(), "{solver}: rows");
        let mut worst: f64 = 0.0;
        for (i, (a, b)) in ours.iter().zip(&theirs).enumerate() {
            // Euler: every value of every row. The error-controlled solvers:
            // the states at the output points (the issue's 1e-6 relative),
            // not the order of the rows either side of the state event.
            let on_grid = ((a[0] / 0.01).round() * 0.01 - a[0]).abs() < 1e-9;
            let columns = if solver == "Euler" { a.len() } else { 4 };
            if solver != "Euler" && !on_grid {
                continue;
            }
            for (j, (x, y)) in a.iter().zip(b).enumerate().take(columns) {
                let d = (x - y).abs() / y.abs().max(1.0);
                assert!(d <= tol, "{solver}: row {i} column {j}: {x} vs fmpy {y}");
                worst = worst.max(d);
            }
        }
        let events = ours.last().unwrap()[4];
        assert_eq!(events, 1.0, "{solver}: one crossing of the level");
        eprintln!(
            "array_tank3 ME {solver}: {} rows, worst relative difference to fmpy {worst:.2e}",
            ours.len()
        );
    }
}
