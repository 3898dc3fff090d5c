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
    if super::simd::available() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above); half is a
        // power of two and the state length 2^n a multiple of 2 half.
        unsafe {
            if half == 1 {
                super::simd::apply_mat2_adjacent(state, m);
            } else {
                super::simd::apply_mat2(state, half, m);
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
    super::threads::for_chunks(state, 1 << k, super::threads::split(n), |a, chunk| {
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
    if super::simd::available() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above).
        unsafe { super::simd::scale_into(dst, src, c) };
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

/// R = sum over the amplitude pairs of `target` of psi_pair lam_pair^H:
/// `R[a][b] = sum_r psi[a, r] conj(lam[b, r])`, the transition reduced
/// matrix from which the adjoint method reads every derivative on that
/// qubit (Im Tr(P R) for a rotation with generator P).
pub fn transition_rdm(psi: &[Complex64], lam: &[Complex64], n: usize, target: usize) -> Mat2 {
    let half = 1usize << bit(n, target);
    #[cfg(target_arch = "x86_64")]
    if super::simd::available() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above); half is a
        // power of two and both lengths are 2^n.
        return unsafe {
            if half == 1 {
                super::simd::transition_rdm_adjacent(psi, lam)
            } else {
                super::simd::transition_rdm(psi, lam, half)
            }
        };
    }
    transition_rdm_portable(psi, lam, half)
}

/// The portable transition-matrix kernel.
pub(crate) fn transition_rdm_portable(psi: &[Complex64], lam: &[Complex64], half: usize) -> Mat2 {
    let (mut r00, mut r01, mut r10, mut r11) = (ZERO, ZERO, ZERO, ZERO);
    for (pc, lc) in psi.chunks_exact(2 * half).zip(lam.chunks_exact(2 * half)) {
        let (p0, p1) = pc.split_at(half);
        let (l0, l1) = lc.split_at(half);
        for (((x0, x1), y0), y1) in p0.iter().zip(p1).zip(l0).zip(l1) {
            let (c0, c1) = (y0.conj(), y1.conj());
            r00 += x0 * c0;
            r01 += x0 * c1;
            r10 += x1 * c0;
            r11 += x1 * c1;
        }
    }
    [[r00, r01], [r10, r11]]
}

/// The basis map of an entangling layer: the index that basis state `b`
/// goes to (used to carry Z readouts back through a final entangler).
pub fn entangler_map_index(perm: EntanglerPerm, n: usize, b: usize) -> usize {
    let c = gray_inv(b);
    match perm {
        EntanglerPerm::Chain => c,
        EntanglerPerm::Ring => c ^ ((c & 1) << (n - 1)),
    }
}

/// The Z-string mask that Z on the bits `mask` becomes when measured
/// before the entangler `perm` instead of after it: the sign
/// (-1)^{popcount(M b & mask)} equals (-1)^{popcount(b & mask')}.
pub fn parity_mask_through(perm: EntanglerPerm, n: usize, mask: usize) -> usize {
    (0..n)
        .filter(|&j| (entangler_map_index(perm, n, 1 << j) & mask).count_ones() % 2 == 1)
        .map(|j| 1usize << j)
        .sum()
}

const PARITY_BLOCK_BITS: usize = 6;

/// The +-1 signs (-1)^{popcount(j & mask)} for the low bits j of a block.
fn low_signs(mask: usize, len: usize) -> [f64; 1 << PARITY_BLOCK_BITS] {
    let mut t = [0.0; 1 << PARITY_BLOCK_BITS];
    for (j, v) in t.iter_mut().enumerate().take(len) {
        *v = if (j & mask).count_ones() % 2 == 0 {
            1.0
        } else {
            -1.0
        };
    }
    t
}

/// Amplitudes per block of a reduction over the whole state: partial sums
/// of fixed blocks, added in order, whatever the thread count.
const REDUCE_BITS: usize = 14;

/// The +-1 signs of one Z string over the low bits of an index (the
/// table of [`expval_parity_tables`]).
pub type ParityTable = [f64; 1 << PARITY_BLOCK_BITS];

/// The sign tables of `masks` on `n` qubits for [`expval_parity_tables`]
/// (none when there are more than 8 masks: those are summed directly).
pub fn parity_tables(n: usize, masks: &[usize]) -> Vec<ParityTable> {
    if masks.len() > 8 {
        return Vec::new();
    }
    let len = 1usize << PARITY_BLOCK_BITS.min(n);
    masks.iter().map(|&m| low_signs(m, len)).collect()
}

/// Expectations of the Z strings `masks` (bit masks over indices):
/// `out[k] = sum_i |a_i|^2 (-1)^{popcount(i & masks[k])}`, in one pass.
pub fn expval_parity_many(state: &[Complex64], n: usize, masks: &[usize], out: &mut [f64]) {
    expval_parity_tables(state, n, masks, &parity_tables(n, masks), out);
}

/// [`expval_parity_many`] with the sign tables of `masks` built beforehand
/// ([`parity_tables`]).
pub fn expval_parity_tables(
    state: &[Complex64],
    n: usize,
    masks: &[usize],
    tables: &[ParityTable],
    out: &mut [f64],
) {
    debug_assert_eq!(masks.len(), out.len());
    let bits = PARITY_BLOCK_BITS.min(n);
    let len = 1usize << bits;
    out.iter_mut().for_each(|o| *o = 0.0);
    if masks.len() > 8 {
        for (o, &mask) in out.iter_mut().zip(masks) {
            *o = state
                .iter()
                .enumerate()
                .map(|(i, a)| {
                    if (i & mask).count_ones() % 2 == 0 {
                        a.norm_sqr()
                    } else {
                        -a.norm_sqr()
                    }
                })
                .sum();
        }
        return;
    }
    debug_assert_eq!(tables.len(), masks.len());
    let red = 1usize << REDUCE_BITS.min(n);
    let partial = |r: usize| {
        let mut part = [0.0f64; 8];
        let mut p = [0.0f64; 1 << PARITY_BLOCK_BITS];
        let first = r * (red / len);
        for (c, ch) in state[r * red..(r + 1) * red].chunks_exact(len).enumerate() {
            for (pj, a) in p.iter_mut().zip(ch) {
                *pj = a.re * a.re + a.im * a.im;
            }
            let hi = (first + c) << bits;
            for ((o, t), &m) in part.iter_mut().zip(tables).zip(masks) {
                let s: f64 = p.iter().zip(t).map(|(a, b)| a * b).sum();
                if (hi & m).count_ones() % 2 == 0 {
                    *o += s;
                } else {
                    *o -= s;
                }
            }
        }
        part
    };
    let blocks = state.len() / red;
    let partials = if blocks == 1 {
        vec![]
    } else {
        super::threads::map_units(blocks, super::threads::split(n), partial)
    };
    for part in partials
        .into_iter()
        .chain((blocks == 1).then(|| partial(0)))
    {
        for (o, v) in out.iter_mut().zip(part) {
            *o += v;
        }
    }
}

/// `lam = (sum_k weights[k] Z_{masks[k]}) psi` for Z strings given as masks.
pub fn apply_weighted_parity(
    psi: &[Complex64],
    lam: &mut [Complex64],
    n: usize,
    masks: &[usize],
    weights: &[f64],
) {
    let bits = PARITY_BLOCK_BITS.min(n);
    let len = 1usize << bits;
    // f(i) = sum_k w_k s_k(i) = sum_k w_k s_k(hi) s_k(lo): per block, a
    // table over the low bits combined from the high-bit signs.
    let mut tables = [[0.0f64; 1 << PARITY_BLOCK_BITS]; 8];
    let direct = masks.len() > tables.len();
    for (t, &m) in tables.iter_mut().zip(masks) {
        *t = low_signs(m, len);
    }
    let red = 1usize << REDUCE_BITS.min(n);
    super::threads::for_chunks(lam, red, super::threads::split(n), |r, lr| {
        let mut f = [0.0f64; 1 << PARITY_BLOCK_BITS];
        let pr = &psi[r * red..(r + 1) * red];
        let first = r * (red / len);
        for (c, (pc, lc)) in pr
            .chunks_exact(len)
            .zip(lr.chunks_exact_mut(len))
            .enumerate()
        {
            let hi = (first + c) << bits;
            if direct {
                for (j, fj) in f.iter_mut().enumerate().take(len) {
                    *fj = masks
                        .iter()
                        .zip(weights)
                        .map(|(&m, &w)| {
                            if ((hi | j) & m).count_ones() % 2 == 0 {
                                w
                            } else {
                                -w
                            }
                        })
                        .sum();
                }
            } else {
                f.iter_mut().for_each(|v| *v = 0.0);
                for ((t, &m), &w) in tables.iter().zip(masks).zip(weights) {
                    let sw = if (hi & m).count_ones() % 2 == 0 {
                        w
                    } else {
                        -w
                    };
                    for (fj, tj) in f.iter_mut().zip(t) {
                        *fj += sw * tj;
                    }
                }
            }
            for ((l, p), fj) in lc.iter_mut().zip(pc).zip(&f) {
                *l = p * fj;
            }
        }
    });
}

/// For a product state psi = v_0 (x) ... (x) v_{n-1} and any lam, the
/// transition matrices R_q = Tr_{not q} |psi><lam| of every qubit, in one
/// pass over lam instead of one per qubit: R_q = v_q mu_q^H with
/// `mu_q[b] = <(x)_{q' != q} v_q' | lam_{q = b}>`.
///
/// With lam as a matrix Lam[a][r] (a the top k = n/2 qubits, r the
/// others), one pass gives B[a] = <P_bottom | Lam[a]> and T[r] =
/// sum_a conj(P_top[a]) Lam[a][r] (P the products of the v); the top
/// qubits' mu follow from B, the bottom ones' from T, both small.
/// `scratch` needs [`product_scratch_len`] entries; `out[q]` receives R_q.
pub fn product_transition_rdms(
    lam: &[Complex64],
    n: usize,
    vecs: &[[Complex64; 2]],
    scratch: &mut [Complex64],
    out: &mut [Mat2],
) {
    debug_assert_eq!(vecs.len(), n);
    debug_assert_eq!(lam.len(), 1 << n);
    let k = n / 2;
    let (rows, cols) = (1usize << k, 1usize << (n - k));
    let (ptop, rest) = scratch.split_at_mut(rows);
    let (pbot, rest) = rest.split_at_mut(cols);
    let (bt, rest) = rest.split_at_mut(rows);
    let (tt, rest) = rest.split_at_mut(cols);
    kron_into(ptop, &vecs[..k]);
    kron_into(pbot, &vecs[k..]);
    let (ptop, pbot): (&[Complex64], &[Complex64]) = (ptop, pbot);
    // B[a] for the rows a of `range` into b, their share of T into t
    let fill = |range: std::ops::Range<usize>, b: &mut [Complex64], t: &mut [Complex64]| {
        t.iter_mut().for_each(|x| *x = ZERO);
        for (a, bv) in range.zip(b.iter_mut()) {
            let row = &lam[a * cols..(a + 1) * cols];
            *bv = pbot.iter().zip(row).map(|(p, l)| p.conj() * l).sum();
            let c = ptop[a].conj();
            for (ti, l) in t.iter_mut().zip(row) {
                *ti += c * l;
            }
        }
    };
    if n < super::threads::PAR_MIN_QUBITS {
        fill(0..rows, bt, tt);
    } else {
        // 16 fixed blocks of rows, T summed block by block in order
        let per = rows.div_ceil(16);
        let parts =
            super::threads::map_units(rows.div_ceil(per), super::threads::split(n), |blk| {
                let range = blk * per..((blk + 1) * per).min(rows);
                let (mut b, mut t) = (vec![ZERO; range.len()], vec![ZERO; cols]);
                fill(range, &mut b, &mut t);
                (b, t)
            });
        tt.iter_mut().for_each(|t| *t = ZERO);
        for ((b, t), bo) in parts.into_iter().zip(bt.chunks_mut(per)) {
            bo.copy_from_slice(&b);
            for (x, y) in tt.iter_mut().zip(&t) {
                *x += y;
            }
        }
    }
    let (top_out, bottom_out) = out.split_at_mut(k);
    if k > 0 {
        product_rdms_small(bt, k, &vecs[..k], &mut rest[..rows], top_out);
    }
    product_rdms_small(tt, n - k, &vecs[k..], &mut rest[..cols], bottom_out);
}

/// [`product_transition_rdms`] on a small tensor by contracting qubit after
/// qubit: `lam` is consumed (overwritten by partial contractions);
/// `scratch` needs 2^n entries.
fn product_rdms_small(
    lam: &mut [Complex64],
    n: usize,
    vecs: &[[Complex64; 2]],
    scratch: &mut [Complex64],
    out: &mut [Mat2],
) {
    debug_assert_eq!(vecs.len(), n);
    // tails: P_q = v_q (x) ... (x) v_{n-1} for q = 1..n-1 (P_n = [1]),
    // P_q at offset 2^n - 2^{n-q+1}.. laid out from the longest.
    let off = |q: usize| (1usize << n) - (1usize << (n - q + 1));
    // P_{n-1} = v_{n-1}
    if n >= 2 {
        let o = off(n - 1);
        scratch[o] = vecs[n - 1][0];
        scratch[o + 1] = vecs[n - 1][1];
        for q in (1..n - 1).rev() {
            let (src_o, dst_o) = (off(q + 1), off(q));
            let h = 1usize << (n - q - 1);
            for r in 0..h {
                let t = scratch[src_o + r];
                scratch[dst_o + r] = vecs[q][0] * t;
                scratch[dst_o + h + r] = vecs[q][1] * t;
            }
        }
    }
    // T_0 = lam; T_{q+1}[r] = conj(v_q[0]) T_q[r] + conj(v_q[1]) T_q[h + r]
    for q in 0..n {
        let h = 1usize << (n - q - 1);
        let mut mu = [ZERO; 2];
        if q + 1 < n {
            let tail = &scratch[off(q + 1)..off(q + 1) + h];
            for (b, m) in mu.iter_mut().enumerate() {
                *m = tail
                    .iter()
                    .zip(&lam[b * h..(b + 1) * h])
                    .map(|(t, l)| t.conj() * l)
                    .sum();
            }
        } else {
            mu = [lam[0], lam[1]];
        }
        let v = vecs[q];
        out[q] = [
            [v[0] * mu[0].conj(), v[0] * mu[1].conj()],
            [v[1] * mu[0].conj(), v[1] * mu[1].conj()],
        ];
        let (c0, c1) = (v[0].conj(), v[1].conj());
        let (t0, t1) = lam[..2 * h].split_at_mut(h);
        for (a, b) in t0.iter_mut().zip(t1.iter()) {
            *a = c0 * *a + c1 * b;
        }
    }
}

/// Qubits whose bit is below this act inside contiguous chunks of 2^13
/// amplitudes (128 KiB, cache resident): [`apply_mat2_many`] and
/// [`transition_rdm_many`] handle all of them in one sweep over the state.
pub const CHUNK_BITS: usize = 13;

/// Applies 2x2 matrices to distinct qubits (`gates[k] = (qubit, matrix)`;
/// they commute) in few sweeps, split across threads on large states
/// ([`super::layer::apply_layer`]).
pub fn apply_mat2_many(state: &mut [Complex64], n: usize, gates: &[(usize, Mat2)]) {
    super::layer::apply_layer(state, n, gates);
}

/// [`transition_rdm`] of several distinct qubits at once (`out[k]` for
/// `qubits[k]`), in few sweeps ([`super::layer::layer_rdms`]).
pub fn transition_rdm_many(
    psi: &[Complex64],
    lam: &[Complex64],
    n: usize,
    qubits: &[usize],
    out: &mut [Mat2],
) {
    super::layer::layer_rdms(psi, lam, n, qubits, out);
}

/// Applies `m` to the pairs (a[i], b[i]) of two segments of equal, even
/// length.
pub(crate) fn apply_mat2_segments(a: &mut [Complex64], b: &mut [Complex64], m: &Mat2) {
    debug_assert!(a.len() == b.len() && a.len() % 2 == 0);
    #[cfg(target_arch = "x86_64")]
    if super::simd::available() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above); a and b
        // are distinct slices (&mut) of the same even length.
        unsafe { super::simd::apply_mat2_segments(a.as_mut_ptr(), b.as_mut_ptr(), a.len(), m) };
        return;
    }
    let [[m00, m01], [m10, m11]] = *m;
    for (x, y) in a.iter_mut().zip(b.iter_mut()) {
        let (u, v) = (*x, *y);
        *x = m00 * u + m01 * v;
        *y = m10 * u + m11 * v;
    }
}

/// A transition matrix summed over segment pairs (see
/// [`RdmSum::add`]); AVX2 + FMA lanes when the CPU has them.
#[derive(Default, Clone, Copy)]
pub(crate) struct RdmSum {
    #[cfg(target_arch = "x86_64")]
    simd: super::simd::RdmAcc,
    plain: [[Complex64; 2]; 2],
}

impl RdmSum {
    /// Adds sum_i [p0_i, p1_i]^T conj([l0_i, l1_i]) (four segments of equal,
    /// even length).
    pub(crate) fn add(
        &mut self,
        p0: &[Complex64],
        p1: &[Complex64],
        l0: &[Complex64],
        l1: &[Complex64],
    ) {
        let len = p0.len();
        assert!(p1.len() == len && l0.len() == len && l1.len() == len && len % 2 == 0);
        #[cfg(target_arch = "x86_64")]
        if super::simd::available() {
            // SAFETY: the CPU has AVX2 and FMA (checked just above); four
            // slices of the same even length.
            unsafe {
                self.simd
                    .add(p0.as_ptr(), p1.as_ptr(), l0.as_ptr(), l1.as_ptr(), len)
            };
            return;
        }
        let r = &mut self.plain;
        for (((x0, x1), y0), y1) in p0.iter().zip(p1).zip(l0).zip(l1) {
            let (c0, c1) = (y0.conj(), y1.conj());
            r[0][0] += x0 * c0;
            r[0][1] += x0 * c1;
            r[1][0] += x1 * c0;
            r[1][1] += x1 * c1;
        }
    }

    /// The sum.
    pub(crate) fn finish(&self) -> Mat2 {
        #[cfg(target_arch = "x86_64")]
        if super::simd::available() {
            return self.simd.finish();
        }
        self.plain
    }
}

/// The GF(2) index map of an entangling layer of CNOTs (see
/// [`apply_entangler`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntanglerPerm {
    /// CNOT(0,1), CNOT(1,2), ..., CNOT(n-2,n-1).
    Chain,
    /// The chain followed by CNOT(n-1, 0) (n >= 3).
    Ring,
}

#[inline]
fn gray(i: usize) -> usize {
    i ^ (i >> 1)
}

#[inline]
fn gray_inv(mut i: usize) -> usize {
    let mut s = 1;
    while s < usize::BITS {
        i ^= i >> s;
        s <<= 1;
    }
    i
}

/// Applies a whole chain or ring of CNOTs (or its inverse) as one gather
/// pass from `src` into `dst`.
///
/// The chain maps the basis state b to its prefix parity (the inverse Gray
/// code, since qubit k-1 is the next higher bit of qubit k), so
/// `dst[c] = src[c ^ (c >> 1)]`; the ring's closing CNOT(n-1, 0) flips the top
/// bit where the lowest bit is set. Equal to the CNOT sequence (tested).
pub fn apply_entangler(
    src: &[Complex64],
    dst: &mut [Complex64],
    n: usize,
    perm: EntanglerPerm,
    inverse: bool,
) {
    debug_assert_eq!(src.len(), 1 << n);
    debug_assert_eq!(dst.len(), 1 << n);
    let top = 1usize << (n - 1);
    let t = |d: usize| d ^ ((d & 1) * top);
    match (perm, inverse) {
        (EntanglerPerm::Chain, false) => {
            for (c, o) in dst.iter_mut().enumerate() {
                *o = src[gray(c)];
            }
        }
        (EntanglerPerm::Chain, true) => {
            for (b, o) in dst.iter_mut().enumerate() {
                *o = src[gray_inv(b)];
            }
        }
        (EntanglerPerm::Ring, false) => {
            for (d, o) in dst.iter_mut().enumerate() {
                *o = src[gray(t(d))];
            }
        }
        (EntanglerPerm::Ring, true) => {
            for (b, o) in dst.iter_mut().enumerate() {
                *o = src[t(gray_inv(b))];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_state(n: usize, seed: u64) -> Vec<Complex64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut v: Vec<Complex64> = (0..1 << n)
            .map(|_| c(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5))
            .collect();
        let nr = crate::norm_sqr(&v).sqrt();
        v.iter_mut().for_each(|a| *a /= nr);
        v
    }

    fn close(a: &[Complex64], b: &[Complex64], tol: f64) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).norm() < tol)
    }

    #[test]
    fn fast_kernels_match_the_dense_reference() {
        let n = 5;
        for target in 0..n {
            for (k, theta) in [0.3, -1.7, 2.9].into_iter().enumerate() {
                let base = random_state(n, 10 * target as u64 + k as u64);
                type Kernel = fn(&mut [Complex64], usize, usize, f64);
                let cases: [(Kernel, Mat2); 3] = [
                    (apply_rx, mat_rx(theta)),
                    (apply_ry, mat_ry(theta)),
                    (apply_rz, mat_rz(theta)),
                ];
                for (kernel, m) in cases {
                    let (mut fast, mut slow) = (base.clone(), base.clone());
                    kernel(&mut fast, n, target, theta);
                    apply_dense_reference(&mut slow, n, target, &m);
                    assert!(close(&fast, &slow, 1e-14));
                    assert!((crate::norm_sqr(&fast) - 1.0).abs() < 1e-13);
                }
                let (mut fast, mut slow) = (base.clone(), base.clone());
                apply_rot(&mut fast, n, target, theta, 0.7 * theta, -0.4);
                let m = mat_mul(
                    &mat_rz(-0.4),
                    &mat_mul(&mat_ry(0.7 * theta), &mat_rz(theta)),
                );
                apply_dense_reference(&mut slow, n, target, &m);
                assert!(close(&fast, &slow, 1e-14));
                let (mut fast, mut slow) = (base.clone(), base.clone());
                apply_h(&mut fast, n, target);
                apply_dense_reference(&mut slow, n, target, &mat_h());
                assert!(close(&fast, &slow, 1e-14));
                let (mut fast, mut slow) = (base.clone(), base.clone());
                apply_x(&mut fast, n, target);
                apply_dense_reference(&mut slow, n, target, &mat_x());
                assert!(close(&fast, &slow, 0.0 + 1e-15));
            }
        }
    }

    #[test]
    fn cnot_and_cz_act_on_basis_states() {
        let n = 3;
        for b in 0..8usize {
            for (ctl, tgt) in [(0, 1), (1, 0), (0, 2), (2, 0), (1, 2), (2, 1)] {
                let mut s = vec![ZERO; 8];
                s[b] = ONE;
                apply_cnot(&mut s, n, ctl, tgt);
                let cb = b >> (n - 1 - ctl) & 1;
                let expect = b ^ (cb << (n - 1 - tgt));
                assert_eq!(s[expect], ONE, "CNOT({ctl},{tgt}) on |{b:03b}>");
                let mut s = vec![ZERO; 8];
                s[b] = ONE;
                apply_cz(&mut s, n, ctl, tgt);
                let tb = b >> (n - 1 - tgt) & 1;
                let sign = if cb == 1 && tb == 1 { -1.0 } else { 1.0 };
                assert_eq!(s[b], c(sign, 0.0));
            }
        }
    }

    #[test]
    fn entangler_permutation_equals_the_cnot_sequence() {
        for n in 2..=7 {
            let base = random_state(n, n as u64);
            let mut seq = base.clone();
            for q in 0..n - 1 {
                apply_cnot(&mut seq, n, q, q + 1);
            }
            let mut out = vec![ZERO; 1 << n];
            apply_entangler(&base, &mut out, n, EntanglerPerm::Chain, false);
            assert!(close(&out, &seq, 1e-15), "chain n={n}");
            let mut back = vec![ZERO; 1 << n];
            apply_entangler(&out, &mut back, n, EntanglerPerm::Chain, true);
            assert!(close(&back, &base, 1e-15));
            if n >= 3 {
                apply_cnot(&mut seq, n, n - 1, 0);
                apply_entangler(&base, &mut out, n, EntanglerPerm::Ring, false);
                assert!(close(&out, &seq, 1e-15), "ring n={n}");
                apply_entangler(&out, &mut back, n, EntanglerPerm::Ring, true);
                assert!(close(&back, &base, 1e-15));
            }
        }
    }

    #[test]
    fn chunked_layer_kernels_match_one_pass_per_qubit() {
        let n = CHUNK_BITS + 2;
        let base = random_state(n, 5);
        let qubits: Vec<usize> = vec![n - 1, 0, 3, n - 5, 1];
        let gates: Vec<(usize, Mat2)> = qubits
            .iter()
            .map(|&q| (q, mat_rot(0.1 * q as f64, 0.7, -0.3)))
            .collect();
        let (mut a, mut b) = (base.clone(), base.clone());
        apply_mat2_many(&mut a, n, &gates);
        for (q, m) in &gates {
            apply_mat2(&mut b, n, *q, m);
        }
        assert!(close(&a, &b, 1e-14));
        let lam = random_state(n, 6);
        let mut out = vec![[[ZERO; 2]; 2]; qubits.len()];
        transition_rdm_many(&a, &lam, n, &qubits, &mut out);
        for (&q, r) in qubits.iter().zip(&out) {
            let t = transition_rdm(&a, &lam, n, q);
            for k in 0..4 {
                assert!((r[k / 2][k % 2] - t[k / 2][k % 2]).norm() < 1e-12);
            }
        }
    }

    #[test]
    fn vector_kernels_match_the_portable_ones() {
        let n = 6;
        let m = mat_rot(0.4, -1.2, 2.2);
        for q in 0..n {
            let half = 1usize << (n - 1 - q);
            let base = random_state(n, 70 + q as u64);
            let (mut fast, mut slow) = (base.clone(), base.clone());
            apply_mat2(&mut fast, n, q, &m);
            apply_mat2_portable(&mut slow, half, &m);
            assert!(close(&fast, &slow, 1e-15));
            let lam = random_state(n, 80 + q as u64);
            let (r, s) = (
                transition_rdm(&base, &lam, n, q),
                transition_rdm_portable(&base, &lam, half),
            );
            for k in 0..4 {
                assert!((r[k / 2][k % 2] - s[k / 2][k % 2]).norm() < 1e-14);
            }
        }
    }

    #[test]
    fn parity_readouts_through_the_entangler() {
        for n in 2..=8 {
            let s = random_state(n, 40 + n as u64);
            for perm in [EntanglerPerm::Chain, EntanglerPerm::Ring] {
                if perm == EntanglerPerm::Ring && n < 3 {
                    continue;
                }
                let mut after = vec![ZERO; 1 << n];
                apply_entangler(&s, &mut after, n, perm, false);
                let wires: Vec<usize> = (0..n).collect();
                let mut direct = vec![0.0; n];
                expval_z_many(&after, n, &wires, &mut direct);
                let masks: Vec<usize> = wires
                    .iter()
                    .map(|&w| parity_mask_through(perm, n, 1 << (n - 1 - w)))
                    .collect();
                let mut via = vec![0.0; n];
                expval_parity_many(&s, n, &masks, &mut via);
                for (a, b) in direct.iter().zip(&via) {
                    assert!((a - b).abs() < 1e-13, "n={n} {perm:?}");
                }
                // weighted Z strings: lam = O psi, <psi|lam> = sum w <Z>
                let w: Vec<f64> = (0..n).map(|k| 0.5 + k as f64).collect();
                let mut lam = vec![ZERO; 1 << n];
                apply_weighted_parity(&s, &mut lam, n, &masks, &w);
                let e: f64 = w.iter().zip(&via).map(|(a, b)| a * b).sum();
                assert!((crate::inner(&s, &lam).re - e).abs() < 1e-12);
                let mut lam2 = vec![ZERO; 1 << n];
                let zm: Vec<usize> = wires.iter().map(|&w| 1 << (n - 1 - w)).collect();
                apply_weighted_parity(&after, &mut lam, n, &zm, &w);
                apply_weighted_z(&after, &mut lam2, n, &wires, &w);
                assert!(close(&lam, &lam2, 1e-15));
            }
        }
    }

    #[test]
    fn product_state_transition_matrices() {
        for n in (1..=6).chain([19]) {
            let mats: Vec<Mat2> = (0..n)
                .map(|q| mat_rot(0.3 * q as f64, 1.0 - 0.2 * q as f64, 0.7))
                .collect();
            let vecs: Vec<[Complex64; 2]> = mats.iter().map(|m| [m[0][0], m[1][0]]).collect();
            let mut psi = vec![ZERO; 1 << n];
            product_state(&mut psi, n, &vecs, &mut vec![ZERO; 1 << n]);
            let lam = random_state(n, 99 + n as u64);
            let mut scratch = vec![ZERO; product_scratch_len(n)];
            let mut out = vec![[[ZERO; 2]; 2]; n];
            product_transition_rdms(&lam, n, &vecs, &mut scratch, &mut out);
            for (q, oq) in out.iter().enumerate() {
                let r = transition_rdm(&psi, &lam, n, q);
                let err = (0..4).map(|k| (r[k / 2][k % 2] - oq[k / 2][k % 2]).norm());
                assert!(err.fold(0.0, f64::max) < 1e-14, "n={n} q={q}");
            }
        }
    }

    #[test]
    fn expvals_marginals_and_product_states() {
        let n = 4;
        let s = random_state(n, 7);
        let wires = [0, 2, 3];
        let mut z = [0.0; 3];
        expval_z_many(&s, n, &wires, &mut z);
        for (k, &w) in wires.iter().enumerate() {
            let direct: f64 = s
                .iter()
                .enumerate()
                .map(|(i, a)| {
                    if i >> (n - 1 - w) & 1 == 0 {
                        a.norm_sqr()
                    } else {
                        -a.norm_sqr()
                    }
                })
                .sum();
            assert!((z[k] - direct).abs() < 1e-14);
        }
        let mut m = [0.0; 4];
        marginal_top(&s, n, &mut m);
        assert!((m[1] - s[4..8].iter().map(|a| a.norm_sqr()).sum::<f64>()).abs() < 1e-15);
        // product state equals gates on |0000>
        let mats = [mat_rx(0.3), mat_h(), mat_rot(0.1, 0.2, 0.3), mat_ry(-1.0)];
        let vecs: Vec<[Complex64; 2]> = mats.iter().map(|m| [m[0][0], m[1][0]]).collect();
        let mut p = vec![ZERO; 16];
        product_state(&mut p, n, &vecs, &mut vec![ZERO; 16]);
        let mut g = vec![ZERO; 16];
        g[0] = ONE;
        for (q, m) in mats.iter().enumerate() {
            apply_mat2(&mut g, n, q, m);
        }
        assert!(close(&p, &g, 1e-15));
    }
}
