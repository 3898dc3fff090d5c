//! The prediction model: one communication step of a plant, with its state
//! saved and restored around every rollout.
//!
//! Every loop (`online`, `receding`, `classical`) drives a [`Model`]; the FMU
//! host implements it for any FMI 2.0 CS FMU, and [`FnModel`] implements it
//! for a Rust closure (tests, and plants known in closed form).

use thiserror::Error;

/// What can go wrong while driving a model.
#[derive(Debug, Error)]
pub enum ModelError {
    /// The model (an FMU call, usually) failed; the text names the call.
    #[error("{0}")]
    Failed(String),
    /// A state turned NaN or infinite.
    #[error("state {name} is not finite ({value})")]
    NonFinite {
        /// The state variable's name.
        name: String,
        /// The offending value.
        value: f64,
    },
    /// The model cannot do what was asked (for example set its state).
    #[error("unsupported: {0}")]
    Unsupported(String),
}

/// A discrete-time model x_{k+1} = f(x_k, u_k) over one communication step.
pub trait Model {
    /// A saved state of the model, restorable with [`Model::restore`].
    type Snapshot;

    /// Names of the states, in order.
    fn state_names(&self) -> Vec<String>;
    /// Names of the controls, in order.
    fn control_names(&self) -> Vec<String>;
    /// The current state.
    fn state(&mut self) -> Result<Vec<f64>, ModelError>;
    /// Puts the model in state `x` (at its current time).
    fn set_state(&mut self, x: &[f64]) -> Result<(), ModelError>;
    /// Applies `u` over one communication step; returns the new state.
    fn step(&mut self, u: &[f64]) -> Result<Vec<f64>, ModelError>;
    /// Saves the full model state.
    fn save(&mut self) -> Result<Self::Snapshot, ModelError>;
    /// Restores a state saved by [`Model::save`].
    fn restore(&mut self, snapshot: &Self::Snapshot) -> Result<(), ModelError>;
    /// The range `[min, max]` of each control: what the model accepts
    /// without saturating (default: unbounded). Finite differences never
    /// probe outside it.
    fn control_limits(&self) -> Vec<(f64, f64)> {
        unbounded(self.control_names().len())
    }
    /// The range `[min, max]` [`Model::set_state`] accepts for each state
    /// (default: unbounded).
    fn state_limits(&self) -> Vec<(f64, f64)> {
        unbounded(self.state_names().len())
    }
    /// Names the disturbances [`Model::set_disturbances`] sets, in order:
    /// inputs that are not controls, or tunable parameters (default: none
    /// accepted).
    fn bind_disturbances(&mut self, names: &[String]) -> Result<(), ModelError> {
        if names.is_empty() {
            Ok(())
        } else {
            Err(ModelError::Unsupported(format!(
                "this model takes no disturbances ({})",
                names.join(", ")
            )))
        }
    }
    /// Sets the disturbances bound by [`Model::bind_disturbances`] for the
    /// steps that follow.
    fn set_disturbances(&mut self, values: &[f64]) -> Result<(), ModelError> {
        if values.is_empty() {
            Ok(())
        } else {
            Err(ModelError::Unsupported(
                "this model takes no disturbances".into(),
            ))
        }
    }
    /// The loop is at control step `k` with the measured state `x`, `u_prev`
    /// applied last: a model that forecasts or estimates
    /// ([`crate::problem::ScenarioModel`]) updates itself (default: nothing).
    fn begin_step(&mut self, _k: usize, _x: &[f64], _u_prev: &[f64]) -> Result<(), ModelError> {
        Ok(())
    }
}

/// A borrowed model is a model (a wrapper can hold `&mut M`).
impl<M: Model + ?Sized> Model for &mut M {
    type Snapshot = M::Snapshot;

    fn state_names(&self) -> Vec<String> {
        (**self).state_names()
    }
    fn control_names(&self) -> Vec<String> {
        (**self).control_names()
    }
    fn state(&mut self) -> Result<Vec<f64>, ModelError> {
        (**self).state()
    }
    fn set_state(&mut self, x: &[f64]) -> Result<(), ModelError> {
        (**self).set_state(x)
    }
    fn step(&mut self, u: &[f64]) -> Result<Vec<f64>, ModelError> {
        (**self).step(u)
    }
    fn save(&mut self) -> Result<Self::Snapshot, ModelError> {
        (**self).save()
    }
    fn restore(&mut self, snapshot: &Self::Snapshot) -> Result<(), ModelError> {
        (**self).restore(snapshot)
    }
    fn control_limits(&self) -> Vec<(f64, f64)> {
        (**self).control_limits()
    }
    fn state_limits(&self) -> Vec<(f64, f64)> {
        (**self).state_limits()
    }
    fn bind_disturbances(&mut self, names: &[String]) -> Result<(), ModelError> {
        (**self).bind_disturbances(names)
    }
    fn set_disturbances(&mut self, values: &[f64]) -> Result<(), ModelError> {
        (**self).set_disturbances(values)
    }
    fn begin_step(&mut self, k: usize, x: &[f64], u_prev: &[f64]) -> Result<(), ModelError> {
        (**self).begin_step(k, x, u_prev)
    }
}

fn unbounded(n: usize) -> Vec<(f64, f64)> {
    vec![(f64::NEG_INFINITY, f64::INFINITY); n]
}

/// A [`Model`] given by a closure `f(x, u) -> x_next`.
pub struct FnModel<F> {
    f: F,
    x: Vec<f64>,
    states: Vec<String>,
    controls: Vec<String>,
    control_limits: Option<Vec<(f64, f64)>>,
    state_limits: Option<Vec<(f64, f64)>>,
}

impl<F: FnMut(&[f64], &[f64]) -> Vec<f64>> FnModel<F> {
    /// A model starting at `x0`, with the given state and control names.
    pub fn new(f: F, x0: Vec<f64>, states: &[&str], controls: &[&str]) -> Self {
        Self {
            f,
            x: x0,
            states: states.iter().map(|s| s.to_string()).collect(),
            controls: controls.iter().map(|s| s.to_string()).collect(),
            control_limits: None,
            state_limits: None,
        }
    }

    /// The same model declaring control ranges (see [`Model::control_limits`]).
    pub fn with_control_limits(mut self, limits: Vec<(f64, f64)>) -> Self {
        self.control_limits = Some(limits);
        self
    }

    /// The same model declaring state ranges (see [`Model::state_limits`]).
    pub fn with_state_limits(mut self, limits: Vec<(f64, f64)>) -> Self {
        self.state_limits = Some(limits);
        self
    }
}

impl<F: FnMut(&[f64], &[f64]) -> Vec<f64>> Model for FnModel<F> {
    type Snapshot = Vec<f64>;

    fn state_names(&self) -> Vec<String> {
        self.states.clone()
    }
    fn control_names(&self) -> Vec<String> {
        self.controls.clone()
    }
    fn state(&mut self) -> Result<Vec<f64>, ModelError> {
        Ok(self.x.clone())
    }
    fn set_state(&mut self, x: &[f64]) -> Result<(), ModelError> {
        self.x = x.to_vec();
        Ok(())
    }
    fn step(&mut self, u: &[f64]) -> Result<Vec<f64>, ModelError> {
        let next = (self.f)(&self.x, u);
        if let Some((i, v)) = next.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ModelError::NonFinite {
                name: self.states[i].clone(),
                value: *v,
            });
        }
        self.x = next;
        Ok(self.x.clone())
    }
    fn save(&mut self) -> Result<Vec<f64>, ModelError> {
        Ok(self.x.clone())
    }
    fn restore(&mut self, snapshot: &Vec<f64>) -> Result<(), ModelError> {
        self.x = snapshot.clone();
        Ok(())
    }
    fn control_limits(&self) -> Vec<(f64, f64)> {
        self.control_limits
            .clone()
            .unwrap_or_else(|| unbounded(self.controls.len()))
    }
    fn state_limits(&self) -> Vec<(f64, f64)> {
        self.state_limits
            .clone()
            .unwrap_or_else(|| unbounded(self.states.len()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fn_model_steps_saves_and_restores() {
        let mut m = FnModel::new(|x, u| vec![x[0] + u[0]], vec![1.0], &["x"], &["u"]);
        let s = m.save().unwrap();
        assert_eq!(m.step(&[2.0]).unwrap(), vec![3.0]);
        m.restore(&s).unwrap();
        assert_eq!(m.state().unwrap(), vec![1.0]);
        let err = m.step(&[f64::NAN]).unwrap_err();
        assert!(err.to_string().contains("state x"), "{err}");
    }
}
