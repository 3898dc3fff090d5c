//! The resources of a `--kind receding` controller: the run's resolved
//! experiment and the prediction model FMU beside the policy.

use std::path::Path;

use anyhow::{Context, bail};
use qimpc::experiment::Mode;
use qimpc::run::Settings;

/// The resolved experiment in `resources/`.
pub const EXPERIMENT_FILE: &str = "experiment.toml";
/// The prediction model FMU in `resources/`.
pub const MODEL_FILE: &str = "model.fmu";

/// Adds the experiment (resolved as `qimpc-cosim --fmu plant --config config
/// --mode receding --init-policy policy --shots 0` resolves it) and a copy
/// of the plant to `out`; returns the DefaultExperiment (stop time, step).
pub fn resources(
    policy: &Path,
    plant: &Path,
    config: Option<&Path>,
    out: &mut Vec<(String, Vec<u8>)>,
) -> anyhow::Result<(f64, f64)> {
    if !plant.is_file() {
        bail!(
            "--plant {}: --kind receding carries the plant in the FMU: give the .fmu archive",
            plant.display()
        );
    }
    let settings = Settings {
        fmu: Some(plant.to_path_buf()),
        config: config.map(Path::to_path_buf),
        mode: Some(Mode::Receding),
        init_policy: Some(policy.to_path_buf()),
        shots: Some(0),
        seeds: Some(1),
        ..Settings::default()
    };
    let toml = qimpc::run::resolved_config(&settings)?;
    let e = qimpc::experiment::Experiment::parse(&toml, "the resolved experiment")?;
    let origin = config.map_or_else(
        || format!("the experiment of {}", plant.display()),
        |c| c.display().to_string(),
    );
    qimpc::mpc::receding::fmu_can_carry(&e).map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
    let bytes = std::fs::read(plant).with_context(|| format!("--plant {}", plant.display()))?;
    out.push((EXPERIMENT_FILE.into(), toml.into_bytes()));
    out.push((MODEL_FILE.into(), bytes));
    let dt = e.step_size.unwrap_or(0.1);
    let steps = e.steps.unwrap_or(1) as f64;
    let fmu = fmu::host::Fmu::open(plant)?;
    let start = fmu
        .description()
        .default_experiment
        .as_ref()
        .and_then(|d| d.start_time)
        .unwrap_or(0.0);
    Ok((start + steps * dt, dt))
}
