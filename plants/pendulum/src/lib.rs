//! `pendulum`: simple pendulum (paper §4.4, plants.md §4).
//!
//! `dtheta/dt = omega`, `domega/dt = -(g/l) sin(theta) + (tau - b omega) / (m l^2)`.
#![deny(missing_docs)]

use fmu::export::{Plant, Variability::*, Variable};

/// A point mass on a massless rod, torque at the pivot.
pub struct Pendulum;

impl Plant for Pendulum {
    const ID: &'static str = "pendulum";
    const DESCRIPTION: &'static str = "Simple pendulum: domega/dt = -(g/l) sin(theta) + (tau - b omega)/(m l^2) (QI-MPC paper 4.4)";
    const VARIABLES: &'static [Variable] = &[
        Variable::state("theta", "rad", 1.0, "angle from the downward vertical"),
        Variable::state("omega", "rad/s", 0.0, "angular velocity"),
        Variable::input("tau", "N.m", -2.0, 2.0, "torque at the pivot"),
        Variable::parameter("m", "kg", 1.0, Fixed, "mass"),
        Variable::parameter("l", "m", 1.0, Fixed, "length"),
        Variable::parameter("g", "m/s2", 9.81, Fixed, "gravitational acceleration"),
        Variable::parameter("b", "N.m.s", 0.0, Tunable, "viscous damping"),
    ];
    const DT: f64 = 0.05;
    const STOP_TIME: f64 = 2.5;
    const STEP_SIZE: f64 = 0.05;

    fn derivatives(x: &[f64], u: &[f64], p: &[f64], dx: &mut [f64]) {
        let (theta, omega) = (x[0], x[1]);
        let (m, l, g, b) = (p[0], p[1], p[2], p[3]);
        dx[0] = omega;
        dx[1] = -(g / l) * theta.sin() + (u[0] - b * omega) / (m * l * l);
    }
}

fmu::export_fmu!(Pendulum);
