//! `qimpc-cosim`: quantum-inspired MPC over FMI co-simulation.
//!
//! The binary only glues: it parses the command line, runs the subcommand
//! from the `qimpc` and `fmu` libraries, prints any error once as an
//! `error: ...` chain, and sets the exit code.

mod circuit;
mod cosim;
mod evaluate;
mod export_controller;
mod export_system;
mod info;
mod reference;
mod report;
mod run;
mod scenarios;
mod simulate;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Quantum-inspired model predictive control over FMI co-simulation (FMI 2.0 and 3.0, Co-Simulation and Model Exchange FMUs).
///
/// Without a subcommand, trains a variational-quantum-circuit policy in a
/// closed loop with the plant FMU given by --fmu and writes trajectories,
/// a summary and plots (flags below). `qimpc-cosim <COMMAND> --help`
/// explains each subcommand.
#[derive(Debug, Parser)]
#[command(name = "qimpc-cosim", version, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: run::Args,
    /// Threads for the simulator's kernels on states of 18 qubits or more,
    /// and for seeds in parallel (each seed then runs its kernels on one
    /// thread) [default: QIMPC_THREADS, else every core]. Results do not
    /// depend on it.
    #[arg(long, global = true, value_name = "T", value_parser = clap::value_parser!(u16).range(1..))]
    threads: Option<u16>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Evaluate a variational circuit: readouts and Jacobians as JSON, or draw it.
    Circuit(circuit::Args),
    /// Run a saved policy (policy.json) frozen in closed loop with a plant FMU.
    Evaluate(evaluate::Args),
    /// Export a saved policy as an FMI 2.0 Co-Simulation controller FMU.
    ExportController(export_controller::Args),
    /// Write a plant and a controller FMU in closed loop as an SSP 1.0 archive.
    ExportSystem(export_system::Args),
    /// Run an SSP system of Co-Simulation FMUs with a fixed-step master.
    Cosim(cosim::Args),
    /// Print what an FMU declares: model, capabilities, experiment, variables.
    Info(info::Args),
    /// Simulate an FMU with an input table, like `fmpy simulate`.
    Simulate(simulate::Args),
    /// Run every experiment in every mode and write the comparison report.
    Report(report::Args),
    /// Print this command-line reference as Markdown (the book's docs/reference/cli.md).
    #[command(hide = true)]
    Reference,
    /// The child process of `simulate --isolate` (not for direct use).
    #[command(hide = true, name = simulate::ISOLATED_SUBCOMMAND)]
    IsolatedFmu(simulate::IsolatedArgs),
}

/// Exit codes: 0 success, 1 the run itself failed (an FMU error, a solver
/// failure: partial results are on disk), 2 bad input (flags, files, configs).
fn main() -> ExitCode {
    restore_default_sigpipe();
    // An FMU that calls exit() inside an FMI call ends the run by name.
    fmu::host::report_exit_inside_fmu_calls();
    let cli = Cli::parse();
    if let Err(err) = configure_threads(cli.threads) {
        eprintln!("error: {err}");
        return ExitCode::from(2);
    }
    let result = match cli.command {
        Some(Command::Circuit(a)) => circuit::run(a),
        Some(Command::Evaluate(a)) => evaluate::run(a),
        Some(Command::ExportController(a)) => export_controller::run(a),
        Some(Command::ExportSystem(a)) => export_system::run(a),
        Some(Command::Cosim(a)) => cosim::run(a),
        Some(Command::Info(a)) => info::run(a),
        Some(Command::Simulate(a)) => simulate::run(a),
        Some(Command::Report(a)) => report::run(a),
        Some(Command::Reference) => reference::run(),
        Some(Command::IsolatedFmu(a)) => simulate::serve_isolated(a),
        None => run::run(cli.run),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err}");
            // Many errors repeat their source in their own text: print a
            // cause only when it says something new.
            let mut last = err.to_string();
            for cause in err.chain().skip(1) {
                let text = cause.to_string();
                if !last.contains(&text) {
                    eprintln!("  caused by: {text}");
                }
                last = text;
            }
            ExitCode::from(2)
        }
    }
}

/// Lets a closed pipe (`qimpc-cosim circuit ... | head`) end the process
/// quietly, as for any Unix filter, instead of a panic in `println!`: Rust
/// ignores SIGPIPE by default.
/// The thread count from --threads, else QIMPC_THREADS, else every core:
/// the simulator's kernels and rayon's pool (seeds in parallel) both get it.
fn configure_threads(flag: Option<u16>) -> Result<(), String> {
    use qimpc::sim::threads;
    let t = match flag {
        Some(t) => usize::from(t),
        None => match threads::from_env()? {
            Some(t) => t,
            None => threads::threads(),
        },
    };
    threads::set_threads(t);
    // Fails only when the pool already exists (it does not, this early).
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(t)
        .build_global();
    Ok(())
}

fn restore_default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in main, before any thread exists; resetting
    // a signal's disposition to its default has no other precondition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
