//! One instance of a [`Slave`]: state machine, values, saved states,
//! logger. Works on Rust slices; `ffi` turns pointers into them.

use std::ffi::CString;

use crate::abi::{fmi2CallbackFunctions, fmi2Status};

use super::super::instance::{CATEGORIES, Mode, Reader, log_to, write_header};
use super::super::model::{Fmi2Instance, SavedStates};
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

/// What an FMU state of a slave saves.
#[derive(Debug, Clone, PartialEq)]
pub struct SlaveSnapshot {
    mode: Mode,
    time: f64,
    values: Vec<f64>,
    internal: Vec<f64>,
}

/// One instance of a [`Slave`].
pub struct SlaveInstance<S: Slave> {
    slave: S,
    guid: String,
    log: SlaveLog,
    mode: Mode,
    time: f64,
    values: Vec<f64>,
    /// The outputs are stale: an input or parameter changed since they were
    /// computed.
    stale: bool,
    saved: SavedStates<SlaveSnapshot>,
}

fn initial_values(t: &SlaveTable) -> Vec<f64> {
    t.variables.iter().map(|v| v.start.unwrap_or(0.0)).collect()
}

impl<S: Slave> SlaveInstance<S> {
    /// A new instance in [`Mode::Instantiated`] of the model `slave` whose
    /// description has GUID `guid`.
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
            saved: SavedStates::default(),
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
    pub(crate) fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<fmi2Status, String> {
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

    /// `fmi2DoStep`.
    pub(crate) fn do_step(&mut self, t: f64, h: f64) -> Result<fmi2Status, String> {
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
}

impl<S: Slave> Fmi2Instance for SlaveInstance<S> {
    type Snapshot = SlaveSnapshot;

    fn mode(&self) -> Mode {
        self.mode
    }

    fn set_mode(&mut self, mode: Mode) {
        self.mode = mode;
    }

    fn log_error(&self, message: &str) {
        self.log.error(message);
    }

    fn categories(&mut self) -> &mut [bool; 2] {
        &mut self.log.categories
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn set_start_time(&mut self, t: f64) {
        self.time = t;
    }

    /// `fmi2SetReal`: all values are checked before any is stored.
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String> {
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
    fn exit_initialization(&mut self) -> Result<fmi2Status, String> {
        self.stale = true;
        self.refresh()
    }

    fn reset(&mut self) {
        self.slave.reset();
        self.mode = Mode::Instantiated;
        self.time = 0.0;
        self.values = initial_values(self.slave.table());
        self.stale = true;
    }

    fn states(&self) -> &SavedStates<SlaveSnapshot> {
        &self.saved
    }

    fn states_mut(&mut self) -> &mut SavedStates<SlaveSnapshot> {
        &mut self.saved
    }

    fn snapshot(&self) -> SlaveSnapshot {
        SlaveSnapshot {
            mode: self.mode,
            time: self.time,
            values: self.values.clone(),
            internal: self.slave.save_state(),
        }
    }

    fn restore(&mut self, s: &SlaveSnapshot) -> Result<(), String> {
        self.slave.restore_state(&s.internal)?;
        self.mode = s.mode;
        self.time = s.time;
        self.values.clone_from(&s.values);
        self.stale = true;
        Ok(())
    }

    fn serialize(&self, state: &SlaveSnapshot) -> Vec<u8> {
        serialize(&self.guid, state)
    }

    fn deserialize(&self, bytes: &[u8]) -> Result<SlaveSnapshot, String> {
        deserialize(&self.guid, self.slave.table().variables.len(), bytes)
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

pub(crate) fn serialize(guid: &str, s: &SlaveSnapshot) -> Vec<u8> {
    let mut b = Vec::with_capacity(64 + 8 * (s.values.len() + s.internal.len()));
    write_header(&mut b, MAGIC, SERIAL_VERSION, guid);
    b.extend_from_slice(&s.mode.code().to_le_bytes());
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
    let mut r = Reader::open(bytes, (MAGIC, SERIAL_VERSION, guid), guid)?;
    let m = r.u32("the mode")?;
    let mode =
        Mode::from_code(m).ok_or_else(|| format!("serialized FMU state is corrupt (mode {m})"))?;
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
