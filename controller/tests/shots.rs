//! Sampled readouts and parameter-shift through the circuit:
//!
//! - parameter-shift restarts each shifted circuit at the shifted angle's
//!   layer: the result is bit for bit that of running every shifted circuit
//!   from the start (the low-memory workspace does), and equals adjoint;
//! - with shots, the readouts of one multinomial draw per execution are
//!   seeded and unbiased, with the variance (1 - z^2) / M of M shots.

use qimpc::circuit::{Circuit, CircuitSpec, Encoding, Entangler, GradientMethod};
use qimpc::sim::sample::ShotRng;
use rand::SeedableRng;

fn circuit(layers: usize, reupload: bool) -> Circuit {
    Circuit::new(&CircuitSpec {
        n_qubits: 5,
        layers,
        encoding: Encoding::Rxyz,
        entangler: Entangler::Ring,
        reupload,
        n_inputs: 3,
        readout_qubits: vec![0, 2, 1],
    })
    .unwrap()
}

#[test]
fn parameter_shift_restarts_change_nothing() {
    for (layers, reupload) in [(1, false), (4, false), (3, true)] {
        let c = circuit(layers, reupload);
        let x = [0.3, -0.6, 0.2];
        let p: Vec<f64> = (0..c.n_params()).map(|j| 0.37 * j as f64 - 2.0).collect();
        let mut rng = ShotRng::seed_from_u64(0);
        let mut ws = c.workspace().unwrap();
        let mut from_start = c.workspace().unwrap();
        from_start.force_low_memory();
        let ps = c
            .jacobian(&mut ws, GradientMethod::ParameterShift, &x, &p, 0, &mut rng)
            .unwrap();
        let ps0 = c
            .jacobian(
                &mut from_start,
                GradientMethod::ParameterShift,
                &x,
                &p,
                0,
                &mut rng,
            )
            .unwrap();
        assert_eq!(ps, ps0, "L = {layers}");
        let adj = c
            .jacobian(&mut ws, GradientMethod::Adjoint, &x, &p, 0, &mut rng)
            .unwrap();
        for (a, b) in adj
            .d_params
            .iter()
            .flatten()
            .zip(ps.d_params.iter().flatten())
        {
            assert!((a - b).abs() < 1e-9, "L = {layers}: {a} vs {b}");
        }
        for (a, b) in adj.d_x.iter().flatten().zip(ps.d_x.iter().flatten()) {
            assert!((a - b).abs() < 1e-9, "L = {layers}: {a} vs {b}");
        }
        // a second gradient on the same workspace (the kept states are
        // refreshed, not stale)
        let p2: Vec<f64> = p.iter().map(|v| v * 0.5).collect();
        let again = c
            .jacobian(
                &mut ws,
                GradientMethod::ParameterShift,
                &x,
                &p2,
                0,
                &mut rng,
            )
            .unwrap();
        let fresh = c
            .jacobian(
                &mut from_start,
                GradientMethod::ParameterShift,
                &x,
                &p2,
                0,
                &mut rng,
            )
            .unwrap();
        assert_eq!(again, fresh);
    }
}

#[test]
fn sampled_readouts_are_seeded_unbiased_and_have_the_shot_variance() {
    let c = circuit(2, false);
    let x = [0.3, -0.6, 0.2];
    let p: Vec<f64> = (0..c.n_params()).map(|j| 0.21 * j as f64 - 1.0).collect();
    let mut ws = c.workspace().unwrap();
    let mut exact = [0.0; 3];
    c.expvals(&mut ws, &x, &p, &mut exact).unwrap();
    let (shots, reps) = (200u64, 5000usize);
    let sample = |seed| {
        let mut rng = ShotRng::seed_from_u64(seed);
        let mut ws = c.workspace().unwrap();
        (0..reps)
            .map(|_| {
                let mut z = [0.0; 3];
                c.expvals_sampled(&mut ws, &x, &p, shots, &mut rng, &mut z)
                    .unwrap();
                z
            })
            .collect::<Vec<_>>()
    };
    let a = sample(4);
    assert_eq!(a, sample(4));
    assert_ne!(a, sample(5));
    let r = reps as f64;
    for w in 0..3 {
        let mean = a.iter().map(|z| z[w]).sum::<f64>() / r;
        let var = a.iter().map(|z| (z[w] - mean).powi(2)).sum::<f64>() / (r - 1.0);
        let var_th = (1.0 - exact[w] * exact[w]) / shots as f64;
        assert!(var_th > 1e-4, "readout {w} is nearly deterministic");
        assert!(
            (mean - exact[w]).abs() < 5.0 * (var_th / r).sqrt(),
            "readout {w}"
        );
        // relative standard error of a sample variance: sqrt(2 / reps) = 2%
        assert!(
            (var / var_th - 1.0).abs() < 0.1,
            "readout {w}: {var} vs {var_th}"
        );
        assert!(a.iter().all(|z| z[w].abs() <= 1.0));
    }
}
