//! `qimpc-cosim --fmu plant.fmu`: train a VQC policy in closed loop with a
//! plant FMU and write trajectories, a summary and plots.
//!
//! The job itself is the library's ([`qimpc::run`]): the flags are its
//! [`run::Settings`], resolved over the config and checked ([`run::prepare`]),
//! then run and published ([`run::execute`]). This shell draws the header
//! line and the progress bar, stops the run on SIGINT/SIGTERM, prints the
//! table and sets the exit code.

use std::io::IsTerminal;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

use qimpc::report;
/// The FMU's units of some variables (the `report` subcommand's plots use it too).
pub use qimpc::run::plant::units;
use qimpc::run::{self, Observer, Started};
use signal_hook::consts::{SIGINT, SIGTERM};

/// The flags of the main job.
pub use qimpc::run::Settings as Args;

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

/// The one-line header and the progress bar on stderr (neither with
/// `--quiet`; the bar only on a terminal).
struct Terminal {
    quiet: bool,
    bar: OnceLock<indicatif::ProgressBar>,
}

impl Observer for Terminal {
    fn started(&self, run: &Started<'_>) {
        if !self.quiet {
            eprintln!(
                "{} ({}): {} seed(s) x {} steps{}; writing {}",
                run.id,
                run.run_name,
                run.seeds,
                run.steps,
                run.config
                    .map(|c| format!(", config {}", c.display()))
                    .unwrap_or_default(),
                run.out_dir.display()
            );
        }
        let total = (run.seeds as u64).saturating_mul(run.steps as u64);
        let bar = if self.quiet || !std::io::stderr().is_terminal() {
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
        log_through(Some(&bar));
        let _ = self.bar.set(bar);
    }
    fn step(&self) {
        if let Some(bar) = self.bar.get() {
            bar.inc(1);
        }
    }
    fn finished(&self) {
        log_through(None);
        if let Some(bar) = self.bar.get() {
            bar.finish_and_clear();
        }
    }
}

/// Runs the main job.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    install_logger(args.quiet);
    if args.print_config {
        print!("{}", run::resolved_config(&args)?);
        return Ok(ExitCode::SUCCESS);
    }
    let prepared = run::prepare(&args)?;
    let signals = Signals::install()?;
    let terminal = Terminal {
        quiet: args.quiet,
        bar: OnceLock::new(),
    };
    let done = run::execute(prepared, &terminal, signals.stop.clone())?;
    let signal = signals.received();
    drop(signals);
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
    if let Some(sig) = signal {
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
