//! The tracking FMU end to end: `receding` ends within 0.05 of the target
//! (0.6, -0.4, 0.8), in every seed.

mod e2e_support;

use e2e_support::*;

#[test]
fn receding_ends_within_0_05_of_the_target() {
    let dir = tempdir();
    let fmu = plant("tracking");
    run_ok(&[
        "--fmu",
        s(&fmu),
        "--seeds",
        "2",
        "--qubits",
        "3",
        "--horizon",
        "5",
        "--iterations",
        "5",
        "--warmup",
        "0",
        "--layers",
        "2",
        "--out",
        s(dir.path()),
    ]);
    let t = Trajectory::read(dir.path());
    assert_eq!(t.rows.len(), 2 * 51);
    for seed in 0..2 {
        let last = 51 * seed + 50;
        let x: Vec<f64> = ["x1", "x2", "x3"]
            .iter()
            .map(|n| t.values(n)[last].unwrap())
            .collect();
        let err = ((x[0] - 0.6).powi(2) + (x[1] + 0.4).powi(2) + (x[2] - 0.8).powi(2)).sqrt();
        assert!(err < 0.05, "seed {seed}: x_T = {x:?}, error {err}");
    }
    let summary = read_summary(dir.path());
    assert!(summary["stats"]["final_error"]["mean"].as_f64().unwrap() < 0.05);
}
