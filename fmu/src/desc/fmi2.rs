//! The FMI 2.0 edge of the description model: the text parsed with
//! `fmi-schema` (with the DOM fallback of `subset`), then the
//! attributes it drops taken from the DOM.

use super::*;

/// Parses a well-formed FMI 2.0 document (`xml` its text, `doc` its DOM).
pub(super) fn parse(
    xml: &str,
    doc: &roxmltree::Document<'_>,
) -> Result<ModelDescription, DescError> {
    let root = doc.root_element();
    let version = root.attribute("fmiVersion").unwrap_or("");
    if !(version == "2.0" || version.starts_with("2.")) {
        return Err(DescError::Version(version.to_string()));
    }
    if root.attribute("guid").is_none() {
        return Err(DescError::MissingGuid);
    }
    if !root
        .children()
        .any(|c| c.is_element() && matches!(c.tag_name().name(), "CoSimulation" | "ModelExchange"))
    {
        return Err(DescError::NoCoSimulation);
    }

    let (md, schema_fallback) = match xml.parse::<schema::Fmi2ModelDescription>() {
        Ok(md) => (md, None),
        Err(raw) => {
            let known = schema_subset(doc);
            match known.parse::<schema::Fmi2ModelDescription>() {
                Ok(md) => (md, Some(raw.to_string())),
                Err(e) => {
                    lint_variables(doc)?;
                    return Err(DescError::Schema(e.to_string()));
                }
            }
        }
    };
    ModelDescription::build(md, doc, schema_fallback)
}

impl ModelDescription {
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
}
