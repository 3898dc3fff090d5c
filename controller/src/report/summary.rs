//! `summary.json`: per-seed figures and their mean and std over seeds.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{RunMeta, SeedRun};

/// Mean and (population) standard deviation over seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Standard deviation (divides by the number of seeds).
    pub std: f64,
}

impl Stat {
    fn of(v: &[f64]) -> Option<Stat> {
        if v.is_empty() {
            return None;
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        Some(Stat {
            mean,
            std: var.sqrt(),
        })
    }
}

/// How often and how far a state left its constraint.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Violation {
    /// Steps k (of x_1 .. x_T) with the state outside its bounds by more
    /// than 1e-6 (state units).
    pub steps: usize,
    /// The largest violation (state units).
    pub max: f64,
    /// The sum of the violations over the steps (state units).
    pub total: f64,
}

/// Violations below this (state units) are rounding, not violations.
pub const VIOLATION_TOLERANCE: f64 = 1e-6;

/// One seed's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedSummary {
    /// The seed.
    pub seed: u64,
    /// Whether the run failed (the figures cover the steps before).
    pub failed: bool,
    /// The error, when it failed.
    pub error: Option<String>,
    /// Control steps completed.
    pub steps_completed: usize,
    /// J_cl = sum_k j(x_{k+1}, u_k, u_k - u_{k-1}).
    pub j_cl: f64,
    /// ||x_0 - x*|| over the weighted states.
    pub initial_error: f64,
    /// ||x_T - x*|| over the weighted states.
    pub final_error: f64,
    /// The first k with ||x_k - x*|| <= 5% of ||x_0 - x*||.
    pub first_within_5pct: Option<usize>,
    /// Applied controls outside [u_min, u_max] (always 0).
    pub bound_violations: usize,
    /// Time (s) with any state outside its comfort band (x_1 .. x_T), when
    /// the plant has one.
    pub time_outside_comfort: Option<f64>,
    /// Violations of the state constraints over x_1 .. x_T, per state
    /// (only states with a constraint).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub constraint_violations: BTreeMap<String, Violation>,
    /// Mean wall time per control step (s).
    pub wall_seconds_per_step: f64,
    /// Wall time of the whole run (s).
    pub wall_seconds: f64,
    /// Circuit executions.
    pub circuit_executions: u64,
    /// J_cl of each episode (online with episodes > 1).
    pub episode_costs: Vec<f64>,
    /// theta at the end.
    pub final_params: Vec<f64>,
}

/// The settings a run of a plant and mode differs by, in one place (the
/// whole resolved configuration is in the provenance).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSettings {
    /// The run's folder name under `results/<id>/<mode>/` (none with `--out`).
    pub run_id: Option<String>,
    /// Where the results were written.
    pub out: String,
    /// `online`, `receding`, `classical` or `evaluate`.
    pub mode: String,
    /// The action map (`scale`, `clip`) of the circuit modes.
    pub map: Option<String>,
    /// Qubits and layers of the circuit modes.
    pub qubits: Option<usize>,
    /// Layers L.
    pub layers: Option<usize>,
    /// Shots per circuit execution (0: exact).
    pub shots: u64,
    /// Seeds 0..K.
    pub seeds: usize,
    /// Control steps.
    pub steps: usize,
    /// Communication step (s).
    pub step_size: f64,
    /// Prediction horizon of the receding and classical modes.
    pub horizon: Option<usize>,
    /// The saved policy the run started from.
    pub init_policy: Option<String>,
    /// The experiment TOML read.
    pub config_file: Option<String>,
}

/// The whole summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// What this file is: `qimpc-results` ([`super::folder::FORMAT`];
    /// empty in files from before the tag).
    #[serde(default)]
    pub format: String,
    /// Its layout's version ([`super::folder::FORMAT_VERSION`]).
    #[serde(default)]
    pub version: u32,
    /// The settings the run differs by (the main job records them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settings: Option<RunSettings>,
    /// Plant id.
    pub id: String,
    /// Mode.
    pub mode: String,
    /// State names.
    pub states: Vec<String>,
    /// Control names.
    pub controls: Vec<String>,
    /// Number of seeds.
    pub seeds: usize,
    /// Control steps (the longest run).
    pub steps: usize,
    /// Communication step (s).
    pub dt: f64,
    /// True when any seed failed.
    pub failed: bool,
    /// True when the run was stopped by a signal (SIGINT, SIGTERM): the
    /// seeds cover the steps before it.
    #[serde(default)]
    pub interrupted: bool,
    /// Seeds that completed every step (the ones [`Summary::stats`] cover).
    #[serde(default)]
    pub completed_seeds: usize,
    /// Mean and std over the seeds that completed of: j_cl, final_error,
    /// first_within_5pct (over the seeds that got there), bound_violations,
    /// time_outside_comfort, wall_seconds_per_step, wall_seconds,
    /// circuit_executions.
    pub stats: BTreeMap<String, Stat>,
    /// Per seed, in seed order.
    pub per_seed: Vec<SeedSummary>,
    /// Where the result came from (the main job records it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Box<super::Provenance>>,
}

fn seed_summary(meta: &RunMeta, run: &SeedRun) -> SeedSummary {
    let o = &run.outcome;
    let e0 = meta.error_at(0, &o.x0);
    let mut first = (e0 == 0.0).then_some(0);
    let mut violations = 0;
    let mut outside = 0usize;
    let constraints = &meta.scenario.constraints;
    let mut per_state: BTreeMap<String, Violation> = constraints
        .bounds
        .iter()
        .map(|(i, _, _)| (meta.states[*i].clone(), Violation::default()))
        .collect();
    for r in &o.records {
        if first.is_none() && meta.error_at(r.step + 1, &r.x_next) <= 0.05 * e0 {
            first = Some(r.step + 1);
        }
        for ((i, _, _), v) in constraints
            .bounds
            .iter()
            .zip(constraints.violations(&r.x_next))
        {
            if v > VIOLATION_TOLERANCE {
                let e = per_state.get_mut(&meta.states[*i]).expect("listed above");
                e.steps += 1;
                e.max = e.max.max(v);
                e.total += v;
            }
        }
        violations +=
            r.u.iter()
                .enumerate()
                .filter(|(j, u)| !(**u >= meta.u_min[*j] && **u <= meta.u_max[*j]))
                .count();
        if meta
            .comfort
            .iter()
            .any(|(i, b)| !(r.x_next[*i] >= b.min && r.x_next[*i] <= b.max))
        {
            outside += 1;
        }
    }
    let n = o.records.len();
    SeedSummary {
        seed: run.seed,
        failed: o.error.is_some(),
        error: o.error.as_ref().map(error_chain),
        steps_completed: n,
        j_cl: o.closed_loop_cost(),
        initial_error: e0,
        final_error: meta.error_at(o.records.len(), o.final_state()),
        first_within_5pct: first,
        bound_violations: violations,
        time_outside_comfort: (!meta.comfort.is_empty()).then_some(outside as f64 * meta.dt),
        constraint_violations: per_state,
        wall_seconds_per_step: if n == 0 {
            0.0
        } else {
            o.records.iter().map(|r| r.wall_seconds).sum::<f64>() / n as f64
        },
        wall_seconds: run.wall_seconds,
        circuit_executions: run.executions,
        episode_costs: o.episode_costs.clone(),
        final_params: o.theta.clone(),
    }
}

fn error_chain(e: &crate::mpc::LoopError) -> String {
    let mut s = e.to_string();
    let mut src = std::error::Error::source(e).and_then(|s| s.source());
    while let Some(c) = src {
        s.push_str(": ");
        s.push_str(&c.to_string());
        src = c.source();
    }
    s
}

/// Figures per seed, and across the seeds that completed.
pub fn summarize(meta: &RunMeta, runs: &[SeedRun]) -> Summary {
    let all: Vec<SeedSummary> = runs.iter().map(|r| seed_summary(meta, r)).collect();
    let per_seed: Vec<&SeedSummary> = all.iter().filter(|p| !p.failed).collect();
    let mut stats = BTreeMap::new();
    let mut add = |name: &str, v: Vec<f64>| {
        if let Some(s) = Stat::of(&v) {
            stats.insert(name.to_string(), s);
        }
    };
    add("j_cl", per_seed.iter().map(|p| p.j_cl).collect());
    add(
        "final_error",
        per_seed.iter().map(|p| p.final_error).collect(),
    );
    add(
        "first_within_5pct",
        per_seed
            .iter()
            .filter_map(|p| p.first_within_5pct.map(|k| k as f64))
            .collect(),
    );
    add(
        "bound_violations",
        per_seed.iter().map(|p| p.bound_violations as f64).collect(),
    );
    add(
        "time_outside_comfort",
        per_seed
            .iter()
            .filter_map(|p| p.time_outside_comfort)
            .collect(),
    );
    if !meta.scenario.constraints.is_empty() {
        add(
            "constraint_violation_steps",
            per_seed
                .iter()
                .map(|p| {
                    p.constraint_violations
                        .values()
                        .map(|v| v.steps as f64)
                        .sum()
                })
                .collect(),
        );
    }
    add(
        "wall_seconds_per_step",
        per_seed.iter().map(|p| p.wall_seconds_per_step).collect(),
    );
    add(
        "wall_seconds",
        per_seed.iter().map(|p| p.wall_seconds).collect(),
    );
    add(
        "circuit_executions",
        per_seed
            .iter()
            .map(|p| p.circuit_executions as f64)
            .collect(),
    );
    let completed_seeds = per_seed.len();
    let per_seed = all;
    Summary {
        format: super::folder::FORMAT.into(),
        version: super::folder::FORMAT_VERSION,
        settings: None,
        id: meta.id.clone(),
        mode: meta.mode.clone(),
        states: meta.states.clone(),
        controls: meta.controls.clone(),
        seeds: runs.len(),
        steps: per_seed
            .iter()
            .map(|p| p.steps_completed)
            .max()
            .unwrap_or(0),
        dt: meta.dt,
        failed: per_seed.iter().any(|p| p.failed),
        interrupted: false,
        completed_seeds,
        stats,
        per_seed,
        provenance: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::tests::{meta, run};

    #[test]
    fn figures_per_seed_and_over_seeds() {
        let runs = [
            run(0, &[18.0, 21.0, 22.1, 22.0], &[10.0, 6.0, 6.0]),
            run(1, &[18.0, 19.0, 25.0, 21.0], &[10.0, -1.0, 6.0]),
        ];
        let s = summarize(&meta(), &runs);
        let (a, b) = (&s.per_seed[0], &s.per_seed[1]);
        assert!((a.j_cl - (1.0 + 0.01 + 0.0)).abs() < 1e-12);
        assert_eq!(a.first_within_5pct, Some(2)); // |22.1 - 22| <= 0.05 * 4
        assert_eq!(b.first_within_5pct, None);
        assert_eq!((a.bound_violations, b.bound_violations), (0, 1));
        assert_eq!(b.time_outside_comfort, Some(1.0)); // 19 and 25, dt 0.5
        assert_eq!(a.time_outside_comfort, Some(0.0));
        assert_eq!(b.final_error, 1.0);
        let j = s.stats["j_cl"];
        let jb = 9.0 + 9.0 + 1.0;
        assert!((j.mean - (1.01 + jb) / 2.0).abs() < 1e-12);
        assert!((j.std - (jb - 1.01) / 2.0).abs() < 1e-12);
        assert_eq!(s.stats["first_within_5pct"].mean, 2.0);
        assert!(!s.failed && s.steps == 3 && s.seeds == 2);
    }

    #[test]
    fn stats_cover_only_the_seeds_that_completed() {
        let mut runs = vec![
            run(0, &[18.0, 21.0, 22.1, 22.0], &[10.0, 6.0, 6.0]),
            run(1, &[18.0, 19.0, 25.0, 21.0], &[10.0, -1.0, 6.0]),
        ];
        runs[1].outcome.error = Some(crate::mpc::LoopError {
            step: 2,
            role: "plant",
            source: crate::model::ModelError::Failed("boom".into()),
        });
        let s = summarize(&meta(), &runs);
        assert!(s.failed && s.completed_seeds == 1);
        assert_eq!(s.stats["j_cl"].mean, s.per_seed[0].j_cl);
        assert_eq!(s.stats["j_cl"].std, 0.0);
    }
}
