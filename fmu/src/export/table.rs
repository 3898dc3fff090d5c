//! The variable table: what a plant declares, and the full list of model
//! variables the FMU shows (the plant's plus the generated ones).

use std::any::TypeId;
use std::collections::BTreeMap;
use std::ffi::CString;
use std::sync::Mutex;

use super::Plant;
pub use crate::vocab::{Causality, Variability};

/// One row of a plant's variable table (a Real variable).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variable {
    /// Name, unique in the model.
    pub name: &'static str,
    /// Output (state), input or parameter.
    pub causality: Causality,
    /// Continuous for states and inputs; fixed or tunable for parameters.
    pub variability: Variability,
    /// Unit (listed in `UnitDefinitions`).
    pub unit: &'static str,
    /// Start value (for a state: the default of its `<name>_start` parameter).
    pub start: f64,
    /// Lower bound (mandatory for inputs: the actuator bound).
    pub min: Option<f64>,
    /// Upper bound (mandatory for inputs).
    pub max: Option<f64>,
    /// Nominal value (a scale hint for tools).
    pub nominal: Option<f64>,
    /// One line for tools.
    pub description: &'static str,
}

impl Variable {
    /// A state with its default start value.
    pub const fn state(
        name: &'static str,
        unit: &'static str,
        start: f64,
        description: &'static str,
    ) -> Self {
        Self {
            name,
            causality: Causality::Output,
            variability: Variability::Continuous,
            unit,
            start,
            min: None,
            max: None,
            nominal: None,
            description,
        }
    }

    /// An input with its actuator bounds; start 0.
    pub const fn input(
        name: &'static str,
        unit: &'static str,
        min: f64,
        max: f64,
        description: &'static str,
    ) -> Self {
        Self {
            name,
            causality: Causality::Input,
            variability: Variability::Continuous,
            unit,
            start: 0.0,
            min: Some(min),
            max: Some(max),
            nominal: None,
            description,
        }
    }

    /// A parameter with its default.
    pub const fn parameter(
        name: &'static str,
        unit: &'static str,
        start: f64,
        variability: Variability,
        description: &'static str,
    ) -> Self {
        Self {
            name,
            causality: Causality::Parameter,
            variability,
            unit,
            start,
            min: None,
            max: None,
            nominal: None,
            description,
        }
    }

    /// The same variable with a nominal value.
    pub const fn with_nominal(mut self, nominal: f64) -> Self {
        self.nominal = Some(nominal);
        self
    }
}

/// What a model variable stands for, with its position in its group.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// State `i` (an output).
    State(usize),
    /// Input `i`.
    Input(usize),
    /// Parameter `<state i>_start`.
    Start(usize),
    /// Plant parameter `i`.
    Param(usize),
    /// The solver step `dt`.
    Dt,
    /// The integration scheme `method` (the only Integer variable).
    Method,
}

/// One variable as the FMU shows it: value reference = position in
/// [`Description::variables`], XML index = value reference + 1.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelVariable {
    /// Name.
    pub name: String,
    /// What it stands for.
    pub role: Role,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// Unit; empty for none.
    pub unit: &'static str,
    /// Start value (absent for the calculated outputs).
    pub start: Option<f64>,
    /// Lower bound.
    pub min: Option<f64>,
    /// Upper bound.
    pub max: Option<f64>,
    /// Nominal value.
    pub nominal: Option<f64>,
    /// Description.
    pub description: String,
}

impl ModelVariable {
    /// True for the Integer `method`, false for the Reals.
    pub fn is_integer(&self) -> bool {
        self.role == Role::Method
    }
}

/// Everything derived once from a plant's table: the variable list, the
/// index ranges, the XML and its GUID.
#[derive(Debug)]
pub struct Description {
    /// The model identifier.
    pub id: &'static str,
    /// All variables, in value-reference order.
    pub variables: Vec<ModelVariable>,
    /// Number of states.
    pub nx: usize,
    /// Number of inputs.
    pub nu: usize,
    /// Number of plant parameters.
    pub np: usize,
    /// `modelDescription.xml`.
    pub xml: String,
    /// The same, NUL-terminated, for `qimpc_model_description`.
    pub xml_c: CString,
    /// The GUID (also inside `xml`).
    pub guid: String,
    /// Problems found in the plant's table; an FMU with any refuses to
    /// instantiate.
    pub problems: Vec<String>,
}

impl Description {
    /// Value reference of the first state (states are `0..nx`).
    pub fn vr_states(&self) -> usize {
        0
    }
    /// Value reference of the first input.
    pub fn vr_inputs(&self) -> usize {
        self.nx
    }
    /// Value reference of the first `<state>_start` parameter.
    pub fn vr_starts(&self) -> usize {
        self.nx + self.nu
    }
    /// Value reference of the first plant parameter.
    pub fn vr_params(&self) -> usize {
        2 * self.nx + self.nu
    }
    /// Value reference of `dt`.
    pub fn vr_dt(&self) -> usize {
        2 * self.nx + self.nu + self.np
    }
    /// Value reference of `method`.
    pub fn vr_method(&self) -> usize {
        self.vr_dt() + 1
    }
    /// The variable with this name.
    pub fn by_name(&self, name: &str) -> Option<(usize, &ModelVariable)> {
        self.variables
            .iter()
            .enumerate()
            .find(|(_, v)| v.name == name)
    }
}

/// Checks the table's shape: order, bounds, names. Returns the problems.
fn check_table(id: &str, table: &[Variable]) -> Vec<String> {
    let mut problems = Vec::new();
    let rank = |c: Causality| match c {
        Causality::Output => 0,
        Causality::Input => 1,
        _ => 2,
    };
    for pair in table.windows(2) {
        if rank(pair[1].causality) < rank(pair[0].causality) {
            problems.push(format!(
                "{id}: variable `{}` ({}) comes after `{}` ({}): list states, then inputs, then parameters",
                pair[1].name,
                pair[1].causality.name(),
                pair[0].name,
                pair[0].causality.name()
            ));
        }
    }
    let mut names: Vec<String> = Vec::new();
    for v in table {
        match v.causality {
            Causality::Output | Causality::Input if v.variability != Variability::Continuous => {
                problems.push(format!("{id}: `{}` must be continuous", v.name));
            }
            Causality::Parameter
                if !matches!(v.variability, Variability::Fixed | Variability::Tunable) =>
            {
                problems.push(format!(
                    "{id}: parameter `{}` must be fixed or tunable",
                    v.name
                ));
            }
            Causality::Output | Causality::Input | Causality::Parameter => {}
            other => problems.push(format!(
                "{id}: `{}` has causality {other}: a plant declares states (output), inputs and parameters",
                v.name
            )),
        }
        if v.causality == Causality::Input {
            match (v.min, v.max) {
                (Some(lo), Some(hi)) if lo <= hi => {}
                _ => problems.push(format!("{id}: input `{}` needs min <= max", v.name)),
            }
        }
        if !v.start.is_finite() {
            problems.push(format!("{id}: `{}` has a non-finite start", v.name));
        }
        if v.name.is_empty() || v.name == "time" {
            problems.push(format!("{id}: invalid variable name `{}`", v.name));
        }
        names.push(v.name.to_string());
        if v.causality == Causality::Output {
            names.push(format!("{}_start", v.name));
        }
    }
    names.push("dt".into());
    names.push("method".into());
    let mut sorted = names.clone();
    sorted.sort();
    for pair in sorted.windows(2) {
        if pair[0] == pair[1] {
            problems.push(format!("{id}: variable name `{}` is used twice", pair[0]));
        }
    }
    problems
}

fn build<P: Plant>() -> Description {
    let table = P::VARIABLES;
    let problems = check_table(P::ID, table);
    let of = |c: Causality| table.iter().filter(move |v| v.causality == c);
    let states: Vec<&Variable> = of(Causality::Output).collect();
    let inputs: Vec<&Variable> = of(Causality::Input).collect();
    let params: Vec<&Variable> = of(Causality::Parameter).collect();
    let from = |v: &Variable, role: Role, start: Option<f64>| ModelVariable {
        name: v.name.to_string(),
        role,
        causality: v.causality,
        variability: v.variability,
        unit: v.unit,
        start,
        min: v.min,
        max: v.max,
        nominal: v.nominal,
        description: v.description.to_string(),
    };
    let mut variables = Vec::new();
    for (i, v) in states.iter().enumerate() {
        variables.push(from(v, Role::State(i), None));
    }
    for (i, v) in inputs.iter().enumerate() {
        variables.push(from(v, Role::Input(i), Some(v.start)));
    }
    for (i, v) in states.iter().enumerate() {
        variables.push(ModelVariable {
            name: format!("{}_start", v.name),
            role: Role::Start(i),
            causality: Causality::Parameter,
            variability: Variability::Fixed,
            unit: v.unit,
            start: Some(v.start),
            min: None,
            max: None,
            nominal: v.nominal,
            description: format!("initial value of {}", v.name),
        });
    }
    for (i, v) in params.iter().enumerate() {
        variables.push(from(v, Role::Param(i), Some(v.start)));
    }
    variables.push(ModelVariable {
        name: "dt".into(),
        role: Role::Dt,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        unit: "s",
        start: Some(P::DT),
        min: None,
        max: None,
        nominal: None,
        description: "internal solver step: fmi2DoStep(t, h) takes ceil(h/dt) equal substeps"
            .into(),
    });
    variables.push(ModelVariable {
        name: "method".into(),
        role: Role::Method,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        unit: "",
        start: Some(0.0),
        min: Some(0.0),
        max: Some(1.0),
        nominal: None,
        description: "integration scheme: 0 = explicit Euler, 1 = classical RK4".into(),
    });
    let mut desc = Description {
        id: P::ID,
        variables,
        nx: states.len(),
        nu: inputs.len(),
        np: params.len(),
        xml: String::new(),
        xml_c: CString::default(),
        guid: String::new(),
        problems,
    };
    if !(P::DT.is_finite() && P::DT > 0.0) {
        desc.problems
            .push(format!("{}: DT must be positive", P::ID));
    }
    let (xml, guid) = super::xml::write::<P>(&desc);
    desc.xml_c = CString::new(xml.clone()).unwrap_or_default();
    desc.xml = xml;
    desc.guid = guid;
    desc
}

/// The description of plant `P`, built on first use and kept for the life
/// of the process.
pub fn description<P: Plant>() -> &'static Description {
    static CACHE: Mutex<BTreeMap<TypeId, &'static Description>> = Mutex::new(BTreeMap::new());
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    cache
        .entry(TypeId::of::<P>())
        .or_insert_with(|| Box::leak(Box::new(build::<P>())))
}
