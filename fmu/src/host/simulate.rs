//! An fmpy-compatible co-simulation run: `fmpy.simulate_fmu` for FMI 2.0
//! Co-Simulation, step for step.
//!
//! The communication points, the input interpolation and the recorded
//! columns follow fmpy 0.3 (`simulation.py`, `simulateCS`, `Input`,
//! `Recorder`), so that the same FMU with the same input table gives the
//! same numbers:
//! - points t_k = start + k * interval (not accumulated), the last one
//!   clipped to the stop time when the FMU can vary its step, shortened to
//!   input events (repeated time stamps, changes of discrete inputs);
//! - continuous Real inputs interpolated linearly as
//!   `w0 * v0 + w1 * v1` with `w0 = (t1 - t) / (t1 - t0)`, `w1 = 1 - w0`;
//!   discrete ones (and tunable parameters in the table) held;
//! - `fmi2Discard` with `fmi2Terminated`: record at the last successful
//!   time and stop; without it, the step is repeated;
//! - columns: time, then the Real, Integer (and Enumeration), Boolean
//!   variables, each group in description order.

use std::sync::Arc;

use crate::desc::{Causality, ModelDescription, Value, VarType, Variability};

use super::{
    CoSimulation, Error, Fmu, InstanceOptions, Interface, MeDriver, Refs, Solver, SolverOptions,
    StepOutcome,
};

/// A table of input signals: `time` and one column per variable.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InputTable {
    /// The variable names of the columns.
    pub names: Vec<String>,
    /// The time stamps, non-decreasing (a repeated stamp is an event).
    pub time: Vec<f64>,
    /// `columns[j][i]`: variable j at `time[i]`.
    pub columns: Vec<Vec<f64>>,
}

/// What to simulate; `None` fields default as in fmpy.
#[derive(Debug, Clone, Default)]
pub struct SimulateOptions {
    /// Default: `DefaultExperiment` startTime, else 0.
    pub start_time: Option<f64>,
    /// Default: `DefaultExperiment` stopTime, else start + 1.
    pub stop_time: Option<f64>,
    /// The communication step / output interval. Default: `DefaultExperiment`
    /// stepSize (doubled until at most 1000 steps), else fmpy's
    /// `auto_interval`.
    pub output_interval: Option<f64>,
    /// Default: `DefaultExperiment` tolerance.
    pub relative_tolerance: Option<f64>,
    /// Start values and parameters as `(name, text)`, parsed for each
    /// variable's type and set before initialization.
    pub start_values: Vec<(String, String)>,
    /// Input signals.
    pub input: Option<InputTable>,
    /// The variables to record (default: all outputs).
    pub output_variables: Option<Vec<String>>,
    /// `loggingOn` of `fmi2Instantiate`.
    pub logging_on: bool,
    /// The most rows to record; a run estimated to record more is refused
    /// before it starts ([`Error::TooManyRows`]). Default:
    /// [`crate::limits::DEFAULT_MAX_ROWS`].
    pub max_rows: Option<u64>,
    /// Co-Simulation or Model Exchange (default: CS where the FMU offers it).
    pub interface: Option<Interface>,
    /// The integrator for Model Exchange (its tolerance is
    /// `relative_tolerance`, default 1e-5 as fmpy's).
    pub solver: Solver,
    /// FMI 3.0 Co-Simulation: let the FMU return early from `fmi3DoStep`
    /// where it declares it may (a row at the time it stopped). Default
    /// false, as fmpy's `simulate_fmu`.
    pub early_return: bool,
}

/// The recorded trajectories.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationResult {
    /// The column names after `time`.
    pub names: Vec<String>,
    /// The rows: time, then one value per name.
    pub rows: Vec<(f64, Vec<Value>)>,
    /// Non-fatal remarks (missing inputs, the FMU terminating early).
    pub warnings: Vec<String>,
}

use super::me_driver::isclose;

/// fmpy's `auto_interval`: a round interval dividing t into 500..1000 steps.
fn auto_interval(t: f64) -> f64 {
    let mut h = 10f64.powf(t.log10().round_ties_even() - 3.0);
    let n = t / h;
    if n >= 2500.0 {
        h *= 5.0;
    } else if n >= 2000.0 {
        h *= 4.0;
    } else if n >= 1000.0 {
        h *= 2.0;
    } else if n <= 200.0 {
        h /= 5.0;
    } else if n <= 250.0 {
        h /= 4.0;
    } else if n <= 500.0 {
        h /= 2.0;
    }
    h
}

/// One group of inputs set together.
struct InputGroup {
    ty: VarType,
    vrs: Vec<u32>,
    /// Column indices into the table.
    cols: Vec<usize>,
}

pub(super) struct Inputs {
    table: InputTable,
    events: Vec<f64>,
    continuous: Option<InputGroup>,
    discrete: Vec<InputGroup>,
}

impl Inputs {
    fn new(
        table: InputTable,
        md: &ModelDescription,
        warnings: &mut Vec<String>,
    ) -> Result<Self, Error> {
        let bad = |m: String| Error::BadValue {
            name: "input table".into(),
            message: m,
        };
        if table.columns.len() != table.names.len() {
            return Err(bad("column count differs from the header".into()));
        }
        if let Some(c) = table
            .columns
            .iter()
            .position(|c| c.len() != table.time.len())
        {
            return Err(bad(format!(
                "column \"{}\" has a different length",
                table.names[c]
            )));
        }
        if let Some(i) = table
            .time
            .windows(2)
            .position(|w| w[1] < w[0] || w[1].is_nan() || w[0].is_nan())
        {
            return Err(bad(format!(
                "time is not non-decreasing at row {} ({} after {})",
                i + 2,
                table.time[i + 1],
                table.time[i]
            )));
        }
        for name in &table.names {
            let v = md
                .variable(name)
                .ok_or_else(|| Error::UnknownVariable(name.clone()))?;
            if !v.dimensions.is_empty() {
                return Err(bad(format!(
                    "\"{name}\" is an FMI 3.0 array of {} values; an input table sets scalars",
                    v.size()
                )));
            }
            if v.causality != Causality::Input && v.variability != Variability::Tunable {
                return Err(Error::NotSettable {
                    name: name.clone(),
                    reason: format!(
                        "an input table can set inputs and tunable parameters, not a {} {}",
                        v.variability, v.causality
                    ),
                });
            }
            if v.ty == VarType::String {
                return Err(bad(format!(
                    "\"{name}\" is a String; the table holds numbers"
                )));
            }
        }
        // Names to columns (read_csv refuses a name given twice; a table
        // built in code keeps its first).
        let mut column_of = std::collections::HashMap::with_capacity(table.names.len());
        for (j, n) in table.names.iter().enumerate() {
            column_of.entry(n.as_str()).or_insert(j);
        }
        let mut continuous = InputGroup {
            ty: VarType::Real,
            vrs: vec![],
            cols: vec![],
        };
        let mut discrete: Vec<InputGroup> = vec![];
        let mut discrete_cols = vec![];
        for v in &md.variables {
            if v.causality != Causality::Input && v.variability != Variability::Tunable {
                continue;
            }
            let Some(&col) = column_of.get(v.name.as_str()) else {
                if v.causality == Causality::Input {
                    warnings.push(format!("missing input for variable \"{}\"", v.name));
                }
                continue;
            };
            let is_continuous = v.ty == VarType::Real
                && !matches!(v.variability, Variability::Discrete | Variability::Tunable);
            if is_continuous {
                continuous.vrs.push(v.value_reference);
                continuous.cols.push(col);
            } else {
                let ty = if v.ty == VarType::Enumeration {
                    VarType::Integer
                } else {
                    v.ty
                };
                discrete_cols.push(col);
                match discrete.iter_mut().find(|g| g.ty == ty) {
                    Some(g) => {
                        g.vrs.push(v.value_reference);
                        g.cols.push(col);
                    }
                    None => discrete.push(InputGroup {
                        ty,
                        vrs: vec![v.value_reference],
                        cols: vec![col],
                    }),
                }
            }
        }
        // Events: repeated time stamps, and changes of discrete signals.
        let t = &table.time;
        let mut events = vec![f64::INFINITY];
        if t.len() >= 2 {
            for i in 0..t.len() - 1 {
                if t[i + 1] == t[i] {
                    events.push(t[i]);
                }
            }
            for &c in &discrete_cols {
                let y = &table.columns[c];
                for i in 0..y.len() - 1 {
                    if y[i + 1] != y[i] {
                        events.push(t[i + 1]);
                    }
                }
            }
        }
        events.sort_by(f64::total_cmp);
        events.dedup();
        Ok(Self {
            table,
            events,
            continuous: (!continuous.vrs.is_empty()).then_some(continuous),
            discrete,
        })
    }

    pub(super) fn next_event(&self, time: f64) -> f64 {
        self.events
            .iter()
            .copied()
            .find(|&e| e > time && !isclose(e, time))
            .unwrap_or(f64::INFINITY)
    }

    /// fmpy's `Input.interpolate` for one column.
    fn value(&self, col: usize, time: f64, discrete: bool, after_event: bool) -> f64 {
        let t = &self.table.time;
        let y = &self.table.columns[col];
        if t.len() < 2 {
            return y[0];
        }
        let i0 = t.partition_point(|&ti| ti < time);
        if i0 == 0 {
            return y[0];
        }
        if i0 == t.len() {
            return y[t.len() - 1];
        }
        if discrete {
            let mut i = i0 - 1;
            if after_event {
                while i + 1 < t.len() && (t[i + 1] < time || isclose(time, t[i + 1])) {
                    i += 1;
                }
            }
            return y[i];
        }
        if isclose(time, t[i0]) && i0 < t.len() - 1 && isclose(t[i0], t[i0 + 1]) {
            let mut i = i0;
            if after_event {
                while i < t.len() - 1 && isclose(t[i], t[i + 1]) {
                    i += 1;
                }
            }
            return y[i];
        }
        let (i0, i1) = (i0 - 1, i0);
        let w0 = (t[i1] - time) / (t[i1] - t[i0]);
        let w1 = 1.0 - w0;
        w0 * y[i0] + w1 * y[i1]
    }

    /// Sets the continuous inputs only (fmpy's `apply(discrete=False)`).
    pub(super) fn apply_continuous(
        &self,
        inst: &mut dyn CoSimulation,
        time: f64,
    ) -> Result<(), Error> {
        if self.table.time.is_empty() {
            return Ok(());
        }
        if let Some(g) = &self.continuous {
            let values: Vec<f64> = g
                .cols
                .iter()
                .map(|&c| self.value(c, time, false, false))
                .collect();
            inst.set_real_vrs(&g.vrs, &values)?;
        }
        Ok(())
    }

    pub(super) fn apply(
        &self,
        inst: &mut dyn CoSimulation,
        time: f64,
        after_event: bool,
    ) -> Result<(), Error> {
        if self.table.time.is_empty() {
            return Ok(());
        }
        if let Some(g) = &self.continuous {
            let values: Vec<f64> = g
                .cols
                .iter()
                .map(|&c| self.value(c, time, false, after_event))
                .collect();
            inst.set_real_vrs(&g.vrs, &values)?;
        }
        for g in &self.discrete {
            let values: Vec<f64> = g
                .cols
                .iter()
                .map(|&c| self.value(c, time, true, after_event))
                .collect();
            match g.ty {
                VarType::Real => inst.set_real_vrs(&g.vrs, &values)?,
                VarType::Boolean => {
                    let v: Vec<i32> = values.iter().map(|&x| x as i32).collect();
                    inst.set_boolean_vrs(&g.vrs, &v)?
                }
                _ => {
                    let v: Vec<i32> = values.iter().map(|&x| x as i32).collect();
                    inst.set_integer_vrs(&g.vrs, &v)?
                }
            }
        }
        Ok(())
    }
}

/// Simulates `fmu` as `fmpy.simulate_fmu` does: Co-Simulation where the
/// FMU offers it (or [`SimulateOptions::interface`] asks), else Model
/// Exchange with [`SimulateOptions::solver`].
pub fn simulate(fmu: &Arc<Fmu>, options: &SimulateOptions) -> Result<SimulationResult, Error> {
    let md = fmu.description();
    let inst_options = InstanceOptions {
        logging_on: options.logging_on,
        visible: false,
        early_return: options.early_return,
    };
    match Interface::choose(md, options.interface)? {
        Interface::CoSimulation if fmu.is_fmi3() => {
            let mut inst = fmu.instantiate3(
                &md.co_simulation.model_identifier,
                &super::fmi3::Instance3Options {
                    logging_on: options.logging_on,
                    visible: false,
                    early_return_allowed: options.early_return
                        && md.co_simulation.might_return_early_from_do_step,
                },
            )?;
            simulate_cs(&mut inst, options)
        }
        Interface::CoSimulation => {
            let mut inst =
                fmu.instantiate_with(&md.co_simulation.model_identifier, &inst_options)?;
            simulate_cs(&mut inst, options)
        }
        Interface::ModelExchange if fmu.is_fmi3() => {
            let me = super::fmi3::MeInstance3::new(fmu.instantiate3_me(
                &md.co_simulation.model_identifier,
                &super::fmi3::Instance3Options {
                    logging_on: options.logging_on,
                    ..Default::default()
                },
            )?)?;
            let tolerance = options
                .relative_tolerance
                .or(md.default_experiment.as_ref().and_then(|d| d.tolerance));
            let mut driver = MeDriver::new(
                me,
                SolverOptions {
                    solver: options.solver,
                    relative_tolerance: tolerance,
                    fixed_step: None,
                },
            )?;
            super::simulate_me::simulate_me(&mut driver, options)
        }
        Interface::ModelExchange => {
            let me = fmu.instantiate_me(&md.co_simulation.model_identifier, &inst_options)?;
            let tolerance = options
                .relative_tolerance
                .or(md.default_experiment.as_ref().and_then(|d| d.tolerance));
            let mut driver = MeDriver::new(
                me,
                SolverOptions {
                    solver: options.solver,
                    relative_tolerance: tolerance,
                    fixed_step: None,
                },
            )?;
            super::simulate_me::simulate_me(&mut driver, options)
        }
    }
}

/// The run's times, inputs and recorded variables, from the options and the
/// description.
pub(super) struct Plan {
    pub start: f64,
    pub stop: f64,
    pub interval: f64,
    pub tolerance: Option<f64>,
    pub inputs: Option<Inputs>,
    pub warnings: Vec<String>,
    pub recorder: Recorder,
}

/// The recorded columns and rows.
pub(super) struct Recorder {
    reals: Refs<f64>,
    ints: Refs<i32>,
    bools: Refs<bool>,
    names: Vec<String>,
    rows: Vec<(f64, Vec<Value>)>,
    limit: u64,
    /// The most values (rows x columns, the time included).
    value_limit: u64,
    /// The FMU's modelName, for the value limit's error.
    model: String,
    interval: f64,
    start: f64,
    stop: f64,
}

impl Recorder {
    /// Records one row at `time`.
    pub fn sample(&mut self, inst: &mut dyn CoSimulation, time: f64) -> Result<(), Error> {
        let mut rbuf = vec![0.0; self.reals.len()];
        let mut ibuf = vec![0; self.ints.len()];
        let mut bbuf = vec![false; self.bools.len()];
        inst.get_real(&self.reals, &mut rbuf)?;
        inst.get_integer(&self.ints, &mut ibuf)?;
        inst.get_boolean(&self.bools, &mut bbuf)?;
        let mut row = Vec::with_capacity(rbuf.len() + ibuf.len() + bbuf.len());
        row.extend(rbuf.iter().map(|&x| Value::Real(x)));
        row.extend(ibuf.iter().map(|&x| Value::Integer(x)));
        row.extend(bbuf.iter().map(|&x| Value::Boolean(x)));
        if (self.rows.len() as u64 + 1).saturating_mul(row.len() as u64 + 1) > self.value_limit {
            return Err(Error::TooManyValues {
                model: self.model.clone(),
                columns: row.len() + 1,
                rows: self.rows.len() as f64 + 1.0,
                limit: self.value_limit,
            });
        }
        if self.rows.len() as u64 >= self.limit {
            // Input events, repeated steps and events can add rows beyond
            // the estimate.
            return Err(Error::TooManyRows {
                interval: self.interval,
                start: self.start,
                stop: self.stop,
                estimate: self.rows.len() as f64 + 1.0,
                limit: self.limit,
            });
        }
        self.rows.push((time, row));
        Ok(())
    }

    /// The result with these rows.
    pub fn finish(self, warnings: Vec<String>) -> SimulationResult {
        SimulationResult {
            names: self.names,
            rows: self.rows,
            warnings,
        }
    }
}

impl Plan {
    /// Checks the options; `me` selects fmpy's Model Exchange default
    /// output interval (from the step size 10^(round(log10(span)) - 3), not
    /// the `DefaultExperiment` stepSize).
    pub fn new(
        inst: &dyn CoSimulation,
        options: &SimulateOptions,
        me: bool,
    ) -> Result<Self, Error> {
        let md = inst.description();
        let de = md.default_experiment.clone().unwrap_or_default();
        let bad = |name: &str, message: String| Error::BadValue {
            name: name.into(),
            message,
        };
        let start = options.start_time.or(de.start_time).unwrap_or(0.0);
        if !start.is_finite() {
            return Err(bad("start time", format!("{start} is not a finite time")));
        }
        let stop = options.stop_time.or(de.stop_time).unwrap_or(start + 1.0);
        if !stop.is_finite() {
            return Err(bad("stop time", format!("{stop} is not a finite time")));
        }
        if stop < start {
            return Err(bad(
                "stop time",
                format!("{stop} is before the start time {start}"),
            ));
        }
        if !(stop - start).is_finite() {
            return Err(bad(
                "stop time",
                format!("the span from {start:?} to {stop:?} is too large"),
            ));
        }
        let tolerance = options.relative_tolerance.or(de.tolerance);
        let positive = |h: f64| h > 0.0 && h.is_finite();
        let interval = match options.output_interval {
            Some(h) if !positive(h) => {
                return Err(bad(
                    "step",
                    format!("the output interval {h} is not a positive number"),
                ));
            }
            Some(h) => h,
            None if me && stop > start => {
                let mut h = 10f64.powf((stop - start).log10().round_ties_even() - 3.0);
                while (stop - start) / h > 1000.0 {
                    h *= 2.0;
                }
                h
            }
            // Checked before the doubling loop, which would never end at 0.
            None => match de.step_size {
                Some(h) if !positive(h) => {
                    return Err(bad(
                        "DefaultExperiment stepSize",
                        format!("{h} is not a positive number (give a step)"),
                    ));
                }
                Some(mut h) => {
                    while (stop - start) / h > 1000.0 {
                        h *= 2.0;
                    }
                    h
                }
                None if stop > start => auto_interval(stop - start),
                None => 1.0,
            },
        };
        if !positive(interval) {
            return Err(bad(
                "step",
                format!(
                    "the output interval {interval} derived from {start}..{stop} is not a positive number"
                ),
            ));
        }
        let limit = options.max_rows.unwrap_or(crate::limits::DEFAULT_MAX_ROWS);
        let estimate = (stop - start) / interval + 1.0;
        if estimate.is_nan() || estimate > limit as f64 {
            return Err(Error::TooManyRows {
                interval,
                start,
                stop,
                estimate,
                limit,
            });
        }

        // What to record: Real, Integer/Enumeration, Boolean, in model order.
        let wanted: Vec<String> = match &options.output_variables {
            Some(names) => {
                for n in names {
                    let v = md
                        .variable(n)
                        .ok_or_else(|| Error::UnknownVariable(n.clone()))?;
                    if v.ty == VarType::String {
                        return Err(Error::TypeMismatch {
                            name: n.clone(),
                            actual: "String",
                            requested: "a Real, Integer or Boolean to record",
                        });
                    }
                }
                names.clone()
            }
            None => md
                .variables_with(Causality::Output)
                .filter(|v| v.ty != VarType::String)
                .map(|v| v.name.clone())
                .collect(),
        };
        let pick = |types: &[VarType]| -> Vec<String> {
            md.variables
                .iter()
                .filter(|v| v.name != "time" && types.contains(&v.ty) && wanted.contains(&v.name))
                .map(|v| v.name.clone())
                .collect()
        };
        let real_names = pick(&[VarType::Real]);
        let int_names = pick(&[VarType::Integer, VarType::Enumeration]);
        let bool_names = pick(&[VarType::Boolean]);
        fn as_str(v: &[String]) -> Vec<&str> {
            v.iter().map(String::as_str).collect()
        }
        let reals = inst.real_refs(&as_str(&real_names))?;
        let ints = inst.integer_refs(&as_str(&int_names))?;
        let bools = inst.boolean_refs(&as_str(&bool_names))?;

        let mut warnings = vec![];
        let inputs = options
            .input
            .clone()
            .map(|t| Inputs::new(t, md, &mut warnings))
            .transpose()?;
        // The handles' names: FMI 3.0 arrays as their elements `x[1]`, ...
        let mut names = reals.names().to_vec();
        names.extend(ints.names().iter().cloned());
        names.extend(bools.names().iter().cloned());
        let value_limit = crate::limits::max_values(limit);
        let columns = names.len() + 1;
        if estimate * columns as f64 > value_limit as f64 {
            return Err(Error::TooManyValues {
                model: md.model_name.clone(),
                columns,
                rows: estimate,
                limit: value_limit,
            });
        }
        Ok(Self {
            start,
            stop,
            interval,
            tolerance,
            inputs,
            warnings,
            recorder: Recorder {
                reals,
                ints,
                bools,
                names,
                rows: vec![],
                limit,
                value_limit,
                model: md.model_name.clone(),
                interval,
                start,
                stop,
            },
        })
    }
}

/// Simulates a Co-Simulation instance (any [`CoSimulation`]: FMI 2.0 CS,
/// FMI 3.0 CS) as `fmpy.simulate_fmu` does for Co-Simulation. The instance
/// is freshly instantiated; it is initialized here and terminated at the end.
pub fn simulate_cs(
    inst: &mut dyn CoSimulation,
    options: &SimulateOptions,
) -> Result<SimulationResult, Error> {
    simulate_cs_partial(inst, options).map_err(|i| i.error)
}

/// A run that failed: the error and, when it failed after the run started,
/// the rows recorded before it.
#[derive(Debug)]
pub struct Interrupted {
    /// What ended the run.
    pub error: Error,
    /// The rows up to the failure (`None`: the run did not start).
    pub partial: Option<SimulationResult>,
}

/// [`simulate_cs`], keeping the rows recorded before a failure (for an FMU
/// that crashes mid-run in [`super::isolate`]).
pub fn simulate_cs_partial(
    inst: &mut dyn CoSimulation,
    options: &SimulateOptions,
) -> Result<SimulationResult, Box<Interrupted>> {
    let Plan {
        start,
        stop,
        interval,
        tolerance,
        inputs,
        mut warnings,
        mut recorder,
    } = Plan::new(inst, options, false).map_err(|error| {
        Box::new(Interrupted {
            error,
            partial: None,
        })
    })?;
    let times = (start, stop, interval, tolerance);
    match run_cs(
        inst,
        options,
        times,
        inputs.as_ref(),
        &mut warnings,
        &mut recorder,
    ) {
        Ok(()) => Ok(recorder.finish(warnings)),
        Err(error) => Err(Box::new(Interrupted {
            error,
            partial: Some(recorder.finish(warnings)),
        })),
    }
}

/// The steps of [`simulate_cs_partial`], recording into `recorder`.
fn run_cs(
    inst: &mut dyn CoSimulation,
    options: &SimulateOptions,
    (start, stop, interval, tolerance): (f64, f64, f64, Option<f64>),
    inputs: Option<&Inputs>,
    warnings: &mut Vec<String>,
    recorder: &mut Recorder,
) -> Result<(), Error> {
    let mut time = start;
    inst.setup_experiment(tolerance, time, Some(stop))?;
    for (name, text) in &options.start_values {
        inst.set_value_str(name, text)?;
    }
    inst.enter_initialization_mode()?;
    if let Some(inp) = inputs {
        inp.apply(inst, time, false)?;
    }
    inst.exit_initialization_mode()?;
    recorder.sample(inst, time)?;

    let variable_step = inst.can_handle_variable_step();
    let mut n_steps: u64 = 0;
    let mut discards = 0u32;
    loop {
        if time > stop || isclose(time, stop) {
            break;
        }
        let next_regular = start + (n_steps + 1) as f64 * interval;
        let mut next = next_regular;
        let next_event = inputs.map_or(f64::INFINITY, |i| i.next_event(time));
        if variable_step && next > next_event && !isclose(next, next_event) {
            next = next_event;
        }
        if next > stop && !isclose(next, stop) {
            if variable_step {
                next = stop;
            } else {
                break;
            }
        }
        let h = next - time;
        if let Some(inp) = inputs {
            inp.apply(inst, time, true)?;
        }
        match inst.do_step(time, h)? {
            StepOutcome::Done => {
                time = next;
                discards = 0;
            }
            StepOutcome::Discarded => {
                discards += 1;
                if discards > 100 {
                    return Err(Error::Call {
                        function: "fmi2DoStep",
                        status: crate::abi::fmi2Status::fmi2Discard,
                        log: inst.last_log(),
                    });
                }
            }
            StepOutcome::Terminated {
                last_successful_time,
            } => {
                time = last_successful_time;
                recorder.sample(inst, time)?;
                warnings.push(format!("the FMU terminated the simulation at t = {time}"));
                break;
            }
            // FMI 3.0, as fmpy: record where the FMU stopped, go on from there.
            StepOutcome::ReturnedEarly {
                last_successful_time,
            } => {
                time = last_successful_time;
                discards = 0;
            }
        }
        recorder.sample(inst, time)?;
        if isclose(time, next_regular) {
            n_steps += 1;
        }
    }
    inst.terminate()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_interval_matches_fmpy() {
        // fmpy.util.auto_interval(1.0) == 0.002, (10.0) == 0.02, (2.5) == 0.005
        assert_eq!(auto_interval(1.0), 0.002);
        assert_eq!(auto_interval(10.0), 0.02);
        assert!((auto_interval(2.5) - 0.005).abs() < 1e-18);
    }

    #[test]
    fn isclose_is_relative() {
        assert!(isclose(1.0, 1.0 + 1e-12));
        assert!(!isclose(1.0, 1.0 + 1e-6));
        assert!(!isclose(0.0, 1e-300));
        assert!(!isclose(0.01, f64::INFINITY) && isclose(f64::INFINITY, f64::INFINITY));
    }
}
