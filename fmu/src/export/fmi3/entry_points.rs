//! The `fmi3*` symbols of a plant library, emitted by one macro.

/// Emits the `fmi3*` entry points of plant `$plant` and
/// `qimpc_model_description3`; invoked by [`export_fmu!`](crate::export_fmu).
#[macro_export]
#[doc(hidden)]
macro_rules! export_fmi3_entry_points {
    ($plant:ty) => {
        const _: () = {
            use ::std::ffi::c_char;
            use $crate::abi3::*;
            use $crate::export::fmi3 as e;
            type P = $plant;

            /// The plant's FMI 3.0 `modelDescription.xml` (not an FMI function).
            #[unsafe(no_mangle)]
            pub extern "C" fn qimpc_model_description3() -> *const c_char {
                e::model_description3_ptr::<P>()
            }
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi3GetVersion() -> *const c_char {
                e::fmi3_get_version()
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetDebugLogging(
                c: fmi3Instance,
                on: fmi3Boolean,
                n: usize,
                cats: *const fmi3String,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_set_debug_logging::<P>(c, on, n, cats) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                name: fmi3String,
                token: fmi3String,
                resources: fmi3String,
                visible: fmi3Boolean,
                logging_on: fmi3Boolean,
                event_mode_used: fmi3Boolean,
                early_return_allowed: fmi3Boolean,
                required: *const fmi3ValueReference,
                n_required: usize,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                update: fmi3IntermediateUpdateCallback,
            ) -> fmi3Instance {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe {
                    e::fmi3_instantiate_co_simulation::<P>(
                        name,
                        token,
                        resources,
                        visible,
                        logging_on,
                        event_mode_used,
                        early_return_allowed,
                        required,
                        n_required,
                        env,
                        log,
                        update,
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                name: fmi3String,
                token: fmi3String,
                _resources: fmi3String,
                _visible: fmi3Boolean,
                _logging_on: fmi3Boolean,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
            ) -> fmi3Instance {
                // SAFETY: forwarded; the callee validates the strings.
                unsafe { e::fmi3_instantiate_model_exchange::<P>(name, token, env, log) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                _name: fmi3String,
                _token: fmi3String,
                _resources: fmi3String,
                _visible: fmi3Boolean,
                _logging_on: fmi3Boolean,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                _clock_update: *const ::std::ffi::c_void,
                _lock: *const ::std::ffi::c_void,
                _unlock: *const ::std::ffi::c_void,
            ) -> fmi3Instance {
                // SAFETY: forwarded; only the logger is used.
                unsafe { e::fmi3_instantiate_scheduled_execution::<P>(env, log) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3FreeInstance(c: fmi3Instance) {
                // SAFETY: forwarded unchanged; the callee checks the instance.
                unsafe { e::fmi3_free_instance::<P>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                c: fmi3Instance,
                tol_defined: fmi3Boolean,
                tol: fmi3Float64,
                start: fmi3Float64,
                stop_defined: fmi3Boolean,
                stop: fmi3Float64,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee checks the instance.
                unsafe {
                    e::fmi3_enter_initialization_mode::<P>(c, tol_defined, tol, start, stop_defined, stop)
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(c: fmi3Instance) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee checks the instance.
                unsafe { e::fmi3_exit_initialization_mode::<P>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3Terminate(c: fmi3Instance) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee checks the instance.
                unsafe { e::fmi3_terminate::<P>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3Reset(c: fmi3Instance) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee checks the instance.
                unsafe { e::fmi3_reset::<P>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetFloat64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *mut fmi3Float64,
                nv: usize,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_get_float64::<P>(c, vr, nvr, v, nv) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetFloat64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *const fmi3Float64,
                nv: usize,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_set_float64::<P>(c, vr, nvr, v, nv) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *mut fmi3Int32,
                nv: usize,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_get_int32::<P>(c, vr, nvr, v, nv) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *const fmi3Int32,
                nv: usize,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_set_int32::<P>(c, vr, nvr, v, nv) }
            }
            $crate::export_fmi3_entry_points!(@none
                fmi3GetFloat32 fmi3GetInt8 fmi3GetUInt8 fmi3GetInt16 fmi3GetUInt16 fmi3GetUInt32
                fmi3GetInt64 fmi3GetUInt64 fmi3GetBoolean fmi3GetString fmi3GetBinary fmi3GetClock
                fmi3SetFloat32 fmi3SetInt8 fmi3SetUInt8 fmi3SetInt16 fmi3SetUInt16 fmi3SetUInt32
                fmi3SetInt64 fmi3SetUInt64 fmi3SetBoolean fmi3SetString fmi3SetBinary fmi3SetClock
            );
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetFMUState(c: fmi3Instance, s: *mut fmi3FMUState) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_get_fmu_state::<P>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetFMUState(c: fmi3Instance, s: fmi3FMUState) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_set_fmu_state::<P>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3FreeFMUState(c: fmi3Instance, s: *mut fmi3FMUState) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_free_fmu_state::<P>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
                c: fmi3Instance,
                s: fmi3FMUState,
                size: *mut usize,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_serialized_fmu_state_size::<P>(c, s, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SerializeFMUState(
                c: fmi3Instance,
                s: fmi3FMUState,
                b: *mut fmi3Byte,
                size: usize,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_serialize_fmu_state::<P>(c, s, b, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(
                c: fmi3Instance,
                b: *const fmi3Byte,
                size: usize,
                s: *mut fmi3FMUState,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_deserialize_fmu_state::<P>(c, b, size, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3DoStep(
                c: fmi3Instance,
                t: fmi3Float64,
                h: fmi3Float64,
                no_prior: fmi3Boolean,
                event: *mut fmi3Boolean,
                terminate: *mut fmi3Boolean,
                early: *mut fmi3Boolean,
                last: *mut fmi3Float64,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_do_step::<P>(c, t, h, no_prior, event, terminate, early, last) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3EnterEventMode(c: fmi3Instance) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee checks the instance.
                unsafe { e::fmi3_enter_event_mode::<P>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(c: fmi3Instance) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee checks the instance.
                unsafe { e::fmi3_enter_continuous_time_mode::<P>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
                c: fmi3Instance,
                a: *mut fmi3Boolean,
                b: *mut fmi3Boolean,
                d: *mut fmi3Boolean,
                f: *mut fmi3Boolean,
                g: *mut fmi3Boolean,
                next: *mut fmi3Float64,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_update_discrete_states::<P>(c, a, b, d, f, g, next) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3CompletedIntegratorStep(
                c: fmi3Instance,
                no_prior: fmi3Boolean,
                enter: *mut fmi3Boolean,
                terminate: *mut fmi3Boolean,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_completed_integrator_step::<P>(c, no_prior, enter, terminate) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetTime(c: fmi3Instance, t: fmi3Float64) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee checks the instance.
                unsafe { e::fmi3_set_time::<P>(c, t) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetContinuousStates(
                c: fmi3Instance,
                x: *const fmi3Float64,
                n: usize,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_set_continuous_states::<P>(c, x, n) }
            }
            $crate::export_fmi3_entry_points!(@array
                fmi3GetContinuousStates States
                fmi3GetContinuousStateDerivatives Derivatives
                fmi3GetNominalsOfContinuousStates Nominals
                fmi3GetEventIndicators EventIndicators
            );
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(
                c: fmi3Instance,
                n: *mut usize,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_get_number::<P>(c, true, n) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(
                c: fmi3Instance,
                n: *mut usize,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_get_number::<P>(c, false, n) }
            }
            $crate::export_fmi3_entry_points!(@unsupported
                fmi3EnterStepMode
                fmi3EnterConfigurationMode fmi3ExitConfigurationMode fmi3EvaluateDiscreteStates
                fmi3GetNumberOfVariableDependencies fmi3GetVariableDependencies
                fmi3GetDirectionalDerivative fmi3GetAdjointDerivative fmi3GetOutputDerivatives
                fmi3GetIntervalDecimal fmi3GetIntervalFraction fmi3GetShiftDecimal fmi3GetShiftFraction
                fmi3SetIntervalDecimal fmi3SetIntervalFraction fmi3SetShiftDecimal fmi3SetShiftFraction
                fmi3ActivateModelPartition
            );
        };
    };
    // The Float64 array getters of Model Exchange.
    (@array $($name:ident $which:ident)*) => {
        $(
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn $name(
                c: fmi3Instance,
                values: *mut fmi3Float64,
                n: usize,
            ) -> fmi3Status {
                // SAFETY: forwarded unchanged; the callee validates every pointer.
                unsafe { e::fmi3_get_array::<P>(c, e::MeArray::$which, values, n) }
            }
        )*
    };
    // Typed getters and setters of types the plants have no variable of:
    // (instance, value references, count, ...) -> fmi3Status.
    (@none $($name:ident)*) => {
        $(
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn $name(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                _values: *mut ::std::ffi::c_void,
                _n_values: usize,
            ) -> fmi3Status {
                // SAFETY: only the instance and the references are read.
                // (fmi3GetBinary/fmi3SetBinary have one more argument and
                // fmi3GetClock/fmi3SetClock one fewer; on the C calling
                // conventions of the platforms built for, unused trailing
                // arguments are ignored by the callee.)
                unsafe { e::fmi3_no_variables::<P>(c, stringify!($name), vr, nvr) }
            }
        )*
    };
    // Functions of interfaces and features the plants do not provide:
    // (instance, ...) -> fmi3Status.
    (@unsupported $($name:ident)*) => {
        $(
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn $name(c: fmi3Instance) -> fmi3Status {
                // SAFETY: only the instance is read; the remaining arguments
                // of the C signature are not used (passed in registers or by
                // the caller on the platforms built for, and ignored).
                unsafe { e::fmi3_unsupported::<P>(c, stringify!($name)) }
            }
        )*
    };
}
