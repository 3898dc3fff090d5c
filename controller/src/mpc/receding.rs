//! `receding` (the default mode): MPC with the VQC as the decision variable.
//!
//! At control step t, from the measured x_t, `iterations` optimiser steps are
//! taken on
//!
//!   J(theta) = sum_{k<N} j(x_{k+1}, u_k, u_k - u_{k-1}) + (w_f - 1) s(x_N)
//!              (+ lambda_theta ||theta||^2),
//!
//! with x_0 = x_t, u_k = pi(x_k; theta), x_{k+1} = f(x_k, u_k) rolled out on
//! the prediction model and u_{-1} the control applied at t-1. dJ/dtheta is
//! backpropagated through the rollout: each stage is linearised once
//! (A_k, B_k by finite differences, the model saved and restored around it),
//! and the adjoint
//!
//!   g_k      = B_k^T l_{k+1} + dj_k/du + dj_k/d(du) - dj_{k+1}/d(du)
//!   l_k      = A_k^T l_{k+1} + (du_k/dx_k)^T g_k + dj_{k-1}/dx
//!   dJ/dth  += (du_k/dtheta)^T g_k
//!
//! runs from l_N = dj_{N-1}/dx + (w_f - 1) ds/dx. theta is warm-started from
//! step t-1; the plant then gets pi(x_t; theta).
//!
//! With a control horizon N_c < N ([`RecedingSettings::control_horizon`]),
//! the stages N_c..N roll out a second parameter set theta_tail. The adjoint
//! stops at x_{N_c} on its way into the head: theta is trained on the first
//! N_c stages (plus the rate term that joins u_{N_c-1} to the tail's
//! u_{N_c}), theta_tail on the tail from where the head leaves it; the
//! iterate kept at each control step is the one of least J over all N stages.

use std::time::Instant;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use super::{
    LoopError, Outcome, Problem, StepRecord, check_finite, diff, model_err, plant_err, sync,
};
use crate::model::{Model, ModelError};
use crate::optim::Optimizer;
use crate::policy::Policy;
use crate::sensitivity::linearize;

/// Settings of `receding` mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecedingSettings {
    /// Prediction horizon N (control steps). Default 10.
    #[serde(default = "ten")]
    pub horizon: usize,
    /// Optimiser steps per control step. Default 10.
    #[serde(default = "ten")]
    pub iterations: usize,
    /// Terminal weight w_f on s(x_N) (1: no extra weight). Default 1.
    #[serde(default = "unit")]
    pub terminal_weight: f64,
    /// Reset the optimiser's moments and schedule at every control step
    /// (theta itself is always warm-started). Default false.
    #[serde(default)]
    pub reset_optimizer: bool,
    /// Optimiser steps at the first control step instead of `iterations`
    /// (an initial solve from theta_0; 0: `iterations`). Default 0.
    #[serde(default)]
    pub warmup_iterations: usize,
    /// Control horizon N_c: when below N, the stages k < N_c roll out the
    /// policy with theta (the parameters applied to the plant) and the
    /// stages N_c..N with a second parameter set theta_tail, trained
    /// alongside and warm-started like theta. theta_tail stands for the
    /// policy the loop will have re-optimised by then: one theta over a
    /// long horizon must also fit the states near the target, at the cost
    /// of the action applied now. The tail's cost is not backpropagated
    /// through x_{N_c} into theta: a fixed-parameter tail is not the
    /// re-optimised loop, and its cost-to-go's slope in x_{N_c} pulls theta
    /// off the policy the first N_c stages want (measured in
    /// `cargo xtask scenarios`). theta keeps only the rate term joining
    /// u_{N_c-1} to the tail. As theta's steps then follow a gradient that
    /// is not J's, each control step keeps the iterate of least J over the
    /// whole horizon (the look-ahead judges, the head gradient steers).
    /// Default (none): N_c = N, one theta, the last iterate.
    #[serde(default)]
    pub control_horizon: Option<usize>,
}

impl RecedingSettings {
    /// N_c: the stages rolled out with theta (at most N).
    pub fn control_stages(&self) -> usize {
        self.control_horizon
            .unwrap_or(self.horizon)
            .min(self.horizon)
    }

    /// Parameter sets in the optimised vector: 2 (theta, theta_tail) when
    /// N_c < N, else 1.
    pub fn parameter_sets(&self) -> usize {
        if self.control_stages() < self.horizon {
            2
        } else {
            1
        }
    }
}

fn ten() -> usize {
    10
}
fn unit() -> f64 {
    1.0
}

impl Default for RecedingSettings {
    fn default() -> Self {
        Self {
            horizon: 10,
            iterations: 10,
            terminal_weight: 1.0,
            reset_optimizer: false,
            warmup_iterations: 0,
            control_horizon: None,
        }
    }
}

/// J(theta) over the horizon from `x0` (with u_{-1} = `u_prev`) at control
/// step `k0` and its gradient, by backpropagation through a rollout on
/// `model`, which must be in state `x0` and is left in x_N. Stage k's cost
/// takes the reference at t_{k0+k+1} and the smooth penalty of the state
/// constraints (docs/algorithm.md §7). With [`RecedingSettings::parameter_sets`]
/// = 2, `theta` is (theta, theta_tail) and so is the gradient; theta's part
/// then treats x_{N_c} as given to the tail (see the module doc).
#[allow(clippy::too_many_arguments)]
pub fn horizon_gradient<M: Model, Pi: Policy + ?Sized>(
    model: &mut M,
    policy: &mut Pi,
    k0: usize,
    x0: &[f64],
    u_prev: &[f64],
    theta: &[f64],
    problem: &Problem,
    settings: &RecedingSettings,
) -> Result<(f64, Vec<f64>), ModelError> {
    let n_hor = settings.horizon;
    let n_control = settings.control_stages();
    let p = theta.len() / settings.parameter_sets();
    // The parameters of stage k, and where their gradient goes.
    let block = |k: usize| if k < n_control { 0..p } else { p..theta.len() };
    let mut xs = Vec::with_capacity(n_hor + 1);
    let mut us: Vec<Vec<f64>> = Vec::with_capacity(n_hor);
    let mut lins: Vec<(DMatrix<f64>, DMatrix<f64>)> = Vec::with_capacity(n_hor);
    xs.push(x0.to_vec());
    for k in 0..n_hor {
        let u = policy.act(&xs[k], &theta[block(k)]);
        let lin = linearize(model, &xs[k], &u, &problem.fd)?;
        xs.push(lin.x_next);
        lins.push((lin.a, lin.b));
        us.push(u);
    }
    let du = |k: usize| -> Vec<f64> {
        if k == 0 {
            diff(&us[0], u_prev)
        } else {
            diff(&us[k], &us[k - 1])
        }
    };
    let mut j = 0.0;
    let constraints = &problem.scenario.constraints;
    let grads: Vec<_> = (0..n_hor)
        .map(|k| {
            let d = du(k);
            let cost = problem.cost_at(k0 + k + 1);
            j += cost.stage(&xs[k + 1], &us[k], &d);
            let mut g = cost.gradient(&xs[k + 1], &us[k], &d);
            if !constraints.is_empty() {
                let (p, dp) = constraints.smooth_penalty(&xs[k + 1]);
                j += p;
                g.dx.iter_mut().zip(&dp).for_each(|(g, d)| *g += d);
            }
            g
        })
        .collect();
    let wf = settings.terminal_weight - 1.0;
    let last_cost = problem.cost_at(k0 + n_hor);
    j += wf * last_cost.state_term(&xs[n_hor]);
    let norm2: f64 = theta.iter().map(|t| t * t).sum();
    j += problem.lambda_theta * norm2;
    let mut grad: Vec<f64> = theta
        .iter()
        .map(|t| 2.0 * problem.lambda_theta * t)
        .collect();
    if n_hor == 0 {
        return Ok((j, grad));
    }
    let n = x0.len();
    let m = u_prev.len();
    let terminal = last_cost.state_gradient(&xs[n_hor]);
    let mut lam: Vec<f64> = (0..n)
        .map(|i| grads[n_hor - 1].dx[i] + wf * terminal[i])
        .collect();
    for k in (0..n_hor).rev() {
        let (a, b) = &lins[k];
        let w: Vec<f64> = (0..m)
            .map(|c| {
                let mut v = grads[k].du[c] + grads[k].ddu[c];
                if k + 1 < n_hor {
                    v -= grads[k + 1].ddu[c];
                }
                v + (0..n).map(|i| b[(i, c)] * lam[i]).sum::<f64>()
            })
            .collect();
        let vjp = policy.vjp(&xs[k], &theta[block(k)], &w);
        grad[block(k)]
            .iter_mut()
            .zip(&vjp.dtheta)
            .for_each(|(g, d)| *g += d);
        if k == 0 {
            break;
        }
        if k == n_control {
            // The head sees x_{N_c} through its own stage cost only.
            lam = grads[k - 1].dx.clone();
            continue;
        }
        lam = (0..n)
            .map(|c| {
                (0..n).map(|i| a[(i, c)] * lam[i]).sum::<f64>() + vjp.dx[c] + grads[k - 1].dx[c]
            })
            .collect();
    }
    Ok((j, grad))
}

/// The receding loop's state between control steps: the parameters
/// (theta, and theta_tail with a control horizon), the control applied
/// last and the control step k. [`RecedingStep::solve`] runs one control
/// step's optimisation from a measured state; [`RecedingStep::advance`]
/// moves on once its control was applied. [`receding()`] is a loop over
/// them, and so is the `receding` controller FMU (one solve per
/// communication point): both run the same code.
#[derive(Debug, Clone, PartialEq)]
pub struct RecedingStep {
    /// (theta, theta_tail) or theta: [`RecedingSettings::parameter_sets`]
    /// blocks of the policy's parameters.
    pub params: Vec<f64>,
    /// u_{k-1} (u_{-1}: [`Problem::u_start`]).
    pub u_prev: Vec<f64>,
    /// The control step k.
    pub k: usize,
}

/// A predicted horizon: the states x_0..x_N and the controls u_0..u_{N-1}.
pub type Horizon = (Vec<Vec<f64>>, Vec<Vec<f64>>);

/// What [`RecedingStep::solve`] found at one control step.
#[derive(Debug)]
pub struct Solved<S> {
    /// The control to apply: pi(x_k; theta).
    pub u: Vec<f64>,
    /// J of the iterate kept (NaN without iterations).
    pub loss: f64,
    /// Its gradient in theta (zeros without iterations).
    pub grad: Vec<f64>,
    /// The prediction model at x_k, as the step found it: restore it and
    /// step it with `u` to keep the model in lockstep with the plant.
    pub snapshot: S,
}

impl RecedingStep {
    /// Control step 0 with parameters `theta` (theta_tail starts as theta).
    pub fn new(theta: &[f64], problem: &Problem, settings: &RecedingSettings) -> Self {
        Self {
            params: theta.repeat(settings.parameter_sets()),
            u_prev: problem.u_start.clone(),
            k: 0,
        }
    }

    /// theta: the parameters the plant's control comes from.
    pub fn theta(&self, settings: &RecedingSettings) -> &[f64] {
        &self.params[..self.params.len() / settings.parameter_sets()]
    }

    /// Optimises the parameters at control step k from the measured `x`
    /// (`iterations` optimiser steps on J, warm-started from the current
    /// parameters; the optimiser reset first with
    /// [`RecedingSettings::reset_optimizer`]) and returns the control. The
    /// prediction model is left in the returned snapshot's state.
    #[allow(clippy::too_many_arguments)]
    pub fn solve<M: Model, Pi: Policy + ?Sized>(
        &mut self,
        model: &mut M,
        policy: &mut Pi,
        opt: &mut dyn Optimizer,
        problem: &Problem,
        settings: &RecedingSettings,
        x: &[f64],
    ) -> Result<Solved<M::Snapshot>, LoopError> {
        let k = self.k;
        let p = self.params.len() / settings.parameter_sets();
        if settings.reset_optimizer {
            opt.reset();
        }
        let (mut loss, mut grad) = (f64::NAN, vec![0.0; p]);
        let iterations = if k == 0 && settings.warmup_iterations > 0 {
            settings.warmup_iterations
        } else {
            settings.iterations
        };
        model.begin_step(k, x, &self.u_prev).map_err(model_err(k))?;
        sync(model, x).map_err(model_err(k))?;
        let snapshot = model.save().map_err(model_err(k))?;
        let params = &mut self.params;
        if iterations > 0 {
            // With a tail, theta steps along its head gradient, not J's:
            // the iterate kept is the best by J over the whole horizon
            // (the K + 1 iterates 0..=K, one evaluation each).
            let keep_best = settings.parameter_sets() == 2;
            let mut best: Option<(f64, Vec<f64>)> = None;
            for i in 0..=iterations {
                let last = i == iterations;
                if last && !keep_best {
                    break;
                }
                model.restore(&snapshot).map_err(model_err(k))?;
                let (j, mut g) =
                    horizon_gradient(model, policy, k, x, &self.u_prev, params, problem, settings)
                        .map_err(model_err(k))?;
                check_finite(k, "gradient entry", &g)?;
                let improved = best.as_ref().is_none_or(|(jb, _)| j < *jb);
                if keep_best && improved {
                    best = Some((j, params.clone()));
                }
                if !last {
                    opt.step(params, &g);
                    check_finite(k, "parameter", params)?;
                }
                g.truncate(p);
                if !keep_best || improved {
                    (loss, grad) = (j, g);
                }
            }
            if let Some((_, kept)) = best {
                *params = kept;
            }
        }
        let u = policy.act(x, &params[..p]);
        Ok(Solved {
            u,
            loss,
            grad,
            snapshot,
        })
    }

    /// The horizon predicted from `x` with the current parameters: the
    /// states x_0..x_N and controls u_0..u_{N-1} of the policy rolled out
    /// on `model` (theta for the first N_c stages, theta_tail after), which
    /// must be in state `x` (restore [`Solved::snapshot`]) and is left in
    /// x_N. After [`RecedingStep::solve`] it is the prediction the control
    /// came from.
    pub fn predict<M: Model, Pi: Policy + ?Sized>(
        &self,
        model: &mut M,
        policy: &mut Pi,
        settings: &RecedingSettings,
        x: &[f64],
    ) -> Result<Horizon, ModelError> {
        let p = self.params.len() / settings.parameter_sets();
        let mut xs = vec![x.to_vec()];
        let mut us = Vec::with_capacity(settings.horizon);
        for k in 0..settings.horizon {
            let theta = if k < settings.control_stages() {
                &self.params[..p]
            } else {
                &self.params[p..]
            };
            let u = policy.act(&xs[k], theta);
            xs.push(model.step(&u)?);
            us.push(u);
        }
        Ok((xs, us))
    }

    /// The control `u` was applied: on to control step k + 1.
    pub fn advance(&mut self, u: &[f64]) {
        self.u_prev = u.to_vec();
        self.k += 1;
    }
}

/// Whether the receding controller FMU (`export-controller --kind
/// receding`) can run experiment `e` as the run does: the receding mode,
/// exact expectations, a deterministic gradient, no disturbance table or
/// estimator (their state does not travel in an FMU state) and a reference
/// given inline. The error says what to change.
pub fn fmu_can_carry(e: &crate::experiment::Experiment) -> Result<(), String> {
    use crate::experiment::{GradientMethod, Mode};
    if e.mode != Mode::Receding {
        return Err(
            "mode is not `receding`: the receding controller runs the receding loop".into(),
        );
    }
    if e.estimation.enabled {
        return Err(
            "[estimation] is enabled: the receding controller does not carry the \
                    disturbance estimator's state (turn estimation off)"
                .into(),
        );
    }
    if e.disturbance.table().is_given() {
        return Err(
            "[disturbance]: the receding controller does not set the plant's \
                    disturbances on its prediction model (leave the table out)"
                .into(),
        );
    }
    if e.reference.file.is_some() {
        return Err(
            "[reference] file: the controller carries inline tables only (give the \
                    reference as `time` and `values`)"
                .into(),
        );
    }
    let p = e.mode_policy();
    if p.shots != 0 {
        return Err(format!(
            "policy.shots = {}: the receding controller computes exact expectations (shots = 0)",
            p.shots
        ));
    }
    if p.gradient == GradientMethod::Spsa {
        return Err(
            "policy.gradient = spsa: its random directions do not travel in an FMU \
                    state; use adjoint or parameter-shift"
                .into(),
        );
    }
    Ok(())
}

/// Runs `receding` mode from the plant's current state with parameters
/// `theta`. `opt` must be built for [`RecedingSettings::parameter_sets`]
/// times `theta.len()` parameters (theta_tail starts as theta). `on_step`
/// is called after every control step.
#[allow(clippy::too_many_arguments)]
pub fn receding<P: Model, M: Model, Pi: Policy + ?Sized>(
    plant: &mut P,
    model: &mut M,
    policy: &mut Pi,
    theta: Vec<f64>,
    opt: &mut dyn Optimizer,
    problem: &Problem,
    settings: &RecedingSettings,
    on_step: &mut dyn FnMut(usize),
) -> Outcome {
    let mut out = Outcome::capture(theta, |out| {
        out.x0 = plant.state().map_err(plant_err(0))?;
        let mut x = out.x0.clone();
        let mut state = RecedingStep::new(&out.theta, problem, settings);
        for k in 0..problem.steps {
            let t_start = Instant::now();
            let solved = state.solve(model, policy, opt, problem, settings, &x)?;
            out.theta.copy_from_slice(state.theta(settings));
            let u = solved.u;
            let x_next = plant.step(&u).map_err(plant_err(k))?;
            // Keep the model in lockstep with the plant (then the next sync is free).
            model.restore(&solved.snapshot).map_err(model_err(k))?;
            model.step(&u).map_err(model_err(k))?;
            let stage_cost = problem
                .cost_at(k + 1)
                .stage(&x_next, &u, &diff(&u, &state.u_prev));
            out.records.push(StepRecord {
                step: k,
                time: problem.t0 + k as f64 * problem.dt,
                x: x.clone(),
                u: u.clone(),
                x_next: x_next.clone(),
                stage_cost,
                training_loss: solved.loss,
                grad: solved.grad,
                params_after: out.theta.clone(),
                wall_seconds: super::seconds(t_start),
            });
            on_step(k);
            x = x_next;
            state.advance(&u);
        }
        Ok(())
    });
    out.episode_costs = vec![out.closed_loop_cost()];
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::testing::*;
    use crate::optim::{OptimizerConfig, Schedule};
    use crate::sensitivity::FdSettings;

    /// J(theta) by a plain forward rollout, for the gradient check.
    fn horizon_cost(
        policy: &mut TanhPolicy,
        x0: &[f64],
        u_prev: &[f64],
        theta: &[f64],
        problem: &Problem,
        wf: f64,
        n: usize,
    ) -> f64 {
        let (mut x, mut up, mut j) = (x0.to_vec(), u_prev.to_vec(), 0.0);
        for _ in 0..n {
            let u = policy.act(&x, theta);
            x = room_step(&x, &u);
            j += problem.cost.stage(&x, &u, &diff(&u, &up));
            up = u;
        }
        j + (wf - 1.0) * problem.cost.state_term(&x)
            + problem.lambda_theta * theta.iter().map(|t| t * t).sum::<f64>()
    }

    #[test]
    fn backpropagated_gradient_matches_finite_differences() {
        let mut problem = room_problem(1);
        problem.lambda_theta = 0.01;
        let settings = RecedingSettings {
            horizon: 7,
            terminal_weight: 3.0,
            ..RecedingSettings::default()
        };
        let mut policy = room_policy();
        let theta: Vec<f64> = (0..12).map(|j| 0.03 * (j as f64) - 0.2).collect();
        let (x0, up) = ([19.0, 21.5, 23.0], [2.0, 5.0, 1.0]);
        let mut model = room();
        model.set_state(&x0).unwrap();
        let (j, g) = horizon_gradient(
            &mut model,
            &mut policy,
            0,
            &x0,
            &up,
            &theta,
            &problem,
            &settings,
        )
        .unwrap();
        let j_ref = horizon_cost(&mut policy, &x0, &up, &theta, &problem, 3.0, 7);
        assert!((j - j_ref).abs() < 1e-9, "{j} vs {j_ref}");
        assert_eq!(g.len(), 12);
        for (p, gp) in g.iter().enumerate() {
            let fd = central_difference(&theta, p, 1e-6, |th| {
                horizon_cost(&mut policy, &x0, &up, th, &problem, 3.0, 7)
            });
            assert!(
                (fd - gp).abs() < 1e-5 * (1.0 + fd.abs()),
                "param {p}: {fd} vs {gp}"
            );
        }
    }

    #[test]
    fn with_a_control_horizon_the_tail_has_its_own_parameters_and_gradient() {
        let mut problem = room_problem(1);
        problem.lambda_theta = 0.01;
        let settings = RecedingSettings {
            horizon: 7,
            control_horizon: Some(3),
            terminal_weight: 2.0,
            ..RecedingSettings::default()
        };
        assert_eq!(settings.parameter_sets(), 2);
        let mut policy = room_policy();
        let params: Vec<f64> = (0..24).map(|j| 0.02 * (j as f64) - 0.25).collect();
        let (x0, up) = ([19.0, 21.5, 23.0], [2.0, 5.0, 1.0]);
        // J with theta for stages 0..3 and theta_tail for 3..7; the tail
        // starts from `x3` when given (x_3 held fixed), else from the head's x_3.
        let reference = |policy: &mut TanhPolicy, params: &[f64], x3: Option<&[f64]>| {
            let (mut x, mut last, mut j) = (x0.to_vec(), up.to_vec(), 0.0);
            for k in 0..7 {
                if let (3, Some(x3)) = (k, x3) {
                    x = x3.to_vec();
                }
                let th = if k < 3 { &params[..12] } else { &params[12..] };
                let u = policy.act(&x, th);
                x = room_step(&x, &u);
                j += problem.cost.stage(&x, &u, &diff(&u, &last));
                last = u;
            }
            j + problem.cost.state_term(&x)
                + problem.lambda_theta * params.iter().map(|t| t * t).sum::<f64>()
        };
        let x3 = {
            let mut x = x0.to_vec();
            for _ in 0..3 {
                x = room_step(&x, &policy.act(&x, &params[..12]));
            }
            x
        };
        let mut model = room();
        model.set_state(&x0).unwrap();
        let (j, g) = horizon_gradient(
            &mut model,
            &mut policy,
            0,
            &x0,
            &up,
            &params,
            &problem,
            &settings,
        )
        .unwrap();
        assert!((j - reference(&mut policy, &params, None)).abs() < 1e-9);
        assert_eq!(g.len(), 24);
        // theta_tail: the gradient of J. theta: the gradient of J with the
        // tail's start x_3 held fixed (no path through x_3 into the head).
        let mut through_x3 = 0.0_f64;
        for (p, gp) in g.iter().enumerate() {
            let fd =
                central_difference(&params, p, 1e-6, |th| reference(&mut policy, th, Some(&x3)));
            assert!(
                (fd - gp).abs() < 1e-5 * (1.0 + fd.abs()),
                "param {p}: {fd} vs {gp}"
            );
            if p < 12 {
                let full =
                    central_difference(&params, p, 1e-6, |th| reference(&mut policy, th, None));
                through_x3 = through_x3.max((full - gp).abs());
            }
        }
        // ... and that path is not negligible here, so the test tells them apart.
        assert!(through_x3 > 1e-3, "{through_x3}");
        // The tail's parameters matter, and the run applies theta only.
        assert!(g[12..].iter().any(|v| v.abs() > 1e-3));
        let cfg = OptimizerConfig::default();
        let mut opt = cfg.build(24);
        let out = receding(
            &mut room(),
            &mut room(),
            &mut room_policy(),
            params[..12].to_vec(),
            opt.as_mut(),
            &room_problem(3),
            &settings,
            &mut |_| {},
        );
        assert!(out.error.is_none(), "{:?}", out.error);
        assert_eq!(out.theta.len(), 12);
        assert!(
            out.records
                .iter()
                .all(|r| r.grad.len() == 12 && r.params_after.len() == 12)
        );
    }

    #[test]
    fn with_a_tail_the_iterate_kept_is_the_one_of_least_horizon_cost() {
        let problem = room_problem(1);
        let settings = RecedingSettings {
            horizon: 8,
            control_horizon: Some(3),
            iterations: 12,
            ..RecedingSettings::default()
        };
        // A large step, so that the iterates overshoot and the last is not the best.
        let cfg = OptimizerConfig {
            schedule: Schedule::Constant { lr: 0.8 },
            ..OptimizerConfig::default()
        };
        let theta0: Vec<f64> = (0..12).map(|j| 0.05 * (j as f64) - 0.3).collect();
        // The iterates 0..=K by hand, with J over the whole horizon.
        let (x0, up) = (room().state().unwrap(), problem.u_start.clone());
        let mut opt = cfg.build(24);
        let mut params = theta0.repeat(2);
        let mut iterates = Vec::new();
        for i in 0..=settings.iterations {
            let mut model = room();
            let (j, g) = horizon_gradient(
                &mut model,
                &mut room_policy(),
                0,
                &x0,
                &up,
                &params,
                &problem,
                &settings,
            )
            .unwrap();
            iterates.push((j, params.clone()));
            if i < settings.iterations {
                opt.step(&mut params, &g);
            }
        }
        let (i_best, (j_best, best)) = iterates
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.0.total_cmp(&b.1.0))
            .unwrap();
        assert!(i_best < settings.iterations, "the last iterate is the best");
        let mut opt = cfg.build(24);
        let out = receding(
            &mut room(),
            &mut room(),
            &mut room_policy(),
            theta0.clone(),
            opt.as_mut(),
            &problem,
            &settings,
            &mut |_| {},
        );
        assert!(out.error.is_none(), "{:?}", out.error);
        assert_eq!(out.theta, best[..12]);
        assert_eq!(out.records[0].training_loss, *j_best);
        // Without a tail the loop keeps its last iterate, as before.
        let one = RecedingSettings {
            control_horizon: None,
            ..settings.clone()
        };
        let mut opt = cfg.build(12);
        let mut last = theta0.clone();
        for _ in 0..one.iterations {
            let (_, g) = horizon_gradient(
                &mut room(),
                &mut room_policy(),
                0,
                &x0,
                &up,
                &last,
                &problem,
                &one,
            )
            .unwrap();
            opt.step(&mut last, &g);
        }
        let mut opt = cfg.build(12);
        let out = receding(
            &mut room(),
            &mut room(),
            &mut room_policy(),
            theta0,
            opt.as_mut(),
            &problem,
            &one,
            &mut |_| {},
        );
        assert_eq!(out.theta, last);
    }

    #[test]
    fn backpropagation_through_a_nonlinear_plant_and_the_vqc_matches_finite_differences() {
        use crate::classical::experiments::Experiment;
        use crate::vqc::{VqcConfig, VqcPolicy};
        let ex = Experiment::get("double_pendulum").unwrap();
        let problem = Problem {
            cost: ex.cost.clone(),
            u_start: vec![0.0; 2],
            steps: 1,
            dt: ex.dt,
            t0: 0.0,
            lambda_theta: 0.01,
            fd: FdSettings::new(4, 2),
            scenario: Default::default(),
        };
        let settings = RecedingSettings {
            horizon: 6,
            terminal_weight: 2.0,
            ..RecedingSettings::default()
        };
        let cfg = VqcConfig::new(4, vec![0, 1, 2, 3], ex.u_min.clone(), ex.u_max.clone());
        let mut policy = VqcPolicy::new(cfg).unwrap();
        let theta: Vec<f64> = (0..policy.n_params())
            .map(|j| 0.3 * ((j * 7 % 11) as f64 / 11.0 - 0.5))
            .collect();
        let (x0, up) = ([0.3, -0.5, 0.2, 0.4], [3.0, -2.0]);
        let cost = |policy: &mut VqcPolicy, th: &[f64]| {
            let mut m = ex.model();
            m.set_state(&x0).unwrap();
            horizon_gradient(&mut m, policy, 0, &x0, &up, th, &problem, &settings).unwrap()
        };
        let (_, g) = cost(&mut policy, &theta);
        let mut checked = 0;
        for p in (0..theta.len()).step_by(3) {
            let fd = central_difference(&theta, p, 1e-5, |th| cost(&mut policy, th).0);
            assert!(
                (fd - g[p]).abs() < 1e-4 * (1.0 + fd.abs()),
                "param {p}: {fd} vs {}",
                g[p]
            );
            checked += 1;
        }
        assert!(checked >= 8 && g.iter().any(|v| v.abs() > 1e-3));
    }

    #[test]
    fn receding_settles_the_room_at_22() {
        let problem = room_problem(200);
        let cfg = OptimizerConfig {
            schedule: Schedule::Constant { lr: 0.1 },
            ..OptimizerConfig::default()
        };
        let mut opt = cfg.build(12);
        let settings = RecedingSettings {
            horizon: 10,
            iterations: 5,
            ..RecedingSettings::default()
        };
        let mut plant = room();
        let out = receding(
            &mut plant,
            &mut room(),
            &mut room_policy(),
            vec![0.0; 12],
            opt.as_mut(),
            &problem,
            &settings,
            &mut |_| {},
        );
        assert!(out.error.is_none());
        assert_eq!(out.records.len(), 200);
        let x = out.final_state();
        assert!(x.iter().all(|t| (t - 22.0).abs() < 0.1), "{x:?}");
        assert_eq!(plant.state().unwrap(), x);
    }
}
