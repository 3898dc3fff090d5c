//! The export layer: a Rust plant as an FMI 2.0 Co-Simulation FMU.
//!
//! A plant crate implements [`Plant`] (a variable table and the right-hand
//! side of its ODE, nothing of FMI) and invokes [`export_fmu!`](crate::export_fmu)
//! once. The macro writes the 34 `fmi2*` entry points as one-line shims over
//! the generic functions of this module ([`fmi2_do_step`] and friends, for
//! [`PlantFmu<P>`](PlantFmu); the same functions serve the run-time-sized
//! models of [`slave`]), so every rule below is unit-testable without
//! building a shared library:
//!
//! - the FMI 2.0 instance state machine ([`Mode`]): a call in the wrong state
//!   returns `fmi2Error` and logs why, without changing the instance;
//! - every pointer is null-checked, every value reference and length
//!   validated, every body runs inside `catch_unwind`;
//! - `fmi2DoStep(t, h)` integrates in `ceil(h/dt)` equal substeps with the
//!   scheme of the `method` parameter ([`Method`]), saturates inputs to
//!   their `[min, max]` (one `logStatusWarning` per input and instance) and
//!   turns a non-finite state into `fmi2Error` naming the variable;
//! - FMU states can be saved, restored, serialized (versioned, length
//!   checked) and deserialized.
//!
//! The variables an FMU shows are the plant's table plus, added here, one
//! `<state>_start` parameter per state, `dt` (the solver step) and `method`
//! (0 = explicit Euler, 1 = RK4): see [`ModelVariable`]. The same list
//! writes `modelDescription.xml` ([`model_description`]), whose GUID is a
//! hash of its own text, so a rebuild gives the same GUID.
//!
//! ```
//! use fmu::export::{Variability, Variable};
//!
//! pub struct Decay;
//! impl fmu::export::Plant for Decay {
//!     const ID: &'static str = "decay";
//!     const DESCRIPTION: &'static str = "dx/dt = -k x";
//!     const VARIABLES: &'static [Variable] = &[
//!         Variable::state("x", "1", 1.0, "the state"),
//!         Variable::parameter("k", "1/s", 0.5, Variability::Tunable, "rate"),
//!     ];
//!     const DT: f64 = 0.1;
//!     const STOP_TIME: f64 = 1.0;
//!     const STEP_SIZE: f64 = 0.1;
//!     fn derivatives(x: &[f64], _u: &[f64], p: &[f64], dx: &mut [f64]) {
//!         dx[0] = -p[0] * x[0];
//!     }
//! }
//! fmu::export_fmu!(Decay);
//! ```
//!
//! A binary may link at most one crate that invokes the macro: each defines
//! the same `fmi2*` symbols.

mod ffi;
pub mod fmi3;
mod instance;
mod integrate;
mod me;
mod model;
pub mod slave;
mod table;
mod xml;

pub use ffi::*;
pub use instance::Mode;
pub use integrate::{MAX_SUBSTEPS, Method, integrate, substeps};
pub use me::*;
pub use model::{Fmi2Instance, Fmi2Model, PlantFmu, SavedStates};
pub use table::{Causality, Description, ModelVariable, Role, Variability, Variable, description};
pub use xml::{guid_of, model_description};

/// A plant: a variable table and an ODE right-hand side, no FMI types.
///
/// The table lists the states first (causality [`Causality::Output`]), then
/// the inputs ([`Causality::Input`], with `min` and `max`), then the
/// parameters ([`Causality::Parameter`]). `derivatives` receives them as
/// three slices in that order.
pub trait Plant: 'static {
    /// The model identifier: the FMU's file name and the shared library's
    /// name (the plant crate's lib name).
    const ID: &'static str;
    /// One line for the `description` attribute.
    const DESCRIPTION: &'static str;
    /// States, then inputs, then parameters.
    const VARIABLES: &'static [Variable];
    /// Default of the `dt` parameter: the internal solver step (s).
    const DT: f64;
    /// `DefaultExperiment` stop time (s).
    const STOP_TIME: f64;
    /// `DefaultExperiment` step size (s): one control step.
    const STEP_SIZE: f64;

    /// Writes dx/dt at state `x` under inputs `u` and parameters `p` into `dx`
    /// (same length as `x`).
    fn derivatives(x: &[f64], u: &[f64], p: &[f64], dx: &mut [f64]);
}

/// Emits the 34 `fmi2*` entry points of an FMI 2.0 Co-Simulation FMU for
/// one [`Plant`] type (and the ten Model Exchange ones), plus
/// `qimpc_model_description`, which returns the plant's
/// `modelDescription.xml` as a NUL-terminated string (the packager reads
/// it); and the `fmi3*` entry points with `qimpc_model_description3`
/// ([`fmi3`]). Each entry point only forwards to the generic function of the
/// same name in [`crate::export`].
#[macro_export]
macro_rules! export_fmu {
    ($plant:ty) => {
        $crate::export_fmi2_entry_points!($crate::export::PlantFmu<$plant>);
        const _: () = {
            use ::std::ffi::c_char;
            use $crate::abi::*;
            use $crate::export as e;
            type P = $plant;

            /// The plant's `modelDescription.xml` (not an FMI function).
            #[unsafe(no_mangle)]
            pub extern "C" fn qimpc_model_description() -> *const c_char {
                e::model_description_ptr::<P>()
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::fmi2_enter_event_mode::<P>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2NewDiscreteStates(
                c: fmi2Component,
                info: *mut fmi2EventInfo,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_new_discrete_states::<P>(c, info) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::fmi2_enter_continuous_time_mode::<P>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
                c: fmi2Component,
                no_set: fmi2Boolean,
                enter: *mut fmi2Boolean,
                terminate: *mut fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_completed_integrator_step::<P>(c, no_set, enter, terminate) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetTime(c: fmi2Component, t: fmi2Real) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::fmi2_set_time::<P>(c, t) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetContinuousStates(
                c: fmi2Component,
                x: *const fmi2Real,
                n: usize,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_set_continuous_states::<P>(c, x, n) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetDerivatives(
                c: fmi2Component,
                dx: *mut fmi2Real,
                n: usize,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_get_derivatives::<P>(c, dx, n) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetEventIndicators(
                c: fmi2Component,
                z: *mut fmi2Real,
                n: usize,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_get_event_indicators::<P>(c, z, n) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetContinuousStates(
                c: fmi2Component,
                x: *mut fmi2Real,
                n: usize,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_get_continuous_states::<P>(c, x, n) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
                c: fmi2Component,
                x: *mut fmi2Real,
                n: usize,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_get_nominals_of_continuous_states::<P>(c, x, n) }
            }
            #[unsafe(no_mangle)]
            pub extern "C" fn qimpc_model_description_me() -> *const c_char {
                e::model_description_me_ptr::<P>()
            }
        };
        // The FMI 3.0 Co-Simulation entry points of the same plant (the
        // symbol names differ, so one library serves both standards).
        $crate::export_fmi3_entry_points!($plant);
    };
}

/// Emits the 34 `fmi2*` entry points of an FMI 2.0 Co-Simulation FMU for
/// one [`Fmi2Model`] type, each a one-line shim over the generic function
/// of the same name in [`crate::export`]; invoked by
/// [`export_fmu!`](crate::export_fmu) and
/// [`export_slave!`](crate::export_slave).
#[macro_export]
#[doc(hidden)]
macro_rules! export_fmi2_entry_points {
    ($model:ty) => {
        const _: () = {
            use ::std::ffi::{c_char, c_int};
            use $crate::abi::*;
            use $crate::export as e;
            type M = $model;

            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                e::fmi2_get_types_platform()
            }
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetVersion() -> *const c_char {
                e::fmi2_get_version()
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: fmi2Component,
                on: fmi2Boolean,
                n: usize,
                cats: *const fmi2String,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_set_debug_logging::<M>(c, on, n, cats) }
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
                    e::fmi2_instantiate::<M>(
                        name, ty, guid, resources, functions, visible, logging_on,
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::fmi2_free_instance::<M>(c) }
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
                unsafe {
                    e::fmi2_setup_experiment::<M>(c, tol_defined, tol, start, stop_defined, stop)
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::fmi2_enter_initialization_mode::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::fmi2_exit_initialization_mode::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::fmi2_terminate::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::fmi2_reset::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_get_real::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Integer,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_get_integer::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_get_boolean::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2String,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_get_string::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_set_real::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Integer,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_set_integer::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_set_boolean::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2String,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_set_string::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetFMUstate(
                c: fmi2Component,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_get_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetFMUstate(
                c: fmi2Component,
                s: fmi2FMUstate,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_set_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeFMUstate(
                c: fmi2Component,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_free_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: fmi2Component,
                s: fmi2FMUstate,
                size: *mut usize,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_serialized_fmu_state_size::<M>(c, s, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: fmi2Component,
                s: fmi2FMUstate,
                bytes: *mut fmi2Byte,
                size: usize,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_serialize_fmu_state::<M>(c, s, bytes, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: fmi2Component,
                bytes: *const fmi2Byte,
                size: usize,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_de_serialize_fmu_state::<M>(c, bytes, size, s) }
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
                unsafe { e::unsupported::<M>(c, "fmi2GetDirectionalDerivative") }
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
                unsafe { e::unsupported::<M>(c, "fmi2SetRealInputDerivatives") }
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
                unsafe { e::unsupported::<M>(c, "fmi2GetRealOutputDerivatives") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DoStep(
                c: fmi2Component,
                t: fmi2Real,
                h: fmi2Real,
                no_prior: fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::fmi2_do_step::<M>(c, t, h, no_prior) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates the pointer.
                unsafe { e::unsupported::<M>(c, "fmi2CancelStep") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: fmi2Component,
                kind: c_int,
                v: *mut fmi2Status,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_get_status::<M>(c, kind, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: fmi2Component,
                kind: c_int,
                v: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_get_real_status::<M>(c, kind, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: fmi2Component,
                kind: c_int,
                v: *mut fmi2Integer,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_get_integer_status::<M>(c, kind, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: fmi2Component,
                kind: c_int,
                v: *mut fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_get_boolean_status::<M>(c, kind, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: fmi2Component,
                kind: c_int,
                v: *mut fmi2String,
            ) -> fmi2Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi2_get_string_status::<M>(c, kind, v) }
            }
        };
    };
}

#[cfg(test)]
mod me_tests;
#[cfg(test)]
mod tests;
