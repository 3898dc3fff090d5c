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
mod compiled;
mod draw;
mod grad;
mod spec;
#[cfg(test)]
mod tests;

use std::f64::consts::PI;

use num_complex::Complex64;

use crate::kernels::{self, EntanglerPerm, Mat2};
use crate::permute;
use crate::sample::{ShotRng, sample_expval_parity};

pub(crate) use compiled::*;
pub use grad::{GradientMethod, Jacobian, SpsaSettings};
pub use spec::*;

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
impl Circuit {
    /// Validates and compiles a description. Fails with
    /// [`SimError::TooManyQubits`](crate::SimError::TooManyQubits) when the buffers would not fit in memory.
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
