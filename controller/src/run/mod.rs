//! The main job, as one API that the CLI and the Python package both call:
//! [`Settings`] (one per flag or keyword) resolved over the experiment's
//! config ([`settings::resolve`]), everything loaded and checked before
//! anything is written ([`prepare`]), then every seed run and the results
//! published and returned ([`execute`]).
//!
//! Around the loops: a plant FMU described and checked for an experiment
//! ([`plant`]), size limits checked before a run ([`limits`]), a saved
//! policy as the starting point ([`init_policy`]) and a way to stop a run
//! cleanly on a signal ([`interrupt`]).

mod error;
mod execute;
pub mod init_policy;
pub mod interrupt;
pub mod limits;
pub mod plant;
mod prepare;
pub mod settings;

pub use error::RunError;
pub use execute::{Executed, Observer, Started, execute};
pub use prepare::{Prepared, open, prepare, resolved_config};
pub use settings::{Loaded, MapArg, OptimizerArg, Settings, resolve};
