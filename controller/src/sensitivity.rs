//! Sensitivities of a [`Model`] step by finite differences on saved states:
//! A = d x_{k+1} / d x_k and B = d x_{k+1} / d u_k.
//!
//! The fast scheme: the model must be in the state x; B comes from
//! restoring a saved state and stepping with each control perturbed (no
//! `set_state`, which for an FMU is a reset and a new initialization), A
//! from `set_state(x +- h e_i)`. The model is left in f(x, u). Every loop
//! (`online`, `receding`, the classical NMPC) gets A and B from here.
//!
//! No probe leaves the model's declared ranges ([`Model::control_limits`],
//! [`Model::state_limits`]): at an active bound the difference is one-sided
//! toward the inside, so a saturating model (an FMU clamps its inputs) is
//! never asked for a value it would clamp.

use nalgebra::{DMatrix, DVector};

use crate::model::{Model, ModelError};

/// Which finite-difference formula to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Differences {
    /// (f(v + h) - f(v - h)) / 2h: 2 (n + m) steps, error O(h^2).
    #[default]
    Central,
    /// (f(v + h) - f(v)) / h: n + m steps, error O(h).
    Forward,
}

/// One step of a model and its Jacobians at (x, u).
#[derive(Debug, Clone, PartialEq)]
pub struct Linearization {
    /// f(x, u): the model is left in this state.
    pub x_next: Vec<f64>,
    /// A = df/dx, n x n.
    pub a: DMatrix<f64>,
    /// B = df/du, n x m.
    pub b: DMatrix<f64>,
}

/// Finite-difference settings: relative step and per-variable nominal
/// magnitudes (FMI `nominal`, 1 when unknown). The step for variable v is
/// `rel_step * max(|v|, nominal)`.
#[derive(Debug, Clone, PartialEq)]
pub struct FdSettings {
    /// Relative step (default 1e-6, central differences).
    pub rel_step: f64,
    /// Formula.
    pub scheme: Differences,
    /// Nominal magnitude of each state.
    pub x_nominal: Vec<f64>,
    /// Nominal magnitude of each control.
    pub u_nominal: Vec<f64>,
}

impl FdSettings {
    /// Central differences with step 1e-6 relative and nominals of 1.
    pub fn new(n: usize, m: usize) -> Self {
        Self {
            rel_step: 1e-6,
            scheme: Differences::Central,
            x_nominal: vec![1.0; n],
            u_nominal: vec![1.0; m],
        }
    }
}

/// Steps the model (which must be in state `x`) under `u` and
/// differentiates the step: B by restoring the saved state and stepping
/// with each control perturbed (no `set_state`), A by
/// `set_state(x +- h e_i)` from the restored state. The model is left in
/// f(x, u), its time advanced by one step. No probe leaves the model's
/// [`Model::control_limits`] and [`Model::state_limits`]: at an active
/// bound the difference is one-sided toward the inside.
pub fn linearize<M: Model>(
    model: &mut M,
    x: &[f64],
    u: &[f64],
    fd: &FdSettings,
) -> Result<Linearization, ModelError> {
    let base = model.save()?;
    let x_next = model.step(u)?;
    let b = input_columns(model, &base, u, &x_next, fd)?;
    let limits = model.state_limits();
    let mut a = DMatrix::zeros(x.len(), x.len());
    let mut xp = x.to_vec();
    for j in 0..x.len() {
        let range = limits.get(j).copied().unwrap_or(UNBOUNDED);
        let col = column(x[j], fd.x_nominal[j], range, fd, &x_next, |v| {
            model.restore(&base)?;
            xp[j] = v;
            model.set_state(&xp)?;
            model.step(u)
        })?;
        xp[j] = x[j];
        a.set_column(j, &DVector::from_vec(col));
    }
    model.restore(&base)?;
    model.step(u)?;
    Ok(Linearization { x_next, a, b })
}

/// [`linearize`] without A: returns f(x, u) and B only (the model must be
/// in state `x` and is left in f(x, u)).
pub fn linearize_inputs<M: Model>(
    model: &mut M,
    u: &[f64],
    fd: &FdSettings,
) -> Result<(Vec<f64>, DMatrix<f64>), ModelError> {
    let base = model.save()?;
    let x_next = model.step(u)?;
    let b = input_columns(model, &base, u, &x_next, fd)?;
    if !u.is_empty() {
        model.restore(&base)?;
        model.step(u)?;
    }
    Ok((x_next, b))
}

const UNBOUNDED: (f64, f64) = (f64::NEG_INFINITY, f64::INFINITY);

/// B, column by column: each control perturbed, stepped from `base`.
fn input_columns<M: Model>(
    model: &mut M,
    base: &M::Snapshot,
    u: &[f64],
    x_next: &[f64],
    fd: &FdSettings,
) -> Result<DMatrix<f64>, ModelError> {
    let limits = model.control_limits();
    let mut b = DMatrix::zeros(x_next.len(), u.len());
    let mut up = u.to_vec();
    for j in 0..u.len() {
        let range = limits.get(j).copied().unwrap_or(UNBOUNDED);
        let col = column(u[j], fd.u_nominal[j], range, fd, x_next, |v| {
            up[j] = v;
            model.restore(base)?;
            model.step(&up)
        })?;
        up[j] = u[j];
        b.set_column(j, &DVector::from_vec(col));
    }
    Ok(b)
}

/// The finite-difference column d f / d v: `perturbed(v)` steps the model
/// with the variable set to v; `x_next` is f at the unperturbed point v0.
///
/// Every probe lies in `[lo, hi]`. Central differences need h of room on
/// both sides; where one side lacks it (an active bound), the column is the
/// one-sided second-order difference (-3 f(v0) + 4 f(v0 + d) - f(v0 + 2d))
/// / 2h toward the side with more room, d = +-h, h shrunk to half that room
/// if needed. Forward differences step toward the inside. A v0 outside
/// `[lo, hi]` (the model saturates it) gives a zero column, unprobed.
fn column(
    v0: f64,
    nominal: f64,
    (lo, hi): (f64, f64),
    fd: &FdSettings,
    x_next: &[f64],
    mut perturbed: impl FnMut(f64) -> Result<Vec<f64>, ModelError>,
) -> Result<Vec<f64>, ModelError> {
    if !(lo <= v0 && v0 <= hi) {
        return Ok(vec![0.0; x_next.len()]);
    }
    let h = fd.rel_step * v0.abs().max(nominal);
    let (up, down) = (hi - v0, v0 - lo);
    let dir = if up >= h || up >= down { 1.0 } else { -1.0 };
    let room = if dir > 0.0 { up } else { down };
    let probe = |k: f64, h: f64| (v0 + k * dir * h).clamp(lo, hi);
    Ok(match fd.scheme {
        Differences::Central if up >= h && down >= h => {
            let p = perturbed(probe(1.0, h))?;
            let q = perturbed((v0 - h).clamp(lo, hi))?;
            p.iter().zip(&q).map(|(p, q)| (p - q) / (2.0 * h)).collect()
        }
        Differences::Central => {
            let h = h.min(room / 2.0);
            if h <= 0.0 {
                return Ok(vec![0.0; x_next.len()]);
            }
            let p1 = perturbed(probe(1.0, h))?;
            let p2 = perturbed(probe(2.0, h))?;
            (0..x_next.len())
                .map(|i| dir * (-3.0 * x_next[i] + 4.0 * p1[i] - p2[i]) / (2.0 * h))
                .collect()
        }
        Differences::Forward => {
            let h = h.min(room);
            if h <= 0.0 {
                return Ok(vec![0.0; x_next.len()]);
            }
            let p = perturbed(probe(1.0, h))?;
            p.iter()
                .zip(x_next)
                .map(|(p, f0)| dir * (p - f0) / h)
                .collect()
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::FnModel;

    #[test]
    fn linear_model_gives_its_matrices_and_is_left_stepped() {
        // x+ = [x0 + 0.1 x1 + 0.5 u0, 0.9 x1 - u0 x0]
        let f =
            |x: &[f64], u: &[f64]| vec![x[0] + 0.1 * x[1] + 0.5 * u[0], 0.9 * x[1] - u[0] * x[0]];
        let mut m = FnModel::new(f, vec![1.0, 2.0], &["a", "b"], &["u"]);
        let fd = FdSettings::new(2, 1);
        let lin = linearize(&mut m, &[1.0, 2.0], &[3.0], &fd).unwrap();
        assert_eq!(m.state().unwrap(), lin.x_next);
        let expect_a = [[1.0, 0.1], [-3.0, 0.9]];
        let expect_b = [0.5, -1.0];
        for (i, row) in expect_a.iter().enumerate() {
            for (j, want) in row.iter().enumerate() {
                assert!((lin.a[(i, j)] - want).abs() < 1e-8);
            }
            assert!((lin.b[(i, 0)] - expect_b[i]).abs() < 1e-8);
        }
        assert!((lin.x_next[0] - 2.7).abs() < 1e-15);
        let x = lin.x_next.clone();
        let (x_next, b) = linearize_inputs(&mut m, &[0.0], &fd).unwrap();
        assert_eq!(m.state().unwrap(), x_next);
        assert_eq!(x_next, f(&x, &[0.0]));
        assert!((b[(0, 0)] - 0.5).abs() < 1e-8 && (b[(1, 0)] + x[0]).abs() < 1e-8);
    }

    #[test]
    fn forward_differences_agree_on_a_linear_model() {
        let f = |x: &[f64], u: &[f64]| vec![2.0 * x[0] - u[0]];
        let mut m = FnModel::new(f, vec![1.0], &["a"], &["u"]);
        let fd = FdSettings {
            scheme: Differences::Forward,
            ..FdSettings::new(1, 1)
        };
        let lin = linearize(&mut m, &[1.0], &[0.5], &fd).unwrap();
        assert!((lin.a[(0, 0)] - 2.0).abs() < 1e-6 && (lin.b[(0, 0)] + 1.0).abs() < 1e-6);
        assert_eq!(m.state().unwrap(), vec![1.5]);
    }

    /// The vehicle's steering and speed stages (plants.md §3, Euler, dt =
    /// 0.1, L = 2.5), the inputs saturated as the FMU does:
    /// x = (v, psi), u = (F, delta).
    fn steer(x: &[f64], u: &[f64]) -> Vec<f64> {
        let (f, delta) = (u[0].clamp(-3000.0, 3000.0), u[1].clamp(-0.5, 0.5));
        vec![
            x[0] + 0.1 * (f - 0.3 * x[0] * x[0]) / 1500.0,
            x[1] + 0.1 * x[0] * delta.tan() / 2.5,
        ]
    }

    /// d x+ / d u of [`steer`], inside the bounds (one-sided at them).
    fn steer_b(x: &[f64], u: &[f64]) -> [[f64; 2]; 2] {
        let c = u[1].cos();
        [[0.1 / 1500.0, 0.0], [0.0, 0.1 * x[0] / (2.5 * c * c)]]
    }

    type Probes = std::rc::Rc<std::cell::RefCell<Vec<(Vec<f64>, Vec<f64>)>>>;

    /// [`steer`] with its bounds declared and every (x, u) it is stepped
    /// with recorded; the states are limited too (v in [0, 40], psi in
    /// [-1, 1]) and clamped by the closure, as a saturating model would.
    fn recorded() -> (impl Model<Snapshot = Vec<f64>>, Probes) {
        let probes = Probes::default();
        let seen = probes.clone();
        let f = move |x: &[f64], u: &[f64]| {
            seen.borrow_mut().push((x.to_vec(), u.to_vec()));
            let xc = [x[0].clamp(0.0, 40.0), x[1].clamp(-1.0, 1.0)];
            steer(&xc, u)
        };
        let m = FnModel::new(f, vec![20.0, 0.0], &["v", "psi"], &["F", "delta"])
            .with_control_limits(vec![(-3000.0, 3000.0), (-0.5, 0.5)])
            .with_state_limits(vec![(0.0, 40.0), (-1.0, 1.0)]);
        (m, probes)
    }

    fn fd_for_steer(scheme: Differences) -> FdSettings {
        FdSettings {
            scheme,
            u_nominal: vec![3000.0, 0.5],
            ..FdSettings::new(2, 2)
        }
    }

    #[test]
    fn b_at_an_active_bound_is_the_one_sided_derivative() {
        let fd = fd_for_steer(Differences::Central);
        let x = [20.0, 0.0];
        for u in [[3000.0, 0.5], [-3000.0, -0.5], [0.0, 0.5], [3000.0, 0.1]] {
            let (mut m, _) = recorded();
            m.set_state(&x).unwrap();
            let lin = linearize(&mut m, &x, &u, &fd).unwrap();
            let want = steer_b(&x, &u);
            for (i, row) in want.iter().enumerate() {
                for (j, w) in row.iter().enumerate() {
                    // 1e-6 relative to the column's largest entry.
                    let scale = want[0][j].abs().max(want[1][j].abs());
                    let got = lin.b[(i, j)];
                    assert!(
                        (got - w).abs() <= 1e-6 * scale,
                        "u = {u:?}: B[{i}][{j}] = {got}, exact {w}"
                    );
                }
            }
        }
    }

    #[test]
    fn no_probe_leaves_the_bounds() {
        let h = 1e-6 * 0.5;
        let deltas = [-0.5, -0.5 + h / 3.0, -0.2, 0.0, 0.5 - h / 3.0, 0.5];
        for scheme in [Differences::Central, Differences::Forward] {
            let fd = fd_for_steer(scheme);
            for &delta in &deltas {
                for x in [[0.0, 1.0], [40.0, -1.0], [20.0, 1.0 - 1e-9], [20.0, 0.0]] {
                    let (mut m, probes) = recorded();
                    m.set_state(&x).unwrap();
                    let u = [3000.0, delta];
                    let lin = linearize(&mut m, &x, &u, &fd).unwrap();
                    assert!(lin.a.iter().chain(lin.b.iter()).all(|v| v.is_finite()));
                    let probes = probes.borrow();
                    assert!(probes.len() >= 2 + 2 + 2, "{}", probes.len());
                    for (xp, up) in probes.iter() {
                        assert!(
                            (0.0..=40.0).contains(&xp[0]) && (-1.0..=1.0).contains(&xp[1]),
                            "{xp:?}"
                        );
                        assert!((-3000.0..=3000.0).contains(&up[0]), "{up:?}");
                        assert!((-0.5..=0.5).contains(&up[1]), "{scheme:?} {delta}: {up:?}");
                    }
                    // Away from the speed bound, dv+/dv = 1 - 0.1 * 0.6 v / 1500.
                    if x[0] == 20.0 {
                        let want = 1.0 - 0.1 * 0.6 * x[0] / 1500.0;
                        assert!((lin.a[(0, 0)] - want).abs() < 1e-6, "{}", lin.a[(0, 0)]);
                    }
                }
            }
        }
    }

    #[test]
    fn a_at_a_state_bound_is_one_sided() {
        // psi at its upper limit 1: d psi+ / d psi = 1 from the inside (the
        // closure clamps psi, so a probe beyond would give half of it).
        let (mut m, _) = recorded();
        let x = [20.0, 1.0];
        m.set_state(&x).unwrap();
        let lin = linearize(&mut m, &x, &[0.0, 0.2], &FdSettings::new(2, 2)).unwrap();
        assert!((lin.a[(1, 1)] - 1.0).abs() < 1e-6, "{}", lin.a[(1, 1)]);
    }

    #[test]
    fn forward_differences_step_inward_at_the_upper_bound() {
        let (mut m, probes) = recorded();
        let x = [20.0, 0.0];
        m.set_state(&x).unwrap();
        let u = [3000.0, 0.5];
        let (_, b) = linearize_inputs(&mut m, &u, &fd_for_steer(Differences::Forward)).unwrap();
        let want = steer_b(&x, &u);
        assert!((b[(0, 0)] - want[0][0]).abs() < 1e-9 * 1e3, "{}", b[(0, 0)]);
        assert!(
            (b[(1, 1)] - want[1][1]).abs() < 1e-5 * want[1][1],
            "{}",
            b[(1, 1)]
        );
        assert!(
            probes
                .borrow()
                .iter()
                .all(|(_, u)| u[0] <= 3000.0 && u[1] <= 0.5)
        );
    }

    #[test]
    fn a_control_outside_its_range_gives_a_zero_column_unprobed() {
        let (mut m, probes) = recorded();
        let x = [20.0, 0.0];
        m.set_state(&x).unwrap();
        let (_, b) = linearize_inputs(&mut m, &[0.0, 0.7], &FdSettings::new(2, 2)).unwrap();
        assert_eq!((b[(0, 1)], b[(1, 1)]), (0.0, 0.0));
        let outside = probes.borrow().iter().filter(|(_, u)| u[1] != 0.7).count();
        assert_eq!(outside, 0, "delta was probed");
    }
}
