//! The export layer for models whose variable table is known only at run
//! time: a [`Slave`] reads itself from the FMU's `resources/` folder at
//! `fmi2Instantiate` (one shared library, many FMUs), and
//! [`export_slave!`](crate::export_slave) writes the 34 `fmi2*` entry
//! points over it: the plant layer's own ([`super`], written once for both,
//! a slave being an [`Fmi2Model`](super::Fmi2Model)), so the same rules
//! hold: the FMI 2.0 state machine, every pointer and value reference
//! checked, every body inside `catch_unwind`, FMU states saved, restored
//! and serialized (versioned, GUID and length checked), messages through
//! the FMI logger.
//!
//! Outputs may depend on the inputs of the same communication point
//! (direct feedthrough, declared per output in
//! [`SlaveVariable::dependencies`]): they are recomputed by
//! [`Slave::update_outputs`] when read after an input or a parameter
//! changed, at the start of every `fmi2DoStep` if stale, and when read after
//! a step unless [`Slave::step_changes_outputs`] says a step cannot change them.
//!
//! The GUID is a hash of the description, which the library writes from
//! the resources (`qimpc_slave_description`, read by the packager), so an
//! FMU whose resources were edited after packaging refuses to instantiate.

mod ffi;
mod instance;
mod table;

pub use ffi::*;
pub use instance::SlaveLog;
pub use table::{SlaveTable, SlaveVariable, slave_model_description};

use std::path::Path;

use crate::abi::fmi2Status;

/// A model sized at run time: built from the resources folder, then driven
/// through the values of its [`SlaveTable`] (every Real by value
/// reference).
pub trait Slave: Sized + 'static {
    /// The model identifier: the shared library's name.
    const ID: &'static str;

    /// Reads the model from the unpacked FMU's `resources` folder.
    fn load(resources: &Path) -> Result<Self, String>;

    /// The variable table (fixed for the life of the value).
    fn table(&self) -> &SlaveTable;

    /// Writes the outputs into `values` from the inputs and parameters in
    /// `values` at time `time`.
    fn update_outputs(
        &mut self,
        time: f64,
        values: &mut [f64],
        log: &SlaveLog,
    ) -> Result<fmi2Status, String>;

    /// Advances from `t` to `t + h` with the inputs in `values` (the
    /// outputs are updated afterwards by [`Slave::update_outputs`]).
    fn do_step(
        &mut self,
        t: f64,
        h: f64,
        values: &mut [f64],
        log: &SlaveLog,
    ) -> Result<fmi2Status, String>;

    /// Can a step change the outputs when the inputs and parameters stay
    /// the same (outputs that depend on time or on an internal state)? If
    /// not, the outputs computed before the step are kept after it.
    /// Default: true.
    fn step_changes_outputs(&self) -> bool {
        true
    }

    /// The internal state an FMU state saves besides time and values
    /// (default: none).
    fn save_state(&self) -> Vec<f64> {
        Vec::new()
    }

    /// Restores what [`Slave::save_state`] gave.
    fn restore_state(&mut self, state: &[f64]) -> Result<(), String> {
        if state.is_empty() {
            Ok(())
        } else {
            Err(format!(
                "{} internal values, this model keeps none",
                state.len()
            ))
        }
    }

    /// Back to the state after [`Slave::load`] (`fmi2Reset`).
    fn reset(&mut self) {}
}

/// The description of the model in `resources` and its GUID.
pub fn slave_description<S: Slave>(resources: &Path) -> Result<(String, String), String> {
    let slave = S::load(resources)?;
    let problems = slave.table().problems();
    if !problems.is_empty() {
        return Err(problems.join("; "));
    }
    Ok(slave_model_description(S::ID, slave.table()))
}

/// Emits the 34 `fmi2*` entry points of an FMI 2.0 Co-Simulation FMU for
/// one [`Slave`](crate::export::slave::Slave) type, plus
/// `qimpc_slave_description(resources)` (the description of the model in a
/// resources folder, or null; freed with `qimpc_slave_free`), which the
/// packager calls. The entry points are those of the plants
/// ([`export_fmu!`](crate::export_fmu)): the same generic bodies, with the
/// slave as the [`Fmi2Model`](crate::export::Fmi2Model).
#[macro_export]
macro_rules! export_slave {
    ($slave:ty) => {
        $crate::export_fmi2_entry_points!($slave);
        const _: () = {
            use ::std::ffi::c_char;
            use $crate::export::slave as e;
            type S = $slave;

            /// The description of the model in `resources` (a folder path),
            /// or null if it cannot be read (not an FMI function).
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn qimpc_slave_description(
                resources: *const c_char,
            ) -> *mut c_char {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::slave_description_ptr::<S>(resources) }
            }
            /// Frees a string of `qimpc_slave_description`.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn qimpc_slave_free(s: *mut c_char) {
                // SAFETY: forwarded unchanged.
                unsafe { e::slave_free(s) }
            }
        };
    };
}
