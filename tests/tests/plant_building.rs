//! The `building<N>` family against plants.md §6: the tables, the discrete
//! map of explicit Euler written out here, the steady state at 22 degC,
//! fmpy's validation and simulation of the four packaged FMUs.

use building::{Building, solar_gain, start_temperature};
use fmu::export::{Method, Plant};
use qimpc_integration::check::{self, Spec};
use qimpc_integration::{BUILDINGS, assert_fmpy_validates, fmu_file};

fn assert_table<const N: usize>() {
    let mut names = Vec::new();
    for i in 1..=N {
        names.push((
            format!("T{i}"),
            Spec::State("degC", start_temperature(i - 1)),
        ));
    }
    for i in 1..=N {
        names.push((format!("P{i}"), Spec::Input("W", 0.0, 10.0)));
    }
    for (p, unit, v) in [
        ("R", "K/W", 0.5),
        ("R_c", "K/W", 1.0),
        ("C", "J/K", 1.0),
        ("T_out", "degC", 15.0),
        ("Q_solar", "W", 5.0),
        ("Q_occ", "W", 3.0),
        ("dt", "s", 0.1),
    ] {
        names.push((p.to_string(), Spec::Param(unit, v)));
    }
    let rows: Vec<(&str, Spec)> = names.iter().map(|(n, s)| (n.as_str(), *s)).collect();
    check::assert_table::<Building<N>>(&rows, 20.0, 0.1);
}

#[test]
fn tables_match_plants_md() {
    assert_table::<3>();
    assert_table::<8>();
    assert_table::<16>();
    assert_table::<24>();
    let starts: Vec<f64> = (0..6).map(start_temperature).collect();
    assert_eq!(starts, [17.0, 19.0, 21.0, 23.0, 17.0, 19.0]);
}

/// The equations of plants.md §6, written out independently of the crate.
fn euler_step(t: &mut [f64], p: &[f64]) {
    let n = t.len();
    let (r, r_c, c, t_out, q_solar, q_occ, dt) = (0.5, 1.0, 1.0, 15.0, 5.0, 3.0, 0.1);
    let old = t.to_vec();
    for i in 0..n {
        let qs = q_solar * (1.0 + 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).sin());
        let left = if i > 0 {
            (old[i - 1] - old[i]) / r_c
        } else {
            0.0
        };
        let right = if i + 1 < n {
            (old[i + 1] - old[i]) / r_c
        } else {
            0.0
        };
        let q = (t_out - old[i]) / r + left + right + p[i].clamp(0.0, 10.0) + qs + q_occ;
        t[i] = old[i] + dt * q / c;
    }
}

fn assert_euler_map<const N: usize>() {
    let u = check::inputs::<Building<N>>(200);
    let fmu = check::fmu_run::<Building<N>>(Method::Euler, 0.1, &u);
    let mut t: Vec<f64> = (0..N).map(start_temperature).collect();
    for (k, row) in u.iter().enumerate() {
        euler_step(&mut t, row);
        for (i, (a, b)) in fmu[k + 1].iter().zip(&t).enumerate() {
            assert!(
                (a - b).abs() < 1e-12,
                "building{N} step {k} T{}: {a} vs {b}",
                i + 1
            );
        }
    }
}

#[test]
fn explicit_euler_is_the_discrete_map_of_plants_md() {
    assert_euler_map::<3>();
    assert_euler_map::<8>();
    assert_euler_map::<24>();
}

#[test]
fn eleven_watts_less_the_solar_gain_hold_every_zone_at_22_degc() {
    const N: usize = 16;
    let u: Vec<f64> = (0..N).map(|i| 11.0 - solar_gain(5.0, i, N)).collect();
    assert!(
        u.iter().all(|p| (3.5 - 1e-12..=8.5 + 1e-12).contains(p)),
        "{u:?}"
    );
    for method in [Method::Euler, Method::Rk4] {
        let x = check::fmu_run::<Building<N>>(method, 0.1, &vec![u.clone(); 200]);
        for (i, t) in x[200].iter().enumerate() {
            assert!((t - 22.0).abs() < 1e-6, "{method:?}: T{} = {t}", i + 1);
        }
        // the facades differ: the same power everywhere does not hold 22
        let same = check::fmu_run::<Building<N>>(method, 0.1, &vec![vec![6.0; N]; 200]);
        assert!((same[200][0] - same[200][N / 4]).abs() > 0.5);
    }
}

#[test]
fn fmpy_validate_finds_no_problems_and_fmpy_agrees_with_the_rust_integration() {
    for id in BUILDINGS {
        let fmu = fmu_file(id);
        assert_fmpy_validates(&fmu, id);
    }
    check::assert_fmpy_agrees::<Building<3>>(Method::Euler, 30);
    check::assert_fmpy_agrees::<Building<24>>(Method::Rk4, 30);
}

#[test]
fn descriptions_are_deterministic_and_name_the_model() {
    check::assert_description_is_deterministic::<Building<8>>();
    assert_eq!(Building::<16>::ID, "building16");
}
