//! What a run reports (algorithm.md §6), written to its output folder:
//!
//! - `trajectory.csv`: `seed,step,time,<states>,<controls>,stage_cost,training_loss`.
//!   Row k (0 <= k < T) holds the measured x_k, the control u_k applied
//!   over [t_k, t_k+1), the stage cost j(x_{k+1}, u_k, du_k) and the training
//!   loss; a last row k = T holds x_T with the other fields empty.
//! - `summary.json`: per seed and mean/std over seeds ([`Summary`]).
//! - `states.svg`, `controls.svg`, `loss.svg`: mean over seeds with +-1 std
//!   bands ([`plot::run_figures`]; the `report` subcommand draws its
//!   side-by-side figures with the same [`plot`] module).
//! - `circuit.txt` when the caller has a drawing of the circuit.
//! - `policy.json` (the best seed's) and `seeds/<seed>/policy.json` for
//!   the VQC modes ([`write_policies`], [`crate::policy_file`]).
//!
//! Every file is written atomically: a temporary file in the same folder,
//! then a rename; the main job writes the whole set into a fresh folder and
//! swaps it in ([`folder`]). `summary.json` records where the result came
//! from ([`Provenance`]).

pub mod folder;
pub mod plot;
mod provenance;
pub mod style;
mod summary;

pub use provenance::{FmuIdentity, GIT_HASH, HoeffdingShots, Provenance, VERSION, now, sha256};
pub use summary::{RunSettings, SeedSummary, Stat, Summary, summarize};

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use std::sync::Arc;

use crate::cost::QuadraticCost;
use crate::experiment::Band;
use crate::mpc::Outcome;
use crate::problem::Scenario;

/// What the reports need to know about the plant and the run.
#[derive(Debug, Clone)]
pub struct RunMeta {
    /// Plant id.
    pub id: String,
    /// Mode name (`online`, `receding`, `classical`).
    pub mode: String,
    /// State names.
    pub states: Vec<String>,
    /// Control names.
    pub controls: Vec<String>,
    /// Lower control bounds.
    pub u_min: Vec<f64>,
    /// Upper control bounds.
    pub u_max: Vec<f64>,
    /// The stage cost (its target and weights).
    pub cost: QuadraticCost,
    /// Comfort bands as (state index, band).
    pub comfort: Vec<(usize, Band)>,
    /// Communication step (s).
    pub dt: f64,
    /// References and state constraints (errors are taken against the
    /// reference, violations counted per state).
    pub scenario: Arc<Scenario>,
}

impl RunMeta {
    /// The target at control step k (the reference at t_k).
    pub fn target_at(&self, k: usize) -> Vec<f64> {
        self.scenario.target_at(&self.cost.target, k).into_owned()
    }

    /// ||x_k - r_k|| over the weighted states.
    pub fn error_at(&self, k: usize, x: &[f64]) -> f64 {
        crate::mpc::error(&self.scenario.cost_at(&self.cost, k), x)
    }

    /// The states with a reference, by index.
    pub fn referenced(&self) -> Vec<usize> {
        self.scenario
            .reference
            .as_ref()
            .map(|r| r.states.clone())
            .unwrap_or_default()
    }
}

/// One seed's run.
#[derive(Debug)]
pub struct SeedRun {
    /// The seed.
    pub seed: u64,
    /// What the loop returned.
    pub outcome: Outcome,
    /// Circuit executions of the policy.
    pub executions: u64,
    /// Wall time of the whole run (s).
    pub wall_seconds: f64,
}

/// Writes `bytes` to `path` atomically (temporary file beside it, then
/// rename), creating the folder if needed. A `path` that exists and is not a
/// regular file (`/dev/null`, a pipe) is written into
/// ([`fmu::output::replace`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fmu::output::replace(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn push_row(out: &mut String, fields: &[String]) {
    out.push_str(&fields.join(","));
    out.push('\n');
}

fn num(v: f64) -> String {
    format!("{v}")
}

/// Times rounded to 1e-9 s so that k dt prints as 19.9, not 19.900000000000002.
fn time(v: f64) -> String {
    num((v * 1e9).round() / 1e9)
}

/// The text of `trajectory.csv` for all seeds (in seed order).
pub fn trajectory_csv(meta: &RunMeta, runs: &[SeedRun]) -> String {
    let mut out = String::new();
    let mut header = vec!["seed".to_string(), "step".into(), "time".into()];
    header.extend(meta.states.iter().cloned());
    header.extend(meta.controls.iter().cloned());
    header.extend(["stage_cost".to_string(), "training_loss".into()]);
    // With a reference: its value at t_k, one `<state>_ref` column per state.
    let referenced = meta.referenced();
    header.extend(
        referenced
            .iter()
            .map(|&i| format!("{}_ref", meta.states[i])),
    );
    push_row(&mut out, &header);
    let refs = |k: usize| -> Vec<String> {
        let t = meta.target_at(k);
        referenced.iter().map(|&i| num(t[i])).collect()
    };
    for run in runs {
        let o = &run.outcome;
        for r in &o.records {
            let mut row = vec![run.seed.to_string(), r.step.to_string(), time(r.time)];
            row.extend(r.x.iter().copied().map(num));
            row.extend(r.u.iter().copied().map(num));
            row.extend([num(r.stage_cost), num(r.training_loss)]);
            row.extend(refs(r.step));
            push_row(&mut out, &row);
        }
        let (k, t) = o
            .records
            .last()
            .map_or((0, 0.0), |r| (r.step + 1, r.time + meta.dt));
        let mut row = vec![run.seed.to_string(), k.to_string(), time(t)];
        row.extend(o.final_state().iter().copied().map(num));
        row.extend(std::iter::repeat_n(String::new(), meta.controls.len() + 2));
        row.extend(refs(k));
        push_row(&mut out, &row);
    }
    out
}

/// Writes every report file into `dir`; returns the summary. `units`
/// label the plots' axes.
pub fn write_all(
    dir: &Path,
    meta: &RunMeta,
    units: &plot::Units,
    runs: &[SeedRun],
    circuit: Option<&str>,
) -> std::io::Result<Summary> {
    let summary = summarize(meta, runs);
    write_files(dir, &summary, meta, units, runs, circuit)?;
    Ok(summary)
}

/// Writes every report file into `dir` with a summary the caller made
/// (from [`summarize`], with its provenance added).
pub fn write_files(
    dir: &Path,
    summary: &Summary,
    meta: &RunMeta,
    units: &plot::Units,
    runs: &[SeedRun],
    circuit: Option<&str>,
) -> std::io::Result<()> {
    write_atomic(
        &dir.join("trajectory.csv"),
        trajectory_csv(meta, runs).as_bytes(),
    )?;
    let json = serde_json::to_string_pretty(summary).map_err(std::io::Error::other)?;
    write_atomic(&dir.join("summary.json"), json.as_bytes())?;
    for (name, svg) in plot::run_figures(meta, units, runs) {
        write_atomic(&dir.join(name), svg.as_bytes())?;
    }
    if let Some(text) = circuit {
        write_atomic(&dir.join("circuit.txt"), text.as_bytes())?;
    }
    Ok(())
}

/// Writes each seed's policy as `seeds/<seed>/policy.json` in `dir`, and
/// the one of seed `best` (the lowest J_cl) as `policy.json` too.
pub fn write_policies(
    dir: &Path,
    policies: &[(u64, crate::policy_file::PolicyFile)],
    best: Option<u64>,
) -> std::io::Result<()> {
    for (seed, p) in policies {
        let path = dir.join("seeds").join(seed.to_string()).join("policy.json");
        p.save(&path).map_err(std::io::Error::other)?;
        if best == Some(*seed) {
            p.save(&dir.join("policy.json"))
                .map_err(std::io::Error::other)?;
        }
    }
    Ok(())
}

/// The seed with the lowest J_cl among those that completed every step.
pub fn best_seed(summary: &Summary) -> Option<u64> {
    summary
        .per_seed
        .iter()
        .filter(|s| !s.failed && s.j_cl.is_finite())
        .min_by(|a, b| a.j_cl.total_cmp(&b.j_cl))
        .map(|s| s.seed)
}

/// Seeds listed one per row in [`table`]; beyond it, only the best, the
/// worst and the failed ones.
const MAX_SEED_ROWS: usize = 10;

/// `v` with `decimals` decimals in at most `width` characters (fewer
/// decimals, then scientific notation, when it does not fit); -0 prints as 0.
fn fit(v: f64, width: usize, decimals: usize) -> String {
    let v = if v == 0.0 { 0.0 } else { v };
    for d in (0..=decimals).rev() {
        let s = format!("{v:.d$}");
        if s.len() <= width {
            return s;
        }
    }
    format!("{v:.2e}")
}

/// The column header of [`table`]: units in the headers, 80 columns.
const HEADER: [(&str, usize); 9] = [
    ("seed", 4),
    ("J_cl", 10),
    ("final err", 9),
    ("5% step", 7),
    ("viol.", 5),
    ("µs/step", 8),
    ("wall s", 7),
    ("execs", 8),
    ("status", 0),
];

fn line(t: &mut String, cells: &[String]) {
    let mut row = String::new();
    for (i, (cell, (_, w))) in cells.iter().zip(HEADER).enumerate() {
        if i > 0 {
            row.push(' ');
        }
        if w == 0 {
            row.push_str(cell);
        } else {
            let pad = w.saturating_sub(cell.chars().count());
            row.extend(std::iter::repeat_n(' ', pad));
            row.push_str(cell);
        }
    }
    let _ = writeln!(t, "{}", row.trim_end());
}

/// A one-screen table of the summary (at most 80 columns): one row per
/// seed (the best, the worst and the failed ones beyond ten seeds), then
/// the mean and std over the seeds that completed, then one line naming
/// the run. A failed seed says FAILED (an interrupted one, stopped) where
/// its J_cl would be.
pub fn table(s: &Summary) -> String {
    let mut t = String::new();
    line(&mut t, &HEADER.map(|(h, _)| h.to_string()));
    // Many seeds: the best and the worst (by J_cl) and every failed one;
    // the rest are in summary.json.
    let shown: Vec<&SeedSummary> = if s.per_seed.len() <= MAX_SEED_ROWS {
        s.per_seed.iter().collect()
    } else {
        let ok = || s.per_seed.iter().filter(|p| !p.failed);
        let by_j = |a: &&SeedSummary, b: &&SeedSummary| a.j_cl.total_cmp(&b.j_cl);
        let best = ok().min_by(by_j);
        let worst = ok().max_by(by_j);
        s.per_seed
            .iter()
            .filter(|p| {
                p.failed
                    || best.is_some_and(|b| b.seed == p.seed)
                    || worst.is_some_and(|w| w.seed == p.seed)
            })
            .take(MAX_SEED_ROWS)
            .collect()
    };
    for p in shown.iter().copied() {
        let stopped = s.interrupted && p.failed;
        let verdict = if stopped { "stopped" } else { "FAILED" };
        let (j, e, k) = if p.failed {
            (verdict.to_string(), "-".to_string(), "-".to_string())
        } else {
            (
                fit(p.j_cl, 10, 4),
                fit(p.final_error, 9, 4),
                p.first_within_5pct
                    .map_or("-".to_string(), |k| k.to_string()),
            )
        };
        let status = if !p.failed {
            "ok".to_string()
        } else {
            format!("at step {}", p.steps_completed)
        };
        line(
            &mut t,
            &[
                p.seed.to_string(),
                j,
                e,
                k,
                p.bound_violations.to_string(),
                fit(p.wall_seconds_per_step * 1e6, 8, 1),
                fit(p.wall_seconds, 7, 2),
                fit(p.circuit_executions as f64, 8, 0),
                status,
            ],
        );
    }
    if shown.len() < s.per_seed.len() {
        let _ = writeln!(
            t,
            "   ... {} more seed(s) (best and worst J_cl shown): see summary.json",
            s.per_seed.len() - shown.len()
        );
    }
    let cell = |name: &str, f: &dyn Fn(Stat) -> f64, width: usize, decimals: usize| {
        s.stats
            .get(name)
            .map_or("-".to_string(), |st| fit(f(*st), width, decimals))
    };
    for (label, f) in [
        ("mean", &(|st: Stat| st.mean) as &dyn Fn(Stat) -> f64),
        ("std", &|st: Stat| st.std),
    ] {
        let none = s.completed_seeds == 0;
        line(
            &mut t,
            &[
                label.to_string(),
                if none {
                    if s.interrupted { "stopped" } else { "FAILED" }.to_string()
                } else {
                    cell("j_cl", f, 10, 4)
                },
                cell("final_error", f, 9, 4),
                cell("first_within_5pct", f, 7, 1),
                cell("bound_violations", f, 5, 1),
                cell("wall_seconds_per_step", &|st| f(st) * 1e6, 8, 1),
                cell("wall_seconds", f, 7, 2),
                cell("circuit_executions", f, 8, 0),
                if label == "mean" {
                    format!("{} of {} ok", s.completed_seeds, s.per_seed.len())
                } else {
                    String::new()
                },
            ],
        );
    }
    let _ = writeln!(
        t,
        "{} ({}): {} seed(s) x {} steps of {} s",
        s.id, s.mode, s.seeds, s.steps, s.dt
    );
    if let Some(c) = s.stats.get("time_outside_comfort") {
        let _ = writeln!(
            t,
            "time outside the comfort band: {:.2} s (std {:.2})",
            c.mean, c.std
        );
    }
    if let Some(p) = s
        .per_seed
        .iter()
        .find(|p| !p.constraint_violations.is_empty())
    {
        let list: Vec<String> = p
            .constraint_violations
            .iter()
            .filter(|(_, v)| v.steps > 0)
            .map(|(name, v)| format!("{name} {} steps (max {:.3})", v.steps, v.max))
            .collect();
        let _ = writeln!(
            t,
            "constraint violations, seed {}: {}",
            p.seed,
            if list.is_empty() {
                "none".to_string()
            } else {
                list.join(", ")
            }
        );
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::StepRecord;

    pub(crate) fn meta() -> RunMeta {
        RunMeta {
            id: "toy".into(),
            mode: "online".into(),
            states: vec!["T".into()],
            controls: vec!["P".into()],
            u_min: vec![0.0],
            u_max: vec![10.0],
            cost: QuadraticCost {
                target: vec![22.0],
                q: vec![1.0],
                r: vec![0.0],
                rd: vec![0.0],
                u_scale: vec![10.0],
            },
            comfort: vec![(
                0,
                Band {
                    min: 20.0,
                    max: 24.0,
                },
            )],
            dt: 0.5,
            scenario: Default::default(),
        }
    }

    pub(crate) fn run(seed: u64, xs: &[f64], us: &[f64]) -> SeedRun {
        let records = us
            .iter()
            .enumerate()
            .map(|(k, u)| StepRecord {
                step: k,
                time: k as f64 * 0.5,
                x: vec![xs[k]],
                u: vec![*u],
                x_next: vec![xs[k + 1]],
                stage_cost: (xs[k + 1] - 22.0).powi(2),
                training_loss: 1.0 + k as f64,
                grad: vec![],
                params_after: vec![0.5],
                wall_seconds: 1e-5,
            })
            .collect();
        SeedRun {
            seed,
            outcome: Outcome {
                x0: vec![xs[0]],
                records,
                theta: vec![0.5],
                episode_costs: vec![],
                error: None,
            },
            executions: 7,
            wall_seconds: 1e-4,
        }
    }

    #[test]
    fn csv_has_one_row_per_step_plus_the_final_state() {
        let text = trajectory_csv(&meta(), &[run(3, &[18.0, 21.0, 22.5], &[10.0, 6.0])]);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "seed,step,time,T,P,stage_cost,training_loss");
        assert_eq!(lines[1], "3,0,0,18,10,1,1");
        assert_eq!(lines[2], "3,1,0.5,21,6,0.25,2");
        assert_eq!(lines[3], "3,2,1,22.5,,,");
        assert_eq!(lines.len(), 4);
    }

    #[test]
    fn table_of_many_seeds_fits_one_screen() {
        let runs: Vec<SeedRun> = (0..40)
            .map(|s| run(s, &[18.0, 21.0, 20.0 + s as f64 / 20.0], &[10.0, 6.0]))
            .collect();
        let t = table(&summarize(&meta(), &runs));
        assert!(t.lines().count() <= 12, "{t}");
        assert!(t.contains("38 more seed(s)"), "{t}");
        // Seed 0 ends nearest 22 only in x_2 = 20: the worst J_cl is seed 0,
        // the best seed 39.
        let rows: Vec<&str> = t.lines().skip(1).take(2).collect();
        assert!(
            rows[0].trim_start().starts_with("0 ") && rows[1].trim_start().starts_with("39 "),
            "{t}"
        );
    }

    #[test]
    fn table_fits_80_columns_has_units_one_header_and_says_failed() {
        let mut runs: Vec<SeedRun> = (0..3)
            .map(|s| run(s, &[18.0, 21.0, 1e9], &[10.0, 6.0]))
            .collect();
        runs[2].executions = u64::MAX;
        runs[1].outcome.error = Some(crate::mpc::LoopError {
            step: 1,
            role: "plant",
            source: crate::model::ModelError::Failed("boom".into()),
        });
        let t = table(&summarize(&meta(), &runs));
        for l in t.lines() {
            assert!(
                l.chars().count() <= 80,
                "{} columns: {l}",
                l.chars().count()
            );
        }
        let header = t.lines().next().unwrap();
        assert!(
            header.contains("µs/step") && header.contains("wall s"),
            "{t}"
        );
        assert_eq!(t.matches("J_cl").count(), 1, "one header: {t}");
        let failed = t
            .lines()
            .find(|l| l.trim_start().starts_with("1 "))
            .unwrap();
        assert!(
            failed.contains("FAILED") && !failed.contains("0.0000"),
            "{failed}"
        );
        let mean = t.lines().find(|l| l.starts_with("mean")).unwrap();
        assert_eq!(mean.split_whitespace().count(), 12, "every column: {mean}");
        assert!(mean.ends_with("2 of 3 ok"), "{mean}");
        assert!(t.lines().any(|l| l.trim_start().starts_with("std")), "{t}");
    }

    #[test]
    fn atomic_write_leaves_a_device_a_device() {
        use std::os::unix::fs::FileTypeExt;
        write_atomic(Path::new("/dev/null"), b"gone").unwrap();
        let kind = std::fs::metadata("/dev/null").unwrap().file_type();
        assert!(kind.is_char_device(), "/dev/null was replaced: {kind:?}");
    }

    #[test]
    fn atomic_write_replaces_the_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("qimpc-atomic-{}", std::process::id()));
        let path = dir.join("a.txt");
        write_atomic(&path, b"one").unwrap();
        write_atomic(&path, b"two").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "two");
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn write_all_writes_every_file_and_a_table() {
        let dir = std::env::temp_dir().join(format!("qimpc-report-{}", std::process::id()));
        let runs = [
            run(0, &[18.0, 21.0, 22.5], &[10.0, 6.0]),
            run(1, &[18.0, 20.0, 22.0], &[10.0, 11.0]),
        ];
        let units = plot::Units {
            states: vec!["degC".into()],
            controls: vec!["W".into()],
        };
        let s = write_all(&dir, &meta(), &units, &runs, Some("q0: ─RY─")).unwrap();
        for f in [
            "trajectory.csv",
            "summary.json",
            "states.svg",
            "controls.svg",
            "loss.svg",
            "circuit.txt",
        ] {
            assert!(dir.join(f).exists(), "{f}");
        }
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(json["per_seed"][1]["bound_violations"], 1);
        assert_eq!(json["failed"], false);
        let t = table(&s);
        assert!(t.lines().count() < 25 && t.contains("J_cl"), "{t}");
        let states = std::fs::read_to_string(dir.join("states.svg")).unwrap();
        assert!(states.contains("state (degC)") && states.contains("comfort band"));
        let controls = std::fs::read_to_string(dir.join("controls.svg")).unwrap();
        assert!(controls.contains("control (W)") && controls.contains("bounds"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
