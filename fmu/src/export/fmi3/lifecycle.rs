//! The FMI 3.0 life cycle: instantiation (CS, ME; Scheduled Execution
//! refused), logging, initialization, stepping, termination and reset.

use super::*;

/// `fmi3InstantiateCoSimulation`: checks the token and refuses event mode
/// and intermediate variables (the FMU has neither).
///
/// # Safety
/// Strings null or NUL-terminated; `required` valid for `n_required`.
#[allow(clippy::too_many_arguments)]
pub unsafe fn fmi3_instantiate_co_simulation<P: Plant>(
    instance_name: fmi3String,
    token: fmi3String,
    _resource_path: fmi3String,
    _visible: fmi3Boolean,
    _logging_on: fmi3Boolean,
    event_mode_used: fmi3Boolean,
    _early_return_allowed: fmi3Boolean,
    _required: *const fmi3ValueReference,
    n_required: usize,
    env: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    _intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    let log = Log3 {
        callback: log_message,
        env,
    };
    // SAFETY: forwarded; null or NUL-terminated.
    unsafe {
        instantiate3::<P>(
            "fmi3InstantiateCoSimulation",
            instance_name,
            token,
            log,
            |desc| {
                if event_mode_used {
                    return Err(format!(
                        "{} has no event mode (hasEventMode=\"false\")",
                        desc.id
                    ));
                }
                if n_required > 0 {
                    return Err(format!(
                        "{} has no intermediate update ({n_required} required intermediate variables)",
                        desc.id
                    ));
                }
                Ok(None)
            },
        )
    }
}

/// `fmi3InstantiateModelExchange`: checks the token.
///
/// # Safety
/// Strings null or NUL-terminated.
pub unsafe fn fmi3_instantiate_model_exchange<P: Plant>(
    instance_name: fmi3String,
    token: fmi3String,
    env: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    let log = Log3 {
        callback: log_message,
        env,
    };
    // SAFETY: forwarded; null or NUL-terminated.
    unsafe {
        instantiate3::<P>(
            "fmi3InstantiateModelExchange",
            instance_name,
            token,
            log,
            |_| Ok(Some(MeMode::Event)),
        )
    }
}

/// The instantiation both interfaces share: the instance name, the token,
/// the interface's own checks (`check`, which also gives the Model
/// Exchange mode if any) and the table; a refusal is logged as
/// `function: ...` through `log`.
///
/// # Safety
/// Strings null or NUL-terminated.
unsafe fn instantiate3<P: Plant>(
    function: &str,
    instance_name: fmi3String,
    token: fmi3String,
    log: Log3,
    check: impl FnOnce(&Description) -> Result<Option<MeMode>, String>,
) -> fmi3Instance {
    guard(std::ptr::null_mut(), || {
        let desc = description::<P>();
        let d3 = description3::<P>();
        let made = (|| {
            // SAFETY: null or NUL-terminated.
            let Some(name) = (unsafe { c_str(instance_name) }) else {
                return Err("instanceName is null or not UTF-8".to_string());
            };
            // SAFETY: null or NUL-terminated.
            match unsafe { c_str(token) } {
                Some(t) if t == d3.token => {}
                Some(t) => {
                    return Err(format!(
                        "instantiationToken {t} does not match {} {} (a stale modelDescription.xml?)",
                        desc.id, d3.token
                    ));
                }
                None => return Err("instantiationToken is null".into()),
            }
            let me3 = check(desc)?;
            if !desc.problems.is_empty() {
                return Err(desc.problems.join("; "));
            }
            let callbacks = fmi2CallbackFunctions {
                logger: None,
                allocate_memory: None,
                free_memory: None,
                step_finished: None,
                component_environment: std::ptr::null_mut(),
            };
            let mut inst = Instance::new(desc, CString::new(name).unwrap_or_default(), callbacks);
            inst.log3 = Some(log);
            inst.me3 = me3;
            Ok(inst)
        })();
        match made {
            Ok(inst) => register::<PlantFmu<P>>(inst).cast(),
            Err(message) => {
                log.log(3, "logStatusError", &format!("{function}: {message}"));
                std::ptr::null_mut()
            }
        }
    })
}

/// A Scheduled Execution instance: not provided.
///
/// # Safety
/// Nothing is dereferenced but the logger.
pub unsafe fn fmi3_instantiate_scheduled_execution<P: Plant>(
    env: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    guard(std::ptr::null_mut(), || {
        Log3 {
            callback: log_message,
            env,
        }
        .log(
            3,
            "logStatusError",
            &format!(
                "fmi3InstantiateScheduledExecution: {} has no Scheduled Execution",
                description::<P>().id
            ),
        );
        std::ptr::null_mut()
    })
}

/// `fmi3FreeInstance`.
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
pub unsafe fn fmi3_free_instance<P: Plant>(c: fmi3Instance) {
    // SAFETY: the FMI 2.0 body checks the registry.
    unsafe { crate::export::fmi2_free_instance::<PlantFmu<P>>(c as fmi2Component) }
}

/// `fmi3SetDebugLogging`.
///
/// # Safety
/// `categories` valid for `n`, each null or NUL-terminated.
pub unsafe fn fmi3_set_debug_logging<P: Plant>(
    c: fmi3Instance,
    on: fmi3Boolean,
    n: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    // SAFETY: the FMI 2.0 body validates every pointer.
    status3(unsafe {
        crate::export::fmi2_set_debug_logging::<PlantFmu<P>>(
            c as fmi2Component,
            on as i32,
            n,
            categories,
        )
    })
}

/// `fmi3EnterInitializationMode`: the start time, then initialization mode.
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
pub unsafe fn fmi3_enter_initialization_mode<P: Plant>(
    c: fmi3Instance,
    _tolerance_defined: fmi3Boolean,
    _tolerance: fmi3Float64,
    start_time: fmi3Float64,
    _stop_time_defined: fmi3Boolean,
    _stop_time: fmi3Float64,
) -> fmi3Status {
    // SAFETY: see `with3`.
    unsafe {
        with3::<P>(
            c,
            "fmi3EnterInitializationMode",
            &[Mode::Instantiated],
            |inst| {
                if !start_time.is_finite() {
                    return Err(format!("startTime must be finite, not {start_time}"));
                }
                inst.data.time = start_time;
                inst.mode = Mode::InitializationMode;
                Ok(OK)
            },
        )
    }
}

/// `fmi3ExitInitializationMode`: step mode (no event mode).
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
pub unsafe fn fmi3_exit_initialization_mode<P: Plant>(c: fmi3Instance) -> fmi3Status {
    // SAFETY: see `with3`.
    unsafe {
        with3::<P>(
            c,
            "fmi3ExitInitializationMode",
            &[Mode::InitializationMode],
            |inst| {
                inst.mode = Mode::StepComplete;
                if inst.me3.is_some() {
                    inst.me3 = Some(MeMode::Event);
                }
                Ok(OK)
            },
        )
    }
}

/// `fmi3Terminate`.
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
pub unsafe fn fmi3_terminate<P: Plant>(c: fmi3Instance) -> fmi3Status {
    // SAFETY: see `with3`.
    unsafe {
        with3::<P>(c, "fmi3Terminate", &[Mode::StepComplete], |inst| {
            inst.mode = Mode::Terminated;
            Ok(OK)
        })
    }
}

/// `fmi3Reset`.
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
pub unsafe fn fmi3_reset<P: Plant>(c: fmi3Instance) -> fmi3Status {
    // SAFETY: see `with3`.
    unsafe {
        with3::<P>(c, "fmi3Reset", ANY, |inst| {
            inst.reset();
            if inst.me3.is_some() {
                inst.me3 = Some(MeMode::Event);
            }
            Ok(OK)
        })
    }
}

/// `fmi3DoStep`: integrates [t, t + h]; never returns early.
///
/// # Safety
/// The four output pointers null or valid.
#[allow(clippy::too_many_arguments)]
pub unsafe fn fmi3_do_step<P: Plant>(
    c: fmi3Instance,
    t: fmi3Float64,
    h: fmi3Float64,
    _no_set_fmu_state_prior: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut fmi3Float64,
) -> fmi3Status {
    // SAFETY: see `with3`; each output pointer is checked for null.
    unsafe {
        with3::<P>(c, "fmi3DoStep", &[Mode::StepComplete], |inst| {
            if inst.me3.is_some() {
                return Err("fmi3DoStep on a Model Exchange instance".into());
            }
            if event_handling_needed.is_null()
                || terminate_simulation.is_null()
                || early_return.is_null()
                || last_successful_time.is_null()
            {
                return Err("an output argument is a null pointer".into());
            }
            *event_handling_needed = false;
            *terminate_simulation = false;
            *early_return = false;
            *last_successful_time = inst.data.time;
            let status = inst.do_step::<P>(t, h)?;
            *last_successful_time = inst.data.time;
            Ok(status)
        })
    }
}
