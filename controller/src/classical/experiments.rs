//! The five experiments of `docs/plants.md` in closed form: each plant's
//! explicit-Euler map at its default dt (one substep per control step,
//! dt = stepSize), default start and parameters, bounds, stage cost and
//! number of steps T = stopTime / stepSize. The vehicle runs on the straight
//! road (kappa = 0).
//!
//! These stand in for the plant FMUs where a test, a benchmark or the report
//! needs a plant without loading one; the FMUs implement the same equations.

use crate::cost::QuadraticCost;
use crate::model::FnModel;

/// The Euler map of one plant, x_{k+1} = f(x_k, u_k).
pub type StepFn = fn(&[f64], &[f64]) -> Vec<f64>;

/// One experiment: plant, start, bounds, cost and length.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// Experiment id (`tracking`, `room`, `vehicle`, `pendulum`,
    /// `double_pendulum`).
    pub id: &'static str,
    /// State names, in order.
    pub states: &'static [&'static str],
    /// Control names, in order.
    pub controls: &'static [&'static str],
    /// The plant's default start x_0.
    pub x0: Vec<f64>,
    /// Lower control bounds (the FMU inputs' min).
    pub u_min: Vec<f64>,
    /// Upper control bounds (the FMU inputs' max).
    pub u_max: Vec<f64>,
    /// The stage cost.
    pub cost: QuadraticCost,
    /// Control steps T of the default experiment.
    pub steps: usize,
    /// Communication step (= the Euler step), seconds.
    pub dt: f64,
    /// The Euler map.
    pub f: StepFn,
}

/// The ids of the five experiments, in the order of `docs/plants.md`.
pub const IDS: [&str; 5] = ["tracking", "room", "vehicle", "pendulum", "double_pendulum"];

fn cost(target: &[f64], q: &[f64], r: &[f64], rd: &[f64], lo: &[f64], hi: &[f64]) -> QuadraticCost {
    QuadraticCost {
        target: target.to_vec(),
        q: q.to_vec(),
        r: r.to_vec(),
        rd: rd.to_vec(),
        u_scale: lo
            .iter()
            .zip(hi)
            .map(|(a, b)| a.abs().max(b.abs()))
            .collect(),
    }
}

fn tracking(x: &[f64], u: &[f64]) -> Vec<f64> {
    let (alpha, dt) = (0.1, 1.0);
    (0..3).map(|i| x[i] + dt * alpha * (u[i] - x[i])).collect()
}

fn room(x: &[f64], u: &[f64]) -> Vec<f64> {
    let (r, c, t_out, q_solar, q_occ, dt) = (0.5, 1.0, 15.0, 5.0, 3.0, 0.1);
    (0..3)
        .map(|i| x[i] + dt * ((t_out - x[i]) / r + u[i] + q_solar + q_occ) / c)
        .collect()
}

fn vehicle(x: &[f64], u: &[f64]) -> Vec<f64> {
    let (m, l, g, cd, rho, a, cr, dt) = (1500.0, 2.5, 9.81, 0.3, 1.225, 2.5, 0.01, 0.1);
    let (s, v, y, psi) = (x[0], x[1], x[2], x[3]);
    let (f, delta) = (u[0], u[1]);
    let kappa = 0.0; // straight road: kappa0 = kappa_amp = 0
    let dv = (f - 0.5 * cd * rho * a * v * v.abs() - cr * m * g * (v / 0.01).tanh()) / m;
    vec![
        s + dt * v * psi.cos(),
        v + dt * dv,
        y + dt * v * psi.sin(),
        psi + dt * (v * delta.tan() / l - kappa * v),
    ]
}

fn pendulum(x: &[f64], u: &[f64]) -> Vec<f64> {
    let (m, l, g, b, dt) = (1.0, 1.0, 9.81, 0.0, 0.05);
    let (th, om) = (x[0], x[1]);
    let dom = -(g / l) * th.sin() + (u[0] - b * om) / (m * l * l);
    vec![th + dt * om, om + dt * dom]
}

fn double_pendulum(x: &[f64], u: &[f64]) -> Vec<f64> {
    let (m1, m2, l1, l2, g, dt) = (1.0, 1.0, 1.0, 1.0, 9.81, 0.05);
    let (t1, w1, t2, w2) = (x[0], x[1], x[2], x[3]);
    let (sd, cdl) = ((t1 - t2).sin(), (t1 - t2).cos());
    let m11 = (m1 + m2) * l1 * l1;
    let m12 = m2 * l1 * l2 * cdl;
    let m22 = m2 * l2 * l2;
    let c1 = m2 * l1 * l2 * sd * w2 * w2 + (m1 + m2) * g * l1 * t1.sin();
    let c2 = -m2 * l1 * l2 * sd * w1 * w1 + m2 * g * l2 * t2.sin();
    let (r1, r2) = (u[0] - c1, u[1] - c2);
    let det = m11 * m22 - m12 * m12;
    let a1 = (m22 * r1 - m12 * r2) / det;
    let a2 = (m11 * r2 - m12 * r1) / det;
    vec![t1 + dt * w1, w1 + dt * a1, t2 + dt * w2, w2 + dt * a2]
}

impl Experiment {
    /// The experiment with this id, or `None`.
    pub fn get(id: &str) -> Option<Experiment> {
        let e = match id {
            "tracking" => {
                let (lo, hi) = (vec![-1.0; 3], vec![1.0; 3]);
                Experiment {
                    id: "tracking",
                    states: &["x1", "x2", "x3"],
                    controls: &["u1", "u2", "u3"],
                    x0: vec![0.0; 3],
                    cost: cost(&[0.6, -0.4, 0.8], &[1.0; 3], &[0.0; 3], &[0.0; 3], &lo, &hi),
                    u_min: lo,
                    u_max: hi,
                    steps: 50,
                    dt: 1.0,
                    f: tracking,
                }
            }
            "room" => {
                let (lo, hi) = (vec![0.0; 3], vec![10.0; 3]);
                Experiment {
                    id: "room",
                    states: &["T1", "T2", "T3"],
                    controls: &["P1", "P2", "P3"],
                    x0: vec![18.0, 20.0, 23.0],
                    cost: cost(&[22.0; 3], &[1.0; 3], &[0.01; 3], &[0.005; 3], &lo, &hi),
                    u_min: lo,
                    u_max: hi,
                    steps: 200,
                    dt: 0.1,
                    f: room,
                }
            }
            "vehicle" => {
                let (lo, hi) = (vec![-3000.0, -0.5], vec![3000.0, 0.5]);
                Experiment {
                    id: "vehicle",
                    states: &["s", "v", "y", "psi"],
                    controls: &["F", "delta"],
                    x0: vec![0.0, 10.0, 1.0, 0.0],
                    cost: cost(
                        &[0.0; 4],
                        &[0.0, 0.0, 1.0, 1.0],
                        &[0.1, 0.1],
                        &[0.01, 0.01],
                        &lo,
                        &hi,
                    ),
                    u_min: lo,
                    u_max: hi,
                    steps: 60,
                    dt: 0.1,
                    f: vehicle,
                }
            }
            "pendulum" => {
                let (lo, hi) = (vec![-2.0], vec![2.0]);
                Experiment {
                    id: "pendulum",
                    states: &["theta", "omega"],
                    controls: &["tau"],
                    x0: vec![1.0, 0.0],
                    cost: cost(&[0.0; 2], &[1.0; 2], &[0.05], &[0.0], &lo, &hi),
                    u_min: lo,
                    u_max: hi,
                    steps: 50,
                    dt: 0.05,
                    f: pendulum,
                }
            }
            "double_pendulum" => {
                let (lo, hi) = (vec![-25.0; 2], vec![25.0; 2]);
                Experiment {
                    id: "double_pendulum",
                    states: &["theta1", "omega1", "theta2", "omega2"],
                    controls: &["tau1", "tau2"],
                    x0: vec![0.1, 0.0, 0.1, 0.0],
                    cost: cost(
                        &[0.79, 0.0, 0.52, 0.0],
                        &[1.0; 4],
                        &[0.1; 2],
                        &[0.0; 2],
                        &lo,
                        &hi,
                    ),
                    u_min: lo,
                    u_max: hi,
                    steps: 50,
                    dt: 0.05,
                    f: double_pendulum,
                }
            }
            _ => return None,
        };
        Some(e)
    }

    /// All five, in the order of [`IDS`].
    pub fn all() -> Vec<Experiment> {
        IDS.iter().filter_map(|id| Experiment::get(id)).collect()
    }

    /// A fresh model of the plant at its default start.
    pub fn model(&self) -> FnModel<StepFn> {
        FnModel::new(self.f, self.x0.clone(), self.states, self.controls)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_id_resolves_with_consistent_sizes() {
        for e in Experiment::all() {
            let (n, m) = (e.states.len(), e.controls.len());
            assert_eq!(e.x0.len(), n, "{}", e.id);
            assert_eq!(e.cost.target.len(), n, "{}", e.id);
            assert_eq!(e.u_min.len(), m, "{}", e.id);
            assert_eq!((e.f)(&e.x0, &e.u_min).len(), n, "{}", e.id);
        }
        assert!(Experiment::get("nope").is_none());
    }

    #[test]
    fn room_needs_six_watts_to_hold_22() {
        let e = Experiment::get("room").unwrap();
        let x = (e.f)(&[22.0; 3], &[6.0; 3]);
        assert!(x.iter().all(|t| (t - 22.0).abs() < 1e-12), "{x:?}");
    }

    #[test]
    fn double_pendulum_holding_torque_matches_plants_md() {
        // At the target at rest, tau = c(q, 0) = ((m1+m2) g l1 sin t1, m2 g l2 sin t2).
        let e = Experiment::get("double_pendulum").unwrap();
        let tau = [2.0 * 9.81 * 0.79f64.sin(), 9.81 * 0.52f64.sin()];
        assert!((tau[0] - 13.94).abs() < 0.01 && (tau[1] - 4.87).abs() < 0.01);
        let x = (e.f)(&e.cost.target, &tau);
        for (a, b) in x.iter().zip(&e.cost.target) {
            assert!((a - b).abs() < 1e-12, "{x:?}");
        }
    }
}
