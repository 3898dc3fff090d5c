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
        }
    }

    /// lr_0.
    pub fn initial(&self) -> f64 {
        match *self {
            Schedule::Constant { lr }
            | Schedule::Exponential { lr, .. }
            | Schedule::Power { lr, .. } => lr,
        }
    }

    /// Replaces lr_0.
    pub fn set_initial(&mut self, new: f64) {
        match self {
            Schedule::Constant { lr }
            | Schedule::Exponential { lr, .. }
            | Schedule::Power { lr, .. } => *lr = new,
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
