//! `cargo xtask fmus`: build the plant libraries in release mode and write
//! `models/<id>.fmu` (`--fmi 3`: `models/fmi3/<id>.fmu`).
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
    build_libraries(root, &PLANTS)?;
    PLANTS
        .iter()
        .map(|id| Ok(fmu::pack::package(&library(root, id), out_dir)?))
        .collect()
}

/// The same, as FMI 3.0 Co-Simulation FMUs: the same libraries (they export
/// the `fmi3*` entry points beside the `fmi2*` ones) with their FMI 3.0
/// descriptions, as `out_dir/<id>.fmu`.
pub fn build3(root: &Path, out_dir: &Path) -> Result<Vec<PathBuf>, Error> {
    build_libraries(root, &PLANTS)?;
    PLANTS
        .iter()
        .map(|id| Ok(fmu::pack::package3(&library(root, id), out_dir)?))
        .collect()
}

/// Builds the cdylib `packages` (release, in [`target_dir`]) and returns
/// their shared libraries ([`library`]) in the order given.
pub fn build_libraries(root: &Path, packages: &[&str]) -> Result<Vec<PathBuf>, Error> {
    let mut cmd = Command::new(env!("CARGO"));
    cmd.current_dir(root)
        // Line tables would quadruple the libraries; panics never cross the
        // C boundary, so there is no backtrace to symbolise.
        .env("CARGO_PROFILE_RELEASE_STRIP", "debuginfo")
        .args(["build", "--release", "--lib", "--target-dir"])
        .arg(target_dir(root));
    for id in packages {
        cmd.args(["--package", id]);
    }
    let status = cmd
        .status()
        .map_err(|e| format!("could not start {cmd:?}: {e}"))?;
    if !status.success() {
        return Err(format!("{cmd:?} failed with {status}").into());
    }
    Ok(packages.iter().map(|id| library(root, id)).collect())
}

/// The task: writes `models/<id>.fmu` (FMI 2.0) or, with `fmi == 3`,
/// `models/fmi3/<id>.fmu`, and lists them.
pub fn task(root: &Path, fmi: u8) -> Result<(), Error> {
    let fmus = if fmi == 3 {
        build3(root, &root.join("models").join("fmi3"))?
    } else {
        build(root, &root.join("models"))?
    };
    for fmu in fmus {
        println!("{}", fmu.display());
    }
    Ok(())
}
