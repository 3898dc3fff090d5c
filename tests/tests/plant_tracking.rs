//! `tracking` against plants.md §1.

use fmu::export::Method;
use qimpc_integration::check::{self, Spec::*};
use tracking::Tracking as P;

#[test]
fn table_matches_plants_md() {
    check::assert_table::<P>(
        &[
            ("x1", State("1", 0.0)),
            ("x2", State("1", 0.0)),
            ("x3", State("1", 0.0)),
            ("u1", Input("1", -1.0, 1.0)),
            ("u2", Input("1", -1.0, 1.0)),
            ("u3", Input("1", -1.0, 1.0)),
            ("alpha", Param("1/s", 0.1)),
            ("dt", Param("s", 1.0)),
        ],
        50.0,
        1.0,
    );
}

#[test]
fn explicit_euler_is_the_papers_map_exactly() {
    let u = check::inputs::<P>(50);
    let fmu = check::fmu_run::<P>(Method::Euler, 1.0, &u);
    let alpha = 0.1;
    let mut x = [0.0f64; 3];
    for (k, row) in u.iter().enumerate() {
        for i in 0..3 {
            let ui = row[i].clamp(-1.0, 1.0);
            x[i] += alpha * (ui - x[i]); // x(t+1) = x(t) + alpha [u(t) - x(t)]
        }
        let bits: Vec<u64> = fmu[k + 1].iter().map(|v| v.to_bits()).collect();
        assert_eq!(bits, x.map(f64::to_bits).to_vec(), "step {k}");
    }
}

#[test]
fn rk4_is_fourth_order_and_euler_first() {
    let u = [0.8, -0.3, 0.5];
    check::assert_orders::<P>(1.0, 8.0, &u, 3.8..4.2, 0.9..1.1);
}

#[test]
fn the_library_runs_the_plants_rust_integration() {
    check::assert_library_runs_the_rust_integration::<P>(1.0, 20);
}

#[test]
fn fmpy_agrees_with_the_rust_integration() {
    check::assert_fmpy_agrees::<P>(Method::Euler, 50);
    check::assert_fmpy_agrees::<P>(Method::Rk4, 10);
}

#[test]
fn the_description_is_deterministic() {
    check::assert_description_is_deterministic::<P>();
}
