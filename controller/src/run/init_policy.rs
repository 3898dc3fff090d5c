//! `--init-policy p.json` (and `evaluate --policy`): a saved policy as the
//! run's circuit and theta_0, checked against the plant FMU first.

use std::path::Path;

use fmu::desc::{Causality, ModelDescription};

use super::error::{RunError, bail};
use crate::experiment::{Band, Experiment};
use crate::policy_file::{PlantRef, PolicyFile, PolicyFileError};
use crate::run::plant;

/// The plant an FMU describes.
pub fn plant_ref(md: &ModelDescription) -> PlantRef {
    PlantRef {
        model_name: md.model_name.clone(),
        guid: md.guid.clone(),
    }
}

/// Makes the saved policy the experiment's: its states and controls (unless
/// the config or the flags chose them: then they must be the same), its
/// circuit, normalisation, action map and bounds. Every name is checked
/// against the FMU first; an error names the file and the field.
pub fn apply(
    path: &Path,
    file: &PolicyFile,
    e: &mut Experiment,
    md: &ModelDescription,
    fmu: &Path,
) -> Result<(), RunError> {
    let origin = path.display().to_string();
    for (field, names, causality, what) in [
        ("states", &file.states, Causality::Output, "Real output"),
        ("controls", &file.controls, Causality::Input, "Real input"),
    ] {
        let have = plant::real_names(md, causality);
        if let Some(n) = names.iter().find(|n| !have.contains(n)) {
            return Err(PolicyFileError::Field {
                path: origin,
                field: field.into(),
                reason: format!(
                    "`{n}` is not a {what} of {} (model {}); {}",
                    fmu.display(),
                    md.model_name,
                    plant::interface(md)
                ),
            }
            .into());
        }
    }
    if e.states.is_empty() {
        e.states = file.states.clone();
    }
    if e.controls.is_empty() {
        e.controls = file.controls.clone();
    }
    let v = &file.vqc;
    let p = e.mode_policy_mut();
    p.qubits = v.n_qubits;
    p.layers = v.layers;
    p.encoding = v.encoding;
    p.entangler = v.entangler;
    p.reupload = v.reupload;
    p.encoded = file.encoded_states.clone();
    p.offset = v.offset.clone();
    p.scale = v.scale.clone();
    p.map = v.action_map;
    for (j, c) in file.controls.iter().enumerate() {
        e.bounds.insert(
            c.clone(),
            Band {
                min: v.u_min[j],
                max: v.u_max[j],
            },
        );
    }
    Ok(())
}

/// Refuses the flags that would change the saved circuit.
pub fn check_flags(args: &super::Settings, flag: &str) -> Result<(), RunError> {
    for (given, name) in [
        (args.layers.is_some(), "--layers"),
        (args.qubits.is_some(), "--qubits"),
        (args.map.is_some(), "--map"),
        (!args.bounds.is_empty(), "--bounds"),
    ] {
        if given {
            bail!("{name}: the circuit and its bounds come from {flag}: drop {name}");
        }
    }
    Ok(())
}
