//! `qimpc-cosim --fmu` on each of the five plant FMUs, with small settings:
//! every applied control is inside the FMU input's [min, max] (read back
//! from trajectory.csv), the run is complete, and the same seeds give a
//! byte-identical trajectory.csv.

mod e2e_support;

use e2e_support::*;

fn check_bounds(id: &str, dir: &std::path::Path, steps: usize, seeds: usize) {
    let t = Trajectory::read(dir);
    assert_eq!(t.rows.len(), seeds * (steps + 1), "{id}: rows");
    let mut checked = 0;
    for (name, lo, hi) in input_bounds(&plant(id)) {
        for v in t.values(&name).into_iter().flatten() {
            assert!(
                v >= lo && v <= hi,
                "{id}: {name} = {v} outside [{lo}, {hi}]"
            );
            checked += 1;
        }
    }
    assert!(checked >= seeds * steps, "{id}: {checked} controls checked");
    let summary = read_summary(dir);
    assert_eq!(summary["failed"], false, "{id}: the summary says failed");
    assert_eq!(summary["stats"]["bound_violations"]["mean"], 0.0, "{id}");
}

#[test]
fn every_plant_keeps_its_controls_inside_the_bounds_in_every_mode() {
    for id in PLANTS {
        for (mode, map) in [
            ("online", "clip"),
            ("online", "scale"),
            ("receding", "scale"),
        ] {
            let dir = tempdir();
            let fmu = plant(id);
            let mut args = vec![
                "--fmu",
                s(&fmu),
                "--mode",
                mode,
                "--map",
                map,
                "--steps",
                "12",
                "--seeds",
                "2",
                "--layers",
                "2",
                "--qubits",
                "4",
                "--out",
                s(dir.path()),
            ];
            if mode == "receding" {
                // Refused in online mode, which does not use them.
                args.extend(["--horizon", "3", "--iterations", "2", "--warmup", "0"]);
            }
            run_ok(&args);
            check_bounds(id, dir.path(), 12, 2);
        }
    }
}

#[test]
fn the_same_seeds_give_a_byte_identical_trajectory() {
    for (id, extra) in [("room", &[][..]), ("pendulum", &["--shots", "200"][..])] {
        let fmu = plant(id);
        let runs: Vec<Vec<u8>> = (0..2)
            .map(|_| {
                let dir = tempdir();
                let mut args = vec![
                    "--fmu",
                    s(&fmu),
                    "--steps",
                    "15",
                    "--seeds",
                    "3",
                    "--horizon",
                    "3",
                    "--iterations",
                    "2",
                    "--warmup",
                    "0",
                    "--layers",
                    "2",
                    "--out",
                    s(dir.path()),
                ];
                args.extend_from_slice(extra);
                run_ok(&args);
                std::fs::read(dir.path().join("trajectory.csv")).unwrap()
            })
            .collect();
        assert_eq!(
            runs[0], runs[1],
            "{id}: trajectory.csv differs between two runs"
        );
        let text = String::from_utf8(runs[0].clone()).unwrap();
        let seed0: Vec<&str> = text.lines().filter(|l| l.starts_with("0,")).collect();
        let seed1: Vec<&str> = text.lines().filter(|l| l.starts_with("1,")).collect();
        assert_eq!(seed0.len(), 16);
        assert_ne!(
            seed0[3][2..],
            seed1[3][2..],
            "{id}: seeds 0 and 1 should differ"
        );
    }
}
