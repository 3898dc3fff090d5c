//! Simulator benchmarks: forward pass, adjoint VJP, full Jacobian and
//! parameter-shift gradient of the paper's circuit (rxyz encoding of 3
//! inputs, L layers of Rot, ring, readouts 0..2) at n in {2, 4, 6, 10, 14,
//! 18, 20} and L in {2, 6}; forward and VJP at n = 22 and 24 (L = 2); from
//! n = 18 on one thread (`t1`) and on two (`t2`); plus the single kernels
//! (the ring entangler in place against a plain copy of the state).
//!
//! Sized for a shared 2-core machine: short warm-up and measurement, 10
//! samples. The parameter-shift gradient (2 circuits per angle, ~3nL+9
//! angles) is skipped above n = 14, where one gradient takes seconds, and
//! the Jacobian above n = 20.
//!
//! `cargo bench -p qimpc-sim --bench sim` (filter: `-- n24/`).

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use qimpc_sim::circuit::{Circuit, CircuitSpec, Encoding, Entangler, GradientMethod};
use qimpc_sim::kernels::{self, EntanglerPerm};
use qimpc_sim::permute::apply_entangler_in_place;
use qimpc_sim::sample::ShotRng;
use qimpc_sim::threads::{self, PAR_MIN_QUBITS};
use qimpc_sim::{self as sim, Complex64};
use rand::SeedableRng;

const SIZES: [usize; 9] = [2, 4, 6, 10, 14, 18, 20, 22, 24];
const LAYERS: [usize; 2] = [2, 6];

fn case(n: usize, layers: usize) -> (Circuit, Vec<f64>, Vec<f64>) {
    let k = n.min(3);
    let spec = CircuitSpec {
        n_qubits: n,
        layers,
        encoding: Encoding::Rxyz,
        entangler: Entangler::Ring,
        reupload: false,
        n_inputs: k,
        readout_qubits: (0..k).collect(),
    };
    let c = Circuit::new(&spec).expect("bench circuit");
    let x = vec![0.3, -0.2, 0.7][..k].to_vec();
    let p = (0..c.n_params()).map(|j| 0.1 * (j + 1) as f64).collect();
    (c, x, p)
}

fn configure(
    c: &mut Criterion,
    n: usize,
) -> criterion::BenchmarkGroup<'_, criterion::measurement::WallTime> {
    let mut g = c.benchmark_group(format!("n{n}"));
    g.sample_size(10);
    g.warm_up_time(Duration::from_millis(if n >= 18 { 100 } else { 300 }));
    g.measurement_time(Duration::from_millis(if n >= 18 { 500 } else { 1000 }));
    g
}

fn circuits(c: &mut Criterion) {
    for n in SIZES {
        let mut g = configure(c, n);
        let threads: &[usize] = if n >= PAR_MIN_QUBITS { &[1, 2] } else { &[1] };
        let layers: &[usize] = if n > 20 { &[2] } else { &LAYERS };
        for (&layers, &t) in layers
            .iter()
            .flat_map(|l| threads.iter().map(move |t| (l, t)))
        {
            threads::set_threads(t);
            let tag = if n >= PAR_MIN_QUBITS {
                format!("L{layers}_t{t}")
            } else {
                format!("L{layers}")
            };
            let (circ, x, p) = case(n, layers);
            let mut ws = circ.workspace().unwrap();
            let m = circ.n_readouts();
            let (mut z, cot) = (vec![0.0; m], vec![1.0; m]);
            let (mut dp, mut dx) = (vec![0.0; circ.n_params()], vec![0.0; circ.n_inputs()]);
            let mut rng = ShotRng::seed_from_u64(0);
            g.bench_function(BenchmarkId::new("forward", &tag), |b| {
                b.iter(|| {
                    circ.expvals(&mut ws, black_box(&x), black_box(&p), &mut z)
                        .unwrap()
                })
            });
            g.bench_function(BenchmarkId::new("adjoint_vjp", &tag), |b| {
                b.iter(|| {
                    circ.vjp(
                        &mut ws,
                        black_box(&x),
                        black_box(&p),
                        &cot,
                        &mut z,
                        &mut dp,
                        &mut dx,
                    )
                    .unwrap()
                })
            });
            if n <= 20 {
                g.bench_function(BenchmarkId::new("adjoint_jacobian", &tag), |b| {
                    b.iter(|| {
                        circ.jacobian(&mut ws, GradientMethod::Adjoint, &x, &p, 0, &mut rng)
                            .unwrap()
                    })
                });
            }
            if n <= 14 {
                g.bench_function(BenchmarkId::new("parameter_shift_vjp", &tag), |b| {
                    b.iter(|| {
                        circ.vjp_with(
                            &mut ws,
                            GradientMethod::ParameterShift,
                            &x,
                            &p,
                            &cot,
                            0,
                            &mut rng,
                            &mut z,
                            &mut dp,
                            &mut dx,
                        )
                        .unwrap()
                    })
                });
            }
        }
        g.finish();
    }
}

fn kernel_benches(c: &mut Criterion) {
    for n in [10, 20, 24] {
        let mut g = configure(c, n);
        let mut psi = sim::alloc_state(n).unwrap();
        kernels::apply_h(&mut psi, n, 0);
        let mut tmp = vec![Complex64::new(0.0, 0.0); 1 << n];
        let m = kernels::mat_rot(0.1, 0.2, 0.3);
        for q in [0, n / 2, n - 1] {
            g.bench_function(BenchmarkId::new("kernel_rot", format!("q{q}")), |b| {
                b.iter(|| kernels::apply_mat2(&mut psi, n, q, black_box(&m)))
            });
        }
        g.bench_function("kernel_cnot_0_1", |b| {
            b.iter(|| kernels::apply_cnot(&mut psi, n, 0, 1))
        });
        g.bench_function("kernel_ring_permutation", |b| {
            b.iter(|| kernels::apply_entangler(&psi, &mut tmp, n, EntanglerPerm::Ring, false))
        });
        for t in [1, 2] {
            threads::set_threads(t);
            g.bench_function(format!("kernel_ring_in_place_t{t}"), |b| {
                b.iter(|| apply_entangler_in_place(&mut psi, n, EntanglerPerm::Ring, false))
            });
        }
        threads::set_threads(1);
        g.bench_function("kernel_copy", |b| {
            b.iter(|| tmp.copy_from_slice(black_box(&psi)))
        });
        g.finish();
    }
}

criterion_group!(benches, circuits, kernel_benches);
criterion_main!(benches);
