use super::*;

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

const ROOM: &str = r#"
id = "room"
[policy]
qubits = 6
encoded = ["T1", "T2", "T3"]
offset = [22.0, 22.0, 22.0]
scale = [5.0, 5.0, 5.0]
[cost]
target = { T1 = 22.0, T2 = 22.0, T3 = 22.0 }
control_weights = { P1 = 0.01, P2 = 0.01, P3 = 0.01 }
rate_weights = { P1 = 0.005, P2 = 0.005, P3 = 0.005 }
comfort = { T1 = { min = 20.0, max = 24.0 } }
"#;

fn room_bounds() -> Vec<(Option<f64>, Option<f64>)> {
    vec![(Some(0.0), Some(10.0)); 3]
}

#[test]
fn room_resolves_to_the_plants_md_cost() {
    let e = Experiment::parse(ROOM, "room.toml").unwrap();
    assert_eq!(e.mode, Mode::Receding);
    let r = e
        .resolve(
            &names(&["T1", "T2", "T3"]),
            &names(&["P1", "P2", "P3"]),
            &room_bounds(),
        )
        .unwrap();
    assert_eq!(r.cost.target, vec![22.0; 3]);
    assert_eq!(r.cost.q, vec![1.0; 3]);
    assert_eq!(r.cost.r, vec![0.01; 3]);
    assert_eq!(r.cost.rd, vec![0.005; 3]);
    assert_eq!(r.cost.u_scale, vec![10.0; 3]);
    assert_eq!(r.encoded, vec![0, 1, 2]);
    assert_eq!(r.comfort.len(), 1);
}

#[test]
fn the_default_is_the_empty_file() {
    let e = Experiment::default();
    assert_eq!(
        (e.seeds, e.mode, e.receding.horizon),
        (1, Mode::Receding, 10)
    );
    assert!(e.validate().is_ok());
}

#[test]
fn unknown_keys_are_rejected_with_their_name() {
    let err = Experiment::parse("[policy]\nqbits = 3\n", "x.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("qbits") && err.contains("x.toml"), "{err}");
    let err = Experiment::parse("horizon = 3\n", "x.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("horizon"), "{err}");
}

#[test]
fn unknown_names_list_what_the_plant_has() {
    let mut e = Experiment::parse(ROOM, "room.toml").unwrap();
    e.cost.target.insert("T4".into(), 1.0);
    let err = e
        .resolve(
            &names(&["T1", "T2", "T3"]),
            &names(&["P1", "P2", "P3"]),
            &room_bounds(),
        )
        .unwrap_err()
        .to_string();
    assert_eq!(
        err,
        "cost.target: the plant has no state named `T4` (its states: T1, T2, T3)"
    );
}

#[test]
fn inverted_bounds_are_rejected() {
    let mut e = Experiment::parse(ROOM, "room.toml").unwrap();
    e.bounds.insert(
        "P2".into(),
        Band {
            min: 10.0,
            max: 0.0,
        },
    );
    let err = e.validate().unwrap_err().to_string();
    assert!(
        err.starts_with("bounds.P2: min 10 must be below max 0"),
        "{err}"
    );
    let e = Experiment::parse(ROOM, "room.toml").unwrap();
    let err = e
        .resolve(
            &names(&["T1", "T2", "T3"]),
            &names(&["P1", "P2", "P3"]),
            &[
                (Some(0.0), Some(10.0)),
                (Some(5.0), Some(1.0)),
                (Some(0.0), Some(10.0)),
            ],
        )
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with("bounds.P2: min 5 must be below max 1"),
        "{err}"
    );
}

#[test]
fn non_finite_values_and_bad_ids_are_refused_by_name() {
    let base = Experiment::parse(ROOM, "room.toml").unwrap();
    type Change = Box<dyn Fn(&mut Experiment)>;
    let cases: Vec<(Change, &str)> = vec![
        (Box::new(|e| e.id = "../x".into()), "id"),
        (Box::new(|e| e.id = "/abs".into()), "id"),
        (Box::new(|e| e.id = ".hidden".into()), "id"),
        (
            Box::new(|e| {
                e.cost.target.insert("T1".into(), f64::NAN);
            }),
            "cost.target.T1",
        ),
        (
            Box::new(|e| {
                e.cost.target.insert("T2".into(), f64::INFINITY);
            }),
            "cost.target.T2",
        ),
        (
            Box::new(|e| {
                e.cost.control_weights.insert("P1".into(), f64::INFINITY);
            }),
            "cost.control_weights.P1",
        ),
        (
            Box::new(|e| e.optimizer.set_lr(1e308)),
            "optimizer.schedule.lr",
        ),
        (
            Box::new(|e| {
                e.parameters
                    .insert("R".into(), ParamValue::Number(f64::INFINITY));
            }),
            "parameters.R",
        ),
    ];
    for (change, field) in cases {
        let mut e = base.clone();
        change(&mut e);
        let err = e.validate().unwrap_err().to_string();
        assert!(err.starts_with(&format!("{field}: ")), "{field}: {err}");
    }
    let err = Experiment::parse("[cost]\ntarget = { T1 = 1e309 }\n", "x.toml")
        .map(|e| e.validate())
        .map_or_else(|e| e.to_string(), |r| r.unwrap_err().to_string());
    assert!(
        err.contains("x.toml") || err.starts_with("cost.target.T1"),
        "{err}"
    );
}

#[test]
fn keys_are_found_by_line_and_configs_read_bounded() {
    let line = key_line(ROOM, &["cost", "target", "T2"]);
    assert_eq!(line, Some(9));
    assert_eq!(key_line(ROOM, &["cost", "target", "T9"]), None);
    let err = read_bounded(Path::new("/dev/zero"), MAX_CONFIG_BYTES)
        .unwrap_err()
        .to_string();
    assert!(err.contains("larger than 1048576 bytes"), "{err}");
}

/// Every key path of `v` (tables walked, leaves and empty tables kept).
fn key_paths(prefix: &str, v: &serde_json::Value, out: &mut Vec<String>) {
    match v {
        serde_json::Value::Object(m) if !m.is_empty() => {
            for (k, v) in m {
                let path = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                key_paths(&path, v, out);
            }
        }
        _ => out.push(prefix.to_string()),
    }
}

#[test]
fn the_configuration_reference_lists_every_key() {
    use crate::optim::{Clip, OptimizerConfig, Rule, Schedule};
    // Every key the serde types accept: the default experiment with the
    // optional tables present, and every variant of each tagged table.
    let mut samples = Vec::new();
    let mut e = Experiment {
        steps: Some(1),
        step_size: Some(0.1),
        ..Experiment::default()
    };
    e.online.policy = Some(PolicySettings::default());
    e.online.optimizer = Some(OptimizerConfig::default());
    // The problem sections, present (they are left out at their defaults).
    e.reference.file = Some("ref.csv".into());
    e.disturbance.file = Some("dist.csv".into());
    e.constraints.weight = 1.0;
    e.estimation.enabled = true;
    e.scenario.fmu = Some("plant.fmu".into());
    samples.push(e.clone());
    let rules = [
        Rule::Sgd { momentum: 0.9 },
        Rule::Rmsprop {
            decay: 0.9,
            eps: 1e-8,
        },
    ];
    let schedules = [
        Schedule::Exponential {
            lr: 0.1,
            decay: 0.9,
            floor: 0.0,
        },
        Schedule::Power {
            lr: 0.1,
            power: 1.0,
            floor: 0.0,
        },
    ];
    for (i, rule) in rules.into_iter().enumerate() {
        let mut x = e.clone();
        x.optimizer.rule = rule;
        x.optimizer.schedule = schedules[i].clone();
        x.optimizer.clip = if i == 0 {
            Clip::Value { max: 1.0 }
        } else {
            Clip::Norm { max: 1.0 }
        };
        x.policy.init = Init::Ramp { step: 0.1 };
        samples.push(x);
    }
    let mut x = e.clone();
    x.optimizer.schedule = Schedule::Spsa {
        a: Some(0.1),
        stability: 1.0,
        alpha: 0.602,
    };
    samples.push(x);
    let mut keys = Vec::new();
    for s in &samples {
        key_paths("", &serde_json::to_value(s).unwrap(), &mut keys);
    }
    keys.sort();
    keys.dedup();
    let doc = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/configuration.md"),
    )
    .unwrap();
    let missing: Vec<&String> = keys
        .iter()
        .filter(|k| {
            // online.policy.* and online.optimizer.* take the keys of
            // [policy] and [optimizer].
            let k = k
                .strip_prefix("online.")
                .filter(|r| r.starts_with("policy.") || r.starts_with("optimizer."))
                .unwrap_or(k);
            !doc.contains(&format!("| `{k}` |"))
        })
        .collect();
    assert!(
        missing.is_empty(),
        "docs/configuration.md lacks {missing:?}"
    );
    assert!(keys.len() > 60, "{keys:?}");
}

#[test]
fn validate_names_fields() {
    let base = Experiment::parse(ROOM, "room.toml").unwrap();
    type Change = Box<dyn Fn(&mut Experiment)>;
    let cases: Vec<(Change, &str)> = vec![
        (Box::new(|e| e.seeds = 0), "seeds"),
        (Box::new(|e| e.policy.layers = 0), "policy.layers"),
        (
            Box::new(|e| e.policy.scale = vec![1.0, 0.0, 1.0]),
            "policy.scale",
        ),
        (Box::new(|e| e.policy.offset = vec![1.0]), "policy.offset"),
        (Box::new(|e| e.policy.shots = 100), "policy.gradient"),
        (Box::new(|e| e.receding.horizon = 0), "receding.horizon"),
        (
            Box::new(|e| {
                e.cost.target.insert("T1".into(), -1e308);
            }),
            "cost.target.T1",
        ),
        (
            Box::new(|e| {
                e.cost.state_weights.insert("T2".into(), 1e308);
            }),
            "cost.state_weights.T2",
        ),
        (
            Box::new(|e| e.receding.control_horizon = Some(0)),
            "receding.control_horizon",
        ),
        (
            Box::new(|e| e.optimizer.set_lr(0.0)),
            "optimizer.schedule.lr",
        ),
        (
            Box::new(|e| {
                e.cost.control_weights.insert("P1".into(), -1.0);
            }),
            "cost.control_weights.P1",
        ),
    ];
    for (change, field) in cases {
        let mut e = base.clone();
        change(&mut e);
        let err = e.validate().unwrap_err().to_string();
        assert!(err.starts_with(&format!("{field}: ")), "{field}: {err}");
    }
}
