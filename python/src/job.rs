//! `qimpc.run`: the main job ([`qimpc::run`], as `qimpc-cosim --fmu ...`)
//! with every flag as a keyword. The run goes on a thread of its own with
//! the GIL released; the calling thread polls for Ctrl-C (and reports
//! progress) until it ends ([`crate::interrupt`]).

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

use clap::ValueEnum;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use qimpc::experiment::Mode;
use qimpc::problem::Forecast;
use qimpc::run::settings::Switch;
use qimpc::run::{self, Executed, MapArg, Observer, OptimizerArg, Settings, Started};

use crate::policy::Policy;
use crate::value_error;

/// A flag value named by the keyword `what` (`mode="online"`).
fn choice<T: ValueEnum>(what: &str, value: Option<&str>) -> PyResult<Option<T>> {
    let Some(v) = value else { return Ok(None) };
    T::from_str(v, true).map(Some).map_err(|_| {
        let names: Vec<String> = T::value_variants()
            .iter()
            .filter_map(|x| x.to_possible_value().map(|p| p.get_name().to_string()))
            .collect();
        pyo3::exceptions::PyValueError::new_err(format!(
            "{what}: `{v}` is not one of {}",
            names.join(", ")
        ))
    })
}

/// A count given to the keyword `what`: refused when negative.
fn count<T: TryFrom<i64>>(what: &str, value: Option<i64>) -> PyResult<Option<T>> {
    value
        .map(|v| {
            T::try_from(v).map_err(|_| {
                pyo3::exceptions::PyValueError::new_err(format!(
                    "{what}: {v} is not a count (a whole number >= 0)"
                ))
            })
        })
        .transpose()
}

/// `{name: value}` as the flag's `name=value` items.
fn pairs(what: &str, d: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<String>> {
    let Some(d) = d else { return Ok(Vec::new()) };
    let mut out = Vec::new();
    for (k, v) in d.iter() {
        let k: String = k.extract()?;
        let v = if v.is_instance_of::<pyo3::types::PyBool>() {
            v.extract::<bool>()?.to_string()
        } else if let Ok(x) = v.extract::<f64>() {
            format!("{x:?}")
        } else if let Ok(s) = v.extract::<String>() {
            s
        } else {
            return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "{what}[{k:?}]: expected a number, a bool or a string"
            )));
        };
        out.push(format!("{k}={v}"));
    }
    Ok(out)
}

/// `{name: (min, max)}` as the flag's `name=min:max` items.
fn bands(what: &str, d: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<String>> {
    let Some(d) = d else { return Ok(Vec::new()) };
    let mut out = Vec::new();
    for (k, v) in d.iter() {
        let k: String = k.extract()?;
        let (lo, hi): (f64, f64) = v.extract().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!("{what}[{k:?}]: expected (min, max)"))
        })?;
        out.push(format!("{k}={lo:?}:{hi:?}"));
    }
    Ok(out)
}

/// `{name: (min, max)}` with either end None as `name=min:max` items
/// (`T1=20:`).
fn half_bands(what: &str, d: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<String>> {
    let Some(d) = d else { return Ok(Vec::new()) };
    let mut out = Vec::new();
    for (k, v) in d.iter() {
        let k: String = k.extract()?;
        let (lo, hi): (Option<f64>, Option<f64>) = v.extract().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!(
                "{what}[{k:?}]: expected (min, max), either of them None"
            ))
        })?;
        let end = |x: Option<f64>| x.map(|x| format!("{x:?}")).unwrap_or_default();
        out.push(format!("{k}={}:{}", end(lo), end(hi)));
    }
    Ok(out)
}

/// Counts the steps for the progress callback.
struct Counter {
    done: AtomicU64,
    total: AtomicU64,
}

impl Observer for Counter {
    fn started(&self, run: &Started<'_>) {
        self.total.store(
            (run.seeds as u64).saturating_mul(run.steps as u64),
            Ordering::Relaxed,
        );
    }
    fn step(&self) {
        self.done.fetch_add(1, Ordering::Relaxed);
    }
}

/// The settings from the keywords (the same as the CLI's flags).
#[allow(clippy::too_many_arguments)]
#[pyfunction]
#[pyo3(signature = (fmu, *, config=None, model=None, mode=None, horizon=None, iterations=None,
    warmup=None, layers=None, qubits=None, map=None, shots=None, epsilon=None, delta=None,
    seeds=None, optimizer=None, lr=None, steps=None, step_size=None, episodes=None,
    init_policy=None, evaluate=false, out=None, controls=None, states=None, target=None,
    bounds=None, weights=None, rate_weights=None, comfort=None, param=None, model_param=None,
    reference=None, disturbance=None, forecast=None, constraint=None, estimation=None,
    allow_large=false, quiet=false))]
fn settings(
    fmu: PathBuf,
    config: Option<PathBuf>,
    model: Option<PathBuf>,
    mode: Option<&str>,
    horizon: Option<i64>,
    iterations: Option<i64>,
    warmup: Option<i64>,
    layers: Option<i64>,
    qubits: Option<i64>,
    map: Option<&str>,
    shots: Option<i64>,
    epsilon: Option<f64>,
    delta: Option<f64>,
    seeds: Option<i64>,
    optimizer: Option<&str>,
    lr: Option<f64>,
    steps: Option<i64>,
    step_size: Option<f64>,
    episodes: Option<i64>,
    init_policy: Option<PathBuf>,
    evaluate: bool,
    out: Option<PathBuf>,
    controls: Option<Vec<String>>,
    states: Option<Vec<String>>,
    target: Option<&Bound<'_, PyDict>>,
    bounds: Option<&Bound<'_, PyDict>>,
    weights: Option<&Bound<'_, PyDict>>,
    rate_weights: Option<&Bound<'_, PyDict>>,
    comfort: Option<&Bound<'_, PyDict>>,
    param: Option<&Bound<'_, PyDict>>,
    model_param: Option<&Bound<'_, PyDict>>,
    reference: Option<PathBuf>,
    disturbance: Option<PathBuf>,
    forecast: Option<&str>,
    constraint: Option<&Bound<'_, PyDict>>,
    estimation: Option<bool>,
    allow_large: bool,
    quiet: bool,
) -> PyResult<SettingsBox> {
    if shots.is_some() && (epsilon.is_some() || delta.is_some()) {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "shots: give shots or epsilon and delta, not both",
        ));
    }
    if epsilon.is_some() != delta.is_some() {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "epsilon and delta go together: give both",
        ));
    }
    let mode = if evaluate && mode.is_none() {
        Some(Mode::Online)
    } else {
        choice::<Mode>("mode", mode)?
    };
    Ok(SettingsBox(Settings {
        fmu: Some(fmu),
        config,
        model,
        mode,
        horizon: count("horizon", horizon)?,
        iterations: count("iterations", iterations)?,
        warmup: count("warmup", warmup)?,
        layers: count("layers", layers)?,
        qubits: count("qubits", qubits)?,
        map: choice::<MapArg>("map", map)?,
        shots: count("shots", shots)?,
        epsilon,
        delta,
        seeds: count("seeds", seeds)?,
        optimizer: choice::<OptimizerArg>("optimizer", optimizer)?,
        lr,
        steps: count("steps", steps)?,
        step_size,
        episodes: count("episodes", episodes)?,
        init_policy,
        evaluate,
        out,
        controls: controls.unwrap_or_default(),
        states: states.unwrap_or_default(),
        target: pairs("target", target)?,
        bounds: bands("bounds", bounds)?,
        weights: pairs("weights", weights)?,
        rate_weights: pairs("rate_weights", rate_weights)?,
        comfort: bands("comfort", comfort)?,
        param: pairs("param", param)?,
        model_param: pairs("model_param", model_param)?,
        reference,
        disturbance,
        forecast: choice::<Forecast>("forecast", forecast)?,
        constraint: half_bands("constraint", constraint)?,
        estimation: estimation.map(|on| if on { Switch::On } else { Switch::Off }),
        allow_large,
        quiet,
        ..Settings::default()
    }))
}

/// The resolved settings of one run (opaque to Python).
#[pyclass(module = "qimpc")]
pub struct SettingsBox(pub(crate) Settings);

/// Registers the functions of this module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(settings, m)?)?;
    m.add_function(wrap_pyfunction!(run_settings, m)?)?;
    m.add_function(wrap_pyfunction!(resolved_config, m)?)?;
    m.add_class::<SettingsBox>()?;
    Ok(())
}

/// The fully resolved configuration (`--print-config`): its TOML text, or
/// with `json=True` the same table as JSON text (for a dict).
#[pyfunction]
#[pyo3(signature = (settings, json=false))]
fn resolved_config(py: Python<'_>, settings: &SettingsBox, json: bool) -> PyResult<String> {
    let s = &settings.0;
    let text = py
        .detach(|| run::resolved_config(s))
        .map_err(|e| value_error(&e))?;
    if !json {
        return Ok(text);
    }
    let table: serde_json::Value = toml::from_str(&text).map_err(|e| value_error(&e))?;
    serde_json::to_string(&table).map_err(|e| value_error(&e))
}

/// Runs the job; `progress(done, total)` is called from this thread while
/// it runs. Returns a dict: `summary` (the JSON text of summary.json),
/// `columns` (name, array) of trajectory.csv, `policies` {seed: Policy},
/// `best`, `out_dir`, `errors`, `write_error`, `interrupted`.
#[pyfunction]
#[pyo3(signature = (settings, progress=None))]
fn run_settings<'py>(
    py: Python<'py>,
    settings: &SettingsBox,
    mut progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let s = &settings.0;
    crate::logger::set_quiet(s.quiet);
    let prepared = py.detach(|| run::prepare(s)).map_err(|e| value_error(&e))?;
    let counter = Counter {
        done: AtomicU64::new(0),
        total: AtomicU64::new(0),
    };
    let mut last = u64::MAX;
    let ran = crate::interrupt::interruptible(
        py,
        |stop| run::execute(prepared, &counter, stop),
        |finished| {
            // A callback that raised is not called again.
            let Some(cb) = progress.take() else {
                return Ok(());
            };
            let d = counter.done.load(Ordering::Relaxed);
            if d != last || (finished && last == u64::MAX) {
                last = d;
                cb.call1((d, counter.total.load(Ordering::Relaxed)))?;
            }
            progress = Some(cb);
            Ok(())
        },
    )?;
    // Ctrl-C: every seed stopped after its current step and the results so
    // far were published; then the error is raised.
    let done = ran.result.map_err(|e| value_error(&e))?;
    if let Some(e) = ran.raised {
        return Err(e);
    }
    executed(py, done)
}

/// The results of a run as a dict for the Python side.
fn executed<'py>(py: Python<'py>, done: Executed) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("figure", figure(py, &done)?)?;
    let summary = serde_json::to_string(&done.summary).map_err(|e| value_error(&e))?;
    out.set_item("summary", summary)?;
    // trajectory.csv's columns: row k holds x_k, u_k, the stage cost and
    // the loss; the last row of a seed holds x_T (NaN elsewhere).
    let meta = &done.meta;
    let rows: usize = done.runs.iter().map(|r| r.outcome.records.len() + 1).sum();
    let (mut seed, mut step, mut time) = (
        Vec::with_capacity(rows),
        Vec::with_capacity(rows),
        Vec::with_capacity(rows),
    );
    let mut xs = vec![Vec::with_capacity(rows); meta.states.len()];
    let mut us = vec![Vec::with_capacity(rows); meta.controls.len()];
    let (mut cost, mut loss) = (Vec::with_capacity(rows), Vec::with_capacity(rows));
    for r in &done.runs {
        let o = &r.outcome;
        for rec in &o.records {
            seed.push(r.seed as i64);
            step.push(rec.step as i64);
            time.push(rec.time);
            for (col, v) in xs.iter_mut().zip(&rec.x) {
                col.push(*v);
            }
            for (col, v) in us.iter_mut().zip(&rec.u) {
                col.push(*v);
            }
            cost.push(rec.stage_cost);
            loss.push(rec.training_loss);
        }
        let (k, t) = o
            .records
            .last()
            .map_or((0, 0.0), |rec| (rec.step + 1, rec.time + meta.dt));
        seed.push(r.seed as i64);
        step.push(k as i64);
        time.push(t);
        let last = o.final_state();
        for (i, col) in xs.iter_mut().enumerate() {
            col.push(last.get(i).copied().unwrap_or(f64::NAN));
        }
        for col in us.iter_mut() {
            col.push(f64::NAN);
        }
        cost.push(f64::NAN);
        loss.push(f64::NAN);
    }
    let columns = PyList::empty(py);
    columns.append(("seed", PyArray1::from_vec(py, seed)))?;
    columns.append(("step", PyArray1::from_vec(py, step)))?;
    columns.append(("time", PyArray1::from_vec(py, time)))?;
    for (name, col) in meta.states.iter().zip(xs) {
        columns.append((name, PyArray1::from_vec(py, col)))?;
    }
    for (name, col) in meta.controls.iter().zip(us) {
        columns.append((name, PyArray1::from_vec(py, col)))?;
    }
    columns.append(("stage_cost", PyArray1::from_vec(py, cost)))?;
    columns.append(("training_loss", PyArray1::from_vec(py, loss)))?;
    out.set_item("columns", columns)?;
    let policies = PyDict::new(py);
    for (seed, file) in done.policies {
        let path = done.out_dir.as_ref().map(|d| {
            if done.best == Some(seed) {
                d.join("policy.json")
            } else {
                d.join("seeds").join(seed.to_string()).join("policy.json")
            }
        });
        policies.set_item(seed, Py::new(py, Policy { file, path })?)?;
    }
    out.set_item("policies", policies)?;
    out.set_item("best", done.best)?;
    out.set_item("out_dir", done.out_dir)?;
    out.set_item("target", done.target)?;
    out.set_item("errors", done.errors)?;
    out.set_item("write_error", done.write_error)?;
    out.set_item("interrupted", done.interrupted)?;
    Ok(out)
}

/// What the figures draw beside the trajectories, as the SVGs do: the
/// units, each weighted state's target at steps 0..=T (the reference where
/// one is given), the comfort bands and the control bounds.
fn figure<'py>(py: Python<'py>, done: &Executed) -> PyResult<Bound<'py, PyDict>> {
    let meta = &done.meta;
    let d = PyDict::new(py);
    let md =
        done.summary.provenance.as_ref().and_then(|p| {
            fmu::desc::ModelDescription::read(std::path::Path::new(&p.plant.path)).ok()
        });
    let units = PyDict::new(py);
    if let Some(md) = &md {
        let names: Vec<&String> = meta.states.iter().chain(&meta.controls).collect();
        for (name, unit) in names.iter().zip(qimpc::run::plant::units(md, &names)) {
            units.set_item(name, unit)?;
        }
    }
    d.set_item("units", units)?;
    let steps = done
        .runs
        .iter()
        .map(|r| r.outcome.records.len())
        .max()
        .unwrap_or(0);
    let targets = PyDict::new(py);
    let along: Vec<Vec<f64>> = (0..=steps).map(|k| meta.target_at(k)).collect();
    for (i, name) in meta.states.iter().enumerate() {
        if meta.cost.q.get(i).is_some_and(|q| *q != 0.0) {
            let series: Vec<f64> = along.iter().map(|t| t[i]).collect();
            targets.set_item(name, PyArray1::from_vec(py, series))?;
        }
    }
    d.set_item("targets", targets)?;
    let comfort = PyDict::new(py);
    for (i, band) in &meta.comfort {
        comfort.set_item(&meta.states[*i], (band.min, band.max))?;
    }
    d.set_item("comfort", comfort)?;
    let bounds = PyDict::new(py);
    for (j, name) in meta.controls.iter().enumerate() {
        bounds.set_item(name, (meta.u_min[j], meta.u_max[j]))?;
    }
    d.set_item("bounds", bounds)?;
    Ok(d)
}
