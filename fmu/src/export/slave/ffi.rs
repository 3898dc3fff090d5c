//! A [`Slave`] behind the generic `fmi2*` bodies of the export layer
//! ([`Fmi2Model`], written once for plants and slaves): instantiation from
//! the resources folder, the description the packager asks for, and the
//! entry points under the names this module has always given them.

use std::ffi::{CString, c_char, c_int};
use std::path::PathBuf;

use crate::abi::*;

use super::super::ffi::{c_str, guard};
use super::super::model::Fmi2Model;
use super::instance::SlaveInstance;
use super::{Slave, slave_description};

pub use super::super::ffi::{
    fmi2_de_serialize_fmu_state as de_serialize_fmu_state, fmi2_do_step as do_step,
    fmi2_enter_initialization_mode as enter_initialization_mode,
    fmi2_exit_initialization_mode as exit_initialization_mode,
    fmi2_free_fmu_state as free_fmu_state, fmi2_free_instance as free_instance,
    fmi2_get_boolean_status as get_boolean_status, fmi2_get_fmu_state as get_fmu_state,
    fmi2_get_integer_status as get_integer_status, fmi2_get_real as get_real,
    fmi2_get_real_status as get_real_status, fmi2_get_status as get_status,
    fmi2_get_string_status as get_string_status, fmi2_instantiate as instantiate,
    fmi2_reset as reset, fmi2_serialize_fmu_state as serialize_fmu_state,
    fmi2_serialized_fmu_state_size as serialized_fmu_state_size,
    fmi2_set_debug_logging as set_debug_logging, fmi2_set_fmu_state as set_fmu_state,
    fmi2_set_real as set_real, fmi2_setup_experiment as setup_experiment,
    fmi2_terminate as terminate, no_values, unsupported,
};

/// The folder of an FMI `fmuResourceLocation` URI (`file:///p`,
/// `file://localhost/p`, `file:/p`, percent-encoded).
pub fn resource_folder(uri: &str) -> Result<PathBuf, String> {
    let rest = uri
        .strip_prefix("file://localhost/")
        .map(|r| format!("/{r}"))
        .or_else(|| uri.strip_prefix("file:///").map(|r| format!("/{r}")))
        .or_else(|| {
            uri.strip_prefix("file:/")
                .filter(|r| !r.starts_with('/'))
                .map(|r| format!("/{r}"))
        })
        .ok_or_else(|| {
            format!("fmuResourceLocation `{uri}` is not a file: URI of a local folder")
        })?;
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("fmuResourceLocation `{uri}` has a bad %-escape"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    if out.contains(&0) {
        return Err(format!("fmuResourceLocation `{uri}` contains NUL"));
    }
    use std::os::unix::ffi::OsStringExt;
    Ok(PathBuf::from(std::ffi::OsString::from_vec(out)))
}

/// `qimpc_slave_description`: the description of the model in the folder
/// `resources` as a string the caller frees with [`slave_free`], or null.
///
/// # Safety
/// `resources` is null or NUL-terminated.
pub unsafe fn slave_description_ptr<S: Slave>(resources: *const c_char) -> *mut c_char {
    guard(std::ptr::null_mut(), || {
        // SAFETY: null or NUL-terminated.
        let Some(dir) = (unsafe { c_str(resources) }) else {
            return std::ptr::null_mut();
        };
        let text = match slave_description::<S>(std::path::Path::new(dir)) {
            Ok((xml, _)) => xml,
            Err(e) => format!("error: {e}"),
        };
        CString::new(text.replace('\0', " "))
            .unwrap_or_default()
            .into_raw()
    })
}

/// `qimpc_slave_free`: frees a string of [`slave_description_ptr`].
///
/// # Safety
/// `s` is null or a string that `slave_description_ptr` returned, not yet freed.
pub unsafe fn slave_free(s: *mut c_char) {
    guard((), || {
        if !s.is_null() {
            // SAFETY: from CString::into_raw in `slave_description_ptr`.
            drop(unsafe { CString::from_raw(s) });
        }
    })
}

impl<S: Slave> Fmi2Model for S {
    type Instance = SlaveInstance<S>;

    /// Checks the FMU type (Co-Simulation only), reads the model from the
    /// resources and checks the GUID against the model read.
    fn instantiate(
        name: CString,
        fmu_type: c_int,
        guid: Option<&str>,
        resource_location: Option<&str>,
        callbacks: fmi2CallbackFunctions,
    ) -> Result<SlaveInstance<S>, String> {
        if fmu_type != fmi2Type::fmi2CoSimulation as c_int {
            return Err(format!(
                "{} is a Co-Simulation FMU only (fmuType = {fmu_type})",
                S::ID
            ));
        }
        let Some(given) = guid else {
            return Err("fmuGUID is null".into());
        };
        let Some(location) = resource_location else {
            return Err(format!(
                "fmuResourceLocation is null: {} reads its model from the FMU's resources folder",
                S::ID
            ));
        };
        let dir = resource_folder(location)?;
        let slave = S::load(&dir)?;
        let problems = slave.table().problems();
        if !problems.is_empty() {
            return Err(problems.join("; "));
        }
        let (_, ours) = super::slave_model_description(S::ID, slave.table());
        if given != ours {
            return Err(format!(
                "GUID {given} does not match the model in {} ({ours}): resources edited after packaging?",
                dir.display()
            ));
        }
        Ok(SlaveInstance::new(slave, ours, name, callbacks))
    }

    /// Outputs are computed first if stale.
    fn get_real(
        inst: &mut SlaveInstance<S>,
        vrs: &[u32],
        out: &mut [f64],
    ) -> Result<fmi2Status, String> {
        inst.get_real(vrs, out)
    }

    fn do_step(inst: &mut SlaveInstance<S>, t: f64, h: f64) -> Result<fmi2Status, String> {
        inst.do_step(t, h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resource_uris_become_folders() {
        for (uri, path) in [
            ("file:///tmp/a%20b/resources", "/tmp/a b/resources"),
            ("file://localhost/tmp/r", "/tmp/r"),
            ("file:/tmp/r", "/tmp/r"),
        ] {
            assert_eq!(resource_folder(uri).unwrap(), PathBuf::from(path), "{uri}");
        }
        for bad in ["/tmp/r", "http://x/r", "file:///a%2", "file:///a%00b"] {
            assert!(resource_folder(bad).is_err(), "{bad}");
        }
    }
}
