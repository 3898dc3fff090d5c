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

/// The entries of `dir`, by name.
fn entries(dir: &std::path::Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// A full disk, as a process meets it: writes past `blocks` 512-byte
/// blocks fail (`ulimit -f`, with SIGXFSZ ignored so that a write returns
/// EFBIG instead of killing the process). Runs `qimpc-cosim args` so.
fn cosim_on_a_full_disk(args: &[&str], blocks: u32) -> std::process::Output {
    Command::new("sh")
        .arg("-c")
        .arg("trap '' XFSZ; ulimit -f \"$0\" && exec \"$@\"")
        .arg(blocks.to_string())
        .arg(cosim())
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn export_controller_on_a_full_disk_leaves_no_temporary_file() {
    let dir = e2e_support::tempdir();
    let policy = e2e_support::train_online(dir.path(), "room", 2).join("policy.json");
    let lib = qimpc_integration::controller_library();
    let out = dir.path().join("export");
    std::fs::create_dir_all(&out).unwrap();
    let fmu = out.join("room_qimpc.fmu");
    let args = [
        "export-controller",
        "--policy",
        e2e_support::s(&policy),
        "--library",
        e2e_support::s(&lib),
        "-o",
        e2e_support::s(&fmu),
    ];
    // The description (a few KiB) fits, the library inside the archive not.
    let done = cosim_on_a_full_disk(&args, 256);
    let err = String::from_utf8_lossy(&done.stderr);
    assert_ne!(done.status.code(), Some(0), "{err}");
    assert!(err.contains("error:"), "{err}");
    assert!(err.contains("room_qimpc.fmu"), "names the output: {err}");
    assert_eq!(entries(&out), Vec::<String>::new(), "left behind ({err})");
    // Given room, the same command writes the FMU and nothing beside it.
    e2e_support::run_ok(&args);
    assert_eq!(entries(&out), ["room_qimpc.fmu"]);
}

#[test]
fn an_ssp_write_that_fails_midway_leaves_no_temporary_file() {
    let dir = e2e_support::tempdir();
    let policy = e2e_support::train_online(dir.path(), "room", 2).join("policy.json");
    let lib = qimpc_integration::controller_library();
    let ctrl = dir.path().join("room_qimpc.fmu");
    e2e_support::run_ok(&[
        "export-controller",
        "--policy",
        e2e_support::s(&policy),
        "--library",
        e2e_support::s(&lib),
        "-o",
        e2e_support::s(&ctrl),
    ]);
    let (system, mut fmus) = fmu::ssp::closed_loop(&plant("room"), &ctrl, "loop").unwrap();
    // The second component's FMU cannot be read: the write fails after the
    // archive was started (as a full disk fails it part-way).
    let out = dir.path().join("ssp");
    std::fs::create_dir_all(&out).unwrap();
    fmus.last_mut().unwrap().1 = out.join("gone.fmu");
    let ssp = out.join("loop.ssp");
    let e = fmu::ssp::write_ssp(&ssp, &system, &fmus)
        .unwrap_err()
        .to_string();
    assert!(e.contains("gone.fmu"), "{e}");
    assert_eq!(entries(&out), Vec::<String>::new(), "left behind ({e})");
}

#[test]
fn two_reports_leave_two_folders_and_latest_names_the_second() {
    let dir = e2e_support::tempdir();
    let scen = dir.path().join("scenarios");
    std::fs::create_dir(&scen).unwrap();
    std::fs::write(
        scen.join("short.toml"),
        format!(
            "id = \"tracking\"\nsteps = 2\nmode = \"classical\"\n[scenario]\nfmu = \"{}\"\n\
             description = \"short\"\n[cost]\ntarget = {{ x1 = 0.5 }}\n[receding]\nhorizon = 2\n",
            e2e_support::s(&plant("tracking"))
        ),
    )
    .unwrap();
    let report = || {
        let out = Command::new(cosim())
            .args(["report", "--scenarios", "scenarios", "--modes", "classical"])
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let reports = dir.path().join("results/report");
    let sets = || -> Vec<String> {
        entries(&reports)
            .into_iter()
            .filter(|n| n != "latest")
            .collect()
    };
    report();
    let first = sets();
    report();
    let both = sets();
    assert_eq!((first.len(), both.len()), (1, 2), "{both:?}");
    for set in &both {
        assert!(reports.join(set).join("README.md").is_file(), "{set}");
    }
    let second = both.iter().find(|s| **s != first[0]).unwrap();
    let latest = std::fs::read_link(reports.join("latest")).unwrap();
    assert_eq!(latest, std::path::Path::new(second));
}
