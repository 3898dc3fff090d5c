//! Gradient-descent optimisers for the policy parameters (algorithm.md §5).
//!
//! Three update rules, each exactly as PennyLane writes it (the golden
//! trajectories depend on it):
//!
//! - [`Sgd`]: PennyLane's `MomentumOptimizer`: a <- m a + lr_k g,
//!   theta <- theta - a (plain SGD when m = 0).
//! - [`Adam`]: PennyLane's `AdamOptimizer`: bias correction folded into the
//!   step size, lr_t = lr_k sqrt(1 - b2^t) / (1 - b1^t), and
//!   theta <- theta - lr_t m / (sqrt(v) + eps).
//! - [`RmsProp`]: PennyLane's `RMSPropOptimizer`:
//!   a <- d a + (1 - d) g^2, theta <- theta - lr_k g / sqrt(a + eps).
//!
//! The learning rate lr_k follows a [`Schedule`] in the optimiser's own step
//! count k = 0, 1, ...; the gradient is first clipped by a [`Clip`].
//! PennyLane's `SPSAOptimizer` is `Sgd` with momentum 0 and the
//! [`Schedule::Spsa`] gain a_k = a / (A + k + 1)^alpha, fed by the `spsa`
//! circuit gradient (whose step follows c_k = c / (k + 1)^gamma, see
//! [`crate::circuit::SpsaSettings`]). Every
//! optimiser implements [`Optimizer`]; [`OptimizerConfig`] is the serde form
//! used in `models/<id>.toml`.

mod rules;
mod schedule;

pub use rules::{Adam, RmsProp, Sgd};
pub use schedule::{Clip, Schedule};

use serde::{Deserialize, Serialize};

/// A first-order optimiser updating parameters in place.
pub trait Optimizer: Send {
    /// One update of `theta` with gradient `grad` (clipping and the learning
    /// rate schedule are applied inside).
    fn step(&mut self, theta: &mut [f64], grad: &[f64]);
    /// Steps taken so far (the schedule's k).
    fn steps(&self) -> u64;
    /// Forgets the accumulated moments and the step count.
    fn reset(&mut self);
    /// Everything the next steps depend on besides the hyper-parameters,
    /// as plain numbers: the step count (the schedule's position) first,
    /// then the moments (an FMU state carries it).
    fn save_state(&self) -> Vec<f64>;
    /// Restores what [`Optimizer::save_state`] gave; the error says what
    /// does not fit.
    fn restore_state(&mut self, state: &[f64]) -> Result<(), String>;
}

/// `[k, moments...]` of an optimiser with step count `k`.
pub(crate) fn pack_state(k: u64, moments: &[&[f64]]) -> Vec<f64> {
    let mut v = Vec::with_capacity(1 + moments.iter().map(|m| m.len()).sum::<usize>());
    v.push(k as f64);
    moments.iter().for_each(|m| v.extend_from_slice(m));
    v
}

/// Reads what [`pack_state`] wrote back into `k` and `moments` (each of its
/// current length).
pub(crate) fn unpack_state(
    state: &[f64],
    k: &mut u64,
    moments: &mut [&mut Vec<f64>],
) -> Result<(), String> {
    let want = 1 + moments.iter().map(|m| m.len()).sum::<usize>();
    if state.len() != want {
        return Err(format!(
            "optimiser state: {} values, this optimiser keeps {want}",
            state.len()
        ));
    }
    let steps = state[0];
    if !(steps >= 0.0 && steps.fract() == 0.0 && steps < 2f64.powi(53)) {
        return Err(format!(
            "optimiser state: step count {steps} is not a count"
        ));
    }
    let mut at = 1;
    for m in moments.iter_mut() {
        let n = m.len();
        m.copy_from_slice(&state[at..at + n]);
        at += n;
    }
    *k = steps as u64;
    Ok(())
}

/// Which update rule, with its hyper-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Rule {
    /// Gradient descent with momentum (PennyLane `MomentumOptimizer`).
    Sgd {
        /// Momentum m in [0, 1) (0: plain SGD). Default 0.9.
        #[serde(default = "default_momentum")]
        momentum: f64,
    },
    /// Adam (PennyLane `AdamOptimizer`).
    Adam {
        /// First-moment decay. Default 0.9.
        #[serde(default = "default_beta1")]
        beta1: f64,
        /// Second-moment decay. Default 0.999.
        #[serde(default = "default_beta2")]
        beta2: f64,
        /// Denominator offset. Default 1e-8.
        #[serde(default = "default_eps")]
        eps: f64,
    },
    /// RMSprop (PennyLane `RMSPropOptimizer`).
    Rmsprop {
        /// Accumulator decay. Default 0.9.
        #[serde(default = "default_momentum")]
        decay: f64,
        /// Offset under the square root. Default 1e-8.
        #[serde(default = "default_eps")]
        eps: f64,
    },
}

fn default_momentum() -> f64 {
    0.9
}
fn default_beta1() -> f64 {
    0.9
}
fn default_beta2() -> f64 {
    0.999
}
fn default_eps() -> f64 {
    1e-8
}

impl Default for Rule {
    fn default() -> Self {
        Rule::Adam {
            beta1: default_beta1(),
            beta2: default_beta2(),
            eps: default_eps(),
        }
    }
}

/// The whole optimiser setting: rule, learning-rate schedule, clipping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimizerConfig {
    /// The update rule. Default Adam(0.9, 0.999, 1e-8).
    #[serde(default)]
    pub rule: Rule,
    /// Learning-rate schedule. Default constant 0.05.
    #[serde(default)]
    pub schedule: Schedule,
    /// Gradient clipping. Default none.
    #[serde(default)]
    pub clip: Clip,
}

impl Default for OptimizerConfig {
    fn default() -> Self {
        Self {
            rule: Rule::default(),
            schedule: Schedule::default(),
            clip: Clip::None,
        }
    }
}

/// A hyper-parameter that is out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("optimizer.{field}: {reason}")]
pub struct OptimizerConfigError {
    /// The field at fault.
    pub field: &'static str,
    /// Why.
    pub reason: String,
}

impl OptimizerConfig {
    /// Checks every hyper-parameter; the error names the bad field.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // rejects NaN too
    pub fn validate(&self) -> Result<(), OptimizerConfigError> {
        let bad = |field, reason: &str| {
            Err(OptimizerConfigError {
                field,
                reason: reason.to_string(),
            })
        };
        let unit = |v: f64| (0.0..1.0).contains(&v);
        match self.rule {
            Rule::Sgd { momentum } if !unit(momentum) => {
                return bad("rule.momentum", "must be in [0, 1)");
            }
            Rule::Adam { beta1, .. } if !unit(beta1) => {
                return bad("rule.beta1", "must be in [0, 1)");
            }
            Rule::Adam { beta2, .. } if !unit(beta2) => {
                return bad("rule.beta2", "must be in [0, 1)");
            }
            Rule::Adam { eps, .. } | Rule::Rmsprop { eps, .. } if !(eps > 0.0) => {
                return bad("rule.eps", "must be > 0");
            }
            Rule::Rmsprop { decay, .. } if !unit(decay) => {
                return bad("rule.decay", "must be in [0, 1)");
            }
            _ => {}
        }
        self.schedule
            .validate()
            .map_err(|(field, reason)| OptimizerConfigError {
                field,
                reason: reason.to_string(),
            })?;
        self.clip
            .validate()
            .map_err(|(field, reason)| OptimizerConfigError {
                field,
                reason: reason.to_string(),
            })
    }

    /// The initial learning rate.
    pub fn lr(&self) -> f64 {
        self.schedule.initial()
    }

    /// Sets the initial learning rate, keeping the schedule's shape.
    pub fn set_lr(&mut self, lr: f64) {
        self.schedule.set_initial(lr);
    }

    /// Builds the optimiser for `n` parameters.
    pub fn build(&self, n: usize) -> Box<dyn Optimizer> {
        let (s, c) = (self.schedule.clone(), self.clip.clone());
        match self.rule {
            Rule::Sgd { momentum } => Box::new(Sgd::new(n, momentum, s, c)),
            Rule::Adam { beta1, beta2, eps } => Box::new(Adam::new(n, beta1, beta2, eps, s, c)),
            Rule::Rmsprop { decay, eps } => Box::new(RmsProp::new(n, decay, eps, s, c)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_parses_from_toml_and_rejects_unknown_keys() {
        let c: OptimizerConfig = toml::from_str(
            "rule = { kind = \"sgd\", momentum = 0.85 }\n\
             schedule = { kind = \"exponential\", lr = 0.3, decay = 0.95, floor = 0.01 }\n\
             clip = { kind = \"value\", max = 0.5 }\n",
        )
        .unwrap();
        assert_eq!(c.rule, Rule::Sgd { momentum: 0.85 });
        assert!(c.validate().is_ok());
        let err = toml::from_str::<OptimizerConfig>("rule = { kind = \"adam\", beta3 = 1 }")
            .unwrap_err()
            .to_string();
        assert!(err.contains("beta3"), "{err}");
    }

    #[test]
    fn validate_names_the_field() {
        let mut c = OptimizerConfig {
            rule: Rule::Sgd { momentum: 1.5 },
            ..OptimizerConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "rule.momentum");
        c.rule = Rule::default();
        c.schedule = Schedule::Constant { lr: -1.0 };
        assert_eq!(c.validate().unwrap_err().field, "schedule.lr");
    }
}
