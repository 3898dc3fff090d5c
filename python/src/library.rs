//! The controller library `Policy.export_controller` puts into an FMU:
//! `library=`, else `$QIMPC_CONTROLLER_LIBRARY`, else the one this module
//! carries (the wheel's `bundled-controller` feature, see build.rs), else
//! `libqimpc_controller.so` in the folders searched. Errors name the
//! keyword and the variable, not the CLI's flag.

use std::path::{Path, PathBuf};

use qimpc::export::{LIBRARY, LIBRARY_ENV};
use tempfile::TempDir;

/// The library built for the wheel (glibc 2.17, as every FMU library).
#[cfg(feature = "bundled-controller")]
const BUNDLED: Option<&[u8]> = Some(include_bytes!(concat!(
    env!("OUT_DIR"),
    "/libqimpc_controller.so"
)));
#[cfg(not(feature = "bundled-controller"))]
const BUNDLED: Option<&[u8]> = None;

/// Whether this build carries the controller library.
pub fn bundled() -> bool {
    BUNDLED.is_some()
}

fn input(msg: String) -> pyo3::PyErr {
    pyo3::exceptions::PyValueError::new_err(msg)
}

/// The library to export with, and the temporary folder holding the
/// bundled one's copy (keep it until the export is written).
pub fn resolve(
    explicit: Option<PathBuf>,
    folders: &[PathBuf],
) -> pyo3::PyResult<(PathBuf, Option<TempDir>)> {
    if let Some(p) = explicit {
        if !p.is_file() {
            return Err(input(format!("library={}: no such file", p.display())));
        }
        return Ok((p, None));
    }
    if let Some(p) = std::env::var_os(LIBRARY_ENV).filter(|v| !v.is_empty()) {
        let p = PathBuf::from(p);
        if !p.is_file() {
            return Err(input(format!(
                "{LIBRARY_ENV}={}: no such file",
                p.display()
            )));
        }
        return Ok((p, None));
    }
    if let Some(bytes) = BUNDLED {
        let dir = tempfile::Builder::new()
            .prefix("qimpc-controller-")
            .tempdir()
            .map_err(|e| input(format!("cannot write the bundled controller library: {e}")))?;
        let path = dir.path().join(LIBRARY);
        std::fs::write(&path, bytes).map_err(|e| {
            input(format!(
                "cannot write the bundled controller library to {}: {e}",
                path.display()
            ))
        })?;
        return Ok((path, Some(dir)));
    }
    if let Some(found) = folders
        .iter()
        .map(|d| d.join(LIBRARY))
        .find(|p| p.is_file())
    {
        return Ok((found, None));
    }
    let looked: Vec<String> = folders
        .iter()
        .map(|d: &PathBuf| Path::new(d).display().to_string())
        .collect();
    Err(input(format!(
        "the controller library {LIBRARY} is not in {}, and this build of qimpc carries none \
         (the wheel of `pip install ./python` does): give library=\"path/to/{LIBRARY}\" or set \
         {LIBRARY_ENV} (`cargo xtask test` builds it into target/fmus/x86_64-unknown-linux-gnu/release/)",
        if looked.is_empty() {
            "any folder searched".to_string()
        } else {
            looked.join(", ")
        }
    )))
}
