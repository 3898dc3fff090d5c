//! One instance of a [`Slave`]: state machine, values, saved states,
//! logger. Works on Rust slices; `ffi` turns pointers into them.

use std::ffi::CString;

use crate::abi::{fmi2CallbackFunctions, fmi2Status};

use super::super::instance::{CATEGORIES, Mode, Reader, log_to};
use super::Slave;
use super::table::{Causality, SlaveTable, Variability};

/// The FMI logger of one instance, as a model sees it.
pub struct SlaveLog {
    callbacks: fmi2CallbackFunctions,
    name: CString,
    /// Which of `logStatusWarning`, `logStatusError` are on.
    pub(crate) categories: [bool; 2],
}

impl SlaveLog {
    /// Logs a warning (category `logStatusWarning`) if that category is on.
    pub fn warning(&self, message: &str) {
        if self.categories[0] {
            log_to(
                &self.callbacks,
                &self.name,
                fmi2Status::fmi2Warning,
                CATEGORIES[0],
                message,
            );
        }
    }

    /// Logs an error (category `logStatusError`) if that category is on.
    pub fn error(&self, message: &str) {
        if self.categories[1] {
            log_to(
                &self.callbacks,
                &self.name,
                fmi2Status::fmi2Error,
                CATEGORIES[1],
                message,
            );
        }
    }
}

/// What an FMU state saves.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SlaveSnapshot {
    pub mode: Mode,
    pub time: f64,
    pub values: Vec<f64>,
    pub internal: Vec<f64>,
}

/// One instance.
pub(crate) struct SlaveInstance<S: Slave> {
    pub slave: S,
    pub guid: String,
    pub log: SlaveLog,
    pub mode: Mode,
    pub time: f64,
    pub values: Vec<f64>,
    /// The outputs are stale: an input or parameter changed since they were
    /// computed.
    pub stale: bool,
    pub saved: Vec<*mut SlaveSnapshot>,
}

fn initial_values(t: &SlaveTable) -> Vec<f64> {
    t.variables.iter().map(|v| v.start.unwrap_or(0.0)).collect()
}

impl<S: Slave> SlaveInstance<S> {
    pub fn new(slave: S, guid: String, name: CString, callbacks: fmi2CallbackFunctions) -> Self {
        let values = initial_values(slave.table());
        Self {
            slave,
            guid,
            log: SlaveLog {
                callbacks,
                name,
                categories: [true; 2],
            },
            mode: Mode::Instantiated,
            time: 0.0,
            values,
            stale: true,
            saved: Vec::new(),
        }
    }

    fn variable(&self, vr: u32) -> Result<usize, String> {
        let n = self.slave.table().variables.len();
        if (vr as usize) < n {
            Ok(vr as usize)
        } else {
            Err(format!(
                "unknown value reference {vr} ({} has 0..={})",
                self.slave.table().model_name,
                n.saturating_sub(1)
            ))
        }
    }

    /// Recomputes stale outputs (in initialization mode and after).
    fn refresh(&mut self) -> Result<fmi2Status, String> {
        if !self.stale || self.mode == Mode::Instantiated {
            return Ok(fmi2Status::fmi2OK);
        }
        let status = self
            .slave
            .update_outputs(self.time, &mut self.values, &self.log)?;
        self.stale = false;
        Ok(status)
    }

    /// `fmi2GetReal`: outputs are computed first if stale.
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<fmi2Status, String> {
        let idx = vrs
            .iter()
            .map(|&vr| self.variable(vr))
            .collect::<Result<Vec<_>, _>>()?;
        let table = self.slave.table();
        let status = if idx
            .iter()
            .any(|&i| table.variables[i].causality == Causality::Output)
        {
            self.refresh()?
        } else {
            fmi2Status::fmi2OK
        };
        for (o, i) in out.iter_mut().zip(idx) {
            *o = self.values[i];
        }
        Ok(status)
    }

    /// `fmi2SetReal`: all values are checked before any is stored.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String> {
        let mut idx = Vec::with_capacity(vrs.len());
        for (&vr, &value) in vrs.iter().zip(values) {
            let i = self.variable(vr)?;
            let v = &self.slave.table().variables[i];
            let allowed = match (v.causality, v.variability) {
                (Causality::Input, _) | (Causality::Parameter, Variability::Tunable) => true,
                (Causality::Parameter, _) => self.mode != Mode::StepComplete,
                (Causality::Output, _) => {
                    return Err(format!("`{}` is an output: it cannot be set", v.name));
                }
                _ => false,
            };
            if !allowed {
                return Err(format!(
                    "`{}` is a fixed parameter: it can be set only before fmi2ExitInitializationMode",
                    v.name
                ));
            }
            if !value.is_finite() {
                return Err(format!("`{}` cannot be set to {value}", v.name));
            }
            idx.push(i);
        }
        for (i, &value) in idx.into_iter().zip(values) {
            if self.values[i].to_bits() != value.to_bits() {
                self.values[i] = value;
                self.stale = true;
            }
        }
        Ok(())
    }

    /// `fmi2ExitInitializationMode`: the outputs are computed.
    pub fn exit_initialization(&mut self) -> Result<fmi2Status, String> {
        self.stale = true;
        self.refresh()
    }

    /// `fmi2DoStep`.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<fmi2Status, String> {
        let now = self.time;
        if !t.is_finite() || (t - now).abs() > 1e-9 * now.abs().max(1.0) {
            return Err(format!(
                "currentCommunicationPoint {t} is not the FMU's time {now}"
            ));
        }
        if !(h.is_finite() && h > 0.0) {
            return Err(format!("communicationStepSize must be positive, not {h}"));
        }
        // The step starts from outputs consistent with the inputs.
        let first = self.refresh()?;
        let stepped = self.slave.do_step(t, h, &mut self.values, &self.log);
        let status = match stepped {
            Ok(s) => s,
            Err(e) => {
                self.mode = Mode::Error;
                return Err(e);
            }
        };
        self.time = t + h;
        if !self.slave.step_changes_outputs() {
            return Ok(worst(first, status));
        }
        // Recomputed when next read (or at the next step), from the inputs
        // the master sets by then.
        self.stale = true;
        Ok(worst(first, status))
    }

    pub fn reset(&mut self) {
        self.slave.reset();
        self.mode = Mode::Instantiated;
        self.time = 0.0;
        self.values = initial_values(self.slave.table());
        self.stale = true;
    }

    pub fn snapshot(&self) -> SlaveSnapshot {
        SlaveSnapshot {
            mode: self.mode,
            time: self.time,
            values: self.values.clone(),
            internal: self.slave.save_state(),
        }
    }

    pub fn restore(&mut self, s: &SlaveSnapshot) -> Result<(), String> {
        self.slave.restore_state(&s.internal)?;
        self.mode = s.mode;
        self.time = s.time;
        self.values.clone_from(&s.values);
        self.stale = true;
        Ok(())
    }

    pub fn owns(&self, state: *mut SlaveSnapshot) -> bool {
        !state.is_null() && self.saved.contains(&state)
    }

    /// Stores `snap` into `*slot`: in place if it is one of ours, else as a
    /// new state; a foreign non-null `*slot` is an error.
    pub fn store(
        &mut self,
        slot: &mut *mut SlaveSnapshot,
        snap: SlaveSnapshot,
    ) -> Result<(), String> {
        if slot.is_null() {
            let p = Box::into_raw(Box::new(snap));
            self.saved.push(p);
            *slot = p;
            Ok(())
        } else if self.owns(*slot) {
            // SAFETY: `*slot` is in `saved`: a live box from `Box::into_raw`.
            unsafe { **slot = snap };
            Ok(())
        } else {
            Err(FOREIGN.into())
        }
    }

    /// The saved state behind `state`, if it is one of ours.
    pub fn saved_state(&self, state: *mut SlaveSnapshot) -> Result<&SlaveSnapshot, String> {
        if self.owns(state) {
            // SAFETY: owned, so a live box (see `store`).
            Ok(unsafe { &*state })
        } else {
            Err(FOREIGN.into())
        }
    }

    pub fn free_state(&mut self, state: *mut SlaveSnapshot) -> Result<(), String> {
        let Some(pos) = self.saved.iter().position(|&p| p == state) else {
            return Err(FOREIGN.into());
        };
        let p = self.saved.swap_remove(pos);
        // SAFETY: from Box::into_raw in `store`, removed from `saved` first,
        // so dropped once.
        drop(unsafe { Box::from_raw(p) });
        Ok(())
    }
}

const FOREIGN: &str = "the FMU state pointer is not one this instance created (or it was freed)";

impl<S: Slave> Drop for SlaveInstance<S> {
    fn drop(&mut self) {
        for p in self.saved.drain(..) {
            // SAFETY: see `free_state`; each pointer is in `saved` once.
            drop(unsafe { Box::from_raw(p) });
        }
    }
}

/// The more severe of two statuses.
pub(crate) fn worst(a: fmi2Status, b: fmi2Status) -> fmi2Status {
    if (b as i32) > (a as i32) { b } else { a }
}

/// Serialized layout: `MAGIC`, version (u32), GUID (u32 length + bytes),
/// mode (u32), time (f64), values (u32 count + f64s), internal values (u32
/// count + f64s); little-endian.
const MAGIC: &[u8; 8] = b"QIMPCSLV";
const SERIAL_VERSION: u32 = 1;
/// At most this many internal values (64 MiB).
const MAX_INTERNAL: usize = 1 << 23;

fn mode_code(m: Mode) -> u32 {
    match m {
        Mode::Instantiated => 0,
        Mode::InitializationMode => 1,
        Mode::StepComplete => 2,
        Mode::Terminated => 3,
        Mode::Error => 4,
    }
}

pub(crate) fn serialize(guid: &str, s: &SlaveSnapshot) -> Vec<u8> {
    let mut b = Vec::with_capacity(64 + 8 * (s.values.len() + s.internal.len()));
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&SERIAL_VERSION.to_le_bytes());
    b.extend_from_slice(&(guid.len() as u32).to_le_bytes());
    b.extend_from_slice(guid.as_bytes());
    b.extend_from_slice(&mode_code(s.mode).to_le_bytes());
    b.extend_from_slice(&s.time.to_le_bytes());
    for list in [&s.values, &s.internal] {
        b.extend_from_slice(&(list.len() as u32).to_le_bytes());
        for v in list {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    b
}

pub(crate) fn deserialize(
    guid: &str,
    n_values: usize,
    bytes: &[u8],
) -> Result<SlaveSnapshot, String> {
    let mut r = Reader::new(bytes);
    if r.take(8, "the magic number")? != MAGIC {
        return Err("not a serialized qimpc FMU state (bad magic number)".into());
    }
    let version = r.u32("the version")?;
    if version != SERIAL_VERSION {
        return Err(format!(
            "serialized FMU state has version {version}; this FMU reads version {SERIAL_VERSION}"
        ));
    }
    let n = r.u32("the GUID length")? as usize;
    let theirs = r.take(n, "the GUID")?;
    if theirs != guid.as_bytes() {
        return Err(format!(
            "serialized FMU state belongs to another model (GUID {}, this is {guid})",
            String::from_utf8_lossy(theirs)
        ));
    }
    let mode = match r.u32("the mode")? {
        0 => Mode::Instantiated,
        1 => Mode::InitializationMode,
        2 => Mode::StepComplete,
        3 => Mode::Terminated,
        m => return Err(format!("serialized FMU state is corrupt (mode {m})")),
    };
    let time = r.f64("the time")?;
    if !time.is_finite() {
        return Err("serialized FMU state is corrupt (time)".into());
    }
    let mut lists = [Vec::new(), Vec::new()];
    for (k, list) in lists.iter_mut().enumerate() {
        let n = r.u32("a value count")? as usize;
        if k == 0 && n != n_values {
            return Err(format!(
                "serialized FMU state has {n} values, this model has {n_values}"
            ));
        }
        if n > MAX_INTERNAL {
            return Err(format!("serialized FMU state claims {n} internal values"));
        }
        for _ in 0..n {
            let x = r.f64("the values")?;
            if !x.is_finite() {
                return Err("serialized FMU state is refused: a non-finite value".into());
            }
            list.push(x);
        }
    }
    r.finish()?;
    let [values, internal] = lists;
    Ok(SlaveSnapshot {
        mode,
        time,
        values,
        internal,
    })
}
