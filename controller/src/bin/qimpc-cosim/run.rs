//! `qimpc-cosim --fmu plant.fmu`: train a VQC policy in closed loop with a
//! plant FMU and write trajectories, a summary and plots.
//!
//! In three steps: the flags are parsed ([`Args`]); the experiment is
//! loaded (`<fmu stem>.toml` beside the FMU, or `--config`) and every flag
//! applied on top of it ([`experiment`], in [`flags`]); the FMUs are opened, described,
//! the parameters, sizes and output folder checked, all before anything is
//! written ([`prepare`]); then the plan runs for every seed in parallel and
//! the results are published as one set ([`execute`]).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use anyhow::{Context, bail};
use fmu::desc::Value;
use fmu::host::Fmu;
use qimpc::experiment::{Band, ConfigError, Mode};
use qimpc::fmu_model::{FmuModel, FmuModelOptions};
use qimpc::model::Model;
use qimpc::mpc::runner::{Plan, run_seeds};
use qimpc::policy_file::PolicyFile;
use qimpc::report::{self, folder};
use qimpc::run::interrupt::Interruptible;
use qimpc::run::limits::{self, Limits};
use qimpc::run::plant;
/// The FMU's units of some variables (the `report` subcommand's plots use it too).
pub use qimpc::run::plant::units;
use signal_hook::consts::{SIGINT, SIGTERM};

mod flags;
mod init_policy;

pub use flags::{Args, Loaded, experiment};
use flags::{apply_weights, flag_of, plant_info};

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

/// The identity of an FMU for the provenance.
fn identity(path: &Path, fmu: &Fmu) -> anyhow::Result<report::FmuIdentity> {
    let md = fmu.description();
    Ok(report::FmuIdentity {
        path: path.display().to_string(),
        model_name: md.model_name.clone(),
        guid: md.guid.clone(),
        sha256: report::sha256(path).with_context(|| format!("cannot read {}", path.display()))?,
    })
}

/// The signal that stopped the run (0: none), set by the handlers.
struct Signals {
    stop: Arc<AtomicBool>,
    which: Arc<AtomicUsize>,
    ids: Vec<signal_hook::SigId>,
}

impl Signals {
    /// From now on SIGINT and SIGTERM stop the run after its current step;
    /// a second one ends the process at once.
    fn install() -> anyhow::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let which = Arc::new(AtomicUsize::new(0));
        let mut ids = Vec::new();
        for sig in [SIGINT, SIGTERM] {
            let code = 128 + sig;
            ids.push(signal_hook::flag::register_conditional_shutdown(
                sig,
                code,
                stop.clone(),
            )?);
            ids.push(signal_hook::flag::register_usize(
                sig,
                which.clone(),
                sig as usize,
            )?);
            ids.push(signal_hook::flag::register(sig, stop.clone())?);
        }
        Ok(Self { stop, which, ids })
    }

    /// The signal received, if any.
    fn received(&self) -> Option<i32> {
        self.stop
            .load(Ordering::SeqCst)
            .then(|| self.which.load(Ordering::SeqCst) as i32)
    }
}

impl Drop for Signals {
    fn drop(&mut self) {
        for id in self.ids.drain(..) {
            signal_hook::low_level::unregister(id);
        }
    }
}

/// Runs the main job.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    install_logger(args.quiet);
    let Some(prepared) = prepare(&args)? else {
        return Ok(ExitCode::SUCCESS);
    };
    let done = execute(&args, prepared)?;
    print!("{}", report::table(&done.summary));
    let Some(out_dir) = &done.out_dir else {
        eprintln!(
            "error: cannot write the results to {}: {}",
            done.target.display(),
            done.write_error.as_deref().unwrap_or("?")
        );
        return Ok(ExitCode::from(1));
    };
    println!("results in {}", out_dir.display());
    if let Some(sig) = done.signal {
        eprintln!(
            "interrupted ({}): the results up to the last step are in {}",
            if sig == SIGTERM { "SIGTERM" } else { "SIGINT" },
            out_dir.display()
        );
        return Ok(ExitCode::from(u8::try_from(128 + sig).unwrap_or(130)));
    }
    if done.summary.failed {
        for e in &done.errors {
            eprintln!("error: {e}");
        }
        eprintln!(
            "error: the run failed; the results up to the failure are in {}",
            out_dir.display()
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// Everything checked and opened, ready to run.
pub struct Prepared {
    plan: Plan,
    loaded: Loaded,
    plant_fmu: Arc<Fmu>,
    model_fmu: Arc<Fmu>,
    params: Vec<(String, Value)>,
    model_params: Vec<(String, Value)>,
    provenance: report::Provenance,
    out_dir: PathBuf,
}

/// Loads and checks everything a run needs, without writing anything:
/// the config and flags, the FMUs, the parameters (by instantiating the
/// plant once), the sizes, the output folder. `None`: `--print-config`
/// printed the resolved configuration.
pub fn prepare(args: &Args) -> anyhow::Result<Option<Prepared>> {
    let started = report::now();
    let Some(fmu_path) = args.fmu.clone() else {
        bail!("no plant: give --fmu plant.fmu (or a subcommand; see --help)");
    };
    let mut loaded = experiment(args, &fmu_path)?;
    let plant_fmu = open(&fmu_path)?;
    let md = plant_fmu.description();
    let policy_flag = if args.evaluate {
        "--policy"
    } else {
        "--init-policy"
    };
    let init = match &args.init_policy {
        Some(path) => {
            init_policy::check_flags(args, policy_flag)?;
            let file = PolicyFile::load(path)?;
            init_policy::apply(path, &file, &mut loaded.experiment, md, &fmu_path)?;
            Some((path.clone(), file))
        }
        None => None,
    };
    if args.evaluate {
        // One pass over the run, every step.
        loaded.experiment.online.episodes = 1;
        loaded.experiment.online.tolerance = 0.0;
    }
    apply_weights(args, &mut loaded.experiment, md)?;
    let info = plant_info(md, &loaded)?;
    let params = plant::parameters(md, &loaded.experiment)?;
    let model_fmu = match &args.model {
        Some(p) => open(p)?,
        None => plant_fmu.clone(),
    };
    let experiment = &loaded.experiment;
    plant::check_model(
        md,
        model_fmu.description(),
        &info,
        experiment,
        args.model.is_some(),
    )?;
    let model_params = if args.model.is_some() {
        Vec::new()
    } else {
        params.clone()
    };
    let limits = if args.allow_large {
        Limits::lifted()
    } else {
        experiment.limits.clone()
    };
    let threads = rayon::current_num_threads();
    let name = |key: &str| -> String {
        if let Some(flag) = flag_of(args, key) {
            return flag.to_string();
        }
        let path: Vec<&str> = key.split('.').collect();
        match loaded.place(&path).filter(|_| loaded.set_in_config(&path)) {
            Some(place) => format!("{key} ({place})"),
            None if key == "steps" && experiment.steps.is_none() => {
                "steps (the FMU's stopTime / stepSize)".to_string()
            }
            None => key.to_string(),
        }
    };
    let estimate = limits::check(
        experiment,
        limits::Sizes {
            // Unknown steps are refused by the plan, naming `steps`.
            steps: experiment.steps.or(info.steps).unwrap_or(1),
            states: info.states.len(),
            controls: info.controls.len(),
            threads,
        },
        &limits,
        &name,
    )?;
    let mut plan = Plan::new(experiment.clone(), info).map_err(|err| {
        if let ConfigError::UnknownName { field, name, .. } = &err {
            let mut path: Vec<&str> = field.split('.').collect();
            path.push(name);
            if let Some(place) = loaded.place(&path).filter(|_| loaded.set_in_config(&path)) {
                return anyhow::anyhow!("{place}: {err}");
            }
        }
        anyhow::Error::from(err)
    })?;
    if let Some((path, file)) = init {
        let origin = path.display().to_string();
        let plant = init_policy::plant_ref(md);
        if let Some(w) =
            file.check_plant(&origin, &plant, &plan.info.states, &plan.info.controls)?
        {
            log::warn!("{w}");
        }
        plan.start_from(file);
    }
    plan.frozen = args.evaluate;
    // The fully resolved configuration: what the FMU gave filled in.
    let mut resolved = plan.experiment.clone();
    resolved.steps = Some(plan.problem.steps);
    resolved.step_size = Some(plan.problem.dt);
    resolved.states = plan.info.states.clone();
    resolved.controls = plan.info.controls.clone();
    for (j, c) in plan.info.controls.iter().enumerate() {
        resolved.bounds.insert(
            c.clone(),
            Band {
                min: plan.resolved.u_min[j],
                max: plan.resolved.u_max[j],
            },
        );
    }
    if args.print_config {
        print!(
            "{}",
            toml::to_string_pretty(&resolved).context("cannot print the configuration")?
        );
        return Ok(None);
    }
    let out_dir = match &args.out {
        Some(o) => o.clone(),
        None => PathBuf::from("results")
            .join(&plan.experiment.id)
            .join(plan.run_name()),
    };
    let out_dir = folder::check_target(&out_dir).map_err(|e| match e {
        folder::FolderError::IsAFile(p) => {
            anyhow::anyhow!(
                "--out: {} is a file, not a folder: give a folder (it is created if missing)",
                p.display()
            )
        }
        e => anyhow::Error::from(e),
    })?;
    // Instantiate once: the FMU's own checks of the parameters (and its
    // start values) before anything is written.
    {
        let s: Vec<&str> = plan.info.states.iter().map(String::as_str).collect();
        let c: Vec<&str> = plan.info.controls.iter().map(String::as_str).collect();
        let options = FmuModelOptions {
            step_size: Some(plan.problem.dt),
            start_time: Some(plan.info.start_time),
            parameters: params.clone(),
            instance_name: Some("check".into()),
            interface: args.interface_and_solver().0,
            solver: args.interface_and_solver().1,
        };
        let mut probe = FmuModel::new(&plant_fmu, &s, &c, options).map_err(|e| {
            let given: Vec<String> = params.iter().map(|(k, v)| format!("{k} = {v}")).collect();
            anyhow::anyhow!(
                "the plant FMU refused to instantiate{}: {e}",
                if given.is_empty() {
                    String::new()
                } else {
                    format!(" with the parameters {}", given.join(", "))
                }
            )
        })?;
        let x = probe
            .state()
            .map_err(|e| anyhow::anyhow!("cannot read the plant's state: {e}"))?;
        if let Some((i, v)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            bail!(
                "the plant's initial state `{}` is not finite ({v})",
                plan.info.states[i]
            );
        }
    }
    let provenance = report::Provenance {
        started,
        command_line: std::env::args_os()
            .map(|a| a.to_string_lossy().into_owned())
            .collect(),
        qimpc_version: report::VERSION.into(),
        git_hash: report::GIT_HASH.into(),
        config_file: loaded.config.as_ref().map(|c| c.display().to_string()),
        plant: identity(&fmu_path, &plant_fmu)?,
        model: match &args.model {
            Some(p) => Some(identity(p, &model_fmu)?),
            None => None,
        },
        shots: plan.vqc.shots,
        shots_from: match (args.shots, args.epsilon, args.delta) {
            (None, Some(epsilon), Some(delta)) => Some(report::HoeffdingShots { epsilon, delta }),
            _ => None,
        },
        init_policy: args.init_policy.as_ref().map(|p| p.display().to_string()),
        allow_large: args.allow_large,
        estimate,
        config: resolved,
    };
    Ok(Some(Prepared {
        plan,
        loaded,
        plant_fmu,
        model_fmu,
        params,
        model_params,
        provenance,
        out_dir,
    }))
}

/// What [`execute`] did.
#[derive(Debug)]
pub struct Executed {
    /// The summary (also in `out_dir/summary.json`).
    pub summary: report::Summary,
    /// Where the results are (`None`: they could not be written).
    pub out_dir: Option<PathBuf>,
    /// Where they were to go.
    pub target: PathBuf,
    /// Why they could not be written.
    pub write_error: Option<String>,
    /// One line per failed seed: `seed s: <error>`.
    pub errors: Vec<String>,
    /// The signal that stopped the run, if any.
    pub signal: Option<i32>,
}

/// Runs every seed and publishes the results as one set; prints nothing
/// but the one-line header and the progress bar (neither with `quiet`).
/// A bad input is an `Err` (a second writer on the same folder, too); a
/// failed or interrupted run is an `Ok` whose summary says so.
pub fn execute(args: &Args, prepared: Prepared) -> anyhow::Result<Executed> {
    let Prepared {
        plan,
        loaded,
        plant_fmu,
        model_fmu,
        params,
        model_params,
        provenance,
        out_dir,
    } = prepared;
    let lock = folder::Lock::take(&out_dir)?;
    for stale in folder::sweep(&out_dir) {
        log::warn!("removed {} (left by a process that died)", stale.display());
    }
    let seeds = plan.experiment.seeds;
    let dt = plan.problem.dt;
    let start = plan.info.start_time;
    let states: Vec<String> = plan.info.states.clone();
    let controls: Vec<String> = plan.info.controls.clone();
    let signals = Signals::install()?;
    if !args.quiet {
        eprintln!(
            "{} ({}): {} seed(s) x {} steps{}; writing {}",
            plan.experiment.id,
            plan.run_name(),
            seeds,
            plan.problem.steps,
            loaded
                .config
                .as_ref()
                .map(|c| format!(", config {}", c.display()))
                .unwrap_or_default(),
            out_dir.display()
        );
    }
    let total = (seeds as u64).saturating_mul(plan.problem.steps as u64);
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
            interface: args.interface_and_solver().0,
            solver: args.interface_and_solver().1,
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
        Ok((
            Interruptible::new(plant, signals.stop.clone()),
            Interruptible::new(model, signals.stop.clone()),
        ))
    };
    log_through(Some(&bar));
    let runs = run_seeds(&plan, seeds, make, &|| bar.inc(1));
    log_through(None);
    bar.finish_and_clear();
    let signal = signals.received();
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
        let trained = !r.outcome.theta.is_empty();
        let caption = policy.circuit().caption(r.seed, trained);
        Some(caption + &policy.draw(x, &theta, Some(2)).ok()?)
    });
    let circuit = if plan.experiment.mode == Mode::Classical {
        None
    } else {
        circuit
    };
    let md = plant_fmu.description();
    let units = report::plot::Units {
        states: units(md, &plan.info.states),
        controls: units(md, &plan.info.controls),
    };
    let meta = plan.meta();
    let mut summary = report::summarize(&meta, &runs);
    summary.interrupted = signal.is_some();
    summary.provenance = Some(Box::new(provenance));
    let policies: Vec<_> = if plan.experiment.mode == Mode::Classical {
        Vec::new()
    } else {
        let plant = init_policy::plant_ref(md);
        runs.iter()
            .filter(|r| !r.outcome.theta.is_empty())
            .map(|r| {
                (
                    r.seed,
                    plan.policy_file(plant.clone(), r.seed, &r.outcome.theta),
                )
            })
            .collect()
    };
    let best = report::best_seed(&summary);
    let written = folder::publish(&out_dir, |dir| {
        report::write_files(dir, &summary, &meta, &units, &runs, circuit.as_deref())?;
        report::write_policies(dir, &policies, best)
    });
    drop(lock);
    let errors = runs
        .iter()
        .filter_map(|r| {
            r.outcome
                .error
                .as_ref()
                .map(|e| format!("seed {}: {e}", r.seed))
        })
        .collect();
    let (out, write_error) = match written {
        Ok(()) => (Some(out_dir.clone()), None),
        Err(e) => (None, Some(e.to_string())),
    };
    Ok(Executed {
        summary,
        out_dir: out,
        target: out_dir,
        write_error,
        errors,
        signal,
    })
}
