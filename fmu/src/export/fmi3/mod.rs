//! The export layer, FMI 3.0 Co-Simulation: the same [`Plant`] tables and
//! the same instance (state machine, checks, integration, FMU states) as
//! FMI 2.0, behind the `fmi3*` entry points.
//!
//! [`export_fmu!`](crate::export_fmu) emits them beside the `fmi2*` ones, so
//! one plant library serves both standards (the symbol names differ), and
//! `qimpc_model_description3` returns the FMI 3.0 `modelDescription.xml`
//! ([`model_description3`]). Value references are those of FMI 2.0; FMI
//! 3.0's mandatory independent variable `time` is added after them. All
//! variables are scalars, so every call moves one value per reference.
//! `fmi3DoStep` never returns early and never asks for event handling.
//! The same FMU is also a Model Exchange FMU (its `me` module: the plant's states
//! are the continuous states, `der(<state>)` their derivatives, added after
//! `time`). Event mode in Co-Simulation (`eventModeUsed`), intermediate
//! update, Scheduled Execution, clocks and the other types are refused
//! with `fmi3Error` and a log line.

mod entry_points;
mod lifecycle;
mod me;
mod state;
mod values;
mod xml;

use std::any::TypeId;
use std::collections::BTreeMap;
use std::ffi::{CString, c_char};
use std::sync::Mutex;

use crate::abi::{fmi2CallbackFunctions, fmi2Component, fmi2FMUstate, fmi2Status};
use crate::abi3::*;

use super::ffi::{c_str, guard, register, slice, slice_mut, with};
use super::instance::{ANY, Instance, Mode, READABLE, WRITABLE};
use super::model::{Fmi2Instance, PlantFmu};
use super::{Description, Plant, description};

pub use lifecycle::*;
pub use me::*;
pub use state::*;
pub use values::*;
pub use xml::model_description3;

/// An FMI 3.0 logger and its environment.
#[derive(Debug, Clone, Copy)]
pub struct Log3 {
    callback: fmi3LogMessageCallback,
    env: fmi3InstanceEnvironment,
}

impl Log3 {
    /// Passes one message (status 0..4 as in both standards).
    pub(crate) fn log(&self, status: i32, category: &str, message: &str) {
        let Some(f) = self.callback else {
            return;
        };
        let status = fmi3Status::from_raw(status).unwrap_or(fmi3Status::fmi3Error);
        let category = CString::new(category).unwrap_or_default();
        let message = CString::new(message.replace('\0', " ")).unwrap_or_default();
        // SAFETY: the host's callback with its own environment; the strings
        // are NUL-terminated and outlive the call.
        unsafe { f(self.env, status, category.as_ptr(), message.as_ptr()) };
    }
}

fn status3(s: fmi2Status) -> fmi3Status {
    fmi3Status::from_raw(s as i32).unwrap_or(fmi3Status::fmi3Error)
}

const OK: fmi2Status = fmi2Status::fmi2OK;

/// The FMI 3.0 description text and its instantiation token, per plant.
pub(crate) struct Description3 {
    pub xml: String,
    pub xml_c: CString,
    pub token: String,
}

/// The FMI 3.0 description of plant `P`, built once.
pub(crate) fn description3<P: Plant>() -> &'static Description3 {
    static CACHE: Mutex<BTreeMap<TypeId, &'static Description3>> = Mutex::new(BTreeMap::new());
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    cache.entry(TypeId::of::<P>()).or_insert_with(|| {
        let (xml, token) = xml::write3::<P>(description::<P>());
        Box::leak(Box::new(Description3 {
            xml_c: CString::new(xml.clone()).unwrap_or_default(),
            xml,
            token,
        }))
    })
}

/// The value reference of `time` (after the table's).
fn time_vr<P: Plant>() -> u32 {
    description::<P>().variables.len() as u32
}

/// Pointer to the FMI 3.0 `modelDescription.xml`, NUL-terminated.
pub fn model_description3_ptr<P: Plant>() -> *const c_char {
    guard(std::ptr::null(), || description3::<P>().xml_c.as_ptr())
}

/// `fmi3GetVersion`.
pub fn fmi3_get_version() -> *const c_char {
    FMI3_VERSION.as_ptr()
}

/// Runs an FMI 2.0-shaped body of the shared instance and maps the status.
///
/// # Safety
/// `c` is any pointer; it is dereferenced only if registered.
unsafe fn with3<P: Plant>(
    c: fmi3Instance,
    function: &str,
    allowed: &[Mode],
    body: impl FnOnce(&mut Instance) -> Result<fmi2Status, String>,
) -> fmi3Status {
    // SAFETY: forwarded; `with` checks the registry before dereferencing.
    status3(unsafe { with::<PlantFmu<P>>(c as fmi2Component, function, allowed, body) })
}
