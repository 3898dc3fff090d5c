//! The generic bodies of the `fmi2*` entry points of a [`Slave`]: each
//! checks its pointers, the instance (created by this slave type and not
//! freed) and the state machine, then runs inside `catch_unwind`.
//!
//! # Safety (all functions)
//!
//! Pointers must be null or valid for the lengths passed, as FMI 2.0
//! requires of the host; a null pointer, a foreign or freed component, or a
//! foreign FMU state pointer is detected and rejected with `fmi2Error`.

use std::any::TypeId;
use std::collections::BTreeMap;
use std::ffi::{CString, c_char, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::sync::Mutex;

use crate::abi::*;

use super::super::ffi::{c_str, guard, panic_text, slice, slice_mut};
use super::super::instance::{ANY, Mode, READABLE, STATEFUL, WRITABLE, log_to};
use super::instance::{self, SlaveInstance, SlaveSnapshot};
use super::{Slave, slave_description};

use fmi2Status::{fmi2Error as ERROR, fmi2OK as OK};

/// Live instances: address -> the slave type that created it.
static INSTANCES: Mutex<BTreeMap<usize, TypeId>> = Mutex::new(BTreeMap::new());

fn registry() -> std::sync::MutexGuard<'static, BTreeMap<usize, TypeId>> {
    INSTANCES.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs `body` on the instance behind `c` if it is a live instance of `S`
/// in one of the `allowed` modes; logs and returns `fmi2Error` otherwise.
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
unsafe fn with<S: Slave>(
    c: fmi2Component,
    function: &str,
    allowed: &[Mode],
    body: impl FnOnce(&mut SlaveInstance<S>) -> Result<fmi2Status, String>,
) -> fmi2Status {
    if c.is_null() || registry().get(&(c as usize)) != Some(&TypeId::of::<S>()) {
        return ERROR;
    }
    // SAFETY: registered addresses come from Box::into_raw in `instantiate`
    // and are unregistered before the box is dropped; FMI forbids
    // concurrent calls on one instance.
    let inst = unsafe { &mut *(c as *mut SlaveInstance<S>) };
    if !allowed.contains(&inst.mode) {
        inst.log
            .error(&format!("{function}: not allowed in {}", inst.mode));
        return ERROR;
    }
    match catch_unwind(AssertUnwindSafe(|| body(&mut *inst))) {
        Ok(Ok(status)) => status,
        Ok(Err(message)) => {
            inst.log.error(&format!("{function}: {message}"));
            ERROR
        }
        Err(payload) => {
            inst.mode = Mode::Error;
            inst.log.error(&format!(
                "{function}: internal error: {}",
                panic_text(&*payload)
            ));
            ERROR
        }
    }
}

/// The folder of an FMI `fmuResourceLocation` URI (`file:///p`,
/// `file://localhost/p`, `file:/p`, percent-encoded).
pub fn resource_folder(uri: &str) -> Result<PathBuf, String> {
    let rest = uri
        .strip_prefix("file://localhost/")
        .map(|r| format!("/{r}"))
        .or_else(|| uri.strip_prefix("file:///").map(|r| format!("/{r}")))
        .or_else(|| {
            uri.strip_prefix("file:/")
                .filter(|r| !r.starts_with('/'))
                .map(|r| format!("/{r}"))
        })
        .ok_or_else(|| {
            format!("fmuResourceLocation `{uri}` is not a file: URI of a local folder")
        })?;
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("fmuResourceLocation `{uri}` has a bad %-escape"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    if out.contains(&0) {
        return Err(format!("fmuResourceLocation `{uri}` contains NUL"));
    }
    use std::os::unix::ffi::OsStringExt;
    Ok(PathBuf::from(std::ffi::OsString::from_vec(out)))
}

/// `qimpc_slave_description`: the description of the model in the folder
/// `resources` as a string the caller frees with [`slave_free`], or null.
///
/// # Safety
/// `resources` is null or NUL-terminated.
pub unsafe fn slave_description_ptr<S: Slave>(resources: *const c_char) -> *mut c_char {
    guard(std::ptr::null_mut(), || {
        // SAFETY: null or NUL-terminated.
        let Some(dir) = (unsafe { c_str(resources) }) else {
            return std::ptr::null_mut();
        };
        let text = match slave_description::<S>(std::path::Path::new(dir)) {
            Ok((xml, _)) => xml,
            Err(e) => format!("error: {e}"),
        };
        CString::new(text.replace('\0', " "))
            .unwrap_or_default()
            .into_raw()
    })
}

/// `qimpc_slave_free`: frees a string of [`slave_description_ptr`].
///
/// # Safety
/// `s` is null or a string that `slave_description_ptr` returned, not yet freed.
pub unsafe fn slave_free(s: *mut c_char) {
    guard((), || {
        if !s.is_null() {
            // SAFETY: from CString::into_raw in `slave_description_ptr`.
            drop(unsafe { CString::from_raw(s) });
        }
    })
}

/// `fmi2Instantiate`: checks the callbacks, the FMU type, the resources
/// and the GUID.
///
/// # Safety
/// See the module docs.
pub unsafe fn instantiate<S: Slave>(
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
        let fail = |message: String| {
            log_to(
                &callbacks,
                &cname,
                ERROR,
                "logStatusError",
                &format!("fmi2Instantiate: {message}"),
            );
            std::ptr::null_mut()
        };
        if name.is_none() {
            return fail("instanceName is null or not UTF-8".into());
        }
        if fmu_type != fmi2Type::fmi2CoSimulation as c_int {
            return fail(format!(
                "{} is a Co-Simulation FMU only (fmuType = {fmu_type})",
                S::ID
            ));
        }
        // SAFETY: null or NUL-terminated.
        let Some(given) = (unsafe { c_str(guid) }) else {
            return fail("fmuGUID is null".into());
        };
        // SAFETY: null or NUL-terminated.
        let Some(location) = (unsafe { c_str(resource_location) }) else {
            return fail(format!(
                "fmuResourceLocation is null: {} reads its model from the FMU's resources folder",
                S::ID
            ));
        };
        let dir = match resource_folder(location) {
            Ok(d) => d,
            Err(e) => return fail(e),
        };
        let slave = match S::load(&dir) {
            Ok(s) => s,
            Err(e) => return fail(e),
        };
        let problems = slave.table().problems();
        if !problems.is_empty() {
            return fail(problems.join("; "));
        }
        let (_, ours) = super::slave_model_description(S::ID, slave.table());
        if given != ours {
            return fail(format!(
                "GUID {given} does not match the model in {} ({ours}): resources edited after packaging?",
                dir.display()
            ));
        }
        let inst = Box::into_raw(Box::new(SlaveInstance::new(slave, ours, cname, callbacks)));
        registry().insert(inst as usize, TypeId::of::<S>());
        inst.cast()
    })
}

/// `fmi2FreeInstance`.
///
/// # Safety
/// See the module docs.
pub unsafe fn free_instance<S: Slave>(c: fmi2Component) {
    guard((), || {
        let mut reg = registry();
        if c.is_null() || reg.get(&(c as usize)) != Some(&TypeId::of::<S>()) {
            return;
        }
        reg.remove(&(c as usize));
        drop(reg);
        // SAFETY: registered, so a live Box; now unregistered, so dropped once.
        drop(unsafe { Box::from_raw(c as *mut SlaveInstance<S>) });
    })
}

/// `fmi2SetDebugLogging`: turns the listed categories (all if none) on or off.
///
/// # Safety
/// See the module docs.
pub unsafe fn set_debug_logging<S: Slave>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2SetDebugLogging", ANY, |inst| {
            let cats = slice(categories, n, "categories")?;
            let on = logging_on != 0;
            if cats.is_empty() {
                inst.log.categories = [on; 2];
                return Ok(OK);
            }
            let mut which = Vec::new();
            for &s in cats {
                let name = c_str(s).ok_or("a category is null or not UTF-8")?;
                match super::super::instance::CATEGORIES
                    .iter()
                    .position(|k| *k == name)
                {
                    Some(i) => which.push(i),
                    None => {
                        return Err(format!(
                            "unknown log category `{name}` (known: logStatusWarning, logStatusError)"
                        ));
                    }
                }
            }
            for i in which {
                inst.log.categories[i] = on;
            }
            Ok(OK)
        })
    }
}

/// `fmi2SetupExperiment`: sets the start time.
///
/// # Safety
/// See the module docs.
pub unsafe fn setup_experiment<S: Slave>(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start_time: fmi2Real,
    _stop_time_defined: fmi2Boolean,
    _stop_time: fmi2Real,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2SetupExperiment", &[Mode::Instantiated], |inst| {
            if !start_time.is_finite() {
                return Err(format!("startTime must be finite, not {start_time}"));
            }
            inst.time = start_time;
            Ok(OK)
        })
    }
}

/// `fmi2EnterInitializationMode`.
///
/// # Safety
/// See the module docs.
pub unsafe fn enter_initialization_mode<S: Slave>(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(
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

/// `fmi2ExitInitializationMode`: the outputs are computed from the inputs.
///
/// # Safety
/// See the module docs.
pub unsafe fn exit_initialization_mode<S: Slave>(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(
            c,
            "fmi2ExitInitializationMode",
            &[Mode::InitializationMode],
            |inst| {
                let status = inst.exit_initialization()?;
                inst.mode = Mode::StepComplete;
                Ok(status)
            },
        )
    }
}

/// `fmi2Terminate`.
///
/// # Safety
/// See the module docs.
pub unsafe fn terminate<S: Slave>(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2Terminate", &[Mode::StepComplete], |inst| {
            inst.mode = Mode::Terminated;
            Ok(OK)
        })
    }
}

/// `fmi2Reset`: back to the state after `fmi2Instantiate`.
///
/// # Safety
/// See the module docs.
pub unsafe fn reset<S: Slave>(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2Reset", ANY, |inst| {
            inst.reset();
            Ok(OK)
        })
    }
}

/// `fmi2GetReal`.
///
/// # Safety
/// See the module docs.
pub unsafe fn get_real<S: Slave>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2GetReal", READABLE, |inst| {
            let vrs = slice(vr, n, "vr")?;
            let out = slice_mut(value, n, "value")?;
            inst.get_real(vrs, out)
        })
    }
}

/// `fmi2SetReal`: inputs and parameters, as their variability allows.
///
/// # Safety
/// See the module docs.
pub unsafe fn set_real<S: Slave>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2SetReal", WRITABLE, |inst| {
            let vrs = slice(vr, n, "vr")?;
            let values = slice(value, n, "value")?;
            inst.set_real(vrs, values)?;
            Ok(OK)
        })
    }
}

/// Get or set of a type the model has no variables of (Integer, Boolean,
/// String): checks the arrays, refuses any value reference.
///
/// # Safety
/// See the module docs.
pub unsafe fn no_values<S: Slave, T>(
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
        with::<S>(c, function, modes, |_| {
            let vrs = slice(vr, n, "vr")?;
            slice(value, n, "value")?;
            match vrs.first() {
                None => Ok(OK),
                Some(vr) => Err(format!(
                    "unknown value reference {vr}: this FMU has no {ty} variables"
                )),
            }
        })
    }
}

/// `fmi2GetFMUstate`.
///
/// # Safety
/// See the module docs.
pub unsafe fn get_fmu_state<S: Slave>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2GetFMUstate", STATEFUL, |inst| {
            if state.is_null() {
                return Err("FMUstate is a null pointer".into());
            }
            let mut slot = (*state).cast::<SlaveSnapshot>();
            let snap = inst.snapshot();
            inst.store(&mut slot, snap)?;
            *state = slot.cast();
            Ok(OK)
        })
    }
}

/// `fmi2SetFMUstate`: restores a state taken from this instance.
///
/// # Safety
/// See the module docs.
pub unsafe fn set_fmu_state<S: Slave>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2SetFMUstate", ANY, |inst| {
            let snap = inst.saved_state(state.cast())?.clone();
            inst.restore(&snap)?;
            Ok(OK)
        })
    }
}

/// `fmi2FreeFMUstate`: frees `*state` and sets it to null (null is a no-op).
///
/// # Safety
/// See the module docs.
pub unsafe fn free_fmu_state<S: Slave>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2FreeFMUstate", ANY, |inst| {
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
pub unsafe fn serialized_fmu_state_size<S: Slave>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2SerializedFMUstateSize", STATEFUL, |inst| {
            if size.is_null() {
                return Err("size is a null pointer".into());
            }
            let snap = inst.saved_state(state.cast())?;
            *size = instance::serialize(&inst.guid, snap).len();
            Ok(OK)
        })
    }
}

/// `fmi2SerializeFMUstate`: `size` must be the one
/// `fmi2SerializedFMUstateSize` gave.
///
/// # Safety
/// See the module docs.
pub unsafe fn serialize_fmu_state<S: Slave>(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2SerializeFMUstate", STATEFUL, |inst| {
            let snap = inst.saved_state(state.cast())?;
            let blob = instance::serialize(&inst.guid, snap);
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
pub unsafe fn de_serialize_fmu_state<S: Slave>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2DeSerializeFMUstate", STATEFUL, |inst| {
            if state.is_null() {
                return Err("FMUstate is a null pointer".into());
            }
            if bytes.is_null() {
                return Err("serializedState is a null pointer".into());
            }
            let blob = slice(bytes.cast::<u8>(), size, "serializedState")?;
            let n = inst.slave.table().variables.len();
            let snap = instance::deserialize(&inst.guid, n, blob)?;
            let mut slot = (*state).cast::<SlaveSnapshot>();
            inst.store(&mut slot, snap)?;
            *state = slot.cast();
            Ok(OK)
        })
    }
}

/// `fmi2DoStep`.
///
/// # Safety
/// See the module docs.
pub unsafe fn do_step<S: Slave>(
    c: fmi2Component,
    current_communication_point: fmi2Real,
    communication_step_size: fmi2Real,
    _no_set_fmu_state_prior: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2DoStep", &[Mode::StepComplete], |inst| {
            inst.do_step(current_communication_point, communication_step_size)
        })
    }
}

/// An FMI function this FMU does not provide: logs and returns `fmi2Error`.
///
/// # Safety
/// See the module docs.
pub unsafe fn unsupported<S: Slave>(c: fmi2Component, function: &str) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, function, ANY, |_| {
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
pub unsafe fn get_status<S: Slave>(
    c: fmi2Component,
    _kind: c_int,
    _value: *mut fmi2Status,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe { with::<S>(c, "fmi2GetStatus", STATUS_MODES, |_| Err(NO_ASYNC.into())) }
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` gives the current time.
///
/// # Safety
/// See the module docs.
pub unsafe fn get_real_status<S: Slave>(
    c: fmi2Component,
    kind: c_int,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2GetRealStatus", STATUS_MODES, |inst| {
            if value.is_null() {
                return Err("value is a null pointer".into());
            }
            if kind != fmi2StatusKind::fmi2LastSuccessfulTime as c_int {
                return Err(format!("status kind {kind} is not a Real status"));
            }
            *value = inst.time;
            Ok(OK)
        })
    }
}

/// `fmi2GetIntegerStatus`: FMI 2.0 defines no Integer status.
///
/// # Safety
/// See the module docs.
pub unsafe fn get_integer_status<S: Slave>(
    c: fmi2Component,
    kind: c_int,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2GetIntegerStatus", STATUS_MODES, |_| {
            Err(format!("status kind {kind} is not an Integer status"))
        })
    }
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` is always false.
///
/// # Safety
/// See the module docs.
pub unsafe fn get_boolean_status<S: Slave>(
    c: fmi2Component,
    kind: c_int,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2GetBooleanStatus", STATUS_MODES, |_| {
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
pub unsafe fn get_string_status<S: Slave>(
    c: fmi2Component,
    _kind: c_int,
    _value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<S>(c, "fmi2GetStringStatus", STATUS_MODES, |_| {
            Err(NO_ASYNC.into())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resource_uris_become_folders() {
        for (uri, path) in [
            ("file:///tmp/a%20b/resources", "/tmp/a b/resources"),
            ("file://localhost/tmp/r", "/tmp/r"),
            ("file:/tmp/r", "/tmp/r"),
        ] {
            assert_eq!(resource_folder(uri).unwrap(), PathBuf::from(path), "{uri}");
        }
        for bad in ["/tmp/r", "http://x/r", "file:///a%2", "file:///a%00b"] {
            assert!(resource_folder(bad).is_err(), "{bad}");
        }
    }
}
