//! Model Exchange from the same [`Plant`] tables: the ten `fmi2*` entry
//! points an ME FMU adds ([`export_fmu!`](crate::export_fmu) writes them
//! beside the CS ones, so one library serves both interfaces), and the
//! model description of the ME variant ([`model_description_me`]).
//!
//! The plant's ODE is the FMU's: the continuous states are the plant's
//! states (value references 0..nx), `fmi2GetDerivatives` evaluates
//! [`Plant::derivatives`] at the current states, inputs (saturated to their
//! `[min, max]`) and parameters. There are no event indicators and no time
//! events: the event iteration ends at once. The `dt` and `method`
//! parameters are the CS integrator's and play no part here.
//!
//! The ME description adds one `der(<state>)` variable per state (value
//! references after the plant's table) and `<Derivatives>` to the model
//! structure; its GUID is a hash of its own text, accepted by
//! `fmi2Instantiate` with `fmi2ModelExchange` (the CS GUID with
//! `fmi2CoSimulation`, or both for the description declaring both).

use std::any::TypeId;
use std::collections::BTreeMap;
use std::sync::Mutex;

use crate::abi::*;

use super::ffi::{slice, slice_mut, with};
use super::instance::{Mode, READABLE};
use super::model::PlantFmu;
use super::{Plant, description, guid_of};

use fmi2Status::fmi2OK as OK;

/// The two ME descriptions of a plant and their GUIDs.
struct MeDescriptions {
    /// `<ModelExchange>` only.
    me_only: (String, String),
    /// `<ModelExchange>` and `<CoSimulation>`.
    both: (String, String),
    /// `me_only.0`, NUL-terminated, for `qimpc_model_description_me`.
    me_only_c: std::ffi::CString,
}

fn descriptions<P: Plant>() -> &'static MeDescriptions {
    static CACHE: Mutex<BTreeMap<TypeId, &'static MeDescriptions>> = Mutex::new(BTreeMap::new());
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    cache.entry(TypeId::of::<P>()).or_insert_with(|| {
        let me_only = build::<P>(false);
        Box::leak(Box::new(MeDescriptions {
            me_only_c: std::ffi::CString::new(me_only.0.clone()).unwrap_or_default(),
            me_only,
            both: build::<P>(true),
        }))
    })
}

/// The `modelDescription.xml` of plant `P` as a Model Exchange FMU (and,
/// with `co_simulation_too`, declaring Co-Simulation as well).
pub fn model_description_me<P: Plant>(co_simulation_too: bool) -> &'static str {
    let d = descriptions::<P>();
    if co_simulation_too {
        &d.both.0
    } else {
        &d.me_only.0
    }
}

/// Pointer to the ME-only description, NUL-terminated, valid for the life
/// of the process (what `qimpc_model_description_me` returns).
pub fn model_description_me_ptr<P: Plant>() -> *const std::ffi::c_char {
    std::panic::catch_unwind(|| descriptions::<P>().me_only_c.as_ptr()).unwrap_or(std::ptr::null())
}

/// Whether `guid` is the GUID of one of `P`'s descriptions that declare
/// Model Exchange.
pub(crate) fn is_me_guid<P: Plant>(guid: &str) -> bool {
    let d = descriptions::<P>();
    guid == d.me_only.1 || guid == d.both.1
}

/// Whether `guid` is the GUID of the description declaring both interfaces.
pub(crate) fn is_both_guid<P: Plant>(guid: &str) -> bool {
    guid == descriptions::<P>().both.1
}

/// (text, guid) of an ME description, from the CS one.
fn build<P: Plant>(co_simulation_too: bool) -> (String, String) {
    let d = description::<P>();
    let cs = &d.xml;
    let id = P::ID;
    let me_element = format!(
        "  <ModelExchange modelIdentifier=\"{id}\" needsExecutionTool=\"false\" \
         completedIntegratorStepNotNeeded=\"true\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" \
         canNotUseMemoryManagementFunctions=\"true\" canGetAndSetFMUstate=\"true\" \
         canSerializeFMUstate=\"true\" providesDirectionalDerivative=\"false\"/>\n"
    );
    let mut out = String::with_capacity(cs.len() + 512);
    let nvars = d.variables.len();
    for line in cs.split_inclusive('\n') {
        let trimmed = line.trim_start();
        if trimmed.starts_with("<CoSimulation ") {
            out.push_str(&me_element);
            if co_simulation_too {
                out.push_str(line);
            }
        } else if trimmed.starts_with("</ModelVariables>") {
            for i in 0..d.nx {
                let state = &d.variables[d.vr_states() + i];
                out.push_str(&format!(
                    "    <!-- index {} -->\n    <ScalarVariable name=\"der({})\" valueReference=\"{}\" \
                     description=\"d/dt of {}\" causality=\"local\" variability=\"continuous\" \
                     initial=\"calculated\"><Real derivative=\"{}\"/></ScalarVariable>\n",
                    nvars + i + 1,
                    super::xml::esc(&state.name),
                    nvars + i,
                    super::xml::esc(&state.name),
                    d.vr_states() + i + 1
                ));
            }
            out.push_str(line);
        } else if trimmed.starts_with("</Outputs>") {
            out.push_str(line);
            out.push_str("    <Derivatives>\n");
            for i in 0..d.nx {
                out.push_str(&format!("      <Unknown index=\"{}\"/>\n", nvars + i + 1));
            }
            out.push_str("    </Derivatives>\n");
        } else if trimmed.starts_with("</InitialUnknowns>") {
            for i in 0..d.nx {
                out.push_str(&format!("      <Unknown index=\"{}\"/>\n", nvars + i + 1));
            }
            out.push_str(line);
        } else {
            out.push_str(line);
        }
    }
    let placeholder = "@GUID@";
    let text = out.replace(&d.guid, placeholder);
    let guid = guid_of(&text);
    (text.replace(placeholder, &guid), guid)
}

const RUNNING: &[Mode] = &[Mode::StepComplete];

/// `fmi2GetReal`; on a Model Exchange instance also the `der(<state>)`
/// variables of the ME description (value references `nvars..nvars + nx`),
/// read as the current derivatives.
pub(crate) fn get_real<P: Plant>(
    inst: &super::instance::Instance,
    vrs: &[u32],
    out: &mut [f64],
) -> Result<(), String> {
    let d = inst.desc;
    let nvars = d.variables.len();
    let is_der = |vr: u32| (nvars..nvars + d.nx).contains(&(vr as usize));
    if !inst.model_exchange || !vrs.iter().any(|&vr| is_der(vr)) {
        return inst.get_real(vrs, out);
    }
    let mut dx = vec![0.0; d.nx];
    derivatives_of::<P>(inst, &mut dx)?;
    for (&vr, o) in vrs.iter().zip(out.iter_mut()) {
        if is_der(vr) {
            *o = dx[vr as usize - nvars];
        } else {
            inst.get_real(&[vr], std::slice::from_mut(o))?;
        }
    }
    Ok(())
}

/// [`Plant::derivatives`] at the instance's states, saturated inputs and
/// parameters; a non-finite derivative is an error naming it.
fn derivatives_of<P: Plant>(
    inst: &super::instance::Instance,
    out: &mut [f64],
) -> Result<(), String> {
    let d = inst.desc;
    inst.derivatives::<P>(out);
    if let Some(i) = out.iter().position(|v| !v.is_finite()) {
        return Err(format!(
            "der({}) = {} is not finite",
            d.variables[d.vr_states() + i].name,
            out[i]
        ));
    }
    Ok(())
}

/// Checks an array length against the number of states.
fn states_len(n: usize, nx: usize, what: &str) -> Result<(), String> {
    if n != nx {
        return Err(format!("{what}: {n} values for {nx} continuous states"));
    }
    Ok(())
}

/// `fmi2EnterEventMode`.
///
/// # Safety
/// Pointers are null or valid for the lengths passed, as for every
/// entry point of [`crate::export`]; a foreign or freed component is
/// rejected with `fmi2Error`.
pub unsafe fn fmi2_enter_event_mode<P: Plant>(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe { with::<PlantFmu<P>>(c, "fmi2EnterEventMode", RUNNING, |_| Ok(OK)) }
}

/// `fmi2NewDiscreteStates`: nothing discrete; no further iteration, no time
/// event.
///
/// # Safety
/// Pointers are null or valid for the lengths passed, as for every
/// entry point of [`crate::export`]; a foreign or freed component is
/// rejected with `fmi2Error`.
pub unsafe fn fmi2_new_discrete_states<P: Plant>(
    c: fmi2Component,
    info: *mut fmi2EventInfo,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<PlantFmu<P>>(c, "fmi2NewDiscreteStates", RUNNING, |_| {
            let out = slice_mut(info, 1, "fmi2EventInfo")?;
            out[0] = fmi2EventInfo::default();
            Ok(OK)
        })
    }
}

/// `fmi2EnterContinuousTimeMode`.
///
/// # Safety
/// Pointers are null or valid for the lengths passed, as for every
/// entry point of [`crate::export`]; a foreign or freed component is
/// rejected with `fmi2Error`.
pub unsafe fn fmi2_enter_continuous_time_mode<P: Plant>(c: fmi2Component) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe { with::<PlantFmu<P>>(c, "fmi2EnterContinuousTimeMode", RUNNING, |_| Ok(OK)) }
}

/// `fmi2CompletedIntegratorStep`: never asks for event mode or to terminate.
///
/// # Safety
/// Pointers are null or valid for the lengths passed, as for every
/// entry point of [`crate::export`]; a foreign or freed component is
/// rejected with `fmi2Error`.
pub unsafe fn fmi2_completed_integrator_step<P: Plant>(
    c: fmi2Component,
    _no_set_fmu_state_prior: fmi2Boolean,
    enter_event_mode: *mut fmi2Boolean,
    terminate_simulation: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<PlantFmu<P>>(c, "fmi2CompletedIntegratorStep", RUNNING, |_| {
            slice_mut(enter_event_mode, 1, "enterEventMode")?[0] = FMI2_FALSE;
            slice_mut(terminate_simulation, 1, "terminateSimulation")?[0] = FMI2_FALSE;
            Ok(OK)
        })
    }
}

/// `fmi2SetTime`.
///
/// # Safety
/// Pointers are null or valid for the lengths passed, as for every
/// entry point of [`crate::export`]; a foreign or freed component is
/// rejected with `fmi2Error`.
pub unsafe fn fmi2_set_time<P: Plant>(c: fmi2Component, time: fmi2Real) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<PlantFmu<P>>(c, "fmi2SetTime", RUNNING, |inst| {
            inst.set_time(time)?;
            Ok(OK)
        })
    }
}

/// `fmi2SetContinuousStates`: the plant's states.
///
/// # Safety
/// Pointers are null or valid for the lengths passed, as for every
/// entry point of [`crate::export`]; a foreign or freed component is
/// rejected with `fmi2Error`.
pub unsafe fn fmi2_set_continuous_states<P: Plant>(
    c: fmi2Component,
    x: *const fmi2Real,
    nx: usize,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<PlantFmu<P>>(c, "fmi2SetContinuousStates", RUNNING, |inst| {
            let d = inst.desc;
            states_len(nx, d.nx, "fmi2SetContinuousStates")?;
            let x = slice(x, nx, "x")?;
            inst.data.reals[d.vr_states()..d.vr_states() + d.nx].copy_from_slice(x);
            Ok(OK)
        })
    }
}

/// `fmi2GetContinuousStates`.
///
/// # Safety
/// Pointers are null or valid for the lengths passed, as for every
/// entry point of [`crate::export`]; a foreign or freed component is
/// rejected with `fmi2Error`.
pub unsafe fn fmi2_get_continuous_states<P: Plant>(
    c: fmi2Component,
    x: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<PlantFmu<P>>(c, "fmi2GetContinuousStates", READABLE, |inst| {
            let d = inst.desc;
            states_len(nx, d.nx, "fmi2GetContinuousStates")?;
            let out = slice_mut(x, nx, "x")?;
            out.copy_from_slice(&inst.data.reals[d.vr_states()..d.vr_states() + d.nx]);
            Ok(OK)
        })
    }
}

/// `fmi2GetDerivatives`: [`Plant::derivatives`] at the current states,
/// inputs saturated to their bounds, and parameters.
///
/// # Safety
/// Pointers are null or valid for the lengths passed, as for every
/// entry point of [`crate::export`]; a foreign or freed component is
/// rejected with `fmi2Error`.
pub unsafe fn fmi2_get_derivatives<P: Plant>(
    c: fmi2Component,
    dx: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<PlantFmu<P>>(c, "fmi2GetDerivatives", READABLE, |inst| {
            let d = inst.desc;
            states_len(nx, d.nx, "fmi2GetDerivatives")?;
            let out = slice_mut(dx, nx, "derivatives")?;
            derivatives_of::<P>(inst, out)?;
            Ok(OK)
        })
    }
}

/// `fmi2GetEventIndicators`: the plants have none (`nz` must be 0).
///
/// # Safety
/// Pointers are null or valid for the lengths passed, as for every
/// entry point of [`crate::export`]; a foreign or freed component is
/// rejected with `fmi2Error`.
pub unsafe fn fmi2_get_event_indicators<P: Plant>(
    c: fmi2Component,
    _z: *mut fmi2Real,
    nz: usize,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<PlantFmu<P>>(c, "fmi2GetEventIndicators", READABLE, |_| {
            if nz != 0 {
                return Err(format!("{nz} event indicators asked for; there are 0"));
            }
            Ok(OK)
        })
    }
}

/// `fmi2GetNominalsOfContinuousStates`: each state's `nominal` (1 if none).
///
/// # Safety
/// Pointers are null or valid for the lengths passed, as for every
/// entry point of [`crate::export`]; a foreign or freed component is
/// rejected with `fmi2Error`.
pub unsafe fn fmi2_get_nominals_of_continuous_states<P: Plant>(
    c: fmi2Component,
    x_nominal: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    // SAFETY: see the module docs.
    unsafe {
        with::<PlantFmu<P>>(c, "fmi2GetNominalsOfContinuousStates", READABLE, |inst| {
            let d = inst.desc;
            states_len(nx, d.nx, "fmi2GetNominalsOfContinuousStates")?;
            let out = slice_mut(x_nominal, nx, "x_nominal")?;
            for (i, o) in out.iter_mut().enumerate() {
                *o = d.variables[d.vr_states() + i].nominal.unwrap_or(1.0);
            }
            Ok(OK)
        })
    }
}
