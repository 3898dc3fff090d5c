//! The simulator at the size where its kernels split across threads: the
//! same readouts and gradients, bit for bit, on 1 and 2 threads; the same
//! as the one-pass-per-gate reference kernels; and the low-memory sweep
//! agreeing with the default one.

use qimpc_sim::circuit::{Circuit, CircuitSpec, Encoding, Entangler};
use qimpc_sim::kernels;
use qimpc_sim::threads::{self, PAR_MIN_QUBITS};

fn case(entangler: Entangler, layers: usize) -> (Circuit, Vec<f64>, Vec<f64>) {
    let spec = CircuitSpec {
        n_qubits: PAR_MIN_QUBITS,
        layers,
        encoding: Encoding::Rxyz,
        entangler,
        reupload: true,
        n_inputs: 3,
        readout_qubits: vec![0, 7, PAR_MIN_QUBITS - 1],
    };
    let c = Circuit::new(&spec).unwrap();
    let p = (0..c.n_params()).map(|j| 0.37 * j as f64 - 1.1).collect();
    (c, vec![0.3, -0.2, 0.7], p)
}

/// Readouts, d/dparams and d/dx of the VJP with cotangent (1, -2, 0.5).
fn vjp(c: &Circuit, x: &[f64], p: &[f64], low_memory: bool) -> Vec<f64> {
    let mut ws = c.workspace().unwrap();
    if low_memory {
        ws.force_low_memory();
    }
    let (mut z, mut dp, mut dx) = (vec![0.0; 3], vec![0.0; c.n_params()], vec![0.0; 3]);
    c.vjp(&mut ws, x, p, &[1.0, -2.0, 0.5], &mut z, &mut dp, &mut dx)
        .unwrap();
    [z, dp, dx].concat()
}

#[test]
fn one_and_two_threads_agree_bit_for_bit() {
    let (c, x, p) = case(Entangler::Ring, 3);
    threads::set_threads(1);
    let one = vjp(&c, &x, &p, false);
    let state_one = c.state(&x, &p).unwrap();
    threads::set_threads(2);
    let two = vjp(&c, &x, &p, false);
    let state_two = c.state(&x, &p).unwrap();
    assert_eq!(one, two);
    assert!(state_one == state_two, "states differ");
    // the low-memory sweep (undo instead of kept states) agrees
    let low = vjp(&c, &x, &p, true);
    let d = one
        .iter()
        .zip(&low)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(d < 1e-12, "low-memory sweep differs by {d}");
}

#[test]
fn the_state_equals_one_pass_per_gate() {
    let (c, x, p) = case(Entangler::Ring, 2);
    threads::set_threads(2);
    let fast = c.state(&x, &p).unwrap();
    // the same circuit gate by gate with the reference kernels
    let n = PAR_MIN_QUBITS;
    let mut psi = qimpc_sim::alloc_state(n).unwrap();
    let pi = std::f64::consts::PI;
    for l in 0..2 {
        for q in 0..n {
            if let Some(&xq) = x.get(q) {
                kernels::apply_ry(&mut psi, n, q, pi * xq);
                kernels::apply_rx(&mut psi, n, q, pi * (xq + 0.5));
                kernels::apply_rz(&mut psi, n, q, pi * xq / 2.0);
            }
            let j = 3 * (l * n + q);
            kernels::apply_rot(&mut psi, n, q, p[j], p[j + 1], p[j + 2]);
        }
        for q in 0..n - 1 {
            kernels::apply_cnot(&mut psi, n, q, q + 1);
        }
        kernels::apply_cnot(&mut psi, n, n - 1, 0);
    }
    let err = fast
        .iter()
        .zip(&psi)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(err < 1e-12, "state differs by {err}");
}
