//! FMI 3.0 behind the host's two views: [`CoSimulation`] for an FMI 3.0
//! Co-Simulation [`Instance3`] (what `simulate` and the controller drive),
//! and [`ModelExchange`] for an FMI 3.0 Model Exchange one
//! ([`MeInstance3`], integrated by the [`MeDriver`](crate::host::MeDriver)).

use crate::desc::{ModelDescription, Value};
use crate::host::{CoSimulation, Error, EventInfo, ModelExchange, Refs, SavedState, StepOutcome};

use super::{FmuState3, Instance3, Step3};

impl Instance3 {
    fn bools(values: &[i32]) -> Vec<bool> {
        values.iter().map(|&b| b != 0).collect()
    }
    fn core(&self) -> &Instance3 {
        self
    }
    fn core_mut(&mut self) -> &mut Instance3 {
        self
    }
}

/// The calls both views share, forwarded to the inherent methods.
macro_rules! common_calls {
    () => {
        fn name(&self) -> &str {
            self.core().name()
        }
        fn description(&self) -> &ModelDescription {
            self.core().fmu().description()
        }
        fn last_log(&self) -> Vec<String> {
            self.core().last_log()
        }
        fn real_refs(&self, names: &[&str]) -> Result<Refs<f64>, Error> {
            self.core().fmu().real_refs(names)
        }
        fn integer_refs(&self, names: &[&str]) -> Result<Refs<i32>, Error> {
            self.core().fmu().integer_refs(names)
        }
        fn boolean_refs(&self, names: &[&str]) -> Result<Refs<bool>, Error> {
            self.core().fmu().boolean_refs(names)
        }
        fn setup_experiment(
            &mut self,
            tolerance: Option<f64>,
            start_time: f64,
            stop_time: Option<f64>,
        ) -> Result<(), Error> {
            self.core_mut()
                .setup_experiment(tolerance, start_time, stop_time)
        }
        fn enter_initialization_mode(&mut self) -> Result<(), Error> {
            self.core_mut().enter_initialization_mode()
        }
        fn exit_initialization_mode(&mut self) -> Result<(), Error> {
            self.core_mut().exit_initialization_mode()
        }
        fn terminate(&mut self) -> Result<(), Error> {
            self.core_mut().terminate()
        }
        fn reset(&mut self) -> Result<(), Error> {
            self.core_mut().reset()
        }
        fn set_value(&mut self, name: &str, value: &Value) -> Result<(), Error> {
            self.core_mut().set_value(name, value)
        }
        fn set_value_str(&mut self, name: &str, text: &str) -> Result<(), Error> {
            self.core_mut().set_value_str(name, text)
        }
        fn get_value(&mut self, name: &str) -> Result<Value, Error> {
            self.core_mut().get_value(name)
        }
        fn set_real(&mut self, refs: &Refs<f64>, values: &[f64]) -> Result<(), Error> {
            self.core_mut().set_real(refs, values)
        }
        fn get_real(&mut self, refs: &Refs<f64>, out: &mut [f64]) -> Result<(), Error> {
            self.core_mut().get_real(refs, out)
        }
        fn get_integer(&mut self, refs: &Refs<i32>, out: &mut [i32]) -> Result<(), Error> {
            self.core_mut().get_integer(refs, out)
        }
        fn get_boolean(&mut self, refs: &Refs<bool>, out: &mut [bool]) -> Result<(), Error> {
            self.core_mut().get_boolean(refs, out)
        }
        fn set_real_vrs(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), Error> {
            self.core_mut().set_real_vrs(vrs, values)
        }
        fn set_integer_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error> {
            self.core_mut().set_integer_vrs(vrs, values)
        }
        fn set_boolean_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error> {
            self.core_mut()
                .set_boolean_vrs(vrs, &Instance3::bools(values))
        }
        fn get_state(&mut self) -> Result<SavedState, Error> {
            Ok(SavedState::new(self.core_mut().get_fmu_state()?))
        }
        fn set_state(&mut self, state: &SavedState) -> Result<(), Error> {
            self.core_mut().set_fmu_state(state.get::<FmuState3>()?)
        }
        fn serialize_state(&mut self, state: &SavedState) -> Result<Vec<u8>, Error> {
            self.core_mut()
                .serialize_fmu_state(state.get::<FmuState3>()?)
        }
        fn deserialize_state(&mut self, bytes: &[u8]) -> Result<SavedState, Error> {
            Ok(SavedState::new(
                self.core_mut().deserialize_fmu_state(bytes)?,
            ))
        }
    };
}

impl CoSimulation for Instance3 {
    common_calls!();

    /// `fmi3DoStep`; an early return is [`StepOutcome::ReturnedEarly`].
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepOutcome, Error> {
        Ok(match Instance3::do_step(self, t, h)? {
            Step3::Done => StepOutcome::Done,
            Step3::Discarded => StepOutcome::Discarded,
            Step3::ReturnedEarly {
                last_successful_time,
            } => StepOutcome::ReturnedEarly {
                last_successful_time,
            },
            Step3::Terminated {
                last_successful_time,
            } => StepOutcome::Terminated {
                last_successful_time,
            },
        })
    }

    fn is_stepping(&self) -> bool {
        Instance3::is_stepping(self)
    }

    fn can_handle_variable_step(&self) -> bool {
        self.fmu()
            .description()
            .co_simulation
            .can_handle_variable_communication_step_size
    }
}

/// An FMI 3.0 Model Exchange instance with the sizes the driver needs.
pub struct MeInstance3 {
    inst: Instance3,
    nx: usize,
    nz: usize,
    needs_completed: bool,
}

impl std::fmt::Debug for MeInstance3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MeInstance3")
            .field("instance", &self.inst)
            .field("nx", &self.nx)
            .field("nz", &self.nz)
            .finish()
    }
}

impl MeInstance3 {
    /// Wraps a Model Exchange [`Instance3`]: the sizes from
    /// `fmi3GetNumberOfContinuousStates`/`fmi3GetNumberOfEventIndicators`,
    /// which must agree with the description.
    pub fn new(mut inst: Instance3) -> Result<Self, Error> {
        if !inst.is_model_exchange() {
            return Err(Error::Unsupported(
                "a Model Exchange view of a Co-Simulation instance",
            ));
        }
        let nx = inst.number_of_continuous_states()?;
        let nz = inst.number_of_event_indicators()?;
        let md = inst.fmu().description();
        let declared = (
            md.number_of_continuous_states,
            md.number_of_event_indicators.unwrap_or(0) as usize,
        );
        if (nx, nz) != declared {
            return Err(Error::BadValue {
                name: "modelDescription.xml".into(),
                message: format!(
                    "the FMU reports {nx} continuous states and {nz} event indicators, \
                     the description declares {} and {}",
                    declared.0, declared.1
                ),
            });
        }
        let needs_completed = md
            .model_exchange
            .as_ref()
            .is_some_and(|m| m.needs_completed_integrator_step);
        Ok(Self {
            inst,
            nx,
            nz,
            needs_completed,
        })
    }

    /// The underlying instance.
    pub fn instance_mut(&mut self) -> &mut Instance3 {
        &mut self.inst
    }

    fn core(&self) -> &Instance3 {
        &self.inst
    }

    fn core_mut(&mut self) -> &mut Instance3 {
        &mut self.inst
    }

    fn len(function: &'static str, expected: usize, given: usize) -> Result<(), Error> {
        if expected != given {
            return Err(Error::Length {
                function,
                expected,
                given,
            });
        }
        Ok(())
    }
}

impl ModelExchange for MeInstance3 {
    common_calls!();

    fn number_of_continuous_states(&self) -> usize {
        self.nx
    }
    fn number_of_event_indicators(&self) -> usize {
        self.nz
    }
    fn needs_completed_integrator_step(&self) -> bool {
        self.needs_completed
    }
    fn enter_event_mode(&mut self) -> Result<(), Error> {
        self.inst.enter_event_mode()
    }
    fn update_discrete_states(&mut self) -> Result<EventInfo, Error> {
        let d = self.inst.update_discrete_states()?;
        Ok(EventInfo {
            new_discrete_states_needed: d.need_update,
            terminate_simulation: d.terminate_simulation,
            nominals_changed: d.nominals_changed,
            values_changed: d.values_changed,
            next_event_time: d.next_event_time,
        })
    }
    fn enter_continuous_time_mode(&mut self) -> Result<(), Error> {
        self.inst.enter_continuous_time_mode()
    }
    fn completed_integrator_step(&mut self) -> Result<(bool, bool), Error> {
        self.inst.completed_integrator_step()
    }
    fn set_time(&mut self, time: f64) -> Result<(), Error> {
        self.inst.set_time(time)
    }
    fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), Error> {
        Self::len("fmi3SetContinuousStates", self.nx, x.len())?;
        self.inst.set_continuous_states(x)
    }
    fn get_continuous_states(&mut self, x: &mut [f64]) -> Result<(), Error> {
        Self::len("fmi3GetContinuousStates", self.nx, x.len())?;
        self.inst.get_continuous_states(x)
    }
    fn get_derivatives(&mut self, dx: &mut [f64]) -> Result<(), Error> {
        Self::len("fmi3GetContinuousStateDerivatives", self.nx, dx.len())?;
        self.inst.get_derivatives(dx)
    }
    fn get_event_indicators(&mut self, z: &mut [f64]) -> Result<(), Error> {
        Self::len("fmi3GetEventIndicators", self.nz, z.len())?;
        self.inst.get_event_indicators(z)
    }
    fn get_nominals_of_continuous_states(&mut self, n: &mut [f64]) -> Result<(), Error> {
        Self::len("fmi3GetNominalsOfContinuousStates", self.nx, n.len())?;
        self.inst.get_nominals_of_continuous_states(n)
    }
}
