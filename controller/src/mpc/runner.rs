//! The runner behind `qimpc-cosim --fmu`: an [`Experiment`] checked against
//! a plant's description becomes a [`Plan`]; [`run_seeds`] runs it once per
//! seed, in parallel (rayon), each worker creating its own plant and model
//! instances on its own thread, and returns one [`SeedRun`] per seed for
//! [`crate::report`].
//!
//! Seeds are 0..K. Seed s draws theta_0 (when `policy.init` is random) and the
//! measurement shots from ChaCha generators seeded with s, so the same seed
//! gives the same run, bit for bit.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rayon::prelude::*;

use super::{LoopError, Outcome, Problem, StepRecord, online, plant_err, receding};
use crate::classical::{Nmpc, NmpcSettings, Stop, drive};
use crate::experiment::{ConfigError, Experiment, Init, Mode, Resolved};
use crate::model::{Model, ModelError};
use crate::optim::Optimizer;
use crate::policy::Policy;
use crate::policy_file::{PlantRef, PolicyFile, Trained};
use crate::problem::{Scenario, ScenarioModel};
use crate::report::{RunMeta, SeedRun};
use crate::sensitivity::FdSettings;
use crate::vqc::{VqcConfig, VqcPolicy};

/// What the runner needs to know about a plant (from its FMU's model
/// description, or given by hand for a closed-form model).
#[derive(Debug, Clone, PartialEq)]
pub struct PlantInfo {
    /// Plant id (model name).
    pub id: String,
    /// State names (the FMU's outputs), in order.
    pub states: Vec<String>,
    /// Control names (the FMU's inputs), in order.
    pub controls: Vec<String>,
    /// Declared (min, max) of each control.
    pub bounds: Vec<(Option<f64>, Option<f64>)>,
    /// Nominal magnitude of each state (finite-difference steps).
    pub x_nominal: Vec<f64>,
    /// Nominal magnitude of each control.
    pub u_nominal: Vec<f64>,
    /// Start values of the controls: u_{-1}.
    pub u_start: Vec<f64>,
    /// Default number of control steps (stopTime / stepSize).
    pub steps: Option<usize>,
    /// Default communication step (s).
    pub step_size: Option<f64>,
    /// Start time (s).
    pub start_time: f64,
}

/// An experiment resolved against a plant: ready to run.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The experiment (validated).
    pub experiment: Experiment,
    /// Its names resolved to indices.
    pub resolved: Resolved,
    /// The plant's description.
    pub info: PlantInfo,
    /// What every loop needs.
    pub problem: Problem,
    /// The VQC policy's configuration (its seed is set per run).
    pub vqc: VqcConfig,
    /// The saved policy the run starts from (`--init-policy`), if any: its
    /// parameters are theta_0 of every seed.
    pub init_policy: Option<PolicyFile>,
    /// The policy stays as it starts (`evaluate`): online mode with an
    /// optimiser that never moves theta.
    pub frozen: bool,
}

impl Plan {
    /// Validates `experiment` and resolves it against `info`.
    pub fn new(experiment: Experiment, info: PlantInfo) -> Result<Self, ConfigError> {
        let resolved = experiment.resolve(&info.states, &info.controls, &info.bounds)?;
        let invalid = |field: &str, reason: &str| ConfigError::Invalid {
            field: field.into(),
            reason: reason.into(),
        };
        let dt = experiment
            .step_size
            .or(info.step_size)
            .ok_or_else(|| invalid("step_size", "the plant gives no step size: set step_size"))?;
        let steps = experiment
            .steps
            .or(info.steps)
            .ok_or_else(|| invalid("steps", "the plant gives no stop time: set steps"))?;
        let (n, m) = (info.states.len(), info.controls.len());
        let fd = FdSettings {
            rel_step: experiment.sensitivity.rel_step,
            scheme: experiment.sensitivity.scheme,
            x_nominal: pad(&info.x_nominal, n),
            u_nominal: pad(&info.u_nominal, m),
        };
        let p = experiment.mode_policy();
        let vqc = VqcConfig {
            n_qubits: p.qubits,
            layers: p.layers,
            encoding: p.encoding,
            entangler: p.entangler,
            reupload: p.reupload,
            encoded_states: resolved.encoded.clone(),
            offset: resolved.offset.clone(),
            scale: resolved.scale.clone(),
            action_map: p.map,
            u_min: resolved.u_min.clone(),
            u_max: resolved.u_max.clone(),
            shots: p.shots,
            gradient: Some(p.gradient),
            seed: 0,
            spsa: p.spsa.clone(),
            design: p.design,
            block: p.block,
            halo: p.halo,
            shared: p.shared,
        };
        vqc.validate()
            .map_err(|e| invalid("policy", &e.to_string()))?;
        let scenario = Scenario::resolve(
            &experiment,
            &info.states,
            &info.controls,
            info.start_time,
            dt,
        )?;
        let mut resolved = resolved;
        if let Some(r) = &scenario.reference {
            // A state with a reference counts (weight 1 unless given).
            for (&i, name) in r.states.iter().zip(&r.table.names) {
                if !experiment.cost.state_weights.contains_key(name) {
                    resolved.cost.q[i] = 1.0;
                }
            }
        }
        let problem = Problem {
            cost: resolved.cost.clone(),
            u_start: if info.u_start.len() == m {
                info.u_start.clone()
            } else {
                vec![0.0; m]
            },
            steps,
            dt,
            t0: info.start_time,
            lambda_theta: experiment.cost.lambda_theta,
            fd,
            scenario: Arc::new(scenario),
        };
        Ok(Self {
            experiment,
            resolved,
            info,
            problem,
            vqc,
            init_policy: None,
            frozen: false,
        })
    }

    /// Starts from a saved policy: its circuit, normalisation, action map
    /// and bounds replace the experiment's, its parameters become theta_0;
    /// the shots and gradient method stay the run's. The caller has
    /// checked it against the plant ([`PolicyFile::check_plant`]).
    pub fn start_from(&mut self, file: PolicyFile) {
        let mut vqc = file.vqc.clone();
        vqc.shots = self.vqc.shots;
        vqc.gradient = self.vqc.gradient;
        vqc.seed = 0;
        self.vqc = vqc;
        self.init_policy = Some(file);
    }

    /// The name of what this plan runs (`evaluate` when frozen, else the mode).
    pub fn run_name(&self) -> &'static str {
        if self.frozen {
            "evaluate"
        } else {
            mode_name(self.experiment.mode)
        }
    }

    /// The policy document of `seed` with parameters `theta`, for a plant
    /// `plant`. A frozen run keeps where the policy came from.
    pub fn policy_file(&self, plant: PlantRef, seed: u64, theta: &[f64]) -> PolicyFile {
        let trained = match (&self.init_policy, self.frozen) {
            (Some(p), true) => p.trained.clone(),
            _ => Trained {
                mode: mode_name(self.experiment.mode).into(),
                seed,
            },
        };
        let mut vqc = self.vqc.clone();
        vqc.seed = seed;
        PolicyFile::new(
            plant,
            &self.info.states,
            &self.info.controls,
            &vqc,
            theta,
            trained,
        )
    }

    /// The reports' view of the plan.
    pub fn meta(&self) -> RunMeta {
        RunMeta {
            id: self.experiment.id.clone(),
            mode: self.run_name().into(),
            states: self.info.states.clone(),
            controls: self.info.controls.clone(),
            u_min: self.resolved.u_min.clone(),
            u_max: self.resolved.u_max.clone(),
            cost: self.resolved.cost.clone(),
            comfort: self.resolved.comfort.clone(),
            dt: self.problem.dt,
            scenario: self.problem.scenario.clone(),
        }
    }

    /// theta_0 for `seed`.
    pub fn initial_params(&self, seed: u64) -> Vec<f64> {
        if let Some(p) = &self.init_policy {
            return p.parameters.clone();
        }
        let n = self.vqc.n_params();
        match self.experiment.mode_policy().init {
            Init::Ramp { step } => (0..n).map(|j| step * (j + 1) as f64).collect(),
            Init::Uniform { low, high } => {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
                (0..n)
                    .map(|_| {
                        if high > low {
                            rng.random_range(low..high)
                        } else {
                            low
                        }
                    })
                    .collect()
            }
        }
    }

    /// The policy for `seed` (its shots seeded with it).
    pub fn policy(&self, seed: u64) -> Result<VqcPolicy, ConfigError> {
        let mut cfg = self.vqc.clone();
        cfg.seed = seed;
        VqcPolicy::new(cfg).map_err(|e| ConfigError::Invalid {
            field: "policy".into(),
            reason: e.to_string(),
        })
    }

    /// The classical NMPC settings of this plan.
    pub fn nmpc_settings(&self) -> NmpcSettings {
        NmpcSettings {
            horizon: self.experiment.receding.horizon,
            terminal_weight: self.experiment.receding.terminal_weight,
            fd_rel_step: self.experiment.sensitivity.rel_step,
            fd_scheme: self.experiment.sensitivity.scheme,
            ..NmpcSettings::default()
        }
    }
}

fn pad(v: &[f64], n: usize) -> Vec<f64> {
    if v.len() == n {
        v.to_vec()
    } else {
        vec![1.0; n]
    }
}

/// The mode's name as the reports print it.
pub fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Online => "online",
        Mode::Receding => "receding",
        Mode::Classical => "classical",
    }
}

fn failed(step: usize, role: &'static str, msg: String) -> LoopError {
    LoopError {
        step,
        role,
        source: ModelError::Failed(msg),
    }
}

/// Runs the plan once for `seed` on the given plant and prediction model.
/// `on_step` is called after every control step. Never panics: a panic
/// inside the loop becomes a failed run.
pub fn run_seed<P: Model, M: Model>(
    plan: &Plan,
    seed: u64,
    plant: &mut P,
    model: &mut M,
    on_step: &mut dyn FnMut(usize),
) -> SeedRun {
    let start = Instant::now();
    let mut executions = 0;
    let result = catch_unwind(AssertUnwindSafe(|| {
        let scenario = &plan.problem.scenario;
        let mut plant = match ScenarioModel::plant(plant, scenario) {
            Ok(p) => p,
            Err(source) => return Outcome::failed(plant_err(0)(source)),
        };
        let mut model = match ScenarioModel::prediction(model, scenario) {
            Ok(m) => m,
            Err(source) => return Outcome::failed(super::model_err(0)(source)),
        };
        run_inner(plan, seed, &mut plant, &mut model, on_step, &mut executions)
    }));
    let outcome = match result {
        Ok(o) => o,
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            Outcome::failed(failed(0, "controller", format!("internal error: {msg}")))
        }
    };
    SeedRun {
        seed,
        outcome,
        executions,
        wall_seconds: start.elapsed().as_secs_f64(),
    }
}

fn run_inner<P: Model, M: Model>(
    plan: &Plan,
    seed: u64,
    plant: &mut P,
    model: &mut M,
    on_step: &mut dyn FnMut(usize),
    executions: &mut u64,
) -> Outcome {
    if !plan.resolved.initial.is_empty() {
        let set = (|| {
            let mut x = plant.state()?;
            for &(i, v) in &plan.resolved.initial {
                x[i] = v;
            }
            plant.set_state(&x)
        })();
        if let Err(source) = set {
            return Outcome::failed(plant_err(0)(source));
        }
    }
    let exp = &plan.experiment;
    let theta = plan.initial_params(seed);
    match exp.mode {
        Mode::Online | Mode::Receding => {
            let mut policy = match plan.policy(seed) {
                Ok(p) => p,
                Err(e) => return Outcome::failed(failed(0, "policy", e.to_string())),
            };
            let sets = if exp.mode == Mode::Receding {
                exp.receding.parameter_sets()
            } else {
                1
            };
            let mut opt: Box<dyn Optimizer> = if plan.frozen {
                Box::new(Frozen)
            } else {
                exp.mode_optimizer().build(theta.len() * sets)
            };
            let out = if exp.mode == Mode::Online {
                online(
                    plant,
                    model,
                    &mut policy,
                    theta,
                    opt.as_mut(),
                    &plan.problem,
                    &exp.online,
                    on_step,
                )
            } else {
                receding(
                    plant,
                    model,
                    &mut policy,
                    theta,
                    opt.as_mut(),
                    &plan.problem,
                    &exp.receding,
                    on_step,
                )
            };
            *executions = policy.executions();
            out
        }
        Mode::Classical => classical(plan, plant, model, on_step),
    }
}

/// The optimiser of a frozen run: theta never moves, so the online loop
/// is the closed loop of the policy as it is.
struct Frozen;

impl Optimizer for Frozen {
    fn step(&mut self, _theta: &mut [f64], _grad: &[f64]) {}
    fn steps(&self) -> u64 {
        0
    }
    fn reset(&mut self) {}
    fn save_state(&self) -> Vec<f64> {
        Vec::new()
    }
    fn restore_state(&mut self, state: &[f64]) -> Result<(), String> {
        if state.is_empty() {
            Ok(())
        } else {
            Err(format!(
                "optimiser state: {} values, a frozen run keeps none",
                state.len()
            ))
        }
    }
}

/// The classical NMPC baseline in the same closed loop and records.
fn classical<P: Model, M: Model>(
    plan: &Plan,
    plant: &mut P,
    model: &mut M,
    on_step: &mut dyn FnMut(usize),
) -> Outcome {
    let pr = &plan.problem;
    let mut nmpc = match Nmpc::new(
        plan.nmpc_settings(),
        pr.cost.clone(),
        &plan.resolved.u_min,
        &plan.resolved.u_max,
    ) {
        Ok(n) => n.with_scenario(pr.scenario.clone()),
        Err(e) => return Outcome::failed(failed(0, "classical controller", e.to_string())),
    };
    let mut out = Outcome::capture(Vec::new(), |out| {
        let mut x0 = None;
        let result = drive(
            &mut nmpc,
            plant,
            model,
            &pr.u_start,
            pr.steps,
            &mut x0,
            |s| {
                out.records.push(StepRecord {
                    step: s.k,
                    time: pr.t0 + s.k as f64 * pr.dt,
                    x: s.x,
                    u: s.control.u,
                    x_next: s.x_next,
                    stage_cost: s.stage_cost,
                    training_loss: s.control.cost,
                    grad: Vec::new(),
                    params_after: Vec::new(),
                    wall_seconds: super::seconds(s.started),
                });
                on_step(s.k);
            },
        );
        out.x0 = x0.unwrap_or_default();
        result.map_err(|stop| match stop {
            Stop::Controller { step, error } => {
                failed(step, "classical controller", error.to_string())
            }
            Stop::Plant { step, source, .. } => plant_err(step)(source),
        })
    });
    out.episode_costs = vec![out.closed_loop_cost()];
    out
}

/// Runs seeds `0..seeds` in parallel. `make` creates (plant, model) on the
/// worker's thread; an error there fails that seed. `on_step` is called
/// after every control step of every seed.
pub fn run_seeds<P, M, F>(
    plan: &Plan,
    seeds: usize,
    make: F,
    on_step: &(dyn Fn() + Sync),
) -> Vec<SeedRun>
where
    P: Model,
    M: Model,
    F: Fn(u64) -> Result<(P, M), ModelError> + Sync,
{
    (0..seeds as u64)
        .into_par_iter()
        .map(|seed| match make(seed) {
            // several seeds in parallel: one thread each, kernels included
            Ok((mut plant, mut model)) if seeds > 1 => crate::sim::threads::single_threaded(|| {
                run_seed(plan, seed, &mut plant, &mut model, &mut |_| on_step())
            }),
            Ok((mut plant, mut model)) => {
                run_seed(plan, seed, &mut plant, &mut model, &mut |_| on_step())
            }
            Err(source) => SeedRun {
                seed,
                outcome: Outcome::failed(plant_err(0)(source)),
                executions: 0,
                wall_seconds: 0.0,
            },
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classical::experiments;
    use crate::model::FnModel;

    pub(crate) fn info_of(e: &experiments::Experiment) -> PlantInfo {
        PlantInfo {
            id: e.id.into(),
            states: e.states.iter().map(|s| s.to_string()).collect(),
            controls: e.controls.iter().map(|s| s.to_string()).collect(),
            bounds: e
                .u_min
                .iter()
                .zip(&e.u_max)
                .map(|(a, b)| (Some(*a), Some(*b)))
                .collect(),
            x_nominal: vec![1.0; e.states.len()],
            u_nominal: vec![1.0; e.controls.len()],
            u_start: vec![0.0; e.controls.len()],
            steps: Some(e.steps),
            step_size: Some(e.dt),
            start_time: 0.0,
        }
    }

    fn room_experiment(mode: Mode) -> Experiment {
        let mut e = Experiment::parse(
            r#"
id = "room"
[policy]
qubits = 3
encoded = ["T1", "T2", "T3"]
offset = [22.0, 22.0, 22.0]
scale = [5.0, 5.0, 5.0]
[cost]
target = { T1 = 22.0, T2 = 22.0, T3 = 22.0 }
control_weights = { P1 = 0.01, P2 = 0.01, P3 = 0.01 }
rate_weights = { P1 = 0.005, P2 = 0.005, P3 = 0.005 }
[receding]
horizon = 3
iterations = 2
"#,
            "test",
        )
        .unwrap();
        e.mode = mode;
        e.steps = Some(8);
        e
    }

    #[test]
    fn seeds_run_in_parallel_and_repeat_bit_for_bit() {
        let ex = experiments::Experiment::get("room").unwrap();
        for mode in [Mode::Online, Mode::Receding, Mode::Classical] {
            let plan = Plan::new(room_experiment(mode), info_of(&ex)).unwrap();
            let make = |_seed| Ok((ex.model(), ex.model()));
            let a = run_seeds(&plan, 3, make, &|| {});
            let b = run_seeds(&plan, 3, make, &|| {});
            assert_eq!(a.len(), 3);
            for (x, y) in a.iter().zip(&b) {
                assert!(x.outcome.error.is_none(), "{mode:?}: {:?}", x.outcome.error);
                assert_eq!(x.outcome.records.len(), 8);
                let ux: Vec<_> = x.outcome.records.iter().map(|r| r.u.clone()).collect();
                let uy: Vec<_> = y.outcome.records.iter().map(|r| r.u.clone()).collect();
                assert_eq!(ux, uy);
            }
            if mode != Mode::Classical {
                assert_ne!(a[0].outcome.theta, a[1].outcome.theta, "seeds differ");
                assert!(a[0].executions > 0);
            }
        }
    }

    #[test]
    fn a_frozen_plan_from_a_saved_policy_keeps_its_parameters() {
        let ex = experiments::Experiment::get("room").unwrap();
        let trained = Plan::new(room_experiment(Mode::Online), info_of(&ex)).unwrap();
        let theta: Vec<f64> = (0..trained.vqc.circuit_spec().n_params())
            .map(|j| 0.05 * j as f64 - 0.3)
            .collect();
        let plant = PlantRef {
            model_name: "room".into(),
            guid: "{g}".into(),
        };
        let file = trained.policy_file(plant, 4, &theta);
        assert_eq!(file.trained.seed, 4);
        let controls = |mode: Mode, frozen: bool, iterations: usize| {
            let mut e = room_experiment(mode);
            e.receding.iterations = iterations;
            let mut plan = Plan::new(e, info_of(&ex)).unwrap();
            plan.start_from(file.clone());
            plan.frozen = frozen;
            let run = run_seed(&plan, 0, &mut ex.model(), &mut ex.model(), &mut |_| {});
            assert!(run.outcome.error.is_none());
            let u: Vec<_> = run.outcome.records.iter().map(|r| r.u.clone()).collect();
            (u, run.outcome.theta, plan)
        };
        let (frozen, kept, plan) = controls(Mode::Online, true, 2);
        assert_eq!(kept, theta, "frozen: theta never moves");
        assert_eq!(plan.meta().mode, "evaluate");
        assert_eq!(
            plan.policy_file(file.plant.clone(), 0, &kept).trained.seed,
            4
        );
        let (receding, _, _) = controls(Mode::Receding, false, 0);
        assert_eq!(frozen, receding, "= receding without optimiser steps");
        let (trained_u, moved, _) = controls(Mode::Online, false, 2);
        assert_eq!(
            trained_u[0], frozen[0],
            "a warm start acts first with theta"
        );
        assert_ne!(moved, theta);
    }

    #[test]
    fn a_plant_that_cannot_be_created_fails_only_its_seed() {
        let ex = experiments::Experiment::get("room").unwrap();
        let plan = Plan::new(room_experiment(Mode::Online), info_of(&ex)).unwrap();
        let runs = run_seeds(
            &plan,
            2,
            |seed| {
                if seed == 1 {
                    Err(ModelError::Failed("fmi2Instantiate failed".into()))
                } else {
                    Ok((ex.model(), ex.model()))
                }
            },
            &|| {},
        );
        assert!(runs[0].outcome.error.is_none());
        let e = runs[1].outcome.error.as_ref().unwrap().to_string();
        assert!(e.contains("fmi2Instantiate failed"), "{e}");
    }

    #[test]
    fn a_panicking_model_becomes_a_failed_run() {
        let ex = experiments::Experiment::get("room").unwrap();
        let plan = Plan::new(room_experiment(Mode::Online), info_of(&ex)).unwrap();
        let mut calls = 0;
        let mut plant = FnModel::new(
            move |x: &[f64], u: &[f64]| {
                calls += 1;
                assert!(calls < 3, "boom");
                (ex.f)(x, u)
            },
            ex.x0.clone(),
            ex.states,
            ex.controls,
        );
        let run = run_seed(&plan, 0, &mut plant, &mut ex.model(), &mut |_| {});
        let e = run.outcome.error.unwrap().to_string();
        assert!(e.contains("internal error") && e.contains("boom"), "{e}");
    }

    #[test]
    fn ramp_init_is_the_golden_one_and_uniform_depends_on_the_seed() {
        let ex = experiments::Experiment::get("room").unwrap();
        let mut e = room_experiment(Mode::Online);
        e.policy.init = Init::Ramp { step: 0.1 };
        let plan = Plan::new(e, info_of(&ex)).unwrap();
        let t = plan.initial_params(7);
        assert_eq!(t.len(), 18);
        assert!((t[17] - 1.8).abs() < 1e-12);
        let plan = Plan::new(room_experiment(Mode::Online), info_of(&ex)).unwrap();
        assert_ne!(plan.initial_params(0), plan.initial_params(1));
        assert_eq!(plan.initial_params(1), plan.initial_params(1));
        assert!(plan.initial_params(0).iter().all(|v| v.abs() <= 0.1));
    }
}
