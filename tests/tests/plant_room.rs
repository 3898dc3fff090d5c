//! `room` against plants.md §2.

use fmu::export::{Method, Plant};
use qimpc_integration::check::{self, Spec::*};
use room::Room as P;

#[test]
fn table_matches_plants_md() {
    check::assert_table::<P>(
        &[
            ("T1", State("degC", 18.0)),
            ("T2", State("degC", 20.0)),
            ("T3", State("degC", 23.0)),
            ("P1", Input("W", 0.0, 10.0)),
            ("P2", Input("W", 0.0, 10.0)),
            ("P3", Input("W", 0.0, 10.0)),
            ("R", Param("K/W", 0.5)),
            ("C", Param("J/K", 1.0)),
            ("T_out", Param("degC", 15.0)),
            ("Q_solar", Param("W", 5.0)),
            ("Q_occ", Param("W", 3.0)),
            ("dt", Param("s", 0.1)),
        ],
        20.0,
        0.1,
    );
}

#[test]
fn explicit_euler_is_the_discrete_map_exactly() {
    let u = check::inputs::<P>(200);
    let fmu = check::fmu_run::<P>(Method::Euler, 0.1, &u);
    let (r, c, t_out, q_solar, q_occ, dt) = (0.5, 1.0, 15.0, 5.0, 3.0, 0.1);
    let mut t = [18.0f64, 20.0, 23.0];
    for (k, row) in u.iter().enumerate() {
        for i in 0..3 {
            let p = row[i].clamp(0.0, 10.0);
            t[i] += dt * (((t_out - t[i]) / r + p + q_solar + q_occ) / c);
        }
        assert_eq!(fmu[k + 1], t.to_vec(), "step {k}");
    }
}

#[test]
fn six_watts_hold_every_room_at_22_degc() {
    let mut dx = [1.0; 3];
    P::derivatives(&[22.0; 3], &[6.0; 3], &[0.5, 1.0, 15.0, 5.0, 3.0], &mut dx);
    assert_eq!(dx, [0.0; 3], "22 degC is the equilibrium under 6 W");
    for method in [Method::Euler, Method::Rk4] {
        let x = check::fmu_run::<P>(method, 0.1, &vec![vec![6.0; 3]; 200]);
        for (i, t) in x[200].iter().enumerate() {
            assert!((t - 22.0).abs() < 1e-12, "{method:?}: T{} = {t}", i + 1);
        }
        // ... and not before it has had time to settle.
        assert!((x[1][0] - 22.0).abs() > 0.1);
    }
}

#[test]
fn rk4_is_fourth_order_and_euler_first() {
    let u = [2.0, 6.0, 9.0];
    check::assert_orders::<P>(0.1, 2.0, &u, check::RK4_ORDER, check::EULER_ORDER);
}

#[test]
fn the_library_runs_the_plants_rust_integration() {
    check::assert_library_runs_the_rust_integration::<P>(0.1, 50);
}

#[test]
fn fmpy_agrees_with_the_rust_integration() {
    check::assert_fmpy_agrees::<P>(Method::Euler, 200);
    check::assert_fmpy_agrees::<P>(Method::Rk4, 50);
}

#[test]
fn the_description_is_deterministic() {
    check::assert_description_is_deterministic::<P>();
}
