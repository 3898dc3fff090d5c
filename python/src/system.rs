//! `qimpc.export_system` and `qimpc.cosim`: the closed loop of a plant
//! and a controller FMU as an SSP archive, and the project's fixed-step
//! master over it ([`fmu::ssp`], as `qimpc-cosim export-system` / `cosim`).

use std::path::PathBuf;

use fmu::desc::Value;
use fmu::ssp::{CosimOptions, Scheme, SspArchive, cosimulate_until, write_closed_loop};
use numpy::PyArray1;
use pyo3::prelude::*;

use crate::value_error;

/// Writes the SSP archive `out` of `plant` and `controller`; returns `out`.
#[pyfunction]
fn export_system(
    py: Python<'_>,
    plant: PathBuf,
    controller: PathBuf,
    out: PathBuf,
) -> PyResult<PathBuf> {
    py.detach(|| write_closed_loop(&plant, &controller, &out))
        .map_err(|e| value_error(&e))?;
    Ok(out)
}

/// Runs the SSP system `ssp`; returns the columns (`time`, then
/// `component.connector`) as (name, float64 array) pairs. A component that
/// fails raises `RuntimeError`; bad input `ValueError`; Ctrl-C
/// `KeyboardInterrupt` (the run ends at its next communication point).
#[pyfunction]
#[pyo3(signature = (ssp, scheme="feedthrough", start_time=None, stop_time=None, step_size=None, max_rows=None))]
fn cosim_columns<'py>(
    py: Python<'py>,
    ssp: PathBuf,
    scheme: &str,
    start_time: Option<f64>,
    stop_time: Option<f64>,
    step_size: Option<f64>,
    max_rows: Option<u64>,
) -> PyResult<Vec<(String, Bound<'py, PyArray1<f64>>)>> {
    let scheme = match scheme {
        "feedthrough" => Scheme::Feedthrough,
        "jacobi" => Scheme::Jacobi,
        other => {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "scheme: {other:?}: expected \"feedthrough\" or \"jacobi\""
            )));
        }
    };
    let options = CosimOptions {
        scheme,
        start_time,
        stop_time,
        step_size,
        max_rows,
    };
    let archive = py
        .detach(|| SspArchive::open(&ssp))
        .map_err(|e| value_error(&e))?;
    // Ctrl-C ends the run at its next communication point.
    let ran = crate::interrupt::interruptible(
        py,
        |stop| cosimulate_until(&archive, &options, &stop),
        |_| Ok(()),
    )?;
    if let Some(e) = ran.raised {
        return Err(e);
    }
    let result = match ran.result {
        Ok(r) => r,
        Err(e @ (fmu::ssp::SspError::Fmu { .. } | fmu::ssp::SspError::Run(_))) => {
            return Err(pyo3::exceptions::PyRuntimeError::new_err(format!(
                "{}: {e}",
                ssp.display()
            )));
        }
        Err(e) => return Err(value_error(&e)),
    };
    let mut columns = vec![(
        "time".to_string(),
        result.rows.iter().map(|(t, _)| *t).collect::<Vec<f64>>(),
    )];
    for (j, name) in result.names.iter().enumerate() {
        let column = result
            .rows
            .iter()
            .map(|(_, row)| match &row[j] {
                Value::Real(x) => Ok(*x),
                Value::Integer(i) => Ok(f64::from(*i)),
                Value::Boolean(b) => Ok(f64::from(u8::from(*b))),
                Value::String(_) => Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "{}: connector {name} is a String, not a number",
                    ssp.display()
                ))),
            })
            .collect::<PyResult<Vec<f64>>>()?;
        columns.push((name.clone(), column));
    }
    Ok(columns
        .into_iter()
        .map(|(n, c)| (n, PyArray1::from_vec(py, c)))
        .collect())
}

/// Adds the functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(export_system, m)?)?;
    m.add_function(wrap_pyfunction!(cosim_columns, m)?)?;
    Ok(())
}
