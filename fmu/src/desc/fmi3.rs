//! FMI 3.0 `modelDescription.xml`, read from the DOM into the same
//! [`ModelDescription`] as FMI 2.0.
//!
//! Mapping: `instantiationToken` is [`ModelDescription::guid`]; `Float64`
//! is [`VarType::Real`], `Int32` [`VarType::Integer`], `Boolean` and
//! `String` as themselves; other types (Float32, Int8..UInt64,
//! Enumeration, which is Int64 in FMI 3.0, Binary, Clock) are listed in
//! [`ModelDescription::unsupported_variables`] and left out. Arrays keep
//! their [`Variable::dimensions`] (a `<Dimension valueReference>` is
//! resolved from the start of the UInt64 constant or structural parameter it
//! names) and their [`Variable::array_start`]. `structuralParameter` reads
//! as a parameter. `derivative` (a value reference in FMI 3.0) becomes the
//! 1-based index of the state, as in FMI 2.0.

use std::collections::{HashMap, HashSet};

use super::{
    CoSimulation, DefaultExperiment, DescError, ModelDescription, ModelExchange, Value, VarType,
    Variable, check_model_identifier, parse_f64,
};
use crate::vocab::{Causality, Initial, Variability};

type Node<'a, 'input> = roxmltree::Node<'a, 'input>;

/// The elements of `<ModelVariables>` that are variables.
const VARIABLE_ELEMENTS: &[&str] = &[
    "Float32",
    "Float64",
    "Int8",
    "UInt8",
    "Int16",
    "UInt16",
    "Int32",
    "UInt32",
    "Int64",
    "UInt64",
    "Boolean",
    "String",
    "Binary",
    "Enumeration",
    "Clock",
];

fn children<'a, 'input>(
    node: Node<'a, 'input>,
    name: &'static str,
) -> impl Iterator<Item = Node<'a, 'input>> {
    node.children()
        .filter(move |c| c.is_element() && c.tag_name().name() == name)
}

fn child<'a, 'input>(node: Node<'a, 'input>, name: &'static str) -> Option<Node<'a, 'input>> {
    children(node, name).next()
}

/// An `xs:boolean` attribute (`true`/`false`/`1`/`0`); absent is false.
fn flag(node: Node<'_, '_>, attr: &str) -> Result<bool, DescError> {
    match node.attribute(attr).map(str::trim) {
        None | Some("false" | "0") => Ok(false),
        Some("true" | "1") => Ok(true),
        Some(v) => Err(DescError::Schema(format!(
            "<{}> {attr}=\"{v}\" is not a boolean",
            node.tag_name().name()
        ))),
    }
}

fn number(node: Node<'_, '_>, attr: &str, name: &str) -> Result<Option<f64>, DescError> {
    node.attribute(attr)
        .map(|t| {
            parse_f64(t.trim()).ok_or_else(|| DescError::Variable {
                name: name.to_string(),
                message: format!("{attr}=\"{t}\" is not a number"),
            })
        })
        .transpose()
}

fn top_number(node: Node<'_, '_>, attr: &str) -> Result<Option<f64>, DescError> {
    node.attribute(attr)
        .map(|t| {
            parse_f64(t.trim()).ok_or_else(|| {
                DescError::Schema(format!(
                    "<{}> {attr}=\"{t}\" is not a number",
                    node.tag_name().name()
                ))
            })
        })
        .transpose()
}

fn causality(text: &str, name: &str) -> Result<Causality, DescError> {
    Ok(match text {
        "parameter" | "structuralParameter" => Causality::Parameter,
        "calculatedParameter" => Causality::CalculatedParameter,
        "input" => Causality::Input,
        "output" => Causality::Output,
        "local" => Causality::Local,
        "independent" => Causality::Independent,
        other => {
            return Err(DescError::Variable {
                name: name.to_string(),
                message: format!("causality=\"{other}\" is not an FMI 3.0 causality"),
            });
        }
    })
}

fn variability(text: &str, name: &str) -> Result<Variability, DescError> {
    Ok(match text {
        "constant" => Variability::Constant,
        "fixed" => Variability::Fixed,
        "tunable" => Variability::Tunable,
        "discrete" => Variability::Discrete,
        "continuous" => Variability::Continuous,
        other => {
            return Err(DescError::Variable {
                name: name.to_string(),
                message: format!("variability=\"{other}\" is not an FMI 3.0 variability"),
            });
        }
    })
}

fn initial(text: &str, name: &str) -> Result<Initial, DescError> {
    Ok(match text {
        "exact" => Initial::Exact,
        "approx" => Initial::Approx,
        "calculated" => Initial::Calculated,
        other => {
            return Err(DescError::Variable {
                name: name.to_string(),
                message: format!("initial=\"{other}\" is not exact, approx or calculated"),
            });
        }
    })
}

/// Type defaults of a `<Float64Type>`/`<Int32Type>`... of `<TypeDefinitions>`.
#[derive(Default)]
struct TypeDefaults {
    unit: Option<String>,
    min: Option<f64>,
    max: Option<f64>,
    nominal: Option<f64>,
}

/// Parses an FMI 3.0 description (the root element is checked by the caller).
pub(super) fn parse(doc: &roxmltree::Document<'_>) -> Result<ModelDescription, DescError> {
    let root = doc.root_element();
    let token = root
        .attribute("instantiationToken")
        .ok_or_else(|| {
            DescError::Schema(
                "<fmiModelDescription> has no instantiationToken attribute (FMI 3.0)".into(),
            )
        })?
        .to_string();
    let model_name = root.attribute("modelName").unwrap_or("").to_string();
    let cs_node = child(root, "CoSimulation");
    let me_node = child(root, "ModelExchange");
    let model_exchange = me_node
        .map(|me| -> Result<ModelExchange, DescError> {
            Ok(ModelExchange {
                model_identifier: me.attribute("modelIdentifier").unwrap_or("").to_string(),
                needs_execution_tool: flag(me, "needsExecutionTool")?,
                needs_completed_integrator_step: flag(me, "needsCompletedIntegratorStep")?,
                can_be_instantiated_only_once_per_process: flag(
                    me,
                    "canBeInstantiatedOnlyOncePerProcess",
                )?,
                can_not_use_memory_management_functions: true,
                can_get_and_set_fmu_state: flag(me, "canGetAndSetFMUState")?,
                can_serialize_fmu_state: flag(me, "canSerializeFMUState")?,
                provides_directional_derivative: flag(me, "providesDirectionalDerivatives")?,
            })
        })
        .transpose()?;
    let co_simulation = match (cs_node, &model_exchange) {
        (Some(cs), _) => CoSimulation {
            model_identifier: cs.attribute("modelIdentifier").unwrap_or("").to_string(),
            needs_execution_tool: flag(cs, "needsExecutionTool")?,
            can_handle_variable_communication_step_size: flag(
                cs,
                "canHandleVariableCommunicationStepSize",
            )?,
            can_interpolate_inputs: false,
            max_output_derivative_order: cs
                .attribute("maxOutputDerivativeOrder")
                .and_then(|t| t.trim().parse().ok())
                .unwrap_or(0),
            can_run_asynchronuously: false,
            can_be_instantiated_only_once_per_process: flag(
                cs,
                "canBeInstantiatedOnlyOncePerProcess",
            )?,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: flag(cs, "canGetAndSetFMUState")?,
            can_serialize_fmu_state: flag(cs, "canSerializeFMUState")?,
            provides_directional_derivative: flag(cs, "providesDirectionalDerivatives")?,
            might_return_early_from_do_step: flag(cs, "mightReturnEarlyFromDoStep")?,
            has_event_mode: flag(cs, "hasEventMode")?,
        },
        // Model Exchange only: the attributes both elements share.
        (None, Some(me)) => CoSimulation {
            model_identifier: me.model_identifier.clone(),
            needs_execution_tool: me.needs_execution_tool,
            can_be_instantiated_only_once_per_process: me.can_be_instantiated_only_once_per_process,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: me.can_get_and_set_fmu_state,
            can_serialize_fmu_state: me.can_serialize_fmu_state,
            provides_directional_derivative: me.provides_directional_derivative,
            ..CoSimulation::default()
        },
        (None, None) => return Err(DescError::NoCoSimulation),
    };
    for id in std::iter::once(&co_simulation.model_identifier)
        .chain(model_exchange.as_ref().map(|m| &m.model_identifier))
    {
        if id.is_empty() {
            return Err(DescError::Schema(
                "<CoSimulation>/<ModelExchange> has an empty modelIdentifier".into(),
            ));
        }
        check_model_identifier(id)?;
    }
    if let Some(me) = &model_exchange {
        if cs_node.is_some() && me.model_identifier != co_simulation.model_identifier {
            return Err(DescError::Schema(format!(
                "<ModelExchange modelIdentifier=\"{}\"> differs from <CoSimulation modelIdentifier=\"{}\"> \
                 (this host loads one library per FMU)",
                me.model_identifier, co_simulation.model_identifier
            )));
        }
    }
    let has_co_simulation = cs_node.is_some();
    let has_model_exchange = model_exchange.is_some();

    let mut types: HashMap<&str, TypeDefaults> = HashMap::new();
    if let Some(td) = child(root, "TypeDefinitions") {
        for t in td.children().filter(|c| c.is_element()) {
            let Some(name) = t.attribute("name") else {
                continue;
            };
            types.insert(
                name,
                TypeDefaults {
                    unit: t.attribute("unit").map(str::to_string),
                    min: top_number(t, "min")?,
                    max: top_number(t, "max")?,
                    nominal: top_number(t, "nominal")?,
                },
            );
        }
    }

    let elements: Vec<Node<'_, '_>> = child(root, "ModelVariables")
        .map(|mv| {
            mv.children()
                .filter(|c| c.is_element() && VARIABLE_ELEMENTS.contains(&c.tag_name().name()))
                .collect()
        })
        .unwrap_or_default();
    // Array sizes may name a UInt64 constant or structural parameter.
    let mut sizes_by_vr: HashMap<u32, u64> = HashMap::new();
    for e in &elements {
        if e.tag_name().name() == "UInt64" {
            if let (Some(vr), Some(start)) = (
                e.attribute("valueReference")
                    .and_then(|t| t.trim().parse().ok()),
                e.attribute("start").and_then(|t| t.trim().parse().ok()),
            ) {
                sizes_by_vr.insert(vr, start);
            }
        }
    }

    let mut variables: Vec<Variable> = Vec::with_capacity(elements.len());
    let mut unsupported = vec![];
    let mut by_name = HashMap::new();
    let mut derivative_vrs: Vec<Option<u32>> = vec![];
    let mut seen_vrs: HashMap<u32, String> = HashMap::new();
    let mut names: HashSet<String> = HashSet::new();
    let mut total_values: usize = 0;
    for e in &elements {
        let element = e.tag_name().name();
        let name = e
            .attribute("name")
            .ok_or_else(|| DescError::Schema(format!("a <{element}> variable has no name")))?
            .to_string();
        let var_err = |message: String| DescError::Variable {
            name: name.clone(),
            message,
        };
        let vr: u32 = e
            .attribute("valueReference")
            .ok_or_else(|| var_err("no valueReference".into()))?
            .trim()
            .parse()
            .map_err(|_| var_err("valueReference is not a 32-bit unsigned integer".into()))?;
        if !names.insert(name.clone()) {
            return Err(var_err("the name is used twice".into()));
        }
        if let Some(other) = seen_vrs.insert(vr, name.clone()) {
            return Err(var_err(format!(
                "valueReference {vr} is also \"{other}\" (FMI 3.0 value references are unique)"
            )));
        }
        let ty = match element {
            "Float64" => VarType::Real,
            "Int32" => VarType::Integer,
            "Boolean" => VarType::Boolean,
            "String" => VarType::String,
            other => {
                unsupported.push(format!("{name} ({other})"));
                continue;
            }
        };
        let causality = causality(e.attribute("causality").unwrap_or("local"), &name)?;
        let variability = match e.attribute("variability") {
            Some(t) => variability(t, &name)?,
            None if matches!(
                causality,
                Causality::Parameter | Causality::CalculatedParameter
            ) =>
            {
                Variability::Fixed
            }
            None if ty == VarType::Real => Variability::Continuous,
            None => Variability::Discrete,
        };
        if variability == Variability::Continuous && ty != VarType::Real {
            return Err(var_err(format!(
                "a {element} variable cannot be continuous"
            )));
        }
        let initial = e
            .attribute("initial")
            .map(|t| initial(t, &name))
            .transpose()?;

        let mut dimensions = vec![];
        for d in children(*e, "Dimension") {
            let size = match (d.attribute("start"), d.attribute("valueReference")) {
                (Some(s), None) => s
                    .trim()
                    .parse::<u64>()
                    .map_err(|_| var_err(format!("<Dimension start=\"{s}\"> is not a size")))?,
                (None, Some(r)) => {
                    let r: u32 = r.trim().parse().map_err(|_| {
                        var_err(format!(
                            "<Dimension valueReference=\"{r}\"> is not a value reference"
                        ))
                    })?;
                    *sizes_by_vr.get(&r).ok_or_else(|| {
                        var_err(format!(
                            "<Dimension valueReference=\"{r}\"> names no UInt64 variable with a start value"
                        ))
                    })?
                }
                _ => {
                    return Err(var_err(
                        "a <Dimension> needs exactly one of start and valueReference".into(),
                    ));
                }
            };
            dimensions.push(usize::try_from(size).unwrap_or(usize::MAX));
        }
        let size = dimensions
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d))
            .filter(|&n| n <= crate::limits::MAX_ARRAY_VALUES)
            .ok_or_else(|| {
                var_err(format!(
                    "dimensions {dimensions:?} give more than {} values",
                    crate::limits::MAX_ARRAY_VALUES
                ))
            })?;
        total_values = total_values.saturating_add(size);
        if total_values > crate::limits::MAX_ARRAY_VALUES {
            return Err(var_err(format!(
                "the variables hold more than {} values in all",
                crate::limits::MAX_ARRAY_VALUES
            )));
        }

        // Start values: an attribute (space-separated for arrays), or
        // <Start value="..."/> children for Strings.
        let starts: Vec<Value> = if ty == VarType::String {
            children(*e, "Start")
                .map(|s| Value::String(s.attribute("value").unwrap_or("").to_string()))
                .collect()
        } else if let Some(t) = e.attribute("start") {
            t.split_ascii_whitespace()
                .map(|item| Value::parse(ty, item).map_err(|m| var_err(format!("start: {m}"))))
                .collect::<Result<_, _>>()?
        } else {
            vec![]
        };
        if dimensions.is_empty() && starts.len() > 1 {
            return Err(var_err(format!(
                "a scalar has {} start values",
                starts.len()
            )));
        }
        if !dimensions.is_empty() && !starts.is_empty() && starts.len() != size && starts.len() != 1
        {
            return Err(var_err(format!(
                "{} start values for an array of {size}",
                starts.len()
            )));
        }
        let (start, array_start) = if dimensions.is_empty() {
            (starts.into_iter().next(), vec![])
        } else if starts.len() == 1 {
            (None, vec![starts[0].clone(); size])
        } else {
            (None, starts)
        };

        let declared_type = e.attribute("declaredType").map(str::to_string);
        let defaults = declared_type.as_deref().and_then(|n| types.get(n));
        let derivative_vr = e
            .attribute("derivative")
            .map(|t| {
                t.trim()
                    .parse::<u32>()
                    .map_err(|_| var_err(format!("derivative=\"{t}\" is not a value reference")))
            })
            .transpose()?;
        let v = Variable {
            name: name.clone(),
            value_reference: vr,
            description: e.attribute("description").map(str::to_string),
            causality,
            variability,
            initial,
            ty,
            start,
            declared_type,
            unit: e
                .attribute("unit")
                .map(str::to_string)
                .or_else(|| defaults.and_then(|d| d.unit.clone())),
            min: number(*e, "min", &name)?.or(defaults.and_then(|d| d.min)),
            max: number(*e, "max", &name)?.or(defaults.and_then(|d| d.max)),
            nominal: number(*e, "nominal", &name)?.or(defaults.and_then(|d| d.nominal)),
            derivative: None,
            dimensions,
            array_start,
        };
        by_name.insert(name, variables.len());
        variables.push(v);
        derivative_vrs.push(derivative_vr);
    }
    // derivative="vr" -> the 1-based index of that variable.
    let index_of_vr: HashMap<u32, usize> = variables
        .iter()
        .enumerate()
        .filter(|(_, v)| v.ty == VarType::Real)
        .map(|(i, v)| (v.value_reference, i))
        .collect();
    for (i, d) in derivative_vrs.into_iter().enumerate() {
        if let Some(vr) = d {
            let state = index_of_vr.get(&vr).ok_or_else(|| DescError::Variable {
                name: variables[i].name.clone(),
                message: format!("derivative=\"{vr}\" names no Float64 variable"),
            })?;
            variables[i].derivative = Some(*state as u32 + 1);
        }
    }

    let size_of = |node: Node<'_, '_>| -> usize {
        node.attribute("valueReference")
            .and_then(|t| t.trim().parse::<u32>().ok())
            .and_then(|vr| index_of_vr.get(&vr))
            .map_or(1, |&i| variables[i].size())
    };
    let (states, indicators) = match child(root, "ModelStructure") {
        Some(ms) => (
            children(ms, "ContinuousStateDerivative").map(size_of).sum(),
            children(ms, "EventIndicator").map(size_of).sum::<usize>(),
        ),
        None => (0, 0),
    };

    let default_experiment = child(root, "DefaultExperiment")
        .map(|d| -> Result<_, DescError> {
            Ok(DefaultExperiment {
                start_time: top_number(d, "startTime")?,
                stop_time: top_number(d, "stopTime")?,
                tolerance: top_number(d, "tolerance")?,
                step_size: top_number(d, "stepSize")?,
            })
        })
        .transpose()?;
    let text = |attr: &str| root.attribute(attr).map(str::to_string);
    Ok(ModelDescription {
        fmi_version: root.attribute("fmiVersion").unwrap_or("3.0").to_string(),
        model_name,
        guid: token,
        description: text("description"),
        author: text("author"),
        version: text("version"),
        generation_tool: text("generationTool"),
        generation_date_and_time: text("generationDateAndTime"),
        number_of_event_indicators: Some(indicators as u32),
        has_model_exchange,
        has_co_simulation,
        model_exchange,
        co_simulation,
        default_experiment,
        log_categories: child(root, "LogCategories")
            .map(|l| {
                children(l, "Category")
                    .filter_map(|c| c.attribute("name").map(str::to_string))
                    .collect()
            })
            .unwrap_or_default(),
        number_of_continuous_states: states,
        variables,
        schema_fallback: None,
        unsupported_variables: unsupported,
        by_name,
    })
}

#[cfg(test)]
mod tests {
    use super::super::*;

    const ARRAYS: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="a" instantiationToken="{t}">
  <CoSimulation modelIdentifier="a" canGetAndSetFMUState="true" mightReturnEarlyFromDoStep="true"/>
  <TypeDefinitions><Float64Type name="Power" unit="W" min="0"/></TypeDefinitions>
  <DefaultExperiment stopTime="2" stepSize="0.5"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <UInt64 name="n" valueReference="9" causality="structuralParameter" variability="fixed" start="3"/>
    <Float64 name="u" valueReference="1" causality="input" declaredType="Power" start="1"/>
    <Float64 name="x" valueReference="2" causality="output" start="1 2 3"><Dimension valueReference="9"/></Float64>
    <Float64 name="der(x)" valueReference="3" derivative="2"><Dimension start="3"/></Float64>
    <Int32 name="k" valueReference="4" causality="parameter" start="7" max="9"/>
    <Boolean name="b" valueReference="5" causality="parameter" start="true"/>
    <String name="s" valueReference="6" causality="parameter"><Start value="hi"/></String>
    <Float32 name="f" valueReference="7"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="2"/><ContinuousStateDerivative valueReference="3"/></ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn arrays_types_and_defaults_are_read() {
        let md = ModelDescription::parse(ARRAYS).unwrap();
        assert!(md.is_fmi3());
        assert_eq!(md.guid, "{t}");
        assert!(md.co_simulation.might_return_early_from_do_step);
        assert!(md.co_simulation.can_get_and_set_fmu_state);
        assert_eq!(md.linux64_binary(), "binaries/x86_64-linux/a.so");
        let x = md.variable("x").unwrap();
        assert_eq!(x.dimensions, [3]);
        assert_eq!(
            x.array_start,
            [Value::Real(1.0), Value::Real(2.0), Value::Real(3.0)]
        );
        // x is variables[2]: index 3, 1-based, of `variables`.
        assert_eq!(md.variable("der(x)").unwrap().derivative, Some(3));
        assert_eq!(md.number_of_continuous_states, 3);
        let u = md.variable("u").unwrap();
        assert_eq!((u.unit.as_deref(), u.min), (Some("W"), Some(0.0)));
        assert_eq!(u.variability, Variability::Continuous);
        let k = md.variable("k").unwrap();
        assert_eq!(
            (k.ty, k.variability, k.max),
            (VarType::Integer, Variability::Fixed, Some(9.0))
        );
        assert_eq!(md.variable("b").unwrap().start, Some(Value::Boolean(true)));
        assert_eq!(
            md.variable("s").unwrap().start,
            Some(Value::String("hi".into()))
        );
        assert_eq!(md.unsupported_variables, ["n (UInt64)", "f (Float32)"]);
        assert!(md.variable("f").is_none());
    }

    #[test]
    fn refusals_name_the_variable() {
        let err = |xml: String| ModelDescription::parse(&xml).unwrap_err().to_string();
        assert!(
            err(ARRAYS.replace(" instantiationToken=\"{t}\"", "")).contains("instantiationToken")
        );
        let e = err(ARRAYS.replace("start=\"1 2 3\"", "start=\"1 2\""));
        assert!(
            e.contains("\"x\"") && e.contains("2 start values for an array of 3"),
            "{e}"
        );
        let e = err(ARRAYS.replace(
            "<Dimension start=\"3\"/>",
            "<Dimension start=\"99999999999999\"/>",
        ));
        assert!(e.contains("\"der(x)\"") && e.contains("more than"), "{e}");
        let e = err(ARRAYS.replace(
            "<Dimension valueReference=\"9\"/>",
            "<Dimension valueReference=\"8\"/>",
        ));
        assert!(e.contains("names no UInt64 variable"), "{e}");
        let e = err(ARRAYS.replace("valueReference=\"5\"", "valueReference=\"4\""));
        assert!(e.contains("valueReference 4 is also \"k\""), "{e}");
        let e = err(ARRAYS.replace("derivative=\"2\"", "derivative=\"77\""));
        assert!(e.contains("derivative=\"77\" names no Float64"), "{e}");
        let e = err(ARRAYS.replace("start=\"7\"", "start=\"seven\""));
        assert!(e.contains("\"k\"") && e.contains("not an Integer"), "{e}");
        // Model Exchange only is an FMU; neither interface is not.
        let me =
            ModelDescription::parse(&ARRAYS.replace("<CoSimulation", "<ModelExchange")).unwrap();
        assert!(!me.has_co_simulation && me.has_model_exchange);
        assert_eq!(me.co_simulation.model_identifier, "a");
        let e = err(ARRAYS.replace("<CoSimulation", "<Other"));
        assert!(
            e.contains("neither a <CoSimulation> nor a <ModelExchange>"),
            "{e}"
        );
        let e = err(ARRAYS.replace("modelIdentifier=\"a\"", "modelIdentifier=\"../a\""));
        assert!(e.contains("not a plain file name"), "{e}");
    }
}
