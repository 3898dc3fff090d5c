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
}

mod me;
mod state;
mod values;

pub use me::DiscreteStates3;
pub use values::fmi3_type_name;
