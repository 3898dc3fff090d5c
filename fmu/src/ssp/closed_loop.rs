//! The closed loop of a plant FMU and a controller FMU as an SSP system
//! (`qimpc-cosim export-system`, Python's `qimpc.export_system`).
//!
//! Two components, `plant` and `controller`; every controller input is
//! connected from the plant output of the same name, every controller
//! output to the plant input of the same name. The plant's outputs are all
//! connectors (they are the results); its inputs only where connected (the
//! others keep their start values). DefaultExperiment: the plant's.

use std::path::{Path, PathBuf};

use super::{
    Component, Connection, Connector, ConnectorKind, SspError, SystemStructure, write_ssp,
};
use crate::host::{Fmu, Interface};
use crate::vocab::Causality;

/// The names in `ours` that `theirs` lacks, in order.
pub fn missing<'a>(ours: &'a [String], theirs: &[String]) -> Vec<&'a str> {
    ours.iter()
        .filter(|n| !theirs.contains(n))
        .map(String::as_str)
        .collect()
}

fn reals(fmu: &Fmu, c: Causality) -> Vec<String> {
    fmu.description()
        .variables_with(c)
        .filter(|v| v.ty == crate::desc::VarType::Real)
        .map(|v| v.name.clone())
        .collect()
}

/// The system `name` of `plant` and `controller` (two FMU archives), and
/// the files it needs (archive entry, source path). Fails, naming the
/// variable, when the controller reads or sets a name the plant lacks.
pub fn closed_loop(
    plant: &Path,
    controller: &Path,
    name: &str,
) -> Result<(SystemStructure, Vec<(String, PathBuf)>), SspError> {
    let open = |component: &str, path: &Path| {
        Fmu::open(path).map_err(|source| SspError::Fmu {
            component: component.into(),
            source,
        })
    };
    let (p, c) = (open("plant", plant)?, open("controller", controller)?);
    // Co-Simulation FMUs (FMI 2.0 or 3.0): what the master's loop is
    // checked against; a Model Exchange-only FMU is refused by name.
    for (component, fmu, path) in [("plant", &p, plant), ("controller", &c, controller)] {
        if Interface::choose(fmu.description(), None).ok() != Some(Interface::CoSimulation) {
            return Err(SspError::System(format!(
                "{component} {}: a Model Exchange FMU without Co-Simulation: export-system \
                 puts Co-Simulation FMUs (FMI 2.0 or 3.0) in the loop",
                path.display()
            )));
        }
    }
    let file = |p: &Path| {
        p.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let (pf, cf) = (file(plant), file(controller));
    if pf == cf {
        return Err(SspError::System(format!(
            "the plant and the controller have the same file name {pf}: rename one"
        )));
    }
    let (p_out, p_in) = (reals(&p, Causality::Output), reals(&p, Causality::Input));
    let (c_in, c_out) = (reals(&c, Causality::Input), reals(&c, Causality::Output));
    for (ours, theirs, what, role) in [
        (&c_in, &p_out, "input", "outputs"),
        (&c_out, &p_in, "output", "inputs"),
    ] {
        let gap = missing(ours, theirs);
        if !gap.is_empty() {
            return Err(SspError::System(format!(
                "{}: {what}s [{}] are not among the plant's {role} [{}] ({})",
                controller.display(),
                gap.join(", "),
                theirs.join(", "),
                plant.display()
            )));
        }
    }
    let k = |n: &String, kind| Connector {
        name: n.clone(),
        kind,
    };
    let mut plant_connectors: Vec<Connector> =
        p_out.iter().map(|n| k(n, ConnectorKind::Output)).collect();
    plant_connectors.extend(
        p_in.iter()
            .filter(|n| c_out.contains(n))
            .map(|n| k(n, ConnectorKind::Input)),
    );
    let mut ctrl_connectors: Vec<Connector> =
        c_in.iter().map(|n| k(n, ConnectorKind::Input)).collect();
    ctrl_connectors.extend(c_out.iter().map(|n| k(n, ConnectorKind::Output)));
    let link = |from: &str, to: &str, name: &String| Connection {
        start_element: from.into(),
        start_connector: name.clone(),
        end_element: to.into(),
        end_connector: name.clone(),
    };
    let mut connections: Vec<Connection> = c_in
        .iter()
        .map(|n| link("plant", "controller", n))
        .collect();
    connections.extend(c_out.iter().map(|n| link("controller", "plant", n)));
    let experiment = p.description().default_experiment.clone();
    // The master's step: the smaller of the two stepSizes (cosim's default).
    let step_size = [&p, &c]
        .iter()
        .filter_map(|f| f.description().default_experiment.as_ref()?.step_size)
        .reduce(f64::min);
    let (p_entry, c_entry) = (format!("resources/{pf}"), format!("resources/{cf}"));
    let system = SystemStructure {
        name: name.into(),
        components: vec![
            Component {
                name: "plant".into(),
                source: p_entry.clone(),
                connectors: plant_connectors,
            },
            Component {
                name: "controller".into(),
                source: c_entry.clone(),
                connectors: ctrl_connectors,
            },
        ],
        connections,
        start_time: experiment.as_ref().and_then(|e| e.start_time).or(Some(0.0)),
        stop_time: experiment.as_ref().and_then(|e| e.stop_time),
        step_size,
    };
    let files = vec![
        (p_entry, plant.to_path_buf()),
        (c_entry, controller.to_path_buf()),
    ];
    Ok((system, files))
}

/// Writes the closed loop of `plant` and `controller` as the SSP archive
/// `out` (atomically), the system named after `out`'s stem.
pub fn write_closed_loop(plant: &Path, controller: &Path, out: &Path) -> Result<(), SspError> {
    let name = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "loop".into());
    let (system, files) = closed_loop(plant, controller, &name)?;
    write_ssp(out, &system, &files)
}
