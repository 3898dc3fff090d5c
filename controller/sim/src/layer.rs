//! A layer of 2x2 gates on distinct qubits, and the transition matrices of
//! such a layer, in few sweeps over the state, split across threads.
//!
//! The low qubits (bit below [`CHUNK_BITS`]) act inside contiguous chunks of
//! 2^13 amplitudes, all in one sweep. The others are taken up to [`GROUP`]
//! at a time: a *tile* is the 2^k segments of [`SEG`] consecutive amplitudes
//! that differ only in the group's bits (64 KiB for k = 6, L2 resident),
//! so one sweep over the state applies k gates, or accumulates k transition
//! matrices, where a pass per qubit would read the state k times. Tiles are
//! disjoint, so threads take whole ranges of them; every amplitude is
//! computed the same way whoever computes it, and the matrices are summed
//! per fixed block of tiles, then block by block in order.

use num_complex::Complex64;

use super::kernels::{self, CHUNK_BITS, Mat2};
use super::threads::{self, Shared};

/// At most this many high qubits share one sweep (n = 24: 11 high qubits
/// in two sweeps; 6 measured 8-10% faster than 5 there).
pub const GROUP: usize = 6;

/// Amplitudes per segment of a tile (1 KiB).
pub const SEG: usize = 1 << SEG_BITS;
const SEG_BITS: usize = 6;

/// Tiles per block of a reduction (the unit of the fixed summation order).
const TILES_PER_BLOCK: usize = 64;

const ZERO: Complex64 = Complex64::new(0.0, 0.0);

#[inline]
fn bit(n: usize, q: usize) -> usize {
    n - 1 - q
}

/// The high qubits' (bit, item) sorted by bit, highest first, in groups of
/// at most [`GROUP`].
fn high_groups<T: Copy>(n: usize, items: &[(usize, T)]) -> Vec<Vec<(usize, T)>> {
    let b = CHUNK_BITS.min(n);
    let mut high: Vec<(usize, T)> = items
        .iter()
        .filter(|(q, _)| bit(n, *q) >= b)
        .map(|&(q, t)| (bit(n, q), t))
        .collect();
    high.sort_by_key(|h| std::cmp::Reverse(h.0));
    high.chunks(GROUP).map(<[_]>::to_vec).collect()
}

/// The index of tile `t`'s first amplitude: t's bits spread over the bits
/// that are neither in `bits` (ascending) nor below SEG_BITS.
#[inline]
fn tile_base(t: usize, bits: &[usize]) -> usize {
    let mut base = t << SEG_BITS;
    for &g in bits {
        base = ((base >> g) << (g + 1)) | (base & ((1 << g) - 1));
    }
    base
}

/// The offsets of a tile's 2^k segments: `off[s]` sets the bits `bits[j]`
/// for the bits j of s.
fn segment_offsets(bits: &[usize]) -> Vec<usize> {
    (0..1usize << bits.len())
        .map(|s| {
            bits.iter()
                .enumerate()
                .filter(|(j, _)| s >> j & 1 == 1)
                .map(|(_, &g)| 1usize << g)
                .sum()
        })
        .collect()
}

/// Applies 2x2 matrices to distinct qubits (`gates[k] = (qubit, matrix)`;
/// they commute): the low qubits chunk by chunk in one sweep, then the
/// high ones [`GROUP`] per sweep.
pub fn apply_layer(state: &mut [Complex64], n: usize, gates: &[(usize, Mat2)]) {
    debug_assert_eq!(state.len(), 1 << n);
    if n <= CHUNK_BITS {
        // the whole state is one chunk: the sweep below, without its
        // chunking and grouping (each gate in order over the state)
        for (q, m) in gates {
            kernels::apply_mat2(state, n, *q, m);
        }
        return;
    }
    let par = threads::split(n);
    let b = CHUNK_BITS.min(n);
    let low = |q: usize| bit(n, q) < b;
    if gates.iter().any(|&(q, _)| low(q)) {
        threads::for_chunks(state, 1 << b, par, |_, chunk| {
            for (q, m) in gates.iter().filter(|g| low(g.0)) {
                kernels::apply_mat2(chunk, b, b - 1 - bit(n, *q), m);
            }
        });
    }
    for group in high_groups(n, gates) {
        apply_group(state, n, &group, par);
    }
}

/// One sweep applying the gates of one group of high bits.
fn apply_group(state: &mut [Complex64], n: usize, group: &[(usize, Mat2)], par: usize) {
    let mut bits: Vec<usize> = group.iter().map(|g| g.0).collect();
    bits.sort_unstable();
    let offs = segment_offsets(&bits);
    let tiles = 1usize << (n - SEG_BITS - bits.len());
    let shared = Shared::new(state);
    threads::for_ranges(tiles, par, |range| {
        for t in range {
            let base = tile_base(t, &bits);
            for (g, m) in group {
                for &off in offs.iter().filter(|&&o| o >> g & 1 == 0) {
                    let a = base + off;
                    // SAFETY: tiles are disjoint index sets (every index
                    // has one tile: its bits outside `bits` and above
                    // SEG_BITS), ranges of tiles go to one task each, and
                    // within the tile the two segments a, a + 2^g are
                    // distinct (g >= SEG_BITS apart); `state` stays
                    // borrowed until every task has returned.
                    let (x, y) = unsafe { (shared.slice(a, SEG), shared.slice(a + (1 << g), SEG)) };
                    kernels::apply_mat2_segments(x, y, m);
                }
            }
        }
    });
}

/// The transition matrices R_q = Tr_{not q} |psi><lam| of distinct qubits
/// (`out[k]` for `qubits[k]`): the low ones chunk by chunk in one sweep,
/// the high ones [`GROUP`] per sweep.
pub fn layer_rdms(
    psi: &[Complex64],
    lam: &[Complex64],
    n: usize,
    qubits: &[usize],
    out: &mut [Mat2],
) {
    debug_assert_eq!(qubits.len(), out.len());
    if n <= CHUNK_BITS {
        for (r, &q) in out.iter_mut().zip(qubits) {
            *r = kernels::transition_rdm(psi, lam, n, q);
        }
        return;
    }
    let par = threads::split(n);
    let b = CHUNK_BITS;
    out.iter_mut().for_each(|r| *r = [[ZERO; 2]; 2]);
    let low: Vec<(usize, usize)> = qubits
        .iter()
        .enumerate()
        .filter(|(_, q)| bit(n, **q) < b)
        .map(|(k, &q)| (k, b - 1 - bit(n, q)))
        .collect();
    if !low.is_empty() {
        let len = 1usize << b;
        let per_chunk = threads::map_units(psi.len() / len, par, |c| {
            let (pc, lc) = (&psi[c * len..(c + 1) * len], &lam[c * len..(c + 1) * len]);
            low.iter()
                .map(|&(_, q)| kernels::transition_rdm(pc, lc, b, q))
                .collect::<Vec<_>>()
        });
        for rs in per_chunk {
            for (&(k, _), t) in low.iter().zip(rs) {
                add_into(&mut out[k], &t);
            }
        }
    }
    let indexed: Vec<(usize, usize)> = qubits.iter().enumerate().map(|(k, &q)| (q, k)).collect();
    for group in high_groups(n, &indexed) {
        let rs = group_rdms(psi, lam, n, &group, par);
        for (&(_, k), r) in group.iter().zip(rs) {
            out[k] = r;
        }
    }
}

fn add_into(r: &mut Mat2, t: &Mat2) {
    for k in 0..4 {
        r[k / 2][k % 2] += t[k / 2][k % 2];
    }
}

/// One sweep accumulating the transition matrices of one group of high bits
/// (`group[k] = (bit, _)`; the result in the group's order).
fn group_rdms(
    psi: &[Complex64],
    lam: &[Complex64],
    n: usize,
    group: &[(usize, usize)],
    par: usize,
) -> Vec<Mat2> {
    let mut bits: Vec<usize> = group.iter().map(|g| g.0).collect();
    bits.sort_unstable();
    let offs = segment_offsets(&bits);
    let tiles = 1usize << (n - SEG_BITS - bits.len());
    let blocks = tiles.div_ceil(TILES_PER_BLOCK);
    let per_block = threads::map_units(blocks, par, |blk| {
        let mut acc = vec![kernels::RdmSum::default(); group.len()];
        for t in blk * TILES_PER_BLOCK..((blk + 1) * TILES_PER_BLOCK).min(tiles) {
            let base = tile_base(t, &bits);
            for ((g, _), a) in group.iter().zip(acc.iter_mut()) {
                for &off in offs.iter().filter(|&&o| o >> g & 1 == 0) {
                    let (i, j) = (base + off, base + off + (1 << g));
                    a.add(
                        &psi[i..i + SEG],
                        &psi[j..j + SEG],
                        &lam[i..i + SEG],
                        &lam[j..j + SEG],
                    );
                }
            }
        }
        acc.iter().map(kernels::RdmSum::finish).collect::<Vec<_>>()
    });
    let mut out = vec![[[ZERO; 2]; 2]; group.len()];
    for rs in per_block {
        for (o, r) in out.iter_mut().zip(&rs) {
            add_into(o, r);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_state(n: usize, seed: u64) -> Vec<Complex64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..1 << n)
            .map(|_| Complex64::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5))
            .collect()
    }

    #[test]
    fn tiles_partition_the_state() {
        let (n, bits) = (CHUNK_BITS + 4, [CHUNK_BITS, CHUNK_BITS + 2, CHUNK_BITS + 3]);
        let offs = segment_offsets(&bits);
        let mut seen = vec![0u8; 1 << n];
        for t in 0..1usize << (n - SEG_BITS - bits.len()) {
            for &o in &offs {
                let a = tile_base(t, &bits) + o;
                seen[a..a + SEG].iter_mut().for_each(|s| *s += 1);
            }
        }
        assert!(seen.iter().all(|&s| s == 1));
    }

    #[test]
    fn grouped_sweeps_match_one_pass_per_qubit() {
        // 7 high qubits: groups of 5 and 2
        let n = CHUNK_BITS + 7;
        let base = random_state(n, 3);
        let qubits: Vec<usize> = vec![0, n - 1, 3, 1, n - 5, 5, 2, 6, 4];
        let gates: Vec<(usize, Mat2)> = qubits
            .iter()
            .map(|&q| (q, kernels::mat_rot(0.1 * q as f64, 0.7, -0.3)))
            .collect();
        let (mut a, mut b) = (base.clone(), base.clone());
        apply_layer(&mut a, n, &gates);
        for (q, m) in &gates {
            kernels::apply_mat2(&mut b, n, *q, m);
        }
        let err = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).norm())
            .fold(0.0, f64::max);
        assert!(err < 1e-14, "{err}");
        let lam = random_state(n, 4);
        let mut out = vec![[[ZERO; 2]; 2]; qubits.len()];
        layer_rdms(&a, &lam, n, &qubits, &mut out);
        for (&q, r) in qubits.iter().zip(&out) {
            let t = kernels::transition_rdm(&a, &lam, n, q);
            for k in 0..4 {
                let d = (r[k / 2][k % 2] - t[k / 2][k % 2]).norm();
                assert!(d < 1e-9, "q={q} {d}");
            }
        }
    }
}
