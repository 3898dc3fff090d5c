//! `qimpc.Controller`: one control step at a time, for a plant the caller
//! steps itself (do-mpc's `make_step`). The law is the run's: `receding`
//! ([`RecedingStep`], as the receding controller FMU runs it), `classical`
//! ([`Nmpc`]) or a frozen policy (a receding step with no optimiser steps:
//! u = pi(x; theta)). The prediction model is the run's, one instance.

use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use qimpc::classical::Nmpc;
use qimpc::experiment::Mode;
use qimpc::fmu_model::FmuModel;
use qimpc::model::Model;
use qimpc::mpc::receding::Horizon;
use qimpc::mpc::runner::Plan;
use qimpc::mpc::{Problem, RecedingSettings, RecedingStep};
use qimpc::optim::Optimizer;
use qimpc::problem::ScenarioModel;
use qimpc::run::{self, Prepared};
use qimpc::vqc::VqcPolicy;

use crate::arrays::Vector;
use crate::job::SettingsBox;
use crate::value_error;

/// The control law and its state between steps (one per controller:
/// the size difference of the variants does not matter).
#[allow(clippy::large_enum_variant)]
enum Law {
    /// receding (or frozen: no optimiser steps).
    Vqc {
        step: RecedingStep,
        policy: VqcPolicy,
        opt: Box<dyn Optimizer>,
        settings: RecedingSettings,
    },
    /// The classical NMPC; u_{k-1}.
    Classical { nmpc: Nmpc, u_prev: Vec<f64> },
}

/// A controller stepped from outside: `make_step(x) -> u`.
#[pyclass(module = "qimpc", name = "_Controller", unsendable)]
pub struct Controller {
    prepared: Prepared,
    seed: u64,
    kind: &'static str,
    law: Law,
    model: ScenarioModel<FmuModel>,
    predicted: Option<Horizon>,
}

fn err(e: impl std::fmt::Display) -> PyErr {
    pyo3::exceptions::PyRuntimeError::new_err(e.to_string())
}

/// The law of `plan` for `seed`, and its name.
fn law(plan: &Plan, seed: u64) -> PyResult<(Law, &'static str)> {
    let exp = &plan.experiment;
    let bad = |e: &dyn std::error::Error| value_error(e);
    if exp.mode == Mode::Classical {
        let pr = &plan.problem;
        let nmpc = Nmpc::new(
            plan.nmpc_settings(),
            pr.cost.clone(),
            &plan.resolved.u_min,
            &plan.resolved.u_max,
        )
        .map_err(|e| bad(&e))?
        .with_scenario(pr.scenario.clone());
        let u_prev = pr.u_start.clone();
        return Ok((Law::Classical { nmpc, u_prev }, "classical"));
    }
    let (settings, kind) = if plan.frozen {
        // The frozen policy: pi(x; theta), predicted over the horizon.
        let s = RecedingSettings {
            iterations: 0,
            warmup_iterations: 0,
            control_horizon: None,
            ..exp.receding.clone()
        };
        (s, "policy")
    } else if exp.mode == Mode::Receding {
        (exp.receding.clone(), "receding")
    } else {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "mode: a Controller runs `receding`, `classical` or a frozen policy \
             (policy=...), not `online` (its training spans episodes: use qimpc.run)",
        ));
    };
    let theta = plan.initial_params(seed);
    let policy = plan.policy(seed).map_err(|e| bad(&e))?;
    let opt = exp
        .mode_optimizer()
        .build(theta.len() * settings.parameter_sets());
    let step = RecedingStep::new(&theta, &plan.problem, &settings);
    Ok((
        Law::Vqc {
            step,
            policy,
            opt,
            settings,
        },
        kind,
    ))
}

fn model(prepared: &Prepared, seed: u64) -> PyResult<ScenarioModel<FmuModel>> {
    let m = prepared
        .prediction_model(&format!("model{seed}"))
        .map_err(err)?;
    ScenarioModel::prediction(m, &prepared.plan().problem.scenario).map_err(err)
}

/// The controls of `u` (N m, stage-major) rolled out on `model` from `x`.
fn rollout<M: Model>(model: &mut M, x: &[f64], u: &[f64], m: usize) -> PyResult<Horizon> {
    let snapshot = model.save().map_err(err)?;
    model.set_state(x).map_err(err)?;
    let mut xs = vec![x.to_vec()];
    let mut us = Vec::new();
    for uk in u.chunks(m) {
        xs.push(model.step(uk).map_err(err)?);
        us.push(uk.to_vec());
    }
    model.restore(&snapshot).map_err(err)?;
    Ok((xs, us))
}

impl Controller {
    fn problem(&self) -> &Problem {
        &self.prepared.plan().problem
    }

    fn step(&mut self, x: &[f64]) -> PyResult<Vec<f64>> {
        let problem = self.prepared.plan().problem.clone();
        let model = &mut self.model;
        match &mut self.law {
            Law::Vqc {
                step,
                policy,
                opt,
                settings,
            } => {
                let solved = step
                    .solve(model, policy, opt.as_mut(), &problem, settings, x)
                    .map_err(err)?;
                model.restore(&solved.snapshot).map_err(err)?;
                let horizon = step.predict(model, policy, settings, x).map_err(err)?;
                // The model in lockstep with the plant, as the loop keeps it.
                model.restore(&solved.snapshot).map_err(err)?;
                model.step(&solved.u).map_err(err)?;
                step.advance(&solved.u);
                self.predicted = Some(horizon);
                Ok(solved.u)
            }
            Law::Classical { nmpc, u_prev } => {
                let k = nmpc.steps();
                model.begin_step(k, x, u_prev).map_err(err)?;
                let c = nmpc.control(model, x, u_prev).map_err(err)?;
                let m = u_prev.len();
                let plan = nmpc.solution().unwrap_or(&c.u).to_vec();
                self.predicted = Some(rollout(model, x, &plan, m)?);
                *u_prev = c.u.clone();
                Ok(c.u)
            }
        }
    }
}

/// The predicted states and controls as 2-D arrays.
type Arrays<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);

/// Rows of equal length as a 2-D array.
fn matrix<'py>(py: Python<'py>, rows: &[Vec<f64>]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    if rows.is_empty() {
        return Ok(PyArray2::zeros(py, [0, 0], false));
    }
    PyArray2::from_vec2(py, rows).map_err(err)
}

#[pymethods]
impl Controller {
    /// The controller of the run `settings` would start (its seed `seed`).
    #[new]
    #[pyo3(signature = (settings, seed=0))]
    fn new(py: Python<'_>, settings: &SettingsBox, seed: u64) -> PyResult<Self> {
        let s = &settings.0;
        let prepared = py.detach(|| run::prepare(s)).map_err(|e| value_error(&e))?;
        let (law, kind) = law(prepared.plan(), seed)?;
        let model = model(&prepared, seed)?;
        Ok(Self {
            prepared,
            seed,
            kind,
            law,
            model,
            predicted: None,
        })
    }

    /// The control u_k for the measured state `x` (one value per name in
    /// `states`); the controller moves on to step k + 1.
    fn make_step<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = Vector::extract(x, "x")?;
        let x = x.as_slice().to_vec();
        let n = self.prepared.plan().info.states.len();
        if x.len() != n {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "x: expected {n} values (states {}), got {}",
                self.prepared.plan().info.states.join(", "),
                x.len()
            )));
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "x: {} = {} is not finite",
                self.prepared.plan().info.states[i],
                x[i]
            )));
        }
        let u = self.step(&x)?;
        Ok(PyArray1::from_vec(py, u))
    }

    /// The last step's prediction: (states, controls) as arrays of shape
    /// (N + 1, n) and (N, m); None before the first step.
    #[getter]
    fn predicted<'py>(&self, py: Python<'py>) -> PyResult<Option<Arrays<'py>>> {
        let Some((xs, us)) = &self.predicted else {
            return Ok(None);
        };
        Ok(Some((matrix(py, xs)?, matrix(py, us)?)))
    }

    /// Back to step 0: theta_0 (or the policy's), the optimiser and the
    /// warm starts as new, a fresh prediction model instance.
    fn reset(&mut self) -> PyResult<()> {
        let (law, _) = law(self.prepared.plan(), self.seed)?;
        self.model = model(&self.prepared, self.seed)?;
        self.law = law;
        self.predicted = None;
        Ok(())
    }

    /// `receding`, `classical` or `policy` (frozen).
    #[getter]
    fn kind(&self) -> &'static str {
        self.kind
    }
    /// The state names, in the order `make_step` takes them.
    #[getter]
    fn states(&self) -> Vec<String> {
        self.prepared.plan().info.states.clone()
    }
    /// The control names, in the order `make_step` returns them.
    #[getter]
    fn controls(&self) -> Vec<String> {
        self.prepared.plan().info.controls.clone()
    }
    /// The control step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.problem().dt
    }
    /// The start time t_0 (s): step k is at t_0 + k dt.
    #[getter]
    fn t0(&self) -> f64 {
        self.problem().t0
    }
    /// The control step k the next `make_step` solves.
    #[getter]
    fn k(&self) -> usize {
        match &self.law {
            Law::Vqc { step, .. } => step.k,
            Law::Classical { nmpc, .. } => nmpc.steps(),
        }
    }
    /// The policy parameters theta now (empty for classical).
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let theta = match &self.law {
            Law::Vqc { step, settings, .. } => step.theta(settings).to_vec(),
            Law::Classical { .. } => Vec::new(),
        };
        PyArray1::from_vec(py, theta)
    }
}

/// Adds the class to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Controller>()
}
