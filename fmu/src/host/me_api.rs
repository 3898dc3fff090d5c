//! [`ModelExchange`]: the calls of a Model Exchange instance that the
//! [`MeDriver`](super::MeDriver) needs, so that FMI 2.0 ME
//! ([`MeInstance`](super::MeInstance)) and FMI 3.0 ME plug into the same
//! integrator and event loop.

use crate::desc::{ModelDescription, Value};

use super::{Error, Refs, SavedState};

/// What one event update (`fmi2NewDiscreteStates`, `fmi3UpdateDiscreteStates`)
/// reported.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EventInfo {
    /// Another event-update iteration is needed at the same time instant.
    pub new_discrete_states_needed: bool,
    /// The FMU asks to end the simulation.
    pub terminate_simulation: bool,
    /// The nominals of the continuous states changed.
    pub nominals_changed: bool,
    /// The continuous states were changed (re-initialized) by the event.
    pub values_changed: bool,
    /// The next time event, if the FMU has one.
    pub next_event_time: Option<f64>,
}

/// A Model Exchange instance: the common calls (as in
/// [`CoSimulation`](super::CoSimulation), less stepping) and the ME ones.
/// The driver keeps the calling sequence: initialization, the initial event
/// iteration, then continuous-time mode with event mode at every event.
pub trait ModelExchange: Send {
    /// The instance name.
    fn name(&self) -> &str;
    /// The model description.
    fn description(&self) -> &ModelDescription;
    /// The last lines the FMU logged, oldest first.
    fn last_log(&self) -> Vec<String>;
    /// Resolves Real variables by name.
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
    /// `ExitInitializationMode` (the instance is then in event mode).
    fn exit_initialization_mode(&mut self) -> Result<(), Error>;
    /// `Terminate`.
    fn terminate(&mut self) -> Result<(), Error>;
    /// `Reset`.
    fn reset(&mut self) -> Result<(), Error>;

    /// Sets a value by name, checking type and phase.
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
    /// Sets Reals on raw value references.
    fn set_real_vrs(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), Error>;
    /// Sets Integers on raw value references.
    fn set_integer_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error>;
    /// Sets Booleans (0 or 1) on raw value references.
    fn set_boolean_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error>;

    /// Saves the FMU's own state.
    fn get_state(&mut self) -> Result<SavedState, Error>;
    /// Restores a state saved from this instance.
    fn set_state(&mut self, state: &SavedState) -> Result<(), Error>;
    /// Serializes a saved state.
    fn serialize_state(&mut self, state: &SavedState) -> Result<Vec<u8>, Error>;
    /// Deserializes a state.
    fn deserialize_state(&mut self, bytes: &[u8]) -> Result<SavedState, Error>;

    /// The number of continuous states.
    fn number_of_continuous_states(&self) -> usize;
    /// The number of event indicators.
    fn number_of_event_indicators(&self) -> usize;
    /// Whether `CompletedIntegratorStep` must be called after every step.
    fn needs_completed_integrator_step(&self) -> bool;

    /// `EnterEventMode`.
    fn enter_event_mode(&mut self) -> Result<(), Error>;
    /// One event-update iteration.
    fn update_discrete_states(&mut self) -> Result<EventInfo, Error>;
    /// `EnterContinuousTimeMode`.
    fn enter_continuous_time_mode(&mut self) -> Result<(), Error>;
    /// `CompletedIntegratorStep(noSetFMUStatePriorToCurrentPoint = true)`:
    /// `(enter_event_mode, terminate_simulation)`.
    fn completed_integrator_step(&mut self) -> Result<(bool, bool), Error>;
    /// `SetTime`.
    fn set_time(&mut self, time: f64) -> Result<(), Error>;
    /// `SetContinuousStates`.
    fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), Error>;
    /// `GetContinuousStates`.
    fn get_continuous_states(&mut self, x: &mut [f64]) -> Result<(), Error>;
    /// `GetDerivatives` (`GetContinuousStateDerivatives` in FMI 3.0).
    fn get_derivatives(&mut self, dx: &mut [f64]) -> Result<(), Error>;
    /// `GetEventIndicators`.
    fn get_event_indicators(&mut self, z: &mut [f64]) -> Result<(), Error>;
    /// `GetNominalsOfContinuousStates`.
    fn get_nominals_of_continuous_states(&mut self, nominals: &mut [f64]) -> Result<(), Error>;
}
