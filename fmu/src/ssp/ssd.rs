//! `SystemStructure.ssd`: written by hand (a small, fixed shape), read with
//! roxmltree.

use std::collections::{HashMap, HashSet};
use std::fmt::Write;

use super::{Component, Connection, Connector, ConnectorKind, SspError, SystemStructure};
use crate::vocab::esc;

const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
/// OMSimulator's annotation namespace (as that tool writes it).
const NS_OMS: &str =
    "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd";
/// The `type` of OMSimulator's vendor annotation.
pub const OMS_ANNOTATION: &str = "org.openmodelica";

/// The SSD text of `s` (SSP 1.0).
pub fn write_ssd(s: &SystemStructure) -> String {
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<ssd:SystemStructureDescription xmlns:ssc=\"{NS_SSC}\" xmlns:ssd=\"{NS_SSD}\" \
         xmlns:oms=\"{NS_OMS}\" version=\"1.0\" name=\"{}\" generationTool=\"qimpc fmu::ssp\">",
        esc(&s.name)
    );
    let _ = writeln!(x, "  <ssd:System name=\"{}\">", esc(&s.name));
    x.push_str("    <ssd:Elements>\n");
    for c in &s.components {
        let _ = writeln!(
            x,
            "      <ssd:Component name=\"{}\" type=\"application/x-fmu-sharedlibrary\" source=\"{}\">",
            esc(&c.name),
            esc(&c.source)
        );
        x.push_str("        <ssd:Connectors>\n");
        for k in &c.connectors {
            let _ = writeln!(
                x,
                "          <ssd:Connector name=\"{}\" kind=\"{}\"><ssc:Real/></ssd:Connector>",
                esc(&k.name),
                k.kind.name()
            );
        }
        x.push_str("        </ssd:Connectors>\n");
        x.push_str("      </ssd:Component>\n");
    }
    x.push_str("    </ssd:Elements>\n");
    x.push_str("    <ssd:Connections>\n");
    for c in &s.connections {
        let _ = writeln!(
            x,
            "      <ssd:Connection startElement=\"{}\" startConnector=\"{}\" endElement=\"{}\" endConnector=\"{}\"/>",
            esc(&c.start_element),
            esc(&c.start_connector),
            esc(&c.end_element),
            esc(&c.end_connector)
        );
    }
    x.push_str("    </ssd:Connections>\n");
    write_oms_annotation(&mut x, s.step_size);
    x.push_str("  </ssd:System>\n");
    if s.start_time.is_some() || s.stop_time.is_some() {
        x.push_str("  <ssd:DefaultExperiment");
        if let Some(t) = s.start_time {
            let _ = write!(x, " startTime=\"{t:?}\"");
        }
        if let Some(t) = s.stop_time {
            let _ = write!(x, " stopTime=\"{t:?}\"");
        }
        x.push_str("/>\n");
    }
    x.push_str("</ssd:SystemStructureDescription>\n");
    x
}

/// The system's vendor annotation for OMSimulator, which reads the kind of
/// a system (here weakly coupled: its fixed-step master `oms-ma`) only
/// from it: `ssd:Annotations` / `ssc:Annotation type="org.openmodelica"` /
/// `oms:Annotations` / `oms:SimulationInformation` / `oms:FixedStepMaster`,
/// the last child of `ssd:System` (as SSP 1.0 orders them).
fn write_oms_annotation(x: &mut String, step_size: Option<f64>) {
    x.push_str("    <ssd:Annotations>\n");
    let _ = writeln!(x, "      <ssc:Annotation type=\"{OMS_ANNOTATION}\">");
    x.push_str("        <oms:Annotations>\n          <oms:SimulationInformation>\n");
    x.push_str("            <oms:FixedStepMaster description=\"oms-ma\"");
    if let Some(h) = step_size {
        let _ = write!(x, " stepSize=\"{h:?}\"");
    }
    x.push_str(" absoluteTolerance=\"0.0001\" relativeTolerance=\"0.0001\"/>\n");
    x.push_str("          </oms:SimulationInformation>\n        </oms:Annotations>\n");
    x.push_str("      </ssc:Annotation>\n    </ssd:Annotations>\n");
}

/// The `stepSize` of an OMSimulator fixed-step master annotation of
/// `system`, if it has one (other annotations are ignored).
fn oms_step_size<'a>(system: roxmltree::Node<'a, '_>) -> Option<&'a str> {
    system
        .children()
        .filter(|n| n.has_tag_name((NS_SSD, "Annotations")))
        .flat_map(|n| n.children())
        .filter(|n| {
            n.has_tag_name((NS_SSC, "Annotation")) && n.attribute("type") == Some(OMS_ANNOTATION)
        })
        .flat_map(|n| n.descendants())
        .find(|n| n.has_tag_name((NS_OMS, "FixedStepMaster")))?
        .attribute("stepSize")
}

/// Reads an SSD: one system of FMU components with Real connectors and
/// connections between them (nested systems, parameter bindings and
/// signal dictionaries are refused by name). `origin` names it in errors.
pub fn parse_ssd(text: &str, origin: &str) -> Result<SystemStructure, SspError> {
    let bad = |message: String| SspError::Ssd {
        origin: origin.into(),
        message,
    };
    crate::limits::check_xml_depth(text, crate::limits::MAX_XML_DEPTH).map_err(|e| {
        bad(format!(
            "nested deeper than {} elements at line {}",
            crate::limits::MAX_XML_DEPTH,
            e.line
        ))
    })?;
    let doc = roxmltree::Document::parse(text).map_err(|e| bad(format!("not XML: {e}")))?;
    let root = doc.root_element();
    let is = |n: &roxmltree::Node, ns: &str, name: &str| {
        n.is_element() && n.tag_name().name() == name && n.tag_name().namespace() == Some(ns)
    };
    if !is(&root, NS_SSD, "SystemStructureDescription") {
        return Err(bad(format!(
            "the root element is <{}>, not ssd:SystemStructureDescription",
            root.tag_name().name()
        )));
    }
    let system = root
        .children()
        .find(|n| is(n, NS_SSD, "System"))
        .ok_or_else(|| bad("no ssd:System".into()))?;
    let name = system.attribute("name").unwrap_or("system").to_string();
    let num = |n: roxmltree::Node, a: &str| -> Result<Option<f64>, SspError> {
        n.attribute(a)
            .map(|v| {
                v.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| bad(format!("DefaultExperiment {a}=\"{v}\" is not a number")))
            })
            .transpose()
    };
    let (mut start_time, mut stop_time) = (None, None);
    if let Some(e) = root.children().find(|n| is(n, NS_SSD, "DefaultExperiment")) {
        start_time = num(e, "startTime")?;
        stop_time = num(e, "stopTime")?;
    }
    let mut components = Vec::new();
    let mut connections = Vec::new();
    for part in system.children().filter(|n| n.is_element()) {
        match part.tag_name().name() {
            "Elements" => {
                for el in part.children().filter(|n| n.is_element()) {
                    if !is(&el, NS_SSD, "Component") {
                        return Err(bad(format!(
                            "element <{}> in ssd:Elements: this master runs components only (no nested systems)",
                            el.tag_name().name()
                        )));
                    }
                    let cname = el
                        .attribute("name")
                        .ok_or_else(|| bad("a component has no name".into()))?;
                    let source = el
                        .attribute("source")
                        .ok_or_else(|| bad(format!("component `{cname}` has no source")))?;
                    if let Some(ty) = el.attribute("type") {
                        if ty != "application/x-fmu-sharedlibrary" {
                            return Err(bad(format!(
                                "component `{cname}` has type {ty}: this master runs FMUs only"
                            )));
                        }
                    }
                    let mut connectors = Vec::new();
                    for k in el
                        .children()
                        .filter(|n| is(n, NS_SSD, "Connectors"))
                        .flat_map(|n| n.children().filter(|m| is(m, NS_SSD, "Connector")))
                    {
                        let kname = k
                            .attribute("name")
                            .ok_or_else(|| bad(format!("a connector of `{cname}` has no name")))?;
                        let kind = match k.attribute("kind") {
                            Some("input") => ConnectorKind::Input,
                            Some("output") => ConnectorKind::Output,
                            other => {
                                return Err(bad(format!(
                                    "connector `{cname}.{kname}` has kind {}: inputs and outputs only",
                                    other.unwrap_or("(none)")
                                )));
                            }
                        };
                        let ty = k.children().find(|n| n.is_element());
                        if let Some(ty) = ty.filter(|t| t.tag_name().namespace() == Some(NS_SSC)) {
                            if ty.tag_name().name() != "Real" {
                                return Err(bad(format!(
                                    "connector `{cname}.{kname}` is {}: this master connects Reals only",
                                    ty.tag_name().name()
                                )));
                            }
                        }
                        connectors.push(Connector {
                            name: kname.into(),
                            kind,
                        });
                    }
                    components.push(Component {
                        name: cname.into(),
                        source: source.into(),
                        connectors,
                    });
                }
            }
            "Connections" => {
                for c in part.children().filter(|n| is(n, NS_SSD, "Connection")) {
                    let get = |a: &str| {
                        c.attribute(a)
                            .map(str::to_string)
                            .ok_or_else(|| bad(format!("a connection has no {a}")))
                    };
                    connections.push(Connection {
                        start_element: get("startElement")?,
                        start_connector: get("startConnector")?,
                        end_element: get("endElement")?,
                        end_connector: get("endConnector")?,
                    });
                }
            }
            "Connectors" | "ParameterBindings" | "SignalDictionaries" => {
                return Err(bad(format!(
                    "ssd:System has <{}>: this master runs closed systems of FMUs only",
                    part.tag_name().name()
                )));
            }
            _ => {}
        }
    }
    let step_size = oms_step_size(system)
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|h| h.is_finite() && *h > 0.0)
                .ok_or_else(|| {
                    bad(format!(
                        "the {OMS_ANNOTATION} annotation's FixedStepMaster stepSize=\"{v}\" \
                         is not a positive number"
                    ))
                })
        })
        .transpose()?;
    let s = SystemStructure {
        name,
        components,
        connections,
        start_time,
        stop_time,
        step_size,
    };
    check(&s).map_err(bad)?;
    Ok(s)
}

/// Names unique, every connection from a declared output to a declared
/// input, each input fed at most once (hash look-ups: linear in the
/// connectors and connections).
fn check(s: &SystemStructure) -> Result<(), String> {
    let mut kinds: HashMap<&str, HashMap<&str, ConnectorKind>> = HashMap::new();
    for c in &s.components {
        let mut connectors = HashMap::new();
        for k in &c.connectors {
            connectors.entry(k.name.as_str()).or_insert(k.kind);
        }
        if kinds.insert(c.name.as_str(), connectors).is_some() {
            return Err(format!("component name `{}` is used twice", c.name));
        }
    }
    let kind = |el: &str, k: &str| {
        kinds
            .get(el)
            .ok_or_else(|| format!("a connection names component `{el}`, which the system lacks"))?
            .get(k)
            .copied()
            .ok_or_else(|| {
                format!("a connection names connector `{el}.{k}`, which is not declared")
            })
    };
    let mut fed = HashSet::new();
    for c in &s.connections {
        if kind(&c.start_element, &c.start_connector)? != ConnectorKind::Output {
            return Err(format!(
                "connection from `{}.{}`, which is not an output",
                c.start_element, c.start_connector
            ));
        }
        if kind(&c.end_element, &c.end_connector)? != ConnectorKind::Input {
            return Err(format!(
                "connection to `{}.{}`, which is not an input",
                c.end_element, c.end_connector
            ));
        }
        let end = (c.end_element.as_str(), c.end_connector.as_str());
        if !fed.insert(end) {
            return Err(format!("input `{}.{}` is connected twice", end.0, end.1));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn system() -> SystemStructure {
        let k = |n: &str, kind| Connector {
            name: n.into(),
            kind,
        };
        SystemStructure {
            name: "loop".into(),
            components: vec![
                Component {
                    name: "plant".into(),
                    source: "resources/room.fmu".into(),
                    connectors: vec![
                        k("T1", ConnectorKind::Output),
                        k("P1", ConnectorKind::Input),
                    ],
                },
                Component {
                    name: "controller".into(),
                    source: "resources/c&d.fmu".into(),
                    connectors: vec![
                        k("T1", ConnectorKind::Input),
                        k("P1", ConnectorKind::Output),
                    ],
                },
            ],
            connections: vec![
                Connection {
                    start_element: "plant".into(),
                    start_connector: "T1".into(),
                    end_element: "controller".into(),
                    end_connector: "T1".into(),
                },
                Connection {
                    start_element: "controller".into(),
                    start_connector: "P1".into(),
                    end_element: "plant".into(),
                    end_connector: "P1".into(),
                },
            ],
            start_time: Some(0.0),
            stop_time: Some(2.5),
            step_size: Some(0.25),
        }
    }

    #[test]
    fn an_ssd_round_trips() {
        let s = system();
        assert_eq!(parse_ssd(&write_ssd(&s), "x.ssd").unwrap(), s);
    }

    #[test]
    fn omsimulators_annotation_is_written_and_read_and_others_ignored() {
        let s = system();
        let text = write_ssd(&s);
        let at = |needle: &str| {
            text.find(needle)
                .unwrap_or_else(|| panic!("{needle}: {text}"))
        };
        // After the connections, inside the system, in OMSimulator's nesting.
        assert!(at("</ssd:Connections>") < at("<ssd:Annotations>"));
        assert!(at("<ssd:Annotations>") < at("<ssc:Annotation type=\"org.openmodelica\">"));
        assert!(
            at("<oms:SimulationInformation>")
                < at("<oms:FixedStepMaster description=\"oms-ma\" stepSize=\"0.25\"")
        );
        assert!(at("</ssd:Annotations>") < at("</ssd:System>"));
        assert!(text.contains("xmlns:oms=\"https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd\""));
        // Without a step: the master's kind still, no stepSize.
        let mut t = system();
        t.step_size = None;
        let text = write_ssd(&t);
        assert!(text.contains("<oms:FixedStepMaster description=\"oms-ma\" absoluteTolerance"));
        assert_eq!(parse_ssd(&text, "x.ssd").unwrap(), t);
        // Another tool's annotation (and an SSD without any) is ignored.
        let other = write_ssd(&s).replace("org.openmodelica", "com.example");
        assert_eq!(parse_ssd(&other, "x.ssd").unwrap().step_size, None);
    }

    #[test]
    fn bad_connections_are_named() {
        let mut s = system();
        s.connections[0].end_connector = "P1".into();
        let e = parse_ssd(&write_ssd(&s), "x.ssd").unwrap_err().to_string();
        assert!(
            e.contains("to `controller.P1`, which is not an input"),
            "{e}"
        );
        let mut s = system();
        s.connections[1].start_element = "nobody".into();
        let e = parse_ssd(&write_ssd(&s), "x.ssd").unwrap_err().to_string();
        assert!(e.contains("component `nobody`"), "{e}");
        let e = parse_ssd("<a/>", "x.ssd").unwrap_err().to_string();
        assert!(e.starts_with("x.ssd: the root element is <a>"), "{e}");
    }
}
