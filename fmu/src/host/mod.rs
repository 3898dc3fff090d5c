//! The host: load and drive any FMI 2.0 Co-Simulation or Model Exchange FMU.
//!
//! ```no_run
//! use fmu::host::{Fmu, StepOutcome};
//!
//! # fn main() -> Result<(), fmu::host::Error> {
//! let fmu = Fmu::open("models/room.fmu")?; // unpacks, parses, dlopens
//! let p = fmu.real_refs(&["P1", "P2", "P3"])?; // resolved once
//! let t = fmu.real_refs(&["T1", "T2", "T3"])?;
//! let mut inst = fmu.instantiate("room")?;
//! inst.setup_experiment(None, 0.0, None)?;
//! inst.enter_initialization_mode()?;
//! inst.exit_initialization_mode()?;
//! let mut temps = [0.0; 3];
//! inst.set_real(&p, &[6.0, 6.0, 6.0])?;
//! assert_eq!(inst.do_step(0.0, 0.1)?, StepOutcome::Done);
//! inst.get_real(&t, &mut temps)?;
//! # Ok(()) }
//! ```
//!
//! Layers: [`Fmu`] is the unpacked archive (a private temporary directory),
//! its [`ModelDescription`](crate::desc::ModelDescription) and its loaded
//! library with all 34 entry points resolved. [`Instance`] is one
//! `fmi2Component`; it holds an `Arc<Fmu>`, so the archive and library
//! outlive every instance, and an [`FmuState`] holds the instance alive in
//! turn. Every call that returns neither `fmi2OK` nor `fmi2Warning` becomes
//! an [`Error::Call`] with the function name, the status and the FMU's last
//! log lines.
//!
//! Model Exchange: [`Fmu::instantiate_me`] gives a [`MeInstance`] (the
//! [`ModelExchange`] calls), which a [`MeDriver`] integrates between
//! communication points. Both the CS [`Instance`] and the driver implement
//! [`CoSimulation`], the one view [`simulate_cs`] and the controller drive;
//! [`instantiate`] picks by [`Interface`].

mod archive;
mod cosim;
pub mod fmi3;
mod in_call;
mod instance;
pub mod isolate;
mod library;
mod logger;
mod me_api;
mod me_driver;
mod me_instance;
mod simulate;
mod simulate_me;
pub mod sweep;
mod table;

use std::path::PathBuf;

pub use archive::{Fmu, OpenOptions, platforms};
pub use cosim::{CoSimulation, Interface, SavedState, instantiate};
pub use in_call::report_exit_inside_fmu_calls;
pub use instance::{FmuState, Instance, InstanceOptions, Refs, StepOutcome};
pub use me_api::{EventInfo, ModelExchange};
pub use me_driver::{Advance, MeDriver, Solver, SolverOptions};
pub use me_instance::MeInstance;
pub use simulate::{
    InputTable, Interrupted, SimulateOptions, SimulationResult, simulate, simulate_cs,
    simulate_cs_partial,
};
pub use simulate_me::simulate_me;
pub use table::{read_csv, write_csv};

use crate::abi::fmi2Status;
use crate::desc::DescError;

pub use crate::limits::{DEFAULT_MAX_UNPACKED_SIZE, MAX_DESCRIPTION_SIZE};

/// Everything that can go wrong while loading or driving an FMU.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file system operation failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The archive cannot be read (not a zip file, truncated, corrupt entry).
    #[error("{path}: cannot read the archive{}: {message}", entry.as_ref().map(|e| format!(" (entry \"{e}\")")).unwrap_or_default())]
    Archive {
        /// The archive.
        path: PathBuf,
        /// The entry being read, if any.
        entry: Option<String>,
        /// What the zip reader said.
        message: String,
    },
    /// The path is neither a zip archive nor a folder.
    #[error("{path}: not an FMU ({reason})")]
    NotAnFmu {
        /// The path the user gave.
        path: PathBuf,
        /// What it is instead.
        reason: String,
    },
    /// An archive entry (or a file of a folder FMU) is refused: it would be
    /// written outside the unpack directory, is a link, or repeats a name.
    #[error("unsafe archive entry \"{entry}\": {reason}")]
    UnsafeEntry {
        /// The entry's name as stored in the archive.
        entry: String,
        /// Why it is refused (absolute path, `..`, link leaving the directory).
        reason: String,
    },
    /// The archive unpacks to more than the limit.
    #[error("archive entry \"{entry}\" takes the unpacked size over the limit of {limit} bytes")]
    TooLarge {
        /// The entry that crossed the limit.
        entry: String,
        /// The limit in bytes.
        limit: u64,
    },
    /// The model description is missing or refused.
    #[error(transparent)]
    Description(#[from] DescError),
    /// The FMU has no binary for this platform.
    #[error("the FMU has no {expected} (platforms present: {present})")]
    MissingBinary {
        /// The path expected inside the FMU.
        expected: String,
        /// The platform folders found under `binaries/`.
        present: String,
    },
    /// The shared library could not be loaded.
    #[error("cannot load {path}: {message}")]
    Load {
        /// The library.
        path: PathBuf,
        /// What the dynamic loader said.
        message: String,
    },
    /// Entry points are missing from the library.
    #[error("{path} does not export {}", missing.join(", "))]
    MissingSymbol {
        /// The library.
        path: PathBuf,
        /// The missing `fmi2*` names.
        missing: Vec<&'static str>,
    },
    /// `fmi2GetVersion` or `fmi2GetTypesPlatform` returned something else
    /// than FMI 2.0 expects.
    #[error("{function} returned \"{found}\", expected \"{expected}\"")]
    Version {
        /// The function.
        function: &'static str,
        /// What it returned.
        found: String,
        /// What FMI 2.0 requires.
        expected: &'static str,
    },
    /// `fmi2Instantiate` returned NULL.
    #[error(
        "fmi2Instantiate returned NULL for instance \"{instance}\"{}",
        fmt_log(log)
    )]
    Instantiate {
        /// The instance name.
        instance: String,
        /// The FMU's last log lines.
        log: Vec<String>,
    },
    /// An FMI call returned neither `fmi2OK` nor `fmi2Warning`.
    #[error("{function} returned {}{}", status.name(), fmt_log(log))]
    Call {
        /// The FMI function.
        function: &'static str,
        /// Its status.
        status: fmi2Status,
        /// The FMU's last log lines.
        log: Vec<String>,
    },
    /// An FMI 3.0 call returned neither `fmi3OK` nor `fmi3Warning`.
    #[error("{function} returned {}{}", status.name(), fmt_log(log))]
    Call3 {
        /// The FMI function.
        function: &'static str,
        /// Its status.
        status: crate::abi3::fmi3Status,
        /// The FMU's last log lines.
        log: Vec<String>,
    },
    /// An FMI call returned a value that is not an `fmi2Status`.
    #[error(
        "{function} returned {raw}, which is not an fmi2Status{}",
        fmt_log(log)
    )]
    BadStatus {
        /// The FMI function.
        function: &'static str,
        /// The value returned.
        raw: i32,
        /// The FMU's last log lines.
        log: Vec<String>,
    },
    /// The instance can no longer be called (after `fmi2Error` or `fmi2Fatal`).
    #[error("instance \"{instance}\" is unusable after {after}; cannot call {function}")]
    Unusable {
        /// The instance name.
        instance: String,
        /// The status that made it unusable.
        after: &'static str,
        /// The call refused.
        function: &'static str,
    },
    /// No variable of that name.
    #[error("the FMU has no variable \"{0}\"")]
    UnknownVariable(String),
    /// The variable has another type than the value or handle.
    #[error("variable \"{name}\" is {actual}, not {requested}")]
    TypeMismatch {
        /// The variable.
        name: String,
        /// Its declared type.
        actual: &'static str,
        /// The type asked for.
        requested: &'static str,
    },
    /// The variable cannot be set (its causality, variability or the phase).
    #[error("variable \"{name}\" cannot be set: {reason}")]
    NotSettable {
        /// The variable.
        name: String,
        /// Why not.
        reason: String,
    },
    /// A value could not be parsed for a variable.
    #[error("variable \"{name}\": {message}")]
    BadValue {
        /// The variable.
        name: String,
        /// What is wrong with the value.
        message: String,
    },
    /// A CSV table cannot be read.
    #[error("{path}: {message}")]
    Table {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A run would record more rows than the limit.
    #[error(
        "the output interval {interval:?} from {start:?} to {stop:?} gives about {estimate:.3e} rows, more than the limit of {limit}"
    )]
    TooManyRows {
        /// The communication step.
        interval: f64,
        /// The start time.
        start: f64,
        /// The stop time.
        stop: f64,
        /// The estimated row count.
        estimate: f64,
        /// The limit ([`SimulateOptions::max_rows`]).
        limit: u64,
    },
    /// A run would record more values (rows x columns) than the limit.
    #[error(
        "{model}: {columns} columns (the time and {} variables or array elements) x about {rows:.3e} rows are {:.3e} values, more than the limit of {limit} values (record fewer variables, or raise the row limit)",
        columns - 1,
        *columns as f64 * rows
    )]
    TooManyValues {
        /// The FMU's modelName.
        model: String,
        /// The recorded columns, the time included.
        columns: usize,
        /// The estimated (or reached) row count.
        rows: f64,
        /// The limit ([`crate::limits::max_values`]).
        limit: u64,
    },
    /// The FMU reported a serialized state larger than the host allocates.
    #[error(
        "fmi2SerializedFMUstateSize reported {size} bytes, more than the limit of {}",
        crate::limits::bytes_text(*limit as u64)
    )]
    StateTooLarge {
        /// The size the FMU reported.
        size: usize,
        /// [`crate::limits::MAX_SERIALIZED_STATE_SIZE`].
        limit: usize,
    },
    /// A slice has the wrong length for the handles.
    #[error("{function}: {given} values for {expected} variables")]
    Length {
        /// The FMI function.
        function: &'static str,
        /// The number of handles.
        expected: usize,
        /// The slice length.
        given: usize,
    },
    /// A handle or state belongs to another FMU or instance.
    #[error("{0} belongs to another FMU or instance")]
    Foreign(&'static str),
    /// The FMU does not declare the capability.
    #[error("the FMU does not support {0}")]
    Unsupported(&'static str),
    /// A Model Exchange event loop did not settle (or the FMU asked to
    /// terminate where it cannot).
    #[error("at t = {time}: {message}{}", fmt_log(log))]
    Events {
        /// The simulation time.
        time: f64,
        /// What happened.
        message: String,
        /// The FMU's last log lines.
        log: Vec<String>,
    },
    /// The process of an isolated FMU ([`isolate`]) ended inside a call.
    #[error("{fmu} crashed inside {function}: {how}")]
    Crashed {
        /// The FMU (its archive or folder).
        fmu: String,
        /// The FMI call the host was making.
        function: &'static str,
        /// How the process ended ("killed by SIGSEGV, signal 11").
        how: String,
    },
    /// Another error of an isolated FMU's process, as its text.
    #[error("{0}")]
    Isolated(String),
    /// The integrator of a Model Exchange FMU failed.
    #[error("the integrator failed in the step from t = {time}: {message}")]
    Solver {
        /// The start of the failed integration.
        time: f64,
        /// What the solver said.
        message: String,
    },
}

fn fmt_log(log: &[String]) -> String {
    if log.is_empty() {
        String::new()
    } else {
        format!("; FMU log: {}", log.join(" | "))
    }
}
