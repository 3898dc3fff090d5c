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

/// The `building<N>` FMUs: cdylib example targets of the one `building`
/// crate (example name = model identifier), built by `--examples`.
pub const BUILDINGS: [&str; 4] = ["building3", "building8", "building16", "building24"];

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

/// The release shared library of building FMU `id` (an example target).
pub fn building_library(root: &Path, id: &str) -> PathBuf {
    let lib = library(root, id);
    lib.with_file_name("examples")
        .join(lib.file_name().expect("a file name"))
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
    cmd.args(["--package", "building", "--examples"]);
    let status = cmd
        .status()
        .map_err(|e| format!("could not start {cmd:?}: {e}"))?;
    if !status.success() {
        return Err(format!("{cmd:?} failed with {status}").into());
    }
    let plants = PLANTS.iter().map(|id| library(root, id));
    let buildings = BUILDINGS.iter().map(|id| building_library(root, id));
    plants
        .chain(buildings)
        .map(|lib| Ok(fmu::pack::package(&lib, out_dir)?))
        .collect()
}

/// The task: writes `models/<id>.fmu` and lists them.
pub fn task(root: &Path) -> Result<(), Error> {
    for fmu in build(root, &root.join("models"))? {
        println!("{}", fmu.display());
    }
    Ok(())
}
