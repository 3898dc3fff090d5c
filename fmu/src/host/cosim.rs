//! [`CoSimulation`]: the one view of an instance that `simulate` and the
//! controller drive, whatever the FMU is underneath.
//!
//! An FMI 2.0 Co-Simulation [`Instance`] implements it directly; a Model
//! Exchange instance implements it through [`MeDriver`](super::MeDriver),
//! which integrates the FMU's derivatives from one communication point to
//! the next (events included). Other kinds (FMI 3.0) implement it too.
//! The trait is object safe: callers hold a `Box<dyn CoSimulation>`.

use std::any::Any;

use crate::desc::{ModelDescription, Value};

use super::{Error, FmuState, Instance, Refs, StepOutcome};

/// A saved instance state, opaque to the caller: each [`CoSimulation`]
/// puts in what it needs to come back exactly (an FMI 2.0 CS instance its
/// `fmi2FMUstate`; the ME driver the FMU state plus its integrator memory).
pub struct SavedState {
    inner: Box<dyn Any + Send>,
}

impl std::fmt::Debug for SavedState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SavedState")
    }
}

impl SavedState {
    /// Wraps what an implementation saves.
    pub fn new<T: Any + Send>(state: T) -> Self {
        Self {
            inner: Box::new(state),
        }
    }

    /// The saved value, if it is a `T` (else the state is another
    /// implementation's: [`Error::Foreign`]).
    pub fn get<T: Any>(&self) -> Result<&T, Error> {
        self.inner.downcast_ref().ok_or(Error::Foreign("FMU state"))
    }

    /// As [`SavedState::get`], mutably.
    pub fn get_mut<T: Any>(&mut self) -> Result<&mut T, Error> {
        self.inner.downcast_mut().ok_or(Error::Foreign("FMU state"))
    }
}

/// What a co-simulation driver needs of an instance: the FMI 2.0 CS
/// calling sequence (setup, initialization, step, terminate, reset), values
/// by name and by pre-resolved [`Refs`], and FMU states.
///
/// Errors are the host's [`Error`]; a method an FMU cannot do (a state
/// without `canGetAndSetFMUstate`) is [`Error::Unsupported`].
pub trait CoSimulation: Send {
    /// The instance name.
    fn name(&self) -> &str;
    /// The model description the instance was made from.
    fn description(&self) -> &ModelDescription;
    /// The last lines the FMU logged, oldest first.
    fn last_log(&self) -> Vec<String>;

    /// Resolves Real variables by name, once, for [`CoSimulation::set_real`]
    /// and [`CoSimulation::get_real`].
    fn real_refs(&self, names: &[&str]) -> Result<Refs<f64>, Error>;
    /// Resolves Integer (or Enumeration) variables by name.
    fn integer_refs(&self, names: &[&str]) -> Result<Refs<i32>, Error>;
    /// Resolves Boolean variables by name.
    fn boolean_refs(&self, names: &[&str]) -> Result<Refs<bool>, Error>;

    /// `SetupExperiment`.
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), Error>;
    /// `EnterInitializationMode`.
    fn enter_initialization_mode(&mut self) -> Result<(), Error>;
    /// `ExitInitializationMode` (for Model Exchange: also the initial event
    /// iteration and the switch to continuous-time mode).
    fn exit_initialization_mode(&mut self) -> Result<(), Error>;
    /// `Terminate`.
    fn terminate(&mut self) -> Result<(), Error>;
    /// `Reset`: back to the instantiated state.
    fn reset(&mut self) -> Result<(), Error>;
    /// Whether initialization is done (and no reset or terminate since).
    fn is_stepping(&self) -> bool;

    /// Sets a start value, parameter or input by name, checking type and phase.
    fn set_value(&mut self, name: &str, value: &Value) -> Result<(), Error>;
    /// Parses `text` for the variable's type and sets it.
    fn set_value_str(&mut self, name: &str, text: &str) -> Result<(), Error>;
    /// Reads any variable by name.
    fn get_value(&mut self, name: &str) -> Result<Value, Error>;

    /// Sets Reals through handles.
    fn set_real(&mut self, refs: &Refs<f64>, values: &[f64]) -> Result<(), Error>;
    /// Reads Reals through handles.
    fn get_real(&mut self, refs: &Refs<f64>, out: &mut [f64]) -> Result<(), Error>;
    /// Reads Integers through handles.
    fn get_integer(&mut self, refs: &Refs<i32>, out: &mut [i32]) -> Result<(), Error>;
    /// Reads Booleans through handles.
    fn get_boolean(&mut self, refs: &Refs<bool>, out: &mut [bool]) -> Result<(), Error>;
    /// Sets Reals on raw value references (input tables).
    fn set_real_vrs(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), Error>;
    /// Sets Integers on raw value references (input tables).
    fn set_integer_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error>;
    /// Sets Booleans (0 or 1) on raw value references (input tables).
    fn set_boolean_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error>;

    /// Advances from communication point `t` by `h`.
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepOutcome, Error>;
    /// Whether the step may differ from one call to the next
    /// (`canHandleVariableCommunicationStepSize`; always for Model Exchange).
    fn can_handle_variable_step(&self) -> bool;

    /// Saves the instance state.
    fn get_state(&mut self) -> Result<SavedState, Error>;
    /// Restores a state saved from this instance.
    fn set_state(&mut self, state: &SavedState) -> Result<(), Error>;
    /// Serializes a saved state to bytes.
    fn serialize_state(&mut self, state: &SavedState) -> Result<Vec<u8>, Error>;
    /// Restores bytes from [`CoSimulation::serialize_state`] into a state.
    fn deserialize_state(&mut self, bytes: &[u8]) -> Result<SavedState, Error>;
}

impl CoSimulation for Instance {
    fn name(&self) -> &str {
        Instance::name(self)
    }
    fn description(&self) -> &ModelDescription {
        self.fmu().description()
    }
    fn last_log(&self) -> Vec<String> {
        Instance::last_log(self)
    }
    fn real_refs(&self, names: &[&str]) -> Result<Refs<f64>, Error> {
        self.fmu().real_refs(names)
    }
    fn integer_refs(&self, names: &[&str]) -> Result<Refs<i32>, Error> {
        self.fmu().integer_refs(names)
    }
    fn boolean_refs(&self, names: &[&str]) -> Result<Refs<bool>, Error> {
        self.fmu().boolean_refs(names)
    }
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), Error> {
        Instance::setup_experiment(self, tolerance, start_time, stop_time)
    }
    fn enter_initialization_mode(&mut self) -> Result<(), Error> {
        Instance::enter_initialization_mode(self)
    }
    fn exit_initialization_mode(&mut self) -> Result<(), Error> {
        Instance::exit_initialization_mode(self)
    }
    fn terminate(&mut self) -> Result<(), Error> {
        Instance::terminate(self)
    }
    fn reset(&mut self) -> Result<(), Error> {
        Instance::reset(self)
    }
    fn is_stepping(&self) -> bool {
        Instance::is_stepping(self)
    }
    fn set_value(&mut self, name: &str, value: &Value) -> Result<(), Error> {
        Instance::set_value(self, name, value)
    }
    fn set_value_str(&mut self, name: &str, text: &str) -> Result<(), Error> {
        Instance::set_value_str(self, name, text)
    }
    fn get_value(&mut self, name: &str) -> Result<Value, Error> {
        Instance::get_value(self, name)
    }
    fn set_real(&mut self, refs: &Refs<f64>, values: &[f64]) -> Result<(), Error> {
        Instance::set_real(self, refs, values)
    }
    fn get_real(&mut self, refs: &Refs<f64>, out: &mut [f64]) -> Result<(), Error> {
        Instance::get_real(self, refs, out)
    }
    fn get_integer(&mut self, refs: &Refs<i32>, out: &mut [i32]) -> Result<(), Error> {
        Instance::get_integer(self, refs, out)
    }
    fn get_boolean(&mut self, refs: &Refs<bool>, out: &mut [bool]) -> Result<(), Error> {
        Instance::get_boolean(self, refs, out)
    }
    fn set_real_vrs(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), Error> {
        Instance::set_real_vrs(self, vrs, values)
    }
    fn set_integer_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error> {
        Instance::set_integer_vrs(self, vrs, values)
    }
    fn set_boolean_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error> {
        Instance::set_boolean_vrs(self, vrs, values)
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepOutcome, Error> {
        Instance::do_step(self, t, h)
    }
    fn can_handle_variable_step(&self) -> bool {
        self.fmu()
            .description()
            .co_simulation
            .can_handle_variable_communication_step_size
    }
    fn get_state(&mut self) -> Result<SavedState, Error> {
        Ok(SavedState::new(self.get_fmu_state()?))
    }
    fn set_state(&mut self, state: &SavedState) -> Result<(), Error> {
        self.set_fmu_state(state.get::<FmuState>()?)
    }
    fn serialize_state(&mut self, state: &SavedState) -> Result<Vec<u8>, Error> {
        self.serialize_fmu_state(state.get::<FmuState>()?)
    }
    fn deserialize_state(&mut self, bytes: &[u8]) -> Result<SavedState, Error> {
        Ok(SavedState::new(self.deserialize_fmu_state(bytes)?))
    }
}

/// The FMI interface an FMU is driven through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interface {
    /// Co-Simulation: the FMU steps itself.
    CoSimulation,
    /// Model Exchange: the host integrates ([`MeDriver`](super::MeDriver)).
    ModelExchange,
}

impl Interface {
    /// Parses `cs` or `me`.
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "cs" => Some(Self::CoSimulation),
            "me" => Some(Self::ModelExchange),
            _ => None,
        }
    }

    /// `cs` or `me`.
    pub fn name(self) -> &'static str {
        match self {
            Self::CoSimulation => "cs",
            Self::ModelExchange => "me",
        }
    }

    /// The interface to use: `requested` if the FMU has it, else
    /// Co-Simulation where the FMU offers it, else Model Exchange.
    pub fn choose(md: &ModelDescription, requested: Option<Self>) -> Result<Self, Error> {
        match requested {
            Some(Self::CoSimulation) if !md.has_co_simulation => Err(Error::Unsupported(
                "Co-Simulation (the FMU has no <CoSimulation> element; use --interface me)",
            )),
            Some(Self::ModelExchange) if !md.has_model_exchange => Err(Error::Unsupported(
                "Model Exchange (the FMU has no <ModelExchange> element; use --interface cs)",
            )),
            Some(i) => Ok(i),
            None if md.has_co_simulation => Ok(Self::CoSimulation),
            None => Ok(Self::ModelExchange),
        }
    }
}

/// Instantiates `fmu` through `interface` as a [`CoSimulation`]: the FMI
/// 2.0 CS instance itself, or a [`MeDriver`](super::MeDriver) with `solver`
/// over a Model Exchange instance.
pub fn instantiate(
    fmu: &std::sync::Arc<super::Fmu>,
    name: &str,
    options: &super::InstanceOptions,
    interface: Interface,
    solver: &super::SolverOptions,
) -> Result<Box<dyn CoSimulation>, Error> {
    if fmu.is_fmi3() {
        let options3 = super::fmi3::Instance3Options {
            logging_on: options.logging_on,
            visible: options.visible,
            early_return_allowed: options.early_return
                && fmu
                    .description()
                    .co_simulation
                    .might_return_early_from_do_step,
        };
        return Ok(match interface {
            Interface::CoSimulation => Box::new(fmu.instantiate3(name, &options3)?),
            Interface::ModelExchange => Box::new(super::MeDriver::new(
                super::fmi3::MeInstance3::new(fmu.instantiate3_me(name, &options3)?)?,
                solver.clone(),
            )?),
        });
    }
    Ok(match interface {
        Interface::CoSimulation => Box::new(fmu.instantiate_with(name, options)?),
        Interface::ModelExchange => Box::new(super::MeDriver::new(
            fmu.instantiate_me(name, options)?,
            solver.clone(),
        )?),
    })
}
