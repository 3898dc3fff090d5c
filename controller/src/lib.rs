//! qimpc: quantum-inspired model predictive control over FMI co-simulation.
//!
//! A variational quantum circuit, simulated exactly on a state vector, is the
//! control policy; a receding-horizon loop trains it against a plant that is
//! an FMI 2.0 Co-Simulation FMU loaded at run time.
//!
//! - [`model`]: the discrete-time prediction model every loop drives (one
//!   communication step of a plant, with save/restore).
//! - [`fmu_model`]: [`model::Model`] for any FMI 2.0 CS FMU (through `fmu::host`).
//! - [`cost`]: the quadratic stage cost of `docs/plants.md` and its gradient.
//! - [`policy`]: the differentiable policy interface the loops train.
//! - [`classical`]: the classical NMPC baseline (Gauss-Newton SQP, Clarabel).
//! - [`sensitivity`]: df/dx and df/du of a model step by finite differences.
//! - [`optim`]: SGD with momentum, Adam, RMSprop (as PennyLane), schedules, clipping.
//! - [`mpc`]: the `online` and `receding` loops.
//! - [`problem`]: references, disturbances, state constraints and
//!   offset-free estimation (the problem beyond a constant target).
//! - [`experiment`]: the settings of a run (`models/<id>.toml`), validated.
//! - [`export`]: the trained controller as an FMI 2.0 CS FMU (the
//!   `export-controller` command, Python's `Policy.export_controller`).
//! - [`report`]: trajectory CSV, summary JSON, SVG plots, written atomically.
//! - [`run`]: the main job as one API (settings resolved over the config,
//!   prepare, execute) that the CLI and the Python package call; size
//!   limits, stopping a run on a signal.
//! - [`sim`], [`circuit`], [`shots`]: the `qimpc-sim` crate re-exported (the
//!   state-vector simulator, the variational circuits with their gradients
//!   and drawing, shot counts from Hoeffding's bound).
//! - [`vqc`]: the VQC policy (normalisation, action maps, chain rule).
#![deny(missing_docs)]

pub mod classical;
pub mod cost;
pub mod experiment;
pub mod export;
pub mod fmu_model;
pub mod model;
pub mod mpc;
pub mod optim;
pub mod policy;
pub mod policy_file;
pub mod problem;
pub mod report;
pub mod run;
pub mod sensitivity;
pub mod vqc;

pub use qimpc_sim as sim;
pub use qimpc_sim::{circuit, shots};
