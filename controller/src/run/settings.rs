//! The settings of the main job, one per flag ([`Settings`]) and how they become an
//! [`Experiment`]: the config (`<fmu stem>.toml` beside the FMU, or
//! `--config`) loaded, every flag applied on top of it and checked, each
//! key remembered as set by a flag or by the file (and its line), so that
//! an error names the one the user wrote ([`resolve`], [`Loaded`]). The CLI
//! fills [`Settings`] from its flags, the Python package from keywords.

use std::path::{Path, PathBuf};

use fmu::desc::{Causality, ModelDescription};

use super::error::{Context, RunError, bail};
use crate::experiment::{ActionMap, Band, ConfigError, Experiment, GradientMethod, Mode};
use crate::mpc::runner::{PlantInfo, mode_name};
use crate::optim::Rule;
use crate::run::plant::{self, PlantError};

/// The action map, as a flag value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MapArg {
    /// u = u_min + (z + 1)/2 (u_max - u_min).
    Scale,
    /// u = clip(z, u_min, u_max) (the paper's).
    Clip,
}

/// The optimiser, as a flag value (its hyper-parameters keep their defaults).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OptimizerArg {
    /// Adam (0.9, 0.999, 1e-8).
    Adam,
    /// SGD with momentum 0.9.
    Sgd,
    /// RMSprop (decay 0.9).
    Rmsprop,
}

/// A switch given as `on` or `off`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Switch {
    /// On.
    On,
    /// Off.
    Off,
}

/// Flags of the main job (no subcommand).
#[derive(Debug, Default, clap::Args)]
#[command(after_help = "\
Examples:
  qimpc-cosim --fmu models/room.fmu
  qimpc-cosim --fmu models/room.fmu --mode online --map clip --seeds 5
  qimpc-cosim --fmu plant.fmu --states x --controls u --target x=2 --bounds u=-1:1 --mode online
  qimpc-cosim --fmu models/room.fmu --mode online --init-policy results/room/receding/latest/policy.json

Settings come from <fmu stem>.toml beside the FMU (or --config); every flag \
overrides its setting (docs/configuration.md lists every key). In online \
mode --layers, --qubits, --map, --shots, --epsilon, --optimizer and --lr set \
online.policy.* / online.optimizer.* when the config has them. Results go to \
a new folder results/<id>/<mode>/<run-id>/ (results/<id>/<mode>/latest links \
to the newest), or --out DIR (refused if it holds anything, unless --overwrite). \
Exit status: 0 done, 1 the run failed (partial results are written), 2 bad \
input, 130 interrupted by Ctrl-C (143 by SIGTERM; partial results written).")]
pub struct Settings {
    /// The plant: an FMI 2.0 Co-Simulation or Model Exchange FMU (.fmu or
    /// extracted folder).
    #[arg(long, value_name = "FMU")]
    pub fmu: Option<PathBuf>,
    /// The FMI interface of the plant and model FMUs: cs (Co-Simulation) or
    /// me (Model Exchange, integrated by the host) [default: cs where the FMU
    /// offers it, else me].
    #[arg(long, value_name = "cs|me", value_parser = ["cs", "me"])]
    pub interface: Option<String>,
    /// The integrator for Model Exchange: euler (fixed step = --solver-step),
    /// tsit45 (explicit 5(4)), bdf or esdirk34 (stiff) [default: bdf].
    #[arg(long, value_name = "NAME", default_value = "bdf", value_parser = fmu::host::Solver::NAMES)]
    pub solver: String,
    /// Relative tolerance of the Model Exchange integrators [default 1e-5].
    #[arg(long, value_name = "TOL")]
    pub relative_tolerance: Option<f64>,
    /// The fixed step of --solver euler in s [default: one step per
    /// communication step].
    #[arg(long, value_name = "H")]
    pub solver_step: Option<f64>,
    /// The experiment TOML (default: the .toml of the same name beside the FMU, if any).
    #[arg(long, value_name = "TOML")]
    pub config: Option<PathBuf>,
    /// A different FMU as the prediction model (default: a second instance of the plant).
    #[arg(long, value_name = "FMU")]
    pub model: Option<PathBuf>,
    /// The loop [config: mode; default: receding].
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// Prediction horizon N, receding and classical [config: receding.horizon].
    #[arg(long, value_name = "N")]
    pub horizon: Option<usize>,
    /// Optimiser steps per control step, receding [config: receding.iterations].
    #[arg(long, value_name = "K")]
    pub iterations: Option<usize>,
    /// Optimiser steps at the first control step, receding; 0: --iterations
    /// [config: receding.warmup_iterations].
    #[arg(long, value_name = "K")]
    pub warmup: Option<usize>,
    /// Circuit layers L [config: policy.layers; online.policy.layers in online mode].
    #[arg(long, value_name = "L")]
    pub layers: Option<usize>,
    /// Qubits n [config: policy.qubits; online.policy.qubits in online mode].
    #[arg(long, value_name = "N")]
    pub qubits: Option<usize>,
    /// Action map from readouts to controls [config: policy.map; online.policy.map in online mode].
    #[arg(long, value_enum)]
    pub map: Option<MapArg>,
    /// Shots per circuit execution, 0: exact expectation values [config:
    /// policy.shots; online.policy.shots in online mode].
    #[arg(long, value_name = "M", conflicts_with_all = ["epsilon", "delta"])]
    pub shots: Option<u64>,
    /// Accuracy of each readout: shots M from Hoeffding's bound (with --delta).
    #[arg(long, requires = "delta", allow_negative_numbers = true)]
    pub epsilon: Option<f64>,
    /// Failure probability of --epsilon.
    #[arg(long, requires = "epsilon", allow_negative_numbers = true)]
    pub delta: Option<f64>,
    /// Number of seeds 0..K, run in parallel [config: seeds; default: 1; classical: 1
    /// unless given here].
    #[arg(long, value_name = "K")]
    pub seeds: Option<usize>,
    /// The optimiser's update rule [config: optimizer.rule; online.optimizer.rule in online mode].
    #[arg(long, value_enum)]
    pub optimizer: Option<OptimizerArg>,
    /// Initial learning rate [config: optimizer.schedule.lr; online.optimizer.schedule.lr in
    /// online mode].
    #[arg(long, allow_negative_numbers = true)]
    pub lr: Option<f64>,
    /// Control steps T [config: steps; default: the FMU's stopTime / stepSize].
    #[arg(long, value_name = "T")]
    pub steps: Option<usize>,
    /// Communication step h in s [config: step_size; default: the FMU's stepSize].
    #[arg(long, value_name = "H", allow_negative_numbers = true)]
    pub step_size: Option<f64>,
    /// Episodes of online mode [config: online.episodes].
    #[arg(long, value_name = "E")]
    pub episodes: Option<usize>,
    /// Start from a saved policy (a policy.json of an earlier run): its
    /// circuit, normalisation, action map, bounds and parameters; online
    /// and receding.
    #[arg(long, value_name = "JSON")]
    pub init_policy: Option<PathBuf>,
    /// Set by `evaluate`: the policy stays frozen.
    #[arg(skip)]
    pub evaluate: bool,
    /// Output folder (default: a new folder results/ID/MODE/RUN-ID/ per run,
    /// RUN-ID the UTC start time and a suffix, with results/ID/MODE/latest
    /// linked to the newest). A DIR that holds anything is refused unless
    /// --overwrite.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// With --out: replace the earlier result set in DIR (only a folder a
    /// run wrote: its summary.json and files; anything else is refused).
    #[arg(long, requires = "out")]
    pub overwrite: bool,
    /// The controls: Real inputs of the FMU, comma separated [config: controls; default: all].
    #[arg(long, value_delimiter = ',', value_name = "NAMES")]
    pub controls: Vec<String>,
    /// The states: Real outputs of the FMU, comma separated [config: states; default: all].
    #[arg(long, value_delimiter = ',', value_name = "NAMES")]
    pub states: Vec<String>,
    /// Targets x* as name=value,...; each replaces that state's target only
    /// [config: cost.target].
    #[arg(long, value_delimiter = ',', value_name = "NAME=VALUE")]
    pub target: Vec<String>,
    /// Control bounds as name=min:max,..., overriding the FMU's min/max
    /// [config: bounds].
    #[arg(long, value_delimiter = ',', value_name = "NAME=MIN:MAX")]
    pub bounds: Vec<String>,
    /// Cost weights as name=value,...: q of a state, r of a control
    /// [config: cost.state_weights, cost.control_weights].
    #[arg(long, value_delimiter = ',', value_name = "NAME=VALUE")]
    pub weights: Vec<String>,
    /// Weights rd on the control changes as name=value,... [config: cost.rate_weights].
    #[arg(long, value_delimiter = ',', value_name = "NAME=VALUE")]
    pub rate_weights: Vec<String>,
    /// Comfort bands of states as name=min:max,... (reported: time outside)
    /// [config: cost.comfort].
    #[arg(long, value_delimiter = ',', value_name = "NAME=MIN:MAX")]
    pub comfort: Vec<String>,
    /// FMU parameters as name=value,... set before initialization [config: parameters].
    #[arg(long, value_delimiter = ',', value_name = "NAME=VALUE")]
    pub param: Vec<String>,
    /// Parameters of the prediction model only, as name=value,... (a
    /// plant/model mismatch) [config: model_parameters].
    #[arg(long, value_delimiter = ',', value_name = "NAME=VALUE")]
    pub model_param: Vec<String>,
    /// A time-varying reference: an FMI cross-check CSV, `time` first, then
    /// columns named after states (linear, held after the last row)
    /// [config: reference.file].
    #[arg(long, value_name = "FILE")]
    pub reference: Option<PathBuf>,
    /// Measured disturbances: a CSV whose columns name FMU inputs that are
    /// not controls, or tunable parameters, set on the plant before every
    /// step [config: disturbance.file].
    #[arg(long, value_name = "FILE")]
    pub disturbance: Option<PathBuf>,
    /// What the prediction model is told of the disturbances: the table
    /// (exact), the current value held (persistence), or nothing (none)
    /// [config: disturbance.forecast].
    #[arg(long, value_enum, value_name = "FORECAST")]
    pub forecast: Option<crate::problem::Forecast>,
    /// State constraints as name=min:max,... (either end may be empty:
    /// T1=20:) [config: constraints.bounds].
    #[arg(long, value_delimiter = ',', value_name = "NAME=MIN:MAX")]
    pub constraint: Vec<String>,
    /// Offset-free MPC (on): estimate a constant state disturbance from
    /// the one-step prediction error and predict with it; off: predict with
    /// the model alone [config: estimation.enabled].
    #[arg(long, value_enum, value_name = "on|off")]
    pub estimation: Option<Switch>,
    /// Lift the size limits (`[limits]` in the config; docs/configuration.md)
    /// up to 30 qubits and the machine's physical memory.
    #[arg(long)]
    pub allow_large: bool,
    /// Print the resolved configuration (TOML: the config, the flags and
    /// what the FMU gives) and exit.
    #[arg(long)]
    pub print_config: bool,
    /// No progress bar, no header line: only the table, warnings off.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Parses `name=value`.
fn name_value(s: &str, flag: &str) -> Result<(String, String), RunError> {
    let (k, v) = s
        .split_once('=')
        .with_context(|| format!("{flag}: `{s}` is not name=value"))?;
    Ok((k.trim().to_string(), v.trim().to_string()))
}

/// Parses a finite number given to `flag` for `name`.
fn finite(v: &str, flag: &str, name: &str) -> Result<f64, RunError> {
    let x: f64 = v
        .parse()
        .with_context(|| format!("{flag}: `{v}` (for {name}) is not a number"))?;
    if !x.is_finite() {
        bail!("{flag}: `{v}` (for {name}) is not a finite number");
    }
    Ok(x)
}

/// Parses `name=min:max` into a band.
fn name_band(s: &str, flag: &str) -> Result<(String, Band), RunError> {
    let (k, v) = name_value(s, flag)?;
    let (lo, hi) = v
        .split_once(':')
        .with_context(|| format!("{flag}: `{s}` is not name=min:max"))?;
    let band = Band {
        min: finite(lo.trim(), flag, &k)?,
        max: finite(hi.trim(), flag, &k)?,
    };
    if band.min >= band.max {
        bail!(
            "{flag}: for {k}, min {} must be below max {}",
            band.min,
            band.max
        );
    }
    Ok((k, band))
}

/// An experiment loaded from its config and with the flags applied.
#[derive(Debug)]
pub struct Loaded {
    /// The experiment.
    pub experiment: Experiment,
    /// The config file read, if any.
    pub config: Option<PathBuf>,
    /// Its text (to point at a key's line).
    pub text: Option<String>,
    /// The TOML keys that flags set (`seeds`, `cost.target.T1`, ...).
    pub flagged: Vec<String>,
    /// Where a config was looked for and not found (without `--config`).
    pub tried: Vec<PathBuf>,
}

impl Loaded {
    /// Where the key `path` is: `room.toml:12` (or `room.toml` when the
    /// line is unknown); `None` without a config file.
    pub fn place(&self, path: &[&str]) -> Option<String> {
        let file = self.config.as_ref()?.display().to_string();
        let text = self.text.as_deref()?;
        Some(match crate::experiment::key_line(text, path) {
            Some(line) => format!("{file}:{line}"),
            None => file,
        })
    }
}

/// The flag that sets the TOML key `key` (in the selected mode), if given.
pub fn flag_of(args: &Settings, key: &str) -> Option<&'static str> {
    let key = key
        .strip_prefix("online.")
        .filter(|k| k.starts_with("policy."))
        .unwrap_or(key);
    let given = |b: bool, f: &'static str| b.then_some(f);
    match key {
        "seeds" => given(args.seeds.is_some(), "--seeds"),
        "steps" => given(args.steps.is_some(), "--steps"),
        "policy.qubits" => given(args.qubits.is_some(), "--qubits"),
        "policy.layers" => given(args.layers.is_some(), "--layers"),
        "policy.shots" => given(args.shots.is_some(), "--shots")
            .or(given(args.epsilon.is_some(), "--epsilon/--delta")),
        "receding.horizon" => given(args.horizon.is_some(), "--horizon"),
        "receding.iterations" => given(args.iterations.is_some(), "--iterations"),
        "receding.warmup_iterations" => given(args.warmup.is_some(), "--warmup"),
        "online.episodes" => given(args.episodes.is_some(), "--episodes"),
        _ => None,
    }
}

/// Refuses the flags that the selected mode does not use.
fn check_mode_flags(args: &Settings, mode: Mode) -> Result<(), RunError> {
    use Mode::{Classical, Online, Receding};
    let circuit: &[Mode] = &[Online, Receding];
    let flags: [(bool, &str, &[Mode]); 12] = [
        (args.init_policy.is_some(), "--init-policy", circuit),
        (args.horizon.is_some(), "--horizon", &[Receding, Classical]),
        (args.iterations.is_some(), "--iterations", &[Receding]),
        (args.warmup.is_some(), "--warmup", &[Receding]),
        (args.episodes.is_some(), "--episodes", &[Online]),
        (args.layers.is_some(), "--layers", circuit),
        (args.qubits.is_some(), "--qubits", circuit),
        (args.map.is_some(), "--map", circuit),
        (args.shots.is_some(), "--shots", circuit),
        (args.epsilon.is_some(), "--epsilon", circuit),
        (args.optimizer.is_some(), "--optimizer", circuit),
        (args.lr.is_some(), "--lr", circuit),
    ];
    if let Some((_, flag, modes)) = flags
        .iter()
        .find(|(given, _, modes)| *given && !modes.contains(&mode))
    {
        let names: Vec<&str> = modes.iter().map(|m| mode_name(*m)).collect();
        bail!(
            "{flag} does nothing in {} mode (it is for {} mode): drop it, or choose the mode with --mode",
            mode_name(mode),
            names.join(" and ")
        );
    }
    Ok(())
}

/// Loads the experiment for `fmu` and applies the flags.
pub fn resolve(args: &Settings, fmu: &Path) -> Result<Loaded, RunError> {
    let mut tried = Vec::new();
    let config = match &args.config {
        Some(c) => Some(c.clone()),
        None => {
            let beside = fmu.with_extension("toml");
            if beside.is_file() {
                Some(beside)
            } else {
                tried.push(beside);
                None
            }
        }
    };
    let text = config.as_deref().map(Experiment::read).transpose()?;
    let mut e = match (&config, &text) {
        (Some(path), Some(text)) => {
            let mut e = Experiment::parse(text, &path.display().to_string())?;
            e.anchor_files(path);
            e
        }
        _ => Experiment::default(),
    };
    if e.id.is_empty() {
        // The FMU's file name, made a plain name (it names a folder).
        let stem: String = fmu
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.') {
                    c
                } else {
                    '_'
                }
            })
            .take(64)
            .collect();
        let stem = stem.trim_start_matches('.');
        e.id = if stem.is_empty() {
            "plant".into()
        } else {
            stem.into()
        };
    }
    if let Some(m) = args.mode {
        e.mode = m;
    }
    check_mode_flags(args, e.mode)?;
    if (e.mode == Mode::Classical || args.evaluate) && args.seeds.is_none() {
        // The classical NMPC and an exact frozen policy are deterministic:
        // more seeds repeat one run.
        e.seeds = 1;
    }
    if let Some(h) = args.horizon {
        e.receding.horizon = h;
    }
    if let Some(i) = args.iterations {
        e.receding.iterations = i;
    }
    if let Some(w) = args.warmup {
        e.receding.warmup_iterations = w;
    }
    if let Some(l) = args.layers {
        e.mode_policy_mut().layers = l;
    }
    if let Some(q) = args.qubits {
        e.mode_policy_mut().qubits = q;
    }
    if let Some(m) = args.map {
        e.mode_policy_mut().map = match m {
            MapArg::Scale => ActionMap::Scale,
            MapArg::Clip => ActionMap::Clip,
        };
    }
    let shots = match (args.shots, args.epsilon, args.delta) {
        (Some(s), _, _) => Some(s),
        (None, Some(eps), Some(delta)) => {
            Some(crate::shots::hoeffding_shots(eps, delta).context("--epsilon/--delta")?)
        }
        _ => None,
    };
    if let Some(s) = shots {
        let p = e.mode_policy_mut();
        p.shots = s;
        if s > 0 && p.gradient == GradientMethod::Adjoint {
            p.gradient = GradientMethod::ParameterShift;
        }
    }
    if let Some(k) = args.seeds {
        e.seeds = k;
    }
    if let Some(t) = args.steps {
        e.steps = Some(t);
    }
    if let Some(h) = args.step_size {
        if !(h > 0.0 && h.is_finite()) {
            bail!("--step-size: {h} is not a finite number > 0");
        }
        e.step_size = Some(h);
    }
    if let Some(n) = args.episodes {
        e.online.episodes = n;
    }
    let opt = e.mode_optimizer_mut();
    if let Some(rule) = args.optimizer {
        opt.rule = match rule {
            OptimizerArg::Adam => Rule::default(),
            OptimizerArg::Sgd => Rule::Sgd { momentum: 0.9 },
            OptimizerArg::Rmsprop => Rule::Rmsprop {
                decay: 0.9,
                eps: 1e-8,
            },
        };
    }
    if let Some(lr) = args.lr {
        if !(lr > 0.0 && lr <= crate::experiment::MAX_LR) {
            bail!(
                "--lr: {lr} is not a learning rate (a number in (0, {}])",
                crate::experiment::MAX_LR
            );
        }
        opt.set_lr(lr);
    }
    if !args.states.is_empty() {
        e.states = args.states.clone();
    }
    if !args.controls.is_empty() {
        e.controls = args.controls.clone();
    }
    for t in &args.target {
        let (k, v) = name_value(t, "--target")?;
        let v = finite(&v, "--target", &k)?;
        e.cost.target.insert(k, v);
    }
    for b in &args.bounds {
        let (k, band) = name_band(b, "--bounds")?;
        e.bounds.insert(k, band);
    }
    for b in &args.comfort {
        let (k, band) = name_band(b, "--comfort")?;
        e.cost.comfort.insert(k, band);
    }
    for w in &args.rate_weights {
        let (k, v) = name_value(w, "--rate-weights")?;
        let v = finite(&v, "--rate-weights", &k)?;
        e.cost.rate_weights.insert(k, v);
    }
    for p in &args.param {
        let (k, v) = name_value(p, "--param")?;
        let value = match v.as_str() {
            "true" => crate::experiment::ParamValue::Bool(true),
            "false" => crate::experiment::ParamValue::Bool(false),
            _ => match v.parse::<f64>() {
                Ok(x) if !x.is_finite() => {
                    bail!("--param: `{v}` (for {k}) is not a finite number")
                }
                Ok(x) => crate::experiment::ParamValue::Number(x),
                Err(_) => crate::experiment::ParamValue::Text(v),
            },
        };
        e.parameters.insert(k, value);
    }
    for p in &args.model_param {
        let (k, v) = name_value(p, "--model-param")?;
        let value = match v.parse::<f64>() {
            Ok(x) if !x.is_finite() => {
                bail!("--model-param: `{v}` (for {k}) is not a finite number")
            }
            Ok(x) => crate::experiment::ParamValue::Number(x),
            Err(_) => crate::experiment::ParamValue::Text(v),
        };
        e.model_parameters.insert(k, value);
    }
    if let Some(f) = &args.reference {
        e.reference = crate::problem::TableSettings {
            file: Some(f.clone()),
            ..Default::default()
        };
    }
    if let Some(f) = &args.disturbance {
        e.disturbance.file = Some(f.clone());
        e.disturbance.time.clear();
        e.disturbance.values.clear();
    }
    if let Some(f) = args.forecast {
        e.disturbance.forecast = f;
    }
    for c in &args.constraint {
        let (k, v) = name_value(c, "--constraint")?;
        let (lo, hi) = v
            .split_once(':')
            .with_context(|| format!("--constraint: `{c}` is not name=min:max"))?;
        let end = |x: &str| -> Result<Option<f64>, RunError> {
            let x = x.trim();
            if x.is_empty() {
                Ok(None)
            } else {
                finite(x, "--constraint", &k).map(Some)
            }
        };
        let bound = crate::problem::StateBound {
            min: end(lo)?,
            max: end(hi)?,
        };
        e.constraints.bounds.insert(k, bound);
    }
    if let Some(s) = args.estimation {
        e.estimation.enabled = s == Switch::On;
    }
    let loaded = Loaded {
        flagged: flagged_keys(args, &e),
        experiment: e,
        config,
        text,
        tried,
    };
    if let Err(err) = loaded.experiment.validate() {
        // Name the file and line of a bad key from the config.
        if let ConfigError::Invalid { field, .. } = &err {
            let path: Vec<&str> = field.split('.').collect();
            if let Some(place) = loaded.place(&path).filter(|_| loaded.set_in_config(&path)) {
                return Err(RunError::Input(format!("{place}: {err}")));
            }
        }
        return Err(err.into());
    }
    Ok(loaded)
}

impl Loaded {
    /// Whether the key `path` has its value from the config (no flag set it).
    pub fn set_in_config(&self, path: &[&str]) -> bool {
        let key = path.join(".");
        let flagged = self
            .flagged
            .iter()
            .any(|f| key == *f || key.starts_with(&format!("{f}.")));
        !flagged
            && self
                .text
                .as_deref()
                .is_some_and(|t| crate::experiment::key_line(t, path).is_some())
    }
}

/// The TOML keys the flags in `args` set, in mode `e.mode`.
fn flagged_keys(args: &Settings, e: &Experiment) -> Vec<String> {
    let policy = if e.mode == Mode::Online && e.online.policy.is_some() {
        "online.policy"
    } else {
        "policy"
    };
    let optimizer = if e.mode == Mode::Online && e.online.optimizer.is_some() {
        "online.optimizer"
    } else {
        "optimizer"
    };
    let mut keys: Vec<String> = [
        (args.mode.is_some(), "mode".to_string()),
        (args.seeds.is_some(), "seeds".into()),
        (args.steps.is_some(), "steps".into()),
        (args.step_size.is_some(), "step_size".into()),
        (args.horizon.is_some(), "receding.horizon".into()),
        (args.iterations.is_some(), "receding.iterations".into()),
        (args.warmup.is_some(), "receding.warmup_iterations".into()),
        (args.episodes.is_some(), "online.episodes".into()),
        (args.layers.is_some(), format!("{policy}.layers")),
        (args.qubits.is_some(), format!("{policy}.qubits")),
        (args.map.is_some(), format!("{policy}.map")),
        (
            args.shots.is_some() || args.epsilon.is_some(),
            format!("{policy}.shots"),
        ),
        (args.optimizer.is_some(), format!("{optimizer}.rule")),
        (args.lr.is_some(), format!("{optimizer}.schedule")),
        (!args.states.is_empty(), "states".into()),
        (!args.controls.is_empty(), "controls".into()),
        (args.reference.is_some(), "reference.file".into()),
        (args.disturbance.is_some(), "disturbance.file".into()),
        (args.forecast.is_some(), "disturbance.forecast".into()),
        (args.estimation.is_some(), "estimation.enabled".into()),
    ]
    .into_iter()
    .filter_map(|(given, key)| given.then_some(key))
    .collect();
    for (list, prefix) in [
        (&args.target, "cost.target"),
        (&args.bounds, "bounds"),
        (&args.comfort, "cost.comfort"),
        (&args.rate_weights, "cost.rate_weights"),
        (&args.weights, "cost.state_weights"),
        (&args.weights, "cost.control_weights"),
        (&args.param, "parameters"),
        (&args.model_param, "model_parameters"),
        (&args.constraint, "constraints.bounds"),
    ] {
        for item in list {
            if let Some((k, _)) = item.split_once('=') {
                keys.push(format!("{prefix}.{}", k.trim()));
            }
        }
    }
    keys
}

/// Applies `--weights` (q of a state, r of a control: by the FMU's names).
pub fn apply_weights(
    args: &Settings,
    e: &mut Experiment,
    md: &ModelDescription,
) -> Result<(), RunError> {
    for w in &args.weights {
        let (k, v) = name_value(w, "--weights")?;
        let v = finite(&v, "--weights", &k)?;
        if plant::real_names(md, Causality::Output).contains(&k) {
            e.cost.state_weights.insert(k, v);
        } else if plant::real_names(md, Causality::Input).contains(&k) {
            e.cost.control_weights.insert(k, v);
        } else {
            bail!(
                "--weights: `{k}` is neither a Real output (state) nor a Real input (control) of the FMU; {}",
                plant::interface(md)
            );
        }
    }
    Ok(())
}

/// Describes the plant FMU for the experiment; a target that is not a
/// state is blamed on `--target` or on its file and line.
pub fn plant_info(md: &ModelDescription, loaded: &Loaded) -> Result<PlantInfo, RunError> {
    plant::plant_info(md, &loaded.experiment).map_err(|err| match &err {
        PlantError::UnknownTarget { name, .. } => {
            let path = ["cost", "target", name.as_str()];
            let at = if loaded.set_in_config(&path) {
                loaded
                    .place(&path)
                    .map_or("cost.target".to_string(), |p| format!("{p}: cost.target"))
            } else {
                "--target".to_string()
            };
            RunError::Input(format!("{at}: {err}"))
        }
        PlantError::NoTarget { .. } => match (&loaded.config, loaded.tried.as_slice()) {
            (None, [first, ..]) => {
                let tried: Vec<String> = loaded
                    .tried
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect();
                RunError::Input(format!(
                    "{err}; no config was read (looked for {}: not there): give one with \
                     --config FILE (an FMU without a TOML beside it gets the defaults of a \
                     foreign FMU; the project's plants have theirs in models/<id>.toml), or put \
                     it at {}",
                    tried.join(", "),
                    first.display()
                ))
            }
            (Some(c), _) => RunError::Input(format!(
                "{err}; the config {} sets no cost.target",
                c.display()
            )),
            _ => err.into(),
        },
        PlantError::Unfit(_) => err.into(),
    })
}

impl Settings {
    /// The plant's interface and integrator from `--interface`, `--solver`,
    /// `--relative-tolerance` and `--solver-step` (an empty or unknown
    /// solver name is the default, bdf).
    pub fn interface_and_solver(&self) -> (Option<fmu::host::Interface>, fmu::host::SolverOptions) {
        (
            self.interface
                .as_deref()
                .and_then(fmu::host::Interface::parse),
            fmu::host::SolverOptions {
                solver: fmu::host::Solver::parse(&self.solver).unwrap_or_default(),
                relative_tolerance: self.relative_tolerance,
                fixed_step: self.solver_step,
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn room() -> PathBuf {
        // The config beside it is what counts; the FMU itself is not opened.
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/room.fmu")
    }

    #[test]
    fn flags_override_the_config_of_the_selected_mode() {
        let args = Settings {
            mode: Some(Mode::Online),
            lr: Some(0.2),
            layers: Some(3),
            map: Some(MapArg::Clip),
            epsilon: Some(0.1),
            delta: Some(0.05),
            target: vec!["T1=21".into(), "T2 = 23.5".into()],
            param: vec!["R=0.6".into(), "method=1".into()],
            bounds: vec!["P1=0:5".into()],
            ..Settings::default()
        };
        let loaded = resolve(&args, &room()).unwrap();
        let e = &loaded.experiment;
        assert!(loaded.config.unwrap().ends_with("room.toml"));
        assert_eq!(e.id, "room");
        let online = e.online.policy.as_ref().unwrap();
        assert_eq!((online.layers, online.map), (3, ActionMap::Clip));
        assert_eq!(e.policy.layers, 4, "the receding policy is untouched");
        assert_eq!(
            online.shots,
            crate::shots::hoeffding_shots(0.1, 0.05).unwrap()
        );
        assert_eq!(online.gradient, GradientMethod::ParameterShift);
        assert_eq!(e.online.optimizer.as_ref().unwrap().lr(), 0.2);
        assert_eq!(e.optimizer.lr(), 0.1);
        assert_eq!(e.parameters.len(), 2);
        assert_eq!(e.bounds["P1"], Band { min: 0.0, max: 5.0 });
        // --target changes the states it names only.
        assert_eq!(e.cost.target.len(), 3);
        assert_eq!(
            (
                e.cost.target["T1"],
                e.cost.target["T2"],
                e.cost.target["T3"]
            ),
            (21.0, 23.5, 22.0)
        );
    }

    #[test]
    fn malformed_flags_name_themselves() {
        let bad = |args: Settings| resolve(&args, &room()).unwrap_err().to_string();
        let e = bad(Settings {
            target: vec!["T1".into()],
            ..Settings::default()
        });
        assert_eq!(e, "--target: `T1` is not name=value");
        let e = bad(Settings {
            target: vec!["T1=warm".into()],
            ..Settings::default()
        });
        assert_eq!(e, "--target: `warm` (for T1) is not a number");
        for v in ["NaN", "inf", "1e309"] {
            let e = bad(Settings {
                target: vec![format!("T1={v}")],
                ..Settings::default()
            });
            assert_eq!(
                e,
                format!("--target: `{v}` (for T1) is not a finite number")
            );
        }
        let e = bad(Settings {
            bounds: vec!["P1=0:inf".into()],
            ..Settings::default()
        });
        assert_eq!(e, "--bounds: `inf` (for P1) is not a finite number");
        let e = bad(Settings {
            lr: Some(-1.0),
            ..Settings::default()
        });
        assert!(e.starts_with("--lr: -1 is not a learning rate"), "{e}");
        let e = bad(Settings {
            seeds: Some(0),
            ..Settings::default()
        });
        assert_eq!(e, "seeds: must be at least 1");
        let e = bad(Settings {
            epsilon: Some(0.0),
            delta: Some(0.1),
            ..Settings::default()
        });
        assert!(e.starts_with("--epsilon/--delta"), "{e}");
    }

    #[test]
    fn flags_of_another_mode_are_refused_naming_the_mode() {
        let bad = |args: Settings| resolve(&args, &room()).unwrap_err().to_string();
        let e = bad(Settings {
            mode: Some(Mode::Online),
            horizon: Some(5),
            ..Settings::default()
        });
        assert!(
            e.starts_with("--horizon does nothing in online mode"),
            "{e}"
        );
        let e = bad(Settings {
            episodes: Some(2),
            ..Settings::default()
        });
        assert!(
            e.starts_with("--episodes does nothing in receding mode"),
            "{e}"
        );
        let e = bad(Settings {
            mode: Some(Mode::Classical),
            layers: Some(2),
            ..Settings::default()
        });
        assert!(
            e.starts_with("--layers does nothing in classical mode"),
            "{e}"
        );
    }

    #[test]
    fn classical_runs_one_seed_unless_asked() {
        let seeds = |seeds| {
            let args = Settings {
                mode: Some(Mode::Classical),
                seeds,
                ..Settings::default()
            };
            resolve(&args, &room()).unwrap().experiment.seeds
        };
        assert_eq!(seeds(None), 1);
        assert_eq!(seeds(Some(3)), 3);
    }

    #[test]
    fn the_cli_accepts_negative_numbers_as_values() {
        use clap::Parser;
        #[derive(Debug, clap::Parser)]
        struct Cli {
            #[command(flatten)]
            run: Settings,
        }
        let cli = Cli::try_parse_from(["x", "--lr", "-1", "--step-size", "-0.5"]).unwrap();
        assert_eq!((cli.run.lr, cli.run.step_size), (Some(-1.0), Some(-0.5)));
    }

    #[test]
    fn a_bad_key_of_a_config_is_placed_by_file_and_line() {
        let dir = std::env::temp_dir().join(format!("qimpc-run-place-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cfg = dir.join("x.toml");
        std::fs::write(
            &cfg,
            "id = \"x\"\n\n[cost]\ntarget = { T1 = 1.0 }\nstate_weights = { T1 = -1.0 }\n",
        )
        .unwrap();
        let args = Settings {
            config: Some(cfg.clone()),
            ..Settings::default()
        };
        let e = resolve(&args, &room()).unwrap_err().to_string();
        assert_eq!(
            e,
            format!(
                "{}:5: cost.state_weights.T1: -1 must be a number in [0, 1e12]",
                cfg.display()
            )
        );
        let loaded = resolve(
            &Settings {
                config: Some(cfg.clone()),
                ..Settings::default()
            },
            &room(),
        );
        assert!(loaded.is_err());
        std::fs::write(&cfg, "[cost]\ntarget = { T1 = 1.0, T9 = 2.0 }\n").unwrap();
        let loaded = resolve(&args, &room()).unwrap();
        assert_eq!(
            loaded.place(&["cost", "target", "T9"]),
            Some(format!("{}:2", cfg.display()))
        );
        assert!(loaded.set_in_config(&["cost", "target", "T9"]));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
