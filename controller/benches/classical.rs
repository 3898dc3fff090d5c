//! One classical NMPC control step per plant (N = 20, the Euler plants of
//! `qimpc::classical::experiments`). The CasADi + IPOPT reference takes
//! 1.5-4 ms per step on this machine.
//!
//! Each plant is first driven 10 steps in closed loop so that the step
//! measured is a warm-started one from a state in the middle of the run, as
//! in every step of a run but the first; `cold` measures the first step
//! (no warm start) too. When the plant FMUs have been built into
//! `models/` (`cargo xtask fmus`), `<id>/fmu-warm` measures the same warm
//! step with the FMU as the prediction model (save/restore, `set_state`
//! through the `<state>_start` parameters).

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use qimpc::classical::{Nmpc, NmpcSettings, experiments::Experiment};
use qimpc::fmu_model::{FmuModel, FmuModelOptions};
use qimpc::model::Model;

fn control_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("classical_step");
    for e in Experiment::all() {
        let settings = NmpcSettings {
            horizon: 20,
            ..NmpcSettings::default()
        };
        let fresh = Nmpc::new(settings, e.cost.clone(), &e.u_min, &e.u_max).unwrap();
        let (mut plant, mut model) = (e.model(), e.model());
        group.bench_function(format!("{}/cold", e.id), |b| {
            b.iter_batched(
                || fresh.clone(),
                |mut nmpc| {
                    nmpc.control(&mut model, &e.x0, &vec![0.0; e.u_min.len()])
                        .unwrap()
                },
                BatchSize::SmallInput,
            )
        });
        // Warm: 10 closed-loop steps first.
        let mut nmpc = fresh.clone();
        let mut x = plant.state().unwrap();
        let mut u = vec![0.0; e.u_min.len()];
        for _ in 0..10 {
            u = nmpc.control(&mut model, &x, &u).unwrap().u;
            x = plant.step(&u).unwrap();
        }
        group.bench_function(format!("{}/warm", e.id), |b| {
            b.iter_batched(
                || nmpc.clone(),
                |mut nmpc| nmpc.control(&mut model, &x, &u).unwrap(),
                BatchSize::SmallInput,
            )
        });
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../models")
            .join(format!("{}.fmu", e.id));
        if !path.is_file() {
            eprintln!(
                "note: {} not built, no FMU benchmark (cargo xtask fmus)",
                path.display()
            );
            continue;
        }
        let fmu = fmu::host::Fmu::open(&path).unwrap();
        let mut fmu_model =
            FmuModel::new(&fmu, e.states, e.controls, FmuModelOptions::default()).unwrap();
        group.bench_function(format!("{}/fmu-warm", e.id), |b| {
            b.iter_batched(
                || nmpc.clone(),
                |mut nmpc| nmpc.control(&mut fmu_model, &x, &u).unwrap(),
                BatchSize::SmallInput,
            )
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = control_step
}
criterion_main!(benches);
