//! The five plant libraries called through their C symbols (libloading):
//! the state machine, pointer and value-reference checks, saturation,
//! numerical failure, two instances, FMU state save/restore/serialize.

use std::ffi::{CStr, c_int};
use std::ptr::{null, null_mut};

use fmu::abi::{fmi2Status::*, *};
use qimpc_integration::hostile::{assert_bad_pointers_rejected, rejected};
use qimpc_integration::raw::{Fmi2, Log};
use qimpc_integration::{PLANTS, plant_library};

fn ready(id: &str) -> (Fmi2, Box<Log>, fmi2Component) {
    let f = Fmi2::plant(id);
    let log = Log::new();
    let c = f.instantiate(id, &log);
    f.init(c);
    (f, log, c)
}

/// The state variables' names, from the description.
fn states(f: &Fmi2) -> Vec<String> {
    let md: fmi_schema::fmi2::Fmi2ModelDescription = fmi_schema::deserialize(&f.xml).unwrap();
    md.model_variables
        .variables
        .iter()
        .filter(|v| v.causality == fmi_schema::fmi2::Causality::Output)
        .map(|v| v.name.clone())
        .collect()
}

/// Inputs with their (min, max), from the description.
fn inputs(f: &Fmi2) -> Vec<(String, f64, f64)> {
    let mut out = Vec::new();
    for line in f.xml.lines() {
        if line.contains("causality=\"input\"") {
            let attr = |k: &str| fmu::pack::attribute(line, "ScalarVariable", k);
            let real = |k: &str| -> f64 {
                fmu::pack::attribute(line, "Real", k)
                    .and_then(|v| v.parse().ok())
                    .unwrap()
            };
            out.push((attr("name").unwrap(), real("min"), real("max")));
        }
    }
    out
}

#[test]
fn every_library_exports_all_34_entry_points() {
    for id in PLANTS {
        let missing = fmu::pack::missing_entry_points(&plant_library(id)).unwrap();
        assert!(missing.is_empty(), "{id} lacks {missing:?}");
        let f = Fmi2::plant(id);
        // SAFETY: static strings.
        unsafe {
            assert_eq!(CStr::from_ptr((f.get_types_platform)()), c"default");
            assert_eq!(CStr::from_ptr((f.get_version)()), c"2.0");
        }
    }
}

#[test]
fn instantiate_checks_type_guid_and_pointers() {
    let f = Fmi2::plant("room");
    let log = Log::new();
    let cs = fmi2Type::fmi2CoSimulation as c_int;
    assert!(f.try_instantiate("a", cs, "{wrong}", &log).is_null());
    assert!(
        log.last()
            .message
            .contains("GUID {wrong} does not match room")
    );
    // Model Exchange needs the GUID of a description that declares it.
    assert!(f.try_instantiate("a", 0, &f.guid, &log).is_null());
    assert!(
        log.last()
            .message
            .contains("for Model Exchange with the GUID of its Co-Simulation-only description")
    );
    assert!(f.try_instantiate("a", 7, &f.guid, &log).is_null());
    assert!(log.last().message.contains("fmuType = 7"));
    let callbacks = log.callbacks();
    let guid = std::ffi::CString::new(f.guid.clone()).unwrap();
    // SAFETY: null pointers are what is under test.
    unsafe {
        assert!((f.instantiate)(c"a".as_ptr(), cs, guid.as_ptr(), null(), null(), 0, 0).is_null());
        assert!((f.instantiate)(null(), cs, guid.as_ptr(), null(), &callbacks, 0, 0).is_null());
        assert!(log.last().message.contains("instanceName is null"));
        assert!((f.instantiate)(c"a".as_ptr(), cs, null(), null(), &callbacks, 0, 0).is_null());
        assert!(log.last().message.contains("fmuGUID is null"));
        // A null logger is tolerated (nothing can be logged).
        let mut quiet = callbacks;
        quiet.logger = None;
        let c = (f.instantiate)(c"q".as_ptr(), cs, guid.as_ptr(), null(), &quiet, 0, 0);
        assert!(!c.is_null());
        assert_eq!((f.get_real)(c, null(), 0, null_mut()), fmi2Error); // not initialized
        f.free(c);
    }
}

#[test]
fn calls_in_the_wrong_state_are_rejected_and_change_nothing() {
    let f = Fmi2::plant("tracking");
    let log = Log::new();
    let c = f.instantiate("t", &log);
    let x1 = f.vr("x1");
    let mut v = 0.0;
    // SAFETY: a live instance, valid arrays.
    unsafe {
        // Instantiated.
        rejected(
            (f.get_real)(c, &x1, 1, &mut v),
            &log,
            "fmi2GetReal: not allowed in instantiated",
        );
        rejected(
            f.step(c, 0.0, 1.0),
            &log,
            "fmi2DoStep: not allowed in instantiated",
        );
        rejected(
            (f.exit_initialization_mode)(c),
            &log,
            "not allowed in instantiated",
        );
        rejected(
            (f.terminate)(c),
            &log,
            "fmi2Terminate: not allowed in instantiated",
        );
        let mut s = fmi2OK;
        rejected(
            (f.get_status)(c, 0, &mut s),
            &log,
            "fmi2GetStatus: not allowed in instantiated",
        );
        assert_eq!((f.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!((f.enter_initialization_mode)(c), fmi2OK);
        // Initialization mode.
        rejected(
            (f.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0),
            &log,
            "not allowed in initialization mode",
        );
        rejected(
            (f.enter_initialization_mode)(c),
            &log,
            "not allowed in initialization mode",
        );
        rejected(
            f.step(c, 0.0, 1.0),
            &log,
            "not allowed in initialization mode",
        );
        rejected((f.terminate)(c), &log, "not allowed in initialization mode");
        assert_eq!((f.get_real)(c, &x1, 1, &mut v), fmi2OK);
        assert_eq!((f.exit_initialization_mode)(c), fmi2OK);
        // Step mode.
        rejected(
            (f.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0),
            &log,
            "not allowed in step mode",
        );
        rejected(
            (f.enter_initialization_mode)(c),
            &log,
            "not allowed in step mode",
        );
        rejected(
            (f.exit_initialization_mode)(c),
            &log,
            "not allowed in step mode",
        );
        rejected(
            f.set(c, "x1_start", 0.5),
            &log,
            "`x1_start` is a fixed parameter",
        );
        rejected(f.set(c, "dt", 0.5), &log, "`dt` is a fixed parameter");
        let method = f.vr("method");
        rejected(
            (f.set_integer)(c, &method, 1, &1),
            &log,
            "`method` is a fixed parameter",
        );
        assert_eq!(f.set(c, "alpha", 0.2), fmi2OK, "alpha is tunable");
        assert_eq!(f.set(c, "u1", 0.5), fmi2OK);
        assert_eq!(f.step(c, 0.0, 1.0), fmi2OK);
        assert_eq!(f.get(c, &["x1"]), vec![0.2 * 0.5]);
        assert_eq!((f.terminate)(c), fmi2OK);
        // Terminated: values readable, nothing else.
        assert_eq!(f.get(c, &["x1"]), vec![0.1]);
        rejected(f.step(c, 1.0, 1.0), &log, "not allowed in terminated");
        rejected(
            f.set(c, "u1", 0.1),
            &log,
            "fmi2SetReal: not allowed in terminated",
        );
        rejected((f.terminate)(c), &log, "not allowed in terminated");
        // Reset: back to instantiated with the defaults.
        assert_eq!((f.reset)(c), fmi2OK);
        rejected(
            (f.get_real)(c, &x1, 1, &mut v),
            &log,
            "not allowed in instantiated",
        );
        f.init(c);
        assert_eq!(f.get(c, &["x1", "u1", "alpha"]), vec![0.0, 0.0, 0.1]);
        f.free(c);
    }
    assert!(log.take().is_empty());
}

#[test]
fn null_and_foreign_pointers_are_rejected() {
    for id in PLANTS {
        assert_bad_pointers_rejected(&Fmi2::plant(id), id);
    }
}

#[test]
fn unknown_value_references_and_wrong_types_are_rejected() {
    let (f, log, c) = ready("vehicle");
    let n = f.vrs.len() as u32;
    let method = f.vr("method");
    let v_vr = f.vr("v");
    let mut v = [0.0; 2];
    let mut i = [0; 2];
    // SAFETY: valid arrays of the lengths passed.
    unsafe {
        rejected(
            (f.get_real)(c, &n, 1, v.as_mut_ptr()),
            &log,
            &format!("unknown value reference {n}"),
        );
        rejected(
            (f.set_real)(c, &9999, 1, v.as_ptr()),
            &log,
            "unknown value reference 9999",
        );
        rejected(
            (f.get_real)(c, &method, 1, v.as_mut_ptr()),
            &log,
            "`method`, an Integer variable",
        );
        rejected(
            (f.get_integer)(c, &v_vr, 1, i.as_mut_ptr()),
            &log,
            "`v`, an Real variable",
        );
        rejected(
            (f.get_boolean)(c, &0, 1, i.as_mut_ptr()),
            &log,
            "no Boolean variables",
        );
        rejected(
            (f.set_string)(c, &0, 1, &c"x".as_ptr()),
            &log,
            "no String variables",
        );
        // One bad reference among good ones: nothing is written.
        let before = f.get(c, &["F", "delta"]);
        let vrs = [f.vr("F"), 4242];
        rejected(
            (f.set_real)(c, vrs.as_ptr(), 2, [100.0, 1.0].as_ptr()),
            &log,
            "4242",
        );
        assert_eq!(f.get(c, &["F", "delta"]), before);
        // Outputs are not settable.
        rejected(f.set(c, "y", 0.0), &log, "`y` is an output");
        assert_eq!((f.get_integer)(c, &method, 1, i.as_mut_ptr()), fmi2OK);
        assert_eq!(i[0], 0);
    }
    f.free(c);
}

#[test]
fn nan_inputs_and_invalid_parameters_are_rejected() {
    let f = Fmi2::plant("pendulum");
    let log = Log::new();
    let c = f.instantiate("p", &log);
    let method = f.vr("method");
    // SAFETY: valid arrays.
    unsafe {
        rejected(f.set(c, "dt", 0.0), &log, "`dt` must be positive");
        rejected(
            f.set(c, "dt", f64::INFINITY),
            &log,
            "`dt` cannot be set to inf",
        );
        rejected(
            (f.set_integer)(c, &method, 1, &2),
            &log,
            "`method` must be 0 (explicit Euler) or 1 (RK4), not 2",
        );
        rejected(
            f.set(c, "theta_start", f64::NAN),
            &log,
            "`theta_start` cannot be set to NaN",
        );
    }
    f.init(c);
    assert_eq!(f.set(c, "tau", 1.5), fmi2OK);
    rejected(
        f.set(c, "tau", f64::NAN),
        &log,
        "`tau` cannot be set to NaN",
    );
    rejected(
        f.set(c, "tau", f64::NEG_INFINITY),
        &log,
        "`tau` cannot be set to -inf",
    );
    assert_eq!(
        f.get(c, &["tau"]),
        vec![1.5],
        "a rejected value is not stored"
    );
    assert_eq!(f.step(c, 0.0, 0.05), fmi2OK);
    f.free(c);
}

#[test]
fn out_of_bounds_inputs_are_saturated_with_one_warning_each() {
    for id in PLANTS {
        let (f, log, c) = ready(id);
        let (reference, _reference_log, r) = ready(id);
        let h = 0.05;
        for (k, t) in [0.0, h, 2.0 * h].into_iter().enumerate() {
            for (name, lo, hi) in inputs(&f) {
                let over = if k % 2 == 0 { hi + 1.0 } else { lo - 1.0 };
                assert_eq!(f.set(c, &name, over), fmi2OK);
                assert_eq!(
                    reference.set(r, &name, if k % 2 == 0 { hi } else { lo }),
                    fmi2OK
                );
            }
            let status = f.step(c, t, h);
            assert_eq!(reference.step(r, t, h), fmi2OK);
            let records = log.take();
            if k == 0 {
                assert_eq!(status, fmi2Warning, "{id}");
                assert_eq!(records.len(), inputs(&f).len(), "{id}: {records:?}");
                for (rec, (name, _, hi)) in records.iter().zip(inputs(&f)) {
                    assert_eq!(rec.status, fmi2Warning);
                    assert_eq!(rec.category, "logStatusWarning");
                    assert!(rec.message.contains(&format!("`{name}`")), "{rec:?}");
                    assert!(
                        rec.message.contains(&format!("saturated to {hi}")),
                        "{rec:?}"
                    );
                }
            } else {
                assert_eq!(status, fmi2OK, "{id}: warned once per input");
                assert!(records.is_empty(), "{id}: {records:?}");
            }
            let names = states(&f);
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            let (a, b) = (f.get(c, &names), reference.get(r, &names));
            assert_eq!(bits(&a), bits(&b), "{id}: saturated = at the bound");
        }
        f.free(c);
        reference.free(r);
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn a_non_finite_state_is_an_error_naming_it() {
    let f = Fmi2::plant("pendulum");
    let log = Log::new();
    let c = f.instantiate("p", &log);
    let mut good: fmi2FMUstate = null_mut();
    // SAFETY: a live instance, valid out-pointer.
    unsafe {
        assert_eq!((f.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!((f.enter_initialization_mode)(c), fmi2OK);
        assert_eq!((f.exit_initialization_mode)(c), fmi2OK);
        assert_eq!((f.get_fmu_state)(c, &mut good), fmi2OK);
        assert_eq!((f.reset)(c), fmi2OK);
        assert_eq!((f.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!((f.enter_initialization_mode)(c), fmi2OK);
        assert_eq!(f.set(c, "l", 0.0), fmi2OK); // g / l = inf
        assert_eq!((f.exit_initialization_mode)(c), fmi2OK);
    }
    let msg = rejected(f.step(c, 0.0, 0.05), &log, "state `omega` became");
    assert!(msg.starts_with("fmi2DoStep:"), "{msg}");
    // The instance is now in the error state: readable, no more steps.
    rejected(f.step(c, 0.0, 0.05), &log, "not allowed in error");
    rejected(f.set(c, "tau", 0.0), &log, "not allowed in error");
    let mut other: fmi2FMUstate = null_mut();
    // SAFETY: valid out-pointer.
    rejected(
        unsafe { (f.get_fmu_state)(c, &mut other) },
        &log,
        "not allowed in error",
    );
    assert_eq!(
        f.get(c, &["theta", "omega"]),
        vec![1.0, 0.0],
        "the values stay those of the last good communication point"
    );
    // FMI 2.0: a state saved before the error restarts the instance.
    // SAFETY: `good` belongs to `c`.
    assert_eq!(unsafe { (f.set_fmu_state)(c, good) }, fmi2OK);
    assert_eq!(f.get(c, &["l"]), vec![1.0]);
    assert_eq!(f.step(c, 0.0, 0.05), fmi2OK);
    assert!(f.get(c, &["omega"])[0].is_finite());
    // So does fmi2Reset, after another failure.
    assert_eq!(f.set(c, "b", 0.0), fmi2OK);
    assert_eq!(f.set(c, "tau", 1e308), fmi2OK); // saturated to 2 N.m: no failure
    assert_eq!(f.step(c, 0.05, 0.05), fmi2Warning);
    log.take();
    // SAFETY: a live instance.
    assert_eq!(unsafe { (f.reset)(c) }, fmi2OK);
    f.init(c);
    assert_eq!(f.get(c, &["theta", "omega", "l"]), vec![1.0, 0.0, 1.0]);
    f.free(c);
}

#[test]
fn restoring_a_state_restores_its_mode() {
    let (f, log, c) = ready("room");
    let mut stepping: fmi2FMUstate = null_mut();
    let mut before: fmi2FMUstate = null_mut();
    // SAFETY: a live instance, valid pointers; states belong to `c`.
    unsafe {
        assert_eq!(f.step(c, 0.0, 0.1), fmi2OK);
        assert_eq!((f.get_fmu_state)(c, &mut stepping), fmi2OK);
        assert_eq!((f.reset)(c), fmi2OK);
        assert_eq!((f.get_fmu_state)(c, &mut before), fmi2OK);
        // A state from step mode brings a reset instance back to stepping.
        assert_eq!((f.set_fmu_state)(c, stepping), fmi2OK);
        assert_eq!(f.step(c, 0.1, 0.1), fmi2OK);
        // One from before initialization takes it back there.
        assert_eq!((f.set_fmu_state)(c, before), fmi2OK);
        rejected(f.step(c, 0.0, 0.1), &log, "not allowed in instantiated");
        f.init(c);
        assert_eq!(f.get(c, &["T1"]), vec![18.0]);
    }
    f.free(c);
}

#[test]
fn do_step_checks_its_time_and_step_size() {
    let (f, log, c) = ready("tracking");
    rejected(
        f.step(c, 1.0, 1.0),
        &log,
        "currentCommunicationPoint 1 is not the FMU's time 0",
    );
    rejected(
        f.step(c, 0.0, 0.0),
        &log,
        "communicationStepSize must be positive, not 0",
    );
    rejected(f.step(c, 0.0, -1.0), &log, "must be positive");
    rejected(f.step(c, 0.0, f64::NAN), &log, "must be positive, not NaN");
    rejected(f.step(c, 0.0, 1e300), &log, "substeps");
    assert_eq!(f.step(c, 0.0, 1.0), fmi2OK);
    let mut t = 0.0;
    // SAFETY: valid output pointer.
    unsafe { assert_eq!((f.get_real_status)(c, 2, &mut t), fmi2OK) };
    assert_eq!(t, 1.0);
    f.free(c);
}

#[test]
fn unsupported_functions_return_error_with_a_log_line() {
    let (f, log, c) = ready("room");
    let mut st = fmi2OK;
    let mut s: fmi2String = null();
    let mut i = 0;
    // SAFETY: valid pointers where any are read.
    unsafe {
        let dd = (f.get_directional_derivative)(c, null(), 0, null(), 0, null(), null_mut());
        rejected(dd, &log, "fmi2GetDirectionalDerivative: not supported");
        let sd = (f.set_real_input_derivatives)(c, null(), 0, null(), null());
        rejected(sd, &log, "fmi2SetRealInputDerivatives: not supported");
        let od = (f.get_real_output_derivatives)(c, null(), 0, null(), null_mut());
        rejected(od, &log, "fmi2GetRealOutputDerivatives: not supported");
        rejected((f.cancel_step)(c), &log, "fmi2CancelStep: not supported");
        rejected((f.get_status)(c, 0, &mut st), &log, "no asynchronous step");
        rejected(
            (f.get_string_status)(c, 1, &mut s),
            &log,
            "no asynchronous step",
        );
        rejected(
            (f.get_integer_status)(c, 0, &mut i),
            &log,
            "not an Integer status",
        );
        rejected(
            (f.get_real_status)(c, 0, null_mut()),
            &log,
            "value is a null pointer",
        );
        let mut b = 1;
        assert_eq!((f.get_boolean_status)(c, 3, &mut b), fmi2OK);
        assert_eq!(b, FMI2_FALSE);
    }
    f.free(c);
}

#[test]
fn the_logger_gets_the_message_as_an_argument_not_a_format() {
    let (f, log, c) = ready("room");
    let evil = c"100%s%n%d";
    // SAFETY: one valid category string.
    let status = unsafe { (f.set_debug_logging)(c, 1, 1, &evil.as_ptr()) };
    rejected(status, &log, "unknown log category `100%s%n%d`");
    let ok = c"logStatusWarning";
    // SAFETY: one valid category string.
    let status = unsafe { (f.set_debug_logging)(c, 0, 1, &ok.as_ptr()) };
    assert_eq!(status, fmi2OK);
    // Warnings are now off: saturation says nothing but still saturates.
    assert_eq!(f.set(c, "P1", 50.0), fmi2OK);
    assert_eq!(f.step(c, 0.0, 0.1), fmi2Warning);
    assert!(log.take().is_empty());
    let rec_name = {
        f.step(c, 1.0, 0.1);
        log.last().instance
    };
    assert_eq!(rec_name, "room");
    f.free(c);
}

#[test]
fn two_instances_do_not_interfere() {
    let f = Fmi2::plant("room");
    let log_a = Log::new();
    let log_b = Log::new();
    let a = f.instantiate("a", &log_a);
    let b = f.instantiate("b", &log_b);
    f.init(a);
    f.init(b);
    let (solo, log_s, s) = ready("room");
    assert_eq!(f.set(a, "P1", 3.0), fmi2OK);
    assert_eq!(solo.set(s, "P1", 3.0), fmi2OK);
    assert_eq!(f.set(b, "P1", 50.0), fmi2OK); // saturates: logged on b only
    for k in 0..20 {
        let t = k as f64 * 0.1;
        assert_eq!(f.step(a, t, 0.1), fmi2OK);
        f.step(b, t, 0.1);
        assert_eq!(solo.step(s, t, 0.1), fmi2OK);
    }
    let names = ["T1", "T2", "T3"];
    assert_eq!(bits(&f.get(a, &names)), bits(&solo.get(s, &names)));
    assert_ne!(f.get(a, &names), f.get(b, &names));
    assert!(log_a.take().is_empty());
    assert_eq!(log_b.take().len(), 1);
    assert!(log_s.take().is_empty());
    f.free(a);
    assert_eq!(f.step(b, 2.0, 0.1), fmi2OK, "freeing a leaves b alone");
    f.free(b);
    solo.free(s);
}

/// Sets every input to a value inside its bounds that varies with `k`.
fn drive(f: &Fmi2, c: fmi2Component, k: usize) {
    for (j, (name, lo, hi)) in inputs(f).into_iter().enumerate() {
        let w = ((k * 7 + j * 3) % 11) as f64 / 10.0;
        assert_eq!(f.set(c, &name, lo + w * (hi - lo)), fmi2OK);
    }
}

#[test]
fn save_step_restore_step_gives_identical_bits() {
    for id in PLANTS {
        let (f, log, c) = ready(id);
        let h = 0.05;
        for k in 0..5 {
            drive(&f, c, k);
            assert_eq!(f.step(c, k as f64 * h, h), fmi2OK);
        }
        let mut saved: fmi2FMUstate = null_mut();
        // SAFETY: valid out-pointer.
        assert_eq!(unsafe { (f.get_fmu_state)(c, &mut saved) }, fmi2OK);
        assert!(!saved.is_null());
        let names = states(&f);
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let run = |f: &Fmi2| {
            let mut out = Vec::new();
            for k in 5..15 {
                drive(f, c, k);
                assert_eq!(f.step(c, k as f64 * h, h), fmi2OK);
                out.extend(bits(&f.get(c, &names)));
            }
            out
        };
        let first = run(&f);
        // SAFETY: `saved` came from this instance.
        assert_eq!(unsafe { (f.set_fmu_state)(c, saved) }, fmi2OK);
        let second = run(&f);
        assert_eq!(first, second, "{id}");
        // Overwrite in place, then free: the pointer is nulled and then refused.
        // SAFETY: valid pointers; the freed one is what is under test.
        unsafe {
            let before = saved;
            assert_eq!((f.get_fmu_state)(c, &mut saved), fmi2OK);
            assert_eq!(saved, before, "an existing state is overwritten in place");
            let stale = saved;
            assert_eq!((f.free_fmu_state)(c, &mut saved), fmi2OK);
            assert!(saved.is_null());
            rejected((f.set_fmu_state)(c, stale), &log, "or it was freed");
            assert_eq!(
                (f.free_fmu_state)(c, &mut saved),
                fmi2OK,
                "freeing null is a no-op"
            );
        }
        f.free(c);
    }
}

/// Serializes `state` of `c`.
fn serialize(f: &Fmi2, c: fmi2Component, state: fmi2FMUstate) -> Vec<u8> {
    let mut size = 0;
    // SAFETY: valid pointers and the size the FMU asked for.
    unsafe {
        assert_eq!((f.serialized_fmu_state_size)(c, state, &mut size), fmi2OK);
        let mut bytes = vec![0u8; size];
        let status = (f.serialize_fmu_state)(c, state, bytes.as_mut_ptr().cast(), size);
        assert_eq!(status, fmi2OK);
        bytes
    }
}

#[test]
fn serialize_round_trip_and_bad_buffers_are_rejected() {
    for id in PLANTS {
        let (f, log, c) = ready(id);
        let h = 0.05;
        for k in 0..3 {
            drive(&f, c, k);
            assert_eq!(f.step(c, k as f64 * h, h), fmi2OK);
        }
        let mut saved: fmi2FMUstate = null_mut();
        // SAFETY: valid out-pointer.
        assert_eq!(unsafe { (f.get_fmu_state)(c, &mut saved) }, fmi2OK);
        let bytes = serialize(&f, c, saved);
        let names = states(&f);
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let expect = {
            drive(&f, c, 3);
            assert_eq!(f.step(c, 3.0 * h, h), fmi2OK);
            bits(&f.get(c, &names))
        };
        // A fresh instance restored from the bytes continues identically.
        let log2 = Log::new();
        let c2 = f.instantiate("copy", &log2);
        f.init(c2);
        let mut restored: fmi2FMUstate = null_mut();
        // SAFETY: valid buffers.
        unsafe {
            let status =
                (f.de_serialize_fmu_state)(c2, bytes.as_ptr().cast(), bytes.len(), &mut restored);
            assert_eq!(status, fmi2OK, "{:?}", log2.take());
            assert_eq!((f.set_fmu_state)(c2, restored), fmi2OK);
        }
        drive(&f, c2, 3);
        assert_eq!(f.step(c2, 3.0 * h, h), fmi2OK);
        assert_eq!(bits(&f.get(c2, &names)), expect, "{id}");
        assert_eq!(serialize(&f, c2, restored), bytes, "{id}: stable bytes");
        // SAFETY: wrong sizes and corrupt buffers are what is under test.
        unsafe {
            let mut s: fmi2FMUstate = null_mut();
            let st = (f.de_serialize_fmu_state)(c, bytes.as_ptr().cast(), bytes.len() - 1, &mut s);
            rejected(st, &log, "truncated");
            assert!(s.is_null());
            let st = (f.de_serialize_fmu_state)(c, bytes.as_ptr().cast(), 5, &mut s);
            rejected(st, &log, "truncated");
            let mut long = bytes.clone();
            long.push(0);
            let st = (f.de_serialize_fmu_state)(c, long.as_ptr().cast(), long.len(), &mut s);
            rejected(st, &log, "1 trailing bytes");
            let mut bad = bytes.clone();
            bad[0] ^= 0xff;
            let st = (f.de_serialize_fmu_state)(c, bad.as_ptr().cast(), bad.len(), &mut s);
            rejected(st, &log, "bad magic number");
            let mut bad = bytes.clone();
            bad[8] = 9;
            let st = (f.de_serialize_fmu_state)(c, bad.as_ptr().cast(), bad.len(), &mut s);
            rejected(st, &log, "version 9");
            let mut buf = vec![0u8; bytes.len() + 3];
            let st = (f.serialize_fmu_state)(c, saved, buf.as_mut_ptr().cast(), buf.len());
            rejected(st, &log, "see fmi2SerializedFMUstateSize");
            // A state of another instance is not ours.
            rejected(
                (f.set_fmu_state)(c, restored),
                &log,
                "not one this instance created",
            );
        }
        // A state of another model is refused by its GUID.
        let other_id = if id == "room" { "vehicle" } else { "room" };
        let (o, olog, oc) = ready(other_id);
        let mut s: fmi2FMUstate = null_mut();
        // SAFETY: valid buffers.
        let st =
            unsafe { (o.de_serialize_fmu_state)(oc, bytes.as_ptr().cast(), bytes.len(), &mut s) };
        rejected(st, &olog, "belongs to another model");
        o.free(oc);
        f.free(c2);
        f.free(c);
    }
}

#[test]
fn the_description_reads_back_with_fmi_schema() {
    use fmi_schema::fmi2::{Causality, Fmi2ModelDescription};
    for id in PLANTS {
        let f = Fmi2::plant(id);
        let md: Fmi2ModelDescription = fmi_schema::deserialize(&f.xml).unwrap();
        assert_eq!(md.fmi_version, "2.0");
        assert_eq!(md.model_name, id);
        let cs = md.co_simulation.as_ref().expect("CoSimulation");
        assert_eq!(cs.model_identifier, id);
        assert_eq!(cs.can_get_and_set_fmu_state, Some(true));
        assert_eq!(cs.can_serialize_fmu_state, Some(true));
        assert_eq!(cs.can_handle_variable_communication_step_size, Some(true));
        let vars = &md.model_variables.variables;
        for (k, v) in vars.iter().enumerate() {
            assert_eq!(v.value_reference as usize, k, "{id}: {}", v.name);
        }
        let outputs: Vec<usize> = vars
            .iter()
            .enumerate()
            .filter(|(_, v)| v.causality == Causality::Output)
            .map(|(k, _)| k + 1)
            .collect();
        let listed: Vec<usize> = md
            .model_structure
            .outputs
            .unknowns
            .iter()
            .map(|u| u.index as usize)
            .collect();
        assert_eq!(
            listed, outputs,
            "{id}: Outputs are the 1-based output indices"
        );
        let initial: Vec<usize> = md
            .model_structure
            .initial_unknowns
            .unknowns
            .iter()
            .map(|u| u.index as usize)
            .collect();
        assert_eq!(initial, outputs, "{id}: InitialUnknowns");
        for u in &md.model_structure.initial_unknowns.unknowns {
            let state = &vars[u.index as usize - 1].name;
            let deps: Vec<&str> = u
                .dependencies
                .iter()
                .map(|&d| vars[d as usize - 1].name.as_str())
                .collect();
            assert_eq!(deps, vec![format!("{state}_start")], "{id}");
        }
        assert!(md.model_structure.derivatives.unknowns.is_empty());
        assert!(
            !f.xml.contains("<Derivatives"),
            "{id}: no empty Derivatives"
        );
    }
}
