//! Hostile calls shared by the FMU tests: every `fmi2*` entry point with
//! a null, freed or foreign component, null arrays, absurd lengths. Run on
//! the plant libraries (`plant_fmi`) and on the controller library
//! (`ctrl_fmu_fmi`).

use std::ffi::{c_int, c_void};
use std::ptr::{null, null_mut};

use fmu::abi::{fmi2Status::*, *};

use crate::raw::{Fmi2, Log};

/// Asserts the status and that the last log line has `needle`; returns the line.
#[track_caller]
pub fn rejected(status: fmi2Status, log: &Log, needle: &str) -> String {
    assert_eq!(status, fmi2Error);
    let rec = log.last();
    assert_eq!(rec.status, fmi2Error);
    assert_eq!(rec.category, "logStatusError");
    assert!(
        rec.message.contains(needle),
        "log line {:?} should contain {needle:?}",
        rec.message
    );
    rec.message
}

/// Every entry point refuses a null, freed or foreign component without
/// touching it, and a live instance refuses null arrays and absurd
/// lengths naming them, then still steps. `id` names the FMU in messages.
pub fn assert_bad_pointers_rejected(f: &Fmi2, id: &str) {
    assert_bad_pointers_rejected_stepping(f, id, 0.05);
}

/// As [`assert_bad_pointers_rejected`], the last step of size `h` (an FMU
/// that steps only at its own communication step).
pub fn assert_bad_pointers_rejected_stepping(f: &Fmi2, id: &str, h: f64) {
    let log = Log::new();
    let c = f.instantiate(id, &log);
    f.init(c);
    let freed = f.instantiate("freed", &log);
    f.free(freed);
    let mut garbage = [0u64; 64];
    let foreign: fmi2Component = garbage.as_mut_ptr().cast::<c_void>();
    let mut v = [0.0f64; 4];
    let mut i = [0 as c_int; 4];
    let mut s: fmi2FMUstate = null_mut();
    let mut size = 0usize;
    let mut st = fmi2OK;
    let mut sp: fmi2String = null();
    let vr = [0u32];
    for bad in [null_mut(), freed, foreign] {
        // SAFETY: the FMU must detect every bad component before use.
        unsafe {
            assert_eq!((f.set_debug_logging)(bad, 1, 0, null()), fmi2Error);
            assert_eq!((f.setup_experiment)(bad, 0, 0.0, 0.0, 0, 0.0), fmi2Error);
            assert_eq!((f.enter_initialization_mode)(bad), fmi2Error);
            assert_eq!((f.exit_initialization_mode)(bad), fmi2Error);
            assert_eq!((f.terminate)(bad), fmi2Error);
            assert_eq!((f.reset)(bad), fmi2Error);
            assert_eq!((f.get_real)(bad, vr.as_ptr(), 1, v.as_mut_ptr()), fmi2Error);
            assert_eq!(
                (f.get_integer)(bad, vr.as_ptr(), 1, i.as_mut_ptr()),
                fmi2Error
            );
            assert_eq!(
                (f.get_boolean)(bad, vr.as_ptr(), 1, i.as_mut_ptr()),
                fmi2Error
            );
            assert_eq!((f.get_string)(bad, vr.as_ptr(), 1, &mut sp), fmi2Error);
            assert_eq!((f.set_real)(bad, vr.as_ptr(), 1, v.as_ptr()), fmi2Error);
            assert_eq!((f.set_integer)(bad, vr.as_ptr(), 1, i.as_ptr()), fmi2Error);
            assert_eq!((f.set_boolean)(bad, vr.as_ptr(), 1, i.as_ptr()), fmi2Error);
            assert_eq!((f.set_string)(bad, vr.as_ptr(), 1, &sp), fmi2Error);
            assert_eq!((f.get_fmu_state)(bad, &mut s), fmi2Error);
            assert_eq!((f.set_fmu_state)(bad, s), fmi2Error);
            assert_eq!((f.free_fmu_state)(bad, &mut s), fmi2Error);
            assert_eq!((f.serialized_fmu_state_size)(bad, s, &mut size), fmi2Error);
            assert_eq!((f.serialize_fmu_state)(bad, s, null_mut(), 0), fmi2Error);
            assert_eq!(
                (f.de_serialize_fmu_state)(bad, null(), 0, &mut s),
                fmi2Error
            );
            let dd = (f.get_directional_derivative)(bad, null(), 0, null(), 0, null(), null_mut());
            assert_eq!(dd, fmi2Error);
            assert_eq!(
                (f.set_real_input_derivatives)(bad, null(), 0, null(), null()),
                fmi2Error
            );
            assert_eq!(
                (f.get_real_output_derivatives)(bad, null(), 0, null(), null_mut()),
                fmi2Error
            );
            assert_eq!(f.step(bad, 0.0, 0.1), fmi2Error);
            assert_eq!((f.cancel_step)(bad), fmi2Error);
            assert_eq!((f.get_status)(bad, 0, &mut st), fmi2Error);
            assert_eq!((f.get_real_status)(bad, 2, v.as_mut_ptr()), fmi2Error);
            assert_eq!((f.get_integer_status)(bad, 0, i.as_mut_ptr()), fmi2Error);
            assert_eq!((f.get_boolean_status)(bad, 3, i.as_mut_ptr()), fmi2Error);
            assert_eq!((f.get_string_status)(bad, 1, &mut sp), fmi2Error);
            f.free(bad); // a no-op, not a crash
        }
    }
    assert_eq!(
        garbage, [0u64; 64],
        "{id}: the FMU wrote through a foreign pointer"
    );
    // Null arrays with a non-zero length, on a live instance.
    // SAFETY: null pointers are what is under test.
    unsafe {
        rejected(
            (f.get_real)(c, null(), 1, v.as_mut_ptr()),
            &log,
            "vr is a null pointer",
        );
        rejected(
            (f.get_real)(c, vr.as_ptr(), 1, null_mut()),
            &log,
            "value is a null pointer",
        );
        rejected(
            (f.set_real)(c, vr.as_ptr(), 1, null()),
            &log,
            "value is a null pointer",
        );
        rejected(
            (f.set_integer)(c, null(), 1, i.as_ptr()),
            &log,
            "vr is a null pointer",
        );
        rejected(
            (f.set_debug_logging)(c, 1, 2, null()),
            &log,
            "categories is a null pointer",
        );
        rejected(
            (f.get_fmu_state)(c, null_mut()),
            &log,
            "FMUstate is a null pointer",
        );
        rejected(
            (f.set_fmu_state)(c, null_mut()),
            &log,
            "not one this instance created",
        );
        rejected(
            (f.serialized_fmu_state_size)(c, null_mut(), &mut size),
            &log,
            "not one this instance",
        );
        rejected(
            (f.de_serialize_fmu_state)(c, null(), 10, &mut s),
            &log,
            "serializedState is a null",
        );
        // Length zero needs no array.
        assert_eq!((f.get_real)(c, null(), 0, null_mut()), fmi2OK);
        assert_eq!((f.set_real)(c, null(), 0, null()), fmi2OK);
        // An absurd length is refused before any access.
        rejected(
            (f.get_real)(c, vr.as_ptr(), usize::MAX, v.as_mut_ptr()),
            &log,
            "implausibly large",
        );
        // Still alive and well.
        assert_eq!(f.step(c, 0.0, h), fmi2OK);
        f.free(c);
    }
}
