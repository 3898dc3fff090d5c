//! `qimpc-cosim info` and `qimpc-cosim simulate` as a user runs them: the
//! binary on a packaged plant FMU, its files read back.

mod e2e_support;

use std::process::Command;

use e2e_support::{cosim, plant};

/// One explicit Euler step of the room (plants.md §2, default parameters).
fn room_euler(t: [f64; 3], p: f64) -> [f64; 3] {
    let (r, c, t_out, q) = (0.5, 1.0, 15.0, 5.0 + 3.0);
    t.map(|ti| ti + 0.1 * ((t_out - ti) / r + p + q) / c)
}

#[test]
fn info_prints_the_description() {
    let out = Command::new(cosim())
        .arg("info")
        .arg(plant("room"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8(out.stdout).unwrap();
    for want in [
        "Model Identifier",
        "room",
        "Get/Set FMU State  true",
        "T1",
        "P3",
        "degC",
    ] {
        assert!(text.contains(want), "`{want}` missing from:\n{text}");
    }
}

#[test]
fn simulate_writes_the_euler_trajectory_under_an_input_table() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.csv");
    // 6 W until t = 10 s, then a ramp down to 0 W at t = 20 s.
    std::fs::write(
        &input,
        "\"time\",\"P1\",\"P2\",\"P3\"\n0,6,6,6\n10,6,6,6\n20,0,0,0\n",
    )
    .unwrap();
    let output = dir.path().join("out.csv");
    let status = Command::new(cosim())
        .arg("simulate")
        .arg(plant("room"))
        .arg("--input-file")
        .arg(&input)
        .arg("--output-file")
        .arg(&output)
        .status()
        .unwrap();
    assert!(status.success());
    let text = std::fs::read_to_string(&output).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("\"time\",\"T1\",\"T2\",\"T3\""));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 201, "t = 0, 0.1, ..., 20");
    assert_eq!(rows[0], [0.0, 18.0, 20.0, 23.0], "the start values");
    for k in 0..200 {
        let t = [rows[k][1], rows[k][2], rows[k][3]];
        // The input at the start of the step, linearly interpolated.
        let time = rows[k][0];
        let p = if time <= 10.0 {
            6.0
        } else {
            6.0 * (20.0 - time) / 10.0
        };
        let next = room_euler(t, p);
        for i in 0..3 {
            assert!((rows[k + 1][i + 1] - next[i]).abs() < 1e-12, "step {k}");
        }
    }
}

#[test]
fn simulate_names_an_unknown_input_column_and_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.csv");
    std::fs::write(&input, "\"time\",\"P9\"\n0,6\n").unwrap();
    let out = Command::new(cosim())
        .arg("simulate")
        .arg(plant("room"))
        .arg("--input-file")
        .arg(&input)
        .arg("--output-file")
        .arg(dir.path().join("out.csv"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.starts_with("error: "), "{err}");
    assert!(err.contains("\"P9\""), "{err}");
}

#[test]
fn circuit_with_usize_max_layers_is_refused_not_a_panic() {
    let out = Command::new(cosim())
        .args(["circuit", "--qubits", "2", "--draw", "--layers"])
        .arg(usize::MAX.to_string())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("`layers`: 18446744073709551615 layers of 2 qubits are more than 2^24"),
        "{err}"
    );
}
