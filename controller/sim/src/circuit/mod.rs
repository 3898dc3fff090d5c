//! The variational circuit of algorithm.md section 1, compiled onto the
//! state-vector simulator.
//!
//! A [`CircuitSpec`] (serde) names the encoding, the number of layers L, the
//! entangler, the `reupload` option and the readout qubits; [`Circuit::new`]
//! validates it and compiles it into single-qubit blocks (each the fused
//! product of the consecutive rotations on one qubit) and entangling layers.
//!
//! - Inputs: the normalised state xh, encoded on qubits 0..n_inputs-1.
//! - Parameters: L x n x 3, flattened j = 3 (l n + q) + k with k = 0 phi,
//!   1 theta, 2 omega of Rot(phi, theta, omega) = RZ(omega) RY(theta) RZ(phi).
//! - Readouts: <Z_w> for `readout_qubits` in the order given.
//!
//! Every rotation of the circuit owns an angle *slot*: a parameter, or an
//! affine function coef xh_i + bias of one input. Gradients are computed per
//! slot and then gathered into d/dparams and d/dxh, so the adjoint method
//! differentiates in the trainable angles and in the encoded state in the
//! same backward sweep. Evaluation reuses a [`Workspace`] (no allocation on
//! the hot path).
//!
//! ```
//! use qimpc_sim::circuit::{Circuit, CircuitSpec, Encoding, Entangler};
//! let spec = CircuitSpec {
//!     n_qubits: 2, layers: 1, encoding: Encoding::HadamardRy,
//!     entangler: Entangler::Ring, reupload: false, n_inputs: 2,
//!     readout_qubits: vec![0],
//! };
//! let circuit = Circuit::new(&spec).unwrap();
//! let mut ws = circuit.workspace().unwrap();
//! let (mut z, mut dp, mut dx) = ([0.0], vec![0.0; 6], [0.0; 2]);
//! circuit.vjp(&mut ws, &[0.1, 0.2], &[0.3; 6], &[1.0], &mut z, &mut dp, &mut dx).unwrap();
//! ```

pub mod amplitude;
pub mod blocks;
mod draw;
mod grad;

use std::f64::consts::PI;

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::kernels::{self, EntanglerPerm, Mat2};
use crate::sample::{ShotRng, sample_expval_parity};
use crate::{SimError, permute};

pub use grad::{GradientMethod, Jacobian, SpsaSettings};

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

/// A rotation axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Axis {
    X,
    Y,
    Z,
}

/// Where a rotation angle comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Slot {
    /// params[j].
    Param(usize),
    /// coef xh[i] + bias.
    Input { i: usize, coef: f64, bias: f64 },
}

/// One gate of a single-qubit block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Gate {
    H,
    /// exp(-i angle P / 2) with the angle in slot `usize`.
    R(Axis, usize),
}

/// One step of the compiled circuit.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Op {
    /// Consecutive single-qubit gates on one qubit; index into `blocks`.
    Block(usize),
    Entangle(EntanglerPerm),
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Block {
    pub qubit: usize,
    pub gates: Vec<Gate>,
}

/// A validated, compiled circuit. Cheap to share; evaluation state lives in
/// a [`Workspace`].
#[derive(Debug, Clone)]
pub struct Circuit {
    spec: CircuitSpec,
    pub(crate) slots: Vec<Slot>,
    pub(crate) blocks: Vec<Block>,
    pub(crate) ops: Vec<Op>,
    /// slot of each parameter
    pub(crate) param_slot: Vec<usize>,
    /// the leading blocks, one per qubit 0..n-1, that act on |0...0>
    prefix: usize,
    /// per layer: its blocks (indices into `blocks`) and its entangler
    pub(crate) layers: Vec<(std::ops::Range<usize>, Option<EntanglerPerm>)>,
    /// the readouts as Z strings on the state *before* the last entangler
    /// (which is never applied for exact readouts)
    pub(crate) masks: Vec<usize>,
    /// the masks' sign tables over the low bits of an index
    /// ([`kernels::parity_tables`]), built once
    parity_tables: Vec<kernels::ParityTable>,
    /// on at most [`permute::BLOCK_BITS`] qubits, the entangler as a
    /// gather: amplitude d after it is amplitude `gather[d]` before
    gather: Vec<u32>,
    /// 2^(number of readouts): the joint outcomes of the readouts
    outcomes: usize,
    /// per slot: its block; per block: its layer
    pub(crate) slot_block: Vec<usize>,
    pub(crate) block_layer: Vec<usize>,
    /// per slot: whether its rotation lies in the causal cone of a readout
    /// (the slots SPSA perturbs, as PennyLane's graph check)
    pub(crate) live: Vec<bool>,
}

/// Reusable buffers for evaluating one [`Circuit`].
///
/// A forward pass uses one state vector (`psi`, every layer applied in
/// place); the first adjoint gradient adds the adjoint state `lam`, and with
/// L > 2 layers the states kept between layers (unless low-memory).
#[derive(Debug, Clone)]
pub struct Workspace {
    pub(crate) psi: Vec<Complex64>,
    /// empty until the first adjoint gradient
    pub(crate) lam: Vec<Complex64>,
    /// O(2^(n/2)) scratch of the product-state kernels
    pub(crate) small: Vec<Complex64>,
    pub(crate) saved: Vec<Complex64>,
    /// the state after the blocks of layers 1..L-2 (adjoint without undo);
    /// empty until the first adjoint gradient
    pub(crate) stored: Vec<Vec<Complex64>>,
    /// the state entering the blocks of layers 1..L-1 and the block
    /// matrices of the unshifted angles (parameter-shift restarts a shifted
    /// circuit at the layer of the shifted angle); allocated on first use
    pub(crate) entering: Vec<Vec<Complex64>>,
    pub(crate) base_mats: Vec<Mat2>,
    pub(crate) low_memory: bool,
    pub(crate) rdms: Vec<Mat2>,
    /// (qubit, matrix) of one layer's blocks, and their qubits
    pub(crate) layer_gates: Vec<(usize, Mat2)>,
    pub(crate) layer_qubits: Vec<usize>,
    pub(crate) angles: Vec<f64>,
    pub(crate) shifted: Vec<f64>,
    pub(crate) mats: Vec<Mat2>,
    /// the block matrices memoised by their angles ([`BlockMemo`])
    pub(crate) memo: BlockMemo,
    /// the copy of psi the small-state entangler gathers from
    pub(crate) ent_buf: Vec<Complex64>,
    pub(crate) dslot: Vec<f64>,
    pub(crate) zbuf: Vec<f64>,
    pub(crate) zbuf2: Vec<f64>,
    pub(crate) cot: Vec<f64>,
    pub(crate) vecs: Vec<[Complex64; 2]>,
    /// probabilities and shot counts of the readouts' joint outcomes
    pub(crate) outcome_probs: Vec<f64>,
    pub(crate) counts: Vec<u64>,
    /// one SPSA perturbation direction (one entry per slot)
    pub(crate) delta: Vec<f64>,
    pub(crate) spsa: grad::SpsaSettings,
    /// the SPSA iteration k of the gain c_k = h / (k + 1)^gamma
    pub(crate) spsa_k: u64,
}

impl Workspace {
    /// Whether the adjoint sweep undoes the circuit on the state (2 state
    /// vectors held) instead of keeping the state after every layer (L
    /// held; the default when they fit in memory and 4 GiB).
    pub fn is_low_memory(&self) -> bool {
        self.low_memory
    }

    /// Switches to the low-memory adjoint sweep and frees the kept states.
    pub fn force_low_memory(&mut self) {
        self.low_memory = true;
        self.stored = Vec::new();
    }
}

fn invalid(field: &'static str, reason: impl Into<String>) -> CircuitError {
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

fn check_finite(what: &'static str, v: &[f64]) -> Result<(), CircuitError> {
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

impl Circuit {
    /// Validates and compiles a description. Fails with
    /// [`SimError::TooManyQubits`] when the buffers would not fit in memory.
    pub fn new(spec: &CircuitSpec) -> Result<Self, CircuitError> {
        spec.validate()?;
        let n = spec.n_qubits;
        // a forward pass holds one state vector (a gradient allocates the
        // second on first use, and says so if it does not fit)
        crate::check_fits(n, 1)?;
        let mut slots = Vec::new();
        let mut blocks = Vec::new();
        let mut ops = Vec::new();
        let mut param_slot = vec![0; spec.n_params()];
        let mut layers = Vec::new();
        for l in 0..spec.layers {
            let first = blocks.len();
            for q in 0..n {
                let mut gates = Vec::new();
                if (l == 0 || spec.reupload) && q < spec.n_inputs {
                    let mut input = |gates: &mut Vec<Gate>, axis, coef, bias| {
                        slots.push(Slot::Input { i: q, coef, bias });
                        gates.push(Gate::R(axis, slots.len() - 1));
                    };
                    match spec.encoding {
                        Encoding::Rxyz => {
                            input(&mut gates, Axis::Y, PI, 0.0);
                            input(&mut gates, Axis::X, PI, PI / 2.0);
                            input(&mut gates, Axis::Z, PI / 2.0, 0.0);
                        }
                        Encoding::HadamardRy => {
                            gates.push(Gate::H);
                            input(&mut gates, Axis::Y, 1.0, 0.0);
                        }
                        Encoding::Ry => input(&mut gates, Axis::Y, PI, 0.0),
                    }
                }
                for (k, axis) in [Axis::Z, Axis::Y, Axis::Z].into_iter().enumerate() {
                    let j = 3 * (l * n + q) + k;
                    slots.push(Slot::Param(j));
                    param_slot[j] = slots.len() - 1;
                    gates.push(Gate::R(axis, slots.len() - 1));
                }
                blocks.push(Block { qubit: q, gates });
                ops.push(Op::Block(blocks.len() - 1));
            }
            // on 2 qubits ring and chain are both CNOT(0,1)
            let ent = match (spec.entangler, n) {
                (_, 1) | (Entangler::None, _) => None,
                (_, 2) | (Entangler::Chain, _) => Some(EntanglerPerm::Chain),
                (Entangler::Ring, _) => Some(EntanglerPerm::Ring),
            };
            if let Some(p) = ent {
                ops.push(Op::Entangle(p));
            }
            layers.push((first..blocks.len(), ent));
        }
        let z_mask = |w: usize| 1usize << (n - 1 - w);
        let masks: Vec<usize> = spec
            .readout_qubits
            .iter()
            .map(|&w| match layers.last().and_then(|l| l.1) {
                Some(p) => kernels::parity_mask_through(p, n, z_mask(w)),
                None => z_mask(w),
            })
            .collect();
        let live = causal_slots(n, &slots, &blocks, &ops, &spec.readout_qubits);
        let mut slot_block = vec![0; slots.len()];
        let mut block_layer = vec![0; blocks.len()];
        for (l, (range, _)) in layers.iter().enumerate() {
            for b in range.clone() {
                block_layer[b] = l;
                for g in &blocks[b].gates {
                    if let Gate::R(_, s) = *g {
                        slot_block[s] = b;
                    }
                }
            }
        }
        let gather = gather_table(n, layers.iter().find_map(|l| l.1));
        Ok(Circuit {
            live,
            slot_block,
            block_layer,
            spec: spec.clone(),
            slots,
            blocks,
            ops,
            param_slot,
            prefix: n,
            layers,
            parity_tables: kernels::parity_tables(n, &masks),
            gather,
            masks,
            outcomes: 1 << spec.readout_qubits.len(),
        })
    }

    /// The description this circuit was built from.
    pub fn spec(&self) -> &CircuitSpec {
        &self.spec
    }

    /// Number of qubits n.
    pub fn n_qubits(&self) -> usize {
        self.spec.n_qubits
    }

    /// Number of trainable parameters 3 n L.
    pub fn n_params(&self) -> usize {
        self.param_slot.len()
    }

    /// Number of encoded inputs.
    pub fn n_inputs(&self) -> usize {
        self.spec.n_inputs
    }

    /// Number of readouts.
    pub fn n_readouts(&self) -> usize {
        self.spec.readout_qubits.len()
    }

    /// Number of rotation angles (parameters plus encoding rotations): a
    /// parameter-shift gradient executes the circuit twice per angle.
    pub fn n_angles(&self) -> usize {
        self.slots.len()
    }

    /// Per angle slot, whether its rotation can influence a readout (it
    /// lies in the readouts' causal cone: an entangler joins both wires of
    /// each CNOT). SPSA perturbs only these, as `spsa_grad` perturbs only
    /// the parameters it does not find to have zero gradient from the
    /// circuit graph.
    pub fn live_slots(&self) -> &[bool] {
        &self.live
    }

    /// Allocates the buffers for evaluating this circuit.
    pub fn workspace(&self) -> Result<Workspace, CircuitError> {
        let n = self.n_qubits();
        let m = self.n_readouts();
        // keeping the states of layers 1..L-2 saves undoing psi in the
        // adjoint sweep; without the memory, undo instead
        let keep = self.spec.layers.saturating_sub(2);
        let low_memory = keep > 0
            && (crate::check_fits(n, 2 + keep).is_err()
                || crate::state_bytes(n) * keep as u128 > 4 << 30);
        Ok(Workspace {
            psi: crate::alloc_zeroed(n)?,
            lam: Vec::new(),
            small: vec![Complex64::new(0.0, 0.0); kernels::product_scratch_len(n)],
            saved: Vec::new(),
            stored: Vec::new(),
            entering: Vec::new(),
            base_mats: Vec::new(),
            low_memory,
            rdms: vec![kernels::mat_identity(); n],
            layer_gates: Vec::with_capacity(n),
            layer_qubits: Vec::with_capacity(n),
            angles: vec![0.0; self.slots.len()],
            shifted: vec![0.0; self.slots.len()],
            mats: vec![kernels::mat_identity(); self.blocks.len()],
            memo: BlockMemo::new(self.slots.len(), self.blocks.len()),
            ent_buf: Vec::with_capacity(self.gather.len()),
            dslot: vec![0.0; self.slots.len()],
            zbuf: vec![0.0; m],
            zbuf2: vec![0.0; m],
            cot: vec![0.0; m],
            vecs: vec![[Complex64::new(0.0, 0.0); 2]; n],
            outcome_probs: vec![0.0; self.outcomes],
            counts: vec![0; self.outcomes],
            delta: vec![0.0; self.slots.len()],
            spsa: grad::SpsaSettings::default(),
            spsa_k: 0,
        })
    }

    /// Allocates what the adjoint sweep needs beyond the forward pass (on
    /// first use): lam, and the states kept between layers.
    pub(crate) fn gradient_buffers(&self, ws: &mut Workspace) -> Result<(), CircuitError> {
        let n = self.n_qubits();
        if ws.lam.len() != ws.psi.len() {
            ws.lam = crate::alloc_zeroed(n)?;
        }
        let keep = self.spec.layers.saturating_sub(2);
        if !ws.low_memory && ws.stored.len() != keep {
            ws.stored = (0..keep)
                .map(|_| crate::alloc_zeroed(n))
                .collect::<Result<_, _>>()?;
        }
        Ok(())
    }

    pub(crate) fn check_ws(&self, ws: &Workspace) -> Result<(), CircuitError> {
        check_len("workspace", 1 << self.n_qubits(), ws.psi.len())?;
        check_len("workspace angles", self.slots.len(), ws.angles.len())
    }

    /// Checks x and params and writes every rotation angle into ws.angles.
    pub(crate) fn set_angles(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        params: &[f64],
    ) -> Result<(), CircuitError> {
        self.check_ws(ws)?;
        self.fill_angles(&mut ws.angles, x, params)
    }

    fn fill_angles(
        &self,
        angles: &mut [f64],
        x: &[f64],
        params: &[f64],
    ) -> Result<(), CircuitError> {
        check_len("x", self.n_inputs(), x.len())?;
        check_len("params", self.n_params(), params.len())?;
        check_finite("x", x)?;
        check_finite("params", params)?;
        for (a, s) in angles.iter_mut().zip(&self.slots) {
            *a = match *s {
                Slot::Param(j) => params[j],
                Slot::Input { i, coef, bias } => coef * x[i] + bias,
            };
        }
        Ok(())
    }

    /// Runs the circuit with the angles (one per slot; ws.shifted if
    /// `use_shifted`) into ws.psi, up to but excluding the last entangler
    /// (the readout masks account for it). Leaves the fused block matrices
    /// in ws.mats and the layer-0 product vectors in ws.vecs; with `store`,
    /// keeps the states after the blocks of layers 1..L-2 in ws.stored.
    pub(crate) fn run_angles(&self, ws: &mut Workspace, use_shifted: bool, store: bool) {
        let n = self.n_qubits();
        let store = store && !ws.low_memory;
        let Workspace {
            psi,
            small,
            angles,
            shifted,
            mats,
            memo,
            ent_buf,
            vecs,
            stored,
            layer_gates,
            ..
        } = ws;
        let angles: &[f64] = if use_shifted { shifted } else { angles };
        for (k, (m, b)) in mats.iter_mut().zip(&self.blocks).enumerate() {
            *m = memo.matrix(k, b, angles);
        }
        self.first_blocks_state(psi, small, vecs, mats);
        let last = self.layers.len() - 1;
        for (l, (blocks, ent)) in self.layers.iter().enumerate() {
            if l > 0 {
                layer_gates.clear();
                layer_gates.extend(blocks.clone().map(|b| (self.blocks[b].qubit, mats[b])));
                kernels::apply_mat2_many(psi, n, layer_gates);
                if store && l < last {
                    stored[l - 1].copy_from_slice(psi);
                }
            }
            if let (Some(p), true) = (ent, l < last) {
                self.entangle(psi, ent_buf, *p);
            }
        }
    }

    /// Applies the entangler `p` (the circuit's) to `psi`: on small states
    /// a gather from a copy in `buf` through the circuit's table, else
    /// [`permute::apply_entangler_in_place`] (the same permutation).
    fn entangle(&self, psi: &mut [Complex64], buf: &mut Vec<Complex64>, p: EntanglerPerm) {
        if self.gather.len() != psi.len() {
            return permute::apply_entangler_in_place(psi, self.n_qubits(), p, false);
        }
        buf.clear();
        buf.extend_from_slice(psi);
        for (a, &i) in psi.iter_mut().zip(&self.gather) {
            *a = buf[i as usize];
        }
    }

    /// The product state of the first layer's blocks (each qubit's block
    /// applied to |0>) into `psi`, with the block matrices `mats`.
    fn first_blocks_state(
        &self,
        psi: &mut [Complex64],
        small: &mut [Complex64],
        vecs: &mut [[Complex64; 2]],
        mats: &[Mat2],
    ) {
        for (v, op) in vecs.iter_mut().zip(&self.ops[..self.prefix]) {
            let Op::Block(b) = *op else {
                unreachable!("the first n ops are blocks")
            };
            *v = [mats[b][0][0], mats[b][1][0]];
        }
        kernels::product_state(psi, self.n_qubits(), vecs, small);
    }

    /// Runs the circuit from the blocks of layer `from` with the block
    /// matrices in ws.mats, up to but excluding the last entangler: from
    /// the product state when `from == 0`, else from ws.entering[from - 1].
    pub(crate) fn run_mats_from(&self, ws: &mut Workspace, from: usize) {
        let n = self.n_qubits();
        let Workspace {
            psi,
            small,
            mats,
            vecs,
            entering,
            layer_gates,
            ent_buf,
            ..
        } = ws;
        if from == 0 {
            self.first_blocks_state(psi, small, vecs, mats);
        } else {
            psi.copy_from_slice(&entering[from - 1]);
        }
        let last = self.layers.len() - 1;
        for (l, (blocks, ent)) in self.layers.iter().enumerate().skip(from) {
            if l > 0 {
                layer_gates.clear();
                layer_gates.extend(blocks.clone().map(|b| (self.blocks[b].qubit, mats[b])));
                kernels::apply_mat2_many(psi, n, layer_gates);
            }
            if let (Some(p), true) = (ent, l < last) {
                self.entangle(psi, ent_buf, *p);
            }
        }
    }

    /// Keeps the block matrices of ws.angles in ws.base_mats and the states
    /// entering layers 1..L-1 in ws.entering (none in low-memory mode or
    /// above 1 GiB), for
    /// shifted circuits that restart at their layer. Leaves ws.mats set.
    pub(crate) fn prepare_restarts(&self, ws: &mut Workspace) {
        for (k, (m, b)) in ws.mats.iter_mut().zip(&self.blocks).enumerate() {
            *m = ws.memo.matrix(k, b, &ws.angles);
        }
        ws.base_mats.clone_from(&ws.mats);
        let keep = self.layers.len() - 1;
        let n = self.n_qubits();
        if ws.low_memory || crate::state_bytes(n) * keep as u128 > 1 << 30 {
            ws.entering.clear();
            return;
        }
        let len = ws.psi.len();
        ws.entering
            .resize_with(keep, || vec![Complex64::new(0.0, 0.0); len]);
        // replay layer by layer, keeping the state entering each layer
        let Workspace {
            psi,
            small,
            mats,
            vecs,
            entering,
            layer_gates,
            ..
        } = ws;
        self.first_blocks_state(psi, small, vecs, mats);
        for (l, (blocks, ent)) in self.layers.iter().enumerate().take(keep) {
            if l > 0 {
                layer_gates.clear();
                layer_gates.extend(blocks.clone().map(|b| (self.blocks[b].qubit, mats[b])));
                kernels::apply_mat2_many(psi, n, layer_gates);
            }
            match ent {
                Some(p) => kernels::apply_entangler(psi, &mut entering[l], n, *p, false),
                None => entering[l].copy_from_slice(psi),
            }
            psi.copy_from_slice(&entering[l]);
        }
    }

    /// The circuit with slot `s` at `angle` (the others at ws.angles) into
    /// ws.psi, restarting at the slot's layer (after
    /// [`Circuit::prepare_restarts`]); ws.mats is left as ws.base_mats.
    pub(crate) fn run_shifted_slot(&self, ws: &mut Workspace, s: usize, angle: f64) {
        let b = self.slot_block[s];
        let saved = ws.angles[s];
        ws.angles[s] = angle;
        ws.mats[b] = ws.memo.matrix(b, &self.blocks[b], &ws.angles);
        ws.angles[s] = saved;
        let from = if ws.entering.is_empty() {
            0
        } else {
            self.block_layer[b]
        };
        self.run_mats_from(ws, from);
        ws.mats[b] = ws.base_mats[b];
    }

    /// The last entangler, which [`Circuit::run_angles`] leaves out.
    pub(crate) fn final_entangler(&self) -> Option<EntanglerPerm> {
        self.layers.last().and_then(|l| l.1)
    }

    /// The final state for inputs x and parameters (a copy; for tests and
    /// the CLI).
    pub fn state(&self, x: &[f64], params: &[f64]) -> Result<Vec<Complex64>, CircuitError> {
        let mut ws = self.workspace()?;
        self.set_angles(&mut ws, x, params)?;
        self.run_angles(&mut ws, false, false);
        if let Some(p) = self.final_entangler() {
            permute::apply_entangler_in_place(&mut ws.psi, self.n_qubits(), p, false);
        }
        Ok(ws.psi)
    }

    /// Exact readouts <Z_w> into `out` (one forward pass).
    pub fn expvals(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        params: &[f64],
        out: &mut [f64],
    ) -> Result<(), CircuitError> {
        check_len("out", self.n_readouts(), out.len())?;
        self.set_angles(ws, x, params)?;
        self.run_angles(ws, false, false);
        self.exact_readouts(&ws.psi, out);
        Ok(())
    }

    /// Readouts estimated from `shots` samples (exact when `shots == 0`).
    #[allow(clippy::too_many_arguments)]
    pub fn expvals_sampled(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        params: &[f64],
        shots: u64,
        rng: &mut ShotRng,
        out: &mut [f64],
    ) -> Result<(), CircuitError> {
        check_len("out", self.n_readouts(), out.len())?;
        self.set_angles(ws, x, params)?;
        self.run_angles(ws, false, false);
        self.readout(ws, shots, rng, out);
        Ok(())
    }

    /// Exact readouts of `psi`, the state before the last entangler (which
    /// the readout masks account for).
    pub(crate) fn exact_readouts(&self, psi: &[Complex64], out: &mut [f64]) {
        kernels::expval_parity_tables(psi, self.n_qubits(), &self.masks, &self.parity_tables, out);
    }

    /// Readouts of ws.psi (the state before the last entangler, which the
    /// readout masks account for), exact or sampled: with shots, the counts
    /// of the readouts' joint outcomes are one multinomial draw.
    pub(crate) fn readout(
        &self,
        ws: &mut Workspace,
        shots: u64,
        rng: &mut ShotRng,
        out: &mut [f64],
    ) {
        if shots == 0 {
            self.exact_readouts(&ws.psi, out);
        } else {
            sample_expval_parity(
                &ws.psi,
                &self.masks,
                shots,
                rng,
                &mut ws.outcome_probs,
                &mut ws.counts,
                out,
            );
        }
    }

    /// Draws the circuit as text in the style of PennyLane's `qml.draw`,
    /// angles rounded to `decimals` (None: gate names only).
    pub fn draw(
        &self,
        x: &[f64],
        params: &[f64],
        decimals: Option<usize>,
    ) -> Result<String, CircuitError> {
        let mut angles = vec![0.0; self.slots.len()];
        self.fill_angles(&mut angles, x, params)?;
        Ok(draw::draw(self, &angles, decimals))
    }
}

/// The gather table of entangler `perm` on `n` qubits (empty when there
/// is none or the state has more than [`permute::BLOCK_BITS`] qubits): the
/// source index of every amplitude, as [`kernels::apply_entangler`] reads.
fn gather_table(n: usize, perm: Option<EntanglerPerm>) -> Vec<u32> {
    match perm {
        Some(p) if n <= permute::BLOCK_BITS => {
            let index: Vec<Complex64> = (0..1u32 << n)
                .map(|i| Complex64::new(f64::from(i), 0.0))
                .collect();
            let mut out = index.clone();
            kernels::apply_entangler(&index, &mut out, n, p, false);
            out.iter().map(|c| c.re as u32).collect()
        }
        _ => Vec::new(),
    }
}

/// Which slots' rotations lie in the causal cone of the readouts: walking
/// the circuit backwards from the readout qubits, a CNOT joins its two wires
/// to the cone when either is in it.
fn causal_slots(
    n: usize,
    slots: &[Slot],
    blocks: &[Block],
    ops: &[Op],
    readouts: &[usize],
) -> Vec<bool> {
    let mut cone = vec![false; n];
    readouts.iter().for_each(|&w| cone[w] = true);
    let mut live = vec![false; slots.len()];
    for op in ops.iter().rev() {
        match *op {
            Op::Block(b) if cone[blocks[b].qubit] => {
                for g in &blocks[b].gates {
                    if let Gate::R(_, s) = *g {
                        live[s] = true;
                    }
                }
            }
            Op::Block(_) => {}
            Op::Entangle(p) => {
                let mut cnots: Vec<(usize, usize)> = (0..n - 1).map(|q| (q, q + 1)).collect();
                if p == EntanglerPerm::Ring {
                    cnots.push((n - 1, 0));
                }
                for &(c, t) in cnots.iter().rev() {
                    if cone[c] || cone[t] {
                        cone[c] = true;
                        cone[t] = true;
                    }
                }
            }
        }
    }
    live
}

pub(crate) fn gate_matrix(g: Gate, angles: &[f64]) -> Mat2 {
    match g {
        Gate::H => kernels::mat_h(),
        Gate::R(Axis::X, s) => kernels::mat_rx(angles[s]),
        Gate::R(Axis::Y, s) => kernels::mat_ry(angles[s]),
        Gate::R(Axis::Z, s) => kernels::mat_rz(angles[s]),
    }
}

/// The block matrices of the last angles seen, kept across evaluations: a
/// block whose angles are all unchanged (to the bit) is not recomputed, and
/// sin/cos of an unchanged half angle are not taken again. The parameters
/// of a trained policy stay fixed while its inputs change, so a forward
/// pass recomputes only the encoding blocks, with the sines of their
/// parameter gates kept. Every matrix is the one [`block_matrix`] computes
/// from the same angles, bit for bit.
#[derive(Debug, Clone)]
pub(crate) struct BlockMemo {
    /// per slot: the bits of its angle and (sin, cos) of half of it
    trig: Vec<(u64, f64, f64)>,
    /// per block: its matrix from the angles in `trig`, once computed
    mats: Vec<Option<Mat2>>,
}

impl BlockMemo {
    fn new(slots: usize, blocks: usize) -> Self {
        BlockMemo {
            trig: vec![(u64::MAX, 0.0, 0.0); slots],
            mats: vec![None; blocks],
        }
    }

    /// The matrix of block `k` (`b`) for `angles`.
    #[inline]
    pub(crate) fn matrix(&mut self, k: usize, b: &Block, angles: &[f64]) -> Mat2 {
        let mut same = true;
        for &g in &b.gates {
            if let Gate::R(_, s) = g {
                let bits = angles[s].to_bits();
                if self.trig[s].0 != bits {
                    let (sn, cs) = (angles[s] / 2.0).sin_cos();
                    self.trig[s] = (bits, sn, cs);
                    same = false;
                }
            }
        }
        match self.mats[k] {
            Some(m) if same => m,
            _ => {
                let m = block_product(b, |s| (self.trig[s].1, self.trig[s].2));
                self.mats[k] = Some(m);
                m
            }
        }
    }
}

/// The product of a block's gates, each applied to the rows of the running
/// product by its own sparse form (RZ is diagonal, RY real, RX and H two
/// terms per entry) instead of a general 2x2 product.
#[cfg(test)]
fn block_matrix(b: &Block, angles: &[f64]) -> Mat2 {
    block_product(b, |s| (angles[s] / 2.0).sin_cos())
}

/// [`block_matrix`] with (sin, cos) of each slot's half angle from `trig`.
#[inline]
fn block_product(b: &Block, trig: impl Fn(usize) -> (f64, f64)) -> Mat2 {
    let mut m = kernels::mat_identity();
    for &g in &b.gates {
        let [r0, r1] = m;
        m = match g {
            Gate::H => {
                let h = std::f64::consts::FRAC_1_SQRT_2;
                [
                    [(r0[0] + r1[0]) * h, (r0[1] + r1[1]) * h],
                    [(r0[0] - r1[0]) * h, (r0[1] - r1[1]) * h],
                ]
            }
            Gate::R(axis, slot) => {
                let (sn, cs) = trig(slot);
                match axis {
                    // [[c - i s, 0], [0, c + i s]]
                    Axis::Z => {
                        let (d0, d1) = (Complex64::new(cs, -sn), Complex64::new(cs, sn));
                        [[r0[0] * d0, r0[1] * d0], [r1[0] * d1, r1[1] * d1]]
                    }
                    // [[c, -s], [s, c]]
                    Axis::Y => [
                        [r0[0] * cs - r1[0] * sn, r0[1] * cs - r1[1] * sn],
                        [r0[0] * sn + r1[0] * cs, r0[1] * sn + r1[1] * cs],
                    ],
                    // [[c, -i s], [-i s, c]]
                    Axis::X => {
                        let mis = Complex64::new(0.0, -sn);
                        [
                            [r0[0] * cs + r1[0] * mis, r0[1] * cs + r1[1] * mis],
                            [r0[0] * mis + r1[0] * cs, r0[1] * mis + r1[1] * cs],
                        ]
                    }
                }
            }
        };
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_matrix_equals_the_product_of_the_gate_matrices() {
        let angles = [0.3, -1.7, 2.9, 0.45, -0.05, 4.0];
        let gates = vec![
            Gate::H,
            Gate::R(Axis::Y, 0),
            Gate::R(Axis::X, 1),
            Gate::R(Axis::Z, 2),
            Gate::R(Axis::Z, 3),
            Gate::R(Axis::Y, 4),
            Gate::R(Axis::Z, 5),
        ];
        let block = Block { qubit: 0, gates };
        let mut want = kernels::mat_identity();
        for &g in &block.gates {
            want = kernels::mat_mul(&gate_matrix(g, &angles), &want);
        }
        let got = block_matrix(&block, &angles);
        for (a, b) in got.iter().flatten().zip(want.iter().flatten()) {
            assert!((a - b).norm() < 1e-15, "{got:?} vs {want:?}");
        }
    }

    /// The small-state gather is the in-place entangler, amplitude for
    /// amplitude.
    #[test]
    fn gathered_entangler_equals_the_in_place_one() {
        for n in 1..=7 {
            for entangler in [Entangler::Ring, Entangler::Chain] {
                let spec = CircuitSpec {
                    n_qubits: n,
                    layers: 1,
                    encoding: Encoding::Ry,
                    entangler,
                    reupload: false,
                    n_inputs: 0,
                    readout_qubits: vec![0],
                };
                let c = Circuit::new(&spec).unwrap();
                let Some(p) = c.final_entangler() else {
                    continue;
                };
                let psi: Vec<Complex64> = (0..1 << n)
                    .map(|i| Complex64::new(i as f64, -(i as f64) / 3.0))
                    .collect();
                let (mut got, mut want, mut buf) = (psi.clone(), psi, Vec::new());
                c.entangle(&mut got, &mut buf, p);
                permute::apply_entangler_in_place(&mut want, n, p, false);
                assert_eq!(got, want, "n = {n}, {entangler:?}");
            }
        }
    }

    /// The memo gives block_matrix's bits whichever angles changed since
    /// the last call (none, some, all, a sign of zero), on every block of
    /// a reuploading circuit.
    #[test]
    fn memoised_blocks_equal_block_matrix_to_the_bit() {
        let spec = CircuitSpec {
            n_qubits: 3,
            layers: 3,
            encoding: Encoding::Rxyz,
            entangler: Entangler::Ring,
            reupload: true,
            n_inputs: 2,
            readout_qubits: vec![0],
        };
        let c = Circuit::new(&spec).unwrap();
        let mut memo = BlockMemo::new(c.slots.len(), c.blocks.len());
        let mut angles: Vec<f64> = (0..c.slots.len()).map(|j| 0.3 * j as f64 - 2.0).collect();
        for round in 0..6 {
            match round {
                1 => {}
                2 => angles[0] += 0.1,
                3 => angles.iter_mut().for_each(|a| *a *= -1.5),
                4 => angles[1] = -0.0,
                _ => angles[1] = 0.0,
            }
            for (k, b) in c.blocks.iter().enumerate() {
                let (got, want) = (memo.matrix(k, b, &angles), block_matrix(b, &angles));
                for (x, y) in got.iter().flatten().zip(want.iter().flatten()) {
                    assert_eq!(x.re.to_bits(), y.re.to_bits(), "round {round} block {k}");
                    assert_eq!(x.im.to_bits(), y.im.to_bits(), "round {round} block {k}");
                }
            }
        }
    }
}
