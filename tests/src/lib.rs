//! Shared helpers for the integration tests in `tests/tests/`.
#![deny(missing_docs)]

use std::path::PathBuf;

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ lives one level below the workspace root")
        .to_path_buf()
}

/// `../shared` beside the project: the spec and the golden values.
pub fn shared_dir() -> PathBuf {
    workspace_root().join("..").join("shared")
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
