//! Kind `receding`: QI-MPC itself inside the FMU. The resources hold,
//! beside the spec and the policy, the run's resolved experiment
//! ([`EXPERIMENT_FILE`], what `qimpc-cosim --print-config` writes) and the
//! prediction model FMU ([`MODEL_FILE`]). At instantiation the controller
//! builds the problem through the run's own code ([`Plan::new`] on the
//! experiment and the model's description, [`Plan::start_from`] the
//! policy) and instantiates the prediction model with the host, as a run
//! does (the same [`FmuModel`] inside the same wrappers).
//!
//! At a communication point the outputs, read after the inputs x were set,
//! are the first control of [`RecedingStep::solve`] from x at the
//! *committed* state (parameters, optimiser, u_prev, k, the prediction
//! model): the result is kept until an input changes (reading again does
//! not optimise again; new inputs re-solve from the same committed state).
//! `fmi2DoStep` commits it: the parameters and the optimiser move on, the
//! prediction model steps in lockstep with u, k += 1. An FMU state carries
//! all of it, the solve kept included, as plain numbers.
//!
//! Communication steps may be shorter than the control step dt (its
//! `DefaultExperiment` stepSize): the control is sampled at the first
//! communication point at or after each control instant t0 + k dt (at the
//! instants themselves when the steps land on them, as with h = dt or any
//! h dividing it) and held through the sub-steps that follow (new inputs
//! do not solve again); the step that reaches or passes the next instant
//! commits it. A step longer than dt, which would pass an instant
//! unsampled, is refused with the step it may take. So
//! `canHandleVariableCommunicationStepSize="true"` holds for every h <= dt
//! (the Compliance Checker's default 0.04 s on a 0.1 s controller runs).

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use fmu::desc::Value;
use fmu::host::Fmu;
use qimpc::experiment::Experiment;
use qimpc::fmu_model::{FmuModel, FmuModelOptions};
use qimpc::model::Model;
use qimpc::mpc::runner::Plan;
use qimpc::mpc::{Problem, RecedingSettings, RecedingStep, sync};
use qimpc::optim::Optimizer;
use qimpc::policy_file::PolicyFile;
use qimpc::problem::ScenarioModel;
use qimpc::run::init_policy::plant_ref;
use qimpc::run::interrupt::Interruptible;
use qimpc::run::plant;
use qimpc::vqc::VqcPolicy;

use crate::spec::{EXPERIMENT_FILE, MODEL_FILE, POLICY_FILE};

/// The prediction model as a run builds it.
type Prediction = ScenarioModel<Interruptible<FmuModel>>;

/// What the controller keeps between communication points.
#[derive(Debug, Clone, PartialEq)]
struct Committed {
    step: RecedingStep,
    /// The optimiser's state ([`Optimizer::save_state`]).
    opt: Vec<f64>,
    /// The prediction model's serialized state ([`FmuModel::serialize`]).
    model: Vec<u8>,
}

/// A solve kept until the inputs change or a step commits it.
#[derive(Debug, Clone, PartialEq)]
struct Pending {
    /// The inputs it was solved from.
    x: Vec<f64>,
    /// The parameters after it.
    params: Vec<f64>,
    /// The optimiser after it.
    opt: Vec<f64>,
    /// The control.
    u: Vec<f64>,
    /// J of the iterate kept.
    loss: f64,
}

/// The receding-horizon controller of one FMU instance.
pub struct Receding {
    problem: Problem,
    settings: RecedingSettings,
    policy: VqcPolicy,
    opt: Box<dyn Optimizer>,
    model: Prediction,
    /// The model in the committed state (restored before every solve).
    base: <Prediction as Model>::Snapshot,
    committed: Committed,
    /// The committed state after loading (`fmi2Reset`).
    initial: Committed,
    pending: Option<Pending>,
    /// The model's state after loading: the inputs' start values.
    x0: Vec<f64>,
    /// The model failed to go back to its initial state in `fmi2Reset`.
    broken: Option<String>,
    /// Optimisations run so far (for tests: a solve kept is not repeated).
    solves: u64,
    /// Time since the last control instant t0 + k dt (s), in [0, dt).
    elapsed: f64,
    /// The solve kept is held (a sub-step has passed since it was made):
    /// new inputs do not solve again until the next control instant.
    hold: bool,
}

fn fail(what: &Path) -> impl Fn(String) -> String + '_ {
    move |e| format!("{}: {e}", what.display())
}

impl Receding {
    /// The controller in the resources folder `dir` running `policy`.
    pub fn load(dir: &Path, policy: &PolicyFile) -> Result<Self, String> {
        let path = dir.join(EXPERIMENT_FILE);
        let origin = path.display().to_string();
        let text = fmu::limits::read_to_string_limited(&path, 1 << 24).map_err(|e| {
            format!(
                "{origin}: {e} (a receding controller needs the run's experiment beside its policy)"
            )
        })?;
        let experiment = Experiment::parse(&text, &origin).map_err(|e| e.to_string())?;
        qimpc::mpc::receding::fmu_can_carry(&experiment).map_err(|e| format!("{origin}: {e}"))?;
        let model_path = dir.join(MODEL_FILE);
        let fmu = Fmu::open(&model_path).map_err(|e| fail(&model_path)(e.to_string()))?;
        let md = fmu.description();
        let info =
            plant::plant_info(md, &experiment).map_err(|e| fail(&model_path)(e.to_string()))?;
        // The sizes first, as a run checks them: nothing is built beyond them.
        let steps = experiment.steps.or(info.steps).unwrap_or(1);
        let policy_path = dir.join(POLICY_FILE);
        crate::resources::check_experiment(&experiment, policy, &policy_path, steps, &origin)?;
        let mut plan = Plan::new(experiment, info).map_err(|e| format!("{origin}: {e}"))?;
        policy
            .check_plant(
                &dir.join(POLICY_FILE).display().to_string(),
                &plant_ref(md),
                &plan.info.states,
                &plan.info.controls,
            )
            .map_err(|e| e.to_string())?;
        plan.start_from(policy.clone());
        // The run's prediction model: the plant's parameters, then
        // model_parameters on top.
        let e = &plan.experiment;
        let mut parameters = plant::parameters(md, e).map_err(|e| format!("{origin}: {e}"))?;
        let only_model = Experiment {
            parameters: e.model_parameters.clone(),
            ..Experiment::default()
        };
        for (name, value) in
            plant::parameters(md, &only_model).map_err(|e| format!("{origin}: {e}"))?
        {
            parameters.retain(|(n, _): &(String, Value)| *n != name);
            parameters.push((name, value));
        }
        let s: Vec<&str> = plan.info.states.iter().map(String::as_str).collect();
        let c: Vec<&str> = plan.info.controls.iter().map(String::as_str).collect();
        let options = FmuModelOptions {
            step_size: Some(plan.problem.dt),
            start_time: Some(plan.info.start_time),
            parameters,
            instance_name: Some("prediction".into()),
            ..FmuModelOptions::default()
        };
        let inner =
            FmuModel::new(&fmu, &s, &c, options).map_err(|e| fail(&model_path)(e.to_string()))?;
        let never = Arc::new(AtomicBool::new(false));
        let mut model =
            ScenarioModel::prediction(Interruptible::new(inner, never), &plan.problem.scenario)
                .map_err(|e| fail(&model_path)(e.to_string()))?;
        let x0 = model
            .state()
            .map_err(|e| fail(&model_path)(e.to_string()))?;
        let settings = plan.experiment.receding.clone();
        let theta = plan.initial_params(0);
        let opt = plan
            .experiment
            .mode_optimizer()
            .build(theta.len() * settings.parameter_sets());
        let pi = plan.policy(0).map_err(|e| format!("{origin}: {e}"))?;
        let base = model.save().map_err(|e| fail(&model_path)(e.to_string()))?;
        let m = model.inner_mut().inner_mut();
        let bytes = m
            .save()
            .and_then(|snap| m.serialize(&snap))
            .map_err(|e| fail(&model_path)(e.to_string()))?;
        let committed = Committed {
            step: RecedingStep::new(&theta, &plan.problem, &settings),
            opt: opt.save_state(),
            model: bytes,
        };
        let this = Self {
            problem: plan.problem.clone(),
            settings,
            policy: pi,
            initial: committed.clone(),
            committed,
            opt,
            model,
            base,
            pending: None,
            x0,
            broken: None,
            solves: 0,
            elapsed: 0.0,
            hold: false,
        };
        Ok(this)
    }

    /// The prediction model's start state (the inputs' start values).
    pub fn initial_state(&self) -> &[f64] {
        &self.x0
    }

    /// The communication step the controller predicts with (s).
    pub fn step_size(&self) -> f64 {
        self.problem.dt
    }

    /// The control step k of the committed state.
    pub fn step_index(&self) -> usize {
        self.committed.step.k
    }

    /// The optimisations run so far.
    pub fn solves(&self) -> u64 {
        self.solves
    }

    /// J over the horizon of the solve kept, if any.
    pub fn last_loss(&self) -> Option<f64> {
        self.pending.as_ref().map(|p| p.loss)
    }

    fn fmu_model(&mut self) -> &mut FmuModel {
        self.model.inner_mut().inner_mut()
    }

    /// The model's current state, serialized.
    fn serialize_model(&mut self) -> Result<Vec<u8>, String> {
        let m = self.fmu_model();
        let snap = m.save().map_err(|e| e.to_string())?;
        m.serialize(&snap).map_err(|e| e.to_string())
    }

    /// Puts the model in the serialized state `bytes` and takes it as the base.
    fn restore_model(&mut self, bytes: &[u8]) -> Result<(), String> {
        let m = self.fmu_model();
        let snap = m.deserialize(bytes).map_err(|e| e.to_string())?;
        m.restore(&snap).map_err(|e| e.to_string())?;
        self.base = self.model.save().map_err(|e| e.to_string())?;
        Ok(())
    }

    /// The control from the measured `x` at the committed state, with
    /// theta_0 = `theta` at control step 0.
    pub fn control(&mut self, x: &[f64], theta: &[f64]) -> Result<&[f64], String> {
        if let Some(e) = &self.broken {
            return Err(e.clone());
        }
        let fresh = |p: &Pending| {
            p.x.len() == x.len() && p.x.iter().zip(x).all(|(a, b)| a.to_bits() == b.to_bits())
        };
        // Between control instants the control of the last one is held.
        let held = self.hold && self.pending.is_some();
        if !held && !self.pending.as_ref().is_some_and(fresh) {
            self.pending = None;
            if self.committed.step.k == 0 {
                // theta_0: the (fixed) parameters of the FMU.
                self.committed.step = RecedingStep::new(theta, &self.problem, &self.settings);
            }
            let mut step = self.committed.step.clone();
            self.opt.restore_state(&self.committed.opt)?;
            self.model
                .restore(&self.base)
                .map_err(|e| format!("prediction model: {e}"))?;
            let solved = qimpc::sim::threads::single_threaded(|| {
                step.solve(
                    &mut self.model,
                    &mut self.policy,
                    self.opt.as_mut(),
                    &self.problem,
                    &self.settings,
                    x,
                )
            })
            .map_err(|e| e.to_string())?;
            self.solves += 1;
            self.pending = Some(Pending {
                x: x.to_vec(),
                params: step.params,
                opt: self.opt.save_state(),
                u: solved.u,
                loss: solved.loss,
            });
        }
        Ok(&self.pending.as_ref().expect("solved above").u)
    }

    /// Time since the last control instant t0 + k dt (s; 0 at one).
    pub fn elapsed(&self) -> f64 {
        self.elapsed
    }

    /// A communication step of `h` (at most the control step dt) from the
    /// inputs `x`. The control is sampled at the first communication point
    /// at or after each control instant t0 + k dt (exactly at the instants
    /// when the steps land on them): the solve made there (by
    /// [`Receding::control`]) is held through the sub-steps that follow;
    /// the step that reaches or passes the next instant commits it (the
    /// prediction model steps dt with its control, on to step k + 1) and
    /// the next read solves again. A step longer than dt would pass an
    /// instant unsampled: it is refused, nothing changed.
    pub fn commit(&mut self, x: &[f64], theta: &[f64], h: f64) -> Result<(), String> {
        let dt = self.problem.dt;
        let tol = 1e-9 * dt;
        if h > dt + tol {
            return Err(format!(
                "communicationStepSize {h} is longer than the control step {dt} s (its \
                 DefaultExperiment stepSize): the controller solves at every control \
                 instant, at most one per step; step with h <= {dt}"
            ));
        }
        let left = dt - self.elapsed;
        self.control(x, theta)?;
        if h < left - tol {
            // A sub-step: the control is held.
            self.elapsed += h;
            self.hold = true;
            return Ok(());
        }
        // The solve was made from the inputs at the control instant.
        let p = self.pending.take().expect("solved above");
        let k = self.committed.step.k;
        let u_prev = self.committed.step.u_prev.clone();
        let model = &mut self.model;
        let stepped = (|| {
            model.restore(&self.base)?;
            model.begin_step(k, &p.x, &u_prev)?;
            sync(model, &p.x)?;
            model.step(&p.u)
        })();
        if let Err(e) = stepped {
            // Back to the committed state, the solve kept: the step can be retried.
            let bytes = self.committed.model.clone();
            let _ = self.restore_model(&bytes);
            self.pending = Some(p);
            return Err(format!("control step {k}: prediction model: {e}"));
        }
        let mut step = RecedingStep {
            params: p.params,
            ..self.committed.step.clone()
        };
        step.advance(&p.u);
        let bytes = self.serialize_model()?;
        self.base = self.model.save().map_err(|e| e.to_string())?;
        self.committed = Committed {
            step,
            opt: p.opt,
            model: bytes,
        };
        // Past the instant by what the step overshot it (0 when it landed).
        self.elapsed = if h > left + tol {
            (h - left).min(dt - tol)
        } else {
            0.0
        };
        self.hold = false;
        Ok(())
    }

    /// Everything as plain numbers: the committed state and the solve kept.
    pub fn save(&self) -> Vec<f64> {
        let c = &self.committed;
        let mut v = vec![
            c.step.k as f64,
            self.elapsed,
            f64::from(u8::from(self.hold)),
        ];
        put(&mut v, &c.step.u_prev);
        put(&mut v, &c.step.params);
        put(&mut v, &c.opt);
        put(&mut v, &bytes_to_f64(&c.model));
        match &self.pending {
            None => v.push(0.0),
            Some(p) => {
                v.push(1.0);
                put(&mut v, &p.x);
                put(&mut v, &p.params);
                put(&mut v, &p.opt);
                put(&mut v, &p.u);
                v.push(p.loss);
            }
        }
        v
    }

    /// Restores what [`Receding::save`] gave.
    pub fn restore(&mut self, state: &[f64]) -> Result<(), String> {
        let mut r = Reader { s: state, at: 0 };
        let k = r.count()?;
        let elapsed = r.one()?;
        if !(elapsed >= 0.0 && elapsed < self.problem.dt) {
            return Err(format!(
                "controller state: {elapsed} s into a control period of {} s",
                self.problem.dt
            ));
        }
        let hold = match r.count()? {
            0 => false,
            1 => true,
            n => return Err(format!("controller state: hold flag {n}, not 0 or 1")),
        };
        let c = &self.initial;
        let u_prev = r.take(Some(c.step.u_prev.len()), "u_prev")?;
        let params = r.take(Some(c.step.params.len()), "parameters")?;
        let opt = r.take(Some(c.opt.len()), "optimiser state")?;
        let model = f64_to_bytes(&r.take(None, "model state")?)?;
        let pending = match r.count()? {
            0 => None,
            1 => Some(Pending {
                x: r.take(Some(self.x0.len()), "inputs")?,
                params: r.take(Some(params.len()), "solved parameters")?,
                opt: r.take(Some(opt.len()), "solved optimiser state")?,
                u: r.take(Some(u_prev.len()), "control")?,
                loss: r.one()?,
            }),
            n => return Err(format!("controller state: solve flag {n}, not 0 or 1")),
        };
        if hold && pending.is_none() {
            return Err("controller state: a control held without its solve".into());
        }
        if r.at != state.len() {
            return Err(format!(
                "controller state: {} values, {} read",
                state.len(),
                r.at
            ));
        }
        self.restore_model(&model)?;
        self.committed = Committed {
            step: RecedingStep { params, u_prev, k },
            opt,
            model,
        };
        self.pending = pending;
        self.elapsed = elapsed;
        self.hold = hold;
        self.broken = None;
        Ok(())
    }

    /// Back to the state after loading.
    pub fn reset(&mut self) {
        let initial = self.initial.clone();
        self.broken = self
            .restore_model(&initial.model)
            .err()
            .map(|e| format!("fmi2Reset: the prediction model did not go back: {e}"));
        self.committed = initial;
        self.pending = None;
        self.elapsed = 0.0;
        self.hold = false;
    }
}

/// Appends `values` with their length first.
fn put(v: &mut Vec<f64>, values: &[f64]) {
    v.push(values.len() as f64);
    v.extend_from_slice(values);
}

/// Bytes packed eight to a number (little-endian bit patterns), the byte
/// count first.
fn bytes_to_f64(bytes: &[u8]) -> Vec<f64> {
    let mut v = vec![bytes.len() as f64];
    v.extend(bytes.chunks(8).map(|c| {
        let mut b = [0u8; 8];
        b[..c.len()].copy_from_slice(c);
        f64::from_bits(u64::from_le_bytes(b))
    }));
    v
}

fn f64_to_bytes(v: &[f64]) -> Result<Vec<u8>, String> {
    let (&n, words) = v.split_first().ok_or("controller state: no model state")?;
    let n = count(n)?;
    if n.div_ceil(8) != words.len() {
        return Err(format!(
            "controller state: a model state of {n} bytes in {} words",
            words.len()
        ));
    }
    let mut bytes: Vec<u8> = words
        .iter()
        .flat_map(|w| w.to_bits().to_le_bytes())
        .collect();
    bytes.truncate(n);
    Ok(bytes)
}

fn count(v: f64) -> Result<usize, String> {
    if v >= 0.0 && v.fract() == 0.0 && v < 2f64.powi(53) {
        Ok(v as usize)
    } else {
        Err(format!("controller state: {v} is not a count"))
    }
}

/// Reads what [`Receding::save`] wrote.
struct Reader<'a> {
    s: &'a [f64],
    at: usize,
}

impl Reader<'_> {
    fn one(&mut self) -> Result<f64, String> {
        let v = *self.s.get(self.at).ok_or("controller state: cut short")?;
        self.at += 1;
        Ok(v)
    }
    fn count(&mut self) -> Result<usize, String> {
        let v = self.one()?;
        count(v)
    }
    /// A length-prefixed block (of `want` values when given).
    fn take(&mut self, want: Option<usize>, what: &str) -> Result<Vec<f64>, String> {
        let n = self.count()?;
        if let Some(w) = want.filter(|w| *w != n) {
            return Err(format!(
                "controller state: {what} of {n} values, this controller has {w}"
            ));
        }
        let end = self.at + n;
        let block = self
            .s
            .get(self.at..end)
            .ok_or_else(|| format!("controller state: {what} cut short"))?;
        self.at = end;
        Ok(block.to_vec())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_survive_the_trip_through_numbers() {
        for n in [0usize, 1, 7, 8, 9, 23] {
            let bytes: Vec<u8> = (0..n).map(|i| (i * 37 % 256) as u8).collect();
            assert_eq!(f64_to_bytes(&bytes_to_f64(&bytes)).unwrap(), bytes);
        }
        // NaN bit patterns are kept as they are.
        let nan = [0xffu8; 8];
        assert_eq!(f64_to_bytes(&bytes_to_f64(&nan)).unwrap(), nan);
        assert!(f64_to_bytes(&[9.0, 0.0]).unwrap_err().contains("9 bytes"));
        assert!(f64_to_bytes(&[-1.0]).unwrap_err().contains("not a count"));
    }
}
