//! [`prepare`]: everything a run needs loaded and checked before anything
//! is written: the config and settings ([`super::settings::resolve`]), the
//! FMUs, the parameters (by instantiating the plant once), the sizes, the
//! output folder.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use fmu::desc::Value;
use fmu::host::Fmu;

use super::error::{Context, RunError, bail};
use super::init_policy;
use super::limits::{self, Limits};
use super::plant;
use super::settings::{Loaded, Settings, apply_weights, flag_of, plant_info, resolve};
use crate::experiment::{Band, ConfigError, Experiment};
use crate::fmu_model::{FmuModel, FmuModelOptions};
use crate::model::Model;
use crate::mpc::runner::Plan;
use crate::policy_file::PolicyFile;
use crate::report::{self, folder};

/// Opens an FMU, naming it on failure.
pub fn open(path: &Path) -> Result<Arc<Fmu>, RunError> {
    Fmu::open(path).with_context(|| format!("cannot open {}", path.display()))
}

/// The identity of an FMU for the provenance.
fn identity(path: &Path, fmu: &Fmu) -> Result<report::FmuIdentity, RunError> {
    let md = fmu.description();
    Ok(report::FmuIdentity {
        path: path.display().to_string(),
        model_name: md.model_name.clone(),
        guid: md.guid.clone(),
        sha256: report::sha256(path).with_context(|| format!("cannot read {}", path.display()))?,
    })
}

/// Everything checked and opened, ready to run ([`super::execute`]).
pub struct Prepared {
    pub(super) plan: Plan,
    pub(super) loaded: Loaded,
    pub(super) plant_fmu: Arc<Fmu>,
    pub(super) model_fmu: Arc<Fmu>,
    pub(super) params: Vec<(String, Value)>,
    pub(super) model_params: Vec<(String, Value)>,
    pub(super) provenance: report::Provenance,
    pub(super) out_dir: PathBuf,
    /// `results/<id>/<mode>/` when the run has a folder of its own there
    /// (no `--out`): its `latest` link is pointed at the run when it ends.
    pub(super) latest: Option<PathBuf>,
    /// The settings the run differs by, for `summary.json`.
    pub(super) settings: report::RunSettings,
    /// The FMI interface and the Model Exchange integrator.
    pub(super) interface: (Option<fmu::host::Interface>, fmu::host::SolverOptions),
}

impl Prepared {
    /// The plan: the experiment, the plant's description, the problem.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }
    /// The config file read, if any.
    pub fn config_file(&self) -> Option<&Path> {
        self.loaded.config.as_deref()
    }
    /// Where the results go.
    pub fn out_dir(&self) -> &Path {
        &self.out_dir
    }
    /// A prediction model instance named `instance`, as a run creates one
    /// per seed: the model FMU (the plant's unless `--model`) with its
    /// parameters, the run's step size, start time and interface (for a
    /// controller stepped from outside, `qimpc.Controller`).
    pub fn prediction_model(&self, instance: &str) -> Result<FmuModel, crate::model::ModelError> {
        let s: Vec<&str> = self.plan.info.states.iter().map(String::as_str).collect();
        let c: Vec<&str> = self.plan.info.controls.iter().map(String::as_str).collect();
        let options = FmuModelOptions {
            step_size: Some(self.plan.problem.dt),
            start_time: Some(self.plan.info.start_time),
            parameters: self.model_params.clone(),
            instance_name: Some(instance.into()),
            interface: self.interface.0,
            solver: self.interface.1.clone(),
        };
        FmuModel::new(&self.model_fmu, &s, &c, options)
    }
}

/// The settings resolved over the config and the plant, before the output
/// folder and the plant's own checks.
struct Planned {
    plan: Plan,
    loaded: Loaded,
    plant_fmu: Arc<Fmu>,
    model_fmu: Arc<Fmu>,
    params: Vec<(String, Value)>,
    model_params: Vec<(String, Value)>,
    estimate: limits::Estimate,
    resolved: Experiment,
}

fn plan(args: &Settings) -> Result<Planned, RunError> {
    let Some(fmu_path) = args.fmu.clone() else {
        bail!("no plant: give --fmu plant.fmu (or a subcommand; see --help)");
    };
    let mut loaded = resolve(args, &fmu_path)?;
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
    let mut model_params = if args.model.is_some() {
        Vec::new()
    } else {
        params.clone()
    };
    // model_parameters: on the prediction model only, after the others.
    let only_model = Experiment {
        parameters: experiment.model_parameters.clone(),
        ..Experiment::default()
    };
    for (name, value) in plant::parameters(model_fmu.description(), &only_model)? {
        model_params.retain(|(n, _)| *n != name);
        model_params.push((name, value));
    }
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
                return RunError::Input(format!("{place}: {err}"));
            }
        }
        RunError::from(err)
    })?;
    // Disturbances must be settable while stepping, on the plant and (when
    // it is told a forecast) on the prediction model.
    let scenario = plan.problem.scenario.clone();
    if let Some(d) = &scenario.disturbances {
        let mut fmus = vec![md];
        if d.forecast != crate::problem::Forecast::None {
            fmus.push(model_fmu.description());
        }
        for fmu_md in fmus {
            for name in &d.table.names {
                crate::problem::check_disturbance(fmu_md, &plan.info.controls, name)
                    .map_err(|e| RunError::Input(format!("{}: {e}", d.table.origin)))?;
            }
        }
    }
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
    Ok(Planned {
        plan,
        loaded,
        plant_fmu,
        model_fmu,
        params,
        model_params,
        estimate,
        resolved,
    })
}

/// The fully resolved configuration as TOML (the config, the settings and
/// what the FMU gives: `--print-config`), without checking the output
/// folder or instantiating the plant.
pub fn resolved_config(args: &Settings) -> Result<String, RunError> {
    let planned = plan(args)?;
    toml::to_string_pretty(&planned.resolved).context("cannot print the configuration")
}

/// Loads and checks everything a run needs, without writing anything:
/// the config and settings, the FMUs, the parameters (by instantiating the
/// plant once), the sizes, the output folder.
pub fn prepare(args: &Settings) -> Result<Prepared, RunError> {
    let started = report::now();
    let Planned {
        plan,
        loaded,
        plant_fmu,
        model_fmu,
        params,
        model_params,
        estimate,
        resolved,
    } = plan(args)?;
    let (out_dir, latest) = match &args.out {
        Some(o) => {
            let dir = folder::check_target(o, args.overwrite).map_err(|e| match e {
                folder::FolderError::IsAFile(p) => RunError::Input(format!(
                    "--out: {} is a file, not a folder: give a folder (it is created if missing)",
                    p.display()
                )),
                e => RunError::Input(format!("--out: {e}")),
            })?;
            (dir, None)
        }
        None if args.overwrite => {
            bail!(
                "--overwrite goes with --out DIR: without --out every run writes a new folder \
                 under results/<id>/<mode>/"
            )
        }
        None => {
            let parent = PathBuf::from("results")
                .join(&plan.experiment.id)
                .join(plan.run_name());
            (folder::new_run_folder(&parent), Some(parent))
        }
    };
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
            RunError::Input(format!(
                "the plant FMU refused to instantiate{}: {e}",
                if given.is_empty() {
                    String::new()
                } else {
                    format!(" with the parameters {}", given.join(", "))
                }
            ))
        })?;
        let x = probe
            .state()
            .map_err(|e| RunError::Input(format!("cannot read the plant's state: {e}")))?;
        if let Some((i, v)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            bail!(
                "the plant's initial state `{}` is not finite ({v})",
                plan.info.states[i]
            );
        }
    }
    let fmu_path = args.fmu.as_deref().unwrap_or(Path::new(""));
    let provenance = report::Provenance {
        started,
        command_line: std::env::args_os()
            .map(|a| a.to_string_lossy().into_owned())
            .collect(),
        qimpc_version: report::VERSION.into(),
        git_hash: report::GIT_HASH.into(),
        config_file: loaded.config.as_ref().map(|c| c.display().to_string()),
        plant: identity(fmu_path, &plant_fmu)?,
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
    let settings = run_settings(&plan, &out_dir, latest.is_some(), &provenance);
    Ok(Prepared {
        plan,
        loaded,
        plant_fmu,
        model_fmu,
        params,
        model_params,
        provenance,
        out_dir,
        latest,
        settings,
        interface: args.interface_and_solver(),
    })
}

/// The settings a run differs by, as `summary.json` lists them.
fn run_settings(
    plan: &Plan,
    out_dir: &Path,
    own_folder: bool,
    provenance: &report::Provenance,
) -> report::RunSettings {
    use crate::experiment::{ActionMap, Mode};
    let e = &plan.experiment;
    let circuit = e.mode != Mode::Classical;
    let policy = e.mode_policy();
    report::RunSettings {
        run_id: own_folder
            .then(|| {
                out_dir
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
            })
            .flatten(),
        out: out_dir.display().to_string(),
        mode: plan.run_name().to_string(),
        map: circuit.then(|| {
            match policy.map {
                ActionMap::Scale => "scale",
                ActionMap::Clip => "clip",
            }
            .to_string()
        }),
        qubits: circuit.then_some(plan.vqc.n_qubits),
        layers: circuit.then_some(plan.vqc.layers),
        shots: provenance.shots,
        seeds: e.seeds,
        steps: plan.problem.steps,
        step_size: plan.problem.dt,
        horizon: (e.mode != Mode::Online).then_some(e.receding.horizon),
        init_policy: provenance.init_policy.clone(),
        config_file: provenance.config_file.clone(),
    }
}
