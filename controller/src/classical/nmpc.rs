//! Gauss-Newton SQP in single shooting with condensing (see the module doc
//! of [`crate::classical`]).

use std::borrow::Cow;
use std::sync::Arc;

use nalgebra::{DMatrix, DVector};

use super::ClassicalError;
use super::qp::{Attempt, QpStatus, solve_box_qp, solve_qp};
use crate::cost::QuadraticCost;
use crate::model::{Model, ModelError};
use crate::mpc::diff;
use crate::problem::Scenario;
use crate::sensitivity::{Differences, FdSettings, linearize};

/// Levenberg-Marquardt tries per SQP iteration (QP failures and line
/// searches without decrease, each raising mu).
const LM_TRIES: usize = 6;
/// Above this mu the QP is given up on (the Jacobi-scaled Hessian has a
/// unit diagonal: mu = 1e2 is nearly a scaled gradient step).
const LM_MAX: f64 = 1e2;

/// Settings of the classical NMPC. Every field has a default
/// ([`NmpcSettings::default`]); [`Nmpc::new`] checks them.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NmpcSettings {
    /// Prediction horizon N, control steps (default 20).
    pub horizon: usize,
    /// Most SQP iterations (QPs) per control step (default 25).
    pub max_iterations: usize,
    /// Converged when the accepted step, in scaled controls u_j / s_j, is
    /// below this in the max norm (default 1e-6).
    pub tolerance: f64,
    /// Terminal weight w_f: the state term of the last stage counts w_f
    /// times (default 1, no extra weight).
    pub terminal_weight: f64,
    /// Relative finite-difference step for the model sensitivities
    /// (default 1e-6); the step is `fd_rel_step * max(|v|, nominal)` with
    /// nominal 1 for states and s_j for controls.
    pub fd_rel_step: f64,
    /// Finite-difference formula (default central).
    pub fd_scheme: Differences,
    /// Armijo sufficient-decrease constant c1 in (0, 1) (default 1e-4).
    pub armijo: f64,
    /// Backtracking factor in (0, 1) (default 0.5).
    pub backtrack: f64,
    /// Most backtracking steps per iteration (default 30).
    pub max_backtracks: usize,
    /// Smallest Levenberg-Marquardt term mu added to the diagonal of the
    /// Jacobi-scaled Gauss-Newton Hessian (unit diagonal; default 1e-8).
    /// mu adapts per SQP iteration above it.
    pub regularization: f64,
}

impl Default for NmpcSettings {
    fn default() -> Self {
        Self {
            horizon: 20,
            max_iterations: 25,
            tolerance: 1e-6,
            terminal_weight: 1.0,
            fd_rel_step: 1e-6,
            fd_scheme: Differences::Central,
            armijo: 1e-4,
            backtrack: 0.5,
            max_backtracks: 30,
            regularization: 1e-8,
        }
    }
}

impl NmpcSettings {
    /// Checks every field; the error names the first one out of range.
    pub fn validate(&self) -> Result<(), ClassicalError> {
        let bad = |what: &str| Err(ClassicalError::Invalid(what.to_string()));
        if self.horizon == 0 {
            return bad("horizon must be at least 1");
        }
        if self.max_iterations == 0 {
            return bad("max_iterations must be at least 1");
        }
        if !(self.tolerance > 0.0 && self.tolerance.is_finite()) {
            return bad("tolerance must be positive and finite");
        }
        if !(self.terminal_weight >= 0.0 && self.terminal_weight.is_finite()) {
            return bad("terminal_weight must be nonnegative and finite");
        }
        if !(self.fd_rel_step > 0.0 && self.fd_rel_step < 1.0) {
            return bad("fd_rel_step must lie in (0, 1)");
        }
        if !(self.armijo > 0.0 && self.armijo < 1.0) {
            return bad("armijo must lie in (0, 1)");
        }
        if !(self.backtrack > 0.0 && self.backtrack < 1.0) {
            return bad("backtrack must lie in (0, 1)");
        }
        if !(self.regularization >= 0.0 && self.regularization.is_finite()) {
            return bad("regularization must be nonnegative and finite");
        }
        Ok(())
    }
}

/// How the SQP of one control step ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolveStatus {
    /// The accepted step fell below the tolerance.
    Converged,
    /// `max_iterations` ran out first (the best iterate is used).
    MaxIterations,
    /// The line search found no sufficient decrease along the QP step
    /// (the iterate before it is used).
    Stalled,
    /// Clarabel failed on the QP with every setting and damping tried: the
    /// last accepted iterate is used (at the first iteration, the shifted
    /// plan of the previous control step), and a warning is logged.
    Fallback,
}

/// The result of one control step.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlStep {
    /// The control to apply, u_0 of the solution (inside the bounds).
    pub u: Vec<f64>,
    /// SQP iterations taken (QPs solved; 0 when the warm start already
    /// passed the first-order test).
    pub iterations: usize,
    /// The horizon cost J(U) of the solution on the prediction model.
    pub cost: f64,
    /// How the SQP ended.
    pub status: SolveStatus,
}

/// Nonlinear MPC by Gauss-Newton SQP with a backtracking line search and
/// the box bounds as QP constraints, warm-started by shifting.
#[derive(Debug, Clone)]
pub struct Nmpc {
    settings: NmpcSettings,
    cost: QuadraticCost,
    u_min: Vec<f64>,
    u_max: Vec<f64>,
    /// The shifted solution of the last step (N m, stage-major), if any.
    guess: Option<Vec<f64>>,
    /// Number of `control` calls so far.
    step: usize,
    /// The last step's solution u_0..u_{N-1} (N m, stage-major), if any.
    solution: Option<Vec<f64>>,
    /// References and state constraints (default: none).
    scenario: Arc<Scenario>,
    /// The control step being solved.
    k0: usize,
}

/// The soft state constraints of one QP: rows over (z, slacks).
struct SoftRows {
    rows: Vec<(Vec<f64>, f64)>,
    slacks: usize,
}

/// The rollout of one control sequence: states x_1..x_N and the cost.
struct Rollout {
    x: Vec<Vec<f64>>,
    a: Vec<DMatrix<f64>>,
    b: Vec<DMatrix<f64>>,
    cost: f64,
}

impl Nmpc {
    /// A controller for `cost` with the bounds `u_min <= u <= u_max`
    /// (the FMU inputs' min/max). Errors name the setting or vector at fault.
    pub fn new(
        settings: NmpcSettings,
        cost: QuadraticCost,
        u_min: &[f64],
        u_max: &[f64],
    ) -> Result<Self, ClassicalError> {
        settings.validate()?;
        let m = u_min.len();
        let bad = |what: String| Err(ClassicalError::Invalid(what));
        if m == 0 {
            return bad("there must be at least one control".into());
        }
        if u_max.len() != m {
            return bad(format!("u_max has {} entries, u_min {m}", u_max.len()));
        }
        for (name, v) in [
            ("cost.r", &cost.r),
            ("cost.rd", &cost.rd),
            ("cost.u_scale", &cost.u_scale),
        ] {
            if v.len() != m {
                return bad(format!("{name} has {} entries for {m} controls", v.len()));
            }
        }
        if cost.q.len() != cost.target.len() || cost.target.is_empty() {
            return bad(format!(
                "cost.q has {} entries, cost.target {} (both must be the state size)",
                cost.q.len(),
                cost.target.len()
            ));
        }
        for j in 0..m {
            if !(u_min[j].is_finite() && u_max[j].is_finite() && u_min[j] <= u_max[j]) {
                return bad(format!(
                    "bounds of control {j} must be finite with u_min <= u_max (got [{}, {}])",
                    u_min[j], u_max[j]
                ));
            }
            if !(cost.u_scale[j] > 0.0 && cost.u_scale[j].is_finite()) {
                return bad(format!("cost.u_scale[{j}] must be positive"));
            }
        }
        Ok(Self {
            settings,
            cost,
            u_min: u_min.to_vec(),
            u_max: u_max.to_vec(),
            guess: None,
            step: 0,
            solution: None,
            scenario: Arc::default(),
            k0: 0,
        })
    }

    /// The same controller with a scenario: its reference as the target of
    /// each stage, its state constraints as soft QP constraints with an
    /// exact L1 penalty (docs/algorithm.md §7).
    pub fn with_scenario(mut self, scenario: Arc<Scenario>) -> Self {
        self.scenario = scenario;
        self
    }

    /// The stage cost of the step that ends at control step `k` (the
    /// reference's target at t_k).
    pub fn cost_at(&self, k: usize) -> Cow<'_, QuadraticCost> {
        self.scenario.cost_at(&self.cost, k)
    }

    /// Stage `k` of the horizon being solved (its state x_{k+1}).
    fn stage(&self, k: usize) -> Cow<'_, QuadraticCost> {
        self.cost_at(self.k0 + k + 1)
    }

    /// The exact penalty of the constraints at a predicted state.
    fn penalty(&self, x: &[f64]) -> f64 {
        let c = &self.scenario.constraints;
        if c.is_empty() {
            0.0
        } else {
            c.exact_penalty(x)
        }
    }

    /// The settings in force.
    pub fn settings(&self) -> &NmpcSettings {
        &self.settings
    }

    /// The stage cost.
    pub fn cost(&self) -> &QuadraticCost {
        &self.cost
    }

    /// The control bounds (u_min, u_max).
    pub fn bounds(&self) -> (&[f64], &[f64]) {
        (&self.u_min, &self.u_max)
    }

    /// Forgets the warm start and the step count (a new run).
    pub fn reset(&mut self) {
        self.guess = None;
        self.solution = None;
        self.step = 0;
    }

    /// The number of [`Nmpc::control`] calls since the start or the last
    /// [`Nmpc::reset`]: the control step solved next.
    pub fn steps(&self) -> usize {
        self.step
    }

    /// The control sequence u_0..u_{N-1} the last [`Nmpc::control`] found
    /// (N m values, stage-major; `None` before the first step): its
    /// predicted inputs, u_0 applied.
    pub fn solution(&self) -> Option<&[f64]> {
        self.solution.as_deref()
    }

    /// One control step: from the measured state `x` and the previously
    /// applied control `u_prev` (u_{-1}, zeros at the start of a run),
    /// solves the horizon problem on `model` and returns u_0. The model is
    /// saved before and restored after, so it is left as it was found.
    pub fn control<M: Model>(
        &mut self,
        model: &mut M,
        x: &[f64],
        u_prev: &[f64],
    ) -> Result<ControlStep, ClassicalError> {
        let step = self.step;
        self.step += 1;
        let n = self.cost.target.len();
        let m = self.u_min.len();
        if x.len() != n {
            return Err(ClassicalError::Invalid(format!(
                "state has {} entries, the cost {n}",
                x.len()
            )));
        }
        if u_prev.len() != m {
            return Err(ClassicalError::Invalid(format!(
                "u_prev has {} entries for {m} controls",
                u_prev.len()
            )));
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(ClassicalError::Invalid(format!(
                "state entry {i} is not finite ({})",
                x[i]
            )));
        }
        let model_err = |source| ClassicalError::Model { step, source };
        self.k0 = step;
        let snapshot = model.save().map_err(model_err)?;
        let result = self.solve(model, &snapshot, x, u_prev, step);
        model.restore(&snapshot).map_err(model_err)?;
        let (u_all, iterations, cost, status) = result?;
        // Warm start of the next step: drop u_0, repeat u_{N-1}.
        let mut shifted = u_all[m..].to_vec();
        shifted.extend_from_slice(&u_all[u_all.len() - m..]);
        self.guess = Some(shifted);
        self.solution = Some(u_all.clone());
        Ok(ControlStep {
            u: u_all[..m].to_vec(),
            iterations,
            cost,
            status,
        })
    }

    fn clip(&self, u: &mut [f64]) {
        let m = self.u_min.len();
        for (i, v) in u.iter_mut().enumerate() {
            *v = v.clamp(self.u_min[i % m], self.u_max[i % m]);
        }
    }

    fn fd(&self, n: usize) -> FdSettings {
        FdSettings {
            rel_step: self.settings.fd_rel_step,
            scheme: self.settings.fd_scheme,
            x_nominal: vec![1.0; n],
            u_nominal: self.cost.u_scale.clone(),
        }
    }

    /// The horizon cost of control sequence `u` from `x0`, by a plain
    /// rollout. A non-finite state gives +inf (the line search backs off).
    fn rollout_cost<M: Model>(
        &self,
        model: &mut M,
        start: &M::Snapshot,
        x0: &[f64],
        u: &[f64],
        u_prev: &[f64],
    ) -> Result<f64, ModelError> {
        let m = u_prev.len();
        // From the control step's saved state: its time too (a model with a
        // disturbance forecast steps its clock from there).
        model.restore(start)?;
        model.set_state(x0)?;
        let mut j = 0.0;
        let mut last = u_prev;
        let mut x = Vec::new();
        for (k, uk) in u.chunks(m).enumerate() {
            x = match model.step(uk) {
                Ok(x) => x,
                Err(ModelError::NonFinite { .. }) => return Ok(f64::INFINITY),
                Err(e) => return Err(e),
            };
            let du = diff(uk, last);
            j += self.stage(k).stage(&x, uk, &du) + self.penalty(&x);
            last = uk;
        }
        let n_stages = u.len() / m;
        j += (self.settings.terminal_weight - 1.0)
            * self.stage(n_stages.saturating_sub(1)).state_term(&x);
        Ok(if j.is_finite() { j } else { f64::INFINITY })
    }

    /// Rollout with the sensitivities A_k, B_k of every stage (the model is
    /// put in `x0` and left in x_N).
    fn linearized_rollout<M: Model>(
        &self,
        model: &mut M,
        start: &M::Snapshot,
        x0: &[f64],
        u: &[f64],
        u_prev: &[f64],
    ) -> Result<Rollout, ModelError> {
        let m = u_prev.len();
        let fd = self.fd(x0.len());
        let n_stages = u.len() / m;
        let mut xs = Vec::with_capacity(n_stages);
        let (mut a, mut b) = (Vec::with_capacity(n_stages), Vec::with_capacity(n_stages));
        let mut j = 0.0;
        let mut last = u_prev;
        let mut x = x0.to_vec();
        // From the control step's saved state: its time too (a model with a
        // disturbance forecast steps its clock from there).
        model.restore(start)?;
        model.set_state(x0)?;
        for (k, uk) in u.chunks(m).enumerate() {
            let lin = linearize(model, &x, uk, &fd)?;
            let du = diff(uk, last);
            j += self.stage(k).stage(&lin.x_next, uk, &du) + self.penalty(&lin.x_next);
            last = uk;
            x = lin.x_next;
            xs.push(x.clone());
            a.push(lin.a);
            b.push(lin.b);
        }
        j += (self.settings.terminal_weight - 1.0)
            * self.stage(n_stages.saturating_sub(1)).state_term(&x);
        Ok(Rollout {
            x: xs,
            a,
            b,
            cost: j,
        })
    }

    /// The SQP; returns (U, iterations, J(U), status).
    ///
    /// Each iteration's QP is posed in the scaled controls v = u / s and
    /// then Jacobi-scaled (z_i = sqrt(H_ii) v_i: unit diagonal), with a
    /// Levenberg-Marquardt term mu I. mu shrinks after a full step and
    /// grows when the line search finds no decrease or Clarabel fails
    /// (which it then retries with relaxed settings). When every retry
    /// fails, the last accepted iterate is returned with
    /// [`SolveStatus::Fallback`] and a warning: at the first iteration that
    /// is the shifted plan of the previous control step.
    fn solve<M: Model>(
        &self,
        model: &mut M,
        start: &M::Snapshot,
        x0: &[f64],
        u_prev: &[f64],
        step: usize,
    ) -> Result<(Vec<f64>, usize, f64, SolveStatus), ClassicalError> {
        let s = &self.settings;
        let (n, m, nh) = (x0.len(), u_prev.len(), s.horizon);
        let nv = nh * m;
        let model_err = |source| ClassicalError::Model { step, source };
        let mut u = match &self.guess {
            Some(g) if g.len() == nv => g.clone(),
            _ => u_prev.iter().copied().cycle().take(nv).collect(),
        };
        self.clip(&mut u);
        let scale: Vec<f64> = (0..nv).map(|i| self.cost.u_scale[i % m]).collect();
        let mut status = SolveStatus::MaxIterations;
        let mut cost = f64::NAN;
        let mut iterations = 0;
        let mut mu = s.regularization;
        'sqp: while iterations < s.max_iterations {
            let ro = self
                .linearized_rollout(model, start, x0, &u, u_prev)
                .map_err(model_err)?;
            cost = ro.cost;
            let (h, g) = self.condense(&ro, &u, u_prev, n, m);
            // Scaled variables v_i = u_i / s_i, then z_i = d_i v_i.
            let hv = DMatrix::from_fn(nv, nv, |i, j| h[(i, j)] * scale[i] * scale[j]);
            let gv = DVector::from_fn(nv, |i, _| g[i] * scale[i]);
            let lb: Vec<f64> = (0..nv)
                .map(|i| ((self.u_min[i % m] - u[i]) / scale[i]).min(0.0))
                .collect();
            let ub: Vec<f64> = (0..nv)
                .map(|i| ((self.u_max[i % m] - u[i]) / scale[i]).max(0.0))
                .collect();
            let top = (0..nv).fold(0.0f64, |a, i| a.max(hv[(i, i)]));
            let floor = (1e-12 * top).max(f64::MIN_POSITIVE);
            let d: Vec<f64> = (0..nv).map(|i| hv[(i, i)].max(floor).sqrt()).collect();
            // Cheap first-order test before the QP: the projected
            // diagonal-Newton step -g_i / H_ii clipped to the box. It is zero
            // exactly at a KKT point; below the tolerance, the QP would only
            // confirm convergence.
            let diag_step = (0..nv).fold(0.0f64, |acc, i| {
                let step = -gv[i] / (d[i] * d[i] * (1.0 + mu));
                acc.max(step.clamp(lb[i], ub[i]).abs())
            });
            // (Non-finite data go on to the QP, which names them.)
            let finite = hv.iter().chain(gv.iter()).all(|v| v.is_finite());
            let soft = !self.scenario.constraints.is_empty();
            if finite && diag_step < s.tolerance && !soft {
                status = SolveStatus::Converged;
                break;
            }
            iterations += 1;
            let hz = DMatrix::from_fn(nv, nv, |i, j| hv[(i, j)] / (d[i] * d[j]));
            let gz = DVector::from_fn(nv, |i, _| gv[i] / d[i]);
            let lbz: Vec<f64> = (0..nv).map(|i| lb[i] * d[i]).collect();
            let ubz: Vec<f64> = (0..nv).map(|i| ub[i] * d[i]).collect();
            // Soft state constraints: their rows in z and the slacks'
            // cost, and the violation now (the merit's penalty term).
            let soft_rows = soft.then(|| self.soft_rows(&ro, &scale, &d, m));
            let violation_now: f64 = if soft {
                ro.x.iter().map(|x| self.penalty(x)).sum()
            } else {
                0.0
            };
            let mut last_norm = f64::INFINITY;
            for _ in 0..LM_TRIES {
                let solved = match &soft_rows {
                    None => self.qp(&hz, &gz, &lbz, &ubz, mu).map(|dz| (dz, 0.0)),
                    Some(rows) => self.soft_qp(&hz, &gz, &lbz, &ubz, mu, rows),
                };
                let (dz, slack_cost) = match solved {
                    Ok(dz) => dz,
                    Err(QpStatus::Solver(e)) => {
                        // An ill-conditioned QP: more damping, then again.
                        mu = (mu * 100.0).max(1e-4);
                        if mu > LM_MAX {
                            log::warn!(
                                "classical NMPC, control step {step}: the QP of SQP iteration {} failed \
                                 ({e}) with every setting tried; applying {}",
                                iterations - 1,
                                if iterations == 1 {
                                    "the shifted previous plan"
                                } else {
                                    "the last accepted iterate"
                                }
                            );
                            status = SolveStatus::Fallback;
                            break 'sqp;
                        }
                        continue;
                    }
                    Err(e) => {
                        return Err(ClassicalError::Qp {
                            step,
                            iteration: iterations - 1,
                            status: e,
                        });
                    }
                };
                let dv: Vec<f64> = (0..nv).map(|i| dz[i] / d[i]).collect();
                let norm = dv.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                // The merit's directional derivative: the cost's, and the
                // predicted change of the penalty (the QP's slack cost).
                let slope: f64 = dv.iter().zip(gv.iter()).map(|(d, g)| d * g).sum::<f64>()
                    + slack_cost
                    - violation_now;
                if norm < s.tolerance || slope >= 0.0 {
                    // Nothing left to gain along the step (to first order).
                    status = SolveStatus::Converged;
                    break 'sqp;
                }
                last_norm = norm;
                if let Some((trial, jt, alpha)) = self
                    .line_search(model, start, x0, &u, u_prev, &dv, &scale, cost, slope)
                    .map_err(model_err)?
                {
                    u = trial;
                    cost = jt;
                    if alpha == 1.0 {
                        mu = (mu / 10.0).max(s.regularization);
                    }
                    if alpha * norm < s.tolerance {
                        status = SolveStatus::Converged;
                        break 'sqp;
                    }
                    continue 'sqp;
                }
                // No decrease along the step: damp it (towards steepest descent).
                mu = (mu * 10.0).max(1e-6);
            }
            status = if last_norm < 10.0 * s.tolerance {
                SolveStatus::Converged
            } else {
                SolveStatus::Stalled
            };
            break;
        }
        Ok((u, iterations, cost, status))
    }

    /// The Jacobi-scaled QP with the Levenberg-Marquardt term `mu`: fast
    /// settings first, relaxed ones when Clarabel does not solve it.
    fn qp(
        &self,
        hz: &DMatrix<f64>,
        gz: &DVector<f64>,
        lb: &[f64],
        ub: &[f64],
        mu: f64,
    ) -> Result<Vec<f64>, QpStatus> {
        let mut h = hz.clone();
        for i in 0..h.nrows() {
            h[(i, i)] += mu;
        }
        match solve_box_qp(&h, gz, lb, ub, Attempt::Fast) {
            Err(QpStatus::Solver(_)) => solve_box_qp(&h, gz, lb, ub, Attempt::Relaxed),
            other => other,
        }
    }

    /// The rows of the soft state constraints in the Jacobi-scaled
    /// increments z (d_i = z_i s_i / dd_i) with one slack per stage and
    /// bound: x_{k+1,i} + G_k,i d - s <= max and -(x_{k+1,i} + G_k,i d) - s
    /// <= -min, G = dX/dU the condensed sensitivity. Rows over (z, s).
    fn soft_rows(&self, ro: &Rollout, scale: &[f64], dd: &[f64], m: usize) -> SoftRows {
        let nh = ro.x.len();
        let nv = nh * m;
        let bounds = &self.scenario.constraints.bounds;
        let ns = nh * bounds.len();
        let mut rows = Vec::new();
        // S_kj = d x_{k+1} / d u_j: B_j, then A_{k} S_{k-1,j}.
        let mut s_blocks: Vec<Vec<DMatrix<f64>>> = Vec::with_capacity(nh);
        for k in 0..nh {
            let mut row: Vec<DMatrix<f64>> = match s_blocks.last() {
                Some(prev) => prev.iter().map(|s| &ro.a[k] * s).collect(),
                None => Vec::new(),
            };
            row.push(ro.b[k].clone());
            s_blocks.push(row);
        }
        for (k, blocks) in s_blocks.iter().enumerate() {
            for (b, &(i, lo, hi)) in bounds.iter().enumerate() {
                let mut a = vec![0.0; nv + ns];
                for (j, sk) in blocks.iter().enumerate() {
                    for c in 0..m {
                        let col = j * m + c;
                        a[col] = sk[(i, c)] * scale[col] / dd[col];
                    }
                }
                let slack = nv + k * bounds.len() + b;
                let x = ro.x[k][i];
                if hi.is_finite() {
                    let mut up = a.clone();
                    up[slack] = -1.0;
                    rows.push((up, hi - x));
                }
                if lo.is_finite() {
                    let mut down: Vec<f64> = a.iter().map(|v| -v).collect();
                    down[slack] = -1.0;
                    rows.push((down, x - lo));
                }
            }
        }
        SoftRows { rows, slacks: ns }
    }

    /// The QP with the soft rows: (z, the slacks' cost rho sum s).
    #[allow(clippy::too_many_arguments)]
    fn soft_qp(
        &self,
        hz: &DMatrix<f64>,
        gz: &DVector<f64>,
        lb: &[f64],
        ub: &[f64],
        mu: f64,
        soft: &SoftRows,
    ) -> Result<(Vec<f64>, f64), QpStatus> {
        let nv = gz.len();
        let n = nv + soft.slacks;
        let rho = self.scenario.constraints.weight;
        let mut h = DMatrix::zeros(n, n);
        h.view_mut((0, 0), (nv, nv)).copy_from(hz);
        for i in 0..nv {
            h[(i, i)] += mu;
        }
        let g = DVector::from_fn(n, |i, _| if i < nv { gz[i] } else { rho });
        let x = match solve_qp(&h, &g, lb, ub, &soft.rows, Attempt::Fast) {
            Err(QpStatus::Solver(_)) => solve_qp(&h, &g, lb, ub, &soft.rows, Attempt::Relaxed),
            other => other,
        }?;
        let slack_cost = rho * x[nv..].iter().map(|s| s.max(0.0)).sum::<f64>();
        Ok((x[..nv].to_vec(), slack_cost))
    }

    /// Backtracking (Armijo) on the true horizon cost along `dv` (scaled
    /// controls) from `u`: the accepted (U, J(U), alpha), if any.
    #[allow(clippy::too_many_arguments)]
    fn line_search<M: Model>(
        &self,
        model: &mut M,
        start: &M::Snapshot,
        x0: &[f64],
        u: &[f64],
        u_prev: &[f64],
        dv: &[f64],
        scale: &[f64],
        cost: f64,
        slope: f64,
    ) -> Result<Option<(Vec<f64>, f64, f64)>, ModelError> {
        let s = &self.settings;
        let mut alpha = 1.0;
        for _ in 0..=s.max_backtracks {
            let mut trial: Vec<f64> = (0..u.len())
                .map(|i| u[i] + alpha * dv[i] * scale[i])
                .collect();
            self.clip(&mut trial);
            let jt = self.rollout_cost(model, start, x0, &trial, u_prev)?;
            if jt <= cost + s.armijo * alpha * slope {
                return Ok(Some((trial, jt, alpha)));
            }
            alpha *= s.backtrack;
        }
        Ok(None)
    }

    /// The Gauss-Newton QP in the unscaled increments d of U:
    /// 0.5 d^T H d + g^T d, H = 2 (G^T W G + R + D^T Rd D), g = dJ/dU, where
    /// G = dX/dU is the condensed sensitivity (block S_kj = d x_{k+1} / d u_j,
    /// S_kk = B_k, S_kj = A_k S_{k-1,j}). The state part is assembled by the
    /// backward recursion P_k = W_k + A_{k+1}^T P_{k+1} A_{k+1}, which gives
    /// H_ij = 2 B_i^T P_i S_ij (i >= j) in O(N^2) small products, and the
    /// gradient by the adjoint lambda_k = gx_k + A_{k+1}^T lambda_{k+1},
    /// g_j = B_j^T lambda_j.
    fn condense(
        &self,
        ro: &Rollout,
        u: &[f64],
        u_prev: &[f64],
        n: usize,
        m: usize,
    ) -> (DMatrix<f64>, DVector<f64>) {
        let nh = ro.x.len();
        let nv = nh * m;
        let wf = self.settings.terminal_weight;
        // Stage weights (diagonal W_k = 2 w_k diag(q)) and state gradients.
        let mut g = DVector::<f64>::zeros(nv);
        let mut gx = Vec::with_capacity(nh);
        let mut last = u_prev;
        for k in 0..nh {
            let w = if k + 1 == nh { wf } else { 1.0 };
            let uk = &u[k * m..(k + 1) * m];
            let du = diff(uk, last);
            let sg = self.stage(k).gradient(&ro.x[k], uk, &du);
            gx.push(DVector::from_iterator(n, sg.dx.iter().map(|v| w * v)));
            for j in 0..m {
                g[k * m + j] += sg.du[j] + sg.ddu[j];
                if k > 0 {
                    g[(k - 1) * m + j] -= sg.ddu[j];
                }
            }
            last = uk;
        }
        let weight = |k: usize| {
            let w = if k + 1 == nh { wf } else { 1.0 };
            DMatrix::from_diagonal(&DVector::from_iterator(
                n,
                self.cost.q.iter().map(|q| 2.0 * w * q),
            ))
        };
        // Backward: P_k and lambda_k; BtP_k = B_k^T P_k.
        let mut btp = vec![DMatrix::<f64>::zeros(m, n); nh];
        let mut p = weight(nh - 1);
        let mut lambda = gx[nh - 1].clone();
        for k in (0..nh).rev() {
            if k + 1 < nh {
                p = weight(k) + ro.a[k + 1].tr_mul(&p) * &ro.a[k + 1];
                lambda = &gx[k] + ro.a[k + 1].tr_mul(&lambda);
            }
            btp[k] = ro.b[k].tr_mul(&p);
            let gk = ro.b[k].tr_mul(&lambda);
            for j in 0..m {
                g[k * m + j] += gk[j];
            }
        }
        // Forward over columns j: S_ij for i >= j, H_ij = B_i^T P_i S_ij.
        let mut h = DMatrix::<f64>::zeros(nv, nv);
        for j in 0..nh {
            let mut sij = ro.b[j].clone();
            for (i, (a, btp)) in ro.a.iter().zip(&btp).enumerate().skip(j) {
                if i > j {
                    sij = a * &sij;
                }
                let block = btp * &sij;
                h.view_mut((i * m, j * m), (m, m)).copy_from(&block);
                if i > j {
                    h.view_mut((j * m, i * m), (m, m))
                        .copy_from(&block.transpose());
                }
            }
        }
        for k in 0..nh {
            for j in 0..m {
                let s2 = self.cost.u_scale[j].powi(2);
                let (r, rd) = (2.0 * self.cost.r[j] / s2, 2.0 * self.cost.rd[j] / s2);
                let i = k * m + j;
                h[(i, i)] += r + rd;
                if k > 0 {
                    let p = i - m;
                    h[(p, p)] += rd;
                    h[(p, i)] -= rd;
                    h[(i, p)] -= rd;
                }
            }
        }
        (h, g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::FnModel;

    fn cost(target: f64) -> QuadraticCost {
        QuadraticCost {
            target: vec![target],
            q: vec![1.0],
            r: vec![0.1],
            rd: vec![0.0],
            u_scale: vec![1.0],
        }
    }

    /// A controller of `horizon` stages toward `target`, u in [-1, 1].
    fn nmpc(horizon: usize, target: f64) -> Nmpc {
        let settings = NmpcSettings {
            horizon,
            ..NmpcSettings::default()
        };
        Nmpc::new(settings, cost(target), &[-1.0], &[1.0]).unwrap()
    }

    /// The model x+ = 0.5 x + u, from `x0`.
    fn halving(x0: f64) -> impl Model {
        FnModel::new(
            |x: &[f64], u: &[f64]| vec![0.5 * x[0] + u[0]],
            vec![x0],
            &["x"],
            &["u"],
        )
    }

    #[test]
    fn a_qp_clarabel_cannot_solve_falls_back_to_the_shifted_plan() {
        // A target of 1e150: the scaled gradient is ~1e150, which Clarabel
        // cannot solve with any setting; the costs stay finite (~1e300).
        let mut nmpc = nmpc(3, 1e150);
        let mut model = halving(0.0);
        let first = nmpc.control(&mut model, &[0.0], &[0.25]).unwrap();
        assert_eq!(first.status, SolveStatus::Fallback);
        assert_eq!(first.u, vec![0.25], "no plan yet: u_prev held");
        assert!(
            first.cost.is_finite() && first.cost > 1e299,
            "{}",
            first.cost
        );
        assert_eq!(
            model.state().unwrap(),
            vec![0.0],
            "the model is left as found"
        );
    }

    /// x+ = 0.5 x + u with u in [-1, 1], one stage, cost (x+ - r)^2 + 0.1 u^2.
    fn one_step(scenario: Scenario) -> f64 {
        let mut nmpc = nmpc(1, 0.0).with_scenario(Arc::new(scenario));
        let mut model = halving(0.2);
        let step = nmpc.control(&mut model, &[0.2], &[0.0]).unwrap();
        assert!(
            matches!(step.status, SolveStatus::Converged),
            "{:?}",
            step.status
        );
        step.u[0]
    }

    #[test]
    fn one_step_with_a_reference_and_a_constraint_matches_the_closed_form() {
        use crate::problem::{Constraints, Reference, TimeTable};
        let reference = |r: f64| Reference {
            table: TimeTable::new("r".into(), vec!["x".into()], vec![0.0], vec![vec![r]]).unwrap(),
            states: vec![0],
        };
        // Unconstrained LQ optimum of one step: d/du [(0.1 + u - r)^2 + 0.1 u^2] = 0.
        let u = one_step(Scenario {
            dt: 1.0,
            reference: Some(reference(0.6)),
            ..Scenario::default()
        });
        let lq = (0.6 - 0.1) / 1.1;
        assert!((u - lq).abs() < 1e-6, "{u} vs {lq}");
        // x+ <= 0.3 binds (the LQ optimum gives 0.555): u = 0.3 - 0.1, the
        // QP's solution with the constraint hard (rho above its multiplier).
        let bounded = Scenario {
            dt: 1.0,
            reference: Some(reference(0.6)),
            constraints: Constraints {
                bounds: vec![(0, f64::NEG_INFINITY, 0.3)],
                weight: 100.0,
                smoothing: 0.01,
            },
            ..Scenario::default()
        };
        let u = one_step(bounded.clone());
        assert!((u - 0.2).abs() < 1e-6, "{u}");
        // With rho below the bound's multiplier (0.56, minus the cost's slope
        // at u = 0.2) the exact penalty lets the state through: the slack is
        // cheaper than the cost it saves.
        let mut weak = bounded;
        weak.constraints.weight = 0.1;
        let u = one_step(weak);
        assert!(u > 0.2 + 1e-3 && u < lq, "{u}");
    }

    #[test]
    fn an_ordinary_qp_is_solved_without_falling_back() {
        let mut nmpc = nmpc(3, 0.5);
        let mut model = halving(0.0);
        let step = nmpc.control(&mut model, &[0.0], &[0.0]).unwrap();
        assert_eq!(step.status, SolveStatus::Converged);
        assert!(step.u[0] > 0.0 && step.u[0] < 1.0, "{:?}", step.u);
    }
}
