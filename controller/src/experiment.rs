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
use crate::sensitivity::Differences;
pub use crate::vqc::ActionMap;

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

/// The loop to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Algorithm 1 of the paper: one optimiser step per control step.
    Online,
    /// MPC over a horizon, the VQC's parameters as decision variables (default).
    #[default]
    Receding,
    /// The classical NMPC baseline (decision variables: the N controls).
    Classical,
}

/// Initial parameters theta_0 of each seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Init {
    /// theta_j = step (j + 1), the golden trajectories' choice (same for
    /// every seed).
    Ramp {
        /// Increment (rad). Default 0.1.
        #[serde(default = "tenth")]
        step: f64,
    },
    /// theta_j uniform in [low, high) from the seed's generator.
    Uniform {
        /// Lower end (rad).
        low: f64,
        /// Upper end (rad).
        high: f64,
    },
}

fn tenth() -> f64 {
    0.1
}

impl Default for Init {
    fn default() -> Self {
        Init::Uniform {
            low: -0.1,
            high: 0.1,
        }
    }
}

/// The VQC policy's settings (algorithm.md §1-3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicySettings {
    /// Number of qubits n (>= encoded states and >= controls). Default 4.
    #[serde(default = "four")]
    pub qubits: usize,
    /// Number of layers L. Default 2.
    #[serde(default = "two")]
    pub layers: usize,
    /// State encoding. Default `rxyz`.
    #[serde(default)]
    pub encoding: Encoding,
    /// Entangler. Default `ring`.
    #[serde(default)]
    pub entangler: Entangler,
    /// Repeat the encoding before every layer. Default false.
    #[serde(default)]
    pub reupload: bool,
    /// The encoded states, by name, on qubits 0, 1, ... Default: all states.
    #[serde(default)]
    pub encoded: Vec<String>,
    /// Normalisation offset per encoded state (state units). Default 0.
    #[serde(default)]
    pub offset: Vec<f64>,
    /// Normalisation scale per encoded state (state units, != 0). Default 1.
    #[serde(default)]
    pub scale: Vec<f64>,
    /// Action map. Default `scale`.
    #[serde(default)]
    pub map: ActionMap,
    /// Measurement shots per execution (0: exact). Default 0.
    #[serde(default)]
    pub shots: u64,
    /// Circuit gradient. Default `adjoint`.
    #[serde(default)]
    pub gradient: GradientMethod,
    /// Settings of `gradient = "spsa"` (`[policy.spsa]`: h, directions,
    /// gamma). Default h = 0.2, one direction, a fixed step.
    #[serde(default)]
    pub spsa: SpsaSettings,
    /// Initial parameters. Default uniform in [-0.1, 0.1).
    #[serde(default)]
    pub init: Init,
}

fn four() -> usize {
    4
}
fn two() -> usize {
    2
}

impl Default for PolicySettings {
    fn default() -> Self {
        Self {
            qubits: 4,
            layers: 2,
            encoding: Encoding::default(),
            entangler: Entangler::default(),
            reupload: false,
            encoded: Vec::new(),
            offset: Vec::new(),
            scale: Vec::new(),
            map: ActionMap::default(),
            shots: 0,
            gradient: GradientMethod::default(),
            spsa: SpsaSettings::default(),
            init: Init::default(),
        }
    }
}

/// A parameter value as written in TOML.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ParamValue {
    /// `true` / `false`.
    Bool(bool),
    /// A number.
    Number(f64),
    /// A string.
    Text(String),
}

impl std::fmt::Display for ParamValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ParamValue::Bool(b) => write!(f, "{b}"),
            ParamValue::Number(v) => write!(f, "{v}"),
            ParamValue::Text(t) => write!(f, "{t}"),
        }
    }
}

/// A band [min, max] (state units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Band {
    /// Lower end.
    pub min: f64,
    /// Upper end.
    pub max: f64,
}

/// The stage cost of plants.md, by variable name.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CostSettings {
    /// x* for the states that count (state units).
    #[serde(default)]
    pub target: BTreeMap<String, f64>,
    /// q_i per state; default 1 for every state in `target`, else 0.
    #[serde(default)]
    pub state_weights: BTreeMap<String, f64>,
    /// r_j on (u_j / s_j)^2 per control; default 0.
    #[serde(default)]
    pub control_weights: BTreeMap<String, f64>,
    /// rd_j on (du_j / s_j)^2 per control; default 0.
    #[serde(default)]
    pub rate_weights: BTreeMap<String, f64>,
    /// lambda_theta on ||theta||^2 in the training loss only. Default 0.
    #[serde(default)]
    pub lambda_theta: f64,
    /// A comfort band per state (reported: time outside it).
    #[serde(default)]
    pub comfort: BTreeMap<String, Band>,
}

/// Finite-difference settings for the model's sensitivities.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensitivitySettings {
    /// Relative step (times max(|v|, nominal)). Default 1e-6.
    #[serde(default = "micro")]
    pub rel_step: f64,
    /// Formula. Default `central`.
    #[serde(default)]
    pub scheme: Differences,
}

fn micro() -> f64 {
    1e-6
}

impl Default for SensitivitySettings {
    fn default() -> Self {
        Self {
            rel_step: 1e-6,
            scheme: Differences::Central,
        }
    }
}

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

#[allow(clippy::neg_cmp_op_on_partial_ord)] // rejects NaN too
fn validate_policy(p: &PolicySettings, prefix: &str) -> Result<(), ConfigError> {
    if p.qubits == 0 {
        return Err(invalid(format!("{prefix}.qubits"), "must be at least 1"));
    }
    if p.layers == 0 {
        return Err(invalid(format!("{prefix}.layers"), "must be at least 1"));
    }
    if !p.encoded.is_empty() && p.encoded.len() > p.qubits {
        return Err(invalid(
            format!("{prefix}.encoded"),
            format!(
                "{} encoded states need at least as many qubits ({prefix}.qubits = {})",
                p.encoded.len(),
                p.qubits
            ),
        ));
    }
    if !p.offset.is_empty() && !p.encoded.is_empty() && p.offset.len() != p.encoded.len() {
        return Err(invalid(
            format!("{prefix}.offset"),
            "needs one value per encoded state",
        ));
    }
    if !p.scale.is_empty() && !p.encoded.is_empty() && p.scale.len() != p.encoded.len() {
        return Err(invalid(
            format!("{prefix}.scale"),
            "needs one value per encoded state",
        ));
    }
    if let Some(v) = p.offset.iter().find(|v| !v.is_finite()) {
        return Err(invalid(
            format!("{prefix}.offset"),
            format!("{v} is not a finite number"),
        ));
    }
    if p.scale.iter().any(|s| *s == 0.0 || !s.is_finite()) {
        return Err(invalid(
            format!("{prefix}.scale"),
            "every scale must be finite and non-zero",
        ));
    }
    if let Some(reason) = p.gradient.refuses_shots(p.shots) {
        return Err(invalid(format!("{prefix}.gradient"), reason));
    }
    if let Err(crate::circuit::CircuitError::Invalid { field, reason }) = p.spsa.validate() {
        return Err(invalid(format!("{prefix}.{field}"), reason));
    }
    if let Init::Uniform { low, high } = p.init
        && !(low <= high && low.is_finite() && high.is_finite())
    {
        return Err(invalid(
            format!("{prefix}.init"),
            "low must not exceed high (both finite)",
        ));
    }
    if let Init::Ramp { step } = p.init
        && !step.is_finite()
    {
        return Err(invalid(format!("{prefix}.init.step"), "must be finite"));
    }
    Ok(())
}

/// The largest learning rate accepted: beyond it an update turns the angles
/// into noise (and 1e308 into infinity).
pub const MAX_LR: f64 = 1e3;

/// The largest magnitude of a cost target or initial state and the largest
/// cost weight accepted: beyond them a squared error times a weight
/// overflows to infinity and the gradient to NaN.
pub const MAX_COST_MAGNITUDE: f64 = 1e12;

/// The largest experiment TOML read (1 MiB): a config is a few hundred bytes.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// Reads at most `limit` bytes of the text file `path`; a larger file (or an
/// endless one like `/dev/zero`) is an error naming the limit.
pub fn read_bounded(path: &Path, limit: u64) -> std::io::Result<String> {
    use std::io::Read as _;
    let f = std::fs::File::open(path)?;
    let mut bytes = Vec::new();
    f.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(std::io::Error::other(format!(
            "larger than {limit} bytes: not an experiment config"
        )));
    }
    String::from_utf8(bytes).map_err(|_| std::io::Error::other("not UTF-8 text"))
}

/// Whether `id` can name a results folder: 1 to 64 of `A-Z a-z 0-9 _ - .`,
/// not starting with a dot (no `..`, no `/`, no absolute path).
pub fn is_plain_name(id: &str) -> bool {
    !id.is_empty()
        && id.len() <= 64
        && !id.starts_with('.')
        && id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
}

/// The line (1-based) of the key `path` (`["cost", "target", "T4"]`) in the
/// TOML `text`, if it is there.
pub fn key_line(text: &str, path: &[&str]) -> Option<usize> {
    let doc = toml::de::DeTable::parse(text).ok()?;
    let mut table = doc.get_ref();
    let mut span = None;
    for (i, key) in path.iter().enumerate() {
        let (k, v) = table.iter().find(|(k, _)| k.get_ref().as_ref() == *key)?;
        span = Some(k.span());
        if i + 1 < path.len() {
            match v.get_ref() {
                toml::de::DeValue::Table(t) => table = t,
                _ => return None,
            }
        }
    }
    let start = span?.start;
    Some(text[..start.min(text.len())].matches('\n').count() + 1)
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

    /// Checks every value that can be checked without the plant.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // rejects NaN too
    pub fn validate(&self) -> Result<(), ConfigError> {
        // An empty id is filled in by the caller (the FMU's file name).
        if !self.id.is_empty() && !is_plain_name(&self.id) {
            return Err(invalid(
                "id",
                format!(
                    "`{}` is not a plain name (1 to 64 letters, digits, `_`, `-`, `.`, not \
                     starting with `.`): it names the folder results/<id>/",
                    self.id.escape_debug()
                ),
            ));
        }
        if self.seeds == 0 {
            return Err(invalid("seeds", "must be at least 1"));
        }
        if self.steps == Some(0) {
            return Err(invalid("steps", "must be at least 1"));
        }
        if let Some(h) = self.step_size
            && !(h > 0.0 && h.is_finite())
        {
            return Err(invalid("step_size", "must be a finite number > 0"));
        }
        for (name, b) in &self.bounds {
            if !(b.min < b.max) || !b.min.is_finite() || !b.max.is_finite() {
                return Err(invalid(
                    format!("bounds.{name}"),
                    format!("min {} must be below max {} (both finite)", b.min, b.max),
                ));
            }
        }
        for (name, b) in &self.cost.comfort {
            if !(b.min < b.max) || !b.min.is_finite() || !b.max.is_finite() {
                return Err(invalid(
                    format!("cost.comfort.{name}"),
                    format!("min {} must be below max {} (both finite)", b.min, b.max),
                ));
            }
        }
        for (field, map) in [
            ("cost.target", &self.cost.target),
            ("initial", &self.initial),
        ] {
            if let Some((k, v)) = map.iter().find(|(_, v)| !v.is_finite()) {
                return Err(invalid(
                    format!("{field}.{k}"),
                    format!("{v} is not a finite number"),
                ));
            }
            if let Some((k, v)) = map.iter().find(|(_, v)| v.abs() > MAX_COST_MAGNITUDE) {
                return Err(invalid(
                    format!("{field}.{k}"),
                    format!("{v} is beyond +-{MAX_COST_MAGNITUDE:e}"),
                ));
            }
        }
        for (k, v) in &self.parameters {
            if let ParamValue::Number(x) = v
                && !x.is_finite()
            {
                return Err(invalid(
                    format!("parameters.{k}"),
                    format!("{x} is not a finite number"),
                ));
            }
        }
        validate_policy(&self.policy, "policy")?;
        if let Some(p) = &self.online.policy {
            validate_policy(p, "online.policy")?;
        }
        let c = &self.cost;
        for (field, map) in [
            ("cost.state_weights", &c.state_weights),
            ("cost.control_weights", &c.control_weights),
            ("cost.rate_weights", &c.rate_weights),
        ] {
            if let Some((k, v)) = map
                .iter()
                .find(|(_, v)| !(**v >= 0.0 && **v <= MAX_COST_MAGNITUDE))
            {
                return Err(invalid(
                    format!("{field}.{k}"),
                    format!("{v} must be a number in [0, {MAX_COST_MAGNITUDE:e}]"),
                ));
            }
        }
        if !(c.lambda_theta >= 0.0 && c.lambda_theta.is_finite()) {
            return Err(invalid("cost.lambda_theta", "must be a finite number >= 0"));
        }
        for (field, o) in [
            ("optimizer", Some(&self.optimizer)),
            ("online.optimizer", self.online.optimizer.as_ref()),
        ] {
            let Some(o) = o else { continue };
            if o.lr() > MAX_LR {
                return Err(invalid(
                    format!("{field}.schedule.lr"),
                    format!("{} is above {MAX_LR}", o.lr()),
                ));
            }
            if let crate::optim::Schedule::Exponential { floor, .. }
            | crate::optim::Schedule::Power { floor, .. } = o.schedule
                && !floor.is_finite()
            {
                return Err(invalid(
                    format!("{field}.schedule.floor"),
                    format!("{floor} is not a finite number"),
                ));
            }
            if let crate::optim::Schedule::Power { power, .. } = o.schedule
                && !power.is_finite()
            {
                return Err(invalid(
                    format!("{field}.schedule.power"),
                    format!("{power} is not a finite number"),
                ));
            }
        }
        for (key, v) in [
            ("limits.memory_mib", self.limits.memory_mib),
            ("limits.work", self.limits.work),
        ] {
            if !(v > 0.0) {
                return Err(invalid(key, format!("{v} must be a number > 0")));
            }
        }
        self.optimizer
            .validate()
            .map_err(|e| invalid(format!("optimizer.{}", e.field), e.reason))?;
        if let Some(o) = &self.online.optimizer {
            o.validate()
                .map_err(|e| invalid(format!("online.optimizer.{}", e.field), e.reason))?;
        }
        if self.online.episodes == 0 {
            return Err(invalid("online.episodes", "must be at least 1"));
        }
        if !(self.online.tolerance >= 0.0 && self.online.tolerance.is_finite()) {
            return Err(invalid("online.tolerance", "must be a finite number >= 0"));
        }
        if self.receding.horizon == 0 {
            return Err(invalid("receding.horizon", "must be at least 1"));
        }
        if self.receding.control_horizon == Some(0) {
            return Err(invalid("receding.control_horizon", "must be at least 1"));
        }
        if !(self.receding.terminal_weight >= 0.0 && self.receding.terminal_weight.is_finite()) {
            return Err(invalid(
                "receding.terminal_weight",
                "must be a finite number >= 0",
            ));
        }
        if !(self.sensitivity.rel_step > 0.0 && self.sensitivity.rel_step < 1.0) {
            return Err(invalid("sensitivity.rel_step", "must be in (0, 1)"));
        }
        for (k, v) in &self.model_parameters {
            if let ParamValue::Number(x) = v
                && !x.is_finite()
            {
                return Err(invalid(
                    format!("model_parameters.{k}"),
                    format!("{x} is not a finite number"),
                ));
            }
        }
        crate::problem::validate(self)
    }

    /// Checks names against the plant's `states` and `controls` (with their
    /// declared bounds, `None` when the plant gives none) and resolves
    /// everything to indices.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // rejects NaN too
    pub fn resolve(
        &self,
        states: &[String],
        controls: &[String],
        declared: &[(Option<f64>, Option<f64>)],
    ) -> Result<Resolved, ConfigError> {
        self.validate()?;
        let find = |field: &str, kind: &'static str, name: &str, list: &[String]| {
            list.iter()
                .position(|s| s == name)
                .ok_or_else(|| ConfigError::UnknownName {
                    field: field.to_string(),
                    kind,
                    name: name.to_string(),
                    available: list.join(", "),
                })
        };
        let state = |field: &str, name: &str| find(field, "state", name, states);
        let control = |field: &str, name: &str| find(field, "control", name, controls);

        let (n, m) = (states.len(), controls.len());
        let mut target = vec![0.0; n];
        let mut q = vec![0.0; n];
        if self.cost.target.is_empty() && !self.reference.is_given() && self.mode != Mode::Classical
        {
            return Err(invalid(
                "cost.target",
                format!(
                    "no target given (give one per state to control; the plant's states: {})",
                    states.join(", ")
                ),
            ));
        }
        for (name, v) in &self.cost.target {
            let i = state("cost.target", name)?;
            target[i] = *v;
            q[i] = 1.0;
        }
        for (name, v) in &self.cost.state_weights {
            q[state("cost.state_weights", name)?] = *v;
        }
        let mut r = vec![0.0; m];
        for (name, v) in &self.cost.control_weights {
            r[control("cost.control_weights", name)?] = *v;
        }
        let mut rd = vec![0.0; m];
        for (name, v) in &self.cost.rate_weights {
            rd[control("cost.rate_weights", name)?] = *v;
        }
        let mut u_min = Vec::with_capacity(m);
        let mut u_max = Vec::with_capacity(m);
        for (j, name) in controls.iter().enumerate() {
            let (lo, hi) = match self.bounds.get(name) {
                Some(b) => (Some(b.min), Some(b.max)),
                None => declared.get(j).copied().unwrap_or((None, None)),
            };
            let (Some(lo), Some(hi)) = (lo.filter(|v| v.is_finite()), hi.filter(|v| v.is_finite()))
            else {
                return Err(invalid(
                    format!("bounds.{name}"),
                    "the plant declares no finite min/max for this control: give --bounds \
                     <name>=MIN:MAX or bounds.<name> = { min = .., max = .. }",
                ));
            };
            if !(lo < hi) {
                return Err(invalid(
                    format!("bounds.{name}"),
                    format!("min {lo} must be below max {hi}"),
                ));
            }
            u_min.push(lo);
            u_max.push(hi);
        }
        for name in self.bounds.keys() {
            control("bounds", name)?;
        }
        let u_scale = u_min
            .iter()
            .zip(&u_max)
            .map(|(a, b): (&f64, &f64)| a.abs().max(b.abs()))
            .collect();
        let p = self.mode_policy();
        let encoded: Vec<usize> = if p.encoded.is_empty() {
            (0..n).collect()
        } else {
            p.encoded
                .iter()
                .map(|s| state("policy.encoded", s))
                .collect::<Result<_, _>>()?
        };
        if encoded.len() > p.qubits {
            return Err(invalid(
                "policy.qubits",
                format!("{} qubits cannot encode {} states", p.qubits, encoded.len()),
            ));
        }
        if m > p.qubits {
            return Err(invalid(
                "policy.qubits",
                format!("{} qubits cannot read out {} controls", p.qubits, m),
            ));
        }
        let fill = |v: &[f64], field: &str, d: f64| -> Result<Vec<f64>, ConfigError> {
            if v.is_empty() {
                Ok(vec![d; encoded.len()])
            } else if v.len() == encoded.len() {
                Ok(v.to_vec())
            } else {
                Err(invalid(
                    field,
                    format!("needs {} values, one per encoded state", encoded.len()),
                ))
            }
        };
        let offset = fill(&p.offset, "policy.offset", 0.0)?;
        let scale = fill(&p.scale, "policy.scale", 1.0)?;
        let comfort = self
            .cost
            .comfort
            .iter()
            .map(|(name, b)| Ok((state("cost.comfort", name)?, *b)))
            .collect::<Result<_, ConfigError>>()?;
        let initial = self
            .initial
            .iter()
            .map(|(name, v)| Ok((state("initial", name)?, *v)))
            .collect::<Result<_, ConfigError>>()?;
        Ok(Resolved {
            cost: QuadraticCost {
                target,
                q,
                r,
                rd,
                u_scale,
            },
            encoded,
            offset,
            scale,
            u_min,
            u_max,
            comfort,
            initial,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    const ROOM: &str = r#"
id = "room"
[policy]
qubits = 6
encoded = ["T1", "T2", "T3"]
offset = [22.0, 22.0, 22.0]
scale = [5.0, 5.0, 5.0]
[cost]
target = { T1 = 22.0, T2 = 22.0, T3 = 22.0 }
control_weights = { P1 = 0.01, P2 = 0.01, P3 = 0.01 }
rate_weights = { P1 = 0.005, P2 = 0.005, P3 = 0.005 }
comfort = { T1 = { min = 20.0, max = 24.0 } }
"#;

    fn room_bounds() -> Vec<(Option<f64>, Option<f64>)> {
        vec![(Some(0.0), Some(10.0)); 3]
    }

    #[test]
    fn room_resolves_to_the_plants_md_cost() {
        let e = Experiment::parse(ROOM, "room.toml").unwrap();
        assert_eq!(e.mode, Mode::Receding);
        let r = e
            .resolve(
                &names(&["T1", "T2", "T3"]),
                &names(&["P1", "P2", "P3"]),
                &room_bounds(),
            )
            .unwrap();
        assert_eq!(r.cost.target, vec![22.0; 3]);
        assert_eq!(r.cost.q, vec![1.0; 3]);
        assert_eq!(r.cost.r, vec![0.01; 3]);
        assert_eq!(r.cost.rd, vec![0.005; 3]);
        assert_eq!(r.cost.u_scale, vec![10.0; 3]);
        assert_eq!(r.encoded, vec![0, 1, 2]);
        assert_eq!(r.comfort.len(), 1);
    }

    #[test]
    fn the_default_is_the_empty_file() {
        let e = Experiment::default();
        assert_eq!(
            (e.seeds, e.mode, e.receding.horizon),
            (1, Mode::Receding, 10)
        );
        assert!(e.validate().is_ok());
    }

    #[test]
    fn unknown_keys_are_rejected_with_their_name() {
        let err = Experiment::parse("[policy]\nqbits = 3\n", "x.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("qbits") && err.contains("x.toml"), "{err}");
        let err = Experiment::parse("horizon = 3\n", "x.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("horizon"), "{err}");
    }

    #[test]
    fn unknown_names_list_what_the_plant_has() {
        let mut e = Experiment::parse(ROOM, "room.toml").unwrap();
        e.cost.target.insert("T4".into(), 1.0);
        let err = e
            .resolve(
                &names(&["T1", "T2", "T3"]),
                &names(&["P1", "P2", "P3"]),
                &room_bounds(),
            )
            .unwrap_err()
            .to_string();
        assert_eq!(
            err,
            "cost.target: the plant has no state named `T4` (its states: T1, T2, T3)"
        );
    }

    #[test]
    fn inverted_bounds_are_rejected() {
        let mut e = Experiment::parse(ROOM, "room.toml").unwrap();
        e.bounds.insert(
            "P2".into(),
            Band {
                min: 10.0,
                max: 0.0,
            },
        );
        let err = e.validate().unwrap_err().to_string();
        assert!(
            err.starts_with("bounds.P2: min 10 must be below max 0"),
            "{err}"
        );
        let e = Experiment::parse(ROOM, "room.toml").unwrap();
        let err = e
            .resolve(
                &names(&["T1", "T2", "T3"]),
                &names(&["P1", "P2", "P3"]),
                &[
                    (Some(0.0), Some(10.0)),
                    (Some(5.0), Some(1.0)),
                    (Some(0.0), Some(10.0)),
                ],
            )
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("bounds.P2: min 5 must be below max 1"),
            "{err}"
        );
    }

    #[test]
    fn non_finite_values_and_bad_ids_are_refused_by_name() {
        let base = Experiment::parse(ROOM, "room.toml").unwrap();
        type Change = Box<dyn Fn(&mut Experiment)>;
        let cases: Vec<(Change, &str)> = vec![
            (Box::new(|e| e.id = "../x".into()), "id"),
            (Box::new(|e| e.id = "/abs".into()), "id"),
            (Box::new(|e| e.id = ".hidden".into()), "id"),
            (
                Box::new(|e| {
                    e.cost.target.insert("T1".into(), f64::NAN);
                }),
                "cost.target.T1",
            ),
            (
                Box::new(|e| {
                    e.cost.target.insert("T2".into(), f64::INFINITY);
                }),
                "cost.target.T2",
            ),
            (
                Box::new(|e| {
                    e.cost.control_weights.insert("P1".into(), f64::INFINITY);
                }),
                "cost.control_weights.P1",
            ),
            (
                Box::new(|e| e.optimizer.set_lr(1e308)),
                "optimizer.schedule.lr",
            ),
            (
                Box::new(|e| {
                    e.parameters
                        .insert("R".into(), ParamValue::Number(f64::INFINITY));
                }),
                "parameters.R",
            ),
        ];
        for (change, field) in cases {
            let mut e = base.clone();
            change(&mut e);
            let err = e.validate().unwrap_err().to_string();
            assert!(err.starts_with(&format!("{field}: ")), "{field}: {err}");
        }
        let err = Experiment::parse("[cost]\ntarget = { T1 = 1e309 }\n", "x.toml")
            .map(|e| e.validate())
            .map_or_else(|e| e.to_string(), |r| r.unwrap_err().to_string());
        assert!(
            err.contains("x.toml") || err.starts_with("cost.target.T1"),
            "{err}"
        );
    }

    #[test]
    fn keys_are_found_by_line_and_configs_read_bounded() {
        let line = key_line(ROOM, &["cost", "target", "T2"]);
        assert_eq!(line, Some(9));
        assert_eq!(key_line(ROOM, &["cost", "target", "T9"]), None);
        let err = read_bounded(Path::new("/dev/zero"), MAX_CONFIG_BYTES)
            .unwrap_err()
            .to_string();
        assert!(err.contains("larger than 1048576 bytes"), "{err}");
    }

    /// Every key path of `v` (tables walked, leaves and empty tables kept).
    fn key_paths(prefix: &str, v: &serde_json::Value, out: &mut Vec<String>) {
        match v {
            serde_json::Value::Object(m) if !m.is_empty() => {
                for (k, v) in m {
                    let path = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    key_paths(&path, v, out);
                }
            }
            _ => out.push(prefix.to_string()),
        }
    }

    #[test]
    fn the_configuration_reference_lists_every_key() {
        use crate::optim::{Clip, OptimizerConfig, Rule, Schedule};
        // Every key the serde types accept: the default experiment with the
        // optional tables present, and every variant of each tagged table.
        let mut samples = Vec::new();
        let mut e = Experiment {
            steps: Some(1),
            step_size: Some(0.1),
            ..Experiment::default()
        };
        e.online.policy = Some(PolicySettings::default());
        e.online.optimizer = Some(OptimizerConfig::default());
        // The problem sections, present (they are left out at their defaults).
        e.reference.file = Some("ref.csv".into());
        e.disturbance.file = Some("dist.csv".into());
        e.constraints.weight = 1.0;
        e.estimation.enabled = true;
        e.scenario.fmu = Some("plant.fmu".into());
        samples.push(e.clone());
        let rules = [
            Rule::Sgd { momentum: 0.9 },
            Rule::Rmsprop {
                decay: 0.9,
                eps: 1e-8,
            },
        ];
        let schedules = [
            Schedule::Exponential {
                lr: 0.1,
                decay: 0.9,
                floor: 0.0,
            },
            Schedule::Power {
                lr: 0.1,
                power: 1.0,
                floor: 0.0,
            },
        ];
        for (i, rule) in rules.into_iter().enumerate() {
            let mut x = e.clone();
            x.optimizer.rule = rule;
            x.optimizer.schedule = schedules[i].clone();
            x.optimizer.clip = if i == 0 {
                Clip::Value { max: 1.0 }
            } else {
                Clip::Norm { max: 1.0 }
            };
            x.policy.init = Init::Ramp { step: 0.1 };
            samples.push(x);
        }
        let mut x = e.clone();
        x.optimizer.schedule = Schedule::Spsa {
            a: Some(0.1),
            stability: 1.0,
            alpha: 0.602,
        };
        samples.push(x);
        let mut keys = Vec::new();
        for s in &samples {
            key_paths("", &serde_json::to_value(s).unwrap(), &mut keys);
        }
        keys.sort();
        keys.dedup();
        let doc = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/configuration.md"),
        )
        .unwrap();
        let missing: Vec<&String> = keys
            .iter()
            .filter(|k| {
                // online.policy.* and online.optimizer.* take the keys of
                // [policy] and [optimizer].
                let k = k
                    .strip_prefix("online.")
                    .filter(|r| r.starts_with("policy.") || r.starts_with("optimizer."))
                    .unwrap_or(k);
                !doc.contains(&format!("| `{k}` |"))
            })
            .collect();
        assert!(
            missing.is_empty(),
            "docs/configuration.md lacks {missing:?}"
        );
        assert!(keys.len() > 60, "{keys:?}");
    }

    #[test]
    fn validate_names_fields() {
        let base = Experiment::parse(ROOM, "room.toml").unwrap();
        type Change = Box<dyn Fn(&mut Experiment)>;
        let cases: Vec<(Change, &str)> = vec![
            (Box::new(|e| e.seeds = 0), "seeds"),
            (Box::new(|e| e.policy.layers = 0), "policy.layers"),
            (
                Box::new(|e| e.policy.scale = vec![1.0, 0.0, 1.0]),
                "policy.scale",
            ),
            (Box::new(|e| e.policy.offset = vec![1.0]), "policy.offset"),
            (Box::new(|e| e.policy.shots = 100), "policy.gradient"),
            (Box::new(|e| e.receding.horizon = 0), "receding.horizon"),
            (
                Box::new(|e| {
                    e.cost.target.insert("T1".into(), -1e308);
                }),
                "cost.target.T1",
            ),
            (
                Box::new(|e| {
                    e.cost.state_weights.insert("T2".into(), 1e308);
                }),
                "cost.state_weights.T2",
            ),
            (
                Box::new(|e| e.receding.control_horizon = Some(0)),
                "receding.control_horizon",
            ),
            (
                Box::new(|e| e.optimizer.set_lr(0.0)),
                "optimizer.schedule.lr",
            ),
            (
                Box::new(|e| {
                    e.cost.control_weights.insert("P1".into(), -1.0);
                }),
                "cost.control_weights.P1",
            ),
        ];
        for (change, field) in cases {
            let mut e = base.clone();
            change(&mut e);
            let err = e.validate().unwrap_err().to_string();
            assert!(err.starts_with(&format!("{field}: ")), "{field}: {err}");
        }
    }
}
