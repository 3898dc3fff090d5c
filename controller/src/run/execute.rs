//! [`execute`]: runs every seed of a [`Prepared`] run in parallel and
//! publishes the results as one set in its output folder; returns them in
//! memory too ([`Executed`]). A front end follows the run through an
//! [`Observer`] and stops it through a flag.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use fmu::desc::Value;

use super::error::RunError;
use super::init_policy;
use super::interrupt::Interruptible;
use super::plant::units;
use super::prepare::Prepared;
use crate::experiment::Mode;
use crate::fmu_model::{FmuModel, FmuModelOptions};
use crate::mpc::runner::run_seeds;
use crate::policy_file::PolicyFile;
use crate::report::{self, RunMeta, SeedRun, folder};

/// What a run tells its front end (the CLI's header line and progress bar).
pub trait Observer: Sync {
    /// The output folder is taken; the first step comes next.
    fn started(&self, _run: &Started<'_>) {}
    /// One control step of one seed is done.
    fn step(&self) {}
    /// Every seed has ended; the results are being written.
    fn finished(&self) {}
}

/// An [`Observer`] that ignores everything.
impl Observer for () {}

/// What is about to run.
#[derive(Debug, Clone, Copy)]
pub struct Started<'a> {
    /// Experiment id.
    pub id: &'a str,
    /// The run's name (its mode: `receding`, `online`, ...).
    pub run_name: &'a str,
    /// Seeds.
    pub seeds: usize,
    /// Control steps per seed.
    pub steps: usize,
    /// The config file read, if any.
    pub config: Option<&'a Path>,
    /// Where the results go.
    pub out_dir: &'a Path,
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
    /// Whether the stop flag ended the run early.
    pub interrupted: bool,
    /// What the reports know about the plant and the run.
    pub meta: RunMeta,
    /// Every seed's run, in seed order (the trajectories of `trajectory.csv`).
    pub runs: Vec<SeedRun>,
    /// The trained policy of each VQC seed (as `seeds/<seed>/policy.json`).
    pub policies: Vec<(u64, PolicyFile)>,
    /// The seed whose policy is `policy.json` (the lowest J_cl).
    pub best: Option<u64>,
}

/// Runs every seed and publishes the results as one set. A bad input is an
/// `Err` (a second writer on the same folder, too); a failed or
/// interrupted run (`stop` set: each seed ends after its current step) is
/// an `Ok` whose summary says so.
pub fn execute(
    prepared: Prepared,
    observer: &dyn Observer,
    stop: Arc<AtomicBool>,
) -> Result<Executed, RunError> {
    let Prepared {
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
        interface,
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
    observer.started(&Started {
        id: &plan.experiment.id,
        run_name: plan.run_name(),
        seeds,
        steps: plan.problem.steps,
        config: loaded.config.as_deref(),
        out_dir: &out_dir,
    });
    let make = |seed: u64| {
        let s: Vec<&str> = states.iter().map(String::as_str).collect();
        let c: Vec<&str> = controls.iter().map(String::as_str).collect();
        let options = |name: String, parameters: Vec<(String, Value)>| FmuModelOptions {
            step_size: Some(dt),
            start_time: Some(start),
            parameters,
            instance_name: Some(name),
            interface: interface.0,
            solver: interface.1.clone(),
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
            Interruptible::new(plant, stop.clone()),
            Interruptible::new(model, stop.clone()),
        ))
    };
    let runs = run_seeds(&plan, seeds, make, &|| observer.step());
    observer.finished();
    let interrupted = stop.load(Ordering::SeqCst);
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
        let caption = policy.caption(r.seed, trained);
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
    summary.interrupted = interrupted;
    summary.provenance = Some(Box::new(provenance));
    summary.settings = Some(settings);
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
    if let (Ok(()), Some(parent), Some(name)) = (&written, &latest, out_dir.file_name())
        && let Err(e) = folder::point_latest(parent, &name.to_string_lossy())
    {
        log::warn!("cannot point {}/latest at this run: {e}", parent.display());
    }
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
        interrupted,
        meta,
        runs,
        policies,
        best,
    })
}
