//! A safe FMI 3.0 Co-Simulation instance, with the method shapes of the
//! FMI 2.0 [`Instance`](crate::host::Instance).

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::sync::{Arc, Mutex, MutexGuard};

use crate::abi3::*;
use crate::desc::{Causality, Initial, Value, VarType, Variability, Variable};

use super::super::logger::LogEnv;
use super::super::{Error, Fmu, Refs};
use super::Elements;

/// An FMI 3.0 function pointer declared to return `fmi3Status`, and the same
/// pointer typed to return the C `int` the status is (so that an
/// out-of-range value from a broken FMU is read as a number).
trait StatusFn: Copy {
    type Raw: Copy;
    fn raw(self) -> Self::Raw;
}

macro_rules! status_fn {
    ($($a:ident),+) => {
        impl<$($a),+> StatusFn for unsafe extern "C" fn($($a),+) -> fmi3Status {
            type Raw = unsafe extern "C" fn($($a),+) -> c_int;
            fn raw(self) -> Self::Raw {
                // SAFETY: the same function with the same parameter types;
                // `fmi3Status` is a `#[repr(C)]` enum returned as the `int`
                // it is. Both are plain function pointers of one size.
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
status_fn!(A, B, C, D, E, F, G, H);

/// Calls an FMI 3.0 function through its declared signature and returns the
/// status as a `c_int`; the caller guarantees what the function needs.
macro_rules! fmi_call {
    ($f:expr; $($arg:expr),* $(,)?) => {{
        let g = StatusFn::raw($f);
        // SAFETY: guaranteed by the caller (see the comment at each use).
        unsafe { g($($arg),*) }
    }};
}

/// Options of `fmi3InstantiateCoSimulation`.
#[derive(Debug, Clone, Default)]
pub struct Instance3Options {
    /// `loggingOn`.
    pub logging_on: bool,
    /// `visible`.
    pub visible: bool,
    /// `earlyReturnAllowed`: the FMU may end `fmi3DoStep` before the
    /// communication point (at an internal event) and say where.
    pub early_return_allowed: bool,
}

/// What `fmi3DoStep` did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step3 {
    /// The step reached the communication point.
    Done,
    /// `earlyReturn`: the FMU stopped at `last_successful_time`, before the
    /// communication point; the next step starts there.
    ReturnedEarly {
        /// `lastSuccessfulTime`.
        last_successful_time: f64,
    },
    /// `fmi3Discard` without `terminateSimulation`: the results are not
    /// usable; the step may be retried.
    Discarded,
    /// `terminateSimulation`: the FMU wants to stop; it computed up to
    /// `last_successful_time`.
    Terminated {
        /// Where the FMU stopped.
        last_successful_time: f64,
    },
}

/// The FMI 3.0 state machine, as far as Co-Simulation without event mode goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Instantiated,
    Initializing,
    Stepping,
    Terminated,
    /// After `fmi3Error`: only reset, get, set state and free are allowed.
    Failed,
    /// After `fmi3Fatal`: nothing, not even free.
    Fatal,
}

struct Raw {
    inst: fmi3Instance,
    phase: Phase,
}

struct Inner {
    raw: Mutex<Raw>,
    name: String,
    log: Box<LogEnv>,
    fmu: Arc<Fmu>,
}

// SAFETY: the instance pointer is only used under the `raw` mutex; the
// logger environment is Sync.
unsafe impl Send for Inner {}
// SAFETY: as above.
unsafe impl Sync for Inner {}

impl Inner {
    fn lock(&self) -> MutexGuard<'_, Raw> {
        self.raw.lock().unwrap_or_else(|e| e.into_inner())
    }
    fn fns(&self) -> &super::library::Functions {
        &self.fmu.library3().fns
    }
}

impl Drop for Inner {
    fn drop(&mut self) {
        let fns = &self.fmu.library3().fns;
        let raw = self.raw.get_mut().unwrap_or_else(|e| e.into_inner());
        if raw.phase == Phase::Stepping {
            // SAFETY: a live instance in step mode, where fmi3Terminate is allowed.
            let _ = fmi_call!(fns.terminate; raw.inst);
        }
        if raw.phase != Phase::Fatal {
            // SAFETY: live, freed once; no FmuState3 is left (they hold Inner).
            unsafe { (fns.free_instance)(raw.inst) };
        }
    }
}

/// The FMI 3.0 logger: hands the (plain) message to the instance's log.
unsafe extern "C" fn logger3(
    env: fmi3InstanceEnvironment,
    status: c_int,
    category: fmi3String,
    message: fmi3String,
) {
    let _ = std::panic::catch_unwind(|| {
        if env.is_null() {
            return;
        }
        let text = |p: *const c_char| {
            if p.is_null() {
                String::new()
            } else {
                // SAFETY: a NUL-terminated string the FMU passes for this call.
                unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
            }
        };
        // SAFETY: the environment is the LogEnv boxed in Inner, alive until
        // after fmi3FreeInstance.
        let env = unsafe { &*(env as *const LogEnv) };
        let status = fmi3Status::from_raw(status);
        let level = match status {
            Some(fmi3Status::fmi3OK) => log::Level::Info,
            Some(fmi3Status::fmi3Warning | fmi3Status::fmi3Discard) => log::Level::Warn,
            _ => log::Level::Error,
        };
        let name = status.map_or("fmi3Status?", fmi3Status::name);
        env.record_as(level, name, &text(category), &text(message));
    });
}

/// One FMI 3.0 Co-Simulation instance. Dropping it terminates (if
/// stepping) and frees it once the last [`FmuState3`] is gone.
pub struct Instance3 {
    inner: Arc<Inner>,
    /// Made by `fmi3InstantiateModelExchange` (else Co-Simulation).
    me: bool,
    /// tolerance, start, stop: passed to `fmi3EnterInitializationMode`.
    experiment: (Option<f64>, f64, Option<f64>),
}

impl std::fmt::Debug for Instance3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance3")
            .field("name", &self.inner.name)
            .field("phase", &self.inner.lock().phase)
            .finish()
    }
}

/// A saved FMU state (`fmi3FMUState`), freed on drop.
pub struct FmuState3 {
    ptr: fmi3FMUState,
    inner: Arc<Inner>,
    phase: Phase,
}

// SAFETY: the state is only passed to the FMU under the instance mutex.
unsafe impl Send for FmuState3 {}

impl std::fmt::Debug for FmuState3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FmuState3")
            .field("instance", &self.inner.name)
            .finish()
    }
}

impl Drop for FmuState3 {
    fn drop(&mut self) {
        let raw = self.inner.lock();
        if raw.phase != Phase::Fatal {
            let mut ptr = self.ptr;
            // SAFETY: a state of this live instance, freed once.
            let _ = fmi_call!(self.inner.fns().free_fmu_state; raw.inst, &mut ptr);
        }
    }
}

/// The logger as the FMU sees it (`status` typed as the enum).
fn logger_callback() -> fmi3LogMessageCallback {
    let f: unsafe extern "C" fn(fmi3InstanceEnvironment, c_int, fmi3String, fmi3String) = logger3;
    // SAFETY: `fmi3Status` is passed as the C `int` it is; same ABI.
    Some(unsafe {
        std::mem::transmute::<
            unsafe extern "C" fn(fmi3InstanceEnvironment, c_int, fmi3String, fmi3String),
            unsafe extern "C" fn(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String),
        >(f)
    })
}

impl Instance3 {
    pub(crate) fn new(
        fmu: Arc<Fmu>,
        name: &str,
        options: &Instance3Options,
    ) -> Result<Self, Error> {
        let cs = fmu.library3().fns.cs.as_ref().ok_or(Error::Unsupported(
            "Co-Simulation (no <CoSimulation> element)",
        ))?;
        let c_name = CString::new(name).map_err(|_| Error::BadValue {
            name: "instance name".into(),
            message: "contains NUL".into(),
        })?;
        let token = CString::new(fmu.description().guid.as_str()).map_err(|_| Error::BadValue {
            name: "instantiationToken".into(),
            message: "contains NUL".into(),
        })?;
        let resources = CString::new(format!("{}/", fmu.dir().join("resources").display()))
            .map_err(|_| Error::BadValue {
                name: "resource path".into(),
                message: "contains NUL".into(),
            })?;
        let log = LogEnv::new(name);
        // SAFETY: all strings are NUL-terminated and outlive the call; the
        // log environment is boxed and kept alive until after
        // fmi3FreeInstance; no intermediate variables are required.
        let inst = unsafe {
            (cs.instantiate)(
                c_name.as_ptr(),
                token.as_ptr(),
                resources.as_ptr(),
                options.visible,
                options.logging_on,
                false,
                options.early_return_allowed,
                std::ptr::null(),
                0,
                &*log as *const LogEnv as *mut c_void,
                logger_callback(),
                None,
            )
        };
        if inst.is_null() {
            let err = Error::Instantiate {
                instance: name.to_string(),
                log: log.last_lines(),
            };
            // Leaked on purpose, as for FMI 2.0: the FMU may keep it.
            std::mem::forget(log);
            return Err(err);
        }
        Ok(Self {
            inner: Arc::new(Inner {
                raw: Mutex::new(Raw {
                    inst,
                    phase: Phase::Instantiated,
                }),
                name: name.to_string(),
                log,
                fmu,
            }),
            experiment: (None, 0.0, None),
            me: false,
        })
    }

    /// `fmi3InstantiateModelExchange`: an instance for the importer's
    /// integrator (see the Model Exchange methods below).
    pub(crate) fn new_me(
        fmu: Arc<Fmu>,
        name: &str,
        options: &Instance3Options,
    ) -> Result<Self, Error> {
        let me = fmu.library3().fns.me.as_ref().ok_or(Error::Unsupported(
            "Model Exchange (no <ModelExchange> element)",
        ))?;
        let c_name = CString::new(name).map_err(|_| Error::BadValue {
            name: "instance name".into(),
            message: "contains NUL".into(),
        })?;
        let token = CString::new(fmu.description().guid.as_str()).map_err(|_| Error::BadValue {
            name: "instantiationToken".into(),
            message: "contains NUL".into(),
        })?;
        let resources = CString::new(format!("{}/", fmu.dir().join("resources").display()))
            .map_err(|_| Error::BadValue {
                name: "resource path".into(),
                message: "contains NUL".into(),
            })?;
        let log = LogEnv::new(name);
        // SAFETY: as for Co-Simulation: NUL-terminated strings that outlive
        // the call, a boxed log environment kept until after fmi3FreeInstance.
        let inst = unsafe {
            (me.instantiate)(
                c_name.as_ptr(),
                token.as_ptr(),
                resources.as_ptr(),
                options.visible,
                options.logging_on,
                &*log as *const LogEnv as *mut c_void,
                logger_callback(),
            )
        };
        if inst.is_null() {
            let err = Error::Instantiate {
                instance: name.to_string(),
                log: log.last_lines(),
            };
            std::mem::forget(log);
            return Err(err);
        }
        Ok(Self {
            inner: Arc::new(Inner {
                raw: Mutex::new(Raw {
                    inst,
                    phase: Phase::Instantiated,
                }),
                name: name.to_string(),
                log,
                fmu,
            }),
            experiment: (None, 0.0, None),
            me: true,
        })
    }

    /// Whether this is a Model Exchange instance.
    pub fn is_model_exchange(&self) -> bool {
        self.me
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

    fn usable(&self, raw: &Raw, function: &'static str, after_error: bool) -> Result<(), Error> {
        let after = match raw.phase {
            Phase::Fatal => "fmi3Fatal",
            Phase::Failed if !after_error => "fmi3Error",
            _ => return Ok(()),
        };
        Err(Error::Unusable {
            instance: self.inner.name.clone(),
            after,
            function,
        })
    }

    fn status(&self, raw: &mut Raw, function: &'static str, s: c_int) -> Result<fmi3Status, Error> {
        fmi3Status::from_raw(s).ok_or_else(|| {
            raw.phase = Phase::Failed;
            Error::BadStatus {
                function,
                raw: s,
                log: self.inner.log.last_lines(),
            }
        })
    }

    fn check(&self, raw: &mut Raw, function: &'static str, s: c_int) -> Result<(), Error> {
        match self.status(raw, function, s)? {
            fmi3Status::fmi3OK | fmi3Status::fmi3Warning => Ok(()),
            st => {
                if st == fmi3Status::fmi3Error {
                    raw.phase = Phase::Failed;
                } else if st == fmi3Status::fmi3Fatal {
                    raw.phase = Phase::Fatal;
                }
                Err(Error::Call3 {
                    function,
                    status: st,
                    log: self.inner.log.last_lines(),
                })
            }
        }
    }

    fn own<'r, T>(&self, refs: &'r Refs<T>) -> Result<&'r Elements, Error> {
        if refs.fmu != self.inner.fmu.id() {
            return Err(Error::Foreign("value-reference handle"));
        }
        refs.elements
            .as_ref()
            .ok_or(Error::Foreign("value-reference handle (of an FMI 2.0 FMU)"))
    }

    /// Stores tolerance, start and stop time for
    /// `fmi3EnterInitializationMode` (FMI 3.0 has no `SetupExperiment`).
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), Error> {
        self.experiment = (tolerance, start_time, stop_time);
        Ok(())
    }

    fn phase_call(
        &mut self,
        function: &'static str,
        f: fmi3InstanceTYPE,
        after_error: bool,
        next: Phase,
    ) -> Result<(), Error> {
        let mut raw = self.inner.lock();
        self.usable(&raw, function, after_error)?;
        // SAFETY: live instance.
        let s = fmi_call!(f; raw.inst);
        self.check(&mut raw, function, s)?;
        raw.phase = next;
        Ok(())
    }

    /// `fmi3EnterInitializationMode` with the experiment of
    /// [`Instance3::setup_experiment`].
    pub fn enter_initialization_mode(&mut self) -> Result<(), Error> {
        let (tol, start, stop) = self.experiment;
        let f = self.inner.fns().enter_initialization_mode;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3EnterInitializationMode", false)?;
        // SAFETY: live instance, plain values.
        let s = fmi_call!(f; raw.inst, tol.is_some(), tol.unwrap_or(0.0), start, stop.is_some(), stop.unwrap_or(0.0));
        self.check(&mut raw, "fmi3EnterInitializationMode", s)?;
        raw.phase = Phase::Initializing;
        Ok(())
    }

    /// `fmi3ExitInitializationMode`: the instance is in step mode after it
    /// (event mode is not used).
    pub fn exit_initialization_mode(&mut self) -> Result<(), Error> {
        let f = self.inner.fns().exit_initialization_mode;
        self.phase_call("fmi3ExitInitializationMode", f, false, Phase::Stepping)
    }

    /// `fmi3Terminate`.
    pub fn terminate(&mut self) -> Result<(), Error> {
        let f = self.inner.fns().terminate;
        self.phase_call("fmi3Terminate", f, false, Phase::Terminated)
    }

    /// `fmi3Reset`: back to instantiated (allowed after `fmi3Error`).
    pub fn reset(&mut self) -> Result<(), Error> {
        let f = self.inner.fns().reset;
        self.phase_call("fmi3Reset", f, true, Phase::Instantiated)
    }

    /// Whether initialization is done (and no reset or terminate since).
    pub fn is_stepping(&self) -> bool {
        self.inner.lock().phase == Phase::Stepping
    }

    /// `fmi3DoStep(t, h, noSetFMUStatePriorToCurrentPoint = false)`.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<Step3, Error> {
        let Some(cs) = self.inner.fns().cs.as_ref().filter(|_| !self.me) else {
            return Err(Error::Unsupported("fmi3DoStep (no <CoSimulation> element)"));
        };
        let f = cs.do_step;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3DoStep", false)?;
        let (mut event, mut terminate, mut early) = (0u8, 0u8, 0u8);
        let mut last = t;
        // SAFETY: live instance; four output slots that outlive the call
        // (the Booleans as bytes: nothing but 0 or 1 is read as a bool).
        let s = fmi_call!(
            f;
            raw.inst,
            t,
            h,
            false,
            &mut event as *mut u8 as *mut fmi3Boolean,
            &mut terminate as *mut u8 as *mut fmi3Boolean,
            &mut early as *mut u8 as *mut fmi3Boolean,
            &mut last,
        );
        let st = self.status(&mut raw, "fmi3DoStep", s)?;
        if st == fmi3Status::fmi3Discard {
            return Ok(if terminate != 0 {
                Step3::Terminated {
                    last_successful_time: last,
                }
            } else {
                Step3::Discarded
            });
        }
        self.check(&mut raw, "fmi3DoStep", s)?;
        let end = t + h;
        let reached = if early != 0 && last.is_finite() && last < end {
            if last < t {
                raw.phase = Phase::Failed;
                return Err(Error::BadValue {
                    name: "fmi3DoStep lastSuccessfulTime".into(),
                    message: format!("{last} is before the step's start {t}"),
                });
            }
            last
        } else {
            end
        };
        if terminate != 0 {
            return Ok(Step3::Terminated {
                last_successful_time: reached,
            });
        }
        Ok(if reached < end {
            Step3::ReturnedEarly {
                last_successful_time: reached,
            }
        } else {
            Step3::Done
        })
    }

    fn variable(&self, name: &str) -> Result<&Variable, Error> {
        self.inner
            .fmu
            .description()
            .variable(name)
            .ok_or_else(|| Error::UnknownVariable(name.to_string()))
    }

    /// Checks that `v` may be set now (the FMI 2.0 rules, which FMI 3.0
    /// keeps for these causalities).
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

    /// Sets a scalar start value, parameter or input by name (an array
    /// takes [`Instance3::set_values`]).
    pub fn set_value(&mut self, name: &str, value: &Value) -> Result<(), Error> {
        self.set_values(name, std::slice::from_ref(value))
    }

    /// Sets all values of a variable (one for a scalar, every element of an
    /// array, row-major), checking type, count and phase.
    pub fn set_values(&mut self, name: &str, values: &[Value]) -> Result<(), Error> {
        let fmu = self.inner.fmu.clone();
        let v = fmu
            .description()
            .variable(name)
            .ok_or_else(|| Error::UnknownVariable(name.to_string()))?;
        if values.len() != v.size() {
            return Err(Error::BadValue {
                name: name.to_string(),
                message: format!(
                    "{} values for {} (of dimensions {:?})",
                    values.len(),
                    v.size(),
                    v.dimensions
                ),
            });
        }
        for value in values {
            let (requested, ok) = match value {
                Value::Real(_) => ("Float64", v.ty == VarType::Real),
                Value::Integer(_) => ("Int32", v.ty == VarType::Integer),
                Value::Boolean(_) => ("Boolean", v.ty == VarType::Boolean),
                Value::String(_) => ("String", v.ty == VarType::String),
            };
            if !ok {
                return Err(Error::TypeMismatch {
                    name: name.to_string(),
                    actual: fmi3_type_name(v.ty),
                    requested,
                });
            }
        }
        self.settable(v)?;
        let vr = [v.value_reference];
        let n = values.len();
        let fns = self.inner.fns();
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3Set*", false)?;
        let (function, s) = match v.ty {
            VarType::Real => {
                let x: Vec<f64> = values
                    .iter()
                    .map(|v| if let Value::Real(x) = v { *x } else { 0.0 })
                    .collect();
                // SAFETY: live instance; one reference and `n` values.
                (
                    "fmi3SetFloat64",
                    fmi_call!(fns.set_float64; raw.inst, vr.as_ptr(), 1, x.as_ptr(), n),
                )
            }
            VarType::Integer | VarType::Enumeration => {
                let x: Vec<i32> = values
                    .iter()
                    .map(|v| if let Value::Integer(x) = v { *x } else { 0 })
                    .collect();
                // SAFETY: as above.
                (
                    "fmi3SetInt32",
                    fmi_call!(fns.set_int32; raw.inst, vr.as_ptr(), 1, x.as_ptr(), n),
                )
            }
            VarType::Boolean => {
                let x: Vec<bool> = values
                    .iter()
                    .map(|v| matches!(v, Value::Boolean(true)))
                    .collect();
                // SAFETY: as above.
                (
                    "fmi3SetBoolean",
                    fmi_call!(fns.set_boolean; raw.inst, vr.as_ptr(), 1, x.as_ptr(), n),
                )
            }
            VarType::String => {
                let c: Vec<CString> = values
                    .iter()
                    .map(|v| match v {
                        Value::String(s) => CString::new(s.as_str()).map_err(|_| Error::BadValue {
                            name: name.to_string(),
                            message: "the string contains NUL".into(),
                        }),
                        _ => Ok(CString::default()),
                    })
                    .collect::<Result<_, _>>()?;
                let p: Vec<fmi3String> = c.iter().map(|c| c.as_ptr()).collect();
                // SAFETY: as above; the strings outlive the call.
                (
                    "fmi3SetString",
                    fmi_call!(fns.set_string; raw.inst, vr.as_ptr(), 1, p.as_ptr(), n),
                )
            }
        };
        self.check(&mut raw, function, s)
    }

    /// Parses `text` for the type of variable `name` (an array takes its
    /// values separated by spaces or commas, optionally in brackets:
    /// `1 2 3`, `[1, 2, 3]`) and sets it.
    pub fn set_value_str(&mut self, name: &str, text: &str) -> Result<(), Error> {
        let v = self.variable(name)?;
        let ty = v.ty;
        let items: Vec<&str> = if v.dimensions.is_empty() || ty == VarType::String {
            vec![text]
        } else {
            let t = text.trim();
            let t = t
                .strip_prefix('[')
                .and_then(|t| t.strip_suffix(']'))
                .unwrap_or(t);
            t.split(|c: char| c == ',' || c.is_ascii_whitespace())
                .filter(|s| !s.is_empty())
                .collect()
        };
        let values = items
            .iter()
            .map(|t| Value::parse(ty, t))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|message| Error::BadValue {
                name: name.to_string(),
                message,
            })?;
        self.set_values(name, &values)
    }

    /// Reads a scalar by name (the first element of an array: see
    /// [`Instance3::get_values`]).
    pub fn get_value(&mut self, name: &str) -> Result<Value, Error> {
        let mut all = self.get_values(name)?;
        if all.is_empty() {
            return Err(Error::BadValue {
                name: name.to_string(),
                message: "the array has no elements".into(),
            });
        }
        Ok(all.swap_remove(0))
    }

    /// Reads all values of a variable by name, row-major.
    pub fn get_values(&mut self, name: &str) -> Result<Vec<Value>, Error> {
        let v = self.variable(name)?;
        let (ty, vr, n) = (v.ty, [v.value_reference], v.size());
        let fns = self.inner.fns();
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3Get*", true)?;
        match ty {
            VarType::Real => {
                let mut x = vec![0.0; n];
                // SAFETY: live instance; one reference, `n` output slots.
                let s = fmi_call!(fns.get_float64; raw.inst, vr.as_ptr(), 1, x.as_mut_ptr(), n);
                self.check(&mut raw, "fmi3GetFloat64", s)?;
                Ok(x.into_iter().map(Value::Real).collect())
            }
            VarType::Integer | VarType::Enumeration => {
                let mut x = vec![0i32; n];
                // SAFETY: as above.
                let s = fmi_call!(fns.get_int32; raw.inst, vr.as_ptr(), 1, x.as_mut_ptr(), n);
                self.check(&mut raw, "fmi3GetInt32", s)?;
                Ok(x.into_iter().map(Value::Integer).collect())
            }
            VarType::Boolean => {
                let mut x = vec![0u8; n];
                // SAFETY: as above; bytes, read as `!= 0`.
                let s = fmi_call!(fns.get_boolean; raw.inst, vr.as_ptr(), 1, x.as_mut_ptr() as *mut fmi3Boolean, n);
                self.check(&mut raw, "fmi3GetBoolean", s)?;
                Ok(x.into_iter().map(|b| Value::Boolean(b != 0)).collect())
            }
            VarType::String => {
                let mut p: Vec<fmi3String> = vec![std::ptr::null(); n];
                // SAFETY: as above.
                let s = fmi_call!(fns.get_string; raw.inst, vr.as_ptr(), 1, p.as_mut_ptr(), n);
                self.check(&mut raw, "fmi3GetString", s)?;
                Ok(p.into_iter()
                    .map(|p| {
                        Value::String(if p.is_null() {
                            String::new()
                        } else {
                            // SAFETY: a NUL-terminated string valid until the
                            // FMU's next call; copied now.
                            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
                        })
                    })
                    .collect())
            }
        }
    }

    /// `fmi3SetFloat64` on whole variables by value reference (inside the
    /// crate: the input table of `simulate`).
    #[allow(dead_code)] // the input table of `simulate`, once it takes FMI 3.0
    pub(crate) fn set_real_vrs(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), Error> {
        let f = self.inner.fns().set_float64;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3SetFloat64", false)?;
        // SAFETY: live instance; scalars: one value per reference.
        let s = fmi_call!(f; raw.inst, vrs.as_ptr(), vrs.len(), values.as_ptr(), values.len());
        self.check(&mut raw, "fmi3SetFloat64", s)
    }

    /// `fmi3SetInt32` by value reference (inside the crate only).
    #[allow(dead_code)] // the input table of `simulate`, once it takes FMI 3.0
    pub(crate) fn set_integer_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error> {
        let f = self.inner.fns().set_int32;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3SetInt32", false)?;
        // SAFETY: as above.
        let s = fmi_call!(f; raw.inst, vrs.as_ptr(), vrs.len(), values.as_ptr(), values.len());
        self.check(&mut raw, "fmi3SetInt32", s)
    }

    /// `fmi3SetBoolean` by value reference (inside the crate only).
    #[allow(dead_code)] // the input table of `simulate`, once it takes FMI 3.0
    pub(crate) fn set_boolean_vrs(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), Error> {
        let f = self.inner.fns().set_boolean;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3SetBoolean", false)?;
        // SAFETY: as above.
        let s = fmi_call!(f; raw.inst, vrs.as_ptr(), vrs.len(), values.as_ptr(), values.len());
        self.check(&mut raw, "fmi3SetBoolean", s)
    }

    fn check_len<T>(refs: &Refs<T>, given: usize, function: &'static str) -> Result<(), Error> {
        if given != refs.vrs.len() {
            return Err(Error::Length {
                function,
                expected: refs.vrs.len(),
                given,
            });
        }
        Ok(())
    }

    /// One typed get of all the variables of `e` into `buf` (`n_values`).
    fn get_raw<B: Copy>(
        &self,
        f: unsafe extern "C" fn(fmi3Instance, *const u32, usize, *mut B, usize) -> fmi3Status,
        function: &'static str,
        e: &Elements,
        buf: &mut [B],
    ) -> Result<(), Error> {
        debug_assert_eq!(buf.len(), e.n_values);
        let mut raw = self.inner.lock();
        self.usable(&raw, function, true)?;
        // SAFETY: live instance; the references and the buffer of `n_values`.
        let s = fmi_call!(f; raw.inst, e.call_vrs.as_ptr(), e.call_vrs.len(), buf.as_mut_ptr(), buf.len());
        self.check(&mut raw, function, s)
    }

    fn set_raw<B: Copy>(
        &self,
        f: unsafe extern "C" fn(fmi3Instance, *const u32, usize, *const B, usize) -> fmi3Status,
        function: &'static str,
        e: &Elements,
        buf: &[B],
    ) -> Result<(), Error> {
        let mut raw = self.inner.lock();
        self.usable(&raw, function, false)?;
        // SAFETY: live instance; the references and the buffer of `n_values`.
        let s =
            fmi_call!(f; raw.inst, e.call_vrs.as_ptr(), e.call_vrs.len(), buf.as_ptr(), buf.len());
        self.check(&mut raw, function, s)
    }

    /// `fmi3GetFloat64` through pre-resolved handles.
    pub fn get_real(&mut self, refs: &Refs<f64>, out: &mut [f64]) -> Result<(), Error> {
        let e = self.own(refs)?;
        Self::check_len(refs, out.len(), "fmi3GetFloat64")?;
        if e.whole {
            return self.get_raw(self.inner.fns().get_float64, "fmi3GetFloat64", e, out);
        }
        let mut buf = vec![0.0; e.n_values];
        self.get_raw(self.inner.fns().get_float64, "fmi3GetFloat64", e, &mut buf)?;
        for (o, &p) in out.iter_mut().zip(&e.pick) {
            *o = buf[p];
        }
        Ok(())
    }

    /// `fmi3SetFloat64` through pre-resolved handles (array elements not
    /// named keep their values: they are read first).
    pub fn set_real(&mut self, refs: &Refs<f64>, values: &[f64]) -> Result<(), Error> {
        let e = self.own(refs)?;
        Self::check_len(refs, values.len(), "fmi3SetFloat64")?;
        let f = self.inner.fns().set_float64;
        if e.whole {
            return self.set_raw(f, "fmi3SetFloat64", e, values);
        }
        let mut buf = vec![0.0; e.n_values];
        self.get_raw(self.inner.fns().get_float64, "fmi3GetFloat64", e, &mut buf)?;
        for (&v, &p) in values.iter().zip(&e.pick) {
            buf[p] = v;
        }
        self.set_raw(f, "fmi3SetFloat64", e, &buf)
    }

    /// `fmi3GetInt32` through pre-resolved handles.
    pub fn get_integer(&mut self, refs: &Refs<i32>, out: &mut [i32]) -> Result<(), Error> {
        let e = self.own(refs)?;
        Self::check_len(refs, out.len(), "fmi3GetInt32")?;
        let mut buf = vec![0; e.n_values];
        self.get_raw(self.inner.fns().get_int32, "fmi3GetInt32", e, &mut buf)?;
        for (o, &p) in out.iter_mut().zip(&e.pick) {
            *o = buf[p];
        }
        Ok(())
    }

    /// `fmi3SetInt32` through pre-resolved handles.
    pub fn set_integer(&mut self, refs: &Refs<i32>, values: &[i32]) -> Result<(), Error> {
        let e = self.own(refs)?;
        Self::check_len(refs, values.len(), "fmi3SetInt32")?;
        let mut buf = vec![0; e.n_values];
        if !e.whole {
            self.get_raw(self.inner.fns().get_int32, "fmi3GetInt32", e, &mut buf)?;
        }
        for (&v, &p) in values.iter().zip(&e.pick) {
            buf[p] = v;
        }
        self.set_raw(self.inner.fns().set_int32, "fmi3SetInt32", e, &buf)
    }

    /// `fmi3GetBoolean` through pre-resolved handles.
    pub fn get_boolean(&mut self, refs: &Refs<bool>, out: &mut [bool]) -> Result<(), Error> {
        let e = self.own(refs)?;
        Self::check_len(refs, out.len(), "fmi3GetBoolean")?;
        let mut buf = vec![0u8; e.n_values];
        // Read as bytes: a foreign `bool` other than 0 or 1 stays a number.
        let f = self.inner.fns().get_boolean;
        // SAFETY: the same function with `*mut u8` for `*mut bool` (one byte each).
        let g: unsafe extern "C" fn(fmi3Instance, *const u32, usize, *mut u8, usize) -> fmi3Status =
            unsafe { std::mem::transmute(f) };
        self.get_raw(g, "fmi3GetBoolean", e, &mut buf)?;
        for (o, &p) in out.iter_mut().zip(&e.pick) {
            *o = buf[p] != 0;
        }
        Ok(())
    }

    /// `fmi3SetBoolean` through pre-resolved handles.
    pub fn set_boolean(&mut self, refs: &Refs<bool>, values: &[bool]) -> Result<(), Error> {
        let e = self.own(refs)?;
        Self::check_len(refs, values.len(), "fmi3SetBoolean")?;
        let mut buf = vec![false; e.n_values];
        if !e.whole {
            let mut bytes = vec![0u8; e.n_values];
            let f = self.inner.fns().get_boolean;
            // SAFETY: as in get_boolean.
            let g: unsafe extern "C" fn(
                fmi3Instance,
                *const u32,
                usize,
                *mut u8,
                usize,
            ) -> fmi3Status = unsafe { std::mem::transmute(f) };
            self.get_raw(g, "fmi3GetBoolean", e, &mut bytes)?;
            for (b, x) in buf.iter_mut().zip(bytes) {
                *b = x != 0;
            }
        }
        for (&v, &p) in values.iter().zip(&e.pick) {
            buf[p] = v;
        }
        self.set_raw(self.inner.fns().set_boolean, "fmi3SetBoolean", e, &buf)
    }

    fn need(&self, flag: bool, what: &'static str) -> Result<(), Error> {
        if flag {
            Ok(())
        } else {
            Err(Error::Unsupported(what))
        }
    }

    /// `fmi3GetFMUState` (needs `canGetAndSetFMUState`).
    pub fn get_fmu_state(&mut self) -> Result<FmuState3, Error> {
        let cs = &self.inner.fmu.description().co_simulation;
        self.need(
            cs.can_get_and_set_fmu_state,
            "fmi3GetFMUState (canGetAndSetFMUState is false)",
        )?;
        let f = self.inner.fns().get_fmu_state;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3GetFMUState", false)?;
        let mut ptr: fmi3FMUState = std::ptr::null_mut();
        // SAFETY: live instance; a NULL state asks for a new one.
        let s = fmi_call!(f; raw.inst, &mut ptr);
        self.check(&mut raw, "fmi3GetFMUState", s)?;
        Ok(FmuState3 {
            ptr,
            inner: self.inner.clone(),
            phase: raw.phase,
        })
    }

    /// `fmi3GetFMUState` into an existing state (overwritten in place).
    pub fn update_fmu_state(&mut self, state: &mut FmuState3) -> Result<(), Error> {
        if !Arc::ptr_eq(&state.inner, &self.inner) {
            return Err(Error::Foreign("FMU state"));
        }
        let f = self.inner.fns().get_fmu_state;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3GetFMUState", false)?;
        // SAFETY: live instance and one of its states.
        let s = fmi_call!(f; raw.inst, &mut state.ptr);
        self.check(&mut raw, "fmi3GetFMUState", s)?;
        state.phase = raw.phase;
        Ok(())
    }

    /// `fmi3SetFMUState`: restores a state of this instance and its phase
    /// (allowed after `fmi3Error`).
    pub fn set_fmu_state(&mut self, state: &FmuState3) -> Result<(), Error> {
        if !Arc::ptr_eq(&state.inner, &self.inner) {
            return Err(Error::Foreign("FMU state"));
        }
        let f = self.inner.fns().set_fmu_state;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3SetFMUState", true)?;
        // SAFETY: live instance and one of its states.
        let s = fmi_call!(f; raw.inst, state.ptr);
        self.check(&mut raw, "fmi3SetFMUState", s)?;
        raw.phase = state.phase;
        Ok(())
    }

    /// `fmi3SerializedFMUStateSize` + `fmi3SerializeFMUState` (needs
    /// `canSerializeFMUState`).
    pub fn serialize_fmu_state(&mut self, state: &FmuState3) -> Result<Vec<u8>, Error> {
        let cs = &self.inner.fmu.description().co_simulation;
        self.need(
            cs.can_serialize_fmu_state,
            "fmi3SerializeFMUState (canSerializeFMUState is false)",
        )?;
        if !Arc::ptr_eq(&state.inner, &self.inner) {
            return Err(Error::Foreign("FMU state"));
        }
        let fns = self.inner.fns();
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3SerializeFMUState", false)?;
        let mut size = 0usize;
        // SAFETY: live instance and one of its states; one output slot.
        let s = fmi_call!(fns.serialized_fmu_state_size; raw.inst, state.ptr, &mut size);
        self.check(&mut raw, "fmi3SerializedFMUStateSize", s)?;
        let limit = crate::limits::MAX_SERIALIZED_STATE_SIZE;
        if size > limit {
            return Err(Error::StateTooLarge { size, limit });
        }
        let mut bytes = vec![0u8; size];
        // SAFETY: the buffer has the size the FMU asked for.
        let s = fmi_call!(fns.serialize_fmu_state; raw.inst, state.ptr, bytes.as_mut_ptr(), size);
        self.check(&mut raw, "fmi3SerializeFMUState", s)?;
        Ok(bytes)
    }

    /// `fmi3DeserializeFMUState` (needs `canSerializeFMUState`).
    pub fn deserialize_fmu_state(&mut self, bytes: &[u8]) -> Result<FmuState3, Error> {
        let cs = &self.inner.fmu.description().co_simulation;
        self.need(
            cs.can_serialize_fmu_state,
            "fmi3DeserializeFMUState (canSerializeFMUState is false)",
        )?;
        let f = self.inner.fns().deserialize_fmu_state;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3DeserializeFMUState", false)?;
        let mut ptr: fmi3FMUState = std::ptr::null_mut();
        // SAFETY: live instance; the bytes outlive the call.
        let s = fmi_call!(f; raw.inst, bytes.as_ptr(), bytes.len(), &mut ptr);
        self.check(&mut raw, "fmi3DeserializeFMUState", s)?;
        Ok(FmuState3 {
            ptr,
            inner: self.inner.clone(),
            phase: Phase::Stepping,
        })
    }
}

/// What `fmi3UpdateDiscreteStates` reported.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DiscreteStates3 {
    /// `discreteStatesNeedUpdate`: call again.
    pub need_update: bool,
    /// `terminateSimulation`.
    pub terminate_simulation: bool,
    /// `nominalsOfContinuousStatesChanged`.
    pub nominals_changed: bool,
    /// `valuesOfContinuousStatesChanged`.
    pub values_changed: bool,
    /// `nextEventTime`, when `nextEventTimeDefined`.
    pub next_event_time: Option<f64>,
}

/// Model Exchange (an instance from [`Fmu::instantiate3_me`]): the calls an
/// integrator and event loop make. After `fmi3ExitInitializationMode` the
/// instance is in event mode.
impl Instance3 {
    fn me_fns(&self, function: &'static str) -> Result<&super::library::MeFunctions, Error> {
        if !self.me {
            return Err(Error::Unsupported(function));
        }
        self.inner
            .fns()
            .me
            .as_ref()
            .ok_or(Error::Unsupported(function))
    }

    fn call0(&mut self, function: &'static str, f: fmi3InstanceTYPE) -> Result<(), Error> {
        let mut raw = self.inner.lock();
        self.usable(&raw, function, false)?;
        // SAFETY: live instance.
        let s = fmi_call!(f; raw.inst);
        self.check(&mut raw, function, s)
    }

    /// `fmi3EnterEventMode`.
    pub fn enter_event_mode(&mut self) -> Result<(), Error> {
        let f = self.inner.fns().enter_event_mode;
        self.call0("fmi3EnterEventMode", f)
    }

    /// `fmi3EnterContinuousTimeMode`.
    pub fn enter_continuous_time_mode(&mut self) -> Result<(), Error> {
        let f = self
            .me_fns("fmi3EnterContinuousTimeMode")?
            .enter_continuous_time_mode;
        self.call0("fmi3EnterContinuousTimeMode", f)
    }

    /// `fmi3UpdateDiscreteStates`.
    pub fn update_discrete_states(&mut self) -> Result<DiscreteStates3, Error> {
        let f = self.inner.fns().update_discrete_states;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3UpdateDiscreteStates", false)?;
        let mut flags = [0u8; 5];
        let mut next = 0.0;
        let [a, b, c, d, e] = &mut flags;
        let p = |x: &mut u8| x as *mut u8 as *mut fmi3Boolean;
        // SAFETY: live instance; six output slots that outlive the call
        // (Booleans as bytes).
        let s = fmi_call!(f; raw.inst, p(a), p(b), p(c), p(d), p(e), &mut next);
        self.check(&mut raw, "fmi3UpdateDiscreteStates", s)?;
        Ok(DiscreteStates3 {
            need_update: flags[0] != 0,
            terminate_simulation: flags[1] != 0,
            nominals_changed: flags[2] != 0,
            values_changed: flags[3] != 0,
            next_event_time: (flags[4] != 0).then_some(next),
        })
    }

    /// `fmi3CompletedIntegratorStep(noSetFMUStatePriorToCurrentPoint =
    /// true)`: (enterEventMode, terminateSimulation).
    pub fn completed_integrator_step(&mut self) -> Result<(bool, bool), Error> {
        let f = self
            .me_fns("fmi3CompletedIntegratorStep")?
            .completed_integrator_step;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3CompletedIntegratorStep", false)?;
        let (mut enter, mut terminate) = (0u8, 0u8);
        // SAFETY: live instance; two output slots (bytes).
        let s = fmi_call!(
            f;
            raw.inst,
            true,
            &mut enter as *mut u8 as *mut fmi3Boolean,
            &mut terminate as *mut u8 as *mut fmi3Boolean,
        );
        self.check(&mut raw, "fmi3CompletedIntegratorStep", s)?;
        Ok((enter != 0, terminate != 0))
    }

    /// `fmi3SetTime`.
    pub fn set_time(&mut self, time: f64) -> Result<(), Error> {
        let f = self.me_fns("fmi3SetTime")?.set_time;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3SetTime", false)?;
        // SAFETY: live instance, a plain value.
        let s = fmi_call!(f; raw.inst, time);
        self.check(&mut raw, "fmi3SetTime", s)
    }

    /// `fmi3SetContinuousStates`.
    pub fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), Error> {
        let f = self
            .me_fns("fmi3SetContinuousStates")?
            .set_continuous_states;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3SetContinuousStates", false)?;
        // SAFETY: live instance; `x` holds `len` values.
        let s = fmi_call!(f; raw.inst, x.as_ptr(), x.len());
        self.check(&mut raw, "fmi3SetContinuousStates", s)
    }

    fn get_array(
        &mut self,
        function: &'static str,
        f: fmi3GetFloat64ArrayTYPE,
        out: &mut [f64],
    ) -> Result<(), Error> {
        let mut raw = self.inner.lock();
        self.usable(&raw, function, true)?;
        // SAFETY: live instance; `out` has room for `len` values.
        let s = fmi_call!(f; raw.inst, out.as_mut_ptr(), out.len());
        self.check(&mut raw, function, s)
    }

    /// `fmi3GetContinuousStates`.
    pub fn get_continuous_states(&mut self, x: &mut [f64]) -> Result<(), Error> {
        let f = self
            .me_fns("fmi3GetContinuousStates")?
            .get_continuous_states;
        self.get_array("fmi3GetContinuousStates", f, x)
    }

    /// `fmi3GetContinuousStateDerivatives`.
    pub fn get_derivatives(&mut self, dx: &mut [f64]) -> Result<(), Error> {
        let f = self
            .me_fns("fmi3GetContinuousStateDerivatives")?
            .get_continuous_state_derivatives;
        self.get_array("fmi3GetContinuousStateDerivatives", f, dx)
    }

    /// `fmi3GetEventIndicators`.
    pub fn get_event_indicators(&mut self, z: &mut [f64]) -> Result<(), Error> {
        let f = self.me_fns("fmi3GetEventIndicators")?.get_event_indicators;
        self.get_array("fmi3GetEventIndicators", f, z)
    }

    /// `fmi3GetNominalsOfContinuousStates`.
    pub fn get_nominals_of_continuous_states(&mut self, n: &mut [f64]) -> Result<(), Error> {
        let f = self
            .me_fns("fmi3GetNominalsOfContinuousStates")?
            .get_nominals_of_continuous_states;
        self.get_array("fmi3GetNominalsOfContinuousStates", f, n)
    }

    fn count(&mut self, function: &'static str, f: fmi3GetCountTYPE) -> Result<usize, Error> {
        let mut raw = self.inner.lock();
        self.usable(&raw, function, true)?;
        let mut n = 0usize;
        // SAFETY: live instance; one output slot.
        let s = fmi_call!(f; raw.inst, &mut n);
        self.check(&mut raw, function, s)?;
        let limit = crate::limits::MAX_ARRAY_VALUES;
        if n > limit {
            return Err(Error::BadValue {
                name: function.into(),
                message: format!("{n} is more than the limit of {limit}"),
            });
        }
        Ok(n)
    }

    /// `fmi3GetNumberOfContinuousStates` (at most
    /// [`crate::limits::MAX_ARRAY_VALUES`]).
    pub fn number_of_continuous_states(&mut self) -> Result<usize, Error> {
        let f = self
            .me_fns("fmi3GetNumberOfContinuousStates")?
            .get_number_of_continuous_states;
        self.count("fmi3GetNumberOfContinuousStates", f)
    }

    /// `fmi3GetNumberOfEventIndicators` (at most
    /// [`crate::limits::MAX_ARRAY_VALUES`]).
    pub fn number_of_event_indicators(&mut self) -> Result<usize, Error> {
        let f = self
            .me_fns("fmi3GetNumberOfEventIndicators")?
            .get_number_of_event_indicators;
        self.count("fmi3GetNumberOfEventIndicators", f)
    }
}

/// The FMI 3.0 element name of a type (`Float64`, `Int32`, ...).
pub fn fmi3_type_name(ty: VarType) -> &'static str {
    match ty {
        VarType::Real => "Float64",
        VarType::Integer => "Int32",
        VarType::Boolean => "Boolean",
        VarType::String => "String",
        VarType::Enumeration => "Enumeration",
    }
}
