//! `cargo xtask ...`: the project's tasks.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};

use anyhow::{Context, bail};
use clap::{Parser, Subcommand};

mod demo;
mod docs;
mod example_fmu;
mod fmus;
mod fuzz;
mod install;
#[cfg(test)]
mod readme;
mod runs;
mod scale;
mod scenarios;

/// Project tasks for qimpc.
#[derive(Debug, Parser)]
#[command(
    name = "cargo xtask",
    bin_name = "cargo xtask",
    after_help = "\
Examples:
  cargo xtask demo                  # FMUs if needed, then the room experiment
  cargo xtask demo --seeds 2 --mode online
  cargo xtask fmus                  # models/<id>.fmu for the five plants
  cargo xtask fmus --interface me   # models/me/<id>.fmu, their Model Exchange variants
  cargo xtask fmus --fmi 3          # models/fmi3/<id>.fmu, FMI 3.0 (CS and ME in one FMU)
  cargo xtask install               # qimpc-cosim + controller library, glibc 2.17 (~/.cargo/bin)
  cargo xtask example-fmu           # models/tank.fmu, a foreign FMU written in C
  cargo xtask test                  # the whole test suite (makes .venv; cargo test, then pytest)
  cargo xtask test -p qimpc         # part of it
  cargo xtask docs                  # regenerate the reference pages, build the book (target/book)
  cargo xtask fuzz --minutes 10     # the fuzzing harness, longer than in the tests"
)]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Debug, Subcommand)]
enum Task {
    /// Build the plant libraries in release mode for glibc 2.17 (cargo-zigbuild
    /// and zig, installed into .venv if missing) and write models/<id>.fmu.
    Fmus {
        /// me: write the Model Exchange variants, models/me/<id>.fmu, instead.
        #[arg(long, value_name = "cs|me", value_parser = ["cs", "me"], default_value = "cs")]
        interface: String,
        /// 3: write FMI 3.0 FMUs, models/fmi3/<id>.fmu, instead (the same
        /// libraries; each FMU has both interfaces, so --interface is not needed).
        #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(2..=3))]
        fmi: u8,
    },
    /// Package the FMUs if needed and run `qimpc-cosim --fmu models/room.fmu`.
    ///
    /// Rebuilds models/*.fmu when missing or older than their sources, then
    /// runs receding-horizon QI-MPC on the three-room building with the
    /// settings of models/room.toml (5 seeds, 200 steps; a few seconds in
    /// release mode) and prints where the results are (default a new
    /// results/room/<mode>/RUN-ID/, results/room/<mode>/latest the newest:
    /// states.svg, controls.svg, loss.svg, trajectory.csv, summary.json).
    Demo {
        /// Extra flags for qimpc-cosim, e.g. `--seeds 2 --mode online`
        /// (see `qimpc-cosim --help`).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Package the FMUs if needed and run `qimpc-cosim report`: every plant
    /// in every mode (online+clip, online+scale, receding, classical), 5
    /// seeds, table and plots in a new results/report/RUN-ID/
    /// (results/report/latest the newest; about 10-20 s).
    Report {
        /// Extra flags for `qimpc-cosim report`, e.g. `--horizon 20`.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Build `qimpc-cosim` and the controller FMU library for glibc 2.17 (as
    /// the FMU libraries: cargo-zigbuild, into .venv if missing; one release
    /// build), copy both into ~/.cargo/bin (or --root DIR/bin) and say where
    /// they went.
    Install {
        /// Install into DIR/bin instead (cargo install --root).
        #[arg(long, value_name = "DIR")]
        root: Option<PathBuf>,
    },
    /// Compile the hand-written C FMU of examples/tank/ with `zig cc` for
    /// glibc 2.17 and package it as models/tank.fmu (a foreign FMU to try
    /// qimpc-cosim on).
    ExampleFmu,
    /// Receding vs classical on 15 untuned scenarios (3 per plant) at the
    /// TOML horizon and at N = 20; table in a new results/scenarios/RUN-ID/README.md
    /// (results/scenarios/latest the newest).
    Scenarios {
        /// `--seeds K` for the receding runs (default 2).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// The building<N> family (N = 3, 8, 16, 24): receding with each policy
    /// design, online and classical against N; a new results/scale/runs/RUN-ID/
    /// (README.md, scale.json, scale.svg; results/scale/runs/latest the newest).
    Scale {
        /// `--seeds K` (default 5), `--zones 3,8,...` (default all four),
        /// `--update-docs` (also rewrite the tracked results/scale/ files).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Run the fuzzing harness for a while (release build, huge sizes too);
    /// bad cases are kept under target/fuzz-failures/.
    Fuzz {
        /// How long, in minutes.
        #[arg(long, default_value_t = 5.0)]
        minutes: f64,
        /// The seed (a case is reproducible from the seed and its number).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Extra flags for qimpc-fuzz: --targets, --jobs, --timeout-secs,
        /// --no-extreme-sizes, --verbose.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Set up the Python venv (.venv: fmpy, maturin, numpy, pytest, ray,
    /// cargo-zigbuild, ziglang) if missing, run `cargo test --workspace`,
    /// then build the Python package and run pytest on python/tests (whole
    /// suite only).
    Test {
        /// Extra arguments for cargo test.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Regenerate the book's reference pages (docs/reference/cli.md from the
    /// clap definitions, docs/reference/python.md from the Python package's
    /// docstrings) and build the book (mdBook, pinned, installed into
    /// target/tools the first time) into target/book.
    Docs,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.task {
        Task::Test { args } => test(&args),
        Task::Docs => ensure_venv(PY_REQUIREMENTS).and_then(|python| docs::task(&root(), &python)),
        Task::Fmus { fmi: 3, .. } => {
            ensure_build_tools().and_then(|()| fmus::task3(&root()).map_err(|e| anyhow::anyhow!(e)))
        }
        Task::Fmus { interface, .. } if interface == "me" => ensure_build_tools()
            .and_then(|()| fmus::task_me(&root()).map_err(|e| anyhow::anyhow!(e))),
        Task::Fmus { .. } => {
            ensure_build_tools().and_then(|()| fmus::task(&root()).map_err(|e| anyhow::anyhow!(e)))
        }
        Task::Demo { args } => demo::task(&root(), &args),
        Task::Report { args } => demo::report(&root(), &args),
        Task::Install { root: dir } => install::task(&root(), dir.as_deref()),
        Task::ExampleFmu => ensure_build_tools()
            .and_then(|()| example_fmu::task(&root()).map_err(|e| anyhow::anyhow!(e))),
        Task::Scenarios { args } => scenarios::task(&root(), &args),
        Task::Scale { args } => scale::task(&root(), &args),
        Task::Fuzz {
            minutes,
            seed,
            args,
        } => fuzz::task(&root(), minutes, seed, &args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

/// The workspace the user is in: found from the current directory, so a
/// moved or copied checkout acts on itself (not on the folder this binary
/// was compiled in). Exits with an error outside a workspace.
fn root() -> PathBuf {
    static ROOT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    ROOT.get_or_init(|| {
        let cwd = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
        workspace_of(&cwd).unwrap_or_else(|e| {
            eprintln!("error: {e:#}");
            std::process::exit(1)
        })
    })
    .clone()
}

/// The root of the cargo workspace that holds `dir`
/// (`cargo locate-project --workspace --message-format plain`).
fn workspace_of(dir: &Path) -> anyhow::Result<PathBuf> {
    let out = Command::new(env!("CARGO"))
        .current_dir(dir)
        .args(["locate-project", "--workspace", "--message-format", "plain"])
        .output()
        .context("could not start cargo locate-project")?;
    if !out.status.success() {
        bail!(
            "{} is not inside a cargo workspace (cargo locate-project: {}): run cargo xtask from \
             the qimpc checkout",
            dir.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let manifest = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    manifest
        .parent()
        .map(Path::to_path_buf)
        .with_context(|| format!("cargo locate-project printed `{}`", manifest.display()))
}

/// The workspace's target folder: `CARGO_TARGET_DIR` when set (relative to
/// `root` when relative), else `root/target`.
fn target_dir(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(|d| root.join(d))
        .unwrap_or_else(|| root.join("target"))
}

/// Runs a command, failing with its name if it fails.
fn run(cmd: &mut Command) -> anyhow::Result<()> {
    let status = cmd
        .status()
        .with_context(|| format!("could not start {cmd:?}"))?;
    if !status.success() {
        bail!("{cmd:?} failed with {status}");
    }
    Ok(())
}

/// The Python packages the tests need, pinned: fmpy (the host tests), and
/// for the Python package's tests (python/tests) maturin to build it,
/// numpy, pytest and ray (the Ray sweep).
const PY_REQUIREMENTS: &[&str] = &[
    "fmpy==0.3.32",
    "maturin==1.16.0",
    "numpy==2.4.6",
    "pytest==9.2.0",
    "ray==2.61.0",
    // The notebook test (examples/python/qimpc.ipynb run by nbclient in an
    // ipykernel) and the plot tests (matplotlib).
    "nbclient==0.11.0",
    "ipykernel==7.4.0",
    "matplotlib==3.11.2",
];

/// Installs the FMU build tools (cargo-zigbuild, zig) into `.venv` if
/// missing: the commands that build FMUs call it first.
fn ensure_build_tools() -> anyhow::Result<()> {
    ensure_venv(&fmus::portable::REQUIREMENTS).map(drop)
}

/// Creates `.venv` and installs into it those of `requirements`
/// (`name==version`) it lacks at that version; returns its python.
fn ensure_venv(requirements: &[&str]) -> anyhow::Result<PathBuf> {
    let venv = root().join(".venv");
    let python = venv.join("bin").join("python");
    let missing = missing_requirements(&python, requirements);
    if !missing.is_empty() {
        eprintln!("setting up {} with {}", venv.display(), missing.join(" "));
        run(Command::new("python3").arg("-m").arg("venv").arg(&venv))?;
        run(Command::new(&python)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
            ])
            .args(&missing))?;
    }
    Ok(python)
}

/// Those of `requirements` (`name==version`) that `python` does not have at
/// that version (all of them when `python` does not run).
fn missing_requirements<'a>(python: &Path, requirements: &[&'a str]) -> Vec<&'a str> {
    const SCRIPT: &str = "import sys, importlib.metadata as m
def has(r):
    name, version = r.split('==')
    try:
        return m.version(name) == version
    except m.PackageNotFoundError:
        return False
print('\\n'.join(r for r in sys.argv[1:] if not has(r)))";
    match Command::new(python)
        .arg("-c")
        .arg(SCRIPT)
        .args(requirements)
        .output()
    {
        Ok(out) if out.status.success() => {
            let text = String::from_utf8_lossy(&out.stdout);
            requirements
                .iter()
                .copied()
                .filter(|r| text.lines().any(|l| l == *r))
                .collect()
        }
        _ => requirements.to_vec(),
    }
}

fn test(args: &[String]) -> anyhow::Result<()> {
    let requirements: Vec<&str> = PY_REQUIREMENTS
        .iter()
        .chain(&fmus::portable::REQUIREMENTS)
        .copied()
        .collect();
    let python = ensure_venv(&requirements)?;
    let mut child = Command::new(env!("CARGO"))
        .current_dir(root())
        .env("QIMPC_PYTHON", &python)
        .args(["test", "--workspace", "--no-fail-fast"])
        .args(args)
        .stdout(Stdio::piped())
        .spawn()
        .context("could not start cargo test")?;
    // Echo cargo's output as it comes and add up its per-binary results, so
    // the run ends on one line with the totals of every test binary.
    let mut totals = TestTotals::default();
    let stdout = child.stdout.take().context("cargo test has no stdout")?;
    for line in BufReader::new(stdout).lines() {
        let line = line.context("reading cargo test's output")?;
        println!("{line}");
        totals.add(&line);
    }
    let status = child.wait().context("waiting for cargo test")?;
    // The Python package's tests, for the whole suite only (they need the
    // FMUs and the qimpc-cosim binary that cargo test just built).
    let pytest = if args.is_empty() {
        Some(pytest(&python, &mut totals))
    } else {
        println!("\npytest python/tests: not run (a part of the suite was selected)");
        None
    };
    // The book, for the whole suite only: a page missing from SUMMARY.md or
    // a book that does not build fails the run (links and the generated
    // pages are checked by tests).
    let book = args.is_empty().then(|| docs::build(&root()));
    let cargo = (!status.success()).then(|| format!("cargo test --workspace failed with {status}"));
    let pytest = pytest.and_then(|r| r.err()).map(|e| format!("{e:#}"));
    verdict(&mut totals, cargo, pytest)?;
    book.transpose().map(drop)
}

/// Prints the closing `summary:` line (cargo's and pytest's counts) and
/// fails when any part failed: a failed count, cargo's or pytest's exit
/// status, or a pytest that ended before its result line (counted as one
/// failure, so the line never reads all passed).
fn verdict(
    totals: &mut TestTotals,
    cargo: Option<String>,
    pytest: Option<String>,
) -> anyhow::Result<()> {
    if pytest.is_some() && totals.pytest_lines == 0 {
        totals.failed += 1;
        println!("\npytest ended without its result line: counted as 1 failed");
    }
    println!("\nsummary: {}", totals.line());
    let mut failures: Vec<String> = cargo.into_iter().chain(pytest).collect();
    if failures.is_empty() && totals.failed > 0 {
        failures.push(format!("{} tests failed", totals.failed));
    }
    if failures.is_empty() {
        Ok(())
    } else {
        bail!("{}", failures.join("; "))
    }
}

/// `python`'s venv and a `PATH` with that venv's `bin` first.
fn venv_path(python: &Path) -> anyhow::Result<(PathBuf, std::ffi::OsString)> {
    let venv = python
        .parent()
        .and_then(Path::parent)
        .context("venv of python")?
        .to_path_buf();
    let bin = venv.join("bin");
    let path = std::env::join_paths(std::iter::once(bin).chain(std::env::split_paths(
        &std::env::var_os("PATH").unwrap_or_default(),
    )))?;
    Ok((venv, path))
}

/// Builds the Python package into `python`'s venv (`maturin develop`, one
/// debug build).
fn maturin_develop(root: &Path, python: &Path) -> anyhow::Result<()> {
    let (venv, path) = venv_path(python)?;
    println!("\nbuilding the Python package (maturin develop)");
    run(Command::new(venv.join("bin").join("maturin"))
        .current_dir(root.join("python"))
        .env("VIRTUAL_ENV", &venv)
        .env("PATH", &path)
        .args(["develop", "--quiet"]))
}

/// Builds the Python package into the venv (`maturin develop`, one debug
/// build) and runs pytest on python/tests, adding its counts to `totals`.
fn pytest(python: &Path, totals: &mut TestTotals) -> anyhow::Result<()> {
    let root = root();
    let (_, path) = venv_path(python)?;
    maturin_develop(&root, python)?;
    let target = target_dir(&root);
    // Policy.export_controller's tests need the controller library, built
    // as every FMU library is (the integration tests built it already).
    let controller = fmus::build_libraries(&root, &["qimpc_controller"])
        .map_err(|e| anyhow::anyhow!("building the controller library for the Python tests: {e}"))?
        .remove(0);
    let mut child = Command::new(python)
        .current_dir(&root)
        .env("PATH", &path)
        .env("QIMPC_COSIM", target.join("debug").join("qimpc-cosim"))
        .env("QIMPC_CONTROLLER_LIBRARY", &controller)
        .args([
            "-m",
            "pytest",
            "python/tests",
            "-q",
            "-p",
            "no:cacheprovider",
        ])
        .stdout(Stdio::piped())
        .spawn()
        .context("could not start pytest")?;
    let stdout = child.stdout.take().context("pytest has no stdout")?;
    for line in BufReader::new(stdout).lines() {
        let line = line.context("reading pytest's output")?;
        println!("{line}");
        totals.add_pytest(&line);
    }
    let status = child.wait().context("waiting for pytest")?;
    if !status.success() {
        bail!("pytest python/tests failed with {status}");
    }
    Ok(())
}

/// Totals over the `test result:` lines of a cargo test run.
#[derive(Debug, Default, PartialEq)]
struct TestTotals {
    passed: u64,
    failed: u64,
    ignored: u64,
    /// pytest closing lines read (0 after a pytest that died before it).
    pytest_lines: u64,
}

impl TestTotals {
    /// Adds a line like `test result: ok. 3 passed; 0 failed; 1 ignored; ...`.
    fn add(&mut self, line: &str) {
        let Some(rest) = line.trim().strip_prefix("test result: ") else {
            return;
        };
        for part in rest.split(';') {
            let mut words = part.split_whitespace().rev();
            let (Some(kind), Some(n)) = (words.next(), words.next()) else {
                continue;
            };
            let Ok(n) = n.parse::<u64>() else { continue };
            match kind {
                "passed" => self.passed += n,
                "failed" => self.failed += n,
                "ignored" => self.ignored += n,
                _ => {}
            }
        }
    }

    /// Adds pytest's closing line, like `3 passed, 1 skipped in 2.10s` or
    /// `==== 1 failed, 2 passed in 0.5s ====`.
    fn add_pytest(&mut self, line: &str) {
        let line = line.trim().trim_matches('=').trim();
        let Some((counts, time)) = line.rsplit_once(" in ") else {
            return;
        };
        // `40.12s`, or past a minute `130.00s (0:02:10)`.
        let seconds = time.split_whitespace().next().unwrap_or_default();
        if seconds
            .strip_suffix('s')
            .is_none_or(|n| n.parse::<f64>().is_err())
        {
            return;
        }
        self.pytest_lines += 1;
        for part in counts.split(',') {
            let mut words = part.split_whitespace();
            let (Some(n), Some(kind), None) = (words.next(), words.next(), words.next()) else {
                return;
            };
            let Ok(n) = n.parse::<u64>() else { return };
            match kind {
                "passed" => self.passed += n,
                "failed" | "error" | "errors" => self.failed += n,
                "skipped" | "deselected" | "xfailed" => self.ignored += n,
                "xpassed" => self.passed += n,
                _ => {}
            }
        }
    }

    /// `N passed, N failed` (`, N skipped` when some were ignored).
    fn line(&self) -> String {
        let mut s = format!("{} passed, {} failed", self.passed, self.failed);
        if self.ignored > 0 {
            s += &format!(", {} skipped", self.ignored);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::{PY_REQUIREMENTS, TestTotals, fmus, root, workspace_of};

    /// A checkout copied elsewhere: a workspace manifest and one member.
    fn copied_checkout() -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("qimpc-xtask-copy-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("member/src")).unwrap();
        std::fs::write(
            dir.join("Cargo.toml"),
            "[workspace]\nmembers = [\"member\"]\nresolver = \"2\"\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("member/Cargo.toml"),
            "[package]\nname = \"member\"\nversion = \"0.1.0\"\nedition = \"2021\"\n",
        )
        .unwrap();
        std::fs::write(dir.join("member/src/lib.rs"), "").unwrap();
        dir
    }

    /// Every `cargo xtask` command of the README parses (the integration
    /// test `every_readme_command_runs_as_written` runs the rest; these
    /// build for minutes, or are the suite itself).
    #[test]
    fn the_readme_xtask_commands_parse() {
        use clap::Parser as _;
        // The README and the book's pages (docs/**/*.md).
        let mut pages = vec![root().join("README.md")];
        let mut dirs = vec![root().join("docs")];
        while let Some(dir) = dirs.pop() {
            for e in std::fs::read_dir(dir).unwrap().flatten() {
                let p = e.path();
                if p.is_dir() {
                    dirs.push(p);
                } else if p.extension().is_some_and(|x| x == "md") {
                    pages.push(p);
                }
            }
        }
        let mut checked = 0;
        for (page, c) in pages.iter().flat_map(|p| {
            let text = std::fs::read_to_string(p).unwrap();
            super::readme::commands(&text)
                .into_iter()
                .map(move |c| (p.clone(), c))
        }) {
            let [cargo, xtask, rest @ ..] = c.words.as_slice() else {
                continue;
            };
            if (cargo.as_str(), xtask.as_str()) != ("cargo", "xtask") {
                continue;
            }
            let args = std::iter::once("cargo xtask").chain(rest.iter().map(String::as_str));
            if let Err(e) = super::Cli::try_parse_from(args) {
                panic!(
                    "{}:{}: `{}` does not parse:\n{e}",
                    page.display(),
                    c.line,
                    c.text
                );
            }
            checked += 1;
        }
        assert!(checked >= 8, "only {checked} cargo xtask commands found");
    }

    #[test]
    fn a_copied_checkout_acts_on_itself() {
        let copy = copied_checkout();
        let found = workspace_of(&copy.join("member/src")).unwrap();
        assert_eq!(
            found.canonicalize().unwrap(),
            copy.canonicalize().unwrap(),
            "xtask in a copy must act on the copy"
        );
        assert_ne!(
            found.canonicalize().unwrap(),
            root().canonicalize().unwrap()
        );
        std::fs::remove_dir_all(&copy).unwrap();
    }

    #[test]
    fn outside_a_workspace_the_error_says_so() {
        let dir = std::env::temp_dir().join(format!("qimpc-xtask-none-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // /tmp itself sits in no workspace on a sane machine.
        let e = format!("{:#}", workspace_of(&dir).unwrap_err());
        assert!(e.contains("is not inside a cargo workspace"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn ci_installs_the_pinned_requirements() {
        let ci = std::fs::read_to_string(root().join(".ci/run")).unwrap();
        let pip = ci
            .lines()
            .find(|l| l.contains("pip install"))
            .expect(".ci/run has a pip install line");
        for r in PY_REQUIREMENTS.iter().chain(&fmus::portable::REQUIREMENTS) {
            assert!(
                pip.split_whitespace().any(|w| w == *r),
                ".ci/run does not install {r}: {pip}"
            );
        }
    }

    #[test]
    fn totals_add_pytest_closing_lines() {
        let mut t = TestTotals::default();
        t.add_pytest("17 passed, 1 skipped in 40.12s");
        t.add_pytest("========= 1 failed, 2 passed, 1 error in 3.00s =========");
        t.add_pytest("tests/test_run.py ....  in the end");
        t.add_pytest("2 passed in the log");
        assert_eq!(
            t,
            TestTotals {
                passed: 19,
                failed: 2,
                ignored: 1,
                pytest_lines: 2,
            }
        );
    }

    #[test]
    fn a_pytest_failure_past_a_minute_is_counted_and_fails_the_run() {
        // pytest adds `(h:mm:ss)` to runs over a minute: the line of the
        // timed-out interruption test was left out of the count.
        let mut t = TestTotals::default();
        t.add("test result: ok. 455 passed; 0 failed; 0 ignored; 0 measured; 0 filtered out");
        t.add_pytest("1 failed, 27 passed, 2 warnings in 190.53s (0:03:10)");
        assert_eq!((t.passed, t.failed), (482, 1));
        assert_eq!(t.line(), "482 passed, 1 failed");
        let e = super::verdict(&mut t, None, Some("pytest python/tests failed".into()));
        assert!(e.is_err());
        // Exit statuses fine but a failed count: still a failure.
        let mut t = TestTotals {
            failed: 1,
            ..TestTotals::default()
        };
        assert!(super::verdict(&mut t, None, None).is_err());
        let mut t = TestTotals {
            passed: 3,
            ..TestTotals::default()
        };
        assert!(super::verdict(&mut t, None, None).is_ok());
        // pytest died before its closing line (maturin failed, killed).
        let mut t = TestTotals {
            passed: 3,
            ..TestTotals::default()
        };
        let e = super::verdict(&mut t, None, Some("maturin failed".into())).unwrap_err();
        assert_eq!((t.failed, e.to_string()), (1, "maturin failed".to_string()));
    }

    #[test]
    fn totals_add_up_cargo_result_lines() {
        let mut t = TestTotals::default();
        t.add("test result: ok. 3 passed; 0 failed; 1 ignored; 0 measured; 0 filtered out; finished in 0.01s");
        t.add("test result: FAILED. 2 passed; 1 failed; 0 ignored; 0 measured; 0 filtered out");
        t.add("running 3 tests");
        assert_eq!(
            t,
            TestTotals {
                passed: 5,
                failed: 1,
                ignored: 1,
                pytest_lines: 0,
            }
        );
        assert_eq!(t.line(), "5 passed, 1 failed, 1 skipped");
    }
}
