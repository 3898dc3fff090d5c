//! `cargo xtask fmus`: build the plant libraries in release mode and write
//! `models/<id>.fmu` (`--interface me`: `models/me/<id>.fmu`; `--fmi 3`:
//! `models/fmi3/<id>.fmu`).
//!
//! The build uses its own target directory (`target/fmus`), so the
//! integration tests can run this same code from inside `cargo test`
//! without waiting on the workspace's build lock; `tests/src/lib.rs`
//! includes this file. The libraries are linked for glibc 2.17
//! ([`portable`]): [`build_libraries`] is the one build step of every FMU
//! library, for any cdylib package of the workspace.

use std::path::{Path, PathBuf};

#[path = "portable.rs"]
pub mod portable;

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

/// The release shared library of the cdylib package `id` (a plant: package
/// name = lib name = model identifier), as [`build_libraries`] builds it.
pub fn library(root: &Path, id: &str) -> PathBuf {
    portable::cdylib(&target_dir(root), id)
}

/// Builds the cdylib `packages` of the workspace at `root` (release, for
/// glibc 2.17, in `target/fmus`: the way every FMU library is built) and
/// returns their shared libraries ([`library`]) in the order given; package
/// each with `fmu::pack`.
pub fn build_libraries(root: &Path, packages: &[&str]) -> Result<Vec<PathBuf>, Error> {
    portable::build_cdylibs(root, &target_dir(root), packages)
}

/// Builds `qimpc-cosim` as the FMU libraries are built (release, glibc
/// 2.17, `target/fmus`, sharing their dependencies' build with the
/// controller library) and returns the executable: what `cargo xtask
/// install` installs.
#[allow(dead_code)] // for tests/tests/fmu_glibc_versions.rs, which includes this file
pub fn build_cosim(root: &Path) -> Result<PathBuf, Error> {
    portable::build_bin(root, &target_dir(root), "qimpc", "qimpc-cosim")
}

/// Builds the cdylib `examples` of `package` (`[[example]]`s with
/// `crate-type = ["cdylib"]`) like [`build_libraries`]; returns their shared
/// libraries (`target/fmus/<target>/release/examples/lib<example>.so`).
pub fn build_examples(
    root: &Path,
    package: &str,
    examples: &[&str],
) -> Result<Vec<PathBuf>, Error> {
    portable::build_cdylib_examples(root, &target_dir(root), package, examples)
}

/// The release shared library of building FMU `id` (an example target of
/// `plants/building`), as [`build_examples`] builds it.
#[allow(dead_code)] // for tests/src/lib.rs, which includes this file
pub fn building_library(root: &Path, id: &str) -> PathBuf {
    portable::cdylib_example(&target_dir(root), id)
}

/// Builds the plant libraries of the workspace at `root` in release mode
/// and packages each as `out_dir/<id>.fmu`; returns the archives' paths.
pub fn build(root: &Path, out_dir: &Path) -> Result<Vec<PathBuf>, Error> {
    build_libraries(root, &PLANTS)?;
    let buildings = build_examples(root, "building", &BUILDINGS)?;
    PLANTS
        .iter()
        .map(|id| library(root, id))
        .chain(buildings)
        .map(|lib| Ok(fmu::pack::package(&lib, out_dir)?))
        .collect()
}

/// The same libraries as FMI 3.0 FMUs (they export the `fmi3*` entry
/// points beside the `fmi2*` ones), each with both interfaces, Co-Simulation
/// and Model Exchange, and its FMI 3.0 description, as `out_dir/<id>.fmu`.
pub fn build3(root: &Path, out_dir: &Path) -> Result<Vec<PathBuf>, Error> {
    build_libraries(root, &PLANTS)?;
    PLANTS
        .iter()
        .map(|id| Ok(fmu::pack::package3(&library(root, id), out_dir)?))
        .collect()
}

/// `--fmi 3`: builds, then writes `models/fmi3/<id>.fmu` and lists them.
pub fn task3(root: &Path) -> Result<(), Error> {
    for fmu in build3(root, &root.join("models").join("fmi3"))? {
        println!("{}", fmu.display());
    }
    Ok(())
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
    build_libraries(root, &PLANTS)?;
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
