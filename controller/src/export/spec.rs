//! `resources/controller.json`: which controller an FMU holds, beside the
//! policy (`resources/policy.json`) and, for the receding kind, the
//! experiment and the prediction model.

use std::path::Path;

use serde::{Deserialize, Serialize};

/// The value of `format`.
pub const FORMAT: &str = "qimpc-controller";
/// The version this build writes and reads.
pub const VERSION: u64 = 1;
/// The policy's file name in `resources/`.
pub const POLICY_FILE: &str = "policy.json";
/// The spec's file name in `resources/`.
pub const SPEC_FILE: &str = "controller.json";
/// Kind `receding`: the run's resolved experiment in `resources/`.
pub const EXPERIMENT_FILE: &str = "experiment.toml";
/// Kind `receding`: the prediction model FMU in `resources/`.
pub const MODEL_FILE: &str = "model.fmu";

/// The two kinds of controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// The frozen policy u = pi(x; theta).
    Policy,
    /// The receding-horizon optimisation of theta at every step, on the
    /// prediction model ([`MODEL_FILE`]) with the run's experiment
    /// ([`EXPERIMENT_FILE`]).
    Receding,
}

/// The controller's spec (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u64,
    /// The kind.
    pub kind: Kind,
    /// `modelName` of the FMU.
    pub model_name: String,
    /// `DefaultExperiment` stop time (s).
    pub stop_time: f64,
    /// `DefaultExperiment` step size (s): one control step.
    pub step_size: f64,
}

impl ControllerSpec {
    /// A spec of `kind`.
    pub fn new(kind: Kind, model_name: &str, stop_time: f64, step_size: f64) -> Self {
        Self {
            format: FORMAT.into(),
            version: VERSION,
            kind,
            model_name: model_name.into(),
            stop_time,
            step_size,
        }
    }

    /// Reads `dir/controller.json` and checks format and version.
    pub fn load(dir: &Path) -> Result<Self, String> {
        let path = dir.join(SPEC_FILE);
        let text = fmu::limits::read_to_string_limited(&path, 1 << 20)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        let spec: Self = serde_json::from_str(&text)
            .map_err(|e| format!("{}: not a controller spec: {e}", path.display()))?;
        if spec.format != FORMAT || spec.version != VERSION {
            return Err(format!(
                "{}: format {} version {}; this library reads {FORMAT} version {VERSION}",
                path.display(),
                spec.format,
                spec.version
            ));
        }
        if !(spec.step_size.is_finite() && spec.step_size > 0.0 && spec.stop_time.is_finite()) {
            return Err(format!(
                "{}: `step_size` must be positive and `stop_time` finite",
                path.display()
            ));
        }
        Ok(spec)
    }

    /// The JSON text.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).unwrap_or_default();
        s.push('\n');
        s
    }
}
