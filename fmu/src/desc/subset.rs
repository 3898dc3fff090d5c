//! What `fmi-schema` knows of FMI 2.0: the DOM written back with only those
//! elements and attributes (the fallback when the crate refuses the raw
//! text), and the lint that names a malformed value before the crate does.

use std::fmt::Write as _;

use super::*;

pub(super) fn lint_variables(doc: &roxmltree::Document<'_>) -> Result<(), DescError> {
    let vars = doc
        .descendants()
        .filter(|n| n.is_element() && n.tag_name().name() == "ScalarVariable");
    for sv in vars {
        let name = sv.attribute("name").unwrap_or("?").to_string();
        let Some(elem) = sv
            .children()
            .find(|c| c.is_element() && c.tag_name().name() != "Annotations")
        else {
            continue;
        };
        let ty = match elem.tag_name().name() {
            "Real" => VarType::Real,
            "Integer" => VarType::Integer,
            "Boolean" => VarType::Boolean,
            "Enumeration" => VarType::Enumeration,
            _ => continue,
        };
        if let Some(t) = elem.attribute("start") {
            Value::parse(ty, t).map_err(|m| DescError::Variable {
                name: name.clone(),
                message: format!("start: {m}"),
            })?;
        }
        for attr in ["min", "max", "nominal"] {
            if let Some(t) = elem.attribute(attr) {
                if parse_f64(t.trim()).is_none() {
                    return Err(DescError::Variable {
                        name,
                        message: format!("{attr}=\"{t}\" is not a number"),
                    });
                }
            }
        }
    }
    Ok(())
}

/// Which attributes and children of each element `fmi-schema` accepts.
fn known(element: &str) -> (&'static [&'static str], &'static [&'static str]) {
    match element {
        "fmiModelDescription" => (
            &[
                "fmiVersion",
                "modelName",
                "guid",
                "description",
                "author",
                "version",
                "copyright",
                "license",
                "generationTool",
                "generationDateAndTime",
                "variableNamingConvention",
                "numberOfEventIndicators",
            ],
            &[
                "ModelExchange",
                "CoSimulation",
                "LogCategories",
                "DefaultExperiment",
                "UnitDefinitions",
                "TypeDefinitions",
                "ModelVariables",
                "ModelStructure",
            ],
        ),
        "CoSimulation" => (
            &[
                "modelIdentifier",
                "needsExecutionTool",
                "canHandleVariableCommunicationStepSize",
                "canInterpolateInputs",
                "maxOutputDerivativeOrder",
                "canRunAsynchronuously",
                "canBeInstantiatedOnlyOncePerProcess",
                "canNotUseMemoryManagementFunctions",
                "canGetAndSetFMUstate",
                "canSerializeFMUstate",
                "providesDirectionalDerivative",
            ],
            &["SourceFiles"],
        ),
        "ModelExchange" => (
            &[
                "modelIdentifier",
                "needsExecutionTool",
                "completedIntegratorStepNotNeeded",
                "canBeInstantiatedOnlyOncePerProcess",
                "canNotUseMemoryManagementFunctions",
                "canGetAndSetFMUstate",
                "canSerializeFMUstate",
                "providesDirectionalDerivative",
            ],
            &["SourceFiles"],
        ),
        "SourceFiles" => (&[], &["File"]),
        "File" => (&["name"], &[]),
        "LogCategories" => (&[], &["Category"]),
        "Category" => (&["name", "description"], &[]),
        "DefaultExperiment" => (&["startTime", "stopTime", "tolerance", "stepSize"], &[]),
        "UnitDefinitions" => (&[], &["Unit"]),
        "Unit" => (&["name"], &["BaseUnit", "DisplayUnit"]),
        "BaseUnit" => (
            &[
                "kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset",
            ],
            &[],
        ),
        "DisplayUnit" => (&["name", "factor", "offset", "inverse"], &[]),
        "TypeDefinitions" => (&[], &["SimpleType"]),
        "SimpleType" => (
            &["name", "description"],
            &["Real", "Integer", "Boolean", "String", "Enumeration"],
        ),
        "ModelVariables" => (&[], &["ScalarVariable"]),
        "ScalarVariable" => (
            &[
                "name",
                "valueReference",
                "description",
                "causality",
                "variability",
                "initial",
            ],
            &["Real", "Integer", "Boolean", "String", "Enumeration"],
        ),
        "ModelStructure" => (&[], &["Outputs", "Derivatives", "InitialUnknowns"]),
        "Outputs" | "Derivatives" | "InitialUnknowns" => (&[], &["Unknown"]),
        "Unknown" => (&["index", "dependencies", "dependenciesKind"], &[]),
        _ => (&[], &[]),
    }
}

/// Attributes `fmi-schema` reads as `bool` (it wants `true`/`false`; the XSD
/// also allows `1`/`0`).
const BOOL_ATTRS: &[&str] = &[
    "needsExecutionTool",
    "canHandleVariableCommunicationStepSize",
    "canInterpolateInputs",
    "canRunAsynchronuously",
    "canBeInstantiatedOnlyOncePerProcess",
    "canNotUseMemoryManagementFunctions",
    "canGetAndSetFMUstate",
    "canSerializeFMUstate",
    "providesDirectionalDerivative",
    "completedIntegratorStepNotNeeded",
    "relativeQuantity",
    "unbounded",
    "reinit",
    "inverse",
];

/// Writes the part of the document `fmi-schema` knows: annotations, tool
/// attributes, namespaces and unknown elements are left out. The attributes
/// `fmi-schema` drops anyway are read from the DOM later.
pub(super) fn schema_subset(doc: &roxmltree::Document<'_>) -> String {
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    write_known(doc.root_element(), None, &mut out);
    out
}

fn write_known(node: roxmltree::Node<'_, '_>, parent: Option<&str>, out: &mut String) {
    let name = node.tag_name().name();
    // The type element of a variable or simple type: attributes are copied
    // (fmi-schema ignores unknown ones there), children (Item) are dropped.
    let type_element = matches!(parent, Some("ScalarVariable" | "SimpleType"));
    let (attrs, children) = if type_element {
        (&[][..], &[][..])
    } else {
        known(name)
    };
    let _ = write!(out, "<{name}");
    for a in node.attributes() {
        if a.namespace().is_some() {
            continue;
        }
        let keep = if type_element {
            !(name == "String" || name == "Enumeration")
        } else {
            attrs.contains(&a.name())
        };
        if !keep {
            continue;
        }
        let mut value = a.value();
        if BOOL_ATTRS.contains(&a.name()) || (name == "Boolean" && a.name() == "start") {
            value = match value.trim() {
                "1" => "true",
                "0" => "false",
                v => v,
            };
        }
        let _ = write!(out, " {}=\"{}\"", a.name(), escape(value));
    }
    out.push('>');
    for child in node.children().filter(|c| c.is_element()) {
        if children.contains(&child.tag_name().name()) {
            write_known(child, Some(name), out);
        }
    }
    let _ = write!(out, "</{name}>");
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('"', "&quot;")
}
