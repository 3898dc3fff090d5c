//! `vehicle`: autonomous vehicle on a curvilinear road (paper §4.3, plants.md §3).
//!
//! ```text
//! ds/dt   = v cos(psi)
//! dv/dt   = (F - 0.5 Cd rho A v |v| - Cr m g tanh(v / 0.01)) / m
//! dy/dt   = v sin(psi)
//! dpsi/dt = v tan(delta) / L - kappa(s) v,  kappa(s) = kappa0 + kappa_amp sin(2 pi s / kappa_len)
//! ```
#![deny(missing_docs)]

use fmu::export::{Plant, Variability::*, Variable};

/// A kinematic bicycle with longitudinal dynamics, in road coordinates.
pub struct Vehicle;

impl Plant for Vehicle {
    const ID: &'static str = "vehicle";
    const DESCRIPTION: &'static str = "Vehicle on a curvilinear road: arc length s, speed v, lateral offset y, heading error psi (QI-MPC paper 4.3)";
    const VARIABLES: &'static [Variable] = &[
        Variable::state("s", "m", 0.0, "distance along the road"),
        Variable::state("v", "m/s", 10.0, "speed"),
        Variable::state("y", "m", 1.0, "lateral offset from the lane centre"),
        Variable::state("psi", "rad", 0.0, "heading relative to the road"),
        Variable::input(
            "F",
            "N",
            -3000.0,
            3000.0,
            "traction (positive) or braking force",
        ),
        Variable::input("delta", "rad", -0.5, 0.5, "steering angle"),
        Variable::parameter("m", "kg", 1500.0, Fixed, "mass"),
        Variable::parameter("L", "m", 2.5, Fixed, "wheelbase"),
        Variable::parameter("g", "m/s2", 9.81, Fixed, "gravitational acceleration"),
        Variable::parameter("Cd", "1", 0.3, Fixed, "drag coefficient"),
        Variable::parameter("rho", "kg/m3", 1.225, Fixed, "air density"),
        Variable::parameter("A", "m2", 2.5, Fixed, "frontal area"),
        Variable::parameter("Cr", "1", 0.01, Fixed, "rolling resistance coefficient"),
        Variable::parameter("kappa0", "1/m", 0.0, Tunable, "mean road curvature"),
        Variable::parameter(
            "kappa_amp",
            "1/m",
            0.0,
            Tunable,
            "amplitude of the curvature",
        ),
        Variable::parameter(
            "kappa_len",
            "m",
            100.0,
            Tunable,
            "period of the curvature along s",
        ),
    ];
    const DT: f64 = 0.1;
    const STOP_TIME: f64 = 6.0;
    const STEP_SIZE: f64 = 0.1;

    fn derivatives(x: &[f64], u: &[f64], p: &[f64], dx: &mut [f64]) {
        let (s, v, psi) = (x[0], x[1], x[3]);
        let (force, delta) = (u[0], u[1]);
        let (m, l, g, cd, rho, a, cr) = (p[0], p[1], p[2], p[3], p[4], p[5], p[6]);
        let (kappa0, kappa_amp, kappa_len) = (p[7], p[8], p[9]);
        let kappa = kappa0 + kappa_amp * (2.0 * std::f64::consts::PI * s / kappa_len).sin();
        dx[0] = v * psi.cos();
        dx[1] = (force - 0.5 * cd * rho * a * v * v.abs() - cr * m * g * (v / 0.01).tanh()) / m;
        dx[2] = v * psi.sin();
        dx[3] = v * delta.tan() / l - kappa * v;
    }
}

fmu::export_fmu!(Vehicle);
