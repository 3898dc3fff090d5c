//! The host drives an FMI 3.0 Co-Simulation FMU written by hand in C
//! (tests/fixtures/fmi3_cs: arrays and an early return): description,
//! instance, arrays, early return, FMU state; and refuses hostile FMI 3.0
//! descriptions by name.

mod host_support;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use fmu::desc::{Causality, ModelDescription, Value, VarType};
use fmu::host::fmi3::{Instance3, Instance3Options, Step3};
use fmu::host::{Error, Fmu};
use host_support::{Entry, write_zip};

const SO: &str = env!("ARRAY_TANK3_SO");
const XML: &str = include_str!("../fixtures/fmi3_cs/modelDescription.xml");

fn package(dir: &Path, name: &str, xml: &str, platform: &str) -> PathBuf {
    let path = dir.join(format!("{name}.fmu"));
    write_zip(
        &path,
        &[
            ("modelDescription.xml", Entry::File(xml.as_bytes().to_vec())),
            (
                &format!("binaries/{platform}/array_tank3.so"),
                Entry::File(std::fs::read(SO).unwrap()),
            ),
        ],
    );
    path
}

fn open(dir: &Path) -> Arc<Fmu> {
    Fmu::open(package(dir, "array_tank3", XML, "x86_64-linux")).unwrap()
}

fn initialized(fmu: &Arc<Fmu>, early: bool) -> Instance3 {
    let mut inst = fmu
        .instantiate3(
            "tanks",
            &Instance3Options {
                early_return_allowed: early,
                ..Default::default()
            },
        )
        .unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst
}

/// The fixture's explicit Euler over one step of h in substeps of <= 0.01.
fn euler(x: &mut [f64; 3], u: [f64; 2], k: f64, t: f64, h: f64) -> Vec<f64> {
    let n = (h / 0.01 - 1e-9).ceil().max(1.0) as usize;
    let sub = h / n as f64;
    let mut times = vec![];
    for s in 1..=n {
        let d = [-k * x[0] + u[0], -k * x[1] + u[1], -k * x[2] + u[0] + u[1]];
        for i in 0..3 {
            x[i] += sub * d[i];
        }
        times.push(t + s as f64 * sub);
    }
    times
}

#[test]
fn description_has_arrays_types_and_capabilities() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = open(dir.path());
    let md = fmu.description();
    assert!(fmu.is_fmi3() && md.is_fmi3());
    assert_eq!(md.guid, "{a7f3c2d1-array-tank3-0001}");
    assert!(md.co_simulation.might_return_early_from_do_step);
    assert!(md.co_simulation.can_serialize_fmu_state);
    let x = md.variable("x").unwrap();
    assert_eq!(
        (x.ty, x.causality, x.dimensions.as_slice()),
        (VarType::Real, Causality::Output, &[3][..])
    );
    // From the declared type Volume.
    assert_eq!(
        (x.unit.as_deref(), x.min, x.nominal),
        (Some("m3"), Some(0.0), Some(1.0))
    );
    let u = md.variable("u").unwrap();
    assert_eq!(u.array_start, [Value::Real(1.5), Value::Real(0.5)]);
    assert_eq!((u.min, u.max), (Some(-5.0), Some(5.0)));
    assert_eq!(md.variable("events").unwrap().ty, VarType::Integer);
    assert_eq!(md.variable("above").unwrap().ty, VarType::Boolean);
    assert_eq!(
        md.variable("label").unwrap().start,
        Some(Value::String("tanks".into()))
    );
    assert!(md.unsupported_variables.is_empty());
    assert!(
        fmu.library_path()
            .ends_with("binaries/x86_64-linux/array_tank3.so")
    );
}

#[test]
fn steps_arrays_like_explicit_euler_and_returns_early_at_the_crossing() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = open(dir.path());
    let x_refs = fmu.real_refs(&["x"]).unwrap();
    assert_eq!(x_refs.names(), ["x[1]", "x[2]", "x[3]"]);
    let y_and_x2 = fmu.real_refs(&["y", "x[2]"]).unwrap();
    let counts = fmu.integer_refs(&["events", "steps"]).unwrap();
    let above = fmu.boolean_refs(&["above"]).unwrap();
    let mut inst = initialized(&fmu, true);

    let (u, k, h) = ([1.5, 0.5], 0.5, 0.1);
    let mut x = [1.0, 2.0, 3.0];
    let (mut t, mut out, mut early_returns) = (0.0, [0.0; 3], vec![]);
    let mut calls = 0;
    // To t = 1 on the 0.1 grid; after an early return the step goes on
    // from where the FMU stopped to the grid point.
    for n in 1..=10 {
        let target = n as f64 * h;
        while t < target - 1e-12 {
            let mut mine = x;
            let times = euler(&mut mine, u, k, t, target - t);
            calls += 1;
            match inst.do_step(t, target - t).unwrap() {
                Step3::Done => {
                    x = mine;
                    t = target;
                }
                Step3::ReturnedEarly {
                    last_successful_time,
                } => {
                    // Stopped at the end of the first substep where x1
                    // passed 1.5: replay the substeps one at a time.
                    let sub = (target - t) / times.len() as f64;
                    let mut again = x;
                    let stop = times
                        .iter()
                        .find(|_| {
                            let before = again[0];
                            euler(&mut again, u, k, 0.0, sub);
                            before <= 1.5 && again[0] > 1.5
                        })
                        .copied()
                        .expect("an early return only at a crossing");
                    assert_eq!(last_successful_time, stop);
                    early_returns.push(last_successful_time);
                    x = again;
                    t = last_successful_time;
                }
                other => panic!("unexpected {other:?}"),
            }
            inst.get_real(&x_refs, &mut out).unwrap();
            for i in 0..3 {
                assert!(
                    (out[i] - x[i]).abs() <= 1e-12 * x[i].abs(),
                    "t = {t}: {out:?} vs {x:?}"
                );
            }
        }
    }
    assert_eq!(
        early_returns.len(),
        1,
        "x1 = 3 - 2 exp(-t/2) passes 1.5 once, near t = 0.575"
    );
    assert!((early_returns[0] - 0.58).abs() < 1e-9, "{early_returns:?}");
    let mut yx2 = [0.0; 2];
    inst.get_real(&y_and_x2, &mut yx2).unwrap();
    assert_eq!(yx2, [2.0 * (x[0] + x[1] + x[2]), x[1]]);
    let mut c = [0; 2];
    inst.get_integer(&counts, &mut c).unwrap();
    assert_eq!(c, [1, calls]);
    let mut b = [false];
    inst.get_boolean(&above, &mut b).unwrap();
    assert_eq!(b, [true]);

    // One element of an input array set: the other keeps its value.
    let u2 = fmu.real_refs(&["u[2]"]).unwrap();
    inst.set_real(&u2, &[1.25]).unwrap();
    assert_eq!(
        inst.get_values("u").unwrap(),
        [Value::Real(1.5), Value::Real(1.25)]
    );
    // A whole array by name, checked for count and type.
    inst.set_value_str("u", "0.25 0.75").unwrap();
    assert_eq!(
        inst.get_values("u").unwrap(),
        [Value::Real(0.25), Value::Real(0.75)]
    );
    let e = inst.set_value_str("u", "1").unwrap_err().to_string();
    assert!(e.contains("\"u\"") && e.contains("1 values for 2"), "{e}");
    let e = inst
        .set_value("k", &Value::Real(1.0))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("\"k\" cannot be set") && e.contains("fixed parameter"),
        "{e}"
    );
    let e = inst
        .set_value("events", &Value::Real(1.0))
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"events\" is Int32, not Float64"), "{e}");
    assert_eq!(
        inst.get_value("label").unwrap(),
        Value::String("tanks".into())
    );
    let e = fmu.real_refs(&["x[4]"]).unwrap_err().to_string();
    assert!(
        e.contains("\"x[4]\"") && e.contains("dimensions [3]"),
        "{e}"
    );
    let e = fmu.real_refs(&["events"]).unwrap_err().to_string();
    assert!(e.contains("\"events\" is Integer"), "{e}");
    let e = inst
        .get_real(&x_refs, &mut [0.0; 2])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("fmi3GetFloat64: 2 values for 3 variables"),
        "{e}"
    );
}

#[test]
fn without_early_return_allowed_the_step_reaches_the_point() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = open(dir.path());
    let mut inst = initialized(&fmu, false);
    let mut t = 0.0;
    for _ in 0..10 {
        assert_eq!(inst.do_step(t, 0.1).unwrap(), Step3::Done);
        t += 0.1;
    }
    assert_eq!(inst.get_value("events").unwrap(), Value::Integer(1));
    // The FMU refuses a step that does not start at its time.
    let e = inst.do_step(0.5, 0.1).unwrap_err().to_string();
    assert!(
        e.contains("fmi3DoStep returned fmi3Error") && e.contains("does not start"),
        "{e}"
    );
    let e = inst.do_step(t, 0.1).unwrap_err().to_string();
    assert!(e.contains("unusable after fmi3Error"), "{e}");
}

#[test]
fn saves_restores_and_serializes_the_fmu_state() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = open(dir.path());
    let x_refs = fmu.real_refs(&["x"]).unwrap();
    let mut inst = initialized(&fmu, false);
    inst.do_step(0.0, 0.3).unwrap();
    let saved = inst.get_fmu_state().unwrap();
    let bytes = inst.serialize_fmu_state(&saved).unwrap();
    let (mut a, mut b, mut c) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    inst.do_step(0.3, 0.2).unwrap();
    inst.get_real(&x_refs, &mut a).unwrap();
    inst.set_fmu_state(&saved).unwrap();
    inst.do_step(0.3, 0.2).unwrap();
    inst.get_real(&x_refs, &mut b).unwrap();
    assert_eq!(a, b);
    let restored = inst.deserialize_fmu_state(&bytes).unwrap();
    inst.set_fmu_state(&restored).unwrap();
    inst.do_step(0.3, 0.2).unwrap();
    inst.get_real(&x_refs, &mut c).unwrap();
    assert_eq!(a, c);
    let e = inst
        .deserialize_fmu_state(&bytes[..10])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("fmi3DeserializeFMUState returned fmi3Error"),
        "{e}"
    );
    // An FMI 2.0 instance of an FMI 3.0 FMU is refused, not called.
    let e = fmu.instantiate("x").unwrap_err().to_string();
    assert!(e.contains("FMI 2.0 calls on an FMI 3.0 FMU"), "{e}");
}

fn open_err(dir: &Path, name: &str, xml: &str, platform: &str) -> String {
    match Fmu::open(package(dir, name, xml, platform)) {
        Ok(_) => panic!("{name}: opened"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn hostile_fmi3_descriptions_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases: Vec<(&str, String, &str)> = vec![
        ("notoken", XML.replace("instantiationToken=\"{a7f3c2d1-array-tank3-0001}\"", ""), "no instantiationToken"),
        ("hugedim", XML.replace("<Dimension start=\"2\"/>", "<Dimension start=\"18446744073709551615\"/>"), "variable \"u\": dimensions [18446744073709551615] give more than 1048576 values"),
        ("dimref", XML.replace("<Dimension start=\"2\"/>", "<Dimension valueReference=\"99\"/>"), "variable \"u\": <Dimension valueReference=\"99\"> names no UInt64 variable"),
        ("bothdim", XML.replace("<Dimension start=\"2\"/>", "<Dimension start=\"2\" valueReference=\"4\"/>"), "exactly one of start and valueReference"),
        ("shortstart", XML.replace("start=\"1 2 3\"", "start=\"1 2\""), "variable \"x_start\": 2 start values for an array of 3"),
        ("badstart", XML.replace("start=\"1 2 3\"", "start=\"1 two 3\""), "variable \"x_start\": start: \"two\" is not a Real"),
        ("dupvr", XML.replace("name=\"steps\" valueReference=\"11\"", "name=\"steps\" valueReference=\"10\""), "variable \"steps\": valueReference 10 is also \"events\""),
        ("dupname", XML.replace("name=\"steps\"", "name=\"events\""), "variable \"events\": the name is used twice"),
        ("badcausality", XML.replace("causality=\"input\"", "causality=\"sideways\""), "causality=\"sideways\""),
        ("contint", XML.replace("name=\"events\" valueReference=\"10\" causality=\"output\" variability=\"discrete\"", "name=\"events\" valueReference=\"10\" causality=\"output\" variability=\"continuous\""), "a Int32 variable cannot be continuous"),
        ("pathid", XML.replace("modelIdentifier=\"array_tank3\"", "modelIdentifier=\"../array_tank3\""), "not a plain file name"),
        ("nointerface", XML.replace("<CoSimulation", "<Other").replace("</CoSimulation>", "</Other>").replace("<ModelExchange", "<Other2"), "neither a <CoSimulation> nor a <ModelExchange>"),
        ("twoids", XML.replace("modelIdentifier=\"array_tank3\"\n    canGetAndSetFMUState", "modelIdentifier=\"other\"\n    canGetAndSetFMUState"), "differs from <CoSimulation modelIdentifier"),
        ("badflag", XML.replace("mightReturnEarlyFromDoStep=\"true\"", "mightReturnEarlyFromDoStep=\"maybe\""), "mightReturnEarlyFromDoStep=\"maybe\" is not a boolean"),
        ("deep", XML.replace("<note>a tool annotation</note>", &"<a>".repeat(300)), "deeper than 256"),
        ("version4", XML.replace("fmiVersion=\"3.0\"", "fmiVersion=\"4.0\""), "not an FMI 2.0 or 3.0 FMU: fmiVersion is \"4.0\""),
    ];
    for (name, xml, want) in &cases {
        let e = open_err(d, name, xml, "x86_64-linux");
        assert!(e.contains(want), "{name}: `{want}` not in: {e}");
        // The description reader alone says the same.
        let md = ModelDescription::parse(xml);
        assert!(md.is_err(), "{name}");
    }
    // FMI 3.0 binaries live in binaries/x86_64-linux.
    let e = open_err(d, "oldplatform", XML, "linux64");
    assert!(
        e.contains("binaries/x86_64-linux/array_tank3.so") && e.contains("present: linux64"),
        "{e}"
    );
    // A library that is not FMI 3.0: the FMI 2.0 fixture under an FMI 3.0 description.
    let path = d.join("fmi2lib.fmu");
    write_zip(
        &path,
        &[
            ("modelDescription.xml", Entry::File(XML.as_bytes().to_vec())),
            (
                "binaries/x86_64-linux/array_tank3.so",
                Entry::File(std::fs::read(host_support::FOREIGN_SO).unwrap()),
            ),
        ],
    );
    let e = Fmu::open(&path).unwrap_err();
    assert!(matches!(e, Error::MissingSymbol { .. }), "{e}");
    assert!(e.to_string().contains("fmi3GetVersion"), "{e}");
    // A wrong instantiationToken: the FMU refuses to instantiate.
    let fmu = Fmu::open(package(
        d,
        "token",
        &XML.replace("{a7f3c2d1-array-tank3-0001}", "{other}"),
        "x86_64-linux",
    ))
    .unwrap();
    let e = fmu
        .instantiate3("t", &Instance3Options::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("returned NULL") && e.contains("wrong instantiationToken"),
        "{e}"
    );
}
