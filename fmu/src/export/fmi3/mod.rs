//! The export layer, FMI 3.0 Co-Simulation: the same [`Plant`] tables and
//! the same instance (state machine, checks, integration, FMU states) as
//! FMI 2.0, behind the `fmi3*` entry points.
//!
//! [`export_fmu!`](crate::export_fmu) emits them beside the `fmi2*` ones, so
//! one plant library serves both standards (the symbol names differ), and
//! `qimpc_model_description3` returns the FMI 3.0 `modelDescription.xml`
//! ([`model_description3`]). Value references are those of FMI 2.0; FMI
//! 3.0's mandatory independent variable `time` is added after them. All
//! variables are scalars, so every call moves one value per reference.
//! `fmi3DoStep` never returns early and never asks for event handling.
//! The same FMU is also a Model Exchange FMU (its `me` module: the plant's states
//! are the continuous states, `der(<state>)` their derivatives, added after
//! `time`). Event mode in Co-Simulation (`eventModeUsed`), intermediate
//! update, Scheduled Execution, clocks and the other types are refused
//! with `fmi3Error` and a log line.

mod me;
mod xml;

use std::any::TypeId;
use std::collections::BTreeMap;
use std::ffi::{CString, c_char};
use std::sync::Mutex;

use crate::abi::{fmi2CallbackFunctions, fmi2Component, fmi2FMUstate, fmi2Status};
use crate::abi3::*;

use super::ffi::{c_str, guard, register, slice, slice_mut, with};
use super::instance::{ANY, Instance, Mode, READABLE, WRITABLE};
use super::model::{Fmi2Instance, PlantFmu};
use super::{Description, Plant, description};

pub use me::*;
pub use xml::model_description3;

/// An FMI 3.0 logger and its environment.
#[derive(Debug, Clone, Copy)]
pub struct Log3 {
    callback: fmi3LogMessageCallback,
    env: fmi3InstanceEnvironment,
}

impl Log3 {
    /// Passes one message (status 0..4 as in both standards).
    pub(crate) fn log(&self, status: i32, category: &str, message: &str) {
        let Some(f) = self.callback else {
            return;
        };
        let status = fmi3Status::from_raw(status).unwrap_or(fmi3Status::fmi3Error);
        let category = CString::new(category).unwrap_or_default();
        let message = CString::new(message.replace('\0', " ")).unwrap_or_default();
        // SAFETY: the host's callback with its own environment; the strings
        // are NUL-terminated and outlive the call.
        unsafe { f(self.env, status, category.as_ptr(), message.as_ptr()) };
    }
}

fn status3(s: fmi2Status) -> fmi3Status {
    fmi3Status::from_raw(s as i32).unwrap_or(fmi3Status::fmi3Error)
}

const OK: fmi2Status = fmi2Status::fmi2OK;

/// The FMI 3.0 description text and its instantiation token, per plant.
pub(crate) struct Description3 {
    pub xml: String,
    pub xml_c: CString,
    pub token: String,
}

/// The FMI 3.0 description of plant `P`, built once.
pub(crate) fn description3<P: Plant>() -> &'static Description3 {
    static CACHE: Mutex<BTreeMap<TypeId, &'static Description3>> = Mutex::new(BTreeMap::new());
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    cache.entry(TypeId::of::<P>()).or_insert_with(|| {
        let (xml, token) = xml::write3::<P>(description::<P>());
        Box::leak(Box::new(Description3 {
            xml_c: CString::new(xml.clone()).unwrap_or_default(),
            xml,
            token,
        }))
    })
}

/// The value reference of `time` (after the table's).
fn time_vr<P: Plant>() -> u32 {
    description::<P>().variables.len() as u32
}

/// Pointer to the FMI 3.0 `modelDescription.xml`, NUL-terminated.
pub fn model_description3_ptr<P: Plant>() -> *const c_char {
    guard(std::ptr::null(), || description3::<P>().xml_c.as_ptr())
}

/// `fmi3GetVersion`.
pub fn fmi3_get_version() -> *const c_char {
    FMI3_VERSION.as_ptr()
}

/// Runs an FMI 2.0-shaped body of the shared instance and maps the status.
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
unsafe fn with3<P: Plant>(
    c: fmi3Instance,
    function: &str,
    allowed: &[Mode],
    body: impl FnOnce(&mut Instance) -> Result<fmi2Status, String>,
) -> fmi3Status {
    // SAFETY: forwarded; `with` checks the registry before dereferencing.
    status3(unsafe { with::<PlantFmu<P>>(c as fmi2Component, function, allowed, body) })
}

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
    unsafe { super::fmi2_free_instance::<PlantFmu<P>>(c as fmi2Component) }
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
        super::fmi2_set_debug_logging::<PlantFmu<P>>(c as fmi2Component, on as i32, n, categories)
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

/// Checks `nValues == nvr` (all variables are scalars).
fn scalars(function: &str, nvr: usize, n_values: usize) -> Result<(), String> {
    if nvr == n_values {
        Ok(())
    } else {
        Err(format!(
            "{function}: nValues = {n_values} for {nvr} scalar variables"
        ))
    }
}

/// Runs `body` with the checked value references of a getter or setter of
/// scalars (`nValues == nvr`).
///
/// # Safety
/// `c` is any pointer; `vr` valid for `nvr`.
unsafe fn with_refs<P: Plant>(
    c: fmi3Instance,
    function: &str,
    allowed: &[Mode],
    (vr, nvr, n_values): (*const fmi3ValueReference, usize, usize),
    body: impl FnOnce(&mut Instance, &[u32]) -> Result<(), String>,
) -> fmi3Status {
    // SAFETY: see `with3`; the slice is checked for null and length.
    unsafe {
        with3::<P>(c, function, allowed, |inst| {
            scalars(function, nvr, n_values)?;
            body(inst, slice(vr, nvr, "vr")?)?;
            Ok(OK)
        })
    }
}

/// `fmi3GetFloat64` (`time` included).
///
/// # Safety
/// `vr` valid for `nvr`, `values` for `n_values`.
pub unsafe fn fmi3_get_float64<P: Plant>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3Float64,
    n_values: usize,
) -> fmi3Status {
    let refs = (vr, nvr, n_values);
    // SAFETY: see `with_refs`; the slice is checked for null and length.
    unsafe {
        with_refs::<P>(c, "fmi3GetFloat64", READABLE, refs, |inst, vrs| {
            let out = slice_mut(values, n_values, "values")?;
            let t = time_vr::<P>();
            let nx = inst.desc.nx as u32;
            let mut dx = vec![];
            for (o, &r) in out.iter_mut().zip(vrs) {
                if r == t {
                    *o = inst.data.time;
                } else if r > t && r - t <= nx {
                    if dx.is_empty() {
                        dx = vec![0.0; nx as usize];
                        inst.derivatives::<P>(&mut dx);
                    }
                    *o = dx[(r - t - 1) as usize];
                } else {
                    let mut one = [0.0];
                    inst.get_real(&[r], &mut one)?;
                    *o = one[0];
                }
            }
            Ok(())
        })
    }
}

/// `fmi3SetFloat64` (`time` cannot be set).
///
/// # Safety
/// `vr` valid for `nvr`, `values` for `n_values`.
pub unsafe fn fmi3_set_float64<P: Plant>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Float64,
    n_values: usize,
) -> fmi3Status {
    let refs = (vr, nvr, n_values);
    // SAFETY: see `with_refs`; the slice is checked for null and length.
    unsafe {
        with_refs::<P>(c, "fmi3SetFloat64", WRITABLE, refs, |inst, vrs| {
            let vals = slice(values, n_values, "values")?;
            let t = time_vr::<P>();
            if let Some(r) = vrs
                .iter()
                .find(|&&r| r >= t && r <= t + inst.desc.nx as u32)
            {
                return Err(format!(
                    "value reference {r} is `time` or a derivative: it cannot be set"
                ));
            }
            inst.set_real(vrs, vals)
        })
    }
}

/// `fmi3GetInt32` (the `method` parameter).
///
/// # Safety
/// `vr` valid for `nvr`, `values` for `n_values`.
pub unsafe fn fmi3_get_int32<P: Plant>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3Int32,
    n_values: usize,
) -> fmi3Status {
    let refs = (vr, nvr, n_values);
    // SAFETY: see `with_refs`; the slice is checked for null and length.
    unsafe {
        with_refs::<P>(c, "fmi3GetInt32", READABLE, refs, |inst, vrs| {
            inst.get_integer(vrs, slice_mut(values, n_values, "values")?)
        })
    }
}

/// `fmi3SetInt32` (the `method` parameter).
///
/// # Safety
/// `vr` valid for `nvr`, `values` for `n_values`.
pub unsafe fn fmi3_set_int32<P: Plant>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Int32,
    n_values: usize,
) -> fmi3Status {
    let refs = (vr, nvr, n_values);
    // SAFETY: see `with_refs`; the slice is checked for null and length.
    unsafe {
        with_refs::<P>(c, "fmi3SetInt32", WRITABLE, refs, |inst, vrs| {
            inst.set_integer(vrs, slice(values, n_values, "values")?)
        })
    }
}

/// A getter or setter of a type the FMU has no variable of: fine for no
/// references, an error naming the reference otherwise.
///
/// # Safety
/// `vr` valid for `nvr`.
pub unsafe fn fmi3_no_variables<P: Plant>(
    c: fmi3Instance,
    function: &str,
    vr: *const fmi3ValueReference,
    nvr: usize,
) -> fmi3Status {
    // SAFETY: see `with3`.
    unsafe {
        with3::<P>(c, function, ANY, |_| {
            let vrs = slice(vr, nvr, "vr")?;
            match vrs.first() {
                None => Ok(OK),
                Some(r) => Err(format!(
                    "value reference {r}: the FMU has no variable of this type"
                )),
            }
        })
    }
}

/// A function this FMU does not provide: `fmi3Error` and a log line.
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
pub unsafe fn fmi3_unsupported<P: Plant>(c: fmi3Instance, function: &str) -> fmi3Status {
    // SAFETY: see `with3`.
    unsafe {
        with3::<P>(c, function, ANY, |_| {
            Err(format!(
                "not provided: {} is a Co-Simulation FMU without event mode, clocks or derivatives",
                description::<P>().id
            ))
        })
    }
}

/// `fmi3GetFMUState`.
///
/// # Safety
/// `state` null or valid.
pub unsafe fn fmi3_get_fmu_state<P: Plant>(
    c: fmi3Instance,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: the FMI 2.0 body validates the pointers; the states are the same.
    status3(unsafe {
        super::fmi2_get_fmu_state::<PlantFmu<P>>(c as fmi2Component, state as *mut fmi2FMUstate)
    })
}

/// `fmi3SetFMUState`.
///
/// # Safety
/// `state` any pointer; used only if this instance made it.
pub unsafe fn fmi3_set_fmu_state<P: Plant>(c: fmi3Instance, state: fmi3FMUState) -> fmi3Status {
    // SAFETY: as above.
    status3(unsafe {
        super::fmi2_set_fmu_state::<PlantFmu<P>>(c as fmi2Component, state as fmi2FMUstate)
    })
}

/// `fmi3FreeFMUState`.
///
/// # Safety
/// `state` null or valid.
pub unsafe fn fmi3_free_fmu_state<P: Plant>(
    c: fmi3Instance,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: as above.
    status3(unsafe {
        super::fmi2_free_fmu_state::<PlantFmu<P>>(c as fmi2Component, state as *mut fmi2FMUstate)
    })
}

/// `fmi3SerializedFMUStateSize`.
///
/// # Safety
/// `size` null or valid.
pub unsafe fn fmi3_serialized_fmu_state_size<P: Plant>(
    c: fmi3Instance,
    state: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    // SAFETY: as above.
    status3(unsafe {
        super::fmi2_serialized_fmu_state_size::<PlantFmu<P>>(
            c as fmi2Component,
            state as fmi2FMUstate,
            size,
        )
    })
}

/// `fmi3SerializeFMUState`.
///
/// # Safety
/// `bytes` valid for `size`.
pub unsafe fn fmi3_serialize_fmu_state<P: Plant>(
    c: fmi3Instance,
    state: fmi3FMUState,
    bytes: *mut fmi3Byte,
    size: usize,
) -> fmi3Status {
    // SAFETY: as above.
    status3(unsafe {
        super::fmi2_serialize_fmu_state::<PlantFmu<P>>(
            c as fmi2Component,
            state as fmi2FMUstate,
            bytes as *mut crate::abi::fmi2Byte,
            size,
        )
    })
}

/// `fmi3DeserializeFMUState`.
///
/// # Safety
/// `bytes` valid for `size`; `state` null or valid.
pub unsafe fn fmi3_deserialize_fmu_state<P: Plant>(
    c: fmi3Instance,
    bytes: *const fmi3Byte,
    size: usize,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: as above.
    status3(unsafe {
        super::fmi2_de_serialize_fmu_state::<PlantFmu<P>>(
            c as fmi2Component,
            bytes as *const crate::abi::fmi2Byte,
            size,
            state as *mut fmi2FMUstate,
        )
    })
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
