//! Sensitivities of a [`Model`] step by finite differences on saved states:
//! A = d x_{k+1} / d x_k and B = d x_{k+1} / d u_k.
//!
//! The fast scheme: the model must be in the state x; B comes from
//! restoring a saved state and stepping with each control perturbed (no
//! `set_state`, which for an FMU is a reset and a new initialization), A
//! from `set_state(x +- h e_i)`. The model is left in f(x, u). Every loop
//! (`online`, `receding`, the classical NMPC) gets A and B from here.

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
/// f(x, u), its time advanced by one step.
pub fn linearize<M: Model>(
    model: &mut M,
    x: &[f64],
    u: &[f64],
    fd: &FdSettings,
) -> Result<Linearization, ModelError> {
    let base = model.save()?;
    let x_next = model.step(u)?;
    let b = input_columns(model, &base, u, &x_next, fd)?;
    let mut a = DMatrix::zeros(x.len(), x.len());
    let mut xp = x.to_vec();
    for j in 0..x.len() {
        let col = column(x[j], fd.x_nominal[j], fd, &x_next, |v| {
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

/// B, column by column: each control perturbed, stepped from `base`.
fn input_columns<M: Model>(
    model: &mut M,
    base: &M::Snapshot,
    u: &[f64],
    x_next: &[f64],
    fd: &FdSettings,
) -> Result<DMatrix<f64>, ModelError> {
    let mut b = DMatrix::zeros(x_next.len(), u.len());
    let mut up = u.to_vec();
    for j in 0..u.len() {
        let col = column(u[j], fd.u_nominal[j], fd, x_next, |v| {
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
/// with the variable set to v; `x_next` is f at the unperturbed point.
fn column(
    v0: f64,
    nominal: f64,
    fd: &FdSettings,
    x_next: &[f64],
    mut perturbed: impl FnMut(f64) -> Result<Vec<f64>, ModelError>,
) -> Result<Vec<f64>, ModelError> {
    let h = fd.rel_step * v0.abs().max(nominal);
    let p = perturbed(v0 + h)?;
    Ok(match fd.scheme {
        Differences::Central => {
            let q = perturbed(v0 - h)?;
            p.iter().zip(&q).map(|(p, q)| (p - q) / (2.0 * h)).collect()
        }
        Differences::Forward => p.iter().zip(x_next).map(|(p, f0)| (p - f0) / h).collect(),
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
}
