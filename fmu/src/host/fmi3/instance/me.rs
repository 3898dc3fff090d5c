//! The Model Exchange calls of an FMI 3.0 instance: modes, discrete
//! states, time, continuous states, derivatives, event indicators.

use super::*;

/// What `fmi3UpdateDiscreteStates` reported.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DiscreteStates3 {
    /// `discreteStatesNeedUpdate`: call again.
    pub need_update: bool,
    /// `terminateSimulation`.
    pub terminate_simulation: bool,
    /// `nominalsOfContinuousStatesChanged`.
    pub nominals_changed: bool,
    /// `valuesOfContinuousStatesChanged`.
    pub values_changed: bool,
    /// `nextEventTime`, when `nextEventTimeDefined`.
    pub next_event_time: Option<f64>,
}

/// Model Exchange (an instance from [`Fmu::instantiate3_me`]): the calls an
/// integrator and event loop make. After `fmi3ExitInitializationMode` the
/// instance is in event mode.
impl Instance3 {
    fn me_fns(
        &self,
        function: &'static str,
    ) -> Result<&crate::host::fmi3::library::MeFunctions, Error> {
        if !self.me {
            return Err(Error::Unsupported(function));
        }
        self.inner
            .fns()
            .me
            .as_ref()
            .ok_or(Error::Unsupported(function))
    }

    fn call0(&mut self, function: &'static str, f: fmi3InstanceTYPE) -> Result<(), Error> {
        let mut raw = self.inner.lock();
        self.usable(&raw, function, false)?;
        // SAFETY: live instance.
        let s = fmi_call!(f; raw.inst);
        self.check(&mut raw, function, s)
    }

    /// `fmi3EnterEventMode`.
    pub fn enter_event_mode(&mut self) -> Result<(), Error> {
        let f = self.inner.fns().enter_event_mode;
        self.call0("fmi3EnterEventMode", f)
    }

    /// `fmi3EnterContinuousTimeMode`.
    pub fn enter_continuous_time_mode(&mut self) -> Result<(), Error> {
        let f = self
            .me_fns("fmi3EnterContinuousTimeMode")?
            .enter_continuous_time_mode;
        self.call0("fmi3EnterContinuousTimeMode", f)
    }

    /// `fmi3UpdateDiscreteStates`.
    pub fn update_discrete_states(&mut self) -> Result<DiscreteStates3, Error> {
        let f = self.inner.fns().update_discrete_states;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3UpdateDiscreteStates", false)?;
        let mut flags = [0u8; 5];
        let mut next = 0.0;
        let [a, b, c, d, e] = &mut flags;
        let p = |x: &mut u8| x as *mut u8 as *mut fmi3Boolean;
        // SAFETY: live instance; six output slots that outlive the call
        // (Booleans as bytes).
        let s = fmi_call!(f; raw.inst, p(a), p(b), p(c), p(d), p(e), &mut next);
        self.check(&mut raw, "fmi3UpdateDiscreteStates", s)?;
        Ok(DiscreteStates3 {
            need_update: flags[0] != 0,
            terminate_simulation: flags[1] != 0,
            nominals_changed: flags[2] != 0,
            values_changed: flags[3] != 0,
            next_event_time: (flags[4] != 0).then_some(next),
        })
    }

    /// `fmi3CompletedIntegratorStep(noSetFMUStatePriorToCurrentPoint =
    /// true)`: (enterEventMode, terminateSimulation).
    pub fn completed_integrator_step(&mut self) -> Result<(bool, bool), Error> {
        let f = self
            .me_fns("fmi3CompletedIntegratorStep")?
            .completed_integrator_step;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3CompletedIntegratorStep", false)?;
        let (mut enter, mut terminate) = (0u8, 0u8);
        // SAFETY: live instance; two output slots (bytes).
        let s = fmi_call!(
            f;
            raw.inst,
            true,
            &mut enter as *mut u8 as *mut fmi3Boolean,
            &mut terminate as *mut u8 as *mut fmi3Boolean,
        );
        self.check(&mut raw, "fmi3CompletedIntegratorStep", s)?;
        Ok((enter != 0, terminate != 0))
    }

    /// `fmi3SetTime`.
    pub fn set_time(&mut self, time: f64) -> Result<(), Error> {
        let f = self.me_fns("fmi3SetTime")?.set_time;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3SetTime", false)?;
        // SAFETY: live instance, a plain value.
        let s = fmi_call!(f; raw.inst, time);
        self.check(&mut raw, "fmi3SetTime", s)
    }

    /// `fmi3SetContinuousStates`.
    pub fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), Error> {
        let f = self
            .me_fns("fmi3SetContinuousStates")?
            .set_continuous_states;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3SetContinuousStates", false)?;
        // SAFETY: live instance; `x` holds `len` values.
        let s = fmi_call!(f; raw.inst, x.as_ptr(), x.len());
        self.check(&mut raw, "fmi3SetContinuousStates", s)
    }

    fn get_array(
        &mut self,
        function: &'static str,
        f: fmi3GetFloat64ArrayTYPE,
        out: &mut [f64],
    ) -> Result<(), Error> {
        let mut raw = self.inner.lock();
        self.usable(&raw, function, true)?;
        // SAFETY: live instance; `out` has room for `len` values.
        let s = fmi_call!(f; raw.inst, out.as_mut_ptr(), out.len());
        self.check(&mut raw, function, s)
    }

    /// `fmi3GetContinuousStates`.
    pub fn get_continuous_states(&mut self, x: &mut [f64]) -> Result<(), Error> {
        let f = self
            .me_fns("fmi3GetContinuousStates")?
            .get_continuous_states;
        self.get_array("fmi3GetContinuousStates", f, x)
    }

    /// `fmi3GetContinuousStateDerivatives`.
    pub fn get_derivatives(&mut self, dx: &mut [f64]) -> Result<(), Error> {
        let f = self
            .me_fns("fmi3GetContinuousStateDerivatives")?
            .get_continuous_state_derivatives;
        self.get_array("fmi3GetContinuousStateDerivatives", f, dx)
    }

    /// `fmi3GetEventIndicators`.
    pub fn get_event_indicators(&mut self, z: &mut [f64]) -> Result<(), Error> {
        let f = self.me_fns("fmi3GetEventIndicators")?.get_event_indicators;
        self.get_array("fmi3GetEventIndicators", f, z)
    }

    /// `fmi3GetNominalsOfContinuousStates`.
    pub fn get_nominals_of_continuous_states(&mut self, n: &mut [f64]) -> Result<(), Error> {
        let f = self
            .me_fns("fmi3GetNominalsOfContinuousStates")?
            .get_nominals_of_continuous_states;
        self.get_array("fmi3GetNominalsOfContinuousStates", f, n)
    }

    fn count(&mut self, function: &'static str, f: fmi3GetCountTYPE) -> Result<usize, Error> {
        let mut raw = self.inner.lock();
        self.usable(&raw, function, true)?;
        let mut n = 0usize;
        // SAFETY: live instance; one output slot.
        let s = fmi_call!(f; raw.inst, &mut n);
        self.check(&mut raw, function, s)?;
        let limit = crate::limits::MAX_ARRAY_VALUES;
        if n > limit {
            return Err(Error::BadValue {
                name: function.into(),
                message: format!("{n} is more than the limit of {limit}"),
            });
        }
        Ok(n)
    }

    /// `fmi3GetNumberOfContinuousStates` (at most
    /// [`crate::limits::MAX_ARRAY_VALUES`]).
    pub fn number_of_continuous_states(&mut self) -> Result<usize, Error> {
        let f = self
            .me_fns("fmi3GetNumberOfContinuousStates")?
            .get_number_of_continuous_states;
        self.count("fmi3GetNumberOfContinuousStates", f)
    }

    /// `fmi3GetNumberOfEventIndicators` (at most
    /// [`crate::limits::MAX_ARRAY_VALUES`]).
    pub fn number_of_event_indicators(&mut self) -> Result<usize, Error> {
        let f = self
            .me_fns("fmi3GetNumberOfEventIndicators")?
            .get_number_of_event_indicators;
        self.count("fmi3GetNumberOfEventIndicators", f)
    }
}
