//! `qimpc-cosim info` and `simulate` on a Model Exchange FMU (the C
//! bouncing ball of tests/fixtures/me_fmu): the interface and solver flags,
//! and the refusals, as a user meets them.

mod e2e_support;
mod host_support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use e2e_support::cosim;
use host_support::{Entry, write_zip};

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

fn cli(args: &[&str]) -> Output {
    Command::new(cosim()).args(args).output().unwrap()
}

fn code(out: &Output) -> i32 {
    out.status.code().unwrap_or(-1)
}

#[test]
fn info_shows_the_model_exchange_interface() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = ball(dir.path(), env!("BOUNCING_BALL_SO"));
    let out = cli(&["info", fmu.to_str().unwrap()]);
    assert_eq!(code(&out), 0, "{out:?}");
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("FMI Type           Model Exchange\n"),
        "{text}"
    );
    assert!(text.contains("\nModel Exchange\n"), "{text}");
    assert!(!text.contains("\nCo-Simulation\n"), "{text}");
    assert!(text.contains("Event Indicators   1"), "{text}");
}

#[test]
fn simulate_integrates_the_ball_with_each_solver() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = ball(dir.path(), env!("BOUNCING_BALL_SO"));
    for solver in ["euler", "tsit45", "bdf", "esdirk34"] {
        let csv = dir.path().join(format!("{solver}.csv"));
        let out = cli(&[
            "simulate",
            fmu.to_str().unwrap(),
            "--solver",
            solver,
            "--relative-tolerance",
            "1e-8",
            "--step",
            "0.01",
            "--stop-time",
            "1",
            "--output-file",
            csv.to_str().unwrap(),
        ]);
        assert_eq!(code(&out), 0, "{solver}: {out:?}");
        let text = std::fs::read_to_string(&csv).unwrap();
        let header = text.lines().next().unwrap();
        assert_eq!(header, "\"time\",\"h\",\"v\",\"bounces\"", "{solver}");
        // The first bounce (t = 0.4515 s) happened, the second (1.0837 s)
        // not yet: bounces is 1, the ball falls again above the floor.
        let last: Vec<f64> = text
            .lines()
            .last()
            .unwrap()
            .split(',')
            .map(|x| x.parse().unwrap())
            .collect();
        assert_eq!(last[0], 1.0, "{solver}");
        assert_eq!(last[3], 1.0, "{solver}: one bounce by t = 1 s: {last:?}");
        assert!(last[1] > 0.0 && last[2] < 0.0, "{solver}: {last:?}");
    }
}

#[test]
fn model_exchange_refusals_name_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = ball(dir.path(), env!("BOUNCING_BALL_SO"));
    let f = fmu.to_str().unwrap();
    let cases: [(&[&str], i32, &str); 4] = [
        (&["--interface", "cs"], 2, "--interface: "),
        (
            &["--relative-tolerance", "0"],
            2,
            "--relative-tolerance: 0 is not in (0, 1)",
        ),
        (
            &["--solver", "rk9"],
            2,
            "possible values: euler, tsit45, bdf, esdirk34",
        ),
        (&["--interface", "xx"], 2, "possible values: cs, me"),
    ];
    for (flags, want_code, want) in cases {
        let mut args = vec!["simulate", f];
        args.extend(flags);
        let out = cli(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(code(&out), want_code, "{flags:?}: {err}");
        assert!(err.contains(want), "{flags:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn an_event_loop_that_never_settles_fails_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = ball(dir.path(), env!("BOUNCING_BALL_FOREVER_SO"));
    let out = cli(&["simulate", fmu.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(code(&out), 1, "{err}");
    assert!(
        err.contains("error: simulating") && err.contains("the event iteration did not settle"),
        "{err}"
    );
}
