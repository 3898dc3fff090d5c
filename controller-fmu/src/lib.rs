//! `qimpc_controller`: the trained QI-MPC controller as an FMI 2.0
//! Co-Simulation FMU. One shared library serves every exported
//! controller: at `fmi2Instantiate` it reads `resources/controller.json`
//! ([`spec`]) and `resources/policy.json` and builds its variable table
//! ([`table`]) from them; `qimpc-cosim export-controller` packages it.
//!
//! - kind `policy`: the outputs are u = pi(x; theta) of the inputs x, a
//!   pure function (exact expectations, whatever shots the policy was
//!   trained with), computed when read after an input or theta changed and
//!   in every `fmi2DoStep`; direct feedthrough, declared in ModelStructure.
//! - kind `receding`: see [`receding`].
#![deny(missing_docs)]

pub mod receding;
pub mod spec;
pub mod table;

use std::path::Path;

use fmu::abi::fmi2Status;
use fmu::export::slave::{Slave, SlaveLog, SlaveTable};
use qimpc::policy_file::PolicyFile;
use qimpc::vqc::VqcPolicy;

use spec::{ControllerSpec, Kind, POLICY_FILE};

/// One controller instance's model.
pub struct Controller {
    table: SlaveTable,
    nx: usize,
    nu: usize,
    engine: Engine,
}

#[allow(clippy::large_enum_variant)] // one per instance, never moved
enum Engine {
    Policy(VqcPolicy),
    Receding(receding::Receding),
}

impl Controller {
    /// The controller in the resources folder `dir`.
    pub fn from_resources(dir: &Path) -> Result<Self, String> {
        let spec = ControllerSpec::load(dir)?;
        let policy = PolicyFile::load(&dir.join(POLICY_FILE)).map_err(|e| e.to_string())?;
        let table = table::table(&spec, &policy);
        let engine = match spec.kind {
            Kind::Policy => {
                let mut cfg = policy.vqc.clone();
                cfg.shots = 0;
                Engine::Policy(VqcPolicy::new(cfg).map_err(|e| format!("{POLICY_FILE}: {e}"))?)
            }
            Kind::Receding => Engine::Receding(receding::Receding::new(dir, &spec, &policy)?),
        };
        Ok(Self {
            nx: policy.states.len(),
            nu: policy.controls.len(),
            table,
            engine,
        })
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
        time: f64,
        values: &mut [f64],
        log: &SlaveLog,
    ) -> Result<fmi2Status, String> {
        let (x, rest) = values.split_at_mut(self.nx);
        let (u, theta) = rest.split_at_mut(self.nu);
        match &mut self.engine {
            Engine::Policy(pi) => {
                let out = pi.try_act(x, theta).map_err(|e| e.to_string())?;
                u.copy_from_slice(&out);
                Ok(fmi2Status::fmi2OK)
            }
            Engine::Receding(r) => r.control(time, x, theta, u, log),
        }
    }

    fn do_step(
        &mut self,
        _t: f64,
        _h: f64,
        _values: &mut [f64],
        _log: &SlaveLog,
    ) -> Result<fmi2Status, String> {
        match &mut self.engine {
            Engine::Policy(_) => Ok(fmi2Status::fmi2OK),
            Engine::Receding(r) => {
                r.commit();
                Ok(fmi2Status::fmi2OK)
            }
        }
    }

    fn save_state(&self) -> Vec<f64> {
        match &self.engine {
            Engine::Policy(_) => Vec::new(),
            Engine::Receding(r) => r.save_state(),
        }
    }

    fn restore_state(&mut self, state: &[f64]) -> Result<(), String> {
        match &mut self.engine {
            Engine::Policy(_) if state.is_empty() => Ok(()),
            Engine::Policy(_) => Err(format!(
                "{} internal values, the policy controller keeps none",
                state.len()
            )),
            Engine::Receding(r) => r.restore_state(state),
        }
    }

    fn reset(&mut self) {
        if let Engine::Receding(r) = &mut self.engine {
            r.reset();
        }
    }
}

fmu::export_slave!(Controller);
