//! Shared helpers of the `e2e_*` tests: the plant FMUs (built once per test
//! process), the `qimpc-cosim` binary, and reading `trajectory.csv` back.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use qimpc_integration::workspace_root;

/// The five plant FMUs with their experiment TOMLs beside them, built and
/// packaged once per test process.
pub fn plant_dir() -> &'static Path {
    qimpc_integration::fmus()
}

/// `<plant_dir>/<id>.fmu`.
pub fn plant(id: &str) -> PathBuf {
    plant_dir().join(format!("{id}.fmu"))
}

/// The ids of the five plants.
pub const PLANTS: [&str; 5] = qimpc_integration::PLANTS;

/// The `qimpc-cosim` binary that `cargo test --workspace` built beside this
/// test executable (target/<profile>/qimpc-cosim).
pub fn cosim() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap();
    let bin = dir.join(format!("qimpc-cosim{}", std::env::consts::EXE_SUFFIX));
    let hint = "run the tests with `cargo test --workspace`, or `cargo build -p qimpc` first";
    let built = std::fs::metadata(&bin)
        .and_then(|m| m.modified())
        .unwrap_or_else(|_| panic!("{} not found: {hint}", bin.display()));
    if let Some(newer) =
        newest_source(&workspace_root().join("controller/src")).filter(|(t, _)| *t > built)
    {
        panic!(
            "{} is older than {}: {hint}",
            bin.display(),
            newer.1.display()
        );
    }
    bin
}

/// The most recently modified file under `dir`.
fn newest_source(dir: &Path) -> Option<(std::time::SystemTime, PathBuf)> {
    let mut newest: Option<(std::time::SystemTime, PathBuf)> = None;
    for entry in std::fs::read_dir(dir).ok()?.flatten() {
        let path = entry.path();
        let candidate = if path.is_dir() {
            newest_source(&path)
        } else {
            entry
                .metadata()
                .and_then(|m| m.modified())
                .ok()
                .map(|t| (t, path))
        };
        if let Some(c) = candidate
            && newest.as_ref().is_none_or(|n| c.0 > n.0)
        {
            newest = Some(c);
        }
    }
    newest
}

/// Runs `qimpc-cosim` with `args`.
pub fn run(args: &[&str]) -> Output {
    Command::new(cosim())
        .args(args)
        .arg("--quiet")
        .output()
        .expect("running qimpc-cosim")
}

/// Runs, asserts the exit status `code`, and returns stderr.
pub fn run_code(args: &[&str], code: i32) -> String {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(code),
        "{args:?}:\n{}\n{err}",
        String::from_utf8_lossy(&out.stdout)
    );
    err
}

/// Runs and asserts success, returning stdout.
pub fn run_ok(args: &[&str]) -> String {
    let out = run(args);
    assert!(
        out.status.success(),
        "qimpc-cosim {args:?} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// `trajectory.csv` read back: the header and the rows as strings.
pub struct Trajectory {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Trajectory {
    pub fn read(dir: &Path) -> Self {
        let text = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
        let mut lines = text.lines();
        let header = lines
            .next()
            .unwrap()
            .split(',')
            .map(str::to_string)
            .collect();
        let rows = lines
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect();
        Self { header, rows }
    }

    pub fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header))
    }

    /// The values of a column (None where the field is empty).
    pub fn values(&self, name: &str) -> Vec<Option<f64>> {
        let c = self.col(name);
        self.rows
            .iter()
            .map(|r| (!r[c].is_empty()).then(|| r[c].parse().unwrap()))
            .collect()
    }
}

/// `summary.json` as JSON.
pub fn read_summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The (min, max) of each Real input of the FMU.
pub fn input_bounds(fmu: &Path) -> Vec<(String, f64, f64)> {
    let md = fmu::desc::ModelDescription::read(fmu).unwrap();
    md.variables_with(fmu::desc::Causality::Input)
        .filter(|v| v.ty == fmu::desc::VarType::Real)
        .map(|v| (v.name.clone(), v.min.unwrap(), v.max.unwrap()))
        .collect()
}

/// A fresh temporary folder.
pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

/// The path as a &str.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Runs `qimpc-cosim cosim ssp --scheme scheme --stop-time stop
/// --step-size h --output-file out` and reads the CSV back: the header and
/// the rows of f64.
pub fn cosim_csv(
    ssp: &Path,
    scheme: &str,
    stop: &str,
    h: &str,
    out: &Path,
) -> (Vec<String>, Vec<Vec<f64>>) {
    run_ok(&[
        "cosim",
        s(ssp),
        "--scheme",
        scheme,
        "--stop-time",
        stop,
        "--step-size",
        h,
        "--output-file",
        s(out),
    ]);
    qimpc_integration::ssp_check::read_csv(&std::fs::read_to_string(out).unwrap())
}

/// Trains plant `id` online for `steps` steps (one seed) into `dir/train`;
/// returns that run folder (its `policy.json` is the trained policy).
pub fn train_online(dir: &Path, id: &str, steps: usize) -> PathBuf {
    let out = dir.join("train");
    let fmu = plant(id);
    run_code(
        &[
            "--fmu",
            s(&fmu),
            "--mode",
            "online",
            "--seeds",
            "1",
            "--steps",
            &steps.to_string(),
            "--out",
            s(&out),
        ],
        0,
    );
    out
}

/// `export-system --plant plant --controller ctrl -o dir/<id>_loop.ssp`;
/// returns the archive.
pub fn loop_archive(dir: &Path, id: &str, plant: &Path, ctrl: &Path) -> PathBuf {
    let ssp = dir.join(format!("{id}_loop.ssp"));
    run_ok(&[
        "export-system",
        "--plant",
        s(plant),
        "--controller",
        s(ctrl),
        "-o",
        s(&ssp),
    ]);
    ssp
}

/// The names under `key` (`states`, `controls`) of the policy file `policy`.
pub fn policy_names(policy: &Path, key: &str) -> Vec<String> {
    let pf: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(policy).unwrap()).unwrap();
    pf[key]
        .as_array()
        .unwrap_or_else(|| panic!("{}: no `{key}`", policy.display()))
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect()
}

/// Asserts the `plant.<name>` columns of a `cosim` CSV (`header`, `rows`)
/// equal trajectory `t` to `tol` in every state of `policy` at steps
/// 0..=n and every control at steps 0..n (`what` names `t` in failures);
/// returns the largest difference and the largest move of a column from
/// its first row.
pub fn assert_loop_equals(
    id: &str,
    (header, rows): (&[String], &[Vec<f64>]),
    t: &Trajectory,
    policy: &Path,
    n: usize,
    tol: f64,
    what: &str,
) -> (f64, f64) {
    let (mut worst, mut moved) = (0.0f64, 0.0f64);
    for (names, steps) in [
        (policy_names(policy, "states"), n + 1),
        (policy_names(policy, "controls"), n),
    ] {
        for name in &names {
            let ours = t.values(name);
            let c = qimpc_integration::ssp_check::col(header, &format!("plant.{name}"));
            for k in 0..steps {
                let e = ours[k].unwrap_or_else(|| panic!("{id}: {name} at step {k} missing"));
                let diff = (rows[k][c] - e).abs();
                worst = worst.max(diff);
                moved = moved.max((rows[k][c] - rows[0][c]).abs());
                assert!(
                    diff <= tol,
                    "{id}: {name} at step {k}: cosim {} {what} {e}",
                    rows[k][c]
                );
            }
        }
    }
    (worst, moved)
}

/// Short receding settings, so that the tests stay fast.
pub const RECEDING: &str = "[receding]\nhorizon = 3\niterations = 2\nwarmup_iterations = 3\n";

/// The room's two controllers from one short training: (policy kind,
/// receding kind), each exported and unpacked; and the policy file.
pub fn controllers(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let policy = train_online(dir, "room", 2).join("policy.json");
    let room = plant("room");
    let text =
        std::fs::read_to_string(qimpc_integration::workspace_root().join("models/room.toml"))
            .unwrap();
    let head = &text[..text.find("[receding]").expect("a [receding] section")];
    let cfg = dir.join("room.toml");
    std::fs::write(&cfg, format!("{head}{RECEDING}")).unwrap();
    let lib = qimpc_integration::controller_library();
    let mut out = Vec::new();
    for kind in ["policy", "receding"] {
        let fmu = dir.join(format!("room_{kind}.fmu"));
        let mut args = vec![
            "export-controller",
            "--kind",
            kind,
            "--policy",
            s(&policy),
            "--plant",
            s(&room),
            "--library",
            s(&lib),
            "-o",
            s(&fmu),
        ];
        if kind == "receding" {
            args.extend(["--config", s(&cfg)]);
        }
        run_ok(&args);
        let unpacked = dir.join(kind);
        let mut zip = zip::ZipArchive::new(std::fs::File::open(&fmu).unwrap()).unwrap();
        zip.extract(&unpacked).unwrap();
        out.push(unpacked);
    }
    let receding = out.pop().unwrap();
    (out.pop().unwrap(), receding, policy)
}
