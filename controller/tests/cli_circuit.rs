//! `qimpc-cosim circuit` end to end: a golden case reproduced through the
//! CLI, the drawing, and bad input reported with exit code 2.

use std::process::Command;

fn cosim(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_qimpc-cosim"))
        .arg("circuit")
        .args(args)
        .output()
        .expect("qimpc-cosim runs")
}

fn golden() -> String {
    format!(
        "{}/../tests/data/golden/circuits.json",
        env!("CARGO_MANIFEST_DIR")
    )
}

#[test]
fn golden_case_through_the_cli() {
    let g = golden();
    for gradient in ["adjoint", "parameter-shift"] {
        let out = cosim(&[
            "--case",
            &g,
            "--id",
            "n6_L3_rxyz_ring_reupload",
            "--gradient",
            gradient,
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let d = &v["max_abs_diff_from_case"];
        assert!(d["expvals"].as_f64().unwrap() < 1e-10);
        assert!(d["jacobian_params"].as_f64().unwrap() < 1e-9);
        assert!(d["jacobian_x"].as_f64().unwrap() < 1e-9);
        assert_eq!(v["jacobian_params"].as_array().unwrap().len(), 3);
    }
}

#[test]
fn draws_the_pendulum_circuit() {
    let out = cosim(&[
        "--qubits",
        "2",
        "--encoding",
        "hadamard-ry",
        "--x",
        "1,0",
        "--readout",
        "0",
        "--draw",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2);
    assert!(
        lines[0].starts_with("0: ──H──RY(1.00)──Rot(0.10,0.20,0.30)─╭●"),
        "{text}"
    );
    assert!(
        lines[0].ends_with("┤  <Z>") && lines[1].ends_with("╰X─┤"),
        "{text}"
    );
}

/// The README's room circuit (models/room.toml [policy]: 6 qubits, 4
/// layers, readouts 0..2) at the room's x0, wrapped at 100 columns exactly as
/// PennyLane 0.45.1 draws it (tests/data/qml_draw/room_100.txt, trailing
/// spaces aside).
#[test]
fn draws_the_room_circuit_wrapped_as_qml_draw() {
    let out = cosim(&[
        "--qubits",
        "6",
        "--layers",
        "4",
        "--readout",
        "0,1,2",
        "--x=-0.8,-0.4,0.2",
        "--draw",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let path = format!(
        "{}/../tests/data/qml_draw/room_100.txt",
        env!("CARGO_MANIFEST_DIR")
    );
    let pennylane: String = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {path}: {e}"))
        .lines()
        .map(|l| l.trim_end().to_string() + "\n")
        .collect();
    assert_eq!(String::from_utf8(out.stdout).unwrap(), pennylane);
}

#[test]
fn bad_input_is_an_error_with_exit_code_2() {
    for args in [
        vec!["--qubits", "2", "--x", "1,2,3"],
        vec!["--qubits", "3", "--readout", "5"],
        vec!["--qubits", "2", "--params", "1,2"],
        vec!["--case", "/nonexistent.json"],
        vec!["--x", "1"],
    ] {
        let out = cosim(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.starts_with("error: "), "{args:?}: {err}");
    }
}
