//! [`FmuModel`]: the prediction [`Model`] of an FMU, through the host's
//! co-simulation view ([`CoSimulation`]): an FMI 2.0 Co-Simulation
//! instance, or a Model Exchange instance under the host's integrator
//! ([`fmu::host::MeDriver`]), or any other implementation.
//!
//! States are named Real outputs, controls named Real inputs, both resolved
//! once. One [`Model::step`] is: set the inputs, `fmi2DoStep(t, h)` (for
//! Model Exchange: integrate to t + h, events included), read the outputs. [`Model::save`]/[`Model::restore`] use
//! `fmi2GetFMUstate`/`fmi2SetFMUstate`. [`Model::set_state`] follows the
//! convention of `docs/plants.md`: `fmi2Reset`, `fmi2SetupExperiment` at the
//! current time, the user's parameters again, the `<state>_start`
//! parameters, then initialization.
//!
//! ```no_run
//! use qimpc::fmu_model::{FmuModel, FmuModelOptions};
//! use qimpc::model::Model;
//!
//! let fmu = fmu::host::Fmu::open("models/room.fmu").unwrap();
//! let mut m = FmuModel::new(&fmu, &["T1", "T2", "T3"], &["P1", "P2", "P3"],
//!                           FmuModelOptions::default()).unwrap();
//! let snapshot = m.save().unwrap();
//! let x1 = m.step(&[6.0, 6.0, 6.0]).unwrap();
//! m.restore(&snapshot).unwrap();
//! ```

use std::sync::Arc;

use fmu::desc::Value;
use fmu::host::{
    CoSimulation, Fmu, InstanceOptions, Interface, Refs, SavedState, SolverOptions, StepOutcome,
};

use crate::model::{Model, ModelError};

/// The most FMI 3.0 early returns one control step goes on after.
pub const MAX_EARLY_RETURNS: usize = 1000;

/// How to set up an [`FmuModel`].
#[derive(Debug, Clone, Default)]
pub struct FmuModelOptions {
    /// The communication step h (default: the `DefaultExperiment` stepSize).
    pub step_size: Option<f64>,
    /// The start time (default: the `DefaultExperiment` startTime, else 0).
    pub start_time: Option<f64>,
    /// Parameters and start values set before initialization, and again
    /// after every `set_state`.
    pub parameters: Vec<(String, Value)>,
    /// The instance name (default: the model identifier).
    pub instance_name: Option<String>,
    /// Co-Simulation or Model Exchange (default: CS where the FMU offers it).
    pub interface: Option<Interface>,
    /// The integrator for Model Exchange.
    pub solver: SolverOptions,
}

/// A saved [`FmuModel`]: the FMU state and the step count.
#[derive(Debug)]
pub struct FmuSnapshot {
    state: SavedState,
    steps: u64,
}

/// A [`Model`] driving one FMU instance.
pub struct FmuModel {
    inst: Box<dyn CoSimulation>,
    states: Refs<f64>,
    controls: Refs<f64>,
    /// The `<state>_start` parameter names, if the FMU has all of them.
    state_starts: Option<Vec<String>>,
    parameters: Vec<(String, Value)>,
    start_time: f64,
    h: f64,
    steps: u64,
    x: Vec<f64>,
    control_bounds: Vec<(f64, f64)>,
    /// (min, max) of each `<state>_start` parameter and its output.
    state_bounds: Vec<(f64, f64)>,
    control_nominals: Vec<f64>,
    state_nominals: Vec<f64>,
    /// The disturbances bound by [`Model::bind_disturbances`].
    disturbances: Option<Refs<f64>>,
}

impl std::fmt::Debug for FmuModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FmuModel")
            .field("instance", &self.inst.name())
            .field("states", &self.states.names())
            .field("controls", &self.controls.names())
            .field("t", &self.time())
            .finish()
    }
}

fn failed(t: f64, e: fmu::host::Error) -> ModelError {
    ModelError::Failed(format!("at t = {t}: {e}"))
}

impl FmuModel {
    /// Instantiates and initializes `fmu` with `states` (Real outputs) and
    /// `controls` (Real inputs), through [`FmuModelOptions::interface`].
    pub fn new(
        fmu: &Arc<Fmu>,
        states: &[&str],
        controls: &[&str],
        options: FmuModelOptions,
    ) -> Result<Self, ModelError> {
        let md = fmu.description();
        let interface = Interface::choose(md, options.interface)
            .map_err(|e| ModelError::Failed(format!("{}: {e}", md.model_name)))?;
        let name = options
            .instance_name
            .clone()
            .unwrap_or_else(|| md.co_simulation.model_identifier.clone());
        let start_time = options
            .start_time
            .or(md.default_experiment.as_ref().and_then(|d| d.start_time))
            .unwrap_or(0.0);
        // FMI 3.0: early returns allowed where the FMU may return early; a
        // control step goes on after them (see `step`).
        let instance_options = InstanceOptions {
            early_return: true,
            ..InstanceOptions::default()
        };
        let inst =
            fmu::host::instantiate(fmu, &name, &instance_options, interface, &options.solver)
                .map_err(|e| failed(start_time, e))?;
        Self::with_instance(inst, states, controls, options)
    }

    /// As [`FmuModel::new`] on an instantiated (not initialized) instance of
    /// any kind; `options.instance_name`, `interface` and `solver` are not used.
    pub fn with_instance(
        inst: Box<dyn CoSimulation>,
        states: &[&str],
        controls: &[&str],
        options: FmuModelOptions,
    ) -> Result<Self, ModelError> {
        let md = inst.description();
        let de = md.default_experiment.clone().unwrap_or_default();
        let start_time = options.start_time.or(de.start_time).unwrap_or(0.0);
        let h = options.step_size.or(de.step_size).ok_or_else(|| {
            ModelError::Failed(format!(
                "{}: no step size given and no DefaultExperiment stepSize",
                md.model_name
            ))
        })?;
        if !(h > 0.0 && h.is_finite()) {
            return Err(ModelError::Failed(format!(
                "{}: step size {h} is not positive",
                md.model_name
            )));
        }
        let resolve_err =
            |e: fmu::host::Error| ModelError::Failed(format!("{}: {e}", md.model_name));
        let states_refs = inst.real_refs(states).map_err(resolve_err)?;
        let controls_refs = inst.real_refs(controls).map_err(resolve_err)?;
        // An FMI 3.0 array stands for several values: name its elements.
        for (names, refs) in [(states, &states_refs), (controls, &controls_refs)] {
            if refs.len() != names.len() {
                let array = names
                    .iter()
                    .find(|n| md.variable(n).is_some_and(|v| v.size() != 1))
                    .unwrap_or(&"");
                return Err(ModelError::Failed(format!(
                    "{}: \"{array}\" is an array: name its elements ({array}[1], ...)",
                    md.model_name
                )));
            }
        }
        for (names, causality) in [
            (states, fmu::desc::Causality::Output),
            (controls, fmu::desc::Causality::Input),
        ] {
            for n in names {
                let v = md.variable_or_element(n).expect("resolved above");
                if v.causality != causality {
                    return Err(ModelError::Failed(format!(
                        "{}: \"{n}\" is {}, expected {causality}",
                        md.model_name, v.causality
                    )));
                }
            }
        }
        let state_starts: Option<Vec<String>> = states
            .iter()
            .map(|s| {
                let name = format!("{s}_start");
                md.variable(&name)
                    .filter(|v| v.ty == fmu::desc::VarType::Real)
                    .map(|_| name)
            })
            .collect();
        let control_bounds = controls
            .iter()
            .map(|n| {
                let v = md.variable_or_element(n).expect("resolved above");
                (
                    v.min.unwrap_or(f64::NEG_INFINITY),
                    v.max.unwrap_or(f64::INFINITY),
                )
            })
            .collect();
        let state_bounds = states
            .iter()
            .map(|s| {
                let start = md.variable(&format!("{s}_start"));
                let out = md.variable_or_element(s);
                let lo = [start.and_then(|v| v.min), out.and_then(|v| v.min)];
                let hi = [start.and_then(|v| v.max), out.and_then(|v| v.max)];
                (
                    lo.into_iter().flatten().fold(f64::NEG_INFINITY, f64::max),
                    hi.into_iter().flatten().fold(f64::INFINITY, f64::min),
                )
            })
            .collect();
        let nominal = |n: &&str| {
            md.variable_or_element(n)
                .and_then(|v| v.nominal)
                .unwrap_or(1.0)
        };
        let control_nominals = controls.iter().map(nominal).collect();
        let state_nominals = states.iter().map(nominal).collect();
        let mut model = Self {
            inst,
            x: vec![0.0; states.len()],
            states: states_refs,
            controls: controls_refs,
            state_starts,
            parameters: options.parameters,
            start_time,
            h,
            steps: 0,
            control_bounds,
            state_bounds,
            control_nominals,
            state_nominals,
            disturbances: None,
        };
        model.initialize(None)?;
        Ok(model)
    }

    /// Setup, parameters, optional `<state>_start` values, initialization.
    fn initialize(&mut self, x0: Option<&[f64]>) -> Result<(), ModelError> {
        let t = self.time();
        self.inst
            .setup_experiment(None, t, None)
            .map_err(|e| failed(t, e))?;
        for (name, value) in &self.parameters {
            self.inst.set_value(name, value).map_err(|e| failed(t, e))?;
        }
        if let (Some(x0), Some(starts)) = (x0, &self.state_starts) {
            for (name, &v) in starts.iter().zip(x0) {
                self.inst
                    .set_value(name, &Value::Real(v))
                    .map_err(|e| failed(t, e))?;
            }
        }
        self.inst
            .enter_initialization_mode()
            .map_err(|e| failed(t, e))?;
        self.inst
            .exit_initialization_mode()
            .map_err(|e| failed(t, e))?;
        Ok(())
    }

    /// The current communication point: start time + steps * h.
    pub fn time(&self) -> f64 {
        self.start_time + self.steps as f64 * self.h
    }

    /// The communication step h.
    pub fn step_size(&self) -> f64 {
        self.h
    }

    /// The `(min, max)` of each control from the description (infinite
    /// where not given).
    pub fn control_bounds(&self) -> &[(f64, f64)] {
        &self.control_bounds
    }

    /// The `nominal` of each control (1 where not given).
    pub fn control_nominals(&self) -> &[f64] {
        &self.control_nominals
    }

    /// The `nominal` of each state (1 where not given).
    pub fn state_nominals(&self) -> &[f64] {
        &self.state_nominals
    }

    /// Whether [`Model::set_state`] is supported (the FMU has a Real
    /// `<state>_start` parameter for every state).
    pub fn can_set_state(&self) -> bool {
        self.state_starts.is_some()
    }

    /// The instance, for anything else.
    pub fn instance_mut(&mut self) -> &mut dyn CoSimulation {
        self.inst.as_mut()
    }

    /// `snapshot` as bytes (the FMU's serialized state and the step
    /// count), for a state that leaves the process (an FMU state of a
    /// controller FMU that drives this model).
    pub fn serialize(&mut self, snapshot: &FmuSnapshot) -> Result<Vec<u8>, ModelError> {
        let t = self.time();
        let mut bytes = snapshot.steps.to_le_bytes().to_vec();
        let state = self
            .inst
            .serialize_state(&snapshot.state)
            .map_err(|e| failed(t, e))?;
        bytes.extend_from_slice(&state);
        Ok(bytes)
    }

    /// The snapshot [`FmuModel::serialize`] wrote into `bytes`.
    pub fn deserialize(&mut self, bytes: &[u8]) -> Result<FmuSnapshot, ModelError> {
        let t = self.time();
        let (steps, state) = bytes.split_first_chunk::<8>().ok_or_else(|| {
            ModelError::Failed("a serialized model state of under 8 bytes".into())
        })?;
        let state = self
            .inst
            .deserialize_state(state)
            .map_err(|e| failed(t, e))?;
        Ok(FmuSnapshot {
            state,
            steps: u64::from_le_bytes(*steps),
        })
    }

    fn read_state(&mut self) -> Result<Vec<f64>, ModelError> {
        let t = self.time();
        self.inst
            .get_real(&self.states, &mut self.x)
            .map_err(|e| failed(t, e))?;
        if let Some((i, &v)) = self.x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ModelError::NonFinite {
                name: self.states.names()[i].clone(),
                value: v,
            });
        }
        Ok(self.x.clone())
    }
}

impl Model for FmuModel {
    type Snapshot = FmuSnapshot;

    fn state_names(&self) -> Vec<String> {
        self.states.names().to_vec()
    }

    fn control_names(&self) -> Vec<String> {
        self.controls.names().to_vec()
    }

    fn state(&mut self) -> Result<Vec<f64>, ModelError> {
        self.read_state()
    }

    fn set_state(&mut self, x: &[f64]) -> Result<(), ModelError> {
        if x.len() != self.states.len() {
            return Err(ModelError::Failed(format!(
                "set_state: {} values for {} states",
                x.len(),
                self.states.len()
            )));
        }
        if self.state_starts.is_none() {
            let missing: Vec<String> = self
                .states
                .names()
                .iter()
                .map(|s| format!("{s}_start"))
                .filter(|n| self.inst.description().variable(n).is_none())
                .collect();
            return Err(ModelError::Unsupported(format!(
                "set_state on {}: the FMU has no Real parameter {}",
                self.inst.description().model_name,
                missing.join(", ")
            )));
        }
        let t = self.time();
        self.inst.reset().map_err(|e| failed(t, e))?;
        self.initialize(Some(x))
    }

    fn step(&mut self, u: &[f64]) -> Result<Vec<f64>, ModelError> {
        let t = self.time();
        self.inst
            .set_real(&self.controls, u)
            .map_err(|e| failed(t, e))?;
        // An FMI 3.0 early return ends the step before t + h: the control
        // step goes on from there with the same inputs (a bounded number of
        // times, each making progress).
        let end = t + self.h;
        let mut now = t;
        // The first call steps by h itself, as every fixed-step master does
        // ((t + h) - t is not h in floating point); after an early return,
        // what is left of the step.
        let mut h = self.h;
        for _ in 0..=MAX_EARLY_RETURNS {
            match self.inst.do_step(now, h).map_err(|e| failed(now, e))? {
                StepOutcome::Done => {
                    self.steps += 1;
                    return self.read_state();
                }
                StepOutcome::ReturnedEarly {
                    last_successful_time,
                } => {
                    if !(last_successful_time > now && last_successful_time < end) {
                        return Err(ModelError::Failed(format!(
                            "at t = {now}: the FMU returned early at t = {last_successful_time}, \
                             outside ({now}, {end})"
                        )));
                    }
                    now = last_successful_time;
                    h = end - now;
                }
                StepOutcome::Discarded => {
                    return Err(ModelError::Failed(format!(
                        "at t = {now}: the FMU discarded the step (h = {h})"
                    )));
                }
                StepOutcome::Terminated {
                    last_successful_time,
                } => {
                    return Err(ModelError::Failed(format!(
                        "at t = {now}: the FMU terminated the simulation at t = {last_successful_time}"
                    )));
                }
            }
        }
        Err(ModelError::Failed(format!(
            "at t = {t}: the FMU returned early more than {MAX_EARLY_RETURNS} times in one step of {}",
            self.h
        )))
    }

    fn save(&mut self) -> Result<FmuSnapshot, ModelError> {
        let t = self.time();
        let state = self.inst.get_state().map_err(|e| failed(t, e))?;
        Ok(FmuSnapshot {
            state,
            steps: self.steps,
        })
    }

    fn restore(&mut self, snapshot: &FmuSnapshot) -> Result<(), ModelError> {
        let t = self.time();
        self.inst
            .set_state(&snapshot.state)
            .map_err(|e| failed(t, e))?;
        self.steps = snapshot.steps;
        Ok(())
    }

    fn control_limits(&self) -> Vec<(f64, f64)> {
        self.control_bounds.clone()
    }

    fn state_limits(&self) -> Vec<(f64, f64)> {
        self.state_bounds.clone()
    }

    /// Disturbances are Real inputs that are not controls, or tunable
    /// parameters (FMI 2.0 sets no other variable while stepping).
    fn bind_disturbances(&mut self, names: &[String]) -> Result<(), ModelError> {
        let md = self.inst.description();
        let controls = self.controls.names();
        for n in names {
            crate::problem::check_disturbance(md, controls, n).map_err(ModelError::Failed)?;
        }
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let refs = self
            .inst
            .real_refs(&names)
            .map_err(|e| ModelError::Failed(format!("{}: {e}", md.model_name)))?;
        self.disturbances = Some(refs);
        Ok(())
    }

    fn set_disturbances(&mut self, values: &[f64]) -> Result<(), ModelError> {
        let t = self.time();
        match &self.disturbances {
            Some(refs) => self.inst.set_real(refs, values).map_err(|e| failed(t, e)),
            None if values.is_empty() => Ok(()),
            None => Err(ModelError::Failed(
                "set_disturbances before bind_disturbances".into(),
            )),
        }
    }
}
