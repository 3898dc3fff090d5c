//! The host against FMUs and tables that misbehave (issue 28): values
//! bounded beside rows, wide CSV tables, Model Exchange derivatives that
//! break down and events that chatter, an FMU that calls `exit()` inside
//! `fmi2DoStep`, and the unpack folders a crash leaves behind.

mod e2e_support;
mod host_support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use e2e_support::cosim;
use fmu::host::{Error, Fmu, SimulateOptions};
use host_support::{Entry, foreign_fmu, write_zip};

fn code(out: &Output) -> i32 {
    out.status.code().unwrap_or(-1)
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// `qimpc-cosim args` with its temporary directory `tmp`.
fn cli_in(tmp: &Path, args: &[&str]) -> Output {
    Command::new(cosim())
        .args(args)
        .env("TMPDIR", tmp)
        .output()
        .unwrap()
}

/// The FMI 3.0 fixture with its output array `x` declared with `n` elements.
fn wide_fmi3(dir: &Path, n: usize) -> PathBuf {
    let xml = include_str!("../fixtures/fmi3_cs/modelDescription.xml");
    let at = xml.find("<Float64 name=\"x\"").unwrap();
    let dim = at + xml[at..].find("<Dimension start=\"3\"/>").unwrap();
    let xml = format!(
        "{}<Dimension start=\"{n}\"/>{}",
        &xml[..dim],
        &xml[dim + "<Dimension start=\"3\"/>".len()..]
    );
    let path = dir.join("wide3.fmu");
    write_zip(
        &path,
        &[
            ("modelDescription.xml", Entry::File(xml.into_bytes())),
            (
                "binaries/x86_64-linux/array_tank3.so",
                Entry::File(std::fs::read(env!("ARRAY_TANK3_SO")).unwrap()),
            ),
        ],
    );
    path
}

#[test]
fn a_million_element_output_is_bounded_by_values_not_rows() {
    let dir = tempfile::tempdir().unwrap();
    let path = wide_fmi3(dir.path(), 1_000_000);
    let fmu = Fmu::open(&path).unwrap();
    let options = SimulateOptions {
        stop_time: Some(10.0),
        output_interval: Some(0.01),
        ..Default::default()
    };
    match fmu::host::simulate(&fmu, &options) {
        Err(e @ Error::TooManyValues { .. }) => {
            let text = e.to_string();
            assert!(text.starts_with("ArrayTank3: "), "{text}");
            assert!(text.contains("1000005 columns"), "{text}");
            assert!(
                text.contains(&format!("limit of {} values", 1u64 << 25)),
                "{text}"
            );
        }
        other => panic!("not refused by the value limit: {other:?}"),
    }
    // Through the CLI: the FMU's path, the limit and the flags.
    let out = cli_in(
        dir.path(),
        &[
            "simulate",
            path.to_str().unwrap(),
            "--stop-time",
            "10",
            "--step",
            "0.01",
        ],
    );
    let err = stderr(&out);
    assert_eq!(code(&out), 2, "{err}");
    assert!(
        err.contains(&format!("error: {}: ArrayTank3: ", path.display())),
        "{err}"
    );
    assert!(
        err.contains("--output-variables") && err.contains("--max-rows"),
        "{err}"
    );
    // The same array over a few rows fits.
    let few = SimulateOptions {
        stop_time: Some(0.02),
        output_interval: Some(0.01),
        output_variables: Some(vec!["y".into()]),
        ..Default::default()
    };
    assert!(fmu::host::simulate(&fmu, &few).is_ok());
}

#[test]
fn a_table_of_100000_columns_is_refused_by_the_column_limit() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("wide.csv");
    let names: Vec<String> = (0..100_000).map(|j| format!("\"c{j}\"")).collect();
    let zeros = vec!["0"; 100_000].join(",");
    std::fs::write(&csv, format!("\"time\",{}\n0,{zeros}\n", names.join(","))).unwrap();
    let e = fmu::host::read_csv(&csv).unwrap_err().to_string();
    assert!(
        e.contains("the header has 100001 columns, more than the limit of 65536"),
        "{e}"
    );
    // Duplicates (found with a hash set) are named.
    std::fs::write(&csv, "\"time\",\"a\",\"b\",\"a\"\n0,1,2,3\n").unwrap();
    let e = fmu::host::read_csv(&csv).unwrap_err().to_string();
    assert!(e.contains("column \"a\" appears twice"), "{e}");
}

fn ball(dir: &Path, so: &str) -> PathBuf {
    let path = dir.join("bouncing_ball.fmu");
    write_zip(
        &path,
        &[
            (
                "modelDescription.xml",
                Entry::File(include_bytes!("../fixtures/me_fmu/modelDescription.xml").to_vec()),
            ),
            (
                "binaries/linux64/bouncing_ball.so",
                Entry::File(std::fs::read(so).unwrap()),
            ),
        ],
    );
    path
}

#[test]
fn euler_fails_on_a_nan_derivative_naming_the_time_and_the_state() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = ball(dir.path(), env!("BOUNCING_BALL_NAN_SO"));
    let csv = dir.path().join("out.csv");
    for solver in ["euler", "tsit45", "bdf"] {
        let out = cli_in(
            dir.path(),
            &[
                "simulate",
                fmu.to_str().unwrap(),
                "--solver",
                solver,
                "--step",
                "0.01",
                "--output-file",
                csv.to_str().unwrap(),
            ],
        );
        let err = stderr(&out);
        assert_eq!(code(&out), 1, "{solver}: {err}");
        assert!(err.contains("error: simulating"), "{solver}: {err}");
        assert!(
            err.contains("the integrator failed in the step from t = 0.25"),
            "{solver}: {err}"
        );
        assert!(!csv.exists(), "{solver}: no results with NaN");
    }
    let out = cli_in(
        dir.path(),
        &[
            "simulate",
            fmu.to_str().unwrap(),
            "--solver",
            "euler",
            "--step",
            "0.01",
        ],
    );
    let err = stderr(&out);
    assert!(
        err.contains("the integrator failed in the step from t = 0.25: continuous state 1 (\"v\") has the derivative NaN"),
        "{err}"
    );
}

#[test]
fn chattering_events_are_named_as_such() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = ball(dir.path(), env!("BOUNCING_BALL_CHATTER_SO"));
    let out = cli_in(dir.path(), &["simulate", fmu.to_str().unwrap()]);
    let err = stderr(&out);
    assert_eq!(code(&out), 1, "{err}");
    assert!(
        err.contains("the event indicators chatter: 1000 state events"),
        "{err}"
    );
    assert!(!err.contains("rows"), "not the row limit: {err}");
    // The same through the Co-Simulation view of the driver (runs use it).
    let fmu = Fmu::open(&fmu).unwrap();
    let md = fmu.description();
    let me = fmu.instantiate_me(&md.co_simulation.model_identifier, &Default::default());
    let mut driver = fmu::host::MeDriver::new(me.unwrap(), Default::default()).unwrap();
    use fmu::host::CoSimulation;
    driver.setup_experiment(None, 0.0, None).unwrap();
    driver.enter_initialization_mode().unwrap();
    driver.exit_initialization_mode().unwrap();
    let e = driver.do_step(0.0, 3.0).unwrap_err().to_string();
    assert!(e.contains("the event indicators chatter"), "{e}");
}

/// The unpack folders `qimpc-fmu-*` in `tmp`.
fn unpack_folders(tmp: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(tmp)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("qimpc-fmu-")
        })
        .collect()
}

#[test]
fn an_fmu_that_exits_inside_do_step_fails_the_run_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let fmu = foreign_fmu(dir.path());
    let csv = dir.path().join("out.csv");
    let out = cli_in(
        &tmp,
        &[
            "simulate",
            fmu.to_str().unwrap(),
            "--start-values",
            "fail_mode=7",
            "fail_time=0.5",
            "--output-file",
            csv.to_str().unwrap(),
        ],
    );
    let err = stderr(&out);
    assert_eq!(code(&out), 1, "{err}");
    assert_eq!(
        err.trim_end(),
        format!("error: {} called exit() inside fmi2DoStep", fmu.display())
    );
    assert!(!csv.exists());
    // _exit left the unpack folder; the next start of any command sweeps it.
    assert_eq!(unpack_folders(&tmp).len(), 1);
    let out = cli_in(&tmp, &["info", fmu.to_str().unwrap()]);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    assert_eq!(unpack_folders(&tmp), Vec::<PathBuf>::new());
}

#[test]
fn a_crash_leaves_an_unpack_folder_that_the_next_run_sweeps() {
    let dir = tempfile::tempdir().unwrap();
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let fmu = foreign_fmu(dir.path());
    let f = fmu.to_str().unwrap();
    let out = cli_in(&tmp, &["simulate", f, "--start-values", "fail_mode=8"]);
    assert_eq!(out.status.code(), None, "killed by SIGSEGV: {out:?}");
    assert_eq!(unpack_folders(&tmp).len(), 1);
    let out = cli_in(&tmp, &["simulate", f, "--stop-time", "0.2"]);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    assert_eq!(unpack_folders(&tmp), Vec::<PathBuf>::new());
}

/// The rows of a result CSV (after the header).
fn rows(csv: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(csv).unwrap();
    text.lines().skip(1).map(str::to_string).collect()
}

#[test]
fn isolated_runs_equal_in_process_ones() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = foreign_fmu(dir.path());
    let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
    let f = fmu.to_str().unwrap();
    let flags = ["--start-values", "k=0.3", "--stop-time", "1"];
    for (csv, isolate) in [(&a, false), (&b, true)] {
        let mut args = vec!["simulate", f, "--output-file", csv.to_str().unwrap()];
        args.extend(flags);
        if isolate {
            args.push("--isolate");
        }
        let out = cli_in(dir.path(), &args);
        assert_eq!(code(&out), 0, "{}", stderr(&out));
    }
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    // Errors of the FMU come back as they are in process.
    let out = cli_in(
        dir.path(),
        &["simulate", f, "--isolate", "--start-values", "nope=1"],
    );
    assert_eq!(code(&out), 2);
    assert!(
        stderr(&out).contains("has no variable \"nope\""),
        "{}",
        stderr(&out)
    );
}

#[test]
fn isolated_crashes_name_the_fmu_the_call_and_the_signal_and_keep_the_rows() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = foreign_fmu(dir.path());
    let f = fmu.to_str().unwrap();
    let good = dir.path().join("good.csv");
    let out = cli_in(
        dir.path(),
        &["simulate", f, "--output-file", good.to_str().unwrap()],
    );
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    let cases = [
        ("8", "killed by SIGSEGV, signal 11"),
        ("9", "killed by SIGABRT, signal 6"),
        ("10", "killed by SIG"),
        ("7", "its process exited with status 1"),
    ];
    for (mode, how) in cases {
        let csv = dir.path().join(format!("crash{mode}.csv"));
        let mode_flag = format!("fail_mode={mode}");
        let out = cli_in(
            dir.path(),
            &[
                "simulate",
                f,
                "--isolate",
                "--start-values",
                &mode_flag,
                "fail_time=0.5",
                "--output-file",
                csv.to_str().unwrap(),
            ],
        );
        let err = stderr(&out);
        assert_eq!(code(&out), 1, "{mode}: {err}");
        assert!(
            err.contains(&format!(
                "error: simulating {f}: {f} crashed inside fmi2DoStep: {how}"
            )),
            "{mode}: {err}"
        );
        // The rows up to t = 0.5, the step that crashed, as the full run has them.
        let kept = rows(&csv);
        assert_eq!(kept.len(), 6, "{mode}: {kept:?}");
        assert_eq!(kept[..], rows(&good)[..6], "{mode}");
        assert!(
            err.contains("the 6 rows recorded before the failure are in"),
            "{err}"
        );
    }
    let out = cli_in(
        dir.path(),
        &["simulate", f, "--isolate", "--interface", "me"],
    );
    assert_eq!(code(&out), 2);
    assert!(stderr(&out).contains("--isolate: runs FMI 2.0 Co-Simulation FMUs only"));
}
