//! The repository stands on its own: no file of it points at the `shared`
//! folder the project was started from (a user clones the repository
//! alone), the data and documents that replaced it are there, every
//! relative link of its Markdown files names a file that exists, and every
//! shell command of the README runs as written (or, for the few listed in
//! [`EXCLUDED`] with their reason, is checked as far as it can be without
//! running it).

use std::path::{Path, PathBuf};

use qimpc_integration::{golden_dir, workspace_root};

/// Folders that are built, installed or written by runs, not part of a clone.
const NOT_SOURCE: [&str; 6] = [
    "target",
    ".git",
    ".venv",
    "results",
    "__pycache__",
    "node_modules",
];

/// Every file of the checkout, outside [`NOT_SOURCE`] folders.
fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        if NOT_SOURCE.iter().any(|n| name == *n) {
            continue;
        }
        if path.is_dir() {
            files(&path, out);
        } else {
            out.push(path);
        }
    }
}

fn repo_files() -> Vec<PathBuf> {
    let mut out = Vec::new();
    files(&workspace_root(), &mut out);
    assert!(out.len() > 50, "only {} files found", out.len());
    out
}

/// `needle` as the 1-based line numbers of `text` that contain it.
fn lines_with(text: &str, needle: &str) -> Vec<usize> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.contains(needle))
        .map(|(i, _)| i + 1)
        .collect()
}

#[test]
fn no_file_points_at_the_shared_folder_outside_the_repository() {
    // Spelled in parts so that this file does not match itself (nor
    // the hook's `git grep` for the folder, whose dots match any character).
    let needles = [
        concat!("..", "/", "shared"),
        concat!("shared", "/golden"),
        concat!("shared", "/spec"),
        concat!("shared", "/seed"),
        concat!("spec", "/plants.md"),
        concat!("spec", "/algorithm.md"),
    ];
    let root = workspace_root();
    let mut found = Vec::new();
    for path in repo_files() {
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue; // not text (an FMU archive, an image)
        };
        for needle in needles {
            for line in lines_with(&text, needle) {
                let rel = path.strip_prefix(&root).unwrap_or(&path);
                found.push(format!("{}:{line}: {needle}", rel.display()));
            }
        }
    }
    assert!(
        found.is_empty(),
        "files that point outside the repository (use tests/data/golden/ and docs/):\n{}",
        found.join("\n")
    );
}

#[test]
fn the_golden_data_and_the_specs_are_in_the_repository() {
    for name in ["circuits.json", "online.json", "README.md"] {
        let path = golden_dir().join(name);
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        assert!(text.len() > 1000, "{} is nearly empty", path.display());
    }
    for name in ["plants.md", "algorithm.md", "qi-mpc-paper.tex"] {
        let path = workspace_root().join("docs").join(name);
        assert!(path.is_file(), "{} is missing", path.display());
    }
}

#[test]
fn every_relative_markdown_link_names_a_file_that_exists() {
    let root = workspace_root();
    let mut broken = Vec::new();
    let mut checked = 0;
    for path in repo_files() {
        if path.extension().is_none_or(|e| e != "md") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        for (line, target) in qimpc_integration::markdown::links(&text) {
            if target.contains("://") || target.starts_with('#') || target.starts_with("mailto:") {
                continue;
            }
            let file = target.split('#').next().unwrap_or_default();
            checked += 1;
            if !path.parent().unwrap().join(file).exists() {
                let rel = path.strip_prefix(&root).unwrap_or(&path);
                broken.push(format!("{}:{line}: {target}", rel.display()));
            }
        }
    }
    assert!(checked > 0, "no relative link found in any Markdown file");
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

/// `README.md`, then the book's pages in `docs/SUMMARY.md`'s order (paths
/// relative to the repository).
fn readme_and_book() -> Vec<PathBuf> {
    let summary = std::fs::read_to_string(workspace_root().join("docs/SUMMARY.md")).unwrap();
    std::iter::once(PathBuf::from("README.md"))
        .chain(
            qimpc_integration::markdown::links(&summary)
                .into_iter()
                .map(|(_, page)| Path::new("docs").join(page)),
        )
        .collect()
}

/// The README's and the book's commands name files of the repository that exist (the
/// inputs they read; what they write, `models/*.fmu` and `results/`, and
/// the venvs the READMEs say how to make, aside).
#[test]
fn the_readme_and_book_commands_name_files_that_exist() {
    let root = workspace_root();
    let mut checked = Vec::new();
    let mut missing = Vec::new();
    for file in readme_and_book() {
        let readme = std::fs::read_to_string(root.join(&file)).unwrap();
        let mut in_code = false;
        let mut in_block = false;
        for line in readme.lines() {
            // Shell blocks only (the CLI reference's help texts are ```text).
            if line.starts_with("```") {
                in_code = !in_block && matches!(line.trim(), "```sh" | "```bash" | "```");
                in_block = !in_block;
                continue;
            }
            if !in_code {
                continue;
            }
            let command = line.split('#').next().unwrap_or_default();
            for word in command.split_whitespace() {
                let word = word.rsplit('=').next().unwrap_or(word);
                if ["examples/", "tests/data/", "docs/", "bench/"]
                    .iter()
                    .any(|p| word.starts_with(p))
                    && !word.contains(".venv")
                {
                    checked.push(word.to_string());
                    if !root.join(word).exists() {
                        missing.push(format!("{}: {word}", file.display()));
                    }
                }
            }
        }
    }
    assert!(
        checked.iter().any(|w| w.starts_with("examples/")),
        "no example file found in the README's and the book's commands: {checked:?}"
    );
    assert!(
        missing.is_empty(),
        "README commands name missing files: {missing:?}"
    );
}

// The README's commands, read as a shell reads them (shared with xtask's
// test of the `cargo xtask` ones).
#[path = "../../xtask/src/readme.rs"]
#[allow(dead_code)]
mod readme;

// The build steps of `cargo xtask fmus --interface me` and `cargo xtask
// example-fmu`, shared verbatim.
#[allow(dead_code)]
#[path = "../../xtask/src/example_fmu.rs"]
mod example_fmu;
#[allow(dead_code)]
#[path = "../../xtask/src/fmus.rs"]
mod fmus;

/// How a README command is checked when it is not run.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Check {
    /// Resolved with `--print-config` (flags, config, FMU: all but the loop).
    PrintConfig,
    /// `--help` of its subcommand (the flags exist).
    Help,
}

/// The `qimpc-cosim` commands of the README that are not run, with why
/// (each a receding QI-MPC run or a report over every plant: minutes in
/// the debug build the tests use) and how each is checked instead. Every
/// other `qimpc-cosim` command runs as written.
const EXCLUDED: [(&str, &str, Check); 7] = [
    (
        "qimpc-cosim --fmu models/room.fmu",
        "receding, 5 seeds x 200 steps with 300 warm-up iterations: minutes in debug; \
         a 3-step receding run stands in for it (the later commands read its policy.json)",
        Check::PrintConfig,
    ),
    (
        "qimpc-cosim --fmu models/tank.fmu --states x --controls u --target x=2",
        "receding on the tank, 200 steps: a minute in debug (its online twin runs)",
        Check::PrintConfig,
    ),
    (
        "qimpc-cosim --fmu models/me/tracking.fmu --config models/tracking.toml --solver euler --solver-step 0.01",
        "receding tracking, 10 qubits: 0.14 s per control step in release, 5 seeds",
        Check::PrintConfig,
    ),
    (
        "qimpc-cosim --fmu models/fmi3/room.fmu --config models/room.toml --interface me --solver euler --solver-step 0.1",
        "receding room through Model Exchange, 5 seeds x 200 steps",
        Check::PrintConfig,
    ),
    (
        "qimpc-cosim --fmu models/room.fmu --config models/scenarios/room_day.toml",
        "receding on the day scenario, 2 seeds x 200 steps with 300 warm-up iterations (its classical twin runs)",
        Check::PrintConfig,
    ),
    (
        "qimpc-cosim report --scenarios models/scenarios/",
        "every scenario in every mode: minutes in debug (`cargo xtask scenarios` runs them in release)",
        Check::Help,
    ),
    (
        "qimpc-cosim report",
        "every plant in every mode, 5 seeds (11 s in release; `cargo xtask report`)",
        Check::Help,
    ),
];

/// A scratch checkout for the README's commands: the configs, examples and
/// golden data of the repository, the FMUs that `cargo xtask fmus` (all
/// three kinds) and `cargo xtask example-fmu` write (built by the same
/// code), `qimpc-cosim` on `PATH` (the binary of this build) and the
/// controller library where `export-controller` finds it.
struct Checkout {
    dir: tempfile::TempDir,
    path: std::ffi::OsString,
    library: PathBuf,
}

impl Checkout {
    fn new() -> Self {
        let root = workspace_root();
        let dir = tempfile::tempdir().unwrap();
        let w = dir.path();
        let models = w.join("models");
        std::fs::create_dir_all(&models).unwrap();
        for e in std::fs::read_dir(root.join("models")).unwrap().flatten() {
            if e.path().extension().is_some_and(|x| x == "toml") {
                std::fs::copy(e.path(), models.join(e.file_name())).unwrap();
            }
        }
        // the scenarios of the book's scenario tutorial, with their tables
        let scenarios = models.join("scenarios");
        std::fs::create_dir_all(&scenarios).unwrap();
        for e in std::fs::read_dir(root.join("models/scenarios"))
            .unwrap()
            .flatten()
        {
            std::fs::copy(e.path(), scenarios.join(e.file_name())).unwrap();
        }
        // cargo xtask fmus; --fmi 3; --interface me; example-fmu
        for id in qimpc_integration::PLANTS {
            std::fs::copy(
                qimpc_integration::fmu_file(id),
                models.join(format!("{id}.fmu")),
            )
            .unwrap();
        }
        let fmi3 = models.join("fmi3");
        std::fs::create_dir_all(&fmi3).unwrap();
        for id in qimpc_integration::PLANTS {
            let name = format!("{id}.fmu");
            std::fs::copy(qimpc_integration::fmus3().join(&name), fmi3.join(&name)).unwrap();
        }
        fmus::package_me(&root, &models.join("me")).unwrap();
        example_fmu::build(&root, &w.join("tank-build"), &models).unwrap();
        std::fs::remove_dir_all(w.join("tank-build")).unwrap();
        std::os::unix::fs::symlink(root.join("examples"), w.join("examples")).unwrap();
        std::fs::create_dir_all(w.join("tests/data")).unwrap();
        std::os::unix::fs::symlink(golden_dir(), w.join("tests/data/golden")).unwrap();
        let bin = w.join(".bin");
        std::fs::create_dir_all(&bin).unwrap();
        std::os::unix::fs::symlink(cosim_binary(), bin.join("qimpc-cosim")).unwrap();
        let path = std::env::join_paths(std::iter::once(bin).chain(std::env::split_paths(
            &std::env::var_os("PATH").unwrap_or_default(),
        )))
        .unwrap();
        Checkout {
            dir,
            path,
            library: qimpc_integration::controller_library(),
        }
    }

    /// Runs `words` in the checkout as a shell would; returns the status
    /// and the output.
    fn run(&self, words: &[String]) -> std::process::Output {
        std::process::Command::new(&words[0])
            .args(&words[1..])
            .current_dir(self.dir.path())
            .env("PATH", &self.path)
            .env("QIMPC_CONTROLLER_LIBRARY", &self.library)
            .output()
            .unwrap_or_else(|e| panic!("cannot run {words:?}: {e}"))
    }
}

/// The `qimpc-cosim` that `cargo test` built beside this test.
fn cosim_binary() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let bin = exe.parent().unwrap().parent().unwrap().join("qimpc-cosim");
    assert!(
        bin.is_file(),
        "{} not found: run the tests with `cargo test --workspace`",
        bin.display()
    );
    bin
}

/// The workspace's packages with their target names, from `cargo metadata`.
fn workspace_targets() -> Vec<(String, Vec<(String, String)>)> {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let out = std::process::Command::new(cargo)
        .current_dir(workspace_root())
        .args([
            "metadata",
            "--no-deps",
            "--format-version",
            "1",
            "--offline",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let targets = p["targets"]
                .as_array()
                .unwrap()
                .iter()
                .flat_map(|t| {
                    let name = t["name"].as_str().unwrap().to_string();
                    t["kind"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(move |k| (k.as_str().unwrap().to_string(), name.clone()))
                })
                .collect();
            (p["name"].as_str().unwrap().to_string(), targets)
        })
        .collect()
}

/// Checks `cargo build|bench ...` against the workspace without building:
/// every `-p` names a package, every `--bin`/`--bench` a target of each
/// package selected (cargo applies the filter to all of them: `-p a --bin
/// x -p b` builds nothing of `b` that is not a bin `x`).
fn check_cargo(
    words: &[String],
    packages: &[(String, Vec<(String, String)>)],
) -> Result<(), String> {
    let mut selected = Vec::new();
    let mut filters = Vec::new();
    let mut it = words.iter().skip(2);
    while let Some(w) = it.next() {
        match w.as_str() {
            "-p" | "--package" => selected.push(it.next().cloned().unwrap_or_default()),
            "--bin" | "--bench" => {
                let kind = w.trim_start_matches('-').to_string();
                filters.push((kind, it.next().cloned().unwrap_or_default()));
            }
            "--release" | "--lib" => {}
            other => return Err(format!("flag `{other}` not checked here: add it")),
        }
    }
    for p in &selected {
        let Some((_, targets)) = packages.iter().find(|(n, _)| n == p) else {
            return Err(format!("`-p {p}`: no such package in the workspace"));
        };
        for (kind, name) in &filters {
            if !targets.iter().any(|(k, n)| k == kind && n == name) {
                return Err(format!(
                    "`--{kind} {name}` is not a target of `{p}`: with it cargo builds nothing of {p}"
                ));
            }
        }
    }
    Ok(())
}

/// Whether the Python script `path` parses (without running it).
fn python_parses(path: &Path) -> Result<(), String> {
    let out = std::process::Command::new("python3")
        .args([
            "-c",
            "import ast, sys; ast.parse(open(sys.argv[1]).read(), sys.argv[1])",
        ])
        .arg(path)
        .output()
        .map_err(|e| format!("python3: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    }
}

#[test]
fn every_readme_and_book_command_runs_as_written() {
    let root = workspace_root();
    // The README first (its first run is the stand-in later commands read),
    // then the book's pages in SUMMARY.md's order; a command written on
    // several pages runs once.
    let files = readme_and_book();
    let mut commands: Vec<(String, readme::ReadmeCommand)> = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(root.join(file)).unwrap();
        for c in readme::commands(&text) {
            if !commands.iter().any(|(_, d)| d.text == c.text) {
                commands.push((file.display().to_string(), c));
            }
        }
    }
    let checkout = Checkout::new();
    let packages = workspace_targets();
    let mut failures = Vec::new();
    let mut ran = 0;
    let mut made_venvs: Vec<String> = Vec::new();
    let mut fail = |(file, c): &(String, readme::ReadmeCommand), why: String| {
        failures.push(format!("{file}:{}: `{}`: {why}", c.line, c.text))
    };
    // The stand-in for the excluded first run: the results later commands read.
    let stand_in: Vec<String> = "qimpc-cosim --fmu models/room.fmu --seeds 1 --steps 3 \
                                 --warmup 1 --iterations 1 -q"
        .split(' ')
        .map(String::from)
        .collect();
    for entry in &commands {
        let c = &entry.1;
        let w = &c.words;
        let head = w[0].as_str();
        let excluded = EXCLUDED.iter().find(|(t, _, _)| *t == c.text);
        match (head, w.get(1).map(String::as_str)) {
            ("cargo", Some("xtask")) => {} // parsed by xtask's own test
            ("cargo", Some("build" | "bench")) => {
                if let Err(e) = check_cargo(w, &packages) {
                    fail(entry, e);
                }
            }
            ("pip", Some("install")) => {
                // The network: checked that what it installs from is there.
                for arg in w.iter().skip(2).filter(|a| a.starts_with("./")) {
                    if !root.join(arg).join("pyproject.toml").is_file() {
                        fail(entry, format!("{arg} has no pyproject.toml"));
                    }
                }
            }
            ("python3", Some("-m")) if w.get(2).is_some_and(|m| m == "venv") => {
                made_venvs.extend(w.get(3).cloned());
            }
            (exe, _) if exe.contains(".venv/bin/") => {
                let venv = exe.split("/bin/").next().unwrap_or_default();
                if exe.ends_with("/pip") || venv == ".venv" {
                    // pip (the network) or the test venv, that cargo xtask test makes
                } else if !made_venvs.iter().any(|v| v == venv) {
                    fail(
                        entry,
                        format!("{venv} is used before the README says how to make it"),
                    );
                }
                for script in w.iter().skip(1).filter(|a| a.ends_with(".py")) {
                    if let Err(e) = python_parses(&root.join(script)) {
                        fail(entry, e);
                    }
                }
            }
            ("qimpc-cosim", _) => {
                let out = match excluded {
                    Some((_, _, Check::PrintConfig)) => {
                        let mut args = w.clone();
                        args.push("--print-config".into());
                        if c.text == EXCLUDED[0].0 {
                            let done = checkout.run(&stand_in);
                            if !done.status.success() {
                                fail(
                                    entry,
                                    format!(
                                        "the stand-in run failed: {}",
                                        String::from_utf8_lossy(&done.stderr)
                                    ),
                                );
                            }
                        }
                        checkout.run(&args)
                    }
                    Some((_, _, Check::Help)) => {
                        let mut args = w.clone();
                        args.push("--help".into());
                        checkout.run(&args)
                    }
                    None => {
                        ran += 1;
                        let mut args = w.clone();
                        if w.len() > 1 && w[1].starts_with("--") && !w.iter().any(|a| a == "-q") {
                            args.push("-q".into());
                        }
                        checkout.run(&args)
                    }
                };
                if !out.status.success() {
                    let err = String::from_utf8_lossy(&out.stderr);
                    let tail: Vec<&str> = err.lines().rev().take(6).collect();
                    fail(
                        entry,
                        format!(
                            "{}:\n{}",
                            out.status,
                            tail.into_iter().rev().collect::<Vec<_>>().join("\n")
                        ),
                    );
                }
            }
            _ => fail(
                entry,
                "a command this test does not know: run it here or list it".into(),
            ),
        }
    }
    assert!(ran >= 15, "only {ran} commands ran");
    for (text, _, _) in EXCLUDED {
        assert!(
            commands.iter().any(|(_, c)| c.text == text),
            "EXCLUDED lists `{text}`, which is in neither the README nor the book: drop it"
        );
    }
    // Nothing written beside what a checkout has: results go to results/.
    let mut top: Vec<String> = std::fs::read_dir(checkout.dir.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    top.sort();
    assert_eq!(
        top,
        [".bin", "examples", "models", "results", "tests"],
        "README or book commands wrote into the repository's root"
    );
    assert!(
        failures.is_empty(),
        "README and book commands that fail:\n{}",
        failures.join("\n\n")
    );
}
