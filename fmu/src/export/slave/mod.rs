//! The export layer for models whose variable table is known only at run
//! time: a [`Slave`] reads itself from the FMU's `resources/` folder at
//! `fmi2Instantiate` (one shared library, many FMUs), and
//! [`export_slave!`](crate::export_slave) writes the 34 `fmi2*` entry
//! points over it, with the rules of the plant layer ([`super`]): the FMI
//! 2.0 state machine, every pointer and value reference checked, every body
//! inside `catch_unwind`, FMU states saved, restored and serialized
//! (versioned, GUID and length checked), messages through the FMI logger.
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
/// packager calls.
#[macro_export]
macro_rules! export_slave {
    ($slave:ty) => {
        const _: () = {
            use ::std::ffi::{c_char, c_int};
            use $crate::abi::*;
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
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                $crate::export::fmi2_get_types_platform()
            }
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetVersion() -> *const c_char {
                $crate::export::fmi2_get_version()
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: fmi2Component,
                on: fmi2Boolean,
                n: usize,
                cats: *const fmi2String,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::set_debug_logging::<S>(c, on, n, cats) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: fmi2String,
                ty: c_int,
                guid: fmi2String,
                resources: fmi2String,
                functions: *const fmi2CallbackFunctions,
                visible: fmi2Boolean,
                logging_on: fmi2Boolean,
            ) -> fmi2Component {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe {
                    e::instantiate::<S>(name, ty, guid, resources, functions, visible, logging_on)
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::free_instance::<S>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: fmi2Component,
                tol_defined: fmi2Boolean,
                tol: fmi2Real,
                start: fmi2Real,
                stop_defined: fmi2Boolean,
                stop: fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::setup_experiment::<S>(c, tol_defined, tol, start, stop_defined, stop) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::enter_initialization_mode::<S>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::exit_initialization_mode::<S>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::terminate::<S>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::reset::<S>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::get_real::<S>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Integer,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe {
                    e::no_values::<S, _>(c, "fmi2GetInteger", vr, n, v.cast_const(), "Integer")
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe {
                    e::no_values::<S, _>(c, "fmi2GetBoolean", vr, n, v.cast_const(), "Boolean")
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2String,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::no_values::<S, _>(c, "fmi2GetString", vr, n, v.cast_const(), "String") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::set_real::<S>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Integer,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::no_values::<S, _>(c, "fmi2SetInteger", vr, n, v, "Integer") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::no_values::<S, _>(c, "fmi2SetBoolean", vr, n, v, "Boolean") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2String,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::no_values::<S, _>(c, "fmi2SetString", vr, n, v, "String") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetFMUstate(
                c: fmi2Component,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::get_fmu_state::<S>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetFMUstate(
                c: fmi2Component,
                s: fmi2FMUstate,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::set_fmu_state::<S>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeFMUstate(
                c: fmi2Component,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::free_fmu_state::<S>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: fmi2Component,
                s: fmi2FMUstate,
                size: *mut usize,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::serialized_fmu_state_size::<S>(c, s, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: fmi2Component,
                s: fmi2FMUstate,
                bytes: *mut fmi2Byte,
                size: usize,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::serialize_fmu_state::<S>(c, s, bytes, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: fmi2Component,
                bytes: *const fmi2Byte,
                size: usize,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::de_serialize_fmu_state::<S>(c, bytes, size, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: fmi2Component,
                _unknown: *const fmi2ValueReference,
                _n_unknown: usize,
                _known: *const fmi2ValueReference,
                _n_known: usize,
                _dv_known: *const fmi2Real,
                _dv_unknown: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::unsupported::<S>(c, "fmi2GetDirectionalDerivative") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _n: usize,
                _order: *const fmi2Integer,
                _v: *const fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::unsupported::<S>(c, "fmi2SetRealInputDerivatives") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _n: usize,
                _order: *const fmi2Integer,
                _v: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::unsupported::<S>(c, "fmi2GetRealOutputDerivatives") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DoStep(
                c: fmi2Component,
                t: fmi2Real,
                h: fmi2Real,
                no_prior: fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::do_step::<S>(c, t, h, no_prior) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::unsupported::<S>(c, "fmi2CancelStep") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: fmi2Component,
                kind: c_int,
                v: *mut fmi2Status,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::get_status::<S>(c, kind, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: fmi2Component,
                kind: c_int,
                v: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::get_real_status::<S>(c, kind, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: fmi2Component,
                kind: c_int,
                v: *mut fmi2Integer,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::get_integer_status::<S>(c, kind, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: fmi2Component,
                kind: c_int,
                v: *mut fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::get_boolean_status::<S>(c, kind, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: fmi2Component,
                kind: c_int,
                v: *mut fmi2String,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::get_string_status::<S>(c, kind, v) }
            }
        };
    };
}
