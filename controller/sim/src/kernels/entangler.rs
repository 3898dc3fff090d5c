//! The entangling layers of CNOTs as index maps (Gray codes) and how Z
//! readouts pass through them.

use num_complex::Complex64;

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
