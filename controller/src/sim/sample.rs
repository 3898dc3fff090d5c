//! Shot sampling from |psi|^2 with a seeded ChaCha generator.
//!
//! One execution with M shots draws M basis-state outcomes; each <Z_w> is
//! estimated as the sample mean of the +-1 values of bit w (one set of
//! samples serves all readouts, algorithm.md section 2). Because only the
//! readout bits are looked at, outcomes are drawn from the marginal of the
//! top qubits 0..k-1 (k = max readout + 1), which has the same distribution
//! for those bits as drawing full basis states.

use num_complex::Complex64;
use rand::Rng;

/// The generator every sampled run uses: same seed, same bits.
pub type ShotRng = rand_chacha::ChaCha8Rng;

/// Draws `shots` outcomes from the distribution `probs` (need not be exactly
/// normalised) and calls `f(outcome)` for each, by inverse-CDF lookup in a
/// cumulative table written into `cdf` (`cdf.len() == probs.len()`).
pub fn draw<R: Rng + ?Sized>(
    probs: &[f64],
    cdf: &mut [f64],
    shots: u64,
    rng: &mut R,
    mut f: impl FnMut(usize),
) {
    let mut acc = 0.0;
    for (c, p) in cdf.iter_mut().zip(probs) {
        acc += p.max(0.0);
        *c = acc;
    }
    let total = acc;
    let last = probs.len().saturating_sub(1);
    for _ in 0..shots {
        let u = rng.random::<f64>() * total;
        // first index with cdf > u
        let k = cdf.partition_point(|&c| c <= u).min(last);
        f(k);
    }
}

/// Estimates <Z_w> for each wire in `wires` from `shots` samples of `state`.
///
/// `marginal` and `cdf` are scratch of length 2^(max wire + 1). `out[k]` is
/// the sample mean of `(-1)^{bit wires[k]}`.
#[allow(clippy::too_many_arguments)]
pub fn sample_expval_z<R: Rng + ?Sized>(
    state: &[Complex64],
    n: usize,
    wires: &[usize],
    shots: u64,
    rng: &mut R,
    marginal: &mut [f64],
    cdf: &mut [f64],
    out: &mut [f64],
) {
    out.iter_mut().for_each(|o| *o = 0.0);
    if wires.is_empty() || shots == 0 {
        return;
    }
    let k = marginal.len().trailing_zeros() as usize;
    super::kernels::marginal_top(state, n, marginal);
    // Readout wires are distinct qubits, so there are at most MAX_QUBITS.
    let mut plus = [0u64; super::MAX_QUBITS];
    let wires = &wires[..wires.len().min(super::MAX_QUBITS)];
    draw(marginal, cdf, shots, rng, |b| {
        for (j, &w) in wires.iter().enumerate() {
            plus[j] += u64::from(b >> (k - 1 - w) & 1 == 0);
        }
    });
    for (o, &p) in out.iter_mut().zip(&plus) {
        *o = (2.0 * p as f64 - shots as f64) / shots as f64;
    }
}

/// Draws `shots` full basis-state indices from |state|^2 (sorted draws swept
/// once over the state; allocation-free apart from `out`).
pub fn sample_basis_states<R: Rng + ?Sized>(
    state: &[Complex64],
    shots: usize,
    rng: &mut R,
    out: &mut Vec<usize>,
) {
    let total: f64 = state.iter().map(|a| a.norm_sqr()).sum();
    let mut us: Vec<f64> = (0..shots).map(|_| rng.random::<f64>() * total).collect();
    us.sort_by(f64::total_cmp);
    out.clear();
    let mut acc = 0.0;
    let mut i = 0;
    for u in us {
        while i + 1 < state.len() && acc + state[i].norm_sqr() <= u {
            acc += state[i].norm_sqr();
            i += 1;
        }
        out.push(i);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn same_seed_same_samples_and_the_right_frequencies() {
        let probs = [0.1, 0.0, 0.6, 0.3];
        let mut cdf = [0.0; 4];
        let run = |seed| {
            let mut rng = ShotRng::seed_from_u64(seed);
            let mut counts = [0u64; 4];
            draw(&probs, &mut cdf.clone(), 20_000, &mut rng, |k| {
                counts[k] += 1
            });
            counts
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
        let counts = run(3);
        assert_eq!(counts[1], 0);
        for (c, p) in counts.iter().zip(probs) {
            // 5 sigma of a binomial at 20000 draws is below 0.02
            assert!((*c as f64 / 20_000.0 - p).abs() < 0.02);
        }
        let mut rng = ShotRng::seed_from_u64(1);
        draw(&probs, &mut cdf, 10, &mut rng, |k| assert!(k < 4));
    }

    #[test]
    fn full_basis_sampling_follows_the_amplitudes() {
        let s = 0.5f64.sqrt();
        let state = [
            Complex64::new(s, 0.0),
            Complex64::new(0.0, 0.0),
            Complex64::new(0.0, 0.0),
            Complex64::new(0.0, -s),
        ];
        let mut rng = ShotRng::seed_from_u64(9);
        let mut out = Vec::new();
        sample_basis_states(&state, 4000, &mut rng, &mut out);
        assert!(out.iter().all(|&i| i == 0 || i == 3));
        let zeros = out.iter().filter(|&&i| i == 0).count() as f64 / 4000.0;
        assert!((zeros - 0.5).abs() < 0.05);
    }
}
