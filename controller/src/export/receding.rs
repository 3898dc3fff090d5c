//! The resources of a [`Kind::Receding`](super::spec::Kind::Receding)
//! controller besides the policy and the spec: the run's resolved
//! experiment ([`EXPERIMENT_FILE`]) and a copy of the plant as the
//! prediction model ([`MODEL_FILE`]).

use std::path::Path;

use super::spec::{EXPERIMENT_FILE, MODEL_FILE};
use super::{ControllerExport, ExportError};
use crate::experiment::{Experiment, Mode};
use crate::run::{Settings, resolved_config};

/// Adds the experiment, resolved as `qimpc-cosim --fmu plant [--config
/// config] --mode receding --init-policy policy --shots 0 --seeds 1`
/// resolves it (what `--print-config` prints), and the plant to `out`;
/// returns the `DefaultExperiment` (stop time, step size) of the run.
pub(super) fn resources(
    e: &ControllerExport<'_>,
    plant: &Path,
    out: &mut Vec<(String, Vec<u8>)>,
) -> Result<(f64, f64), ExportError> {
    if !plant.is_file() {
        return Err(ExportError::Input(format!(
            "--plant {}: --kind receding carries the plant in the FMU: give the .fmu archive",
            plant.display()
        )));
    }
    // The run reads the policy from a file: this one, in a fresh private
    // folder (random name, mode 0700, created exclusively: a planted
    // folder or link is never used), removed when dropped.
    let input = |err: String| ExportError::Input(err);
    let dir = tempfile::Builder::new()
        .prefix("qimpc-export-")
        .tempdir()
        .map_err(|err| input(format!("{}: {err}", std::env::temp_dir().display())))?;
    let policy = dir.path().join("policy.json");
    let resolved = e
        .policy
        .save(&policy)
        .map_err(|err| input(err.to_string()))
        .and_then(|()| {
            let settings = Settings {
                fmu: Some(plant.to_path_buf()),
                config: e.config.map(Path::to_path_buf),
                mode: Some(Mode::Receding),
                init_policy: Some(policy.clone()),
                shots: Some(0),
                seeds: Some(1),
                ..Settings::default()
            };
            // Errors name the policy as the user gave it.
            resolved_config(&settings).map_err(|err| {
                input(
                    err.to_string()
                        .replace(&policy.display().to_string(), e.origin),
                )
            })
        });
    drop(dir);
    let toml = resolved?;
    let origin = e.config.map_or_else(
        || format!("the experiment of {}", plant.display()),
        |c| c.display().to_string(),
    );
    let experiment = Experiment::parse(&toml, &origin).map_err(|err| input(err.to_string()))?;
    crate::mpc::receding::fmu_can_carry(&experiment)
        .map_err(|err| input(format!("{origin}: {err}")))?;
    let bytes =
        std::fs::read(plant).map_err(|err| input(format!("--plant {}: {err}", plant.display())))?;
    out.push((EXPERIMENT_FILE.into(), toml.into_bytes()));
    out.push((MODEL_FILE.into(), bytes));
    let fmu = fmu::host::Fmu::open(plant)?;
    let start = fmu
        .description()
        .default_experiment
        .as_ref()
        .and_then(|d| d.start_time)
        .unwrap_or(0.0);
    let dt = experiment.step_size.unwrap_or(super::DEFAULT_STEP);
    let steps = experiment.steps.unwrap_or(1) as f64;
    Ok((start + steps * dt, dt))
}
