//! `qimpc-cosim --fmu plant.fmu`: train a VQC policy in closed loop with a
//! plant FMU and write trajectories, a summary and plots.
//!
//! In three steps: the flags are parsed ([`Args`]); the experiment is
//! loaded (`<fmu stem>.toml` beside the FMU, or `--config`) and every flag
//! applied on top of it ([`experiment`]); the FMUs are opened, described
//! and the plan run for every seed in parallel ([`run`]).

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::{Context, bail};
use fmu::desc::{Causality, ModelDescription, Value, VarType};
use fmu::host::Fmu;
use qimpc::experiment::{ActionMap, Experiment, GradientMethod, Mode};
use qimpc::fmu_model::{FmuModel, FmuModelOptions};
use qimpc::mpc::runner::{Plan, PlantInfo, mode_name, run_seeds};
use qimpc::optim::Rule;
use qimpc::report;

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

/// Flags of the main job (no subcommand).
#[derive(Debug, Default, clap::Args)]
#[command(after_help = "\
Examples:
  qimpc-cosim --fmu models/room.fmu
  qimpc-cosim --fmu models/room.fmu --mode online --map clip --seeds 5
  qimpc-cosim --fmu tank.fmu --states x --controls u --target x=2 --mode online

Settings come from <fmu stem>.toml beside the FMU (or --config); every flag \
overrides its setting. Exit status: 0 done, 1 the run failed (partial \
results are written), 2 bad input.")]
pub struct Args {
    /// The plant: an FMI 2.0 Co-Simulation FMU (.fmu or extracted folder).
    #[arg(long, value_name = "FMU")]
    pub fmu: Option<PathBuf>,
    /// The experiment TOML (default: the .toml of the same name beside the FMU, if any).
    #[arg(long, value_name = "TOML")]
    pub config: Option<PathBuf>,
    /// A different FMU as the prediction model (default: a second instance of the plant).
    #[arg(long, value_name = "FMU")]
    pub model: Option<PathBuf>,
    /// The loop [config: mode; default: receding].
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// Prediction horizon N of receding and classical [config: receding.horizon].
    #[arg(long, value_name = "N")]
    pub horizon: Option<usize>,
    /// Optimiser steps per control step, receding [config: receding.iterations].
    #[arg(long, value_name = "K")]
    pub iterations: Option<usize>,
    /// Optimiser steps at the first control step, receding; 0: --iterations
    /// [config: receding.warmup_iterations].
    #[arg(long, value_name = "K")]
    pub warmup: Option<usize>,
    /// Circuit layers L [config: policy.layers, online.policy.layers in online mode].
    #[arg(long, value_name = "L")]
    pub layers: Option<usize>,
    /// Qubits n [config: policy.qubits, online.policy.qubits in online mode].
    #[arg(long, value_name = "N")]
    pub qubits: Option<usize>,
    /// Action map from readouts to controls [config: policy.map].
    #[arg(long, value_enum)]
    pub map: Option<MapArg>,
    /// Shots per circuit execution, 0: exact expectation values [config: policy.shots].
    #[arg(long, value_name = "M", conflicts_with_all = ["epsilon", "delta"])]
    pub shots: Option<u64>,
    /// Accuracy of each readout: shots from Hoeffding's bound (with --delta).
    #[arg(long, requires = "delta")]
    pub epsilon: Option<f64>,
    /// Failure probability of --epsilon.
    #[arg(long, requires = "epsilon")]
    pub delta: Option<f64>,
    /// Number of seeds 0..K, run in parallel [config: seeds; default: 1].
    #[arg(long, value_name = "K")]
    pub seeds: Option<usize>,
    /// The optimiser's update rule [config: optimizer.rule].
    #[arg(long, value_enum)]
    pub optimizer: Option<OptimizerArg>,
    /// Initial learning rate [config: optimizer.schedule].
    #[arg(long)]
    pub lr: Option<f64>,
    /// Control steps T [config: steps; default: the FMU's stopTime / stepSize].
    #[arg(long, value_name = "T")]
    pub steps: Option<usize>,
    /// Episodes of online mode [config: online.episodes].
    #[arg(long, value_name = "E")]
    pub episodes: Option<usize>,
    /// Output folder (default: results/ID/ with ID the experiment id).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// The controls: Real inputs of the FMU, comma separated (default: all).
    #[arg(long, value_delimiter = ',', value_name = "NAMES")]
    pub controls: Vec<String>,
    /// The states: Real outputs of the FMU, comma separated (default: all).
    #[arg(long, value_delimiter = ',', value_name = "NAMES")]
    pub states: Vec<String>,
    /// Targets as name=value,..., replacing the config's [config: cost.target].
    #[arg(long, value_delimiter = ',', value_name = "NAME=VALUE")]
    pub target: Vec<String>,
    /// FMU parameters as name=value,... set before initialization [config: parameters].
    #[arg(long, value_delimiter = ',', value_name = "NAME=VALUE")]
    pub param: Vec<String>,
    /// No progress bar, no header line: only the table, warnings off.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Parses `name=value`.
fn name_value(s: &str, flag: &str) -> anyhow::Result<(String, String)> {
    let (k, v) = s
        .split_once('=')
        .with_context(|| format!("{flag}: `{s}` is not name=value"))?;
    Ok((k.trim().to_string(), v.trim().to_string()))
}

/// Loads the experiment for `fmu` and applies the flags.
pub fn experiment(args: &Args, fmu: &Path) -> anyhow::Result<(Experiment, Option<PathBuf>)> {
    let config = match &args.config {
        Some(c) => Some(c.clone()),
        None => {
            let beside = fmu.with_extension("toml");
            beside.is_file().then_some(beside)
        }
    };
    let mut e = match &config {
        Some(path) => Experiment::load(path)?,
        None => Experiment::default(),
    };
    if e.id.is_empty() {
        e.id = fmu
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "plant".into());
    }
    if let Some(m) = args.mode {
        e.mode = m;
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
            Some(qimpc::shots::hoeffding_shots(eps, delta).context("--epsilon/--delta")?)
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
        opt.set_lr(lr);
    }
    if !args.states.is_empty() {
        e.states = args.states.clone();
    }
    if !args.controls.is_empty() {
        e.controls = args.controls.clone();
    }
    if !args.target.is_empty() {
        e.cost.target = BTreeMap::new();
        for t in &args.target {
            let (k, v) = name_value(t, "--target")?;
            let v: f64 = v
                .parse()
                .with_context(|| format!("--target: `{v}` (for {k}) is not a number"))?;
            e.cost.target.insert(k, v);
        }
    }
    for p in &args.param {
        let (k, v) = name_value(p, "--param")?;
        let value = match v.as_str() {
            "true" => qimpc::experiment::ParamValue::Bool(true),
            "false" => qimpc::experiment::ParamValue::Bool(false),
            _ => match v.parse::<f64>() {
                Ok(x) => qimpc::experiment::ParamValue::Number(x),
                Err(_) => qimpc::experiment::ParamValue::Text(v),
            },
        };
        e.parameters.insert(k, value);
    }
    e.validate()?;
    Ok((e, config))
}

fn real_names(md: &ModelDescription, causality: Causality) -> Vec<String> {
    md.variables_with(causality)
        .filter(|v| v.ty == VarType::Real)
        .map(|v| v.name.clone())
        .collect()
}

/// The FMU's inputs and outputs, for error messages.
fn interface(md: &ModelDescription) -> String {
    let list = |c| {
        let v: Vec<String> = md
            .variables_with(c)
            .map(|v| format!("{} ({})", v.name, v.ty.name()))
            .collect();
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    format!(
        "{}'s inputs: {}; outputs: {}",
        md.model_name,
        list(Causality::Input),
        list(Causality::Output)
    )
}

/// Describes the plant FMU for the experiment: names checked, bounds,
/// nominals and the default experiment read.
pub fn plant_info(md: &ModelDescription, e: &Experiment) -> anyhow::Result<PlantInfo> {
    let pick = |given: &[String], causality: Causality, kind: &str, flag: &str| {
        let all = real_names(md, causality);
        if given.is_empty() {
            if all.is_empty() {
                bail!(
                    "the FMU has no Real {kind}s to use as {flag}; {}",
                    interface(md)
                );
            }
            return Ok(all);
        }
        for name in given {
            if !all.contains(name) {
                bail!(
                    "{flag}: `{name}` is not a Real {kind} of the FMU; {}",
                    interface(md)
                );
            }
        }
        Ok(given.to_vec())
    };
    let states = pick(&e.states, Causality::Output, "output", "--states")?;
    let controls = pick(&e.controls, Causality::Input, "input", "--controls")?;
    if e.cost.target.is_empty() && e.mode != Mode::Classical {
        bail!(
            "no target: give --target name=value,... for some of the states ({}); {}",
            states.join(", "),
            interface(md)
        );
    }
    for name in e.cost.target.keys() {
        if !states.contains(name) {
            bail!(
                "--target: `{name}` is not one of the states ({}); {}",
                states.join(", "),
                interface(md)
            );
        }
    }
    let var = |n: &String| md.variable(n).expect("checked above");
    let de = md.default_experiment.clone().unwrap_or_default();
    let start = de.start_time.unwrap_or(0.0);
    let steps = match (de.stop_time, de.step_size) {
        (Some(stop), Some(h)) if h > 0.0 => Some(((stop - start) / h).round().max(1.0) as usize),
        _ => None,
    };
    Ok(PlantInfo {
        id: e.id.clone(),
        bounds: controls.iter().map(|c| (var(c).min, var(c).max)).collect(),
        x_nominal: states
            .iter()
            .map(|s| var(s).nominal.unwrap_or(1.0))
            .collect(),
        u_nominal: controls
            .iter()
            .map(|c| {
                let v = var(c);
                v.nominal.unwrap_or_else(|| match (v.min, v.max) {
                    (Some(a), Some(b)) => a.abs().max(b.abs()).max(1e-12),
                    _ => 1.0,
                })
            })
            .collect(),
        u_start: controls
            .iter()
            .map(|c| match var(c).start {
                Some(Value::Real(v)) => v,
                _ => 0.0,
            })
            .collect(),
        steps,
        step_size: de.step_size,
        start_time: start,
        states,
        controls,
    })
}

/// The experiment's parameters as typed FMU values.
fn parameters(md: &ModelDescription, e: &Experiment) -> anyhow::Result<Vec<(String, Value)>> {
    e.parameters
        .iter()
        .map(|(name, v)| {
            let var = md
                .variable(name)
                .with_context(|| format!("parameters: the FMU has no variable `{name}`"))?;
            let value = Value::parse(var.ty, &v.to_string())
                .map_err(|err| anyhow::anyhow!("parameters.{name}: {err}"))?;
            Ok((name.clone(), value))
        })
        .collect()
}

/// The units the FMU declares for `names` ("" where none), for the plots.
pub fn units<S: AsRef<str>>(md: &ModelDescription, names: &[S]) -> Vec<String> {
    names
        .iter()
        .map(|n| {
            md.variable(n.as_ref())
                .and_then(|v| v.unit.clone())
                .unwrap_or_default()
        })
        .collect()
}

fn open(path: &Path) -> anyhow::Result<Arc<Fmu>> {
    Fmu::open(path).with_context(|| format!("cannot open {}", path.display()))
}

/// The progress bar being drawn, if any: log lines are printed through it.
static LOG_BAR: std::sync::Mutex<Option<indicatif::ProgressBar>> = std::sync::Mutex::new(None);

/// Prints log lines through `bar` (clearing and redrawing it) until called
/// with `None`.
fn log_through(bar: Option<&indicatif::ProgressBar>) {
    *LOG_BAR.lock().unwrap_or_else(|e| e.into_inner()) = bar.cloned();
}

fn install_logger(quiet: bool) {
    struct Stderr;
    impl log::Log for Stderr {
        fn enabled(&self, m: &log::Metadata<'_>) -> bool {
            m.level() <= log::Level::Warn
        }
        fn log(&self, r: &log::Record<'_>) {
            if self.enabled(r.metadata()) {
                let level = if r.level() == log::Level::Error {
                    "error"
                } else {
                    "warning"
                };
                let line = format!("{level}: {}", r.args());
                let bar = LOG_BAR.lock().unwrap_or_else(|e| e.into_inner()).clone();
                match bar {
                    Some(bar) => bar.suspend(|| eprintln!("{line}")),
                    None => eprintln!("{line}"),
                }
            }
        }
        fn flush(&self) {}
    }
    static LOGGER: Stderr = Stderr;
    if log::set_logger(&LOGGER).is_ok() {
        log::set_max_level(if quiet {
            log::LevelFilter::Error
        } else {
            log::LevelFilter::Warn
        });
    }
}

/// What [`execute`] did.
#[derive(Debug)]
pub struct Executed {
    /// The summary (also in `out_dir/summary.json`).
    pub summary: report::Summary,
    /// Where the results are.
    pub out_dir: PathBuf,
    /// One line per failed seed: `seed s: <error>`.
    pub errors: Vec<String>,
}

/// Runs the main job.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    install_logger(args.quiet);
    let done = execute(&args)?;
    print!("{}", report::table(&done.summary));
    println!("results in {}", done.out_dir.display());
    if done.summary.failed {
        for e in &done.errors {
            eprintln!("error: {e}");
        }
        eprintln!(
            "error: the run failed; the results up to the failure are in {}",
            done.out_dir.display()
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// Loads, checks, runs every seed and writes the results; prints nothing
/// but the one-line header and the progress bar (neither with `quiet`).
/// A bad input is an `Err`; a failed run is an `Ok` whose summary says
/// `failed` (for the `report` subcommand as for the main job).
pub fn execute(args: &Args) -> anyhow::Result<Executed> {
    let Some(fmu_path) = args.fmu.clone() else {
        bail!("no plant: give --fmu plant.fmu (or a subcommand; see --help)");
    };
    let (experiment, config) = experiment(args, &fmu_path)?;
    let plant_fmu = open(&fmu_path)?;
    let md = plant_fmu.description();
    let info = plant_info(md, &experiment)?;
    let params = parameters(md, &experiment)?;
    let model_fmu = match &args.model {
        Some(p) => open(p)?,
        None => plant_fmu.clone(),
    };
    let mmd = model_fmu.description();
    if !mmd.co_simulation.can_get_and_set_fmu_state {
        bail!(
            "the prediction model {} cannot get and set its FMU state (canGetAndSetFMUstate is false): \
             give --model with an FMU that can",
            mmd.model_name
        );
    }
    for (what, d) in [("plant", md), ("prediction model", mmd)] {
        if d.co_simulation.can_be_instantiated_only_once_per_process
            && (args.model.is_none() || experiment.seeds > 1)
        {
            bail!(
                "the {what} FMU {} can be instantiated only once per process; the run needs one plant and one model instance per seed",
                d.model_name
            );
        }
    }
    for (names, causality, kind) in [
        (&info.states, Causality::Output, "output"),
        (&info.controls, Causality::Input, "input"),
    ] {
        if let Some(missing) = names
            .iter()
            .find(|n| !real_names(mmd, causality).contains(n))
        {
            bail!(
                "the prediction model has no Real {kind} `{missing}` (the plant's); {}",
                interface(mmd)
            );
        }
    }
    if experiment.mode == Mode::Receding || experiment.mode == Mode::Classical {
        let missing: Vec<String> = info
            .states
            .iter()
            .map(|s| format!("{s}_start"))
            .filter(|p| mmd.variable(p).is_none_or(|v| v.ty != VarType::Real))
            .collect();
        if !missing.is_empty() {
            bail!(
                "{} mode differentiates the prediction model in its states, which needs a Real \
                 parameter <state>_start for every state; {} has no {} (use --mode online, or \
                 --model with an FMU that has them)",
                mode_name(experiment.mode),
                mmd.model_name,
                missing.join(", ")
            );
        }
    }
    let model_params = if args.model.is_some() {
        Vec::new()
    } else {
        params.clone()
    };
    let seeds = experiment.seeds;
    let plan = Plan::new(experiment, info)?;
    let dt = plan.problem.dt;
    let start = plan.info.start_time;
    let states: Vec<String> = plan.info.states.clone();
    let controls: Vec<String> = plan.info.controls.clone();
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(&plan.experiment.id));
    if !args.quiet {
        eprintln!(
            "{} ({}): {} seed(s) x {} steps{}; writing {}",
            plan.experiment.id,
            mode_name(plan.experiment.mode),
            seeds,
            plan.problem.steps,
            config
                .map(|c| format!(", config {}", c.display()))
                .unwrap_or_default(),
            out_dir.display()
        );
    }
    let total = (seeds * plan.problem.steps) as u64;
    let bar = if args.quiet || !std::io::stderr().is_terminal() {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} steps {elapsed} (eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    };
    let make = |seed: u64| {
        let s: Vec<&str> = states.iter().map(String::as_str).collect();
        let c: Vec<&str> = controls.iter().map(String::as_str).collect();
        let options = |name: String, parameters: Vec<(String, Value)>| FmuModelOptions {
            step_size: Some(dt),
            start_time: Some(start),
            parameters,
            instance_name: Some(name),
        };
        let plant = FmuModel::new(
            &plant_fmu,
            &s,
            &c,
            options(format!("plant{seed}"), params.clone()),
        )?;
        let model = FmuModel::new(
            &model_fmu,
            &s,
            &c,
            options(format!("model{seed}"), model_params.clone()),
        )?;
        Ok((plant, model))
    };
    log_through(Some(&bar));
    let runs = run_seeds(&plan, seeds, make, &|| bar.inc(1));
    log_through(None);
    bar.finish_and_clear();
    let circuit = runs.first().and_then(|r| {
        let theta = if r.outcome.theta.is_empty() {
            plan.initial_params(r.seed)
        } else {
            r.outcome.theta.clone()
        };
        let x = if r.outcome.x0.is_empty() {
            return None;
        } else {
            &r.outcome.x0
        };
        let policy = plan.policy(r.seed).ok()?;
        policy.draw(x, &theta, Some(2)).ok()
    });
    let circuit = if plan.experiment.mode == Mode::Classical {
        None
    } else {
        circuit
    };
    let units = report::plot::Units {
        states: units(md, &plan.info.states),
        controls: units(md, &plan.info.controls),
    };
    let summary = report::write_all(&out_dir, &plan.meta(), &units, &runs, circuit.as_deref())
        .with_context(|| format!("cannot write the results to {}", out_dir.display()))?;
    let errors = runs
        .iter()
        .filter_map(|r| {
            r.outcome
                .error
                .as_ref()
                .map(|e| format!("seed {}: {e}", r.seed))
        })
        .collect();
    Ok(Executed {
        summary,
        out_dir,
        errors,
    })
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
        let args = Args {
            mode: Some(Mode::Online),
            lr: Some(0.2),
            layers: Some(3),
            map: Some(MapArg::Clip),
            epsilon: Some(0.1),
            delta: Some(0.05),
            target: vec!["T1=21".into(), "T2 = 23.5".into()],
            param: vec!["R=0.6".into(), "method=1".into()],
            ..Args::default()
        };
        let (e, config) = experiment(&args, &room()).unwrap();
        assert!(config.unwrap().ends_with("room.toml"));
        assert_eq!(e.id, "room");
        let online = e.online.policy.as_ref().unwrap();
        assert_eq!((online.layers, online.map), (3, ActionMap::Clip));
        assert_eq!(e.policy.layers, 4, "the receding policy is untouched");
        assert_eq!(
            online.shots,
            qimpc::shots::hoeffding_shots(0.1, 0.05).unwrap()
        );
        assert_eq!(online.gradient, GradientMethod::ParameterShift);
        assert_eq!(e.online.optimizer.as_ref().unwrap().lr(), 0.2);
        assert_eq!(e.optimizer.lr(), 0.1);
        assert_eq!(e.cost.target.len(), 2);
        assert_eq!(e.cost.target["T2"], 23.5);
        assert_eq!(e.parameters.len(), 2);
    }

    #[test]
    fn malformed_flags_name_themselves() {
        let bad = |args: Args| experiment(&args, &room()).unwrap_err().to_string();
        let e = bad(Args {
            target: vec!["T1".into()],
            ..Args::default()
        });
        assert_eq!(e, "--target: `T1` is not name=value");
        let e = bad(Args {
            target: vec!["T1=warm".into()],
            ..Args::default()
        });
        assert_eq!(e, "--target: `warm` (for T1) is not a number");
        let e = bad(Args {
            seeds: Some(0),
            ..Args::default()
        });
        assert_eq!(e, "seeds: must be at least 1");
        let e = bad(Args {
            epsilon: Some(0.0),
            delta: Some(0.1),
            ..Args::default()
        });
        assert!(e.starts_with("--epsilon/--delta"), "{e}");
    }
}
