//! `cargo xtask fmus`: build the plant libraries in release mode and write
//! `models/<id>.fmu`.
//!
//! The build uses its own target directory (`target/fmus`), so the
//! integration tests can run this same code from inside `cargo test`
//! without waiting on the workspace's build lock; `tests/src/lib.rs`
//! includes this file.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The plant crates: package name = lib name = model identifier.
pub const PLANTS: [&str; 5] = ["tracking", "room", "vehicle", "pendulum", "double_pendulum"];

/// Any error of this task.
pub type Error = Box<dyn std::error::Error + Send + Sync>;

/// The target directory of the FMU builds.
pub fn target_dir(root: &Path) -> PathBuf {
    root.join("target").join("fmus")
}

/// The release shared library of plant `id`.
pub fn library(root: &Path, id: &str) -> PathBuf {
    target_dir(root).join("release").join(format!(
        "{}{id}{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    ))
}

/// Builds the plant libraries of the workspace at `root` in release mode
/// and packages each as `out_dir/<id>.fmu`; returns the archives' paths.
pub fn build(root: &Path, out_dir: &Path) -> Result<Vec<PathBuf>, Error> {
    let mut cmd = Command::new(env!("CARGO"));
    cmd.current_dir(root)
        // Line tables would quadruple the libraries; panics never cross the
        // C boundary, so there is no backtrace to symbolise.
        .env("CARGO_PROFILE_RELEASE_STRIP", "debuginfo")
        .args(["build", "--release", "--lib", "--target-dir"])
        .arg(target_dir(root));
    for id in PLANTS {
        cmd.args(["--package", id]);
    }
    let status = cmd
        .status()
        .map_err(|e| format!("could not start {cmd:?}: {e}"))?;
    if !status.success() {
        return Err(format!("{cmd:?} failed with {status}").into());
    }
    PLANTS
        .iter()
        .map(|id| Ok(fmu::pack::package(&library(root, id), out_dir)?))
        .collect()
}

/// Packages the built plant libraries as Model Exchange FMUs
/// (`out_dir/<id>.fmu`, the ME description of the same tables).
pub fn package_me(root: &Path, out_dir: &Path) -> Result<Vec<PathBuf>, Error> {
    std::fs::create_dir_all(out_dir)?;
    PLANTS
        .iter()
        .map(|id| Ok(fmu::pack::package_me(&library(root, id), out_dir)?))
        .collect()
}

/// `--interface me`: builds, then writes `models/me/<id>.fmu` and lists them.
pub fn task_me(root: &Path) -> Result<(), Error> {
    build(root, &target_dir(root).join("models"))?;
    for fmu in package_me(root, &root.join("models").join("me"))? {
        println!("{}", fmu.display());
    }
    Ok(())
}

/// The task: writes `models/<id>.fmu` and lists them.
pub fn task(root: &Path) -> Result<(), Error> {
    for fmu in build(root, &root.join("models"))? {
        println!("{}", fmu.display());
    }
    Ok(())
}
