//! Experiments as data: the settings of one run, read from
//! `models/<id>.toml` (found beside the FMU) and overridden by flags.
//!
//! Unknown keys are rejected; [`Experiment::validate`] names the bad field;
//! [`Experiment::resolve`] checks every variable name against the plant's
//! states and controls and builds the cost and the policy's index maps.
//!
//! ```toml
//! id = "room"
//! mode = "receding"
//! [policy]
//! qubits = 6
//! encoded = ["T1", "T2", "T3"]
//! offset = [22.0, 22.0, 22.0]
//! scale = [5.0, 5.0, 5.0]
//! [cost]
//! target = { T1 = 22.0, T2 = 22.0, T3 = 22.0 }
//! control_weights = { P1 = 0.01, P2 = 0.01, P3 = 0.01 }
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

pub use crate::circuit::{Encoding, Entangler, GradientMethod, SpsaSettings};
use crate::cost::QuadraticCost;
use crate::mpc::{OnlineSettings, RecedingSettings};
use crate::optim::OptimizerConfig;
use crate::problem::config::is_default;
pub use crate::problem::{
    ConstraintSettings, DisturbanceSettings, EstimationSettings, Forecast, StateBound,
    TableSettings,
};
use crate::run::limits::Limits;
pub use crate::vqc::{ActionMap, Design};

/// What can be wrong with an experiment.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The TOML does not parse or has an unknown key.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message (names the key and line).
        message: String,
    },
    /// A field has a value out of range.
    #[error("{field}: {reason}")]
    Invalid {
        /// The field, as a TOML path (`policy.scale`).
        field: String,
        /// Why.
        reason: String,
    },
    /// A variable name that the plant does not have.
    #[error("{field}: the plant has no {kind} named `{name}` (its {kind}s: {available})")]
    UnknownName {
        /// The field, as a TOML path.
        field: String,
        /// "state" or "control".
        kind: &'static str,
        /// The name given.
        name: String,
        /// The plant's names, comma separated.
        available: String,
    },
}

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        field: field.into(),
        reason: reason.into(),
    }
}

mod resolve;
mod settings;
#[cfg(test)]
mod tests;
mod text;
mod validate;

pub use settings::*;
pub use text::*;

/// One experiment: plant, policy, cost, optimiser, loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    /// The plant's id (names the output folder `results/<id>/`).
    #[serde(default)]
    pub id: String,
    /// The loop. Default `receding`.
    #[serde(default)]
    pub mode: Mode,
    /// Number of seeds, run in parallel. Default 1.
    #[serde(default = "one")]
    pub seeds: usize,
    /// Control steps T. Default: the FMU's stopTime / stepSize.
    #[serde(default)]
    pub steps: Option<usize>,
    /// Communication step (s). Default: the FMU's stepSize.
    #[serde(default)]
    pub step_size: Option<f64>,
    /// The plant's states, by name (Real outputs of the FMU). Default: every
    /// Real output.
    #[serde(default)]
    pub states: Vec<String>,
    /// The controls, by name (Real inputs of the FMU). Default: every Real
    /// input.
    #[serde(default)]
    pub controls: Vec<String>,
    /// Parameters set on the plant (and on the prediction model when it is
    /// the same FMU) before initialization: name = value.
    #[serde(default)]
    pub parameters: BTreeMap<String, ParamValue>,
    /// Per-control bounds overriding the FMU's min/max (control units).
    #[serde(default)]
    pub bounds: BTreeMap<String, Band>,
    /// Start values of the states, overriding the FMU's (state units).
    #[serde(default)]
    pub initial: BTreeMap<String, f64>,
    /// The VQC policy.
    #[serde(default)]
    pub policy: PolicySettings,
    /// The stage cost.
    #[serde(default)]
    pub cost: CostSettings,
    /// The optimiser.
    #[serde(default)]
    pub optimizer: OptimizerConfig,
    /// Settings of `online` mode.
    #[serde(default)]
    pub online: OnlineSettings,
    /// Settings of `receding` (and `classical`) mode.
    #[serde(default)]
    pub receding: RecedingSettings,
    /// Model sensitivities.
    #[serde(default)]
    pub sensitivity: SensitivitySettings,
    /// Size limits of a run (raise them for a larger run).
    #[serde(default)]
    pub limits: Limits,
    /// Parameters set on the prediction model only, after `parameters`
    /// (a plant/model mismatch): name = value.
    #[serde(default)]
    pub model_parameters: BTreeMap<String, ParamValue>,
    /// A time-varying reference for some states (docs/algorithm.md §7).
    #[serde(default, skip_serializing_if = "is_default")]
    pub reference: TableSettings,
    /// Measured disturbances applied to the plant, and their forecast.
    #[serde(default, skip_serializing_if = "is_default")]
    pub disturbance: DisturbanceSettings,
    /// State constraints (soft, exact L1 penalty).
    #[serde(default, skip_serializing_if = "is_default")]
    pub constraints: ConstraintSettings,
    /// Offset-free MPC: disturbance estimation.
    #[serde(default, skip_serializing_if = "is_default")]
    pub estimation: EstimationSettings,
    /// What a scenario file (`models/scenarios/`) says about itself.
    #[serde(default, skip_serializing_if = "is_default")]
    pub scenario: ScenarioInfo,
}

/// `[scenario]`: a config as a scenario of `qimpc-cosim report --scenarios`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioInfo {
    /// The plant FMU (relative to the config's folder). Default:
    /// `<id>.fmu` in the folder above the scenario's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fmu: Option<std::path::PathBuf>,
    /// One line on what the scenario shows.
    #[serde(default)]
    pub description: String,
}

fn one() -> usize {
    1
}

impl Default for Experiment {
    /// Every field at its serde default (as an empty TOML file).
    fn default() -> Self {
        toml::from_str("").expect("every field has a default")
    }
}

/// An experiment checked against a plant: everything by index.
#[derive(Debug, Clone, PartialEq)]
pub struct Resolved {
    /// The stage cost, in the plant's state and control order.
    pub cost: QuadraticCost,
    /// Indices of the encoded states.
    pub encoded: Vec<usize>,
    /// Offset per encoded state.
    pub offset: Vec<f64>,
    /// Scale per encoded state.
    pub scale: Vec<f64>,
    /// u_min per control.
    pub u_min: Vec<f64>,
    /// u_max per control.
    pub u_max: Vec<f64>,
    /// Comfort bands as (state index, band).
    pub comfort: Vec<(usize, Band)>,
    /// Initial states to set, as (state index, value).
    pub initial: Vec<(usize, f64)>,
}

impl Experiment {
    /// Reads and parses a TOML file (unknown keys are errors).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = Self::read(path)?;
        let mut e = Self::parse(&text, &path.display().to_string())?;
        e.anchor_files(path);
        Ok(e)
    }

    /// Makes the relative file names of the config `path` (reference,
    /// disturbance, scenario FMU) relative to its folder.
    pub fn anchor_files(&mut self, path: &Path) {
        let dir = path.parent().unwrap_or(Path::new(""));
        self.reference.anchor(dir);
        self.disturbance.anchor(dir);
        if let Some(f) = &self.scenario.fmu
            && f.is_relative()
        {
            self.scenario.fmu = Some(dir.join(f));
        }
    }

    /// The text of a config file, at most [`MAX_CONFIG_BYTES`].
    pub fn read(path: &Path) -> Result<String, ConfigError> {
        read_bounded(path, MAX_CONFIG_BYTES).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })
    }

    /// Parses TOML text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })
    }

    /// The optimiser of the selected mode (`online.optimizer` in online
    /// mode when given, else `optimizer`).
    pub fn mode_optimizer(&self) -> &OptimizerConfig {
        match (self.mode, &self.online.optimizer) {
            (Mode::Online, Some(o)) => o,
            _ => &self.optimizer,
        }
    }

    /// The policy of the selected mode (`online.policy` in online mode when
    /// given, else `policy`).
    pub fn mode_policy(&self) -> &PolicySettings {
        match (self.mode, &self.online.policy) {
            (Mode::Online, Some(p)) => p,
            _ => &self.policy,
        }
    }

    /// The policy of the selected mode, to change it.
    pub fn mode_policy_mut(&mut self) -> &mut PolicySettings {
        match (self.mode, &mut self.online.policy) {
            (Mode::Online, Some(p)) => p,
            _ => &mut self.policy,
        }
    }

    /// The optimiser of the selected mode, to change it.
    pub fn mode_optimizer_mut(&mut self) -> &mut OptimizerConfig {
        match (self.mode, &mut self.online.optimizer) {
            (Mode::Online, Some(o)) => o,
            _ => &mut self.optimizer,
        }
    }
}
