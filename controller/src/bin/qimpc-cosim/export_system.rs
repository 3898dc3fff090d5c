//! `qimpc-cosim export-system --plant room.fmu --controller room_qimpc.fmu
//! -o room_loop.ssp`: the closed loop as an SSP 1.0 archive.
//!
//! Two components, `plant` and `controller`; every controller input is
//! connected from the plant output of the same name, every controller
//! output to the plant input of the same name. The plant's outputs are all
//! connectors (they are the results); its inputs only where connected (the
//! others keep their start values). DefaultExperiment: the plant's.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use fmu::host::Fmu;
use fmu::ssp::{Component, Connection, Connector, ConnectorKind, SystemStructure, write_ssp};
use fmu::vocab::Causality;

/// Flags of `export-system`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Example:
  qimpc-cosim export-system --plant models/room.fmu --controller room_qimpc.fmu -o room_loop.ssp

Run it with `qimpc-cosim cosim room_loop.ssp`, or with fmpy's \
fmpy.ssp.simulation.simulate_ssp. Exit status: 0 written, 2 bad input (a \
controller variable the plant lacks is named).")]
pub struct Args {
    /// The plant: an FMI 2.0 Co-Simulation FMU.
    #[arg(long, value_name = "FMU")]
    pub plant: PathBuf,
    /// The controller: an FMU whose inputs are named as plant outputs and
    /// whose outputs are named as plant inputs (export-controller writes one).
    #[arg(long, value_name = "FMU")]
    pub controller: PathBuf,
    /// The SSP archive to write.
    #[arg(long, short = 'o', value_name = "SSP")]
    pub output: PathBuf,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

fn reals(fmu: &Fmu, c: Causality) -> Vec<String> {
    fmu.description()
        .variables_with(c)
        .filter(|v| v.ty == fmu::desc::VarType::Real)
        .map(|v| v.name.clone())
        .collect()
}

/// Runs `export-system`.
pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let plant = Fmu::open(&a.plant).with_context(|| format!("--plant {}", a.plant.display()))?;
    let ctrl = Fmu::open(&a.controller)
        .with_context(|| format!("--controller {}", a.controller.display()))?;
    let file = |p: &PathBuf| {
        p.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let (pf, cf) = (file(&a.plant), file(&a.controller));
    if pf == cf {
        bail!("--plant and --controller have the same file name {pf}: rename one");
    }
    let (p_out, p_in) = (
        reals(&plant, Causality::Output),
        reals(&plant, Causality::Input),
    );
    let (c_in, c_out) = (
        reals(&ctrl, Causality::Input),
        reals(&ctrl, Causality::Output),
    );
    for (ours, theirs, what, role) in [
        (&c_in, &p_out, "input", "outputs"),
        (&c_out, &p_in, "output", "inputs"),
    ] {
        let missing: Vec<&str> = ours
            .iter()
            .filter(|n| !theirs.contains(n))
            .map(String::as_str)
            .collect();
        if !missing.is_empty() {
            bail!(
                "--controller {}: {what}s [{}] are not among the plant's {role} [{}] ({})",
                a.controller.display(),
                missing.join(", "),
                theirs.join(", "),
                a.plant.display()
            );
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
    let name = a
        .output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "loop".into());
    let experiment = plant.description().default_experiment.clone();
    let system = SystemStructure {
        name,
        components: vec![
            Component {
                name: "plant".into(),
                source: format!("resources/{pf}"),
                connectors: plant_connectors,
            },
            Component {
                name: "controller".into(),
                source: format!("resources/{cf}"),
                connectors: ctrl_connectors,
            },
        ],
        connections,
        start_time: experiment.as_ref().and_then(|e| e.start_time).or(Some(0.0)),
        stop_time: experiment.as_ref().and_then(|e| e.stop_time),
    };
    write_ssp(
        &a.output,
        &system,
        &[
            (format!("resources/{pf}"), a.plant.clone()),
            (format!("resources/{cf}"), a.controller.clone()),
        ],
    )?;
    if !a.quiet {
        println!("{}", a.output.display());
    }
    Ok(ExitCode::SUCCESS)
}
