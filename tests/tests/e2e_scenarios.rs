//! Issue 12 end to end: a reference step is followed, a disturbance from a
//! file reaches the plant FMU and the prediction model, a state constraint
//! holds where it is feasible and its violation is counted where it is not,
//! the room's plant/model mismatch leaves no offset with estimation on, the
//! shipped scenarios resolve, and `report --scenarios` writes its table.

mod e2e_support;

use std::path::Path;
use std::sync::Arc;

use e2e_support::*;
use qimpc::fmu_model::{FmuModel, FmuModelOptions};
use qimpc::model::Model;
use qimpc::problem::{Disturbances, Forecast, Scenario, ScenarioModel, TimeTable};
use qimpc_integration::workspace_root;

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

fn last(v: &[Option<f64>]) -> f64 {
    v.iter().rev().flatten().next().copied().unwrap()
}

#[test]
fn a_reference_step_is_followed_and_reported() {
    let dir = tempdir();
    let reference = write(
        dir.path(),
        "ref.csv",
        "\"time\",\"x1\"\n0,0.5\n10,0.5\n10,-0.5\n",
    );
    let out = dir.path().join("out");
    run_ok(&[
        "--fmu",
        s(&plant("tracking")),
        "--mode",
        "classical",
        "--param",
        "alpha=0.5",
        "--horizon",
        "5",
        "--steps",
        "20",
        "--reference",
        &reference,
        "--out",
        s(&out),
    ]);
    let t = Trajectory::read(&out);
    let (x1, r1) = (t.values("x1"), t.values("x1_ref"));
    assert_eq!(r1[9], Some(0.5));
    assert_eq!(r1[10], Some(-0.5), "the step at t = 10");
    assert!((x1[4].unwrap() - 0.5).abs() < 0.05, "{x1:?}");
    assert!((x1[20].unwrap() + 0.5).abs() < 0.05, "{x1:?}");
    // The preview: the horizon (5 steps) sees the step coming, and x1
    // turns before t = 10.
    assert!(x1[10].unwrap() < 0.4, "{x1:?}");
    // The final error is against the reference (x2, x3 keep tracking.toml's).
    let sum = read_summary(&out);
    let e = sum["per_seed"][0]["final_error"].as_f64().unwrap();
    assert!(e < 0.1, "{e}");
}

/// The room's three temperatures, open loop (P = 0), under a T_out table.
fn room_pair(forecast: Forecast, table: &TimeTable) -> (Vec<f64>, Vec<f64>) {
    let fmu = fmu::host::Fmu::open(plant("room")).unwrap();
    let scenario = Scenario {
        dt: 0.1,
        disturbances: Some(Disturbances {
            table: Arc::new(table.clone()),
            forecast,
        }),
        ..Scenario::default()
    };
    let make = |name: &str| {
        let options = FmuModelOptions {
            instance_name: Some(name.into()),
            ..FmuModelOptions::default()
        };
        FmuModel::new(&fmu, &["T1", "T2", "T3"], &["P1", "P2", "P3"], options).unwrap()
    };
    let mut plant = ScenarioModel::plant(make("plant"), &scenario).unwrap();
    let mut model = ScenarioModel::prediction(make("model"), &scenario).unwrap();
    let (mut xp, mut xm) = (vec![], vec![]);
    for k in 0..20 {
        let x = plant.state().unwrap();
        model.begin_step(k, &x, &[0.0; 3]).unwrap();
        xp = plant.step(&[0.0; 3]).unwrap();
        xm = model.step(&[0.0; 3]).unwrap();
    }
    (xp, xm)
}

#[test]
fn a_disturbance_from_a_file_reaches_the_plant_fmu_and_the_model() {
    let dir = tempdir();
    let csv = write(
        dir.path(),
        "tout.csv",
        "\"time\",\"T_out\"\n0,15\n1,15\n1,5\n",
    );
    let table = TimeTable::read_csv(Path::new(&csv)).unwrap();
    let (at_plant, exact) = room_pair(Forecast::Exact, &table);
    // Closed form of the FMU's explicit Euler steps (h = 0.1) with P = 0,
    // R = 0.5, C = 1, Q = 8: T_{k+1} - T_ss = (1 - h / RC) (T_k - T_ss),
    // T_ss = T_out + R Q; T_out 15 over steps 0..9, 5 from t = 1 on.
    let decay = 0.8f64.powi(10);
    for (i, t0) in [18.0, 20.0, 23.0].into_iter().enumerate() {
        let ss1 = 15.0 + 0.5 * 8.0;
        let t1 = ss1 + (t0 - ss1) * decay;
        let ss2 = 5.0 + 0.5 * 8.0;
        let t2 = ss2 + (t1 - ss2) * decay;
        assert!(
            (at_plant[i] - t2).abs() < 1e-9,
            "T{}: {} vs {t2}",
            i + 1,
            at_plant[i]
        );
        assert!(
            (exact[i] - at_plant[i]).abs() < 1e-9,
            "the exact forecast is the plant"
        );
    }
    let (_, none) = room_pair(Forecast::None, &table);
    assert!(
        none[0] > at_plant[0] + 1.0,
        "no forecast: the model keeps 15 degC"
    );
    // From a run: the plant's temperatures follow the table too.
    let out = dir.path().join("out");
    run_ok(&[
        "--fmu",
        s(&plant("room")),
        "--mode",
        "classical",
        "--horizon",
        "3",
        "--steps",
        "20",
        "--disturbance",
        &csv,
        "--forecast",
        "persistence",
        "--out",
        s(&out),
    ]);
    let t = Trajectory::read(&out);
    let p1 = t.values("P1");
    assert!(
        last(&p1) > 9.0,
        "T_out 5: the room needs all 10 W ({:?})",
        last(&p1)
    );
}

#[test]
fn a_state_constraint_holds_where_feasible_and_is_counted_where_not() {
    let dir = tempdir();
    let out = dir.path().join("out");
    // Target 24.5 everywhere (a room reaches 24 at most); T1 capped at 23
    // (feasible), T2 kept above 21 (T2 starts at 20: the first steps cannot
    // be helped).
    run_ok(&[
        "--fmu",
        s(&plant("room")),
        "--mode",
        "classical",
        "--horizon",
        "5",
        "--steps",
        "30",
        "--target",
        "T1=24.5,T2=24.5,T3=24.5",
        "--constraint",
        "T1=:23,T2=21:",
        "--out",
        s(&out),
    ]);
    let t = Trajectory::read(&out);
    let (t1, t3) = (t.values("T1"), t.values("T3"));
    assert!(t1.iter().flatten().all(|v| *v <= 23.0 + 1e-3), "{t1:?}");
    assert!(
        (last(&t1) - 23.0).abs() < 0.05,
        "T1 held at its bound: {t1:?}"
    );
    assert!(last(&t3) > 23.8, "T3 is free to go on: {t3:?}");
    let sum = read_summary(&out);
    let v = &sum["per_seed"][0]["constraint_violations"];
    assert_eq!(v["T1"]["steps"], 0, "{v}");
    let steps = v["T2"]["steps"].as_u64().unwrap();
    assert!((1..=5).contains(&steps), "{v}");
    assert!(v["T2"]["max"].as_f64().unwrap() > 0.1, "{v}");
}

#[test]
fn receding_keeps_a_feasible_constraint_with_its_smooth_penalty() {
    let dir = tempdir();
    let out = dir.path().join("out");
    run_ok(&[
        "--fmu",
        s(&plant("room")),
        "--seeds",
        "1",
        "--steps",
        "30",
        "--warmup",
        "100",
        "--target",
        "T1=24.5,T2=24.5,T3=24.5",
        "--constraint",
        "T1=:23",
        "--out",
        s(&out),
    ]);
    let t = Trajectory::read(&out);
    let t1: Vec<f64> = t.values("T1").into_iter().flatten().collect();
    let t3: Vec<f64> = t.values("T3").into_iter().flatten().collect();
    let over = t1.iter().fold(0.0f64, |a, v| a.max(v - 23.0));
    assert!(over < 0.1, "T1 above 23 by {over}: {t1:?}");
    assert!(
        t3[t3.len() - 1] > t1[t1.len() - 1] + 0.3,
        "{t3:?} vs {t1:?}"
    );
}

fn offset(extra: &[&str]) -> f64 {
    let dir = tempdir();
    let out = dir.path().join("out");
    let fmu = plant("room");
    let mut args = vec![
        "--fmu",
        s(&fmu),
        "--mode",
        "classical",
        "--steps",
        "80",
        "--param",
        "R=0.6",
        "--model-param",
        "R=0.5",
        "--out",
        s(&out),
    ];
    args.extend(extra);
    run_ok(&args);
    let t = Trajectory::read(&out);
    ["T1", "T2", "T3"]
        .iter()
        .map(|n| (last(&t.values(n)) - 22.0).abs())
        .fold(0.0, f64::max)
}

#[test]
fn the_mismatch_offset_goes_below_0_01_with_estimation_on() {
    let off = offset(&[]);
    assert!(
        off > 0.2,
        "the mismatch leaves an offset without estimation: {off}"
    );
    let on = offset(&["--estimation", "on"]);
    assert!(on < 0.01, "offset with estimation: {on}");
}

#[test]
fn every_shipped_scenario_resolves() {
    let dir = workspace_root().join("models/scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let e = qimpc::experiment::Experiment::load(&path).unwrap();
        let fmu = plant(&e.id);
        let printed = run_ok(&["--fmu", s(&fmu), "--config", s(&path), "--print-config"]);
        assert!(
            printed.contains("[scenario]"),
            "{}: {printed}",
            path.display()
        );
        n += 1;
    }
    assert!(n >= 4, "{n} scenarios");
}

#[test]
fn bad_problem_input_is_refused_naming_it() {
    let dir = tempdir();
    let room = plant("room");
    let refused =
        |flag: &str, value: &str| run_code(&["--fmu", s(&room), flag, value, "--steps", "2"], 2);
    let fixed = write(dir.path(), "r.csv", "\"time\",\"R\"\n0,0.6\n");
    let err = refused("--disturbance", &fixed);
    assert!(err.contains("\"R\"") && err.contains("fixed"), "{err}");
    let unknown = write(dir.path(), "ref.csv", "\"time\",\"T9\"\n0,1\n");
    let err = refused("--reference", &unknown);
    assert!(err.contains("T9") && err.contains("reference"), "{err}");
    let err = refused("--constraint", "T1=24:20");
    assert!(err.contains("constraints.bounds.T1"), "{err}");
}

#[test]
fn report_runs_a_scenario_folder_in_every_mode() {
    let dir = tempdir();
    let scen = dir.path().join("scenarios");
    std::fs::create_dir(&scen).unwrap();
    write(&scen, "ref.csv", "\"time\",\"x1\"\n0,0.2\n2,0.2\n2,-0.2\n");
    write(
        &scen,
        "step.toml",
        &format!(
            "id = \"tracking\"\nsteps = 4\n[scenario]\nfmu = \"{}\"\ndescription = \"a step\"\n\
             [reference]\nfile = \"ref.csv\"\n[policy]\nqubits = 3\nlayers = 1\n\
             [receding]\nhorizon = 2\niterations = 1\n[estimation]\nenabled = true\n",
            s(&plant("tracking"))
        ),
    );
    let out = dir.path().join("report");
    let run = std::process::Command::new(cosim())
        .args(["report", "--scenarios", s(&scen), "--out", s(&out)])
        .output()
        .unwrap();
    let table = String::from_utf8_lossy(&run.stdout).into_owned();
    assert!(
        run.status.success(),
        "{table}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert_eq!(table, readme);
    for mode in ["online", "receding", "classical"] {
        for est in ["on", "off"] {
            assert!(
                readme.contains(&format!("| step | {est} | {mode} |")),
                "{mode} {est}:\n{readme}"
            );
        }
        assert!(out.join("step").join(mode).join("trajectory.csv").is_file());
    }
    assert!(
        out.join("step/receding-estimation-off/states.svg")
            .is_file()
    );
    let states = std::fs::read_to_string(out.join("step/classical/states.svg")).unwrap();
    assert!(states.contains("x1 reference"), "the reference is drawn");
}
