//! The main job's command line as a user meets it: where results go (a new
//! folder per run under results/<id>/<mode>/, `latest` linked to the newest;
//! `--out` refused when it holds anything unless `--overwrite`, and then only
//! over earlier results), what a rejected run leaves (nothing changed,
//! byte for byte), what Ctrl-C leaves (a readable partial result), the
//! provenance in summary.json, --target changing one state only, the flags
//! of another mode refused, every size limit refused by name with exit 2,
//! non-finite values refused, the lock on a results folder and the sweep of
//! what dead processes left behind.

mod e2e_support;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use e2e_support::*;

/// Small receding settings: a run of a few steps takes well under a second.
const SMALL: [&str; 10] = [
    "--seeds",
    "1",
    "--steps",
    "3",
    "--horizon",
    "2",
    "--iterations",
    "1",
    "--warmup",
    "0",
];

fn room() -> PathBuf {
    plant("room")
}

/// Runs in `cwd` (no --quiet added); asserts the exit code; returns stderr.
fn run_in(cwd: &Path, args: &[&str], code: i32) -> (String, String) {
    let out: Output = Command::new(cosim())
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("running qimpc-cosim");
    let (o, e) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert_eq!(out.status.code(), Some(code), "{args:?}:\n{o}\n{e}");
    (o, e)
}

/// Runs the room with [`SMALL`] and the flags `extra` in `cwd`, quiet,
/// into `out` if given; asserts the exit code; returns stdout and stderr.
fn run_small(cwd: &Path, out: Option<&Path>, extra: &[&str], code: i32) -> (String, String) {
    let fmu = room();
    let mut args = vec!["--fmu", s(&fmu), "-q"];
    if let Some(out) = out {
        args.extend(["--out", s(out)]);
    }
    args.extend(extra);
    args.extend(SMALL);
    run_in(cwd, &args, code)
}

/// Every file under `dir` with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut files = BTreeMap::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            files.extend(snapshot(&p));
        } else {
            files.insert(p.clone(), std::fs::read(&p).unwrap());
        }
    }
    files
}

#[test]
fn modes_write_their_own_folders_and_the_summary_records_provenance() {
    let cwd = tempdir();
    let fmu = room();
    run_small(cwd.path(), None, &[], 0);
    run_in(
        cwd.path(),
        &[
            "--fmu",
            s(&fmu),
            "-q",
            "--mode",
            "online",
            "--steps",
            "3",
            "--seeds",
            "1",
        ],
        0,
    );
    let receding = cwd.path().join("results/room/receding/latest");
    let online = cwd.path().join("results/room/online/latest");
    assert_eq!(Trajectory::read(&receding).rows.len(), 4);
    assert_eq!(Trajectory::read(&online).rows.len(), 4);
    let summary = read_summary(&receding);
    assert_eq!(summary["mode"], "receding");
    let p = &summary["provenance"];
    assert_eq!(p["plant"]["guid"], fmu_guid(&fmu));
    let sha = p["plant"]["sha256"].as_str().unwrap();
    assert_eq!(sha.len(), 64, "{sha}");
    assert!(p["command_line"].as_array().unwrap().len() > 3);
    assert!(p["started"].as_str().unwrap().ends_with('Z'));
    assert!(!p["qimpc_version"].as_str().unwrap().is_empty());
    assert!(!p["git_hash"].as_str().unwrap().is_empty());
    let config = &p["config"];
    assert_eq!(config["receding"]["horizon"], 2, "flags are in the config");
    assert_eq!(config["steps"], 3);
    assert_eq!(
        config["step_size"], 0.1,
        "what the FMU gave is in the config"
    );
    assert_eq!(config["limits"]["qubits"], 20);
    assert_eq!(
        read_summary(&online)["provenance"]["config"]["mode"],
        "online"
    );
}

/// The run folders under `dir` (every entry but `latest`), sorted.
fn run_folders(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "latest")
        .collect();
    names.sort();
    names
}

#[test]
fn two_runs_leave_two_result_sets_and_latest_names_the_second() {
    let cwd = tempdir();
    run_small(cwd.path(), None, &[], 0);
    let modes = cwd.path().join("results/room/receding");
    let first = run_folders(&modes);
    assert_eq!(first.len(), 1, "{first:?}");
    let before = snapshot(&modes.join(&first[0]));
    run_small(cwd.path(), None, &["--map", "clip"], 0);
    let both = run_folders(&modes);
    assert_eq!(
        both.len(),
        2,
        "a second run writes a folder of its own: {both:?}"
    );
    assert_eq!(
        snapshot(&modes.join(&first[0])),
        before,
        "the first set is untouched"
    );
    let second = both.iter().find(|n| **n != first[0]).unwrap();
    assert_eq!(
        std::fs::read_link(modes.join("latest")).unwrap(),
        Path::new(second)
    );
    // What the two runs differ by is in summary.json.
    let a = read_summary(&modes.join(&first[0]));
    let b = read_summary(&modes.join("latest"));
    assert_eq!(a["format"], "qimpc-results");
    assert_eq!(a["version"], 1);
    assert_eq!(
        (&a["settings"]["map"], &b["settings"]["map"]),
        (&"scale".into(), &"clip".into())
    );
    assert_eq!(b["settings"]["run_id"], second.as_str());
    assert_eq!(b["settings"]["seeds"], 1);
    assert_eq!(b["settings"]["shots"], 0);
    assert_eq!(b["settings"]["mode"], "receding");
}

#[test]
fn out_holding_results_is_refused_unless_overwrite() {
    let cwd = tempdir();
    let out = cwd.path().join("out");
    run_small(cwd.path(), Some(&out), &[], 0);
    let before = snapshot(&out);
    let (_, err) = run_small(cwd.path(), Some(&out), &[], 2);
    assert!(
        err.contains(&format!(
            "error: --out: {} holds the results of an earlier run: give --overwrite",
            out.display()
        )),
        "{err}"
    );
    assert_eq!(snapshot(&out), before);
    run_small(cwd.path(), Some(&out), &["--overwrite", "--map", "clip"], 0);
    assert_eq!(read_summary(&out)["settings"]["map"], "clip", "replaced");
    // --overwrite alone, with no --out, is refused by clap.
    let fmu = room();
    let (_, err) = run_in(cwd.path(), &["--fmu", s(&fmu), "--overwrite"], 2);
    assert!(err.contains("--out"), "{err}");
}

#[test]
fn a_foreign_folder_with_a_summary_json_is_refused_even_with_overwrite() {
    let cwd = tempdir();
    let out = cwd.path().join("project");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("summary.json"), "{\"budget\": 12}").unwrap();
    std::fs::write(out.join("notes.md"), "mine").unwrap();
    let before = snapshot(&out);
    let (_, err) = run_small(cwd.path(), Some(&out), &["--overwrite"], 2);
    assert!(err.contains("holds no qimpc results"), "{err}");
    assert_eq!(snapshot(&out), before);
}

#[cfg(unix)]
#[test]
fn a_planted_lock_link_and_a_dangling_out_link_are_refused_by_name() {
    let cwd = tempdir();
    let victim = cwd.path().join("victim.txt");
    std::fs::write(&victim, "precious").unwrap();
    let lock = cwd.path().join(".out.lock");
    std::os::unix::fs::symlink(&victim, &lock).unwrap();
    let out = cwd.path().join("out");
    let (_, err) = run_small(cwd.path(), Some(&out), &[], 2);
    assert!(
        err.contains(&format!("{} is a symbolic link", lock.display())),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    let dangling = cwd.path().join("gone");
    std::os::unix::fs::symlink(cwd.path().join("nowhere"), &dangling).unwrap();
    let (_, err) = run_small(cwd.path(), Some(&dangling), &["--overwrite"], 2);
    assert!(
        err.contains(&format!(
            "{} is a symbolic link to nothing",
            dangling.display()
        )),
        "{err}"
    );
    assert!(
        std::fs::symlink_metadata(&dangling)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(!cwd.path().join("nowhere").exists());
}

#[test]
fn no_target_says_where_a_config_was_looked_for() {
    let cwd = tempdir();
    // The room FMU alone, with no TOML beside it (as models/fmi3/room.fmu).
    let fmu = cwd.path().join("room.fmu");
    std::fs::copy(room(), &fmu).unwrap();
    let (_, err) = run_in(cwd.path(), &["--fmu", s(&fmu), "--mode", "online"], 2);
    assert!(err.contains("error: no target: give --target"), "{err}");
    assert!(
        err.contains(&format!(
            "no config was read (looked for {}: not there): give one with --config FILE",
            cwd.path().join("room.toml").display()
        )),
        "{err}"
    );
    // Given one, the same FMU runs as the room does.
    let config = plant_dir().join("room.toml");
    let fmu_args = ["--fmu", s(&fmu), "--config", s(&config), "-q"];
    let mut args = fmu_args.to_vec();
    args.extend(SMALL);
    run_in(cwd.path(), &args, 0);
}

fn fmu_guid(fmu: &Path) -> String {
    fmu::desc::ModelDescription::read(fmu).unwrap().guid
}

#[test]
fn shots_from_epsilon_and_delta_are_recorded() {
    let cwd = tempdir();
    let out = cwd.path().join("out");
    let flags = ["--epsilon", "0.5", "--delta", "0.05"];
    run_small(cwd.path(), Some(&out), &flags, 0);
    let p = &read_summary(&out)["provenance"];
    // M = ceil(2 ln(2 / 0.05) / 0.5^2) = 30.
    assert_eq!(p["shots"], 30);
    assert_eq!(p["shots_from"]["epsilon"], 0.5);
    assert_eq!(p["config"]["policy"]["shots"], 30);
}

#[test]
fn target_t1_keeps_t2_and_t3_in_the_cost() {
    let cwd = tempdir();
    let fmu = room();
    let out = cwd.path().join("out");
    run_small(cwd.path(), Some(&out), &["--target", "T1=21"], 0);
    let target = &read_summary(&out)["provenance"]["config"]["cost"]["target"];
    assert_eq!(target["T1"], 21.0);
    assert_eq!(target["T2"], 22.0);
    assert_eq!(target["T3"], 22.0);
    // The weights follow the targets: q = 1 for all three.
    let (printed, _) = run_in(
        cwd.path(),
        &["--fmu", s(&fmu), "--target", "T1=21", "--print-config"],
        0,
    );
    let section: Vec<&str> = printed
        .lines()
        .skip_while(|l| *l != "[cost.target]")
        .skip(1)
        .take_while(|l| !l.is_empty())
        .collect();
    assert_eq!(
        section,
        ["T1 = 21.0", "T2 = 22.0", "T3 = 22.0"],
        "{printed}"
    );
}

#[test]
fn print_config_prints_every_section_and_writes_nothing() {
    let cwd = tempdir();
    let fmu = room();
    let (printed, _) = run_in(cwd.path(), &["--fmu", s(&fmu), "--print-config"], 0);
    for want in [
        "id = \"room\"",
        "steps = 200",
        "[policy]",
        "[cost.target]",
        "[optimizer.schedule]",
        "[receding]",
        "[online]",
        "[sensitivity]",
        "[limits]",
        "[bounds.P1]",
    ] {
        assert!(printed.contains(want), "`{want}` missing:\n{printed}");
    }
    assert!(!cwd.path().join("results").exists());
    // It is a config: read back, it resolves to itself.
    let again = cwd.path().join("resolved.toml");
    std::fs::write(&again, &printed).unwrap();
    let (twice, _) = run_in(
        cwd.path(),
        &["--fmu", s(&fmu), "--config", s(&again), "--print-config"],
        0,
    );
    assert_eq!(twice, printed);
}

#[test]
fn a_rejected_run_leaves_the_results_folder_byte_identical() {
    let cwd = tempdir();
    let out = cwd.path().join("out");
    run_small(cwd.path(), Some(&out), &[], 0);
    let before = snapshot(&out);
    assert!(before.len() >= 6, "{:?}", before.keys());
    let rejected: [(&[&str], &str); 5] = [
        (
            &["--param", "method=3"],
            "--param/parameters: method = 3: above the FMU's max = 1 for `method`",
        ),
        (
            &["--param", "R=fast"],
            "--param/parameters: R = fast: \"fast\" is not a Real",
        ),
        (
            &["--param", "T9=1"],
            "--param/parameters: T9 = 1: the FMU has no variable `T9`",
        ),
        (
            &["--layers", "1000000"],
            "--layers 1000000 is above the limit 100",
        ),
        (
            &["--target", "T1=nan"],
            "--target: `nan` (for T1) is not a finite number",
        ),
    ];
    for (extra, message) in rejected {
        let mut extra = extra.to_vec();
        extra.push("--overwrite");
        let (_, err) = run_small(cwd.path(), Some(&out), &extra, 2);
        assert!(
            err.contains(&format!("error: {message}")),
            "{extra:?}: {err}"
        );
        assert_eq!(err.matches("error:").count(), 1, "said once: {err}");
        assert_eq!(snapshot(&out), before, "{extra:?} changed the results");
    }
    let names: Vec<_> = std::fs::read_dir(cwd.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["out"], "nothing left beside the results");
}

#[test]
fn sigint_leaves_a_readable_partial_result_and_exits_130() {
    let cwd = tempdir();
    let fmu = room();
    let out = cwd.path().join("out");
    let mut child = Command::new(cosim())
        .args([
            "--fmu",
            s(&fmu),
            "--steps",
            "5000",
            "--seeds",
            "2",
            "--warmup",
            "0",
        ])
        .args(["--out", s(&out)])
        .current_dir(cwd.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The header line is printed once the handlers are in place.
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    while !line.contains("writing") {
        line.clear();
        assert!(stderr.read_line(&mut line).unwrap() > 0, "no header line");
    }
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut rest).unwrap();
    let result = child.wait_with_output().unwrap();
    assert_eq!(result.status.code(), Some(130), "{rest}");
    assert!(rest.contains("interrupted (SIGINT)"), "{rest}");
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(
        stdout.contains("stopped") && stdout.contains("at step"),
        "{stdout}"
    );
    let summary = read_summary(&out);
    assert_eq!(summary["interrupted"], true);
    let steps = summary["per_seed"][0]["steps_completed"].as_u64().unwrap();
    assert!((1..5000).contains(&steps), "{steps}");
    let t = Trajectory::read(&out);
    assert!(t.rows.iter().all(|r| r.len() == t.header.len()));
    let seed0 = t.rows.iter().filter(|r| r[0] == "0").count() as u64;
    assert_eq!(seed0, steps + 1, "the steps done and the last state");
    for v in t.values("T1").into_iter().flatten() {
        assert!(v.is_finite());
    }
    assert!(out.join("states.svg").exists());
}

#[test]
fn every_size_limit_is_refused_by_name_with_exit_2() {
    let cwd = tempdir();
    let fmu = room();
    let max = usize::MAX.to_string();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["--layers", &max],
            "--layers 18446744073709551615 is above the limit 100",
        ),
        (vec!["--qubits", "25"], "--qubits 25 is above the limit 20"),
        (vec!["--qubits", &max], "is above the limit 20"),
        (
            vec!["--horizon", "1000000"],
            "--horizon 1000000 is above the limit 1000",
        ),
        (
            vec!["--iterations", &max],
            "--iterations 18446744073709551615 is above",
        ),
        (
            vec!["--warmup", "1000000"],
            "--warmup 1000000 is above the limit 100000",
        ),
        (
            vec!["--steps", &max],
            "--steps 18446744073709551615 is above",
        ),
        (
            vec!["--seeds", &max],
            "--seeds 18446744073709551615 is above the limit 1000",
        ),
        (
            vec!["--shots", "1000000000000000000"],
            "--shots 1000000000000000000 is above",
        ),
        (
            vec!["--epsilon", "1e-9", "--delta", "0.05"],
            "--epsilon/--delta 7377758908227871744 is above the limit 10000000",
        ),
        (
            vec!["--mode", "online", "--episodes", &max],
            "--episodes 18446744073709551615 is above the limit 10000",
        ),
        (
            vec!["--qubits", "20", "--seeds", "8"],
            "the run's estimated work: ",
        ),
        (
            vec![
                "--mode",
                "classical",
                "--horizon",
                "100000",
                "--allow-large",
            ],
            "the run's estimated memory: ",
        ),
    ];
    for (extra, message) in cases {
        let mut args = vec!["--fmu", s(&fmu)];
        args.extend(&extra);
        let (_, err) = run_in(cwd.path(), &args, 2);
        assert!(err.contains(message), "{extra:?}: {err}");
        assert!(
            err.contains("[limits]")
                || err.contains("fewer qubits")
                || err.contains("more than this machine's memory"),
            "says how to raise it: {err}"
        );
    }
    // The circuit drawing is never reached with a huge size.
    assert!(!cwd.path().join("results").exists());
    // A raised limit lets the run through.
    let cfg = cwd.path().join("big.toml");
    let base = std::fs::read_to_string(plant_dir().join("room.toml")).unwrap();
    std::fs::write(&cfg, format!("{base}\n[limits]\nlayers = 200\n")).unwrap();
    let out = cwd.path().join("out");
    let mut args = vec![
        "--fmu",
        s(&fmu),
        "-q",
        "--config",
        s(&cfg),
        "--layers",
        "150",
        "--out",
        s(&out),
    ];
    args.extend(SMALL);
    let steps = args.len() - 7;
    args[steps] = "1"; // one step
    run_in(cwd.path(), &args, 0);
    assert_eq!(
        read_summary(&out)["provenance"]["config"]["policy"]["layers"],
        150
    );
}

#[test]
fn a_config_that_never_ends_is_refused() {
    let cwd = tempdir();
    let fmu = room();
    let (_, err) = run_in(cwd.path(), &["--fmu", s(&fmu), "--config", "/dev/zero"], 2);
    assert!(
        err.contains("error: cannot read /dev/zero: larger than 1048576 bytes"),
        "{err}"
    );
}

#[test]
fn flags_of_another_mode_and_bad_values_are_refused() {
    let cwd = tempdir();
    let fmu = room();
    let cases: [(&[&str], &str); 6] = [
        (
            &["--mode", "online", "--horizon", "5"],
            "error: --horizon does nothing in online mode",
        ),
        (
            &["--mode", "online", "--iterations", "5"],
            "error: --iterations does nothing in online mode",
        ),
        (
            &["--episodes", "3"],
            "error: --episodes does nothing in receding mode",
        ),
        (
            &["--mode", "classical", "--lr", "0.1"],
            "error: --lr does nothing in classical mode",
        ),
        (&["--lr", "-1"], "error: --lr: -1 is not a learning rate"),
        (
            &["--target", "T1=1e309"],
            "error: --target: `1e309` (for T1) is not a finite number",
        ),
    ];
    for (extra, message) in cases {
        let mut args = vec!["--fmu", s(&fmu)];
        args.extend_from_slice(extra);
        let (_, err) = run_in(cwd.path(), &args, 2);
        assert!(err.contains(message), "{extra:?}: {err}");
    }
}

#[test]
fn classical_runs_one_seed_by_default() {
    let cwd = tempdir();
    let fmu = room();
    let out = cwd.path().join("out");
    run_in(
        cwd.path(),
        &[
            "--fmu",
            s(&fmu),
            "-q",
            "--mode",
            "classical",
            "--steps",
            "2",
            "--horizon",
            "3",
            "--out",
            s(&out),
        ],
        0,
    );
    assert_eq!(read_summary(&out)["seeds"], 1, "room.toml says 5");
}

#[test]
fn a_bad_target_in_a_toml_names_the_file_and_line() {
    let cwd = tempdir();
    let fmu = room();
    let cfg = cwd.path().join("mine.toml");
    let base = std::fs::read_to_string(plant_dir().join("room.toml")).unwrap();
    let text = base.replace("T3 = 22.0 }", "T3 = 22.0, T4 = 1.0 }");
    assert_ne!(
        text, base,
        "room.toml's target line changed: update the test"
    );
    std::fs::write(&cfg, &text).unwrap();
    let line = text.lines().position(|l| l.contains("T4 = 1.0")).unwrap() + 1;
    let (_, err) = run_in(cwd.path(), &["--fmu", s(&fmu), "--config", s(&cfg)], 2);
    assert!(
        err.contains(&format!(
            "error: {}:{line}: cost.target: `T4` is not one of the states",
            cfg.display()
        )),
        "{err}"
    );
    assert!(!err.contains("--target"), "{err}");
}

#[test]
fn ids_that_are_not_plain_names_are_refused() {
    let cwd = tempdir();
    let fmu = room();
    for id in ["../escape", "/tmp/abs", ".hidden", "a/b"] {
        let cfg = cwd.path().join("x.toml");
        let base = std::fs::read_to_string(plant_dir().join("room.toml")).unwrap();
        let text = base.replace("id = \"room\"", &format!("id = \"{id}\""));
        assert_ne!(text, base);
        std::fs::write(&cfg, text).unwrap();
        let (_, err) = run_in(cwd.path(), &["--fmu", s(&fmu), "--config", s(&cfg)], 2);
        assert!(
            err.contains("id: `") && err.contains("is not a plain name"),
            "{err}"
        );
    }
    assert!(!cwd.path().join("escape").exists() && !cwd.path().join("results").exists());
}

#[test]
fn a_non_finite_start_value_of_an_fmu_input_is_refused() {
    let cwd = tempdir();
    let folder = cwd.path().join("room_inf");
    let mut zip = zip::ZipArchive::new(std::fs::File::open(room()).unwrap()).unwrap();
    zip.extract(&folder).unwrap();
    let md = folder.join("modelDescription.xml");
    let xml = std::fs::read_to_string(&md).unwrap();
    let edited = xml.replacen(
        "min=\"0\" max=\"10\" start=\"0\"",
        "min=\"0\" max=\"10\" start=\"INF\"",
        1,
    );
    assert_ne!(edited, xml);
    std::fs::write(&md, edited).unwrap();
    let cfg = plant_dir().join("room.toml");
    let (_, err) = run_in(cwd.path(), &["--fmu", s(&folder), "--config", s(&cfg)], 2);
    assert!(
        err.contains("error: the FMU declares a start value of `P1` that is not finite (inf)"),
        "{err}"
    );
}

#[test]
fn out_on_a_file_or_a_foreign_folder_is_refused() {
    let cwd = tempdir();
    let fmu = room();
    let file = cwd.path().join("notes.txt");
    std::fs::write(&file, "mine").unwrap();
    let (_, err) = run_in(cwd.path(), &["--fmu", s(&fmu), "--out", s(&file)], 2);
    assert!(err.contains("is a file, not a folder"), "{err}");
    let (_, err) = run_in(cwd.path(), &["--fmu", s(&fmu), "--out", s(cwd.path())], 2);
    assert!(err.contains("holds no qimpc results"), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "mine");
}

/// Starts a long run writing `out`; returns once it holds the lock (its
/// header line is printed after that).
fn start_long_run(
    cwd: &Path,
    out: &Path,
) -> (std::process::Child, BufReader<std::process::ChildStderr>) {
    let mut child = Command::new(cosim())
        .args([
            "--fmu",
            s(&room()),
            "--steps",
            "5000",
            "--seeds",
            "2",
            "--warmup",
            "0",
        ])
        .args(["--out", s(out)])
        .current_dir(cwd)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    while !line.contains("writing") {
        line.clear();
        assert!(stderr.read_line(&mut line).unwrap() > 0, "no header line");
    }
    (child, stderr)
}

fn interrupt(child: &std::process::Child) {
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

#[test]
fn a_second_writer_is_refused_and_stale_leftovers_are_swept() {
    let cwd = tempdir();
    let fmu = room();
    let out = cwd.path().join("out");
    let mut args = vec!["--fmu", s(&fmu), "-q", "--out", s(&out), "--overwrite"];
    args.extend(SMALL);
    let (first, _stderr) = start_long_run(cwd.path(), &out);
    let first_pid = first.id();
    let (_, err) = run_in(cwd.path(), &args, 2);
    interrupt(&first);
    let done = first.wait_with_output().unwrap();
    assert!(
        err.contains(&format!(
            "is being written by another qimpc-cosim (pid {first_pid},"
        )),
        "{err}"
    );
    assert_eq!(done.status.code(), Some(130));
    assert_eq!(
        read_summary(&out)["interrupted"],
        true,
        "the first run's set"
    );
    // What a dead process left: its staging folder and FMU unpack folder.
    let dead = i32::MAX.to_string();
    let staging = cwd.path().join(format!(".out.{dead}.tmp"));
    std::fs::create_dir_all(&staging).unwrap();
    let tmp = cwd.path().join("tmp");
    let unpack = tmp.join(format!("qimpc-fmu-{dead}-x"));
    std::fs::create_dir_all(&unpack).unwrap();
    let status = Command::new(cosim())
        .args(&args)
        .env("TMPDIR", &tmp)
        .status()
        .unwrap();
    assert!(status.success());
    assert!(!staging.exists() && !unpack.exists());
    assert_eq!(
        std::fs::read_dir(&tmp).unwrap().count(),
        0,
        "the run's own unpack folder is removed too"
    );
    assert_eq!(read_summary(&out)["interrupted"], false, "the new set");
}

#[test]
fn flags_for_a_foreign_fmu_reach_the_configuration() {
    let cwd = tempdir();
    let fmu = room();
    let (printed, _) = run_in(
        cwd.path(),
        &[
            "--fmu",
            s(&fmu),
            "--print-config",
            "--bounds",
            "P1=1:5",
            "--weights",
            "T2=3,P3=0.5",
            "--rate-weights",
            "P1=0.25",
            "--comfort",
            "T3=21:23",
            "--step-size",
            "0.2",
        ],
        0,
    );
    let section = |name: &str| -> Vec<String> {
        printed
            .lines()
            .skip_while(|l| *l != name)
            .skip(1)
            .take_while(|l| !l.is_empty())
            .map(str::to_string)
            .collect()
    };
    assert_eq!(
        section("[bounds.P1]"),
        ["min = 1.0", "max = 5.0"],
        "{printed}"
    );
    assert_eq!(section("[cost.state_weights]"), ["T2 = 3.0"]);
    assert!(section("[cost.control_weights]").contains(&"P3 = 0.5".to_string()));
    assert_eq!(section("[cost.rate_weights]")[0], "P1 = 0.25");
    assert_eq!(section("[cost.comfort.T3]"), ["min = 21.0", "max = 23.0"]);
    assert!(printed.contains("step_size = 0.2\n"), "{printed}");
    // The FMU's stop time (20 s) in steps of 0.2 s.
    assert!(printed.contains("steps = 100\n"), "{printed}");
    let (_, err) = run_in(cwd.path(), &["--fmu", s(&fmu), "--weights", "Q=1"], 2);
    assert!(
        err.contains("--weights: `Q` is neither a Real output (state) nor a Real input"),
        "{err}"
    );
}
