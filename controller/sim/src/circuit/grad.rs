//! Gradients of the readouts: adjoint, parameter-shift, SPSA, finite
//! differences.
//!
//! All four differentiate per angle slot and then gather into d/dparams
//! and d/dxh (an input's slots add up, weighted by their coefficient).
//!
//! SPSA follows PennyLane's `qml.gradients.spsa_grad` (central strategy,
//! `approx_order = 2`): the slots are PennyLane's trainable tape
//! parameters, and for each of `num_directions` Rademacher directions Delta
//! (entries +-1, independent, from the run's seeded generator; 0 for a slot
//! outside the readouts' causal cone, which spsa_grad leaves out too) the
//! estimate of d<Z_w>/d(slot s) is
//! (<Z_w>(a + h Delta) - <Z_w>(a - h Delta)) / (2h) / Delta_s, averaged over
//! the directions. It is a drop-in replacement for parameter-shift in the
//! VJP (two executions per direction instead of two per angle), so every
//! mode uses it the same way: the estimate of cot^T dZ/d(slots) is gathered
//! into d/dparams and d/dxh, and backpropagation through a rollout proceeds
//! unchanged. The step follows `SPSAOptimizer`'s gain c_k = h / (k + 1)^gamma
//! (gamma = 0 by default: `spsa_grad`'s fixed h).
//!
//! The adjoint sweep keeps, per single-qubit block, only the 2x2 matrix
//! R = sum psi_pair lam_pair^H of the block's output: the derivative of
//! every rotation inside the block is Im Tr(P R) at that rotation, and R moves
//! through a gate G as G^H R G. A block therefore costs one pass over the
//! state (accumulate R and undo the block on psi and lam together), however
//! many rotations it fuses.

use std::f64::consts::FRAC_PI_2;

use serde::{Deserialize, Serialize};

use num_complex::Complex64;

use rand::Rng;

use super::{Axis, Circuit, CircuitError, Gate, Op, Slot, Workspace, check_len, gate_matrix};
use crate::kernels::{self, Mat2, mat_dagger, mat_mul};
use crate::permute;
use crate::sample::ShotRng;

/// 1 / delta, and 0 for an unperturbed slot (as PennyLane's `spsa_grad`).
fn inverse(delta: f64) -> f64 {
    if delta == 0.0 { 0.0 } else { 1.0 / delta }
}

/// How gradients of the readouts are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GradientMethod {
    /// One forward and one backward sweep (exact expectations only).
    #[default]
    Adjoint,
    /// Two circuits per angle shifted by +-pi/2; works with shots.
    ParameterShift,
    /// Simultaneous perturbation (PennyLane's `spsa_grad`): two circuits
    /// per random direction, settings in [`SpsaSettings`]; works with shots.
    Spsa,
    /// Central differences with step 1e-5 (for tests).
    FiniteDifference,
}

/// The settings of [`GradientMethod::Spsa`] (`[policy.spsa]` in an
/// experiment config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpsaSettings {
    /// Perturbation step h (rad): `spsa_grad`'s `h`, `SPSAOptimizer`'s `c`.
    /// Default 0.2 (SPSAOptimizer's c; spsa_grad's 1e-5 suits exact
    /// expectations only: shot noise is amplified by 1/h).
    #[serde(default = "default_h")]
    pub h: f64,
    /// Directions averaged per estimate (`num_directions`). Default 1.
    #[serde(default = "one")]
    pub directions: usize,
    /// Decay of the step, h_k = h / (k + 1)^gamma with k the optimiser step
    /// (`SPSAOptimizer`'s gamma, 0.101 there). Default 0: a fixed step.
    #[serde(default)]
    pub gamma: f64,
}

fn default_h() -> f64 {
    0.2
}
fn one() -> usize {
    1
}

impl Default for SpsaSettings {
    fn default() -> Self {
        Self {
            h: default_h(),
            directions: one(),
            gamma: 0.0,
        }
    }
}

impl SpsaSettings {
    /// Checks the settings; the error names the field at fault.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // rejects NaN too
    pub fn validate(&self) -> Result<(), CircuitError> {
        let bad = |field, reason: String| Err(CircuitError::Invalid { field, reason });
        if !(self.h > 0.0 && self.h.is_finite()) {
            return bad("spsa.h", format!("{} is not a finite step > 0", self.h));
        }
        if self.directions == 0 {
            return bad("spsa.directions", "must be at least 1".into());
        }
        if !(self.gamma >= 0.0 && self.gamma.is_finite()) {
            return bad(
                "spsa.gamma",
                format!("{} is not a finite number >= 0", self.gamma),
            );
        }
        Ok(())
    }

    /// The step h_k = h / (k + 1)^gamma at optimiser step k.
    pub fn step(&self, k: u64) -> f64 {
        if self.gamma == 0.0 {
            self.h
        } else {
            self.h / ((k + 1) as f64).powf(self.gamma)
        }
    }
}

impl Workspace {
    /// The SPSA settings gradients through this workspace use.
    pub fn spsa(&self) -> &SpsaSettings {
        &self.spsa
    }

    /// Sets the SPSA settings (checked; the error names the field).
    pub fn set_spsa(&mut self, spsa: SpsaSettings) -> Result<(), CircuitError> {
        spsa.validate()?;
        self.spsa = spsa;
        Ok(())
    }

    /// Sets the optimiser step k of the SPSA gain h_k = h / (k + 1)^gamma.
    pub fn set_spsa_step(&mut self, k: u64) {
        self.spsa_k = k;
    }
}

/// Step of [`GradientMethod::FiniteDifference`].
pub const FD_STEP: f64 = 1e-5;

/// Readouts and their full Jacobians.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Jacobian {
    /// <Z_w> for each readout.
    pub expvals: Vec<f64>,
    /// `d_params[w][j]` = d<Z_w>/dparams_j.
    pub d_params: Vec<Vec<f64>>,
    /// `d_x[w][i]` = d<Z_w>/dxh_i.
    pub d_x: Vec<Vec<f64>>,
}

impl GradientMethod {
    /// Circuit executions one gradient (VJP) of `circuit` costs, the
    /// forward pass included (SPSA with the default settings; see
    /// [`GradientMethod::executions_with`]).
    pub fn executions(self, circuit: &Circuit) -> u64 {
        self.executions_with(circuit, &SpsaSettings::default())
    }

    /// Circuit executions one gradient costs with these SPSA settings.
    pub fn executions_with(self, circuit: &Circuit, spsa: &SpsaSettings) -> u64 {
        match self {
            GradientMethod::Adjoint => 1,
            GradientMethod::Spsa => 1 + 2 * spsa.directions as u64,
            _ => 1 + 2 * circuit.n_angles() as u64,
        }
    }

    /// Why this method cannot run with `shots` samples per execution, if it
    /// cannot: the adjoint sweep needs exact expectation values.
    pub fn refuses_shots(self, shots: u64) -> Option<&'static str> {
        (shots > 0 && self == GradientMethod::Adjoint)
            .then_some("adjoint needs exact expectations (shots = 0); use parameter-shift")
    }
}

impl Circuit {
    /// The adjoint vector-Jacobian product: one forward and one backward
    /// sweep give the readouts `z` and the gradients of sum_w cot_w <Z_w>
    /// in the parameters (`d_params`) and in the inputs xh (`d_x`).
    #[allow(clippy::too_many_arguments)]
    pub fn vjp(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        params: &[f64],
        cot: &[f64],
        z: &mut [f64],
        d_params: &mut [f64],
        d_x: &mut [f64],
    ) -> Result<(), CircuitError> {
        let mut rng = <ShotRng as rand::SeedableRng>::seed_from_u64(0);
        self.vjp_with(
            ws,
            GradientMethod::Adjoint,
            x,
            params,
            cot,
            0,
            &mut rng,
            z,
            d_params,
            d_x,
        )
    }

    /// The VJP by any method; with `shots > 0` the readouts and the shifted
    /// circuits are sampled (adjoint then refuses: it needs exact states).
    #[allow(clippy::too_many_arguments)]
    pub fn vjp_with(
        &self,
        ws: &mut Workspace,
        method: GradientMethod,
        x: &[f64],
        params: &[f64],
        cot: &[f64],
        shots: u64,
        rng: &mut ShotRng,
        z: &mut [f64],
        d_params: &mut [f64],
        d_x: &mut [f64],
    ) -> Result<(), CircuitError> {
        check_len("cotangent", self.n_readouts(), cot.len())?;
        self.vjp_from_readouts(
            ws,
            method,
            x,
            params,
            shots,
            rng,
            z,
            |_, c| c.copy_from_slice(cot),
            d_params,
            d_x,
        )
    }

    /// The VJP whose cotangent depends on the readouts (an action map's
    /// derivative): one forward pass gives `z`, `cot_of(z, cot)` fills the
    /// cotangent, then the gradient of sum_w cot_w <Z_w> is computed (one
    /// backward sweep with adjoint).
    #[allow(clippy::too_many_arguments)]
    pub fn vjp_from_readouts(
        &self,
        ws: &mut Workspace,
        method: GradientMethod,
        x: &[f64],
        params: &[f64],
        shots: u64,
        rng: &mut ShotRng,
        z: &mut [f64],
        cot_of: impl FnOnce(&[f64], &mut [f64]),
        d_params: &mut [f64],
        d_x: &mut [f64],
    ) -> Result<(), CircuitError> {
        let m = self.n_readouts();
        check_len("readouts out", m, z.len())?;
        check_len("d_params", self.n_params(), d_params.len())?;
        check_len("d_x", self.n_inputs(), d_x.len())?;
        self.gradient_forward(ws, method, x, params, shots, rng, z)?;
        let mut cot = std::mem::take(&mut ws.cot);
        cot_of(z, &mut cot);
        match method {
            GradientMethod::Adjoint => self.adjoint_slots(ws, &cot),
            GradientMethod::ParameterShift | GradientMethod::FiniteDifference => {
                let mut dslot = std::mem::take(&mut ws.dslot);
                self.shifted_slots(ws, method, shots, rng, |s, dz| {
                    dslot[s] = dz.iter().zip(&cot).map(|(d, c)| d * c).sum();
                });
                ws.dslot = dslot;
            }
            GradientMethod::Spsa => {
                let mut dslot = std::mem::take(&mut ws.dslot);
                dslot.iter_mut().for_each(|d| *d = 0.0);
                let h = ws.spsa.step(ws.spsa_k);
                let reps = ws.spsa.directions;
                self.spsa_directions(ws, h, reps, None, shots, rng, |dz, delta| {
                    let c: f64 = dz.iter().zip(&cot).map(|(d, c)| d * c).sum();
                    for (d, &dl) in dslot.iter_mut().zip(delta) {
                        *d += c * inverse(dl) / reps as f64;
                    }
                });
                ws.dslot = dslot;
            }
        }
        ws.cot = cot;
        self.gather(&ws.dslot, d_params, d_x);
        Ok(())
    }

    /// The forward pass a gradient starts from: refuses a method that cannot
    /// run with `shots`, runs the circuit (keeping the layer states for the
    /// adjoint sweep) and reads the readouts into `z`.
    #[allow(clippy::too_many_arguments)]
    fn gradient_forward(
        &self,
        ws: &mut Workspace,
        method: GradientMethod,
        x: &[f64],
        params: &[f64],
        shots: u64,
        rng: &mut ShotRng,
        z: &mut [f64],
    ) -> Result<(), CircuitError> {
        if let Some(reason) = method.refuses_shots(shots) {
            return Err(CircuitError::Invalid {
                field: "gradient",
                reason: reason.into(),
            });
        }
        self.set_angles(ws, x, params)?;
        if method == GradientMethod::Adjoint {
            self.gradient_buffers(ws)?;
        }
        self.run_angles(ws, false, method == GradientMethod::Adjoint);
        self.readout(ws, shots, rng, z);
        Ok(())
    }

    /// Readouts and full Jacobians in the parameters and inputs. Adjoint
    /// costs one forward and one backward sweep per readout.
    pub fn jacobian(
        &self,
        ws: &mut Workspace,
        method: GradientMethod,
        x: &[f64],
        params: &[f64],
        shots: u64,
        rng: &mut ShotRng,
    ) -> Result<Jacobian, CircuitError> {
        let m = self.n_readouts();
        let mut expvals = vec![0.0; m];
        self.gradient_forward(ws, method, x, params, shots, rng, &mut expvals)?;
        let mut d_slots = vec![vec![0.0; self.slots.len()]; m];
        match method {
            GradientMethod::Adjoint => {
                // only the low-memory sweep changes psi
                if ws.low_memory {
                    if ws.saved.len() != ws.psi.len() {
                        ws.saved = ws.psi.clone();
                    } else {
                        ws.saved.copy_from_slice(&ws.psi);
                    }
                }
                let mut cot = vec![0.0; m];
                for (w, row) in d_slots.iter_mut().enumerate() {
                    if ws.low_memory {
                        ws.psi.copy_from_slice(&ws.saved);
                    }
                    cot.iter_mut()
                        .enumerate()
                        .for_each(|(k, c)| *c = f64::from(k == w));
                    self.adjoint_slots(ws, &cot);
                    row.copy_from_slice(&ws.dslot);
                }
            }
            GradientMethod::Spsa => {
                let h = ws.spsa.step(ws.spsa_k);
                let reps = ws.spsa.directions;
                self.spsa_rows(ws, h, reps, None, shots, rng, &mut d_slots);
            }
            _ => self.shifted_slots(ws, method, shots, rng, |s, dz| {
                for (row, d) in d_slots.iter_mut().zip(dz) {
                    row[s] = *d;
                }
            }),
        }
        Ok(self.jacobian_from_slots(expvals, &d_slots))
    }

    /// The SPSA Jacobian with the perturbation directions given (one entry
    /// per angle slot each, in circuit order: per layer and qubit, the
    /// encoding angles then phi, theta, omega, as PennyLane's tape
    /// parameters when the inputs are trainable) and step `h`: exactly
    /// `qml.gradients.spsa_grad(h=h, num_directions=directions.len())` with
    /// a sampler returning these directions.
    #[allow(clippy::too_many_arguments)]
    pub fn spsa_jacobian(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        params: &[f64],
        h: f64,
        directions: &[Vec<f64>],
        shots: u64,
        rng: &mut ShotRng,
    ) -> Result<Jacobian, CircuitError> {
        if !(h > 0.0 && h.is_finite()) || directions.is_empty() {
            return Err(CircuitError::Invalid {
                field: "spsa",
                reason: format!("needs a step h > 0 (got {h}) and at least one direction"),
            });
        }
        for d in directions {
            check_len("direction", self.slots.len(), d.len())?;
            super::check_finite("direction", d)?;
        }
        let m = self.n_readouts();
        let mut expvals = vec![0.0; m];
        self.gradient_forward(
            ws,
            GradientMethod::Spsa,
            x,
            params,
            shots,
            rng,
            &mut expvals,
        )?;
        let mut d_slots = vec![vec![0.0; self.slots.len()]; m];
        self.spsa_rows(
            ws,
            h,
            directions.len(),
            Some(directions),
            shots,
            rng,
            &mut d_slots,
        );
        Ok(self.jacobian_from_slots(expvals, &d_slots))
    }

    /// The Jacobian in the parameters and the inputs from per-readout rows
    /// over the angle slots.
    fn jacobian_from_slots(&self, expvals: Vec<f64>, d_slots: &[Vec<f64>]) -> Jacobian {
        let m = d_slots.len();
        let mut d_params = vec![vec![0.0; self.n_params()]; m];
        let mut d_x = vec![vec![0.0; self.n_inputs()]; m];
        for ((ds, dp), dx) in d_slots.iter().zip(&mut d_params).zip(&mut d_x) {
            self.gather(ds, dp, dx);
        }
        Jacobian {
            expvals,
            d_params,
            d_x,
        }
    }

    /// Per-readout SPSA rows d_slots[w][s], averaged over `reps` directions.
    #[allow(clippy::too_many_arguments)]
    fn spsa_rows(
        &self,
        ws: &mut Workspace,
        h: f64,
        reps: usize,
        given: Option<&[Vec<f64>]>,
        shots: u64,
        rng: &mut ShotRng,
        d_slots: &mut [Vec<f64>],
    ) {
        self.spsa_directions(ws, h, reps, given, shots, rng, |dz, delta| {
            for (row, d) in d_slots.iter_mut().zip(dz) {
                for (r, &dl) in row.iter_mut().zip(delta) {
                    *r += d * inverse(dl) / reps as f64;
                }
            }
        });
    }

    /// Calls `f(dz, delta)` for each of `reps` directions delta (the `given`
    /// ones, else Rademacher draws from `rng`) with the central difference
    /// dz = (<Z>(a + h delta) - <Z>(a - h delta)) / (2h). ws.angles must be
    /// set.
    #[allow(clippy::too_many_arguments)]
    fn spsa_directions(
        &self,
        ws: &mut Workspace,
        h: f64,
        reps: usize,
        given: Option<&[Vec<f64>]>,
        shots: u64,
        rng: &mut ShotRng,
        mut f: impl FnMut(&[f64], &[f64]),
    ) {
        let mut plus = std::mem::take(&mut ws.zbuf);
        let mut minus = std::mem::take(&mut ws.zbuf2);
        let mut delta = std::mem::take(&mut ws.delta);
        for r in 0..reps {
            match given {
                Some(g) => delta.copy_from_slice(&g[r]),
                None => {
                    for (d, &live) in delta.iter_mut().zip(&self.live) {
                        *d = match (live, live && rng.random::<bool>()) {
                            (false, _) => 0.0,
                            (true, true) => 1.0,
                            (true, false) => -1.0,
                        };
                    }
                }
            }
            for ((s, a), d) in ws.shifted.iter_mut().zip(&ws.angles).zip(&delta) {
                *s = a + h * d;
            }
            self.run_angles(ws, true, false);
            self.readout(ws, shots, rng, &mut plus);
            for ((s, a), d) in ws.shifted.iter_mut().zip(&ws.angles).zip(&delta) {
                *s = a - h * d;
            }
            self.run_angles(ws, true, false);
            self.readout(ws, shots, rng, &mut minus);
            for (p, mi) in plus.iter_mut().zip(&minus) {
                *p = (*p - mi) / (2.0 * h);
            }
            f(&plus, &delta);
        }
        ws.zbuf = plus;
        ws.zbuf2 = minus;
        ws.delta = delta;
    }

    /// d/dparams and d/dxh from per-slot derivatives.
    fn gather(&self, dslot: &[f64], d_params: &mut [f64], d_x: &mut [f64]) {
        for (d, &s) in d_params.iter_mut().zip(&self.param_slot) {
            *d = dslot[s];
        }
        d_x.iter_mut().for_each(|d| *d = 0.0);
        for (s, slot) in self.slots.iter().enumerate() {
            if let Slot::Input { i, coef, .. } = *slot {
                d_x[i] += coef * dslot[s];
            }
        }
    }

    /// The backward sweep after a forward pass (ws.psi at the end of the
    /// circuit before the last entangler, ws.mats, ws.vecs and ws.stored
    /// set): ws.dslot[s] = d(sum_w cot_w <Z_w>)/d(angle s).
    ///
    /// lam = O psi with O the readouts as Z strings; per layer from the
    /// last, the transition matrix of every block from the kept state and
    /// lam (valid for all blocks of a layer at once, since they act on
    /// distinct qubits), then lam is undone through the layer. Layer 0 acts
    /// on |0...0>, so its matrices come from one contraction of lam with the
    /// product state. psi is left untouched.
    fn adjoint_slots(&self, ws: &mut Workspace, cot: &[f64]) {
        if ws.low_memory {
            return self.adjoint_slots_undo(ws, cot);
        }
        let n = self.n_qubits();
        let Workspace {
            psi,
            lam,
            small,
            mats,
            dslot,
            angles,
            stored,
            rdms,
            vecs,
            layer_gates,
            layer_qubits,
            ..
        } = ws;
        kernels::apply_weighted_parity(psi, lam, n, &self.masks, cot);
        dslot.iter_mut().for_each(|d| *d = 0.0);
        let last = self.layers.len() - 1;
        for l in (1..=last).rev() {
            let state: &[Complex64] = if l == last { psi } else { &stored[l - 1] };
            let blocks = self.layers[l].0.clone();
            layer_qubits.clear();
            layer_qubits.extend(blocks.clone().map(|b| self.blocks[b].qubit));
            kernels::transition_rdm_many(state, lam, n, layer_qubits, &mut rdms[..blocks.len()]);
            layer_gates.clear();
            layer_gates.extend(
                blocks
                    .clone()
                    .map(|b| (self.blocks[b].qubit, mat_dagger(&mats[b]))),
            );
            kernels::apply_mat2_many(lam, n, layer_gates);
            for (k, b) in blocks.enumerate() {
                self.block_derivatives(b, rdms[k], angles, dslot);
            }
            if let Some(p) = self.layers[l - 1].1 {
                permute::apply_entangler_in_place(lam, n, p, true);
            }
        }
        kernels::product_transition_rdms(lam, n, vecs, small, rdms);
        for b in self.layers[0].0.clone() {
            self.block_derivatives(b, rdms[self.blocks[b].qubit], angles, dslot);
        }
    }

    /// d/d(angle) of every rotation in block `b` from the transition matrix
    /// R at the block's output: Im Tr(P R) at each rotation, R moving
    /// through a gate G as G^H R G.
    fn block_derivatives(&self, b: usize, mut r: Mat2, angles: &[f64], dslot: &mut [f64]) {
        for &g in self.blocks[b].gates.iter().rev() {
            if let Gate::R(axis, s) = g {
                // Im Tr(P R)
                dslot[s] += match axis {
                    Axis::Z => (r[0][0] - r[1][1]).im,
                    Axis::X => (r[1][0] + r[0][1]).im,
                    Axis::Y => (r[0][1] - r[1][0]).re,
                };
            }
            let gm = gate_matrix(g, angles);
            r = mat_mul(&mat_dagger(&gm), &mat_mul(&r, &gm));
        }
    }

    /// The low-memory sweep: undo every block on psi and lam together (one
    /// pass per block, see [`kernels::adjoint_block_step`]). Leaves psi and
    /// lam at the start of the circuit.
    fn adjoint_slots_undo(&self, ws: &mut Workspace, cot: &[f64]) {
        let n = self.n_qubits();
        let Workspace {
            psi,
            lam,
            mats,
            dslot,
            angles,
            ..
        } = ws;
        kernels::apply_weighted_parity(psi, lam, n, &self.masks, cot);
        dslot.iter_mut().for_each(|d| *d = 0.0);
        // the last entangler was never applied
        let ops = match self.final_entangler() {
            Some(_) => &self.ops[..self.ops.len() - 1],
            None => &self.ops[..],
        };
        for op in ops.iter().rev() {
            match *op {
                Op::Block(b) => {
                    let blk = &self.blocks[b];
                    let inv = mat_dagger(&mats[b]);
                    let r = kernels::adjoint_block_step(psi, lam, n, blk.qubit, &inv);
                    self.block_derivatives(b, r, angles, dslot);
                }
                Op::Entangle(p) => {
                    permute::apply_entangler_in_place(psi, n, p, true);
                    permute::apply_entangler_in_place(lam, n, p, true);
                }
            }
        }
    }

    /// Calls `f(slot, dz)` with d<Z>/d(angle slot) for every slot, by the
    /// shift rule (exact: (f(a+s) - f(a-s)) / (2 sin s), s = pi/2) or by
    /// central differences. ws.angles must be set.
    fn shifted_slots(
        &self,
        ws: &mut Workspace,
        method: GradientMethod,
        shots: u64,
        rng: &mut ShotRng,
        mut f: impl FnMut(usize, &[f64]),
    ) {
        let (step, denom) = match method {
            GradientMethod::FiniteDifference => (FD_STEP, 2.0 * FD_STEP),
            _ => (FRAC_PI_2, 2.0),
        };
        let mut plus = std::mem::take(&mut ws.zbuf);
        let mut minus = std::mem::take(&mut ws.zbuf2);
        // only the shifted angle's block changes, and the state before its
        // layer does not: each shifted circuit restarts there
        self.prepare_restarts(ws);
        for s in 0..self.slots.len() {
            let a = ws.angles[s];
            self.run_shifted_slot(ws, s, a + step);
            self.readout(ws, shots, rng, &mut plus);
            self.run_shifted_slot(ws, s, a + step - 2.0 * step);
            self.readout(ws, shots, rng, &mut minus);
            for (p, mi) in plus.iter_mut().zip(&minus) {
                *p = (*p - mi) / denom;
            }
            f(s, &plus);
        }
        ws.zbuf = plus;
        ws.zbuf2 = minus;
    }
}
