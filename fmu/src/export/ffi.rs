//! The generic bodies of the `fmi2*` entry points. Each checks its
//! pointers, the instance (created by this plant type and not freed) and
//! the state machine, then runs inside `catch_unwind`.
//!
//! # Safety (all functions)
//!
//! Pointers must be null or valid for the lengths passed, as FMI 2.0
//! requires of the host; a null pointer, a foreign or freed component, or a
//! foreign FMU state pointer is detected and rejected with `fmi2Error`.

use std::any::TypeId;
use std::collections::BTreeMap;
use std::ffi::{CStr, CString, c_char, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Mutex;

use crate::abi::*;

use super::instance::{self, ANY, Instance, Mode, READABLE, STATEFUL, Snapshot, WRITABLE};
use super::{Plant, description};

use fmi2Status::{fmi2Error as ERROR, fmi2OK as OK};

/// Live instances: address -> the plant type that created it.
pub(crate) static INSTANCES: Mutex<BTreeMap<usize, TypeId>> = Mutex::new(BTreeMap::new());

pub(crate) fn registry() -> std::sync::MutexGuard<'static, BTreeMap<usize, TypeId>> {
    INSTANCES.lock().unwrap_or_else(|e| e.into_inner())
}

/// The largest array an FMI call may pass (a sanity bound against garbage
/// lengths).
const MAX_LEN: usize = 1 << 24;

/// A host array as a slice; `n == 0` accepts a null pointer.
///
/// # Safety
/// `p` is null or valid for `n` reads.
pub(crate) unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T], String> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(format!("{what} is a null pointer (length {n})"));
    }
    if n > MAX_LEN {
        return Err(format!("length {n} of {what} is implausibly large"));
    }
    // SAFETY: non-null and, per the caller, valid for `n` elements.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// A host output array as a mutable slice.
///
/// # Safety
/// `p` is null or valid for `n` writes.
pub(crate) unsafe fn slice_mut<'a, T>(
    p: *mut T,
    n: usize,
    what: &str,
) -> Result<&'a mut [T], String> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(format!("{what} is a null pointer (length {n})"));
    }
    if n > MAX_LEN {
        return Err(format!("length {n} of {what} is implausibly large"));
    }
    // SAFETY: non-null and, per the caller, valid for `n` elements.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

pub(crate) fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs `body` on the instance behind `c` if it is a live instance of `P`
/// in one of the `allowed` modes; logs and returns `fmi2Error` otherwise.
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
pub(crate) unsafe fn with<P: Plant>(
    c: fmi2Component,
    function: &str,
    allowed: &[Mode],
    body: impl FnOnce(&mut Instance) -> Result<fmi2Status, String>,
) -> fmi2Status {
    if c.is_null() || registry().get(&(c as usize)) != Some(&TypeId::of::<P>()) {
        return ERROR;
    }
    // SAFETY: registered addresses come from Box::into_raw in
    // `fmi2_instantiate` and are unregistered before the box is dropped; FMI
    // forbids concurrent calls on one instance.
    let inst = unsafe { &mut *(c as *mut Instance) };
    if !allowed.contains(&inst.mode) {
        inst.log_error(&format!("{function}: not allowed in {}", inst.mode));
        return ERROR;
    }
    match catch_unwind(AssertUnwindSafe(|| body(&mut *inst))) {
        Ok(Ok(status)) => status,
        Ok(Err(message)) => {
            inst.log_error(&format!("{function}: {message}"));
            ERROR
        }
        Err(payload) => {
            inst.mode = Mode::Error;
            inst.log_error(&format!(
                "{function}: internal error: {}",
                panic_text(&*payload)
            ));
            ERROR
        }
    }
}

/// Runs an entry point body, turning a panic into `fallback`.
pub(crate) fn guard<T>(fallback: T, body: impl FnOnce() -> T) -> T {
    catch_unwind(AssertUnwindSafe(body)).unwrap_or(fallback)
}

/// Pointer to the plant's `modelDescription.xml`, NUL-terminated, valid for
/// the life of the process.
pub fn model_description_ptr<P: Plant>() -> *const c_char {
    guard(std::ptr::null(), || description::<P>().xml_c.as_ptr())
}

/// `fmi2GetTypesPlatform`.
pub fn fmi2_get_types_platform() -> *const c_char {
    FMI2_TYPES_PLATFORM.as_ptr()
}

/// `fmi2GetVersion`.
pub fn fmi2_get_version() -> *const c_char {
    FMI2_VERSION.as_ptr()
}

/// Reads a host C string; `None` for null or non-UTF-8.
///
/// # Safety
/// `s` is null or NUL-terminated.
pub(crate) unsafe fn c_str<'a>(s: fmi2String) -> Option<&'a str> {
    if s.is_null() {
        return None;
    }
    // SAFETY: non-null and, per FMI, NUL-terminated.
    unsafe { CStr::from_ptr(s) }.to_str().ok()
}

/// `fmi2Instantiate`: checks the callbacks, the FMU type and the GUID.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_instantiate<P: Plant>(
    instance_name: fmi2String,
    fmu_type: c_int,
    guid: fmi2String,
    _resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    _logging_on: fmi2Boolean,
) -> fmi2Component {
    guard(std::ptr::null_mut(), || {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-null; FMI requires it to point to the callback struct.
        let callbacks = unsafe { *functions };
        // SAFETY: null or NUL-terminated.
        let name = unsafe { c_str(instance_name) };
        let cname = CString::new(name.unwrap_or("")).unwrap_or_default();
        let fail = |message: String| {
            instance::log_to(
                &callbacks,
                &cname,
                ERROR,
                "logStatusError",
                &format!("fmi2Instantiate: {message}"),
            );
            std::ptr::null_mut()
        };
        let desc = description::<P>();
        if name.is_none() {
            return fail("instanceName is null or not UTF-8".into());
        }
        let model_exchange = fmu_type == fmi2Type::fmi2ModelExchange as c_int;
        if fmu_type != fmi2Type::fmi2CoSimulation as c_int && !model_exchange {
            return fail(format!(
                "fmuType = {fmu_type} is neither Model Exchange (0) nor Co-Simulation (1)"
            ));
        }
        // SAFETY: null or NUL-terminated.
        match unsafe { c_str(guid) } {
            // Model Exchange: the GUID of a description that declares it.
            Some(g) if model_exchange && super::me::is_me_guid::<P>(g) => {}
            Some(g) if model_exchange && g == desc.guid => {
                return fail(format!(
                    "{} was instantiated for Model Exchange with the GUID of its Co-Simulation-only description",
                    desc.id
                ));
            }
            Some(g) if !model_exchange && super::me::is_both_guid::<P>(g) => {}
            Some(g) if g == desc.guid && !model_exchange => {}
            Some(g) => {
                return fail(format!(
                    "GUID {g} does not match {} {} (a stale modelDescription.xml?)",
                    desc.id, desc.guid
                ));
            }
            None => return fail("fmuGUID is null".into()),
        }
        if !desc.problems.is_empty() {
            return fail(desc.problems.join("; "));
        }
        let mut inst = Instance::new(desc, cname, callbacks);
        inst.model_exchange = model_exchange;
        let inst = Box::into_raw(Box::new(inst));
        registry().insert(inst as usize, TypeId::of::<P>());
        inst.cast()
    })
}

/// `fmi2FreeInstance`: frees the instance and the FMU states it handed out.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_free_instance<P: Plant>(c: fmi2Component) {
    guard((), || {
        let mut reg = registry();
        if c.is_null() || reg.get(&(c as usize)) != Some(&TypeId::of::<P>()) {
            return;
        }
        reg.remove(&(c as usize));
        drop(reg);
        // SAFETY: registered, so a live Box<Instance>; now unregistered, so
        // dropped once.
        drop(unsafe { Box::from_raw(c as *mut Instance) });
    })
}

/// `fmi2SetDebugLogging`: turns the listed categories (all if none) on or off.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_set_debug_logging<P: Plant>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2SetDebugLogging", ANY, |inst| {
            let cats = slice(categories, n, "categories")?;
            let mut names = Vec::with_capacity(n);
            for &s in cats {
                names.push(
                    c_str(s)
                        .ok_or("a category is null or not UTF-8")?
                        .to_string(),
                );
            }
            inst.set_debug_logging(logging_on != 0, &names)?;
            Ok(OK)
        })
    }
}

/// `fmi2SetupExperiment`: sets the start time.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_setup_experiment<P: Plant>(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start_time: fmi2Real,
    _stop_time_defined: fmi2Boolean,
    _stop_time: fmi2Real,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2SetupExperiment", &[Mode::Instantiated], |inst| {
            if !start_time.is_finite() {
                return Err(format!("startTime must be finite, not {start_time}"));
            }
            inst.data.time = start_time;
            Ok(OK)
        })
    }
}

/// `fmi2EnterInitializationMode`.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_enter_initialization_mode<P: Plant>(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(
            c,
            "fmi2EnterInitializationMode",
            &[Mode::Instantiated],
            |inst| {
                inst.mode = Mode::InitializationMode;
                Ok(OK)
            },
        )
    }
}

/// `fmi2ExitInitializationMode`: the states now equal their `_start` values.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_exit_initialization_mode<P: Plant>(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(
            c,
            "fmi2ExitInitializationMode",
            &[Mode::InitializationMode],
            |inst| {
                inst.mode = Mode::StepComplete;
                Ok(OK)
            },
        )
    }
}

/// `fmi2Terminate`.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_terminate<P: Plant>(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2Terminate", &[Mode::StepComplete], |inst| {
            inst.mode = Mode::Terminated;
            Ok(OK)
        })
    }
}

/// `fmi2Reset`: back to the state after `fmi2Instantiate` (saved FMU states
/// stay valid).
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_reset<P: Plant>(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2Reset", ANY, |inst| {
            inst.reset();
            Ok(OK)
        })
    }
}

/// `fmi2GetReal`.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_real<P: Plant>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2GetReal", READABLE, |inst| {
            let vrs = slice(vr, n, "vr")?;
            let out = slice_mut(value, n, "value")?;
            // Also the der(<state>) variables of the ME description.
            super::me::get_real::<P>(inst, vrs, out)?;
            Ok(OK)
        })
    }
}

/// `fmi2GetInteger` (the `method` parameter).
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_integer<P: Plant>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2GetInteger", READABLE, |inst| {
            let vrs = slice(vr, n, "vr")?;
            let out = slice_mut(value, n, "value")?;
            inst.get_integer(vrs, out)?;
            Ok(OK)
        })
    }
}

/// Rejects every value reference: the plants have no variable of this type.
fn no_variables(vrs: &[u32], ty: &str) -> Result<fmi2Status, String> {
    match vrs.first() {
        None => Ok(OK),
        Some(vr) => Err(format!(
            "unknown value reference {vr}: this FMU has no {ty} variables"
        )),
    }
}

/// `fmi2GetBoolean`: there are no Boolean variables.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_boolean<P: Plant>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2GetBoolean", READABLE, |_| {
            let vrs = slice(vr, n, "vr")?;
            slice_mut(value, n, "value")?;
            no_variables(vrs, "Boolean")
        })
    }
}

/// `fmi2GetString`: there are no String variables.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_string<P: Plant>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2GetString", READABLE, |_| {
            let vrs = slice(vr, n, "vr")?;
            slice_mut(value, n, "value")?;
            no_variables(vrs, "String")
        })
    }
}

/// `fmi2SetReal`: inputs and parameters, as their variability allows; all
/// values are checked (finite, allowed now) before any is stored.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_set_real<P: Plant>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2SetReal", WRITABLE, |inst| {
            let vrs = slice(vr, n, "vr")?;
            let values = slice(value, n, "value")?;
            inst.set_real(vrs, values)?;
            Ok(OK)
        })
    }
}

/// `fmi2SetInteger` (the `method` parameter, before initialization ends).
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_set_integer<P: Plant>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2SetInteger", WRITABLE, |inst| {
            let vrs = slice(vr, n, "vr")?;
            let values = slice(value, n, "value")?;
            inst.set_integer(vrs, values)?;
            Ok(OK)
        })
    }
}

/// `fmi2SetBoolean`: there are no Boolean variables.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_set_boolean<P: Plant>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2SetBoolean", WRITABLE, |_| {
            let vrs = slice(vr, n, "vr")?;
            slice(value, n, "value")?;
            no_variables(vrs, "Boolean")
        })
    }
}

/// `fmi2SetString`: there are no String variables.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_set_string<P: Plant>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2String,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2SetString", WRITABLE, |_| {
            let vrs = slice(vr, n, "vr")?;
            slice(value, n, "value")?;
            no_variables(vrs, "String")
        })
    }
}

/// `fmi2GetFMUstate`: a copy of the model data; overwrites `*state` in
/// place if it is a state of this instance.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_fmu_state<P: Plant>(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2GetFMUstate", STATEFUL, |inst| {
            if state.is_null() {
                return Err("FMUstate is a null pointer".into());
            }
            let slot = (*state).cast::<Snapshot>();
            if inst.owns(slot) {
                // SAFETY: an owned state is a live box (see `Instance::store`);
                // `clone_from` reuses its buffers.
                (*slot).mode = inst.mode;
                (*slot).data.clone_from(&inst.data);
                return Ok(OK);
            }
            let mut slot = slot;
            let snap = Snapshot {
                mode: inst.mode,
                data: inst.data.clone(),
            };
            inst.store(&mut slot, snap)?;
            *state = slot.cast();
            Ok(OK)
        })
    }
}

/// `fmi2SetFMUstate`: restores a state taken from this instance, values and
/// mode alike. Allowed in the error state too: FMI 2.0 lets a host restart
/// from a state saved before the error.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_set_fmu_state<P: Plant>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2SetFMUstate", ANY, |inst| {
            let state = state.cast::<Snapshot>();
            inst.saved_state(state)?;
            // SAFETY: checked just above: an owned, live state, distinct from
            // `inst.data`; `clone_from` reuses the buffers.
            inst.data.clone_from(&(*state).data);
            inst.mode = (*state).mode;
            Ok(OK)
        })
    }
}

/// `fmi2FreeFMUstate`: frees `*state` and sets it to null (null is a no-op).
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_free_fmu_state<P: Plant>(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2FreeFMUstate", ANY, |inst| {
            if state.is_null() {
                return Err("FMUstate is a null pointer".into());
            }
            if (*state).is_null() {
                return Ok(OK);
            }
            inst.free_state((*state).cast())?;
            *state = std::ptr::null_mut();
            Ok(OK)
        })
    }
}

/// `fmi2SerializedFMUstateSize`.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_serialized_fmu_state_size<P: Plant>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2SerializedFMUstateSize", STATEFUL, |inst| {
            if size.is_null() {
                return Err("size is a null pointer".into());
            }
            let data = inst.saved_state(state.cast())?;
            *size = instance::serialize(inst.desc, data).len();
            Ok(OK)
        })
    }
}

/// `fmi2SerializeFMUstate`: `size` must be the one
/// `fmi2SerializedFMUstateSize` gave.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_serialize_fmu_state<P: Plant>(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2SerializeFMUstate", STATEFUL, |inst| {
            let data = inst.saved_state(state.cast())?;
            let blob = instance::serialize(inst.desc, data);
            if size != blob.len() {
                return Err(format!(
                    "size is {size} bytes; the serialized state takes {} (see fmi2SerializedFMUstateSize)",
                    blob.len()
                ));
            }
            let out = slice_mut(bytes.cast::<u8>(), size, "serializedState")?;
            out.copy_from_slice(&blob);
            Ok(OK)
        })
    }
}

/// `fmi2DeSerializeFMUstate`: checks magic, version, GUID and every length.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_de_serialize_fmu_state<P: Plant>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2DeSerializeFMUstate", STATEFUL, |inst| {
            if state.is_null() {
                return Err("FMUstate is a null pointer".into());
            }
            if bytes.is_null() {
                return Err("serializedState is a null pointer".into());
            }
            let blob = slice(bytes.cast::<u8>(), size, "serializedState")?;
            let data = instance::deserialize(inst.desc, blob)?;
            let mut slot = (*state).cast::<Snapshot>();
            inst.store(&mut slot, data)?;
            *state = slot.cast();
            Ok(OK)
        })
    }
}

/// `fmi2DoStep`: integrates [t, t + h].
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_do_step<P: Plant>(
    c: fmi2Component,
    current_communication_point: fmi2Real,
    communication_step_size: fmi2Real,
    _no_set_fmu_state_prior: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2DoStep", &[Mode::StepComplete], |inst| {
            inst.do_step::<P>(current_communication_point, communication_step_size)
        })
    }
}

/// An FMI function this FMU does not provide (directional derivatives,
/// input/output derivatives, asynchronous steps): logs and returns
/// `fmi2Error`.
///
/// # Safety
/// See the module docs.
pub unsafe fn unsupported<P: Plant>(c: fmi2Component, function: &str) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, function, ANY, |_| {
            Err(
                "not supported by this FMU (see the capability flags in modelDescription.xml)"
                    .into(),
            )
        })
    }
}

const NO_ASYNC: &str = "no asynchronous step is pending (canRunAsynchronuously=\"false\")";
const STATUS_MODES: &[Mode] = &[Mode::StepComplete, Mode::Terminated];

/// `fmi2GetStatus`: unsupported (steps are synchronous).
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_status<P: Plant>(
    c: fmi2Component,
    _kind: c_int,
    _value: *mut fmi2Status,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe { with::<P>(c, "fmi2GetStatus", STATUS_MODES, |_| Err(NO_ASYNC.into())) }
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` gives the current time.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_real_status<P: Plant>(
    c: fmi2Component,
    kind: c_int,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2GetRealStatus", STATUS_MODES, |inst| {
            if value.is_null() {
                return Err("value is a null pointer".into());
            }
            if kind != fmi2StatusKind::fmi2LastSuccessfulTime as c_int {
                return Err(format!("status kind {kind} is not a Real status"));
            }
            *value = inst.data.time;
            Ok(OK)
        })
    }
}

/// `fmi2GetIntegerStatus`: FMI 2.0 defines no Integer status.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_integer_status<P: Plant>(
    c: fmi2Component,
    kind: c_int,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2GetIntegerStatus", STATUS_MODES, |_| {
            Err(format!("status kind {kind} is not an Integer status"))
        })
    }
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` is always false.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_boolean_status<P: Plant>(
    c: fmi2Component,
    kind: c_int,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2GetBooleanStatus", STATUS_MODES, |_| {
            if value.is_null() {
                return Err("value is a null pointer".into());
            }
            if kind != fmi2StatusKind::fmi2Terminated as c_int {
                return Err(format!("status kind {kind} is not a Boolean status"));
            }
            *value = FMI2_FALSE;
            Ok(OK)
        })
    }
}

/// `fmi2GetStringStatus`: unsupported (nothing is ever pending).
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_string_status<P: Plant>(
    c: fmi2Component,
    _kind: c_int,
    _value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<P>(c, "fmi2GetStringStatus", STATUS_MODES, |_| {
            Err(NO_ASYNC.into())
        })
    }
}
