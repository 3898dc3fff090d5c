//! Size limits of a run and an up-front estimate of what it costs.
//!
//! Every size a user can give (qubits, layers, horizon, iterations, warm-up,
//! steps, seeds, episodes, shots) has a range; the whole run has an
//! estimated memory (state vectors from 2^n, parameters, records, the
//! trajectory) and an estimated amount of work (seeds x circuit executions x
//! gates x 2^n, plus the shots). [`check`] refuses a run beyond any of them
//! before anything starts, naming the setting, the limit and the estimate.
//! The limits are the `[limits]` table of an experiment; a user who wants a
//! larger run raises them there (or lifts them all with `--allow-large`),
//! except [`MAX_QUBITS`], which no machine this runs on can hold.

use serde::{Deserialize, Serialize};

use crate::circuit::GradientMethod;
use crate::experiment::{Experiment, Mode};

/// No limit can raise the qubit count above this: 2^31 amplitudes are 32 GiB
/// per state vector.
pub const MAX_QUBITS: usize = 30;

/// The `[limits]` of an experiment. Every field has a default; raise one to
/// allow a larger run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    /// Most qubits n (at most 30). Default 20.
    pub qubits: usize,
    /// Most circuit layers L. Default 100.
    pub layers: usize,
    /// Longest prediction horizon N (control steps). Default 1000.
    pub horizon: usize,
    /// Most optimiser steps per control step (`receding.iterations` and
    /// `receding.warmup_iterations`). Default 100000.
    pub iterations: usize,
    /// Most control steps T. Default 1000000.
    pub steps: usize,
    /// Most seeds. Default 1000.
    pub seeds: usize,
    /// Most online episodes. Default 10000.
    pub episodes: usize,
    /// Most shots per circuit execution. Default 10000000.
    pub shots: u64,
    /// Estimated memory of the whole run (MiB). Default 4096.
    pub memory_mib: f64,
    /// Estimated work of the whole run, in amplitude updates (about 1e9 per
    /// second and core). Default 1e13.
    pub work: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            qubits: 20,
            layers: 100,
            horizon: 1000,
            iterations: 100_000,
            steps: 1_000_000,
            seeds: 1000,
            episodes: 10_000,
            shots: 10_000_000,
            memory_mib: 4096.0,
            work: 1e13,
        }
    }
}

impl Limits {
    /// Every limit lifted (`--allow-large`), but for [`MAX_QUBITS`] and the
    /// machine's physical memory.
    pub fn lifted() -> Self {
        Self {
            qubits: MAX_QUBITS,
            layers: usize::MAX,
            horizon: usize::MAX,
            iterations: usize::MAX,
            steps: usize::MAX,
            seeds: usize::MAX,
            episodes: usize::MAX,
            shots: u64::MAX,
            memory_mib: physical_memory().map_or(f64::INFINITY, |b| b / (1024.0 * 1024.0)),
            work: f64::INFINITY,
        }
    }
}

/// The machine's physical memory (bytes), where the system says.
pub fn physical_memory() -> Option<f64> {
    #[cfg(unix)]
    {
        // SAFETY: sysconf has no preconditions; it returns -1 for an
        // unknown name.
        let (pages, size) = unsafe {
            (
                libc::sysconf(libc::_SC_PHYS_PAGES),
                libc::sysconf(libc::_SC_PAGESIZE),
            )
        };
        (pages > 0 && size > 0).then_some(pages as f64 * size as f64)
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// A run refused for its size.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{setting}{} {value} is above the limit {limit} ({reason}); {hint}",
    if setting.starts_with("--") || setting.ends_with(':') { "" } else { " =" }
)]
pub struct LimitError {
    /// The setting at fault: a flag or a TOML key, as the caller names it.
    pub setting: String,
    /// Its value (or the estimate).
    pub value: String,
    /// The limit.
    pub limit: String,
    /// What the estimate is made of.
    pub reason: String,
    /// How to raise the limit.
    pub hint: String,
}

/// What a run is estimated to cost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Peak memory (bytes).
    pub memory_bytes: f64,
    /// Amplitude updates over the whole run.
    pub work: f64,
    /// Circuit executions per seed.
    pub executions_per_seed: f64,
    /// Parameters of the policy.
    pub parameters: f64,
    /// Seeds run at the same time.
    pub parallel_seeds: f64,
}

/// The sizes [`check`] needs that the experiment does not hold itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sizes {
    /// Control steps T (resolved: from the experiment or the FMU).
    pub steps: usize,
    /// Number of states.
    pub states: usize,
    /// Number of controls.
    pub controls: usize,
    /// Worker threads (seeds run at the same time at most).
    pub threads: usize,
}

/// Bytes as "3.1 GiB".
pub fn bytes(b: f64) -> String {
    let mib = b / (1024.0 * 1024.0);
    if mib >= 1024.0 * 1024.0 * 1024.0 {
        format!("{b:.2e} bytes")
    } else if mib >= 1024.0 {
        format!("{:.1} GiB", mib / 1024.0)
    } else {
        format!("{mib:.1} MiB")
    }
}

/// A count, in scientific notation when it is large.
fn count(v: f64) -> String {
    if v < 1e9 {
        format!("{v}")
    } else {
        format!("{v:.3e}")
    }
}

/// Checks every size of `e` (in its selected mode) against its limits and
/// estimates the run. `name` turns a TOML key (`policy.layers`, `steps`,
/// `limits.memory_mib`) into what the user should read (a flag when they
/// gave one).
pub fn check(
    e: &Experiment,
    sizes: Sizes,
    limits: &Limits,
    name: &dyn Fn(&str) -> String,
) -> Result<Estimate, LimitError> {
    let hint = |key: &str| {
        format!("raise limits.{key} in the experiment's [limits], or pass --allow-large")
    };
    let too_big = |key: &str, value: String, limit: String, reason: &str, lkey: &str| LimitError {
        setting: name(key),
        value,
        limit,
        reason: reason.to_string(),
        hint: hint(lkey),
    };
    let size = |key: &str, value: usize, limit: usize, lkey: &str, what: &str| {
        if value > limit {
            Err(too_big(
                key,
                value.to_string(),
                limit.to_string(),
                what,
                lkey,
            ))
        } else {
            Ok(())
        }
    };
    let p = e.mode_policy();
    let pk = if e.mode == Mode::Online && e.online.policy.is_some() {
        "online.policy"
    } else {
        "policy"
    };
    let classical = e.mode == Mode::Classical;
    let qubit_limit = limits.qubits.min(MAX_QUBITS);
    if !classical {
        if p.qubits > qubit_limit {
            let reason = format!(
                "a state vector of 2^{} amplitudes; at most {MAX_QUBITS} with any limit",
                p.qubits.min(999)
            );
            return Err(LimitError {
                setting: name(&format!("{pk}.qubits")),
                value: p.qubits.to_string(),
                limit: qubit_limit.to_string(),
                reason,
                hint: if qubit_limit < MAX_QUBITS {
                    hint("qubits")
                } else {
                    "use fewer qubits".into()
                },
            });
        }
        size(
            &format!("{pk}.layers"),
            p.layers,
            limits.layers,
            "layers",
            "circuit layers",
        )?;
        if p.shots > limits.shots {
            return Err(too_big(
                &format!("{pk}.shots"),
                p.shots.to_string(),
                limits.shots.to_string(),
                "shots per circuit execution",
                "shots",
            ));
        }
    }
    size("seeds", e.seeds, limits.seeds, "seeds", "seeds")?;
    size("steps", sizes.steps, limits.steps, "steps", "control steps")?;
    match e.mode {
        Mode::Online => size(
            "online.episodes",
            e.online.episodes,
            limits.episodes,
            "episodes",
            "passes over the run",
        )?,
        Mode::Receding | Mode::Classical => {
            size(
                "receding.horizon",
                e.receding.horizon,
                limits.horizon,
                "horizon",
                "control steps of prediction",
            )?;
            if !classical {
                size(
                    "receding.iterations",
                    e.receding.iterations,
                    limits.iterations,
                    "iterations",
                    "optimiser steps per control step",
                )?;
                size(
                    "receding.warmup_iterations",
                    e.receding.warmup_iterations,
                    limits.iterations,
                    "iterations",
                    "optimiser steps at the first control step",
                )?;
            }
        }
    }

    // The estimate, in f64 so that no size overflows.
    let f = |v: usize| v as f64;
    let (n, layers) = (f(p.qubits), f(p.layers));
    let (nx, nu, steps, seeds) = (
        f(sizes.states),
        f(sizes.controls),
        f(sizes.steps),
        f(e.seeds),
    );
    let horizon = f(e.receding.horizon);
    let parallel = seeds.min(f(sizes.threads.max(1)));
    let params = if classical { 0.0 } else { 3.0 * n * layers };
    let amplitudes = if classical { 0.0 } else { 2f64.powf(n) };
    let encodings = if p.reupload { layers } else { 1.0 };
    let gates = 3.0 * n * encodings + 3.0 * n * layers + n * layers;
    let per_execution = match p.gradient {
        GradientMethod::Adjoint => 3.0,
        GradientMethod::FiniteDifference => params + nx + 1.0,
        _ => 2.0 * (params + nx) + 1.0,
    };
    let executions = match e.mode {
        Mode::Online => f(e.online.episodes) * steps * per_execution,
        Mode::Receding => {
            let first = if e.receding.warmup_iterations > 0 {
                f(e.receding.warmup_iterations)
            } else {
                f(e.receding.iterations)
            };
            ((steps - 1.0).max(0.0) * f(e.receding.iterations) + first) * horizon * per_execution
        }
        Mode::Classical => 0.0,
    };
    let shots = p.shots as f64;
    let work = seeds * executions * (gates * amplitudes + shots);
    // Per seed at a time: four state vectors, the parameters and their
    // optimiser moments, the horizon's sensitivities; the classical NMPC's
    // dense (N m)^2 matrices; per seed: a record per step (x, u, x_next,
    // gradient, parameters); the trajectory CSV (about 24 bytes a field).
    let per_worker = 4.0 * 16.0 * amplitudes
        + 8.0 * 4.0 * params
        + 8.0 * horizon * (nx + nu) * (nx + nu + params)
        + if classical {
            8.0 * 4.0 * (horizon * nu).powi(2)
        } else {
            0.0
        };
    let records = seeds * steps * 8.0 * (2.0 * nx + nu + 2.0 * params + 8.0);
    let csv = seeds * (steps + 1.0) * 24.0 * (nx + nu + 5.0);
    let memory = parallel * per_worker + records + csv;
    let estimate = Estimate {
        memory_bytes: memory,
        work,
        executions_per_seed: executions,
        parameters: params,
        parallel_seeds: parallel,
    };
    let mib = memory / (1024.0 * 1024.0);
    if mib.is_nan() || mib > limits.memory_mib {
        return Err(LimitError {
            setting: "the run's estimated memory:".into(),
            value: bytes(memory),
            limit: format!("{:.0} MiB", limits.memory_mib),
            reason: format!(
                "{} of state vectors and sensitivities per seed x {parallel} seeds at a time, \
                 {} parameters, {} of records and trajectory for {} x {} x {}",
                bytes(per_worker),
                count(params),
                bytes(records + csv),
                name("seeds"),
                name("steps"),
                if classical {
                    name("receding.horizon")
                } else {
                    format!(
                        "{} x {}",
                        name(&format!("{pk}.qubits")),
                        name(&format!("{pk}.layers"))
                    )
                },
            ),
            hint: if *limits == Limits::lifted() {
                "that is more than this machine's memory: make the run smaller".into()
            } else {
                hint("memory_mib")
            },
        });
    }
    if work.is_nan() || work > limits.work {
        return Err(LimitError {
            setting: "the run's estimated work:".into(),
            value: format!("{work:.2e} amplitude updates"),
            limit: format!("{:e}", limits.work),
            reason: format!(
                "{seeds} seeds x {executions:.3e} circuit executions x ({gates} gates x 2^{n} \
                 amplitudes + {shots} shots); about {:.0} core-hours; from {}, {}, {}",
                work / 1e9 / 3600.0,
                name("seeds"),
                name("steps"),
                match e.mode {
                    Mode::Online => name("online.episodes"),
                    _ => format!(
                        "{} x {}",
                        name("receding.horizon"),
                        name("receding.iterations")
                    ),
                },
            ),
            hint: hint("work"),
        });
    }
    Ok(estimate)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sizes(steps: usize) -> Sizes {
        Sizes {
            steps,
            states: 3,
            controls: 3,
            threads: 2,
        }
    }

    fn key(k: &str) -> String {
        k.to_string()
    }

    #[test]
    fn the_default_experiment_passes_and_is_estimated() {
        let e = Experiment::default();
        let est = check(&e, sizes(200), &Limits::default(), &key).unwrap();
        assert_eq!(est.parameters, 24.0);
        assert!(est.work > 0.0 && est.memory_bytes > 0.0);
    }

    #[test]
    fn every_size_is_refused_by_name_even_at_usize_max() {
        type Change = Box<dyn Fn(&mut Experiment)>;
        let cases: Vec<(Change, &str)> = vec![
            (Box::new(|e| e.policy.layers = usize::MAX), "policy.layers"),
            (Box::new(|e| e.policy.qubits = usize::MAX), "policy.qubits"),
            (Box::new(|e| e.seeds = usize::MAX), "seeds"),
            (
                Box::new(|e| e.receding.horizon = usize::MAX),
                "receding.horizon",
            ),
            (
                Box::new(|e| e.receding.iterations = usize::MAX),
                "receding.iterations",
            ),
            (
                Box::new(|e| e.receding.warmup_iterations = usize::MAX),
                "receding.warmup_iterations",
            ),
            (Box::new(|e| e.policy.shots = u64::MAX), "policy.shots"),
            (
                Box::new(|e| {
                    e.mode = Mode::Online;
                    e.online.episodes = usize::MAX
                }),
                "online.episodes",
            ),
        ];
        for (change, field) in cases {
            let mut e = Experiment::default();
            change(&mut e);
            let err = check(&e, sizes(200), &Limits::default(), &key).unwrap_err();
            assert_eq!(err.setting, field, "{err}");
            assert!(err.to_string().contains("is above the limit"), "{err}");
        }
        let err = check(
            &Experiment::default(),
            sizes(usize::MAX),
            &Limits::default(),
            &key,
        )
        .unwrap_err();
        assert_eq!(err.setting, "steps");
    }

    #[test]
    fn estimates_name_their_limit_and_can_be_lifted() {
        let mut e = Experiment::default();
        e.policy.qubits = 20;
        e.seeds = 8;
        let err = check(&e, sizes(200), &Limits::default(), &key).unwrap_err();
        assert_eq!(err.setting, "the run's estimated work:");
        assert!(err.hint.contains("limits.work"), "{err}");
        let mut e = Experiment {
            mode: Mode::Classical,
            ..Experiment::default()
        };
        let limits = Limits {
            horizon: 1_000_000,
            ..Limits::default()
        };
        e.receding.horizon = 100_000;
        let err = check(&e, sizes(200), &limits, &key).unwrap_err();
        assert_eq!(err.setting, "the run's estimated memory:", "{err}");
        assert!(err.to_string().contains("GiB"), "{err}");
        let err = check(&e, sizes(200), &Limits::lifted(), &key).unwrap_err();
        assert_eq!(
            err.setting, "the run's estimated memory:",
            "beyond the machine: {err}"
        );
        e.receding.horizon = 2000;
        assert!(check(&e, sizes(200), &Limits::lifted(), &key).is_ok());
        let mut e = Experiment::default();
        e.policy.qubits = 31;
        let err = check(&e, sizes(2), &Limits::lifted(), &key).unwrap_err();
        assert_eq!(err.limit, "30");
    }
}
