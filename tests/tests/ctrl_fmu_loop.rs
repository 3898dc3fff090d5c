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
use qimpc_integration::{assert_fmpy_validates, controller_library};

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
    assert_fmpy_validates(&ctrl, id);
    let ssp = loop_archive(d, id, &plant_fmu, &ctrl);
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
    let (worst, _) =
        assert_loop_equals(id, (&header, &rows), &t, &policy, STEPS, 1e-12, "evaluate");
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
    let c = col(
        &header,
        &format!("plant.{}", policy_names(&policy, "states")[0]),
    );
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
