//! `qimpc._qimpc`: the Rust half of the `qimpc` Python package (PyO3).
//!
//! It wraps the `qimpc` library and has no logic of its own: the main job
//! is [`qimpc::run`] (the CLI's), the circuits are [`qimpc::circuit`], the
//! saved policies [`qimpc::policy_file`], the closed loop as an SSP system
//! [`fmu::ssp`]. The Python half (`python/qimpc/`)
//! shapes the results into numpy structured arrays and runs sweeps.
//!
//! Errors become Python exceptions with the Rust error's text: bad input is
//! `ValueError`. Long calls release the GIL; a run polls for Ctrl-C.

mod arrays;
mod circuit;
mod controller;
mod interrupt;
mod job;
mod library;
mod logger;
mod policy;
mod simulate;
mod system;

use pyo3::prelude::*;

/// The extension module.
#[pymodule]
fn _qimpc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    logger::install();
    m.add("__version__", qimpc::report::VERSION)?;
    m.add("BUNDLED_CONTROLLER", library::bundled())?;
    job::register(m)?;
    m.add_class::<circuit::Circuit>()?;
    m.add_class::<policy::Policy>()?;
    system::register(m)?;
    controller::register(m)?;
    simulate::register(m)?;
    Ok(())
}

/// `ValueError` with the text of `err` and of its causes (`a: b: c`), as
/// the CLI prints them.
pub(crate) fn value_error(err: &dyn std::error::Error) -> PyErr {
    pyo3::exceptions::PyValueError::new_err(error_text(err))
}

/// The text of `err` and of its causes (`a: b: c`), each once.
pub(crate) fn error_text(err: &dyn std::error::Error) -> String {
    let mut text = err.to_string();
    let mut source = err.source();
    while let Some(cause) = source {
        let t = cause.to_string();
        if !text.contains(&t) {
            text.push_str(": ");
            text.push_str(&t);
        }
        source = cause.source();
    }
    text
}
