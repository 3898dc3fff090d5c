//! SSP archives beyond the two-component loop, and the master's limits:
//!
//! - components naming one source share one unpacked FMU (1 unpack for
//!   200 components), and two of an FMU declaring
//!   canBeInstantiatedOnlyOncePerProcess are refused by name;
//! - 100 000 connections are checked (hash look-ups) and a duplicate among
//!   them is still named;
//! - `cosim` refuses a step that does not advance time (1e17 + 4 = 1e17);
//! - the SSD carries OMSimulator's vendor annotation (the system's kind),
//!   fmpy still validates it against the SSP 1.0 schema, and our reader
//!   takes its step;
//! - `export-system` + `cosim` run an FMI 3.0 Co-Simulation plant (equal to
//!   the FMI 2.0 loop).

mod e2e_support;

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use e2e_support::*;
use fmu::ssp::{
    Component, Connection, Connector, ConnectorKind, SspArchive, SystemStructure, parse_ssd,
    write_ssd, write_ssp,
};
use qimpc_integration::controller_library;

/// The room plant's outputs as connectors.
fn room_outputs() -> Vec<Connector> {
    ["T1", "T2", "T3"]
        .iter()
        .map(|n| Connector {
            name: n.to_string(),
            kind: ConnectorKind::Output,
        })
        .collect()
}

/// A system of `n` room components, all of `source`.
fn rooms(n: usize, source: &str) -> SystemStructure {
    SystemStructure {
        name: "many".into(),
        components: (0..n)
            .map(|i| Component {
                name: format!("room{i}"),
                source: source.into(),
                connectors: room_outputs(),
            })
            .collect(),
        connections: vec![],
        start_time: Some(0.0),
        stop_time: Some(0.5),
        step_size: Some(0.1),
    }
}

#[test]
fn components_naming_one_source_share_one_unpacked_fmu() {
    let dir = tempdir();
    let room = plant("room");
    let ssp = dir.path().join("many.ssp");
    let source = "resources/room.fmu".to_string();
    write_ssp(
        &ssp,
        &rooms(200, &source),
        &[(source.clone(), room.clone())],
    )
    .unwrap();
    let archive = SspArchive::open(&ssp).unwrap();
    assert_eq!(archive.fmus.len(), 200);
    assert_eq!(archive.unpacked, 1, "one unpack for one distinct source");
    assert!(
        archive
            .fmus
            .iter()
            .all(|f| std::sync::Arc::ptr_eq(f, &archive.fmus[0]))
    );
    // Two distinct sources: two unpacks.
    let mut sys = rooms(4, &source);
    sys.components[3].source = "resources/room2.fmu".into();
    write_ssp(
        &ssp,
        &sys,
        &[
            (source.clone(), room.clone()),
            ("resources/room2.fmu".into(), room.clone()),
        ],
    )
    .unwrap();
    assert_eq!(SspArchive::open(&ssp).unwrap().unpacked, 2);
    // The shared FMU runs: every component the same trajectory.
    let r = fmu::ssp::cosimulate(&SspArchive::open(&ssp).unwrap(), &Default::default()).unwrap();
    assert_eq!(r.rows.len(), 6, "0..0.5 by the SSD's step 0.1");
    for row in &r.rows {
        assert_eq!(
            row.1[0..3],
            row.1[9..12],
            "room0 and room3 at t = {}",
            row.0
        );
    }

    // An FMU that may be instantiated once per process: two components of
    // it are refused by name.
    let once = dir.path().join("once.fmu");
    rewrite_description(&room, &once, |xml| {
        xml.replacen(
            "canBeInstantiatedOnlyOncePerProcess=\"false\"",
            "canBeInstantiatedOnlyOncePerProcess=\"true\"",
            1,
        )
    });
    write_ssp(&ssp, &rooms(2, &source), &[(source.clone(), once)]).unwrap();
    let e = SspArchive::open(&ssp).err().expect("refused").to_string();
    assert!(
        e.contains("components `room0` and `room1` both run resources/room.fmu")
            && e.contains("canBeInstantiatedOnlyOncePerProcess"),
        "{e}"
    );
}

/// Copies the FMU archive `from` to `to` with its description rewritten.
fn rewrite_description(from: &Path, to: &Path, edit: impl Fn(&str) -> String) {
    let mut zin = zip::ZipArchive::new(std::fs::File::open(from).unwrap()).unwrap();
    let mut zout = zip::ZipWriter::new(std::fs::File::create(to).unwrap());
    let opts = zip::write::SimpleFileOptions::default();
    for i in 0..zin.len() {
        let mut e = zin.by_index(i).unwrap();
        let name = e.name().to_string();
        if e.is_dir() {
            zout.add_directory(name, opts).unwrap();
            continue;
        }
        let mut bytes = Vec::new();
        e.read_to_end(&mut bytes).unwrap();
        if name == "modelDescription.xml" {
            bytes = edit(&String::from_utf8(bytes).unwrap()).into_bytes();
        }
        zout.start_file(name, opts).unwrap();
        zout.write_all(&bytes).unwrap();
    }
    zout.finish().unwrap();
}

#[test]
fn a_hundred_thousand_connections_are_checked_and_a_duplicate_named() {
    let n = 100_000;
    let k = |name: String, kind| Connector { name, kind };
    let mut sys = SystemStructure {
        name: "wide".into(),
        components: vec![
            Component {
                name: "a".into(),
                source: "resources/a.fmu".into(),
                connectors: (0..n)
                    .map(|i| k(format!("y{i}"), ConnectorKind::Output))
                    .collect(),
            },
            Component {
                name: "b".into(),
                source: "resources/b.fmu".into(),
                connectors: (0..n)
                    .map(|i| k(format!("u{i}"), ConnectorKind::Input))
                    .collect(),
            },
        ],
        connections: (0..n)
            .map(|i| Connection {
                start_element: "a".into(),
                start_connector: format!("y{i}"),
                end_element: "b".into(),
                end_connector: format!("u{i}"),
            })
            .collect(),
        start_time: None,
        stop_time: None,
        step_size: None,
    };
    let parsed = parse_ssd(&write_ssd(&sys), "wide.ssd").unwrap();
    assert_eq!(parsed.connections.len(), n);
    // The last connection feeds an input fed already.
    sys.connections[n - 1].end_connector = "u7".into();
    let e = parse_ssd(&write_ssd(&sys), "wide.ssd")
        .unwrap_err()
        .to_string();
    assert!(e.contains("input `b.u7` is connected twice"), "{e}");
}

#[test]
fn cosim_refuses_a_step_that_does_not_advance_time() {
    let dir = tempdir();
    let ssp = dir.path().join("one.ssp");
    let source = "resources/room.fmu".to_string();
    write_ssp(&ssp, &rooms(1, &source), &[(source, plant("room"))]).unwrap();
    for scheme in ["jacobi", "feedthrough"] {
        let e = run_code(
            &[
                "cosim",
                s(&ssp),
                "--scheme",
                scheme,
                "--start-time",
                "1e17",
                "--stop-time",
                "100000000000000064",
                "--step-size",
                "4",
            ],
            2,
        );
        assert!(
            e.contains("the step size 4 does not advance time at t = 100000000000000060")
                && e.contains("spacing of floating-point times there is 16"),
            "{scheme}: {e}"
        );
    }
}

/// The `SystemStructure.ssd` text of the archive `ssp`.
fn ssd_text(ssp: &Path) -> String {
    let mut zip = zip::ZipArchive::new(std::fs::File::open(ssp).unwrap()).unwrap();
    let mut text = String::new();
    zip.by_name("SystemStructure.ssd")
        .unwrap()
        .read_to_string(&mut text)
        .unwrap();
    text
}

/// A room policy controller (trained for 2 steps) in `dir`.
fn room_controller(dir: &Path) -> PathBuf {
    let policy = train_online(dir, "room", 2).join("policy.json");
    let ctrl = dir.join("room_qimpc.fmu");
    run_ok(&[
        "export-controller",
        "--policy",
        s(&policy),
        "--plant",
        s(&plant("room")),
        "--library",
        s(&controller_library()),
        "-o",
        s(&ctrl),
    ]);
    ctrl
}

#[test]
fn the_ssd_carries_omsimulators_annotation_and_stays_valid_ssp() {
    let dir = tempdir();
    let d = dir.path();
    let ctrl = room_controller(d);
    let ssp = loop_archive(d, "room", &plant("room"), &ctrl);
    let text = ssd_text(&ssp);
    let doc = roxmltree::Document::parse(&text).unwrap();
    let ns_ssd = "http://ssp-standard.org/SSP1/SystemStructureDescription";
    let ns_ssc = "http://ssp-standard.org/SSP1/SystemStructureCommon";
    let ns_oms = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd";
    let system = doc
        .root_element()
        .children()
        .find(|n| n.has_tag_name((ns_ssd, "System")))
        .unwrap();
    // Where OMSimulator looks: the system's ssd:Annotations (its last
    // child, as SSP 1.0 orders them) / ssc:Annotation type="org.openmodelica"
    // / oms:Annotations / oms:SimulationInformation / oms:FixedStepMaster.
    let last = system.children().rfind(|n| n.is_element()).unwrap();
    assert!(last.has_tag_name((ns_ssd, "Annotations")), "{text}");
    let ann = last
        .children()
        .find(|n| n.has_tag_name((ns_ssc, "Annotation")))
        .unwrap();
    assert_eq!(ann.attribute("type"), Some("org.openmodelica"));
    let info = ann
        .children()
        .find(|n| n.has_tag_name((ns_oms, "Annotations")))
        .and_then(|a| {
            a.children()
                .find(|n| n.has_tag_name((ns_oms, "SimulationInformation")))
        })
        .unwrap();
    let master = info
        .children()
        .find(|n| n.has_tag_name((ns_oms, "FixedStepMaster")))
        .unwrap();
    assert_eq!(master.attribute("description"), Some("oms-ma"));
    let h = qimpc_integration::ssp_check::step_size(&plant("room"));
    assert_eq!(
        master.attribute("stepSize"),
        Some(format!("{h:?}").as_str())
    );
    // Our reader takes the step; fmpy's validates the SSD against SSP 1.0.
    let parsed = parse_ssd(&text, "x.ssd").unwrap();
    assert_eq!(parsed.step_size, Some(h));
    let out = qimpc_integration::python(
        "import sys\nfrom fmpy.ssp.ssd import read_ssd\n\
         s = read_ssd(sys.argv[1], validate=True)\nprint(len(s.system.elements))",
        &[s(&ssp)],
    );
    assert_eq!(out.trim(), "2", "fmpy reads the two components");
    // A bad step in the annotation is named.
    let bad = text.replace(&format!("stepSize=\"{h:?}\""), "stepSize=\"-1\"");
    let e = parse_ssd(&bad, "x.ssd").unwrap_err().to_string();
    assert!(e.contains("FixedStepMaster stepSize=\"-1\""), "{e}");
}

/// `cosim` (scheme `scheme`) of plant + controller for 5 room steps.
fn loop_rows(d: &Path, name: &str, plant: &Path, ctrl: &Path, scheme: &str) -> Vec<Vec<f64>> {
    let dir = d.join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let ssp = loop_archive(&dir, "room", plant, ctrl);
    let h = qimpc_integration::ssp_check::step_size(plant);
    let out = dir.join(format!("{scheme}.csv"));
    let (header, rows) = cosim_csv(
        &ssp,
        scheme,
        &format!("{:?}", 5.0 * h),
        &format!("{h:?}"),
        &out,
    );
    assert!(header.iter().any(|c| c == "plant.T1"), "{header:?}");
    rows
}

#[test]
fn export_system_and_cosim_run_fmi3_plants() {
    let dir = tempdir();
    let d = dir.path();
    let ctrl = room_controller(d);
    let fmi3 = qimpc_integration::fmus3().join("room.fmu");
    for scheme in ["feedthrough", "jacobi"] {
        let fmi2 = loop_rows(d, &format!("fmi2-{scheme}"), &plant("room"), &ctrl, scheme);
        let three = loop_rows(d, &format!("fmi3-{scheme}"), &fmi3, &ctrl, scheme);
        assert_eq!(three.len(), fmi2.len());
        let worst = fmi2
            .iter()
            .flatten()
            .zip(three.iter().flatten())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            worst <= 1e-12,
            "{scheme}: FMI 3.0 loop vs FMI 2.0: {worst:e}"
        );
        eprintln!("{scheme}: FMI 3.0 CS loop {worst:e} from the FMI 2.0 CS loop");
    }
}
