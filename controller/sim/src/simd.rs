//! AVX2 + FMA versions of the two hottest kernels (a 2x2 gate, and the
//! transition matrix of the adjoint sweep), chosen at run time when the CPU
//! has the features; the portable kernels in [`super::kernels`] are the
//! reference they are tested against.
//!
//! Layout: a `Complex64` is `#[repr(C)] { re, im }`, so a state slice is
//! an interleaved f64 array and one 256-bit register holds two consecutive
//! amplitudes. A complex scalar c times a register v of amplitudes is
//! `v * re(c) + swap(v) * (-im(c), im(c))`, swap exchanging re and im.

use std::arch::x86_64::{
    __m256d, _mm256_fmadd_pd, _mm256_loadu_pd, _mm256_movedup_pd, _mm256_mul_pd, _mm256_permute_pd,
    _mm256_permute2f128_pd, _mm256_set1_pd, _mm256_setr_pd, _mm256_setzero_pd, _mm256_storeu_pd,
};

use num_complex::Complex64;

use super::kernels::Mat2;

/// Whether the CPU has AVX2 and FMA (cached by std after the first call).
#[inline]
pub(crate) fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// (re(c) broadcast, (-im(c), im(c)) repeated) for multiplying by c.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn splat(c: Complex64) -> (__m256d, __m256d) {
    (
        _mm256_set1_pd(c.re),
        _mm256_setr_pd(-c.im, c.im, -c.im, c.im),
    )
}

/// (re, signed im) of two different complex scalars, one per 128-bit lane.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn splat2(c0: Complex64, c1: Complex64) -> (__m256d, __m256d) {
    (
        _mm256_setr_pd(c0.re, c0.re, c1.re, c1.re),
        _mm256_setr_pd(-c0.im, c0.im, -c1.im, c1.im),
    )
}

/// Applies `m` to the adjacent pairs (2i, 2i + 1) (the last qubit), one
/// pair per register: [x, y] -> [m00 x + m01 y, m10 x + m11 y].
///
/// # Safety
/// The CPU must support AVX2 and FMA ([`available`]).
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn apply_mat2_adjacent(state: &mut [Complex64], m: &Mat2) {
    assert!(state.len() % 2 == 0);
    let (c0r, c0i) = splat2(m[0][0], m[1][0]);
    let (c1r, c1i) = splat2(m[0][1], m[1][1]);
    let p = state.as_mut_ptr().cast::<f64>();
    for i in 0..state.len() / 2 {
        // SAFETY: amplitudes 2i and 2i + 1 < len, two f64 each.
        unsafe {
            let v = _mm256_loadu_pd(p.add(4 * i));
            let xx = _mm256_permute2f128_pd(v, v, 0x00);
            let yy = _mm256_permute2f128_pd(v, v, 0x11);
            let (xs, ys) = (_mm256_permute_pd(xx, 0b0101), _mm256_permute_pd(yy, 0b0101));
            let out = _mm256_fmadd_pd(
                xx,
                c0r,
                _mm256_fmadd_pd(xs, c0i, _mm256_fmadd_pd(yy, c1r, _mm256_mul_pd(ys, c1i))),
            );
            _mm256_storeu_pd(p.add(4 * i), out);
        }
    }
}

/// dst[i] = c src[i].
///
/// # Safety
/// The CPU must support AVX2 and FMA ([`available`]).
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn scale_into(dst: &mut [Complex64], src: &[Complex64], c: Complex64) {
    assert_eq!(dst.len(), src.len());
    let (cr, ci) = splat(c);
    let (pd, ps) = (dst.as_mut_ptr().cast::<f64>(), src.as_ptr().cast::<f64>());
    let pairs = src.len() / 2;
    for i in 0..pairs {
        // SAFETY: amplitudes 2i, 2i + 1 < len of both slices.
        unsafe {
            let v = _mm256_loadu_pd(ps.add(4 * i));
            let out = _mm256_fmadd_pd(v, cr, _mm256_mul_pd(_mm256_permute_pd(v, 0b0101), ci));
            _mm256_storeu_pd(pd.add(4 * i), out);
        }
    }
    for i in 2 * pairs..src.len() {
        dst[i] = c * src[i];
    }
}

/// Applies `m` to the pairs (i, i + half) of `state`; `half` must be even
/// and at least 2, and `state.len()` a multiple of 2 half.
///
/// # Safety
/// The CPU must support AVX2 and FMA ([`available`]).
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn apply_mat2(state: &mut [Complex64], half: usize, m: &Mat2) {
    assert!(half >= 2 && half % 2 == 0 && state.len() % (2 * half) == 0);
    for chunk in state.chunks_exact_mut(2 * half) {
        let (lo, hi) = chunk.split_at_mut(half);
        // SAFETY: AVX2 and FMA (this function's precondition); lo and hi
        // are disjoint slices of `half` (even) amplitudes.
        unsafe { apply_mat2_segments(lo.as_mut_ptr(), hi.as_mut_ptr(), half, m) };
    }
}

/// Applies `m` to the pairs (a[i], b[i]) of two segments of `len`
/// amplitudes: [a, b] -> [m00 a + m01 b, m10 a + m11 b].
///
/// # Safety
/// The CPU must support AVX2 and FMA ([`available`]); `len` is even, `a`
/// and `b` are valid for `len` amplitudes each and do not overlap.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn apply_mat2_segments(
    a: *mut Complex64,
    b: *mut Complex64,
    len: usize,
    m: &Mat2,
) {
    debug_assert!(len % 2 == 0);
    let (m00r, m00i) = splat(m[0][0]);
    let (m01r, m01i) = splat(m[0][1]);
    let (m10r, m10i) = splat(m[1][0]);
    let (m11r, m11i) = splat(m[1][1]);
    let (pa, pb) = (a.cast::<f64>(), b.cast::<f64>());
    let mut k = 0;
    while k < len {
        // SAFETY: k + 1 < len (k and len even), so both 2-amplitude loads
        // and stores stay inside the segments, whose amplitudes are two
        // f64 each (repr(C)).
        unsafe {
            let x = _mm256_loadu_pd(pa.add(2 * k));
            let y = _mm256_loadu_pd(pb.add(2 * k));
            let xs = _mm256_permute_pd(x, 0b0101);
            let ys = _mm256_permute_pd(y, 0b0101);
            let a = _mm256_fmadd_pd(
                x,
                m00r,
                _mm256_fmadd_pd(xs, m00i, _mm256_fmadd_pd(y, m01r, _mm256_mul_pd(ys, m01i))),
            );
            let b = _mm256_fmadd_pd(
                x,
                m10r,
                _mm256_fmadd_pd(xs, m10i, _mm256_fmadd_pd(y, m11r, _mm256_mul_pd(ys, m11i))),
            );
            _mm256_storeu_pd(pa.add(2 * k), a);
            _mm256_storeu_pd(pb.add(2 * k), b);
        }
        k += 2;
    }
}

/// The transition matrix of the last qubit (adjacent pairs): with
/// registers [x0, x1] and [y0, y1], x conj(y) lane-wise gives R00 and R11,
/// and against [y1, y0] it gives R01 and R10.
///
/// # Safety
/// The CPU must support AVX2 and FMA ([`available`]).
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn transition_rdm_adjacent(psi: &[Complex64], lam: &[Complex64]) -> Mat2 {
    assert!(psi.len() % 2 == 0 && psi.len() == lam.len());
    let (pp, pl) = (psi.as_ptr().cast::<f64>(), lam.as_ptr().cast::<f64>());
    let (mut ad, mut bd, mut ax, mut bx) = (
        _mm256_setzero_pd(),
        _mm256_setzero_pd(),
        _mm256_setzero_pd(),
        _mm256_setzero_pd(),
    );
    for i in 0..psi.len() / 2 {
        // SAFETY: amplitudes 2i, 2i + 1 < len of both slices.
        let (x, y) = unsafe {
            (
                _mm256_loadu_pd(pp.add(4 * i)),
                _mm256_loadu_pd(pl.add(4 * i)),
            )
        };
        let xs = _mm256_permute_pd(x, 0b0101);
        let yx = _mm256_permute2f128_pd(y, y, 0x01);
        ad = _mm256_fmadd_pd(x, _mm256_movedup_pd(y), ad);
        bd = _mm256_fmadd_pd(xs, _mm256_permute_pd(y, 0b1111), bd);
        ax = _mm256_fmadd_pd(x, _mm256_movedup_pd(yx), ax);
        bx = _mm256_fmadd_pd(xs, _mm256_permute_pd(yx, 0b1111), bx);
    }
    let lanes = |a: __m256d, b: __m256d| {
        let (mut av, mut bv) = ([0.0f64; 4], [0.0f64; 4]);
        // SAFETY: stores of one register into 4-element f64 arrays.
        unsafe {
            _mm256_storeu_pd(av.as_mut_ptr(), a);
            _mm256_storeu_pd(bv.as_mut_ptr(), b);
        }
        (
            Complex64::new(av[0] + bv[0], av[1] - bv[1]),
            Complex64::new(av[2] + bv[2], av[3] - bv[3]),
        )
    };
    let (r00, r11) = lanes(ad, bd);
    let (r01, r10) = lanes(ax, bx);
    [[r00, r01], [r10, r11]]
}

/// R[a][b] = sum over pairs of psi_a conj(lam_b), as
/// [`super::kernels::transition_rdm`]; same conditions on `half`.
///
/// # Safety
/// The CPU must support AVX2 and FMA ([`available`]).
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn transition_rdm(psi: &[Complex64], lam: &[Complex64], half: usize) -> Mat2 {
    assert!(half >= 2 && half % 2 == 0 && psi.len() % (2 * half) == 0);
    assert_eq!(psi.len(), lam.len());
    let mut acc = RdmAcc::default();
    for (pc, lc) in psi.chunks_exact(2 * half).zip(lam.chunks_exact(2 * half)) {
        let (p0, p1) = pc.split_at(half);
        let (l0, l1) = lc.split_at(half);
        // SAFETY: AVX2 and FMA (this function's precondition); four
        // segments of `half` (even) amplitudes.
        unsafe { acc.add(p0.as_ptr(), p1.as_ptr(), l0.as_ptr(), l1.as_ptr(), half) };
    }
    acc.finish()
}

/// Running sums of a transition matrix over segment pairs, in the lanes of
/// eight registers (kept as f64 between calls: storing and reloading them
/// is exact, so the sum does not depend on how the segments are grouped
/// into calls).
///
/// x conj(y) = (x re(y) + swap(x) im(y) * (1, -1)), so two accumulators per
/// entry (the x re(y) and the swap(x) im(y) parts) are combined at the end.
#[derive(Default, Clone, Copy)]
pub(crate) struct RdmAcc {
    a: [[f64; 4]; 4],
    b: [[f64; 4]; 4],
}

impl RdmAcc {
    /// Adds sum_i [p0_i, p1_i]^T conj([l0_i, l1_i]) over four segments of
    /// `len` amplitudes (the pairs of one qubit).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA ([`available`]); `len` is even and
    /// every pointer is valid for `len` amplitudes.
    #[target_feature(enable = "avx2,fma")]
    pub(crate) unsafe fn add(
        &mut self,
        p0: *const Complex64,
        p1: *const Complex64,
        l0: *const Complex64,
        l1: *const Complex64,
        len: usize,
    ) {
        debug_assert!(len % 2 == 0);
        let (mut a, mut b) = ([_mm256_setzero_pd(); 4], [_mm256_setzero_pd(); 4]);
        for k in 0..4 {
            // SAFETY: loads of 4 f64 from 4-element arrays.
            unsafe {
                a[k] = _mm256_loadu_pd(self.a[k].as_ptr());
                b[k] = _mm256_loadu_pd(self.b[k].as_ptr());
            }
        }
        let (pp0, pp1) = (p0.cast::<f64>(), p1.cast::<f64>());
        let (pl0, pl1) = (l0.cast::<f64>(), l1.cast::<f64>());
        let mut k = 0;
        while k < len {
            // SAFETY: amplitudes k, k + 1 < len of each segment.
            let (x0, x1, y0, y1) = unsafe {
                (
                    _mm256_loadu_pd(pp0.add(2 * k)),
                    _mm256_loadu_pd(pp1.add(2 * k)),
                    _mm256_loadu_pd(pl0.add(2 * k)),
                    _mm256_loadu_pd(pl1.add(2 * k)),
                )
            };
            let (x0s, x1s) = (_mm256_permute_pd(x0, 0b0101), _mm256_permute_pd(x1, 0b0101));
            let (y0r, y1r) = (_mm256_movedup_pd(y0), _mm256_movedup_pd(y1));
            let (y0i, y1i) = (_mm256_permute_pd(y0, 0b1111), _mm256_permute_pd(y1, 0b1111));
            a[0] = _mm256_fmadd_pd(x0, y0r, a[0]);
            b[0] = _mm256_fmadd_pd(x0s, y0i, b[0]);
            a[1] = _mm256_fmadd_pd(x0, y1r, a[1]);
            b[1] = _mm256_fmadd_pd(x0s, y1i, b[1]);
            a[2] = _mm256_fmadd_pd(x1, y0r, a[2]);
            b[2] = _mm256_fmadd_pd(x1s, y0i, b[2]);
            a[3] = _mm256_fmadd_pd(x1, y1r, a[3]);
            b[3] = _mm256_fmadd_pd(x1s, y1i, b[3]);
            k += 2;
        }
        for k in 0..4 {
            // SAFETY: stores of one register into 4-element f64 arrays.
            unsafe {
                _mm256_storeu_pd(self.a[k].as_mut_ptr(), a[k]);
                _mm256_storeu_pd(self.b[k].as_mut_ptr(), b[k]);
            }
        }
    }

    /// The matrix the sums stand for.
    pub(crate) fn finish(&self) -> Mat2 {
        let mut r = [Complex64::new(0.0, 0.0); 4];
        for (k, rk) in r.iter_mut().enumerate() {
            let (av, bv) = (self.a[k], self.b[k]);
            *rk = Complex64::new(av[0] + av[2] + bv[0] + bv[2], av[1] + av[3] - bv[1] - bv[3]);
        }
        [[r[0], r[1]], [r[2], r[3]]]
    }
}
