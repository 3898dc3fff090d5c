//! The room FMU end to end: the paper's online algorithm with the `clip` map
//! cannot heat any room above 19.5 degC (clip puts at most 1 W in, and
//! 15 + 0.5 (1 + 8) = 19.5 is where that leaves a room), while `receding`
//! brings all three rooms within 0.1 degC of 22 degC and keeps them there.

mod e2e_support;

use e2e_support::*;

#[test]
fn online_with_clip_never_heats_above_19_5() {
    let dir = tempdir();
    let fmu = plant("room");
    run_ok(&[
        "--fmu",
        s(&fmu),
        "--mode",
        "online",
        "--map",
        "clip",
        "--seeds",
        "2",
        "--out",
        s(dir.path()),
    ]);
    let t = Trajectory::read(dir.path());
    assert_eq!(t.rows.len(), 2 * 201);
    let mut seen = 0;
    for room in ["T1", "T2", "T3"] {
        let temps: Vec<f64> = t.values(room).into_iter().flatten().collect();
        for (seed, run) in temps.chunks(201).enumerate() {
            // T2 and T3 start above 19.5 and cool; from the first value at or
            // below 19.5 on, no room is ever heated above it.
            let first = run.iter().position(|v| *v <= 19.5).expect("reaches 19.5");
            for (k, v) in run.iter().enumerate().skip(first) {
                assert!(*v <= 19.5 + 1e-9, "seed {seed} {room} step {k}: {v} > 19.5");
                seen += 1;
            }
        }
    }
    assert!(seen > 1000);
    for p in ["P1", "P2", "P3"] {
        assert!(
            t.values(p)
                .into_iter()
                .flatten()
                .all(|u| (0.0..=1.0).contains(&u))
        );
    }
}

#[test]
fn receding_settles_every_room_within_0_1_of_22_and_keeps_it() {
    let dir = tempdir();
    let fmu = plant("room");
    run_ok(&[
        "--fmu",
        s(&fmu),
        "--seeds",
        "1",
        "--horizon",
        "5",
        "--iterations",
        "4",
        "--warmup",
        "100",
        "--layers",
        "2",
        "--out",
        s(dir.path()),
    ]);
    let t = Trajectory::read(dir.path());
    assert_eq!(t.rows.len(), 201);
    for room in ["T1", "T2", "T3"] {
        let temps: Vec<f64> = t.values(room).into_iter().flatten().collect();
        let settled = temps
            .iter()
            .rposition(|v| (v - 22.0).abs() >= 0.1)
            .map_or(0, |k| k + 1);
        assert!(
            settled < 40,
            "{room} is within 0.1 of 22 only from step {settled}"
        );
        assert!((temps[200] - 22.0).abs() < 0.1);
    }
    let summary = read_summary(dir.path());
    assert_eq!(summary["per_seed"][0]["bound_violations"], 0);
}
