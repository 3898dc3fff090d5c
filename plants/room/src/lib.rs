//! `room`: energy-efficient climate of three rooms (paper §4.2, plants.md §2).
//!
//! `C dT_i/dt = (T_out - T_i) / R + P_i + Q_solar + Q_occ`, i = 1, 2, 3.
//! With the defaults, P = 6 W holds every room at 22 degC.
#![deny(missing_docs)]

use fmu::export::{Plant, Variability::*, Variable};

/// The three-room building.
pub struct Room;

impl Plant for Room {
    const ID: &'static str = "room";
    const DESCRIPTION: &'static str =
        "Three rooms: C dT_i/dt = (T_out - T_i)/R + P_i + Q_solar + Q_occ (QI-MPC paper 4.2)";
    const VARIABLES: &'static [Variable] = &[
        Variable::state("T1", "degC", 18.0, "temperature of room 1"),
        Variable::state("T2", "degC", 20.0, "temperature of room 2"),
        Variable::state("T3", "degC", 23.0, "temperature of room 3"),
        Variable::input("P1", "W", 0.0, 10.0, "heating power in room 1"),
        Variable::input("P2", "W", 0.0, 10.0, "heating power in room 2"),
        Variable::input("P3", "W", 0.0, 10.0, "heating power in room 3"),
        Variable::parameter("R", "K/W", 0.5, Fixed, "thermal resistance to the outside"),
        Variable::parameter("C", "J/K", 1.0, Fixed, "heat capacity of a room"),
        Variable::parameter("T_out", "degC", 15.0, Tunable, "outside temperature"),
        Variable::parameter("Q_solar", "W", 5.0, Tunable, "solar gain per room"),
        Variable::parameter("Q_occ", "W", 3.0, Tunable, "occupancy gain per room"),
    ];
    const DT: f64 = 0.1;
    const STOP_TIME: f64 = 20.0;
    const STEP_SIZE: f64 = 0.1;

    fn derivatives(x: &[f64], u: &[f64], p: &[f64], dx: &mut [f64]) {
        let (r, c, t_out, q_solar, q_occ) = (p[0], p[1], p[2], p[3], p[4]);
        for i in 0..3 {
            dx[i] = ((t_out - x[i]) / r + u[i] + q_solar + q_occ) / c;
        }
    }
}

fmu::export_fmu!(Room);
