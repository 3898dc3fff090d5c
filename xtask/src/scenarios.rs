//! `cargo xtask scenarios`: receding QI-MPC against the classical NMPC on
//! scenarios the configs were not tuned on (other starts, targets and
//! parameters), at each plant's TOML horizon and at N = 20.
//!
//! Each scenario runs the release `qimpc-cosim` four times (receding and
//! classical at both horizons; once each where the TOML horizon is 20) and
//! reads J_cl (mean over the seeds) from `summary.json`. At N = 20 the
//! receding mode gets the same optimiser steps per horizon step as at the
//! TOML horizon (`iterations` and `warmup_iterations` scaled by 20 / N).
//! The table goes to stdout and `results/scenarios/<run-id>/README.md`
//! (`results/scenarios/latest`: the newest); the runs' results stay in
//! `results/scenarios/<run-id>/<scenario>/<mode>-N<horizon>/`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, bail};

use crate::demo;

/// One scenario: a plant and the flags that move it off its tuned setting.
struct Scenario {
    plant: &'static str,
    name: &'static str,
    flags: &'static [&'static str],
}

const SCENARIOS: &[Scenario] = &[
    Scenario {
        plant: "tracking",
        name: "start (0.5, -0.5, 0.5)",
        flags: &["--param", "x1_start=0.5,x2_start=-0.5,x3_start=0.5"],
    },
    Scenario {
        plant: "tracking",
        name: "target (-0.5, 0.3, 0)",
        flags: &["--target", "x1=-0.5,x2=0.3,x3=0"],
    },
    Scenario {
        plant: "tracking",
        name: "alpha 0.2",
        flags: &["--param", "alpha=0.2"],
    },
    Scenario {
        plant: "room",
        name: "start 15 degC",
        flags: &["--param", "T1_start=15,T2_start=15,T3_start=15"],
    },
    Scenario {
        plant: "room",
        name: "target 21 degC",
        flags: &["--target", "T1=21,T2=21,T3=21"],
    },
    Scenario {
        plant: "room",
        name: "T_out 10 degC",
        flags: &["--param", "T_out=10"],
    },
    Scenario {
        plant: "vehicle",
        name: "v0 18 m/s",
        flags: &["--param", "v_start=18"],
    },
    Scenario {
        plant: "vehicle",
        name: "y0 -1.5 m",
        flags: &["--param", "y_start=-1.5"],
    },
    Scenario {
        plant: "vehicle",
        name: "curved road",
        flags: &["--param", "kappa0=0.01"],
    },
    Scenario {
        plant: "pendulum",
        name: "theta0 2",
        flags: &["--param", "theta_start=2"],
    },
    Scenario {
        plant: "pendulum",
        name: "target theta 0.15",
        flags: &["--target", "theta=0.15,omega=0"],
    },
    Scenario {
        plant: "pendulum",
        name: "damping b 0.2",
        flags: &["--param", "b=0.2"],
    },
    Scenario {
        plant: "double_pendulum",
        name: "start (0.5, 0, 0.3, 0)",
        flags: &["--param", "theta1_start=0.5,theta2_start=0.3"],
    },
    Scenario {
        plant: "double_pendulum",
        name: "target (0.6, 0, 0.4, 0)",
        flags: &["--target", "theta1=0.6,omega1=0,theta2=0.4,omega2=0"],
    },
    Scenario {
        plant: "double_pendulum",
        name: "m2 1.2 kg",
        flags: &["--param", "m2=1.2"],
    },
];

/// The long horizon every plant is checked at.
const LONG: usize = 20;

/// The task: `--seeds K` (default 2) for the receding runs.
pub fn task(root: &Path, args: &[String]) -> anyhow::Result<()> {
    let seeds = match args {
        [] => 2,
        [flag, k] if flag == "--seeds" => k
            .parse()
            .with_context(|| format!("--seeds: `{k}` is not a count"))?,
        _ => bail!("scenarios takes only --seeds K (got {args:?})"),
    };
    demo::ensure_fmus(root)?;
    let bin = demo::build_cosim(root)?;
    // A folder per invocation: earlier tables stay (results/scenarios/latest: the newest).
    let out = crate::runs::new_run_dir(&root.join("results/scenarios"))?;
    let mut table = String::from(
        "| plant | scenario | N | receding J_cl | classical J_cl | ratio | receding N=20 | classical N=20 | ratio N=20 | N=20 vs N |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut worse = Vec::new();
    for (i, sc) in SCENARIOS.iter().enumerate() {
        let (n, iterations, warmup) =
            receding_settings(&root.join("models").join(format!("{}.toml", sc.plant)))?;
        let dir = out.join(format!("{i:02}-{}", sc.plant));
        let run = |mode: &str, horizon: usize, extra: Vec<String>| -> anyhow::Result<f64> {
            let d = dir.join(format!("{mode}-N{horizon}"));
            let seeds = if mode == "classical" { 1 } else { seeds };
            let fmu = root.join("models").join(format!("{}.fmu", sc.plant));
            let output = Command::new(&bin)
                .current_dir(root)
                .arg("--fmu")
                .arg(&fmu)
                .args(["--mode", mode, "--quiet", "--horizon", &horizon.to_string()])
                .args(["--seeds", &seeds.to_string()])
                .args(sc.flags)
                .args(&extra)
                .arg("--out")
                .arg(&d)
                .output()
                .context("could not start qimpc-cosim")?;
            if !output.status.success() {
                bail!(
                    "{} / {} / {mode} N = {horizon}: qimpc-cosim failed ({}):\n{}",
                    sc.plant,
                    sc.name,
                    output.status,
                    String::from_utf8_lossy(&output.stderr)
                );
            }
            j_cl(&d)
        };
        let scaled = |k: usize| (k * LONG).div_ceil(n).to_string();
        let long_flags = vec![
            "--iterations".into(),
            scaled(iterations),
            "--warmup".into(),
            scaled(warmup),
        ];
        let (r, c) = (
            run("receding", n, Vec::new())?,
            run("classical", n, Vec::new())?,
        );
        let (r20, c20) = if n == LONG {
            (r, c)
        } else {
            (
                run("receding", LONG, long_flags)?,
                run("classical", LONG, Vec::new())?,
            )
        };
        let verdict = if r20 <= r { "not worse" } else { "WORSE" };
        if r20 > r {
            worse.push(format!("{} / {}", sc.plant, sc.name));
        }
        let line = format!(
            "| {} | {} | {n} | {r:.4} | {c:.4} | {:.3} | {r20:.4} | {c20:.4} | {:.3} | {verdict} |\n",
            sc.plant,
            sc.name,
            r / c,
            r20 / c20
        );
        print!("{line}");
        table.push_str(&line);
    }
    let mut summary = String::new();
    writeln!(
        summary,
        "\n{} scenarios; receding with {seeds} seed(s) (mean), classical deterministic; at N = 20 the \
         receding mode gets iterations and warmup scaled by 20 / N.",
        SCENARIOS.len()
    )?;
    if worse.is_empty() {
        writeln!(
            summary,
            "--horizon 20 is never worse than the TOML horizon."
        )?;
    } else {
        writeln!(
            summary,
            "--horizon 20 is worse than the TOML horizon in: {}",
            worse.join("; ")
        )?;
    }
    print!("{summary}");
    std::fs::create_dir_all(&out)?;
    let readme = out.join("README.md");
    std::fs::write(
        &readme,
        format!("# Scenarios: receding vs classical\n\n{table}{summary}"),
    )
    .with_context(|| format!("cannot write {}", readme.display()))?;
    crate::runs::point_latest(&out)?;
    println!("table in {}", readme.display());
    Ok(())
}

/// (horizon, iterations, warmup_iterations) of a TOML's `[receding]`
/// (the defaults of `RecedingSettings` where a key is missing).
fn receding_settings(path: &Path) -> anyhow::Result<(usize, usize, usize)> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let doc: toml::Table = text
        .parse()
        .with_context(|| format!("{} is not TOML", path.display()))?;
    let key = |k: &str, default: usize| {
        doc.get("receding")
            .and_then(|r| r.get(k))
            .and_then(toml::Value::as_integer)
            .map_or(default, |v| v.max(0) as usize)
    };
    Ok((
        key("horizon", 10),
        key("iterations", 10),
        key("warmup_iterations", 0),
    ))
}

/// J_cl (mean over seeds) from `<dir>/summary.json`.
fn j_cl(dir: &Path) -> anyhow::Result<f64> {
    let path: PathBuf = dir.join("summary.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let json: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    json["stats"]["j_cl"]["mean"]
        .as_f64()
        .with_context(|| format!("{}: no stats.j_cl.mean", path.display()))
}
