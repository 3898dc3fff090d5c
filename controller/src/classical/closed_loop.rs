//! A small closed-loop driver: the classical NMPC against a plant for T
//! control steps (the general runner of every mode lives in the CLI).

use std::time::Instant;

use super::{ClassicalError, ControlStep, Nmpc};
use crate::model::Model;

/// A closed-loop run. Everything up to a failure is kept.
#[derive(Debug)]
pub struct ClosedLoop {
    /// Plant states x_0 .. x_T (one more than the controls).
    pub states: Vec<Vec<f64>>,
    /// Applied controls u_0 .. u_{T-1}.
    pub controls: Vec<Vec<f64>>,
    /// Stage costs j(x_{k+1}, u_k, u_k - u_{k-1}), u_{-1} = 0.
    pub stage_costs: Vec<f64>,
    /// J_cl, the sum of `stage_costs`.
    pub cost: f64,
    /// What each control step reported (iterations, horizon cost, status).
    pub steps: Vec<ControlStep>,
    /// Wall time of each control step (the solve only), seconds.
    pub step_seconds: Vec<f64>,
    /// The error that stopped the run early, if any.
    pub failure: Option<ClassicalError>,
}

/// Runs `steps` control steps: measure x_k on `plant`, solve on `model`
/// (the prediction model; it may be a second instance of the plant), apply
/// u_k to `plant`. The controller is reset first; u_{-1} = 0 (the inputs'
/// start values). A failure ends the run and is returned with the data
/// gathered so far.
pub fn closed_loop<P: Model, M: Model>(
    nmpc: &mut Nmpc,
    plant: &mut P,
    model: &mut M,
    steps: usize,
) -> ClosedLoop {
    nmpc.reset();
    let m = nmpc.bounds().0.len();
    let mut run = ClosedLoop {
        states: Vec::with_capacity(steps + 1),
        controls: Vec::with_capacity(steps),
        stage_costs: Vec::with_capacity(steps),
        cost: 0.0,
        steps: Vec::with_capacity(steps),
        step_seconds: Vec::with_capacity(steps),
        failure: None,
    };
    let mut x = match plant.state() {
        Ok(x) => x,
        Err(source) => {
            run.failure = Some(ClassicalError::Model { step: 0, source });
            return run;
        }
    };
    run.states.push(x.clone());
    let mut u_prev = vec![0.0; m];
    for k in 0..steps {
        let start = Instant::now();
        let step = match nmpc.control(model, &x, &u_prev) {
            Ok(s) => s,
            Err(e) => {
                run.failure = Some(e);
                break;
            }
        };
        run.step_seconds.push(start.elapsed().as_secs_f64());
        x = match plant.step(&step.u) {
            Ok(x) => x,
            Err(source) => {
                run.failure = Some(ClassicalError::Model { step: k, source });
                break;
            }
        };
        let du: Vec<f64> = step.u.iter().zip(&u_prev).map(|(a, b)| a - b).collect();
        let j = nmpc.cost().stage(&x, &step.u, &du);
        run.cost += j;
        run.stage_costs.push(j);
        run.states.push(x.clone());
        u_prev = step.u.clone();
        run.controls.push(step.u.clone());
        run.steps.push(step);
    }
    run
}
