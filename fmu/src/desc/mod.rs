//! `modelDescription.xml` of an FMI 2.0 Co-Simulation FMU.
//!
//! The text is parsed with `fmi-schema` (the schema crate of the `fmi`
//! family). That crate is stricter than the FMI 2.0 XSD in places: it
//! rejects unknown attributes on the root element (`xmlns:xsi`, tool
//! attributes), `<Annotations>` inside a `ScalarVariable` and the
//! `canHandleMultipleSetPerTimeInstant` attribute, and it drops the `unit`,
//! `min`, `max` and `nominal` of a variable as well as String and
//! Enumeration start values. So the description is also read as a plain DOM
//! (roxmltree): when `fmi-schema` rejects the raw text, the DOM is written
//! back with only the elements and attributes `fmi-schema` knows and parsed
//! again ([`ModelDescription::schema_fallback`] then says why), and the
//! attributes it drops are taken from the DOM.
//!
//! A description is refused with a [`DescError`] when it is not well-formed
//! XML, not FMI 2.0 or 3.0, has no `guid`, or has no `<CoSimulation>` element.
//!
//! FMI 3.0 descriptions (`fmiVersion="3.x"`) are read from the DOM alone
//! (`fmi3` below): fmi-schema 0.8's FMI 3.0 model refuses `unit` and
//! `nominal` on `Float64` variables, which every plant here declares.
#![deny(unsafe_code)]

use std::collections::HashMap;
use std::fmt;
use std::io::Read;
use std::path::Path;

use fmi_schema::fmi2 as schema;

mod fmi2;
mod fmi3;
mod subset;
#[cfg(test)]
mod tests;

use subset::{lint_variables, schema_subset};
use thiserror::Error;

pub use crate::vocab::{Causality, Initial, Variability};

/// Why a model description was refused.
#[derive(Debug, Error)]
pub enum DescError {
    /// The file could not be read.
    #[error("cannot read {path}: {message}")]
    Read {
        /// The file or archive.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// Not well-formed XML.
    #[error("modelDescription.xml is not well-formed XML: {0}")]
    Xml(String),
    /// Elements nested deeper than [`crate::limits::MAX_XML_DEPTH`].
    #[error(
        "modelDescription.xml nests elements deeper than {limit} levels (line {line}); refused before parsing"
    )]
    TooDeep {
        /// The line of the first element past the limit.
        line: usize,
        /// The limit.
        limit: usize,
    },
    /// The root element is not `fmiModelDescription`.
    #[error("modelDescription.xml: root element is <{0}>, expected <fmiModelDescription>")]
    Root(String),
    /// The description is for neither FMI 2.0 nor FMI 3.0.
    #[error("not an FMI 2.0 or 3.0 FMU: fmiVersion is \"{0}\"")]
    Version(String),
    /// The mandatory `guid` attribute is missing.
    #[error("modelDescription.xml: <fmiModelDescription> has no guid attribute")]
    MissingGuid,
    /// There is no `<CoSimulation>` element.
    #[error(
        "not a Co-Simulation or Model Exchange FMU: modelDescription.xml has neither a <CoSimulation> nor a <ModelExchange> element"
    )]
    NoCoSimulation,
    /// The description does not match the FMI 2.0 schema.
    #[error("modelDescription.xml does not match the FMI 2.0 schema: {0}")]
    Schema(String),
    /// One variable is malformed.
    #[error("modelDescription.xml: variable \"{name}\": {message}")]
    Variable {
        /// The variable's name.
        name: String,
        /// What is wrong with it.
        message: String,
    },
}

/// The type of a scalar variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VarType {
    /// `fmi2Real`.
    Real,
    /// `fmi2Integer`.
    Integer,
    /// `fmi2Boolean`.
    Boolean,
    /// `fmi2String`.
    String,
    /// An enumeration, accessed as `fmi2Integer`.
    Enumeration,
}

impl VarType {
    /// The element name used by the standard (`"Real"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Self::Real => "Real",
            Self::Integer => "Integer",
            Self::Boolean => "Boolean",
            Self::String => "String",
            Self::Enumeration => "Enumeration",
        }
    }
}

impl fmt::Display for VarType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A typed value of a scalar variable (a start value, or one to set).
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A Real.
    Real(f64),
    /// An Integer or Enumeration.
    Integer(i32),
    /// A Boolean.
    Boolean(bool),
    /// A String.
    String(String),
}

impl Value {
    /// Parses `text` as a value of type `ty` (`true`/`false`/`1`/`0` for
    /// Booleans, as the XSD allows).
    pub fn parse(ty: VarType, text: &str) -> Result<Self, String> {
        let t = text.trim();
        Ok(match ty {
            VarType::Real => {
                Value::Real(parse_f64(t).ok_or_else(|| format!("\"{t}\" is not a Real"))?)
            }
            VarType::Integer | VarType::Enumeration => Value::Integer(
                t.parse::<i32>()
                    .map_err(|_| format!("\"{t}\" is not an Integer"))?,
            ),
            VarType::Boolean => Value::Boolean(match t {
                "true" | "1" => true,
                "false" | "0" => false,
                _ => return Err(format!("\"{t}\" is not a Boolean (true, false, 1, 0)")),
            }),
            VarType::String => Value::String(text.to_string()),
        })
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Real(v) => write!(f, "{v}"),
            Value::Integer(v) => write!(f, "{v}"),
            Value::Boolean(v) => write!(f, "{v}"),
            Value::String(v) => write!(f, "{v}"),
        }
    }
}

/// Parses an XSD double (`INF`, `-INF`, `NaN` included).
fn parse_f64(t: &str) -> Option<f64> {
    match t {
        "INF" => Some(f64::INFINITY),
        "-INF" => Some(f64::NEG_INFINITY),
        "NaN" => Some(f64::NAN),
        _ => t.parse().ok(),
    }
}

/// One `ScalarVariable`.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// The unique name.
    pub name: String,
    /// The value reference (the handle used by `fmi2Get*`/`fmi2Set*`).
    pub value_reference: u32,
    /// The description, if any.
    pub description: Option<String>,
    /// The causality (default `local`).
    pub causality: Causality,
    /// The variability (default `continuous`).
    pub variability: Variability,
    /// The `initial` attribute, if given.
    pub initial: Option<Initial>,
    /// The type.
    pub ty: VarType,
    /// The declared start value.
    pub start: Option<Value>,
    /// The `declaredType` (a `SimpleType` of `TypeDefinitions`).
    pub declared_type: Option<String>,
    /// The unit (from the variable, else from its declared type).
    pub unit: Option<String>,
    /// The lower bound (Real, Integer, Enumeration).
    pub min: Option<f64>,
    /// The upper bound.
    pub max: Option<f64>,
    /// The nominal value (Real).
    pub nominal: Option<f64>,
    /// For a derivative, the 1-based index of the state it is the derivative of.
    pub derivative: Option<u32>,
    /// FMI 3.0 arrays: the size of each dimension (empty for a scalar).
    /// Elements are addressed as `name[i]` (1-based, row-major, `name[i,j]`
    /// for two dimensions).
    pub dimensions: Vec<usize>,
    /// FMI 3.0 arrays: the start values of all elements, row-major (empty
    /// for a scalar, whose start is [`Variable::start`]).
    pub array_start: Vec<Value>,
}

impl Variable {
    /// The number of values: the product of the dimensions (1 for a scalar).
    pub fn size(&self) -> usize {
        self.dimensions.iter().product()
    }
}

/// The `<ModelExchange>` element: the model identifier and the capability flags.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ModelExchange {
    /// The name of the shared library (without extension).
    pub model_identifier: String,
    /// `needsExecutionTool`.
    pub needs_execution_tool: bool,
    /// Not `completedIntegratorStepNotNeeded`.
    pub needs_completed_integrator_step: bool,
    /// `canBeInstantiatedOnlyOncePerProcess`.
    pub can_be_instantiated_only_once_per_process: bool,
    /// `canNotUseMemoryManagementFunctions`.
    pub can_not_use_memory_management_functions: bool,
    /// `canGetAndSetFMUstate`.
    pub can_get_and_set_fmu_state: bool,
    /// `canSerializeFMUstate`.
    pub can_serialize_fmu_state: bool,
    /// `providesDirectionalDerivative`.
    pub provides_directional_derivative: bool,
}

/// The `<CoSimulation>` element: the model identifier and the capability flags.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CoSimulation {
    /// The name of the shared library (without extension).
    pub model_identifier: String,
    /// `needsExecutionTool`.
    pub needs_execution_tool: bool,
    /// `canHandleVariableCommunicationStepSize`.
    pub can_handle_variable_communication_step_size: bool,
    /// `canInterpolateInputs`.
    pub can_interpolate_inputs: bool,
    /// `maxOutputDerivativeOrder`.
    pub max_output_derivative_order: u32,
    /// `canRunAsynchronuously` (sic, as in the standard).
    pub can_run_asynchronuously: bool,
    /// `canBeInstantiatedOnlyOncePerProcess`.
    pub can_be_instantiated_only_once_per_process: bool,
    /// `canNotUseMemoryManagementFunctions`.
    pub can_not_use_memory_management_functions: bool,
    /// `canGetAndSetFMUstate`.
    pub can_get_and_set_fmu_state: bool,
    /// `canSerializeFMUstate`.
    pub can_serialize_fmu_state: bool,
    /// `providesDirectionalDerivative`.
    pub provides_directional_derivative: bool,
    /// FMI 3.0 `mightReturnEarlyFromDoStep`.
    pub might_return_early_from_do_step: bool,
    /// FMI 3.0 `hasEventMode`.
    pub has_event_mode: bool,
}

/// `<DefaultExperiment>`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DefaultExperiment {
    /// `startTime`.
    pub start_time: Option<f64>,
    /// `stopTime`.
    pub stop_time: Option<f64>,
    /// `tolerance`.
    pub tolerance: Option<f64>,
    /// `stepSize`: the preferred communication step.
    pub step_size: Option<f64>,
}

/// An FMI 2.0 Co-Simulation model description.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    /// `fmiVersion` (starts with `2.`).
    pub fmi_version: String,
    /// `modelName`.
    pub model_name: String,
    /// `guid`, passed to `fmi2Instantiate`.
    pub guid: String,
    /// `description`.
    pub description: Option<String>,
    /// `author`.
    pub author: Option<String>,
    /// `version` of the model.
    pub version: Option<String>,
    /// `generationTool`.
    pub generation_tool: Option<String>,
    /// `generationDateAndTime`.
    pub generation_date_and_time: Option<String>,
    /// `numberOfEventIndicators`.
    pub number_of_event_indicators: Option<u32>,
    /// Whether a `<ModelExchange>` element is present.
    pub has_model_exchange: bool,
    /// Whether a `<CoSimulation>` element is present.
    pub has_co_simulation: bool,
    /// The `<ModelExchange>` element, if present.
    pub model_exchange: Option<ModelExchange>,
    /// The `<CoSimulation>` element. For a Model-Exchange-only FMU
    /// (`has_co_simulation` false) it holds the attributes both elements
    /// share (model identifier, FMU-state flags) and no CS capability.
    pub co_simulation: CoSimulation,
    /// `<DefaultExperiment>`, if present.
    pub default_experiment: Option<DefaultExperiment>,
    /// The names of `<LogCategories>`.
    pub log_categories: Vec<String>,
    /// The number of `<Derivatives>` unknowns of `<ModelStructure>`.
    pub number_of_continuous_states: usize,
    /// All variables, in document order (index i is ScalarVariable i + 1).
    pub variables: Vec<Variable>,
    /// `Some(reason)` when `fmi-schema` rejected the raw text and the
    /// description was parsed from its schema-known subset instead.
    pub schema_fallback: Option<String>,
    /// FMI 3.0 variables of a type the host does not read or write
    /// (Float32, Int8..UInt64, Enumeration, Binary, Clock), as
    /// `name (Type)`; they are not in [`ModelDescription::variables`].
    pub unsupported_variables: Vec<String>,
    by_name: HashMap<String, usize>,
}

impl ModelDescription {
    /// Parses the text of a `modelDescription.xml`.
    pub fn parse(xml: &str) -> Result<Self, DescError> {
        let xml = xml.strip_prefix('\u{feff}').unwrap_or(xml);
        // roxmltree and fmi-schema recurse per element: a deep document
        // would overflow the stack, so depth is checked first, flat.
        crate::limits::check_xml_depth(xml, crate::limits::MAX_XML_DEPTH).map_err(|d| {
            DescError::TooDeep {
                line: d.line,
                limit: d.limit,
            }
        })?;
        let doc = roxmltree::Document::parse(xml).map_err(|e| DescError::Xml(e.to_string()))?;
        let root = doc.root_element();
        if root.tag_name().name() != "fmiModelDescription" {
            return Err(DescError::Root(root.tag_name().name().to_string()));
        }
        let version = root.attribute("fmiVersion").unwrap_or("");
        if version.starts_with("3.") {
            return fmi3::parse(&doc);
        }
        fmi2::parse(xml, &doc)
    }

    /// Reads the description of an FMU: a `.fmu` archive (only its
    /// `modelDescription.xml` entry is read), an extracted folder, or a
    /// `modelDescription.xml` file.
    pub fn read(path: &Path) -> Result<Self, DescError> {
        let read_err = |message: String| DescError::Read {
            path: path.display().to_string(),
            message,
        };
        let limit = crate::limits::MAX_DESCRIPTION_SIZE;
        let text = if path.is_dir() {
            // Inside a folder FMU: a link (to /dev/zero, to a file outside)
            // or a special file is not read.
            let bytes =
                crate::limits::read_inside_limited(&path.join("modelDescription.xml"), limit)
                    .map_err(|e| {
                        read_err(if e.kind() == std::io::ErrorKind::NotFound {
                            "there is no modelDescription.xml".into()
                        } else {
                            format!("modelDescription.xml: {e}")
                        })
                    })?;
            String::from_utf8(bytes)
                .map_err(|e| read_err(format!("modelDescription.xml is not UTF-8: {e}")))?
        } else if path.extension().is_some_and(|e| e == "xml") {
            crate::limits::read_to_string_limited(path, limit)
                .map_err(|e| read_err(e.to_string()))?
        } else {
            let mut file = std::fs::File::open(path).map_err(|e| read_err(e.to_string()))?;
            let mut magic = [0u8; 4];
            if file.read_exact(&mut magic).is_err()
                || !(magic == *b"PK\x03\x04" || magic == *b"PK\x05\x06")
            {
                return Err(read_err("not an FMU (not a zip archive)".into()));
            }
            let mut zip = zip::ZipArchive::new(file)
                .map_err(|e| read_err(format!("not a readable zip archive: {e}")))?;
            let entry = zip
                .by_name("modelDescription.xml")
                .map_err(|e| read_err(format!("modelDescription.xml: {e}")))?;
            let bytes = crate::limits::read_limited_from(entry, limit)
                .map_err(|e| read_err(format!("modelDescription.xml: {e}")))?;
            String::from_utf8(bytes)
                .map_err(|e| read_err(format!("modelDescription.xml is not UTF-8: {e}")))?
        };
        Self::parse(&text)
    }

    /// The variable called `name`.
    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.by_name.get(name).map(|&i| &self.variables[i])
    }

    /// The variable called `name`, or for an FMI 3.0 array element
    /// `name[i]` / `name[i,j]` the array it belongs to (the indices are
    /// checked when the handles are resolved).
    pub fn variable_or_element(&self, name: &str) -> Option<&Variable> {
        self.variable(name).or_else(|| {
            let base = name.strip_suffix(']')?.rsplit_once('[')?.0;
            self.variable(base).filter(|v| !v.dimensions.is_empty())
        })
    }

    /// The variables of a causality, in document order.
    pub fn variables_with(&self, causality: Causality) -> impl Iterator<Item = &Variable> {
        self.variables
            .iter()
            .filter(move |v| v.causality == causality)
    }

    /// The path of the Linux 64-bit binary inside an unpacked FMU
    /// (`binaries/linux64/` for FMI 2.0, `binaries/x86_64-linux/` for 3.0).
    pub fn linux64_binary(&self) -> String {
        let platform = if self.is_fmi3() {
            "x86_64-linux"
        } else {
            "linux64"
        };
        format!(
            "binaries/{platform}/{}.so",
            self.co_simulation.model_identifier
        )
    }

    /// Whether this is an FMI 3.0 description (`fmiVersion` 3.x).
    pub fn is_fmi3(&self) -> bool {
        self.fmi_version.starts_with("3.")
    }
}

/// Finds the first variable whose type element carries a malformed start
/// value or bound, for a clearer error than the schema parser's.
/// `modelIdentifier` names the library `binaries/<platform>/<id>.so`: a
/// plain file name, so that the host never loads a library outside the FMU.
fn check_model_identifier(id: &str) -> Result<(), DescError> {
    let bad = |why: &str| {
        Err(DescError::Schema(format!(
            "modelIdentifier \"{}\" is not a plain file name ({why})",
            id.escape_debug()
        )))
    };
    if id.contains(['/', '\\']) {
        return bad("it contains a path separator");
    }
    if id == "." || id == ".." {
        return bad("it is a folder name");
    }
    if id.chars().any(char::is_control) {
        return bad("it contains a control character");
    }
    if id.len() > 200 {
        return bad("it is longer than 200 bytes");
    }
    Ok(())
}
