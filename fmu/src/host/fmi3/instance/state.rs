//! FMU states of an FMI 3.0 instance: get, update, set, serialize.

use super::*;

impl Instance3 {
    fn need(&self, flag: bool, what: &'static str) -> Result<(), Error> {
        if flag {
            Ok(())
        } else {
            Err(Error::Unsupported(what))
        }
    }

    /// `fmi3GetFMUState` (needs `canGetAndSetFMUState`).
    pub fn get_fmu_state(&mut self) -> Result<FmuState3, Error> {
        let cs = &self.inner.fmu.description().co_simulation;
        self.need(
            cs.can_get_and_set_fmu_state,
            "fmi3GetFMUState (canGetAndSetFMUState is false)",
        )?;
        let f = self.inner.fns().get_fmu_state;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3GetFMUState", false)?;
        let mut ptr: fmi3FMUState = std::ptr::null_mut();
        // SAFETY: live instance; a NULL state asks for a new one.
        let s = fmi_call!(f; raw.inst, &mut ptr);
        self.check(&mut raw, "fmi3GetFMUState", s)?;
        Ok(FmuState3 {
            ptr,
            inner: self.inner.clone(),
            phase: raw.phase,
        })
    }

    /// `fmi3GetFMUState` into an existing state (overwritten in place).
    pub fn update_fmu_state(&mut self, state: &mut FmuState3) -> Result<(), Error> {
        if !Arc::ptr_eq(&state.inner, &self.inner) {
            return Err(Error::Foreign("FMU state"));
        }
        let f = self.inner.fns().get_fmu_state;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3GetFMUState", false)?;
        // SAFETY: live instance and one of its states.
        let s = fmi_call!(f; raw.inst, &mut state.ptr);
        self.check(&mut raw, "fmi3GetFMUState", s)?;
        state.phase = raw.phase;
        Ok(())
    }

    /// `fmi3SetFMUState`: restores a state of this instance and its phase
    /// (allowed after `fmi3Error`).
    pub fn set_fmu_state(&mut self, state: &FmuState3) -> Result<(), Error> {
        if !Arc::ptr_eq(&state.inner, &self.inner) {
            return Err(Error::Foreign("FMU state"));
        }
        let f = self.inner.fns().set_fmu_state;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3SetFMUState", true)?;
        // SAFETY: live instance and one of its states.
        let s = fmi_call!(f; raw.inst, state.ptr);
        self.check(&mut raw, "fmi3SetFMUState", s)?;
        raw.phase = state.phase;
        Ok(())
    }

    /// `fmi3SerializedFMUStateSize` + `fmi3SerializeFMUState` (needs
    /// `canSerializeFMUState`).
    pub fn serialize_fmu_state(&mut self, state: &FmuState3) -> Result<Vec<u8>, Error> {
        let cs = &self.inner.fmu.description().co_simulation;
        self.need(
            cs.can_serialize_fmu_state,
            "fmi3SerializeFMUState (canSerializeFMUState is false)",
        )?;
        if !Arc::ptr_eq(&state.inner, &self.inner) {
            return Err(Error::Foreign("FMU state"));
        }
        let fns = self.inner.fns();
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3SerializeFMUState", false)?;
        let mut size = 0usize;
        // SAFETY: live instance and one of its states; one output slot.
        let s = fmi_call!(fns.serialized_fmu_state_size; raw.inst, state.ptr, &mut size);
        self.check(&mut raw, "fmi3SerializedFMUStateSize", s)?;
        let limit = crate::limits::MAX_SERIALIZED_STATE_SIZE;
        if size > limit {
            return Err(Error::StateTooLarge { size, limit });
        }
        let mut bytes = vec![0u8; size];
        // SAFETY: the buffer has the size the FMU asked for.
        let s = fmi_call!(fns.serialize_fmu_state; raw.inst, state.ptr, bytes.as_mut_ptr(), size);
        self.check(&mut raw, "fmi3SerializeFMUState", s)?;
        Ok(bytes)
    }

    /// `fmi3DeserializeFMUState` (needs `canSerializeFMUState`).
    pub fn deserialize_fmu_state(&mut self, bytes: &[u8]) -> Result<FmuState3, Error> {
        let cs = &self.inner.fmu.description().co_simulation;
        self.need(
            cs.can_serialize_fmu_state,
            "fmi3DeserializeFMUState (canSerializeFMUState is false)",
        )?;
        let f = self.inner.fns().deserialize_fmu_state;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3DeserializeFMUState", false)?;
        let mut ptr: fmi3FMUState = std::ptr::null_mut();
        // SAFETY: live instance; the bytes outlive the call.
        let s = fmi_call!(f; raw.inst, bytes.as_ptr(), bytes.len(), &mut ptr);
        self.check(&mut raw, "fmi3DeserializeFMUState", s)?;
        Ok(FmuState3 {
            ptr,
            inner: self.inner.clone(),
            phase: Phase::Stepping,
        })
    }
}
