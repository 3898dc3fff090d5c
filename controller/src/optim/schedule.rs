//! Learning-rate schedules and gradient clipping.

use serde::{Deserialize, Serialize};

/// The learning rate lr_k at optimiser step k = 0, 1, ...
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Schedule {
    /// lr_k = lr.
    Constant {
        /// Learning rate.
        lr: f64,
    },
    /// lr_k = max(lr decay^k, floor) (the paper's pendulum: 0.3, 0.95, 0.01).
    Exponential {
        /// Initial learning rate.
        lr: f64,
        /// Factor per step, in (0, 1].
        decay: f64,
        /// Lower bound. Default 0.
        #[serde(default)]
        floor: f64,
    },
    /// lr_k = max(lr (1 + k)^(-power), floor).
    Power {
        /// Initial learning rate.
        lr: f64,
        /// Exponent, >= 0.
        power: f64,
        /// Lower bound. Default 0.
        #[serde(default)]
        floor: f64,
    },
    /// PennyLane `SPSAOptimizer`'s gain a_k = a / (A + k + 1)^alpha (with
    /// `rule = { kind = "sgd", momentum = 0 }` its update theta - a_k g).
    Spsa {
        /// Scale a. Default 0.05 (A + 1)^alpha (so a_0 = 0.05), as PennyLane.
        #[serde(default)]
        a: Option<f64>,
        /// Stability constant A >= 0 (PennyLane: 10% of the expected
        /// iterations). Default 0.
        #[serde(default, rename = "A")]
        stability: f64,
        /// Exponent alpha >= 0. Default 0.602.
        #[serde(default = "spsa_alpha")]
        alpha: f64,
    },
}

fn spsa_alpha() -> f64 {
    0.602
}

/// a of [`Schedule::Spsa`], PennyLane's default when absent.
fn spsa_a(a: Option<f64>, stability: f64, alpha: f64) -> f64 {
    a.unwrap_or_else(|| 0.05 * (stability + 1.0).powf(alpha))
}

impl Default for Schedule {
    fn default() -> Self {
        Schedule::Constant { lr: 0.05 }
    }
}

impl Schedule {
    /// lr_k.
    pub fn at(&self, k: u64) -> f64 {
        match *self {
            Schedule::Constant { lr } => lr,
            Schedule::Exponential { lr, decay, floor } => (lr * decay.powf(k as f64)).max(floor),
            Schedule::Power { lr, power, floor } => (lr * (1.0 + k as f64).powf(-power)).max(floor),
            Schedule::Spsa {
                a,
                stability,
                alpha,
            } => spsa_a(a, stability, alpha) / (stability + k as f64 + 1.0).powf(alpha),
        }
    }

    /// lr_0.
    pub fn initial(&self) -> f64 {
        match *self {
            Schedule::Constant { lr }
            | Schedule::Exponential { lr, .. }
            | Schedule::Power { lr, .. } => lr,
            Schedule::Spsa { .. } => self.at(0),
        }
    }

    /// Replaces lr_0.
    pub fn set_initial(&mut self, new: f64) {
        match self {
            Schedule::Constant { lr }
            | Schedule::Exponential { lr, .. }
            | Schedule::Power { lr, .. } => *lr = new,
            Schedule::Spsa {
                a,
                stability,
                alpha,
            } => *a = Some(new * (*stability + 1.0).powf(*alpha)),
        }
    }

    #[allow(clippy::neg_cmp_op_on_partial_ord)] // rejects NaN too
    pub(crate) fn validate(&self) -> Result<(), (&'static str, &'static str)> {
        if !(self.initial() > 0.0 && self.initial().is_finite()) {
            return Err(("schedule.lr", "must be a finite number > 0"));
        }
        match *self {
            Schedule::Exponential { decay, .. } if !(decay > 0.0 && decay <= 1.0) => {
                Err(("schedule.decay", "must be in (0, 1]"))
            }
            Schedule::Power { power, .. } if !(power >= 0.0) => {
                Err(("schedule.power", "must be >= 0"))
            }
            Schedule::Spsa { stability, .. } if !(stability >= 0.0 && stability.is_finite()) => {
                Err(("schedule.A", "must be a finite number >= 0"))
            }
            Schedule::Spsa { alpha, .. } if !(alpha >= 0.0 && alpha.is_finite()) => {
                Err(("schedule.alpha", "must be a finite number >= 0"))
            }
            Schedule::Exponential { floor, .. } | Schedule::Power { floor, .. }
                if !(floor >= 0.0) =>
            {
                Err(("schedule.floor", "must be >= 0"))
            }
            _ => Ok(()),
        }
    }
}

/// Gradient clipping, applied before the update rule.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Clip {
    /// No clipping.
    #[default]
    None,
    /// Each component into [-max, max] (the paper's pendulum: 0.5).
    Value {
        /// Bound, > 0.
        max: f64,
    },
    /// The whole vector scaled down to Euclidean norm at most `max`.
    Norm {
        /// Bound, > 0.
        max: f64,
    },
}

impl Clip {
    /// Clips `g` in place.
    pub fn apply(&self, g: &mut [f64]) {
        match *self {
            Clip::None => {}
            Clip::Value { max } => g.iter_mut().for_each(|v| *v = v.clamp(-max, max)),
            Clip::Norm { max } => {
                let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
                if norm > max {
                    let s = max / norm;
                    g.iter_mut().for_each(|v| *v *= s);
                }
            }
        }
    }

    #[allow(clippy::neg_cmp_op_on_partial_ord)] // rejects NaN too
    pub(crate) fn validate(&self) -> Result<(), (&'static str, &'static str)> {
        match *self {
            Clip::Value { max } | Clip::Norm { max } if !(max > 0.0) => {
                Err(("clip.max", "must be > 0"))
            }
            _ => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponential_schedule_reaches_its_floor() {
        let s = Schedule::Exponential {
            lr: 0.3,
            decay: 0.95,
            floor: 0.01,
        };
        assert_eq!(s.at(0), 0.3);
        assert!((s.at(2) - 0.3 * 0.95 * 0.95).abs() < 1e-15);
        // 0.3 * 0.95^k < 0.01 from k = 67 on.
        assert!(s.at(66) > 0.01);
        assert_eq!(s.at(67), 0.01);
        assert_eq!(s.at(1000), 0.01);
    }

    #[test]
    fn power_schedule_decays_as_a_power() {
        let s = Schedule::Power {
            lr: 1.0,
            power: 0.5,
            floor: 0.0,
        };
        assert_eq!(s.at(0), 1.0);
        assert!((s.at(3) - 0.5).abs() < 1e-15);
        assert_eq!(Schedule::Constant { lr: 0.2 }.at(99), 0.2);
    }

    #[test]
    fn spsa_gain_is_pennylanes() {
        // SPSAOptimizer(maxiter=100): A = 10, a = 0.05 * 11^0.602, and the
        // k-th step (k = 0, 1, ...) uses a / (A + k + 1)^alpha
        let s: Schedule = toml::from_str("kind = \"spsa\"\nA = 10.0").unwrap();
        assert!((s.at(0) - 0.05).abs() < 1e-15);
        let a = 0.05 * 11f64.powf(0.602);
        assert!((s.at(9) - a / 20f64.powf(0.602)).abs() < 1e-15);
        assert!(s.validate().is_ok());
        let mut t = s.clone();
        t.set_initial(0.2);
        assert!((t.initial() - 0.2).abs() < 1e-15 && t.at(5) > 0.0);
        let bad = Schedule::Spsa {
            a: Some(1.0),
            stability: -0.5,
            alpha: 0.602,
        };
        assert_eq!(bad.validate().unwrap_err().0, "schedule.A");
    }

    #[test]
    fn clipping_by_value_and_by_norm() {
        let mut g = [3.0, -0.2, -4.0];
        Clip::Value { max: 0.5 }.apply(&mut g);
        assert_eq!(g, [0.5, -0.2, -0.5]);
        let mut g = [3.0, 4.0];
        Clip::Norm { max: 1.0 }.apply(&mut g);
        assert!((g[0] - 0.6).abs() < 1e-15 && (g[1] - 0.8).abs() < 1e-15);
        let mut g = [0.3, 0.4];
        Clip::Norm { max: 1.0 }.apply(&mut g);
        assert_eq!(g, [0.3, 0.4]);
    }
}
