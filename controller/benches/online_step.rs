//! Control-step speed on the room FMU (`models/room.fmu`, packaged first if
//! missing):
//!
//! - `online_step/room`: one `online` control step (policy, plant step,
//!   df/du of the model by finite differences, VJP, Adam step), measured
//!   over 200-step runs (target < 25 us per step);
//! - `receding_run/room`: a whole `receding` run with the settings of
//!   `models/room.toml`, one seed (target < 1 s).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use fmu::host::Fmu;
use qimpc::experiment::{Experiment, Mode};
use qimpc::fmu_model::{FmuModel, FmuModelOptions};
use qimpc::mpc::runner::{Plan, PlantInfo, run_seed};

#[path = "../../xtask/src/fmus.rs"]
#[allow(dead_code)]
mod fmus;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn room_fmu() -> Arc<Fmu> {
    let path = root().join("models/room.fmu");
    if !path.exists() {
        fmus::build(&root(), &root().join("models")).expect("packaging the FMUs");
    }
    Fmu::open(&path).unwrap()
}

fn plan(mode: Mode, steps: usize) -> Plan {
    let mut e = Experiment::load(&root().join("models/room.toml")).unwrap();
    e.mode = mode;
    e.steps = Some(steps);
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let info = PlantInfo {
        id: "room".into(),
        states: names(&["T1", "T2", "T3"]),
        controls: names(&["P1", "P2", "P3"]),
        bounds: vec![(Some(0.0), Some(10.0)); 3],
        x_nominal: vec![1.0; 3],
        u_nominal: vec![10.0; 3],
        u_start: vec![0.0; 3],
        steps: Some(200),
        step_size: Some(0.1),
        start_time: 0.0,
    };
    Plan::new(e, info).unwrap()
}

fn instance(fmu: &Arc<Fmu>, name: &str) -> FmuModel {
    let options = FmuModelOptions {
        instance_name: Some(name.into()),
        ..FmuModelOptions::default()
    };
    FmuModel::new(fmu, &["T1", "T2", "T3"], &["P1", "P2", "P3"], options).unwrap()
}

fn benches(c: &mut Criterion) {
    let fmu = room_fmu();
    let online = plan(Mode::Online, 200);
    let mut group = c.benchmark_group("online_step");
    group.throughput(Throughput::Elements(200));
    group.bench_function("room", |b| {
        b.iter(|| {
            let (mut plant, mut model) = (instance(&fmu, "plant"), instance(&fmu, "model"));
            let run = run_seed(&online, 0, &mut plant, &mut model, &mut |_| {});
            assert!(run.outcome.error.is_none());
            run
        })
    });
    group.finish();
    let receding = plan(Mode::Receding, 200);
    let mut group = c.benchmark_group("receding_run");
    group.sample_size(10);
    group.bench_function("room", |b| {
        b.iter(|| {
            let (mut plant, mut model) = (instance(&fmu, "plant"), instance(&fmu, "model"));
            run_seed(&receding, 0, &mut plant, &mut model, &mut |_| {})
        })
    });
    group.finish();
}

criterion_group!(online_step, benches);
criterion_main!(online_step);
