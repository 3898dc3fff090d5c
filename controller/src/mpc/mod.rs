//! The QI-MPC loops of algorithm.md §5: [`online()`] (the paper's Algorithm 1)
//! and [`receding()`] (the default: a horizon-N rollout on the prediction
//! model, differentiated by backpropagation, warm-started between steps).
//!
//! Both drive the plant one communication step at a time and record, per
//! control step k, the measured x_k, the applied u_k, x_{k+1} and the stage
//! cost j(x_{k+1}, u_k, u_k - u_{k-1}) whose sum is the closed-loop cost
//! J_cl. The plant and the prediction model are two [`Model`] objects (by
//! default two instances of the same FMU). A failing step ends the run and
//! the trajectory up to it is kept ([`Outcome`]).

pub mod online;
pub mod receding;
pub mod runner;

pub use online::{OnlineSettings, online};
pub use receding::{RecedingSettings, RecedingStep, Solved, receding};

use std::borrow::Cow;
use std::sync::Arc;
use std::time::Instant;

use crate::cost::QuadraticCost;
use crate::model::{Model, ModelError};
use crate::problem::Scenario;
use crate::sensitivity::FdSettings;

/// What every loop needs to know about the plant and its cost.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The stage cost j(x, u, du).
    pub cost: QuadraticCost,
    /// u_{-1}: the inputs' start values (0 for every plant here).
    pub u_start: Vec<f64>,
    /// Number of control steps T.
    pub steps: usize,
    /// Communication step (s): one control step.
    pub dt: f64,
    /// Start time (s).
    pub t0: f64,
    /// lambda_theta: weight of ||theta||^2 in the training loss (never in J_cl).
    pub lambda_theta: f64,
    /// Finite-difference settings for the model's sensitivities.
    pub fd: FdSettings,
    /// References, constraints, disturbances, estimation (default: none).
    pub scenario: Arc<Scenario>,
}

impl Problem {
    /// The error ||x - x*|| over the states that carry a cost weight.
    pub fn error(&self, x: &[f64]) -> f64 {
        error(&self.cost, x)
    }

    /// The stage cost of the step that ends at control step `k` (its
    /// target the reference at t_k).
    pub fn cost_at(&self, k: usize) -> Cow<'_, QuadraticCost> {
        self.scenario.cost_at(&self.cost, k)
    }
}

/// ||x - x*|| over the states with a non-zero weight q_i.
pub fn error(cost: &QuadraticCost, x: &[f64]) -> f64 {
    x.iter()
        .zip(&cost.target)
        .zip(&cost.q)
        .filter(|(_, q)| **q != 0.0)
        .map(|((x, t), _)| (x - t) * (x - t))
        .sum::<f64>()
        .sqrt()
}

/// One control step as it happened on the plant.
#[derive(Debug, Clone, PartialEq)]
pub struct StepRecord {
    /// k.
    pub step: usize,
    /// t_k (s).
    pub time: f64,
    /// Measured x_k.
    pub x: Vec<f64>,
    /// Applied u_k.
    pub u: Vec<f64>,
    /// x_{k+1} measured after the step.
    pub x_next: Vec<f64>,
    /// j(x_{k+1}, u_k, u_k - u_{k-1}): the closed-loop cost's term.
    pub stage_cost: f64,
    /// The training loss of the last optimiser step taken at k (online: J_k
    /// plus the parameter penalty; receding: J(theta) over the horizon).
    pub training_loss: f64,
    /// Its gradient in theta (before clipping).
    pub grad: Vec<f64>,
    /// theta after the optimiser steps of control step k.
    pub params_after: Vec<f64>,
    /// Wall time of the whole control step (s).
    pub wall_seconds: f64,
}

/// Where a run failed.
#[derive(Debug, thiserror::Error)]
#[error("control step {step}: {role}: {source}")]
pub struct LoopError {
    /// The control step k at which it failed.
    pub step: usize,
    /// "plant", "prediction model" or "optimiser".
    pub role: &'static str,
    /// The model's error (for an FMU it names the call).
    #[source]
    pub source: ModelError,
}

/// What a loop returns: the trajectory so far and, if it stopped early
/// because something failed, why.
#[derive(Debug)]
pub struct Outcome {
    /// Initial state x_0.
    pub x0: Vec<f64>,
    /// One record per control step taken (all of them unless `error`).
    pub records: Vec<StepRecord>,
    /// theta at the end.
    pub theta: Vec<f64>,
    /// Closed-loop cost of each episode (online with episodes > 1; one entry
    /// otherwise). The records hold the last episode.
    pub episode_costs: Vec<f64>,
    /// Set when the run failed.
    pub error: Option<LoopError>,
}

impl Outcome {
    /// No step taken yet, parameters `theta`.
    fn empty(theta: Vec<f64>) -> Outcome {
        Outcome {
            x0: Vec::new(),
            records: Vec::new(),
            theta,
            episode_costs: Vec::new(),
            error: None,
        }
    }

    /// A run that failed before its first control step.
    pub fn failed(error: LoopError) -> Outcome {
        Outcome {
            error: Some(error),
            ..Outcome::empty(Vec::new())
        }
    }

    /// Runs a loop `body` on a fresh outcome starting from `theta`: what it
    /// recorded is kept, and the error that ended it, if any, is stored.
    pub(crate) fn capture(
        theta: Vec<f64>,
        body: impl FnOnce(&mut Outcome) -> Result<(), LoopError>,
    ) -> Outcome {
        let mut out = Outcome::empty(theta);
        if let Err(e) = body(&mut out) {
            out.error = Some(e);
        }
        out
    }

    /// J_cl: the sum of the recorded stage costs.
    pub fn closed_loop_cost(&self) -> f64 {
        self.records.iter().map(|r| r.stage_cost).sum()
    }

    /// The last measured state.
    pub fn final_state(&self) -> &[f64] {
        self.records.last().map_or(&self.x0, |r| &r.x_next)
    }
}

pub(crate) fn plant_err(step: usize) -> impl Fn(ModelError) -> LoopError {
    move |source| LoopError {
        step,
        role: "plant",
        source,
    }
}

/// Fails control step `step` when the optimiser's `values` (`what`: "the
/// gradient" before a step, "parameter" after it) are not finite: an
/// overflowing loss or gradient, instead of acting on NaN angles.
pub(crate) fn check_finite(step: usize, what: &str, values: &[f64]) -> Result<(), LoopError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(LoopError {
            step,
            role: "optimiser",
            source: ModelError::Failed(format!(
                "{what} {i} is {}: the loss or its gradient overflowed (check the \
                 cost's weights and targets, and the learning rate)",
                values[i]
            )),
        }),
    }
}

pub(crate) fn model_err(step: usize) -> impl Fn(ModelError) -> LoopError {
    move |source| LoopError {
        step,
        role: "prediction model",
        source,
    }
}

/// Puts the prediction model in the measured state `x` unless it is there
/// already (the plant's twin, stepped in lockstep, always is: then no
/// `set_state`, which for an FMU means a reset and a new initialization).
pub fn sync<M: Model>(model: &mut M, x: &[f64]) -> Result<(), ModelError> {
    let current = model.state()?;
    let same = current.len() == x.len()
        && current
            .iter()
            .zip(x)
            .all(|(a, b)| (a - b).abs() <= 1e-12 * (1.0 + b.abs()));
    if same { Ok(()) } else { model.set_state(x) }
}

/// Elapsed seconds since `start`.
pub(crate) fn seconds(start: Instant) -> f64 {
    start.elapsed().as_secs_f64()
}

/// du = u - u_prev.
pub(crate) fn diff(u: &[f64], prev: &[f64]) -> Vec<f64> {
    u.iter().zip(prev).map(|(a, b)| a - b).collect()
}

#[cfg(test)]
pub(crate) mod testing {
    //! A small differentiable policy and Euler closures of the plants.

    use crate::cost::QuadraticCost;
    use crate::policy::{Policy, PolicyVjp};
    use crate::sensitivity::FdSettings;

    use super::Problem;
    use crate::model::FnModel;

    /// The room as a [`FnModel`] of [`room_step`].
    pub type Room = FnModel<fn(&[f64], &[f64]) -> Vec<f64>>;

    /// The room from (18, 20, 23).
    pub fn room() -> Room {
        FnModel::new(
            room_step as fn(&[f64], &[f64]) -> Vec<f64>,
            vec![18.0, 20.0, 23.0],
            &["T1", "T2", "T3"],
            &["P1", "P2", "P3"],
        )
    }

    /// (f(theta + h e_p) - f(theta - h e_p)) / 2h.
    pub fn central_difference(
        theta: &[f64],
        p: usize,
        h: f64,
        mut f: impl FnMut(&[f64]) -> f64,
    ) -> f64 {
        let mut tp = theta.to_vec();
        tp[p] += h;
        let mut tm = theta.to_vec();
        tm[p] -= h;
        (f(&tp) - f(&tm)) / (2.0 * h)
    }

    /// u_j = lo_j + (hi_j - lo_j) (tanh(sum_i W_ji xh_i + b_j) + 1) / 2, with
    /// xh = (x - offset) / scale and theta = (W row-major, b): bounded like
    /// the VQC's `scale` map.
    pub struct TanhPolicy {
        pub n: usize,
        pub offset: f64,
        pub scale: f64,
        pub lo: Vec<f64>,
        pub hi: Vec<f64>,
        pub calls: u64,
    }

    impl TanhPolicy {
        fn pre(&self, x: &[f64], theta: &[f64], j: usize) -> f64 {
            let w = &theta[j * self.n..(j + 1) * self.n];
            let b = theta[self.lo.len() * self.n + j];
            w.iter()
                .zip(x)
                .map(|(w, x)| w * (x - self.offset) / self.scale)
                .sum::<f64>()
                + b
        }
    }

    impl Policy for TanhPolicy {
        fn n_params(&self) -> usize {
            self.lo.len() * (self.n + 1)
        }
        fn n_controls(&self) -> usize {
            self.lo.len()
        }
        fn act(&mut self, x: &[f64], theta: &[f64]) -> Vec<f64> {
            self.calls += 1;
            (0..self.lo.len())
                .map(|j| {
                    let t = self.pre(x, theta, j).tanh();
                    self.lo[j] + (self.hi[j] - self.lo[j]) * (t + 1.0) / 2.0
                })
                .collect()
        }
        fn vjp(&mut self, x: &[f64], theta: &[f64], w: &[f64]) -> PolicyVjp {
            let u = self.act(x, theta);
            let (m, n) = (self.lo.len(), self.n);
            let mut dtheta = vec![0.0; self.n_params()];
            let mut dx = vec![0.0; n];
            for j in 0..m {
                let t = self.pre(x, theta, j).tanh();
                let g = w[j] * (self.hi[j] - self.lo[j]) / 2.0 * (1.0 - t * t);
                for i in 0..n {
                    dtheta[j * n + i] += g * (x[i] - self.offset) / self.scale;
                    dx[i] += g * theta[j * n + i] / self.scale;
                }
                dtheta[m * n + j] += g;
            }
            PolicyVjp { u, dtheta, dx }
        }
        fn executions(&self) -> u64 {
            self.calls
        }
    }

    /// The room (plants.md §2), explicit Euler with dt = 0.1.
    pub fn room_step(x: &[f64], u: &[f64]) -> Vec<f64> {
        (0..3)
            .map(|i| x[i] + 0.1 * ((15.0 - x[i]) / 0.5 + u[i] + 5.0 + 3.0))
            .collect()
    }

    pub fn room_problem(steps: usize) -> Problem {
        Problem {
            cost: QuadraticCost {
                target: vec![22.0; 3],
                q: vec![1.0; 3],
                r: vec![0.01; 3],
                rd: vec![0.005; 3],
                u_scale: vec![10.0; 3],
            },
            u_start: vec![0.0; 3],
            steps,
            dt: 0.1,
            t0: 0.0,
            lambda_theta: 0.0,
            fd: FdSettings::new(3, 3),
            scenario: Default::default(),
        }
    }

    pub fn room_policy() -> TanhPolicy {
        TanhPolicy {
            n: 3,
            offset: 22.0,
            scale: 5.0,
            lo: vec![0.0; 3],
            hi: vec![10.0; 3],
            calls: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::FnModel;

    #[test]
    fn sync_sets_the_state_only_when_it_differs() {
        let mut m = FnModel::new(
            |x: &[f64], _u: &[f64]| x.to_vec(),
            vec![1.0],
            &["a"],
            &["u"],
        );
        sync(&mut m, &[1.0]).unwrap();
        assert_eq!(m.state().unwrap(), vec![1.0]);
        sync(&mut m, &[2.0]).unwrap();
        assert_eq!(m.state().unwrap(), vec![2.0]);
    }

    #[test]
    fn error_counts_only_weighted_states() {
        let c = QuadraticCost {
            target: vec![0.0, 0.0],
            q: vec![0.0, 1.0],
            r: vec![],
            rd: vec![],
            u_scale: vec![],
        };
        assert_eq!(error(&c, &[5.0, -3.0]), 3.0);
    }
}
