//! The generic bodies of the `fmi2*` entry points, written once for every
//! [`Fmi2Model`] (a [`Plant`] through [`PlantFmu`](super::PlantFmu), a
//! [`Slave`](super::slave::Slave)). Each checks its pointers, the instance
//! (created by this model type and not freed) and the state machine, then
//! runs inside `catch_unwind`.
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

use super::instance::{ANY, CATEGORIES, Mode, READABLE, STATEFUL, WRITABLE, log_to};
use super::model::{Fmi2Instance, Fmi2Model, no_variables};
use super::{Plant, description};

use fmi2Status::{fmi2Error as ERROR, fmi2OK as OK};

/// Live instances of every model type: address -> the model type
/// ([`Fmi2Model`]) that created it.
static INSTANCES: Mutex<BTreeMap<usize, TypeId>> = Mutex::new(BTreeMap::new());

fn registry() -> std::sync::MutexGuard<'static, BTreeMap<usize, TypeId>> {
    INSTANCES.lock().unwrap_or_else(|e| e.into_inner())
}

/// What an FMU state of `M` saves.
type Snapshot<M> = <<M as Fmi2Model>::Instance as Fmi2Instance>::Snapshot;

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

/// Runs `body` on the instance behind `c` if it is a live instance of `M`
/// in one of the `allowed` modes; logs and returns `fmi2Error` otherwise.
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
pub(crate) unsafe fn with<M: Fmi2Model>(
    c: fmi2Component,
    function: &str,
    allowed: &[Mode],
    body: impl FnOnce(&mut M::Instance) -> Result<fmi2Status, String>,
) -> fmi2Status {
    if c.is_null() || registry().get(&(c as usize)) != Some(&TypeId::of::<M>()) {
        return ERROR;
    }
    // SAFETY: registered addresses come from Box::into_raw in `register`
    // and are unregistered before the box is dropped; FMI forbids
    // concurrent calls on one instance.
    let inst = unsafe { &mut *(c as *mut M::Instance) };
    if !allowed.contains(&inst.mode()) {
        inst.log_error(&format!("{function}: not allowed in {}", inst.mode()));
        return ERROR;
    }
    match catch_unwind(AssertUnwindSafe(|| body(&mut *inst))) {
        Ok(Ok(status)) => status,
        Ok(Err(message)) => {
            inst.log_error(&format!("{function}: {message}"));
            ERROR
        }
        Err(payload) => {
            inst.set_mode(Mode::Error);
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

/// `fmi2Instantiate`: checks the callbacks and the instance name, then
/// the model's own checks ([`Fmi2Model::instantiate`]: FMU type, GUID,
/// resources); a refusal is logged through the host's logger.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_instantiate<M: Fmi2Model>(
    instance_name: fmi2String,
    fmu_type: c_int,
    guid: fmi2String,
    resource_location: fmi2String,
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
        if name.is_none() {
            instantiate_failed(&callbacks, &cname, "instanceName is null or not UTF-8");
            return std::ptr::null_mut();
        }
        // SAFETY: null or NUL-terminated.
        let (guid, location) = unsafe { (c_str(guid), c_str(resource_location)) };
        match M::instantiate(cname.clone(), fmu_type, guid, location, callbacks) {
            Ok(inst) => register::<M>(inst).cast(),
            Err(message) => {
                instantiate_failed(&callbacks, &cname, &message);
                std::ptr::null_mut()
            }
        }
    })
}

/// Logs why `fmi2Instantiate` refused.
fn instantiate_failed(callbacks: &fmi2CallbackFunctions, name: &CString, message: &str) {
    log_to(
        callbacks,
        name,
        ERROR,
        "logStatusError",
        &format!("fmi2Instantiate: {message}"),
    );
}

/// Boxes a new instance of `M` and registers it; returns its address (the
/// component handed to the host).
pub(crate) fn register<M: Fmi2Model>(inst: M::Instance) -> *mut M::Instance {
    let inst = Box::into_raw(Box::new(inst));
    registry().insert(inst as usize, TypeId::of::<M>());
    inst
}

/// `fmi2FreeInstance`: frees the instance and the FMU states it handed out.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_free_instance<M: Fmi2Model>(c: fmi2Component) {
    guard((), || {
        let mut reg = registry();
        if c.is_null() || reg.get(&(c as usize)) != Some(&TypeId::of::<M>()) {
            return;
        }
        reg.remove(&(c as usize));
        drop(reg);
        // SAFETY: registered, so a live Box of `M::Instance`; now
        // unregistered, so dropped once.
        drop(unsafe { Box::from_raw(c as *mut M::Instance) });
    })
}

/// `fmi2SetDebugLogging`: turns the listed categories (all if none) on or off.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_set_debug_logging<M: Fmi2Model>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2SetDebugLogging", ANY, |inst| {
            let cats = slice(categories, n, "categories")?;
            let mut names = Vec::with_capacity(n);
            for &s in cats {
                names.push(c_str(s).ok_or("a category is null or not UTF-8")?);
            }
            set_categories(inst.categories(), logging_on != 0, &names)?;
            Ok(OK)
        })
    }
}

/// Turns the log categories `names` (all if none) on or off; an unknown
/// name changes nothing.
fn set_categories(categories: &mut [bool; 2], on: bool, names: &[&str]) -> Result<(), String> {
    if names.is_empty() {
        *categories = [on; 2];
        return Ok(());
    }
    let mut which = Vec::new();
    for c in names {
        match CATEGORIES.iter().position(|k| k == c) {
            Some(i) => which.push(i),
            None => {
                return Err(format!(
                    "unknown log category `{c}` (known: {})",
                    CATEGORIES.join(", ")
                ));
            }
        }
    }
    for i in which {
        categories[i] = on;
    }
    Ok(())
}

/// `fmi2SetupExperiment`: sets the start time.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_setup_experiment<M: Fmi2Model>(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start_time: fmi2Real,
    _stop_time_defined: fmi2Boolean,
    _stop_time: fmi2Real,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2SetupExperiment", &[Mode::Instantiated], |inst| {
            if !start_time.is_finite() {
                return Err(format!("startTime must be finite, not {start_time}"));
            }
            inst.set_start_time(start_time);
            Ok(OK)
        })
    }
}

/// `fmi2EnterInitializationMode`.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_enter_initialization_mode<M: Fmi2Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(
            c,
            "fmi2EnterInitializationMode",
            &[Mode::Instantiated],
            |inst| {
                inst.set_mode(Mode::InitializationMode);
                Ok(OK)
            },
        )
    }
}

/// `fmi2ExitInitializationMode`: the model's own step
/// ([`Fmi2Instance::exit_initialization`]: a plant's states already equal
/// their `_start` values, a slave computes its outputs), then step mode.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_exit_initialization_mode<M: Fmi2Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(
            c,
            "fmi2ExitInitializationMode",
            &[Mode::InitializationMode],
            |inst| {
                let status = inst.exit_initialization()?;
                inst.set_mode(Mode::StepComplete);
                Ok(status)
            },
        )
    }
}

/// `fmi2Terminate`.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_terminate<M: Fmi2Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2Terminate", &[Mode::StepComplete], |inst| {
            inst.set_mode(Mode::Terminated);
            Ok(OK)
        })
    }
}

/// `fmi2Reset`: back to the state after `fmi2Instantiate` (saved FMU states
/// stay valid).
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_reset<M: Fmi2Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2Reset", ANY, |inst| {
            inst.reset();
            Ok(OK)
        })
    }
}

/// `fmi2GetReal` ([`Fmi2Model::get_real`]).
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_real<M: Fmi2Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2GetReal", READABLE, |inst| {
            let vrs = slice(vr, n, "vr")?;
            let out = slice_mut(value, n, "value")?;
            M::get_real(inst, vrs, out)
        })
    }
}

/// `fmi2GetInteger` ([`Fmi2Instance::get_integer`]).
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_integer<M: Fmi2Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2GetInteger", READABLE, |inst| {
            let vrs = slice(vr, n, "vr")?;
            let out = slice_mut(value, n, "value")?;
            inst.get_integer(vrs, out)?;
            Ok(OK)
        })
    }
}

/// `fmi2GetBoolean`: there are no Boolean variables.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_boolean<M: Fmi2Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe { no_values::<M, _>(c, "fmi2GetBoolean", vr, n, value, "Boolean") }
}

/// `fmi2GetString`: there are no String variables.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_string<M: Fmi2Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe { no_values::<M, _>(c, "fmi2GetString", vr, n, value, "String") }
}

/// `fmi2SetReal` ([`Fmi2Instance::set_real`]): inputs and parameters, as
/// their variability allows; all values are checked (finite, allowed now)
/// before any is stored.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_set_real<M: Fmi2Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2SetReal", WRITABLE, |inst| {
            let vrs = slice(vr, n, "vr")?;
            let values = slice(value, n, "value")?;
            inst.set_real(vrs, values)?;
            Ok(OK)
        })
    }
}

/// `fmi2SetInteger` ([`Fmi2Instance::set_integer`]).
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_set_integer<M: Fmi2Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2SetInteger", WRITABLE, |inst| {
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
pub unsafe fn fmi2_set_boolean<M: Fmi2Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe { no_values::<M, _>(c, "fmi2SetBoolean", vr, n, value, "Boolean") }
}

/// `fmi2SetString`: there are no String variables.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_set_string<M: Fmi2Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2String,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe { no_values::<M, _>(c, "fmi2SetString", vr, n, value, "String") }
}

/// Get (`fmi2Get*`: readable modes) or set (writable modes) of a type the
/// model has no variables of: checks the arrays, refuses any value
/// reference.
///
/// # Safety
/// See the module docs.
pub unsafe fn no_values<M: Fmi2Model, T>(
    c: fmi2Component,
    function: &str,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const T,
    ty: &str,
) -> fmi2Status {
    let modes = if function.starts_with("fmi2Get") {
        READABLE
    } else {
        WRITABLE
    };
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, function, modes, |_| {
            let vrs = slice(vr, n, "vr")?;
            slice(value, n, "value")?;
            no_variables(vrs, ty)?;
            Ok(OK)
        })
    }
}

/// `fmi2GetFMUstate`: a copy of the instance's state; overwrites `*state`
/// in place if it is a state of this instance.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_fmu_state<M: Fmi2Model>(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2GetFMUstate", STATEFUL, |inst| {
            if state.is_null() {
                return Err("FMUstate is a null pointer".into());
            }
            let mut slot = (*state).cast::<Snapshot<M>>();
            if inst.states().owns(slot) {
                // SAFETY: an owned state is a live box (see
                // `SavedStates::store`), apart from the instance.
                inst.snapshot_into(&mut *slot);
                return Ok(OK);
            }
            let snap = inst.snapshot();
            inst.states_mut().store(&mut slot, snap)?;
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
pub unsafe fn fmi2_set_fmu_state<M: Fmi2Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2SetFMUstate", ANY, |inst| {
            let state = inst.states().check(state.cast::<Snapshot<M>>())?;
            // SAFETY: checked just above: an owned, live state, apart from
            // the instance's own memory.
            inst.restore(&*state)?;
            Ok(OK)
        })
    }
}

/// `fmi2FreeFMUstate`: frees `*state` and sets it to null (null is a no-op).
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_free_fmu_state<M: Fmi2Model>(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2FreeFMUstate", ANY, |inst| {
            if state.is_null() {
                return Err("FMUstate is a null pointer".into());
            }
            if (*state).is_null() {
                return Ok(OK);
            }
            inst.states_mut().free((*state).cast())?;
            *state = std::ptr::null_mut();
            Ok(OK)
        })
    }
}

/// `fmi2SerializedFMUstateSize`.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_serialized_fmu_state_size<M: Fmi2Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2SerializedFMUstateSize", STATEFUL, |inst| {
            if size.is_null() {
                return Err("size is a null pointer".into());
            }
            let snap = inst.states().get(state.cast())?;
            *size = inst.serialize(snap).len();
            Ok(OK)
        })
    }
}

/// `fmi2SerializeFMUstate`: `size` must be the one
/// `fmi2SerializedFMUstateSize` gave.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_serialize_fmu_state<M: Fmi2Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2SerializeFMUstate", STATEFUL, |inst| {
            let snap = inst.states().get(state.cast())?;
            let blob = inst.serialize(snap);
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
pub unsafe fn fmi2_de_serialize_fmu_state<M: Fmi2Model>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2DeSerializeFMUstate", STATEFUL, |inst| {
            if state.is_null() {
                return Err("FMUstate is a null pointer".into());
            }
            if bytes.is_null() {
                return Err("serializedState is a null pointer".into());
            }
            let blob = slice(bytes.cast::<u8>(), size, "serializedState")?;
            let snap = inst.deserialize(blob)?;
            let mut slot = (*state).cast::<Snapshot<M>>();
            inst.states_mut().store(&mut slot, snap)?;
            *state = slot.cast();
            Ok(OK)
        })
    }
}

/// `fmi2DoStep`: [t, t + h] ([`Fmi2Model::do_step`]).
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_do_step<M: Fmi2Model>(
    c: fmi2Component,
    current_communication_point: fmi2Real,
    communication_step_size: fmi2Real,
    _no_set_fmu_state_prior: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2DoStep", &[Mode::StepComplete], |inst| {
            M::do_step(inst, current_communication_point, communication_step_size)
        })
    }
}

/// An FMI function this FMU does not provide (directional derivatives,
/// input/output derivatives, asynchronous steps): logs and returns
/// `fmi2Error`.
///
/// # Safety
/// See the module docs.
pub unsafe fn unsupported<M: Fmi2Model>(c: fmi2Component, function: &str) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, function, ANY, |_| {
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
pub unsafe fn fmi2_get_status<M: Fmi2Model>(
    c: fmi2Component,
    _kind: c_int,
    _value: *mut fmi2Status,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe { with::<M>(c, "fmi2GetStatus", STATUS_MODES, |_| Err(NO_ASYNC.into())) }
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` gives the current time.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_real_status<M: Fmi2Model>(
    c: fmi2Component,
    kind: c_int,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2GetRealStatus", STATUS_MODES, |inst| {
            if value.is_null() {
                return Err("value is a null pointer".into());
            }
            if kind != fmi2StatusKind::fmi2LastSuccessfulTime as c_int {
                return Err(format!("status kind {kind} is not a Real status"));
            }
            *value = inst.time();
            Ok(OK)
        })
    }
}

/// `fmi2GetIntegerStatus`: FMI 2.0 defines no Integer status.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_integer_status<M: Fmi2Model>(
    c: fmi2Component,
    kind: c_int,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2GetIntegerStatus", STATUS_MODES, |_| {
            Err(format!("status kind {kind} is not an Integer status"))
        })
    }
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` is always false.
///
/// # Safety
/// See the module docs.
pub unsafe fn fmi2_get_boolean_status<M: Fmi2Model>(
    c: fmi2Component,
    kind: c_int,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2GetBooleanStatus", STATUS_MODES, |_| {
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
pub unsafe fn fmi2_get_string_status<M: Fmi2Model>(
    c: fmi2Component,
    _kind: c_int,
    _value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<M>(c, "fmi2GetStringStatus", STATUS_MODES, |_| {
            Err(NO_ASYNC.into())
        })
    }
}
