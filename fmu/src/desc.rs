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
use std::fmt::{self, Write as _};
use std::io::Read;
use std::path::Path;

use fmi_schema::fmi2 as schema;

mod fmi3;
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
        if !(version == "2.0" || version.starts_with("2.")) {
            return Err(DescError::Version(version.to_string()));
        }
        if root.attribute("guid").is_none() {
            return Err(DescError::MissingGuid);
        }
        if !root.children().any(|c| {
            c.is_element() && matches!(c.tag_name().name(), "CoSimulation" | "ModelExchange")
        }) {
            return Err(DescError::NoCoSimulation);
        }

        let (md, schema_fallback) = match xml.parse::<schema::Fmi2ModelDescription>() {
            Ok(md) => (md, None),
            Err(raw) => {
                let known = schema_subset(&doc);
                match known.parse::<schema::Fmi2ModelDescription>() {
                    Ok(md) => (md, Some(raw.to_string())),
                    Err(e) => {
                        lint_variables(&doc)?;
                        return Err(DescError::Schema(e.to_string()));
                    }
                }
            }
        };
        Self::build(md, &doc, schema_fallback)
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

    fn build(
        md: schema::Fmi2ModelDescription,
        doc: &roxmltree::Document<'_>,
        schema_fallback: Option<String>,
    ) -> Result<Self, DescError> {
        let model_exchange = md.model_exchange.as_ref().map(|me| ModelExchange {
            model_identifier: me.model_identifier.clone(),
            needs_execution_tool: me.needs_execution_tool.unwrap_or(false),
            needs_completed_integrator_step: !me
                .completed_integrator_step_not_needed
                .unwrap_or(false),
            can_be_instantiated_only_once_per_process: me
                .can_be_instantiated_only_once_per_process
                .unwrap_or(false),
            can_not_use_memory_management_functions: me
                .can_not_use_memory_management_functions
                .unwrap_or(false),
            can_get_and_set_fmu_state: me.can_get_and_set_fmu_state.unwrap_or(false),
            can_serialize_fmu_state: me.can_serialize_fmu_state.unwrap_or(false),
            provides_directional_derivative: me.provides_directional_derivative.unwrap_or(false),
        });
        if let Some(me) = &model_exchange {
            if me.model_identifier.is_empty() {
                return Err(DescError::Schema(
                    "<ModelExchange> has an empty modelIdentifier".into(),
                ));
            }
            check_model_identifier(&me.model_identifier)?;
            if let Some(cs) = &md.co_simulation
                && cs.model_identifier != me.model_identifier
            {
                return Err(DescError::Schema(format!(
                    "<ModelExchange> modelIdentifier \"{}\" differs from <CoSimulation> \"{}\": one library for both interfaces is supported",
                    me.model_identifier, cs.model_identifier
                )));
            }
        }
        let has_co_simulation = md.co_simulation.is_some();
        let co_simulation = match (&md.co_simulation, &model_exchange) {
            (Some(cs), _) => Self::co_simulation_of(cs),
            // A Model-Exchange-only FMU: the common attributes, no CS flag.
            (None, Some(me)) => CoSimulation {
                model_identifier: me.model_identifier.clone(),
                needs_execution_tool: me.needs_execution_tool,
                can_be_instantiated_only_once_per_process: me
                    .can_be_instantiated_only_once_per_process,
                can_not_use_memory_management_functions: me.can_not_use_memory_management_functions,
                can_get_and_set_fmu_state: me.can_get_and_set_fmu_state,
                can_serialize_fmu_state: me.can_serialize_fmu_state,
                provides_directional_derivative: me.provides_directional_derivative,
                ..CoSimulation::default()
            },
            (None, None) => return Err(DescError::NoCoSimulation),
        };
        if co_simulation.model_identifier.is_empty() {
            return Err(DescError::Schema(
                "<CoSimulation> has an empty modelIdentifier".into(),
            ));
        }
        check_model_identifier(&co_simulation.model_identifier)?;
        Self::build_rest(
            md,
            doc,
            schema_fallback,
            co_simulation,
            has_co_simulation,
            model_exchange,
        )
    }

    fn co_simulation_of(cs: &schema::CoSimulation) -> CoSimulation {
        CoSimulation {
            model_identifier: cs.model_identifier.clone(),
            needs_execution_tool: cs.needs_execution_tool.unwrap_or(false),
            can_handle_variable_communication_step_size: cs
                .can_handle_variable_communication_step_size
                .unwrap_or(false),
            can_interpolate_inputs: cs.can_interpolate_inputs.unwrap_or(false),
            max_output_derivative_order: cs.max_output_derivative_order.unwrap_or(0),
            can_run_asynchronuously: cs.can_run_asynchronuously.unwrap_or(false),
            can_be_instantiated_only_once_per_process: cs
                .can_be_instantiated_only_once_per_process
                .unwrap_or(false),
            can_not_use_memory_management_functions: cs
                .can_not_use_memory_management_functions
                .unwrap_or(false),
            can_get_and_set_fmu_state: cs.can_get_and_set_fmu_state.unwrap_or(false),
            can_serialize_fmu_state: cs.can_serialize_fmu_state.unwrap_or(false),
            provides_directional_derivative: cs.provides_directional_derivative.unwrap_or(false),
            might_return_early_from_do_step: false,
            has_event_mode: false,
        }
    }

    fn build_rest(
        md: schema::Fmi2ModelDescription,
        doc: &roxmltree::Document<'_>,
        schema_fallback: Option<String>,
        co_simulation: CoSimulation,
        has_co_simulation: bool,
        model_exchange: Option<ModelExchange>,
    ) -> Result<Self, DescError> {
        // Type defaults from <TypeDefinitions>.
        let mut types: HashMap<&str, &schema::SimpleType> = HashMap::new();
        if let Some(td) = &md.type_definitions {
            for t in &td.types {
                types.insert(t.name.as_str(), t);
            }
        }

        // The type elements of the variables, from the DOM, in document order.
        let dom_vars: Vec<roxmltree::Node<'_, '_>> = doc
            .root_element()
            .children()
            .filter(|c| c.is_element() && c.tag_name().name() == "ModelVariables")
            .flat_map(|mv| mv.children())
            .filter(|c| c.is_element() && c.tag_name().name() == "ScalarVariable")
            .collect();
        if dom_vars.len() != md.model_variables.variables.len() {
            return Err(DescError::Schema(format!(
                "{} ScalarVariable elements, but fmi-schema read {}",
                dom_vars.len(),
                md.model_variables.variables.len()
            )));
        }

        let mut variables = Vec::with_capacity(dom_vars.len());
        let mut by_name = HashMap::new();
        for (sv, node) in md.model_variables.variables.iter().zip(&dom_vars) {
            let var_err = |message: String| DescError::Variable {
                name: sv.name.clone(),
                message,
            };
            let elem = node
                .children()
                .find(|c| {
                    c.is_element()
                        && matches!(
                            c.tag_name().name(),
                            "Real" | "Integer" | "Boolean" | "String" | "Enumeration"
                        )
                })
                .ok_or_else(|| var_err("no type element (Real, Integer, ...)".into()))?;
            let ty = match elem.tag_name().name() {
                "Real" => VarType::Real,
                "Integer" => VarType::Integer,
                "Boolean" => VarType::Boolean,
                "String" => VarType::String,
                _ => VarType::Enumeration,
            };
            let declared_type = elem.attribute("declaredType").map(str::to_string);
            let simple = declared_type.as_deref().and_then(|n| types.get(n));
            let (t_unit, t_min, t_max, t_nominal) = match simple.map(|s| &s.elem) {
                Some(schema::SimpleTypeElement::Real(a)) => {
                    (a.unit.clone(), a.min, a.max, a.nominal)
                }
                Some(schema::SimpleTypeElement::Integer(a)) => (None, a.min, a.max, None),
                _ => (None, None, None, None),
            };
            let num = |attr: &str| -> Result<Option<f64>, DescError> {
                elem.attribute(attr)
                    .map(|t| {
                        parse_f64(t.trim())
                            .ok_or_else(|| var_err(format!("{attr}=\"{t}\" is not a number")))
                    })
                    .transpose()
            };
            let start = elem
                .attribute("start")
                .map(|t| Value::parse(ty, t).map_err(|m| var_err(format!("start: {m}"))))
                .transpose()?;
            let derivative = match &sv.elem {
                schema::ScalarVariableElement::Real(r) => r.derivative,
                _ => None,
            };
            let v = Variable {
                name: sv.name.clone(),
                value_reference: sv.value_reference,
                description: sv.description.clone(),
                causality: match sv.causality {
                    schema::Causality::Parameter => Causality::Parameter,
                    schema::Causality::CalculatedParameter => Causality::CalculatedParameter,
                    schema::Causality::Input => Causality::Input,
                    schema::Causality::Output => Causality::Output,
                    schema::Causality::Local => Causality::Local,
                    schema::Causality::Independent => Causality::Independent,
                },
                variability: match sv.variability.unwrap_or_default() {
                    schema::Variability::Constant => Variability::Constant,
                    schema::Variability::Fixed => Variability::Fixed,
                    schema::Variability::Tunable => Variability::Tunable,
                    schema::Variability::Discrete => Variability::Discrete,
                    schema::Variability::Continuous => Variability::Continuous,
                },
                initial: sv.initial.as_ref().map(|i| match i {
                    schema::Initial::Exact => Initial::Exact,
                    schema::Initial::Approx => Initial::Approx,
                    schema::Initial::Calculated => Initial::Calculated,
                }),
                ty,
                start,
                declared_type,
                unit: elem.attribute("unit").map(str::to_string).or(t_unit),
                min: num("min")?.or(t_min),
                max: num("max")?.or(t_max),
                nominal: num("nominal")?.or(t_nominal),
                derivative,
                dimensions: vec![],
                array_start: vec![],
            };
            if v.variability == Variability::Continuous && ty != VarType::Real {
                return Err(var_err(format!("a {ty} variable cannot be continuous")));
            }
            if by_name.insert(v.name.clone(), variables.len()).is_some() {
                return Err(var_err("the name is used twice".into()));
            }
            variables.push(v);
        }

        let de = md.default_experiment.as_ref().map(|d| DefaultExperiment {
            start_time: d.start_time,
            stop_time: d.stop_time,
            tolerance: d.tolerance,
            step_size: d.step_size,
        });
        Ok(Self {
            fmi_version: md.fmi_version.clone(),
            model_name: md.model_name.clone(),
            guid: md.guid.clone(),
            description: md.description.clone(),
            author: md.author.clone(),
            version: md.version.clone(),
            generation_tool: md.generation_tool.clone(),
            generation_date_and_time: md.generation_date_and_time.clone(),
            number_of_event_indicators: md.number_of_event_indicators,
            has_model_exchange: model_exchange.is_some(),
            has_co_simulation,
            model_exchange,
            co_simulation,
            default_experiment: de,
            log_categories: md
                .log_categories
                .as_ref()
                .map(|l| l.categories.iter().map(|c| c.name.clone()).collect())
                .unwrap_or_default(),
            number_of_continuous_states: md.model_structure.derivatives.unknowns.len(),
            variables,
            schema_fallback,
            unsupported_variables: vec![],
            by_name,
        })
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

fn lint_variables(doc: &roxmltree::Document<'_>) -> Result<(), DescError> {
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
fn schema_subset(doc: &roxmltree::Document<'_>) -> String {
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

#[cfg(test)]
mod tests {
    use super::*;

    const PLAIN: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{1}" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="m" canGetAndSetFMUstate="true"/>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.5"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input">
      <Real start="0" min="-1" max="1" unit="W"/>
    </ScalarVariable>
    <ScalarVariable name="x" valueReference="1" causality="output" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="n" valueReference="2" causality="parameter" variability="fixed">
      <Integer start="3"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="2"/></Outputs></ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn plain_description_parses_without_fallback() {
        let md = ModelDescription::parse(PLAIN).unwrap();
        assert_eq!(md.schema_fallback, None);
        assert_eq!(md.co_simulation.model_identifier, "m");
        assert!(md.co_simulation.can_get_and_set_fmu_state);
        assert!(!md.co_simulation.can_serialize_fmu_state);
        let u = md.variable("u").unwrap();
        assert_eq!(
            (u.min, u.max, u.unit.as_deref()),
            (Some(-1.0), Some(1.0), Some("W"))
        );
        assert_eq!(u.causality, Causality::Input);
        assert_eq!(md.variable("n").unwrap().start, Some(Value::Integer(3)));
        assert_eq!(md.default_experiment.unwrap().step_size, Some(0.5));
    }

    #[test]
    fn vendor_annotations_and_tool_attributes_take_the_fallback() {
        let xml = PLAIN
            .replace(
                "numberOfEventIndicators=\"0\">",
                "numberOfEventIndicators=\"0\" xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" \
                 xsi:noNamespaceSchemaLocation=\"fmi2ModelDescription.xsd\">\n\
                 <VendorAnnotations><Tool name=\"acme\"><acme:x xmlns:acme=\"urn:acme\" a=\"1\"/></Tool></VendorAnnotations>",
            )
            .replace(
                "causality=\"input\">",
                "causality=\"input\" canHandleMultipleSetPerTimeInstant=\"false\">\
                 <Annotations><Tool name=\"acme\"><hint/></Tool></Annotations>",
            )
            .replace("<Real/>", "<Real unit=\"K\" nominal=\"300\" acme_scale=\"2\"/>")
            .replace("<Integer start=\"3\"/>", "<Integer start=\"3\" max=\"9\"/>")
            .replace("canGetAndSetFMUstate=\"true\"", "canGetAndSetFMUstate=\"1\"");
        assert!(xml.parse::<schema::Fmi2ModelDescription>().is_err());
        let md = ModelDescription::parse(&xml).unwrap();
        assert!(md.schema_fallback.is_some());
        assert!(md.co_simulation.can_get_and_set_fmu_state);
        let x = md.variable("x").unwrap();
        assert_eq!((x.unit.as_deref(), x.nominal), (Some("K"), Some(300.0)));
        assert_eq!(md.variable("n").unwrap().max, Some(9.0));
        assert_eq!(md.variables.len(), 3);
    }

    #[test]
    fn declared_types_give_defaults_and_strings_keep_starts() {
        let xml = PLAIN
            .replace(
                "<ModelVariables>",
                "<TypeDefinitions><SimpleType name=\"Power\"><Real unit=\"kW\" min=\"0\"/></SimpleType>\
                 <SimpleType name=\"Mode\"><Enumeration><Item name=\"a\" value=\"1\"/></Enumeration></SimpleType>\
                 </TypeDefinitions><ModelVariables>",
            )
            .replace("<Real/>", "<Real declaredType=\"Power\"/>")
            .replace(
                "</ModelVariables>",
                "<ScalarVariable name=\"s\" valueReference=\"0\" causality=\"parameter\" variability=\"fixed\">\
                 <String start=\"hi &amp; ho\"/></ScalarVariable>\
                 <ScalarVariable name=\"e\" valueReference=\"3\" causality=\"parameter\" variability=\"fixed\">\
                 <Enumeration declaredType=\"Mode\" start=\"1\"/></ScalarVariable>\
                 <ScalarVariable name=\"b\" valueReference=\"4\" causality=\"parameter\" variability=\"fixed\">\
                 <Boolean start=\"1\"/></ScalarVariable></ModelVariables>",
            );
        let md = ModelDescription::parse(&xml).unwrap();
        let x = md.variable("x").unwrap();
        assert_eq!((x.unit.as_deref(), x.min), (Some("kW"), Some(0.0)));
        assert_eq!(
            md.variable("s").unwrap().start,
            Some(Value::String("hi & ho".into()))
        );
        assert_eq!(md.variable("e").unwrap().start, Some(Value::Integer(1)));
        assert_eq!(md.variable("b").unwrap().start, Some(Value::Boolean(true)));
    }

    #[test]
    fn refusals_name_the_problem() {
        let err = |xml: &str| ModelDescription::parse(xml).unwrap_err().to_string();
        assert!(err("<fmiModelDescription").contains("not well-formed"));
        assert!(
            err(&PLAIN.replace("fmiVersion=\"2.0\"", "fmiVersion=\"4.0\""))
                .contains("fmiVersion is \"4.0\"")
        );
        assert!(
            err(&PLAIN.replace("fmiVersion=\"2.0\"", "fmiVersion=\"1.0\""))
                .contains("not an FMI 2.0")
        );
        assert!(err(&PLAIN.replace(" guid=\"{1}\"", "")).contains("no guid"));
        assert!(
            err(&PLAIN.replace(
                "<CoSimulation modelIdentifier=\"m\" canGetAndSetFMUstate=\"true\"/>",
                ""
            ))
            .contains("neither a <CoSimulation> nor a <ModelExchange>")
        );
        // Model Exchange only: accepted, with the ME flags.
        let me = ModelDescription::parse(&PLAIN.replace(
            "<CoSimulation modelIdentifier=\"m\" canGetAndSetFMUstate=\"true\"/>",
            "<ModelExchange modelIdentifier=\"m\" canGetAndSetFMUstate=\"true\" completedIntegratorStepNotNeeded=\"true\"/>",
        ))
        .unwrap();
        assert!(!me.has_co_simulation && me.has_model_exchange);
        let mex = me.model_exchange.as_ref().unwrap();
        assert!(mex.can_get_and_set_fmu_state && !mex.needs_completed_integrator_step);
        assert_eq!(me.co_simulation.model_identifier, "m");
        assert!(!me.co_simulation.can_handle_variable_communication_step_size);
        // Both interfaces with two libraries: refused, naming both.
        assert!(
            err(&PLAIN.replace(
                "<CoSimulation modelIdentifier=\"m\" canGetAndSetFMUstate=\"true\"/>",
                "<CoSimulation modelIdentifier=\"m\"/><ModelExchange modelIdentifier=\"n\"/>",
            ))
            .contains("\"n\" differs from <CoSimulation> \"m\"")
        );
        assert!(
            err(&PLAIN.replace("<Real start=\"0\"", "<Real start=\"zero\""))
                .contains("variable \"u\"")
        );
        assert!(err("<model/>").contains("root element is <model>"));
    }
}
