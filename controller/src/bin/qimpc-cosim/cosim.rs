//! `qimpc-cosim cosim room_loop.ssp`: the project's fixed-step master for
//! SSP systems of Co-Simulation FMUs (`fmu::ssp`), writing the CSV of
//! `simulate` (time, then `component.connector` columns).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use fmu::host::write_csv;
use fmu::ssp::{CosimOptions, Scheme, SspArchive, cosimulate};

/// The master's scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SchemeArg {
    /// Initial outputs read after initialisation; a component with direct
    /// feedthrough gets this communication point's inputs (the loop of
    /// `evaluate`).
    Feedthrough,
    /// fmpy's simulate_ssp: connectors start at 0, connections applied
    /// after all components stepped (a one-step delay in a loop).
    Jacobi,
}

/// Flags of `cosim`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Examples:
  qimpc-cosim cosim room_loop.ssp --output-file loop.csv
  qimpc-cosim cosim room_loop.ssp --scheme jacobi --stop-time 2 --step-size 0.1

Rows: feedthrough, t_k = start + k h for k = 0..N with the values at t_k; \
jacobi, as fmpy records them (at t, the values after the step from t). \
Exit status: 0 done, 1 the run failed, 2 bad input.")]
pub struct Args {
    /// The SSP archive (export-system writes one).
    #[arg(value_name = "SSP")]
    pub ssp: PathBuf,
    /// The master's scheme.
    #[arg(long, value_enum, default_value = "feedthrough")]
    pub scheme: SchemeArg,
    /// Start time [default: the SSD's DefaultExperiment, else 0].
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub start_time: Option<f64>,
    /// Stop time [default: the SSD's DefaultExperiment, else the FMUs'].
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub stop_time: Option<f64>,
    /// Communication step [default: the smallest stepSize of the FMUs].
    #[arg(long, value_name = "H", allow_negative_numbers = true)]
    pub step_size: Option<f64>,
    /// The most rows to record.
    #[arg(long, value_name = "N", default_value_t = fmu::limits::DEFAULT_MAX_ROWS)]
    pub max_rows: u64,
    /// Write the CSV here (atomically) instead of to standard output.
    #[arg(long, value_name = "CSV")]
    pub output_file: Option<PathBuf>,
    /// Accepted for symmetry with the other commands (cosim prints only the CSV).
    #[arg(long, short)]
    pub quiet: bool,
}

/// Runs `cosim`.
pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let ssp = SspArchive::open(&a.ssp)?;
    let options = CosimOptions {
        scheme: match a.scheme {
            SchemeArg::Feedthrough => Scheme::Feedthrough,
            SchemeArg::Jacobi => Scheme::Jacobi,
        },
        start_time: a.start_time,
        stop_time: a.stop_time,
        step_size: a.step_size,
        max_rows: Some(a.max_rows),
    };
    let result = match cosimulate(&ssp, &options) {
        Ok(r) => r,
        Err(e @ (fmu::ssp::SspError::Fmu { .. } | fmu::ssp::SspError::Run(_))) => {
            eprintln!("error: {}: {e}", a.ssp.display());
            return Ok(ExitCode::from(1));
        }
        Err(e) => return Err(e).with_context(|| format!("cannot run {}", a.ssp.display())),
    };
    match &a.output_file {
        Some(path) => {
            let mut bytes = Vec::new();
            write_csv(&mut bytes, &result)?;
            qimpc::report::write_atomic(path, &bytes)
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        None => write_csv(std::io::stdout().lock(), &result)?,
    }
    Ok(ExitCode::SUCCESS)
}
