//! What a circuit is made of ([`CircuitSpec`]: encoding, entangler,
//! readout) and what can be wrong with it ([`CircuitError`]).

use serde::{Deserialize, Serialize};

use crate::SimError;

/// How the inputs xh are written onto the qubits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Encoding {
    /// RY(pi xh), then RX(pi (xh + 1/2)), then RZ(pi xh / 2) (the paper's).
    #[default]
    Rxyz,
    /// H, then RY(xh) (the paper's pendulum).
    HadamardRy,
    /// RY(pi xh) alone.
    Ry,
}

/// The CNOT pattern after each layer of rotations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Entangler {
    /// CNOT(0,1), ..., CNOT(n-2,n-1), CNOT(n-1,0); only CNOT(0,1) at n = 2;
    /// nothing at n = 1.
    #[default]
    Ring,
    /// The ring without the closing CNOT(n-1, 0).
    Chain,
    /// No entangling gates.
    None,
}

/// A declarative circuit description (algorithm.md section 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CircuitSpec {
    /// Number of qubits n (>= 1).
    pub n_qubits: usize,
    /// Number of layers L (>= 1).
    pub layers: usize,
    /// The encoding (default `rxyz`).
    #[serde(default)]
    pub encoding: Encoding,
    /// The entangler (default `ring`).
    #[serde(default)]
    pub entangler: Entangler,
    /// Repeat the encoding before every layer after the first (default off).
    #[serde(default)]
    pub reupload: bool,
    /// Number of encoded inputs, on qubits 0..n_inputs-1 (<= n_qubits).
    pub n_inputs: usize,
    /// The qubits read out as <Z_w>, distinct, in output order.
    pub readout_qubits: Vec<usize>,
}

/// Errors of circuit construction and evaluation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CircuitError {
    /// The description is invalid; names the field.
    #[error("invalid circuit: `{field}`: {reason}")]
    Invalid {
        /// The field at fault.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// An argument has the wrong length.
    #[error("wrong length of `{what}`: expected {expected}, got {got}")]
    Shape {
        /// The argument at fault.
        what: &'static str,
        /// The length the circuit needs.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A non-finite input or parameter.
    #[error("`{what}[{index}]` is not finite ({value})")]
    NotFinite {
        /// The argument at fault.
        what: &'static str,
        /// Its index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// The state does not fit in memory.
    #[error(transparent)]
    Sim(#[from] SimError),
}

pub(crate) fn invalid(field: &'static str, reason: impl Into<String>) -> CircuitError {
    CircuitError::Invalid {
        field,
        reason: reason.into(),
    }
}

/// `Ok` when `got == expected`, else [`CircuitError::Shape`] naming `what`.
pub fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), CircuitError> {
    if expected == got {
        Ok(())
    } else {
        Err(CircuitError::Shape {
            what,
            expected,
            got,
        })
    }
}

pub(crate) fn check_finite(what: &'static str, v: &[f64]) -> Result<(), CircuitError> {
    match v.iter().position(|a| !a.is_finite()) {
        Some(index) => Err(CircuitError::NotFinite {
            what,
            index,
            value: v[index],
        }),
        None => Ok(()),
    }
}

impl CircuitSpec {
    /// Checks the description, naming the field at fault.
    pub fn validate(&self) -> Result<(), CircuitError> {
        let n = self.n_qubits;
        if n == 0 {
            return Err(invalid("n_qubits", "must be at least 1"));
        }
        if n > crate::MAX_QUBITS {
            return Err(invalid(
                "n_qubits",
                format!(
                    "{n} is more than the {} qubits supported",
                    crate::MAX_QUBITS
                ),
            ));
        }
        if self.layers == 0 {
            return Err(invalid("layers", "must be at least 1"));
        }
        // 3 n L parameters, without overflow (usize::MAX layers included).
        if (3 * n).checked_mul(self.layers).is_none_or(|p| p > 1 << 24) {
            return Err(invalid(
                "layers",
                format!(
                    "{} layers of {n} qubits are more than 2^24 parameters",
                    self.layers
                ),
            ));
        }
        if self.n_inputs > n {
            return Err(invalid(
                "n_inputs",
                format!("{} inputs do not fit on {n} qubits", self.n_inputs),
            ));
        }
        if self.readout_qubits.is_empty() {
            return Err(invalid("readout_qubits", "at least one readout is needed"));
        }
        for (k, &w) in self.readout_qubits.iter().enumerate() {
            if w >= n {
                return Err(invalid(
                    "readout_qubits",
                    format!("qubit {w} does not exist on {n} qubits"),
                ));
            }
            if self.readout_qubits[..k].contains(&w) {
                return Err(invalid(
                    "readout_qubits",
                    format!("qubit {w} is listed twice"),
                ));
            }
        }
        Ok(())
    }

    /// Number of trainable parameters, 3 n L.
    pub fn n_params(&self) -> usize {
        3 * self.n_qubits * self.layers
    }
}
