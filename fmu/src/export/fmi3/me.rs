//! FMI 3.0 Model Exchange of a plant: the importer integrates
//! `Plant::derivatives`. The continuous states are the plant's states (the
//! outputs), in table order; there are no event indicators and no
//! discrete states, so event mode only passes through. Inputs are
//! saturated to their `[min, max]` in the derivatives as `fmi3DoStep`
//! saturates them.

use crate::abi::fmi2Status;
use crate::abi3::*;

use super::super::Plant;
use super::super::instance::{ANY, Instance, Mode, READABLE};
use super::with3;
use crate::export::ffi::{slice, slice_mut};

/// Where an initialized Model Exchange instance is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeMode {
    /// Event mode (after `fmi3ExitInitializationMode`, `fmi3EnterEventMode`).
    Event,
    /// Continuous-time mode (after `fmi3EnterContinuousTimeMode`).
    Continuous,
}

const OK: fmi2Status = fmi2Status::fmi2OK;

/// Runs `body` on a Model Exchange instance in one of `modes` (`None`:
/// any initialized or not).
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
unsafe fn with_me<P: Plant>(
    c: fmi3Instance,
    function: &'static str,
    allowed: &[Mode],
    modes: Option<&[MeMode]>,
    body: impl FnOnce(&mut Instance) -> Result<fmi2Status, String>,
) -> fmi3Status {
    // SAFETY: see `with3`.
    unsafe {
        with3::<P>(c, function, allowed, |inst| {
            let Some(m) = inst.me3 else {
                return Err("a Model Exchange call on a Co-Simulation instance".into());
            };
            if let Some(modes) = modes {
                if inst.mode != Mode::StepComplete || !modes.contains(&m) {
                    return Err(format!("not allowed in {m:?} mode"));
                }
            }
            body(inst)
        })
    }
}

/// `fmi3EnterEventMode`.
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
pub unsafe fn fmi3_enter_event_mode<P: Plant>(c: fmi3Instance) -> fmi3Status {
    // SAFETY: see `with_me`.
    unsafe {
        with_me::<P>(
            c,
            "fmi3EnterEventMode",
            &[Mode::StepComplete],
            Some(&[MeMode::Event, MeMode::Continuous]),
            |inst| {
                inst.me3 = Some(MeMode::Event);
                Ok(OK)
            },
        )
    }
}

/// `fmi3EnterContinuousTimeMode`.
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
pub unsafe fn fmi3_enter_continuous_time_mode<P: Plant>(c: fmi3Instance) -> fmi3Status {
    // SAFETY: see `with_me`.
    unsafe {
        with_me::<P>(
            c,
            "fmi3EnterContinuousTimeMode",
            &[Mode::StepComplete],
            Some(&[MeMode::Event]),
            |inst| {
                inst.me3 = Some(MeMode::Continuous);
                Ok(OK)
            },
        )
    }
}

/// `fmi3UpdateDiscreteStates`: nothing to update, no next event.
///
/// # Safety
/// The six output pointers null or valid.
pub unsafe fn fmi3_update_discrete_states<P: Plant>(
    c: fmi3Instance,
    need_update: *mut fmi3Boolean,
    terminate: *mut fmi3Boolean,
    nominals_changed: *mut fmi3Boolean,
    values_changed: *mut fmi3Boolean,
    next_defined: *mut fmi3Boolean,
    next: *mut fmi3Float64,
) -> fmi3Status {
    // SAFETY: see `with_me`; each pointer is checked for null.
    unsafe {
        with_me::<P>(
            c,
            "fmi3UpdateDiscreteStates",
            &[Mode::StepComplete],
            Some(&[MeMode::Event]),
            |_| {
                let flags = [
                    need_update,
                    terminate,
                    nominals_changed,
                    values_changed,
                    next_defined,
                ];
                if flags.iter().any(|p| p.is_null()) || next.is_null() {
                    return Err("an output argument is a null pointer".into());
                }
                for p in flags {
                    *p = false;
                }
                *next = 0.0;
                Ok(OK)
            },
        )
    }
}

/// `fmi3CompletedIntegratorStep`: never asks for event mode.
///
/// # Safety
/// The two output pointers null or valid.
pub unsafe fn fmi3_completed_integrator_step<P: Plant>(
    c: fmi3Instance,
    _no_set_fmu_state_prior: fmi3Boolean,
    enter_event_mode: *mut fmi3Boolean,
    terminate: *mut fmi3Boolean,
) -> fmi3Status {
    // SAFETY: see `with_me`; each pointer is checked for null.
    unsafe {
        with_me::<P>(
            c,
            "fmi3CompletedIntegratorStep",
            &[Mode::StepComplete],
            Some(&[MeMode::Continuous]),
            |_| {
                if enter_event_mode.is_null() || terminate.is_null() {
                    return Err("an output argument is a null pointer".into());
                }
                *enter_event_mode = false;
                *terminate = false;
                Ok(OK)
            },
        )
    }
}

/// `fmi3SetTime`.
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
pub unsafe fn fmi3_set_time<P: Plant>(c: fmi3Instance, time: fmi3Float64) -> fmi3Status {
    // SAFETY: see `with_me`.
    unsafe {
        with_me::<P>(c, "fmi3SetTime", ANY, None, |inst| {
            inst.set_time(time)?;
            Ok(OK)
        })
    }
}

/// `fmi3SetContinuousStates` (continuous-time mode).
///
/// # Safety
/// `x` valid for `n`.
pub unsafe fn fmi3_set_continuous_states<P: Plant>(
    c: fmi3Instance,
    x: *const fmi3Float64,
    n: usize,
) -> fmi3Status {
    // SAFETY: see `with_me`; the slice is checked.
    unsafe {
        with_me::<P>(
            c,
            "fmi3SetContinuousStates",
            &[Mode::StepComplete],
            Some(&[MeMode::Continuous]),
            |inst| {
                let d = inst.desc;
                if n != d.nx {
                    return Err(format!("{n} states given, the FMU has {}", d.nx));
                }
                let x = slice(x, n, "continuousStates")?;
                if let Some(i) = x.iter().position(|v| !v.is_finite()) {
                    return Err(format!(
                        "state `{}` = {} is not finite",
                        d.variables[d.vr_states() + i].name,
                        x[i]
                    ));
                }
                inst.data.reals[d.vr_states()..d.vr_states() + d.nx].copy_from_slice(x);
                Ok(OK)
            },
        )
    }
}

/// Which array `fmi3_get_array` fills.
#[derive(Clone, Copy)]
pub enum MeArray {
    /// `fmi3GetContinuousStates`.
    States,
    /// `fmi3GetContinuousStateDerivatives`.
    Derivatives,
    /// `fmi3GetNominalsOfContinuousStates`.
    Nominals,
    /// `fmi3GetEventIndicators` (none).
    EventIndicators,
}

/// The array getters of Model Exchange.
///
/// # Safety
/// `out` valid for `n`.
pub unsafe fn fmi3_get_array<P: Plant>(
    c: fmi3Instance,
    which: MeArray,
    out: *mut fmi3Float64,
    n: usize,
) -> fmi3Status {
    let function = match which {
        MeArray::States => "fmi3GetContinuousStates",
        MeArray::Derivatives => "fmi3GetContinuousStateDerivatives",
        MeArray::Nominals => "fmi3GetNominalsOfContinuousStates",
        MeArray::EventIndicators => "fmi3GetEventIndicators",
    };
    // SAFETY: see `with_me`; the slice is checked.
    unsafe {
        with_me::<P>(c, function, READABLE, None, |inst| {
            let d = inst.desc;
            let expected = match which {
                MeArray::EventIndicators => 0,
                _ => d.nx,
            };
            if n != expected {
                return Err(format!("{n} values asked for, the FMU has {expected}"));
            }
            let out = slice_mut(out, n, "values")?;
            match which {
                MeArray::States => {
                    out.copy_from_slice(&inst.data.reals[d.vr_states()..d.vr_states() + d.nx])
                }
                MeArray::Derivatives => inst.derivatives::<P>(out),
                MeArray::Nominals => {
                    for (o, v) in out.iter_mut().zip(&d.variables[d.vr_states()..]) {
                        *o = v.nominal.unwrap_or(1.0);
                    }
                }
                MeArray::EventIndicators => {}
            }
            Ok(OK)
        })
    }
}

/// `fmi3GetNumberOfContinuousStates` / `fmi3GetNumberOfEventIndicators`.
///
/// # Safety
/// `n` null or valid.
pub unsafe fn fmi3_get_number<P: Plant>(
    c: fmi3Instance,
    states: bool,
    n: *mut usize,
) -> fmi3Status {
    let function = if states {
        "fmi3GetNumberOfContinuousStates"
    } else {
        "fmi3GetNumberOfEventIndicators"
    };
    // SAFETY: see `with3`; the pointer is checked.
    unsafe {
        with3::<P>(c, function, ANY, |inst| {
            if n.is_null() {
                return Err("the output argument is a null pointer".into());
            }
            *n = if states { inst.desc.nx } else { 0 };
            Ok(OK)
        })
    }
}
