//! The trained controller as an FMI 2.0 Co-Simulation FMU: what
//! `qimpc-cosim export-controller` and Python's `Policy.export_controller`
//! both call.
//!
//! The archive holds the one controller library of the workspace
//! (`libqimpc_controller.so`, crate `controller-fmu/`), the policy and a
//! [`spec::ControllerSpec`] under `resources/`; the library writes the
//! description from them, so the FMU's inputs are the policy's states, its
//! outputs the controls with their bounds, its tunable parameters
//! theta[0..].

mod receding;
pub mod spec;

use std::path::{Path, PathBuf};

use crate::policy_file::{PolicyFile, PolicyFileError};
use spec::{ControllerSpec, Kind};

/// The controller library's file name.
pub const LIBRARY: &str = "libqimpc_controller.so";

/// The environment variable naming the controller library.
pub const LIBRARY_ENV: &str = "QIMPC_CONTROLLER_LIBRARY";

/// `DefaultExperiment` of a controller exported without a plant.
pub const DEFAULT_STOP: f64 = 10.0;
/// See [`DEFAULT_STOP`].
pub const DEFAULT_STEP: f64 = 0.1;

/// Why a controller could not be exported; nothing was written.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// An argument or file unfit for the export, said in full.
    #[error("{0}")]
    Input(String),
    /// The policy file.
    #[error(transparent)]
    Policy(#[from] PolicyFileError),
    /// The plant FMU could not be opened (the message names it).
    #[error(transparent)]
    Plant(#[from] fmu::host::Error),
    /// Packaging (the library, its description, the archive).
    #[error(transparent)]
    Pack(#[from] fmu::pack::PackError),
}

/// What to export.
#[derive(Debug, Clone)]
pub struct ControllerExport<'a> {
    /// The trained policy.
    pub policy: &'a PolicyFile,
    /// Where the policy came from, for messages (`--policy p.json`).
    pub origin: &'a str,
    /// The controller kind.
    pub kind: Kind,
    /// The plant the policy drives: its names are checked against the
    /// policy's and its `DefaultExperiment` is copied. Required by
    /// [`Kind::Receding`], whose prediction model it becomes.
    pub plant: Option<&'a Path>,
    /// [`Kind::Receding`]: the experiment TOML of the receding loop
    /// (`None`: the `.toml` beside the plant, as a run).
    pub config: Option<&'a Path>,
    /// The controller library; `None`: [`find_library`] in `search`.
    pub library: Option<&'a Path>,
    /// The folders to look for the library in when not given.
    pub search: &'a [PathBuf],
}

/// The controller library: `explicit` if given (it must exist), else
/// `$QIMPC_CONTROLLER_LIBRARY`, else [`LIBRARY`] in the first of `folders`
/// that has it.
pub fn find_library(explicit: Option<&Path>, folders: &[PathBuf]) -> Result<PathBuf, ExportError> {
    if let Some(p) = explicit {
        if !p.is_file() {
            return Err(ExportError::Input(format!(
                "--library {}: no such file",
                p.display()
            )));
        }
        return Ok(p.to_path_buf());
    }
    if let Some(p) = std::env::var_os(LIBRARY_ENV).filter(|v| !v.is_empty()) {
        let p = PathBuf::from(p);
        if !p.is_file() {
            return Err(ExportError::Input(format!(
                "{LIBRARY_ENV}={}: no such file",
                p.display()
            )));
        }
        return Ok(p);
    }
    if let Some(found) = folders
        .iter()
        .map(|d| d.join(LIBRARY))
        .find(|p| p.is_file())
    {
        return Ok(found);
    }
    let looked: Vec<String> = folders.iter().map(|d| d.display().to_string()).collect();
    Err(ExportError::Input(format!(
        "the controller library {LIBRARY} is not in {}: build it with \
         `cargo build --release -p qimpc_controller` and give --library or set {LIBRARY_ENV}",
        if looked.is_empty() {
            "any folder searched".to_string()
        } else {
            looked.join(", ")
        }
    )))
}

/// The model name of an FMU written to `output`: its file stem.
pub fn model_name(output: &Path) -> Result<String, ExportError> {
    output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.is_empty())
        .ok_or_else(|| ExportError::Input(format!("-o {}: not a file name", output.display())))
}

/// Writes the controller FMU `output` (atomically; its folder is created)
/// and returns its `modelDescription.xml`.
pub fn export_controller(e: &ControllerExport<'_>, output: &Path) -> Result<String, ExportError> {
    match (e.kind, e.plant) {
        (Kind::Receding, None) => {
            return Err(ExportError::Input(
                "--kind receding needs --plant: the prediction model the controller carries".into(),
            ));
        }
        (Kind::Policy, _) if e.config.is_some() => {
            return Err(ExportError::Input(
                "--config: only --kind receding reads an experiment".into(),
            ));
        }
        _ => {}
    }
    let library = find_library(e.library, e.search)?;
    let model_name = model_name(output)?;
    let (mut stop, mut step) = match e.plant {
        Some(plant) => check_plant(e, plant)?,
        None => (DEFAULT_STOP, DEFAULT_STEP),
    };
    let mut extra = Vec::new();
    if let (Kind::Receding, Some(plant)) = (e.kind, e.plant) {
        (stop, step) = receding::resources(e, plant, &mut extra)?;
    }
    let spec = ControllerSpec::new(e.kind, &model_name, stop, step);
    let mut resources = vec![
        (
            spec::POLICY_FILE.to_string(),
            e.policy.to_json().into_bytes(),
        ),
        (spec::SPEC_FILE.to_string(), spec.to_json().into_bytes()),
    ];
    resources.append(&mut extra);
    if let Some(dir) = output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|err| ExportError::Input(format!("-o {}: {err}", output.display())))?;
    }
    fmu::pack::package_slave(&library, &resources, output).map_err(|err| match err {
        // What the library made of these resources: name the policy too.
        fmu::pack::PackError::Description { .. } => {
            ExportError::Input(format!("-o {} from {}: {err}", output.display(), e.origin))
        }
        other => other.into(),
    })
}

/// Checks the policy's states and controls are among `plant`'s outputs
/// and inputs (a different GUID is only warned of) and returns the plant's
/// `DefaultExperiment` (stop time, step size).
fn check_plant(e: &ControllerExport<'_>, plant: &Path) -> Result<(f64, f64), ExportError> {
    let fmu = fmu::host::Fmu::open(plant)?;
    let md = fmu.description();
    let names = |c: fmu::vocab::Causality| {
        md.variables_with(c)
            .map(|v| v.name.clone())
            .collect::<Vec<_>>()
    };
    let (outputs, inputs) = (
        names(fmu::vocab::Causality::Output),
        names(fmu::vocab::Causality::Input),
    );
    for (field, ours, theirs, what) in [
        ("states", &e.policy.states, &outputs, "outputs"),
        ("controls", &e.policy.controls, &inputs, "inputs"),
    ] {
        let missing = fmu::ssp::missing(ours, theirs);
        if !missing.is_empty() {
            return Err(ExportError::Input(format!(
                "{}: `{field}`: [{}] not among the {what} [{}] of --plant {}",
                e.origin,
                missing.join(", "),
                theirs.join(", "),
                plant.display()
            )));
        }
    }
    if md.guid != e.policy.plant.guid {
        log::warn!(
            "{}: the policy was trained on {} with guid {}, --plant {} has guid {}",
            e.origin,
            e.policy.plant.model_name,
            e.policy.plant.guid,
            plant.display(),
            md.guid
        );
    }
    let ex = md.default_experiment.as_ref();
    Ok((
        ex.and_then(|x| x.stop_time).unwrap_or(DEFAULT_STOP),
        ex.and_then(|x| x.step_size).unwrap_or(DEFAULT_STEP),
    ))
}
