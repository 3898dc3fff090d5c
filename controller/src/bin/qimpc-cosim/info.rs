//! `qimpc-cosim info` (not yet built).

use std::process::ExitCode;

/// Flags of `info`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `info`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`info` is not implemented yet")
}
