//! `qimpc-cosim report`: every experiment in every mode over several seeds,
//! compared in one table and one figure per experiment.
//!
//! Writes to `--out` (default a new `results/report/<run-id>/`, with
//! `results/report/latest` linked to the newest):
//! - `README.md`: one table (J_cl mean +- std over seeds, final error,
//!   first step within 5%, bound violations, time outside the comfort band,
//!   wall time per control step) and the settings used;
//! - `<experiment>.svg`: the modes overlaid, one panel per state and per
//!   control, one line per mode (mean over seeds, a +-1 std band with
//!   several), one legend with each mode's J_cl, the transient zoomed
//!   beside the whole run; drawn with [`qimpc::report::plot`];
//! - `report.json`: every figure of the table, per seed and aggregated;
//! - with `--shots M` (default 1000; 0 leaves it out) a second table: the
//!   online+scale mode of every experiment with exact readouts, with M shots
//!   and parameter-shift, and with M shots and SPSA (`--spsa-directions`,
//!   `--spsa-h`; J_cl and wall time per step side by side).
//!
//! A run that fails keeps its data: its figures cover the steps taken, the
//! table marks it, and the command exits with 1 after writing everything.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use std::sync::Arc;

use anyhow::Context as _;
use fmu::host::Fmu;
use qimpc::classical::experiments::{Experiment, IDS};
use qimpc::experiment::{ActionMap, Experiment as Config, GradientMethod, Mode as LoopMode};
use qimpc::fmu_model::{FmuModel, FmuModelOptions};
use qimpc::mpc::error;
use qimpc::mpc::runner::{Plan, PlantInfo, run_seeds};
use qimpc::report::SeedRun;
use qimpc::report::plot::{self, Curve, Figure, Legend, Panel, Units, Zoom};
use serde::Serialize;

/// Flags of `report`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Each experiment runs with the settings of <models>/<id>.toml, in every mode, \
seeds 0..K in parallel. Writes <out>/README.md (the table and the plots), \
<out>/<id>.svg (the modes overlaid, per state and control) and <out>/report.json (every figure, \
per seed). Exit status: 0 done, 1 some run failed (its data is kept and \
marked), 2 bad input.

Examples:
  qimpc-cosim report
  qimpc-cosim report --experiments room,vehicle --modes receding,classical --seeds 3
  qimpc-cosim report --plants euler --out /tmp/report")]
pub struct Args {
    /// Output folder [default: a new results/report/RUN-ID/ per report,
    /// results/report/latest linked to the newest]; a DIR given is created
    /// if missing and its report files are replaced.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Number of seeds: runs use seeds 0, 1, ..., K-1.
    #[arg(long, value_name = "K", default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..=100))]
    pub seeds: u64,
    /// Experiments to run, comma separated [default: all five: tracking, room,
    /// vehicle, pendulum, double_pendulum].
    #[arg(long, value_delimiter = ',', value_name = "IDS")]
    pub experiments: Vec<String>,
    /// Modes to run, comma separated [default: all four].
    #[arg(long, value_delimiter = ',', value_enum, value_name = "MODES")]
    pub modes: Vec<Mode>,
    /// Prediction horizon N of the horizon modes (receding, classical)
    /// [default: each experiment's `receding.horizon`].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=200))]
    pub horizon: Option<u64>,
    /// Plants: `fmu` (the plant FMUs `<models>/<id>.fmu`, as `cargo xtask
    /// fmus` writes them) or `euler` (the closed-form explicit-Euler maps of
    /// docs/plants.md, no FMU needed).
    #[arg(long, value_enum, default_value = "fmu")]
    pub plants: Plants,
    /// Folder of the experiment configs `<id>.toml` and (with `--plants
    /// fmu`) the plant FMUs `<id>.fmu`.
    #[arg(long, value_name = "DIR", default_value = "models")]
    pub models: PathBuf,
    /// Relative threshold of "first step within": the first k with
    /// ||x_k - x*|| <= threshold * ||x_0 - x*|| (states with a cost weight).
    #[arg(long, value_name = "FRACTION", default_value_t = 0.05)]
    pub within: f64,
    /// Shots of the shots table (online+scale: exact, parameter-shift and
    /// SPSA at M shots per execution); 0 leaves the table out.
    #[arg(long, value_name = "M", default_value_t = 1000)]
    pub shots: u64,
    /// SPSA directions per gradient estimate in the shots table.
    #[arg(long, value_name = "D", default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub spsa_directions: u64,
    /// SPSA step h (rad) in the shots table.
    #[arg(long, value_name = "H", default_value_t = 0.15)]
    pub spsa_h: f64,
    /// Run the scenarios of DIR instead (every `*.toml`, e.g.
    /// `models/scenarios/`): each in online, receding and classical (or
    /// `--modes online,receding,classical`), with its own seeds unless
    /// `--seeds` is given, and with estimation off and on when it enables it.
    #[arg(long, value_name = "DIR")]
    pub scenarios: Option<PathBuf>,
}

/// Where the plants come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Plants {
    /// The plant FMUs (plant and prediction model: two instances).
    Fmu,
    /// The closed-form explicit-Euler maps.
    Euler,
}

/// One experiment: the spec's plant data, its config and its plant.
struct Setup {
    /// The plant as docs/plants.md gives it (names, bounds, cost, x_0).
    exp: Experiment,
    /// `models/<id>.toml`: the policy, optimisers and horizons of the modes.
    config: Config,
    /// The plant's description for the runner.
    info: PlantInfo,
    /// The opened FMU (with `--plants fmu`).
    fmu: Option<Arc<Fmu>>,
    /// The units of the states and controls (the FMU's; none for `euler`).
    units: Units,
}

fn fmu_model(fmu: &Arc<Fmu>, exp: &Experiment) -> Result<FmuModel, qimpc::model::ModelError> {
    FmuModel::new(fmu, exp.states, exp.controls, FmuModelOptions::default())
}

/// The runner's view of a plant FMU: names, bounds and nominals from its
/// model description and one instance of it.
fn fmu_info(fmu: &Arc<Fmu>, exp: &Experiment) -> anyhow::Result<PlantInfo> {
    let m =
        fmu_model(fmu, exp).with_context(|| format!("{}: cannot instantiate the FMU", exp.id))?;
    let md = fmu.description();
    let de = md.default_experiment.clone().unwrap_or_default();
    let h = m.step_size();
    let t0 = de.start_time.unwrap_or(0.0);
    let steps = de.stop_time.map(|t1| ((t1 - t0) / h).round() as usize);
    let u_start = exp
        .controls
        .iter()
        .map(|c| match md.variable(c).and_then(|v| v.start.clone()) {
            Some(fmu::desc::Value::Real(v)) => v,
            _ => 0.0,
        })
        .collect();
    Ok(PlantInfo {
        id: exp.id.to_string(),
        states: exp.states.iter().map(|s| s.to_string()).collect(),
        controls: exp.controls.iter().map(|s| s.to_string()).collect(),
        bounds: m
            .control_bounds()
            .iter()
            .map(|(a, b)| (Some(*a), Some(*b)))
            .collect(),
        x_nominal: m.state_nominals().to_vec(),
        u_nominal: m.control_nominals().to_vec(),
        u_start,
        steps,
        step_size: Some(h),
        start_time: t0,
    })
}

/// The runner's view of a closed-form plant.
fn euler_info(exp: &Experiment) -> PlantInfo {
    PlantInfo {
        id: exp.id.to_string(),
        states: exp.states.iter().map(|s| s.to_string()).collect(),
        controls: exp.controls.iter().map(|s| s.to_string()).collect(),
        bounds: exp
            .u_min
            .iter()
            .zip(&exp.u_max)
            .map(|(a, b)| (Some(*a), Some(*b)))
            .collect(),
        x_nominal: vec![1.0; exp.states.len()],
        u_nominal: vec![1.0; exp.controls.len()],
        u_start: vec![0.0; exp.controls.len()],
        steps: Some(exp.steps),
        step_size: Some(exp.dt),
        start_time: 0.0,
    }
}

/// The modes compared in the report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, clap::ValueEnum, Serialize)]
pub enum Mode {
    /// The paper's Algorithm 1 with its action map, clip(z, u_min, u_max).
    #[value(name = "online+clip")]
    #[serde(rename = "online+clip")]
    OnlineClip,
    /// Algorithm 1 with the scale action map.
    #[value(name = "online+scale")]
    #[serde(rename = "online+scale")]
    OnlineScale,
    /// Receding-horizon QI-MPC (the experiment's action map).
    #[value(name = "receding")]
    #[serde(rename = "receding")]
    Receding,
    /// Classical NMPC (Gauss-Newton SQP, Clarabel).
    #[value(name = "classical")]
    #[serde(rename = "classical")]
    Classical,
}

impl Mode {
    /// Every mode, in table order.
    const ALL: [Mode; 4] = [
        Mode::OnlineClip,
        Mode::OnlineScale,
        Mode::Receding,
        Mode::Classical,
    ];

    fn name(self) -> &'static str {
        match self {
            Mode::OnlineClip => "online+clip",
            Mode::OnlineScale => "online+scale",
            Mode::Receding => "receding",
            Mode::Classical => "classical",
        }
    }
}

/// One seed's closed loop, whatever the mode.
#[derive(Debug, Clone)]
struct Trajectory {
    /// x_0 .. x_K (K = steps taken).
    states: Vec<Vec<f64>>,
    /// u_0 .. u_{K-1}.
    controls: Vec<Vec<f64>>,
    /// j(x_{k+1}, u_k, u_k - u_{k-1}).
    stage_costs: Vec<f64>,
    /// Wall time of each control step (s).
    step_seconds: Vec<f64>,
    /// Why the run stopped early, if it did.
    failure: Option<String>,
}

/// The figures of one seed.
#[derive(Debug, Clone, Serialize)]
struct SeedFigures {
    seed: u64,
    j_cl: f64,
    final_error: f64,
    /// First step k with ||x_k - x*|| within the threshold; None if never.
    first_within: Option<usize>,
    bound_violations: usize,
    /// Seconds outside the comfort band (room only).
    outside_band_s: Option<f64>,
    wall_ms_per_step: f64,
    steps: usize,
    failure: Option<String>,
}

/// Mean and population standard deviation.
#[derive(Debug, Clone, Copy, Serialize)]
struct Stat {
    mean: f64,
    std: f64,
}

impl Stat {
    fn of(v: &[f64]) -> Stat {
        let n = v.len().max(1) as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        Stat {
            mean,
            std: var.sqrt(),
        }
    }
}

/// One row of the table: an experiment in a mode, over the seeds.
#[derive(Debug, Clone, Serialize)]
struct Row {
    experiment: String,
    mode: &'static str,
    /// Horizon N (horizon modes only).
    horizon: Option<usize>,
    j_cl: Stat,
    final_error: Stat,
    /// Mean over the seeds that got within; `within_seeds` says how many.
    first_within: Option<Stat>,
    within_seeds: usize,
    bound_violations: usize,
    outside_band_s: Option<Stat>,
    wall_ms_per_step: Stat,
    failed_seeds: usize,
    seeds: Vec<SeedFigures>,
}

/// The comfort band of an experiment: (state indices, low, high).
fn comfort_band(id: &str) -> Option<(Vec<usize>, f64, f64)> {
    (id == "room").then(|| (vec![0, 1, 2], 20.0, 24.0))
}

fn figures(exp: &Experiment, seed: u64, tr: &Trajectory, within: f64) -> SeedFigures {
    let e0 = error(&exp.cost, &tr.states[0]);
    let first_within = tr
        .states
        .iter()
        .position(|x| error(&exp.cost, x) <= within * e0);
    let bound_violations = tr
        .controls
        .iter()
        .flat_map(|u| u.iter().enumerate())
        .filter(|(j, v)| !(exp.u_min[*j] <= **v && **v <= exp.u_max[*j]))
        .count();
    let outside_band_s = comfort_band(exp.id).map(|(idx, lo, hi)| {
        let outside = tr.states[1..]
            .iter()
            .filter(|x| idx.iter().any(|&i| x[i] < lo || x[i] > hi))
            .count();
        outside as f64 * exp.dt
    });
    let steps = tr.controls.len();
    SeedFigures {
        seed,
        j_cl: tr.stage_costs.iter().sum(),
        final_error: error(&exp.cost, tr.states.last().unwrap_or(&exp.x0)),
        first_within,
        bound_violations,
        outside_band_s,
        wall_ms_per_step: 1e3 * tr.step_seconds.iter().sum::<f64>() / steps.max(1) as f64,
        steps,
        failure: tr.failure.clone(),
    }
}

fn row(exp: &Experiment, mode: Mode, seeds: Vec<SeedFigures>) -> Row {
    let col = |f: &dyn Fn(&SeedFigures) -> f64| Stat::of(&seeds.iter().map(f).collect::<Vec<_>>());
    let within: Vec<f64> = seeds
        .iter()
        .filter_map(|s| s.first_within.map(|k| k as f64))
        .collect();
    let band: Vec<f64> = seeds.iter().filter_map(|s| s.outside_band_s).collect();
    Row {
        experiment: exp.id.to_string(),
        mode: mode.name(),
        horizon: None,
        j_cl: col(&|s| s.j_cl),
        final_error: col(&|s| s.final_error),
        first_within: (!within.is_empty()).then(|| Stat::of(&within)),
        within_seeds: within.len(),
        bound_violations: seeds.iter().map(|s| s.bound_violations).sum(),
        outside_band_s: (!band.is_empty()).then(|| Stat::of(&band)),
        wall_ms_per_step: col(&|s| s.wall_ms_per_step),
        failed_seeds: seeds.iter().filter(|s| s.failure.is_some()).count(),
        seeds,
    }
}

/// The experiment's config set to `mode`, resolved against the plant; with
/// `shots`, the mode's policy measured with that many shots and
/// differentiated by that gradient.
fn plan_with(
    setup: &Setup,
    mode: Mode,
    args: &Args,
    shots: Option<(u64, GradientMethod)>,
) -> anyhow::Result<Plan> {
    let mut cfg = setup.config.clone();
    if let Some((m, gradient)) = shots {
        cfg.mode = match mode {
            Mode::OnlineClip | Mode::OnlineScale => LoopMode::Online,
            _ => LoopMode::Receding,
        };
        let p = cfg.mode_policy_mut();
        p.shots = m;
        p.gradient = gradient;
        p.spsa.directions = args.spsa_directions as usize;
        p.spsa.h = args.spsa_h;
    }
    cfg.mode = match mode {
        Mode::OnlineClip | Mode::OnlineScale => LoopMode::Online,
        Mode::Receding => LoopMode::Receding,
        Mode::Classical => LoopMode::Classical,
    };
    // The online modes run `online.policy` when the config has one: set
    // the map there (the mode's policy), not on the receding policy.
    match mode {
        Mode::OnlineClip => cfg.mode_policy_mut().map = ActionMap::Clip,
        Mode::OnlineScale => cfg.mode_policy_mut().map = ActionMap::Scale,
        Mode::Receding | Mode::Classical => {}
    }
    if let Some(h) = args.horizon {
        cfg.receding.horizon = h as usize;
    }
    let id = &setup.exp.id;
    let plan = Plan::new(cfg, setup.info.clone())
        .with_context(|| format!("{}/{id}.toml", args.models.display()))?;
    // Every mode is scored on the cost of docs/plants.md.
    if plan.resolved.cost != setup.exp.cost {
        anyhow::bail!(
            "{}/{id}.toml: its stage cost {:?} is not the one of docs/plants.md {:?}",
            args.models.display(),
            plan.resolved.cost,
            setup.exp.cost
        );
    }
    if plan.problem.steps != setup.exp.steps {
        anyhow::bail!(
            "{id}: {} control steps, docs/plants.md has {}",
            plan.problem.steps,
            setup.exp.steps
        );
    }
    Ok(plan)
}

/// One seed's outcome as a trajectory.
fn trajectory(exp: &Experiment, run: SeedRun) -> Trajectory {
    let o = run.outcome;
    let x0 = if o.x0.is_empty() {
        exp.x0.clone()
    } else {
        o.x0
    };
    Trajectory {
        states: std::iter::once(x0)
            .chain(o.records.iter().map(|r| r.x_next.clone()))
            .collect(),
        controls: o.records.iter().map(|r| r.u.clone()).collect(),
        stage_costs: o.records.iter().map(|r| r.stage_cost).collect(),
        step_seconds: o.records.iter().map(|r| r.wall_seconds).collect(),
        failure: o.error.map(|e| e.to_string()),
    }
}

/// Runs seeds 0..K of `mode` (in parallel), each on its own plant and
/// prediction-model instances.
fn run_mode(setup: &Setup, mode: Mode, args: &Args) -> anyhow::Result<(Vec<Trajectory>, usize)> {
    run_mode_with(setup, mode, args, None)
}

/// [`run_mode`] with shots and a gradient method (see [`plan_with`]).
fn run_mode_with(
    setup: &Setup,
    mode: Mode,
    args: &Args,
    shots: Option<(u64, GradientMethod)>,
) -> anyhow::Result<(Vec<Trajectory>, usize)> {
    let plan = plan_with(setup, mode, args, shots)?;
    let horizon = plan.experiment.receding.horizon;
    let exp = &setup.exp;
    let seeds = args.seeds as usize;
    let runs = match &setup.fmu {
        Some(fmu) => run_seeds(
            &plan,
            seeds,
            |_| Ok((fmu_model(fmu, exp)?, fmu_model(fmu, exp)?)),
            &|| {},
        ),
        None => run_seeds(&plan, seeds, |_| Ok((exp.model(), exp.model())), &|| {}),
    };
    Ok((
        runs.into_iter().map(|r| trajectory(exp, r)).collect(),
        horizon,
    ))
}

/// The experiment's figure: one panel per state (those with a cost
/// weight first, their target dashed, the comfort band shaded) and one per
/// control (its bounds dotted), one line per mode in one colour throughout
/// (mean over seeds, +-1 std band with several), one legend for the figure
/// naming each mode with its J_cl, the transient of the fastest mode zoomed
/// beside the whole run ([`plot::Zoom::Fastest`]).
fn overlaid(setup: &Setup, modes: &[(&str, Vec<Trajectory>)]) -> Figure {
    let exp = &setup.exp;
    let (tracked, free): (Vec<usize>, Vec<usize>) =
        (0..exp.states.len()).partition(|&i| exp.cost.q[i] != 0.0);
    let label = |mode: &str, runs: &[Trajectory]| {
        let done: Vec<f64> = runs
            .iter()
            .filter(|r| r.failure.is_none())
            .map(|r| r.stage_costs.iter().sum())
            .collect();
        let mut s = format!("{mode}: J_cl {}", plot::mean_std_text(&done));
        let failed = runs.len() - done.len();
        if failed > 0 {
            let _ = write!(s, " ({failed} failed)");
        }
        s
    };
    let unit = |units: &[String], i: usize| units.get(i).cloned().unwrap_or_default();
    let mut panels = Vec::new();
    for &i in tracked.iter().chain(&free) {
        let curves = modes
            .iter()
            .map(|(mode, runs)| {
                let series = runs
                    .iter()
                    .map(|r| r.states.iter().map(|x| x[i]).collect())
                    .collect();
                Curve::new(label(mode, runs), series)
            })
            .collect();
        let target = (exp.cost.q[i] != 0.0).then_some(exp.cost.target[i]);
        let band = comfort_band(exp.id)
            .filter(|(idx, _, _)| idx.contains(&i))
            .map(|(_, lo, hi)| (lo, hi));
        let u = unit(&setup.units.states, i);
        let title = match target {
            Some(t) => format!("{} (target {})", exp.states[i], plot::short(t)),
            None => format!("{} (no cost weight)", exp.states[i]),
        };
        let mut p = Panel::states(title, &u, curves, &[target], band);
        p.y_label = plot::with_unit(exp.states[i], &u);
        panels.push(p);
    }
    for j in 0..exp.controls.len() {
        let curves = modes
            .iter()
            .map(|(mode, runs)| {
                let series = runs
                    .iter()
                    .map(|r| r.controls.iter().map(|u| u[j]).collect())
                    .collect();
                Curve::new(label(mode, runs), series)
            })
            .collect();
        let u = unit(&setup.units.controls, j);
        let title = format!("{} (control)", exp.controls[j]);
        let mut p = Panel::controls(title, &u, curves, &[exp.u_min[j]], &[exp.u_max[j]]);
        p.y_label = plot::with_unit(exp.controls[j], &u);
        panels.push(p);
    }
    let seeds = modes.iter().map(|(_, r)| r.len()).max().unwrap_or(0);
    let lines = if seeds > 1 {
        "lines: mean, bands: ± 1 std"
    } else {
        "one run per mode"
    };
    Figure {
        title: format!(
            "{}: the modes overlaid, {}; {lines}",
            exp.id,
            plot::seeds_text(seeds)
        ),
        dt: exp.dt,
        columns: 1,
        panels,
        panel_size: (1150, 260),
        legend: Legend::Shared,
        zoom: Zoom::Fastest,
    }
}

fn fmt_stat(s: &Stat, digits: usize) -> String {
    format!("{:.*} ± {:.*}", digits, s.mean, digits, s.std)
}

fn table(rows: &[Row], seeds: u64, within: f64) -> String {
    let mut t = String::new();
    let pct = 100.0 * within;
    let _ = writeln!(
        t,
        "| experiment | mode | J_cl | final error | first step within {pct}% | bound violations | outside comfort band (s) | wall time per step (ms) |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|---|---|");
    for r in rows {
        let within = match &r.first_within {
            None => "never".to_string(),
            Some(s) if r.within_seeds as u64 == seeds => fmt_stat(s, 1),
            Some(s) => format!("{} ({}/{seeds} seeds)", fmt_stat(s, 1), r.within_seeds),
        };
        let band = r
            .outside_band_s
            .as_ref()
            .map_or("–".to_string(), |s| fmt_stat(s, 2));
        let mut mode = r.mode.to_string();
        if let Some(n) = r.horizon {
            let _ = write!(mode, " (N = {n})");
        }
        if r.failed_seeds > 0 {
            let _ = write!(mode, " (failed: {}/{seeds} seeds)", r.failed_seeds);
        }
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            r.experiment,
            mode,
            fmt_stat(&r.j_cl, 4),
            fmt_stat(&r.final_error, 4),
            within,
            r.bound_violations,
            band,
            fmt_stat(&r.wall_ms_per_step, 3),
        );
    }
    t
}

/// The readouts and gradients of one column of the shots table.
const SHOTS_COLUMNS: [(&str, GradientMethod, bool); 3] = [
    ("exact", GradientMethod::Adjoint, false),
    ("parameter-shift", GradientMethod::ParameterShift, true),
    ("spsa", GradientMethod::Spsa, true),
];

/// One experiment of the shots table: online+scale with exact readouts,
/// then with shots and parameter-shift, then with shots and SPSA.
#[derive(Debug, Clone, Serialize)]
struct ShotsRow {
    experiment: String,
    shots: u64,
    /// SPSA directions per estimate and step h (`--spsa-directions`,
    /// `--spsa-h`).
    spsa_directions: usize,
    spsa_h: f64,
    /// In [`SHOTS_COLUMNS`] order.
    columns: Vec<Row>,
}

fn shots_table(rows: &[ShotsRow], seeds: u64) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| experiment | J_cl exact | J_cl parameter-shift | J_cl SPSA | wall time per step (ms): exact / parameter-shift / SPSA |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|");
    for r in rows {
        let cell = |c: &Row| {
            let mut s = fmt_stat(&c.j_cl, 4);
            if c.failed_seeds > 0 {
                let _ = write!(s, " (failed: {}/{seeds} seeds)", c.failed_seeds);
            }
            s
        };
        let ms: Vec<String> = r
            .columns
            .iter()
            .map(|c| format!("{:.3}", c.wall_ms_per_step.mean))
            .collect();
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} |",
            r.experiment,
            cell(&r.columns[0]),
            cell(&r.columns[1]),
            cell(&r.columns[2]),
            ms.join(" / "),
        );
    }
    t
}

/// Writes `text` to `path` with [`qimpc::report::write_atomic`].
fn write_atomic(path: &Path, text: &str) -> anyhow::Result<()> {
    qimpc::report::write_atomic(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

#[derive(Serialize)]
struct ReportJson<'a> {
    seeds: u64,
    within: f64,
    plants: String,
    modes: Vec<&'static str>,
    total_seconds: f64,
    rows: &'a [Row],
    shots_rows: &'a [ShotsRow],
}

/// Runs `report` into `--out`, else into a new `results/report/<run-id>/`
/// that `results/report/latest` then points at.
pub fn run(mut args: Args) -> anyhow::Result<ExitCode> {
    use qimpc::report::folder;
    let parent = std::path::Path::new("results").join("report");
    let (out, own) = match args.out.take() {
        Some(dir) => (dir, false),
        None => (folder::new_run_folder(&parent), true),
    };
    let code = run_into(args, &out)?;
    if own
        && out.is_dir()
        && let Some(name) = out.file_name()
        && let Err(e) = folder::point_latest(&parent, &name.to_string_lossy())
    {
        eprintln!(
            "warning: cannot point {}/latest at this report: {e}",
            parent.display()
        );
    }
    Ok(code)
}

/// Runs `report`, writing into `out`.
fn run_into(args: Args, out: &std::path::Path) -> anyhow::Result<ExitCode> {
    if let Some(dir) = &args.scenarios {
        // The scenarios keep their own seeds unless --seeds is given.
        let seeds_given = std::env::args().any(|a| a == "--seeds" || a.starts_with("--seeds="));
        let mut modes = Vec::new();
        for m in &args.modes {
            let m = match m {
                Mode::OnlineClip | Mode::OnlineScale => LoopMode::Online,
                Mode::Receding => LoopMode::Receding,
                Mode::Classical => LoopMode::Classical,
            };
            if !modes.contains(&m) {
                modes.push(m);
            }
        }
        let seeds = seeds_given.then_some(args.seeds as usize);
        return crate::scenarios::run(dir, &modes, seeds, out);
    }
    let start = Instant::now();
    if !(args.within > 0.0 && args.within < 1.0) {
        anyhow::bail!("--within must lie in (0, 1), got {}", args.within);
    }
    if !(args.spsa_h > 0.0 && args.spsa_h.is_finite()) {
        anyhow::bail!("--spsa-h must be a finite step > 0, got {}", args.spsa_h);
    }
    let ids: Vec<String> = if args.experiments.is_empty() {
        IDS.iter().map(|s| s.to_string()).collect()
    } else {
        args.experiments.clone()
    };
    let setups: Vec<Setup> = ids
        .iter()
        .map(|id| {
            let exp = Experiment::get(id).with_context(|| {
                format!(
                    "--experiments: no experiment `{id}` (known: {})",
                    IDS.join(", ")
                )
            })?;
            let toml = args.models.join(format!("{id}.toml"));
            let config = Config::load(&toml)?;
            let (fmu, info) = match args.plants {
                Plants::Euler => (None, euler_info(&exp)),
                Plants::Fmu => {
                    let path = args.models.join(format!("{id}.fmu"));
                    if !path.is_file() {
                        anyhow::bail!(
                            "{} not found: build the plant FMUs with `cargo xtask fmus` \
                             (or pass --models DIR, or --plants euler)",
                            path.display()
                        );
                    }
                    let fmu = Fmu::open(&path)
                        .with_context(|| format!("cannot open {}", path.display()))?;
                    let info = fmu_info(&fmu, &exp)?;
                    (Some(fmu), info)
                }
            };
            let units = fmu.as_ref().map_or_else(Units::default, |f| Units {
                states: crate::run::units(f.description(), exp.states),
                controls: crate::run::units(f.description(), exp.controls),
            });
            Ok(Setup {
                exp,
                config,
                info,
                fmu,
                units,
            })
        })
        .collect::<anyhow::Result<_>>()?;
    let mut modes = if args.modes.is_empty() {
        Mode::ALL.to_vec()
    } else {
        args.modes.clone()
    };
    modes.sort();
    modes.dedup();
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;

    let mut rows = Vec::new();
    let mut any_failed = false;
    for setup in &setups {
        let exp = &setup.exp;
        let mut per_mode = Vec::new();
        for &mode in &modes {
            let started = Instant::now();
            let (trajectories, horizon) = run_mode(setup, mode, &args)?;
            let mut seeds = Vec::new();
            for (seed, tr) in trajectories.iter().enumerate() {
                if let Some(f) = &tr.failure {
                    any_failed = true;
                    eprintln!("warning: {} {} seed {seed}: {f}", exp.id, mode.name());
                }
                seeds.push(figures(exp, seed as u64, tr, args.within));
            }
            eprintln!(
                "{} {}: {:.1} s",
                exp.id,
                mode.name(),
                started.elapsed().as_secs_f64()
            );
            let mut r = row(exp, mode, seeds);
            r.horizon = matches!(mode, Mode::Receding | Mode::Classical).then_some(horizon);
            rows.push(r);
            per_mode.push((mode.name(), trajectories));
        }
        let svg = plot::render(&overlaid(setup, &per_mode));
        write_atomic(&out.join(format!("{}.svg", exp.id)), &svg)?;
    }
    let mut shots_rows = Vec::new();
    for setup in (args.shots > 0).then_some(&setups).into_iter().flatten() {
        let exp = &setup.exp;
        let started = Instant::now();
        let mut columns = Vec::new();
        for (name, gradient, sampled) in SHOTS_COLUMNS {
            let m = if sampled { args.shots } else { 0 };
            let (trajectories, _) =
                run_mode_with(setup, Mode::OnlineScale, &args, Some((m, gradient)))?;
            let mut seeds = Vec::new();
            for (seed, tr) in trajectories.iter().enumerate() {
                if let Some(f) = &tr.failure {
                    any_failed = true;
                    eprintln!("warning: {} online+scale {name} seed {seed}: {f}", exp.id);
                }
                seeds.push(figures(exp, seed as u64, tr, args.within));
            }
            columns.push(row(exp, Mode::OnlineScale, seeds));
        }
        eprintln!(
            "{} online+scale, {} shots: {:.1} s",
            exp.id,
            args.shots,
            started.elapsed().as_secs_f64()
        );
        shots_rows.push(ShotsRow {
            experiment: exp.id.to_string(),
            shots: args.shots,
            spsa_directions: args.spsa_directions as usize,
            spsa_h: args.spsa_h,
            columns,
        });
    }
    let total = start.elapsed().as_secs_f64();

    let plants_text = match args.plants {
        Plants::Fmu => format!(
            "the plant FMUs {}/<id>.fmu (plant and prediction model: two instances)",
            args.models.display()
        ),
        Plants::Euler => "the closed-form explicit-Euler maps of docs/plants.md".to_string(),
    };
    let mode_names: Vec<&'static str> = modes.iter().map(|m| m.name()).collect();
    let json = ReportJson {
        seeds: args.seeds,
        within: args.within,
        plants: plants_text.clone(),
        modes: mode_names.clone(),
        total_seconds: total,
        rows: &rows,
        shots_rows: &shots_rows,
    };
    write_atomic(
        &out.join("report.json"),
        &(serde_json::to_string_pretty(&json)? + "\n"),
    )?;

    let mut md = String::new();
    let _ = writeln!(
        md,
        "# QI-MPC against classical NMPC: all five experiments\n"
    );
    let _ = writeln!(
        md,
        "Regenerate with `cargo xtask report` (this run: {total:.1} s). Modes: {}. Seeds 0..{} \
         (the seed draws the circuit's initial parameters; the classical mode is \
         deterministic). Settings of each experiment: `{}/<id>.toml` (horizon N as \
         shown{}). Plants: {plants_text}, at their default starts and parameters \
         (straight road), explicit Euler with one substep per control step.\n",
        mode_names.join(", "),
        args.seeds - 1,
        args.models.display(),
        args.horizon
            .map_or(String::new(), |h| format!(", set by --horizon {h}")),
    );
    md.push_str(&table(&rows, args.seeds, args.within));
    let _ = writeln!(
        md,
        "\nJ_cl = sum_k j(x_(k+1), u_k, u_k - u_(k-1)) with u_(-1) = 0, mean ± population \
         std over seeds. Final error = ||x_T - x*|| over the states with a cost weight. \
         First step within: the first k with ||x_k - x*|| <= {}% of ||x_0 - x*|| (mean \
         over the seeds that got there; `never` if none). Bound violations: applied \
         control entries outside [u_min, u_max], summed over seeds. Comfort band: room, \
         20..24 degC, time any room is outside it. Wall time: one whole control step \
         (the controller's work on the prediction model and the plant step), mean \
         over steps, then mean ± std over seeds; seeds run in parallel.\n",
        100.0 * args.within
    );
    let _ = writeln!(
        md,
        "The online modes run each experiment's `online.policy` (the paper's circuit) with \
         the action map named: clip(z, u_min, u_max) or the affine scale map of [-1, 1] \
         onto [u_min, u_max]; where the bounds are [-1, 1] (tracking) the two maps are \
         the same.\n"
    );
    if !shots_rows.is_empty() {
        let _ = writeln!(md, "## Shots: {} per circuit execution\n", args.shots);
        let _ = writeln!(
            md,
            "The online+scale mode of each experiment with exact expectation values \
             (adjoint gradient), then with {} shots per circuit execution and the \
             parameter-shift gradient (1 + 2 per angle executions per gradient), then with \
             {} shots and SPSA (PennyLane's `spsa_grad`: 1 + 2 D executions per gradient, \
             D = {} directions, step h = {}; `--spsa-directions`, `--spsa-h`). J_cl mean ± \
             population std over the same seeds as above.\n",
            args.shots, args.shots, args.spsa_directions, args.spsa_h,
        );
        md.push_str(&shots_table(&shots_rows, args.seeds));
        md.push('\n');
    }
    let _ = writeln!(md, "## Plots\n");
    let _ = writeln!(
        md,
        "One panel per state (those with a cost weight first) and per control, one line \
         per mode (the legend gives each mode's J_cl); the transient zoomed at the left, \
         the whole run at the right (the zoomed window shaded). Lines: mean over seeds; \
         bands: ± 1 std (with several seeds); dashed: targets; dotted: control bounds; \
         green: the comfort band.\n"
    );
    for Setup { exp, .. } in &setups {
        let _ = writeln!(md, "### {}\n\n![{}]({}.svg)\n", exp.id, exp.id, exp.id);
    }
    let _ = writeln!(md, "All figures, per seed: [`report.json`](report.json).");
    write_atomic(&out.join("README.md"), &md)?;
    println!("{}", table(&rows, args.seeds, args.within));
    if !shots_rows.is_empty() {
        println!("{}", shots_table(&shots_rows, args.seeds));
    }
    println!("wrote {} ({total:.1} s)", out.join("README.md").display());
    Ok(if any_failed {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn room_trajectory() -> (Experiment, Trajectory) {
        let exp = Experiment::get("room").unwrap();
        let tr = Trajectory {
            states: vec![
                vec![18.0, 20.0, 23.0],
                vec![19.0, 21.0, 22.5],
                vec![21.9, 22.0, 22.1],
            ],
            controls: vec![vec![10.0, 11.0, 0.0], vec![6.0, 6.0, -0.5]],
            stage_costs: vec![1.5, 0.25],
            step_seconds: vec![0.001, 0.003],
            failure: None,
        };
        (exp, tr)
    }

    #[test]
    fn online_modes_set_the_map_of_the_online_policy() {
        let exp = Experiment::get("room").unwrap();
        let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
        let setup = Setup {
            config: Config::load(&models.join("room.toml")).unwrap(),
            info: euler_info(&exp),
            fmu: None,
            units: Units::default(),
            exp,
        };
        let args = Args {
            out: None,
            seeds: 1,
            experiments: vec![],
            modes: vec![],
            horizon: None,
            plants: Plants::Euler,
            models,
            within: 0.05,
            shots: 1000,
            spsa_directions: 10,
            spsa_h: 0.15,
            scenarios: None,
        };
        let map = |mode| plan_with(&setup, mode, &args, None).unwrap().vqc.action_map;
        // the shots table sets shots and gradient on the online policy
        let p = plan_with(
            &setup,
            Mode::OnlineScale,
            &args,
            Some((1000, GradientMethod::Spsa)),
        )
        .unwrap();
        assert_eq!(
            (p.vqc.shots, p.vqc.gradient),
            (1000, Some(GradientMethod::Spsa))
        );
        assert_eq!((p.vqc.spsa.directions, p.vqc.spsa.h), (10, 0.15));
        assert_eq!(p.vqc.action_map, ActionMap::Scale);
        assert_eq!(p.vqc.layers, 2, "the online policy, not the receding one");
        assert_eq!(map(Mode::OnlineClip), ActionMap::Clip);
        assert_eq!(map(Mode::OnlineScale), ActionMap::Scale);
    }

    #[test]
    fn seed_figures_follow_their_definitions() {
        let (exp, tr) = room_trajectory();
        let f = figures(&exp, 3, &tr, 0.05);
        assert_eq!(f.seed, 3);
        assert!((f.j_cl - 1.75).abs() < 1e-12);
        // ||x_0 - x*|| = sqrt(16 + 4 + 1); x_2 is within 5% of it, x_1 is not.
        assert_eq!(f.first_within, Some(2));
        assert!((f.final_error - (0.01f64 + 0.0 + 0.01).sqrt()).abs() < 1e-12);
        // 11 W > 10 W and -0.5 W < 0 W.
        assert_eq!(f.bound_violations, 2);
        // x_1 has T1 = 19 < 20: one step of 0.1 s outside the band.
        assert!((f.outside_band_s.unwrap() - 0.1).abs() < 1e-12);
        assert!((f.wall_ms_per_step - 2.0).abs() < 1e-9);
    }

    #[test]
    fn rows_aggregate_over_seeds_and_count_failures() {
        let (exp, tr) = room_trajectory();
        let mut failed = tr.clone();
        failed.failure = Some("QP failed".into());
        failed.stage_costs = vec![3.5, 0.25];
        let seeds = vec![figures(&exp, 0, &tr, 0.05), figures(&exp, 1, &failed, 0.05)];
        let r = row(&exp, Mode::Classical, seeds);
        assert!((r.j_cl.mean - 2.75).abs() < 1e-12 && (r.j_cl.std - 1.0).abs() < 1e-12);
        assert_eq!(r.failed_seeds, 1);
        assert_eq!(r.bound_violations, 4);
        let t = table(&[r], 2, 0.05);
        assert!(t.contains("classical (failed: 1/2 seeds)"), "{t}");
        assert!(t.contains("2.7500 ± 1.0000"), "{t}");
    }

    #[test]
    fn the_figure_overlays_the_modes_per_state_and_control_with_one_legend() {
        let (exp, tr) = room_trajectory();
        let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
        let setup = Setup {
            config: Config::load(&models.join("room.toml")).unwrap(),
            info: euler_info(&exp),
            fmu: None,
            units: Units {
                states: vec!["degC".into(); 3],
                controls: vec!["W".into(); 3],
            },
            exp,
        };
        let mut other = tr.clone();
        other.stage_costs = vec![2.0, 1.0];
        let modes = [("receding", vec![tr]), ("classical", vec![other])];
        let fig = overlaid(&setup, &modes);
        // One panel per state, then per control; one curve per mode.
        assert_eq!(fig.panels.len(), 6);
        assert!(fig.panels.iter().all(|p| p.curves.len() == 2));
        assert_eq!(fig.panels[0].title, "T1 (target 22)");
        assert_eq!(fig.panels[0].y_label, "T1 (degC)");
        assert_eq!(fig.panels[3].y_label, "P1 (W)");
        let svg = plot::render(&fig);
        // The modes once each, in the one legend, with their J_cl.
        let text = |t: &str| format!(">\n{t}\n</text>");
        for label in ["receding: J_cl 1.750", "classical: J_cl 3.000"] {
            assert_eq!(svg.matches(&text(label)).count(), 1, "{label}");
        }
        assert!(svg.contains("the modes overlaid, 1 seed"), "{svg}");
        assert!(!svg.contains("<polygon"), "a std band with one seed");
        for label in ["target", "bounds", "comfort band"] {
            assert!(svg.contains(&text(label)), "{label}");
        }
    }
}
