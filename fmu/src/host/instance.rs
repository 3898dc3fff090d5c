//! A safe Co-Simulation instance.

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::marker::PhantomData;
use std::sync::{Arc, Mutex, MutexGuard};

use crate::abi::*;
use crate::desc::{Causality, Initial, Value, VarType, Variability, Variable};

use super::Error;
use super::archive::Fmu;
use super::in_call::{self, InCall};
use super::logger::{LogEnv, qimpc_fmu_logger};

/// An FMI function pointer declared in [`crate::abi`] to return
/// `fmi2Status`, and the same pointer typed to return the C `int` the
/// status is, so that an out-of-range value from a broken FMU is read as a
/// number (an error) rather than as an invalid Rust enum. The parameter
/// types are the declared ones: nothing is inferred from the arguments.
pub(crate) trait StatusFn: Copy {
    type Raw: Copy;
    fn raw(self) -> Self::Raw;
}

macro_rules! status_fn {
    ($($a:ident),+) => {
        impl<$($a),+> StatusFn for unsafe extern "C" fn($($a),+) -> fmi2Status {
            type Raw = unsafe extern "C" fn($($a),+) -> c_int;
            fn raw(self) -> Self::Raw {
                // SAFETY: the same function with the same parameter types;
                // `fmi2Status` is a `#[repr(C)]` enum, returned by the C ABI
                // as the `int` it is, so reading it as `c_int` is the same
                // call. Both are plain function pointers of one size.
                unsafe { std::mem::transmute::<Self, Self::Raw>(self) }
            }
        }
    };
}
status_fn!(A);
status_fn!(A, B);
status_fn!(A, B, C);
status_fn!(A, B, C, D);
status_fn!(A, B, C, D, E);
status_fn!(A, B, C, D, E, F);
status_fn!(A, B, C, D, E, F, G);

/// Calls an FMI function declared to return `fmi2Status`, through the
/// signature declared once in [`crate::abi`] (so a literal `1` is the
/// `size_t` the standard asks for), and returns the status as a `c_int`.
/// The caller guarantees what the FMI function needs (a live component,
/// valid pointers).
macro_rules! fmi_call {
    ($f:expr; $($arg:expr),* $(,)?) => {{
        let g = StatusFn::raw($f);
        // SAFETY: guaranteed by the caller (see the comment at each use).
        unsafe { g($($arg),*) }
    }};
}

/// Options of `fmi2Instantiate`.
#[derive(Debug, Clone, Default)]
pub struct InstanceOptions {
    /// `loggingOn`: ask the FMU for debug logging (all categories).
    pub logging_on: bool,
    /// `visible`: the FMU may show a user interface.
    pub visible: bool,
    /// FMI 3.0 Co-Simulation: `earlyReturnAllowed`, where the FMU declares
    /// `mightReturnEarlyFromDoStep` (default false, as fmpy's
    /// `early_return_allowed`); ignored for FMI 2.0.
    pub early_return: bool,
}

/// Value references of variables of one type, resolved once by name (see
/// [`Fmu::real_refs`]): the step loop does no name look-ups.
#[derive(Debug, Clone)]
pub struct Refs<T> {
    pub(crate) vrs: Vec<fmi2ValueReference>,
    pub(crate) names: Vec<String>,
    /// The [`Fmu::id`] of the FMU the references were resolved in.
    pub(crate) fmu: u64,
    pub(crate) _t: PhantomData<fn() -> T>,
    /// FMI 3.0: the calls' layout (arrays); `None` for FMI 2.0.
    pub(crate) elements: Option<super::fmi3::Elements>,
}

impl<T> Refs<T> {
    /// The number of variables.
    pub fn len(&self) -> usize {
        self.vrs.len()
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.vrs.is_empty()
    }
    /// The variable names, in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }
    /// The value references, in order.
    pub fn value_references(&self) -> &[u32] {
        &self.vrs
    }
}

/// What `fmi2DoStep` did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepOutcome {
    /// The step was done (`fmi2OK` or `fmi2Warning`).
    Done,
    /// `fmi2Discard`, and the FMU does not ask to terminate: the step may be
    /// retried (fmpy then repeats it).
    Discarded,
    /// `fmi2Discard` with `fmi2Terminated` true: the FMU wants to stop; it
    /// computed up to `last_successful_time`.
    Terminated {
        /// `fmi2LastSuccessfulTime`.
        last_successful_time: f64,
    },
    /// FMI 3.0 early return: the FMU stopped at `last_successful_time`,
    /// before the communication point (at an internal event); the next
    /// step starts there.
    ReturnedEarly {
        /// `lastSuccessfulTime`.
        last_successful_time: f64,
    },
}

/// Where the instance is in the FMI 2.0 state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Phase {
    Instantiated,
    Initializing,
    Stepping,
    Terminated,
    /// After `fmi2Error`: only reset, get and free are allowed.
    Failed,
    /// After `fmi2Fatal`: nothing is allowed, not even free.
    Fatal,
}

struct Raw {
    comp: fmi2Component,
    phase: Phase,
}

/// What an [`Instance`] and its [`FmuState`]s share. Freed (terminated and
/// `fmi2FreeInstance`d) when the last of them goes.
struct Inner {
    raw: Mutex<Raw>,
    name: String,
    // Drop order: `raw` is freed in Drop before these are dropped.
    _callbacks: Box<fmi2CallbackFunctions>,
    log: Box<LogEnv>,
    fmu: Arc<Fmu>,
    /// Co-Simulation or Model Exchange.
    kind: fmi2Type,
}

// SAFETY: the component pointer is only used under the `raw` mutex, so one
// thread at a time calls into the instance; the callback struct is only read
// by the FMU, and its environment pointer targets `log`, which is Sync.
unsafe impl Send for Inner {}
// SAFETY: as above: all access to the component goes through the mutex.
unsafe impl Sync for Inner {}

impl Inner {
    fn lock(&self) -> MutexGuard<'_, Raw> {
        self.raw.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Drop for Inner {
    fn drop(&mut self) {
        let fns = &self.fmu.library().fns;
        let raw = self.raw.get_mut().unwrap_or_else(|e| e.into_inner());
        // FMI 2.0 allows fmi2Terminate only once initialized (stepComplete
        // and friends), not in initialization mode: from there, or after an
        // error, the instance is only freed.
        if raw.phase == Phase::Stepping {
            let _call = in_call::enter(self.fmu.label(), "fmi2Terminate");
            // SAFETY: a live component in a phase where fmi2Terminate is allowed.
            let _ = fmi_call!(fns.terminate; raw.comp);
        }
        if raw.phase != Phase::Fatal {
            let _call = in_call::enter(self.fmu.label(), "fmi2FreeInstance");
            // SAFETY: the component is live, freed once, and no FmuState of it
            // is left (they hold this Inner alive).
            unsafe { (fns.free_instance)(raw.comp) };
        }
    }
}

/// One FMU instance (an `fmi2Component` for Co-Simulation).
///
/// Dropping it terminates (if initialized) and frees the component once the
/// last [`FmuState`] taken from it is gone. Methods take `&mut self`: an
/// instance is driven by one thread at a time.
pub struct Instance {
    inner: Arc<Inner>,
}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance")
            .field("name", &self.inner.name)
            .field("phase", &self.inner.lock().phase)
            .finish()
    }
}

/// A saved FMU state (`fmi2FMUstate`), freed with `fmi2FreeFMUstate` on drop.
pub struct FmuState {
    ptr: fmi2FMUstate,
    inner: Arc<Inner>,
    /// The phase the instance was in when the state was taken; restoring
    /// the state restores it.
    phase: Phase,
}

// SAFETY: the state is only passed to the FMU under the instance mutex.
unsafe impl Send for FmuState {}

impl std::fmt::Debug for FmuState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FmuState")
            .field("instance", &self.inner.name)
            .finish()
    }
}

impl Drop for FmuState {
    fn drop(&mut self) {
        let raw = self.inner.lock();
        if raw.phase != Phase::Fatal {
            let mut ptr = self.ptr;
            // SAFETY: a state of this live component, freed once.
            let _ = fmi_call!(self.inner.fmu.library().fns.free_fmu_state; raw.comp, &mut ptr);
        }
    }
}

impl Instance {
    pub(crate) fn new(
        fmu: Arc<Fmu>,
        name: &str,
        options: &InstanceOptions,
        kind: fmi2Type,
    ) -> Result<Self, Error> {
        if fmu.is_fmi3() {
            return Err(Error::Unsupported(
                "FMI 2.0 calls on an FMI 3.0 FMU (use instantiate3)",
            ));
        }
        let c_name = CString::new(name).map_err(|_| Error::BadValue {
            name: "instance name".into(),
            message: "contains NUL".into(),
        })?;
        let guid = CString::new(fmu.description().guid.as_str()).map_err(|_| Error::BadValue {
            name: "guid".into(),
            message: "contains NUL".into(),
        })?;
        let log = LogEnv::new(name);
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: Some(qimpc_fmu_logger),
            allocate_memory: Some(calloc),
            free_memory: Some(free),
            step_finished: None,
            component_environment: &*log as *const LogEnv as *mut c_void,
        });
        let fns = &fmu.library().fns;
        let call = in_call::enter(fmu.label(), "fmi2Instantiate");
        // SAFETY: all strings are NUL-terminated and outlive the call; the
        // callback struct and its environment are boxed and kept alive until
        // after fmi2FreeInstance (they live in Inner).
        let comp = unsafe {
            (fns.instantiate)(
                c_name.as_ptr(),
                kind,
                guid.as_ptr(),
                fmu.resource_uri().as_ptr(),
                &*callbacks,
                options.visible as fmi2Boolean,
                options.logging_on as fmi2Boolean,
            )
        };
        drop(call);
        if comp.is_null() {
            let err = Error::Instantiate {
                instance: name.to_string(),
                log: log.last_lines(),
            };
            // Deliberately leaked (some hundred bytes): a failed FMU may
            // have kept the callback struct or its environment and log
            // through them later (from another instance, a thread or its
            // unload), and there is no fmi2FreeInstance after which that is
            // known to stop.
            std::mem::forget(callbacks);
            std::mem::forget(log);
            return Err(err);
        }
        Ok(Self {
            inner: Arc::new(Inner {
                raw: Mutex::new(Raw {
                    comp,
                    phase: Phase::Instantiated,
                }),
                name: name.to_string(),
                _callbacks: callbacks,
                log,
                fmu,
                kind,
            }),
        })
    }

    /// `(canGetAndSetFMUstate, canSerializeFMUstate)` of the interface this
    /// instance was made for.
    fn state_caps(&self) -> (bool, bool) {
        let md = self.inner.fmu.description();
        match (&md.model_exchange, self.inner.kind) {
            (Some(me), fmi2Type::fmi2ModelExchange) => {
                (me.can_get_and_set_fmu_state, me.can_serialize_fmu_state)
            }
            _ => (
                md.co_simulation.can_get_and_set_fmu_state,
                md.co_simulation.can_serialize_fmu_state,
            ),
        }
    }

    /// Calls one FMI function on the live component under the lock and
    /// checks its status; `next` is the phase after success (for the Model
    /// Exchange calls in [`super::me_instance`]).
    pub(crate) fn call_raw(
        &mut self,
        function: &'static str,
        allowed_after_error: bool,
        next: Option<Phase>,
        f: impl FnOnce(fmi2Component) -> c_int,
    ) -> Result<(), Error> {
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, function, allowed_after_error)?;
        let s = f(raw.comp);
        self.check(&mut raw, function, s)?;
        if let Some(p) = next {
            raw.phase = p;
        }
        Ok(())
    }

    /// The FMU's Model Exchange entry points.
    pub(crate) fn me_fns(&self) -> Result<&super::library::MeFunctions, Error> {
        self.inner
            .fmu
            .library()
            .me
            .as_ref()
            .ok_or(Error::Unsupported(
                "Model Exchange (no <ModelExchange> element)",
            ))
    }

    /// The instance name.
    pub fn name(&self) -> &str {
        &self.inner.name
    }

    /// The FMU this instance was made from.
    pub fn fmu(&self) -> &Arc<Fmu> {
        &self.inner.fmu
    }

    /// The last lines the FMU logged (at most 8), oldest first.
    pub fn last_log(&self) -> Vec<String> {
        self.inner.log.last_lines()
    }

    fn fns(&self) -> &super::library::Functions {
        &self.inner.fmu.library().fns
    }

    /// Refuses calls on an instance that failed; else marks the thread as
    /// inside `function` of this FMU until the marker is dropped (see
    /// [`super::in_call`]).
    fn usable(
        &self,
        raw: &Raw,
        function: &'static str,
        allowed_after_error: bool,
    ) -> Result<InCall, Error> {
        let after = match raw.phase {
            Phase::Fatal => "fmi2Fatal",
            Phase::Failed if !allowed_after_error => "fmi2Error",
            _ => return Ok(in_call::enter(self.inner.fmu.label(), function)),
        };
        Err(Error::Unusable {
            instance: self.inner.name.clone(),
            after,
            function,
        })
    }

    /// Reads a raw status: an out-of-range value makes the instance failed.
    fn status(
        &self,
        raw: &mut Raw,
        function: &'static str,
        status: c_int,
    ) -> Result<fmi2Status, Error> {
        fmi2Status::from_raw(status).ok_or_else(|| {
            raw.phase = Phase::Failed;
            Error::BadStatus {
                function,
                raw: status,
                log: self.inner.log.last_lines(),
            }
        })
    }

    /// Turns a raw status into a result, recording `fmi2Error`/`fmi2Fatal`.
    fn check(&self, raw: &mut Raw, function: &'static str, status: c_int) -> Result<(), Error> {
        match self.status(raw, function, status)? {
            fmi2Status::fmi2OK | fmi2Status::fmi2Warning => Ok(()),
            s => {
                if s == fmi2Status::fmi2Error {
                    raw.phase = Phase::Failed;
                } else if s == fmi2Status::fmi2Fatal {
                    raw.phase = Phase::Fatal;
                }
                Err(Error::Call {
                    function,
                    status: s,
                    log: self.inner.log.last_lines(),
                })
            }
        }
    }

    fn own<T>(&self, refs: &Refs<T>) -> Result<(), Error> {
        if refs.fmu != self.inner.fmu.id() {
            return Err(Error::Foreign("value-reference handle"));
        }
        Ok(())
    }

    /// `fmi2SetDebugLogging` (all categories when `categories` is empty).
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<(), Error> {
        let cats: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c).unwrap_or_default())
            .collect();
        let ptrs: Vec<fmi2String> = cats.iter().map(|c| c.as_ptr()).collect();
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2SetDebugLogging", false)?;
        // SAFETY: live component; `ptrs` holds `len` valid C strings.
        let s = fmi_call!(self.fns().set_debug_logging; raw.comp, on as fmi2Boolean, ptrs.len(), ptrs.as_ptr());
        self.check(&mut raw, "fmi2SetDebugLogging", s)
    }

    /// `fmi2SetupExperiment`.
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), Error> {
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2SetupExperiment", false)?;
        // SAFETY: live component, plain values.
        let s = fmi_call!(
            self.fns().setup_experiment;
            raw.comp,
            tolerance.is_some() as fmi2Boolean,
            tolerance.unwrap_or(0.0),
            start_time,
            stop_time.is_some() as fmi2Boolean,
            stop_time.unwrap_or(0.0),
        );
        self.check(&mut raw, "fmi2SetupExperiment", s)
    }

    fn phase_call(
        &mut self,
        function: &'static str,
        f: fmi2ComponentTYPE,
        allowed_after_error: bool,
        next: Phase,
    ) -> Result<(), Error> {
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, function, allowed_after_error)?;
        // SAFETY: live component.
        let s = fmi_call!(f; raw.comp);
        self.check(&mut raw, function, s)?;
        raw.phase = next;
        Ok(())
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Result<(), Error> {
        let f = self.fns().enter_initialization_mode;
        self.phase_call("fmi2EnterInitializationMode", f, false, Phase::Initializing)
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&mut self) -> Result<(), Error> {
        let f = self.fns().exit_initialization_mode;
        self.phase_call("fmi2ExitInitializationMode", f, false, Phase::Stepping)
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Result<(), Error> {
        let f = self.fns().terminate;
        self.phase_call("fmi2Terminate", f, false, Phase::Terminated)
    }

    /// `fmi2Reset`: back to the instantiated state (allowed after `fmi2Error`).
    pub fn reset(&mut self) -> Result<(), Error> {
        let f = self.fns().reset;
        self.phase_call("fmi2Reset", f, true, Phase::Instantiated)
    }

    /// Whether `fmi2ExitInitializationMode` has succeeded (and no reset or
    /// terminate since).
    pub fn is_stepping(&self) -> bool {
        self.inner.lock().phase == Phase::Stepping
    }

    /// Checks that `v` may be set now.
    fn settable(&self, v: &Variable) -> Result<(), Error> {
        let no = |reason: String| {
            Err(Error::NotSettable {
                name: v.name.clone(),
                reason,
            })
        };
        if v.variability == Variability::Constant {
            return no("it is a constant".into());
        }
        let start_given = matches!(v.initial, Some(Initial::Exact | Initial::Approx));
        match v.causality {
            Causality::Input | Causality::Parameter => {}
            Causality::Output | Causality::Local if start_given => {}
            c => return no(format!("its causality is {c}")),
        }
        if self.inner.lock().phase == Phase::Stepping
            && !(v.causality == Causality::Input || v.variability == Variability::Tunable)
        {
            return no(format!(
                "after initialization only inputs and tunable parameters can be set ({} is {} {})",
                v.name, v.variability, v.causality
            ));
        }
        Ok(())
    }

    fn variable(&self, name: &str) -> Result<&Variable, Error> {
        self.inner
            .fmu
            .description()
            .variable(name)
            .ok_or_else(|| Error::UnknownVariable(name.to_string()))
    }

    /// Sets a start value, parameter or input by name, checking its type and
    /// whether it may be set in the current phase.
    pub fn set_value(&mut self, name: &str, value: &Value) -> Result<(), Error> {
        let fmu = self.inner.fmu.clone();
        let v = fmu
            .description()
            .variable(name)
            .ok_or_else(|| Error::UnknownVariable(name.to_string()))?;
        let requested = match value {
            Value::Real(_) => "Real",
            Value::Integer(_) => "Integer",
            Value::Boolean(_) => "Boolean",
            Value::String(_) => "String",
        };
        let ok = matches!(
            (v.ty, value),
            (VarType::Real, Value::Real(_))
                | (VarType::Integer | VarType::Enumeration, Value::Integer(_))
                | (VarType::Boolean, Value::Boolean(_))
                | (VarType::String, Value::String(_))
        );
        if !ok {
            return Err(Error::TypeMismatch {
                name: name.to_string(),
                actual: v.ty.name(),
                requested,
            });
        }
        self.settable(v)?;
        let vr = [v.value_reference];
        let fns = self.fns();
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2Set*", false)?;
        let (function, s) = match value {
            Value::Real(x) => {
                // SAFETY: live component, one value reference and one value
                // that outlive the call.
                let s = fmi_call!(fns.set_real; raw.comp, vr.as_ptr(), 1, x);
                ("fmi2SetReal", s)
            }
            Value::Integer(x) => {
                // SAFETY: as above.
                let s = fmi_call!(fns.set_integer; raw.comp, vr.as_ptr(), 1, x);
                ("fmi2SetInteger", s)
            }
            Value::Boolean(x) => {
                let b = *x as fmi2Boolean;
                // SAFETY: as above.
                let s = fmi_call!(fns.set_boolean; raw.comp, vr.as_ptr(), 1, &b);
                ("fmi2SetBoolean", s)
            }
            Value::String(x) => {
                let c = CString::new(x.as_str()).map_err(|_| Error::BadValue {
                    name: name.to_string(),
                    message: "the string contains NUL".into(),
                })?;
                let p = c.as_ptr();
                // SAFETY: as above; the string outlives the call.
                let s = fmi_call!(fns.set_string; raw.comp, vr.as_ptr(), 1, &p);
                ("fmi2SetString", s)
            }
        };
        self.check(&mut raw, function, s)
    }

    /// Parses `text` for the type of variable `name` (Booleans: `true`,
    /// `false`, `1`, `0`) and sets it with [`Instance::set_value`].
    pub fn set_value_str(&mut self, name: &str, text: &str) -> Result<(), Error> {
        let ty = self.variable(name)?.ty;
        let value = Value::parse(ty, text).map_err(|message| Error::BadValue {
            name: name.to_string(),
            message,
        })?;
        self.set_value(name, &value)
    }

    /// Reads any variable by name.
    pub fn get_value(&mut self, name: &str) -> Result<Value, Error> {
        let v = self.variable(name)?;
        let (ty, vr) = (v.ty, [v.value_reference]);
        let fns = self.fns();
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2Get*", true)?;
        match ty {
            VarType::Real => {
                let mut x = 0.0;
                // SAFETY: live component; one reference, one output slot.
                let s = fmi_call!(fns.get_real; raw.comp, vr.as_ptr(), 1, &mut x);
                self.check(&mut raw, "fmi2GetReal", s)
                    .map(|_| Value::Real(x))
            }
            VarType::Integer | VarType::Enumeration => {
                let mut x = 0;
                // SAFETY: as above.
                let s = fmi_call!(fns.get_integer; raw.comp, vr.as_ptr(), 1, &mut x);
                self.check(&mut raw, "fmi2GetInteger", s)
                    .map(|_| Value::Integer(x))
            }
            VarType::Boolean => {
                let mut x = 0;
                // SAFETY: as above.
                let s = fmi_call!(fns.get_boolean; raw.comp, vr.as_ptr(), 1, &mut x);
                self.check(&mut raw, "fmi2GetBoolean", s)
                    .map(|_| Value::Boolean(x != 0))
            }
            VarType::String => {
                let mut p: fmi2String = std::ptr::null();
                // SAFETY: as above.
                let s = fmi_call!(fns.get_string; raw.comp, vr.as_ptr(), 1, &mut p);
                self.check(&mut raw, "fmi2GetString", s)?;
                let text = if p.is_null() {
                    String::new()
                } else {
                    // SAFETY: the FMU returned a NUL-terminated string valid
                    // until its next call; it is copied now.
                    unsafe { CStr::from_ptr(p as *const c_char) }
                        .to_string_lossy()
                        .into_owned()
                };
                Ok(Value::String(text))
            }
        }
    }

    /// `fmi2SetReal` on raw value references (inside the crate only).
    pub(crate) fn set_real_vrs(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), Error> {
        debug_assert_eq!(vrs.len(), values.len());
        let f = self.fns().set_real;
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2SetReal", false)?;
        // SAFETY: live component; both arrays have `len` elements.
        let s = fmi_call!(f; raw.comp, vrs.as_ptr(), vrs.len(), values.as_ptr());
        self.check(&mut raw, "fmi2SetReal", s)
    }

    /// `fmi2SetInteger` on raw value references (inside the crate only).
    pub(crate) fn set_integer_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error> {
        debug_assert_eq!(vrs.len(), values.len());
        let f = self.fns().set_integer;
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2SetInteger", false)?;
        // SAFETY: live component; both arrays have `len` elements.
        let s = fmi_call!(f; raw.comp, vrs.as_ptr(), vrs.len(), values.as_ptr());
        self.check(&mut raw, "fmi2SetInteger", s)
    }

    /// `fmi2SetBoolean` on raw value references (inside the crate only).
    pub(crate) fn set_boolean_vrs(
        &mut self,
        vrs: &[u32],
        values: &[fmi2Boolean],
    ) -> Result<(), Error> {
        debug_assert_eq!(vrs.len(), values.len());
        let f = self.fns().set_boolean;
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2SetBoolean", false)?;
        // SAFETY: live component; both arrays have `len` elements.
        let s = fmi_call!(f; raw.comp, vrs.as_ptr(), vrs.len(), values.as_ptr());
        self.check(&mut raw, "fmi2SetBoolean", s)
    }

    /// `fmi2SetReal` through pre-resolved handles.
    pub fn set_real(&mut self, refs: &Refs<f64>, values: &[f64]) -> Result<(), Error> {
        self.own(refs)?;
        if values.len() != refs.vrs.len() {
            return Err(Error::Length {
                function: "fmi2SetReal",
                expected: refs.vrs.len(),
                given: values.len(),
            });
        }
        let f = self.fns().set_real;
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2SetReal", false)?;
        // SAFETY: live component; both arrays have `len` elements.
        let s = fmi_call!(f; raw.comp, refs.vrs.as_ptr(), values.len(), values.as_ptr());
        self.check(&mut raw, "fmi2SetReal", s)
    }

    /// `fmi2GetReal` through pre-resolved handles.
    pub fn get_real(&mut self, refs: &Refs<f64>, out: &mut [f64]) -> Result<(), Error> {
        self.own(refs)?;
        if out.len() != refs.vrs.len() {
            return Err(Error::Length {
                function: "fmi2GetReal",
                expected: refs.vrs.len(),
                given: out.len(),
            });
        }
        let f = self.fns().get_real;
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2GetReal", true)?;
        // SAFETY: live component; both arrays have `len` elements.
        let s = fmi_call!(f; raw.comp, refs.vrs.as_ptr(), out.len(), out.as_mut_ptr());
        self.check(&mut raw, "fmi2GetReal", s)
    }

    /// `fmi2SetInteger` through pre-resolved handles.
    pub fn set_integer(&mut self, refs: &Refs<i32>, values: &[i32]) -> Result<(), Error> {
        self.own(refs)?;
        if values.len() != refs.vrs.len() {
            return Err(Error::Length {
                function: "fmi2SetInteger",
                expected: refs.vrs.len(),
                given: values.len(),
            });
        }
        let f = self.fns().set_integer;
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2SetInteger", false)?;
        // SAFETY: live component; both arrays have `len` elements.
        let s = fmi_call!(f; raw.comp, refs.vrs.as_ptr(), values.len(), values.as_ptr());
        self.check(&mut raw, "fmi2SetInteger", s)
    }

    /// `fmi2GetInteger` through pre-resolved handles.
    pub fn get_integer(&mut self, refs: &Refs<i32>, out: &mut [i32]) -> Result<(), Error> {
        self.own(refs)?;
        if out.len() != refs.vrs.len() {
            return Err(Error::Length {
                function: "fmi2GetInteger",
                expected: refs.vrs.len(),
                given: out.len(),
            });
        }
        let f = self.fns().get_integer;
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2GetInteger", true)?;
        // SAFETY: live component; both arrays have `len` elements.
        let s = fmi_call!(f; raw.comp, refs.vrs.as_ptr(), out.len(), out.as_mut_ptr());
        self.check(&mut raw, "fmi2GetInteger", s)
    }

    /// `fmi2SetBoolean` through pre-resolved handles.
    pub fn set_boolean(&mut self, refs: &Refs<bool>, values: &[bool]) -> Result<(), Error> {
        self.own(refs)?;
        if values.len() != refs.vrs.len() {
            return Err(Error::Length {
                function: "fmi2SetBoolean",
                expected: refs.vrs.len(),
                given: values.len(),
            });
        }
        let buf: Vec<fmi2Boolean> = values.iter().map(|&b| b as fmi2Boolean).collect();
        let f = self.fns().set_boolean;
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2SetBoolean", false)?;
        // SAFETY: live component; both arrays have `len` elements.
        let s = fmi_call!(f; raw.comp, refs.vrs.as_ptr(), buf.len(), buf.as_ptr());
        self.check(&mut raw, "fmi2SetBoolean", s)
    }

    /// `fmi2GetBoolean` through pre-resolved handles.
    pub fn get_boolean(&mut self, refs: &Refs<bool>, out: &mut [bool]) -> Result<(), Error> {
        self.own(refs)?;
        if out.len() != refs.vrs.len() {
            return Err(Error::Length {
                function: "fmi2GetBoolean",
                expected: refs.vrs.len(),
                given: out.len(),
            });
        }
        let mut buf = vec![0 as fmi2Boolean; out.len()];
        let f = self.fns().get_boolean;
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2GetBoolean", true)?;
        // SAFETY: live component; both arrays have `len` elements.
        let s = fmi_call!(f; raw.comp, refs.vrs.as_ptr(), buf.len(), buf.as_mut_ptr());
        self.check(&mut raw, "fmi2GetBoolean", s)?;
        for (o, b) in out.iter_mut().zip(buf) {
            *o = b != 0;
        }
        Ok(())
    }

    /// `fmi2DoStep(t, h, noSetFMUStatePriorToCurrentPoint = false)`.
    ///
    /// `fmi2Discard` is handled as fmpy does: the FMU is asked
    /// `fmi2GetBooleanStatus(fmi2Terminated)`; if true the outcome is
    /// [`StepOutcome::Terminated`] with `fmi2LastSuccessfulTime`, otherwise
    /// [`StepOutcome::Discarded`]. `fmi2Error`, `fmi2Fatal` and
    /// `fmi2Pending` are errors.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<StepOutcome, Error> {
        let fns = self.fns();
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2DoStep", false)?;
        // SAFETY: live component, plain values.
        let raw_status = fmi_call!(fns.do_step; raw.comp, t, h, FMI2_FALSE);
        let s = self.status(&mut raw, "fmi2DoStep", raw_status)?;
        if s != fmi2Status::fmi2Discard {
            if s == fmi2Status::fmi2Pending {
                return Err(Error::Call {
                    function: "fmi2DoStep",
                    status: s,
                    log: self.inner.log.last_lines(),
                });
            }
            return self
                .check(&mut raw, "fmi2DoStep", raw_status)
                .map(|_| StepOutcome::Done);
        }
        let mut terminated: fmi2Boolean = FMI2_FALSE;
        // SAFETY: live component; one output slot.
        let s = fmi_call!(fns.get_boolean_status; raw.comp, fmi2StatusKind::fmi2Terminated, &mut terminated);
        self.check(&mut raw, "fmi2GetBooleanStatus", s)?;
        if terminated == FMI2_FALSE {
            return Ok(StepOutcome::Discarded);
        }
        let mut last = t;
        // SAFETY: live component; one output slot.
        let s = fmi_call!(fns.get_real_status; raw.comp, fmi2StatusKind::fmi2LastSuccessfulTime, &mut last);
        self.check(&mut raw, "fmi2GetRealStatus", s)?;
        Ok(StepOutcome::Terminated {
            last_successful_time: last,
        })
    }

    fn need(&self, flag: bool, what: &'static str) -> Result<(), Error> {
        if flag {
            Ok(())
        } else {
            Err(Error::Unsupported(what))
        }
    }

    /// `fmi2GetFMUstate` (needs `canGetAndSetFMUstate`).
    pub fn get_fmu_state(&mut self) -> Result<FmuState, Error> {
        self.need(
            self.state_caps().0,
            "fmi2GetFMUstate (canGetAndSetFMUstate is false)",
        )?;
        let f = self.fns().get_fmu_state;
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2GetFMUstate", false)?;
        let mut ptr: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: live component; a NULL state asks the FMU for a new one.
        let s = fmi_call!(f; raw.comp, &mut ptr);
        self.check(&mut raw, "fmi2GetFMUstate", s)?;
        Ok(FmuState {
            ptr,
            inner: self.inner.clone(),
            phase: raw.phase,
        })
    }

    /// `fmi2GetFMUstate` into an existing state (the FMU overwrites it in
    /// place, saving an allocation).
    pub fn update_fmu_state(&mut self, state: &mut FmuState) -> Result<(), Error> {
        if !Arc::ptr_eq(&state.inner, &self.inner) {
            return Err(Error::Foreign("FMU state"));
        }
        let f = self.fns().get_fmu_state;
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2GetFMUstate", false)?;
        // SAFETY: live component and one of its states.
        let s = fmi_call!(f; raw.comp, &mut state.ptr);
        self.check(&mut raw, "fmi2GetFMUstate", s)?;
        state.phase = raw.phase;
        Ok(())
    }

    /// `fmi2SetFMUstate`: restores a state taken from this instance, and the
    /// phase (initialized or not) it was taken in. Allowed after
    /// `fmi2Error`, so that a failed rollout can be undone.
    pub fn set_fmu_state(&mut self, state: &FmuState) -> Result<(), Error> {
        if !Arc::ptr_eq(&state.inner, &self.inner) {
            return Err(Error::Foreign("FMU state"));
        }
        let f = self.fns().set_fmu_state;
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2SetFMUstate", true)?;
        // SAFETY: live component and one of its states.
        let s = fmi_call!(f; raw.comp, state.ptr);
        self.check(&mut raw, "fmi2SetFMUstate", s)?;
        raw.phase = state.phase;
        Ok(())
    }

    /// `fmi2SerializedFMUstateSize` + `fmi2SerializeFMUstate` (needs
    /// `canSerializeFMUstate`).
    pub fn serialize_fmu_state(&mut self, state: &FmuState) -> Result<Vec<u8>, Error> {
        self.need(
            self.state_caps().1,
            "fmi2SerializeFMUstate (canSerializeFMUstate is false)",
        )?;
        if !Arc::ptr_eq(&state.inner, &self.inner) {
            return Err(Error::Foreign("FMU state"));
        }
        let fns = self.fns();
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2SerializeFMUstate", false)?;
        let mut size = 0usize;
        // SAFETY: live component and one of its states; one output slot.
        let s = fmi_call!(fns.serialized_fmu_state_size; raw.comp, state.ptr, &mut size);
        self.check(&mut raw, "fmi2SerializedFMUstateSize", s)?;
        let limit = crate::limits::MAX_SERIALIZED_STATE_SIZE;
        if size > limit {
            return Err(Error::StateTooLarge { size, limit });
        }
        let mut bytes = vec![0u8; size];
        // SAFETY: the buffer has the size the FMU asked for.
        let s = fmi_call!(fns.serialize_fmu_state; raw.comp, state.ptr, bytes.as_mut_ptr() as *mut fmi2Byte, size);
        self.check(&mut raw, "fmi2SerializeFMUstate", s)?;
        Ok(bytes)
    }

    /// `fmi2DeSerializeFMUstate` (needs `canSerializeFMUstate`).
    pub fn deserialize_fmu_state(&mut self, bytes: &[u8]) -> Result<FmuState, Error> {
        self.need(
            self.state_caps().1,
            "fmi2DeSerializeFMUstate (canSerializeFMUstate is false)",
        )?;
        let f = self.fns().de_serialize_fmu_state;
        let mut raw = self.inner.lock();
        let _call = self.usable(&raw, "fmi2DeSerializeFMUstate", false)?;
        let mut ptr: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: live component; the bytes outlive the call.
        let s = fmi_call!(f; raw.comp, bytes.as_ptr() as *const fmi2Byte, bytes.len(), &mut ptr);
        self.check(&mut raw, "fmi2DeSerializeFMUstate", s)?;
        // A serialized state is taken from an initialized instance.
        Ok(FmuState {
            ptr,
            inner: self.inner.clone(),
            phase: Phase::Stepping,
        })
    }
}

unsafe extern "C" {
    fn calloc(nobj: usize, size: usize) -> *mut c_void;
    fn free(obj: *mut c_void);
}
