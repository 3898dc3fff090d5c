//! The settings tables of an experiment: the loop, the circuit policy,
//! parameters, bands, the cost and the sensitivities.

use super::*;
use crate::sensitivity::Differences;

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
    /// The circuit design: `qubit-per-state` (the default), `amplitude`
    /// or `blocks` (README, Scale).
    #[serde(default)]
    pub design: Design,
    /// `blocks`: zones per block k. Default 4.
    #[serde(default = "four")]
    pub block: usize,
    /// `blocks`: neighbour zones encoded on either side h. Default 1.
    #[serde(default = "one")]
    pub halo: usize,
    /// `blocks`: one parameter set for every block. Default false.
    #[serde(default)]
    pub shared: bool,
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
            design: Design::default(),
            block: 4,
            halo: 1,
            shared: false,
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
