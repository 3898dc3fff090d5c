//! What the generic `fmi2*` bodies of [`ffi`](super::ffi) drive: a model
//! type ([`Fmi2Model`]: every [`Slave`](super::slave::Slave), and every
//! [`Plant`](super::Plant) through [`PlantFmu`]) and its instance
//! ([`Fmi2Instance`]), with the FMU states it hands out ([`SavedStates`]).
//! The entry points check pointers, the instance and the state machine;
//! these traits do the rest on Rust slices.

use std::ffi::{CString, c_int};

use crate::abi::{fmi2CallbackFunctions, fmi2Status};

use super::instance::Mode;

/// A model type behind the `fmi2*` entry points (the type parameter of
/// [`fmi2_do_step`](super::fmi2_do_step) and friends): implemented for every
/// [`Slave`](super::slave::Slave) and for [`PlantFmu<P>`](PlantFmu) of every
/// [`Plant`](super::Plant).
pub trait Fmi2Model: 'static {
    /// One FMU instance of the model.
    type Instance: Fmi2Instance;

    /// `fmi2Instantiate` once the callbacks and the instance name `name`
    /// are checked: the FMU type, the GUID and the resources (each string
    /// `None` when the host passed null or non-UTF-8).
    fn instantiate(
        name: CString,
        fmu_type: c_int,
        guid: Option<&str>,
        resource_location: Option<&str>,
        callbacks: fmi2CallbackFunctions,
    ) -> Result<Self::Instance, String>;

    /// `fmi2GetReal` on checked arrays of equal length.
    fn get_real(
        inst: &mut Self::Instance,
        vrs: &[u32],
        out: &mut [f64],
    ) -> Result<fmi2Status, String>;

    /// `fmi2DoStep(t, h)` in step mode.
    fn do_step(inst: &mut Self::Instance, t: f64, h: f64) -> Result<fmi2Status, String>;
}

/// One instance, as the generic entry points see it.
pub trait Fmi2Instance: 'static {
    /// What an FMU state saves.
    type Snapshot: 'static;

    /// The state machine's state.
    fn mode(&self) -> Mode;
    /// Moves the state machine.
    fn set_mode(&mut self, mode: Mode);
    /// Logs an error (category `logStatusError`) if that category is on.
    fn log_error(&self, message: &str);
    /// Which of `logStatusWarning`, `logStatusError` go to the logger.
    fn categories(&mut self) -> &mut [bool; 2];
    /// The current time.
    fn time(&self) -> f64;
    /// `fmi2SetupExperiment`'s start time (finite).
    fn set_start_time(&mut self, t: f64);
    /// `fmi2ExitInitializationMode`, before step mode is entered.
    fn exit_initialization(&mut self) -> Result<fmi2Status, String> {
        Ok(fmi2Status::fmi2OK)
    }
    /// `fmi2Reset`: back to the state after `fmi2Instantiate`.
    fn reset(&mut self);
    /// `fmi2SetReal`: all values are checked before any is stored.
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String>;
    /// `fmi2GetInteger` (default: there are no Integer variables).
    fn get_integer(&self, vrs: &[u32], _out: &mut [i32]) -> Result<(), String> {
        no_variables(vrs, "Integer")
    }
    /// `fmi2SetInteger` (default: there are no Integer variables).
    fn set_integer(&mut self, vrs: &[u32], _values: &[i32]) -> Result<(), String> {
        no_variables(vrs, "Integer")
    }
    /// The FMU states this instance handed out.
    fn states(&self) -> &SavedStates<Self::Snapshot>;
    /// The same, to add or free one.
    fn states_mut(&mut self) -> &mut SavedStates<Self::Snapshot>;
    /// A new FMU state of the instance as it is now.
    fn snapshot(&self) -> Self::Snapshot;
    /// Overwrites a state this instance handed out with its state now.
    fn snapshot_into(&self, state: &mut Self::Snapshot) {
        *state = self.snapshot();
    }
    /// `fmi2SetFMUstate`: values and mode alike.
    fn restore(&mut self, state: &Self::Snapshot) -> Result<(), String>;
    /// The versioned, GUID-stamped bytes of a state.
    fn serialize(&self, state: &Self::Snapshot) -> Vec<u8>;
    /// A state from [`Fmi2Instance::serialize`]'s bytes, every field checked.
    fn deserialize(&self, bytes: &[u8]) -> Result<Self::Snapshot, String>;
}

/// Refuses every value reference of a type the model has no variables of.
pub(crate) fn no_variables(vrs: &[u32], ty: &str) -> Result<(), String> {
    match vrs.first() {
        None => Ok(()),
        Some(vr) => Err(format!(
            "unknown value reference {vr}: this FMU has no {ty} variables"
        )),
    }
}

/// The FMU states an instance handed out (`fmi2GetFMUstate`,
/// `fmi2DeSerializeFMUstate`) and has not freed; it owns them and frees
/// what is left when dropped.
pub struct SavedStates<T>(Vec<*mut T>);

impl<T> Default for SavedStates<T> {
    fn default() -> Self {
        Self(Vec::new())
    }
}

const FOREIGN: &str = "the FMU state pointer is not one this instance created (or it was freed)";

impl<T> SavedStates<T> {
    /// Is `state` one of these?
    pub fn owns(&self, state: *mut T) -> bool {
        !state.is_null() && self.0.contains(&state)
    }

    /// Stores `value` into `*slot`: in place if `*slot` is one of these,
    /// else as a new state. A foreign non-null `*slot` is an error.
    pub fn store(&mut self, slot: &mut *mut T, value: T) -> Result<(), String> {
        if slot.is_null() {
            let p = Box::into_raw(Box::new(value));
            self.0.push(p);
            *slot = p;
            Ok(())
        } else if self.owns(*slot) {
            // SAFETY: `*slot` is in the list: it came from Box::into_raw
            // above and has not been freed.
            unsafe { **slot = value };
            Ok(())
        } else {
            Err(FOREIGN.into())
        }
    }

    /// `state` if it is one of these (a live box, distinct from the
    /// instance's own memory).
    pub fn check(&self, state: *mut T) -> Result<*mut T, String> {
        if self.owns(state) {
            Ok(state)
        } else {
            Err(FOREIGN.into())
        }
    }

    /// The state behind `state`, if it is one of these.
    pub fn get(&self, state: *mut T) -> Result<&T, String> {
        let p = self.check(state)?;
        // SAFETY: owned states are live boxes (see `store`).
        Ok(unsafe { &*p })
    }

    /// Frees `state`, one of these.
    pub fn free(&mut self, state: *mut T) -> Result<(), String> {
        let Some(pos) = self.0.iter().position(|&p| p == state) else {
            return Err(FOREIGN.into());
        };
        let p = self.0.swap_remove(pos);
        // SAFETY: `p` came from Box::into_raw in `store` and is removed
        // from the list before being dropped, so it is dropped once.
        drop(unsafe { Box::from_raw(p) });
        Ok(())
    }
}

impl<T> Drop for SavedStates<T> {
    fn drop(&mut self) {
        for p in self.0.drain(..) {
            // SAFETY: see `free`; each pointer is in the list once.
            drop(unsafe { Box::from_raw(p) });
        }
    }
}

/// A [`Plant`](super::Plant) as an [`Fmi2Model`]: the type the generic
/// entry points take for plant `P` (`fmi2_do_step::<PlantFmu<P>>`, which
/// [`export_fmu!`](crate::export_fmu) writes).
pub struct PlantFmu<P>(std::marker::PhantomData<fn() -> P>);
