//! `tracking`: target-tracking proportional strategy (paper §4.1, plants.md §1).
//!
//! `dx_i/dt = alpha (u_i - x_i)`, i = 1, 2, 3. Explicit Euler with dt = 1 is
//! the paper's map `x(t+1) = x(t) + alpha [u(t) - x(t)]`.
#![deny(missing_docs)]

use fmu::export::{Plant, Variability::*, Variable};

/// Three first-order lags towards the inputs.
pub struct Tracking;

impl Plant for Tracking {
    const ID: &'static str = "tracking";
    const DESCRIPTION: &'static str =
        "Target tracking: dx_i/dt = alpha (u_i - x_i) (QI-MPC paper 4.1)";
    const VARIABLES: &'static [Variable] = &[
        Variable::state("x1", "1", 0.0, "tracked quantity 1"),
        Variable::state("x2", "1", 0.0, "tracked quantity 2"),
        Variable::state("x3", "1", 0.0, "tracked quantity 3"),
        Variable::input("u1", "1", -1.0, 1.0, "command 1"),
        Variable::input("u2", "1", -1.0, 1.0, "command 2"),
        Variable::input("u3", "1", -1.0, 1.0, "command 3"),
        Variable::parameter("alpha", "1/s", 0.1, Tunable, "tracking rate"),
    ];
    const DT: f64 = 1.0;
    const STOP_TIME: f64 = 50.0;
    const STEP_SIZE: f64 = 1.0;

    fn derivatives(x: &[f64], u: &[f64], p: &[f64], dx: &mut [f64]) {
        let alpha = p[0];
        for i in 0..3 {
            dx[i] = alpha * (u[i] - x[i]);
        }
    }
}

fmu::export_fmu!(Tracking);
