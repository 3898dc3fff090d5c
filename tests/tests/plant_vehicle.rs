//! `vehicle` against plants.md §3.

use fmu::export::{Method, Plant};
use qimpc_integration::check::{self, Spec::*};
use vehicle::Vehicle as P;

const DEFAULTS: [f64; 10] = [1500.0, 2.5, 9.81, 0.3, 1.225, 2.5, 0.01, 0.0, 0.0, 100.0];

#[test]
fn table_matches_plants_md() {
    check::assert_table::<P>(
        &[
            ("s", State("m", 0.0)),
            ("v", State("m/s", 10.0)),
            ("y", State("m", 1.0)),
            ("psi", State("rad", 0.0)),
            ("F", Input("N", -3000.0, 3000.0)),
            ("delta", Input("rad", -0.5, 0.5)),
            ("m", Param("kg", 1500.0)),
            ("L", Param("m", 2.5)),
            ("g", Param("m/s2", 9.81)),
            ("Cd", Param("1", 0.3)),
            ("rho", Param("kg/m3", 1.225)),
            ("A", Param("m2", 2.5)),
            ("Cr", Param("1", 0.01)),
            ("kappa0", Param("1/m", 0.0)),
            ("kappa_amp", Param("1/m", 0.0)),
            ("kappa_len", Param("m", 100.0)),
            ("dt", Param("s", 0.1)),
        ],
        6.0,
        0.1,
    );
}

#[test]
fn explicit_euler_is_the_discrete_map_exactly() {
    let u = check::inputs::<P>(60);
    let fmu = check::fmu_run::<P>(Method::Euler, 0.1, &u);
    let [m, l, g, cd, rho, a, cr, ..] = DEFAULTS;
    let dt = 0.1;
    let (mut s, mut v, mut y, mut psi) = (0.0f64, 10.0f64, 1.0f64, 0.0f64);
    for (k, row) in u.iter().enumerate() {
        let f = row[0].clamp(-3000.0, 3000.0);
        let delta = row[1].clamp(-0.5, 0.5);
        let kappa = 0.0 + 0.0 * (2.0 * std::f64::consts::PI * s / 100.0).sin();
        let ds = v * psi.cos();
        let dv = (f - 0.5 * cd * rho * a * v * v.abs() - cr * m * g * (v / 0.01).tanh()) / m;
        let dy = v * psi.sin();
        let dpsi = v * delta.tan() / l - kappa * v;
        (s, v, y, psi) = (s + dt * ds, v + dt * dv, y + dt * dy, psi + dt * dpsi);
        assert_eq!(fmu[k + 1], vec![s, v, y, psi], "step {k}");
    }
}

#[test]
fn road_facts() {
    let mut dx = [0.0; 4];
    // Straight road, wheels straight, aligned: no lateral motion; drag and
    // rolling resistance slow the car.
    P::derivatives(&[0.0, 10.0, 1.0, 0.0], &[0.0, 0.0], &DEFAULTS, &mut dx);
    assert_eq!((dx[0], dx[2], dx[3]), (10.0, 0.0, 0.0));
    let drag = 0.5 * 0.3 * 1.225 * 2.5 * 100.0 + 0.01 * 1500.0 * 9.81;
    assert!((dx[1] + drag / 1500.0).abs() < 1e-12, "dv/dt = {}", dx[1]);
    // A stopped car does not roll back.
    P::derivatives(&[5.0, 0.0, 0.0, 0.0], &[0.0, 0.0], &DEFAULTS, &mut dx);
    assert_eq!(dx, [0.0; 4]);
    // The curved road: kappa_amp = 0.02 peaks a quarter period in.
    let mut curved = DEFAULTS;
    curved[8] = 0.02;
    P::derivatives(&[25.0, 10.0, 0.0, 0.0], &[0.0, 0.0], &curved, &mut dx);
    assert!((dx[3] + 0.02 * 10.0).abs() < 1e-15, "dpsi/dt = {}", dx[3]);
}

#[test]
fn rk4_is_fourth_order_and_euler_first() {
    let u = [1500.0, 0.2];
    check::assert_orders::<P>(0.2, 3.0, &u, check::RK4_ORDER, check::EULER_ORDER);
}

#[test]
fn the_library_runs_the_plants_rust_integration() {
    check::assert_library_runs_the_rust_integration::<P>(0.1, 60);
}

#[test]
fn fmpy_agrees_with_the_rust_integration() {
    check::assert_fmpy_agrees::<P>(Method::Euler, 60);
    check::assert_fmpy_agrees::<P>(Method::Rk4, 30);
}

#[test]
fn the_description_is_deterministic() {
    check::assert_description_is_deterministic::<P>();
}
