//! The FMU's shared library with its 34 entry points resolved.

use std::ffi::{CStr, c_void};
use std::path::{Path, PathBuf};

use crate::abi::*;

use super::Error;

/// The entry points, as typed function pointers. All 34 are resolved up
/// front so that a broken FMU fails at load time; a few (directional
/// derivatives, input derivatives, asynchronous steps) are not called yet.
#[allow(dead_code)]
pub(crate) struct Functions {
    pub get_types_platform: fmi2GetTypesPlatformTYPE,
    pub get_version: fmi2GetVersionTYPE,
    pub set_debug_logging: fmi2SetDebugLoggingTYPE,
    pub instantiate: fmi2InstantiateTYPE,
    pub free_instance: fmi2FreeInstanceTYPE,
    pub setup_experiment: fmi2SetupExperimentTYPE,
    pub enter_initialization_mode: fmi2ComponentTYPE,
    pub exit_initialization_mode: fmi2ComponentTYPE,
    pub terminate: fmi2ComponentTYPE,
    pub reset: fmi2ComponentTYPE,
    pub get_real: fmi2GetRealTYPE,
    pub get_integer: fmi2GetIntegerTYPE,
    pub get_boolean: fmi2GetBooleanTYPE,
    pub get_string: fmi2GetStringTYPE,
    pub set_real: fmi2SetRealTYPE,
    pub set_integer: fmi2SetIntegerTYPE,
    pub set_boolean: fmi2SetBooleanTYPE,
    pub set_string: fmi2SetStringTYPE,
    pub get_fmu_state: fmi2GetFMUstateTYPE,
    pub set_fmu_state: fmi2SetFMUstateTYPE,
    pub free_fmu_state: fmi2FreeFMUstateTYPE,
    pub serialized_fmu_state_size: fmi2SerializedFMUstateSizeTYPE,
    pub serialize_fmu_state: fmi2SerializeFMUstateTYPE,
    pub de_serialize_fmu_state: fmi2DeSerializeFMUstateTYPE,
    pub get_directional_derivative: fmi2GetDirectionalDerivativeTYPE,
    pub set_real_input_derivatives: fmi2SetRealInputDerivativesTYPE,
    pub get_real_output_derivatives: fmi2GetRealOutputDerivativesTYPE,
    pub do_step: fmi2DoStepTYPE,
    pub cancel_step: fmi2ComponentTYPE,
    pub get_status: fmi2GetStatusTYPE,
    pub get_real_status: fmi2GetRealStatusTYPE,
    pub get_integer_status: fmi2GetIntegerStatusTYPE,
    pub get_boolean_status: fmi2GetBooleanStatusTYPE,
    pub get_string_status: fmi2GetStringStatusTYPE,
}

/// The Model Exchange entry points ([`ME_FUNCTION_NAMES`]).
pub(crate) struct MeFunctions {
    pub enter_event_mode: fmi2ComponentTYPE,
    pub new_discrete_states: fmi2NewDiscreteStatesTYPE,
    pub enter_continuous_time_mode: fmi2ComponentTYPE,
    pub completed_integrator_step: fmi2CompletedIntegratorStepTYPE,
    pub set_time: fmi2SetTimeTYPE,
    pub set_continuous_states: fmi2SetContinuousStatesTYPE,
    pub get_derivatives: fmi2GetRealArrayTYPE,
    pub get_event_indicators: fmi2GetRealArrayTYPE,
    pub get_continuous_states: fmi2GetRealArrayTYPE,
    pub get_nominals_of_continuous_states: fmi2GetRealArrayTYPE,
}

/// Which interfaces' entry points a library must export.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Interfaces {
    /// The 9 co-simulation functions.
    pub co_simulation: bool,
    /// The 10 model-exchange functions.
    pub model_exchange: bool,
}

/// A loaded FMU library. The function pointers stay valid as long as the
/// library is loaded, that is as long as this value lives.
pub(crate) struct Library {
    /// The common functions and, for a Co-Simulation FMU, the CS ones. For
    /// a Model-Exchange-only FMU the CS pointers are never called: they are
    /// set to a stub that returns `fmi2Error` (see [`Library::load`]).
    pub fns: Functions,
    /// The Model Exchange functions, if the FMU declares Model Exchange.
    pub me: Option<MeFunctions>,
    pub path: PathBuf,
    _lib: libloading::Library,
}

impl Library {
    /// Loads the library (`RTLD_NOW | RTLD_LOCAL`), resolves the 34 entry
    /// points and checks the version and types platform.
    pub fn load(path: &Path, interfaces: Interfaces) -> Result<Self, Error> {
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

        let required = CS_FUNCTION_NAMES[..25]
            .iter()
            .chain(if interfaces.co_simulation {
                &CS_FUNCTION_NAMES[25..]
            } else {
                &[][..]
            })
            .chain(if interfaces.model_exchange {
                &ME_FUNCTION_NAMES[..]
            } else {
                &[][..]
            });
        let missing: Vec<&'static str> = required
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
                // FMI 2.0 signature of that name from `fmi2FunctionTypes.h`.
                let symbol = unsafe { lib.get($name.as_bytes()) };
                *symbol.map_err(|_| Error::MissingSymbol {
                    path: path.to_path_buf(),
                    missing: vec![$name],
                })?
            }};
        }
        // A CS function of a Model-Exchange-only FMU: never called (the host
        // makes no CS instance of it), a stub returning fmi2Error if it were.
        macro_rules! cs {
            ($name:literal, $stub:expr) => {
                if interfaces.co_simulation {
                    resolve!($name)
                } else {
                    $stub
                }
            };
        }
        let fns = Functions {
            get_types_platform: resolve!("fmi2GetTypesPlatform"),
            get_version: resolve!("fmi2GetVersion"),
            set_debug_logging: resolve!("fmi2SetDebugLogging"),
            instantiate: resolve!("fmi2Instantiate"),
            free_instance: resolve!("fmi2FreeInstance"),
            setup_experiment: resolve!("fmi2SetupExperiment"),
            enter_initialization_mode: resolve!("fmi2EnterInitializationMode"),
            exit_initialization_mode: resolve!("fmi2ExitInitializationMode"),
            terminate: resolve!("fmi2Terminate"),
            reset: resolve!("fmi2Reset"),
            get_real: resolve!("fmi2GetReal"),
            get_integer: resolve!("fmi2GetInteger"),
            get_boolean: resolve!("fmi2GetBoolean"),
            get_string: resolve!("fmi2GetString"),
            set_real: resolve!("fmi2SetReal"),
            set_integer: resolve!("fmi2SetInteger"),
            set_boolean: resolve!("fmi2SetBoolean"),
            set_string: resolve!("fmi2SetString"),
            get_fmu_state: resolve!("fmi2GetFMUstate"),
            set_fmu_state: resolve!("fmi2SetFMUstate"),
            free_fmu_state: resolve!("fmi2FreeFMUstate"),
            serialized_fmu_state_size: resolve!("fmi2SerializedFMUstateSize"),
            serialize_fmu_state: resolve!("fmi2SerializeFMUstate"),
            de_serialize_fmu_state: resolve!("fmi2DeSerializeFMUstate"),
            get_directional_derivative: resolve!("fmi2GetDirectionalDerivative"),
            set_real_input_derivatives: cs!(
                "fmi2SetRealInputDerivatives",
                stub::set_real_input_derivatives
            ),
            get_real_output_derivatives: cs!(
                "fmi2GetRealOutputDerivatives",
                stub::get_real_output_derivatives
            ),
            do_step: cs!("fmi2DoStep", stub::do_step),
            cancel_step: cs!("fmi2CancelStep", stub::component),
            get_status: cs!("fmi2GetStatus", stub::get_status),
            get_real_status: cs!("fmi2GetRealStatus", stub::get_real_status),
            get_integer_status: cs!("fmi2GetIntegerStatus", stub::get_integer_status),
            get_boolean_status: cs!("fmi2GetBooleanStatus", stub::get_boolean_status),
            get_string_status: cs!("fmi2GetStringStatus", stub::get_string_status),
        };
        let me = if interfaces.model_exchange {
            Some(MeFunctions {
                enter_event_mode: resolve!("fmi2EnterEventMode"),
                new_discrete_states: resolve!("fmi2NewDiscreteStates"),
                enter_continuous_time_mode: resolve!("fmi2EnterContinuousTimeMode"),
                completed_integrator_step: resolve!("fmi2CompletedIntegratorStep"),
                set_time: resolve!("fmi2SetTime"),
                set_continuous_states: resolve!("fmi2SetContinuousStates"),
                get_derivatives: resolve!("fmi2GetDerivatives"),
                get_event_indicators: resolve!("fmi2GetEventIndicators"),
                get_continuous_states: resolve!("fmi2GetContinuousStates"),
                get_nominals_of_continuous_states: resolve!("fmi2GetNominalsOfContinuousStates"),
            })
        } else {
            None
        };
        let this = Self {
            fns,
            me,
            path: path.to_path_buf(),
            _lib: lib,
        };
        this.check_text("fmi2GetVersion", this.fns.get_version, FMI2_VERSION)?;
        this.check_text(
            "fmi2GetTypesPlatform",
            this.fns.get_types_platform,
            FMI2_TYPES_PLATFORM,
        )?;
        Ok(this)
    }

    fn check_text(
        &self,
        function: &'static str,
        f: unsafe extern "C" fn() -> *const std::ffi::c_char,
        expected: &'static CStr,
    ) -> Result<(), Error> {
        // SAFETY: both functions take no argument and return a static string
        // (or, from a broken FMU, NULL, which is checked).
        let p = unsafe { f() };
        let found = if p.is_null() {
            "NULL".to_string()
        } else {
            // SAFETY: not NULL; FMI 2.0 returns a NUL-terminated string.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        };
        if found.as_bytes() != expected.to_bytes() {
            return Err(Error::Version {
                function,
                found,
                expected: expected.to_str().unwrap_or("?"),
            });
        }
        Ok(())
    }
}

/// Stand-ins for the co-simulation entry points of a Model-Exchange-only
/// FMU: each returns `fmi2Error` without touching its arguments.
mod stub {
    use crate::abi::*;

    pub unsafe extern "C" fn component(_: fmi2Component) -> fmi2Status {
        fmi2Status::fmi2Error
    }
    pub unsafe extern "C" fn set_real_input_derivatives(
        _: fmi2Component,
        _: *const fmi2ValueReference,
        _: usize,
        _: *const fmi2Integer,
        _: *const fmi2Real,
    ) -> fmi2Status {
        fmi2Status::fmi2Error
    }
    pub unsafe extern "C" fn get_real_output_derivatives(
        _: fmi2Component,
        _: *const fmi2ValueReference,
        _: usize,
        _: *const fmi2Integer,
        _: *mut fmi2Real,
    ) -> fmi2Status {
        fmi2Status::fmi2Error
    }
    pub unsafe extern "C" fn do_step(
        _: fmi2Component,
        _: fmi2Real,
        _: fmi2Real,
        _: fmi2Boolean,
    ) -> fmi2Status {
        fmi2Status::fmi2Error
    }
    pub unsafe extern "C" fn get_status(
        _: fmi2Component,
        _: fmi2StatusKind,
        _: *mut fmi2Status,
    ) -> fmi2Status {
        fmi2Status::fmi2Error
    }
    pub unsafe extern "C" fn get_real_status(
        _: fmi2Component,
        _: fmi2StatusKind,
        _: *mut fmi2Real,
    ) -> fmi2Status {
        fmi2Status::fmi2Error
    }
    pub unsafe extern "C" fn get_integer_status(
        _: fmi2Component,
        _: fmi2StatusKind,
        _: *mut fmi2Integer,
    ) -> fmi2Status {
        fmi2Status::fmi2Error
    }
    pub unsafe extern "C" fn get_boolean_status(
        _: fmi2Component,
        _: fmi2StatusKind,
        _: *mut fmi2Boolean,
    ) -> fmi2Status {
        fmi2Status::fmi2Error
    }
    pub unsafe extern "C" fn get_string_status(
        _: fmi2Component,
        _: fmi2StatusKind,
        _: *mut fmi2String,
    ) -> fmi2Status {
        fmi2Status::fmi2Error
    }
}
