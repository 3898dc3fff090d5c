//! The Model Exchange entry points in-process: the interface and GUID
//! checks of `fmi2Instantiate`, the derivatives, and hostile arguments.

use std::ffi::{CString, c_int};
use std::ptr::{null, null_mut};

use super::*;
use crate::abi::fmi2Status::*;
use crate::abi::*;

/// dx/dt = -k x + u, u in [-1, 1].
struct Leak;

impl Plant for Leak {
    const ID: &'static str = "leak";
    const DESCRIPTION: &'static str = "dx/dt = -k x + u";
    const VARIABLES: &'static [Variable] = &[
        Variable::state("x", "1", 1.0, "state").with_nominal(3.0),
        Variable::input("u", "1", -1.0, 1.0, "input"),
        Variable::parameter("k", "1/s", 0.5, Variability::Tunable, "rate"),
    ];
    const DT: f64 = 0.1;
    const STOP_TIME: f64 = 1.0;
    const STEP_SIZE: f64 = 0.1;
    fn derivatives(x: &[f64], u: &[f64], p: &[f64], dx: &mut [f64]) {
        dx[0] = -p[0] * x[0] + u[0];
    }
}

const QUIET: fmi2CallbackFunctions = fmi2CallbackFunctions {
    logger: None,
    allocate_memory: None,
    free_memory: None,
    step_finished: None,
    component_environment: null_mut(),
};

fn guid_in(xml: &str) -> String {
    let at = xml.find("guid=\"").unwrap() + 6;
    xml[at..at + xml[at..].find('"').unwrap()].to_string()
}

fn instantiate(ty: fmi2Type, guid: &str) -> fmi2Component {
    let guid = CString::new(guid).unwrap();
    // SAFETY: valid strings and callbacks.
    unsafe {
        fmi2_instantiate::<PlantFmu<Leak>>(
            c"leak".as_ptr(),
            ty as c_int,
            guid.as_ptr(),
            null(),
            &QUIET,
            0,
            0,
        )
    }
}

fn running() -> fmi2Component {
    let c = instantiate(
        fmi2Type::fmi2ModelExchange,
        &guid_in(model_description_me::<Leak>(false)),
    );
    assert!(!c.is_null());
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(
            fmi2_setup_experiment::<PlantFmu<Leak>>(c, 0, 0.0, 0.0, 0, 0.0),
            fmi2OK
        );
        assert_eq!(fmi2_enter_initialization_mode::<PlantFmu<Leak>>(c), fmi2OK);
        assert_eq!(fmi2_exit_initialization_mode::<PlantFmu<Leak>>(c), fmi2OK);
    }
    c
}

#[test]
fn the_me_descriptions_declare_derivatives_and_their_own_guids() {
    let me = model_description_me::<Leak>(false);
    let both = model_description_me::<Leak>(true);
    assert!(me.contains("<ModelExchange modelIdentifier=\"leak\""));
    assert!(!me.contains("<CoSimulation"));
    assert!(both.contains("<ModelExchange") && both.contains("<CoSimulation"));
    assert!(me.contains("name=\"der(x)\""));
    assert!(me.contains("<Real derivative=\"1\"/>"));
    assert!(me.contains("<Derivatives>"));
    let cs = guid_in(&description::<Leak>().xml);
    let (g_me, g_both) = (guid_in(me), guid_in(both));
    assert!(cs != g_me && cs != g_both && g_me != g_both);
}

#[test]
fn instantiate_matches_the_interface_to_the_guid() {
    let cs = description::<Leak>().guid.clone();
    let me = guid_in(model_description_me::<Leak>(false));
    let both = guid_in(model_description_me::<Leak>(true));
    use fmi2Type::{fmi2CoSimulation as Cs, fmi2ModelExchange as Me};
    for (ty, guid, ok) in [
        (Me, &me, true),
        (Me, &both, true),
        (Me, &cs, false),
        (Cs, &cs, true),
        (Cs, &both, true),
        (Cs, &me, false),
    ] {
        let c = instantiate(ty, guid);
        assert_eq!(!c.is_null(), ok, "{ty:?} with {guid}");
        // SAFETY: null or a live instance, freed once.
        unsafe { fmi2_free_instance::<PlantFmu<Leak>>(c) };
    }
}

#[test]
fn derivatives_follow_the_plant_with_saturated_inputs() {
    let c = running();
    let (vr_u, vr_k) = (1u32, 3u32);
    // SAFETY: a live instance; every array has the length passed.
    unsafe {
        assert_eq!(fmi2_set_real::<PlantFmu<Leak>>(c, &vr_u, 1, &5.0), fmi2OK);
        assert_eq!(fmi2_set_real::<PlantFmu<Leak>>(c, &vr_k, 1, &2.0), fmi2OK);
        assert_eq!(fmi2_set_time::<Leak>(c, 0.25), fmi2OK);
        assert_eq!(fmi2_set_continuous_states::<Leak>(c, &0.5, 1), fmi2OK);
        let mut dx = f64::NAN;
        assert_eq!(fmi2_get_derivatives::<Leak>(c, &mut dx, 1), fmi2OK);
        assert_eq!(dx, -2.0 * 0.5 + 1.0, "u saturated to its max 1");
        // der(x) of the ME description reads the same, beside x.
        let nvars = description::<Leak>().variables.len() as u32;
        let (vrs, mut v) = ([nvars, 0], [f64::NAN; 2]);
        assert_eq!(
            fmi2_get_real::<PlantFmu<Leak>>(c, vrs.as_ptr(), 2, v.as_mut_ptr()),
            fmi2OK
        );
        assert_eq!(v, [dx, 0.5]);
        assert_eq!(
            fmi2_get_real::<PlantFmu<Leak>>(c, &(nvars + 1), 1, v.as_mut_ptr()),
            fmi2Error
        );
        let mut x = f64::NAN;
        assert_eq!(fmi2_get_continuous_states::<Leak>(c, &mut x, 1), fmi2OK);
        assert_eq!(x, 0.5);
        let mut n = f64::NAN;
        assert_eq!(
            fmi2_get_nominals_of_continuous_states::<Leak>(c, &mut n, 1),
            fmi2OK
        );
        assert_eq!(n, 3.0);
        let mut info = fmi2EventInfo {
            new_discrete_states_needed: 1,
            ..Default::default()
        };
        assert_eq!(fmi2_enter_event_mode::<Leak>(c), fmi2OK);
        assert_eq!(fmi2_new_discrete_states::<Leak>(c, &mut info), fmi2OK);
        assert_eq!(info.new_discrete_states_needed, 0);
        assert_eq!(info.next_event_time_defined, 0);
        assert_eq!(fmi2_enter_continuous_time_mode::<Leak>(c), fmi2OK);
        let (mut enter, mut term) = (1, 1);
        assert_eq!(
            fmi2_completed_integrator_step::<Leak>(c, 1, &mut enter, &mut term),
            fmi2OK
        );
        assert_eq!((enter, term), (0, 0));
        assert_eq!(fmi2_get_event_indicators::<Leak>(c, null_mut(), 0), fmi2OK);
        fmi2_free_instance::<PlantFmu<Leak>>(c);
    }
}

#[test]
fn hostile_arguments_are_errors_not_crashes() {
    let c = running();
    // SAFETY: null pointers and wrong lengths are what is tested; the
    // callee must reject them without dereferencing.
    unsafe {
        let mut v = [0.0f64; 4];
        assert_eq!(fmi2_set_continuous_states::<Leak>(c, null(), 1), fmi2Error);
        assert_eq!(
            fmi2_set_continuous_states::<Leak>(c, v.as_ptr(), 2),
            fmi2Error
        );
        assert_eq!(fmi2_get_derivatives::<Leak>(c, null_mut(), 1), fmi2Error);
        assert_eq!(
            fmi2_get_derivatives::<Leak>(c, v.as_mut_ptr(), 0),
            fmi2Error
        );
        assert_eq!(
            fmi2_get_continuous_states::<Leak>(c, v.as_mut_ptr(), 3),
            fmi2Error
        );
        assert_eq!(
            fmi2_get_nominals_of_continuous_states::<Leak>(c, null_mut(), 1),
            fmi2Error
        );
        assert_eq!(
            fmi2_get_event_indicators::<Leak>(c, v.as_mut_ptr(), 1),
            fmi2Error
        );
        assert_eq!(fmi2_new_discrete_states::<Leak>(c, null_mut()), fmi2Error);
        let mut b = 0;
        assert_eq!(
            fmi2_completed_integrator_step::<Leak>(c, 1, null_mut(), &mut b),
            fmi2Error
        );
        assert_eq!(fmi2_set_time::<Leak>(c, f64::NAN), fmi2Error);
        // Not an instance, or a freed one.
        assert_eq!(fmi2_set_time::<Leak>(null_mut(), 0.0), fmi2Error);
        let mut junk = 0u64;
        assert_eq!(
            fmi2_enter_event_mode::<Leak>((&mut junk as *mut u64).cast()),
            fmi2Error
        );
        // The instance still works after all that.
        assert_eq!(fmi2_get_derivatives::<Leak>(c, v.as_mut_ptr(), 1), fmi2OK);
        fmi2_free_instance::<PlantFmu<Leak>>(c);
        assert_eq!(fmi2_set_time::<Leak>(c, 0.0), fmi2Error);
    }
    // Before initialization, the continuous-time calls are refused.
    let c = instantiate(
        fmi2Type::fmi2ModelExchange,
        &guid_in(model_description_me::<Leak>(false)),
    );
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(fmi2_set_time::<Leak>(c, 0.0), fmi2Error);
        assert_eq!(fmi2_enter_event_mode::<Leak>(c), fmi2Error);
        fmi2_free_instance::<PlantFmu<Leak>>(c);
    }
}
