//! One FMU instance: its state machine, values, saved states and logger.
//! Everything here works on Rust slices; `ffi` turns pointers into them.

use std::ffi::{CString, c_int};
use std::fmt;

use crate::abi::{fmi2CallbackFunctions, fmi2Status, fmi2Type};

use super::integrate::{self, Method};
use super::model::{Fmi2Instance, Fmi2Model, PlantFmu, SavedStates};
use super::table::{Causality, Description, Role, Variability};
use super::{Plant, description};

/// The FMI 2.0 Co-Simulation instance states this layer distinguishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// After `fmi2Instantiate` or `fmi2Reset`.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode,
    /// Ready for `fmi2DoStep` (FMI's `slaveInitialized`/`stepComplete`).
    StepComplete,
    /// After `fmi2Terminate`.
    Terminated,
    /// After a failed step: only getters, `fmi2Reset` and `fmi2FreeInstance`.
    Error,
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Instantiated => "instantiated",
            Self::InitializationMode => "initialization mode",
            Self::StepComplete => "step mode",
            Self::Terminated => "terminated",
            Self::Error => "error",
        })
    }
}

/// Modes in which values may be read.
pub(crate) const READABLE: &[Mode] = &[
    Mode::InitializationMode,
    Mode::StepComplete,
    Mode::Terminated,
    Mode::Error,
];
/// Modes in which values may be written (per variable, see `check_set`).
pub(crate) const WRITABLE: &[Mode] = &[
    Mode::Instantiated,
    Mode::InitializationMode,
    Mode::StepComplete,
];
/// Modes in which FMU states may be taken, restored and serialized.
pub(crate) const STATEFUL: &[Mode] = &[
    Mode::Instantiated,
    Mode::InitializationMode,
    Mode::StepComplete,
    Mode::Terminated,
];
/// Every mode.
pub(crate) const ANY: &[Mode] = &[
    Mode::Instantiated,
    Mode::InitializationMode,
    Mode::StepComplete,
    Mode::Terminated,
    Mode::Error,
];

/// The model data: exactly what an FMU state saves.
#[derive(Debug, Clone, PartialEq)]
pub struct Data {
    /// Current time.
    pub time: f64,
    /// Every Real variable by value reference (the Integer slot unused).
    pub reals: Vec<f64>,
    /// The `method` parameter.
    pub method: i32,
}

/// A saved FMU state: the model data and the mode it was taken in
/// (restoring it restores both, as FMI 2.0 allows even after `fmi2Error`).
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// The mode it was taken in.
    pub mode: Mode,
    /// The model data.
    pub data: Data,
}

impl Mode {
    /// The mode's number in a serialized FMU state.
    pub(crate) fn code(self) -> u32 {
        match self {
            Self::Instantiated => 0,
            Self::InitializationMode => 1,
            Self::StepComplete => 2,
            Self::Terminated => 3,
            Self::Error => 4,
        }
    }

    /// The modes a saved state can be in (never `Error`).
    pub(crate) fn from_code(code: u32) -> Option<Self> {
        Some(match code {
            0 => Self::Instantiated,
            1 => Self::InitializationMode,
            2 => Self::StepComplete,
            3 => Self::Terminated,
            _ => return None,
        })
    }
}

impl Data {
    /// Every value at its default, the states at their `_start` values.
    pub fn initial(desc: &Description) -> Self {
        let mut reals: Vec<f64> = desc
            .variables
            .iter()
            .map(|v| v.start.unwrap_or(0.0))
            .collect();
        for i in 0..desc.nx {
            reals[desc.vr_states() + i] = reals[desc.vr_starts() + i];
        }
        Self {
            time: 0.0,
            reals,
            method: 0,
        }
    }
}

/// Log categories, in the order of `LogCategories`.
pub(crate) const CATEGORIES: [&str; 2] = ["logStatusWarning", "logStatusError"];

/// One FMU instance of a plant (FMI 2.0 or 3.0).
pub struct Instance {
    /// The plant's variables and GUID.
    pub desc: &'static Description,
    /// The instance name.
    pub name: CString,
    /// The host's FMI 2.0 callbacks.
    pub callbacks: fmi2CallbackFunctions,
    /// Which of [`CATEGORIES`] go to the logger.
    pub categories: [bool; 2],
    /// The state machine.
    pub mode: Mode,
    /// What an FMU state saves.
    pub data: Data,
    /// FMU states handed out by `fmi2GetFMUstate`/`fmi2DeSerializeFMUstate`
    /// and not yet freed; owned by this instance.
    pub saved: SavedStates<Snapshot>,
    /// Instantiated as `fmi2ModelExchange` (its `der(<state>)` variables
    /// can be read).
    pub model_exchange: bool,
    /// Per input: its saturation warning was given. Kept per instance for
    /// its whole life, outside the saved state: neither `fmi2SetFMUstate`
    /// nor `fmi2Reset` re-arms it.
    warned: Vec<bool>,
    /// Work space of `fmi2DoStep`: inputs, states, 5 stages (no allocation
    /// per step).
    work: Vec<f64>,
    /// The FMI 3.0 logger, for an instance made by
    /// `fmi3InstantiateCoSimulation` (its `callbacks` have no logger).
    pub log3: Option<crate::export::fmi3::Log3>,
    /// For an instance made by `fmi3InstantiateModelExchange`: event or
    /// continuous-time mode once initialized.
    pub me3: Option<crate::export::fmi3::MeMode>,
}

/// Calls a host logger with `"%s"` and the message as its argument.
pub(crate) fn log_to(
    callbacks: &fmi2CallbackFunctions,
    instance: &CString,
    status: fmi2Status,
    category: &str,
    message: &str,
) {
    let Some(logger) = callbacks.logger else {
        return;
    };
    let category = CString::new(category).unwrap_or_default();
    let message = CString::new(message.replace('\0', " ")).unwrap_or_default();
    // SAFETY: the logger comes from the host's callback struct; every string
    // is NUL-terminated and outlives the call; the format "%s" consumes
    // exactly the one vararg passed.
    unsafe {
        logger(
            callbacks.component_environment,
            instance.as_ptr(),
            status,
            category.as_ptr(),
            c"%s".as_ptr(),
            message.as_ptr(),
        );
    }
}

/// [`log_to`], or the FMI 3.0 logger when the instance has one.
fn log_either(
    log3: &Option<crate::export::fmi3::Log3>,
    callbacks: &fmi2CallbackFunctions,
    instance: &CString,
    status: fmi2Status,
    category: &str,
    message: &str,
) {
    match log3 {
        Some(l) => l.log(status as i32, category, message),
        None => log_to(callbacks, instance, status, category, message),
    }
}

impl Instance {
    /// A new instance in [`Mode::Instantiated`].
    pub fn new(
        desc: &'static Description,
        name: CString,
        callbacks: fmi2CallbackFunctions,
    ) -> Self {
        Self {
            desc,
            name,
            callbacks,
            categories: [true; 2],
            mode: Mode::Instantiated,
            data: Data::initial(desc),
            saved: SavedStates::default(),
            model_exchange: false,
            warned: vec![false; desc.nu],
            work: vec![0.0; desc.nu + 6 * desc.nx],
            log3: None,
            me3: None,
        }
    }

    /// To the FMI 3.0 logger if there is one, else the FMI 2.0 one.
    fn log(&self, status: fmi2Status, category: &str, message: &str) {
        log_either(
            &self.log3,
            &self.callbacks,
            &self.name,
            status,
            category,
            message,
        );
    }

    /// Checks a value reference and returns its index.
    fn variable(&self, vr: u32, integer: bool) -> Result<usize, String> {
        let n = self.desc.variables.len();
        let i = vr as usize;
        let Some(v) = self.desc.variables.get(i) else {
            return Err(format!(
                "unknown value reference {vr} ({} has 0..={})",
                self.desc.id,
                n - 1
            ));
        };
        if v.is_integer() != integer {
            let ty = if v.is_integer() { "Integer" } else { "Real" };
            return Err(format!(
                "value reference {vr} is `{}`, an {ty} variable",
                v.name
            ));
        }
        Ok(i)
    }

    /// May variable `i` be set now? Also checks the value.
    fn check_set(&self, i: usize, value: f64) -> Result<(), String> {
        let v = &self.desc.variables[i];
        let allowed = match (v.causality, v.variability, self.mode) {
            (Causality::Output, _, _) => {
                return Err(format!(
                    "`{}` is an output (a state): set its start value `{}_start` instead",
                    v.name, v.name
                ));
            }
            (Causality::Input, _, _) => true,
            (Causality::Parameter, Variability::Tunable, _) => true,
            (Causality::Parameter, _, m) => m != Mode::StepComplete,
            // The table admits no other causality (`check_table`).
            _ => false,
        };
        if !allowed {
            return Err(format!(
                "`{}` is a fixed parameter: it can be set only before fmi2ExitInitializationMode",
                v.name
            ));
        }
        check_value(v, value)
    }

    /// Model Exchange's `SetTime` (FMI 2.0 and 3.0): a finite time.
    pub(crate) fn set_time(&mut self, time: f64) -> Result<(), String> {
        if !time.is_finite() {
            return Err(format!("time must be finite, not {time}"));
        }
        self.data.time = time;
        Ok(())
    }

    /// [`Plant::derivatives`] at the current states, inputs saturated to
    /// their bounds (as `fmi2DoStep` saturates them), and parameters.
    pub(crate) fn derivatives<P: Plant>(&self, dx: &mut [f64]) {
        let d = self.desc;
        let r = &self.data.reals;
        let u: Vec<f64> = (0..d.nu)
            .map(|i| {
                let v = &d.variables[d.vr_inputs() + i];
                r[d.vr_inputs() + i].clamp(
                    v.min.unwrap_or(f64::NEG_INFINITY),
                    v.max.unwrap_or(f64::INFINITY),
                )
            })
            .collect();
        let x = &r[d.vr_states()..d.vr_states() + d.nx];
        let p = &r[d.vr_params()..d.vr_params() + d.np];
        P::derivatives(x, &u, p, dx);
    }

    /// `fmi2GetReal`.
    pub fn get_real(&self, vrs: &[u32], out: &mut [f64]) -> Result<(), String> {
        let idx = vrs
            .iter()
            .map(|&vr| self.variable(vr, false))
            .collect::<Result<Vec<_>, _>>()?;
        for (o, i) in out.iter_mut().zip(idx) {
            *o = self.data.reals[i];
        }
        Ok(())
    }

    /// `fmi2DoStep`: integrates [t, t + h]. Returns `fmi2Warning` when an
    /// input was saturated for the first time. On a non-finite state the
    /// instance enters [`Mode::Error`] and keeps the values of time `t`.
    pub(crate) fn do_step<P: Plant>(&mut self, t: f64, h: f64) -> Result<fmi2Status, String> {
        let d = self.desc;
        let now = self.data.time;
        if !t.is_finite() || (t - now).abs() > 1e-9 * now.abs().max(1.0) {
            return Err(format!(
                "currentCommunicationPoint {t} is not the FMU's time {now}"
            ));
        }
        let dt = self.data.reals[d.vr_dt()];
        if !(h.is_finite() && h > 0.0) {
            return Err(format!("communicationStepSize must be positive, not {h}"));
        }
        if integrate::substeps(h, dt).is_none() {
            return Err(format!(
                "h / dt = {h} / {dt} needs more than {} substeps",
                integrate::MAX_SUBSTEPS
            ));
        }
        let method = Method::from_code(self.data.method)
            .ok_or_else(|| format!("invalid method {}", self.data.method))?;
        let mut status = fmi2Status::fmi2OK;
        let (u, rest) = self.work.split_at_mut(d.nu);
        let (x, scratch) = rest.split_at_mut(d.nx);
        u.copy_from_slice(&self.data.reals[d.vr_inputs()..d.vr_inputs() + d.nu]);
        for (i, ui) in u.iter_mut().enumerate() {
            let v = &d.variables[d.vr_inputs() + i];
            let lo = v.min.unwrap_or(f64::NEG_INFINITY);
            let hi = v.max.unwrap_or(f64::INFINITY);
            let clamped = ui.clamp(lo, hi);
            if clamped != *ui {
                if !self.warned[i] {
                    self.warned[i] = true;
                    if self.categories[0] {
                        log_either(
                            &self.log3,
                            &self.callbacks,
                            &self.name,
                            fmi2Status::fmi2Warning,
                            CATEGORIES[0],
                            &format!(
                                "fmi2DoStep: input `{}` = {} lies outside [{lo}, {hi}]: saturated to {clamped} \
                                 (said once per input)",
                                v.name, *ui
                            ),
                        );
                    }
                    status = fmi2Status::fmi2Warning;
                }
                *ui = clamped;
            }
        }
        x.copy_from_slice(&self.data.reals[d.vr_states()..d.vr_states() + d.nx]);
        let p = &self.data.reals[d.vr_params()..d.vr_params() + d.np];
        match integrate::integrate_in::<P>(method, x, u, p, h, dt, scratch) {
            Ok(()) => {
                self.data.reals[d.vr_states()..d.vr_states() + d.nx].copy_from_slice(x);
                self.data.time = t + h;
                Ok(status)
            }
            Err(bad) => {
                self.mode = Mode::Error;
                Err(format!(
                    "state `{}` became {} while integrating [{t}, {}]",
                    d.variables[d.vr_states() + bad].name,
                    x[bad],
                    t + h
                ))
            }
        }
    }
}

impl Fmi2Instance for Instance {
    type Snapshot = Snapshot;

    fn mode(&self) -> Mode {
        self.mode
    }

    fn set_mode(&mut self, mode: Mode) {
        self.mode = mode;
    }

    fn log_error(&self, message: &str) {
        if self.categories[1] {
            self.log(fmi2Status::fmi2Error, CATEGORIES[1], message);
        }
    }

    fn categories(&mut self) -> &mut [bool; 2] {
        &mut self.categories
    }

    fn time(&self) -> f64 {
        self.data.time
    }

    fn set_start_time(&mut self, t: f64) {
        self.data.time = t;
    }

    /// Back to `Instantiated` with every value at its default.
    fn reset(&mut self) {
        self.mode = Mode::Instantiated;
        self.data = Data::initial(self.desc);
    }

    /// `fmi2SetReal`: all values are checked before any is stored.
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String> {
        let mut idx = Vec::with_capacity(vrs.len());
        for (&vr, &value) in vrs.iter().zip(values) {
            let i = self.variable(vr, false)?;
            self.check_set(i, value)?;
            idx.push(i);
        }
        let before_init_end = matches!(self.mode, Mode::Instantiated | Mode::InitializationMode);
        for (i, &value) in idx.into_iter().zip(values) {
            self.data.reals[i] = value;
            if let Role::Start(s) = self.desc.variables[i].role {
                if before_init_end {
                    self.data.reals[self.desc.vr_states() + s] = value;
                }
            }
        }
        Ok(())
    }

    /// `fmi2GetInteger`: the `method` parameter.
    fn get_integer(&self, vrs: &[u32], out: &mut [i32]) -> Result<(), String> {
        for &vr in vrs {
            self.variable(vr, true)?;
        }
        out.fill(self.data.method);
        Ok(())
    }

    /// `fmi2SetInteger`: the `method` parameter, before initialization ends.
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), String> {
        for (&vr, &value) in vrs.iter().zip(values) {
            self.variable(vr, true)?;
            if self.mode == Mode::StepComplete {
                return Err(
                    "`method` is a fixed parameter: it can be set only before fmi2ExitInitializationMode"
                        .into(),
                );
            }
            if Method::from_code(value).is_none() {
                return Err(format!(
                    "`method` must be 0 (explicit Euler) or 1 (RK4), not {value}"
                ));
            }
        }
        if let Some(&last) = values.last() {
            self.data.method = last;
        }
        Ok(())
    }

    fn states(&self) -> &SavedStates<Snapshot> {
        &self.saved
    }

    fn states_mut(&mut self) -> &mut SavedStates<Snapshot> {
        &mut self.saved
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot {
            mode: self.mode,
            data: self.data.clone(),
        }
    }

    /// `clone_from` reuses the state's buffers.
    fn snapshot_into(&self, state: &mut Snapshot) {
        state.mode = self.mode;
        state.data.clone_from(&self.data);
    }

    fn restore(&mut self, state: &Snapshot) -> Result<(), String> {
        self.data.clone_from(&state.data);
        self.mode = state.mode;
        Ok(())
    }

    fn serialize(&self, state: &Snapshot) -> Vec<u8> {
        serialize(self.desc, state)
    }

    fn deserialize(&self, bytes: &[u8]) -> Result<Snapshot, String> {
        deserialize(self.desc, bytes)
    }
}

impl<P: Plant> Fmi2Model for PlantFmu<P> {
    type Instance = Instance;

    /// Checks the FMU type (Co-Simulation, or Model Exchange with the GUID
    /// of a description that declares it), the GUID and the table.
    fn instantiate(
        name: CString,
        fmu_type: c_int,
        guid: Option<&str>,
        _resource_location: Option<&str>,
        callbacks: fmi2CallbackFunctions,
    ) -> Result<Instance, String> {
        let desc = description::<P>();
        let model_exchange = fmu_type == fmi2Type::fmi2ModelExchange as c_int;
        if fmu_type != fmi2Type::fmi2CoSimulation as c_int && !model_exchange {
            return Err(format!(
                "fmuType = {fmu_type} is neither Model Exchange (0) nor Co-Simulation (1)"
            ));
        }
        match guid {
            // Model Exchange: the GUID of a description that declares it.
            Some(g) if model_exchange && super::me::is_me_guid::<P>(g) => {}
            Some(g) if model_exchange && g == desc.guid => {
                return Err(format!(
                    "{} was instantiated for Model Exchange with the GUID of its Co-Simulation-only description",
                    desc.id
                ));
            }
            Some(g) if !model_exchange && super::me::is_both_guid::<P>(g) => {}
            Some(g) if g == desc.guid && !model_exchange => {}
            Some(g) => {
                return Err(format!(
                    "GUID {g} does not match {} {} (a stale modelDescription.xml?)",
                    desc.id, desc.guid
                ));
            }
            None => return Err("fmuGUID is null".into()),
        }
        if !desc.problems.is_empty() {
            return Err(desc.problems.join("; "));
        }
        let mut inst = Instance::new(desc, name, callbacks);
        inst.model_exchange = model_exchange;
        Ok(inst)
    }

    /// Also the `der(<state>)` variables of the ME description.
    fn get_real(inst: &mut Instance, vrs: &[u32], out: &mut [f64]) -> Result<fmi2Status, String> {
        super::me::get_real::<P>(inst, vrs, out)?;
        Ok(fmi2Status::fmi2OK)
    }

    fn do_step(inst: &mut Instance, t: f64, h: f64) -> Result<fmi2Status, String> {
        inst.do_step::<P>(t, h)
    }
}
/// Serialized FMU state: `MAGIC`, version (u32), GUID (u32 length + bytes),
/// mode (u32), time (f64), method (i32), reals (u32 count + f64s);
/// little-endian throughout. (Version 1 also carried the saturation-warning
/// flags, which now live per instance outside the state.)
pub(crate) const MAGIC: &[u8; 8] = b"QIMPCFMU";
/// The version of the serialized layout.
pub(crate) const SERIAL_VERSION: u32 = 2;

pub(crate) fn serialize(desc: &Description, snap: &Snapshot) -> Vec<u8> {
    let data = &snap.data;
    let mut b = Vec::with_capacity(64 + 8 * data.reals.len());
    write_header(&mut b, MAGIC, SERIAL_VERSION, &desc.guid);
    b.extend_from_slice(&snap.mode.code().to_le_bytes());
    b.extend_from_slice(&data.time.to_le_bytes());
    b.extend_from_slice(&data.method.to_le_bytes());
    b.extend_from_slice(&(data.reals.len() as u32).to_le_bytes());
    for r in &data.reals {
        b.extend_from_slice(&r.to_le_bytes());
    }
    b
}

/// Writes the head of a serialized FMU state: `magic`, `version` (u32),
/// the GUID (u32 length + bytes); little-endian.
pub(crate) fn write_header(b: &mut Vec<u8>, magic: &[u8; 8], version: u32, guid: &str) {
    b.extend_from_slice(magic);
    b.extend_from_slice(&version.to_le_bytes());
    b.extend_from_slice(&(guid.len() as u32).to_le_bytes());
    b.extend_from_slice(guid.as_bytes());
}

/// Reads a serialized FMU state front to back; every read names what it
/// reads when the bytes run out (shared with the run-time-sized export).
pub(crate) struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// A reader of `bytes` past their [`write_header`] head, which must
    /// carry `magic`, `version` and `guid` (`this`: the model, as the
    /// error names it).
    pub(crate) fn open(
        bytes: &'a [u8],
        (magic, version, guid): (&[u8; 8], u32, &str),
        this: &str,
    ) -> Result<Self, String> {
        let mut r = Reader { bytes, at: 0 };
        if r.take(8, "the magic number")? != magic {
            return Err("not a serialized qimpc FMU state (bad magic number)".into());
        }
        let theirs = r.u32("the version")?;
        if theirs != version {
            return Err(format!(
                "serialized FMU state has version {theirs}; this FMU reads version {version}"
            ));
        }
        let n = r.u32("the GUID length")? as usize;
        let theirs = r.take(n, "the GUID")?;
        if theirs != guid.as_bytes() {
            return Err(format!(
                "serialized FMU state belongs to another model (GUID {}, this is {this})",
                String::from_utf8_lossy(theirs)
            ));
        }
        Ok(r)
    }
    pub(crate) fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(format!(
                "serialized FMU state is truncated: {} bytes, {what} needs {n} more from byte {}",
                self.bytes.len(),
                self.at
            ));
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    pub(crate) fn u32(&mut self, what: &str) -> Result<u32, String> {
        let s = self.take(4, what)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    /// Refuses bytes left over after the last read.
    pub(crate) fn finish(&self) -> Result<(), String> {
        match self.bytes.len() - self.at {
            0 => Ok(()),
            n => Err(format!("serialized FMU state has {n} trailing bytes")),
        }
    }
    pub(crate) fn f64(&mut self, what: &str) -> Result<f64, String> {
        let s = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(f64::from_le_bytes(a))
    }
}

/// The values a variable may hold, whoever sets them (`fmi2SetReal`,
/// `fmi2DeSerializeFMUstate`): finite, and `dt` positive.
fn check_value(v: &super::table::ModelVariable, value: f64) -> Result<(), String> {
    if !value.is_finite() {
        return Err(format!("`{}` cannot be set to {value}", v.name));
    }
    match v.role {
        Role::Dt if value <= 0.0 => Err(format!("`dt` must be positive, not {value}")),
        _ => Ok(()),
    }
}

pub(crate) fn deserialize(desc: &Description, bytes: &[u8]) -> Result<Snapshot, String> {
    let this = format!("{} {}", desc.id, desc.guid);
    let mut r = Reader::open(bytes, (MAGIC, SERIAL_VERSION, &desc.guid), &this)?;
    let mode = r.u32("the mode")?;
    let time = r.f64("the time")?;
    let method = r.u32("the method")? as i32;
    let n = r.u32("the value count")? as usize;
    if n != desc.variables.len() {
        return Err(format!(
            "serialized FMU state has {n} values, {} has {}",
            desc.id,
            desc.variables.len()
        ));
    }
    let mut reals = Vec::with_capacity(n);
    for v in &desc.variables {
        let x = r.f64("the values")?;
        check_value(v, x).map_err(|e| format!("serialized FMU state is refused: {e}"))?;
        reals.push(x);
    }
    r.finish()?;
    let mode = Mode::from_code(mode);
    if Method::from_code(method).is_none() || !time.is_finite() || mode.is_none() {
        return Err("serialized FMU state is corrupt (mode, method or time)".into());
    }
    Ok(Snapshot {
        mode: mode.unwrap_or(Mode::Instantiated),
        data: Data {
            time,
            reals,
            method,
        },
    })
}
