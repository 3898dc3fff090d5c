//! `fmuCheck`-style conformance of an FMI 2.0 Co-Simulation library: every
//! capability flag its `modelDescription.xml` declares is exercised
//! through the C symbols and asserted to hold (a flag declared false is
//! asserted to be refused cleanly where a call exists for it).
//!
//! - `canHandleVariableCommunicationStepSize`: each step of the FMU's own
//!   size `h` taken as two sub-steps (0.4 h and 0.6 h) and then whole:
//!   every call OK, `fmi2LastSuccessfulTime` where the steps lead, the
//!   outputs finite;
//! - `canGetAndSetFMUstate`: get, steps, set, the same steps: the same bits;
//! - `canSerializeFMUstate`: serialized, deserialized into a second
//!   instance, the same steps: the same bits;
//! - `canBeInstantiatedOnlyOncePerProcess="false"`: two live instances
//!   stepped in turn each equal a run alone;
//! - `canNotUseMemoryManagementFunctions`: every instance here is made
//!   without the memory callbacks;
//! - `needsExecutionTool="false"`: the library runs on its own (above);
//! - `providesDirectionalDerivative="false"`, `canInterpolateInputs="false"`,
//!   `maxOutputDerivativeOrder="0"`: `fmi2GetDirectionalDerivative`,
//!   `fmi2SetRealInputDerivatives` and `fmi2GetRealOutputDerivatives`
//!   return fmi2Error naming the call.

use std::ptr::null_mut;

use fmu::abi::{fmi2Status::*, *};
use fmu::desc::ModelDescription;

use crate::raw::{Fmi2, Log};

/// What to drive an FMU with.
pub struct Probe<'a> {
    /// A name for messages.
    pub id: &'a str,
    /// The inputs set before each step.
    pub inputs: &'a [&'a str],
    /// The outputs read after each step.
    pub outputs: &'a [&'a str],
    /// The FMU's own step.
    pub h: f64,
    /// The inputs' values at step `k`.
    pub x: &'a dyn Fn(usize) -> Vec<f64>,
    /// Steps of each run.
    pub steps: usize,
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn time(f: &Fmi2, c: fmi2Component) -> f64 {
    let mut t = f64::NAN;
    // SAFETY: a live instance (fmi2LastSuccessfulTime).
    unsafe { assert_eq!((f.get_real_status)(c, 2, &mut t), fmi2OK) };
    t
}

/// `steps` steps of `h` from where `c` is, each with the inputs of step
/// `first + k` (the outputs after each, as bits).
fn run(f: &Fmi2, c: fmi2Component, p: &Probe, first: usize, steps: usize) -> Vec<Vec<u64>> {
    let mut out = Vec::new();
    for k in first..first + steps {
        for (name, v) in p.inputs.iter().zip((p.x)(k)) {
            assert_eq!(f.set(c, name, v), fmi2OK, "{}: set {name}", p.id);
        }
        let t = time(f, c);
        assert_eq!(
            f.step(c, t, p.h),
            fmi2OK,
            "{}: fmi2DoStep({t}, {})",
            p.id,
            p.h
        );
        out.push(bits(&f.get(c, p.outputs)));
    }
    out
}

/// Exercises every capability `f` declares (see the module docs); returns
/// the names of the flags checked.
pub fn assert_declared_capabilities(f: &Fmi2, p: &Probe) -> Vec<&'static str> {
    let md = ModelDescription::parse(&f.xml).expect("the description parses");
    let cs = &md.co_simulation;
    let log = Log::new();
    let fresh = |name: &str| {
        let c = f.instantiate(name, &log);
        f.init(c);
        c
    };
    let mut checked = vec!["canNotUseMemoryManagementFunctions", "needsExecutionTool"];
    assert!(
        cs.can_not_use_memory_management_functions,
        "{}: the host gives no memory callbacks",
        p.id
    );
    assert!(!cs.needs_execution_tool, "{}", p.id);

    // A run alone: the reference.
    let c = fresh("alone");
    let alone = run(f, c, p, 0, p.steps);
    f.free(c);

    if cs.can_handle_variable_communication_step_size {
        checked.push("canHandleVariableCommunicationStepSize");
        let c = fresh("variable");
        for k in 0..p.steps {
            for (name, v) in p.inputs.iter().zip((p.x)(k)) {
                assert_eq!(f.set(c, name, v), fmi2OK);
            }
            let t0 = time(f, c);
            let split: &[f64] = if k % 2 == 0 {
                &[0.4 * p.h, 0.6 * p.h]
            } else {
                &[p.h]
            };
            let mut t = t0;
            for &dt in split {
                let s = f.step(c, t, dt);
                assert_eq!(
                    s,
                    fmi2OK,
                    "{}: fmi2DoStep({t}, {dt}): {:?}",
                    p.id,
                    log.take()
                );
                t += dt;
                assert!(
                    (time(f, c) - t).abs() <= 1e-12 * t.abs().max(1.0),
                    "{}",
                    p.id
                );
                assert!(
                    f.get(c, p.outputs).iter().all(|v| v.is_finite()),
                    "{}",
                    p.id
                );
            }
        }
        f.free(c);
    }

    if cs.can_get_and_set_fmu_state {
        checked.push("canGetAndSetFMUstate");
        let c = fresh("state");
        let head = run(f, c, p, 0, 1);
        let mut state: fmi2FMUstate = null_mut();
        // SAFETY: a live instance and a state slot.
        unsafe { assert_eq!((f.get_fmu_state)(c, &mut state), fmi2OK) };
        let first = run(f, c, p, 1, p.steps - 1);
        // SAFETY: the state is this instance's.
        unsafe { assert_eq!((f.set_fmu_state)(c, state), fmi2OK) };
        let again = run(f, c, p, 1, p.steps - 1);
        assert_eq!(
            first, again,
            "{}: get state / steps / set state / steps",
            p.id
        );
        assert_eq!(
            [head, first.clone()].concat(),
            alone,
            "{}: a state saved changes nothing",
            p.id
        );
        if cs.can_serialize_fmu_state {
            checked.push("canSerializeFMUstate");
            let mut size = 0usize;
            let other = fresh("other");
            let mut copy: fmi2FMUstate = null_mut();
            // SAFETY: the states are these instances'; buffers of the sizes passed.
            unsafe {
                assert_eq!((f.serialized_fmu_state_size)(c, state, &mut size), fmi2OK);
                let mut blob = vec![0u8; size];
                assert_eq!(
                    (f.serialize_fmu_state)(c, state, blob.as_mut_ptr().cast(), size),
                    fmi2OK
                );
                assert_eq!(
                    (f.de_serialize_fmu_state)(other, blob.as_ptr().cast(), size, &mut copy),
                    fmi2OK
                );
                assert_eq!((f.set_fmu_state)(other, copy), fmi2OK);
                assert_eq!((f.free_fmu_state)(other, &mut copy), fmi2OK);
            }
            let moved = run(f, other, p, 1, p.steps - 1);
            assert_eq!(moved, first, "{}: serialized into another instance", p.id);
            f.free(other);
        }
        // SAFETY: the state is this instance's.
        unsafe { assert_eq!((f.free_fmu_state)(c, &mut state), fmi2OK) };
        f.free(c);
    }

    if !cs.can_be_instantiated_only_once_per_process {
        checked.push("canBeInstantiatedOnlyOncePerProcess");
        let (a, b) = (fresh("a"), fresh("b"));
        let (mut ra, mut rb) = (Vec::new(), Vec::new());
        for k in 0..p.steps {
            ra.extend(run(f, a, p, k, 1));
            rb.extend(run(f, b, p, k, 1));
        }
        assert_eq!(ra, alone, "{}: instance a beside b", p.id);
        assert_eq!(rb, alone, "{}: instance b beside a", p.id);
        f.free(a);
        f.free(b);
    }

    // Declared false: the calls are refused cleanly, naming themselves.
    let c = fresh("refused");
    let (vr_out, vr_in) = (f.vr(p.outputs[0]), f.vr(p.inputs[0]));
    let (one, mut v) = ([1.0f64], [0.0f64]);
    let order = [1 as fmi2Integer];
    if !md.co_simulation.provides_directional_derivative {
        checked.push("providesDirectionalDerivative");
        // SAFETY: arrays of the lengths passed.
        let s = unsafe {
            (f.get_directional_derivative)(c, &vr_out, 1, &vr_in, 1, one.as_ptr(), v.as_mut_ptr())
        };
        assert_eq!(s, fmi2Error, "{}: fmi2GetDirectionalDerivative", p.id);
    }
    if !cs.can_interpolate_inputs {
        checked.push("canInterpolateInputs");
        // SAFETY: arrays of the lengths passed.
        let s =
            unsafe { (f.set_real_input_derivatives)(c, &vr_in, 1, order.as_ptr(), one.as_ptr()) };
        assert_eq!(s, fmi2Error, "{}: fmi2SetRealInputDerivatives", p.id);
    }
    if cs.max_output_derivative_order == 0 {
        checked.push("maxOutputDerivativeOrder");
        // SAFETY: arrays of the lengths passed.
        let s = unsafe {
            (f.get_real_output_derivatives)(c, &vr_out, 1, order.as_ptr(), v.as_mut_ptr())
        };
        assert_eq!(s, fmi2Error, "{}: fmi2GetRealOutputDerivatives", p.id);
    }
    // Still usable after the refusals.
    assert_eq!(
        run(f, c, p, 0, 1)[0],
        alone[0],
        "{}: after the refused calls",
        p.id
    );
    f.free(c);
    checked
}
