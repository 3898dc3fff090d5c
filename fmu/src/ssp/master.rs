//! The fixed-step master for an [`SspArchive`] of Co-Simulation FMUs.
//!
//! Two schemes ([`Scheme`]):
//!
//! - `Jacobi`, fmpy's (`simulate_ssp`): every connector starts at 0; in
//!   each step every component gets its input connectors, steps and
//!   publishes its outputs, and only then are the connections applied. In a
//!   loop the plant gets the control computed from the previous sample.
//!   Rows as fmpy records them: at `time`, the values after the step from
//!   `time`, while `time < stop` (`time += h`).
//! - `Feedthrough` (the default): the outputs are read after
//!   initialisation, and at every communication point the components are
//!   visited in an order where each one whose outputs depend on its inputs
//!   (direct feedthrough in its ModelStructure) comes after the components
//!   feeding it, so it sees this point's values; then all step. A
//!   controller with feedthrough thus applies u(t_k) = pi(x(t_k)) to the
//!   plant in the same step, as a closed loop is meant. Rows at t_k = start
//!   + k h, k = 0..=N, hold the values of that point.

use std::collections::{BTreeSet, HashMap, HashSet};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use super::{ConnectorKind, SspArchive, SspError};
use crate::desc::Value;
use crate::host::{
    CoSimulation, Fmu, InstanceOptions, Interface, Refs, SimulationResult, SolverOptions,
    StepOutcome,
};

/// The master's scheme (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scheme {
    /// fmpy's: connectors start at 0, connections applied after all stepped.
    Jacobi,
    /// Initial outputs read after initialisation, direct feedthrough honoured.
    #[default]
    Feedthrough,
}

/// The run; `None` fields default from the system and its FMUs.
#[derive(Debug, Clone, Default)]
pub struct CosimOptions {
    /// The scheme.
    pub scheme: Scheme,
    /// Default: the SSD's startTime, else 0.
    pub start_time: Option<f64>,
    /// Default: the SSD's stopTime, else the smallest stopTime of the FMUs,
    /// else start + 1.
    pub stop_time: Option<f64>,
    /// Default: the SSD's step (OMSimulator's annotation), else the
    /// smallest DefaultExperiment stepSize of the FMUs, else
    /// (stop - start) / 100.
    pub step_size: Option<f64>,
    /// The most rows to record (default [`crate::limits::DEFAULT_MAX_ROWS`]).
    pub max_rows: Option<u64>,
}

/// Does a component's FMU declare an output that depends on an input at
/// the same communication point? (An output without a `dependencies`
/// attribute depends on everything.) FMI 2.0: `<Outputs>`' `<Unknown
/// index dependencies>` (indices of ScalarVariables); FMI 3.0:
/// `<ModelStructure>`' `<Output valueReference dependencies>` (value
/// references).
pub fn feedthrough(fmu: &Fmu) -> Result<bool, String> {
    let path = fmu.dir().join("modelDescription.xml");
    let text = crate::limits::read_to_string_limited(&path, crate::limits::MAX_DESCRIPTION_SIZE)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let doc = roxmltree::Document::parse(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let variables = || {
        doc.descendants()
            .filter(|n| n.has_tag_name("ModelVariables"))
            .flat_map(|n| n.children().filter(roxmltree::Node::is_element))
    };
    let input = |v: &roxmltree::Node| v.attribute("causality") == Some("input");
    let any_input = variables().any(|v| input(&v));
    // The keys an output's dependencies name the inputs by, and the outputs.
    let (inputs, outputs): (HashSet<u64>, Vec<roxmltree::Node>) = if fmu.is_fmi3() {
        let inputs = variables()
            .filter(input)
            .filter_map(|v| v.attribute("valueReference")?.trim().parse().ok())
            .collect();
        let outputs = doc
            .descendants()
            .filter(|n| n.has_tag_name("ModelStructure"))
            .flat_map(|n| n.children().filter(|c| c.has_tag_name("Output")))
            .collect();
        (inputs, outputs)
    } else {
        let vars: Vec<roxmltree::Node> = variables()
            .filter(|v| v.has_tag_name("ScalarVariable"))
            .collect();
        let inputs = (1..=vars.len())
            .filter(|&i| input(&vars[i - 1]))
            .map(|i| i as u64)
            .collect();
        let outputs = doc
            .descendants()
            .filter(|n| n.has_tag_name("Outputs"))
            .flat_map(|n| n.children().filter(|c| c.has_tag_name("Unknown")))
            .collect();
        (inputs, outputs)
    };
    for u in outputs {
        match u.attribute("dependencies") {
            None if any_input => return Ok(true),
            None => {}
            Some(deps) => {
                for d in deps.split_whitespace() {
                    let i: u64 = d.parse().map_err(|_| {
                        format!("{}: dependency `{d}` is not an index", path.display())
                    })?;
                    if inputs.contains(&i) {
                        return Ok(true);
                    }
                }
            }
        }
    }
    Ok(false)
}

struct Part {
    name: String,
    instance: Box<dyn CoSimulation>,
    inputs: Refs<f64>,
    outputs: Refs<f64>,
    /// Global connector indices of the inputs and outputs.
    input_at: Vec<usize>,
    output_at: Vec<usize>,
    buf_in: Vec<f64>,
    buf_out: Vec<f64>,
    feedthrough: bool,
}

impl Part {
    fn fail(&self, source: crate::host::Error) -> SspError {
        SspError::Fmu {
            component: self.name.clone(),
            source,
        }
    }
    fn push_inputs(&mut self, vals: &[f64]) -> Result<(), SspError> {
        for (b, &k) in self.buf_in.iter_mut().zip(&self.input_at) {
            *b = vals[k];
        }
        let r = self.instance.set_real(&self.inputs, &self.buf_in);
        r.map_err(|e| self.fail(e))
    }
    fn pull_outputs(&mut self, vals: &mut [f64]) -> Result<(), SspError> {
        let r = self.instance.get_real(&self.outputs, &mut self.buf_out);
        r.map_err(|e| self.fail(e))?;
        for (&b, &k) in self.buf_out.iter().zip(&self.output_at) {
            vals[k] = b;
        }
        Ok(())
    }
    fn step(&mut self, t: f64, h: f64) -> Result<(), SspError> {
        match self.instance.do_step(t, h) {
            Ok(StepOutcome::Done) => Ok(()),
            Ok(other) => Err(SspError::Run(format!(
                "component `{}`: fmi2DoStep({t}, {h}) did not complete ({other:?})",
                self.name
            ))),
            Err(e) => Err(self.fail(e)),
        }
    }
}

/// Runs the system and returns the values of every connector
/// (`component.connector`) per row.
pub fn cosimulate(ssp: &SspArchive, o: &CosimOptions) -> Result<SimulationResult, SspError> {
    cosimulate_until(ssp, o, &AtomicBool::new(false))
}

/// The error text of a run ended by [`cosimulate_until`]'s flag.
pub const INTERRUPTED: &str = "interrupted";

/// [`cosimulate`] that ends with `SspError::Run(INTERRUPTED)` at the first
/// communication point after `cancel` is set (a front end's Ctrl-C).
pub fn cosimulate_until(
    ssp: &SspArchive,
    o: &CosimOptions,
    cancel: &AtomicBool,
) -> Result<SimulationResult, SspError> {
    let interrupted = || {
        if cancel.load(Ordering::Relaxed) {
            Err(SspError::Run(INTERRUPTED.into()))
        } else {
            Ok(())
        }
    };
    let sys = &ssp.system;
    let experiments: Vec<_> = ssp
        .fmus
        .iter()
        .filter_map(|f| f.description().default_experiment.clone())
        .collect();
    let start = o.start_time.or(sys.start_time).unwrap_or(0.0);
    let stop = o
        .stop_time
        .or(sys.stop_time)
        .or_else(|| {
            experiments
                .iter()
                .filter_map(|e| e.stop_time)
                .reduce(f64::min)
        })
        .unwrap_or(start + 1.0);
    let h = o
        .step_size
        .or(sys.step_size)
        .or_else(|| {
            experiments
                .iter()
                .filter_map(|e| e.step_size)
                .reduce(f64::min)
        })
        .unwrap_or((stop - start) / 100.0);
    if !(h.is_finite() && h > 0.0) {
        return Err(SspError::Options(format!(
            "the step size must be positive, not {h}"
        )));
    }
    if !(start.is_finite() && stop.is_finite() && stop >= start) {
        return Err(SspError::Options(format!(
            "start time {start} and stop time {stop}: need finite start <= stop"
        )));
    }
    // Every step must move time: far from 0 a step below half the float
    // spacing is lost in t + h (and the Jacobi loop would never reach stop).
    let far = if start.abs() > stop.abs() {
        start
    } else {
        stop
    };
    if far + h == far {
        return Err(SspError::Options(format!(
            "the step size {h} does not advance time at t = {far} (the spacing of \
             floating-point times there is {}): give a larger step or times nearer 0",
            spacing(far)
        )));
    }
    let steps = ((stop - start) / h).round();
    let max_rows = o.max_rows.unwrap_or(crate::limits::DEFAULT_MAX_ROWS);
    if steps + 1.0 > max_rows as f64 {
        return Err(SspError::Options(format!(
            "{} rows of {h} s from {start} to {stop}: more than the limit of {max_rows}",
            steps + 1.0
        )));
    }
    // Global connector indices, in SSD order, and the component of each.
    let mut names = Vec::new();
    let mut owner = Vec::new();
    let mut at = Vec::new();
    let mut index: HashMap<(&str, &str), usize> = HashMap::new();
    for (ci, c) in sys.components.iter().enumerate() {
        let mut v = Vec::new();
        for k in &c.connectors {
            index
                .entry((c.name.as_str(), k.name.as_str()))
                .or_insert(names.len());
            v.push(names.len());
            names.push(format!("{}.{}", c.name, k.name));
            owner.push(ci);
        }
        at.push(v);
    }
    // end connector <- start connector (checked when the SSD was read).
    let find = |el: &str, k: &str| {
        index
            .get(&(el, k))
            .copied()
            .ok_or_else(|| SspError::System(format!("connector `{el}.{k}` is not declared")))
    };
    let mut links = Vec::with_capacity(sys.connections.len());
    for c in &sys.connections {
        links.push((
            find(&c.end_element, &c.end_connector)?,
            find(&c.start_element, &c.start_connector)?,
        ));
    }
    // The links into each component.
    let mut feeds: Vec<Vec<(usize, usize)>> = vec![Vec::new(); sys.components.len()];
    for &(end, from) in &links {
        feeds[owner[end]].push((end, from));
    }
    let mut parts = Vec::new();
    for ((c, fmu), at) in sys.components.iter().zip(&ssp.fmus).zip(&at) {
        parts.push(part(c, fmu, at, start, o.scheme)?);
    }
    let mut vals = vec![0.0; names.len()];
    let mut rows = Vec::new();
    let row = |t: f64, vals: &[f64]| (t, vals.iter().map(|&v| Value::Real(v)).collect());
    match o.scheme {
        Scheme::Jacobi => {
            let mut time = start;
            while time < stop {
                interrupted()?;
                for p in &mut parts {
                    p.push_inputs(&vals)?;
                    p.step(time, h)?;
                    p.pull_outputs(&mut vals)?;
                }
                for &(end, from) in &links {
                    vals[end] = vals[from];
                }
                rows.push(row(time, &vals));
                if rows.len() as u64 > max_rows {
                    return Err(SspError::Options(format!(
                        "more than {max_rows} rows of {h} s from {start} to {stop}"
                    )));
                }
                time += h;
            }
        }
        Scheme::Feedthrough => {
            let order = order(&parts, &feeds, &owner)?;
            let n = steps as usize;
            for k in 0..=n {
                interrupted()?;
                let t = start + k as f64 * h;
                for &i in &order {
                    if parts[i].feedthrough {
                        for &(end, from) in &feeds[i] {
                            vals[end] = vals[from];
                        }
                        parts[i].push_inputs(&vals)?;
                    }
                    parts[i].pull_outputs(&mut vals)?;
                }
                for &(end, from) in &links {
                    vals[end] = vals[from];
                }
                for p in parts.iter_mut().filter(|p| !p.feedthrough) {
                    p.push_inputs(&vals)?;
                }
                rows.push(row(t, &vals));
                if k < n {
                    for p in &mut parts {
                        p.step(t, h)?;
                    }
                }
            }
        }
    }
    for p in &mut parts {
        let r = p.instance.terminate();
        r.map_err(|e| p.fail(e))?;
    }
    Ok(SimulationResult {
        names,
        rows,
        warnings: Vec::new(),
    })
}

/// The distance from `t` to the next float away from 0.
fn spacing(t: f64) -> f64 {
    let a = t.abs();
    f64::from_bits(a.to_bits() + 1) - a
}

fn part(
    c: &super::Component,
    fmu: &Arc<Fmu>,
    at: &[usize],
    start: f64,
    scheme: Scheme,
) -> Result<Part, SspError> {
    let fail = |source| SspError::Fmu {
        component: c.name.clone(),
        source,
    };
    let pick = |kind| {
        c.connectors
            .iter()
            .zip(at)
            .filter(|(k, _)| k.kind == kind)
            .map(|(k, &i)| (k.name.clone(), i))
            .unzip::<_, _, Vec<String>, Vec<usize>>()
    };
    let (in_names, input_at) = pick(ConnectorKind::Input);
    let (out_names, output_at) = pick(ConnectorKind::Output);
    let feedthrough = match scheme {
        Scheme::Jacobi => false,
        Scheme::Feedthrough => feedthrough(fmu)
            .map_err(|e| SspError::System(format!("component `{}`: {e}", c.name)))?,
    };
    // Whatever the FMU is (FMI 2.0 or 3.0, Co-Simulation or Model
    // Exchange), the host's one view of an instance that steps.
    let interface = Interface::choose(fmu.description(), None).map_err(fail)?;
    let mut instance = crate::host::instantiate(
        fmu,
        &c.name,
        &InstanceOptions::default(),
        interface,
        &SolverOptions::default(),
    )
    .map_err(fail)?;
    let names = |v: &[String]| -> Result<Refs<f64>, SspError> {
        let v: Vec<&str> = v.iter().map(String::as_str).collect();
        instance.real_refs(&v).map_err(fail)
    };
    let (inputs, outputs) = (names(&in_names)?, names(&out_names)?);
    instance.setup_experiment(None, start, None).map_err(fail)?;
    instance.enter_initialization_mode().map_err(fail)?;
    instance.exit_initialization_mode().map_err(fail)?;
    Ok(Part {
        name: c.name.clone(),
        instance,
        buf_in: vec![0.0; in_names.len()],
        buf_out: vec![0.0; out_names.len()],
        inputs,
        outputs,
        input_at,
        output_at,
        feedthrough,
    })
}

/// The order of visits: components without feedthrough first (their
/// outputs are known), then each feedthrough component after every
/// feedthrough component feeding it (the lowest index first among those
/// ready); a cycle of them is an algebraic loop.
fn order(
    parts: &[Part],
    feeds: &[Vec<(usize, usize)>],
    owner: &[usize],
) -> Result<Vec<usize>, SspError> {
    let mut order: Vec<usize> = (0..parts.len())
        .filter(|&i| !parts[i].feedthrough)
        .collect();
    // The feedthrough components each one waits for, and the reverse.
    let mut waits = vec![0usize; parts.len()];
    let mut fed_to: Vec<Vec<usize>> = vec![Vec::new(); parts.len()];
    for (i, links) in feeds.iter().enumerate() {
        if !parts[i].feedthrough {
            continue;
        }
        let sources: HashSet<usize> = links
            .iter()
            .map(|&(_, from)| owner[from])
            .filter(|&s| parts[s].feedthrough)
            .collect();
        waits[i] = sources.len();
        for s in sources {
            fed_to[s].push(i);
        }
    }
    let mut ready: BTreeSet<usize> = (0..parts.len())
        .filter(|&i| parts[i].feedthrough && waits[i] == 0)
        .collect();
    while let Some(i) = ready.pop_first() {
        order.push(i);
        for &j in &fed_to[i] {
            waits[j] -= 1;
            if waits[j] == 0 {
                ready.insert(j);
            }
        }
    }
    if order.len() < parts.len() {
        let names: Vec<&str> = (0..parts.len())
            .filter(|&i| parts[i].feedthrough && waits[i] > 0)
            .map(|i| parts[i].name.as_str())
            .collect();
        return Err(SspError::System(format!(
            "algebraic loop: components [{}] feed their outputs through to each other \
             at the same communication point; run with the Jacobi scheme",
            names.join(", ")
        )));
    }
    Ok(order)
}
