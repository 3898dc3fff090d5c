//! `fmi2DoStep` of the `policy` controller on room (target < 5 us): the
//! controller of the room's online circuit (6 qubits, 2 layers, rxyz,
//! ring, 3 readouts), driven through the FMI entry points' bodies as a
//! master drives it: set the three measured temperatures, `fmi2DoStep`
//! (which evaluates u = pi(x; theta)), get the three powers. Side by side,
//! the policy evaluation alone (`VqcPolicy::try_act`), the baseline the
//! FMI layer adds to.

mod common;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use fmu::abi::*;
use fmu::export::slave as e;
use qimpc::policy_file::{PlantRef, PolicyFile, Trained};
use qimpc::vqc::{VqcConfig, VqcPolicy};
use qimpc_controller::Controller;
use qimpc_controller::spec::{ControllerSpec, Kind, POLICY_FILE, SPEC_FILE};

fn room_policy() -> PolicyFile {
    let mut vqc = VqcConfig::new(6, vec![0, 1, 2], vec![0.0; 3], vec![10.0; 3]);
    vqc.offset = vec![22.0; 3];
    vqc.scale = vec![5.0; 3];
    let theta: Vec<f64> = (0..vqc.circuit_spec().n_params())
        .map(|j| 0.37 * (j as f64).sin())
        .collect();
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    PolicyFile::new(
        PlantRef {
            model_name: "room".into(),
            guid: "{bench}".into(),
        },
        &names(&["T1", "T2", "T3"]),
        &names(&["P1", "P2", "P3"]),
        &vqc,
        &theta,
        Trained {
            mode: "online".into(),
            seed: 0,
        },
    )
}

fn bench(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("qimpc-ctrl-bench-{}", std::process::id()));
    let res = dir.join("resources");
    std::fs::create_dir_all(&res).unwrap();
    let policy = room_policy();
    policy.save(&res.join(POLICY_FILE)).unwrap();
    let spec = ControllerSpec::new(Kind::Policy, "room_qimpc", 20.0, 0.1);
    std::fs::write(res.join(SPEC_FILE), spec.to_json()).unwrap();
    let comp = common::initialised(&res);
    let inputs = [0u32, 1, 2];
    let outputs = [3u32, 4, 5];
    let mut u = [0.0; 3];
    let h = 0.1;
    let mut t = 0.0;
    let mut k = 0u64;
    c.bench_function("policy_controller/room/set_x+fmi2DoStep+get_u", |b| {
        b.iter(|| {
            k += 1;
            let x = [
                18.0 + (k % 97) as f64 * 0.05,
                20.0,
                23.0 - (k % 89) as f64 * 0.03,
            ];
            // SAFETY: arrays of the lengths passed; a live instance.
            unsafe {
                e::set_real::<Controller>(comp, inputs.as_ptr(), 3, x.as_ptr());
                e::do_step::<Controller>(comp, t, h, FMI2_TRUE);
                e::get_real::<Controller>(comp, outputs.as_ptr(), 3, u.as_mut_ptr());
            }
            t += h;
            black_box(u)
        })
    });
    let mut cfg = policy.vqc.clone();
    cfg.shots = 0;
    let mut pi = VqcPolicy::new(cfg).unwrap();
    let mut k = 0u64;
    c.bench_function(
        "policy_controller/room/VqcPolicy::try_act (baseline)",
        |b| {
            b.iter(|| {
                k += 1;
                let x = [
                    18.0 + (k % 97) as f64 * 0.05,
                    20.0,
                    23.0 - (k % 89) as f64 * 0.03,
                ];
                black_box(pi.try_act(&x, &policy.parameters).unwrap())
            })
        },
    );
    // SAFETY: a live instance, freed once.
    unsafe { e::free_instance::<Controller>(comp) };
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
