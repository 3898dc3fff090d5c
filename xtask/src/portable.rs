//! Portable FMU binaries: every shared library an FMU ships is linked for
//! glibc 2.17 (manylinux2014: RHEL/CentOS 7, Ubuntu 14.04 and later), not
//! for the build machine's newer C library, so it loads where simulation
//! tools run.
//!
//! Rust libraries are built with `cargo zigbuild --target
//! x86_64-unknown-linux-gnu.2.17`, C sources compiled with `zig cc -target
//! x86_64-linux-gnu.2.17`: zig links against stubs of the glibc version asked
//! for, so no symbol of a newer glibc can be bound. Both tools come from PyPI
//! ([`REQUIREMENTS`], pinned) into the project's `.venv`; the xtask commands
//! that build FMUs install them there, and the integration tests' FMU
//! builder finds them there (or says what to install).
//!
//! `fmus.rs` includes this file as `fmus::portable`.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The oldest glibc the FMU libraries load on.
pub const GLIBC: &str = "2.17";

/// The Rust target of the FMU libraries (the FMI platform `linux64`).
pub const RUST_TARGET: &str = "x86_64-unknown-linux-gnu";

/// The build tools, pinned, as pip installs them into `.venv`.
pub const REQUIREMENTS: [&str; 2] = ["cargo-zigbuild==0.24.1", "ziglang==0.15.2"];

/// Any error of the portable build.
pub type Error = Box<dyn std::error::Error + Send + Sync>;

/// Where the zig toolchain was found.
#[derive(Debug, Clone)]
pub struct Toolchain {
    /// The `cargo-zigbuild` executable.
    cargo_zigbuild: PathBuf,
    /// The command prefix that runs zig: `python -m ziglang` or `zig`.
    zig: Vec<OsString>,
    /// The python that has `ziglang`, when zig comes from it (for
    /// cargo-zigbuild's `CARGO_ZIGBUILD_PYTHON_PATH`).
    python: Option<PathBuf>,
}

/// What to run when the toolchain is missing.
fn install_hint() -> String {
    let pins = REQUIREMENTS.join(" ");
    format!(
        "FMU libraries are linked for glibc {GLIBC} with cargo-zigbuild and zig; \
         run `cargo xtask fmus` (it installs {pins} into .venv), or \
         `python3 -m venv .venv && .venv/bin/python -m pip install {pins}`"
    )
}

/// `name` on `PATH`, if it is there.
fn on_path(name: &str) -> Option<PathBuf> {
    std::env::split_paths(&std::env::var_os("PATH")?)
        .map(|dir| dir.join(name))
        .find(|p| p.is_file())
}

/// Whether `cmd` runs and exits 0 (its output discarded).
fn runs(cmd: &mut Command) -> bool {
    cmd.output().is_ok_and(|o| o.status.success())
}

impl Toolchain {
    /// Finds cargo-zigbuild and zig: in `root/.venv` (where `cargo xtask`
    /// installs them; zig is the `ziglang` package), else both on `PATH`.
    /// The error says what is missing and what to install.
    pub fn find(root: &Path) -> Result<Self, Error> {
        let bin = root.join(".venv").join("bin");
        let venv_zigbuild = bin.join("cargo-zigbuild");
        if venv_zigbuild.is_file() {
            let python = bin.join("python");
            let zig: Vec<OsString> = vec![python.clone().into(), "-m".into(), "ziglang".into()];
            if !runs(Command::new(&zig[0]).args(&zig[1..]).arg("version")) {
                return Err(format!(
                    "{} is there but `{} -m ziglang version` fails (zig missing): {}",
                    venv_zigbuild.display(),
                    python.display(),
                    install_hint()
                )
                .into());
            }
            return Ok(Toolchain {
                cargo_zigbuild: venv_zigbuild,
                zig,
                python: Some(python),
            });
        }
        match (on_path("cargo-zigbuild"), on_path("zig")) {
            (Some(cargo_zigbuild), Some(zig)) => Ok(Toolchain {
                cargo_zigbuild,
                zig: vec![zig.into()],
                python: None,
            }),
            (found, _) => Err(format!(
                "{} not found (looked for {} and on PATH): {}",
                if found.is_some() {
                    "zig"
                } else {
                    "cargo-zigbuild"
                },
                venv_zigbuild.display(),
                install_hint()
            )
            .into()),
        }
    }

    /// `cargo zigbuild build --release` of the targets `select` (cargo's
    /// flags: `--lib --package P`, `--package P --example E`) in the
    /// workspace at `root`, for glibc [`GLIBC`], into `target_dir`.
    fn cargo_build(&self, root: &Path, target_dir: &Path, select: &[&str]) -> Command {
        let mut cmd = Command::new(&self.cargo_zigbuild);
        cmd.current_dir(root)
            // cargo-zigbuild runs `$CARGO`, else `cargo` from PATH: the
            // cargo that built this code.
            .env("CARGO", env!("CARGO"))
            // Line tables would quadruple the libraries; panics never cross
            // the C boundary, so there is no backtrace to symbolise.
            .env("CARGO_PROFILE_RELEASE_STRIP", "debuginfo")
            .args(["build", "--release", "--target"])
            .arg(format!("{RUST_TARGET}.{GLIBC}"))
            .arg("--target-dir")
            .arg(target_dir)
            .args(select);
        if let Some(python) = &self.python {
            cmd.env("CARGO_ZIGBUILD_PYTHON_PATH", python);
        }
        cmd
    }

    /// A C compiler command for shared libraries that need at most glibc
    /// [`GLIBC`]: `zig cc -target x86_64-linux-gnu.2.17` (add flags and
    /// files).
    pub fn cc(&self) -> Command {
        let mut cmd = Command::new(&self.zig[0]);
        cmd.args(&self.zig[1..])
            .args(["cc", "-target"])
            .arg(format!("x86_64-linux-gnu.{GLIBC}"));
        cmd
    }
}

/// The shared library of the cdylib package `package` (lib name = package
/// name with `-` as `_`) built by [`build_cdylibs`] into `target_dir`.
pub fn cdylib(target_dir: &Path, package: &str) -> PathBuf {
    release_dir(target_dir).join(format!("lib{}.so", package.replace('-', "_")))
}

/// The shared library of the cdylib example `example` built by
/// [`build_cdylib_examples`] into `target_dir`.
pub fn cdylib_example(target_dir: &Path, example: &str) -> PathBuf {
    release_dir(target_dir)
        .join("examples")
        .join(format!("lib{}.so", example.replace('-', "_")))
}

/// Where the release build for [`RUST_TARGET`] lands in `target_dir`.
fn release_dir(target_dir: &Path) -> PathBuf {
    target_dir.join(RUST_TARGET).join("release")
}

/// Builds the cdylib `packages` of the workspace at `root` in release mode
/// for glibc [`GLIBC`] into `target_dir` (one cargo-zigbuild run); returns
/// their shared libraries ([`cdylib`]), in the order given.
pub fn build_cdylibs(
    root: &Path,
    target_dir: &Path,
    packages: &[&str],
) -> Result<Vec<PathBuf>, Error> {
    let mut select = vec!["--lib"];
    for p in packages {
        select.extend(["--package", p]);
    }
    run_build(root, target_dir, &select)?;
    Ok(packages.iter().map(|p| cdylib(target_dir, p)).collect())
}

/// Builds the cdylib `examples` of `package` (each `[[example]]` with
/// `crate-type = ["cdylib"]`) like [`build_cdylibs`]; returns their shared
/// libraries ([`cdylib_example`]), in the order given.
pub fn build_cdylib_examples(
    root: &Path,
    target_dir: &Path,
    package: &str,
    examples: &[&str],
) -> Result<Vec<PathBuf>, Error> {
    let mut select = vec!["--package", package];
    for e in examples {
        select.extend(["--example", e]);
    }
    run_build(root, target_dir, &select)?;
    Ok(examples
        .iter()
        .map(|e| cdylib_example(target_dir, e))
        .collect())
}

/// Builds the binary `bin` of `package` like [`build_cdylibs`] (release,
/// glibc [`GLIBC`], into `target_dir`); returns the executable.
pub fn build_bin(
    root: &Path,
    target_dir: &Path,
    package: &str,
    bin: &str,
) -> Result<PathBuf, Error> {
    run_build(root, target_dir, &["--package", package, "--bin", bin])?;
    Ok(release_dir(target_dir).join(bin))
}

/// Runs the portable build of the targets `select`.
fn run_build(root: &Path, target_dir: &Path, select: &[&str]) -> Result<(), Error> {
    let tools = Toolchain::find(root)?;
    let mut cmd = tools.cargo_build(root, target_dir, select);
    let status = cmd
        .status()
        .map_err(|e| format!("could not start {cmd:?}: {e} ({})", install_hint()))?;
    if !status.success() {
        return Err(format!("{cmd:?} failed with {status}").into());
    }
    Ok(())
}
