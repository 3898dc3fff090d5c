//! The controller FMU in closed loop, for all five plants: a policy trained
//! for 4 steps is exported (`export-controller --kind policy`), passes
//! `fmpy validate`, is put in a loop with its plant (`export-system`), and
//!
//! - `qimpc-cosim cosim` (default scheme: initial outputs read after
//!   initialisation, the controller's direct feedthrough honoured)
//!   reproduces `evaluate` on the same policy to 1e-12, state by state and
//!   step by step, controls included;
//! - `qimpc-cosim cosim --scheme jacobi` reproduces fmpy's
//!   `fmpy.ssp.simulation.simulate_ssp` on the same archive to 1e-12 in
//!   every connector and time stamp (fmpy runs the archive as it is).

mod e2e_support;

use std::path::{Path, PathBuf};

use e2e_support::*;
use qimpc_integration::{controller_library, python};

const STEPS: usize = 10;

/// Trains plant `id` online for 4 steps and returns its policy.json.
fn train(dir: &Path, id: &str) -> PathBuf {
    let out = dir.join("train");
    let fmu = plant(id);
    run_code(
        &[
            "--fmu",
            s(&fmu),
            "--mode",
            "online",
            "--seeds",
            "1",
            "--steps",
            "4",
            "--out",
            s(&out),
        ],
        0,
    );
    out.join("policy.json")
}

/// A CSV of `cosim` (or of the fmpy script): header and rows of f64.
fn read_csv(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("a header")
        .split(',')
        .map(|h| h.trim_matches('"').to_string())
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("a number")).collect())
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

fn step_size(fmu: &Path) -> f64 {
    let md = fmu::desc::ModelDescription::read(fmu).unwrap();
    md.default_experiment.and_then(|e| e.step_size).unwrap()
}

const FMPY_SSP: &str = r#"
import sys
from fmpy.ssp.simulation import simulate_ssp
r = simulate_ssp(sys.argv[1], stop_time=float(sys.argv[2]), step_size=float(sys.argv[3]))
print(",".join(r.dtype.names))
for row in r:
    print(",".join(repr(float(v)) for v in row))
"#;

fn check_plant(id: &str) {
    let dir = tempdir();
    let d = dir.path();
    let policy = train(d, id);
    let plant_fmu = plant(id);
    let lib = controller_library();
    let ctrl = d.join(format!("{id}_qimpc.fmu"));
    run_ok(&[
        "export-controller",
        "--policy",
        s(&policy),
        "--plant",
        s(&plant_fmu),
        "--library",
        s(&lib),
        "-o",
        s(&ctrl),
    ]);
    let out = python(
        "import sys; sys.argv = ['fmpy', 'validate', sys.argv[1]]; \
         from fmpy.cli import main; main()",
        &[s(&ctrl)],
    );
    assert_eq!(out.trim(), "No problems found.", "{id}: {out}");
    let ssp = d.join(format!("{id}_loop.ssp"));
    run_ok(&[
        "export-system",
        "--plant",
        s(&plant_fmu),
        "--controller",
        s(&ctrl),
        "-o",
        s(&ssp),
    ]);
    let h = step_size(&plant_fmu);
    let stop = STEPS as f64 * h;
    let (h_text, stop_text) = (format!("{h:?}"), format!("{stop:?}"));

    // Default scheme against evaluate.
    let eval = d.join("eval");
    run_code(
        &[
            "evaluate",
            "--policy",
            s(&policy),
            "--fmu",
            s(&plant_fmu),
            "--steps",
            &STEPS.to_string(),
            "--out",
            s(&eval),
        ],
        0,
    );
    let t = Trajectory::read(&eval);
    let feed = d.join("feed.csv");
    run_ok(&[
        "cosim",
        s(&ssp),
        "--stop-time",
        &stop_text,
        "--step-size",
        &h_text,
        "--output-file",
        s(&feed),
    ]);
    let (header, rows) = read_csv(&std::fs::read_to_string(&feed).unwrap());
    assert_eq!(rows.len(), STEPS + 1, "{id}: rows t_0..t_N");
    let pf: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&policy).unwrap()).unwrap();
    let names = |key: &str| -> Vec<String> {
        pf[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap().to_string())
            .collect()
    };
    let mut worst = 0.0f64;
    for (names, steps) in [(names("states"), STEPS + 1), (names("controls"), STEPS)] {
        for name in &names {
            let ours = t.values(name);
            let c = col(&header, &format!("plant.{name}"));
            for k in 0..steps {
                let e = ours[k].unwrap_or_else(|| panic!("{id}: {name} at step {k} missing"));
                let diff = (rows[k][c] - e).abs();
                worst = worst.max(diff);
                assert!(
                    diff <= 1e-12,
                    "{id}: {name} at step {k}: cosim {} evaluate {e}",
                    rows[k][c]
                );
            }
        }
    }
    eprintln!("{id}: cosim (feedthrough) vs evaluate: max |diff| = {worst:e}");

    // Jacobi against fmpy's SSP simulator.
    let jac = d.join("jacobi.csv");
    run_ok(&[
        "cosim",
        s(&ssp),
        "--scheme",
        "jacobi",
        "--stop-time",
        &stop_text,
        "--step-size",
        &h_text,
        "--output-file",
        s(&jac),
    ]);
    let (ours_h, ours) = read_csv(&std::fs::read_to_string(&jac).unwrap());
    let (theirs_h, theirs) = read_csv(&python(FMPY_SSP, &[s(&ssp), &stop_text, &h_text]));
    assert_eq!(ours_h, theirs_h, "{id}: columns");
    assert_eq!(ours.len(), theirs.len(), "{id}: rows");
    assert!(ours.len() >= STEPS, "{id}: {} rows", ours.len());
    let mut worst = 0.0f64;
    for (k, (a, b)) in ours.iter().zip(&theirs).enumerate() {
        for (j, (x, y)) in a.iter().zip(b).enumerate() {
            let diff = (x - y).abs();
            worst = worst.max(diff);
            assert!(
                diff <= 1e-12,
                "{id}: {} at row {k}: ours {x} fmpy {y}",
                ours_h[j]
            );
        }
    }
    eprintln!("{id}: cosim --scheme jacobi vs fmpy simulate_ssp: max |diff| = {worst:e}");
    // The two schemes differ (fmpy's one-step delay): the comparison above
    // is not of two copies of the same loop.
    let (_, feed_rows) = read_csv(&std::fs::read_to_string(&feed).unwrap());
    let c = col(&header, &format!("plant.{}", names("states")[0]));
    assert!(
        (1..STEPS).any(|k| feed_rows[k][c] != ours[k - 1][c]),
        "{id}: the jacobi and feedthrough loops coincide"
    );
}

#[test]
fn room_loop() {
    check_plant("room");
}

#[test]
fn tracking_loop() {
    check_plant("tracking");
}

#[test]
fn vehicle_loop() {
    check_plant("vehicle");
}

#[test]
fn pendulum_loop() {
    check_plant("pendulum");
}

#[test]
fn double_pendulum_loop() {
    check_plant("double_pendulum");
}
