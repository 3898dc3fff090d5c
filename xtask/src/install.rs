//! `cargo xtask install`: `qimpc-cosim` and the controller FMU library
//! (`libqimpc_controller.so`, which `export-controller` looks for beside the
//! binary), both built portable as the FMU libraries are (glibc 2.17,
//! cargo-zigbuild, one release build in `target/fmus` whose dependencies
//! they share), copied into cargo's bin folder; then says where they went
//! and whether that folder is on `PATH`.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use anyhow::Context;

/// The folder `cargo install` puts binaries in: `--root DIR`, else
/// `$CARGO_INSTALL_ROOT`, else `$CARGO_HOME`, else `~/.cargo` (then `bin/`).
pub fn bin_dir(
    root_flag: Option<&Path>,
    install_root: Option<OsString>,
    cargo_home: Option<OsString>,
    home: Option<OsString>,
) -> Option<PathBuf> {
    let base = match (root_flag, install_root, cargo_home, home) {
        (Some(r), ..) => r.to_path_buf(),
        (None, Some(r), ..) => r.into(),
        (None, None, Some(h), _) => h.into(),
        (None, None, None, Some(h)) => PathBuf::from(h).join(".cargo"),
        (None, None, None, None) => return None,
    };
    Some(base.join("bin"))
}

/// Whether `dir` is one of the folders of `path` (a `PATH` value).
pub fn on_path(dir: &Path, path: Option<OsString>) -> bool {
    path.is_some_and(|p| std::env::split_paths(&p).any(|d| d == dir))
}

/// The task; `root` is `--root DIR` when given.
pub fn task(workspace: &Path, root: Option<&Path>) -> anyhow::Result<()> {
    // Relative to where the user is, not to the workspace cargo runs in.
    let root = root
        .map(std::path::absolute)
        .transpose()
        .context("--root")?;
    let root = root.as_deref();
    let var = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty());
    let dir = bin_dir(
        root,
        var("CARGO_INSTALL_ROOT"),
        var("CARGO_HOME"),
        var("HOME"),
    )
    .context("cannot tell where to install qimpc-cosim (no HOME; give --root DIR)")?;
    crate::ensure_build_tools()?;
    eprintln!("install: building qimpc-cosim and the controller library for glibc 2.17");
    let cosim = crate::fmus::build_cosim(workspace)
        .map_err(|e| anyhow::anyhow!("building qimpc-cosim: {e}"))?;
    // export-controller packages this library into every controller FMU.
    let library = crate::fmus::build_libraries(workspace, &["qimpc_controller"])
        .map_err(|e| anyhow::anyhow!("building the controller library: {e}"))?
        .remove(0);
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let exe = dir.join(format!("qimpc-cosim{}", std::env::consts::EXE_SUFFIX));
    let lib = dir.join("libqimpc_controller.so");
    for (from, to) in [(&cosim, &exe), (&library, &lib)] {
        copy_atomic(from, to)?;
    }
    eprintln!("install: qimpc-cosim is {}", exe.display());
    eprintln!("install: its controller library is {}", lib.display());
    if !on_path(&dir, var("PATH")) {
        eprintln!(
            "install: {} is not on PATH; add it (export PATH=\"{}:$PATH\") or run {}",
            dir.display(),
            dir.display(),
            exe.display()
        );
    }
    Ok(())
}

/// Copies `from` to `to` through a temporary name beside it (a running
/// `qimpc-cosim` keeps its old file; a failed copy leaves the old one).
fn copy_atomic(from: &Path, to: &Path) -> anyhow::Result<()> {
    let name = to.file_name().unwrap_or_default().to_string_lossy();
    let tmp = to.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let copied = std::fs::copy(from, &tmp).and_then(|_| std::fs::rename(&tmp, to));
    if copied.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    copied.with_context(|| format!("copying {} to {}", from.display(), to.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bin_dir_follows_cargo_install_rules() {
        let s = |v: &str| Some(OsString::from(v));
        assert_eq!(
            bin_dir(Some(Path::new("/r")), s("/i"), s("/c"), s("/h")),
            Some(PathBuf::from("/r/bin"))
        );
        assert_eq!(
            bin_dir(None, s("/i"), s("/c"), s("/h")),
            Some(PathBuf::from("/i/bin"))
        );
        assert_eq!(
            bin_dir(None, None, s("/c"), s("/h")),
            Some(PathBuf::from("/c/bin"))
        );
        assert_eq!(
            bin_dir(None, None, None, s("/h")),
            Some(PathBuf::from("/h/.cargo/bin"))
        );
        assert_eq!(bin_dir(None, None, None, None), None);
    }

    #[test]
    fn on_path_compares_whole_folders() {
        let path = Some(OsString::from("/usr/bin:/h/.cargo/bin"));
        assert!(on_path(Path::new("/h/.cargo/bin"), path.clone()));
        assert!(!on_path(Path::new("/h/.cargo"), path));
        assert!(!on_path(Path::new("/h/.cargo/bin"), None));
    }
}
