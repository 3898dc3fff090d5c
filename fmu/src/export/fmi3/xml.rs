//! The FMI 3.0 `modelDescription.xml` of a plant, from the same variable
//! list as the FMI 2.0 one (`export::xml`), written by hand for the same
//! reasons (fmi-schema 0.8's FMI 3.0 `Float64` has no `unit` or `nominal`).

use std::fmt::Write;

use super::super::Plant;
use super::super::table::{Description, Role};
use super::super::xml::{
    esc, finish, write_units_logs_experiment, write_value_attrs, write_variable_head,
};

/// Where the token goes until the text it hashes is complete.
const TOKEN_PLACEHOLDER: &str = "@TOKEN@";

/// Writes the FMI 3.0 XML of `d` and returns it with its instantiation
/// token (a hash of the text, as the FMI 2.0 GUID).
pub(crate) fn write3<P: Plant>(d: &Description) -> (String, String) {
    let mut x = String::new();
    let id = esc(P::ID);
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"{id}\" \
         instantiationToken=\"{TOKEN_PLACEHOLDER}\" description=\"{}\" \
         generationTool=\"qimpc fmu::export\" variableNamingConvention=\"flat\">",
        esc(P::DESCRIPTION)
    );
    let _ = writeln!(
        x,
        "  <ModelExchange modelIdentifier=\"{id}\" needsExecutionTool=\"false\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUState=\"true\" \
         canSerializeFMUState=\"true\" providesDirectionalDerivatives=\"false\" \
         needsCompletedIntegratorStep=\"false\"/>"
    );
    let _ = writeln!(
        x,
        "  <CoSimulation modelIdentifier=\"{id}\" needsExecutionTool=\"false\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUState=\"true\" \
         canSerializeFMUState=\"true\" providesDirectionalDerivatives=\"false\" \
         canHandleVariableCommunicationStepSize=\"true\" maxOutputDerivativeOrder=\"0\" \
         providesIntermediateUpdate=\"false\" mightReturnEarlyFromDoStep=\"false\" \
         hasEventMode=\"false\"/>"
    );
    write_units_logs_experiment::<P>(&mut x, d, &["s"]);
    x.push_str("  <ModelVariables>\n");
    let _ = writeln!(
        x,
        "    <Float64 name=\"time\" valueReference=\"{}\" causality=\"independent\" \
         variability=\"continuous\" unit=\"s\" description=\"simulation time\"/>",
        d.variables.len()
    );
    for (vr, v) in d.variables.iter().enumerate() {
        let ty = if v.is_integer() { "Int32" } else { "Float64" };
        let _ = write!(x, "    <{ty}");
        write_variable_head(
            &mut x,
            vr,
            &v.name,
            &v.description,
            v.causality,
            v.variability,
        );
        write_value_attrs(&mut x, v);
        x.push_str("/>\n");
    }
    // Model Exchange: der(<state i>) after time, value reference len + 1 + i.
    let time_vr = d.variables.len();
    for (vr, v) in d.variables.iter().enumerate() {
        if let Role::State(i) = v.role {
            let _ = writeln!(
                x,
                "    <Float64 name=\"der({})\" valueReference=\"{}\" description=\"d{}/dt\" \
                 causality=\"local\" variability=\"continuous\" initial=\"calculated\" derivative=\"{vr}\"/>",
                esc(&v.name),
                time_vr + 1 + i,
                esc(&v.name),
            );
        }
    }
    x.push_str("  </ModelVariables>\n");
    x.push_str("  <ModelStructure>\n");
    let outputs: Vec<(usize, usize)> = d
        .variables
        .iter()
        .enumerate()
        .filter_map(|(vr, v)| match v.role {
            Role::State(i) => Some((vr, d.vr_starts() + i)),
            _ => None,
        })
        .collect();
    // No direct feed-through: the outputs (states) at a communication point
    // do not depend on the current inputs.
    for (vr, _) in &outputs {
        let _ = writeln!(x, "    <Output valueReference=\"{vr}\" dependencies=\"\"/>");
    }
    for i in 0..outputs.len() {
        let _ = writeln!(
            x,
            "    <ContinuousStateDerivative valueReference=\"{}\"/>",
            time_vr + 1 + i
        );
    }
    // After initialization each state equals its `_start` parameter.
    for (vr, start) in &outputs {
        let _ = writeln!(
            x,
            "    <InitialUnknown valueReference=\"{vr}\" dependencies=\"{start}\" dependenciesKind=\"dependent\"/>"
        );
    }
    for i in 0..outputs.len() {
        let _ = writeln!(
            x,
            "    <InitialUnknown valueReference=\"{}\"/>",
            time_vr + 1 + i
        );
    }
    finish(x, TOKEN_PLACEHOLDER)
}

/// The FMI 3.0 `modelDescription.xml` of plant `P`.
pub fn model_description3<P: Plant>() -> &'static str {
    &super::description3::<P>().xml
}
