//! The classical NMPC on the plant FMUs (issue 6): the plant is one FMU
//! instance and the prediction model a second one (saved and restored
//! around every rollout, sensitivities by finite differences through
//! `set_state`), with the same CasADi + IPOPT references and the same 1%
//! tolerance as `controller/tests/classical_reference.rs`.

use fmu::host::Fmu;
use qimpc::classical::{Nmpc, NmpcSettings, closed_loop, experiments::Experiment};
use qimpc::fmu_model::{FmuModel, FmuModelOptions};
use qimpc_integration::fmu_file;

/// Relative tolerance on J_cl against the reference.
const TOL: f64 = 0.01;

fn fmu_model(fmu: &std::sync::Arc<Fmu>, e: &Experiment) -> FmuModel {
    FmuModel::new(fmu, e.states, e.controls, FmuModelOptions::default())
        .unwrap_or_else(|err| panic!("{}: {err}", e.id))
}

/// J_cl of the classical mode at horizon N on the FMU of `id`, checking
/// that the run completed and that the FMU declares the bounds we use.
fn j_cl_on_fmu(id: &str, horizon: usize) -> f64 {
    let e = Experiment::get(id).unwrap();
    let fmu = Fmu::open(fmu_file(id)).unwrap_or_else(|err| panic!("{id}: {err}"));
    let (mut plant, mut model) = (fmu_model(&fmu, &e), fmu_model(&fmu, &e));
    let bounds: Vec<(f64, f64)> = e
        .u_min
        .iter()
        .copied()
        .zip(e.u_max.iter().copied())
        .collect();
    assert_eq!(
        plant.control_bounds(),
        bounds,
        "{id}: the FMU's input min/max"
    );
    assert!((plant.step_size() - e.dt).abs() < 1e-12, "{id}: stepSize");
    let settings = NmpcSettings {
        horizon,
        ..NmpcSettings::default()
    };
    let mut nmpc = Nmpc::new(settings, e.cost.clone(), &e.u_min, &e.u_max).unwrap();
    let run = closed_loop(&mut nmpc, &mut plant, &mut model, e.steps);
    assert!(run.failure.is_none(), "{id}: {:?}", run.failure);
    assert_eq!(run.controls.len(), e.steps, "{id}");
    for u in &run.controls {
        for (j, v) in u.iter().enumerate() {
            assert!(
                e.u_min[j] <= *v && *v <= e.u_max[j],
                "{id}: control {j} = {v}"
            );
        }
    }
    // The FMU's trajectory follows the explicit-Euler map of plants.md.
    for (k, u) in run.controls.iter().enumerate() {
        let want = (e.f)(&run.states[k], u);
        for (a, b) in run.states[k + 1].iter().zip(&want) {
            assert!(
                (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                "{id} step {k}: {a} vs {b}"
            );
        }
    }
    run.cost
}

fn check(id: &str, horizon: usize, want: f64) {
    let got = j_cl_on_fmu(id, horizon);
    let rel = (got - want) / want;
    eprintln!(
        "{id} N = {horizon}: J_cl {got:.6} vs {want} ({:+.4}%)",
        100.0 * rel
    );
    assert!(
        rel.abs() <= TOL,
        "{id} N = {horizon}: J_cl {got} vs reference {want}"
    );
}

#[test]
fn room_fmu_within_one_percent_of_casadi() {
    check("room", 20, 16.5973);
}

#[test]
fn double_pendulum_fmu_within_one_percent_of_casadi() {
    check("double_pendulum", 20, 14.5715);
}

#[test]
fn vehicle_fmu_within_one_percent_of_casadi_at_n10() {
    check("vehicle", 10, 2.33180);
}

#[test]
fn pendulum_fmu_within_one_percent_of_casadi_at_n10() {
    check("pendulum", 10, 128.322);
}

#[test]
fn tracking_fmu_within_one_percent_of_casadi() {
    check("tracking", 20, 2.63008);
}
