//! qimpc: quantum-inspired model predictive control over FMI co-simulation.
//!
//! A variational quantum circuit, simulated exactly on a state vector, is the
//! control policy; a receding-horizon loop trains it against a plant that is
//! an FMI 2.0 Co-Simulation FMU loaded at run time.
//!
//! - [`model`]: the discrete-time prediction model every loop drives (one
//!   communication step of a plant, with save/restore).
//! - [`fmu_model`]: [`model::Model`] for any FMI 2.0 CS FMU (through `fmu::host`).
//! - [`cost`]: the quadratic stage cost of `spec/plants.md` and its gradient.
//! - [`policy`]: the differentiable policy interface the loops train.
//! - [`classical`]: the classical NMPC baseline (Gauss-Newton SQP, Clarabel).
//! - [`sensitivity`]: df/dx and df/du of a model step by finite differences.
#![deny(missing_docs)]

pub mod classical;
pub mod cost;
pub mod fmu_model;
pub mod model;
pub mod policy;
pub mod sensitivity;
