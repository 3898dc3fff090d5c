//! What a controller FMU checks of its `resources/` before it builds
//! anything: the sizes its policy and experiment ask for, against the
//! limits the command line enforces (`qimpc::run::limits`), and a
//! fingerprint of every resource file, which goes into the description
//! (so into the GUID: an FMU whose resources were edited after packaging
//! is refused at instantiation).

use std::io::Read;
use std::path::Path;

use qimpc::experiment::Experiment;
use qimpc::policy_file::PolicyFile;
use qimpc::run::limits::{self, LimitError, Limits, Sizes};
use sha2::{Digest, Sha256};

use crate::spec::{EXPERIMENT_FILE, Kind, MODEL_FILE, POLICY_FILE, SPEC_FILE};

/// The most bytes of a resource file hashed (the prediction model's
/// archive included): the host's unpack limit.
const MAX_RESOURCE_BYTES: u64 = fmu::limits::DEFAULT_MAX_UNPACKED_SIZE;

/// The resource files of a controller of `kind`.
pub fn files(kind: Kind) -> &'static [&'static str] {
    match kind {
        Kind::Policy => &[SPEC_FILE, POLICY_FILE],
        Kind::Receding => &[SPEC_FILE, POLICY_FILE, EXPERIMENT_FILE, MODEL_FILE],
    }
}

/// SHA-256 (hex) of the resource files of a `kind` controller in `dir`:
/// each file's name, length and bytes, in [`files`] order.
pub fn fingerprint(dir: &Path, kind: Kind) -> Result<String, String> {
    let mut h = Sha256::new();
    for name in files(kind) {
        let path = dir.join(name);
        let file = std::fs::File::open(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut body = Vec::new();
        file.take(MAX_RESOURCE_BYTES + 1)
            .read_to_end(&mut body)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        if body.len() as u64 > MAX_RESOURCE_BYTES {
            return Err(format!(
                "{}: larger than {}",
                path.display(),
                fmu::limits::bytes_text(MAX_RESOURCE_BYTES)
            ));
        }
        h.update((name.len() as u64).to_le_bytes());
        h.update(name.as_bytes());
        h.update((body.len() as u64).to_le_bytes());
        h.update(&body);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// The hint of a refusal inside an FMU (no flag to pass there).
fn in_fmu(mut e: LimitError) -> String {
    e.hint = "export the controller again with a smaller setting".into();
    e.to_string()
}

/// Kind `policy`: the circuit of `policy` (read from `origin`) within the
/// default qubit and layer limits of a run.
pub fn check_policy(policy: &PolicyFile, origin: &Path) -> Result<(), String> {
    let mut e = Experiment::default();
    e.policy.qubits = policy.vqc.n_qubits;
    e.policy.layers = policy.vqc.layers;
    e.receding.horizon = 1;
    // pi(x) reads the encoded states only; no horizon, no sensitivities.
    let sizes = Sizes {
        steps: 1,
        states: policy.vqc.encoded_states.len(),
        controls: policy.controls.len(),
        threads: 1,
    };
    // The policy file's own keys.
    let name = |key: &str| {
        let key = match key {
            "policy.qubits" => "vqc.n_qubits",
            "policy.layers" => "vqc.layers",
            other => other,
        };
        format!("{}: `{key}`", origin.display())
    };
    limits::check(&e, sizes, &Limits::default(), &name)
        .map(drop)
        .map_err(in_fmu)
}

/// Kind `receding`: the run of `e` (read from `origin`) with the circuit
/// of `policy` (read from `policy_origin`), `steps` control steps, within
/// the experiment's own `[limits]` as a run checks them (its memory
/// estimate at most the machine's memory).
pub fn check_experiment(
    e: &Experiment,
    policy: &PolicyFile,
    policy_origin: &Path,
    steps: usize,
    origin: &str,
) -> Result<(), String> {
    let mut e = e.clone();
    let p = e.mode_policy_mut();
    p.qubits = policy.vqc.n_qubits;
    p.layers = policy.vqc.layers;
    let mut limits = e.limits.clone();
    limits.memory_mib = limits.memory_mib.min(Limits::lifted().memory_mib);
    let sizes = Sizes {
        steps,
        states: policy.states.len(),
        controls: policy.controls.len(),
        threads: 1,
    };
    // The circuit's sizes are the policy's.
    let name = |key: &str| match key {
        "policy.qubits" => format!("{}: `vqc.n_qubits`", policy_origin.display()),
        "policy.layers" => format!("{}: `vqc.layers`", policy_origin.display()),
        other => format!("{origin}: {other}"),
    };
    limits::check(&e, sizes, &limits, &name)
        .map(drop)
        .map_err(in_fmu)
}
