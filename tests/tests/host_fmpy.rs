//! `fmu::host::simulate` (what `qimpc-cosim simulate` runs) against fmpy's
//! `simulate_fmu` on the same FMU with the same input table: every recorded
//! value equal to 1e-12. On the foreign C FMU and on the five plant FMUs.

mod host_support;

use std::path::{Path, PathBuf};
use std::process::Command;

use fmu::desc::Causality;
use fmu::host::{Fmu, SimulateOptions};
use host_support::*;
use qimpc_integration::{PLANTS, fmpy_python, fmu_file};

const FMPY_SCRIPT: &str = r#"
import sys, json
from fmpy import simulate_fmu, read_csv, write_csv
fmu, inp, out, step, stop, starts = sys.argv[1:7]
signals = read_csv(inp) if inp != '-' else None
r = simulate_fmu(fmu, stop_time=float(stop), output_interval=float(step), input=signals,
                 start_values=json.loads(starts))
write_csv(out, r)
"#;

/// Reads a result CSV into (header, rows).
fn read_table(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(|s| s.trim_matches('"').to_string())
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|f| match f {
                    "True" => 1.0,
                    "False" => 0.0,
                    f => f.parse().unwrap(),
                })
                .collect()
        })
        .collect();
    (header, rows)
}

/// Simulates with the host and with fmpy; asserts equal tables.
fn compare(fmu_path: &Path, input: Option<&Path>, step: f64, stop: f64, starts: &[(&str, &str)]) {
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
        ..Default::default()
    };
    let result = fmu::host::simulate(&fmu, &options).unwrap();
    fmu::host::write_csv(std::fs::File::create(&ours).unwrap(), &result).unwrap();

    let json: Vec<String> = starts
        .iter()
        .map(|(n, v)| format!("\"{n}\": {v}"))
        .collect();
    let out = Command::new(fmpy_python())
        .args(["-c", FMPY_SCRIPT])
        .arg(fmu_path)
        .arg(input.map_or(PathBuf::from("-"), Path::to_path_buf))
        .arg(&theirs)
        .arg(step.to_string())
        .arg(stop.to_string())
        .arg(format!("{{{}}}", json.join(", ")))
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
    for (i, (a, b)) in r1.iter().zip(&r2).enumerate() {
        for (j, (x, y)) in a.iter().zip(b).enumerate() {
            assert!(
                (x - y).abs() <= 1e-12 * y.abs().max(1.0),
                "{}: row {i} column {}: {x} vs fmpy {y}",
                fmu_path.display(),
                h1[j]
            );
        }
    }
}

#[test]
fn foreign_fmu_matches_fmpy_with_events_and_discrete_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = foreign_fmu(dir.path());
    let csv = dir.path().join("in.csv");
    // A ramp, an event (repeated stamp), a discrete Boolean input and a
    // tunable parameter in the table.
    std::fs::write(
        &csv,
        "\"time\",\"u\",\"enabled\",\"gain\"\n0,0,1,2\n0.25,1,1,2\n0.25,2,1,2\n0.55,-1,0,3\n1.0,0.5,1,3\n",
    )
    .unwrap();
    compare(&fmu, Some(&csv), 0.1, 1.2, &[("k", "0.25")]);
    compare(&fmu, None, 0.05, 2.0, &[("x_start", "3.5")]);
}

/// The five plant FMUs (built once per test binary by the plants' helper).
fn plant_fmus() -> Vec<PathBuf> {
    PLANTS.iter().map(|id| fmu_file(id)).collect()
}

/// An input table over the default experiment: every Real input swept
/// inside [min, max], with one event.
fn plant_inputs(fmu: &Path, dir: &Path) -> (PathBuf, f64, f64) {
    let md = fmu::desc::ModelDescription::read(fmu).unwrap();
    let de = md.default_experiment.clone().unwrap();
    let (stop, step) = (de.stop_time.unwrap(), de.step_size.unwrap());
    let inputs: Vec<_> = md.variables_with(Causality::Input).collect();
    assert!(!inputs.is_empty());
    let mut text = String::from("\"time\"");
    for v in &inputs {
        text.push_str(&format!(",\"{}\"", v.name));
    }
    text.push('\n');
    let n = 7;
    let mut times: Vec<f64> = (0..=n).map(|i| stop * i as f64 / n as f64).collect();
    times.insert(4, times[3]); // an event at times[3]
    for (r, t) in times.iter().enumerate() {
        text.push_str(&format!("{t:?}"));
        for (j, v) in inputs.iter().enumerate() {
            let (lo, hi) = (v.min.unwrap_or(-1.0), v.max.unwrap_or(1.0));
            let s = 0.5 + 0.45 * ((r * 7 + j * 3) as f64 * 0.9).sin();
            text.push_str(&format!(",{:?}", lo + (hi - lo) * s));
        }
        text.push('\n');
    }
    let path = dir.join(format!("{}-in.csv", md.co_simulation.model_identifier));
    std::fs::write(&path, text).unwrap();
    (path, step, stop)
}

#[test]
fn the_five_plants_match_fmpy() {
    let fmus = plant_fmus();
    assert_eq!(fmus.len(), 5);
    let dir = tempfile::tempdir().unwrap();
    for fmu in &fmus {
        let (csv, step, stop) = plant_inputs(fmu, dir.path());
        compare(fmu, Some(&csv), step, stop, &[]);
    }
    // Start values and the RK4 method go through both the same way.
    let pendulum = fmus.iter().find(|p| p.ends_with("pendulum.fmu")).unwrap();
    let (csv, step, stop) = plant_inputs(pendulum, dir.path());
    compare(
        pendulum,
        Some(&csv),
        step,
        stop,
        &[("method", "1"), ("theta_start", "0.5"), ("b", "0.1")],
    );
}

#[test]
fn the_plants_drive_an_fmu_model() {
    use qimpc::fmu_model::{FmuModel, FmuModelOptions};
    use qimpc::model::Model;
    let fmu = Fmu::open(fmu_file("room")).unwrap();
    let mut m = FmuModel::new(
        &fmu,
        &["T1", "T2", "T3"],
        &["P1", "P2", "P3"],
        FmuModelOptions::default(),
    )
    .unwrap();
    assert_eq!(m.control_bounds(), [(0.0, 10.0); 3]);
    assert_eq!(m.state().unwrap(), [18.0, 20.0, 23.0]);
    let snap = m.save().unwrap();
    // Euler with dt = h = 0.1: T + 0.1 ((15 - T)/0.5 + P + 8).
    let x = m.step(&[6.0, 6.0, 6.0]).unwrap();
    for (xi, t0) in x.iter().zip([18.0, 20.0, 23.0]) {
        let expected: f64 = t0 + 0.1 * ((15.0 - t0) / 0.5 + 6.0 + 8.0);
        assert!((xi - expected).abs() < 1e-12, "{xi} vs {expected}");
    }
    m.restore(&snap).unwrap();
    assert_eq!(m.state().unwrap(), [18.0, 20.0, 23.0]);
    m.set_state(&[22.0, 22.0, 22.0]).unwrap();
    let x = m.step(&[6.0, 6.0, 6.0]).unwrap();
    for xi in x {
        assert!((xi - 22.0).abs() < 1e-12, "P = 6 W holds 22 degC: {xi}");
    }
}
