//! The entangling layers (a chain or ring of CNOTs, or the inverse) applied
//! in place, near copy bandwidth, with no second state vector.
//!
//! The chain maps index d to `src[gray(d)]` (see
//! [`super::kernels::apply_entangler`]). Cut d into a block number H (the
//! high bits) and an offset l (the low [`BLOCK_BITS`] bits): the Gray code
//! of d has the high part gray(H), and the low part gray(l) with its top bit
//! flipped when H is odd. So destination block H is one source block,
//! gray(H), read in a fixed order within the block (cache resident), and
//! the blocks move along the cycles of the permutation H -> gray(H): one
//! block of each cycle is set aside, every other is filled from the next
//! one along the cycle. Each amplitude is read once and written once; the
//! cycles are disjoint, so threads take whole cycles. The inverse chain is
//! the same with gray_inv (the low part then flips all its bits when H has
//! odd parity). The ring's closing CNOT(n-1, 0) is one more in-place pass
//! swapping the odd amplitudes of the two halves.

use num_complex::Complex64;

use super::kernels::EntanglerPerm;
use super::threads::{self, Shared};

/// Amplitudes per block of the in-place permutation: 2^10 (16 KiB).
pub const BLOCK_BITS: usize = 10;

thread_local! {
    /// The copy of a state of at most 2^BLOCK_BITS amplitudes.
    static SMALL: std::cell::RefCell<Vec<Complex64>> = const { std::cell::RefCell::new(Vec::new()) };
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

/// Applies a whole chain or ring of CNOTs (or its inverse) to `state` in
/// place; equal to [`super::kernels::apply_entangler`] into a second
/// vector (tested).
pub fn apply_entangler_in_place(
    state: &mut [Complex64],
    n: usize,
    perm: EntanglerPerm,
    inverse: bool,
) {
    debug_assert_eq!(state.len(), 1 << n);
    if n <= BLOCK_BITS {
        // one block: a copy, then the gather back (no cycles to follow)
        return SMALL.with(|buf| {
            let mut buf = buf.borrow_mut();
            buf.clear();
            buf.extend_from_slice(state);
            super::kernels::apply_entangler(&buf, state, n, perm, inverse);
        });
    }
    match (perm, inverse) {
        (EntanglerPerm::Chain, inv) => chain(state, n, inv),
        (EntanglerPerm::Ring, false) => {
            chain(state, n, false);
            closing_cnot(state, n);
        }
        (EntanglerPerm::Ring, true) => {
            closing_cnot(state, n);
            chain(state, n, true);
        }
    }
}

/// CNOT(n-1, 0): swaps amplitude d and d + 2^(n-1) for every odd d below
/// 2^(n-1).
fn closing_cnot(state: &mut [Complex64], n: usize) {
    let par = threads::split(n);
    let half = state.len() / 2;
    let chunk = (1usize << BLOCK_BITS).min(half);
    let shared = Shared::new(state);
    threads::for_ranges(half / chunk, par, |range| {
        for c in range {
            // SAFETY: chunk c of the lower half and chunk c of the upper
            // half; distinct chunks for distinct c, each c in one range.
            let (lo, hi) = unsafe {
                (
                    shared.slice(c * chunk, chunk),
                    shared.slice(half + c * chunk, chunk),
                )
            };
            for (a, b) in lo.iter_mut().zip(hi.iter_mut()).skip(1).step_by(2) {
                std::mem::swap(a, b);
            }
        }
    });
}

/// The chain (or its inverse) in place, block by block along the cycles of
/// the block permutation.
fn chain(state: &mut [Complex64], n: usize, inverse: bool) {
    let b = BLOCK_BITS.min(n);
    let len = 1usize << b;
    let blocks = 1usize << (n - b);
    // offset within the source block, before the block's xor
    let within: Vec<usize> = (0..len)
        .map(|l| if inverse { gray_inv(l) } else { gray(l) })
        .collect();
    let source = |h: usize| if inverse { gray_inv(h) } else { gray(h) };
    let flip = |h: usize| match (inverse, b) {
        (_, 0) => 0,
        (false, _) => (h & 1) << (b - 1),
        (true, _) => (len - 1) * (h.count_ones() as usize & 1),
    };
    // the cycles of h -> source(h): (start, length)
    let mut seen = vec![false; blocks];
    let mut cycles = Vec::new();
    for h0 in 0..blocks {
        if seen[h0] {
            continue;
        }
        let (mut h, mut k) = (h0, 0);
        while !seen[h] {
            seen[h] = true;
            h = source(h);
            k += 1;
        }
        cycles.push((h0, k));
    }
    let par = threads::split(n);
    let shared = Shared::new(state);
    threads::for_ranges(cycles.len(), par, |range| {
        let mut first = vec![Complex64::new(0.0, 0.0); len];
        for &(h0, _) in &cycles[range] {
            // SAFETY: the blocks of one cycle belong to no other cycle, and
            // each cycle goes to one task; within the cycle, block h0 is
            // copied out first, then each block h is written from block
            // source(h) != h (or from the copy), which is read only here.
            unsafe {
                first.copy_from_slice(shared.slice(h0 * len, len));
                let mut h = h0;
                loop {
                    let s = source(h);
                    let dst = shared.slice(h * len, len);
                    let src: &[Complex64] = if s == h0 {
                        &first
                    } else {
                        shared.slice(s * len, len)
                    };
                    gather(dst, src, &within, flip(h));
                    if s == h0 {
                        break;
                    }
                    h = s;
                }
            }
        }
    });
}

/// dst[l] = src[within[l] ^ x], two amplitudes at a time (within[2m + 1]
/// is within[2m] ^ 1 for Gray codes and their inverse).
#[inline]
fn gather(dst: &mut [Complex64], src: &[Complex64], within: &[usize], x: usize) {
    if dst.len() == 1 {
        dst[0] = src[0];
        return;
    }
    for (pair, w) in dst.chunks_exact_mut(2).zip(within.iter().step_by(2)) {
        let s = w ^ x;
        pair[0] = src[s];
        pair[1] = src[s ^ 1];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::apply_entangler;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn in_place_equals_the_gather_into_a_second_vector() {
        for n in [
            1,
            2,
            3,
            5,
            BLOCK_BITS,
            BLOCK_BITS + 1,
            BLOCK_BITS + 2,
            BLOCK_BITS + 5,
        ] {
            let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
            let base: Vec<Complex64> = (0..1 << n)
                .map(|_| Complex64::new(rng.random(), rng.random()))
                .collect();
            for perm in [EntanglerPerm::Chain, EntanglerPerm::Ring] {
                if perm == EntanglerPerm::Ring && n < 3 {
                    continue;
                }
                for inverse in [false, true] {
                    let mut want = vec![Complex64::new(0.0, 0.0); 1 << n];
                    apply_entangler(&base, &mut want, n, perm, inverse);
                    let mut got = base.clone();
                    apply_entangler_in_place(&mut got, n, perm, inverse);
                    assert_eq!(got, want, "n={n} {perm:?} inverse={inverse}");
                }
            }
        }
    }
}
