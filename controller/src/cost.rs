//! The stage cost of `docs/plants.md`, which for all five plants is a
//! diagonal quadratic:
//!
//! j(x, u, du) = sum_i q_i (x_i - x*_i)^2
//!             + sum_j r_j (u_j / s_j)^2 + sum_j rd_j (du_j / s_j)^2
//!
//! with s_j = max(|u_min_j|, |u_max_j|) (algorithm.md §4). The state term
//! alone is s(x), used for the terminal weight.

use serde::{Deserialize, Serialize};

/// A diagonal quadratic stage cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QuadraticCost {
    /// Target state x*.
    pub target: Vec<f64>,
    /// State weights q_i (0 for a state that does not count).
    pub q: Vec<f64>,
    /// Control weights r_j on u_j / s_j.
    pub r: Vec<f64>,
    /// Control-rate weights rd_j on du_j / s_j.
    pub rd: Vec<f64>,
    /// Control scales s_j = max(|u_min_j|, |u_max_j|).
    pub u_scale: Vec<f64>,
}

/// The gradient of one stage cost.
#[derive(Debug, Clone, PartialEq)]
pub struct StageGradient {
    /// dj/dx.
    pub dx: Vec<f64>,
    /// dj/du (the explicit u term only).
    pub du: Vec<f64>,
    /// dj/d(du), the rate term.
    pub ddu: Vec<f64>,
}

impl QuadraticCost {
    /// The state term s(x) = sum_i q_i (x_i - x*_i)^2.
    pub fn state_term(&self, x: &[f64]) -> f64 {
        x.iter()
            .zip(&self.target)
            .zip(&self.q)
            .map(|((x, t), q)| q * (x - t) * (x - t))
            .sum()
    }

    /// j(x, u, du).
    pub fn stage(&self, x: &[f64], u: &[f64], du: &[f64]) -> f64 {
        let mut j = self.state_term(x);
        for k in 0..u.len() {
            let s = self.u_scale[k];
            j += self.r[k] * (u[k] / s).powi(2) + self.rd[k] * (du[k] / s).powi(2);
        }
        j
    }

    /// The gradient of j(x, u, du) in x, u and du.
    pub fn gradient(&self, x: &[f64], u: &[f64], du: &[f64]) -> StageGradient {
        StageGradient {
            dx: self.state_gradient(x),
            du: (0..u.len())
                .map(|k| 2.0 * self.r[k] * u[k] / self.u_scale[k].powi(2))
                .collect(),
            ddu: (0..u.len())
                .map(|k| 2.0 * self.rd[k] * du[k] / self.u_scale[k].powi(2))
                .collect(),
        }
    }

    /// ds/dx.
    pub fn state_gradient(&self, x: &[f64]) -> Vec<f64> {
        x.iter()
            .zip(&self.target)
            .zip(&self.q)
            .map(|((x, t), q)| 2.0 * q * (x - t))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn room() -> QuadraticCost {
        QuadraticCost {
            target: vec![22.0; 3],
            q: vec![1.0; 3],
            r: vec![0.01; 3],
            rd: vec![0.005; 3],
            u_scale: vec![10.0; 3],
        }
    }

    #[test]
    fn room_cost_matches_plants_md() {
        let c = room();
        let j = c.stage(&[18.0, 20.0, 23.0], &[5.0, 0.0, 10.0], &[5.0, 0.0, 10.0]);
        let expect = 16.0 + 4.0 + 1.0 + 0.01 * (0.25 + 1.0) + 0.005 * (0.25 + 1.0);
        assert!((j - expect).abs() < 1e-12, "{j} vs {expect}");
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let c = room();
        let (x, u, du) = ([18.0, 20.0, 23.0], [5.0, 1.0, 9.0], [0.5, -1.0, 2.0]);
        let g = c.gradient(&x, &u, &du);
        let h = 1e-6;
        for i in 0..3 {
            let mut xp = x;
            xp[i] += h;
            let mut xm = x;
            xm[i] -= h;
            let fd = (c.stage(&xp, &u, &du) - c.stage(&xm, &u, &du)) / (2.0 * h);
            assert!((fd - g.dx[i]).abs() < 1e-6);
            let mut up = u;
            up[i] += h;
            let mut um = u;
            um[i] -= h;
            let fd = (c.stage(&x, &up, &du) - c.stage(&x, &um, &du)) / (2.0 * h);
            assert!((fd - g.du[i]).abs() < 1e-6);
            let mut dp = du;
            dp[i] += h;
            let mut dm = du;
            dm[i] -= h;
            let fd = (c.stage(&x, &u, &dp) - c.stage(&x, &u, &dm)) / (2.0 * h);
            assert!((fd - g.ddu[i]).abs() < 1e-6);
        }
    }
}
