//! An FMI 3.0 FMU's shared library with its entry points resolved.

use std::ffi::{CStr, c_void};
use std::path::{Path, PathBuf};

use crate::abi3::*;

use super::super::Error;

/// The Co-Simulation entry points (`fmi3EnterStepMode` is resolved for
/// event mode, which the host does not use yet).
#[allow(dead_code)]
pub(crate) struct CsFunctions {
    pub instantiate: fmi3InstantiateCoSimulationTYPE,
    pub enter_step_mode: fmi3InstanceTYPE,
    pub do_step: fmi3DoStepTYPE,
}

/// The Model Exchange entry points.
pub(crate) struct MeFunctions {
    pub instantiate: fmi3InstantiateModelExchangeTYPE,
    pub enter_continuous_time_mode: fmi3InstanceTYPE,
    pub completed_integrator_step: fmi3CompletedIntegratorStepTYPE,
    pub set_time: fmi3SetTimeTYPE,
    pub set_continuous_states: fmi3SetContinuousStatesTYPE,
    pub get_continuous_state_derivatives: fmi3GetFloat64ArrayTYPE,
    pub get_event_indicators: fmi3GetFloat64ArrayTYPE,
    pub get_continuous_states: fmi3GetFloat64ArrayTYPE,
    pub get_nominals_of_continuous_states: fmi3GetFloat64ArrayTYPE,
    pub get_number_of_event_indicators: fmi3GetCountTYPE,
    pub get_number_of_continuous_states: fmi3GetCountTYPE,
}

/// The common entry points and those of the interfaces the description
/// declares.
#[allow(dead_code)] // a few (debug logging) are resolved for completeness
pub(crate) struct Functions {
    pub get_version: fmi3GetVersionTYPE,
    pub set_debug_logging: fmi3SetDebugLoggingTYPE,
    pub free_instance: fmi3FreeInstanceTYPE,
    pub enter_initialization_mode: fmi3EnterInitializationModeTYPE,
    pub exit_initialization_mode: fmi3InstanceTYPE,
    pub enter_event_mode: fmi3InstanceTYPE,
    pub terminate: fmi3InstanceTYPE,
    pub reset: fmi3InstanceTYPE,
    pub get_float64: fmi3GetFloat64TYPE,
    pub get_int32: fmi3GetInt32TYPE,
    pub get_uint64: fmi3GetUInt64TYPE,
    pub get_boolean: fmi3GetBooleanTYPE,
    pub get_string: fmi3GetStringTYPE,
    pub set_float64: fmi3SetFloat64TYPE,
    pub set_int32: fmi3SetInt32TYPE,
    pub set_boolean: fmi3SetBooleanTYPE,
    pub set_string: fmi3SetStringTYPE,
    pub get_fmu_state: fmi3GetFMUStateTYPE,
    pub set_fmu_state: fmi3SetFMUStateTYPE,
    pub free_fmu_state: fmi3FreeFMUStateTYPE,
    pub serialized_fmu_state_size: fmi3SerializedFMUStateSizeTYPE,
    pub serialize_fmu_state: fmi3SerializeFMUStateTYPE,
    pub deserialize_fmu_state: fmi3DeserializeFMUStateTYPE,
    pub update_discrete_states: fmi3UpdateDiscreteStatesTYPE,
    pub cs: Option<CsFunctions>,
    pub me: Option<MeFunctions>,
}

/// A loaded FMI 3.0 library; the pointers live as long as this value.
pub(crate) struct Library {
    pub fns: Functions,
    pub path: PathBuf,
    _lib: libloading::Library,
}

impl Library {
    /// Loads the library (`RTLD_NOW | RTLD_LOCAL`), resolves the common
    /// entry points, those of Co-Simulation when `cs` and of Model Exchange
    /// when `me`, and checks `fmi3GetVersion`.
    pub fn load(path: &Path, cs: bool, me: bool) -> Result<Self, Error> {
        use libloading::os::unix::{Library as UnixLibrary, RTLD_LOCAL, RTLD_NOW};
        // SAFETY: loading runs the library's initialisers; an FMU is trusted
        // code to the same degree as any plug-in the user asks us to run.
        let lib: libloading::Library =
            unsafe { UnixLibrary::open(Some(path), RTLD_NOW | RTLD_LOCAL) }
                .map_err(|e| Error::Load {
                    path: path.to_path_buf(),
                    message: e.to_string(),
                })?
                .into();
        let wanted = COMMON_FUNCTION_NAMES
            .iter()
            .chain(if cs { &CS_FUNCTION_NAMES[..] } else { &[] })
            .chain(if me { &ME_FUNCTION_NAMES[..] } else { &[] });
        let missing: Vec<&'static str> = wanted
            .copied()
            // SAFETY: only the address is looked up; it is not called.
            .filter(|name| unsafe { lib.get::<*const c_void>(name.as_bytes()) }.is_err())
            .collect();
        if !missing.is_empty() {
            return Err(Error::MissingSymbol {
                path: path.to_path_buf(),
                missing,
            });
        }
        macro_rules! resolve {
            ($name:literal) => {{
                // SAFETY: the symbol exists (checked above); its type is the
                // FMI 3.0 signature of that name, declared in `abi3`.
                let symbol = unsafe { lib.get($name.as_bytes()) };
                *symbol.map_err(|_| Error::MissingSymbol {
                    path: path.to_path_buf(),
                    missing: vec![$name],
                })?
            }};
        }
        let cs_fns = if cs {
            Some(CsFunctions {
                instantiate: resolve!("fmi3InstantiateCoSimulation"),
                enter_step_mode: resolve!("fmi3EnterStepMode"),
                do_step: resolve!("fmi3DoStep"),
            })
        } else {
            None
        };
        let me_fns = if me {
            Some(MeFunctions {
                instantiate: resolve!("fmi3InstantiateModelExchange"),
                enter_continuous_time_mode: resolve!("fmi3EnterContinuousTimeMode"),
                completed_integrator_step: resolve!("fmi3CompletedIntegratorStep"),
                set_time: resolve!("fmi3SetTime"),
                set_continuous_states: resolve!("fmi3SetContinuousStates"),
                get_continuous_state_derivatives: resolve!("fmi3GetContinuousStateDerivatives"),
                get_event_indicators: resolve!("fmi3GetEventIndicators"),
                get_continuous_states: resolve!("fmi3GetContinuousStates"),
                get_nominals_of_continuous_states: resolve!("fmi3GetNominalsOfContinuousStates"),
                get_number_of_event_indicators: resolve!("fmi3GetNumberOfEventIndicators"),
                get_number_of_continuous_states: resolve!("fmi3GetNumberOfContinuousStates"),
            })
        } else {
            None
        };
        let fns = Functions {
            get_version: resolve!("fmi3GetVersion"),
            set_debug_logging: resolve!("fmi3SetDebugLogging"),
            free_instance: resolve!("fmi3FreeInstance"),
            enter_initialization_mode: resolve!("fmi3EnterInitializationMode"),
            exit_initialization_mode: resolve!("fmi3ExitInitializationMode"),
            enter_event_mode: resolve!("fmi3EnterEventMode"),
            terminate: resolve!("fmi3Terminate"),
            reset: resolve!("fmi3Reset"),
            get_float64: resolve!("fmi3GetFloat64"),
            get_int32: resolve!("fmi3GetInt32"),
            get_uint64: resolve!("fmi3GetUInt64"),
            get_boolean: resolve!("fmi3GetBoolean"),
            get_string: resolve!("fmi3GetString"),
            set_float64: resolve!("fmi3SetFloat64"),
            set_int32: resolve!("fmi3SetInt32"),
            set_boolean: resolve!("fmi3SetBoolean"),
            set_string: resolve!("fmi3SetString"),
            get_fmu_state: resolve!("fmi3GetFMUState"),
            set_fmu_state: resolve!("fmi3SetFMUState"),
            free_fmu_state: resolve!("fmi3FreeFMUState"),
            serialized_fmu_state_size: resolve!("fmi3SerializedFMUStateSize"),
            serialize_fmu_state: resolve!("fmi3SerializeFMUState"),
            deserialize_fmu_state: resolve!("fmi3DeserializeFMUState"),
            update_discrete_states: resolve!("fmi3UpdateDiscreteStates"),
            cs: cs_fns,
            me: me_fns,
        };
        // SAFETY: takes no argument and returns a static string (or, from a
        // broken FMU, NULL, which is checked).
        let p = unsafe { (fns.get_version)() };
        let found = if p.is_null() {
            "NULL".to_string()
        } else {
            // SAFETY: not NULL; FMI 3.0 returns a NUL-terminated string.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        };
        if !found.starts_with("3.") {
            return Err(Error::Version {
                function: "fmi3GetVersion",
                found,
                expected: "3.0",
            });
        }
        Ok(Self {
            fns,
            path: path.to_path_buf(),
            _lib: lib,
        })
    }
}
