//! Tuning aid: runs an experiment TOML on the closed-form Euler plant of
//! `qimpc::classical::experiments` (no FMU) and prints J_cl per seed.
//!
//! `cargo run --release --example tune -- models/room.toml [key=value ...]`
//! with keys mode, horizon, iterations, lr, seeds, steps, layers, init_low,
//! init_high, wf, reset.

use qimpc::classical::experiments;
use qimpc::experiment::{Experiment, Init, Mode};
use qimpc::mpc::runner::{Plan, PlantInfo, run_seeds};
use qimpc::report::summarize;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut e = Experiment::load(std::path::Path::new(&args[0])).unwrap();
    for kv in &args[1..] {
        let (k, v) = kv.split_once('=').unwrap();
        match k {
            "mode" => {
                e.mode = if v == "online" {
                    Mode::Online
                } else if v == "classical" {
                    Mode::Classical
                } else {
                    Mode::Receding
                }
            }
            "horizon" => e.receding.horizon = v.parse().unwrap(),
            "iterations" => e.receding.iterations = v.parse().unwrap(),
            "lr" => e.optimizer.set_lr(v.parse().unwrap()),
            "seeds" => e.seeds = v.parse().unwrap(),
            "steps" => e.steps = Some(v.parse().unwrap()),
            "layers" => e.policy.layers = v.parse().unwrap(),
            "wf" => e.receding.terminal_weight = v.parse().unwrap(),
            "scale" => {
                let v: f64 = v.parse().unwrap();
                e.policy.scale.iter_mut().for_each(|s| *s *= v);
            }
            "reupload" => e.policy.reupload = v == "true",
            "qubits" => e.policy.qubits = v.parse().unwrap(),
            "warmup" => e.receding.warmup_iterations = v.parse().unwrap(),
            "reset" => e.receding.reset_optimizer = v == "true",
            "init" => {
                let w: f64 = v.parse().unwrap();
                e.policy.init = Init::Uniform { low: -w, high: w };
            }
            "ramp" => {
                e.policy.init = Init::Ramp {
                    step: v.parse().unwrap(),
                }
            }
            "map" => {
                e.policy.map = if v == "clip" {
                    qimpc::experiment::ActionMap::Clip
                } else {
                    qimpc::experiment::ActionMap::Scale
                }
            }
            other => panic!("unknown key {other}"),
        }
    }
    let ex = experiments::Experiment::get(&e.id).unwrap();
    let info = PlantInfo {
        id: ex.id.into(),
        states: ex.states.iter().map(|s| s.to_string()).collect(),
        controls: ex.controls.iter().map(|s| s.to_string()).collect(),
        bounds: ex
            .u_min
            .iter()
            .zip(&ex.u_max)
            .map(|(a, b)| (Some(*a), Some(*b)))
            .collect(),
        x_nominal: vec![1.0; ex.states.len()],
        u_nominal: ex
            .u_min
            .iter()
            .zip(&ex.u_max)
            .map(|(a, b): (&f64, &f64)| a.abs().max(b.abs()))
            .collect(),
        u_start: vec![0.0; ex.controls.len()],
        steps: Some(ex.steps),
        step_size: Some(ex.dt),
        start_time: 0.0,
    };
    let seeds = e.seeds;
    let plan = Plan::new(e, info).unwrap();
    let t = std::time::Instant::now();
    let runs = run_seeds(&plan, seeds, |_| Ok((ex.model(), ex.model())), &|| {});
    let s = summarize(&plan.meta(), &runs);
    print!("{}", qimpc::report::table(&s));
    if std::env::var("DUMP").is_ok() {
        for r in runs[0].outcome.records.iter().take(25) {
            println!(
                "{:3} j={:8.4} x={:?} u={:?}",
                r.step,
                r.stage_cost,
                r.x.iter()
                    .map(|v| (v * 1000.0).round() / 1000.0)
                    .collect::<Vec<_>>(),
                r.u.iter()
                    .map(|v| (v * 1000.0).round() / 1000.0)
                    .collect::<Vec<_>>()
            );
        }
    }
    println!("wall {:.2}s", t.elapsed().as_secs_f64());
}
