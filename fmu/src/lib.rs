//! FMI 2.0 Co-Simulation, both ways.
//!
//! - [`abi`]: the C types and function signatures of `fmi2Functions.h`,
//!   written once and shared by the export layer and the host.
//! - [`abi3`]: the same for FMI 3.0 (`fmi3FunctionTypes.h`).
//! - [`vocab`]: `causality`, `variability`, `initial`, shared likewise.
//! - [`desc`] (feature `host`): `modelDescription.xml`, parsed with
//!   `fmi-schema` and a lenient fallback.
//! - [`host`] (feature `host`): open a `.fmu`, load its library, drive
//!   instances through a safe API.
//! - [`ssp`] (feature `host`): SSP 1.0 systems of CS FMUs, written, read
//!   and run by a fixed-step master.
//! - [`limits`]: the size and depth caps on everything read from outside,
//!   and a file read under a cap.
//! - [`output`]: output files put in place whole (temporary file, rename).
//!
//! The export layer (feature `export`) turns a Rust plant into the 34
//! `fmi2*` entry points of a Co-Simulation FMU plus its
//! `modelDescription.xml`; the host (feature `host`) loads any FMI 2.0 CS
//! FMU at run time; the packager writes `.fmu` archives.
#![deny(missing_docs)]

pub mod abi;
pub mod abi3;
#[cfg(feature = "host")]
pub mod desc;
#[cfg(feature = "export")]
pub mod export;
#[cfg(feature = "host")]
pub mod host;
pub mod limits;
pub mod output;
#[cfg(feature = "pack")]
pub mod pack;
#[cfg(feature = "host")]
pub mod ssp;
pub mod vocab;
