//! `cargo xtask fuzz --minutes N [--seed S]`: a long run of the fuzzing
//! harness (`tests/src/fuzz.rs`): builds `qimpc-cosim` and `qimpc-fuzz` in
//! release mode, then runs every target in turn for N minutes, with huge
//! size settings as well (`tests/tests/fuzz_bounded.rs` is the short,
//! fixed-count run of the test suite). Bad cases are kept under
//! `target/fuzz-failures/`.

use std::path::Path;
use std::process::Command;

use anyhow::bail;

/// Runs the task; `extra` goes to `qimpc-fuzz` as is (`--targets`,
/// `--jobs`, `--timeout-secs`, `--no-extreme-sizes`, `--verbose`).
pub fn task(root: &Path, minutes: f64, seed: u64, extra: &[String]) -> anyhow::Result<()> {
    if !(minutes > 0.0 && minutes.is_finite()) {
        bail!("--minutes: {minutes} is not a positive number of minutes");
    }
    super::run(
        Command::new(env!("CARGO"))
            .current_dir(root)
            .args(["build", "--release", "-p", "qimpc", "--bin", "qimpc-cosim"])
            .args(["-p", "qimpc-integration", "--bin", "qimpc-fuzz"]),
    )?;
    let release = root.join("target").join("release");
    super::run(
        Command::new(release.join("qimpc-fuzz"))
            .current_dir(root)
            .arg("--cosim")
            .arg(release.join("qimpc-cosim"))
            .args([
                "--minutes",
                &minutes.to_string(),
                "--seed",
                &seed.to_string(),
            ])
            .args(extra),
    )
}
