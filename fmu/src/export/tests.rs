//! The export layer without a shared library: the generic entry points
//! called in-process on small plants.

use std::ffi::{CString, c_int};
use std::ptr::{null, null_mut};

use super::instance::{self, Data, Mode, Snapshot};
use super::*;
use crate::abi::fmi2Status::*;
use crate::abi::*;

/// dx/dt = -k x + u, one input in [-1, 1], one tunable and one fixed parameter.
struct Toy;

impl Plant for Toy {
    const ID: &'static str = "toy";
    const DESCRIPTION: &'static str = "dx/dt = -k x + u <&>";
    const VARIABLES: &'static [Variable] = &[
        Variable::state("x", "m", 1.0, "state").with_nominal(2.0),
        Variable::input("u", "m/s", -1.0, 1.0, "input"),
        Variable::parameter("k", "1/s", 0.5, Variability::Tunable, "rate"),
        Variable::parameter("c", "1", 2.0, Variability::Fixed, "unused"),
    ];
    const DT: f64 = 0.1;
    const STOP_TIME: f64 = 1.0;
    const STEP_SIZE: f64 = 0.1;
    fn derivatives(x: &[f64], u: &[f64], p: &[f64], dx: &mut [f64]) {
        dx[0] = -p[0] * x[0] + u[0];
    }
}

/// Panics when its input exceeds 0.5.
struct Panicky;

impl Plant for Panicky {
    const ID: &'static str = "panicky";
    const DESCRIPTION: &'static str = "panics";
    const VARIABLES: &'static [Variable] = &[
        Variable::state("x", "1", 0.0, ""),
        Variable::input("u", "1", -1.0, 1.0, ""),
    ];
    const DT: f64 = 0.1;
    const STOP_TIME: f64 = 1.0;
    const STEP_SIZE: f64 = 0.1;
    fn derivatives(_x: &[f64], u: &[f64], _p: &[f64], dx: &mut [f64]) {
        assert!(u[0] <= 0.5, "input too large");
        dx[0] = u[0];
    }
}

/// A malformed table: an input before the state, no bounds, a name clash,
/// a causality a plant cannot declare.
struct Bad;

impl Plant for Bad {
    const ID: &'static str = "bad";
    const DESCRIPTION: &'static str = "bad";
    const VARIABLES: &'static [Variable] = &[
        Variable {
            min: None,
            ..Variable::input("u", "1", 0.0, 1.0, "")
        },
        Variable::state("x", "1", 0.0, ""),
        Variable::parameter("x_start", "1", 0.0, Variability::Fixed, ""),
        Variable {
            causality: crate::vocab::Causality::Local,
            ..Variable::parameter("aux", "1", 0.0, Variability::Fixed, "")
        },
    ];
    const DT: f64 = 0.1;
    const STOP_TIME: f64 = 1.0;
    const STEP_SIZE: f64 = 0.1;
    fn derivatives(_x: &[f64], _u: &[f64], _p: &[f64], dx: &mut [f64]) {
        dx[0] = 0.0;
    }
}

const QUIET: fmi2CallbackFunctions = fmi2CallbackFunctions {
    logger: None,
    allocate_memory: None,
    free_memory: None,
    step_finished: None,
    component_environment: null_mut(),
};

fn new<P: Plant>() -> fmi2Component {
    let guid = CString::new(description::<P>().guid.clone()).unwrap();
    // SAFETY: valid strings and callbacks.
    unsafe {
        fmi2_instantiate::<PlantFmu<P>>(
            c"i".as_ptr(),
            fmi2Type::fmi2CoSimulation as c_int,
            guid.as_ptr(),
            null(),
            &QUIET,
            0,
            0,
        )
    }
}

fn init<P: Plant>(c: fmi2Component) {
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(
            fmi2_setup_experiment::<PlantFmu<P>>(c, 0, 0.0, 0.0, 0, 0.0),
            fmi2OK
        );
        assert_eq!(fmi2_enter_initialization_mode::<PlantFmu<P>>(c), fmi2OK);
        assert_eq!(fmi2_exit_initialization_mode::<PlantFmu<P>>(c), fmi2OK);
    }
}

fn get<P: Plant>(c: fmi2Component, vr: u32) -> f64 {
    let mut v = f64::NAN;
    // SAFETY: one value reference, one value.
    let status = unsafe { fmi2_get_real::<PlantFmu<P>>(c, &vr, 1, &mut v) };
    assert_eq!(status, fmi2OK);
    v
}

fn set<P: Plant>(c: fmi2Component, vr: u32, v: f64) -> fmi2Status {
    // SAFETY: one value reference, one value.
    unsafe { fmi2_set_real::<PlantFmu<P>>(c, &vr, 1, &v) }
}

#[test]
fn the_variable_list_adds_starts_dt_and_method() {
    let d = description::<Toy>();
    assert!(d.problems.is_empty(), "{:?}", d.problems);
    let names: Vec<&str> = d.variables.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["x", "u", "x_start", "k", "c", "dt", "method"]);
    assert_eq!((d.nx, d.nu, d.np), (1, 1, 2));
    assert_eq!((d.vr_dt(), d.vr_method()), (5, 6));
    assert_eq!(d.variables[5].start, Some(0.1));
    assert!(d.variables[6].is_integer());
    let xml = model_description::<Toy>();
    assert!(xml.contains("description=\"dx/dt = -k x + u &lt;&amp;&gt;\""));
    assert!(xml.contains("<Unit name=\"m/s\"><BaseUnit m=\"1\" s=\"-1\"/></Unit>"));
    assert!(
        xml.contains("<Unknown index=\"1\" dependencies=\"3\" dependenciesKind=\"dependent\"/>")
    );
    assert!(xml.contains("<Integer min=\"0\" max=\"1\" start=\"0\"/>"));
    assert!(
        xml.contains("<Real unit=\"m\" nominal=\"2\"/>"),
        "x: nominal, no start"
    );
    assert!(
        xml.contains("<Real unit=\"m\" nominal=\"2\" start=\"1\"/>"),
        "x_start"
    );
    assert!(xml.contains("<Real unit=\"m/s\" min=\"-1\" max=\"1\" start=\"0\"/>"));
    assert!(xml.contains(&format!("guid=\"{}\"", d.guid)));
    // The GUID is the hash of the text with a placeholder in its place.
    assert_eq!(d.guid, guid_of(&xml.replace(&d.guid, "@GUID@")));
}

#[test]
fn a_malformed_table_is_reported_and_refuses_to_instantiate() {
    let d = description::<Bad>();
    let all = d.problems.join("\n");
    assert!(
        all.contains("`x` (output) comes after `u` (input)"),
        "{all}"
    );
    assert!(all.contains("input `u` needs min <= max"), "{all}");
    assert!(all.contains("`x_start` is used twice"), "{all}");
    assert!(all.contains("`aux` has causality local"), "{all}");
    assert!(new::<Bad>().is_null());
}

#[test]
fn lifecycle_values_and_variability_rules() {
    let c = new::<Toy>();
    assert!(!c.is_null());
    // SAFETY: a live instance; null arrays with length 0.
    unsafe {
        assert_eq!(set::<Toy>(c, 2, 3.0), fmi2OK, "x_start before init");
        assert_eq!(set::<Toy>(c, 0, 3.0), fmi2Error, "x is an output");
        assert_eq!(
            fmi2_setup_experiment::<PlantFmu<Toy>>(c, 0, 0.0, 2.0, 0, 0.0),
            fmi2OK
        );
        assert_eq!(fmi2_enter_initialization_mode::<PlantFmu<Toy>>(c), fmi2OK);
        assert_eq!(get::<Toy>(c, 0), 3.0, "the state follows its start");
        assert_eq!(set::<Toy>(c, 2, 4.0), fmi2OK);
        assert_eq!(get::<Toy>(c, 0), 4.0);
        assert_eq!(fmi2_set_integer::<PlantFmu<Toy>>(c, &6, 1, &1), fmi2OK);
        assert_eq!(fmi2_exit_initialization_mode::<PlantFmu<Toy>>(c), fmi2OK);
        assert_eq!(set::<Toy>(c, 2, 5.0), fmi2Error, "fixed after init");
        assert_eq!(set::<Toy>(c, 4, 5.0), fmi2Error, "fixed after init");
        assert_eq!(set::<Toy>(c, 3, 1.0), fmi2OK, "tunable");
        assert_eq!(set::<Toy>(c, 1, 0.5), fmi2OK);
        // One RK4 step of dx/dt = -x + 0.5 from 4 at t = 2.
        assert_eq!(fmi2_do_step::<PlantFmu<Toy>>(c, 2.0, 0.1, 0), fmi2OK);
        let mut x = [4.0];
        integrate::<Toy>(Method::Rk4, &mut x, &[0.5], &[1.0, 2.0], 0.1, 0.1).unwrap();
        assert_eq!(get::<Toy>(c, 0), x[0]);
        assert!((x[0] - (0.5 + 3.5 * (-0.1f64).exp())).abs() < 1e-6);
        let mut t = 0.0;
        assert_eq!(fmi2_get_real_status::<PlantFmu<Toy>>(c, 2, &mut t), fmi2OK);
        assert_eq!(t, 2.1);
        let mut m = 0;
        assert_eq!(fmi2_get_integer::<PlantFmu<Toy>>(c, &6, 1, &mut m), fmi2OK);
        assert_eq!(m, 1);
        assert_eq!(
            fmi2_get_boolean::<PlantFmu<Toy>>(c, null(), 0, null_mut()),
            fmi2OK
        );
        assert_eq!(fmi2_terminate::<PlantFmu<Toy>>(c), fmi2OK);
        assert_eq!(fmi2_do_step::<PlantFmu<Toy>>(c, 2.1, 0.1, 0), fmi2Error);
        assert_eq!(fmi2_reset::<PlantFmu<Toy>>(c), fmi2OK);
        init::<Toy>(c);
        assert_eq!(get::<Toy>(c, 0), 1.0, "reset restores the defaults");
        fmi2_free_instance::<PlantFmu<Toy>>(c);
        assert_eq!(fmi2_reset::<PlantFmu<Toy>>(c), fmi2Error, "freed");
    }
}

#[test]
fn a_component_of_another_plant_type_is_refused() {
    let c = new::<Toy>();
    // SAFETY: the type check is what is under test.
    unsafe {
        assert_eq!(
            fmi2_enter_initialization_mode::<PlantFmu<Panicky>>(c),
            fmi2Error
        );
        fmi2_free_instance::<PlantFmu<Panicky>>(c); // not freed: not a Panicky
        assert_eq!(fmi2_enter_initialization_mode::<PlantFmu<Toy>>(c), fmi2OK);
        fmi2_free_instance::<PlantFmu<Toy>>(c);
    }
}

#[test]
fn substeps_are_equal_and_cover_the_step() {
    let c = new::<Toy>();
    init::<Toy>(c);
    assert_eq!(set::<Toy>(c, 1, 1.0), fmi2OK);
    // SAFETY: a live instance.
    let status = unsafe { fmi2_do_step::<PlantFmu<Toy>>(c, 0.0, 0.25, 0) };
    assert_eq!(status, fmi2OK);
    let mut x = 1.0f64;
    for _ in 0..3 {
        x += 0.25 / 3.0 * (-0.5 * x + 1.0);
    }
    assert_eq!(get::<Toy>(c, 0), x);
    // SAFETY: a live instance.
    unsafe { fmi2_free_instance::<PlantFmu<Toy>>(c) };
}

#[test]
fn a_panicking_plant_becomes_an_error_not_an_abort() {
    let c = new::<Panicky>();
    init::<Panicky>(c);
    assert_eq!(set::<Panicky>(c, 1, 0.4), fmi2OK);
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(fmi2_do_step::<PlantFmu<Panicky>>(c, 0.0, 0.1, 0), fmi2OK);
        assert_eq!(set::<Panicky>(c, 1, 0.9), fmi2OK);
        assert_eq!(fmi2_do_step::<PlantFmu<Panicky>>(c, 0.1, 0.1, 0), fmi2Error);
        assert_eq!(
            fmi2_do_step::<PlantFmu<Panicky>>(c, 0.1, 0.1, 0),
            fmi2Error,
            "in error"
        );
        assert_eq!(fmi2_reset::<PlantFmu<Panicky>>(c), fmi2OK);
        fmi2_free_instance::<PlantFmu<Panicky>>(c);
    }
}

#[test]
fn fmu_states_are_owned_per_instance() {
    let a = new::<Toy>();
    let b = new::<Toy>();
    init::<Toy>(a);
    init::<Toy>(b);
    let mut s: fmi2FMUstate = null_mut();
    // SAFETY: live instances; foreign states are what is under test.
    unsafe {
        assert_eq!(fmi2_get_fmu_state::<PlantFmu<Toy>>(a, &mut s), fmi2OK);
        assert_eq!(fmi2_set_fmu_state::<PlantFmu<Toy>>(b, s), fmi2Error);
        let mut t = s;
        assert_eq!(
            fmi2_get_fmu_state::<PlantFmu<Toy>>(b, &mut t),
            fmi2Error,
            "not b's to overwrite"
        );
        assert_eq!(fmi2_set_fmu_state::<PlantFmu<Toy>>(a, s), fmi2OK);
        // Freeing the instance frees its states (checked by Miri/ASan runs,
        // here only that nothing crashes).
        fmi2_free_instance::<PlantFmu<Toy>>(a);
        fmi2_free_instance::<PlantFmu<Toy>>(b);
    }
}

#[test]
fn every_truncation_of_a_serialized_state_is_rejected() {
    let d = description::<Toy>();
    let mut data = Data::initial(d);
    data.time = 1.5;
    data.reals[0] = -2.25;
    let snap = Snapshot {
        mode: Mode::StepComplete,
        data,
    };
    let bytes = instance::serialize(d, &snap);
    assert_eq!(instance::deserialize(d, &bytes).unwrap(), snap);
    for n in 0..bytes.len() {
        let err = instance::deserialize(d, &bytes[..n]).unwrap_err();
        assert!(
            err.contains("truncated") || err.contains("magic"),
            "{n}: {err}"
        );
    }
    let other = instance::deserialize(description::<Panicky>(), &bytes).unwrap_err();
    assert!(other.contains("belongs to another model"), "{other}");
}

#[test]
fn restoring_a_state_does_not_rearm_the_saturation_warning() {
    let c = new::<Toy>();
    init::<Toy>(c);
    let mut s: fmi2FMUstate = null_mut();
    // SAFETY: a live instance and its own state.
    unsafe {
        // Saved before the warning was given.
        assert_eq!(fmi2_get_fmu_state::<PlantFmu<Toy>>(c, &mut s), fmi2OK);
        assert_eq!(set::<Toy>(c, 1, 2.0), fmi2OK);
        assert_eq!(
            fmi2_do_step::<PlantFmu<Toy>>(c, 0.0, 0.1, 0),
            fmi2Warning,
            "first saturation"
        );
        assert_eq!(
            fmi2_do_step::<PlantFmu<Toy>>(c, 0.1, 0.1, 0),
            fmi2OK,
            "said once"
        );
        assert_eq!(fmi2_set_fmu_state::<PlantFmu<Toy>>(c, s), fmi2OK);
        assert_eq!(get::<Toy>(c, 0), 1.0, "the state is restored");
        assert_eq!(set::<Toy>(c, 1, 2.0), fmi2OK);
        assert_eq!(
            fmi2_do_step::<PlantFmu<Toy>>(c, 0.0, 0.1, 0),
            fmi2OK,
            "not re-armed by a restore"
        );
        assert_eq!(fmi2_reset::<PlantFmu<Toy>>(c), fmi2OK);
        init::<Toy>(c);
        assert_eq!(set::<Toy>(c, 1, -5.0), fmi2OK);
        assert_eq!(
            fmi2_do_step::<PlantFmu<Toy>>(c, 0.0, 0.1, 0),
            fmi2OK,
            "nor by a reset"
        );
        fmi2_free_instance::<PlantFmu<Toy>>(c);
    }
    // Another instance warns on its own.
    let d = new::<Toy>();
    init::<Toy>(d);
    assert_eq!(set::<Toy>(d, 1, 2.0), fmi2OK);
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(fmi2_do_step::<PlantFmu<Toy>>(d, 0.0, 0.1, 0), fmi2Warning);
        fmi2_free_instance::<PlantFmu<Toy>>(d);
    }
}

#[test]
fn a_serialized_state_is_validated_like_set_real() {
    let d = description::<Toy>();
    for (vr, bad, why) in [
        (0, f64::NAN, "`x` cannot be set to NaN"),
        (3, f64::INFINITY, "`k` cannot be set to inf"),
        (d.vr_dt(), 0.0, "`dt` must be positive, not 0"),
        (d.vr_dt(), -1.0, "`dt` must be positive, not -1"),
    ] {
        let mut data = Data::initial(d);
        data.reals[vr] = bad;
        let bytes = instance::serialize(
            d,
            &Snapshot {
                mode: Mode::StepComplete,
                data,
            },
        );
        let err = instance::deserialize(d, &bytes).unwrap_err();
        assert!(
            err.contains("serialized FMU state is refused") && err.contains(why),
            "{err}"
        );
    }
}
