//! [`MeDriver`]: a Model Exchange instance seen as a [`CoSimulation`]: it
//! integrates the FMU's derivatives from one communication point to the
//! next, locates state events on the event indicators, and runs the event
//! iteration at state, time and step events.
//!
//! The integrators: [`Solver::Euler`], fixed-step forward Euler exactly as
//! fmpy's `ForwardEuler` (one step per call unless a step is given; state
//! events seen at the step end, not located), and three error-controlled
//! methods of `diffsol` with root finding on the event indicators:
//! [`Solver::Tsit45`] (explicit Tsitouras 5(4), a Dormand-Prince-type pair,
//! for non-stiff plants), [`Solver::Bdf`] (variable-order BDF, as CVODE's
//! that fmpy uses, for stiff plants) and [`Solver::Esdirk34`] (an L-stable
//! singly diagonally implicit Runge-Kutta 3(4)). The implicit methods get
//! their Jacobian by finite differences of `fmi2GetDerivatives`. Tolerances
//! follow fmpy's CVode: relative `rtol`, absolute `rtol * nominal` per state.
//!
//! Each [`MeDriver::advance`] starts a fresh integration at the current
//! time and state, so the result of a step depends on the FMU state alone
//! and [`CoSimulation::get_state`] / [`CoSimulation::set_state`] restore it
//! exactly.

use std::cell::RefCell;

use diffsol::{NalgebraLU, NalgebraMat, OdeBuilder, OdeSolverMethod, OdeSolverStopReason, Vector};

use crate::desc::{ModelDescription, Value};
use crate::limits::{MAX_EVENT_ITERATIONS, MAX_EVENTS_PER_STEP};

use super::{CoSimulation, Error, EventInfo, ModelExchange, Refs, SavedState, StepOutcome};

/// The integration method of a [`MeDriver`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Solver {
    /// Forward Euler with a fixed step, as fmpy's `Euler` solver.
    Euler,
    /// Explicit Tsitouras 5(4) with error control (non-stiff plants).
    Tsit45,
    /// Variable-order BDF with error control (stiff plants; the default, as
    /// fmpy's CVode).
    #[default]
    Bdf,
    /// ESDIRK3(4), L-stable, with error control (stiff plants).
    Esdirk34,
}

impl Solver {
    /// The names accepted by [`Solver::parse`], in order.
    pub const NAMES: [&'static str; 4] = ["euler", "tsit45", "bdf", "esdirk34"];

    /// Parses a solver name (`euler`, `tsit45`, `bdf`, `esdirk34`).
    pub fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "euler" => Self::Euler,
            "tsit45" => Self::Tsit45,
            "bdf" => Self::Bdf,
            "esdirk34" => Self::Esdirk34,
            _ => return None,
        })
    }

    /// The name [`Solver::parse`] reads.
    pub fn name(self) -> &'static str {
        match self {
            Self::Euler => "euler",
            Self::Tsit45 => "tsit45",
            Self::Bdf => "bdf",
            Self::Esdirk34 => "esdirk34",
        }
    }
}

/// How a [`MeDriver`] integrates.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SolverOptions {
    /// The method.
    pub solver: Solver,
    /// The relative tolerance of the error-controlled methods (default
    /// 1e-5, fmpy's). The absolute tolerance is this times each state's
    /// nominal.
    pub relative_tolerance: Option<f64>,
    /// The fixed step of [`Solver::Euler`] (default: one step per
    /// communication interval, as fmpy).
    pub fixed_step: Option<f64>,
}

/// What one [`MeDriver::advance`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Advance {
    /// The time reached (the target, or a located state event before it).
    pub time: f64,
    /// An event indicator changed sign.
    pub state_event: bool,
}

/// `math.isclose` with its defaults (relative 1e-9, absolute 0), as fmpy
/// compares times; an infinity is close only to itself.
pub(crate) fn isclose(a: f64, b: f64) -> bool {
    a == b || (a.is_finite() && b.is_finite() && (a - b).abs() <= 1e-9 * a.abs().max(b.abs()))
}

/// `continuous state i ("h")`: the 0-based index of a continuous state and,
/// where the description's derivatives tell it, its name (the i-th
/// variable with a `derivative` attribute names the state it is the
/// derivative of).
pub(crate) fn state_label(md: &ModelDescription, i: usize) -> String {
    let name = md
        .variables
        .iter()
        .filter_map(|v| v.derivative)
        .nth(i)
        .and_then(|j| md.variables.get((j as usize).checked_sub(1)?));
    match name {
        Some(v) => format!("continuous state {i} (\"{}\")", v.name),
        None => format!("continuous state {i}"),
    }
}

/// Chattering: the last [`CHATTER_EVENTS`] state or step events of a run
/// all fell within one output interval (an indicator that keeps changing
/// sign about a switching surface, Zeno behaviour, events that do not
/// advance time). Refused as such, rather than running into the per-step
/// event limit or the row limit much later.
pub(crate) struct ChatterGuard {
    times: std::collections::VecDeque<f64>,
    span: f64,
}

/// The events [`ChatterGuard`] looks at (1000).
pub(crate) const CHATTER_EVENTS: usize = 1000;

impl ChatterGuard {
    /// A guard for output (communication) interval `interval`.
    pub fn new(interval: f64) -> Self {
        Self {
            times: std::collections::VecDeque::with_capacity(CHATTER_EVENTS),
            span: interval,
        }
    }

    /// Notes an event at `time`: an [`Error::Events`] if the event
    /// indicators chatter.
    pub fn event(&mut self, time: f64, log: impl FnOnce() -> Vec<String>) -> Result<(), Error> {
        if self.times.len() == CHATTER_EVENTS {
            self.times.pop_front();
        }
        self.times.push_back(time);
        let first = self.times[0];
        if self.times.len() < CHATTER_EVENTS || time - first > self.span {
            return Ok(());
        }
        let how = if isclose(first, time) {
            format!("all at t = {time} (zero-length event intervals)")
        } else {
            format!(
                "between t = {first} and {time}, within one output interval ({})",
                self.span
            )
        };
        Err(Error::Events {
            time,
            message: format!(
                "the event indicators chatter: {CHATTER_EVENTS} state events {how}: the model \
                 switches back and forth about a switching surface (Zeno behaviour, or an \
                 indicator that keeps changing sign); a model that switches this fast by design \
                 needs a smaller output interval"
            ),
            log: log(),
        })
    }
}

/// A Model Exchange instance `M` driven as a co-simulation.
pub struct MeDriver<M: ModelExchange> {
    me: M,
    options: SolverOptions,
    nx: usize,
    nz: usize,
    time: f64,
    start_time: f64,
    /// The event indicators read last (fmpy's Euler compares with these).
    z: Vec<f64>,
    next_event_time: Option<f64>,
    terminated: bool,
    /// After `exit_initialization_mode`, until reset.
    running: bool,
}

impl<M: ModelExchange> std::fmt::Debug for MeDriver<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MeDriver")
            .field("instance", &self.me.name())
            .field("solver", &self.options.solver)
            .field("time", &self.time)
            .finish()
    }
}

/// What a driver saves besides the FMU's own state.
struct Saved {
    fmu: SavedState,
    time: f64,
    z: Vec<f64>,
    next_event_time: Option<f64>,
    terminated: bool,
    running: bool,
}

/// Magic of a serialized driver state: the driver's fields, then the FMU's bytes.
const SERIAL_MAGIC: &[u8; 8] = b"qimpcME1";

impl<M: ModelExchange> MeDriver<M> {
    /// Wraps an instantiated (not yet initialized) ME instance.
    pub fn new(me: M, options: SolverOptions) -> Result<Self, Error> {
        if let Some(r) = options.relative_tolerance
            && !(r > 0.0 && r < 1.0)
        {
            return Err(Error::BadValue {
                name: "relative tolerance".into(),
                message: format!("{r} is not in (0, 1)"),
            });
        }
        if let Some(h) = options.fixed_step
            && !(h > 0.0 && h.is_finite())
        {
            return Err(Error::BadValue {
                name: "solver step".into(),
                message: format!("{h} is not a positive number"),
            });
        }
        let nx = me.number_of_continuous_states();
        let nz = me.number_of_event_indicators();
        Ok(Self {
            me,
            options,
            nx,
            nz,
            time: 0.0,
            start_time: 0.0,
            z: vec![0.0; nz],
            next_event_time: None,
            terminated: false,
            running: false,
        })
    }

    /// The ME instance.
    pub fn instance_mut(&mut self) -> &mut M {
        &mut self.me
    }

    /// The solver options.
    pub fn options(&self) -> &SolverOptions {
        &self.options
    }

    /// The current time.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The next time event the FMU announced, if any.
    pub fn next_event_time(&self) -> Option<f64> {
        self.next_event_time
    }

    /// Whether the FMU asked to end the simulation.
    pub fn terminated(&self) -> bool {
        self.terminated
    }

    fn rtol(&self) -> f64 {
        self.options.relative_tolerance.unwrap_or(1e-5)
    }

    /// The event iteration: `NewDiscreteStates` until no further one is
    /// needed (at most [`MAX_EVENT_ITERATIONS`]), the FMU is in event mode.
    fn event_iteration(&mut self) -> Result<(), Error> {
        for _ in 0..MAX_EVENT_ITERATIONS {
            let info: EventInfo = self.me.update_discrete_states()?;
            self.next_event_time = info.next_event_time;
            if info.terminate_simulation {
                self.terminated = true;
                return Ok(());
            }
            if !info.new_discrete_states_needed {
                return Ok(());
            }
        }
        Err(Error::Events {
            time: self.time,
            message: format!(
                "the event iteration did not settle: fmi2NewDiscreteStates still asks for another iteration after {MAX_EVENT_ITERATIONS}"
            ),
            log: self.me.last_log(),
        })
    }

    /// Handles an event at the current time: event mode, the event
    /// iteration, back to continuous-time mode.
    pub fn handle_event(&mut self) -> Result<(), Error> {
        self.enter_event_mode()?;
        self.finish_event()
    }

    /// `EnterEventMode` (then set discrete inputs, then
    /// [`MeDriver::finish_event`]).
    pub fn enter_event_mode(&mut self) -> Result<(), Error> {
        self.me.enter_event_mode()
    }

    /// The event iteration and, unless the FMU asked to terminate,
    /// `EnterContinuousTimeMode`.
    pub fn finish_event(&mut self) -> Result<(), Error> {
        self.event_iteration()?;
        if !self.terminated {
            self.me.enter_continuous_time_mode()?;
        }
        Ok(())
    }

    /// Integrates from the current time to `t_next`, stopping early at a
    /// located state event, then `SetTime`. Then call
    /// [`MeDriver::completed_integrator_step`], and handle the event
    /// ([`MeDriver::handle_event`]) if one is reported or due.
    pub fn advance(&mut self, t_next: f64) -> Result<Advance, Error> {
        if !self.running {
            return Err(Error::Unsupported(
                "stepping before initialization (call exit_initialization_mode)",
            ));
        }
        let (time, state_event) = if t_next > self.time {
            match self.options.solver {
                Solver::Euler => self.euler(t_next)?,
                _ => self.error_controlled(t_next)?,
            }
        } else {
            (self.time, false)
        };
        self.time = time;
        self.me.set_time(time)?;
        Ok(Advance { time, state_event })
    }

    /// `CompletedIntegratorStep` if the FMU needs it:
    /// `(step_event, terminate)`.
    pub fn completed_integrator_step(&mut self) -> Result<(bool, bool), Error> {
        let (step_event, terminate) = if self.me.needs_completed_integrator_step() {
            self.me.completed_integrator_step()?
        } else {
            (false, false)
        };
        if terminate {
            self.terminated = true;
        }
        Ok((step_event, terminate))
    }

    /// fmpy's `ForwardEuler.step`, once per fixed step.
    fn euler(&mut self, t_next: f64) -> Result<(f64, bool), Error> {
        let mut x = vec![0.0; self.nx];
        let mut dx = vec![0.0; self.nx];
        let mut znew = vec![0.0; self.nz];
        let t0 = self.time;
        let n = match self.options.fixed_step {
            Some(h) => (((t_next - t0) / h) - 1e-9).ceil().max(1.0) as u64,
            None => 1,
        };
        let mut t = t0;
        for k in 1..=n {
            let tk = if k == n {
                t_next
            } else {
                t0 + k as f64 * (t_next - t0) / n as f64
            };
            if k > 1 {
                self.me.set_time(t)?;
            }
            self.me.get_continuous_states(&mut x)?;
            self.me.get_derivatives(&mut dx)?;
            let dt = tk - t;
            for (xi, di) in x.iter_mut().zip(&dx) {
                *xi += dt * di;
            }
            // As the error-controlled solvers do: a non-finite derivative
            // or state ends the run rather than reaching the results.
            if let Some(i) = (0..x.len()).find(|&i| !(dx[i].is_finite() && x[i].is_finite())) {
                let what = if dx[i].is_finite() {
                    format!("became {} (from the derivative {})", x[i], dx[i])
                } else {
                    format!("has the derivative {}", dx[i])
                };
                return Err(Error::Solver {
                    time: t,
                    message: format!("{} {what}", state_label(self.me.description(), i)),
                });
            }
            self.me.set_continuous_states(&x)?;
            self.me.get_event_indicators(&mut znew)?;
            let crossed = self
                .z
                .iter()
                .zip(&znew)
                .any(|(&p, &z)| (p < 0.0 && z >= 0.0) || (p > 0.0 && z <= 0.0));
            self.z.copy_from_slice(&znew);
            t = tk;
            if crossed {
                return Ok((t, true));
            }
        }
        Ok((t, false))
    }

    /// One diffsol integration from the current time to `t_next` or the
    /// first root of the event indicators.
    fn error_controlled(&mut self, t_next: f64) -> Result<(f64, bool), Error> {
        let (nx, nz) = (self.nx, self.nz);
        let t0 = self.time;
        if nx == 0 {
            // Nothing to integrate: only time and the indicators move.
            return self.no_states(t_next);
        }
        let mut x0 = vec![0.0; nx];
        self.me.get_continuous_states(&mut x0)?;
        let mut nominals = vec![1.0; nx];
        self.me.get_nominals_of_continuous_states(&mut nominals)?;
        let rtol = self.rtol();
        let atol: Vec<f64> = nominals
            .iter()
            .map(|&n| rtol * if n.is_finite() && n > 0.0 { n } else { 1.0 })
            .collect();
        let solver = self.options.solver;
        let me = RefCell::new(&mut self.me);
        let failure: RefCell<Option<Error>> = RefCell::new(None);
        let fail = |e: Error| {
            failure.borrow_mut().get_or_insert(e);
        };
        let rhs = |x: &[f64], t: f64, y: &mut [f64]| {
            let mut m = me.borrow_mut();
            let r = m
                .set_time(t)
                .and_then(|_| m.set_continuous_states(x))
                .and_then(|_| m.get_derivatives(y));
            if let Err(e) = r {
                fail(e);
                y.fill(f64::NAN);
            }
        };
        let f = |x: &[f64], _p: &[f64], t: f64, y: &mut [f64]| rhs(x, t, y);
        let jv = |x: &[f64], _p: &[f64], t: f64, v: &[f64], y: &mut [f64]| {
            let vnorm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
            if vnorm == 0.0 {
                y.fill(0.0);
                return;
            }
            let xnorm = x.iter().map(|a| a * a).sum::<f64>().sqrt();
            let sigma = f64::EPSILON.sqrt() * (1.0 + xnorm) / vnorm;
            let xp: Vec<f64> = x.iter().zip(v).map(|(a, b)| a + sigma * b).collect();
            let mut f0 = vec![0.0; x.len()];
            rhs(x, t, &mut f0);
            rhs(&xp, t, y);
            for (yi, f0i) in y.iter_mut().zip(&f0) {
                *yi = (*yi - f0i) / sigma;
            }
        };
        let root = |x: &[f64], _p: &[f64], t: f64, g: &mut [f64]| {
            if nz == 0 {
                g.fill(1.0);
                return;
            }
            let mut m = me.borrow_mut();
            let r = m
                .set_time(t)
                .and_then(|_| m.set_continuous_states(x))
                .and_then(|_| m.get_event_indicators(g));
            if let Err(e) = r {
                fail(e);
                g.fill(1.0);
            }
        };
        let x_init = x0.clone();
        let problem = OdeBuilder::<NalgebraMat<f64>>::new()
            .t0(t0)
            .h0((t_next - t0).min(1.0))
            .rtol(rtol)
            .atol(atol)
            .rhs_implicit(f, jv)
            .init(
                move |_p: &[f64], _t: f64, y: &mut [f64]| y.copy_from_slice(&x_init),
                nx,
            )
            .root(root, nz.max(1))
            .build();
        let solver_error = |e: diffsol::error::DiffsolError| Error::Solver {
            time: t0,
            message: e.to_string(),
        };
        let problem = problem.map_err(solver_error)?;

        macro_rules! run {
            ($s:expr) => {{
                let mut s = $s.map_err(solver_error)?;
                s.set_stop_time(t_next).map_err(solver_error)?;
                loop {
                    match s.step() {
                        Ok(OdeSolverStopReason::InternalTimestep) => {}
                        Ok(OdeSolverStopReason::TstopReached) => {
                            break (t_next, s.state().y.clone_as_vec(), false);
                        }
                        Ok(OdeSolverStopReason::RootFound(tr, _)) => {
                            let y = s.interpolate(tr).map_err(solver_error)?;
                            break (tr, y.clone_as_vec(), true);
                        }
                        Err(e) => {
                            drop(s);
                            return Err(failure.take().unwrap_or_else(|| solver_error(e)));
                        }
                    }
                    if let Some(e) = failure.take() {
                        return Err(e);
                    }
                }
            }};
        }
        let (t, y, event) = match solver {
            Solver::Tsit45 => run!(problem.tsit45()),
            Solver::Bdf => run!(problem.bdf::<NalgebraLU<f64>>()),
            Solver::Esdirk34 => run!(problem.esdirk34::<NalgebraLU<f64>>()),
            Solver::Euler => unreachable!("handled by euler()"),
        };
        if let Some(e) = failure.take() {
            return Err(e);
        }
        if let Some((i, v)) = y.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::Solver {
                time: t,
                message: format!("{} became {v}", state_label(self.me.description(), i)),
            });
        }
        drop(problem);
        let m = me.into_inner();
        m.set_time(t)?;
        m.set_continuous_states(&y)?;
        m.get_event_indicators(&mut self.z)?;
        Ok((t, event))
    }

    /// A model without continuous states: jump to `t_next` and look for a
    /// sign change of the indicators there.
    fn no_states(&mut self, t_next: f64) -> Result<(f64, bool), Error> {
        self.me.set_time(t_next)?;
        let mut znew = vec![0.0; self.nz];
        self.me.get_event_indicators(&mut znew)?;
        let crossed = self
            .z
            .iter()
            .zip(&znew)
            .any(|(&p, &z)| (p < 0.0 && z >= 0.0) || (p > 0.0 && z <= 0.0));
        self.z = znew;
        Ok((t_next, crossed))
    }
}

impl<M: ModelExchange> CoSimulation for MeDriver<M> {
    fn name(&self) -> &str {
        self.me.name()
    }
    fn description(&self) -> &ModelDescription {
        self.me.description()
    }
    fn last_log(&self) -> Vec<String> {
        self.me.last_log()
    }
    fn real_refs(&self, names: &[&str]) -> Result<Refs<f64>, Error> {
        self.me.real_refs(names)
    }
    fn integer_refs(&self, names: &[&str]) -> Result<Refs<i32>, Error> {
        self.me.integer_refs(names)
    }
    fn boolean_refs(&self, names: &[&str]) -> Result<Refs<bool>, Error> {
        self.me.boolean_refs(names)
    }
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), Error> {
        self.start_time = start_time;
        self.time = start_time;
        self.me.setup_experiment(tolerance, start_time, stop_time)
    }
    fn enter_initialization_mode(&mut self) -> Result<(), Error> {
        self.me.enter_initialization_mode()
    }
    fn exit_initialization_mode(&mut self) -> Result<(), Error> {
        self.me.exit_initialization_mode()?;
        self.terminated = false;
        self.event_iteration()?;
        if self.terminated {
            return Err(Error::Events {
                time: self.time,
                message: "the FMU asked to terminate during the initial event iteration".into(),
                log: self.me.last_log(),
            });
        }
        self.me.enter_continuous_time_mode()?;
        self.me.get_event_indicators(&mut self.z)?;
        self.running = true;
        Ok(())
    }
    fn terminate(&mut self) -> Result<(), Error> {
        self.running = false;
        self.me.terminate()
    }
    fn reset(&mut self) -> Result<(), Error> {
        self.running = false;
        self.terminated = false;
        self.next_event_time = None;
        self.time = self.start_time;
        self.me.reset()
    }
    fn is_stepping(&self) -> bool {
        self.running
    }
    fn set_value(&mut self, name: &str, value: &Value) -> Result<(), Error> {
        self.me.set_value(name, value)
    }
    fn set_value_str(&mut self, name: &str, text: &str) -> Result<(), Error> {
        self.me.set_value_str(name, text)
    }
    fn get_value(&mut self, name: &str) -> Result<Value, Error> {
        self.me.get_value(name)
    }
    fn set_real(&mut self, refs: &Refs<f64>, values: &[f64]) -> Result<(), Error> {
        self.me.set_real(refs, values)
    }
    fn get_real(&mut self, refs: &Refs<f64>, out: &mut [f64]) -> Result<(), Error> {
        self.me.get_real(refs, out)
    }
    fn get_integer(&mut self, refs: &Refs<i32>, out: &mut [i32]) -> Result<(), Error> {
        self.me.get_integer(refs, out)
    }
    fn get_boolean(&mut self, refs: &Refs<bool>, out: &mut [bool]) -> Result<(), Error> {
        self.me.get_boolean(refs, out)
    }
    fn set_real_vrs(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), Error> {
        self.me.set_real_vrs(vrs, values)
    }
    fn set_integer_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error> {
        self.me.set_integer_vrs(vrs, values)
    }
    fn set_boolean_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error> {
        self.me.set_boolean_vrs(vrs, values)
    }

    /// Integrates to `t + h`, handling every event on the way: time events
    /// end a sub-interval, state events are located, step events come from
    /// `fmi2CompletedIntegratorStep`. More than [`MAX_EVENTS_PER_STEP`]
    /// events in one step is an [`Error::Events`].
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepOutcome, Error> {
        if !(h > 0.0 && h.is_finite()) {
            return Err(Error::BadValue {
                name: "step".into(),
                message: format!("the communication step {h} is not a positive number"),
            });
        }
        if !isclose(t, self.time) {
            return Err(Error::BadValue {
                name: "communication point".into(),
                message: format!("do_step at t = {t}, but the model is at t = {}", self.time),
            });
        }
        if self.terminated {
            return Ok(StepOutcome::Terminated {
                last_successful_time: self.time,
            });
        }
        let t_end = t + h;
        let mut events = 0u32;
        let mut chatter = ChatterGuard::new(h);
        while !(self.time >= t_end || isclose(self.time, t_end)) {
            let mut target = t_end;
            let mut time_event = false;
            if let Some(te) = self.next_event_time
                && (te < target || isclose(te, target))
            {
                target = te.max(self.time);
                time_event = true;
            }
            let a = self.advance(target)?;
            let (step_event, terminate) = self.completed_integrator_step()?;
            if terminate {
                return Ok(StepOutcome::Terminated {
                    last_successful_time: a.time,
                });
            }
            if a.state_event || step_event || (time_event && isclose(a.time, target)) {
                events += 1;
                if events > MAX_EVENTS_PER_STEP {
                    return Err(Error::Events {
                        time: self.time,
                        message: format!(
                            "more than {MAX_EVENTS_PER_STEP} events in the step from t = {t} to {t_end}: the events do not settle"
                        ),
                        log: self.me.last_log(),
                    });
                }
                chatter.event(self.time, || self.me.last_log())?;
                self.handle_event()?;
                if self.terminated {
                    return Ok(StepOutcome::Terminated {
                        last_successful_time: self.time,
                    });
                }
            }
        }
        if self.time != t_end {
            self.time = t_end;
            self.me.set_time(t_end)?;
        }
        Ok(StepOutcome::Done)
    }

    fn can_handle_variable_step(&self) -> bool {
        true
    }

    fn get_state(&mut self) -> Result<SavedState, Error> {
        Ok(SavedState::new(Saved {
            fmu: self.me.get_state()?,
            time: self.time,
            z: self.z.clone(),
            next_event_time: self.next_event_time,
            terminated: self.terminated,
            running: self.running,
        }))
    }

    fn set_state(&mut self, state: &SavedState) -> Result<(), Error> {
        let s = state.get::<Saved>()?;
        self.me.set_state(&s.fmu)?;
        self.time = s.time;
        self.z.clone_from(&s.z);
        self.next_event_time = s.next_event_time;
        self.terminated = s.terminated;
        self.running = s.running;
        Ok(())
    }

    fn serialize_state(&mut self, state: &SavedState) -> Result<Vec<u8>, Error> {
        let s = state.get::<Saved>()?;
        let fmu = self.me.serialize_state(&s.fmu)?;
        let mut out = Vec::with_capacity(64 + 8 * s.z.len() + fmu.len());
        out.extend_from_slice(SERIAL_MAGIC);
        out.extend_from_slice(&s.time.to_le_bytes());
        out.extend_from_slice(&s.next_event_time.unwrap_or(f64::NAN).to_le_bytes());
        out.push(s.next_event_time.is_some() as u8);
        out.push(s.terminated as u8);
        out.push(s.running as u8);
        out.extend_from_slice(&(s.z.len() as u64).to_le_bytes());
        for z in &s.z {
            out.extend_from_slice(&z.to_le_bytes());
        }
        out.extend_from_slice(&fmu);
        Ok(out)
    }

    fn deserialize_state(&mut self, bytes: &[u8]) -> Result<SavedState, Error> {
        let bad = |m: &str| Error::BadValue {
            name: "serialized state".into(),
            message: m.into(),
        };
        let head = SERIAL_MAGIC.len() + 8 + 8 + 3 + 8;
        if bytes.len() < head || &bytes[..8] != SERIAL_MAGIC {
            return Err(bad("not a Model Exchange driver state"));
        }
        let f = |i: usize| f64::from_le_bytes(bytes[i..i + 8].try_into().expect("8 bytes"));
        let time = f(8);
        let nte = f(16);
        let (has_nte, terminated, running) = (bytes[24] != 0, bytes[25] != 0, bytes[26] != 0);
        let nz = u64::from_le_bytes(bytes[27..35].try_into().expect("8 bytes")) as usize;
        if nz != self.nz || bytes.len() < head + 8 * nz {
            return Err(bad("the event-indicator count does not match this FMU"));
        }
        let z = (0..nz).map(|k| f(head + 8 * k)).collect();
        let fmu = self.me.deserialize_state(&bytes[head + 8 * nz..])?;
        Ok(SavedState::new(Saved {
            fmu,
            time,
            z,
            next_event_time: has_nte.then_some(nte),
            terminated,
            running,
        }))
    }
}
