//! Warnings on a run's stderr: each plant in each mode (one seed, a few
//! steps) says at most once per input per FMU instance that an input was
//! saturated, and repeats no warning line. Before the finite differences
//! stayed inside the bounds and the flag left the FMU state, a probe at an
//! active bound made the FMU warn again after every restored state.

mod e2e_support;

use std::collections::HashMap;
use std::process::Command;

use e2e_support::*;

#[test]
fn every_plant_in_every_mode_warns_at_most_once_per_input_and_instance() {
    for id in PLANTS {
        for (mode, map) in [
            ("online", "clip"),
            ("online", "scale"),
            ("receding", "scale"),
            ("classical", "scale"),
        ] {
            let dir = tempdir();
            let fmu = plant(id);
            let mut args = vec![
                "--fmu",
                s(&fmu),
                "--mode",
                mode,
                "--steps",
                "8",
                "--seeds",
                "1",
                "--out",
                s(dir.path()),
            ];
            // Only the flags each mode uses: the CLI refuses the others.
            if mode != "classical" {
                args.extend(["--map", map]);
            }
            if mode != "online" {
                args.extend(["--horizon", "5"]);
            }
            if mode == "receding" {
                args.extend(["--iterations", "2", "--warmup", "0"]);
            }
            // Not --quiet: the warnings are what is under test.
            let out = Command::new(cosim()).args(&args).output().unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(out.status.success(), "{id} {mode} {map}: {stderr}");
            let mut saturations: HashMap<(String, String), usize> = HashMap::new();
            let mut lines: HashMap<&str, usize> = HashMap::new();
            for line in stderr.lines().filter(|l| l.starts_with("warning:")) {
                *lines.entry(line).or_default() += 1;
                if line.contains("saturated to") {
                    let instance = line["warning: ".len()..].split(' ').next().unwrap();
                    let input = line.split('`').nth(1).expect("input name in backquotes");
                    *saturations
                        .entry((instance.to_string(), input.to_string()))
                        .or_default() += 1;
                }
            }
            for ((instance, input), n) in &saturations {
                assert_eq!(
                    *n, 1,
                    "{id} {mode} {map}: {instance} warned {n}x about {input}:\n{stderr}"
                );
            }
            for (line, n) in lines {
                assert_eq!(n, 1, "{id} {mode} {map}: repeated {n}x: {line}");
            }
        }
    }
}
