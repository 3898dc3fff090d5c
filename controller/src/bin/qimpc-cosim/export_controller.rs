//! `qimpc-cosim export-controller --policy p.json -o room_qimpc.fmu`: the
//! trained controller as an FMI 2.0 Co-Simulation FMU (a thin shell over
//! [`qimpc::export`]).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use qimpc::export::{ControllerExport, export_controller, spec::Kind};
use qimpc::policy_file::PolicyFile;

/// Which controller to export.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum KindArg {
    /// The frozen policy u = pi(x; theta), with direct feedthrough.
    Policy,
    /// QI-MPC itself inside the FMU: the receding optimisation at every
    /// step on the prediction model (--plant, carried in the FMU).
    Receding,
}

impl From<KindArg> for Kind {
    fn from(k: KindArg) -> Self {
        match k {
            KindArg::Policy => Kind::Policy,
            KindArg::Receding => Kind::Receding,
        }
    }
}

/// Flags of `export-controller`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Examples:
  qimpc-cosim export-controller --policy results/room/receding/latest/policy.json -o results/export/room_qimpc.fmu
  qimpc-cosim export-controller --policy p.json --plant models/room.fmu -o room_qimpc.fmu
  qimpc-cosim export-controller --kind receding --policy p.json --plant models/room.fmu \
      --config models/room.toml -o room_mpc.fmu

--kind receding runs the receding loop of `qimpc-cosim --mode receding --init-policy \
p.json` (the config's horizon, iterations, optimiser, cost, reference and constraints, \
exact expectations) inside the FMU on a copy of --plant, from the measured states at \
every step, warm-started.

The controller library is looked up beside qimpc-cosim (target/release or \
target/debug); build it with `cargo build --release -p qimpc_controller`, or \
name it with --library or QIMPC_CONTROLLER_LIBRARY. Exit status: 0 written, 2 bad input (the message \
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
    /// --kind receding: the experiment TOML of the receding loop (horizon,
    /// iterations, optimiser, cost, reference, constraints) [default: the
    /// .toml of the same name beside --plant, as a run].
    #[arg(long, value_name = "TOML")]
    pub config: Option<PathBuf>,
    /// The controller library (default: $QIMPC_CONTROLLER_LIBRARY, else
    /// libqimpc_controller.so beside qimpc-cosim).
    #[arg(long, value_name = "SO")]
    pub library: Option<PathBuf>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Runs `export-controller`.
pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let policy = PolicyFile::load(&a.policy)?;
    let origin = a.policy.display().to_string();
    // Beside qimpc-cosim: target/release or target/debug, or where it was installed.
    let exe = std::env::current_exe().ok();
    let search: Vec<PathBuf> = exe
        .as_deref()
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .into_iter()
        .collect();
    let export = ControllerExport {
        policy: &policy,
        origin: &origin,
        kind: a.kind.into(),
        plant: a.plant.as_deref(),
        config: a.config.as_deref(),
        library: a.library.as_deref(),
        search: &search,
    };
    export_controller(&export, &a.output)?;
    if !a.quiet {
        println!("{}", a.output.display());
    }
    Ok(ExitCode::SUCCESS)
}
