//! The classical NMPC from starts the configs were not tuned on: every plant
//! (closed-form Euler, as the FMUs) at N = 10, 15 and 20 from a sweep of
//! start conditions (the vehicle from v0 = 5..30 m/s, where the plain
//! Gauss-Newton SQP used to stop with Clarabel's InsufficientProgress). Each
//! run must complete every control step it is given, inside the bounds.

use qimpc::classical::{Nmpc, NmpcSettings, SolveStatus, closed_loop, experiments::Experiment};
use qimpc::model::Model;

/// Control steps per run: the failures were at the first steps, where the
/// start is far from the target; a few more steps see the transient.
const STEPS: usize = 5;

/// (plant, index of the swept state, its start values).
fn sweeps() -> Vec<(&'static str, usize, Vec<f64>)> {
    vec![
        ("vehicle", 1, vec![5.0, 10.0, 15.0, 18.0, 20.0, 25.0, 30.0]),
        ("tracking", 0, vec![-1.0, 0.5, 1.0]),
        ("room", 0, vec![10.0, 26.0, 30.0]),
        ("pendulum", 0, vec![-2.0, 2.0, 3.0]),
        ("double_pendulum", 0, vec![-0.5, 0.5, 1.5]),
    ]
}

#[test]
fn the_classical_nmpc_completes_every_start_of_the_sweep() {
    let mut failures = Vec::new();
    let mut runs = 0;
    for (id, state, starts) in sweeps() {
        let exp = Experiment::get(id).unwrap();
        for &start in &starts {
            for horizon in [10, 15, 20] {
                let mut x0 = exp.x0.clone();
                x0[state] = start;
                let settings = NmpcSettings {
                    horizon,
                    ..NmpcSettings::default()
                };
                let mut nmpc =
                    Nmpc::new(settings, exp.cost.clone(), &exp.u_min, &exp.u_max).unwrap();
                let (mut plant, mut model) = (exp.model(), exp.model());
                plant.set_state(&x0).unwrap();
                let run = closed_loop(&mut nmpc, &mut plant, &mut model, STEPS);
                runs += 1;
                let what = format!("{id} {}[{state}] = {start}, N = {horizon}", "x0");
                match &run.failure {
                    Some(e) => failures.push(format!("{what}: {e}")),
                    None => {
                        assert_eq!(run.controls.len(), STEPS, "{what}");
                        for u in &run.controls {
                            for (j, v) in u.iter().enumerate() {
                                assert!(
                                    exp.u_min[j] <= *v && *v <= exp.u_max[j],
                                    "{what}: u = {u:?}"
                                );
                            }
                        }
                        assert!(run.cost.is_finite(), "{what}: J_cl = {}", run.cost);
                        // Solved, not rescued by the last resort.
                        let fallbacks = run
                            .steps
                            .iter()
                            .filter(|s| s.status == SolveStatus::Fallback)
                            .count();
                        assert_eq!(fallbacks, 0, "{what}: {fallbacks} fallback steps");
                        eprintln!("{what}: J = {:.5}", run.cost);
                    }
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {runs} runs failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
