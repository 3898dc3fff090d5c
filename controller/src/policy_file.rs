//! `policy.json`: a trained VQC policy as a versioned document, holding
//! all that evaluating it needs (the circuit, the normalisation, the action
//! map and bounds in a [`VqcConfig`], the parameters theta, the plant's
//! state and control names and identity, and where it came from).
//!
//! ```json
//! { "format": "qimpc-policy", "version": 1,
//!   "plant": { "model_name": "room", "guid": "{...}" },
//!   "states": ["T1", "T2", "T3"], "controls": ["P1", "P2", "P3"],
//!   "encoded_states": ["T1", "T2", "T3"],
//!   "circuit": { "n_qubits": 3, "layers": 4, ..., "readout_qubits": [0, 1, 2] },
//!   "vqc": { "n_qubits": 3, "encoded_states": [0, 1, 2], "offset": [...], ... },
//!   "parameters": [...], "trained": { "mode": "receding", "seed": 0 } }
//! ```
//!
//! `circuit` is `vqc`'s circuit written out (its readouts are the qubits
//! 0..m-1); [`PolicyFile::load`] refuses a file where the two disagree.
//! The shots, gradient method and shot seed in `vqc` are how the policy was
//! trained; a run that loads the file uses its own.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::circuit::CircuitSpec;
use crate::vqc::VqcConfig;

/// The value of `format`.
pub const FORMAT: &str = "qimpc-policy";
/// The version this build writes and reads.
pub const VERSION: u64 = 1;
/// Files larger than this are refused unread (16 MiB).
pub const MAX_POLICY_BYTES: u64 = 16 << 20;

/// The plant a policy was trained on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantRef {
    /// The FMU's modelName.
    pub model_name: String,
    /// The FMU's guid.
    pub guid: String,
}

/// Where a policy came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trained {
    /// The mode it was trained in (`online`, `receding`).
    pub mode: String,
    /// The seed of the run.
    pub seed: u64,
}

/// A saved policy (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u64,
    /// The plant it was trained on.
    pub plant: PlantRef,
    /// The plant's states (Real outputs) the policy measures, in order.
    pub states: Vec<String>,
    /// The plant's controls (Real inputs) it sets, in order.
    pub controls: Vec<String>,
    /// The names of `vqc.encoded_states`, in qubit order.
    pub encoded_states: Vec<String>,
    /// The circuit (qubits, layers, encoding, entangler, reupload, readouts).
    pub circuit: CircuitSpec,
    /// The policy: circuit, normalisation, action map, control bounds.
    pub vqc: VqcConfig,
    /// The trained parameters theta (`circuit`'s 3 n L).
    pub parameters: Vec<f64>,
    /// Where it came from.
    pub trained: Trained,
}

/// Why a policy file cannot be used; every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum PolicyFileError {
    /// Reading or writing failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// Not JSON, or not the document's shape.
    #[error("{path}: not a qimpc policy file: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message.
        message: String,
    },
    /// Another kind of document.
    #[error("{path}: `format` is {found}, not \"{FORMAT}\": not a qimpc policy file")]
    Format {
        /// The file.
        path: String,
        /// The format found (JSON).
        found: String,
    },
    /// A version this build does not read.
    #[error("{path}: `version` is {found}; this qimpc-cosim reads version {VERSION} only")]
    Version {
        /// The file.
        path: String,
        /// The version found (JSON).
        found: String,
    },
    /// A field is wrong in itself or does not fit the plant.
    #[error("{path}: `{field}`: {reason}")]
    Field {
        /// The file.
        path: String,
        /// The field at fault.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

impl PolicyFile {
    /// A policy document for `vqc` with parameters `theta`, trained on the
    /// plant `plant` with these state and control names.
    pub fn new(
        plant: PlantRef,
        states: &[String],
        controls: &[String],
        vqc: &VqcConfig,
        theta: &[f64],
        trained: Trained,
    ) -> Self {
        Self {
            format: FORMAT.into(),
            version: VERSION,
            plant,
            states: states.to_vec(),
            controls: controls.to_vec(),
            encoded_states: vqc
                .encoded_states
                .iter()
                .map(|&i| states.get(i).cloned().unwrap_or_default())
                .collect(),
            circuit: vqc.circuit_spec(),
            vqc: vqc.clone(),
            parameters: theta.to_vec(),
            trained,
        }
    }

    /// Writes the document to `path` atomically.
    pub fn save(&self, path: &Path) -> Result<(), PolicyFileError> {
        let io = |source| PolicyFileError::Io {
            path: path.display().to_string(),
            source,
        };
        crate::report::write_atomic(path, self.to_json().as_bytes()).map_err(io)
    }

    /// The document as pretty JSON text, ending in a newline.
    pub fn to_json(&self) -> String {
        // Plain data (strings, numbers, vectors): serialising cannot fail.
        let mut json = serde_json::to_string_pretty(self).unwrap_or_default();
        json.push('\n');
        json
    }

    /// Reads `path` (at most [`MAX_POLICY_BYTES`]) and checks the format,
    /// the version and that the document is consistent in itself.
    pub fn load(path: &Path) -> Result<Self, PolicyFileError> {
        let name = path.display().to_string();
        let text = read(path).map_err(|source| PolicyFileError::Io {
            path: name.clone(),
            source,
        })?;
        Self::parse(&text, &name)
    }

    /// Parses a document; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, PolicyFileError> {
        let parse = |e: serde_json::Error| PolicyFileError::Parse {
            path: origin.into(),
            message: e.to_string(),
        };
        // Format and version first: a newer document is refused as such,
        // not for the fields this version does not know.
        let value: serde_json::Value = serde_json::from_str(text).map_err(parse)?;
        let found = |key: &str| {
            value
                .get(key)
                .map_or("missing".to_string(), |v| v.to_string())
        };
        if value.get("format").and_then(|v| v.as_str()) != Some(FORMAT) {
            return Err(PolicyFileError::Format {
                path: origin.into(),
                found: found("format"),
            });
        }
        if value.get("version").and_then(|v| v.as_u64()) != Some(VERSION) {
            return Err(PolicyFileError::Version {
                path: origin.into(),
                found: found("version"),
            });
        }
        let file: Self = serde_json::from_str(text).map_err(parse)?;
        file.check(origin)?;
        Ok(file)
    }

    fn field(origin: &str, field: &str, reason: String) -> PolicyFileError {
        PolicyFileError::Field {
            path: origin.into(),
            field: field.into(),
            reason,
        }
    }

    /// The document's own consistency.
    fn check(&self, origin: &str) -> Result<(), PolicyFileError> {
        let bad = |field: &str, reason: String| Err(Self::field(origin, field, reason));
        if let Err(e) = self.vqc.validate() {
            return bad("vqc", e.to_string());
        }
        if self.circuit != self.vqc.circuit_spec() {
            return bad(
                "circuit",
                "does not describe the circuit of `vqc` (edited by hand?)".into(),
            );
        }
        let n = self.vqc.n_params();
        if self.parameters.len() != n {
            return bad(
                "parameters",
                format!(
                    "{} values, but the circuit ({} qubits x {} layers) has {n} parameters",
                    self.parameters.len(),
                    self.circuit.n_qubits,
                    self.circuit.layers
                ),
            );
        }
        if let Some(i) = self.parameters.iter().position(|v| !v.is_finite()) {
            return bad("parameters", format!("value {i} is not finite"));
        }
        if self.controls.len() != self.vqc.n_controls() {
            return bad(
                "controls",
                format!(
                    "{} names, but `vqc` has {} control bounds",
                    self.controls.len(),
                    self.vqc.n_controls()
                ),
            );
        }
        for (q, &i) in self.vqc.encoded_states.iter().enumerate() {
            let Some(name) = self.states.get(i) else {
                return bad(
                    "vqc.encoded_states",
                    format!("index {i} is beyond the {} states", self.states.len()),
                );
            };
            if self.encoded_states.get(q) != Some(name) {
                return bad(
                    "encoded_states",
                    format!("qubit {q} encodes `{name}` (state {i} in `vqc`)"),
                );
            }
        }
        Ok(())
    }

    /// Checks the policy against a plant with these state and control
    /// names (in the run's order): an error names the field and the names
    /// that do not match. A different GUID of the same model is not an
    /// error (a rebuilt FMU): it is returned as a warning.
    pub fn check_plant(
        &self,
        origin: &str,
        plant: &PlantRef,
        states: &[String],
        controls: &[String],
    ) -> Result<Option<String>, PolicyFileError> {
        for (field, ours, theirs, what) in [
            ("states", &self.states, states, "states"),
            ("controls", &self.controls, controls, "controls"),
        ] {
            if ours.as_slice() != theirs {
                let missing: Vec<&str> = ours
                    .iter()
                    .filter(|n| !theirs.contains(n))
                    .map(String::as_str)
                    .collect();
                let reason = if missing.is_empty() {
                    format!(
                        "the policy's [{}] are not the run's {what} [{}] (in this order)",
                        ours.join(", "),
                        theirs.join(", ")
                    )
                } else {
                    format!(
                        "[{}] not among the run's {what} [{}] of {}",
                        missing.join(", "),
                        theirs.join(", "),
                        plant.model_name
                    )
                };
                return Err(Self::field(origin, field, reason));
            }
        }
        if self.plant.guid != plant.guid {
            return Ok(Some(format!(
                "{origin}: the policy was trained on {} with guid {}, this FMU ({}) has guid {}: \
                 used as the same model (a rebuilt FMU); check that it is",
                self.plant.model_name, self.plant.guid, plant.model_name, plant.guid
            )));
        }
        Ok(None)
    }
}

/// The file's text, refused unread beyond [`MAX_POLICY_BYTES`].
fn read(path: &Path) -> std::io::Result<String> {
    use std::io::Read as _;
    let f = std::fs::File::open(path)?;
    let mut bytes = Vec::new();
    f.take(MAX_POLICY_BYTES + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_POLICY_BYTES {
        return Err(std::io::Error::other(format!(
            "larger than {MAX_POLICY_BYTES} bytes: not a policy file"
        )));
    }
    String::from_utf8(bytes).map_err(|_| std::io::Error::other("not UTF-8 text"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> PolicyFile {
        let mut vqc = VqcConfig::new(2, vec![1], vec![-1.0], vec![1.0]);
        vqc.layers = 1;
        let theta: Vec<f64> = (0..6).map(|j| 0.1 * j as f64 + 1e-17).collect();
        PolicyFile::new(
            PlantRef {
                model_name: "m".into(),
                guid: "{g}".into(),
            },
            &["a".into(), "b".into()],
            &["u".into()],
            &vqc,
            &theta,
            Trained {
                mode: "online".into(),
                seed: 3,
            },
        )
    }

    #[test]
    fn a_policy_round_trips_bit_for_bit() {
        let p = sample();
        let dir = std::env::temp_dir().join(format!("qimpc-policy-file-{}", std::process::id()));
        let path = dir.join("policy.json");
        p.save(&path).unwrap();
        let q = PolicyFile::load(&path).unwrap();
        assert_eq!(p, q);
        assert_eq!(q.encoded_states, vec!["b".to_string()]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_documents_name_the_field() {
        let text = serde_json::to_string(&sample()).unwrap();
        let err = |t: &str| PolicyFile::parse(t, "p.json").unwrap_err().to_string();
        let e = err(&text.replace("\"version\":1", "\"version\":2"));
        assert_eq!(
            e,
            "p.json: `version` is 2; this qimpc-cosim reads version 1 only"
        );
        let e = err(&text.replace("qimpc-policy", "other"));
        assert!(e.starts_with("p.json: `format` is \"other\""), "{e}");
        let e = err("{}");
        assert!(e.contains("`format` is missing"), "{e}");
        let mut p = sample();
        p.parameters.pop();
        let e = err(&serde_json::to_string(&p).unwrap());
        assert!(e.starts_with("p.json: `parameters`: 5 values"), "{e}");
        let mut p = sample();
        p.circuit.layers = 2;
        let e = err(&serde_json::to_string(&p).unwrap());
        assert!(e.starts_with("p.json: `circuit`"), "{e}");
    }

    #[test]
    fn the_plant_check_names_what_differs_and_only_warns_on_the_guid() {
        let p = sample();
        let plant = |guid: &str| PlantRef {
            model_name: "m".into(),
            guid: guid.into(),
        };
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let ok = p.check_plant("p.json", &plant("{g}"), &names(&["a", "b"]), &names(&["u"]));
        assert_eq!(ok.unwrap(), None);
        let w = p
            .check_plant("p.json", &plant("{h}"), &names(&["a", "b"]), &names(&["u"]))
            .unwrap()
            .unwrap();
        assert!(w.contains("guid {g}") && w.contains("guid {h}"), "{w}");
        let e = p
            .check_plant("p.json", &plant("{g}"), &names(&["a", "c"]), &names(&["u"]))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("p.json: `states`: [b] not among"), "{e}");
        let e = p
            .check_plant("p.json", &plant("{g}"), &names(&["a", "b"]), &names(&["v"]))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("p.json: `controls`: [u] not among"), "{e}");
    }
}
