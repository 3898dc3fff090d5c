//! The `classical` mode of `docs/algorithm.md` §5: nonlinear MPC on the same
//! horizon, stage cost and bounds as the QI-MPC modes, the baseline every
//! result is compared with.
//!
//! At each control step, from the measured state x_0 and the previously
//! applied control u_{-1}, [`Nmpc::control`] solves
//!
//! ```text
//! minimise over U = (u_0, ..., u_{N-1}):
//!     J(U) = sum_{k<N} j(x_{k+1}, u_k, u_k - u_{k-1}) + (w_f - 1) s(x_N)
//! subject to x_{k+1} = f(x_k, u_k)   (the prediction Model)
//!            u_min <= u_k <= u_max
//! ```
//!
//! by Gauss-Newton SQP in single shooting with condensing: each iteration
//! rolls the model out from x_0 (saved and restored, so the model is left as
//! it was found), takes A_k = df/dx and B_k = df/du by finite differences
//! ([`crate::sensitivity::linearize`]), condenses the state sensitivities
//! into a dense QP in the N m control increments with the box bounds as
//! constraints, solves it with Clarabel, and backtracks along the step until
//! the true horizon cost decreases enough (Armijo). The QP's feasible set is
//! the box, so every iterate, and every applied control, is inside the
//! bounds. The solution is warm-started by shifting.
//!
//! [`closed_loop`] drives a plant with it for T steps and scores
//! J_cl = sum_{k<T} j(x_{k+1}, u_k, u_k - u_{k-1}) with u_{-1} = 0.
//! [`experiments`] holds the five plants of `docs/plants.md` in closed form
//! (explicit Euler), for tests, benchmarks and the report.
//!
//! ```
//! use qimpc::classical::{closed_loop, experiments, Nmpc, NmpcSettings};
//!
//! let exp = experiments::Experiment::get("room").unwrap();
//! let settings = NmpcSettings { horizon: 10, ..NmpcSettings::default() };
//! let mut nmpc = Nmpc::new(settings, exp.cost.clone(), &exp.u_min, &exp.u_max).unwrap();
//! let (mut plant, mut model) = (exp.model(), exp.model());
//! let run = closed_loop(&mut nmpc, &mut plant, &mut model, 20);
//! assert!(run.failure.is_none());
//! assert_eq!(run.controls.len(), 20);
//! ```

mod closed_loop;
pub mod experiments;
mod nmpc;
mod qp;

pub use closed_loop::{ClosedLoop, closed_loop};
pub(crate) use closed_loop::{Stop, drive};
pub use nmpc::{ControlStep, Nmpc, NmpcSettings, SolveStatus};
pub use qp::QpStatus;

use thiserror::Error;

use crate::model::ModelError;

/// What can go wrong in the classical controller.
#[derive(Debug, Error)]
pub enum ClassicalError {
    /// A setting or an argument is out of range; the text names it.
    #[error("invalid classical MPC setting: {0}")]
    Invalid(String),
    /// The QP subproblem was not solved.
    #[error("QP failed at control step {step}, SQP iteration {iteration}: solver status {status}")]
    Qp {
        /// Control step (0-based count of [`Nmpc::control`] calls).
        step: usize,
        /// SQP iteration within that step.
        iteration: usize,
        /// Clarabel's status, or the setup error it gave.
        status: QpStatus,
    },
    /// The prediction model or the plant failed.
    #[error("model failed at control step {step}: {source}")]
    Model {
        /// Control step (0-based).
        step: usize,
        /// The model's error.
        #[source]
        source: ModelError,
    },
}
