//! The scalable policy designs end to end on the `building8` FMU: a short
//! receding run per design writes a policy that names its design, a
//! circuit.txt that draws it, and `evaluate` runs the saved policy frozen to
//! the same closed loop as `--iterations 0` from it (the loops dispatch on
//! the design, policy.json carries it).

mod e2e_support;

use std::path::Path;

use e2e_support::*;

fn config(dir: &Path, design: &str) -> std::path::PathBuf {
    let base = std::fs::read_to_string(plant_dir().join("building8.toml")).unwrap();
    let mut out = String::new();
    let mut in_policy = false;
    for line in base.lines() {
        if line.starts_with('[') {
            in_policy = line.starts_with("[policy]");
            out.push_str(line);
            out.push('\n');
            if in_policy {
                out.push_str(design);
            }
            continue;
        }
        let key = line.split('=').next().unwrap_or("").trim();
        if !(in_policy && ["design", "qubits", "layers"].contains(&key)) {
            out.push_str(line);
            out.push('\n');
        }
    }
    let path = dir.join("building8.toml");
    std::fs::write(&path, out).unwrap();
    path
}

#[test]
fn each_design_trains_saves_draws_and_evaluates_frozen() {
    let fmu = plant("building8");
    for (design, lines, caption, params) in [
        (
            "amplitude",
            "design = \"amplitude\"\nlayers = 2\n",
            "amplitude-encoded",
            3 * 4 * 2,
        ),
        (
            "blocks",
            "design = \"blocks\"\nblock = 4\nhalo = 1\nlayers = 1\n",
            "block-local",
            2 * 3 * 6,
        ),
    ] {
        let tmp = tempdir();
        let cfg = config(tmp.path(), lines);
        let out = tmp.path().join("run");
        let short = ["--steps", "4", "--seeds", "1"];
        let mut args = vec!["--fmu", s(&fmu), "--config", s(&cfg)];
        args.extend(short);
        args.extend(["--iterations", "2", "--warmup", "5", "--out", s(&out)]);
        run_code(&args, 0);
        let summary = read_summary(&out);
        let j = summary["stats"]["j_cl"]["mean"].as_f64().unwrap();
        assert!(j.is_finite() && j > 0.0, "{design}: J_cl {j}");
        let doc: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("policy.json")).unwrap())
                .unwrap();
        assert_eq!(doc["vqc"]["design"], design);
        assert_eq!(
            doc["parameters"].as_array().unwrap().len(),
            params,
            "{design}"
        );
        let drawing = std::fs::read_to_string(out.join("circuit.txt")).unwrap();
        assert!(
            drawing.contains(caption) && drawing.contains("Rot("),
            "{design}:\n{drawing}"
        );

        let policy = out.join("policy.json");
        let eval = tmp.path().join("eval");
        run_code(
            &[
                "evaluate",
                "--policy",
                s(&policy),
                "--fmu",
                s(&fmu),
                "--steps",
                "4",
                "--out",
                s(&eval),
            ],
            0,
        );
        let frozen = tmp.path().join("frozen");
        let mut args = vec![
            "--fmu",
            s(&fmu),
            "--config",
            s(&cfg),
            "--init-policy",
            s(&policy),
        ];
        args.extend(short);
        args.extend(["--iterations", "0", "--warmup", "0", "--out", s(&frozen)]);
        run_code(&args, 0);
        let rows = |d: &Path| {
            let t = Trajectory::read(d);
            let end = t.col("stage_cost");
            t.rows
                .iter()
                .map(|r| r[..=end].to_vec())
                .collect::<Vec<_>>()
        };
        assert_eq!(
            rows(&eval),
            rows(&frozen),
            "{design}: evaluate = receding --iterations 0"
        );
    }
}
