//! `qimpc-cosim circuit` (not yet built).

use std::process::ExitCode;

/// Flags of `circuit`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `circuit`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`circuit` is not implemented yet")
}
