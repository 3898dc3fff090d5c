//! The controller's variable table, from its policy: inputs = the measured
//! states (named as the plant's outputs), outputs = the controls (named as
//! the plant's inputs, with their bounds), tunable parameters = theta.

use fmu::export::slave::{SlaveTable, SlaveVariable};
use fmu::vocab::Variability;
use qimpc::policy_file::PolicyFile;

use crate::spec::{ControllerSpec, Kind};

/// The name of circuit parameter `j`.
pub fn theta_name(j: usize) -> String {
    format!("theta[{j}]")
}

/// The table of the controller `spec` running `policy`; the inputs start
/// at `x_start` when given (else 0). `fingerprint` (of the resources, see
/// [`crate::resources::fingerprint`]) ends the description, so that the
/// GUID, a hash of the description, covers the resources.
pub fn table(
    spec: &ControllerSpec,
    policy: &PolicyFile,
    x_start: Option<&[f64]>,
    fingerprint: &str,
) -> SlaveTable {
    let mut variables = Vec::new();
    for (i, s) in policy.states.iter().enumerate() {
        let mut v = SlaveVariable::input(
            s,
            &format!("measured {s} (an output of {})", policy.plant.model_name),
        );
        if let Some(x) = x_start.and_then(|x| x.get(i)) {
            v.start = Some(*x);
        }
        variables.push(v);
    }
    // The outputs depend on the states the circuit encodes (the receding
    // kind's prediction starts from every state).
    let deps: Vec<usize> = match spec.kind {
        Kind::Policy => {
            let mut d = policy.vqc.encoded_states.clone();
            d.sort_unstable();
            d.dedup();
            d
        }
        Kind::Receding => (0..policy.states.len()).collect(),
    };
    for (c, name) in policy.controls.iter().enumerate() {
        variables.push(SlaveVariable::output(
            name,
            policy.vqc.u_min.get(c).copied(),
            policy.vqc.u_max.get(c).copied(),
            deps.clone(),
            &format!("control {name} (an input of {})", policy.plant.model_name),
        ));
    }
    // The receding kind's theta is theta_0, where the optimisation starts:
    // fixed once the loop runs.
    let (what, variability) = match spec.kind {
        Kind::Policy => ("circuit parameter", Variability::Tunable),
        Kind::Receding => (
            "initial circuit parameter (the first step's warm start)",
            Variability::Fixed,
        ),
    };
    for (j, &v) in policy.parameters.iter().enumerate() {
        variables.push(SlaveVariable::parameter(
            &theta_name(j),
            v,
            variability,
            &format!("{what} {j}"),
        ));
    }
    let kind = match spec.kind {
        Kind::Policy => "frozen QI-MPC policy u = pi(x; theta)",
        Kind::Receding => "QI-MPC receding-horizon controller",
    };
    SlaveTable {
        model_name: spec.model_name.clone(),
        description: format!(
            "{kind} for {} ({} qubits x {} layers, trained {} seed {}; resources sha256 {fingerprint})",
            policy.plant.model_name,
            policy.circuit.n_qubits,
            policy.circuit.layers,
            policy.trained.mode,
            policy.trained.seed
        ),
        variables,
        stop_time: spec.stop_time,
        step_size: spec.step_size,
    }
}
