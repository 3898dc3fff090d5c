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
        err(&PLAIN.replace("fmiVersion=\"2.0\"", "fmiVersion=\"1.0\"")).contains("not an FMI 2.0")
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
        err(&PLAIN.replace("<Real start=\"0\"", "<Real start=\"zero\"")).contains("variable \"u\"")
    );
    assert!(err("<model/>").contains("root element is <model>"));
}
