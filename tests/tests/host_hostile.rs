//! Hostile inputs to the host: each is refused with an error naming the
//! thing at fault; nothing panics or aborts.

mod host_support;

use std::path::Path;

use fmu::desc::Value;
use fmu::host::{Error, Fmu, OpenOptions, StepOutcome};
use host_support::*;

fn open_err(path: &Path) -> String {
    Fmu::open(path).unwrap_err().to_string()
}

fn with_xml(dir: &Path, name: &str, xml: &str) -> String {
    open_err(&package_foreign(dir, name, xml, FOREIGN_SO))
}

#[test]
fn zip_slip_entries_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let so = std::fs::read(FOREIGN_SO).unwrap();
    let cases: [(&str, Entry, &str); 4] = [
        (
            "../evil.txt",
            Entry::File(b"x".to_vec()),
            "path contains `..`",
        ),
        (
            "resources/../../evil.txt",
            Entry::File(b"x".to_vec()),
            "path contains `..`",
        ),
        (
            "/tmp/qimpc-evil.txt",
            Entry::File(b"x".to_vec()),
            "absolute path",
        ),
        (
            "resources/escape",
            Entry::Link("../../../etc".into()),
            "symbolic links are not allowed in an FMU",
        ),
    ];
    for (i, (name, entry, why)) in cases.into_iter().enumerate() {
        let path = dir.path().join(format!("slip{i}.fmu"));
        write_zip(
            &path,
            &[
                (
                    "modelDescription.xml",
                    Entry::File(FOREIGN_XML.as_bytes().to_vec()),
                ),
                ("binaries/linux64/foreign_tank.so", Entry::File(so.clone())),
                (name, entry),
            ],
        );
        let e = open_err(&path);
        assert!(
            e.contains(&format!("unsafe archive entry \"{name}\"")) && e.contains(why),
            "{e}"
        );
    }
    assert!(!dir.path().join("evil.txt").exists());
    assert!(!Path::new("/tmp/qimpc-evil.txt").exists());
}

#[test]
fn a_link_to_the_root_cannot_be_used_to_escape() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("chain.fmu");
    write_zip(
        &path,
        &[
            (
                "modelDescription.xml",
                Entry::File(FOREIGN_XML.as_bytes().to_vec()),
            ),
            ("a", Entry::Link(".".into())),
            ("a/b", Entry::Link("../x".into())),
        ],
    );
    let e = open_err(&path);
    assert!(
        e.contains("unsafe archive entry \"a\"") && e.contains("symbolic links are not allowed"),
        "{e}"
    );
}

#[test]
fn oversized_archives_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = foreign_fmu(dir.path());
    let e = Fmu::open_with(
        &fmu,
        &OpenOptions {
            max_unpacked_size: 4096,
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("archive entry \"binaries/linux64/foreign_tank.so\"")
            && e.contains("limit of 4096 bytes"),
        "{e}"
    );
}

#[test]
fn truncated_and_non_zip_archives_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = foreign_fmu(dir.path());
    let bytes = std::fs::read(&fmu).unwrap();
    let cut = dir.path().join("cut.fmu");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = open_err(&cut);
    assert!(e.contains("cut.fmu: cannot read the archive"), "{e}");

    let text = dir.path().join("text.fmu");
    std::fs::write(&text, "not a zip file").unwrap();
    let e = open_err(&text);
    assert!(
        e.contains("text.fmu: not an FMU (not a zip archive)"),
        "{e}"
    );

    let e = open_err(&dir.path().join("absent.fmu"));
    assert!(
        e.contains("absent.fmu") && e.contains("No such file"),
        "{e}"
    );
}

#[test]
fn bad_descriptions_are_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let e = with_xml(
        d,
        "malformed",
        &FOREIGN_XML.replace("</ModelVariables>", ""),
    );
    assert!(e.contains("not well-formed XML"), "{e}");
    let e = with_xml(
        d,
        "noguid",
        &FOREIGN_XML.replace("guid=\"{f0e1d2c3-foreign-tank-0001}\"", ""),
    );
    assert!(e.contains("has no guid attribute"), "{e}");
    let e = with_xml(
        d,
        "fmi3",
        &FOREIGN_XML.replace("fmiVersion=\"2.0\"", "fmiVersion=\"3.0\""),
    );
    // Read as FMI 3.0, whose root needs an instantiationToken.
    assert!(e.contains("has no instantiationToken"), "{e}");
    let me = FOREIGN_XML
        .replace("<CoSimulation", "<ModelExchange")
        .replace("canHandleVariableCommunicationStepSize=\"true\"", "");
    // A Model Exchange description over a CS-only library: the ME entry
    // points it lacks are named.
    let e = with_xml(d, "me", &me);
    assert!(
        e.contains("does not export fmi2EnterEventMode") && e.contains("fmi2GetDerivatives"),
        "{e}"
    );
    // Neither interface.
    let e = with_xml(d, "none", &FOREIGN_XML.replace("<CoSimulation", "<Other"));
    assert!(
        e.contains("neither a <CoSimulation> nor a <ModelExchange> element"),
        "{e}"
    );
    let e = with_xml(
        d,
        "otherid",
        &FOREIGN_XML.replace(
            "modelIdentifier=\"foreign_tank\"",
            "modelIdentifier=\"other\"",
        ),
    );
    assert!(
        e.contains("has no binaries/linux64/other.so (platforms present: linux64)"),
        "{e}"
    );
    let e = with_xml(
        d,
        "badstart",
        &FOREIGN_XML.replace("start=\"0.5\"", "start=\"half\""),
    );
    assert!(
        e.contains("variable \"k\"") && e.contains("\"half\" is not a Real"),
        "{e}"
    );

    let path = d.join("nodesc.fmu");
    write_zip(
        &path,
        &[(
            "binaries/linux64/foreign_tank.so",
            Entry::File(b"x".to_vec()),
        )],
    );
    let e = open_err(&path);
    assert!(e.contains("modelDescription.xml"), "{e}");
}

#[test]
fn a_missing_symbol_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = package_foreign(dir.path(), "nocancel", FOREIGN_XML, FOREIGN_NO_CANCEL_SO);
    let e = Fmu::open(&path).unwrap_err();
    assert!(
        matches!(&e, Error::MissingSymbol { missing, .. } if missing == &["fmi2CancelStep"]),
        "{e}"
    );
    assert!(
        e.to_string().contains("does not export fmi2CancelStep"),
        "{e}"
    );

    let path = package_foreign(
        dir.path(),
        "badplatform",
        FOREIGN_XML,
        FOREIGN_BAD_PLATFORM_SO,
    );
    let e = open_err(&path);
    assert!(
        e.contains("fmi2GetTypesPlatform returned \"win32-ish\", expected \"default\""),
        "{e}"
    );

    // Not a shared library at all.
    let path = dir.path().join("junk.fmu");
    write_zip(
        &path,
        &[
            (
                "modelDescription.xml",
                Entry::File(FOREIGN_XML.as_bytes().to_vec()),
            ),
            (
                "binaries/linux64/foreign_tank.so",
                Entry::File(b"\x7fELF junk".to_vec()),
            ),
        ],
    );
    let e = open_err(&path);
    assert!(
        e.contains("cannot load") && e.contains("foreign_tank.so"),
        "{e}"
    );
}

#[test]
fn a_wrong_guid_fails_instantiation_with_the_fmus_message() {
    let dir = tempfile::tempdir().unwrap();
    let xml = FOREIGN_XML.replace("{f0e1d2c3-foreign-tank-0001}", "{bad}");
    let fmu = Fmu::open(package_foreign(dir.path(), "badguid", &xml, FOREIGN_SO)).unwrap();
    let e = fmu.instantiate("i").unwrap_err().to_string();
    // The C logger shim formatted "%d" and "%s".
    assert!(
        e.contains("fmi2Instantiate returned NULL for instance \"i\""),
        "{e}"
    );
    assert!(e.contains("wrong type 1 or guid {bad}"), "{e}");
}

fn failing(mode: i32) -> (tempfile::TempDir, fmu::host::Instance) {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(foreign_fmu(dir.path())).unwrap();
    let mut inst = fmu.instantiate("bad").unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.set_value("fail_mode", &Value::Integer(mode)).unwrap();
    inst.set_value("fail_time", &Value::Real(0.1)).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    assert_eq!(inst.do_step(0.0, 0.1).unwrap(), StepOutcome::Done);
    (dir, inst)
}

#[test]
fn do_step_error_is_typed_and_the_instance_can_be_reset() {
    let (_dir, mut inst) = failing(1);
    let e = inst.do_step(0.1, 0.1).unwrap_err();
    assert!(
        matches!(&e, Error::Call { function: "fmi2DoStep", status: fmu::abi::fmi2Status::fmi2Error, log }
            if log.iter().any(|l| l.contains("injected error at t=0.1 (fail_mode=1)"))),
        "{e}"
    );
    let e = inst.do_step(0.2, 0.1).unwrap_err().to_string();
    assert!(
        e.contains("unusable after fmi2Error; cannot call fmi2DoStep"),
        "{e}"
    );
    inst.reset().unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    assert_eq!(inst.do_step(0.0, 0.1).unwrap(), StepOutcome::Done);
}

#[test]
fn do_step_fatal_makes_the_instance_unusable_without_aborting() {
    let (_dir, mut inst) = failing(2);
    let e = inst.do_step(0.1, 0.1).unwrap_err().to_string();
    assert!(e.contains("fmi2DoStep returned fmi2Fatal"), "{e}");
    assert!(
        e.contains("injected fatal error at t=0.1 (fail_mode=2)"),
        "{e}"
    );
    let e = inst.reset().unwrap_err().to_string();
    assert!(
        e.contains("unusable after fmi2Fatal; cannot call fmi2Reset"),
        "{e}"
    );
    // Dropping calls neither fmi2Terminate nor fmi2FreeInstance.
    drop(inst);
}

#[test]
fn a_status_outside_the_enumeration_is_an_error() {
    let (_dir, mut inst) = failing(5);
    let e = inst.do_step(0.1, 0.1).unwrap_err().to_string();
    assert!(
        e.contains("fmi2DoStep returned 42, which is not an fmi2Status"),
        "{e}"
    );
    assert!(e.contains("bogus status at t=0.1 (fail_mode=5)"), "{e}");
    let e = inst.do_step(0.2, 0.1).unwrap_err().to_string();
    assert!(e.contains("unusable after fmi2Error"), "{e}");
}

#[test]
fn a_nan_output_is_passed_through_as_nan() {
    // The host reports values as the FMU gives them; FmuModel turns a
    // non-finite state into ModelError::NonFinite (see host_fmu_model.rs).
    let (_dir, mut inst) = failing(3);
    assert_eq!(inst.do_step(0.1, 0.1).unwrap(), StepOutcome::Done);
    let x = inst.fmu().real_refs(&["x"]).unwrap();
    let mut out = [0.0];
    inst.get_real(&x, &mut out).unwrap();
    assert!(out[0].is_nan());
}
