//! The FMI 3.0 C ABI (`fmi3PlatformTypes.h`, `fmi3FunctionTypes.h`), as
//! Rust types, written from the standard's text (no header is copied).
//!
//! The one home of the FMI 3.0 C layout, as [`crate::abi`] is for FMI 2.0:
//! the export layer implements these signatures and the host resolves them
//! by name. Only what this crate calls or exports is declared: the common
//! functions, Co-Simulation and Model Exchange; Scheduled Execution and the
//! clock functions are left out (an FMU that has them still loads).
//!
//! Differences from FMI 2.0 that matter at the boundary: `fmi3Boolean` is
//! the C `bool` (one byte, not an `int`); every getter and setter takes the
//! number of values besides the number of value references (arrays); the
//! logger is not variadic; `fmi3Status` has no `Pending`.
#![allow(non_camel_case_types)]

use std::ffi::{c_char, c_int, c_void};

/// `fmi3Instance`: an opaque pointer to one FMU instance.
pub type fmi3Instance = *mut c_void;
/// `fmi3InstanceEnvironment`: the host's pointer, passed back to callbacks.
pub type fmi3InstanceEnvironment = *mut c_void;
/// `fmi3FMUState`: an opaque pointer to a saved FMU state.
pub type fmi3FMUState = *mut c_void;
/// `fmi3ValueReference`.
pub type fmi3ValueReference = u32;
/// `fmi3Float64`.
pub type fmi3Float64 = f64;
/// `fmi3Int32`.
pub type fmi3Int32 = i32;
/// `fmi3Int64` (also the type of Enumeration values).
pub type fmi3Int64 = i64;
/// `fmi3UInt64` (the type of array sizes given by structural parameters).
pub type fmi3UInt64 = u64;
/// `fmi3Boolean`: C `bool`, one byte. Buffers the host lets an FMU write are
/// `u8` (an FMU writing 2 would make a Rust `bool` undefined).
pub type fmi3Boolean = bool;
/// `fmi3Char`.
pub type fmi3Char = c_char;
/// `fmi3String`: a NUL-terminated C string.
pub type fmi3String = *const fmi3Char;
/// `fmi3Byte`: one byte of a serialized FMU state.
pub type fmi3Byte = u8;

/// `fmi3Version` as `fmi3GetVersion` returns it (any `3.x` is accepted).
pub const FMI3_VERSION: &std::ffi::CStr = c"3.0";

/// `fmi3Status`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum fmi3Status {
    /// All well.
    fmi3OK = 0,
    /// Something is not quite right, but the computation can continue.
    fmi3Warning = 1,
    /// The call was not done as asked; the results are not usable.
    fmi3Discard = 2,
    /// The instance is unusable from now on, but can be freed.
    fmi3Error = 3,
    /// The model computations of all instances are irreparably corrupted.
    fmi3Fatal = 4,
}

impl fmi3Status {
    /// The name used by the standard (`"fmi3OK"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Self::fmi3OK => "fmi3OK",
            Self::fmi3Warning => "fmi3Warning",
            Self::fmi3Discard => "fmi3Discard",
            Self::fmi3Error => "fmi3Error",
            Self::fmi3Fatal => "fmi3Fatal",
        }
    }

    /// Reads a raw status from a foreign library; `None` outside the enumeration.
    pub fn from_raw(raw: c_int) -> Option<Self> {
        Some(match raw {
            0 => Self::fmi3OK,
            1 => Self::fmi3Warning,
            2 => Self::fmi3Discard,
            3 => Self::fmi3Error,
            4 => Self::fmi3Fatal,
            _ => return None,
        })
    }
}

/// `fmi3LogMessageCallback` (not variadic: the message is plain text).
pub type fmi3LogMessageCallback = Option<
    unsafe extern "C" fn(
        env: fmi3InstanceEnvironment,
        status: fmi3Status,
        category: fmi3String,
        message: fmi3String,
    ),
>;
/// `fmi3IntermediateUpdateCallback`.
pub type fmi3IntermediateUpdateCallback = Option<
    unsafe extern "C" fn(
        env: fmi3InstanceEnvironment,
        intermediate_update_time: fmi3Float64,
        intermediate_variable_set_requested: fmi3Boolean,
        intermediate_variable_get_allowed: fmi3Boolean,
        intermediate_step_finished: fmi3Boolean,
        can_return_early: fmi3Boolean,
        early_return_requested: *mut fmi3Boolean,
        early_return_time: *mut fmi3Float64,
    ),
>;

// ---- Common functions ----

/// `fmi3GetVersion`.
pub type fmi3GetVersionTYPE = unsafe extern "C" fn() -> *const c_char;
/// `fmi3SetDebugLogging`.
pub type fmi3SetDebugLoggingTYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    logging_on: fmi3Boolean,
    n_categories: usize,
    categories: *const fmi3String,
) -> fmi3Status;
/// `fmi3InstantiateModelExchange`.
pub type fmi3InstantiateModelExchangeTYPE = unsafe extern "C" fn(
    instance_name: fmi3String,
    instantiation_token: fmi3String,
    resource_path: fmi3String,
    visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    env: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance;
/// `fmi3InstantiateCoSimulation`.
pub type fmi3InstantiateCoSimulationTYPE = unsafe extern "C" fn(
    instance_name: fmi3String,
    instantiation_token: fmi3String,
    resource_path: fmi3String,
    visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    event_mode_used: fmi3Boolean,
    early_return_allowed: fmi3Boolean,
    required_intermediate_variables: *const fmi3ValueReference,
    n_required_intermediate_variables: usize,
    env: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance;
/// `fmi3FreeInstance`.
pub type fmi3FreeInstanceTYPE = unsafe extern "C" fn(instance: fmi3Instance);
/// `fmi3EnterInitializationMode`.
pub type fmi3EnterInitializationModeTYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    tolerance_defined: fmi3Boolean,
    tolerance: fmi3Float64,
    start_time: fmi3Float64,
    stop_time_defined: fmi3Boolean,
    stop_time: fmi3Float64,
) -> fmi3Status;
/// `fmi3ExitInitializationMode`, `fmi3EnterEventMode`, `fmi3Terminate`,
/// `fmi3Reset`, `fmi3EnterStepMode`, `fmi3EnterContinuousTimeMode`.
pub type fmi3InstanceTYPE = unsafe extern "C" fn(instance: fmi3Instance) -> fmi3Status;

/// `fmi3GetFloat64`.
pub type fmi3GetFloat64TYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3Float64,
    n_values: usize,
) -> fmi3Status;
/// `fmi3GetInt32`.
pub type fmi3GetInt32TYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3Int32,
    n_values: usize,
) -> fmi3Status;
/// `fmi3GetUInt64`.
pub type fmi3GetUInt64TYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3UInt64,
    n_values: usize,
) -> fmi3Status;
/// `fmi3GetBoolean`.
pub type fmi3GetBooleanTYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3Boolean,
    n_values: usize,
) -> fmi3Status;
/// `fmi3GetString`.
pub type fmi3GetStringTYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3String,
    n_values: usize,
) -> fmi3Status;
/// `fmi3SetFloat64`.
pub type fmi3SetFloat64TYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Float64,
    n_values: usize,
) -> fmi3Status;
/// `fmi3SetInt32`.
pub type fmi3SetInt32TYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Int32,
    n_values: usize,
) -> fmi3Status;
/// `fmi3SetBoolean`.
pub type fmi3SetBooleanTYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Boolean,
    n_values: usize,
) -> fmi3Status;
/// `fmi3SetString`.
pub type fmi3SetStringTYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3String,
    n_values: usize,
) -> fmi3Status;

/// `fmi3GetFMUState`.
pub type fmi3GetFMUStateTYPE =
    unsafe extern "C" fn(instance: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status;
/// `fmi3SetFMUState`.
pub type fmi3SetFMUStateTYPE =
    unsafe extern "C" fn(instance: fmi3Instance, state: fmi3FMUState) -> fmi3Status;
/// `fmi3FreeFMUState`.
pub type fmi3FreeFMUStateTYPE =
    unsafe extern "C" fn(instance: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status;
/// `fmi3SerializedFMUStateSize`.
pub type fmi3SerializedFMUStateSizeTYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    state: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status;
/// `fmi3SerializeFMUState`.
pub type fmi3SerializeFMUStateTYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    state: fmi3FMUState,
    bytes: *mut fmi3Byte,
    size: usize,
) -> fmi3Status;
/// `fmi3DeserializeFMUState`.
pub type fmi3DeserializeFMUStateTYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    bytes: *const fmi3Byte,
    size: usize,
    state: *mut fmi3FMUState,
) -> fmi3Status;

/// `fmi3UpdateDiscreteStates`.
pub type fmi3UpdateDiscreteStatesTYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    discrete_states_need_update: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    nominals_of_continuous_states_changed: *mut fmi3Boolean,
    values_of_continuous_states_changed: *mut fmi3Boolean,
    next_event_time_defined: *mut fmi3Boolean,
    next_event_time: *mut fmi3Float64,
) -> fmi3Status;

// ---- Model Exchange ----

/// `fmi3CompletedIntegratorStep`.
pub type fmi3CompletedIntegratorStepTYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    no_set_fmu_state_prior_to_current_point: fmi3Boolean,
    enter_event_mode: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
) -> fmi3Status;
/// `fmi3SetTime`.
pub type fmi3SetTimeTYPE =
    unsafe extern "C" fn(instance: fmi3Instance, time: fmi3Float64) -> fmi3Status;
/// `fmi3SetContinuousStates`.
pub type fmi3SetContinuousStatesTYPE =
    unsafe extern "C" fn(instance: fmi3Instance, x: *const fmi3Float64, n: usize) -> fmi3Status;
/// `fmi3GetContinuousStateDerivatives`, `fmi3GetEventIndicators`,
/// `fmi3GetContinuousStates`, `fmi3GetNominalsOfContinuousStates`.
pub type fmi3GetFloat64ArrayTYPE =
    unsafe extern "C" fn(instance: fmi3Instance, values: *mut fmi3Float64, n: usize) -> fmi3Status;
/// `fmi3GetNumberOfEventIndicators`, `fmi3GetNumberOfContinuousStates`.
pub type fmi3GetCountTYPE =
    unsafe extern "C" fn(instance: fmi3Instance, n: *mut usize) -> fmi3Status;

// ---- Co-Simulation ----

/// `fmi3DoStep`.
pub type fmi3DoStepTYPE = unsafe extern "C" fn(
    instance: fmi3Instance,
    current_communication_point: fmi3Float64,
    communication_step_size: fmi3Float64,
    no_set_fmu_state_prior_to_current_point: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut fmi3Float64,
) -> fmi3Status;

/// The entry points the host needs from every FMI 3.0 FMU.
pub const COMMON_FUNCTION_NAMES: [&str; 24] = [
    "fmi3GetVersion",
    "fmi3SetDebugLogging",
    "fmi3FreeInstance",
    "fmi3EnterInitializationMode",
    "fmi3ExitInitializationMode",
    "fmi3EnterEventMode",
    "fmi3Terminate",
    "fmi3Reset",
    "fmi3GetFloat64",
    "fmi3GetInt32",
    "fmi3GetUInt64",
    "fmi3GetBoolean",
    "fmi3GetString",
    "fmi3SetFloat64",
    "fmi3SetInt32",
    "fmi3SetBoolean",
    "fmi3SetString",
    "fmi3GetFMUState",
    "fmi3SetFMUState",
    "fmi3FreeFMUState",
    "fmi3SerializedFMUStateSize",
    "fmi3SerializeFMUState",
    "fmi3DeserializeFMUState",
    "fmi3UpdateDiscreteStates",
];

/// The Co-Simulation entry points the host needs.
pub const CS_FUNCTION_NAMES: [&str; 3] = [
    "fmi3InstantiateCoSimulation",
    "fmi3EnterStepMode",
    "fmi3DoStep",
];

/// The Model Exchange entry points the host needs.
pub const ME_FUNCTION_NAMES: [&str; 11] = [
    "fmi3InstantiateModelExchange",
    "fmi3EnterContinuousTimeMode",
    "fmi3CompletedIntegratorStep",
    "fmi3SetTime",
    "fmi3SetContinuousStates",
    "fmi3GetContinuousStateDerivatives",
    "fmi3GetEventIndicators",
    "fmi3GetContinuousStates",
    "fmi3GetNominalsOfContinuousStates",
    "fmi3GetNumberOfEventIndicators",
    "fmi3GetNumberOfContinuousStates",
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_round_trips_through_raw() {
        for raw in 0..5 {
            assert_eq!(fmi3Status::from_raw(raw).expect("in range") as c_int, raw);
        }
        assert_eq!(fmi3Status::from_raw(5), None);
        assert_eq!(std::mem::size_of::<fmi3Boolean>(), 1);
    }

    #[test]
    fn function_names_are_unique() {
        let mut names: Vec<&str> = COMMON_FUNCTION_NAMES
            .iter()
            .chain(&CS_FUNCTION_NAMES)
            .chain(&ME_FUNCTION_NAMES)
            .copied()
            .collect();
        let n = names.len();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), n);
    }
}
