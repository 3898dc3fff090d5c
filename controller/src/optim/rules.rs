//! The three update rules.

use super::{Clip, Optimizer, Schedule, pack_state, unpack_state};

/// Clips a copy of the gradient.
fn clipped(clip: &Clip, grad: &[f64]) -> Vec<f64> {
    let mut g = grad.to_vec();
    clip.apply(&mut g);
    g
}

/// Gradient descent with momentum, as PennyLane's `MomentumOptimizer`:
/// a <- m a + lr_k g; theta <- theta - a.
#[derive(Debug, Clone)]
pub struct Sgd {
    momentum: f64,
    schedule: Schedule,
    clip: Clip,
    velocity: Vec<f64>,
    k: u64,
}

impl Sgd {
    /// For `n` parameters.
    pub fn new(n: usize, momentum: f64, schedule: Schedule, clip: Clip) -> Self {
        Self {
            momentum,
            schedule,
            clip,
            velocity: vec![0.0; n],
            k: 0,
        }
    }
}

impl Optimizer for Sgd {
    fn step(&mut self, theta: &mut [f64], grad: &[f64]) {
        let g = clipped(&self.clip, grad);
        let lr = self.schedule.at(self.k);
        for ((t, a), g) in theta.iter_mut().zip(&mut self.velocity).zip(&g) {
            *a = self.momentum * *a + lr * g;
            *t -= *a;
        }
        self.k += 1;
    }
    fn steps(&self) -> u64 {
        self.k
    }
    fn reset(&mut self) {
        self.velocity.iter_mut().for_each(|a| *a = 0.0);
        self.k = 0;
    }
    fn save_state(&self) -> Vec<f64> {
        pack_state(self.k, &[&self.velocity])
    }
    fn restore_state(&mut self, state: &[f64]) -> Result<(), String> {
        unpack_state(state, &mut self.k, &mut [&mut self.velocity])
    }
}

/// Adam, as PennyLane's `AdamOptimizer`: with t = k + 1,
/// m <- b1 m + (1 - b1) g, v <- b2 v + (1 - b2) g^2,
/// theta <- theta - lr_k sqrt(1 - b2^t) / (1 - b1^t) m / (sqrt(v) + eps).
#[derive(Debug, Clone)]
pub struct Adam {
    beta1: f64,
    beta2: f64,
    eps: f64,
    schedule: Schedule,
    clip: Clip,
    m: Vec<f64>,
    v: Vec<f64>,
    k: u64,
}

impl Adam {
    /// For `n` parameters.
    pub fn new(n: usize, beta1: f64, beta2: f64, eps: f64, schedule: Schedule, clip: Clip) -> Self {
        Self {
            beta1,
            beta2,
            eps,
            schedule,
            clip,
            m: vec![0.0; n],
            v: vec![0.0; n],
            k: 0,
        }
    }
}

impl Optimizer for Adam {
    fn step(&mut self, theta: &mut [f64], grad: &[f64]) {
        let g = clipped(&self.clip, grad);
        let t = (self.k + 1) as i32;
        let lr = self.schedule.at(self.k) * (1.0 - self.beta2.powi(t)).sqrt()
            / (1.0 - self.beta1.powi(t));
        for i in 0..theta.len() {
            self.m[i] = self.beta1 * self.m[i] + (1.0 - self.beta1) * g[i];
            self.v[i] = self.beta2 * self.v[i] + (1.0 - self.beta2) * g[i] * g[i];
            theta[i] -= lr * self.m[i] / (self.v[i].sqrt() + self.eps);
        }
        self.k += 1;
    }
    fn steps(&self) -> u64 {
        self.k
    }
    fn reset(&mut self) {
        self.m.iter_mut().for_each(|a| *a = 0.0);
        self.v.iter_mut().for_each(|a| *a = 0.0);
        self.k = 0;
    }
    fn save_state(&self) -> Vec<f64> {
        pack_state(self.k, &[&self.m, &self.v])
    }
    fn restore_state(&mut self, state: &[f64]) -> Result<(), String> {
        unpack_state(state, &mut self.k, &mut [&mut self.m, &mut self.v])
    }
}

/// RMSprop, as PennyLane's `RMSPropOptimizer`:
/// a <- d a + (1 - d) g^2; theta <- theta - lr_k g / sqrt(a + eps).
#[derive(Debug, Clone)]
pub struct RmsProp {
    decay: f64,
    eps: f64,
    schedule: Schedule,
    clip: Clip,
    acc: Vec<f64>,
    k: u64,
}

impl RmsProp {
    /// For `n` parameters.
    pub fn new(n: usize, decay: f64, eps: f64, schedule: Schedule, clip: Clip) -> Self {
        Self {
            decay,
            eps,
            schedule,
            clip,
            acc: vec![0.0; n],
            k: 0,
        }
    }
}

impl Optimizer for RmsProp {
    fn step(&mut self, theta: &mut [f64], grad: &[f64]) {
        let g = clipped(&self.clip, grad);
        let lr = self.schedule.at(self.k);
        for ((t, a), g) in theta.iter_mut().zip(&mut self.acc).zip(&g) {
            *a = self.decay * *a + (1.0 - self.decay) * g * g;
            *t -= lr * g / (*a + self.eps).sqrt();
        }
        self.k += 1;
    }
    fn steps(&self) -> u64 {
        self.k
    }
    fn reset(&mut self) {
        self.acc.iter_mut().for_each(|a| *a = 0.0);
        self.k = 0;
    }
    fn save_state(&self) -> Vec<f64> {
        pack_state(self.k, &[&self.acc])
    }
    fn restore_state(&mut self, state: &[f64]) -> Result<(), String> {
        unpack_state(state, &mut self.k, &mut [&mut self.acc])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optim::{OptimizerConfig, Rule};

    /// The Rosenbrock-free test problem: f = sum_i c_i (x_i - t_i)^2.
    fn quadratic_grad(x: &[f64]) -> Vec<f64> {
        let (c, t) = ([1.0, 10.0], [3.0, -2.0]);
        (0..2).map(|i| 2.0 * c[i] * (x[i] - t[i])).collect()
    }

    fn minimise(opt: &mut dyn Optimizer, steps: usize) -> Vec<f64> {
        let mut x = vec![0.0, 0.0];
        for _ in 0..steps {
            let g = quadratic_grad(&x);
            opt.step(&mut x, &g);
        }
        x
    }

    #[test]
    fn every_rule_minimises_a_quadratic() {
        let cases = [
            (Rule::Sgd { momentum: 0.5 }, 0.02),
            (Rule::Sgd { momentum: 0.0 }, 0.02),
            (Rule::default(), 0.1),
            (
                Rule::Rmsprop {
                    decay: 0.9,
                    eps: 1e-8,
                },
                0.01,
            ),
        ];
        for (rule, lr) in cases {
            let cfg = OptimizerConfig {
                rule: rule.clone(),
                schedule: Schedule::Power {
                    lr,
                    power: 0.0,
                    floor: 0.0,
                },
                clip: Clip::None,
            };
            let mut opt = cfg.build(2);
            let x = minimise(opt.as_mut(), 3000);
            assert!(
                (x[0] - 3.0).abs() < 1e-2 && (x[1] + 2.0).abs() < 1e-2,
                "{rule:?}: {x:?}"
            );
            assert_eq!(opt.steps(), 3000);
        }
    }

    #[test]
    fn momentum_matches_pennylane_by_hand() {
        // a1 = 0.1 g1; a2 = 0.85 a1 + 0.095 g2 (lr 0.1 * 0.95).
        let sched = Schedule::Exponential {
            lr: 0.1,
            decay: 0.95,
            floor: 0.0,
        };
        let mut opt = Sgd::new(1, 0.85, sched, Clip::Value { max: 0.5 });
        let mut x = [1.0];
        opt.step(&mut x, &[2.0]); // clipped to 0.5
        assert!((x[0] - (1.0 - 0.05)).abs() < 1e-15);
        opt.step(&mut x, &[0.2]);
        let a2 = 0.85 * 0.05 + 0.095 * 0.2;
        assert!((x[0] - (0.95 - a2)).abs() < 1e-15);
        opt.reset();
        assert_eq!(opt.steps(), 0);
    }

    #[test]
    fn adam_first_step_is_lr_times_sign_and_tiny_gradients_barely_move() {
        let mut opt = Adam::new(
            2,
            0.9,
            0.999,
            1e-8,
            Schedule::Constant { lr: 0.05 },
            Clip::None,
        );
        let mut x = [1.0, 1.0];
        opt.step(&mut x, &[1e-3, 2.17e-18]);
        // lr sqrt(1-b2)/(1-b1) * (1-b1) g / (sqrt(1-b2)|g| + eps)
        let lr_t = 0.05 * (0.001f64).sqrt() / 0.1;
        let want0 = 1.0 - lr_t * 0.1 * 1e-3 / ((0.001f64).sqrt() * 1e-3 + 1e-8);
        assert!((x[0] - want0).abs() < 1e-15, "{}", x[0]);
        assert!((x[0] - 0.95).abs() < 1e-4);
        assert!((x[1] - 1.0).abs() < 1e-12 && x[1] < 1.0);
    }

    #[test]
    fn rmsprop_first_step_by_hand() {
        let mut opt = RmsProp::new(1, 0.9, 1e-8, Schedule::Constant { lr: 0.01 }, Clip::None);
        let mut x = [0.0];
        opt.step(&mut x, &[2.0]);
        let want = -0.01 * 2.0 / (0.1f64 * 4.0 + 1e-8).sqrt();
        assert!((x[0] - want).abs() < 1e-15);
    }

    #[test]
    fn a_restored_state_continues_bit_for_bit() {
        let sched = Schedule::Exponential {
            lr: 0.1,
            decay: 0.9,
            floor: 0.0,
        };
        for rule in [
            Rule::Sgd { momentum: 0.7 },
            Rule::default(),
            Rule::Rmsprop {
                decay: 0.9,
                eps: 1e-8,
            },
        ] {
            let cfg = OptimizerConfig {
                rule: rule.clone(),
                schedule: sched.clone(),
                clip: Clip::None,
            };
            let mut a = cfg.build(2);
            let mut x = vec![0.5, -0.25];
            for _ in 0..3 {
                let g = quadratic_grad(&x);
                a.step(&mut x, &g);
            }
            let saved = a.save_state();
            assert_eq!(saved[0], 3.0, "{rule:?}: the step count first");
            let mut b = cfg.build(2);
            b.restore_state(&saved).unwrap();
            assert_eq!(b.steps(), 3);
            let (mut xa, mut xb) = (x.clone(), x.clone());
            for _ in 0..4 {
                let (ga, gb) = (quadratic_grad(&xa), quadratic_grad(&xb));
                a.step(&mut xa, &ga);
                b.step(&mut xb, &gb);
            }
            assert_eq!(xa, xb, "{rule:?}");
            assert_eq!(a.save_state(), b.save_state());
            let err = b.restore_state(&saved[1..]).unwrap_err();
            assert!(err.contains("values, this optimiser keeps"), "{err}");
            let mut bad = saved.clone();
            bad[0] = 1.5;
            assert!(b.restore_state(&bad).unwrap_err().contains("step count"));
        }
    }

    #[test]
    fn norm_clipping_bounds_the_step_of_plain_sgd() {
        let mut opt = Sgd::new(
            2,
            0.0,
            Schedule::Constant { lr: 1.0 },
            Clip::Norm { max: 1.0 },
        );
        let mut x = [0.0, 0.0];
        opt.step(&mut x, &[30.0, 40.0]);
        assert!((x[0] + 0.6).abs() < 1e-15 && (x[1] + 0.8).abs() < 1e-15);
    }
}
