//! The compiled form of a circuit: parameter slots, gate blocks and ops,
//! their matrices and the memo that keeps them between evaluations.

use num_complex::Complex64;

use crate::kernels::{self, EntanglerPerm, Mat2};
use crate::permute;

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

/// The gather table of entangler `perm` on `n` qubits (empty when there
/// is none or the state has more than [`permute::BLOCK_BITS`] qubits): the
/// source index of every amplitude, as [`kernels::apply_entangler`] reads.
pub(crate) fn gather_table(n: usize, perm: Option<EntanglerPerm>) -> Vec<u32> {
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
pub(crate) fn causal_slots(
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
    pub(crate) fn new(slots: usize, blocks: usize) -> Self {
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
pub(crate) fn block_matrix(b: &Block, angles: &[f64]) -> Mat2 {
    block_product(b, |s| (angles[s] / 2.0).sin_cos())
}

/// [`block_matrix`] with (sin, cos) of each slot's half angle from `trig`.
#[inline]
pub(crate) fn block_product(b: &Block, trig: impl Fn(usize) -> (f64, f64)) -> Mat2 {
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
