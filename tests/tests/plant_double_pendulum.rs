//! `double_pendulum` against plants.md §5.

use double_pendulum::{DoublePendulum as P, accelerations};
use fmu::export::{Method, Plant};
use qimpc_integration::check::{self, Spec::*};

const DEFAULTS: [f64; 5] = [1.0, 1.0, 1.0, 1.0, 9.81];
const TARGET: [f64; 4] = [0.79, 0.0, 0.52, 0.0];

#[test]
fn table_matches_plants_md() {
    check::assert_table::<P>(
        &[
            ("theta1", State("rad", 0.1)),
            ("omega1", State("rad/s", 0.0)),
            ("theta2", State("rad", 0.1)),
            ("omega2", State("rad/s", 0.0)),
            ("tau1", Input("N.m", -25.0, 25.0)),
            ("tau2", Input("N.m", -25.0, 25.0)),
            ("m1", Param("kg", 1.0)),
            ("m2", Param("kg", 1.0)),
            ("l1", Param("m", 1.0)),
            ("l2", Param("m", 1.0)),
            ("g", Param("m/s2", 9.81)),
            ("dt", Param("s", 0.05)),
        ],
        2.5,
        0.05,
    );
}

/// M(q) a - (tau - c(q, q')), written out independently of the plant.
fn residual(x: &[f64], tau: &[f64], p: &[f64], a: [f64; 2]) -> [f64; 2] {
    let (t1, w1, t2, w2) = (x[0], x[1], x[2], x[3]);
    let (m1, m2, l1, l2, g) = (p[0], p[1], p[2], p[3], p[4]);
    let m = [
        [(m1 + m2) * l1 * l1, m2 * l1 * l2 * (t1 - t2).cos()],
        [m2 * l1 * l2 * (t1 - t2).cos(), m2 * l2 * l2],
    ];
    let c = [
        m2 * l1 * l2 * (t1 - t2).sin() * w2 * w2 + (m1 + m2) * g * l1 * t1.sin(),
        -m2 * l1 * l2 * (t1 - t2).sin() * w1 * w1 + m2 * g * l2 * t2.sin(),
    ];
    [
        m[0][0] * a[0] + m[0][1] * a[1] - (tau[0] - c[0]),
        m[1][0] * a[0] + m[1][1] * a[1] - (tau[1] - c[1]),
    ]
}

#[test]
fn the_accelerations_solve_the_matrix_form() {
    let params = [DEFAULTS, [2.0, 0.5, 1.5, 0.7, 9.81]];
    for (k, p) in params.iter().enumerate() {
        for j in 0..20 {
            let s = (k * 20 + j) as f64;
            let x = [
                (0.7 * s).sin() * 2.0,
                (1.3 * s).cos(),
                (0.4 * s).cos() * 2.5,
                (0.9 * s).sin() * 3.0,
            ];
            let tau = [(2.1 * s).sin() * 20.0, (1.7 * s).cos() * 20.0];
            let r = residual(&x, &tau, p, accelerations(&x, &tau, p));
            assert!(r[0].abs() < 1e-10 && r[1].abs() < 1e-10, "{r:?}");
        }
    }
}

#[test]
fn the_target_is_held_by_about_13_937_and_4_874() {
    let a = accelerations(&TARGET, &[13.937, 4.874], &DEFAULTS);
    assert!(
        a[0].abs() < 1e-3 && a[1].abs() < 1e-3,
        "accelerations {a:?}"
    );
    // The exact holding torque is c(q, 0): zero acceleration to rounding.
    let exact = [2.0 * 9.81 * 0.79f64.sin(), 9.81 * 0.52f64.sin()];
    assert!((exact[0] - 13.937).abs() < 5e-4 && (exact[1] - 4.874).abs() < 5e-4);
    let a = accelerations(&TARGET, &exact, &DEFAULTS);
    assert!(a[0].abs() < 1e-12 && a[1].abs() < 1e-12, "{a:?}");
    // Without the torque the target is no equilibrium.
    let a = accelerations(&TARGET, &[0.0, 0.0], &DEFAULTS);
    assert!(a[0].abs() > 1.0);
}

#[test]
fn explicit_euler_is_the_discrete_map_exactly() {
    let u = check::inputs::<P>(50);
    let fmu = check::fmu_run::<P>(Method::Euler, 0.05, &u);
    let dt = 0.05;
    let mut x = [0.1, 0.0, 0.1, 0.0];
    for (k, row) in u.iter().enumerate() {
        let tau = [row[0].clamp(-25.0, 25.0), row[1].clamp(-25.0, 25.0)];
        let [a1, a2] = accelerations(&x, &tau, &DEFAULTS);
        x = [
            x[0] + dt * x[1],
            x[1] + dt * a1,
            x[2] + dt * x[3],
            x[3] + dt * a2,
        ];
        assert_eq!(fmu[k + 1], x.to_vec(), "step {k}");
    }
}

#[test]
fn rk4_is_fourth_order_and_euler_first() {
    let u = [5.0, -2.0];
    check::assert_orders::<P>(0.0125, 1.0, &u, check::RK4_ORDER, check::EULER_ORDER);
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
    let _ = P::ID;
}
