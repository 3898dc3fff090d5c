//! A small closed-loop driver: the classical NMPC against a plant for T
//! control steps (the general runner of every mode lives in the CLI).

use std::time::Instant;

use super::{ClassicalError, ControlStep, Nmpc};
use crate::model::{Model, ModelError};
use crate::mpc::diff;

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
    let mut x0 = None;
    let result = drive(nmpc, plant, model, &vec![0.0; m], steps, &mut x0, |s| {
        run.step_seconds.push(s.solve_seconds);
        run.cost += s.stage_cost;
        run.stage_costs.push(s.stage_cost);
        run.states.push(s.x_next);
        run.controls.push(s.control.u.clone());
        run.steps.push(s.control);
    });
    if let Some(x0) = x0 {
        run.states.insert(0, x0);
    }
    run.failure = match result {
        Ok(()) => None,
        Err(Stop::Controller { error, .. }) => Some(error),
        Err(Stop::Plant {
            step,
            source,
            solve_seconds,
        }) => {
            run.step_seconds.extend(solve_seconds);
            Some(ClassicalError::Model { step, source })
        }
    };
    run
}

/// One control step of [`drive`] as it happened.
pub(crate) struct Applied {
    /// k.
    pub k: usize,
    /// When the step began (before the solve).
    pub started: Instant,
    /// Wall time of the solve alone (s).
    pub solve_seconds: f64,
    /// Measured x_k.
    pub x: Vec<f64>,
    /// x_{k+1} measured after the step.
    pub x_next: Vec<f64>,
    /// j(x_{k+1}, u_k, u_k - u_{k-1}).
    pub stage_cost: f64,
    /// What the controller returned (u_k is `control.u`).
    pub control: ControlStep,
}

/// Why [`drive`] stopped early.
pub(crate) enum Stop {
    /// The controller failed at control step `step`.
    Controller {
        /// k.
        step: usize,
        /// Its error.
        error: ClassicalError,
    },
    /// The plant failed at control step `step` (0 also when its state
    /// could not be read).
    Plant {
        /// k.
        step: usize,
        /// The plant's error.
        source: ModelError,
        /// The solve time of that step, when the solve had finished.
        solve_seconds: Option<f64>,
    },
}

/// The classical closed loop: resets `nmpc`, reads x_0 from `plant` into
/// `x0`, then for each of `steps` control steps solves on `model` from the
/// measured state and u_{k-1} (u_{-1} = `u_start`), applies u_k to `plant`
/// and hands the step to `on_step`.
pub(crate) fn drive<P: Model, M: Model>(
    nmpc: &mut Nmpc,
    plant: &mut P,
    model: &mut M,
    u_start: &[f64],
    steps: usize,
    x0: &mut Option<Vec<f64>>,
    mut on_step: impl FnMut(Applied),
) -> Result<(), Stop> {
    nmpc.reset();
    let plant_stop = |step, solve_seconds| {
        move |source| Stop::Plant {
            step,
            source,
            solve_seconds,
        }
    };
    let mut x = plant.state().map_err(plant_stop(0, None))?;
    *x0 = Some(x.clone());
    let mut u_prev = u_start.to_vec();
    for k in 0..steps {
        let started = Instant::now();
        model
            .begin_step(k, &x, &u_prev)
            .map_err(|source| Stop::Controller {
                step: k,
                error: ClassicalError::Model { step: k, source },
            })?;
        let control = nmpc
            .control(model, &x, &u_prev)
            .map_err(|error| Stop::Controller { step: k, error })?;
        let solve_seconds = started.elapsed().as_secs_f64();
        let x_next = plant
            .step(&control.u)
            .map_err(plant_stop(k, Some(solve_seconds)))?;
        let stage_cost = nmpc
            .cost_at(k + 1)
            .stage(&x_next, &control.u, &diff(&control.u, &u_prev));
        u_prev = control.u.clone();
        let next = x_next.clone();
        on_step(Applied {
            k,
            started,
            solve_seconds,
            x,
            x_next,
            stage_cost,
            control,
        });
        x = next;
    }
    Ok(())
}
