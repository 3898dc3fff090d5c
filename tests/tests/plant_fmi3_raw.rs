//! The exported `fmi3*` entry points called raw (libloading) on the room
//! plant's library, rightly and wrongly: every call validates its
//! arguments and the state machine, refuses with `fmi3Error` and a log line
//! that says why, and never crashes.
#![allow(clippy::not_unsafe_ptr_arg_deref)]

use std::ffi::{CStr, CString, c_void};
use std::sync::Mutex;

use fmu::abi3::*;
use qimpc_integration::{fmus3, plant_library};

struct Log(Mutex<Vec<String>>);

unsafe extern "C" fn record(
    env: fmi3InstanceEnvironment,
    status: fmi3Status,
    category: fmi3String,
    message: fmi3String,
) {
    // SAFETY: env is the test's Log; the strings are NUL-terminated.
    let (log, cat, msg) = unsafe {
        (
            &*(env as *const Log),
            CStr::from_ptr(category).to_string_lossy().into_owned(),
            CStr::from_ptr(message).to_string_lossy().into_owned(),
        )
    };
    log.0
        .lock()
        .unwrap()
        .push(format!("[{cat}] {}: {msg}", status.name()));
}

impl Log {
    fn new() -> Box<Self> {
        Box::new(Self(Mutex::new(vec![])))
    }
    fn env(&self) -> fmi3InstanceEnvironment {
        self as *const Log as *mut c_void
    }
    fn last(&self) -> String {
        self.0.lock().unwrap().last().cloned().unwrap_or_default()
    }
}

struct Lib {
    lib: libloading::Library,
    token: CString,
}

impl Lib {
    fn room() -> Self {
        // SAFETY: the plant library built by this workspace.
        let lib = unsafe { libloading::Library::new(plant_library("room")) }.unwrap();
        let md = fmu::desc::ModelDescription::read(&fmus3().join("room.fmu")).unwrap();
        Self {
            lib,
            token: CString::new(md.guid).unwrap(),
        }
    }
    fn f<T: Copy>(&self, name: &str) -> T {
        // SAFETY: the caller names the FMI 3.0 function of that type.
        unsafe { *self.lib.get::<T>(name.as_bytes()).unwrap() }
    }
    fn cs(&self, log: &Log, token: &CString, event_mode: bool) -> fmi3Instance {
        let f: fmi3InstantiateCoSimulationTYPE = self.f("fmi3InstantiateCoSimulation");
        // SAFETY: valid strings and a live logger environment.
        unsafe {
            f(
                c"room".as_ptr(),
                token.as_ptr(),
                c"/tmp/".as_ptr(),
                false,
                false,
                event_mode,
                false,
                std::ptr::null(),
                0,
                log.env(),
                Some(record),
                None,
            )
        }
    }
    fn me(&self, log: &Log) -> fmi3Instance {
        let f: fmi3InstantiateModelExchangeTYPE = self.f("fmi3InstantiateModelExchange");
        // SAFETY: valid strings and a live logger environment.
        unsafe {
            f(
                c"room-me".as_ptr(),
                self.token.as_ptr(),
                c"/tmp/".as_ptr(),
                false,
                false,
                log.env(),
                Some(record),
            )
        }
    }
    fn init(&self, c: fmi3Instance) {
        let enter: fmi3EnterInitializationModeTYPE = self.f("fmi3EnterInitializationMode");
        let exit: fmi3InstanceTYPE = self.f("fmi3ExitInitializationMode");
        // SAFETY: a live instance.
        unsafe {
            assert_eq!(enter(c, false, 0.0, 0.0, false, 0.0), fmi3Status::fmi3OK);
            assert_eq!(exit(c), fmi3Status::fmi3OK);
        }
    }
    fn free(&self, c: fmi3Instance) {
        let f: fmi3FreeInstanceTYPE = self.f("fmi3FreeInstance");
        // SAFETY: a live instance, freed once.
        unsafe { f(c) }
    }
}

const ERR: fmi3Status = fmi3Status::fmi3Error;
const OK: fmi3Status = fmi3Status::fmi3OK;

#[test]
fn instantiation_checks_token_name_and_options() {
    let lib = Lib::room();
    let log = Log::new();
    assert!(
        lib.cs(&log, &CString::new("{nope}").unwrap(), false)
            .is_null()
    );
    assert!(
        log.last()
            .contains("instantiationToken {nope} does not match"),
        "{}",
        log.last()
    );
    assert!(lib.cs(&log, &lib.token, true).is_null());
    assert!(log.last().contains("no event mode"), "{}", log.last());
    let f: fmi3InstantiateCoSimulationTYPE = lib.f("fmi3InstantiateCoSimulation");
    // SAFETY: a null name, everything else valid.
    let c = unsafe {
        f(
            std::ptr::null(),
            lib.token.as_ptr(),
            std::ptr::null(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            log.env(),
            Some(record),
            None,
        )
    };
    assert!(c.is_null());
    assert!(
        log.last().contains("instanceName is null"),
        "{}",
        log.last()
    );
    let version: fmi3GetVersionTYPE = lib.f("fmi3GetVersion");
    assert_eq!(
        // SAFETY: no arguments, a static NUL-terminated string.
        unsafe { CStr::from_ptr(version()) }.to_str().unwrap(),
        "3.0"
    );
}

#[test]
fn co_simulation_calls_validate_their_arguments() {
    let lib = Lib::room();
    let log = Log::new();
    let c = lib.cs(&log, &lib.token, false);
    assert!(!c.is_null(), "{}", log.last());
    let get: fmi3GetFloat64TYPE = lib.f("fmi3GetFloat64");
    let set: fmi3SetFloat64TYPE = lib.f("fmi3SetFloat64");
    let step: fmi3DoStepTYPE = lib.f("fmi3DoStep");
    let set_time: fmi3SetTimeTYPE = lib.f("fmi3SetTime");
    let get_f32: unsafe extern "C" fn(
        fmi3Instance,
        *const u32,
        usize,
        *mut f32,
        usize,
    ) -> fmi3Status = lib.f("fmi3GetFloat32");
    let md = fmu::desc::ModelDescription::read(&fmus3().join("room.fmu")).unwrap();
    let vr = |n: &str| md.variable(n).unwrap().value_reference;
    let (t_vr, time_vr, p_vr) = (vr("T1"), vr("time"), vr("P1"));
    let (mut ev, mut term, mut early, mut last) = (false, false, false, 0.0);
    let mut out = [0.0f64; 2];
    // SAFETY: every pointer below is valid or deliberately null/short with
    // a length the FMU must check; the instance is live until freed.
    unsafe {
        // Not initialized yet.
        assert_eq!(
            step(
                c, 0.0, 0.1, false, &mut ev, &mut term, &mut early, &mut last
            ),
            ERR
        );
        assert!(
            log.last()
                .contains("fmi3DoStep: not allowed in instantiated"),
            "{}",
            log.last()
        );
        lib.init(c);
        // nValues must equal nvr (scalars), pointers non-null.
        assert_eq!(get(c, [t_vr].as_ptr(), 1, out.as_mut_ptr(), 2), ERR);
        assert!(
            log.last().contains("nValues = 2 for 1 scalar variables"),
            "{}",
            log.last()
        );
        assert_eq!(get(c, std::ptr::null(), 1, out.as_mut_ptr(), 1), ERR);
        assert!(
            log.last().contains("vr is a null pointer"),
            "{}",
            log.last()
        );
        assert_eq!(get(c, [t_vr, time_vr].as_ptr(), 2, out.as_mut_ptr(), 2), OK);
        assert_eq!(out, [18.0, 0.0]);
        // time is read-only; an output cannot be set.
        assert_eq!(set(c, [time_vr].as_ptr(), 1, [1.0].as_ptr(), 1), ERR);
        assert!(log.last().contains("cannot be set"), "{}", log.last());
        assert_eq!(set(c, [t_vr].as_ptr(), 1, [1.0].as_ptr(), 1), ERR);
        assert_eq!(set(c, [p_vr].as_ptr(), 1, [6.0].as_ptr(), 1), OK);
        // Other types: none of them here.
        assert_eq!(get_f32(c, std::ptr::null(), 0, std::ptr::null_mut(), 0), OK);
        assert_eq!(get_f32(c, [t_vr].as_ptr(), 1, [0f32].as_mut_ptr(), 1), ERR);
        assert!(
            log.last().contains("no variable of this type"),
            "{}",
            log.last()
        );
        // Model Exchange calls on a Co-Simulation instance.
        assert_eq!(set_time(c, 1.0), ERR);
        assert!(
            log.last()
                .contains("Model Exchange call on a Co-Simulation instance"),
            "{}",
            log.last()
        );
        // Null outputs, then a proper step.
        assert_eq!(
            step(
                c,
                0.0,
                0.1,
                false,
                std::ptr::null_mut(),
                &mut term,
                &mut early,
                &mut last
            ),
            ERR
        );
        assert!(log.last().contains("null pointer"), "{}", log.last());
        assert_eq!(
            step(
                c, 0.0, 0.1, false, &mut ev, &mut term, &mut early, &mut last
            ),
            OK
        );
        assert_eq!((ev, term, early, last), (false, false, false, 0.1));
        assert_eq!(
            step(
                c, 0.5, 0.1, false, &mut ev, &mut term, &mut early, &mut last
            ),
            ERR
        );
        assert!(
            log.last().contains("is not the FMU's time"),
            "{}",
            log.last()
        );
        // A pointer that is no instance of this library.
        let mut junk = [0u8; 64];
        assert_eq!(
            get(
                junk.as_mut_ptr() as fmi3Instance,
                [t_vr].as_ptr(),
                1,
                out.as_mut_ptr(),
                1
            ),
            ERR
        );
        assert_eq!(
            get(
                std::ptr::null_mut(),
                [t_vr].as_ptr(),
                1,
                out.as_mut_ptr(),
                1
            ),
            ERR
        );
    }
    lib.free(c);
}

#[test]
fn model_exchange_gives_the_plant_derivatives() {
    let lib = Lib::room();
    let log = Log::new();
    let c = lib.me(&log);
    assert!(!c.is_null(), "{}", log.last());
    let n_states: fmi3GetCountTYPE = lib.f("fmi3GetNumberOfContinuousStates");
    let n_ind: fmi3GetCountTYPE = lib.f("fmi3GetNumberOfEventIndicators");
    let der: fmi3GetFloat64ArrayTYPE = lib.f("fmi3GetContinuousStateDerivatives");
    let states: fmi3GetFloat64ArrayTYPE = lib.f("fmi3GetContinuousStates");
    let set_states: fmi3SetContinuousStatesTYPE = lib.f("fmi3SetContinuousStates");
    let cont: fmi3InstanceTYPE = lib.f("fmi3EnterContinuousTimeMode");
    let update: fmi3UpdateDiscreteStatesTYPE = lib.f("fmi3UpdateDiscreteStates");
    let completed: fmi3CompletedIntegratorStepTYPE = lib.f("fmi3CompletedIntegratorStep");
    let step: fmi3DoStepTYPE = lib.f("fmi3DoStep");
    let set: fmi3SetFloat64TYPE = lib.f("fmi3SetFloat64");
    let get: fmi3GetFloat64TYPE = lib.f("fmi3GetFloat64");
    let md = fmu::desc::ModelDescription::read(&fmus3().join("room.fmu")).unwrap();
    assert!(md.has_model_exchange);
    let vr = |n: &str| md.variable(n).unwrap().value_reference;
    // SAFETY: valid pointers and lengths, or deliberately wrong lengths the
    // FMU must check; a live instance until freed.
    unsafe {
        let mut n = 0usize;
        assert_eq!(n_states(c, &mut n), OK);
        assert_eq!(n, 3);
        assert_eq!(n_ind(c, &mut n), OK);
        assert_eq!(n, 0);
        lib.init(c);
        let p = [vr("P1"), vr("P2"), vr("P3")];
        assert_eq!(set(c, p.as_ptr(), 3, [6.0, 6.0, 6.0].as_ptr(), 3), OK);
        let (mut a, mut b, mut d, mut e, mut f, mut next) = (true, true, true, true, true, 1.0);
        assert_eq!(
            update(c, &mut a, &mut b, &mut d, &mut e, &mut f, &mut next),
            OK
        );
        assert!(!(a || b || d || e || f));
        // States are set in continuous-time mode only.
        assert_eq!(set_states(c, [20.0; 3].as_ptr(), 3), ERR);
        assert!(
            log.last().contains("not allowed in Event mode"),
            "{}",
            log.last()
        );
        assert_eq!(cont(c), OK);
        assert_eq!(set_states(c, [20.0; 2].as_ptr(), 2), ERR);
        assert!(
            log.last().contains("2 states given, the FMU has 3"),
            "{}",
            log.last()
        );
        assert_eq!(set_states(c, [20.0, 21.0, 22.0].as_ptr(), 3), OK);
        let mut x = [0.0; 3];
        assert_eq!(states(c, x.as_mut_ptr(), 3), OK);
        assert_eq!(x, [20.0, 21.0, 22.0]);
        // plants.md room: C dT/dt = (T_out - T)/R + P + Q, R 0.5, C 1, T_out 15, Q 5 + 3.
        let mut dx = [0.0; 3];
        assert_eq!(der(c, dx.as_mut_ptr(), 3), OK);
        for (i, t) in [20.0, 21.0, 22.0].iter().enumerate() {
            assert!(
                (dx[i] - ((15.0 - t) / 0.5 + 6.0 + 8.0)).abs() < 1e-12,
                "{dx:?}"
            );
        }
        // der(T1) through fmi3GetFloat64 too.
        let mut one = [0.0];
        assert_eq!(get(c, [vr("der(T1)")].as_ptr(), 1, one.as_mut_ptr(), 1), OK);
        assert_eq!(one[0], dx[0]);
        let (mut enter, mut term) = (true, true);
        assert_eq!(completed(c, true, &mut enter, &mut term), OK);
        assert!(!enter && !term);
        let (mut ev, mut early, mut last) = (false, false, 0.0);
        assert_eq!(
            step(
                c, 0.0, 0.1, false, &mut ev, &mut term, &mut early, &mut last
            ),
            ERR
        );
        assert!(
            log.last()
                .contains("fmi3DoStep on a Model Exchange instance"),
            "{}",
            log.last()
        );
    }
    lib.free(c);
}
