//! Stateless gate kernels over a state slice of length 2^n.
//!
//! Every kernel takes `(state, n, wires..., angles...)`; qubit q is bit
//! `n - 1 - q` of an index (qubit 0 most significant, PennyLane's order).
//! Gate matrices and signs are PennyLane's:
//!
//! - RX(a) = exp(-i a X/2) = [[c, -i s], [-i s, c]], c = cos(a/2), s = sin(a/2)
//! - RY(a) = exp(-i a Y/2) = [[c, -s], [s, c]]
//! - RZ(a) = exp(-i a Z/2) = diag(e^{-i a/2}, e^{+i a/2})
//! - Rot(phi, theta, omega) = RZ(omega) RY(theta) RZ(phi) (RZ(phi) first)
//! - H = [[1, 1], [1, -1]] / sqrt 2
//! - CNOT(c, t) flips t where c is 1; CZ(c, t) negates |11>.
//!
//! The kernels do not check lengths beyond debug assertions: callers (the
//! circuit) validate the shapes once.

use num_complex::Complex64;

/// A 2x2 complex matrix, row major: `m[row][col]`.
pub type Mat2 = [[Complex64; 2]; 2];

const ZERO: Complex64 = Complex64::new(0.0, 0.0);
const ONE: Complex64 = Complex64::new(1.0, 0.0);

#[inline]
fn c(re: f64, im: f64) -> Complex64 {
    Complex64::new(re, im)
}

/// The identity.
pub fn mat_identity() -> Mat2 {
    [[ONE, ZERO], [ZERO, ONE]]
}

/// Hadamard.
pub fn mat_h() -> Mat2 {
    let r = std::f64::consts::FRAC_1_SQRT_2;
    [[c(r, 0.0), c(r, 0.0)], [c(r, 0.0), c(-r, 0.0)]]
}

/// Pauli X.
pub fn mat_x() -> Mat2 {
    [[ZERO, ONE], [ONE, ZERO]]
}

/// RX(theta) = exp(-i theta X / 2).
pub fn mat_rx(theta: f64) -> Mat2 {
    let (s, co) = (theta / 2.0).sin_cos();
    [[c(co, 0.0), c(0.0, -s)], [c(0.0, -s), c(co, 0.0)]]
}

/// RY(theta) = exp(-i theta Y / 2).
pub fn mat_ry(theta: f64) -> Mat2 {
    let (s, co) = (theta / 2.0).sin_cos();
    [[c(co, 0.0), c(-s, 0.0)], [c(s, 0.0), c(co, 0.0)]]
}

/// RZ(theta) = exp(-i theta Z / 2).
pub fn mat_rz(theta: f64) -> Mat2 {
    let (s, co) = (theta / 2.0).sin_cos();
    [[c(co, -s), ZERO], [ZERO, c(co, s)]]
}

/// Rot(phi, theta, omega) = RZ(omega) RY(theta) RZ(phi), fused.
pub fn mat_rot(phi: f64, theta: f64, omega: f64) -> Mat2 {
    let (s, co) = (theta / 2.0).sin_cos();
    let p = (phi + omega) / 2.0;
    let q = (phi - omega) / 2.0;
    let ep = Complex64::from_polar(1.0, p);
    let eq = Complex64::from_polar(1.0, q);
    [[ep.conj() * co, -eq * s], [eq.conj() * s, ep * co]]
}

/// The matrix product a b (b acts first).
pub fn mat_mul(a: &Mat2, b: &Mat2) -> Mat2 {
    let mut r = [[ZERO; 2]; 2];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[i][0] * b[0][j] + a[i][1] * b[1][j];
        }
    }
    r
}

/// The conjugate transpose.
pub fn mat_dagger(a: &Mat2) -> Mat2 {
    [
        [a[0][0].conj(), a[1][0].conj()],
        [a[0][1].conj(), a[1][1].conj()],
    ]
}

#[inline]
fn bit(n: usize, q: usize) -> usize {
    debug_assert!(q < n, "qubit {q} out of range for {n} qubits");
    n - 1 - q
}

/// Applies a 2x2 matrix to `target` (the fast kernel all rotations use;
/// AVX2 + FMA when the CPU has them).
pub fn apply_mat2(state: &mut [Complex64], n: usize, target: usize, m: &Mat2) {
    debug_assert_eq!(state.len(), 1 << n);
    let half = 1usize << bit(n, target);
    #[cfg(target_arch = "x86_64")]
    if crate::simd::available() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above); half is a
        // power of two and the state length 2^n a multiple of 2 half.
        unsafe {
            if half == 1 {
                crate::simd::apply_mat2_adjacent(state, m);
            } else {
                crate::simd::apply_mat2(state, half, m);
            }
        }
        return;
    }
    apply_mat2_portable(state, half, m);
}

/// The portable 2x2 kernel over pairs (i, i + half).
pub(crate) fn apply_mat2_portable(state: &mut [Complex64], half: usize, m: &Mat2) {
    let [[m00, m01], [m10, m11]] = *m;
    for chunk in state.chunks_exact_mut(2 * half) {
        let (lo, hi) = chunk.split_at_mut(half);
        for (a, b) in lo.iter_mut().zip(hi.iter_mut()) {
            let (x, y) = (*a, *b);
            *a = m00 * x + m01 * y;
            *b = m10 * x + m11 * y;
        }
    }
}

/// Applies a diagonal gate diag(d0, d1) to `target`.
pub fn apply_diag(state: &mut [Complex64], n: usize, target: usize, d0: Complex64, d1: Complex64) {
    let half = 1usize << bit(n, target);
    for chunk in state.chunks_exact_mut(2 * half) {
        let (lo, hi) = chunk.split_at_mut(half);
        lo.iter_mut().for_each(|a| *a *= d0);
        hi.iter_mut().for_each(|b| *b *= d1);
    }
}

/// The dense reference kernel: `out[i] = sum_b m[bit_i][b] state[i with the
/// target bit set to b]`, computed out of place by plain index arithmetic.
/// Slow; tests compare the fast kernels against it.
pub fn apply_dense_reference(state: &mut [Complex64], n: usize, target: usize, m: &Mat2) {
    let mask = 1usize << bit(n, target);
    let old = state.to_vec();
    for (i, out) in state.iter_mut().enumerate() {
        let row = usize::from(i & mask != 0);
        *out = m[row][0] * old[i & !mask] + m[row][1] * old[i | mask];
    }
}

/// Hadamard on `target`.
pub fn apply_h(state: &mut [Complex64], n: usize, target: usize) {
    apply_mat2(state, n, target, &mat_h());
}

/// Pauli X on `target` (a swap of amplitude pairs).
pub fn apply_x(state: &mut [Complex64], n: usize, target: usize) {
    let half = 1usize << bit(n, target);
    for chunk in state.chunks_exact_mut(2 * half) {
        let (lo, hi) = chunk.split_at_mut(half);
        lo.swap_with_slice(hi);
    }
}

/// RX(theta) on `target`.
pub fn apply_rx(state: &mut [Complex64], n: usize, target: usize, theta: f64) {
    apply_mat2(state, n, target, &mat_rx(theta));
}

/// RY(theta) on `target`.
pub fn apply_ry(state: &mut [Complex64], n: usize, target: usize, theta: f64) {
    apply_mat2(state, n, target, &mat_ry(theta));
}

/// RZ(theta) on `target` (diagonal).
pub fn apply_rz(state: &mut [Complex64], n: usize, target: usize, theta: f64) {
    let m = mat_rz(theta);
    apply_diag(state, n, target, m[0][0], m[1][1]);
}

/// Rot(phi, theta, omega) = RZ(omega) RY(theta) RZ(phi) on `target`, as one
/// fused 2x2 pass.
pub fn apply_rot(
    state: &mut [Complex64],
    n: usize,
    target: usize,
    phi: f64,
    theta: f64,
    omega: f64,
) {
    apply_mat2(state, n, target, &mat_rot(phi, theta, omega));
}

/// Calls `f(i)` for every index whose bits `p_hi` and `p_lo` are both 0
/// (p_hi > p_lo), in increasing order.
#[inline]
fn for_each_00(n: usize, p_hi: usize, p_lo: usize, mut f: impl FnMut(usize)) {
    debug_assert!(p_hi > p_lo);
    let len = 1usize << n;
    let (h, l) = (1usize << p_hi, 1usize << p_lo);
    let mut a = 0;
    while a < len {
        let mut b = a;
        while b < a + h {
            for i in b..b + l {
                f(i);
            }
            b += 2 * l;
        }
        a += 2 * h;
    }
}

/// CNOT with `control` and `target` (distinct qubits).
pub fn apply_cnot(state: &mut [Complex64], n: usize, control: usize, target: usize) {
    assert_ne!(control, target, "CNOT needs two distinct qubits");
    let (pc, pt) = (bit(n, control), bit(n, target));
    let (cm, tm) = (1usize << pc, 1usize << pt);
    for_each_00(n, pc.max(pt), pc.min(pt), |i| {
        state.swap(i | cm, i | cm | tm)
    });
}

/// CZ on two distinct qubits (symmetric).
pub fn apply_cz(state: &mut [Complex64], n: usize, a: usize, b: usize) {
    assert_ne!(a, b, "CZ needs two distinct qubits");
    let (pa, pb) = (bit(n, a), bit(n, b));
    let both = (1usize << pa) | (1usize << pb);
    for_each_00(n, pa.max(pb), pa.min(pb), |i| {
        state[i | both] = -state[i | both]
    });
}

/// <Z_w> for every wire in `wires` in one pass; `out[k]` for `wires[k]`.
///
/// The state is summed in contiguous chunks inside which every readout bit
/// is constant, so the cost is one pass plus 2^(max wire + 1) tiny updates.
pub fn expval_z_many(state: &[Complex64], n: usize, wires: &[usize], out: &mut [f64]) {
    debug_assert_eq!(wires.len(), out.len());
    out.iter_mut().for_each(|o| *o = 0.0);
    let Some(&wmax) = wires.iter().max() else {
        return;
    };
    let chunk = 1usize << bit(n, wmax);
    for (ci, ch) in state.chunks_exact(chunk).enumerate() {
        let p: f64 = ch.iter().map(|a| a.norm_sqr()).sum();
        let idx = ci * chunk;
        for (o, &w) in out.iter_mut().zip(wires) {
            if idx >> bit(n, w) & 1 == 0 {
                *o += p;
            } else {
                *o -= p;
            }
        }
    }
}

/// Marginal probabilities of the top `k` qubits 0..k-1: `out[b]` for the
/// k-bit pattern b (qubit 0 its most significant bit); `out.len() == 2^k`.
pub fn marginal_top(state: &[Complex64], n: usize, out: &mut [f64]) {
    let k = out.len().trailing_zeros() as usize;
    debug_assert!(k <= n && out.len() == 1 << k);
    let chunk = 1usize << (n - k);
    for (o, ch) in out.iter_mut().zip(state.chunks_exact(chunk)) {
        *o = ch.iter().map(|a| a.norm_sqr()).sum();
    }
}

/// `lam = (sum_k weights[k] Z_{wires[k]}) psi`, in one pass.
pub fn apply_weighted_z(
    psi: &[Complex64],
    lam: &mut [Complex64],
    n: usize,
    wires: &[usize],
    weights: &[f64],
) {
    let Some(&wmax) = wires.iter().max() else {
        lam.iter_mut().for_each(|l| *l = ZERO);
        return;
    };
    let chunk = 1usize << bit(n, wmax);
    for (ci, (pc, lc)) in psi
        .chunks_exact(chunk)
        .zip(lam.chunks_exact_mut(chunk))
        .enumerate()
    {
        let idx = ci * chunk;
        let f: f64 = wires
            .iter()
            .zip(weights)
            .map(|(&w, &c)| if idx >> bit(n, w) & 1 == 0 { c } else { -c })
            .sum();
        for (l, p) in lc.iter_mut().zip(pc) {
            *l = p * f;
        }
    }
}

/// Writes the product state v_0 (x) v_1 (x) ... (x) v_{n-1} (qubit 0 most
/// significant) into `state`: the products of the top and of the bottom
/// qubits are built in `scratch` (2^(n/2 + 1) entries at most), then
/// `state[a 2^k + b] = top[a] bottom[b]`.
pub fn product_state(
    state: &mut [Complex64],
    n: usize,
    vecs: &[[Complex64; 2]],
    scratch: &mut [Complex64],
) {
    debug_assert_eq!(vecs.len(), n);
    debug_assert_eq!(state.len(), 1 << n);
    if n == 1 {
        state.copy_from_slice(&vecs[0]);
        return;
    }
    let k = n / 2;
    let (top, rest) = scratch.split_at_mut(1 << (n - k));
    let bottom = &mut rest[..1 << k];
    kron_into(top, &vecs[..n - k]);
    kron_into(bottom, &vecs[n - k..]);
    let (top, bottom): (&[Complex64], &[Complex64]) = (top, bottom);
    crate::threads::for_chunks(state, 1 << k, crate::threads::split(n), |a, chunk| {
        scale_into(chunk, bottom, top[a])
    });
}

/// Entries of the scratch buffer [`product_state`] and
/// [`product_transition_rdms`] need on `n` qubits: O(2^(n/2)).
pub fn product_scratch_len(n: usize) -> usize {
    let (k, rest) = (n / 2, n - n / 2);
    3 * (1 << rest) + 2 * (1 << k)
}

/// out = v_0 (x) ... (x) v_{j-1}, built by doubling in place.
fn kron_into(out: &mut [Complex64], vecs: &[[Complex64; 2]]) {
    out[0] = ONE;
    let mut len = 1usize;
    for v in vecs {
        for i in (0..len).rev() {
            let a = out[i];
            out[2 * i] = a * v[0];
            out[2 * i + 1] = a * v[1];
        }
        len *= 2;
    }
}

/// dst = c src.
pub fn scale_into(dst: &mut [Complex64], src: &[Complex64], c: Complex64) {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::available() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above).
        unsafe { crate::simd::scale_into(dst, src, c) };
        return;
    }
    for (d, s) in dst.iter_mut().zip(src) {
        *d = c * s;
    }
}

/// The backward step of the adjoint method for one single-qubit block on
/// `target`, in one pass: returns R = sum over pairs of psi_pair lam_pair^H
/// (the 2x2 matrix from which every derivative inside the block follows),
/// then applies `inv` (the block's inverse) to both `psi` and `lam`.
pub fn adjoint_block_step(
    psi: &mut [Complex64],
    lam: &mut [Complex64],
    n: usize,
    target: usize,
    inv: &Mat2,
) -> Mat2 {
    let half = 1usize << bit(n, target);
    let [[m00, m01], [m10, m11]] = *inv;
    let (mut r00, mut r01, mut r10, mut r11) = (ZERO, ZERO, ZERO, ZERO);
    for (pc, lc) in psi
        .chunks_exact_mut(2 * half)
        .zip(lam.chunks_exact_mut(2 * half))
    {
        let (p0, p1) = pc.split_at_mut(half);
        let (l0, l1) = lc.split_at_mut(half);
        for (((a0, a1), b0), b1) in p0
            .iter_mut()
            .zip(p1.iter_mut())
            .zip(l0.iter_mut())
            .zip(l1.iter_mut())
        {
            let (x0, x1, y0, y1) = (*a0, *a1, *b0, *b1);
            let (c0, c1) = (y0.conj(), y1.conj());
            r00 += x0 * c0;
            r01 += x0 * c1;
            r10 += x1 * c0;
            r11 += x1 * c1;
            *a0 = m00 * x0 + m01 * x1;
            *a1 = m10 * x0 + m11 * x1;
            *b0 = m00 * y0 + m01 * y1;
            *b1 = m10 * y0 + m11 * y1;
        }
    }
    [[r00, r01], [r10, r11]]
}

/// Qubits whose bit is below this act inside contiguous chunks of 2^13
/// amplitudes (128 KiB, cache resident): [`apply_mat2_many`] and
/// [`transition_rdm_many`] handle all of them in one sweep over the state.
pub const CHUNK_BITS: usize = 13;

/// Applies 2x2 matrices to distinct qubits (`gates[k] = (qubit, matrix)`;
/// they commute) in few sweeps, split across threads on large states
/// ([`crate::layer::apply_layer`]).
pub fn apply_mat2_many(state: &mut [Complex64], n: usize, gates: &[(usize, Mat2)]) {
    crate::layer::apply_layer(state, n, gates);
}

mod entangler;
mod parity;
mod rdm;
#[cfg(test)]
mod tests;

pub use entangler::*;
pub use parity::*;
pub use rdm::*;
