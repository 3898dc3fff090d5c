//! The TOML sections of a control problem: `[reference]`, `[disturbance]`,
//! `[constraints]` and `[estimation]` (docs/configuration.md lists their
//! keys; docs/algorithm.md §7 how the loops use them).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Whether `v` is its type's default (sections left out when printed).
pub fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

/// A time table: a CSV file or inline rows (`[reference]`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSettings {
    /// An FMI cross-check CSV: `time` first, then one column per variable
    /// (relative to the config file's folder when read from one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
    /// Inline time stamps (s), when no file is given.
    #[serde(default)]
    pub time: Vec<f64>,
    /// Inline columns: name = one value per time stamp.
    #[serde(default)]
    pub values: BTreeMap<String, Vec<f64>>,
}

impl TableSettings {
    /// Whether a table is given.
    pub fn is_given(&self) -> bool {
        self.file.is_some() || !self.time.is_empty() || !self.values.is_empty()
    }

    /// Makes a relative `file` relative to `dir` (the config's folder).
    pub fn anchor(&mut self, dir: &Path) {
        if let Some(f) = &self.file
            && f.is_relative()
        {
            self.file = Some(dir.join(f));
        }
    }
}

/// What the prediction model is told about the disturbances ahead.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Forecast {
    /// The table itself over the horizon (a perfect forecast).
    #[default]
    Exact,
    /// The value measured at the current control step, held over the horizon.
    Persistence,
    /// Nothing: the model keeps its own parameter and input values.
    None,
}

/// `[disturbance]`: measured disturbances applied to the plant.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSettings {
    /// An FMI cross-check CSV whose columns name FMU inputs that are not
    /// controls, or tunable parameters.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
    /// Inline time stamps (s).
    #[serde(default)]
    pub time: Vec<f64>,
    /// Inline columns: name = one value per time stamp.
    #[serde(default)]
    pub values: BTreeMap<String, Vec<f64>>,
    /// The prediction model's forecast. Default `exact`.
    #[serde(default)]
    pub forecast: Forecast,
}

impl DisturbanceSettings {
    /// The table part.
    pub fn table(&self) -> TableSettings {
        TableSettings {
            file: self.file.clone(),
            time: self.time.clone(),
            values: self.values.clone(),
        }
    }

    /// Makes a relative `file` relative to `dir`.
    pub fn anchor(&mut self, dir: &Path) {
        if let Some(f) = &self.file
            && f.is_relative()
        {
            self.file = Some(dir.join(f));
        }
    }
}

/// Bounds on one state; either end may be left open.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateBound {
    /// Lower bound (state units).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// Upper bound (state units).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
}

/// `[constraints]`: state bounds, soft with an exact L1 penalty.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstraintSettings {
    /// state = `{ min, max }`.
    #[serde(default)]
    pub bounds: BTreeMap<String, StateBound>,
    /// rho: the penalty per unit of violation (slack) per stage. Default 100.
    #[serde(default = "hundred")]
    pub weight: f64,
    /// epsilon: `receding`'s smoothing width of the hinge (state units).
    /// Default 0.01.
    #[serde(default = "centi")]
    pub smoothing: f64,
}

fn hundred() -> f64 {
    100.0
}
fn centi() -> f64 {
    0.01
}

impl Default for ConstraintSettings {
    fn default() -> Self {
        Self {
            bounds: BTreeMap::new(),
            weight: 100.0,
            smoothing: 0.01,
        }
    }
}

/// `[estimation]`: offset-free MPC.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimationSettings {
    /// Estimate a constant additive state disturbance and predict with it.
    /// Default false.
    #[serde(default)]
    pub enabled: bool,
    /// L: the filter gain on the one-step prediction error, in (0, 1].
    /// Default 0.5.
    #[serde(default = "half")]
    pub gain: f64,
}

fn half() -> f64 {
    0.5
}

impl Default for EstimationSettings {
    fn default() -> Self {
        Self {
            enabled: false,
            gain: 0.5,
        }
    }
}
