//! Saved policies end to end: every run writes `policy.json` (per seed and
//! the best seed's); `evaluate` runs one frozen, `--init-policy` starts
//! training from one; a policy that does not fit the FMU, or another
//! format or version, is refused with exit 2 naming the file and the field.
//!
//! "Bit for bit" here: trajectory.csv prints every number as the shortest
//! text that parses back to the same f64, so equal fields are equal bits.
//! The frozen closed loop of a trained policy is computed twice by two
//! different loops (`evaluate`: online with an optimiser that never moves
//! theta; `--mode receding --iterations 0`: no optimiser step at all) and
//! the two must agree in every state, control and stage cost.

mod e2e_support;

use std::path::{Path, PathBuf};

use e2e_support::*;

fn room() -> PathBuf {
    plant("room")
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Trains the room online for 4 steps (one seed) into `dir/train`.
fn train(dir: &Path) -> PathBuf {
    train_online(dir, "room", 4)
}

/// The columns seed..stage_cost of trajectory.csv (not training_loss,
/// which is each loop's own objective).
fn closed_loop(dir: &Path) -> Vec<Vec<String>> {
    let t = Trajectory::read(dir);
    let end = t.col("stage_cost");
    t.rows.iter().map(|r| r[..=end].to_vec()).collect()
}

#[test]
fn a_saved_policy_evaluates_bit_for_bit_and_warm_starts_with_its_parameters() {
    let tmp = tempdir();
    let trained = train(tmp.path());
    let policy = trained.join("policy.json");
    let doc = json(&policy);
    assert_eq!(doc["format"], "qimpc-policy");
    assert_eq!(doc["version"], 1);
    assert_eq!(doc["states"], serde_json::json!(["T1", "T2", "T3"]));
    assert_eq!(doc["controls"], serde_json::json!(["P1", "P2", "P3"]));
    assert_eq!(doc["trained"]["mode"], "online");
    assert_eq!(
        doc["circuit"]["readout_qubits"],
        serde_json::json!([0, 1, 2])
    );
    let md = fmu::desc::ModelDescription::read(&room()).unwrap();
    assert_eq!(doc["plant"]["guid"], md.guid.as_str());
    // The saved parameters are the run's final ones, to the bit.
    let theta = floats(&doc["parameters"]);
    let summary = read_summary(&trained);
    assert_eq!(
        theta,
        floats(&summary["per_seed"][0]["final_params"]),
        "policy.json holds final_params"
    );
    assert_eq!(
        theta.len(),
        3 * 6 * 2,
        "the room's online circuit: 6 qubits, 2 layers"
    );
    assert_eq!(
        std::fs::read(&policy).unwrap(),
        std::fs::read(trained.join("seeds/0/policy.json")).unwrap(),
        "one seed: the best is seed 0"
    );

    // The frozen closed loop, twice, by two loops.
    let fmu = room();
    let eval = tmp.path().join("eval");
    let frozen = ["--steps", "6"];
    let mut args = vec!["evaluate", "--policy", s(&policy), "--fmu", s(&fmu)];
    args.extend(frozen);
    args.extend(["--out", s(&eval)]);
    run_code(&args, 0);
    let receding = tmp.path().join("receding");
    let mut args = vec![
        "--fmu",
        s(&fmu),
        "--mode",
        "receding",
        "--init-policy",
        s(&policy),
    ];
    args.extend(frozen);
    args.extend([
        "--seeds",
        "1",
        "--horizon",
        "2",
        "--iterations",
        "0",
        "--warmup",
        "0",
    ]);
    args.extend(["--out", s(&receding)]);
    run_code(&args, 0);
    let e = closed_loop(&eval);
    assert_eq!(e.len(), 7, "6 steps and the final state");
    assert_eq!(
        e,
        closed_loop(&receding),
        "evaluate = receding without optimiser steps"
    );
    let es = read_summary(&eval);
    assert_eq!(es["mode"], "evaluate");
    assert_eq!(es["seeds"], 1, "an exact frozen policy runs one seed");
    let again = json(&eval.join("policy.json"));
    assert_eq!(floats(&again["parameters"]), theta, "evaluate keeps theta");
    assert_eq!(again["trained"], doc["trained"], "and where it came from");
    let kept = json(&receding.join("seeds/0/policy.json"));
    assert_eq!(floats(&kept["parameters"]), theta);
    assert_eq!(
        read_summary(&receding)["provenance"]["init_policy"],
        s(&policy)
    );
    // The frozen loop runs the trained theta, not theta_0: the first
    // control differs from the training run's (which acted with theta_0).
    let tr = closed_loop(&trained);
    let u0 = |rows: &[Vec<String>]| rows[0][6..9].to_vec();
    assert_ne!(u0(&e), u0(&tr));
    assert_eq!(e[0][3..6], tr[0][3..6], "same initial state");

    // Training continued from the policy acts first with its parameters,
    // then moves them.
    let online = tmp.path().join("online");
    run_code(
        &[
            "--fmu",
            s(&fmu),
            "--mode",
            "online",
            "--init-policy",
            s(&policy),
            "--seeds",
            "1",
            "--steps",
            "3",
            "--out",
            s(&online),
        ],
        0,
    );
    let o = closed_loop(&online);
    assert_eq!(o[0], e[0], "step 0 acts with the saved parameters");
    assert_eq!(o[1][..6], e[1][..6], "and reaches the same x_1");
    let moved = floats(&json(&online.join("policy.json"))["parameters"]);
    assert_ne!(moved, theta, "training went on from there");
    assert_eq!(
        json(&online.join("policy.json"))["trained"]["mode"],
        "online"
    );
}

#[test]
fn a_policy_that_does_not_fit_is_refused_naming_the_file_and_field() {
    let tmp = tempdir();
    let trained = train(tmp.path());
    let policy = trained.join("policy.json");
    let doc = json(&policy);
    let p = s(&policy);
    let out = tmp.path().join("x");
    let out = s(&out);
    // Another plant.
    let tracking = plant("tracking");
    let e = run_code(
        &[
            "evaluate",
            "--policy",
            p,
            "--fmu",
            s(&tracking),
            "--out",
            out,
        ],
        2,
    );
    assert!(
        e.contains(&format!(
            "error: {p}: `states`: `T1` is not a Real output of"
        )),
        "{e}"
    );
    let fmu = room();
    // The states in another order.
    let e = run_code(
        &[
            "--fmu",
            s(&fmu),
            "--init-policy",
            p,
            "--states",
            "T3,T2,T1",
            "--steps",
            "2",
            "--out",
            out,
        ],
        2,
    );
    assert!(
        e.contains(&format!("error: {p}: `states`: the policy's [T1, T2, T3]")),
        "{e}"
    );
    // Edited documents.
    let edited = |name: &str, edit: &dyn Fn(&mut serde_json::Value)| -> String {
        let mut d = doc.clone();
        edit(&mut d);
        let path = tmp.path().join(name);
        std::fs::write(&path, serde_json::to_string_pretty(&d).unwrap()).unwrap();
        path.to_str().unwrap().to_string()
    };
    let q = edited("controls.json", &|d| d["controls"][2] = "Q".into());
    let e = run_code(
        &["evaluate", "--policy", &q, "--fmu", s(&fmu), "--out", out],
        2,
    );
    assert!(
        e.contains(&format!("error: {q}: `controls`: `Q` is not a Real input")),
        "{e}"
    );
    let q = edited("short.json", &|d| {
        d["parameters"].as_array_mut().unwrap().pop();
    });
    let e = run_code(
        &["evaluate", "--policy", &q, "--fmu", s(&fmu), "--out", out],
        2,
    );
    assert!(
        e.contains(&format!(
            "error: {q}: `parameters`: 35 values, but the circuit (6 qubits x 2 layers) has 36"
        )),
        "{e}"
    );
    let q = edited("v2.json", &|d| d["version"] = 2.into());
    let e = run_code(
        &["evaluate", "--policy", &q, "--fmu", s(&fmu), "--out", out],
        2,
    );
    assert!(
        e.contains(&format!(
            "error: {q}: `version` is 2; this qimpc-cosim reads version 1 only"
        )),
        "{e}"
    );
    let q = edited("format.json", &|d| d["format"] = "onnx".into());
    let e = run_code(&["--fmu", s(&fmu), "--init-policy", &q, "--out", out], 2);
    assert!(
        e.contains(&format!("error: {q}: `format` is \"onnx\"")),
        "{e}"
    );
    let summary = trained.join("summary.json");
    let e = run_code(
        &[
            "evaluate",
            "--policy",
            s(&summary),
            "--fmu",
            s(&fmu),
            "--out",
            out,
        ],
        2,
    );
    // summary.json says what it is (format qimpc-results).
    assert!(
        e.contains("`format` is \"qimpc-results\", not \"qimpc-policy\""),
        "{e}"
    );
    assert!(!Path::new(out).exists(), "bad input writes nothing");
    // Another GUID of the same model: a warning, and the run goes on.
    let q = edited("guid.json", &|d| d["plant"]["guid"] = "{rebuilt}".into());
    let o = std::process::Command::new(cosim())
        .args([
            "evaluate",
            "--policy",
            &q,
            "--fmu",
            s(&fmu),
            "--steps",
            "2",
            "--out",
            out,
        ])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{e}");
    assert!(
        e.contains("warning: ") && e.contains("guid {rebuilt}"),
        "{e}"
    );
    // Not for the classical NMPC.
    let e = run_code(
        &["--fmu", s(&fmu), "--mode", "classical", "--init-policy", p],
        2,
    );
    assert!(
        e.contains("--init-policy does nothing in classical mode"),
        "{e}"
    );
}

#[test]
fn the_top_policy_is_the_seed_with_the_lowest_closed_loop_cost() {
    let tmp = tempdir();
    let out = tmp.path().join("r");
    let fmu = room();
    run_code(
        &[
            "--fmu",
            s(&fmu),
            "--mode",
            "receding",
            "--seeds",
            "3",
            "--steps",
            "3",
            "--horizon",
            "2",
            "--iterations",
            "1",
            "--warmup",
            "0",
            "--out",
            s(&out),
        ],
        0,
    );
    let summary = read_summary(&out);
    let per_seed = summary["per_seed"].as_array().unwrap();
    let j: Vec<f64> = per_seed
        .iter()
        .map(|p| p["j_cl"].as_f64().unwrap())
        .collect();
    let best = (0..3).min_by(|&a, &b| j[a].total_cmp(&j[b])).unwrap();
    assert!(j.iter().any(|&x| x != j[best]), "the seeds differ: {j:?}");
    for (seed, p) in per_seed.iter().enumerate() {
        let doc = json(&out.join(format!("seeds/{seed}/policy.json")));
        assert_eq!(doc["trained"]["seed"], seed);
        assert_eq!(doc["trained"]["mode"], "receding");
        assert_eq!(floats(&doc["parameters"]), floats(&p["final_params"]));
    }
    assert_eq!(
        std::fs::read(out.join("policy.json")).unwrap(),
        std::fs::read(out.join(format!("seeds/{best}/policy.json"))).unwrap(),
        "J_cl {j:?}"
    );
    // The classical NMPC has no policy to save.
    let classical = tmp.path().join("c");
    run_code(
        &[
            "--fmu",
            s(&fmu),
            "--mode",
            "classical",
            "--steps",
            "2",
            "--horizon",
            "2",
            "--out",
            s(&classical),
        ],
        0,
    );
    assert!(classical.join("summary.json").is_file());
    assert!(!classical.join("policy.json").exists());
}
