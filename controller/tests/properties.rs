//! Property tests of the simulator, the circuit gradients and the policy.

use proptest::prelude::*;
use qimpc::circuit::{Circuit, CircuitSpec, Encoding, Entangler, GradientMethod};
use qimpc::policy::Policy;
use qimpc::shots::{hoeffding_epsilon, hoeffding_shots};
use qimpc::sim::kernels::{self, EntanglerPerm};
use qimpc::sim::sample::ShotRng;
use qimpc::sim::{self, Complex64, SimError};
use qimpc::vqc::{ActionMap, VqcConfig, VqcError, VqcPolicy};
use rand::{Rng, SeedableRng};

fn encoding() -> impl Strategy<Value = Encoding> {
    prop_oneof![
        Just(Encoding::Rxyz),
        Just(Encoding::HadamardRy),
        Just(Encoding::Ry)
    ]
}

fn entangler() -> impl Strategy<Value = Entangler> {
    prop_oneof![
        Just(Entangler::Ring),
        Just(Entangler::Chain),
        Just(Entangler::None)
    ]
}

/// A random circuit with inputs and parameters.
fn circuit_case() -> impl Strategy<Value = (CircuitSpec, Vec<f64>, Vec<f64>)> {
    (
        1usize..=6,
        1usize..=3,
        encoding(),
        entangler(),
        any::<bool>(),
    )
        .prop_flat_map(|(n, layers, encoding, entangler, reupload)| {
            (0..=n, 1..=n).prop_flat_map(move |(n_inputs, m)| {
                let spec = CircuitSpec {
                    n_qubits: n,
                    layers,
                    encoding,
                    entangler,
                    reupload,
                    n_inputs,
                    readout_qubits: (0..m).rev().collect(),
                };
                let p = spec.n_params();
                (
                    Just(spec),
                    prop::collection::vec(-2.0f64..2.0, n_inputs),
                    prop::collection::vec(-4.0f64..4.0, p),
                )
            })
        })
}

fn max_abs_diff(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn norm_stays_one((spec, x, p) in circuit_case()) {
        let c = Circuit::new(&spec).unwrap();
        let psi = c.state(&x, &p).unwrap();
        prop_assert!((sim::norm_sqr(&psi) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn adjoint_parameter_shift_and_finite_differences_agree((spec, x, p) in circuit_case()) {
        let c = Circuit::new(&spec).unwrap();
        let mut ws = c.workspace().unwrap();
        let mut rng = ShotRng::seed_from_u64(1);
        let adj = c.jacobian(&mut ws, GradientMethod::Adjoint, &x, &p, 0, &mut rng).unwrap();
        let ps = c.jacobian(&mut ws, GradientMethod::ParameterShift, &x, &p, 0, &mut rng).unwrap();
        let fd = c.jacobian(&mut ws, GradientMethod::FiniteDifference, &x, &p, 0, &mut rng).unwrap();
        let mut low = c.workspace().unwrap();
        low.force_low_memory();
        let adj_low = c.jacobian(&mut low, GradientMethod::Adjoint, &x, &p, 0, &mut rng).unwrap();
        prop_assert!(max_abs_diff(&adj.d_params, &adj_low.d_params) < 1e-12);
        prop_assert!(max_abs_diff(&adj.d_x, &adj_low.d_x) < 1e-12);
        prop_assert!(max_abs_diff(&adj.d_params, &ps.d_params) < 1e-12);
        prop_assert!(max_abs_diff(&adj.d_x, &ps.d_x) < 1e-11);
        prop_assert!(max_abs_diff(&adj.d_params, &fd.d_params) < 1e-8);
        prop_assert!(max_abs_diff(&adj.d_x, &fd.d_x) < 1e-8);
        // a VJP is the cotangent-weighted sum of the rows
        let cot: Vec<f64> = (0..c.n_readouts()).map(|w| 1.0 + w as f64).collect();
        let mut z = vec![0.0; c.n_readouts()];
        let (mut dp, mut dx) = (vec![0.0; c.n_params()], vec![0.0; c.n_inputs()]);
        c.vjp(&mut ws, &x, &p, &cot, &mut z, &mut dp, &mut dx).unwrap();
        for (j, d) in dp.iter().enumerate() {
            let e: f64 = cot.iter().zip(&adj.d_params).map(|(w, r)| w * r[j]).sum();
            prop_assert!((d - e).abs() < 1e-12);
        }
        for (i, d) in dx.iter().enumerate() {
            let e: f64 = cot.iter().zip(&adj.d_x).map(|(w, r)| w * r[i]).sum();
            prop_assert!((d - e).abs() < 1e-12);
        }
    }

    #[test]
    fn a_layer_then_its_inverse_returns_the_state(
        n in 2usize..=7, seed in any::<u64>(), ring in any::<bool>(),
    ) {
        let mut rng = ShotRng::seed_from_u64(seed);
        let mut psi: Vec<Complex64> = (0..1 << n)
            .map(|_| Complex64::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5))
            .collect();
        let nr = sim::norm_sqr(&psi).sqrt();
        psi.iter_mut().for_each(|a| *a /= nr);
        let angles: Vec<[f64; 3]> = (0..n).map(|_| [rng.random(), rng.random(), rng.random()]).collect();
        let mut s = psi.clone();
        for (q, a) in angles.iter().enumerate() {
            kernels::apply_rot(&mut s, n, q, a[0] * 6.0, a[1] * 6.0, a[2] * 6.0);
        }
        let mut cnots: Vec<(usize, usize)> = (0..n - 1).map(|q| (q, q + 1)).collect();
        if ring && n > 2 {
            cnots.push((n - 1, 0));
        }
        for &(c, t) in &cnots {
            kernels::apply_cnot(&mut s, n, c, t);
        }
        kernels::apply_cz(&mut s, n, 0, n - 1);
        prop_assert!((sim::norm_sqr(&s) - 1.0).abs() < 1e-12);
        // inverse: CZ, the CNOTs backwards (as one permutation), Rot^-1
        kernels::apply_cz(&mut s, n, 0, n - 1);
        let perm = if ring && n > 2 { EntanglerPerm::Ring } else { EntanglerPerm::Chain };
        let mut back = vec![Complex64::new(0.0, 0.0); 1 << n];
        kernels::apply_entangler(&s, &mut back, n, perm, true);
        for (q, a) in angles.iter().enumerate() {
            kernels::apply_rot(&mut back, n, q, -a[2] * 6.0, -a[1] * 6.0, -a[0] * 6.0);
        }
        let err = back.iter().zip(&psi).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max);
        prop_assert!(err < 1e-13, "error {err}");
    }

    #[test]
    fn applied_control_is_inside_the_bounds(
        n in 1usize..=4,
        clip in any::<bool>(),
        seed in any::<u64>(),
        big in prop_oneof![Just(1.0), Just(1e3), Just(1e12)],
        lo in -3.0f64..0.5, width in 1e-6f64..5.0,
    ) {
        let mut rng = ShotRng::seed_from_u64(seed);
        let m = 1 + (seed as usize) % n;
        let mut cfg = VqcConfig::new(n, (0..n).collect(), vec![lo; m], vec![lo + width; m]);
        cfg.action_map = if clip { ActionMap::Clip } else { ActionMap::Scale };
        let mut pi = VqcPolicy::new(cfg).unwrap();
        for _ in 0..4 {
            let x: Vec<f64> = (0..n).map(|_| (rng.random::<f64>() - 0.5) * big).collect();
            let theta: Vec<f64> = (0..pi.n_params()).map(|_| (rng.random::<f64>() - 0.5) * big).collect();
            let u = pi.act(&x, &theta);
            let g = pi.vjp(&x, &theta, &vec![1.0; m]);
            for uc in u.iter().chain(&g.u) {
                prop_assert!(*uc >= lo && *uc <= lo + width, "u = {uc} outside [{lo}, {}]", lo + width);
            }
        }
    }
}

fn vqc(n: usize, map: ActionMap, u: (f64, f64), m: usize) -> VqcConfig {
    let mut cfg = VqcConfig::new(n, vec![2, 0, 3], vec![u.0; m], vec![u.1; m]);
    cfg.offset = vec![0.5, -1.0, 2.0];
    cfg.scale = vec![2.0, 0.5, -3.0];
    cfg.action_map = map;
    cfg
}

#[test]
fn policy_vjp_matches_finite_differences_of_act() {
    let x = [0.3, -0.2, 1.1, 0.7, 9.0];
    for map in [ActionMap::Scale, ActionMap::Clip] {
        let mut pi = VqcPolicy::new(vqc(4, map, (-2.0, 3.0), 2)).unwrap();
        let theta: Vec<f64> = (0..pi.n_params()).map(|j| 0.37 * j as f64 - 2.0).collect();
        let w = [0.7, -1.3];
        let g = pi.vjp(&x, &theta, &w);
        assert_eq!(g.dx.len(), x.len());
        assert_eq!(
            (g.dx[1], g.dx[4]),
            (0.0, 0.0),
            "unencoded states have zero derivative"
        );
        let f = |pi: &mut VqcPolicy, x: &[f64], th: &[f64]| -> f64 {
            pi.act(x, th).iter().zip(&w).map(|(u, w)| u * w).sum()
        };
        let h = 1e-6;
        for s in [0, 2, 3] {
            let (mut xp, mut xm) = (x, x);
            xp[s] += h;
            xm[s] -= h;
            let fd = (f(&mut pi, &xp, &theta) - f(&mut pi, &xm, &theta)) / (2.0 * h);
            assert!(
                (fd - g.dx[s]).abs() < 1e-7,
                "{map:?} dx[{s}]: {fd} vs {}",
                g.dx[s]
            );
        }
        for j in [0, 5, 13, 23] {
            let (mut tp, mut tm) = (theta.clone(), theta.clone());
            tp[j] += h;
            tm[j] -= h;
            let fd = (f(&mut pi, &x, &tp) - f(&mut pi, &x, &tm)) / (2.0 * h);
            assert!((fd - g.dtheta[j]).abs() < 1e-7, "{map:?} dtheta[{j}]");
        }
        let jac = pi.try_jacobian(&x, &theta).unwrap();
        for (s, d) in g.dx.iter().enumerate() {
            let e = w[0] * jac.du_dx[0][s] + w[1] * jac.du_dx[1][s];
            assert!((d - e).abs() < 1e-12);
        }
    }
}

#[test]
fn clip_has_zero_derivative_where_it_is_active() {
    // bounds so narrow that every readout is clipped
    let mut pi = VqcPolicy::new(vqc(4, ActionMap::Clip, (0.99, 0.999), 2)).unwrap();
    let theta = vec![0.4; pi.n_params()];
    let x = [0.3, -0.2, 1.1, 0.7];
    let z = pi.readouts(&x, &theta).unwrap();
    assert!(z.iter().all(|&z| z < 0.99));
    let g = pi.vjp(&x, &theta, &[1.0, 1.0]);
    assert_eq!(g.u, vec![0.99, 0.99]);
    assert!(g.dtheta.iter().chain(&g.dx).all(|&d| d == 0.0));
}

#[test]
fn shots_use_parameter_shift_and_count_executions() {
    let mut cfg = vqc(4, ActionMap::Scale, (-1.0, 1.0), 2);
    cfg.shots = 20_000;
    cfg.seed = 5;
    let mut pi = VqcPolicy::new(cfg.clone()).unwrap();
    let mut exact = VqcPolicy::new(vqc(4, ActionMap::Scale, (-1.0, 1.0), 2)).unwrap();
    let theta: Vec<f64> = (0..pi.n_params()).map(|j| 0.1 * (j + 1) as f64).collect();
    let x = [0.3, -0.2, 1.1, 0.7];
    let g = pi.vjp(&x, &theta, &[1.0, 0.5]);
    let e = exact.vjp(&x, &theta, &[1.0, 0.5]);
    let angles = pi.circuit().n_angles() as u64;
    assert_eq!(pi.executions(), 1 + 2 * angles);
    assert_eq!(exact.executions(), 1);
    // 20000 shots: each sampled difference has std below 0.01
    for (a, b) in g.dtheta.iter().zip(&e.dtheta) {
        assert!((a - b).abs() < 0.05, "{a} vs {b}");
    }
    assert!(g.dtheta != e.dtheta, "sampled gradients are not exact");
    // same seed, same bits
    let mut again = VqcPolicy::new(cfg).unwrap();
    assert_eq!(again.vjp(&x, &theta, &[1.0, 0.5]), g);
}

#[test]
fn sampled_estimates_converge_at_the_hoeffding_rate() {
    let spec = CircuitSpec {
        n_qubits: 4,
        layers: 2,
        encoding: Encoding::Rxyz,
        entangler: Entangler::Ring,
        reupload: false,
        n_inputs: 3,
        readout_qubits: vec![0, 1, 2],
    };
    let c = Circuit::new(&spec).unwrap();
    let mut ws = c.workspace().unwrap();
    let x = [0.3, -0.2, 0.7];
    let p: Vec<f64> = (0..c.n_params()).map(|j| 0.1 * (j + 1) as f64).collect();
    let mut exact = [0.0; 3];
    c.expvals(&mut ws, &x, &p, &mut exact).unwrap();
    let mut rng = ShotRng::seed_from_u64(2024);
    let (eps, delta) = (0.05, 0.05);
    let shots = hoeffding_shots(eps, delta).unwrap();
    assert_eq!(shots, 2952);
    let reps = 300;
    let mut est = [0.0; 3];
    let (mut fails, mut sq) = (0usize, [0.0f64; 3]);
    for _ in 0..reps {
        c.expvals_sampled(&mut ws, &x, &p, shots, &mut rng, &mut est)
            .unwrap();
        for w in 0..3 {
            let e = est[w] - exact[w];
            fails += usize::from(e.abs() > eps);
            sq[w] += e * e;
        }
    }
    // Hoeffding: P(|err| > eps) <= delta per estimate.
    assert!(
        (fails as f64) <= delta * (3 * reps) as f64,
        "{fails} failures"
    );
    // The estimator is unbiased with variance (1 - z^2)/M: the mean squared
    // error over 300 repetitions is within 25% of it (a biased estimator,
    // or one using fewer effective shots, breaks this).
    for w in 0..3 {
        let mse = sq[w] / reps as f64;
        let theory = (1.0 - exact[w] * exact[w]) / shots as f64;
        assert!(
            (mse / theory - 1.0).abs() < 0.25,
            "readout {w}: mse {mse} vs {theory}"
        );
    }
    // and 16x the shots gives a quarter of the error bound
    assert!((hoeffding_epsilon(16 * shots, delta) - eps / 4.0).abs() < 1e-3);
}

#[test]
fn too_many_qubits_is_an_error_not_an_abort() {
    match sim::alloc_state(39) {
        Err(SimError::TooManyQubits { n_qubits: 39, .. }) => {}
        other => panic!("expected TooManyQubits, got {:?}", other.map(|v| v.len())),
    }
    let mut cfg = VqcConfig::new(38, vec![0], vec![-1.0], vec![1.0]);
    assert!(matches!(
        VqcPolicy::new(cfg.clone()),
        Err(VqcError::Circuit(qimpc::circuit::CircuitError::Sim(
            SimError::TooManyQubits { .. }
        )))
    ));
    cfg.n_qubits = 41;
    let e = VqcPolicy::new(cfg).unwrap_err().to_string();
    assert!(e.contains("n_qubits"), "{e}");
}

#[test]
fn config_errors_name_the_field() {
    let ok = vqc(4, ActionMap::Scale, (-1.0, 1.0), 2);
    let field = |f: &dyn Fn(&mut VqcConfig)| {
        let mut c = ok.clone();
        f(&mut c);
        match VqcPolicy::new(c) {
            Err(VqcError::Config { field, .. }) => field,
            other => panic!("expected a config error, got {:?}", other.err()),
        }
    };
    assert_eq!(
        field(&|c| c.encoded_states = vec![0, 1, 2, 3, 4]),
        "encoded_states"
    );
    assert_eq!(
        field(&|c| c.encoded_states = vec![0, 0, 1]),
        "encoded_states"
    );
    assert_eq!(field(&|c| c.offset = vec![0.0]), "offset");
    assert_eq!(field(&|c| c.scale[1] = 0.0), "scale");
    assert_eq!(field(&|c| c.u_max = vec![1.0]), "u_max");
    assert_eq!(field(&|c| c.u_max[0] = -1.0), "u_max");
    assert_eq!(field(&|c| c.u_min = vec![0.0; 5]), "u_min");
    assert_eq!(field(&|c| c.layers = 0), "layers");
    assert_eq!(field(&|c| c.n_qubits = 0), "n_qubits");
    assert_eq!(
        field(&|c| {
            c.shots = 10;
            c.gradient = Some(GradientMethod::Adjoint)
        }),
        "gradient"
    );
    let mut pi = VqcPolicy::new(ok).unwrap();
    assert!(matches!(
        pi.try_act(&[0.0; 3], &[0.0; 24]),
        Err(VqcError::StateTooShort { len: 3, index: 3 })
    ));
    assert!(pi.try_act(&[0.0; 4], &[0.0; 23]).is_err());
    assert!(pi.try_act(&[f64::NAN; 4], &[0.0; 24]).is_err());
    let toml_cfg: VqcConfig = serde_json::from_str(
        r#"{"n_qubits": 2, "encoded_states": [0, 1], "u_min": [-2], "u_max": [2],
            "encoding": "hadamard-ry", "action_map": "clip", "gradient": "parameter-shift"}"#,
    )
    .unwrap();
    assert_eq!(toml_cfg.layers, 2);
    assert!(
        serde_json::from_str::<VqcConfig>(
            r#"{"n_qubits": 2, "encoded_states": [], "u_min": [], "u_max": [], "bogus": 1}"#
        )
        .is_err()
    );
}
