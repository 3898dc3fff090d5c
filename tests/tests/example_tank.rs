//! The README's foreign-FMU example: `examples/tank/` (hand-written C),
//! compiled and packaged by the code of `cargo xtask example-fmu`, passes
//! `fmpy validate`, and `qimpc-cosim --fmu tank.fmu --states x --controls u
//! --target x=2 --mode online` (the README's command) fills the tank to 2 m3
//! and keeps the inflow inside the declared [0, 2] m3/s.

mod e2e_support;

// The build-and-package step of `cargo xtask example-fmu`, shared verbatim
// (with `fmus.rs`, whose `portable` toolchain compiles the C).
#[allow(dead_code)] // `task` serves only the xtask binary
#[path = "../../xtask/src/example_fmu.rs"]
mod example_fmu;
#[allow(dead_code)]
#[path = "../../xtask/src/fmus.rs"]
mod fmus;

use std::path::{Path, PathBuf};

use e2e_support::{Trajectory, run_ok, s, tempdir};
use qimpc_integration::{assert_fmpy_validates, workspace_root};

fn build(dir: &Path) -> PathBuf {
    let fmu = example_fmu::build(&workspace_root(), &dir.join("build"), dir)
        .unwrap_or_else(|e| panic!("building examples/tank: {e}"));
    assert_eq!(fmu, dir.join("tank.fmu"));
    fmu
}

/// The folder at or under `dir` that holds `trajectory.csv` (wherever the
/// results layout puts a run inside `--out`).
fn results_in(dir: &Path) -> Option<PathBuf> {
    if dir.join("trajectory.csv").is_file() {
        return Some(dir.to_path_buf());
    }
    std::fs::read_dir(dir)
        .ok()?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .find_map(|p| results_in(&p))
}

#[test]
fn fmpy_validate_finds_no_problems_in_the_example_fmu() {
    let dir = tempdir();
    let fmu = build(dir.path());
    assert_fmpy_validates(&fmu, "examples/tank");
}

#[test]
fn the_readme_example_controls_the_tank_to_its_target() {
    let dir = tempdir();
    let fmu = build(dir.path());
    let out = dir.path().join("results");
    run_ok(&[
        "--fmu",
        s(&fmu),
        "--states",
        "x",
        "--controls",
        "u",
        "--target",
        "x=2",
        "--mode",
        "online",
        "--out",
        s(&out),
    ]);
    let results = results_in(&out).expect("no trajectory.csv under --out");
    let t = Trajectory::read(&results);
    let x: Vec<f64> = t.values("x").into_iter().flatten().collect();
    let u: Vec<f64> = t.values("u").into_iter().flatten().collect();
    assert_eq!(x[0], 0.5, "the tank starts at x_start = 0.5");
    let last = *x.last().unwrap();
    assert!((last - 2.0).abs() < 0.05, "the tank ends at x = {last}");
    assert!(u.iter().all(|&u| (0.0..=2.0).contains(&u)), "{u:?}");
    // circuit.txt says what it draws above the drawing.
    let circuit = std::fs::read_to_string(results.join("circuit.txt")).unwrap();
    assert!(
        circuit.starts_with("# The policy circuit of seed 0")
            && circuit.contains("the parameters after training")
            && circuit.contains("\n0: ──"),
        "{circuit}"
    );
}
