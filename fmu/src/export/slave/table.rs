//! A variable table sized at run time (read from the FMU's resources at
//! instantiation), and the `modelDescription.xml` written from it.

use std::fmt::Write;

use super::super::xml::{
    GUID_PLACEHOLDER, finish, write_default_experiment, write_header2, write_log_categories,
    write_variable_head,
};
pub use crate::vocab::{Causality, Variability};

/// One Real variable of a [`SlaveTable`]; value reference = its position.
#[derive(Debug, Clone, PartialEq)]
pub struct SlaveVariable {
    /// Name, unique in the model.
    pub name: String,
    /// `input`, `output` or `parameter`.
    pub causality: Causality,
    /// `continuous` for inputs and outputs; `fixed` or `tunable` for parameters.
    pub variability: Variability,
    /// Start value (inputs and parameters; none for outputs).
    pub start: Option<f64>,
    /// Lower bound.
    pub min: Option<f64>,
    /// Upper bound.
    pub max: Option<f64>,
    /// One line for tools.
    pub description: String,
    /// For an output: the value references of the inputs it depends on at
    /// the same communication point (direct feedthrough); empty for none.
    pub dependencies: Vec<usize>,
}

impl SlaveVariable {
    /// An input with start value 0.
    pub fn input(name: &str, description: &str) -> Self {
        Self {
            name: name.into(),
            causality: Causality::Input,
            variability: Variability::Continuous,
            start: Some(0.0),
            min: None,
            max: None,
            description: description.into(),
            dependencies: Vec::new(),
        }
    }

    /// An output with bounds, depending on the inputs `dependencies`.
    pub fn output(
        name: &str,
        min: Option<f64>,
        max: Option<f64>,
        dependencies: Vec<usize>,
        description: &str,
    ) -> Self {
        Self {
            name: name.into(),
            causality: Causality::Output,
            variability: Variability::Continuous,
            start: None,
            min,
            max,
            description: description.into(),
            dependencies,
        }
    }

    /// A parameter with its start value.
    pub fn parameter(name: &str, start: f64, variability: Variability, description: &str) -> Self {
        Self {
            name: name.into(),
            causality: Causality::Parameter,
            variability,
            start: Some(start),
            min: None,
            max: None,
            description: description.into(),
            dependencies: Vec::new(),
        }
    }
}

/// What a run-time-sized model declares: its name, variables and
/// default experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct SlaveTable {
    /// `modelName`.
    pub model_name: String,
    /// One line for the `description` attribute.
    pub description: String,
    /// All variables, in value-reference order.
    pub variables: Vec<SlaveVariable>,
    /// `DefaultExperiment` stop time (s).
    pub stop_time: f64,
    /// `DefaultExperiment` step size (s).
    pub step_size: f64,
}

impl SlaveTable {
    /// The problems of the table (empty: usable): names empty, `time` or
    /// repeated, a missing or non-finite start, bounds in the wrong order,
    /// a dependency that is not an input.
    pub fn problems(&self) -> Vec<String> {
        let mut problems = Vec::new();
        let mut names: Vec<&str> = self.variables.iter().map(|v| v.name.as_str()).collect();
        names.sort_unstable();
        for pair in names.windows(2) {
            if pair[0] == pair[1] {
                problems.push(format!("variable name `{}` is used twice", pair[0]));
            }
        }
        for v in &self.variables {
            if v.name.is_empty() || v.name == "time" || v.name.contains(char::is_control) {
                problems.push(format!("invalid variable name `{}`", v.name));
            }
            match (v.causality, v.start) {
                (Causality::Output, None) => {}
                (Causality::Output, Some(_)) => {
                    problems.push(format!("output `{}` has a start value", v.name));
                }
                (_, Some(s)) if s.is_finite() => {}
                _ => problems.push(format!("`{}` needs a finite start value", v.name)),
            }
            if let (Some(lo), Some(hi)) = (v.min, v.max) {
                if lo.partial_cmp(&hi).is_none_or(|o| o.is_gt()) {
                    problems.push(format!("`{}` has min {lo} > max {hi}", v.name));
                }
            }
            for &d in &v.dependencies {
                if self.variables.get(d).map(|w| w.causality) != Some(Causality::Input) {
                    problems.push(format!(
                        "output `{}` depends on value reference {d}, which is not an input",
                        v.name
                    ));
                }
            }
        }
        if !(self.step_size.is_finite() && self.step_size > 0.0) {
            problems.push(format!("step size {} is not positive", self.step_size));
        }
        problems
    }

    /// The value references of the variables of this causality.
    pub fn of(&self, causality: Causality) -> Vec<usize> {
        (0..self.variables.len())
            .filter(|&i| self.variables[i].causality == causality)
            .collect()
    }

    /// The variable with this name and its value reference.
    pub fn by_name(&self, name: &str) -> Option<(usize, &SlaveVariable)> {
        self.variables
            .iter()
            .enumerate()
            .find(|(_, v)| v.name == name)
    }
}

/// `modelDescription.xml` of the table with model identifier `id`, and its
/// GUID (a hash of the text: the same table, the same GUID).
pub fn slave_model_description(id: &str, t: &SlaveTable) -> (String, String) {
    let mut x = String::new();
    write_header2(&mut x, &t.model_name, &t.description, id);
    write_log_categories(&mut x, "warnings of the model");
    write_default_experiment(&mut x, t.stop_time, t.step_size);
    x.push_str("  <ModelVariables>\n");
    for (vr, v) in t.variables.iter().enumerate() {
        let _ = write!(x, "    <!-- index {} -->\n    <ScalarVariable", vr + 1);
        write_variable_head(
            &mut x,
            vr,
            &v.name,
            &v.description,
            v.causality,
            v.variability,
        );
        x.push_str("><Real");
        for (name, value) in [("min", v.min), ("max", v.max), ("start", v.start)] {
            if let Some(value) = value {
                let _ = write!(x, " {name}=\"{value:?}\"");
            }
        }
        x.push_str("/></ScalarVariable>\n");
    }
    x.push_str("  </ModelVariables>\n");
    x.push_str("  <ModelStructure>\n");
    let outputs = t.of(Causality::Output);
    let index_list = |vrs: &[usize]| {
        vrs.iter()
            .map(|vr| (vr + 1).to_string())
            .collect::<Vec<_>>()
            .join(" ")
    };
    if !outputs.is_empty() {
        x.push_str("    <Outputs>\n");
        for &vr in &outputs {
            let _ = writeln!(
                x,
                "      <Unknown index=\"{}\" dependencies=\"{}\"/>",
                vr + 1,
                index_list(&t.variables[vr].dependencies)
            );
        }
        x.push_str("    </Outputs>\n");
        // After initialization the outputs are computed from the inputs
        // they depend on and from the parameters.
        x.push_str("    <InitialUnknowns>\n");
        let params = t.of(Causality::Parameter);
        for &vr in &outputs {
            let mut deps = t.variables[vr].dependencies.clone();
            deps.extend(&params);
            deps.sort_unstable();
            let _ = writeln!(
                x,
                "      <Unknown index=\"{}\" dependencies=\"{}\"/>",
                vr + 1,
                index_list(&deps)
            );
        }
        x.push_str("    </InitialUnknowns>\n");
    }
    finish(x, GUID_PLACEHOLDER)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> SlaveTable {
        SlaveTable {
            model_name: "m".into(),
            description: "d".into(),
            variables: vec![
                SlaveVariable::input("x", "state"),
                SlaveVariable::output("u", Some(-1.0), Some(1.0), vec![0], "control"),
                SlaveVariable::parameter("k", 0.1, Variability::Tunable, "gain"),
            ],
            stop_time: 1.0,
            step_size: 0.1,
        }
    }

    #[test]
    fn the_description_lists_feedthrough_and_is_deterministic() {
        let t = table();
        assert!(t.problems().is_empty(), "{:?}", t.problems());
        let (xml, guid) = slave_model_description("lib", &t);
        assert_eq!(slave_model_description("lib", &t).1, guid);
        assert!(xml.contains(&format!("guid=\"{guid}\"")));
        assert!(
            xml.contains("<Unknown index=\"2\" dependencies=\"1\"/>"),
            "{xml}"
        );
        assert!(
            xml.contains("<Unknown index=\"2\" dependencies=\"1 3\"/>"),
            "{xml}"
        );
        assert!(xml.contains("min=\"-1.0\" max=\"1.0\""), "{xml}");
        let mut other = t.clone();
        other.variables[2].start = Some(0.2);
        assert_ne!(slave_model_description("lib", &other).1, guid);
    }

    #[test]
    fn problems_name_the_variable() {
        let mut t = table();
        t.variables.push(SlaveVariable::input("x", "again"));
        t.variables[1].dependencies = vec![2];
        let p = t.problems().join("; ");
        assert!(p.contains("`x` is used twice"), "{p}");
        assert!(p.contains("output `u` depends on value reference 2"), "{p}");
    }
}
