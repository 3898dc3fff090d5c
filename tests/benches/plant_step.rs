//! The cost of the calls a controller makes on a plant FMU, through the C
//! symbols of the release library: one `fmi2DoStep` (Euler and RK4), a
//! state save + restore, and reading the states.

use std::hint::black_box;
use std::ptr::null_mut;

use criterion::{Criterion, criterion_group, criterion_main};
use fmu::abi::{fmi2FMUstate, fmi2Status::fmi2OK};
use qimpc_integration::raw::{Fmi2, Log};

fn bench(c: &mut Criterion) {
    for (id, states, h) in [
        ("room", &["T1", "T2", "T3"][..], 0.1),
        (
            "double_pendulum",
            &["theta1", "omega1", "theta2", "omega2"][..],
            0.05,
        ),
    ] {
        let f = Fmi2::plant(id);
        for method in [0, 1] {
            let log = Log::new();
            let inst = f.instantiate("bench", &log);
            let vr = f.vr("method");
            // SAFETY: a live instance, one value.
            unsafe { assert_eq!((f.set_integer)(inst, &vr, 1, &method), fmi2OK) };
            f.init(inst);
            let mut s: fmi2FMUstate = null_mut();
            // SAFETY: valid out-pointer.
            unsafe { assert_eq!((f.get_fmu_state)(inst, &mut s), fmi2OK) };
            let name = if method == 0 { "euler" } else { "rk4" };
            c.bench_function(&format!("{id}/do_step_{name}"), |b| {
                b.iter(|| {
                    // SAFETY: `s` belongs to `inst`; restoring keeps t = 0.
                    unsafe { (f.set_fmu_state)(inst, s) };
                    black_box(f.step(inst, 0.0, h))
                })
            });
            if method == 0 {
                c.bench_function(&format!("{id}/get_and_set_fmu_state"), |b| {
                    b.iter(|| {
                        // SAFETY: `s` belongs to `inst`.
                        unsafe {
                            (f.get_fmu_state)(inst, &mut s);
                            black_box((f.set_fmu_state)(inst, s))
                        }
                    })
                });
                c.bench_function(&format!("{id}/get_real_states"), |b| {
                    b.iter(|| black_box(f.get(inst, states)))
                });
            }
            f.free(inst);
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
