//! `qimpc-cosim evaluate --policy p.json --fmu plant.fmu`: the closed loop
//! of a saved policy, frozen (no training), with the reports of a run.
//!
//! It is the main job in online mode started from the policy
//! (`--init-policy`) with an optimiser that never moves theta: the same
//! loop, the same files (trajectory.csv, summary.json, plots, policy.json),
//! in a new `results/<id>/evaluate/<run-id>/` by default.

use std::path::PathBuf;
use std::process::ExitCode;

use qimpc::experiment::Mode;

/// Flags of `evaluate`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Examples:
  qimpc-cosim evaluate --policy results/room/receding/latest/policy.json --fmu models/room.fmu
  qimpc-cosim evaluate --policy p.json --fmu room.fmu --steps 50 --seeds 3 --out eval/

The cost reported (J_cl, errors) is the experiment's: <fmu stem>.toml \
beside the FMU, or --config. Exit status: 0 done, 1 the run failed (partial \
results are written), 2 bad input (a policy that does not fit the FMU: the \
message names the file and the field).")]
pub struct Args {
    /// The saved policy (a policy.json of a run).
    #[arg(long, value_name = "JSON")]
    pub policy: PathBuf,
    /// The plant: an FMI 2.0 Co-Simulation FMU.
    #[arg(long, value_name = "FMU")]
    pub fmu: PathBuf,
    /// The experiment TOML (its cost, initial state, parameters; default:
    /// the .toml of the same name beside the FMU, if any).
    #[arg(long, value_name = "TOML")]
    pub config: Option<PathBuf>,
    /// A different FMU as the prediction model (it only feeds the reported
    /// gradient: the policy stays frozen).
    #[arg(long, value_name = "FMU")]
    pub model: Option<PathBuf>,
    /// Control steps T [default: the config's steps, or the FMU's stopTime / stepSize].
    #[arg(long, value_name = "T")]
    pub steps: Option<usize>,
    /// Communication step h in s [default: the config's, or the FMU's stepSize].
    #[arg(long, value_name = "H", allow_negative_numbers = true)]
    pub step_size: Option<f64>,
    /// Seeds 0..K (they differ only with shots) [default: 1].
    #[arg(long, value_name = "K")]
    pub seeds: Option<usize>,
    /// Shots per circuit execution, 0: exact [default: the config's online.policy.shots,
    /// else policy.shots].
    #[arg(long, value_name = "M")]
    pub shots: Option<u64>,
    /// FMU parameters as name=value,... set before initialization.
    #[arg(long, value_delimiter = ',', value_name = "NAME=VALUE")]
    pub param: Vec<String>,
    /// Output folder (default: a new folder results/ID/evaluate/RUN-ID/ per
    /// run, results/ID/evaluate/latest linked to the newest). A DIR that
    /// holds anything is refused unless --overwrite.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// With --out: replace the earlier result set in DIR.
    #[arg(long, requires = "out")]
    pub overwrite: bool,
    /// No progress bar, no header line: only the table, warnings off.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Runs `evaluate`: the main job, online, from the policy, frozen.
pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    super::run::run(super::run::Args {
        fmu: Some(a.fmu),
        config: a.config,
        model: a.model,
        mode: Some(Mode::Online),
        steps: a.steps,
        step_size: a.step_size,
        seeds: a.seeds,
        shots: a.shots,
        param: a.param,
        out: a.out,
        overwrite: a.overwrite,
        quiet: a.quiet,
        init_policy: Some(a.policy),
        evaluate: true,
        ..super::run::Args::default()
    })
}
