//! `qimpc-cosim export-controller --policy p.json -o room_qimpc.fmu`: the
//! trained controller as an FMI 2.0 Co-Simulation FMU.
//!
//! The archive holds the one controller library of the workspace
//! (`libqimpc_controller.so`, built by `cargo build --release -p
//! qimpc_controller`), the policy and `controller.json` under `resources/`;
//! the library writes the description from them, so the FMU's inputs are
//! the policy's states, its outputs the controls with their bounds, its
//! tunable parameters theta[0..].

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use qimpc::policy_file::PolicyFile;
use qimpc_controller_spec as spec;

/// The spec types of the controller library, shared by file (the CLI
/// cannot depend on the cdylib crate, which depends on this one).
#[path = "../../../../controller-fmu/src/spec.rs"]
#[allow(dead_code)]
mod qimpc_controller_spec;

/// The controller library's file name.
const LIBRARY: &str = "libqimpc_controller.so";

/// Which controller to export.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum KindArg {
    /// The frozen policy u = pi(x; theta), with direct feedthrough.
    Policy,
    /// QI-MPC itself inside the FMU: the receding optimisation at every
    /// step on the prediction model (--plant, carried in the FMU).
    Receding,
}

/// Flags of `export-controller`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Examples:
  qimpc-cosim export-controller --policy results/room/receding/policy.json -o room_qimpc.fmu
  qimpc-cosim export-controller --policy p.json --plant models/room.fmu -o room_qimpc.fmu

The controller library is looked up beside qimpc-cosim (target/release or \
target/debug); build it with `cargo build --release -p qimpc_controller`, or \
name it with --library. Exit status: 0 written, 2 bad input (the message \
names the file and the field).")]
pub struct Args {
    /// The saved policy (a policy.json of a run).
    #[arg(long, value_name = "JSON")]
    pub policy: PathBuf,
    /// The FMU to write.
    #[arg(long, short = 'o', value_name = "FMU")]
    pub output: PathBuf,
    /// The controller: the frozen policy or the receding optimisation.
    #[arg(long, value_enum, default_value = "policy")]
    pub kind: KindArg,
    /// The plant FMU the policy drives: its state and control names are
    /// checked against the policy's and its DefaultExperiment is copied.
    /// Required by --kind receding, whose prediction model it becomes (a
    /// copy travels in the FMU's resources).
    #[arg(long, value_name = "FMU")]
    pub plant: Option<PathBuf>,
    /// --kind receding: the experiment TOML whose receding settings (horizon,
    /// iterations, optimiser, cost, reference, constraints) the controller
    /// runs (default: the .toml of the same name beside --plant, as a run).
    #[arg(long, value_name = "TOML")]
    pub config: Option<PathBuf>,
    /// The controller library (default: libqimpc_controller.so beside qimpc-cosim).
    #[arg(long, value_name = "SO")]
    pub library: Option<PathBuf>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// The default experiment when no plant is given.
const DEFAULT_STOP: f64 = 10.0;
const DEFAULT_STEP: f64 = 0.1;

fn library(arg: Option<&Path>) -> anyhow::Result<PathBuf> {
    if let Some(p) = arg {
        if !p.is_file() {
            bail!("--library {}: no such file", p.display());
        }
        return Ok(p.to_path_buf());
    }
    let exe = std::env::current_exe().context("cannot locate qimpc-cosim")?;
    let dir = exe.parent().unwrap_or(Path::new("."));
    let beside = dir.join(LIBRARY);
    if beside.is_file() {
        return Ok(beside);
    }
    bail!(
        "the controller library {LIBRARY} is not beside {}: build it with \
         `cargo build --release -p qimpc_controller` or give --library",
        exe.display()
    )
}

/// Runs `export-controller`.
pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    if a.kind == KindArg::Receding && a.plant.is_none() {
        bail!("--kind receding needs --plant: the prediction model the controller carries");
    }
    if a.kind == KindArg::Policy && a.config.is_some() {
        bail!("--config: only --kind receding reads an experiment");
    }
    let policy = PolicyFile::load(&a.policy)?;
    let lib = library(a.library.as_deref())?;
    let model_name = a
        .output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.is_empty())
        .with_context(|| format!("-o {}: not a file name", a.output.display()))?;
    let (mut stop, mut step) = (DEFAULT_STOP, DEFAULT_STEP);
    let mut resources = Vec::new();
    if let Some(plant) = &a.plant {
        let fmu = fmu::host::Fmu::open(plant)?;
        let md = fmu.description();
        let names = |c: fmu::vocab::Causality| {
            md.variables_with(c)
                .map(|v| v.name.clone())
                .collect::<Vec<_>>()
        };
        let outputs = names(fmu::vocab::Causality::Output);
        let inputs = names(fmu::vocab::Causality::Input);
        // The policy's states and controls must be among the plant's.
        let origin = a.policy.display().to_string();
        for (field, ours, theirs, what) in [
            ("states", &policy.states, &outputs, "outputs"),
            ("controls", &policy.controls, &inputs, "inputs"),
        ] {
            let missing: Vec<&str> = ours
                .iter()
                .filter(|n| !theirs.contains(n))
                .map(String::as_str)
                .collect();
            if !missing.is_empty() {
                bail!(
                    "{origin}: `{field}`: [{}] not among the {what} [{}] of --plant {}",
                    missing.join(", "),
                    theirs.join(", "),
                    plant.display()
                );
            }
        }
        if md.guid != policy.plant.guid {
            log::warn!(
                "{origin}: the policy was trained on {} with guid {}, --plant {} has guid {}",
                policy.plant.model_name,
                policy.plant.guid,
                plant.display(),
                md.guid
            );
        }
        if let Some(e) = &md.default_experiment {
            stop = e.stop_time.unwrap_or(stop);
            step = e.step_size.unwrap_or(step);
        }
    }
    let kind = match a.kind {
        KindArg::Policy => spec::Kind::Policy,
        KindArg::Receding => {
            let plant = a.plant.as_deref().expect("checked above");
            let (stop_r, step_r) = super::export_receding::resources(
                &a.policy,
                plant,
                a.config.as_deref(),
                &mut resources,
            )?;
            (stop, step) = (stop_r, step_r);
            spec::Kind::Receding
        }
    };
    let spec = spec::ControllerSpec::new(kind, &model_name, stop, step);
    let policy_text =
        std::fs::read(&a.policy).with_context(|| format!("--policy {}", a.policy.display()))?;
    resources.push((spec::POLICY_FILE.to_string(), policy_text));
    resources.push((spec::SPEC_FILE.to_string(), spec.to_json().into_bytes()));
    if let Some(dir) = a.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("-o {}", a.output.display()))?;
    }
    fmu::pack::package_slave(&lib, &resources, &a.output)?;
    if !a.quiet {
        println!("{}", a.output.display());
    }
    Ok(ExitCode::SUCCESS)
}
