//! Bad input and failures, each with its message asserted: an unknown
//! --target variable, a config key that does not exist, an inverted bound,
//! a foreign FMU with no config and no target, and an FMU that fails mid-run
//! (partial results on disk, exit status 1).

mod e2e_support;
mod host_support;

use e2e_support::*;

#[test]
fn an_unknown_target_variable_is_named_with_the_fmus_variables() {
    let fmu = plant("room");
    let err = run_code(&["--fmu", s(&fmu), "--target", "T4=22", "--steps", "2"], 2);
    assert!(
        err.contains("error: --target: `T4` is not one of the states (T1, T2, T3)"),
        "{err}"
    );
    assert!(
        err.contains("inputs: P1 (Real), P2 (Real), P3 (Real)"),
        "{err}"
    );
}

#[test]
fn an_unknown_config_key_is_rejected() {
    let dir = tempdir();
    let cfg = dir.path().join("room.toml");
    std::fs::write(&cfg, "id = \"room\"\n[receding]\nhorizn = 5\n").unwrap();
    let fmu = plant("room");
    let err = run_code(&["--fmu", s(&fmu), "--config", s(&cfg)], 2);
    assert!(
        err.contains("error: ") && err.contains("unknown field `horizn`"),
        "{err}"
    );
    assert!(err.contains("room.toml"), "{err}");
}

#[test]
fn an_inverted_bound_is_rejected() {
    let dir = tempdir();
    let cfg = dir.path().join("room.toml");
    let base = std::fs::read_to_string(plant_dir().join("room.toml")).unwrap();
    std::fs::write(
        &cfg,
        format!("bounds = {{ P2 = {{ min = 10.0, max = 0.0 }} }}\n{base}"),
    )
    .unwrap();
    let fmu = plant("room");
    let err = run_code(&["--fmu", s(&fmu), "--config", s(&cfg)], 2);
    // Named by file and line: the bound comes from the config.
    assert!(
        err.contains(&format!(
            "error: {}:1: bounds.P2: min 10 must be below max 0",
            cfg.display()
        )),
        "{err}"
    );
}

#[test]
fn a_foreign_fmu_without_a_target_lists_its_inputs_and_outputs() {
    let dir = tempdir();
    let fmu = host_support::foreign_fmu(dir.path());
    let err = run_code(
        &[
            "--fmu",
            s(&fmu),
            "--mode",
            "online",
            "--states",
            "x",
            "--controls",
            "u",
        ],
        2,
    );
    assert!(
        err.contains("error: no target: give --target name=value"),
        "{err}"
    );
    assert!(
        err.contains(
            "inputs: u (Real), enabled (Boolean); outputs: x (Real), y (Real), steps (Integer)"
        ),
        "{err}"
    );
    let err = run_code(
        &["--fmu", s(&fmu), "--states", "volume", "--target", "x=1"],
        2,
    );
    assert!(
        err.contains("--states: `volume` is not a Real output of the FMU"),
        "{err}"
    );
}

#[test]
fn receding_on_an_fmu_that_cannot_set_its_states_is_refused() {
    let dir = tempdir();
    let fmu = host_support::foreign_fmu(dir.path());
    let out = dir.path().join("out");
    let err = run_code(
        &[
            "--fmu",
            s(&fmu),
            "--controls",
            "u",
            "--target",
            "x=1",
            "--out",
            s(&out),
        ],
        2,
    );
    assert!(!out.exists(), "nothing is written for bad input");
    assert!(
        err.contains("receding mode differentiates the prediction model in its states")
            && err.contains("has no y_start"),
        "{err}"
    );
}

#[test]
fn an_fmu_failing_mid_run_leaves_partial_results_and_exits_1() {
    let dir = tempdir();
    let fmu = host_support::foreign_fmu(dir.path());
    let out_dir = dir.path().join("out");
    let out = run(&[
        "--fmu",
        s(&fmu),
        "--mode",
        "online",
        "--states",
        "x",
        "--controls",
        "u",
        "--target",
        "x=2",
        "--qubits",
        "1",
        "--param",
        "fail_mode=1,fail_time=0.95",
        "--out",
        s(&out_dir),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains(
            "error: seed 0: control step 10: plant: at t = 1: fmi2DoStep returned fmi2Error"
        ),
        "{err}"
    );
    assert!(err.contains("injected error at t=1"), "{err}");
    let t = Trajectory::read(&out_dir);
    assert_eq!(t.rows.len(), 11, "10 steps and the last state");
    let table = String::from_utf8_lossy(&out.stdout);
    let row = table.lines().nth(1).unwrap_or_default();
    assert!(
        row.contains("FAILED") && row.contains("at step 10") && !row.contains("0.0000"),
        "the table says FAILED, not a number: {table}"
    );
    let summary = read_summary(&out_dir);
    assert_eq!(summary["failed"], true);
    assert_eq!(summary["per_seed"][0]["steps_completed"], 10);
    assert!(
        summary["per_seed"][0]["error"]
            .as_str()
            .unwrap()
            .contains("control step 10")
    );
    for f in ["states.svg", "controls.svg", "loss.svg"] {
        assert!(out_dir.join(f).exists(), "{f}");
    }
}

/// Found by the fuzzing harness: finite but huge targets and weights made
/// the loss overflow and the run trip an internal assertion on NaN angles.
#[test]
fn huge_targets_and_weights_are_refused_before_the_run() {
    let dir = tempdir();
    let base = std::fs::read_to_string(plant_dir().join("room.toml")).unwrap();
    for (from, to, key) in [
        ("T1 = 22.0", "T1 = 1e308", "cost.target.T1"),
        ("P1 = 0.01", "P1 = 1e308", "cost.control_weights.P1"),
    ] {
        assert!(base.contains(from), "room.toml has {from}");
        let cfg = dir.path().join("room.toml");
        std::fs::write(&cfg, base.replacen(from, to, 1)).unwrap();
        let out_dir = dir.path().join("out");
        let fmu = plant("room");
        let err = run_code(
            &["--fmu", s(&fmu), "--config", s(&cfg), "--out", s(&out_dir)],
            2,
        );
        assert!(err.contains(key) && err.contains("1e12"), "{err}");
        assert!(!err.contains("internal error"), "{err}");
        assert!(!out_dir.exists(), "nothing written");
    }
}
