//! Z-string (parity) expectations and their weighted adjoint seeds, by
//! per-block sign tables.

use num_complex::Complex64;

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
        crate::threads::map_units(blocks, crate::threads::split(n), partial)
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
    crate::threads::for_chunks(lam, red, crate::threads::split(n), |r, lr| {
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
