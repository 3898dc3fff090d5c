//! Sensitivities of a [`Model`] step by finite differences on saved states:
//! A = d x_{k+1} / d x_k and B = d x_{k+1} / d u_k.
//!
//! The model is left exactly as it was found (saved before, restored after).

use nalgebra::DMatrix;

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
    /// f(x, u).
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

/// Steps the model from state `x` under `u` and differentiates the step.
/// The model's own state is saved first and restored at the end.
pub fn linearize<M: Model>(
    model: &mut M,
    x: &[f64],
    u: &[f64],
    fd: &FdSettings,
) -> Result<Linearization, ModelError> {
    let saved = model.save()?;
    let result = linearize_inner(model, x, u, fd);
    model.restore(&saved)?;
    result
}

fn linearize_inner<M: Model>(
    model: &mut M,
    x: &[f64],
    u: &[f64],
    fd: &FdSettings,
) -> Result<Linearization, ModelError> {
    let (n, m) = (x.len(), u.len());
    let mut eval = |xv: &[f64], uv: &[f64]| -> Result<Vec<f64>, ModelError> {
        model.set_state(xv)?;
        model.step(uv)
    };
    let x_next = eval(x, u)?;
    let mut a = DMatrix::zeros(n, n);
    let mut b = DMatrix::zeros(n, m);
    let column = |v0: f64, nominal: f64, f: &mut dyn FnMut(f64) -> Result<Vec<f64>, ModelError>| {
        let h = fd.rel_step * v0.abs().max(nominal);
        let col: Result<Vec<f64>, ModelError> = match fd.scheme {
            Differences::Central => {
                let p = f(v0 + h)?;
                let q = f(v0 - h)?;
                Ok(p.iter().zip(&q).map(|(p, q)| (p - q) / (2.0 * h)).collect())
            }
            Differences::Forward => {
                let p = f(v0 + h)?;
                Ok(p.iter().zip(&x_next).map(|(p, f0)| (p - f0) / h).collect())
            }
        };
        col
    };
    for j in 0..n {
        let col = column(x[j], fd.x_nominal[j], &mut |v| {
            let mut xp = x.to_vec();
            xp[j] = v;
            eval(&xp, u)
        })?;
        a.set_column(j, &nalgebra::DVector::from_vec(col));
    }
    for j in 0..m {
        let col = column(u[j], fd.u_nominal[j], &mut |v| {
            let mut up = u.to_vec();
            up[j] = v;
            eval(x, &up)
        })?;
        b.set_column(j, &nalgebra::DVector::from_vec(col));
    }
    Ok(Linearization { x_next, a, b })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::FnModel;

    #[test]
    fn linear_model_gives_its_matrices_and_is_restored() {
        // x+ = [x0 + 0.1 x1 + 0.5 u0, 0.9 x1 - u0 x0]
        let f =
            |x: &[f64], u: &[f64]| vec![x[0] + 0.1 * x[1] + 0.5 * u[0], 0.9 * x[1] - u[0] * x[0]];
        let mut m = FnModel::new(f, vec![7.0, 7.0], &["a", "b"], &["u"]);
        let lin = linearize(&mut m, &[1.0, 2.0], &[3.0], &FdSettings::new(2, 1)).unwrap();
        assert_eq!(m.state().unwrap(), vec![7.0, 7.0]);
        let expect_a = [[1.0, 0.1], [-3.0, 0.9]];
        let expect_b = [0.5, -1.0];
        for (i, row) in expect_a.iter().enumerate() {
            for (j, want) in row.iter().enumerate() {
                assert!((lin.a[(i, j)] - want).abs() < 1e-8);
            }
            assert!((lin.b[(i, 0)] - expect_b[i]).abs() < 1e-8);
        }
        assert!((lin.x_next[0] - 2.7).abs() < 1e-15);
    }
}
