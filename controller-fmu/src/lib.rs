//! `qimpc_controller`: the trained QI-MPC controller as an FMI 2.0
//! Co-Simulation FMU. One shared library serves every exported
//! controller: at `fmi2Instantiate` it reads `resources/controller.json`
//! ([`spec`]) and `resources/policy.json` and builds its variable table
//! ([`table`]) from them; `qimpc-cosim export-controller` packages it.
//! The sizes the resources ask for are checked against a run's limits
//! first, and the description carries a hash of every resource file
//! ([`resources`]), so the GUID covers them.
//!
//! - kind `policy`: the outputs are u = pi(x; theta) of the inputs x, a
//!   pure function (exact expectations, whatever shots the policy was
//!   trained with), computed when read after an input or theta changed or
//!   in `fmi2DoStep` if they changed since; direct feedthrough, declared in ModelStructure.
//! - kind `receding`: QI-MPC itself inside the FMU ([`receding`]): the
//!   prediction model FMU and the run's experiment in `resources/`, the
//!   receding optimisation from the measured inputs when the outputs are
//!   read, committed by `fmi2DoStep`; direct feedthrough declared.
#![deny(missing_docs)]

pub mod receding;
pub mod resources;
pub mod table;

/// The controller spec (`resources/controller.json`), shared with the
/// exporting side.
pub use qimpc::export::spec;

use std::path::Path;

use fmu::abi::fmi2Status;
use fmu::export::slave::{Slave, SlaveLog, SlaveTable};
use qimpc::policy_file::PolicyFile;
use qimpc::vqc::VqcPolicy;

use receding::Receding;
use spec::{ControllerSpec, Kind, POLICY_FILE};

/// One controller instance's model: the table and the controller.
pub struct Controller {
    table: SlaveTable,
    nx: usize,
    nu: usize,
    law: Law,
}

/// What computes the outputs.
enum Law {
    /// u = pi(x; theta).
    Policy(Box<VqcPolicy>),
    /// The receding optimisation.
    Receding(Box<Receding>),
}

impl Controller {
    /// The controller in the resources folder `dir`.
    pub fn from_resources(dir: &Path) -> Result<Self, String> {
        let spec = ControllerSpec::load(dir)?;
        let fingerprint = resources::fingerprint(dir, spec.kind)?;
        let policy_path = dir.join(POLICY_FILE);
        let policy = PolicyFile::load(&policy_path).map_err(|e| e.to_string())?;
        let (law, x_start) = match spec.kind {
            Kind::Policy => {
                resources::check_policy(&policy, &policy_path)?;
                // Exact expectations: the output is a pure function of the inputs.
                let mut cfg = policy.vqc.clone();
                cfg.shots = 0;
                let pi = VqcPolicy::new(cfg).map_err(|e| format!("{POLICY_FILE}: {e}"))?;
                (Law::Policy(Box::new(pi)), None)
            }
            Kind::Receding => {
                let r = Receding::load(dir, &policy)?;
                let x0 = r.initial_state().to_vec();
                (Law::Receding(Box::new(r)), Some(x0))
            }
        };
        let table = table::table(&spec, &policy, x_start.as_deref(), &fingerprint);
        Ok(Self {
            nx: policy.states.len(),
            nu: policy.controls.len(),
            table,
            law,
        })
    }

    /// The receding controller, if this is one (for tests and benches).
    pub fn receding(&mut self) -> Option<&mut Receding> {
        match &mut self.law {
            Law::Receding(r) => Some(r),
            Law::Policy(_) => None,
        }
    }
}

impl Slave for Controller {
    const ID: &'static str = "qimpc_controller";

    fn load(resources: &Path) -> Result<Self, String> {
        Self::from_resources(resources)
    }

    fn table(&self) -> &SlaveTable {
        &self.table
    }

    fn update_outputs(
        &mut self,
        _time: f64,
        values: &mut [f64],
        _log: &SlaveLog,
    ) -> Result<fmi2Status, String> {
        let (x, rest) = values.split_at_mut(self.nx);
        let (u, theta) = rest.split_at_mut(self.nu);
        match &mut self.law {
            Law::Policy(pi) => pi.act_into(x, theta, u).map_err(|e| e.to_string())?,
            Law::Receding(r) => u.copy_from_slice(r.control(x, theta)?),
        }
        Ok(fmi2Status::fmi2OK)
    }

    fn do_step(
        &mut self,
        _t: f64,
        h: f64,
        values: &mut [f64],
        _log: &SlaveLog,
    ) -> Result<fmi2Status, String> {
        if let Law::Receding(r) = &mut self.law {
            let (x, rest) = values.split_at(self.nx);
            r.commit(x, &rest[self.nu..], h)?;
        }
        Ok(fmi2Status::fmi2OK)
    }

    fn step_changes_outputs(&self) -> bool {
        // u = pi(x; theta): time-invariant, no internal state; the
        // receding controller's outputs follow its committed state.
        matches!(self.law, Law::Receding(_))
    }

    fn save_state(&self) -> Vec<f64> {
        match &self.law {
            Law::Policy(_) => Vec::new(),
            Law::Receding(r) => r.save(),
        }
    }

    fn restore_state(&mut self, state: &[f64]) -> Result<(), String> {
        match &mut self.law {
            Law::Policy(_) if state.is_empty() => Ok(()),
            Law::Policy(_) => Err(format!(
                "{} internal values, the policy controller keeps none",
                state.len()
            )),
            Law::Receding(r) => r.restore(state),
        }
    }

    fn reset(&mut self) {
        if let Law::Receding(r) = &mut self.law {
            r.reset();
        }
    }
}

fmu::export_slave!(Controller);
