//! The FMI 2.0 C ABI (`fmi2TypesPlatform.h`, `fmi2FunctionTypes.h`), as Rust
//! types.
//!
//! This module is the only place where the C layout of FMI 2.0 is written
//! down. The export layer implements these signatures; the host resolves
//! them from a shared library by the names in [`CS_FUNCTION_NAMES`].
#![allow(non_camel_case_types)]

use std::ffi::{c_char, c_int, c_uint, c_void};

/// `fmi2Component`: an opaque pointer to one FMU instance.
pub type fmi2Component = *mut c_void;
/// `fmi2ComponentEnvironment`: the host's opaque pointer, passed back to callbacks.
pub type fmi2ComponentEnvironment = *mut c_void;
/// `fmi2FMUstate`: an opaque pointer to a saved FMU state.
pub type fmi2FMUstate = *mut c_void;
/// `fmi2ValueReference`: the handle of a variable.
pub type fmi2ValueReference = c_uint;
/// `fmi2Real`.
pub type fmi2Real = f64;
/// `fmi2Integer`.
pub type fmi2Integer = c_int;
/// `fmi2Boolean`: 0 is false, anything else true.
pub type fmi2Boolean = c_int;
/// `fmi2Char`.
pub type fmi2Char = c_char;
/// `fmi2String`: a NUL-terminated C string.
pub type fmi2String = *const fmi2Char;
/// `fmi2Byte`: one byte of a serialized FMU state.
pub type fmi2Byte = c_char;

/// `fmi2True`.
pub const FMI2_TRUE: fmi2Boolean = 1;
/// `fmi2False`.
pub const FMI2_FALSE: fmi2Boolean = 0;
/// `fmi2TypesPlatform` as returned by `fmi2GetTypesPlatform`.
pub const FMI2_TYPES_PLATFORM: &std::ffi::CStr = c"default";
/// `fmi2Version` as returned by `fmi2GetVersion`.
pub const FMI2_VERSION: &std::ffi::CStr = c"2.0";

/// `fmi2Status`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum fmi2Status {
    /// All well.
    fmi2OK = 0,
    /// Something is not quite right, but the computation can continue.
    fmi2Warning = 1,
    /// The step was not done as asked (co-simulation); the host may retry.
    fmi2Discard = 2,
    /// The instance is unusable from now on, but can be freed.
    fmi2Error = 3,
    /// The model computations of all instances are irreparably corrupted.
    fmi2Fatal = 4,
    /// An asynchronous `fmi2DoStep` is still running.
    fmi2Pending = 5,
}

impl fmi2Status {
    /// The name used by the standard (`"fmi2OK"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Self::fmi2OK => "fmi2OK",
            Self::fmi2Warning => "fmi2Warning",
            Self::fmi2Discard => "fmi2Discard",
            Self::fmi2Error => "fmi2Error",
            Self::fmi2Fatal => "fmi2Fatal",
            Self::fmi2Pending => "fmi2Pending",
        }
    }

    /// Reads a raw status returned by a foreign library; `None` for a value
    /// outside the enumeration (a buggy FMU).
    pub fn from_raw(raw: c_int) -> Option<Self> {
        Some(match raw {
            0 => Self::fmi2OK,
            1 => Self::fmi2Warning,
            2 => Self::fmi2Discard,
            3 => Self::fmi2Error,
            4 => Self::fmi2Fatal,
            5 => Self::fmi2Pending,
            _ => return None,
        })
    }
}

/// `fmi2Type`: the interface an instance is created for.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum fmi2Type {
    /// Model Exchange.
    fmi2ModelExchange = 0,
    /// Co-Simulation.
    fmi2CoSimulation = 1,
}

/// `fmi2StatusKind`: what `fmi2Get*Status` is asked about.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum fmi2StatusKind {
    /// The status of an asynchronous `fmi2DoStep`.
    fmi2DoStepStatus = 0,
    /// A description of the pending asynchronous step.
    fmi2PendingStatus = 1,
    /// The last time up to which a discarded step was computed.
    fmi2LastSuccessfulTime = 2,
    /// Whether the slave wants to end the simulation.
    fmi2Terminated = 3,
}

/// `fmi2CallbackLogger`: printf-style; `message` is a format string, so a
/// well-behaved FMU passes `"%s"` and the text as the one argument.
pub type fmi2CallbackLogger = Option<
    unsafe extern "C" fn(
        env: fmi2ComponentEnvironment,
        instance_name: fmi2String,
        status: fmi2Status,
        category: fmi2String,
        message: fmi2String,
        ...
    ),
>;
/// `fmi2CallbackAllocateMemory`: calloc-like.
pub type fmi2CallbackAllocateMemory =
    Option<unsafe extern "C" fn(nobj: usize, size: usize) -> *mut c_void>;
/// `fmi2CallbackFreeMemory`: free-like.
pub type fmi2CallbackFreeMemory = Option<unsafe extern "C" fn(obj: *mut c_void)>;
/// `fmi2StepFinished`: called when an asynchronous step ends.
pub type fmi2StepFinished =
    Option<unsafe extern "C" fn(env: fmi2ComponentEnvironment, status: fmi2Status)>;

/// `fmi2CallbackFunctions`: what the host hands to `fmi2Instantiate`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct fmi2CallbackFunctions {
    /// The logger (mandatory in FMI 2.0).
    pub logger: fmi2CallbackLogger,
    /// Memory allocation (mandatory in FMI 2.0, though Rust FMUs need not use it).
    pub allocate_memory: fmi2CallbackAllocateMemory,
    /// Memory release.
    pub free_memory: fmi2CallbackFreeMemory,
    /// Asynchronous step completion (may be null).
    pub step_finished: fmi2StepFinished,
    /// Passed back as the first argument of every callback.
    pub component_environment: fmi2ComponentEnvironment,
}

// ---- Function signatures (fmi2FunctionTypes.h), common and co-simulation ----

/// `fmi2GetTypesPlatform`.
pub type fmi2GetTypesPlatformTYPE = unsafe extern "C" fn() -> *const c_char;
/// `fmi2GetVersion`.
pub type fmi2GetVersionTYPE = unsafe extern "C" fn() -> *const c_char;
/// `fmi2SetDebugLogging`.
pub type fmi2SetDebugLoggingTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n_categories: usize,
    categories: *const fmi2String,
) -> fmi2Status;
/// `fmi2Instantiate`.
pub type fmi2InstantiateTYPE = unsafe extern "C" fn(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    fmu_guid: fmi2String,
    fmu_resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component;
/// `fmi2FreeInstance`.
pub type fmi2FreeInstanceTYPE = unsafe extern "C" fn(c: fmi2Component);
/// `fmi2SetupExperiment`.
pub type fmi2SetupExperimentTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status;
/// `fmi2EnterInitializationMode`, `fmi2ExitInitializationMode`,
/// `fmi2Terminate`, `fmi2Reset`, `fmi2CancelStep`: status of one instance.
pub type fmi2ComponentTYPE = unsafe extern "C" fn(c: fmi2Component) -> fmi2Status;
/// `fmi2GetReal`.
pub type fmi2GetRealTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status;
/// `fmi2GetInteger`.
pub type fmi2GetIntegerTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status;
/// `fmi2GetBoolean`.
pub type fmi2GetBooleanTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status;
/// `fmi2GetString`.
pub type fmi2GetStringTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status;
/// `fmi2SetReal`.
pub type fmi2SetRealTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status;
/// `fmi2SetInteger`.
pub type fmi2SetIntegerTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status;
/// `fmi2SetBoolean`.
pub type fmi2SetBooleanTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status;
/// `fmi2SetString`.
pub type fmi2SetStringTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status;
/// `fmi2GetFMUstate`.
pub type fmi2GetFMUstateTYPE =
    unsafe extern "C" fn(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status;
/// `fmi2SetFMUstate`.
pub type fmi2SetFMUstateTYPE =
    unsafe extern "C" fn(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status;
/// `fmi2FreeFMUstate`.
pub type fmi2FreeFMUstateTYPE =
    unsafe extern "C" fn(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status;
/// `fmi2SerializedFMUstateSize`.
pub type fmi2SerializedFMUstateSizeTYPE =
    unsafe extern "C" fn(c: fmi2Component, state: fmi2FMUstate, size: *mut usize) -> fmi2Status;
/// `fmi2SerializeFMUstate`.
pub type fmi2SerializeFMUstateTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status;
/// `fmi2DeSerializeFMUstate`.
pub type fmi2DeSerializeFMUstateTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status;
/// `fmi2GetDirectionalDerivative`.
pub type fmi2GetDirectionalDerivativeTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    v_unknown_ref: *const fmi2ValueReference,
    n_unknown: usize,
    v_known_ref: *const fmi2ValueReference,
    n_known: usize,
    dv_known: *const fmi2Real,
    dv_unknown: *mut fmi2Real,
) -> fmi2Status;
/// `fmi2SetRealInputDerivatives`.
pub type fmi2SetRealInputDerivativesTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> fmi2Status;
/// `fmi2GetRealOutputDerivatives`.
pub type fmi2GetRealOutputDerivativesTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status;
/// `fmi2DoStep`.
pub type fmi2DoStepTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    current_communication_point: fmi2Real,
    communication_step_size: fmi2Real,
    no_set_fmu_state_prior_to_current_point: fmi2Boolean,
) -> fmi2Status;
/// `fmi2GetStatus`.
pub type fmi2GetStatusTYPE =
    unsafe extern "C" fn(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Status) -> fmi2Status;
/// `fmi2GetRealStatus`.
pub type fmi2GetRealStatusTYPE =
    unsafe extern "C" fn(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Real) -> fmi2Status;
/// `fmi2GetIntegerStatus`.
pub type fmi2GetIntegerStatusTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Integer,
) -> fmi2Status;
/// `fmi2GetBooleanStatus`.
pub type fmi2GetBooleanStatusTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status;
/// `fmi2GetStringStatus`.
pub type fmi2GetStringStatusTYPE =
    unsafe extern "C" fn(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2String) -> fmi2Status;

// ---- Model Exchange (fmi2FunctionTypes.h) ----

/// `fmi2EventInfo`: what `fmi2NewDiscreteStates` reports.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct fmi2EventInfo {
    /// Another event iteration is needed.
    pub new_discrete_states_needed: fmi2Boolean,
    /// The FMU asks to end the simulation.
    pub terminate_simulation: fmi2Boolean,
    /// The nominals of the continuous states changed.
    pub nominals_of_continuous_states_changed: fmi2Boolean,
    /// The continuous states were re-initialized.
    pub values_of_continuous_states_changed: fmi2Boolean,
    /// Whether `next_event_time` holds a time event.
    pub next_event_time_defined: fmi2Boolean,
    /// The next time event.
    pub next_event_time: fmi2Real,
}

/// `fmi2NewDiscreteStates`.
pub type fmi2NewDiscreteStatesTYPE =
    unsafe extern "C" fn(c: fmi2Component, info: *mut fmi2EventInfo) -> fmi2Status;
/// `fmi2CompletedIntegratorStep`.
pub type fmi2CompletedIntegratorStepTYPE = unsafe extern "C" fn(
    c: fmi2Component,
    no_set_fmu_state_prior_to_current_point: fmi2Boolean,
    enter_event_mode: *mut fmi2Boolean,
    terminate_simulation: *mut fmi2Boolean,
) -> fmi2Status;
/// `fmi2SetTime`.
pub type fmi2SetTimeTYPE = unsafe extern "C" fn(c: fmi2Component, time: fmi2Real) -> fmi2Status;
/// `fmi2SetContinuousStates`.
pub type fmi2SetContinuousStatesTYPE =
    unsafe extern "C" fn(c: fmi2Component, x: *const fmi2Real, nx: usize) -> fmi2Status;
/// `fmi2GetDerivatives`, `fmi2GetEventIndicators`, `fmi2GetContinuousStates`,
/// `fmi2GetNominalsOfContinuousStates`: fill an array of `n` Reals.
pub type fmi2GetRealArrayTYPE =
    unsafe extern "C" fn(c: fmi2Component, values: *mut fmi2Real, n: usize) -> fmi2Status;

/// The 10 entry points an FMI 2.0 Model Exchange FMU adds to the 25 common
/// ones (the first 25 of [`CS_FUNCTION_NAMES`]).
pub const ME_FUNCTION_NAMES: [&str; 10] = [
    "fmi2EnterEventMode",
    "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep",
    "fmi2SetTime",
    "fmi2SetContinuousStates",
    "fmi2GetDerivatives",
    "fmi2GetEventIndicators",
    "fmi2GetContinuousStates",
    "fmi2GetNominalsOfContinuousStates",
];

/// The 34 entry points of an FMI 2.0 Co-Simulation FMU: the 25 common
/// functions followed by the 9 co-simulation ones, as the standard lists them.
pub const CS_FUNCTION_NAMES: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_round_trips_through_raw() {
        for raw in 0..6 {
            let s = fmi2Status::from_raw(raw).expect("in range");
            assert_eq!(s as c_int, raw);
        }
        assert_eq!(fmi2Status::from_raw(6), None);
        assert_eq!(fmi2Status::fmi2Discard.name(), "fmi2Discard");
    }

    #[test]
    fn function_names_are_unique() {
        let mut names = CS_FUNCTION_NAMES.to_vec();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), 34);
    }
}
