//! Stopping a run between two control steps: [`Interruptible`] wraps a
//! [`Model`] so that its next step fails once a shared flag is set (by a
//! SIGINT/SIGTERM handler), and the loop ends as a failed run with every
//! step so far recorded.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::model::{Model, ModelError};

/// The error text of a step refused after an interruption.
pub const INTERRUPTED: &str = "interrupted";

/// A model whose steps fail with [`INTERRUPTED`] once `flag` is set.
#[derive(Debug)]
pub struct Interruptible<M> {
    inner: M,
    flag: Arc<AtomicBool>,
}

impl<M> Interruptible<M> {
    /// Wraps `inner`.
    pub fn new(inner: M, flag: Arc<AtomicBool>) -> Self {
        Self { inner, flag }
    }

    /// The wrapped model.
    pub fn inner_mut(&mut self) -> &mut M {
        &mut self.inner
    }

    fn check(&self) -> Result<(), ModelError> {
        if self.flag.load(Ordering::Relaxed) {
            Err(ModelError::Failed(INTERRUPTED.into()))
        } else {
            Ok(())
        }
    }
}

impl<M: Model> Model for Interruptible<M> {
    type Snapshot = M::Snapshot;

    fn state_names(&self) -> Vec<String> {
        self.inner.state_names()
    }
    fn control_names(&self) -> Vec<String> {
        self.inner.control_names()
    }
    fn state(&mut self) -> Result<Vec<f64>, ModelError> {
        self.inner.state()
    }
    fn set_state(&mut self, x: &[f64]) -> Result<(), ModelError> {
        self.inner.set_state(x)
    }
    fn step(&mut self, u: &[f64]) -> Result<Vec<f64>, ModelError> {
        self.check()?;
        self.inner.step(u)
    }
    fn save(&mut self) -> Result<Self::Snapshot, ModelError> {
        self.inner.save()
    }
    fn restore(&mut self, snapshot: &Self::Snapshot) -> Result<(), ModelError> {
        self.inner.restore(snapshot)
    }
    // Forwarded, not left to the defaults: the finite differences take
    // one-sided steps at the FMU's bounds only if they see them.
    fn control_limits(&self) -> Vec<(f64, f64)> {
        self.inner.control_limits()
    }
    fn state_limits(&self) -> Vec<(f64, f64)> {
        self.inner.state_limits()
    }
    fn begin_step(&mut self, k: usize, x: &[f64], u_prev: &[f64]) -> Result<(), ModelError> {
        self.inner.begin_step(k, x, u_prev)
    }
    fn bind_disturbances(&mut self, names: &[String]) -> Result<(), ModelError> {
        self.inner.bind_disturbances(names)
    }
    fn set_disturbances(&mut self, values: &[f64]) -> Result<(), ModelError> {
        self.inner.set_disturbances(values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::FnModel;

    #[test]
    fn limits_are_those_of_the_wrapped_model() {
        let inner = FnModel::new(
            |x: &[f64], u: &[f64]| vec![x[0] + u[0]],
            vec![0.0],
            &["x"],
            &["u"],
        )
        .with_control_limits(vec![(-1.0, 2.0)])
        .with_state_limits(vec![(0.0, 5.0)]);
        let m = Interruptible::new(inner, Arc::new(AtomicBool::new(false)));
        assert_eq!(m.control_limits(), vec![(-1.0, 2.0)]);
        assert_eq!(m.state_limits(), vec![(0.0, 5.0)]);
    }

    #[test]
    fn steps_fail_once_the_flag_is_set() {
        let flag = Arc::new(AtomicBool::new(false));
        let inner = FnModel::new(
            |x: &[f64], u: &[f64]| vec![x[0] + u[0]],
            vec![0.0],
            &["x"],
            &["u"],
        );
        let mut m = Interruptible::new(inner, flag.clone());
        assert_eq!(m.step(&[1.0]).unwrap(), vec![1.0]);
        flag.store(true, Ordering::Relaxed);
        assert!(
            m.step(&[1.0])
                .unwrap_err()
                .to_string()
                .contains(INTERRUPTED)
        );
        assert_eq!(m.state().unwrap(), vec![1.0]);
    }
}
