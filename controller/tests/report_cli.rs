//! `qimpc-cosim report` end to end on a small selection (one plant, two
//! modes, two seeds, the closed-form plants so that no FMU build is needed):
//! it writes the table, the JSON and the plots, and regenerating gives the
//! same figures (same seeds, same runs).

use std::path::Path;
use std::process::Command;

fn report(out: &Path) -> serde_json::Value {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let status = Command::new(env!("CARGO_BIN_EXE_qimpc-cosim"))
        .args(["report", "--plants", "euler", "--seeds", "2"])
        .args([
            "--experiments",
            "vehicle",
            "--modes",
            "online+clip,classical",
        ])
        .arg("--models")
        .arg(root.join("models"))
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let json = std::fs::read_to_string(out.join("report.json")).unwrap();
    serde_json::from_str(&json).unwrap()
}

#[test]
fn report_writes_table_json_and_plots_and_repeats() {
    let dir = std::env::temp_dir().join(format!("qimpc-report-test-{}", std::process::id()));
    let (a, b) = (dir.join("a"), dir.join("b"));
    let ja = report(&a);
    let jb = report(&b);
    let rows = ja["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["mode"], "online+clip");
    assert_eq!(rows[1]["mode"], "classical");
    for (ra, rb) in rows.iter().zip(jb["rows"].as_array().unwrap()) {
        assert_eq!(ra["bound_violations"], 0);
        assert_eq!(ra["seeds"].as_array().unwrap().len(), 2);
        for (sa, sb) in ra["seeds"]
            .as_array()
            .unwrap()
            .iter()
            .zip(rb["seeds"].as_array().unwrap())
        {
            assert_eq!(sa["j_cl"], sb["j_cl"], "same seed, same run");
            assert_eq!(sa["final_error"], sb["final_error"]);
            assert_eq!(sa["steps"], 60);
        }
    }
    // The classical J_cl at the config's horizon (N = 10): the CasADi reference.
    let j = rows[1]["j_cl"]["mean"].as_f64().unwrap();
    assert!((j - 2.33180).abs() / 2.33180 < 0.01, "{j}");
    let md = std::fs::read_to_string(a.join("README.md")).unwrap();
    assert!(md.contains("| vehicle | classical (N = 10) |"), "{md}");
    let svg = std::fs::read_to_string(a.join("vehicle.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("classical: J_cl"),
        "{}",
        &svg[..200.min(svg.len())]
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn unknown_experiment_is_a_named_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_qimpc-cosim"))
        .args([
            "report",
            "--plants",
            "euler",
            "--experiments",
            "nope",
            "--out",
        ])
        .arg(std::env::temp_dir().join("qimpc-report-never"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("error: --experiments: no experiment `nope`"),
        "{err}"
    );
}
