//! [`MeInstance`]: an FMI 2.0 Model Exchange instance, the
//! [`ModelExchange`] calls on an `fmi2Component` made with
//! `fmi2ModelExchange`.

use crate::abi::*;
use crate::desc::{ModelDescription, Value};

use super::instance::{Phase, StatusFn};
use super::{Error, EventInfo, FmuState, Instance, ModelExchange, Refs, SavedState};

/// One FMI 2.0 Model Exchange instance. Drive it with a
/// [`MeDriver`](super::MeDriver); every call checks the status as
/// [`Instance`] does, and array lengths against the description's counts.
#[derive(Debug)]
pub struct MeInstance {
    inst: Instance,
    nx: usize,
    nz: usize,
    needs_completed: bool,
}

impl MeInstance {
    pub(crate) fn new(inst: Instance) -> Result<Self, Error> {
        let md = inst.fmu().description();
        let nx = md.number_of_continuous_states;
        let nz = md.number_of_event_indicators.unwrap_or(0) as usize;
        let limit = crate::limits::MAX_ME_ARRAY_LEN;
        if nx > limit || nz > limit {
            return Err(Error::BadValue {
                name: "modelDescription.xml".into(),
                message: format!(
                    "{nx} continuous states and {nz} event indicators: more than the limit of {limit}"
                ),
            });
        }
        let needs_completed = md
            .model_exchange
            .as_ref()
            .is_some_and(|m| m.needs_completed_integrator_step);
        inst.me_fns()?;
        Ok(Self {
            inst,
            nx,
            nz,
            needs_completed,
        })
    }

    /// The underlying instance (values, logging).
    pub fn instance_mut(&mut self) -> &mut Instance {
        &mut self.inst
    }

    fn len_check(function: &'static str, expected: usize, given: usize) -> Result<(), Error> {
        if expected != given {
            return Err(Error::Length {
                function,
                expected,
                given,
            });
        }
        Ok(())
    }

    fn get_array(
        &mut self,
        function: &'static str,
        f: fmi2GetRealArrayTYPE,
        expected: usize,
        out: &mut [f64],
    ) -> Result<(), Error> {
        Self::len_check(function, expected, out.len())?;
        if out.is_empty() {
            return Ok(());
        }
        let ptr = out.as_mut_ptr();
        let n = out.len();
        self.inst.call_raw(function, true, None, |c| {
            let g = StatusFn::raw(f);
            // SAFETY: a live component (checked under the lock by call_raw);
            // `ptr` holds `n` writable doubles for the duration of the call.
            unsafe { g(c, ptr, n) }
        })
    }
}

impl ModelExchange for MeInstance {
    fn name(&self) -> &str {
        self.inst.name()
    }
    fn description(&self) -> &ModelDescription {
        self.inst.fmu().description()
    }
    fn last_log(&self) -> Vec<String> {
        self.inst.last_log()
    }
    fn real_refs(&self, names: &[&str]) -> Result<Refs<f64>, Error> {
        self.inst.fmu().real_refs(names)
    }
    fn integer_refs(&self, names: &[&str]) -> Result<Refs<i32>, Error> {
        self.inst.fmu().integer_refs(names)
    }
    fn boolean_refs(&self, names: &[&str]) -> Result<Refs<bool>, Error> {
        self.inst.fmu().boolean_refs(names)
    }
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), Error> {
        self.inst.setup_experiment(tolerance, start_time, stop_time)
    }
    fn enter_initialization_mode(&mut self) -> Result<(), Error> {
        self.inst.enter_initialization_mode()
    }
    fn exit_initialization_mode(&mut self) -> Result<(), Error> {
        self.inst.exit_initialization_mode()
    }
    fn terminate(&mut self) -> Result<(), Error> {
        self.inst.terminate()
    }
    fn reset(&mut self) -> Result<(), Error> {
        self.inst.reset()
    }
    fn set_value(&mut self, name: &str, value: &Value) -> Result<(), Error> {
        self.inst.set_value(name, value)
    }
    fn set_value_str(&mut self, name: &str, text: &str) -> Result<(), Error> {
        self.inst.set_value_str(name, text)
    }
    fn get_value(&mut self, name: &str) -> Result<Value, Error> {
        self.inst.get_value(name)
    }
    fn set_real(&mut self, refs: &Refs<f64>, values: &[f64]) -> Result<(), Error> {
        self.inst.set_real(refs, values)
    }
    fn get_real(&mut self, refs: &Refs<f64>, out: &mut [f64]) -> Result<(), Error> {
        self.inst.get_real(refs, out)
    }
    fn get_integer(&mut self, refs: &Refs<i32>, out: &mut [i32]) -> Result<(), Error> {
        self.inst.get_integer(refs, out)
    }
    fn get_boolean(&mut self, refs: &Refs<bool>, out: &mut [bool]) -> Result<(), Error> {
        self.inst.get_boolean(refs, out)
    }
    fn set_real_vrs(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), Error> {
        self.inst.set_real_vrs(vrs, values)
    }
    fn set_integer_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error> {
        self.inst.set_integer_vrs(vrs, values)
    }
    fn set_boolean_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error> {
        self.inst.set_boolean_vrs(vrs, values)
    }
    fn get_state(&mut self) -> Result<SavedState, Error> {
        Ok(SavedState::new(self.inst.get_fmu_state()?))
    }
    fn set_state(&mut self, state: &SavedState) -> Result<(), Error> {
        self.inst.set_fmu_state(state.get::<FmuState>()?)
    }
    fn serialize_state(&mut self, state: &SavedState) -> Result<Vec<u8>, Error> {
        self.inst.serialize_fmu_state(state.get::<FmuState>()?)
    }
    fn deserialize_state(&mut self, bytes: &[u8]) -> Result<SavedState, Error> {
        Ok(SavedState::new(self.inst.deserialize_fmu_state(bytes)?))
    }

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
        let f = self.inst.me_fns()?.enter_event_mode;
        self.inst
            .call_raw("fmi2EnterEventMode", false, Some(Phase::Stepping), |c| {
                // SAFETY: a live component (checked under the lock by call_raw).
                unsafe { StatusFn::raw(f)(c) }
            })
    }

    fn update_discrete_states(&mut self) -> Result<EventInfo, Error> {
        let f = self.inst.me_fns()?.new_discrete_states;
        let mut info = fmi2EventInfo::default();
        let p = &mut info as *mut fmi2EventInfo;
        self.inst
            .call_raw("fmi2NewDiscreteStates", false, None, |c| {
                let g = StatusFn::raw(f);
                // SAFETY: a live component; `p` is a valid, writable event info.
                unsafe { g(c, p) }
            })?;
        Ok(EventInfo {
            new_discrete_states_needed: info.new_discrete_states_needed != FMI2_FALSE,
            terminate_simulation: info.terminate_simulation != FMI2_FALSE,
            nominals_changed: info.nominals_of_continuous_states_changed != FMI2_FALSE,
            values_changed: info.values_of_continuous_states_changed != FMI2_FALSE,
            next_event_time: (info.next_event_time_defined != FMI2_FALSE)
                .then_some(info.next_event_time),
        })
    }

    fn enter_continuous_time_mode(&mut self) -> Result<(), Error> {
        let f = self.inst.me_fns()?.enter_continuous_time_mode;
        self.inst
            .call_raw("fmi2EnterContinuousTimeMode", false, None, |c| {
                // SAFETY: a live component.
                unsafe { StatusFn::raw(f)(c) }
            })
    }

    fn completed_integrator_step(&mut self) -> Result<(bool, bool), Error> {
        let f = self.inst.me_fns()?.completed_integrator_step;
        let (mut enter, mut term) = (FMI2_FALSE, FMI2_FALSE);
        let (pe, pt) = (
            &mut enter as *mut fmi2Boolean,
            &mut term as *mut fmi2Boolean,
        );
        self.inst
            .call_raw("fmi2CompletedIntegratorStep", false, None, |c| {
                let g = StatusFn::raw(f);
                // SAFETY: a live component; two writable Booleans.
                unsafe { g(c, FMI2_TRUE, pe, pt) }
            })?;
        Ok((enter != FMI2_FALSE, term != FMI2_FALSE))
    }

    fn set_time(&mut self, time: f64) -> Result<(), Error> {
        let f = self.inst.me_fns()?.set_time;
        self.inst.call_raw("fmi2SetTime", false, None, |c| {
            // SAFETY: a live component, a plain value.
            unsafe { StatusFn::raw(f)(c, time) }
        })
    }

    fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), Error> {
        Self::len_check("fmi2SetContinuousStates", self.nx, x.len())?;
        if x.is_empty() {
            return Ok(());
        }
        let f = self.inst.me_fns()?.set_continuous_states;
        let (p, n) = (x.as_ptr(), x.len());
        self.inst
            .call_raw("fmi2SetContinuousStates", false, None, |c| {
                let g = StatusFn::raw(f);
                // SAFETY: a live component; `p` holds `n` doubles.
                unsafe { g(c, p, n) }
            })
    }

    fn get_continuous_states(&mut self, x: &mut [f64]) -> Result<(), Error> {
        let f = self.inst.me_fns()?.get_continuous_states;
        self.get_array("fmi2GetContinuousStates", f, self.nx, x)
    }

    fn get_derivatives(&mut self, dx: &mut [f64]) -> Result<(), Error> {
        let f = self.inst.me_fns()?.get_derivatives;
        self.get_array("fmi2GetDerivatives", f, self.nx, dx)
    }

    fn get_event_indicators(&mut self, z: &mut [f64]) -> Result<(), Error> {
        let f = self.inst.me_fns()?.get_event_indicators;
        self.get_array("fmi2GetEventIndicators", f, self.nz, z)
    }

    fn get_nominals_of_continuous_states(&mut self, nominals: &mut [f64]) -> Result<(), Error> {
        let f = self.inst.me_fns()?.get_nominals_of_continuous_states;
        self.get_array("fmi2GetNominalsOfContinuousStates", f, self.nx, nominals)
    }
}
