//! `online`: Algorithm 1 of the paper.
//!
//! At control step k: u_k = pi(x_k; theta_k); step the plant to x_{k+1};
//! J_k = j(x_{k+1}, u_k, u_k - u_{k-1}); one optimiser step on
//! dJ_k/dtheta = (B^T dj/dx + dj/du + dj/d(du))^T du_k/dtheta
//! (+ 2 lambda_theta theta), with B = df/du of the step just taken, from the
//! prediction model by finite differences.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::{Outcome, Problem, StepRecord, check_finite, diff, model_err, plant_err, sync};
use crate::model::Model;
use crate::optim::Optimizer;
use crate::policy::Policy;
use crate::sensitivity::linearize_inputs;

/// Settings of `online` mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OnlineSettings {
    /// Passes over the whole run, each from the initial state, keeping theta.
    /// Default 1.
    #[serde(default = "one")]
    pub episodes: usize,
    /// Stop early once ||x - x*|| < tolerance (in the states' units); 0 never
    /// stops. Default 0.
    #[serde(default)]
    pub tolerance: f64,
    /// An optimiser for this mode only (the paper's), replacing the
    /// experiment's `optimizer` when given. Default none.
    #[serde(default)]
    pub optimizer: Option<crate::optim::OptimizerConfig>,
    /// A policy for this mode only (the paper's circuit), replacing the
    /// experiment's `policy` when given. Default none.
    #[serde(default)]
    pub policy: Option<crate::experiment::PolicySettings>,
}

fn one() -> usize {
    1
}

impl Default for OnlineSettings {
    fn default() -> Self {
        Self {
            episodes: 1,
            tolerance: 0.0,
            optimizer: None,
            policy: None,
        }
    }
}

/// Runs `online` mode from the plant's current state with parameters `theta`.
/// `on_step` is called after every control step (for a progress bar).
#[allow(clippy::too_many_arguments)]
pub fn online<P: Model, M: Model, Pi: Policy + ?Sized>(
    plant: &mut P,
    model: &mut M,
    policy: &mut Pi,
    theta: Vec<f64>,
    opt: &mut dyn Optimizer,
    problem: &Problem,
    settings: &OnlineSettings,
    on_step: &mut dyn FnMut(usize),
) -> Outcome {
    Outcome::capture(theta, |out| {
        out.x0 = plant.state().map_err(plant_err(0))?;
        let start = if settings.episodes > 1 {
            Some((
                plant.save().map_err(plant_err(0))?,
                model.save().map_err(model_err(0))?,
            ))
        } else {
            None
        };
        let lambda = problem.lambda_theta;
        let constraints = &problem.scenario.constraints;
        for episode in 0..settings.episodes.max(1) {
            if episode > 0 {
                if let Some((p, m)) = &start {
                    plant.restore(p).map_err(plant_err(0))?;
                    model.restore(m).map_err(model_err(0))?;
                }
                out.episode_costs.push(out.closed_loop_cost());
                out.records.clear();
            }
            let mut x = out.x0.clone();
            let mut u_prev = problem.u_start.clone();
            for k in 0..problem.steps {
                let t_start = Instant::now();
                let theta = &mut out.theta;
                let u = policy.act(&x, theta);
                let x_next = plant.step(&u).map_err(plant_err(k))?;
                let du = diff(&u, &u_prev);
                // The reference now: the target of the step just taken.
                let cost = problem.cost_at(k + 1);
                let stage_cost = cost.stage(&x_next, &u, &du);
                model.begin_step(k, &x, &u_prev).map_err(model_err(k))?;
                sync(model, &x).map_err(model_err(k))?;
                let (_, b) = linearize_inputs(model, &u, &problem.fd).map_err(model_err(k))?;
                let mut g = cost.gradient(&x_next, &u, &du);
                if !constraints.is_empty() {
                    let (_, dp) = constraints.smooth_penalty(&x_next);
                    g.dx.iter_mut().zip(&dp).for_each(|(g, d)| *g += d);
                }
                let w: Vec<f64> = (0..u.len())
                    .map(|j| {
                        (0..x.len()).map(|i| b[(i, j)] * g.dx[i]).sum::<f64>() + g.du[j] + g.ddu[j]
                    })
                    .collect();
                let vjp = policy.vjp(&x, theta, &w);
                let norm2: f64 = theta.iter().map(|t| t * t).sum();
                let grad: Vec<f64> = vjp
                    .dtheta
                    .iter()
                    .zip(theta.iter())
                    .map(|(d, t)| d + 2.0 * lambda * t)
                    .collect();
                check_finite(k, "gradient entry", &grad)?;
                opt.step(theta, &grad);
                check_finite(k, "parameter", theta)?;
                out.records.push(StepRecord {
                    step: k,
                    time: problem.t0 + k as f64 * problem.dt,
                    x: x.clone(),
                    u: u.clone(),
                    x_next: x_next.clone(),
                    stage_cost,
                    training_loss: stage_cost + lambda * norm2,
                    grad,
                    params_after: theta.clone(),
                    wall_seconds: super::seconds(t_start),
                });
                on_step(k);
                let done =
                    settings.tolerance > 0.0 && super::error(&cost, &x_next) < settings.tolerance;
                x = x_next;
                u_prev = u;
                if done {
                    break;
                }
            }
        }
        out.episode_costs.push(out.closed_loop_cost());
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{FnModel, ModelError};
    use crate::mpc::testing::*;
    use crate::optim::OptimizerConfig;

    /// `online` with the room as both plant and model.
    fn on_the_room(
        policy: &mut TanhPolicy,
        theta: Vec<f64>,
        opt: &mut dyn Optimizer,
        problem: &Problem,
        settings: &OnlineSettings,
    ) -> Outcome {
        let (mut plant, mut model) = (room(), room());
        online(
            &mut plant,
            &mut model,
            policy,
            theta,
            opt,
            problem,
            settings,
            &mut |_| {},
        )
    }

    #[test]
    fn online_gradient_is_the_exact_one_step_gradient() {
        // With B exact (0.1 I for the room), the recorded gradient must equal
        // the finite difference of J_0(theta) = j(f(x0, pi(x0)), pi(x0), pi(x0)).
        let problem = room_problem(1);
        let mut policy = room_policy();
        let theta: Vec<f64> = (0..12).map(|j| 0.01 * (j as f64) - 0.05).collect();
        let mut opt = OptimizerConfig::default().build(12);
        let out = on_the_room(
            &mut policy,
            theta.clone(),
            opt.as_mut(),
            &problem,
            &OnlineSettings::default(),
        );
        assert!(out.error.is_none());
        let x0 = [18.0, 20.0, 23.0];
        let mut j0 = |th: &[f64]| {
            let u = policy.act(&x0, th);
            problem.cost.stage(&room_step(&x0, &u), &u, &u)
        };
        let rec = &out.records[0];
        for p in 0..12 {
            let fd = central_difference(&theta, p, 1e-6, &mut j0);
            assert!(
                (fd - rec.grad[p]).abs() < 1e-5,
                "param {p}: {fd} vs {}",
                rec.grad[p]
            );
        }
        assert_eq!(rec.stage_cost, j0(&theta));
        assert_ne!(out.theta, theta);
    }

    #[test]
    fn online_learns_to_heat_the_room() {
        let problem = room_problem(200);
        let mut policy = room_policy();
        let mut cfg = OptimizerConfig::default();
        cfg.set_lr(0.05);
        let mut opt = cfg.build(12);
        let out = on_the_room(
            &mut policy,
            vec![0.0; 12],
            opt.as_mut(),
            &problem,
            &OnlineSettings::default(),
        );
        assert_eq!(out.records.len(), 200);
        let err0 = problem.error(&out.x0);
        let err_end = problem.error(out.final_state());
        assert!(err_end < 0.2 * err0, "{err0} -> {err_end}");
    }

    #[test]
    fn episodes_restart_and_tolerance_stops_early() {
        let problem = room_problem(200);
        let mut policy = room_policy();
        let mut opt = OptimizerConfig::default().build(12);
        let settings = OnlineSettings {
            episodes: 3,
            tolerance: 0.5,
            optimizer: None,
            policy: None,
        };
        let out = on_the_room(
            &mut policy,
            vec![0.0; 12],
            opt.as_mut(),
            &problem,
            &settings,
        );
        assert_eq!(out.episode_costs.len(), 3);
        assert!(out.records.len() < 200, "stopped early");
        assert_eq!(out.records[0].x, vec![18.0, 20.0, 23.0]);
        assert!(problem.error(out.final_state()) < 0.5);
    }

    #[test]
    fn a_failing_plant_keeps_the_trajectory_so_far() {
        let problem = room_problem(20);
        let mut n = 0;
        let mut plant = FnModel::new(
            move |x: &[f64], u: &[f64]| {
                n += 1;
                if n > 5 {
                    vec![f64::NAN; 3]
                } else {
                    room_step(x, u)
                }
            },
            vec![18.0, 20.0, 23.0],
            &["T1", "T2", "T3"],
            &["P1", "P2", "P3"],
        );
        let mut opt = OptimizerConfig::default().build(12);
        let out = online(
            &mut plant,
            &mut room(),
            &mut room_policy(),
            vec![0.0; 12],
            opt.as_mut(),
            &problem,
            &OnlineSettings::default(),
            &mut |_| {},
        );
        assert_eq!(out.records.len(), 5);
        let err = out.error.unwrap();
        assert_eq!(err.step, 5);
        assert!(matches!(err.source, ModelError::NonFinite { .. }));
        assert!(
            err.to_string().contains("control step 5: plant: state T1"),
            "{err}"
        );
    }

    #[test]
    fn an_overflowing_gradient_fails_the_step_instead_of_acting_on_nan() {
        let mut problem = room_problem(10);
        problem.cost.target = vec![1e308; 3];
        let mut opt = OptimizerConfig::default().build(12);
        let out = on_the_room(
            &mut room_policy(),
            vec![0.0; 12],
            opt.as_mut(),
            &problem,
            &OnlineSettings::default(),
        );
        let err = out.error.expect("the run fails");
        assert_eq!((err.step, err.role), (0, "optimiser"));
        assert!(err.to_string().contains("overflowed"), "{err}");
        assert!(
            out.theta.iter().all(|t| t.is_finite()),
            "theta kept as it was"
        );
    }
}
