//! `qimpc-cosim info`: what an FMU declares, laid out like `fmpy info`.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use fmu::desc::{Causality, ModelDescription};

/// Flags of `info`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Reads only modelDescription.xml and the archive listing: nothing is unpacked \
or loaded. Prints the model, its Co-Simulation capabilities, the default \
experiment and the variables with causality, start value, unit and bounds.

Example:
  qimpc-cosim info models/room.fmu")]
pub struct Args {
    /// The FMU: a .fmu archive or an extracted folder.
    pub fmu: PathBuf,
    /// List the variables of every causality (default: parameters, inputs, outputs).
    #[arg(long)]
    pub all: bool,
}

fn opt<T: std::fmt::Display>(v: &Option<T>) -> String {
    v.as_ref().map(|v| v.to_string()).unwrap_or_default()
}

/// The text `info` prints.
pub fn render(md: &ModelDescription, platforms: &[String], all: bool) -> String {
    let mut s = String::new();
    let mut types = vec![];
    if md.has_model_exchange {
        types.push("Model Exchange");
    }
    if md.has_co_simulation {
        types.push("Co-Simulation");
    }
    let _ = writeln!(s, "\nModel Info\n");
    let rows: [(&str, String); 10] = [
        ("FMI Version", md.fmi_version.clone()),
        ("FMI Type", types.join(", ")),
        ("Model Name", md.model_name.clone()),
        ("Description", opt(&md.description)),
        ("Platforms", platforms.join(", ")),
        (
            "Continuous States",
            md.number_of_continuous_states.to_string(),
        ),
        ("Event Indicators", opt(&md.number_of_event_indicators)),
        ("Variables", md.variables.len().to_string()),
        ("Generation Tool", opt(&md.generation_tool)),
        ("Generation Date", opt(&md.generation_date_and_time)),
    ];
    for (k, v) in rows {
        let _ = writeln!(s, "  {k:<18} {v}");
    }

    if let Some(me) = &md.model_exchange {
        let _ = writeln!(s, "\nModel Exchange\n");
        for (k, v) in [
            ("Model Identifier", me.model_identifier.clone()),
            ("GUID", md.guid.clone()),
            (
                "Completed Step",
                me.needs_completed_integrator_step.to_string(),
            ),
            (
                "Get/Set FMU State",
                me.can_get_and_set_fmu_state.to_string(),
            ),
            ("Serialize State", me.can_serialize_fmu_state.to_string()),
        ] {
            let _ = writeln!(s, "  {k:<18} {v}");
        }
    }
    let cs = &md.co_simulation;
    if md.has_co_simulation {
        let _ = writeln!(s, "\nCo-Simulation\n");
    }
    let caps: [(&str, String); 11] = [
        ("Model Identifier", cs.model_identifier.clone()),
        ("GUID", md.guid.clone()),
        (
            "Variable Step Size",
            cs.can_handle_variable_communication_step_size.to_string(),
        ),
        (
            "Get/Set FMU State",
            cs.can_get_and_set_fmu_state.to_string(),
        ),
        ("Serialize State", cs.can_serialize_fmu_state.to_string()),
        (
            "Dir. Derivatives",
            cs.provides_directional_derivative.to_string(),
        ),
        ("Interpolate Inputs", cs.can_interpolate_inputs.to_string()),
        (
            "Output Der. Order",
            cs.max_output_derivative_order.to_string(),
        ),
        ("Asynchronous", cs.can_run_asynchronuously.to_string()),
        (
            "Once per Process",
            cs.can_be_instantiated_only_once_per_process.to_string(),
        ),
        ("Execution Tool", cs.needs_execution_tool.to_string()),
    ];
    if md.has_co_simulation {
        for (k, v) in caps {
            let _ = writeln!(s, "  {k:<18} {v}");
        }
    }
    if md.is_fmi3() {
        let _ = writeln!(
            s,
            "  {:<18} {}\n  {:<18} {}",
            "Early Return",
            if cs.might_return_early_from_do_step {
                "true (simulate allows it only with --early-return)"
            } else {
                "false"
            },
            "Event Mode",
            cs.has_event_mode
        );
    }
    if let Some(reason) = &md.schema_fallback {
        let _ = writeln!(
            s,
            "  (read leniently: fmi-schema refused the raw description: {reason})"
        );
    }

    if let Some(ex) = &md.default_experiment {
        let _ = writeln!(s, "\nDefault Experiment\n");
        for (k, v) in [
            ("Start Time", ex.start_time),
            ("Stop Time", ex.stop_time),
            ("Tolerance", ex.tolerance),
            ("Step Size", ex.step_size),
        ] {
            if let Some(v) = v {
                let _ = writeln!(s, "  {k:<18} {v}");
            }
        }
    }

    let shown: &[Causality] = if all {
        &[
            Causality::Parameter,
            Causality::CalculatedParameter,
            Causality::Input,
            Causality::Output,
            Causality::Local,
            Causality::Independent,
        ]
    } else {
        &[Causality::Parameter, Causality::Input, Causality::Output]
    };
    let names: Vec<&str> = shown.iter().map(|c| c.name()).collect();
    let _ = writeln!(s, "\nVariables ({})\n", names.join(", "));
    let _ = writeln!(
        s,
        "  {:<18} {:<12} {:<8} {:>23}  {:<8} {:>10} {:>10}  Description",
        "Name", "Causality", "Type", "Start Value", "Unit", "Min", "Max"
    );
    for v in md.variables.iter().filter(|v| shown.contains(&v.causality)) {
        let mut name = if v.dimensions.is_empty() {
            v.name.clone()
        } else {
            let dims: Vec<String> = v.dimensions.iter().map(usize::to_string).collect();
            format!("{}[{}]", v.name, dims.join(","))
        };
        if name.chars().count() > 18 {
            let tail: String = name
                .chars()
                .rev()
                .take(15)
                .collect::<Vec<_>>()
                .into_iter()
                .rev()
                .collect();
            name = format!("...{tail}");
        }
        let _ = writeln!(
            s,
            "  {:<18} {:<12} {:<8} {:>23}  {:<8} {:>10} {:>10}  {}",
            name,
            v.causality.name(),
            if md.is_fmi3() {
                fmu::host::fmi3::fmi3_type_name(v.ty)
            } else {
                v.ty.name()
            },
            if v.array_start.is_empty() {
                opt(&v.start)
            } else {
                let items: Vec<String> = v.array_start.iter().map(|x| x.to_string()).collect();
                items.join(" ")
            },
            opt(&v.unit),
            opt(&v.min),
            opt(&v.max),
            opt(&v.description)
        );
    }
    if !md.unsupported_variables.is_empty() {
        let _ = writeln!(
            s,
            "\n  Not read or written by this host (type): {}",
            md.unsupported_variables.join(", ")
        );
    }
    s
}

/// Runs `info`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // info unpacks nothing, but sweeps what crashed runs left, as every
    // command that opens an FMU does (fmu::host::sweep).
    fmu::host::sweep::sweep_unpack_folders();
    let md = ModelDescription::read(&args.fmu).with_context(|| {
        format!(
            "cannot read the model description of {}",
            args.fmu.display()
        )
    })?;
    let platforms = fmu::host::platforms(&args.fmu)
        .with_context(|| format!("cannot list {}", args.fmu.display()))?;
    print!("{}", render(&md, &platforms, args.all));
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g}" description="demo">
  <CoSimulation modelIdentifier="m" canGetAndSetFMUstate="true"/>
  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.5"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input"><Real start="0" min="-2" max="2" unit="N"/></ScalarVariable>
    <ScalarVariable name="a_rather_long_variable_name" valueReference="1" causality="output" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="hidden" valueReference="2" causality="local"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>"#;

    #[test]
    fn info_lists_model_capabilities_experiment_and_variables() {
        let md = ModelDescription::parse(XML).unwrap();
        let text = render(&md, &["linux64".into()], false);
        for needle in [
            "Model Name         m",
            "Platforms          linux64",
            "Get/Set FMU State  true",
            "Serialize State    false",
            "Stop Time          3",
            "Step Size          0.5",
            "Variables (parameter, input, output)",
            "...g_variable_name",
        ] {
            assert!(text.contains(needle), "{needle:?} missing in\n{text}");
        }
        let u = text
            .lines()
            .find(|l| l.trim_start().starts_with("u "))
            .unwrap();
        assert!(
            u.contains("input") && u.contains(" N ") && u.contains("-2") && u.contains(" 2"),
            "{u}"
        );
        assert!(!text.contains("hidden"));
        assert!(render(&md, &[], true).contains("hidden"));
    }
}
