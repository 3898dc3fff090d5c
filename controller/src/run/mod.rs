//! What the main job needs around the loops: size limits checked before a
//! run ([`limits`]) and a way to stop a run cleanly on a signal
//! ([`interrupt`]).

pub mod interrupt;
pub mod limits;
