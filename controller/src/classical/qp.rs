//! The box-constrained dense QP of one SQP iteration, solved by Clarabel:
//!
//! ```text
//! minimise 0.5 d^T H d + g^T d   subject to   lb <= d <= ub
//! ```
//!
//! with H (nv x nv, symmetric positive semidefinite) dense. In Clarabel's
//! form the bounds are A d + s = b, s in the nonnegative cone, with
//! A = [I; -I] (2 nv x nv) and b = [ub; -lb].
//!
//! The caller hands in a Jacobi-scaled H (unit diagonal, see
//! `Nmpc::solve`); [`Attempt`] picks Clarabel's settings: fast first, then
//! relaxed (iterative refinement, more iterations, looser tolerances) when
//! the fast one does not reach `Solved`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

/// Why a QP was not solved: Clarabel's termination status, or the error it
/// gave while setting the problem up.
#[derive(Debug, Clone, PartialEq)]
pub enum QpStatus {
    /// Clarabel ran and stopped with this status (not `Solved`).
    Solver(SolverStatus),
    /// Clarabel refused the problem data or the settings.
    Setup(String),
}

impl std::fmt::Display for QpStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            QpStatus::Solver(s) => write!(f, "{s}"),
            QpStatus::Setup(e) => write!(f, "setup error: {e}"),
        }
    }
}

/// Clarabel's settings for one try at a QP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Attempt {
    /// No presolve, no iterative refinement, 100 iterations: enough for
    /// almost every QP, and the fastest.
    Fast,
    /// Iterative refinement, 500 iterations, stronger static
    /// regularisation and tolerances of 1e-6: for the ill-conditioned QPs
    /// the fast settings stop on (`InsufficientProgress`).
    Relaxed,
}

/// Solves the QP; returns d, or the status if Clarabel did not reach
/// `Solved` (`AlmostSolved` is accepted too: the line search that follows
/// checks the step on the true cost anyway).
pub(crate) fn solve_box_qp(
    h: &DMatrix<f64>,
    g: &DVector<f64>,
    lb: &[f64],
    ub: &[f64],
    attempt: Attempt,
) -> Result<Vec<f64>, QpStatus> {
    solve_qp(h, g, lb, ub, &[], attempt)
}

/// [`solve_box_qp`] with more variables and rows: the first `lb.len()`
/// variables are boxed, the rest (the slacks of soft constraints) are
/// nonnegative, and every `(a, b)` of `rows` adds a . x <= b.
pub(crate) fn solve_qp(
    h: &DMatrix<f64>,
    g: &DVector<f64>,
    lb: &[f64],
    ub: &[f64],
    rows: &[(Vec<f64>, f64)],
    attempt: Attempt,
) -> Result<Vec<f64>, QpStatus> {
    let nv = g.len();
    let nbox = lb.len();
    let finite = h
        .iter()
        .chain(g.iter())
        .chain(lb)
        .chain(ub)
        .chain(
            rows.iter()
                .flat_map(|(a, b)| a.iter().chain(std::iter::once(b))),
        )
        .all(|v| v.is_finite());
    if !finite {
        return Err(QpStatus::Setup("the QP data are not finite".into()));
    }
    // Upper triangle of H, column by column (Clarabel's convention).
    let mut colptr = Vec::with_capacity(nv + 1);
    let mut rowval = Vec::with_capacity(nv * (nv + 1) / 2);
    let mut nzval = Vec::with_capacity(nv * (nv + 1) / 2);
    colptr.push(0);
    for j in 0..nv {
        for i in 0..=j {
            // Symmetrise (rounding can leave the two triangles a few ulps
            // apart) and keep only structural nonzeros: decoupled plants
            // (the three rooms, the tracking axes) give exact zeros, and a
            // sparser KKT system factors faster.
            let v = 0.5 * (h[(i, j)] + h[(j, i)]);
            if v != 0.0 || i == j {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    let p = CscMatrix::new(nv, nv, colptr, rowval, nzval);
    // A = [I; -I] on the boxed variables, -I on the slacks, then the rows.
    let n_rows = 2 * nbox + (nv - nbox) + rows.len();
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for j in 0..nv {
        if j < nbox {
            rowval.extend([j, nbox + j]);
            nzval.extend([1.0, -1.0]);
        } else {
            rowval.push(nbox + j);
            nzval.push(-1.0);
        }
        for (r, (a, _)) in rows.iter().enumerate() {
            if a[j] != 0.0 {
                rowval.push(2 * nbox + (nv - nbox) + r);
                nzval.push(a[j]);
            }
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(n_rows, nv, colptr, rowval, nzval);
    let b: Vec<f64> = ub
        .iter()
        .copied()
        .chain(lb.iter().map(|l| -l))
        .chain(std::iter::repeat_n(0.0, nv - nbox))
        .chain(rows.iter().map(|(_, b)| *b))
        .collect();
    let cones: [SupportedConeT<f64>; 1] = [NonnegativeConeT(n_rows)];
    let fast = DefaultSettings {
        verbose: false,
        max_iter: 100,
        // Bounds are never infinite here; presolve would only cost time.
        presolve_enable: false,
        iterative_refinement_enable: false,
        ..DefaultSettings::default()
    };
    let settings = match attempt {
        Attempt::Fast => fast,
        Attempt::Relaxed => DefaultSettings {
            max_iter: 500,
            iterative_refinement_enable: true,
            static_regularization_constant: 1e-7,
            tol_gap_abs: 1e-6,
            tol_gap_rel: 1e-6,
            tol_feas: 1e-6,
            tol_ktratio: 1e-4,
            ..fast
        },
    };
    let mut solver = DefaultSolver::new(&p, g.as_slice(), &a, &b, &cones, settings)
        .map_err(|e| QpStatus::Setup(e.to_string()))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(solver.solution.x.clone()),
        status => Err(QpStatus::Solver(status)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_qp_hits_the_active_bound() {
        // min (d0 - 2)^2 + (d1 + 0.5)^2 on [-1, 1]^2: d = (1, -0.5).
        let h = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 2.0]);
        let g = DVector::from_vec(vec![-4.0, 1.0]);
        let d = solve_box_qp(&h, &g, &[-1.0, -1.0], &[1.0, 1.0], Attempt::Fast).unwrap();
        assert!((d[0] - 1.0).abs() < 1e-7, "{d:?}");
        assert!((d[1] + 0.5).abs() < 1e-7, "{d:?}");
    }

    #[test]
    fn a_soft_row_costs_its_slack() {
        // min (d - 2)^2 + rho s with d - s <= 1, d in [-5, 5], s >= 0:
        // rho = 1: d = 1.5 (the slope 2 (d - 2) meets -rho); rho = 10: d = 1.
        for (rho, expect) in [(1.0, 1.5), (10.0, 1.0)] {
            let h = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 0.0]);
            let g = DVector::from_vec(vec![-4.0, rho]);
            let rows = [(vec![1.0, -1.0], 1.0)];
            let x = solve_qp(&h, &g, &[-5.0], &[5.0], &rows, Attempt::Fast).unwrap();
            assert!((x[0] - expect).abs() < 1e-6, "{rho}: {x:?}");
            assert!((x[1] - (expect - 1.0)).abs() < 1e-6, "{rho}: {x:?}");
        }
    }

    #[test]
    fn non_finite_data_is_a_setup_error() {
        let h = DMatrix::from_row_slice(1, 1, &[f64::NAN]);
        let g = DVector::from_vec(vec![1.0]);
        let err = solve_box_qp(&h, &g, &[-1.0], &[1.0], Attempt::Relaxed).unwrap_err();
        assert!(err.to_string().contains("not finite"), "{err}");
    }
}
