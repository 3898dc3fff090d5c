//! `qimpc-cosim report` (not yet built).

use std::process::ExitCode;

/// Flags of `report`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `report`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`report` is not implemented yet")
}
