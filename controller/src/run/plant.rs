//! A plant FMU described for a run: the states and controls picked and
//! checked against the experiment, the bounds, nominals and default
//! experiment read from the model description, the parameters typed and
//! checked against their declarations, and the prediction model checked
//! for what the mode needs. No FMU is instantiated here.

use fmu::desc::{Causality, Initial, ModelDescription, Value, VarType, Variability};

use crate::experiment::{Experiment, Mode};
use crate::mpc::runner::{PlantInfo, mode_name};

/// What makes an FMU unfit for an experiment.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// A target names a variable that is not one of the states; the caller
    /// says where the target came from (a flag, a file and line).
    #[error("`{name}` is not one of the states ({states}); {interface}")]
    UnknownTarget {
        /// The target's name.
        name: String,
        /// The states, comma separated.
        states: String,
        /// The FMU's inputs and outputs ([`interface`]).
        interface: String,
    },
    /// No target and no reference (in a mode that needs one); the caller
    /// adds where a config was looked for.
    #[error(
        "no target: give --target name=value,... (or --reference) for some of the states \
         ({states}); {interface}"
    )]
    NoTarget {
        /// The states, comma separated.
        states: String,
        /// The FMU's inputs and outputs ([`interface`]).
        interface: String,
    },
    /// Anything else, said in full.
    #[error("{0}")]
    Unfit(String),
}

fn unfit(text: String) -> PlantError {
    PlantError::Unfit(text)
}

/// The names of the FMU's Real variables of `causality`.
pub fn real_names(md: &ModelDescription, causality: Causality) -> Vec<String> {
    md.variables_with(causality)
        .filter(|v| v.ty == VarType::Real)
        .map(|v| v.name.clone())
        .collect()
}

/// The FMU's inputs and outputs with their types, for error messages.
pub fn interface(md: &ModelDescription) -> String {
    let list = |c| {
        let v: Vec<String> = md
            .variables_with(c)
            .map(|v| format!("{} ({})", v.name, v.ty.name()))
            .collect();
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    format!(
        "{}'s inputs: {}; outputs: {}",
        md.model_name,
        list(Causality::Input),
        list(Causality::Output)
    )
}

/// Describes the plant FMU for the experiment: names checked, bounds,
/// nominals and the default experiment read. Non-finite start values of the
/// states and controls are refused.
pub fn plant_info(md: &ModelDescription, e: &Experiment) -> Result<PlantInfo, PlantError> {
    let pick = |given: &[String], causality: Causality, kind: &str, flag: &str| {
        let all = real_names(md, causality);
        if given.is_empty() {
            if all.is_empty() {
                return Err(unfit(format!(
                    "the FMU has no Real {kind}s to use as {flag}; {}",
                    interface(md)
                )));
            }
            return Ok(all);
        }
        for name in given {
            if !all.contains(name) {
                return Err(unfit(format!(
                    "{flag}: `{name}` is not a Real {kind} of the FMU; {}",
                    interface(md)
                )));
            }
        }
        Ok(given.to_vec())
    };
    let states = pick(&e.states, Causality::Output, "output", "--states")?;
    let controls = pick(&e.controls, Causality::Input, "input", "--controls")?;
    if e.cost.target.is_empty() && !e.reference.is_given() && e.mode != Mode::Classical {
        return Err(PlantError::NoTarget {
            states: states.join(", "),
            interface: interface(md),
        });
    }
    if let Some(name) = e.cost.target.keys().find(|n| !states.contains(n)) {
        return Err(PlantError::UnknownTarget {
            name: name.clone(),
            states: states.join(", "),
            interface: interface(md),
        });
    }
    let var = |n: &String| md.variable(n).expect("checked above");
    for name in states.iter().chain(&controls) {
        if let Some(Value::Real(v)) = var(name).start
            && !v.is_finite()
        {
            return Err(unfit(format!(
                "the FMU declares a start value of `{name}` that is not finite ({v}); an FMU \
                 whose start values are not numbers cannot be controlled"
            )));
        }
    }
    let de = md.default_experiment.clone().unwrap_or_default();
    let start = de.start_time.filter(|t| t.is_finite()).unwrap_or(0.0);
    let step_size = de.step_size.filter(|h| *h > 0.0 && h.is_finite());
    // T from the stop time and the step the run uses (the experiment's, if
    // it sets one).
    let steps = match (de.stop_time, e.step_size.or(step_size)) {
        (Some(stop), Some(h)) if stop.is_finite() => {
            // As f64 first: a huge count is refused by the limits, not wrapped.
            let t = ((stop - start) / h).round().max(1.0);
            Some(if t >= usize::MAX as f64 {
                usize::MAX
            } else {
                t as usize
            })
        }
        _ => None,
    };
    let positive = |v: Option<f64>| v.filter(|x| x.is_finite() && *x > 0.0);
    Ok(PlantInfo {
        id: e.id.clone(),
        bounds: controls.iter().map(|c| (var(c).min, var(c).max)).collect(),
        x_nominal: states
            .iter()
            .map(|s| positive(var(s).nominal).unwrap_or(1.0))
            .collect(),
        u_nominal: controls
            .iter()
            .map(|c| {
                let v = var(c);
                positive(v.nominal).unwrap_or_else(|| match (v.min, v.max) {
                    (Some(a), Some(b)) if a.is_finite() && b.is_finite() => {
                        a.abs().max(b.abs()).max(1e-12)
                    }
                    _ => 1.0,
                })
            })
            .collect(),
        u_start: controls
            .iter()
            .map(|c| match var(c).start {
                Some(Value::Real(v)) => v,
                _ => 0.0,
            })
            .collect(),
        steps,
        step_size,
        start_time: start,
        states,
        controls,
    })
}

/// The experiment's parameters as typed FMU values, each checked against
/// the FMU's declaration: a variable that can be set before initialization
/// (a parameter or an input, or one with `initial` exact/approx, not a
/// constant), of its type, inside its min/max.
pub fn parameters(
    md: &ModelDescription,
    e: &Experiment,
) -> Result<Vec<(String, Value)>, PlantError> {
    e.parameters
        .iter()
        .map(|(name, v)| {
            let at = format!("--param/parameters: {name} = {v}");
            let Some(var) = md.variable(name) else {
                let params: Vec<&str> = md
                    .variables
                    .iter()
                    .filter(|v| v.causality == Causality::Parameter)
                    .map(|v| v.name.as_str())
                    .collect();
                return Err(unfit(format!(
                    "{at}: the FMU has no variable `{name}` (its parameters: {})",
                    if params.is_empty() {
                        "none".to_string()
                    } else {
                        params.join(", ")
                    }
                )));
            };
            let settable = var.variability != Variability::Constant
                && (matches!(var.causality, Causality::Parameter | Causality::Input)
                    || matches!(var.initial, Some(Initial::Exact | Initial::Approx)));
            if !settable {
                return Err(unfit(format!(
                    "{at}: `{name}` cannot be set before initialization (causality {}, \
                     variability {}); only parameters, inputs and variables with an exact or \
                     approximate start value can",
                    var.causality.name(),
                    var.variability.name()
                )));
            }
            let value = Value::parse(var.ty, &v.to_string())
                .map_err(|err| unfit(format!("{at}: {err} (`{name}` is a {})", var.ty.name())))?;
            let x = match value {
                Value::Real(x) => Some(x),
                Value::Integer(i) => Some(f64::from(i)),
                _ => None,
            };
            if let Some(x) = x {
                if !x.is_finite() {
                    return Err(unfit(format!("{at}: not a finite number")));
                }
                if let Some(min) = var.min.filter(|m| x < *m) {
                    return Err(unfit(format!(
                        "{at}: below the FMU's min = {min} for `{name}`"
                    )));
                }
                if let Some(max) = var.max.filter(|m| x > *m) {
                    return Err(unfit(format!(
                        "{at}: above the FMU's max = {max} for `{name}`"
                    )));
                }
            }
            Ok((name.clone(), value))
        })
        .collect()
}

/// Checks that the prediction model `model` (the plant itself, unless
/// `separate`) can do what the experiment needs: get and set its state, be
/// instantiated once per seed, have the plant's states and controls, and,
/// for the horizon modes, a Real parameter `<state>_start` per state.
pub fn check_model(
    plant: &ModelDescription,
    model: &ModelDescription,
    info: &PlantInfo,
    e: &Experiment,
    separate: bool,
) -> Result<(), PlantError> {
    if !model.co_simulation.can_get_and_set_fmu_state {
        return Err(unfit(format!(
            "the prediction model {} cannot get and set its FMU state (canGetAndSetFMUstate is \
             false): give --model with an FMU that can",
            model.model_name
        )));
    }
    for (what, d) in [("plant", plant), ("prediction model", model)] {
        if d.co_simulation.can_be_instantiated_only_once_per_process && (!separate || e.seeds > 1) {
            return Err(unfit(format!(
                "the {what} FMU {} can be instantiated only once per process; the run needs one \
                 plant and one model instance per seed",
                d.model_name
            )));
        }
    }
    for (names, causality, kind) in [
        (&info.states, Causality::Output, "output"),
        (&info.controls, Causality::Input, "input"),
    ] {
        if let Some(missing) = names
            .iter()
            .find(|n| !real_names(model, causality).contains(n))
        {
            return Err(unfit(format!(
                "the prediction model has no Real {kind} `{missing}` (the plant's); {}",
                interface(model)
            )));
        }
    }
    if e.mode == Mode::Receding || e.mode == Mode::Classical {
        let missing: Vec<String> = info
            .states
            .iter()
            .map(|s| format!("{s}_start"))
            .filter(|p| model.variable(p).is_none_or(|v| v.ty != VarType::Real))
            .collect();
        if !missing.is_empty() {
            return Err(unfit(format!(
                "{} mode differentiates the prediction model in its states, which needs a Real \
                 parameter <state>_start for every state; {} has no {} (use --mode online, or \
                 --model with an FMU that has them)",
                mode_name(e.mode),
                model.model_name,
                missing.join(", ")
            )));
        }
    }
    Ok(())
}

/// The units the FMU declares for `names` ("" where none), for the plots.
pub fn units<S: AsRef<str>>(md: &ModelDescription, names: &[S]) -> Vec<String> {
    names
        .iter()
        .map(|n| {
            md.variable(n.as_ref())
                .and_then(|v| v.unit.clone())
                .unwrap_or_default()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::ParamValue;

    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="tank" guid="{1}">
  <CoSimulation modelIdentifier="tank" canGetAndSetFMUstate="true"/>
  <DefaultExperiment startTime="0" stopTime="1e300" stepSize="1e-300"/>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous"><Real min="0" max="1" start="0"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed" initial="exact"><Real min="0" max="5" start="1"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="3" causality="parameter" variability="fixed" initial="exact"><Integer start="1"/></ScalarVariable>
    <ScalarVariable name="g" valueReference="4" causality="local" variability="constant"><Real start="9.81"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/></Outputs></ModelStructure>
</fmiModelDescription>"#;

    fn md() -> ModelDescription {
        ModelDescription::parse(XML).unwrap()
    }

    fn with(name: &str, v: ParamValue) -> Experiment {
        let mut e = Experiment::default();
        e.parameters.insert(name.into(), v);
        e
    }

    #[test]
    fn parameters_are_checked_against_their_declaration() {
        let md = md();
        let err = |name, v| parameters(&md, &with(name, v)).unwrap_err().to_string();
        assert!(
            err("k", ParamValue::Number(6.0)).ends_with("above the FMU's max = 5 for `k`"),
            "{}",
            err("k", ParamValue::Number(6.0))
        );
        assert!(err("k", ParamValue::Number(-1.0)).ends_with("below the FMU's min = 0 for `k`"));
        assert!(err("n", ParamValue::Number(0.5)).contains("is not an Integer"));
        assert!(err("g", ParamValue::Number(1.0)).contains("cannot be set before initialization"));
        assert!(err("q", ParamValue::Number(1.0)).contains("its parameters: k, n"));
        let ok = parameters(&md, &with("n", ParamValue::Number(3.0))).unwrap();
        assert_eq!(ok, vec![("n".to_string(), Value::Integer(3))]);
    }

    #[test]
    fn a_huge_step_count_saturates_for_the_limits_to_refuse() {
        let mut e = Experiment::default();
        e.cost.target.insert("x".into(), 1.0);
        let info = plant_info(&md(), &e).unwrap();
        assert_eq!(info.steps, Some(usize::MAX));
        e.cost.target.insert("y".into(), 1.0);
        let err = plant_info(&md(), &e).unwrap_err();
        assert!(matches!(err, PlantError::UnknownTarget { ref name, .. } if name == "y"));
    }
}
