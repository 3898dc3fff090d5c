//! `qimpc-cosim simulate`: simulate an FMU with an input table, like
//! `fmpy simulate`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use fmu::desc::ModelDescription;
use fmu::host::{Error, Fmu, SimulateOptions, SimulationResult, read_csv, write_csv};

/// Flags of `simulate`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Times default to the FMU's DefaultExperiment (start 0, stop start + 1 when \
absent); the step defaults to its stepSize, doubled until there are at most \
1000 steps, as in fmpy. A run that would record more than --max-rows rows \
(default 1000000) is refused before it starts.

Input and output tables use the FMI cross-check CSV format: a header of \
quoted names with time first, then one row per time stamp. Continuous Real \
inputs are interpolated linearly, discrete ones (and tunable parameters) held; \
a repeated time stamp is an event.

FMI 3.0 Co-Simulation: the host does not allow early return from a step \
(fmpy's default) unless --early-return is given; `info` shows whether the \
FMU might return early.

Examples:
  qimpc-cosim simulate models/room.fmu --output-file room.csv
  qimpc-cosim simulate models/room.fmu --input-file heat.csv --start-values T_out=10 dt=0.05")]
pub struct Args {
    /// The FMU: a .fmu archive or an extracted folder (anywhere on the line).
    pub fmu: Option<PathBuf>,
    /// Start time (s) [default: DefaultExperiment startTime, else 0].
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub start_time: Option<f64>,
    /// Stop time (s) [default: DefaultExperiment stopTime, else start + 1].
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub stop_time: Option<f64>,
    /// Communication step and output interval (s) [default: DefaultExperiment stepSize].
    #[arg(long, value_name = "H", allow_negative_numbers = true, visible_aliases = ["step-size", "output-interval"])]
    pub step: Option<f64>,
    /// The most rows to record: a longer run is refused before it starts.
    #[arg(long, value_name = "N", default_value_t = fmu::limits::DEFAULT_MAX_ROWS)]
    pub max_rows: u64,
    /// Relative tolerance passed to fmi2SetupExperiment [default: DefaultExperiment tolerance].
    #[arg(long, value_name = "TOL")]
    pub relative_tolerance: Option<f64>,
    /// CSV file with input signals (time first, quoted names).
    #[arg(long, value_name = "CSV")]
    pub input_file: Option<PathBuf>,
    /// Start values and parameters, set before initialization.
    #[arg(long, value_name = "NAME=VALUE", num_args = 1..)]
    pub start_values: Vec<String>,
    /// Where to write the results as CSV [default: standard output].
    #[arg(long, value_name = "CSV")]
    pub output_file: Option<PathBuf>,
    /// Variables to record [default: all outputs].
    #[arg(long, value_name = "NAME", num_args = 1..)]
    pub output_variables: Option<Vec<String>>,
    /// Ask the FMU for debug logging and print its messages.
    #[arg(long)]
    pub debug_logging: bool,
    /// The FMI interface: cs (Co-Simulation) or me (Model Exchange, integrated
    /// by the host) [default: cs where the FMU offers it, else me].
    #[arg(long, value_name = "cs|me", value_parser = ["cs", "me"])]
    pub interface: Option<String>,
    /// The integrator for Model Exchange: euler (fixed step = the output
    /// interval, as fmpy's Euler), tsit45 (explicit 5(4), non-stiff), bdf
    /// (stiff, as fmpy's CVode) or esdirk34 (stiff); the error-controlled
    /// ones use --relative-tolerance [default 1e-5].
    #[arg(long, value_name = "NAME", default_value = "bdf", value_parser = fmu::host::Solver::NAMES)]
    pub solver: String,
    /// Run the FMU in a child process (for untrusted FMUs): a crash in the
    /// FMU (a signal, an abort, exit()) becomes an error naming the FMU, the
    /// call and the signal, and the rows recorded before it are written.
    /// FMI 2.0 Co-Simulation only; slower per step (a pipe round trip per
    /// call).
    #[arg(long)]
    pub isolate: bool,
    /// FMI 3.0 Co-Simulation: allow the FMU to return early from a step
    /// where it declares mightReturnEarlyFromDoStep (each early return is a
    /// row off the grid) [default: no early return, as fmpy].
    #[arg(long)]
    pub early_return: bool,
}

/// The hidden subcommand the host re-executes itself with for `--isolate`.
pub const ISOLATED_SUBCOMMAND: &str = "__isolated-fmu";

/// Flags of the hidden `__isolated-fmu` subcommand: the child process of
/// `simulate --isolate`, speaking the host's pipe protocol on its standard
/// input and output.
#[derive(Debug, clap::Args)]
pub struct IsolatedArgs {
    /// The FMU (archive or folder).
    fmu: PathBuf,
    /// The instance name.
    name: String,
    /// Ask the FMU for debug logging.
    #[arg(long)]
    logging: bool,
}

/// Runs the child of `simulate --isolate`.
pub fn serve_isolated(args: IsolatedArgs) -> anyhow::Result<ExitCode> {
    install_logger(args.logging);
    match fmu::host::isolate::serve(&args.fmu, &args.name, args.logging) {
        Ok(()) => Ok(ExitCode::SUCCESS),
        Err(e) => {
            eprintln!("error: the isolated {}: {e}", args.fmu.display());
            Ok(ExitCode::from(1))
        }
    }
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

/// The FMU positional, also when it follows a list flag (`--start-values
/// a=1 room.fmu`, `--output-variables T1 room.fmu`), where clap takes it for
/// one more value: a trailing value that is no `NAME=VALUE` (start values)
/// or that names an existing file or folder (output variables) is the FMU.
fn take_fmu(args: &mut Args) -> anyhow::Result<PathBuf> {
    if let Some(p) = args.fmu.take() {
        return Ok(p);
    }
    if args.start_values.last().is_some_and(|v| !v.contains('=')) {
        return Ok(PathBuf::from(args.start_values.pop().unwrap_or_default()));
    }
    if let Some(vars) = &mut args.output_variables
        && vars.len() > 1
        && vars.last().is_some_and(|v| Path::new(v).exists())
    {
        return Ok(PathBuf::from(vars.pop().unwrap_or_default()));
    }
    anyhow::bail!("no FMU given: qimpc-cosim simulate <FMU> [flags]")
}

/// Up to three names of `candidates` close to `name`, best first.
fn near_names<'a>(name: &str, candidates: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    let mut scored: Vec<(f64, &str)> = candidates
        .map(|c| (strsim::jaro_winkler(name, c), c))
        .filter(|(score, _)| *score >= 0.8)
        .collect();
    scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(b.1)));
    scored.into_iter().take(3).map(|(_, c)| c).collect()
}

/// The error for an unknown variable, with the near names.
fn unknown_variable(md: &ModelDescription, name: &str, path: &Path, flag: &str) -> anyhow::Error {
    let near = near_names(name, md.variables.iter().map(|v| v.name.as_str()));
    let hint = match near.as_slice() {
        [] => String::new(),
        names => format!(
            "; did you mean {}?",
            names
                .iter()
                .map(|n| format!("\"{n}\""))
                .collect::<Vec<_>>()
                .join(" or ")
        ),
    };
    anyhow::anyhow!(
        "{flag}: {} has no variable \"{name}\"{hint} (`qimpc-cosim info {}` lists them)",
        path.display(),
        path.display()
    )
}

/// Runs `simulate`.
pub fn run(mut args: Args) -> anyhow::Result<ExitCode> {
    install_logger(args.debug_logging);
    let fmu_path = take_fmu(&mut args)?;
    let start_values = args
        .start_values
        .iter()
        .map(|s| parse_start_value(s).map_err(|e| anyhow::anyhow!("--start-values: {e}")))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let input = args
        .input_file
        .as_deref()
        .map(|p| read_csv(p).context("cannot read the --input-file table"))
        .transpose()?;
    // Isolated, the FMU's library is loaded in the child only.
    let (fmu, md) = if args.isolate {
        let md = ModelDescription::read(&fmu_path)
            .with_context(|| format!("cannot open {}", fmu_path.display()))?;
        if md.is_fmi3() || !md.has_co_simulation || args.interface.as_deref() == Some("me") {
            anyhow::bail!(
                "--isolate: runs FMI 2.0 Co-Simulation FMUs only; {} is {}",
                fmu_path.display(),
                if md.is_fmi3() {
                    "an FMI 3.0 FMU"
                } else if md.has_co_simulation {
                    "asked for with --interface me"
                } else {
                    "Model Exchange only"
                }
            );
        }
        (None, md)
    } else {
        let fmu =
            Fmu::open(&fmu_path).with_context(|| format!("cannot open {}", fmu_path.display()))?;
        let md = fmu.description().clone();
        (Some(fmu), md)
    };
    let options = SimulateOptions {
        start_time: args.start_time,
        stop_time: args.stop_time,
        output_interval: args.step,
        relative_tolerance: args.relative_tolerance,
        start_values,
        input,
        output_variables: args.output_variables,
        logging_on: args.debug_logging,
        max_rows: Some(args.max_rows),
        interface: args
            .interface
            .as_deref()
            .and_then(fmu::host::Interface::parse),
        solver: fmu::host::Solver::parse(&args.solver).unwrap_or_default(),
        early_return: args.early_return,
    };
    let (outcome, mut partial) = match &fmu {
        Some(fmu) => (fmu::host::simulate(fmu, &options), None),
        None => isolated(&fmu_path, &md, &options)?,
    };
    let result = match outcome {
        Ok(r) => r,
        // A failing FMU is a failed run (1), not bad input (2).
        Err(
            e @ (Error::Call { .. }
            | Error::Instantiate { .. }
            | Error::Events { .. }
            | Error::Solver { .. }
            | Error::Crashed { .. }
            | Error::Isolated(_)),
        ) => {
            eprintln!("error: simulating {}: {e}", fmu_path.display());
            if let Some(p) = partial.take() {
                write_result(args.output_file.as_deref(), &p)?;
                if let Some(out) = &args.output_file {
                    eprintln!(
                        "note: the {} rows recorded before the failure are in {}",
                        p.rows.len(),
                        out.display()
                    );
                }
            }
            return Ok(ExitCode::from(1));
        }
        Err(Error::UnknownVariable(name)) => {
            let flag = if options.start_values.iter().any(|(n, _)| *n == name) {
                "--start-values"
            } else if options
                .output_variables
                .iter()
                .flatten()
                .any(|n| *n == name)
            {
                "--output-variables"
            } else {
                "--input-file column"
            };
            return Err(unknown_variable(&md, &name, &fmu_path, flag));
        }
        Err(e @ Error::TooManyRows { .. }) => {
            anyhow::bail!(
                "--step: {e} (set by --step, --start-time, --stop-time or the FMU's \
                 DefaultExperiment); raise the limit with --max-rows N"
            )
        }
        Err(e @ Error::TooManyValues { .. }) => {
            anyhow::bail!(
                "{}: {e}: pick them with --output-variables, or raise --max-rows",
                fmu_path.display()
            )
        }
        Err(Error::BadValue { name, message }) if name == "relative tolerance" => {
            anyhow::bail!("--relative-tolerance: {message}")
        }
        Err(Error::Unsupported(what)) => {
            anyhow::bail!(
                "--interface: {} does not support {what}",
                fmu_path.display()
            )
        }
        Err(Error::BadValue { name, message }) if name == "step" => {
            anyhow::bail!("--step: {message}")
        }
        Err(Error::BadValue { name, message }) if name.ends_with(" time") => {
            let flag = format!("--{}", name.replace(' ', "-"));
            let given = if name == "start time" {
                args.start_time.is_some()
            } else {
                args.stop_time.is_some()
            };
            if given {
                anyhow::bail!("{flag}: {message}")
            }
            anyhow::bail!(
                "{}: the DefaultExperiment {name}: {message} (give {flag})",
                fmu_path.display()
            )
        }
        Err(Error::BadValue { name, message }) if name.starts_with("DefaultExperiment") => {
            anyhow::bail!("{}: {name} {message}", fmu_path.display())
        }
        Err(e) => return Err(e).with_context(|| format!("cannot simulate {}", fmu_path.display())),
    };
    for w in &result.warnings {
        eprintln!("warning: {w}");
    }
    write_result(args.output_file.as_deref(), &result)?;
    Ok(ExitCode::SUCCESS)
}

/// Writes `result` as CSV to `path` (atomically: a full disk leaves the old
/// file, or none, not a cut CSV), or to standard output.
fn write_result(path: Option<&Path>, result: &SimulationResult) -> anyhow::Result<()> {
    match path {
        Some(path) => {
            let mut bytes = Vec::new();
            write_csv(&mut bytes, result)?;
            qimpc::report::write_atomic(path, &bytes)
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        None => write_csv(std::io::stdout().lock(), result)?,
    }
    Ok(())
}

/// `simulate --isolate`: the run against the FMU in a child process (this
/// binary's [`ISOLATED_SUBCOMMAND`]); on a failure after the start, the
/// rows recorded before it.
#[allow(clippy::type_complexity)]
fn isolated(
    fmu_path: &Path,
    md: &ModelDescription,
    options: &SimulateOptions,
) -> anyhow::Result<(Result<SimulationResult, Error>, Option<SimulationResult>)> {
    let exe = std::env::current_exe().context("--isolate: cannot find this program")?;
    let spawned = fmu::host::isolate::IsolatedInstance::spawn(
        &exe,
        &[ISOLATED_SUBCOMMAND],
        fmu_path,
        &md.co_simulation.model_identifier,
        &fmu::host::InstanceOptions {
            logging_on: options.logging_on,
            visible: false,
            early_return: false, // FMI 2.0 only
        },
    );
    let mut inst = match spawned {
        Ok(i) => i,
        Err(e) => return Ok((Err(e), None)),
    };
    Ok(match fmu::host::simulate_cs_partial(&mut inst, options) {
        Ok(r) => (Ok(r), None),
        Err(i) => (Err(i.error), i.partial),
    })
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
        assert_eq!(cli.args.start_values, ["T_out=10", "dt=0.05"]);
        assert_eq!(cli.args.output_variables, Some(vec!["T1".to_string()]));
        let e = parse_start_value("T_out").unwrap_err();
        assert!(e.contains("\"T_out\" is not NAME=VALUE"), "{e}");
    }

    #[test]
    fn fmpy_spellings_and_the_fmu_anywhere() {
        for flag in ["--step", "--step-size", "--output-interval"] {
            let cli = Cli::try_parse_from(["simulate", flag, "0.5", "room.fmu"]).unwrap();
            assert_eq!(cli.args.step, Some(0.5), "{flag}");
        }
        let mut cli =
            Cli::try_parse_from(["simulate", "--start-values", "a=1", "room.fmu"]).unwrap();
        assert_eq!(take_fmu(&mut cli.args).unwrap(), PathBuf::from("room.fmu"));
        assert_eq!(cli.args.start_values, ["a=1"]);
        let mut cli = Cli::try_parse_from(["simulate", "--stop-time", "1"]).unwrap();
        let e = take_fmu(&mut cli.args).unwrap_err().to_string();
        assert!(e.contains("no FMU given"), "{e}");
    }

    #[test]
    fn near_names_are_suggested() {
        let names = ["T1", "T2", "T_out", "P1", "heat_loss"];
        assert_eq!(near_names("T_ou", names.into_iter()), ["T_out"]);
        assert_eq!(near_names("heat_los", names.into_iter()), ["heat_loss"]);
        assert!(near_names("zzzz", names.into_iter()).is_empty());
    }
}
