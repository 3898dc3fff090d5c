//! `qimpc-cosim simulate`: simulate an FMU with an input table, like
//! `fmpy simulate`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use fmu::host::{Fmu, SimulateOptions, read_csv, write_csv};

/// Flags of `simulate`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Times default to the FMU's DefaultExperiment (start 0, stop start + 1 when \
absent); the step defaults to its stepSize, doubled until there are at most \
1000 steps, as in fmpy.

Input and output tables use the FMI cross-check CSV format: a header of \
quoted names with time first, then one row per time stamp. Continuous Real \
inputs are interpolated linearly, discrete ones (and tunable parameters) held; \
a repeated time stamp is an event.

Examples:
  qimpc-cosim simulate models/room.fmu --output-file room.csv
  qimpc-cosim simulate models/room.fmu --input-file heat.csv --start-values T_out=10 dt=0.05")]
pub struct Args {
    /// The FMU: a .fmu archive or an extracted folder.
    pub fmu: PathBuf,
    /// Start time (s) [default: DefaultExperiment startTime, else 0].
    #[arg(long, value_name = "T")]
    pub start_time: Option<f64>,
    /// Stop time (s) [default: DefaultExperiment stopTime, else start + 1].
    #[arg(long, value_name = "T")]
    pub stop_time: Option<f64>,
    /// Communication step and output interval (s) [default: DefaultExperiment stepSize].
    #[arg(long, value_name = "H")]
    pub step: Option<f64>,
    /// Relative tolerance passed to fmi2SetupExperiment [default: DefaultExperiment tolerance].
    #[arg(long, value_name = "TOL")]
    pub relative_tolerance: Option<f64>,
    /// CSV file with input signals (time first, quoted names).
    #[arg(long, value_name = "CSV")]
    pub input_file: Option<PathBuf>,
    /// Start values and parameters, set before initialization.
    #[arg(long, value_name = "NAME=VALUE", num_args = 1.., value_parser = parse_start_value)]
    pub start_values: Vec<(String, String)>,
    /// Where to write the results as CSV [default: standard output].
    #[arg(long, value_name = "CSV")]
    pub output_file: Option<PathBuf>,
    /// Variables to record [default: all outputs].
    #[arg(long, value_name = "NAME", num_args = 1..)]
    pub output_variables: Option<Vec<String>>,
    /// Ask the FMU for debug logging and print its messages.
    #[arg(long)]
    pub debug_logging: bool,
}

fn parse_start_value(s: &str) -> Result<(String, String), String> {
    let (name, value) = s
        .split_once('=')
        .ok_or_else(|| format!("\"{s}\" is not NAME=VALUE"))?;
    if name.trim().is_empty() {
        return Err(format!("\"{s}\" has no variable name"));
    }
    Ok((name.trim().to_string(), value.to_string()))
}

/// Prints the FMU's log messages to standard error.
struct StderrLogger {
    level: log::LevelFilter,
}

impl log::Log for StderrLogger {
    fn enabled(&self, m: &log::Metadata<'_>) -> bool {
        m.level() <= self.level
    }
    fn log(&self, r: &log::Record<'_>) {
        if self.enabled(r.metadata()) {
            let level = match r.level() {
                log::Level::Error => "error",
                log::Level::Warn => "warning",
                _ => "info",
            };
            eprintln!("{level}: {}: {}", r.target(), r.args());
        }
    }
    fn flush(&self) {}
}

pub(crate) fn install_logger(verbose: bool) {
    let level = if verbose {
        log::LevelFilter::Info
    } else {
        log::LevelFilter::Warn
    };
    let logger = Box::leak(Box::new(StderrLogger { level }));
    if log::set_logger(logger).is_ok() {
        log::set_max_level(level);
    }
}

/// Runs `simulate`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    install_logger(args.debug_logging);
    let input = args
        .input_file
        .as_deref()
        .map(|p| read_csv(p).context("cannot read the --input-file table"))
        .transpose()?;
    let fmu =
        Fmu::open(&args.fmu).with_context(|| format!("cannot open {}", args.fmu.display()))?;
    let options = SimulateOptions {
        start_time: args.start_time,
        stop_time: args.stop_time,
        output_interval: args.step,
        relative_tolerance: args.relative_tolerance,
        start_values: args.start_values,
        input,
        output_variables: args.output_variables,
        logging_on: args.debug_logging,
    };
    let result = match fmu::host::simulate(&fmu, &options) {
        Ok(r) => r,
        // A failing FMU is a failed run (1), not bad input (2).
        Err(e @ (fmu::host::Error::Call { .. } | fmu::host::Error::Instantiate { .. })) => {
            eprintln!("error: simulating {}: {e}", args.fmu.display());
            return Ok(ExitCode::from(1));
        }
        Err(e) => return Err(e).with_context(|| format!("cannot simulate {}", args.fmu.display())),
    };
    for w in &result.warnings {
        eprintln!("warning: {w}");
    }
    match &args.output_file {
        Some(path) => {
            // Atomic: a full disk leaves the old file (or none), not a cut CSV.
            let mut bytes = Vec::new();
            write_csv(&mut bytes, &result)?;
            qimpc::report::write_atomic(path, &bytes)
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        None => write_csv(std::io::stdout().lock(), &result)?,
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        args: Args,
    }

    #[test]
    fn flags_parse_like_fmpy() {
        let cli = Cli::try_parse_from([
            "simulate",
            "room.fmu",
            "--stop-time",
            "5",
            "--start-values",
            "T_out=10",
            "dt=0.05",
            "--output-variables",
            "T1",
        ])
        .unwrap();
        assert_eq!(cli.args.stop_time, Some(5.0));
        assert_eq!(
            cli.args.start_values,
            [
                ("T_out".to_string(), "10".to_string()),
                ("dt".into(), "0.05".into())
            ]
        );
        assert_eq!(cli.args.output_variables, Some(vec!["T1".to_string()]));
        let e =
            Cli::try_parse_from(["simulate", "room.fmu", "--start-values", "T_out"]).unwrap_err();
        assert!(e.to_string().contains("\"T_out\" is not NAME=VALUE"), "{e}");
    }
}
