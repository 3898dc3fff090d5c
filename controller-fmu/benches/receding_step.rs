//! One control step of the `receding` controller FMU against one control
//! step of the receding loop itself (`qimpc::mpc::receding`), on room with
//! the same settings (room.toml's receding loop: horizon 10, 10 iterations;
//! no warm-up, so that every step costs the same), both single-threaded.
//!
//! - `receding_loop`: [`receding`] over a plant FMU and a prediction model
//!   FMU, per control step;
//! - `receding_controller`: the controller FMU driven through its FMI entry
//!   points as a master drives it (set the measured x, read u, which runs
//!   the optimisation, `fmi2DoStep`, which commits it), the plant FMU
//!   stepped with u.
//!
//! Target: the controller within 1.2x of the loop. Needs `room.fmu`:
//! `target/fmus/models/room.fmu` (built by the integration tests or `cargo
//! xtask fmus`), or the path in `QIMPC_ROOM_FMU`.

mod common;

use std::hint::black_box;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use fmu::abi::*;
use fmu::export::slave as e;
use fmu::host::Fmu;
use qimpc::experiment::{Experiment, Mode};
use qimpc::fmu_model::{FmuModel, FmuModelOptions};
use qimpc::model::Model;
use qimpc::mpc::receding;
use qimpc::mpc::runner::Plan;
use qimpc::policy_file::{PlantRef, PolicyFile, Trained};
use qimpc::problem::ScenarioModel;
use qimpc::run::interrupt::Interruptible;
use qimpc::run::{Settings, plant, resolved_config};
use qimpc::sim::threads::single_threaded;
use qimpc::vqc::VqcConfig;
use qimpc_controller::Controller;
use qimpc_controller::spec::{
    ControllerSpec, EXPERIMENT_FILE, Kind, MODEL_FILE, POLICY_FILE, SPEC_FILE,
};

fn room_fmu() -> PathBuf {
    if let Some(p) = std::env::var_os("QIMPC_ROOM_FMU") {
        return PathBuf::from(p);
    }
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/fmus/models/room.fmu");
    assert!(
        p.is_file(),
        "{} not found: build the plant FMUs (cargo xtask fmus, or the integration tests) \
         or set QIMPC_ROOM_FMU",
        p.display()
    );
    p
}

fn room_policy(guid: &str) -> PolicyFile {
    let mut vqc = VqcConfig::new(6, vec![0, 1, 2], vec![0.0; 3], vec![10.0; 3]);
    vqc.layers = 4;
    vqc.offset = vec![22.0; 3];
    vqc.scale = vec![5.0; 3];
    let theta: Vec<f64> = (0..vqc.circuit_spec().n_params())
        .map(|j| 0.1 * (j as f64).sin())
        .collect();
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    PolicyFile::new(
        PlantRef {
            model_name: "room".into(),
            guid: guid.into(),
        },
        &names(&["T1", "T2", "T3"]),
        &names(&["P1", "P2", "P3"]),
        &vqc,
        &theta,
        Trained {
            mode: "receding".into(),
            seed: 0,
        },
    )
}

fn bench(c: &mut Criterion) {
    let room = room_fmu();
    let fmu = Fmu::open(&room).unwrap();
    let dir = std::env::temp_dir().join(format!("qimpc-receding-bench-{}", std::process::id()));
    let res = dir.join("resources");
    std::fs::create_dir_all(&res).unwrap();
    let policy = room_policy(&fmu.description().guid);
    policy.save(&res.join(POLICY_FILE)).unwrap();
    // The experiment as `export-controller --kind receding` resolves it.
    let cfg = dir.join("room.toml");
    let models = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/room.toml");
    let text = std::fs::read_to_string(models).unwrap();
    let head = &text[..text.find("[receding]").unwrap()];
    std::fs::write(
        &cfg,
        format!("{head}[receding]\nhorizon = 10\niterations = 10\nwarmup_iterations = 0\n"),
    )
    .unwrap();
    let toml = resolved_config(&Settings {
        fmu: Some(room.clone()),
        config: Some(cfg),
        mode: Some(Mode::Receding),
        init_policy: Some(res.join(POLICY_FILE)),
        shots: Some(0),
        seeds: Some(1),
        ..Settings::default()
    })
    .unwrap();
    std::fs::write(res.join(EXPERIMENT_FILE), &toml).unwrap();
    std::fs::copy(&room, res.join(MODEL_FILE)).unwrap();
    let spec = ControllerSpec::new(Kind::Receding, "room_mpc", 1e6, 0.1);
    std::fs::write(res.join(SPEC_FILE), spec.to_json()).unwrap();

    // The loop, from the same experiment through the same code.
    let experiment = Experiment::parse(&toml, "bench").unwrap();
    let info = plant::plant_info(fmu.description(), &experiment).unwrap();
    let mut plan = Plan::new(experiment, info).unwrap();
    plan.start_from(policy.clone());
    let s: Vec<&str> = plan.info.states.iter().map(String::as_str).collect();
    let u: Vec<&str> = plan.info.controls.iter().map(String::as_str).collect();
    let options = |name: &str| FmuModelOptions {
        step_size: Some(plan.problem.dt),
        start_time: Some(0.0),
        instance_name: Some(name.into()),
        ..FmuModelOptions::default()
    };
    let new_model = |name: &str| FmuModel::new(&fmu, &s, &u, options(name)).unwrap();
    let settings = plan.experiment.receding.clone();
    let mut group = c.benchmark_group("receding_step/room");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(8));
    group.bench_function("receding_loop (baseline)", |b| {
        b.iter_custom(|steps| {
            let mut plant = new_model("plant");
            let mut model = ScenarioModel::prediction(
                Interruptible::new(new_model("model"), Arc::new(AtomicBool::new(false))),
                &plan.problem.scenario,
            )
            .unwrap();
            let mut problem = plan.problem.clone();
            problem.steps = steps as usize;
            let theta = plan.initial_params(0);
            let mut opt = plan
                .experiment
                .mode_optimizer()
                .build(theta.len() * settings.parameter_sets());
            let mut pi = plan.policy(0).unwrap();
            let start = Instant::now();
            let out = single_threaded(|| {
                receding(
                    &mut plant,
                    &mut model,
                    &mut pi,
                    theta,
                    opt.as_mut(),
                    &problem,
                    &settings,
                    &mut |_| {},
                )
            });
            let t = start.elapsed();
            assert!(out.error.is_none(), "{:?}", out.error);
            black_box(out.theta);
            t
        })
    });

    let (inputs, outputs) = ([0u32, 1, 2], [3u32, 4, 5]);
    let h = plan.problem.dt;
    group.bench_function("receding_controller (set x, get u, fmi2DoStep)", |b| {
        b.iter_custom(|steps| {
            let mut plant = new_model("plant");
            let comp = common::initialised(&res);
            let mut u = [0.0; 3];
            let mut t = 0.0;
            let start = Instant::now();
            for _ in 0..steps {
                let x = plant.state().unwrap();
                // SAFETY: arrays of the lengths passed; a live instance.
                unsafe {
                    e::set_real::<Controller>(comp, inputs.as_ptr(), 3, x.as_ptr());
                    e::get_real::<Controller>(comp, outputs.as_ptr(), 3, u.as_mut_ptr());
                    assert_eq!(
                        e::do_step::<Controller>(comp, t, h, FMI2_TRUE),
                        fmi2Status::fmi2OK
                    );
                }
                plant.step(&u).unwrap();
                t += h;
            }
            let elapsed = start.elapsed();
            black_box(u);
            // SAFETY: a live instance, freed once.
            unsafe { e::free_instance::<Controller>(comp) };
            elapsed
        })
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
