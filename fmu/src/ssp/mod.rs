//! SSP 1.0 systems of FMUs (FMI 2.0 or 3.0, Co-Simulation or Model
//! Exchange: whatever the host's [`CoSimulation`](crate::host::CoSimulation)
//! drives): the archive
//! (`SystemStructure.ssd` plus the FMUs under `resources/`), written
//! ([`write_ssp`]) and read ([`SspArchive::open`]), and a fixed-step master
//! that runs it ([`cosimulate`]).
//!
//! The SSD holds one system of components, each an FMU with its Real
//! inputs and outputs as connectors, and connections from outputs to
//! inputs; `DefaultExperiment` gives start and stop time. fmpy's
//! `fmpy.ssp.simulation.simulate_ssp` reads and runs what [`write_ssd`]
//! writes; so does OMSimulator, whose command line reads the system's kind
//! from its vendor annotation (`org.openmodelica`), which [`write_ssd`]
//! writes and [`parse_ssd`] reads (its step) or ignores.

mod archive;
mod closed_loop;
mod master;
mod ssd;

pub use archive::{SspArchive, write_ssp};
pub use closed_loop::{closed_loop, missing, write_closed_loop};
pub use master::{CosimOptions, INTERRUPTED, Scheme, cosimulate, cosimulate_until, feedthrough};
pub use ssd::{parse_ssd, write_ssd};

use std::path::PathBuf;

/// The SSD's file name in the archive.
pub const SSD_FILE: &str = "SystemStructure.ssd";

/// A connector's direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConnectorKind {
    /// An input of its component.
    Input,
    /// An output of its component.
    Output,
}

impl ConnectorKind {
    /// The SSD's `kind` attribute.
    pub fn name(self) -> &'static str {
        match self {
            Self::Input => "input",
            Self::Output => "output",
        }
    }
}

/// A Real connector of a component (named as the FMU's variable).
#[derive(Debug, Clone, PartialEq)]
pub struct Connector {
    /// The variable name.
    pub name: String,
    /// Input or output.
    pub kind: ConnectorKind,
}

/// A component: an FMU of the archive.
#[derive(Debug, Clone, PartialEq)]
pub struct Component {
    /// The instance name (unique in the system).
    pub name: String,
    /// The FMU's path in the archive (`resources/<file>.fmu`).
    pub source: String,
    /// Its connectors.
    pub connectors: Vec<Connector>,
}

/// A connection from an output connector to an input connector.
#[derive(Debug, Clone, PartialEq)]
pub struct Connection {
    /// The component of the output.
    pub start_element: String,
    /// The output.
    pub start_connector: String,
    /// The component of the input.
    pub end_element: String,
    /// The input.
    pub end_connector: String,
}

/// The system of an SSD.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemStructure {
    /// The system's (and the SSD's) name.
    pub name: String,
    /// The components.
    pub components: Vec<Component>,
    /// The connections.
    pub connections: Vec<Connection>,
    /// `DefaultExperiment` startTime.
    pub start_time: Option<f64>,
    /// `DefaultExperiment` stopTime.
    pub stop_time: Option<f64>,
    /// The master's communication step: written (and read) as the
    /// `stepSize` of OMSimulator's `oms:FixedStepMaster` annotation, the
    /// system's kind in that tool; the default step of [`cosimulate`].
    pub step_size: Option<f64>,
}

/// What can go wrong with an SSP system; every message names the file,
/// the component or the connector at fault.
#[derive(Debug, thiserror::Error)]
pub enum SspError {
    /// A file system operation failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The archive cannot be read or written.
    #[error("{path}: {message}")]
    Archive {
        /// The archive.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The SSD is not one this master runs.
    #[error("{origin}: {message}")]
    Ssd {
        /// The SSD (archive and entry).
        origin: String,
        /// What is wrong.
        message: String,
    },
    /// An FMU of the system failed.
    #[error("component `{component}`: {source}")]
    Fmu {
        /// The component.
        component: String,
        /// The host's error.
        source: crate::host::Error,
    },
    /// The system cannot be run as connected (an algebraic loop, a missing
    /// FMU).
    #[error("{0}")]
    System(String),
    /// The run's options do not fit (step size, times, row limit).
    #[error("{0}")]
    Options(String),
    /// A component failed during the run (a step not completed).
    #[error("{0}")]
    Run(String),
}
