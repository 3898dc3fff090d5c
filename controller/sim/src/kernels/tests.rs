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
