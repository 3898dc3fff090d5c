//! Shot sampling from |psi|^2 with a seeded ChaCha generator.
//!
//! One execution with M shots stands for M basis-state outcomes; each <Z_w>
//! is estimated as the sample mean of the +-1 values of readout w (one set
//! of samples serves all readouts, algorithm.md section 2). The estimator
//! only needs how often each of the 2^m joint outcomes of the m readouts
//! occurred, so [`multinomial`] draws those counts at once (sequential
//! binomials), at a cost independent of M: the counts have exactly the
//! distribution of M independent shots. [`draw`] is the per-shot sampler
//! (one inverse-CDF look-up per shot), kept as the reference the tests
//! compare against.

use num_complex::Complex64;
use rand::Rng;
use rand_distr::{Binomial, Distribution};

/// The generator every sampled run uses: same seed, same bits.
pub type ShotRng = rand_chacha::ChaCha8Rng;

/// Draws the counts of `shots` independent draws from the distribution
/// `probs` (need not be exactly normalised; negative entries count as 0)
/// into `counts` (`counts.len() == probs.len()`), as one multinomial:
/// count_j ~ Binomial(shots left, p_j / mass left), the last cell with mass
/// taking what is left. Cost O(len), independent of `shots`.
pub fn multinomial<R: Rng + ?Sized>(probs: &[f64], shots: u64, rng: &mut R, counts: &mut [u64]) {
    debug_assert_eq!(probs.len(), counts.len());
    counts.iter_mut().for_each(|c| *c = 0);
    let Some(last) = probs.iter().rposition(|&p| p > 0.0) else {
        return;
    };
    let mut left = shots;
    let mut mass: f64 = probs[..=last].iter().map(|p| p.max(0.0)).sum();
    for (j, (c, &p)) in counts.iter_mut().zip(probs).enumerate().take(last + 1) {
        if left == 0 {
            break;
        }
        let p = p.max(0.0);
        if j == last {
            *c = left;
            break;
        }
        let q = p / mass;
        *c = if q >= 1.0 {
            left
        } else if q > 0.0 {
            Binomial::new(left, q).expect("0 < q < 1").sample(rng)
        } else {
            0
        };
        left -= *c;
        mass -= p;
    }
}

/// The distribution of the joint outcome of the parities `masks` (one
/// readout each) in `state`: `out[code]` = the probability that readout w
/// reads bit w of `code` (1 for the -1 outcome), `out.len() == 2^masks.len()`.
/// A readout <Z_w> through the circuit's last entangler is the parity of
/// `masks[w]` on the state before it, so this needs no entangler pass.
pub fn parity_distribution(state: &[Complex64], masks: &[usize], out: &mut [f64]) {
    debug_assert_eq!(out.len(), 1 << masks.len());
    debug_assert!(state.len().is_power_of_two());
    out.iter_mut().for_each(|o| *o = 0.0);
    // The code is linear over GF(2) in the index bits: code(i) = XOR of the
    // codes of the set bits of i. A table covers the low bits; the high
    // bits give one code per chunk.
    let code_of = |i: usize| {
        masks.iter().enumerate().fold(0usize, |c, (w, &m)| {
            c | (((i & m).count_ones() & 1) as usize) << w
        })
    };
    const LOW_BITS: usize = 8;
    let low_len = state.len().min(1 << LOW_BITS);
    let mut col = [0usize; LOW_BITS];
    for (b, c) in col
        .iter_mut()
        .enumerate()
        .take(low_len.trailing_zeros() as usize)
    {
        *c = code_of(1 << b);
    }
    let mut low = [0usize; 1 << LOW_BITS];
    for j in 1..low_len {
        low[j] = low[j & (j - 1)] ^ col[j.trailing_zeros() as usize];
    }
    let low = &low[..low_len];
    for (c, chunk) in state.chunks_exact(low_len).enumerate() {
        let high = code_of(c * low_len);
        for (a, &l) in chunk.iter().zip(low) {
            out[high ^ l] += a.norm_sqr();
        }
    }
}

/// The sample means of the +-1 readouts from the `counts` of their joint
/// outcomes (as [`parity_distribution`] codes them) out of `shots`.
pub fn expvals_from_counts(counts: &[u64], shots: u64, out: &mut [f64]) {
    for (w, o) in out.iter_mut().enumerate() {
        let minus: u64 = counts
            .iter()
            .enumerate()
            .filter(|(code, _)| code >> w & 1 == 1)
            .map(|(_, c)| c)
            .sum();
        *o = (shots as f64 - 2.0 * minus as f64) / shots as f64;
    }
}

/// Estimates the readouts of parities `masks` on `state` from `shots`
/// samples (one multinomial draw of the joint outcome counts). `probs` and
/// `counts` are scratch of length 2^masks.len().
pub fn sample_expval_parity<R: Rng + ?Sized>(
    state: &[Complex64],
    masks: &[usize],
    shots: u64,
    rng: &mut R,
    probs: &mut [f64],
    counts: &mut [u64],
    out: &mut [f64],
) {
    if masks.is_empty() || shots == 0 {
        out.iter_mut().for_each(|o| *o = 0.0);
        return;
    }
    parity_distribution(state, masks, probs);
    multinomial(probs, shots, rng, counts);
    expvals_from_counts(counts, shots, out);
}

/// The per-shot reference sampler: draws `shots` outcomes from `probs` (need
/// not be exactly normalised) and calls `f(outcome)` for each, by inverse-CDF lookup in a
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
    fn multinomial_counts_are_seeded_complete_and_skip_empty_cells() {
        let probs = [0.0, 0.25, 0.0, 0.5, 0.25, 0.0];
        let run = |seed, shots| {
            let mut rng = ShotRng::seed_from_u64(seed);
            let mut counts = [0u64; 6];
            multinomial(&probs, shots, &mut rng, &mut counts);
            counts
        };
        assert_eq!(run(5, 1000), run(5, 1000));
        assert_ne!(run(5, 1000), run(6, 1000));
        for shots in [0, 1, 7, 1000, 1 << 40] {
            let c = run(1, shots);
            assert_eq!(c.iter().sum::<u64>(), shots);
            assert_eq!(c[0] + c[2] + c[5], 0, "{c:?}");
        }
        // a distribution not normalised, and one with all mass in one cell
        let mut rng = ShotRng::seed_from_u64(2);
        let mut c = [0u64; 3];
        multinomial(&[0.0, 3.0, 0.0], 50, &mut rng, &mut c);
        assert_eq!(c, [0, 50, 0]);
        multinomial(&[0.0, 0.0, 0.0], 50, &mut rng, &mut c);
        assert_eq!(c, [0, 0, 0]);
    }

    /// Many estimates of three readouts from one multinomial draw each
    /// against as many from M per-shot draws (the reference): the same mean,
    /// variance, covariance and Hoeffding failure rate, and both as theory
    /// says ((1 - z^2) / M; failure rate at most delta).
    #[test]
    fn multinomial_estimates_are_distributed_as_per_shot_estimates() {
        // three readouts: bits 0, 1, 2 of the outcome code
        let probs = [0.30, 0.05, 0.10, 0.15, 0.02, 0.08, 0.20, 0.10];
        let (shots, reps, delta) = (100u64, 20_000usize, 0.2);
        let eps = crate::shots::hoeffding_epsilon(shots, delta);
        let exact: Vec<f64> = (0..3)
            .map(|w| {
                probs
                    .iter()
                    .enumerate()
                    .map(|(c, p)| if c >> w & 1 == 1 { -p } else { *p })
                    .sum()
            })
            .collect();
        // (mean, variance, covariance of readouts 0 and 1, failure rate)
        let stats = |per_shot: bool| {
            let mut rng = ShotRng::seed_from_u64(if per_shot { 11 } else { 12 });
            let (mut cdf, mut counts) = ([0.0; 8], [0u64; 8]);
            let mut est = vec![[0.0; 3]; reps];
            for e in &mut est {
                if per_shot {
                    counts = [0; 8];
                    draw(&probs, &mut cdf, shots, &mut rng, |k| counts[k] += 1);
                } else {
                    multinomial(&probs, shots, &mut rng, &mut counts);
                }
                expvals_from_counts(&counts, shots, e);
            }
            let r = reps as f64;
            let mean: Vec<f64> = (0..3)
                .map(|w| est.iter().map(|e| e[w]).sum::<f64>() / r)
                .collect();
            let var: Vec<f64> = (0..3)
                .map(|w| est.iter().map(|e| (e[w] - mean[w]).powi(2)).sum::<f64>() / (r - 1.0))
                .collect();
            let cov = est
                .iter()
                .map(|e| (e[0] - mean[0]) * (e[1] - mean[1]))
                .sum::<f64>()
                / (r - 1.0);
            let fail: Vec<f64> = (0..3)
                .map(|w| est.iter().filter(|e| (e[w] - exact[w]).abs() > eps).count() as f64 / r)
                .collect();
            (mean, var, cov, fail)
        };
        let (m1, v1, c1, f1) = stats(false);
        let (m2, v2, c2, f2) = stats(true);
        let r = reps as f64;
        for w in 0..3 {
            let var_th = (1.0 - exact[w] * exact[w]) / shots as f64;
            let se = (var_th / r).sqrt();
            for m in [m1[w], m2[w]] {
                assert!((m - exact[w]).abs() < 5.0 * se, "mean {m} vs {}", exact[w]);
            }
            // the sample variance has relative standard error ~ sqrt(2 / reps) = 1%
            for v in [v1[w], v2[w]] {
                assert!((v / var_th - 1.0).abs() < 0.05, "variance {v} vs {var_th}");
            }
            assert!((v1[w] / v2[w] - 1.0).abs() < 0.07);
            for f in [f1[w], f2[w]] {
                assert!(f <= delta, "failure rate {f} above delta {delta}");
            }
            let fse = (f2[w] * (1.0 - f2[w]) / r).sqrt().max(1.0 / r);
            assert!(
                (f1[w] - f2[w]).abs() < 5.0 * 2f64.sqrt() * fse,
                "{f1:?} vs {f2:?}"
            );
        }
        // Cov(Z0, Z1) = (E[Z0 Z1] - z0 z1) / M
        let e01: f64 = probs
            .iter()
            .enumerate()
            .map(|(c, p)| if (c & 1) ^ (c >> 1 & 1) == 1 { -p } else { *p })
            .sum();
        let cov_th = (e01 - exact[0] * exact[1]) / shots as f64;
        for c in [c1, c2] {
            assert!(
                (c - cov_th).abs() < 0.1 * (v1[0] * v1[1]).sqrt(),
                "cov {c} vs {cov_th}"
            );
        }
    }

    #[test]
    fn parity_distribution_equals_the_per_index_parities() {
        // 10 qubits: the low-bit table and the per-chunk high part
        let n = 10;
        let state: Vec<Complex64> = (0..1usize << n)
            .map(|i| Complex64::new((i as f64 * 0.37).sin(), (i as f64 * 0.11).cos()))
            .collect();
        let masks = [0b10_0000_0001, 0b00_1100_0000, 0b11_1111_1111];
        let mut fast = [0.0; 8];
        parity_distribution(&state, &masks, &mut fast);
        let mut slow = [0.0; 8];
        for (i, a) in state.iter().enumerate() {
            let code: usize = (0..3)
                .map(|w| (((i & masks[w]).count_ones() & 1) as usize) << w)
                .sum();
            slow[code] += a.norm_sqr();
        }
        for (f, s) in fast.iter().zip(&slow) {
            assert!(
                (f - s).abs() < 1e-9 * s.abs().max(1.0),
                "{fast:?} vs {slow:?}"
            );
        }
    }

    #[test]
    fn parity_distribution_reads_through_the_masks() {
        // |psi> = (|00> + |11>)/sqrt2 on 2 qubits: Z0 Z1 parity (mask 0b11)
        // is always +1, Z0 (mask 0b10) is +-1 with probability 1/2
        let s = 0.5f64.sqrt();
        let z = Complex64::new(0.0, 0.0);
        let state = [Complex64::new(s, 0.0), z, z, Complex64::new(0.0, s)];
        let mut out = [0.0; 4];
        parity_distribution(&state, &[0b10, 0b11], &mut out);
        assert!((out[0] - 0.5).abs() < 1e-15 && (out[1] - 0.5).abs() < 1e-15);
        assert_eq!(out[2] + out[3], 0.0);
        let mut rng = ShotRng::seed_from_u64(3);
        let (mut probs, mut counts, mut est) = ([0.0; 4], [0u64; 4], [0.0; 2]);
        sample_expval_parity(
            &state,
            &[0b10, 0b11],
            500,
            &mut rng,
            &mut probs,
            &mut counts,
            &mut est,
        );
        assert_eq!(est[1], 1.0);
        assert!(est[0].abs() < 0.25);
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
