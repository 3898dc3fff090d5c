//! `building<N>`: N thermal zones in a row, coupled through walls, with
//! facades that differ (plants.md §6, the scale family beyond the paper).
//!
//! ```text
//! C dT_i/dt = (T_out - T_i)/R + (T_{i-1} - T_i)/R_c + (T_{i+1} - T_i)/R_c
//!             + P_i + Q_solar,i + Q_occ
//! Q_solar,i = Q_solar (1 + 0.5 sin(2 pi (i - 1)/N))
//! ```
//!
//! with no wall term past either end.
//!
//! One const-generic [`Plant`], `Building<N>`; the FMUs `building3`,
//! `building8`, `building16` and `building24` are the four one-line example
//! targets of this crate (`src/fmus/`), each `export_fmu!(Building<N>)`.
#![deny(missing_docs)]

use fmu::export::{Plant, Variability, Variable};

/// The largest N with names in the table (`T1`..`T24`, `P1`..`P24`).
pub const MAX_ZONES: usize = 24;

/// The N for which the family is packaged.
pub const PACKAGED: [usize; 4] = [3, 8, 16, 24];

/// Number of plant parameters after the states and inputs.
const N_PARAMS: usize = 6;

const T_NAMES: [&str; MAX_ZONES] = [
    "T1", "T2", "T3", "T4", "T5", "T6", "T7", "T8", "T9", "T10", "T11", "T12", "T13", "T14", "T15",
    "T16", "T17", "T18", "T19", "T20", "T21", "T22", "T23", "T24",
];
const P_NAMES: [&str; MAX_ZONES] = [
    "P1", "P2", "P3", "P4", "P5", "P6", "P7", "P8", "P9", "P10", "P11", "P12", "P13", "P14", "P15",
    "P16", "P17", "P18", "P19", "P20", "P21", "P22", "P23", "P24",
];

/// N zones in a row (plants.md §6).
pub struct Building<const N: usize>;

/// Start temperature of zone i (0-based): 17, 19, 21, 23, 17, ... degC.
pub const fn start_temperature(i: usize) -> f64 {
    17.0 + 2.0 * (i % 4) as f64
}

/// Solar gain of zone i (0-based) of N for the mean gain `q_solar`.
pub fn solar_gain(q_solar: f64, i: usize, n: usize) -> f64 {
    q_solar * (1.0 + 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).sin())
}

const fn table(n: usize) -> [Variable; 2 * MAX_ZONES + N_PARAMS] {
    assert!(n >= 1 && n <= MAX_ZONES, "building<N>: N must be in 1..=24");
    let filler = Variable::parameter("", "", 0.0, Variability::Fixed, "");
    let mut t = [filler; 2 * MAX_ZONES + N_PARAMS];
    let mut i = 0;
    while i < n {
        t[i] = Variable::state(
            T_NAMES[i],
            "degC",
            start_temperature(i),
            "temperature of a zone",
        )
        .with_nominal(20.0);
        t[n + i] = Variable::input(P_NAMES[i], "W", 0.0, 10.0, "heating power in a zone");
        i += 1;
    }
    let p = 2 * n;
    use Variability::{Fixed, Tunable};
    t[p] = Variable::parameter("R", "K/W", 0.5, Fixed, "thermal resistance to the outside");
    t[p + 1] = Variable::parameter(
        "R_c",
        "K/W",
        1.0,
        Fixed,
        "thermal resistance of a wall between zones",
    );
    t[p + 2] = Variable::parameter("C", "J/K", 1.0, Fixed, "heat capacity of a zone");
    t[p + 3] = Variable::parameter("T_out", "degC", 15.0, Tunable, "outside temperature");
    t[p + 4] = Variable::parameter("Q_solar", "W", 5.0, Tunable, "mean solar gain per zone");
    t[p + 5] = Variable::parameter("Q_occ", "W", 3.0, Tunable, "occupancy gain per zone");
    t
}

impl<const N: usize> Building<N> {
    const TABLE: &'static [Variable; 2 * MAX_ZONES + N_PARAMS] = &table(N);
}

impl<const N: usize> Plant for Building<N> {
    const ID: &'static str = match N {
        3 => "building3",
        8 => "building8",
        16 => "building16",
        24 => "building24",
        _ => panic!("building<N> is packaged for N in 3, 8, 16, 24"),
    };
    const DESCRIPTION: &'static str = match N {
        3 => "3 zones in a row, wall coupling, differing facades (plants.md 6)",
        8 => "8 zones in a row, wall coupling, differing facades (plants.md 6)",
        16 => "16 zones in a row, wall coupling, differing facades (plants.md 6)",
        24 => "24 zones in a row, wall coupling, differing facades (plants.md 6)",
        _ => panic!("building<N> is packaged for N in 3, 8, 16, 24"),
    };
    const VARIABLES: &'static [Variable] = Self::TABLE.split_at(2 * N + N_PARAMS).0;
    const DT: f64 = 0.1;
    const STOP_TIME: f64 = 20.0;
    const STEP_SIZE: f64 = 0.1;

    fn derivatives(x: &[f64], u: &[f64], p: &[f64], dx: &mut [f64]) {
        let (r, r_c, c, t_out, q_solar, q_occ) = (p[0], p[1], p[2], p[3], p[4], p[5]);
        for i in 0..N {
            let mut q = (t_out - x[i]) / r + u[i] + solar_gain(q_solar, i, N) + q_occ;
            if i > 0 {
                q += (x[i - 1] - x[i]) / r_c;
            }
            if i + 1 < N {
                q += (x[i + 1] - x[i]) / r_c;
            }
            dx[i] = q / c;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rhs<const N: usize>(x: &[f64], u: &[f64]) -> Vec<f64> {
        let p: Vec<f64> = Building::<N>::VARIABLES[2 * N..]
            .iter()
            .map(|v| v.start)
            .collect();
        let mut dx = vec![0.0; N];
        Building::<N>::derivatives(x, u, &p, &mut dx);
        dx
    }

    #[test]
    fn tables_list_n_states_n_inputs_and_six_parameters() {
        fn check<const N: usize>() {
            let v = Building::<N>::VARIABLES;
            assert_eq!(v.len(), 2 * N + 6, "{}", Building::<N>::ID);
            assert_eq!(v[N - 1].name, format!("T{N}"));
            assert_eq!(v[2 * N - 1].name, format!("P{N}"));
            assert_eq!(v[2 * N].name, "R");
            assert_eq!(v[2 * N + 5].name, "Q_occ");
            assert_eq!(v[4 % N].start, start_temperature(4 % N));
        }
        check::<3>();
        check::<8>();
        check::<16>();
        check::<24>();
        assert_eq!(Building::<24>::ID, "building24");
    }

    #[test]
    fn at_the_target_the_walls_carry_nothing_and_p_is_11_minus_the_solar_gain() {
        let x = vec![22.0; 8];
        let u: Vec<f64> = (0..8).map(|i| 11.0 - solar_gain(5.0, i, 8)).collect();
        for (i, d) in rhs::<8>(&x, &u).iter().enumerate() {
            assert!(d.abs() < 1e-12, "zone {i}: {d}");
        }
        assert!(u.iter().all(|p| (3.5 - 1e-12..=8.5 + 1e-12).contains(p)));
    }

    #[test]
    fn a_warm_neighbour_heats_through_the_wall_and_the_ends_have_one_wall() {
        let u = vec![0.0; 3];
        let base = rhs::<3>(&[20.0, 20.0, 20.0], &u);
        let warm = rhs::<3>(&[20.0, 21.0, 20.0], &u);
        assert!((warm[0] - base[0] - 1.0).abs() < 1e-12);
        assert!((warm[2] - base[2] - 1.0).abs() < 1e-12);
        // zone 2 loses 1 K/(K/W) to the outside and 1 to each wall
        assert!((warm[1] - base[1] + 2.0 + 2.0).abs() < 1e-12);
    }
}
