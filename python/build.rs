//! With the `bundled-controller` feature (pyproject.toml turns it on for
//! every maturin build: `pip install ./python`, `maturin build|develop`),
//! the wheel carries the controller FMU's library, so that
//! `Policy.export_controller` needs nothing else: this script builds
//! `qimpc_controller` (controller-fmu/) as `cargo xtask fmus` builds every
//! FMU library, in release mode for glibc 2.17 with cargo-zigbuild, into
//! `target/fmus` (shared with xtask, so built once), and the module embeds
//! it (`include_bytes!`). `QIMPC_BUNDLED_CONTROLLER=path` embeds a library
//! built elsewhere instead. Plain `cargo build` leaves the feature off.

use std::path::{Path, PathBuf};
use std::process::Command;

const TARGET: &str = "x86_64-unknown-linux-gnu";
const GLIBC: &str = "2.17";
const LIBRARY: &str = "libqimpc_controller.so";

fn main() {
    println!("cargo:rerun-if-env-changed=QIMPC_BUNDLED_CONTROLLER");
    if std::env::var_os("CARGO_FEATURE_BUNDLED_CONTROLLER").is_none() {
        return;
    }
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR")).join(LIBRARY);
    let library = match std::env::var_os("QIMPC_BUNDLED_CONTROLLER").filter(|v| !v.is_empty()) {
        Some(prebuilt) => PathBuf::from(prebuilt),
        None => build(),
    };
    if let Err(e) = std::fs::copy(&library, &out) {
        fail(&format!(
            "cannot copy {} to {}: {e}",
            library.display(),
            out.display()
        ));
    }
}

/// Stops the build with `message` (cargo shows the script's stderr).
fn fail(message: &str) -> ! {
    eprintln!("error: the controller library for the wheel: {message}");
    std::process::exit(1);
}

/// `name` on PATH, if it is there.
fn on_path(name: &str) -> Option<PathBuf> {
    std::env::split_paths(&std::env::var_os("PATH")?)
        .map(|dir| dir.join(name))
        .find(|p| p.is_file())
}

/// Builds the portable controller library; returns its path.
fn build() -> PathBuf {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let root = manifest.parent().unwrap_or(Path::new(".")).to_path_buf();
    for dep in [
        "controller-fmu",
        "controller/src",
        "controller/Cargo.toml",
        "fmu/src",
        "fmu/Cargo.toml",
        "Cargo.lock",
    ] {
        println!("cargo:rerun-if-changed={}", root.join(dep).display());
    }
    let Some(zigbuild) = on_path("cargo-zigbuild") else {
        fail(
            "cargo-zigbuild is not on PATH (the library is linked for glibc 2.17 with it and \
             zig): `pip install cargo-zigbuild==0.24.1 ziglang==0.15.2` (pip install ./python \
             brings them as build requirements), or set QIMPC_BUNDLED_CONTROLLER to a built \
             libqimpc_controller.so",
        )
    };
    let target_dir = root.join("target").join("fmus");
    let mut cmd = Command::new(&zigbuild);
    // A clean environment: the outer build's (its linker, flags, features,
    // maturin's zig wrappers) is not the library's.
    cmd.env_clear();
    for keep in [
        "PATH",
        "HOME",
        "CARGO_HOME",
        "RUSTUP_HOME",
        "RUSTUP_TOOLCHAIN",
        "PYTHONPATH",
        "PYTHONNOUSERSITE",
        "TMPDIR",
        "CARGO_ZIGBUILD_PYTHON_PATH",
    ] {
        if let Some(v) = std::env::var_os(keep) {
            cmd.env(keep, v);
        }
    }
    if let Some(cargo) = std::env::var_os("CARGO") {
        cmd.env("CARGO", cargo);
    }
    if std::env::var_os("CARGO_ZIGBUILD_PYTHON_PATH").is_none()
        && let Some(python) = std::env::var_os("PYO3_PYTHON")
    {
        // The interpreter maturin builds for; pip's build environment (on
        // PYTHONPATH) has ziglang.
        cmd.env("CARGO_ZIGBUILD_PYTHON_PATH", python);
    }
    // As xtask's portable build (the same flags: one build for both).
    cmd.env("CARGO_PROFILE_RELEASE_STRIP", "debuginfo")
        .current_dir(&root)
        .args([
            "build",
            "--release",
            "--lib",
            "--package",
            "qimpc_controller",
            "--target",
        ])
        .arg(format!("{TARGET}.{GLIBC}"))
        .arg("--target-dir")
        .arg(&target_dir);
    match cmd.status() {
        Ok(s) if s.success() => {}
        Ok(s) => fail(&format!("{cmd:?} failed with {s}")),
        Err(e) => fail(&format!("could not start {}: {e}", zigbuild.display())),
    }
    target_dir.join(TARGET).join("release").join(LIBRARY)
}
