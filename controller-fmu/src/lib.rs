//! `qimpc_controller`: the trained QI-MPC controller as an FMI 2.0
//! Co-Simulation FMU. One shared library serves every exported
//! controller: at `fmi2Instantiate` it reads `resources/controller.json`
//! ([`spec`]) and `resources/policy.json` and builds its variable table
//! ([`table`]) from them; `qimpc-cosim export-controller` packages it.
//!
//! - kind `policy`: the outputs are u = pi(x; theta) of the inputs x, a
//!   pure function (exact expectations, whatever shots the policy was
//!   trained with), computed when read after an input or theta changed or
//!   in `fmi2DoStep` if they changed since; direct feedthrough, declared in ModelStructure.
//! - kind `receding` (QI-MPC itself inside the FMU) is declared in the spec
//!   format but not implemented: such resources are refused at
//!   instantiation, saying so.
#![deny(missing_docs)]

pub mod table;

/// The controller spec (`resources/controller.json`), shared with the
/// exporting side.
pub use qimpc::export::spec;

use std::path::Path;

use fmu::abi::fmi2Status;
use fmu::export::slave::{Slave, SlaveLog, SlaveTable};
use qimpc::policy_file::PolicyFile;
use qimpc::vqc::VqcPolicy;

use spec::{ControllerSpec, Kind, POLICY_FILE};

/// One controller instance's model: the table and the policy.
pub struct Controller {
    table: SlaveTable,
    nx: usize,
    nu: usize,
    policy: VqcPolicy,
}

impl Controller {
    /// The controller in the resources folder `dir`.
    pub fn from_resources(dir: &Path) -> Result<Self, String> {
        let spec = ControllerSpec::load(dir)?;
        if spec.kind != Kind::Policy {
            return Err(format!(
                "{}: the {:?} kind is not implemented by this controller library",
                dir.join(spec::SPEC_FILE).display(),
                spec.kind
            ));
        }
        let policy = PolicyFile::load(&dir.join(POLICY_FILE)).map_err(|e| e.to_string())?;
        let table = table::table(&spec, &policy);
        // Exact expectations: the output is a pure function of the inputs.
        let mut cfg = policy.vqc.clone();
        cfg.shots = 0;
        let pi = VqcPolicy::new(cfg).map_err(|e| format!("{POLICY_FILE}: {e}"))?;
        Ok(Self {
            nx: policy.states.len(),
            nu: policy.controls.len(),
            table,
            policy: pi,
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
        _time: f64,
        values: &mut [f64],
        _log: &SlaveLog,
    ) -> Result<fmi2Status, String> {
        let (x, rest) = values.split_at_mut(self.nx);
        let (u, theta) = rest.split_at_mut(self.nu);
        let out = self.policy.try_act(x, theta).map_err(|e| e.to_string())?;
        u.copy_from_slice(&out);
        Ok(fmi2Status::fmi2OK)
    }

    fn do_step(
        &mut self,
        _t: f64,
        _h: f64,
        _values: &mut [f64],
        _log: &SlaveLog,
    ) -> Result<fmi2Status, String> {
        Ok(fmi2Status::fmi2OK)
    }

    fn step_changes_outputs(&self) -> bool {
        // u = pi(x; theta): time-invariant, no internal state.
        false
    }
}

fmu::export_slave!(Controller);
