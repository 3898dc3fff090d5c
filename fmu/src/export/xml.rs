//! `modelDescription.xml`, written from the variable list.
//!
//! Written by hand rather than with `fmi-schema` 0.8, which was checked
//! first and is unusable here: its FMI 2.0 `ScalarVariable`/`Real` element
//! has no `unit`, `min`, `max` or `nominal` attributes (only `start`,
//! `declaredType`, `derivative`, `reinit`), so the input bounds and units
//! of plants.md cannot be written with it; it always writes
//! `<Derivatives/>`, which the FMI 2.0 XSD rejects when empty (a
//! Co-Simulation FMU without exposed derivatives has none); and it would
//! link an XML stack (hard-xml, chrono, semver, itertools) into every plant
//! library for one string. The integration tests read the result back with
//! `fmi-schema` and validate it with `fmpy validate` (XSD and model
//! structure checks).

use std::fmt::Write;

use super::Plant;
use super::table::{Description, ModelVariable, Role};
use crate::vocab::{Causality, Initial, Variability};

/// A unit: name, SI base-unit exponents, offset.
type UnitDef = (&'static str, &'static [(&'static str, i32)], f64);

/// The SI decomposition of the units the plants use (`UnitDefinitions`).
pub(crate) const UNITS: &[UnitDef] = &[
    ("1", &[], 0.0),
    ("s", &[("s", 1)], 0.0),
    ("m", &[("m", 1)], 0.0),
    ("kg", &[("kg", 1)], 0.0),
    ("rad", &[("rad", 1)], 0.0),
    ("1/s", &[("s", -1)], 0.0),
    ("1/m", &[("m", -1)], 0.0),
    ("m2", &[("m", 2)], 0.0),
    ("m/s", &[("m", 1), ("s", -1)], 0.0),
    ("m/s2", &[("m", 1), ("s", -2)], 0.0),
    ("rad/s", &[("s", -1), ("rad", 1)], 0.0),
    ("kg/m3", &[("kg", 1), ("m", -3)], 0.0),
    ("N", &[("kg", 1), ("m", 1), ("s", -2)], 0.0),
    ("N.m", &[("kg", 1), ("m", 2), ("s", -2)], 0.0),
    ("N.m.s", &[("kg", 1), ("m", 2), ("s", -1)], 0.0),
    ("W", &[("kg", 1), ("m", 2), ("s", -3)], 0.0),
    ("J/K", &[("kg", 1), ("m", 2), ("s", -2), ("K", -1)], 0.0),
    ("K/W", &[("kg", -1), ("m", -2), ("s", 3), ("K", 1)], 0.0),
    ("degC", &[("K", 1)], 273.15),
];

pub(crate) use crate::vocab::esc;

/// 128-bit FNV-1a.
fn fnv1a128(bytes: &[u8]) -> u128 {
    const OFFSET: u128 = 0x6c62272e07bb014262b821756295c58d;
    const PRIME: u128 = 0x0000000001000000000000000000013b;
    bytes
        .iter()
        .fold(OFFSET, |h, &b| (h ^ u128::from(b)).wrapping_mul(PRIME))
}

/// The GUID of a description text: a hash of it, written as
/// `{8-4-4-4-12}` hex digits. Deterministic: the same text, the same GUID.
pub fn guid_of(text: &str) -> String {
    let h = format!("{:032x}", fnv1a128(text.as_bytes()));
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &h[0..8],
        &h[8..12],
        &h[12..16],
        &h[16..20],
        &h[20..32]
    )
}

/// Where the GUID goes until the text it hashes is complete.
pub(crate) const GUID_PLACEHOLDER: &str = "@GUID@";

/// Writes the XML and returns it with its GUID.
pub(crate) fn write<P: Plant>(d: &Description) -> (String, String) {
    let mut x = String::new();
    write_header2(&mut x, P::ID, P::DESCRIPTION, P::ID);
    write_units_logs_experiment::<P>(&mut x, d, &[]);
    x.push_str("  <ModelVariables>\n");
    for (vr, v) in d.variables.iter().enumerate() {
        let _ = write!(x, "    <!-- index {} -->\n    <ScalarVariable", vr + 1);
        write_variable_head(
            &mut x,
            vr,
            &v.name,
            &v.description,
            v.causality,
            v.variability,
        );
        x.push('>');
        let mut attrs = String::new();
        write_value_attrs(&mut attrs, v);
        let ty = if v.is_integer() { "Integer" } else { "Real" };
        let _ = writeln!(x, "<{ty}{attrs}/></ScalarVariable>");
    }
    x.push_str("  </ModelVariables>\n");
    x.push_str("  <ModelStructure>\n");
    let outputs: Vec<(usize, usize)> = d
        .variables
        .iter()
        .enumerate()
        .filter_map(|(vr, v)| match v.role {
            Role::State(i) => Some((vr + 1, d.vr_starts() + i + 1)),
            _ => None,
        })
        .collect();
    if !outputs.is_empty() {
        // At a communication point the outputs (states) do not depend on the
        // current inputs: no direct feed-through.
        x.push_str("    <Outputs>\n");
        for (index, _) in &outputs {
            let _ = writeln!(x, "      <Unknown index=\"{index}\" dependencies=\"\"/>");
        }
        x.push_str("    </Outputs>\n");
        // After initialization each state equals its `_start` parameter.
        x.push_str("    <InitialUnknowns>\n");
        for (index, start) in &outputs {
            let _ = writeln!(
                x,
                "      <Unknown index=\"{index}\" dependencies=\"{start}\" dependenciesKind=\"dependent\"/>"
            );
        }
        x.push_str("    </InitialUnknowns>\n");
    }
    finish(x, GUID_PLACEHOLDER)
}

/// Writes the XML declaration, the FMI 2.0 root element and the
/// `CoSimulation` element every FMI 2.0 description of this layer has
/// (plants and slaves alike).
pub(crate) fn write_header2(x: &mut String, model_name: &str, description: &str, id: &str) {
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"{}\" guid=\"{GUID_PLACEHOLDER}\" \
         description=\"{}\" generationTool=\"qimpc fmu::export\" \
         variableNamingConvention=\"flat\" numberOfEventIndicators=\"0\">",
        esc(model_name),
        esc(description)
    );
    let _ = writeln!(
        x,
        "  <CoSimulation modelIdentifier=\"{}\" needsExecutionTool=\"false\" \
         canHandleVariableCommunicationStepSize=\"true\" canInterpolateInputs=\"false\" \
         maxOutputDerivativeOrder=\"0\" canRunAsynchronuously=\"false\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" \
         canNotUseMemoryManagementFunctions=\"true\" canGetAndSetFMUstate=\"true\" \
         canSerializeFMUstate=\"true\" providesDirectionalDerivative=\"false\"/>",
        esc(id)
    );
}

/// Writes the attributes every variable element starts with (FMI 2.0
/// `ScalarVariable`, FMI 3.0 `Float64`/`Int32`): name, value reference,
/// description, causality, variability and, for outputs and parameters,
/// `initial`.
pub(crate) fn write_variable_head(
    x: &mut String,
    vr: usize,
    name: &str,
    description: &str,
    causality: Causality,
    variability: Variability,
) {
    let _ = write!(
        x,
        " name=\"{}\" valueReference=\"{vr}\" description=\"{}\" causality=\"{}\" variability=\"{}\"",
        esc(name),
        esc(description),
        causality.name(),
        variability.name()
    );
    let initial = match causality {
        Causality::Output => Some(Initial::Calculated),
        Causality::Parameter => Some(Initial::Exact),
        _ => None,
    };
    if let Some(initial) = initial {
        let _ = write!(x, " initial=\"{initial}\"");
    }
}

/// Writes a plant variable's `unit`, `min`, `max`, `nominal` (Reals) and
/// `start` attributes, each if it has one (FMI 2.0 and 3.0 alike).
pub(crate) fn write_value_attrs(x: &mut String, v: &ModelVariable) {
    if !v.unit.is_empty() {
        let _ = write!(x, " unit=\"{}\"", esc(v.unit));
    }
    let mut num = |name: &str, value: Option<f64>| {
        if let Some(value) = value {
            if v.is_integer() {
                let _ = write!(x, " {name}=\"{}\"", value as i64);
            } else {
                let _ = write!(x, " {name}=\"{value}\"");
            }
        }
    };
    num("min", v.min);
    num("max", v.max);
    if !v.is_integer() {
        num("nominal", v.nominal);
    }
    num("start", v.start);
}

/// Closes `ModelStructure` and the root element, then puts the GUID (a
/// hash of the text with `placeholder` in its place) in; returns the text
/// and the GUID.
pub(crate) fn finish(mut x: String, placeholder: &str) -> (String, String) {
    x.push_str("  </ModelStructure>\n");
    x.push_str("</fmiModelDescription>\n");
    let guid = guid_of(&x);
    (x.replacen(placeholder, &guid, 1), guid)
}

/// Writes `LogCategories`: the two categories every FMU of this layer
/// logs under, the warnings described as `warnings`.
pub(crate) fn write_log_categories(x: &mut String, warnings: &str) {
    x.push_str("  <LogCategories>\n");
    let _ = writeln!(
        x,
        "    <Category name=\"logStatusWarning\" description=\"{warnings}\"/>"
    );
    x.push_str(
        "    <Category name=\"logStatusError\" description=\"rejected calls and failed steps\"/>\n",
    );
    x.push_str("  </LogCategories>\n");
}

/// Writes `DefaultExperiment` (start time 0).
pub(crate) fn write_default_experiment(x: &mut String, stop_time: f64, step_size: f64) {
    let _ = writeln!(
        x,
        "  <DefaultExperiment startTime=\"0\" stopTime=\"{stop_time}\" stepSize=\"{step_size}\"/>"
    );
}

/// Writes the parts of a plant's description that FMI 2.0 and 3.0 spell
/// alike: `UnitDefinitions` (the variables' units and `extra_units`, if
/// any), `LogCategories` and `DefaultExperiment`.
pub(crate) fn write_units_logs_experiment<P: Plant>(
    x: &mut String,
    d: &Description,
    extra_units: &[&'static str],
) {
    let mut units: Vec<&str> = d
        .variables
        .iter()
        .map(|v| v.unit)
        .filter(|u| !u.is_empty())
        .chain(extra_units.iter().copied())
        .collect();
    units.sort_unstable();
    units.dedup();
    if !units.is_empty() {
        x.push_str("  <UnitDefinitions>\n");
        for unit in units {
            match UNITS.iter().find(|(name, _, _)| *name == unit) {
                Some((_, base, offset)) => {
                    let mut attrs = String::new();
                    for (b, e) in base.iter() {
                        let _ = write!(attrs, " {b}=\"{e}\"");
                    }
                    if *offset != 0.0 {
                        let _ = write!(attrs, " offset=\"{offset}\"");
                    }
                    let _ = writeln!(
                        x,
                        "    <Unit name=\"{}\"><BaseUnit{attrs}/></Unit>",
                        esc(unit)
                    );
                }
                None => {
                    let _ = writeln!(x, "    <Unit name=\"{}\"/>", esc(unit));
                }
            }
        }
        x.push_str("  </UnitDefinitions>\n");
    }
    write_log_categories(x, "inputs saturated to their bounds");
    write_default_experiment(x, P::STOP_TIME, P::STEP_SIZE);
}

/// The `modelDescription.xml` of plant `P`.
pub fn model_description<P: Plant>() -> &'static str {
    &super::description::<P>().xml
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guid_is_deterministic_and_sensitive() {
        assert_eq!(guid_of("abc"), guid_of("abc"));
        assert_ne!(guid_of("abc"), guid_of("abd"));
        let g = guid_of("");
        assert_eq!(g.len(), 38);
        assert!(g.starts_with('{') && g.ends_with('}'));
    }

    #[test]
    fn escapes_markup() {
        assert_eq!(esc("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }

    #[test]
    fn every_unit_has_a_unique_name() {
        let mut names: Vec<&str> = UNITS.iter().map(|u| u.0).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), UNITS.len());
    }
}
