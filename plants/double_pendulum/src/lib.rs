//! `double_pendulum`: compound pendulum (paper §4.5, plants.md §5).
//!
//! `M(q) [theta1'', theta2'']^T = tau - c(q, q')` with
//!
//! ```text
//! M = [[(m1+m2) l1^2,               m2 l1 l2 cos(theta1-theta2)],
//!      [m2 l1 l2 cos(theta1-theta2), m2 l2^2                   ]]
//! c = [ m2 l1 l2 sin(theta1-theta2) omega2^2 + (m1+m2) g l1 sin(theta1),
//!      -m2 l1 l2 sin(theta1-theta2) omega1^2 + m2 g l2 sin(theta2) ]
//! ```
#![deny(missing_docs)]

use fmu::export::{Plant, Variability::*, Variable};

/// Two point masses on massless rods, a torque at each joint.
pub struct DoublePendulum;

/// The angular accelerations (theta1'', theta2'') at state
/// `x = (theta1, omega1, theta2, omega2)`, torques `tau` and parameters
/// `p = (m1, m2, l1, l2, g)`.
pub fn accelerations(x: &[f64], tau: &[f64], p: &[f64]) -> [f64; 2] {
    let (th1, w1, th2, w2) = (x[0], x[1], x[2], x[3]);
    let (m1, m2, l1, l2, g) = (p[0], p[1], p[2], p[3], p[4]);
    let (sd, cd) = (th1 - th2).sin_cos();
    let m11 = (m1 + m2) * l1 * l1;
    let m12 = m2 * l1 * l2 * cd;
    let m22 = m2 * l2 * l2;
    let r1 = tau[0] - (m2 * l1 * l2 * sd * w2 * w2 + (m1 + m2) * g * l1 * th1.sin());
    let r2 = tau[1] - (-m2 * l1 * l2 * sd * w1 * w1 + m2 * g * l2 * th2.sin());
    let det = m11 * m22 - m12 * m12;
    [(m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det]
}

impl Plant for DoublePendulum {
    const ID: &'static str = "double_pendulum";
    const DESCRIPTION: &'static str =
        "Double pendulum: M(q) q'' = tau - c(q, q') (QI-MPC paper 4.5, matrix form)";
    const VARIABLES: &'static [Variable] = &[
        Variable::state(
            "theta1",
            "rad",
            0.1,
            "angle of the first link from the vertical",
        ),
        Variable::state("omega1", "rad/s", 0.0, "angular velocity of the first link"),
        Variable::state(
            "theta2",
            "rad",
            0.1,
            "angle of the second link from the vertical",
        ),
        Variable::state(
            "omega2",
            "rad/s",
            0.0,
            "angular velocity of the second link",
        ),
        Variable::input("tau1", "N.m", -25.0, 25.0, "torque at the first joint"),
        Variable::input("tau2", "N.m", -25.0, 25.0, "torque at the second joint"),
        Variable::parameter("m1", "kg", 1.0, Fixed, "mass of the first link"),
        Variable::parameter("m2", "kg", 1.0, Fixed, "mass of the second link"),
        Variable::parameter("l1", "m", 1.0, Fixed, "length of the first link"),
        Variable::parameter("l2", "m", 1.0, Fixed, "length of the second link"),
        Variable::parameter("g", "m/s2", 9.81, Fixed, "gravitational acceleration"),
    ];
    const DT: f64 = 0.05;
    const STOP_TIME: f64 = 2.5;
    const STEP_SIZE: f64 = 0.05;

    fn derivatives(x: &[f64], u: &[f64], p: &[f64], dx: &mut [f64]) {
        let [a1, a2] = accelerations(x, u, p);
        dx[0] = x[1];
        dx[1] = a1;
        dx[2] = x[3];
        dx[3] = a2;
    }
}

fmu::export_fmu!(DoublePendulum);
