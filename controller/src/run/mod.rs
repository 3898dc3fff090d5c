//! What the main job needs around the loops: a plant FMU described and
//! checked for an experiment ([`plant`]), size limits checked before a run
//! ([`limits`]) and a way to stop a run cleanly on a signal ([`interrupt`]).
//! The CLI applies its flags to an [`crate::experiment::Experiment`] and
//! calls these; another front end (the Python package) can do the same.

pub mod interrupt;
pub mod limits;
pub mod plant;
