//! Shared helpers for the integration tests in `tests/tests/`.
//!
//! - [`fmus`]: builds the five plant FMUs once per test binary (the same
//!   code as `cargo xtask fmus`, in `target/fmus`, linked for glibc 2.17 with
//!   cargo-zigbuild from `.venv`) and returns their folder;
//! - [`raw`]: calls a plant library through its C symbols, with a logger
//!   that records what the FMU says;
//! - [`hostile`]: hostile FMI calls shared by the plant and controller
//!   library tests;
//! - [`conformance`]: `fmuCheck`-style checks of every capability flag an
//!   FMU declares (plants and controllers);
//! - [`check`]: plant checks generic over the plant type (tables against
//!   plants.md, fmpy against the Rust integration, convergence orders);
//! - [`fmpy_python`] and [`python`]: run fmpy;
//! - [`markdown`]: links and heading anchors, for the documentation tests;
//! - [`fuzz`]: the fuzzing harness (seeded mutation of archives,
//!   descriptions, configs and flags, each case a `qimpc-cosim` process).
//!
//! Each plant crate exports the `fmi2*` symbols, so a test binary may use at
//! most one of them (a binary links only the crates it references).
#![deny(missing_docs)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

pub mod check;
pub mod conformance;
pub mod fuzz;
pub mod hostile;
pub mod markdown;
pub mod raw;
pub mod ssp_check;

// The build-and-package step of `cargo xtask fmus`, shared verbatim.
#[allow(dead_code)] // `task` serves only the xtask binary
#[path = "../../xtask/src/fmus.rs"]
mod fmus_task;

/// The five plant identifiers (package name = lib name = model identifier).
pub const PLANTS: [&str; 5] = fmus_task::PLANTS;

/// The four `building<N>` FMUs (example targets of the `building` crate).
pub const BUILDINGS: [&str; 4] = fmus_task::BUILDINGS;

/// Builds the plant libraries (release, `target/fmus`) and packages them,
/// once per test binary, with the experiment TOMLs of `models/` copied
/// beside them (as `models/` holds them after `cargo xtask fmus`); returns
/// the folder holding `<id>.fmu` and `<id>.toml`. Panics with the build error.
pub fn fmus() -> &'static Path {
    static DIR: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    DIR.get_or_init(|| {
        let root = workspace_root();
        let out = fmus_task::target_dir(&root).join("models");
        fmus_task::build(&root, &out).map_err(|e| e.to_string())?;
        for id in PLANTS.iter().chain(&BUILDINGS) {
            let toml = root.join("models").join(format!("{id}.toml"));
            std::fs::copy(&toml, out.join(format!("{id}.toml")))
                .map_err(|e| format!("copying {}: {e}", toml.display()))?;
        }
        Ok(out)
    })
    .as_ref()
    .unwrap_or_else(|e| panic!("building the plant FMUs failed: {e}"))
}

/// The five plants as FMI 3.0 Co-Simulation FMUs (`cargo xtask fmus --fmi
/// 3`: the same libraries, FMI 3.0 descriptions), built once per test
/// binary into `target/fmus/models-fmi3`, with the experiment TOMLs beside
/// them; returns that folder. Panics with the build error.
pub fn fmus3() -> &'static Path {
    static DIR: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    DIR.get_or_init(|| {
        let root = workspace_root();
        let out = fmus_task::target_dir(&root).join("models-fmi3");
        fmus_task::build3(&root, &out).map_err(|e| e.to_string())?;
        for id in PLANTS {
            let toml = root.join("models").join(format!("{id}.toml"));
            std::fs::copy(&toml, out.join(format!("{id}.toml")))
                .map_err(|e| format!("copying {}: {e}", toml.display()))?;
        }
        Ok(out)
    })
    .as_ref()
    .unwrap_or_else(|e| panic!("building the FMI 3.0 plant FMUs failed: {e}"))
}

/// The packaged FMU of plant `id` (built on first use).
pub fn fmu_file(id: &str) -> PathBuf {
    fmus().join(format!("{id}.fmu"))
}

/// The release shared library of plant `id`, the one inside its FMU (built
/// on first use).
pub fn plant_library(id: &str) -> PathBuf {
    fmus();
    if BUILDINGS.contains(&id) {
        return fmus_task::building_library(&workspace_root(), id);
    }
    fmus_task::library(&workspace_root(), id)
}

/// Builds the controller FMU library (`controller-fmu/`, the same portable
/// build as the plant libraries, in `target/fmus`) once per test binary and returns
/// it. Panics with the build error.
pub fn controller_library() -> PathBuf {
    static LIB: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    LIB.get_or_init(|| {
        let root = workspace_root();
        let mut libs = fmus_task::build_libraries(&root, &["qimpc_controller"])
            .map_err(|e| format!("building qimpc_controller: {e}"))?;
        Ok(libs.remove(0))
    })
    .clone()
    .unwrap_or_else(|e| panic!("building the controller library failed: {e}"))
}

/// Runs `script` with fmpy's python (`python -c script args...`) and
/// returns its standard output; panics with its standard error on failure.
pub fn python(script: &str, args: &[&str]) -> String {
    let py = fmpy_python();
    let out = Command::new(&py)
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", py.display()));
    assert!(
        out.status.success(),
        "python failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("python prints UTF-8")
}

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ lives one level below the workspace root")
        .to_path_buf()
}

/// The golden values computed with PennyLane (`tests/data/golden/`).
pub fn golden_dir() -> PathBuf {
    workspace_root().join("tests").join("data").join("golden")
}

/// The Python interpreter that has fmpy: `$QIMPC_PYTHON`, else the
/// project's `.venv`. Panics with instructions when neither imports fmpy,
/// so that a missing fmpy is a failure, never a skip.
pub fn fmpy_python() -> PathBuf {
    let candidates = std::env::var_os("QIMPC_PYTHON")
        .map(PathBuf::from)
        .into_iter()
        .chain([workspace_root().join(".venv/bin/python")]);
    for python in candidates {
        let ok = std::process::Command::new(&python)
            .args(["-c", "import fmpy"])
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            return python;
        }
    }
    panic!(
        "fmpy not found: run `cargo xtask test` (it creates .venv with fmpy), \
         or set QIMPC_PYTHON to a python that has fmpy"
    );
}

/// Asserts `fmpy validate` finds no problem in the FMU `fmu` (`what`
/// names it in the failure).
pub fn assert_fmpy_validates(fmu: &Path, what: &str) {
    let out = python(
        "import sys; sys.argv = ['fmpy', 'validate', sys.argv[1]]; \
         from fmpy.cli import main; main()",
        &[fmu.to_str().expect("a UTF-8 path")],
    );
    assert_eq!(out.trim(), "No problems found.", "{what}: {out}");
}
