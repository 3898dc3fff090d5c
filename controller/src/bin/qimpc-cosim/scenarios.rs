//! `qimpc-cosim report --scenarios DIR`: every scenario (a config with its
//! reference, disturbance and constraint files and parameter overrides, see
//! `models/scenarios/README.md`) in every mode, through the same run API as
//! `qimpc-cosim --fmu` ([`qimpc::run`]).
//!
//! Each run writes its usual folder `<out>/<scenario>/<mode>[-estimation-off]/`
//! (trajectory.csv with the reference columns, summary.json, states.svg with
//! the reference drawn, ...); `<out>/README.md` holds one table: J_cl (mean
//! +- std over the seeds), the ratio receding / classical, the offset
//! ||x_T - r_T|| and the constraint violations per state. A scenario with
//! `[estimation] enabled = true` also runs with it off, so the table shows
//! the offset both ways. `<out>/scenarios.json` holds every summary.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Context as _;
use qimpc::experiment::{Experiment, Mode};
use qimpc::report::Summary;
use qimpc::run::{self, Settings, settings::Switch};
use serde::Serialize;

/// One run of the table.
#[derive(Debug, Serialize)]
struct Row {
    scenario: String,
    mode: String,
    estimation: bool,
    folder: PathBuf,
    summary: Summary,
}

/// The scenario files of `dir`: every `*.toml`, by name.
fn scenario_files(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("--scenarios: cannot read {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml") && p.is_file())
        .collect();
    files.sort();
    if files.is_empty() {
        anyhow::bail!("--scenarios: {} holds no scenario (*.toml)", dir.display());
    }
    Ok(files)
}

fn mode_name(m: Mode) -> &'static str {
    match m {
        Mode::Online => "online",
        Mode::Receding => "receding",
        Mode::Classical => "classical",
    }
}

fn stat(s: &Summary, key: &str) -> Option<(f64, f64)> {
    s.stats.get(key).map(|v| (v.mean, v.std))
}

/// Runs every scenario of `dir` in `modes` (all three when empty) and
/// writes the table into `out`.
pub fn run(
    dir: &Path,
    modes: &[Mode],
    seeds: Option<usize>,
    out: &Path,
) -> anyhow::Result<ExitCode> {
    let modes: Vec<Mode> = if modes.is_empty() {
        vec![Mode::Online, Mode::Receding, Mode::Classical]
    } else {
        modes.to_vec()
    };
    let files = scenario_files(dir)?;
    // Check every scenario before running any.
    let mut scenarios = Vec::new();
    for file in &files {
        let e = Experiment::load(file)?;
        let name = file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let fmu = match &e.scenario.fmu {
            Some(f) => f.clone(),
            None => dir.join("..").join(format!("{}.fmu", e.id)),
        };
        if !fmu.exists() {
            anyhow::bail!(
                "{}: the plant FMU {} is not there: build the plant FMUs with `cargo xtask fmus` \
                 (or name one in [scenario] fmu)",
                file.display(),
                fmu.display()
            );
        }
        scenarios.push((name, file.clone(), fmu, e));
    }
    let mut rows = Vec::new();
    let mut failed = false;
    for (name, file, fmu, e) in &scenarios {
        let variants: Vec<Option<Switch>> = if e.estimation.enabled {
            vec![Some(Switch::Off), Some(Switch::On)]
        } else {
            vec![None]
        };
        for mode in &modes {
            for variant in &variants {
                let mut folder = out.join(name).join(mode_name(*mode));
                if *variant == Some(Switch::Off) {
                    folder = out
                        .join(name)
                        .join(format!("{}-estimation-off", mode_name(*mode)));
                }
                let settings = Settings {
                    fmu: Some(fmu.clone()),
                    config: Some(file.clone()),
                    mode: Some(*mode),
                    seeds,
                    out: Some(folder.clone()),
                    // The report's folder is regenerated as a whole.
                    overwrite: true,
                    estimation: *variant,
                    quiet: true,
                    ..Settings::default()
                };
                let started = std::time::Instant::now();
                let prepared = run::prepare(&settings)
                    .map_err(|err| anyhow::anyhow!("{}: {err}", file.display()))?;
                let done = run::execute(prepared, &(), Arc::new(AtomicBool::new(false)))
                    .map_err(|err| anyhow::anyhow!("{}: {err}", file.display()))?;
                failed |= done.summary.failed || done.write_error.is_some();
                let estimation = variant.map_or(e.estimation.enabled, |v| v == Switch::On);
                eprintln!(
                    "{name} {}{}: J_cl {:.4}, {:.1} s",
                    mode_name(*mode),
                    if estimation { " (estimation on)" } else { "" },
                    stat(&done.summary, "j_cl").map_or(f64::NAN, |s| s.0),
                    started.elapsed().as_secs_f64()
                );
                rows.push(Row {
                    scenario: name.clone(),
                    mode: mode_name(*mode).into(),
                    estimation,
                    folder,
                    summary: done.summary,
                });
            }
        }
    }
    let descriptions: Vec<(String, String)> = scenarios
        .iter()
        .map(|(n, _, _, e)| (n.clone(), e.scenario.description.clone()))
        .collect();
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let text = table(&rows, &descriptions, out);
    qimpc::report::write_atomic(&out.join("README.md"), text.as_bytes())
        .with_context(|| format!("cannot write {}", out.join("README.md").display()))?;
    let json = serde_json::to_string_pretty(&rows)?;
    qimpc::report::write_atomic(&out.join("scenarios.json"), json.as_bytes())
        .with_context(|| format!("cannot write {}", out.join("scenarios.json").display()))?;
    print!("{text}");
    Ok(if failed {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// The markdown table of every run.
fn table(rows: &[Row], descriptions: &[(String, String)], out: &Path) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "# Scenarios\n");
    for (name, d) in descriptions {
        let _ = writeln!(t, "- `{name}`: {d}");
    }
    let _ = writeln!(
        t,
        "\nJ_cl: mean +- std over the seeds (against the reference); ratio: receding / classical \
         of the same scenario and estimation; offset: ||x_T - r_T|| over the weighted states \
         (mean); violations: steps with a state outside its constraint (x_1 .. x_T, first seed) \
         and the largest violation.\n"
    );
    let _ = writeln!(
        t,
        "| scenario | estimation | mode | J_cl | ratio | offset | violations | plots |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|---|---|");
    for r in rows {
        let (j, sd) = stat(&r.summary, "j_cl").unwrap_or((f64::NAN, f64::NAN));
        let classical = rows.iter().find(|c| {
            c.scenario == r.scenario && c.estimation == r.estimation && c.mode == "classical"
        });
        let ratio = match (
            r.mode.as_str(),
            classical.and_then(|c| stat(&c.summary, "j_cl")),
        ) {
            ("receding", Some((jc, _))) if jc > 0.0 => format!("{:.3}", j / jc),
            _ => String::new(),
        };
        let offset =
            stat(&r.summary, "final_error").map_or(String::new(), |s| format!("{:.4}", s.0));
        let violations = r
            .summary
            .per_seed
            .first()
            .map(|p| {
                p.constraint_violations
                    .iter()
                    .filter(|(_, v)| v.steps > 0)
                    .map(|(n, v)| format!("{n} {} (max {:.3})", v.steps, v.max))
                    .collect::<Vec<_>>()
                    .join(", ")
            })
            .unwrap_or_default();
        let plots = r
            .folder
            .strip_prefix(out)
            .unwrap_or(&r.folder)
            .join("states.svg");
        let _ = writeln!(
            t,
            "| {} | {} | {} | {j:.4} +- {sd:.4}{} | {ratio} | {offset} | {} | [states]({}) |",
            r.scenario,
            if r.estimation { "on" } else { "off" },
            r.mode,
            if r.summary.failed { " FAILED" } else { "" },
            if violations.is_empty() {
                "-".into()
            } else {
                violations
            },
            plots.display()
        );
    }
    t
}
