//! `cargo xtask demo`: the README's first command. Packages the plant FMUs
//! into `models/` when they are missing or older than their sources, then
//! runs `qimpc-cosim --fmu models/room.fmu` (release build) with the
//! defaults of `models/room.toml`: receding-horizon QI-MPC on the
//! three-room building, 5 seeds, results in a new
//! `results/room/<mode>/<run-id>/` (`results/room/<mode>/latest`).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::SystemTime;

use anyhow::Context;

use crate::fmus;

/// The newest modification time of any file under `dir`.
fn newest(dir: &Path) -> Option<SystemTime> {
    let mut best = None;
    for entry in std::fs::read_dir(dir).ok()?.flatten() {
        let p = entry.path();
        let t = if p.is_dir() {
            newest(&p)
        } else {
            entry.metadata().and_then(|m| m.modified()).ok()
        };
        best = best.max(t);
    }
    best
}

/// Whether `models/<id>.fmu` must be (re)built.
fn stale(root: &Path) -> bool {
    let sources = [
        root.join("plants"),
        root.join("fmu").join("src"),
        // the build step itself (fmus.rs, portable.rs)
        root.join("xtask").join("src"),
    ]
    .iter()
    .filter_map(|d| newest(d))
    .max();
    fmus::PLANTS.iter().any(|id| {
        let fmu: PathBuf = root.join("models").join(format!("{id}.fmu"));
        match std::fs::metadata(&fmu).and_then(|m| m.modified()) {
            Ok(t) => sources.is_some_and(|s| s > t),
            Err(_) => true,
        }
    })
}

/// Packages `models/<id>.fmu` when any is missing or older than its sources.
pub fn ensure_fmus(root: &Path) -> anyhow::Result<()> {
    if stale(root) {
        crate::ensure_build_tools()?;
        eprintln!("packaging the plant FMUs into models/");
        for fmu in fmus::build(root, &root.join("models")).map_err(|e| anyhow::anyhow!(e))? {
            eprintln!("  {}", fmu.display());
        }
    }
    Ok(())
}

/// The release build of `qimpc-cosim`, with cargo's progress shown (the
/// first build takes minutes; `cargo run --quiet` alone would be silent).
fn build_command(root: &Path) -> Command {
    let mut cmd = Command::new(env!("CARGO"));
    cmd.current_dir(root)
        .args(["build", "--release", "-p", "qimpc", "--bin", "qimpc-cosim"]);
    cmd
}

/// Builds the release `qimpc-cosim` (showing cargo's progress) and returns
/// the binary's path (under `CARGO_TARGET_DIR` when set).
pub fn build_cosim(root: &Path) -> anyhow::Result<PathBuf> {
    let status = build_command(root)
        .status()
        .context("could not start cargo build")?;
    anyhow::ensure!(
        status.success(),
        "building qimpc-cosim failed with {status}"
    );
    Ok(super::target_dir(root).join("release/qimpc-cosim"))
}

/// Builds (showing progress), then runs the release `qimpc-cosim` with
/// `args` from the workspace root.
pub fn cosim(root: &Path, args: &[&str], extra: &[String]) -> anyhow::Result<()> {
    build_cosim(root)?;
    let status = Command::new(env!("CARGO"))
        .current_dir(root)
        .args([
            "run",
            "--quiet",
            "--release",
            "-p",
            "qimpc",
            "--bin",
            "qimpc-cosim",
            "--",
        ])
        .args(args)
        .args(extra)
        .status()
        .context("could not start cargo run")?;
    anyhow::ensure!(status.success(), "qimpc-cosim failed with {status}");
    Ok(())
}

/// The task; `args` go to `qimpc-cosim` after the defaults.
pub fn task(root: &Path, args: &[String]) -> anyhow::Result<()> {
    ensure_fmus(root)?;
    cosim(root, &["--fmu", "models/room.fmu"], args)?;
    let mode = flag_value(args, "--mode").unwrap_or_else(|| "receding".into());
    let out = out_dir(root, args, &format!("results/room/{mode}/latest"));
    eprintln!(
        "demo: plots (states.svg, controls.svg, loss.svg), trajectory.csv and summary.json in {}",
        out.display()
    );
    Ok(())
}

/// The comparison report: `qimpc-cosim report` on the packaged FMUs.
pub fn report(root: &Path, args: &[String]) -> anyhow::Result<()> {
    ensure_fmus(root)?;
    // A folder per report (results/report/latest the newest), unless --out.
    let own = flag_value(args, "--out")
        .is_none()
        .then(|| crate::runs::new_run_dir(&root.join("results/report")))
        .transpose()?;
    let mut first = vec!["report".to_string()];
    if let Some(dir) = &own {
        first.extend(["--out".into(), dir.display().to_string()]);
    }
    let first: Vec<&str> = first.iter().map(String::as_str).collect();
    cosim(root, &first, args)?;
    if let Some(dir) = &own {
        crate::runs::point_latest(dir)?;
    }
    let out = own.unwrap_or_else(|| out_dir(root, args, "results/report"));
    eprintln!(
        "report: README.md (the table), report.json and <id>.svg in {}",
        out.display()
    );
    Ok(())
}

/// Where qimpc-cosim writes: `--out DIR` (or `--out=DIR`) among `args`,
/// else `default`, relative to `root`.
fn out_dir(root: &Path, args: &[String], default: &str) -> PathBuf {
    root.join(flag_value(args, "--out").unwrap_or_else(|| default.into()))
}

/// The value of `flag` among `args`, given as `flag VALUE` or `flag=VALUE`.
fn flag_value(args: &[String], flag: &str) -> Option<String> {
    args.iter().enumerate().find_map(|(i, a)| {
        if a == flag {
            args.get(i + 1).cloned()
        } else {
            a.strip_prefix(flag)
                .and_then(|rest| rest.strip_prefix('='))
                .map(str::to_string)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_build_shows_cargo_progress() {
        let cmd = build_command(Path::new("/w"));
        let args: Vec<_> = cmd.get_args().map(|a| a.to_string_lossy()).collect();
        assert_eq!(args[..2], ["build", "--release"]);
        assert!(
            !args.iter().any(|a| a == "--quiet" || a == "-q"),
            "{args:?}"
        );
    }

    #[test]
    fn out_dir_follows_the_out_flag() {
        let root = Path::new("/w");
        let args = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(
            out_dir(root, &[], "results/room"),
            Path::new("/w/results/room")
        );
        assert_eq!(
            out_dir(root, &args(&["--seeds", "2", "--out", "/tmp/x"]), "d"),
            Path::new("/tmp/x")
        );
        assert_eq!(out_dir(root, &args(&["--out=r"]), "d"), Path::new("/w/r"));
        assert_eq!(
            flag_value(&args(&["--seeds", "2", "--mode=online"]), "--mode").as_deref(),
            Some("online")
        );
        assert_eq!(flag_value(&args(&["--modes", "x"]), "--mode"), None);
    }
}
