//! Transition reduced matrices, the adjoint method's reads: one qubit,
//! several at once, and every qubit of a product state in one pass.

use num_complex::Complex64;

use super::{Mat2, ZERO, bit, kron_into};

/// R = sum over the amplitude pairs of `target` of psi_pair lam_pair^H:
/// `R[a][b] = sum_r psi[a, r] conj(lam[b, r])`, the transition reduced
/// matrix from which the adjoint method reads every derivative on that
/// qubit (Im Tr(P R) for a rotation with generator P).
pub fn transition_rdm(psi: &[Complex64], lam: &[Complex64], n: usize, target: usize) -> Mat2 {
    let half = 1usize << bit(n, target);
    #[cfg(target_arch = "x86_64")]
    if crate::simd::available() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above); half is a
        // power of two and both lengths are 2^n.
        return unsafe {
            if half == 1 {
                crate::simd::transition_rdm_adjacent(psi, lam)
            } else {
                crate::simd::transition_rdm(psi, lam, half)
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

/// For a product state psi = v_0 (x) ... (x) v_{n-1} and any lam, the
/// transition matrices R_q = Tr_{not q} |psi><lam| of every qubit, in one
/// pass over lam instead of one per qubit: R_q = v_q mu_q^H with
/// `mu_q[b] = <(x)_{q' != q} v_q' | lam_{q = b}>`.
///
/// With lam as a matrix `Lam[a][r]` (a the top k = n/2 qubits, r the
/// others), one pass gives `B[a] = <P_bottom | Lam[a]>` and `T[r]` =
/// sum_a `conj(P_top[a])` `Lam[a][r]` (P the products of the v); the top
/// qubits' mu follow from B, the bottom ones' from T, both small.
/// `scratch` needs [`product_scratch_len`](super::product_scratch_len) entries; `out[q]` receives R_q.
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
    if n < crate::threads::PAR_MIN_QUBITS {
        fill(0..rows, bt, tt);
    } else {
        // 16 fixed blocks of rows, T summed block by block in order
        let per = rows.div_ceil(16);
        let parts =
            crate::threads::map_units(rows.div_ceil(per), crate::threads::split(n), |blk| {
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
/// [`transition_rdm`] of several distinct qubits at once (`out[k]` for
/// `qubits[k]`), in few sweeps ([`crate::layer::layer_rdms`]).
pub fn transition_rdm_many(
    psi: &[Complex64],
    lam: &[Complex64],
    n: usize,
    qubits: &[usize],
    out: &mut [Mat2],
) {
    crate::layer::layer_rdms(psi, lam, n, qubits, out);
}

/// Applies `m` to the pairs (a[i], b[i]) of two segments of equal, even
/// length.
pub(crate) fn apply_mat2_segments(a: &mut [Complex64], b: &mut [Complex64], m: &Mat2) {
    debug_assert!(a.len() == b.len() && a.len() % 2 == 0);
    #[cfg(target_arch = "x86_64")]
    if crate::simd::available() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above); a and b
        // are distinct slices (&mut) of the same even length.
        unsafe { crate::simd::apply_mat2_segments(a.as_mut_ptr(), b.as_mut_ptr(), a.len(), m) };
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
    simd: crate::simd::RdmAcc,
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
        if crate::simd::available() {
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
        if crate::simd::available() {
            return self.simd.finish();
        }
        self.plain
    }
}
