//! `qimpc-cosim export-system --plant room.fmu --controller room_qimpc.fmu
//! -o room_loop.ssp`: the closed loop as an SSP 1.0 archive (a thin shell
//! over [`fmu::ssp::write_closed_loop`]).

use std::path::PathBuf;
use std::process::ExitCode;

use fmu::ssp::write_closed_loop;

/// Flags of `export-system`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Example:
  qimpc-cosim export-system --plant models/room.fmu --controller room_qimpc.fmu -o room_loop.ssp

Run it with `qimpc-cosim cosim room_loop.ssp`, or with fmpy's \
fmpy.ssp.simulation.simulate_ssp. Exit status: 0 written, 2 bad input (a \
controller variable the plant lacks is named).")]
pub struct Args {
    /// The plant: an FMI 2.0 Co-Simulation FMU.
    #[arg(long, value_name = "FMU")]
    pub plant: PathBuf,
    /// The controller: an FMU whose inputs are named as plant outputs and
    /// whose outputs are named as plant inputs (export-controller writes one).
    #[arg(long, value_name = "FMU")]
    pub controller: PathBuf,
    /// The SSP archive to write.
    #[arg(long, short = 'o', value_name = "SSP")]
    pub output: PathBuf,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Runs `export-system`.
pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    write_closed_loop(&a.plant, &a.controller, &a.output)?;
    if !a.quiet {
        println!("{}", a.output.display());
    }
    Ok(ExitCode::SUCCESS)
}
