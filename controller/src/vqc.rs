//! The VQC policy u = map(<Z_w>(encode(xh), theta)) of algorithm.md
//! sections 1-3, implementing [`Policy`].
//!
//! # Configuration ([`VqcConfig`], serde, `deny_unknown_fields`)
//!
//! | field | meaning | default |
//! |---|---|---|
//! | `n_qubits` | qubits n | required |
//! | `layers` | layers L of Rot + entangler | 2 |
//! | `encoding` | `rxyz`, `hadamard-ry`, `ry` | `rxyz` |
//! | `entangler` | `ring`, `chain`, `none` | `ring` |
//! | `reupload` | repeat the encoding before every layer after the first | false |
//! | `encoded_states` | indices into the plant state x, encoded on qubits 0.. in this order | required |
//! | `offset`, `scale` | `xh_i = (x[encoded_states[i]] - offset_i) / scale_i`; empty = 0 and 1 | empty |
//! | `action_map` | `scale`: u = u_min + (z+1)/2 (u_max-u_min); `clip`: u = clip(z, u_min, u_max) | `scale` |
//! | `u_min`, `u_max` | control bounds, one per control; m = their length, readouts are qubits 0..m-1 | required |
//! | `shots` | 0 = exact expectations; M > 0 = M samples per circuit execution | 0 |
//! | `gradient` | `adjoint`, `parameter-shift`, `spsa`, `finite-difference`; absent = adjoint when exact, parameter-shift with shots | absent |
//! | `seed` | seed of the ChaCha generator of the shots and of the SPSA directions | 0 |
//! | `spsa` | `{ h, directions, gamma }` of the `spsa` gradient (see [`SpsaSettings`]) | `{ h = 0.2, directions = 1, gamma = 0 }` |
//! | `design` | `qubit-per-state`, `amplitude`, `blocks` (see [`Design`]) | `qubit-per-state` |
//! | `block`, `halo`, `shared` | `blocks`: zones per block k, neighbours encoded per side h, one parameter set for all blocks | 4, 1, false |
//!
//! Parameters theta are flattened j = 3 (l n + q) + k (k: phi, theta, omega
//! of Rot), `3 n L` in all. The VJP returns w^T du/dtheta and w^T du/dx with
//! one entry per plant state (0 for states that are not encoded); `clip`
//! has derivative 0 where the clip is active (as autograd through np.clip),
//! `scale` has (u_max - u_min)/2 everywhere. Either map keeps every applied
//! control inside [u_min, u_max].
//!
//! ```
//! use qimpc::policy::Policy;
//! use qimpc::vqc::{VqcConfig, VqcPolicy};
//! let cfg = VqcConfig::new(2, vec![0, 1], vec![-2.0], vec![2.0]);
//! let mut pi = VqcPolicy::new(cfg).unwrap();
//! let theta = vec![0.1; pi.n_params()];
//! let g = pi.vjp(&[1.0, 0.0], &theta, &[1.0]);
//! assert!(g.u[0].abs() <= 2.0 && g.dx.len() == 2);
//! ```

use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::circuit::amplitude::{self, AmplitudeCircuit};
use crate::circuit::blocks::{BlockCircuit, BlockSpec};
use crate::circuit::{
    Circuit, CircuitError, CircuitSpec, Encoding, Entangler, GradientMethod, SpsaSettings,
    Workspace,
};
use crate::policy::{Policy, PolicyVjp};
use crate::sim::sample::ShotRng;

/// Map from readouts z in [-1, 1] to controls in [u_min, u_max].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActionMap {
    /// u = u_min + (z + 1)/2 (u_max - u_min).
    #[default]
    Scale,
    /// u = clip(z, u_min, u_max) (the paper's).
    Clip,
}

fn default_layers() -> usize {
    2
}

/// How the encoded states meet the qubits: the scalable designs of the
/// building family (README, Scale) beside the paper's circuit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Design {
    /// One qubit per encoded state (the section 1 circuit on `n_qubits`).
    #[default]
    QubitPerState,
    /// K states as amplitudes on ceil(log2 K) + 1 qubits, projector
    /// readouts as sums of Pauli Z words ([`crate::circuit::amplitude`]);
    /// `n_qubits` is not used. Exact adjoint gradients only.
    Amplitude,
    /// Zones in blocks of `block`, one circuit of `block + 2 halo` qubits
    /// per block ([`crate::circuit::blocks`]); `n_qubits` is not used. State
    /// i of `encoded_states` is control i's zone.
    Blocks,
}

impl Design {
    fn is_default(&self) -> bool {
        *self == Design::QubitPerState
    }
}

fn default_block() -> usize {
    4
}
fn default_halo() -> usize {
    1
}
fn is_default_block(b: &usize) -> bool {
    *b == default_block()
}
fn is_default_halo(h: &usize) -> bool {
    *h == default_halo()
}
fn is_false(b: &bool) -> bool {
    !*b
}

/// Configuration of a [`VqcPolicy`] (see the module docs for every field).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VqcConfig {
    /// Number of qubits n.
    pub n_qubits: usize,
    /// Number of layers L (default 2).
    #[serde(default = "default_layers")]
    pub layers: usize,
    /// Encoding of xh (default `rxyz`).
    #[serde(default)]
    pub encoding: Encoding,
    /// Entangler after each layer (default `ring`).
    #[serde(default)]
    pub entangler: Entangler,
    /// Re-encode before every layer after the first (default false).
    #[serde(default)]
    pub reupload: bool,
    /// Indices into the plant state of the encoded states, in qubit order.
    pub encoded_states: Vec<usize>,
    /// Offsets of the normalisation, one per encoded state (empty: 0).
    #[serde(default)]
    pub offset: Vec<f64>,
    /// Scales of the normalisation, one per encoded state (empty: 1).
    #[serde(default)]
    pub scale: Vec<f64>,
    /// The action map (default `scale`).
    #[serde(default)]
    pub action_map: ActionMap,
    /// Lower control bounds, one per control.
    pub u_min: Vec<f64>,
    /// Upper control bounds, one per control.
    pub u_max: Vec<f64>,
    /// Shots per circuit execution (0 = exact, the default).
    #[serde(default)]
    pub shots: u64,
    /// Gradient method (default: adjoint if exact, parameter-shift if shots).
    #[serde(default)]
    pub gradient: Option<GradientMethod>,
    /// Seed of the shot generator (default 0).
    #[serde(default)]
    pub seed: u64,
    /// Settings of the `spsa` gradient (default: h = 0.2, one direction,
    /// fixed step).
    #[serde(default)]
    pub spsa: SpsaSettings,
    /// The circuit design (default `qubit-per-state`).
    #[serde(default, skip_serializing_if = "Design::is_default")]
    pub design: Design,
    /// `blocks`: zones per block (default 4).
    #[serde(default = "default_block", skip_serializing_if = "is_default_block")]
    pub block: usize,
    /// `blocks`: neighbour zones encoded on either side (default 1).
    #[serde(default = "default_halo", skip_serializing_if = "is_default_halo")]
    pub halo: usize,
    /// `blocks`: one parameter set for every block (default false).
    #[serde(default, skip_serializing_if = "is_false")]
    pub shared: bool,
}

impl VqcConfig {
    /// A config with the defaults: L = 2, `rxyz`, `ring`, no reupload,
    /// offset 0, scale 1, `scale` map, exact, adjoint, seed 0.
    pub fn new(
        n_qubits: usize,
        encoded_states: Vec<usize>,
        u_min: Vec<f64>,
        u_max: Vec<f64>,
    ) -> Self {
        VqcConfig {
            n_qubits,
            layers: default_layers(),
            encoding: Encoding::default(),
            entangler: Entangler::default(),
            reupload: false,
            encoded_states,
            offset: Vec::new(),
            scale: Vec::new(),
            action_map: ActionMap::default(),
            u_min,
            u_max,
            shots: 0,
            gradient: None,
            seed: 0,
            spsa: SpsaSettings::default(),
            design: Design::QubitPerState,
            block: default_block(),
            halo: default_halo(),
            shared: false,
        }
    }

    /// The block-local ansatz this config describes (design `blocks`).
    pub fn block_spec(&self) -> BlockSpec {
        BlockSpec {
            zones: self.encoded_states.len(),
            block: self.block,
            halo: self.halo,
            shared: self.shared,
            layers: self.layers,
            encoding: self.encoding,
            entangler: self.entangler,
            reupload: self.reupload,
        }
    }

    /// Number of trainable parameters.
    pub fn n_params(&self) -> usize {
        match self.design {
            Design::QubitPerState => self.circuit_spec().n_params(),
            Design::Amplitude => {
                let n = amplitude::qubits_for(self.encoded_states.len(), self.n_controls());
                3 * n * self.layers
            }
            Design::Blocks => self.block_spec().n_params(),
        }
    }

    /// Number of controls m.
    pub fn n_controls(&self) -> usize {
        self.u_min.len()
    }

    /// The circuit this config describes: readouts 0..m-1 on `n_qubits`;
    /// for `blocks` a full block's circuit, for `amplitude` the ansatz
    /// after the state preparation.
    pub fn circuit_spec(&self) -> CircuitSpec {
        match self.design {
            Design::QubitPerState => {}
            Design::Blocks => {
                let s = self.block_spec();
                return s.block_spec(s.block.min(s.zones));
            }
            Design::Amplitude => {
                let n = amplitude::qubits_for(self.encoded_states.len(), self.n_controls());
                return CircuitSpec {
                    n_qubits: n,
                    layers: self.layers,
                    encoding: Encoding::Ry,
                    entangler: self.entangler,
                    reupload: false,
                    n_inputs: 0,
                    readout_qubits: vec![n - 1],
                };
            }
        }
        CircuitSpec {
            n_qubits: self.n_qubits,
            layers: self.layers,
            encoding: self.encoding,
            entangler: self.entangler,
            reupload: self.reupload,
            n_inputs: self.encoded_states.len(),
            readout_qubits: (0..self.n_controls()).collect(),
        }
    }

    /// The gradient method in effect.
    pub fn gradient_method(&self) -> GradientMethod {
        self.gradient.unwrap_or(if self.shots == 0 {
            GradientMethod::Adjoint
        } else {
            GradientMethod::ParameterShift
        })
    }

    /// Checks the config, naming the field at fault.
    pub fn validate(&self) -> Result<(), VqcError> {
        let bad = |field: &'static str, reason: String| Err(VqcError::Config { field, reason });
        let k = self.encoded_states.len();
        let m = self.u_min.len();
        match self.design {
            Design::QubitPerState => {}
            Design::Amplitude => {
                if k == 0 {
                    return bad(
                        "encoded_states",
                        "amplitude encoding needs at least one state".into(),
                    );
                }
                if self.shots > 0 || self.gradient.is_some_and(|g| g != GradientMethod::Adjoint) {
                    return bad(
                        "gradient",
                        "the amplitude design has exact adjoint gradients only (shots = 0)".into(),
                    );
                }
            }
            Design::Blocks => {
                if k != m {
                    return bad(
                        "encoded_states",
                        format!(
                            "the blocks design pairs zone i with control i: {k} encoded states, {m} controls"
                        ),
                    );
                }
                self.block_spec().validate().map_err(map_circuit_field)?;
            }
        }
        if self.design == Design::QubitPerState
            && (self.n_qubits == 0 || self.n_qubits > crate::sim::MAX_QUBITS)
        {
            return bad(
                "n_qubits",
                format!("{} is not in 1..={}", self.n_qubits, crate::sim::MAX_QUBITS),
            );
        }
        if self.design == Design::QubitPerState && k > self.n_qubits {
            return bad(
                "encoded_states",
                format!("{k} encoded states do not fit on {} qubits", self.n_qubits),
            );
        }
        for (i, s) in self.encoded_states.iter().enumerate() {
            if self.encoded_states[..i].contains(s) {
                return bad("encoded_states", format!("state {s} is listed twice"));
            }
        }
        if !self.offset.is_empty() && self.offset.len() != k {
            return bad(
                "offset",
                format!("has {} entries for {k} encoded states", self.offset.len()),
            );
        }
        if let Some(o) = self.offset.iter().find(|o| !o.is_finite()) {
            return bad("offset", format!("{o} is not finite"));
        }
        if !self.scale.is_empty() && self.scale.len() != k {
            return bad(
                "scale",
                format!("has {} entries for {k} encoded states", self.scale.len()),
            );
        }
        // A subnormal scale has no finite reciprocal: every state would
        // normalise to an infinite angle.
        if let Some((i, s)) = self.scale.iter().enumerate().find(|(_, s)| !s.is_normal()) {
            return bad(
                "scale",
                format!(
                    "scale[{i}] = {s:e} is not a finite non-zero number whose reciprocal is \
                     finite (|scale| >= {:e})",
                    f64::MIN_POSITIVE
                ),
            );
        }
        if m == 0 {
            return bad("u_min", "at least one control is needed".into());
        }
        if self.design == Design::QubitPerState && m > self.n_qubits {
            return bad(
                "u_min",
                format!(
                    "{m} controls need {m} readout qubits, only {} qubits",
                    self.n_qubits
                ),
            );
        }
        if self.u_max.len() != m {
            return bad(
                "u_max",
                format!("has {} entries, u_min has {m}", self.u_max.len()),
            );
        }
        for (i, (lo, hi)) in self.u_min.iter().zip(&self.u_max).enumerate() {
            if !lo.is_finite() {
                return bad("u_min", format!("u_min[{i}] = {lo} is not finite"));
            }
            if !hi.is_finite() || hi <= lo {
                return bad(
                    "u_max",
                    format!("u_max[{i}] = {hi} is not a finite number above u_min[{i}] = {lo}"),
                );
            }
        }
        if let Some(reason) = self.gradient.and_then(|g| g.refuses_shots(self.shots)) {
            return bad("gradient", reason.into());
        }
        self.spsa.validate().map_err(map_circuit_field)?;
        self.circuit_spec().validate().map_err(map_circuit_field)
    }
}

fn map_circuit_field(e: CircuitError) -> VqcError {
    match e {
        CircuitError::Invalid { field, reason } => VqcError::Config {
            field: match field {
                "n_inputs" => "encoded_states",
                "readout_qubits" => "u_min",
                f => f,
            },
            reason,
        },
        e => VqcError::Circuit(e),
    }
}

/// The largest normalised state |xh| fed to the circuit (1e100): far past
/// any meaningful angle, and its squares and products with the encodings'
/// constants stay finite.
const MAX_XH: f64 = 1e100;

/// `v` held inside [-[`MAX_XH`], [`MAX_XH`]] (NaN stays NaN, for the
/// circuit to refuse by name).
fn saturate(v: f64) -> f64 {
    if v.abs() > MAX_XH {
        MAX_XH.copysign(v)
    } else {
        v
    }
}

/// u_c and du_c/dz_c for readout z of control c.
#[inline]
fn map_one(cfg: &VqcConfig, c: usize, z: f64) -> (f64, f64) {
    let (lo, hi) = (cfg.u_min[c], cfg.u_max[c]);
    match cfg.action_map {
        ActionMap::Scale => {
            let u = lo + (z + 1.0) / 2.0 * (hi - lo);
            (u.clamp(lo, hi), (hi - lo) / 2.0)
        }
        ActionMap::Clip => {
            let u = z.clamp(lo, hi);
            (u, f64::from(u != lo && u != hi))
        }
    }
}

/// Errors of the VQC policy.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VqcError {
    /// The config is invalid; names the field.
    #[error("invalid VQC config: `{field}`: {reason}")]
    Config {
        /// The field at fault.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The plant state is too short for `encoded_states`.
    #[error("plant state has {len} entries but encoded_states refers to state {index}")]
    StateTooShort {
        /// Length of x.
        len: usize,
        /// The largest encoded index.
        index: usize,
    },
    /// A circuit error (lengths of theta or w, non-finite values, memory).
    #[error(transparent)]
    Circuit(#[from] CircuitError),
}

/// Controls with their Jacobians.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyJacobian {
    /// The controls u.
    pub u: Vec<f64>,
    /// `du_dtheta[c][j]`.
    pub du_dtheta: Vec<Vec<f64>>,
    /// `du_dx[c][s]`, one column per plant state.
    pub du_dx: Vec<Vec<f64>>,
}

/// The circuits of the scalable designs (the `qubit-per-state` circuit is
/// [`VqcPolicy::circuit`] itself).
#[derive(Debug, Clone)]
enum Scalable {
    Amplitude(AmplitudeCircuit),
    Blocks(BlockCircuit),
}

/// The variational-circuit policy (see the module docs).
#[derive(Debug, Clone)]
pub struct VqcPolicy {
    cfg: VqcConfig,
    scalable: Option<Scalable>,
    circuit: Circuit,
    ws: Workspace,
    rng: ShotRng,
    executions: u64,
    /// the parameters of the last gradient, and how many distinct ones
    /// there were (the optimiser step k of the SPSA gain)
    last_theta: Vec<f64>,
    gradient_steps: u64,
    offset: Vec<f64>,
    scale: Vec<f64>,
    xh: Vec<f64>,
    z: Vec<f64>,
    dxh: Vec<f64>,
    /// The error of the last trait call that could not be evaluated.
    last_error: Option<VqcError>,
}

impl VqcPolicy {
    /// Validates the config and builds the circuit and its buffers.
    pub fn new(cfg: VqcConfig) -> Result<Self, VqcError> {
        cfg.validate()?;
        let circuit = Circuit::new(&cfg.circuit_spec()).map_err(map_circuit_field)?;
        let mut ws = circuit.workspace()?;
        ws.set_spsa(cfg.spsa.clone()).map_err(map_circuit_field)?;
        let k = cfg.encoded_states.len();
        let m = cfg.n_controls();
        let scalable = match cfg.design {
            Design::QubitPerState => None,
            Design::Amplitude => Some(Scalable::Amplitude(
                AmplitudeCircuit::new(k, m, cfg.layers, cfg.entangler)
                    .map_err(map_circuit_field)?,
            )),
            Design::Blocks => {
                let mut b = BlockCircuit::new(&cfg.block_spec()).map_err(map_circuit_field)?;
                b.set_spsa(&cfg.spsa).map_err(map_circuit_field)?;
                Some(Scalable::Blocks(b))
            }
        };
        let offset = if cfg.offset.is_empty() {
            vec![0.0; k]
        } else {
            cfg.offset.clone()
        };
        let scale = if cfg.scale.is_empty() {
            vec![1.0; k]
        } else {
            cfg.scale.clone()
        };
        Ok(VqcPolicy {
            rng: ShotRng::seed_from_u64(cfg.seed),
            scalable,
            circuit,
            ws,
            executions: 0,
            last_theta: Vec::new(),
            gradient_steps: 0,
            offset,
            scale,
            xh: vec![0.0; k],
            z: vec![0.0; m],
            dxh: vec![0.0; k],
            last_error: None,
            cfg,
        })
    }

    /// The config.
    pub fn config(&self) -> &VqcConfig {
        &self.cfg
    }

    /// The compiled circuit (`blocks`: the first block's; `amplitude`: the
    /// ansatz after the state preparation).
    pub fn circuit(&self) -> &Circuit {
        &self.circuit
    }

    /// The lines above a saved drawing (`circuit.txt`): what it shows.
    pub fn caption(&self, seed: u64, trained: bool) -> String {
        match &self.scalable {
            None => self.circuit.caption(seed, trained),
            Some(Scalable::Amplitude(a)) => a.caption(seed, trained),
            Some(Scalable::Blocks(b)) => b.caption(seed, trained),
        }
    }

    /// Circuit executions of one gradient.
    fn gradient_executions(&self, method: GradientMethod) -> u64 {
        match &self.scalable {
            None => method.executions_with(&self.circuit, &self.cfg.spsa),
            Some(Scalable::Amplitude(_)) => 1,
            Some(Scalable::Blocks(b)) => b.executions(method, &self.cfg.spsa),
        }
    }

    /// Circuit executions of one forward pass.
    fn forward_executions(&self) -> u64 {
        match &self.scalable {
            Some(Scalable::Blocks(b)) => b.n_blocks() as u64,
            _ => 1,
        }
    }

    /// Restarts the shot generator from `seed`.
    pub fn reseed(&mut self, seed: u64) {
        self.rng = ShotRng::seed_from_u64(seed);
    }

    /// `xh_i = (x[encoded_states[i]] - offset_i) / scale_i`.
    pub fn normalise(&self, x: &[f64], xh: &mut [f64]) -> Result<(), VqcError> {
        if let Some(&index) = self.cfg.encoded_states.iter().max() {
            if index >= x.len() {
                return Err(VqcError::StateTooShort {
                    len: x.len(),
                    index,
                });
            }
        }
        crate::circuit::check_len("xh", self.cfg.encoded_states.len(), xh.len())?;
        for (i, (&s, h)) in self
            .cfg
            .encoded_states
            .iter()
            .zip(xh.iter_mut())
            .enumerate()
        {
            // Saturated: a finite state far from the offset (or a small
            // scale) would overflow to an infinite angle, which no rotation
            // takes.
            *h = saturate((x[s] - self.offset[i]) / self.scale[i]);
        }
        Ok(())
    }

    /// Counts the optimiser steps for the SPSA gain: every mode takes all
    /// gradients of one optimiser step at the same theta, so k advances when
    /// theta changes.
    fn note_theta(&mut self, theta: &[f64]) {
        if self.last_theta.as_slice() != theta {
            if !self.last_theta.is_empty() {
                self.gradient_steps += 1;
            }
            self.last_theta.clear();
            self.last_theta.extend_from_slice(theta);
            self.ws.set_spsa_step(self.gradient_steps);
            if let Some(Scalable::Blocks(b)) = &mut self.scalable {
                b.set_spsa_step(self.gradient_steps);
            }
        }
    }

    fn load_xh(&mut self, x: &[f64]) -> Result<(), VqcError> {
        let mut xh = std::mem::take(&mut self.xh);
        let r = self.normalise(x, &mut xh);
        self.xh = xh;
        r
    }

    /// The action map applied to readouts z, with du_c/dz_c.
    pub fn map_action(&self, z: &[f64]) -> (Vec<f64>, Vec<f64>) {
        z.iter()
            .enumerate()
            .map(|(c, &zc)| map_one(&self.cfg, c, zc))
            .unzip()
    }

    /// The readouts z = <Z_w>, w = 0..m-1 (sampled when `shots > 0`); one
    /// circuit execution.
    pub fn readouts(&mut self, x: &[f64], theta: &[f64]) -> Result<Vec<f64>, VqcError> {
        let mut z = vec![0.0; self.z.len()];
        self.readouts_into(x, theta, &mut z)?;
        Ok(z)
    }

    /// [`VqcPolicy::readouts`] into `z` (m entries).
    fn readouts_into(&mut self, x: &[f64], theta: &[f64], z: &mut [f64]) -> Result<(), VqcError> {
        self.load_xh(x)?;
        crate::circuit::check_len("z", self.cfg.n_controls(), z.len())?;
        match &mut self.scalable {
            None => self.circuit.expvals_sampled(
                &mut self.ws,
                &self.xh,
                theta,
                self.cfg.shots,
                &mut self.rng,
                z,
            )?,
            Some(Scalable::Amplitude(a)) => a.expvals(&self.xh, theta, z)?,
            Some(Scalable::Blocks(b)) => {
                b.expvals(&self.xh, theta, self.cfg.shots, &mut self.rng, z)?
            }
        }
        self.executions += self.forward_executions();
        Ok(())
    }

    /// u = pi(x; theta), or an error naming the bad argument.
    pub fn try_act(&mut self, x: &[f64], theta: &[f64]) -> Result<Vec<f64>, VqcError> {
        let mut u = vec![0.0; self.z.len()];
        self.act_into(x, theta, &mut u)?;
        Ok(u)
    }

    /// [`VqcPolicy::try_act`] into `u` (m entries, left as they were on an
    /// error), allocating nothing: the controller FMU's evaluation.
    pub fn act_into(&mut self, x: &[f64], theta: &[f64], u: &mut [f64]) -> Result<(), VqcError> {
        crate::circuit::check_len("u", self.z.len(), u.len())?;
        let mut z = std::mem::take(&mut self.z);
        let r = self.readouts_into(x, theta, &mut z);
        if r.is_ok() {
            for (c, (uc, &zc)) in u.iter_mut().zip(&z).enumerate() {
                *uc = map_one(&self.cfg, c, zc).0;
            }
        }
        self.z = z;
        r
    }

    /// u with w^T du/dtheta and w^T du/dx, or an error naming the bad
    /// argument.
    pub fn try_vjp(&mut self, x: &[f64], theta: &[f64], w: &[f64]) -> Result<PolicyVjp, VqcError> {
        crate::circuit::check_len("w", self.z.len(), w.len())?;
        self.load_xh(x)?;
        let mut u = vec![0.0; w.len()];
        let mut dtheta = vec![0.0; self.cfg.n_params()];
        let method = self.cfg.gradient_method();
        self.note_theta(theta);
        let (cfg, circuit, ws, rng) = (&self.cfg, &self.circuit, &mut self.ws, &mut self.rng);
        let mut cot_of = |c: usize, zc: f64| {
            let (uc, du) = map_one(cfg, c, zc);
            u[c] = uc;
            w[c] * du
        };
        match &mut self.scalable {
            Some(Scalable::Amplitude(a)) => a.vjp(
                &self.xh,
                theta,
                &mut self.z,
                cot_of,
                &mut dtheta,
                &mut self.dxh,
            )?,
            Some(Scalable::Blocks(b)) => b.vjp(
                method,
                &self.xh,
                theta,
                cfg.shots,
                rng,
                &mut self.z,
                cot_of,
                &mut dtheta,
                &mut self.dxh,
            )?,
            None => circuit.vjp_from_readouts(
                ws,
                method,
                &self.xh,
                theta,
                cfg.shots,
                rng,
                &mut self.z,
                |z, cot| {
                    for c in 0..z.len() {
                        cot[c] = cot_of(c, z[c]);
                    }
                },
                &mut dtheta,
                &mut self.dxh,
            )?,
        }
        self.executions += self.gradient_executions(method);
        let mut dx = vec![0.0; x.len()];
        for (i, &s) in self.cfg.encoded_states.iter().enumerate() {
            dx[s] = self.dxh[i] / self.scale[i];
        }
        Ok(PolicyVjp { u, dtheta, dx })
    }

    /// u with the full Jacobians du/dtheta and du/dx (one backward sweep per
    /// control with adjoint).
    pub fn try_jacobian(&mut self, x: &[f64], theta: &[f64]) -> Result<PolicyJacobian, VqcError> {
        if self.scalable.is_some() {
            return self.jacobian_by_rows(x, theta);
        }
        self.load_xh(x)?;
        let method = self.cfg.gradient_method();
        self.note_theta(theta);
        let jac = self.circuit.jacobian(
            &mut self.ws,
            method,
            &self.xh,
            theta,
            self.cfg.shots,
            &mut self.rng,
        )?;
        self.executions += method.executions_with(&self.circuit, &self.cfg.spsa);
        let (u, du) = self.map_action(&jac.expvals);
        let du_dtheta = jac
            .d_params
            .iter()
            .zip(&du)
            .map(|(row, d)| row.iter().map(|v| v * d).collect())
            .collect();
        let du_dx = jac
            .d_x
            .iter()
            .zip(&du)
            .map(|(row, d)| {
                let mut full = vec![0.0; x.len()];
                for (i, &s) in self.cfg.encoded_states.iter().enumerate() {
                    full[s] = row[i] * d / self.scale[i];
                }
                full
            })
            .collect();
        Ok(PolicyJacobian {
            u,
            du_dtheta,
            du_dx,
        })
    }

    /// The Jacobians of a scalable design, one VJP per control.
    fn jacobian_by_rows(&mut self, x: &[f64], theta: &[f64]) -> Result<PolicyJacobian, VqcError> {
        let m = self.cfg.n_controls();
        let (mut du_dtheta, mut du_dx) = (Vec::with_capacity(m), Vec::with_capacity(m));
        let mut u = Vec::new();
        for c in 0..m {
            let w: Vec<f64> = (0..m).map(|i| f64::from(i == c)).collect();
            let g = self.try_vjp(x, theta, &w)?;
            du_dtheta.push(g.dtheta);
            du_dx.push(g.dx);
            u = g.u;
        }
        Ok(PolicyJacobian {
            u,
            du_dtheta,
            du_dx,
        })
    }

    /// The circuit drawn for state x and parameters theta (`qml.draw` style).
    pub fn draw(
        &self,
        x: &[f64],
        theta: &[f64],
        decimals: Option<usize>,
    ) -> Result<String, VqcError> {
        let mut xh = vec![0.0; self.xh.len()];
        self.normalise(x, &mut xh)?;
        Ok(match &self.scalable {
            None => self.circuit.draw(&xh, theta, decimals)?,
            Some(Scalable::Amplitude(a)) => a.draw(&xh, theta, decimals)?,
            Some(Scalable::Blocks(b)) => b.draw(&xh, theta, decimals)?,
        })
    }
}

/// The trait methods never panic: where [`VqcPolicy::try_act`] or
/// [`VqcPolicy::try_vjp`] fails (a wrong length of x, theta or w, a NaN),
/// they return the controls of the readouts z = 0 (inside the bounds) and
/// a zero gradient, and keep the error for [`VqcPolicy::take_error`]. The
/// loops check states and parameters for finiteness before they get here.
impl VqcPolicy {
    /// The error of the last trait call ([`Policy::act`], [`Policy::vjp`])
    /// that fell back to the neutral controls, if any (cleared).
    pub fn take_error(&mut self) -> Option<VqcError> {
        self.last_error.take()
    }

    /// The controls of readouts z = 0, inside [u_min, u_max].
    fn neutral_controls(&self) -> Vec<f64> {
        (0..self.cfg.n_controls())
            .map(|c| map_one(&self.cfg, c, 0.0).0)
            .collect()
    }
}

impl Policy for VqcPolicy {
    fn n_params(&self) -> usize {
        self.cfg.n_params()
    }

    fn n_controls(&self) -> usize {
        self.cfg.n_controls()
    }

    fn act(&mut self, x: &[f64], theta: &[f64]) -> Vec<f64> {
        self.try_act(x, theta).unwrap_or_else(|e| {
            self.last_error = Some(e);
            self.neutral_controls()
        })
    }

    fn vjp(&mut self, x: &[f64], theta: &[f64], w: &[f64]) -> PolicyVjp {
        self.try_vjp(x, theta, w).unwrap_or_else(|e| {
            self.last_error = Some(e);
            PolicyVjp {
                u: self.neutral_controls(),
                dtheta: vec![0.0; self.cfg.n_params()],
                dx: vec![0.0; x.len()],
            }
        })
    }

    fn executions(&self) -> u64 {
        self.executions
    }
}
