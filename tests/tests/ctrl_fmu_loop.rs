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
use qimpc_integration::ssp_check::*;
use qimpc_integration::{controller_library, python};

const STEPS: usize = 10;

/// Trains plant `id` online for 4 steps and returns its policy.json.
fn train(dir: &Path, id: &str) -> PathBuf {
    train_online(dir, id, 4).join("policy.json")
}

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
    let (header, rows) = cosim_csv(&ssp, "feedthrough", &stop_text, &h_text, &feed);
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
    let ours = cosim_csv(&ssp, "jacobi", &stop_text, &h_text, &jac);
    assert!(ours.1.len() >= STEPS, "{id}: {} rows", ours.1.len());
    assert_equals_fmpy(
        id,
        &ours,
        &fmpy_simulate_ssp(s(&ssp), &stop_text, &h_text),
        1e-12,
    );
    let (_, ours) = ours;
    // The two schemes differ (fmpy's one-step delay): the comparison above
    // is not of two copies of the same loop.
    let c = col(&header, &format!("plant.{}", names("states")[0]));
    assert!(
        (1..STEPS).any(|k| rows[k][c] != ours[k - 1][c]),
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
