//! `pendulum` against plants.md §4.

use fmu::export::{Method, Plant};
use pendulum::Pendulum as P;
use qimpc_integration::check::{self, Spec::*};

#[test]
fn table_matches_plants_md() {
    check::assert_table::<P>(
        &[
            ("theta", State("rad", 1.0)),
            ("omega", State("rad/s", 0.0)),
            ("tau", Input("N.m", -2.0, 2.0)),
            ("m", Param("kg", 1.0)),
            ("l", Param("m", 1.0)),
            ("g", Param("m/s2", 9.81)),
            ("b", Param("N.m.s", 0.0)),
            ("dt", Param("s", 0.05)),
        ],
        2.5,
        0.05,
    );
}

#[test]
fn explicit_euler_is_the_discrete_map_exactly() {
    let u = check::inputs::<P>(50);
    let fmu = check::fmu_run::<P>(Method::Euler, 0.05, &u);
    let (m, l, g, b, dt) = (1.0, 1.0, 9.81, 0.0, 0.05);
    let (mut theta, mut omega) = (1.0f64, 0.0f64);
    for (k, row) in u.iter().enumerate() {
        let tau = row[0].clamp(-2.0, 2.0);
        let domega = -(g / l) * theta.sin() + (tau - b * omega) / (m * l * l);
        (theta, omega) = (theta + dt * omega, omega + dt * domega);
        assert_eq!(fmu[k + 1], vec![theta, omega], "step {k}");
    }
}

#[test]
fn pendulum_facts() {
    // Gravity torque at theta = 1 outweighs the 2 N.m actuator.
    let mut dx = [0.0; 2];
    P::derivatives(&[1.0, 0.0], &[0.0], &[1.0, 1.0, 9.81, 0.0], &mut dx);
    assert!((-dx[1] - 8.25).abs() < 0.01, "gravity torque {}", -dx[1]);
    // Explicit Euler adds energy to the undamped swing; RK4 nearly keeps it.
    let energy = |x: &[f64]| 0.5 * x[1] * x[1] + 9.81 * (1.0 - x[0].cos());
    let zero = vec![vec![0.0]; 50];
    let euler = check::fmu_run::<P>(Method::Euler, 0.05, &zero);
    let rk4 = check::fmu_run::<P>(Method::Rk4, 0.05, &zero);
    let e0 = energy(&euler[0]);
    assert!(
        energy(&euler[50]) > 1.2 * e0,
        "Euler: {} vs {e0}",
        energy(&euler[50])
    );
    assert!((energy(&rk4[50]) - e0).abs() < 1e-3 * e0);
}

#[test]
fn rk4_is_fourth_order_and_euler_first() {
    check::assert_orders::<P>(0.01, 2.0, &[1.0], check::RK4_ORDER, check::EULER_ORDER);
}

#[test]
fn the_library_runs_the_plants_rust_integration() {
    check::assert_library_runs_the_rust_integration::<P>(0.05, 50);
}

#[test]
fn fmpy_agrees_with_the_rust_integration() {
    check::assert_fmpy_agrees::<P>(Method::Euler, 50);
    check::assert_fmpy_agrees::<P>(Method::Rk4, 50);
}

#[test]
fn the_description_is_deterministic() {
    check::assert_description_is_deterministic::<P>();
}
