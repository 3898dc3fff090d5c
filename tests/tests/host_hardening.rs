//! Regression tests of issue 9 (host side): each class of hostile FMU,
//! description or `simulate` flag is refused with a message naming the thing
//! at fault, exit 2 through the binary, and nothing written outside the
//! unpack folder. The `qimpc-cosim` runs use a private TMPDIR and working
//! folder, so that whatever the run writes can be listed afterwards.

mod e2e_support;
mod host_support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use fmu::desc::Value;
use fmu::host::{Error, Fmu, SimulateOptions};
use host_support::*;

/// A run of `qimpc-cosim` in a sandbox: `box/work` is the working folder,
/// `box/tmp` the TMPDIR; `box/in` holds the inputs.
struct Sandbox {
    dir: tempfile::TempDir,
}

impl Sandbox {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        for d in ["work", "tmp", "in"] {
            std::fs::create_dir(dir.path().join(d)).unwrap();
        }
        Self { dir }
    }
    fn input(&self) -> PathBuf {
        self.dir.path().join("in")
    }
    fn run(&self, args: &[&str]) -> Output {
        Command::new(e2e_support::cosim())
            .args(args)
            .current_dir(self.dir.path().join("work"))
            .env("TMPDIR", self.dir.path().join("tmp"))
            .output()
            .expect("running qimpc-cosim")
    }
    /// Every path below the sandbox, except the inputs, relative to it.
    fn written(&self) -> Vec<String> {
        let mut out = vec![];
        let mut stack = vec![self.dir.path().to_path_buf()];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let e = e.unwrap();
                let rel = e
                    .path()
                    .strip_prefix(self.dir.path())
                    .unwrap()
                    .display()
                    .to_string();
                if rel.starts_with("in") {
                    continue;
                }
                if e.file_type().unwrap().is_dir() {
                    stack.push(e.path());
                }
                out.push(rel);
            }
        }
        out.sort();
        out
    }
    /// Runs, expects exit 2 with every needle in the `error:` text, and
    /// nothing left behind (the unpack folder is gone, nothing new in the
    /// working folder).
    fn refused(&self, args: &[&str], needles: &[&str]) -> String {
        let out = self.run(args);
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.starts_with("error: "), "{err}");
        for n in needles {
            assert!(err.contains(n), "{n:?} missing in {err}");
        }
        assert!(!err.contains("panicked"), "{err}");
        assert_eq!(self.written(), ["tmp", "work"], "{args:?} left files");
        err
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn so() -> Vec<u8> {
    std::fs::read(FOREIGN_SO).unwrap()
}

fn md_entry() -> (&'static str, Entry) {
    (
        "modelDescription.xml",
        Entry::File(FOREIGN_XML.as_bytes().to_vec()),
    )
}

#[test]
fn a_symlink_chain_cannot_write_outside_the_unpack_folder() {
    let sb = Sandbox::new();
    let path = sb.input().join("chain.fmu");
    write_zip(
        &path,
        &[
            md_entry(),
            ("binaries/linux64/foreign_tank.so", Entry::File(so())),
            ("l", Entry::Link(".".into())),
            ("m", Entry::Link("l/../l/../..".into())),
            ("./m/escaped.txt", Entry::File(b"outside".to_vec())),
        ],
    );
    let e = Fmu::open(&path).unwrap_err().to_string();
    assert!(
        e.contains("unsafe archive entry \"l\": symbolic links are not allowed in an FMU"),
        "{e}"
    );
    for args in [
        vec!["simulate", s(&path)],
        vec!["--fmu", s(&path), "--steps", "1"],
    ] {
        sb.refused(&args, &["symbolic links are not allowed"]);
    }
    assert!(!sb.dir.path().join("escaped.txt").exists());

    // A link pointing the description at /dev/zero, or the library at a
    // system library.
    for (name, target) in [
        ("modelDescription.xml", "/dev/zero"),
        (
            "binaries/linux64/foreign_tank.so",
            "/lib/x86_64-linux-gnu/libc.so.6",
        ),
    ] {
        let path = sb.input().join("link.fmu");
        let mut entries = vec![
            md_entry(),
            ("binaries/linux64/foreign_tank.so", Entry::File(so())),
        ];
        entries.retain(|(n, _)| *n != name);
        entries.push((name, Entry::Link(target.into())));
        write_zip(&path, &entries);
        sb.refused(
            &["simulate", s(&path)],
            &[&format!("unsafe archive entry \"{name}\": symbolic links")],
        );
    }
}

#[test]
fn names_repeated_after_normalisation_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for (first, second) in [
        ("resources/a.txt", "./resources/a.txt"),
        ("resources/a.txt", "resources//a.txt"),
        ("resources/a.txt", "resources\\a.txt"),
        ("resources/a", "resources/a/"),
    ] {
        let path = dir.path().join("dup.fmu");
        write_zip(
            &path,
            &[
                md_entry(),
                ("binaries/linux64/foreign_tank.so", Entry::File(so())),
                (first, Entry::File(b"1".to_vec())),
                (second, Entry::File(b"2".to_vec())),
            ],
        );
        let e = Fmu::open(&path).unwrap_err().to_string();
        assert!(
            e.contains(&format!("unsafe archive entry \"{second}\"")) && e.contains("twice"),
            "{first} + {second}: {e}"
        );
    }
}

#[test]
fn links_in_a_folder_fmu_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let root = foreign_folder(dir.path());
    std::os::unix::fs::symlink("/etc", root.join("resources")).unwrap();
    let e = Fmu::open(&root).unwrap_err().to_string();
    assert!(
        e.contains("unsafe archive entry \"resources\": symbolic links are not allowed"),
        "{e}"
    );
    std::fs::remove_file(root.join("resources")).unwrap();

    // The description itself a link to /dev/zero: refused by open and info.
    std::fs::remove_file(root.join("modelDescription.xml")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", root.join("modelDescription.xml")).unwrap();
    let e = Fmu::open(&root).unwrap_err().to_string();
    assert!(
        e.contains("\"modelDescription.xml\": symbolic links"),
        "{e}"
    );
    let e = fmu::desc::ModelDescription::read(&root)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("modelDescription.xml: is a symbolic link"),
        "{e}"
    );
}

#[test]
fn a_model_identifier_must_be_a_plain_file_name() {
    let dir = tempfile::tempdir().unwrap();
    for id in ["../../x/libX", "a/b", "..", "a\\b"] {
        let xml = FOREIGN_XML.replace(
            "modelIdentifier=\"foreign_tank\"",
            &format!("modelIdentifier=\"{id}\""),
        );
        assert_ne!(xml, FOREIGN_XML);
        let e = Fmu::open(package_foreign(dir.path(), "id", &xml, FOREIGN_SO))
            .unwrap_err()
            .to_string();
        assert!(e.contains("is not a plain file name"), "{id}: {e}");
    }
}

fn deep_xml(levels: usize) -> String {
    let xml = FOREIGN_XML.replace(
        "<Tool name=\"AcmeSim\">",
        &format!(
            "<Tool name=\"AcmeSim\">\n{}{}",
            "<a>".repeat(levels),
            "</a>".repeat(levels)
        ),
    );
    assert_ne!(xml, FOREIGN_XML);
    xml
}

#[test]
fn deeply_nested_descriptions_are_refused_before_parsing() {
    let sb = Sandbox::new();
    let path = package_foreign(&sb.input(), "deep", &deep_xml(30_000), FOREIGN_SO);
    let e = Fmu::open(&path).unwrap_err().to_string();
    assert!(e.contains("deeper than 256 levels"), "{e}");
    for args in [
        vec!["info", s(&path)],
        vec!["simulate", s(&path)],
        vec!["--fmu", s(&path), "--steps", "1"],
    ] {
        sb.refused(&args, &["deeper than 256 levels", "line "]);
    }
    // 250 levels of annotation (about 253 in all) are still read.
    let ok = package_foreign(&sb.input(), "ok", &deep_xml(250), FOREIGN_SO);
    Fmu::open(&ok).unwrap();
}

#[test]
fn every_description_read_has_the_size_cap() {
    let dir = tempfile::tempdir().unwrap();
    let root = foreign_folder(dir.path());
    let mut big = FOREIGN_XML.replace("</fmiModelDescription>", "");
    big.push_str(&" ".repeat(65 << 20));
    big.push_str("</fmiModelDescription>");
    std::fs::write(root.join("modelDescription.xml"), &big).unwrap();
    let e = Fmu::open(&root).unwrap_err().to_string();
    assert!(e.contains("larger than the limit of 64 MiB"), "{e}");
    let e = fmu::desc::ModelDescription::read(&root)
        .unwrap_err()
        .to_string();
    assert!(e.contains("larger than the limit of 64 MiB"), "{e}");
    let xml = dir.path().join("big.xml");
    std::fs::write(&xml, &big).unwrap();
    let e = fmu::desc::ModelDescription::read(&xml)
        .unwrap_err()
        .to_string();
    assert!(e.contains("larger than the limit of 64 MiB"), "{e}");
}

#[test]
fn info_on_a_folder_does_not_follow_links() {
    let sb = Sandbox::new();
    let root = foreign_folder(&sb.input());
    std::os::unix::fs::symlink("/", root.join("binaries/everything")).unwrap();
    std::os::unix::fs::symlink("/", root.join("loop")).unwrap();
    let out = sb.run(&["info", s(&root)]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let platforms = text.lines().find(|l| l.contains("Platforms")).unwrap();
    assert_eq!(
        platforms.split_whitespace().collect::<Vec<_>>(),
        ["Platforms", "linux64"]
    );
}

#[test]
fn an_absurd_serialized_state_size_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(foreign_fmu(dir.path())).unwrap();
    let mut inst = fmu.instantiate("huge").unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst.set_value("fail_mode", &Value::Integer(6)).unwrap();
    let state = inst.get_fmu_state().unwrap();
    let e = inst.serialize_fmu_state(&state).unwrap_err();
    assert!(matches!(e, Error::StateTooLarge { .. }), "{e}");
    assert!(
        e.to_string()
            .contains("reported 4398046511104 bytes, more than the limit of 256 MiB"),
        "{e}"
    );
    // The instance is still usable.
    inst.set_value("fail_mode", &Value::Integer(0)).unwrap();
    let state = inst.get_fmu_state().unwrap();
    assert!(!inst.serialize_fmu_state(&state).unwrap().is_empty());
}

#[test]
fn endless_input_tables_are_refused() {
    let sb = Sandbox::new();
    let fmu = foreign_fmu(&sb.input());
    sb.refused(
        &["simulate", s(&fmu), "--input-file", "/dev/zero"],
        &["/dev/zero", "longer than the limit of 1 MiB"],
    );
    let e = fmu::host::read_csv(Path::new("/")).unwrap_err().to_string();
    assert!(e.contains("folder"), "{e}");
}

#[test]
fn a_zero_or_negative_default_step_does_not_hang() {
    let sb = Sandbox::new();
    for step in ["0", "-1", "NaN", "-0"] {
        let xml = FOREIGN_XML.replace("stepSize=\"0.1\"", &format!("stepSize=\"{step}\""));
        assert_ne!(xml, FOREIGN_XML);
        let path = package_foreign(&sb.input(), "step", &xml, FOREIGN_SO);
        let fmu = Fmu::open(&path).unwrap();
        let e = fmu::host::simulate(&fmu, &SimulateOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("DefaultExperiment stepSize"), "{step}: {e}");
        sb.refused(
            &["simulate", s(&path)],
            &[
                "step.fmu",
                "DefaultExperiment stepSize",
                "not a positive number",
            ],
        );
        // A given step is used instead.
        let out = sb.run(&["simulate", s(&path), "--step", "0.5"]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn an_overflowing_default_experiment_is_refused() {
    let sb = Sandbox::new();
    let xml = FOREIGN_XML.replace(
        "startTime=\"0\" stopTime=\"2\"",
        "startTime=\"-1e308\" stopTime=\"1e308\"",
    );
    assert_ne!(xml, FOREIGN_XML);
    let path = package_foreign(&sb.input(), "span", &xml, FOREIGN_SO);
    sb.refused(
        &["simulate", s(&path)],
        &[
            "span.fmu: the DefaultExperiment stop time",
            "the span from -1e308 to 1e308 is too large",
            "(give --stop-time)",
        ],
    );
}

#[test]
fn a_step_giving_too_many_rows_is_refused_up_front() {
    let sb = Sandbox::new();
    let fmu = foreign_fmu(&sb.input());
    let e = sb.refused(
        &["simulate", s(&fmu), "--step", "1e-300"],
        &["--step", "1e-300", "rows", "limit of 1000000", "--max-rows"],
    );
    assert!(e.contains("2.000e300 rows"), "{e}");
    sb.refused(
        &[
            "simulate",
            s(&fmu),
            "--step-size",
            "0.01",
            "--max-rows",
            "100",
        ],
        &["about 2.010e2 rows, more than the limit of 100"],
    );
    let out = sb.run(&[
        "simulate",
        s(&fmu),
        "--output-interval",
        "0.01",
        "--max-rows",
        "300",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 202);
    for (flag, value, why) in [
        (
            "--step",
            "0",
            "--step: the output interval 0 is not a positive number",
        ),
        ("--step", "inf", "--step: the output interval inf"),
        (
            "--stop-time",
            "NaN",
            "--stop-time: NaN is not a finite time",
        ),
        (
            "--stop-time",
            "-1",
            "--stop-time: -1 is before the start time 0",
        ),
        (
            "--start-time",
            "-inf",
            "--start-time: -inf is not a finite time",
        ),
    ] {
        sb.refused(&["simulate", s(&fmu), &format!("{flag}={value}")], &[why]);
    }
}

#[test]
fn stale_refs_from_a_dropped_fmu_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = foreign_fmu(dir.path());
    let first = Fmu::open(&path).unwrap();
    let stale = first.real_refs(&["y"]).unwrap();
    drop(first);
    // Open FMUs until one lands at the freed address (or 20 tries): the
    // handle must be refused either way.
    for _ in 0..20 {
        let fmu = Fmu::open(&path).unwrap();
        let mut inst = fmu.instantiate("reuse").unwrap();
        inst.setup_experiment(None, 0.0, None).unwrap();
        inst.enter_initialization_mode().unwrap();
        inst.exit_initialization_mode().unwrap();
        let mut y = [0.0];
        let e = inst.get_real(&stale, &mut y).unwrap_err().to_string();
        assert!(e.contains("belongs to another FMU"), "{e}");
        let fresh = fmu.real_refs(&["y"]).unwrap();
        inst.get_real(&fresh, &mut y).unwrap();
    }
}

/// `foreign_tank_illegal_calls` of the library the FMU loaded.
fn illegal_calls(fmu: &Fmu) -> i32 {
    // SAFETY: the FMU's own library, already loaded (this only adds a
    // reference); the symbol is the fixture's `int` counter.
    unsafe {
        let lib = libloading::Library::new(fmu.library_path()).unwrap();
        let p: libloading::Symbol<'_, *const i32> = lib.get(b"foreign_tank_illegal_calls").unwrap();
        **p
    }
}

#[test]
fn dropping_an_instance_in_initialization_mode_does_not_terminate_it() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(foreign_fmu(dir.path())).unwrap();
    let mut inst = fmu.instantiate("init").unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    drop(inst);
    assert_eq!(
        illegal_calls(&fmu),
        0,
        "Drop called fmi2Terminate in initialization mode"
    );
    // The counter does count (the call itself is refused by the fixture).
    let mut inst = fmu.instantiate("init2").unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    assert!(inst.terminate().is_err());
    assert_eq!(illegal_calls(&fmu), 1);
}

#[test]
fn messages_name_what_the_user_gave() {
    let sb = Sandbox::new();
    // A folder without modelDescription.xml: the folder, not a temp copy.
    let folder = sb.input().join("models");
    std::fs::create_dir(&folder).unwrap();
    std::fs::write(folder.join("room.toml"), "id = \"room\"\n").unwrap();
    for args in [
        vec!["simulate", s(&folder)],
        vec!["--fmu", s(&folder), "--steps", "1"],
    ] {
        let e = sb.refused(&args, &[s(&folder), "there is no modelDescription.xml"]);
        assert!(!e.contains("qimpc-fmu-"), "{e}");
    }
    let e = sb.refused(
        &["info", s(&folder)],
        &[s(&folder), "no modelDescription.xml"],
    );
    assert!(!e.contains("qimpc-fmu-"), "{e}");

    // A file that is no zip archive.
    let text = sb.input().join("notes.fmu");
    std::fs::write(&text, "just text\n").unwrap();
    for sub in ["simulate", "info"] {
        sb.refused(
            &[sub, s(&text)],
            &["notes.fmu", "not an FMU (not a zip archive)"],
        );
    }
    sb.refused(
        &["simulate", "/dev/null"],
        &["/dev/null: not an FMU (neither a .fmu archive nor a folder)"],
    );

    // An unknown variable gets near names.
    let fmu = foreign_fmu(&sb.input());
    sb.refused(
        &["simulate", s(&fmu), "--output-variables", "gian"],
        &[
            "--output-variables: ",
            "no variable \"gian\"",
            "did you mean \"gain\"",
        ],
    );
    sb.refused(
        &["simulate", s(&fmu), "--start-values", "x_strat=1"],
        &[
            "--start-values: ",
            "no variable \"x_strat\"",
            "did you mean \"x_start\"",
        ],
    );
    let csv = sb.input().join("in.csv");
    std::fs::write(&csv, "\"time\",\"P9\"\n0,6\n").unwrap();
    sb.refused(
        &["simulate", s(&fmu), "--input-file", s(&csv)],
        &["--input-file column: ", "no variable \"P9\""],
    );
    // The FMU after a list flag, and fmpy's spellings.
    let out = sb.run(&[
        "simulate",
        "--stop-time",
        "0.5",
        "--start-values",
        "gain=3",
        s(&fmu),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = sb.run(&["simulate", "--output-variables", "y", "x", s(&fmu)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let header = String::from_utf8_lossy(&out.stdout)
        .lines()
        .next()
        .unwrap()
        .to_string();
    assert_eq!(header, "\"time\",\"x\",\"y\"");
}
