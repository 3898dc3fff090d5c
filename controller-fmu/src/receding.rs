//! The `receding` kind: QI-MPC inside the FMU (not yet available: refused
//! at instantiation with a message saying so).

use std::path::Path;

use fmu::abi::fmi2Status;
use fmu::export::slave::SlaveLog;
use qimpc::policy_file::PolicyFile;

use crate::spec::ControllerSpec;

/// The receding-horizon controller.
pub struct Receding {
    warm: Vec<f64>,
}

impl Receding {
    /// Loads the prediction model from `dir`.
    pub fn new(_dir: &Path, _spec: &ControllerSpec, _policy: &PolicyFile) -> Result<Self, String> {
        Err("the receding controller kind is not implemented in this build".into())
    }

    /// The first control of the optimisation from `x` at `time`.
    pub fn control(
        &mut self,
        _time: f64,
        _x: &[f64],
        _theta: &[f64],
        _u: &mut [f64],
        _log: &SlaveLog,
    ) -> Result<fmi2Status, String> {
        Err("not implemented".into())
    }

    /// Keeps the step's optimum as the next warm start.
    pub fn commit(&mut self) {}

    /// The warm start.
    pub fn save_state(&self) -> Vec<f64> {
        self.warm.clone()
    }

    /// Restores the warm start.
    pub fn restore_state(&mut self, state: &[f64]) -> Result<(), String> {
        self.warm = state.to_vec();
        Ok(())
    }

    /// Forgets the warm start.
    pub fn reset(&mut self) {
        self.warm.clear();
    }
}
