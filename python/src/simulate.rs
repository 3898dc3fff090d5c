//! `qimpc.simulate` and `qimpc.info`: one FMU simulated with an input
//! table ([`fmu::host::simulate`], as `qimpc-cosim simulate` and fmpy's
//! `simulate_fmu`), and what it declares ([`ModelDescription`], as
//! `qimpc-cosim info` and fmpy's `read_model_description`).

use std::path::PathBuf;

use fmu::desc::{ModelDescription, Value};
use fmu::host::{Error, Fmu, InputTable, Interface, SimulateOptions, Solver};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::error_text;

/// One result column: its name and values (float64, int32 or bool).
type Column<'py> = (String, Bound<'py, PyAny>);

/// An input table: the column names, the times, the columns.
type Table = (Vec<String>, Vec<f64>, Vec<Vec<f64>>);

/// Simulates `fmu`; returns its columns (`time` first).
#[allow(clippy::too_many_arguments)]
#[pyfunction]
#[pyo3(signature = (fmu, start_time=None, stop_time=None, output_interval=None,
    relative_tolerance=None, start_values=Vec::new(), input=None, output=None,
    max_rows=None, interface=None, solver="bdf", debug_logging=false, early_return=false))]
fn simulate_columns<'py>(
    py: Python<'py>,
    fmu: PathBuf,
    start_time: Option<f64>,
    stop_time: Option<f64>,
    output_interval: Option<f64>,
    relative_tolerance: Option<f64>,
    start_values: Vec<(String, String)>,
    input: Option<Table>,
    output: Option<Vec<String>>,
    max_rows: Option<u64>,
    interface: Option<&str>,
    solver: &str,
    debug_logging: bool,
    early_return: bool,
) -> PyResult<Vec<Column<'py>>> {
    let bad =
        |what: &str, msg: String| pyo3::exceptions::PyValueError::new_err(format!("{what}: {msg}"));
    let interface = match interface {
        None => None,
        Some(name) => Some(
            Interface::parse(name)
                .ok_or_else(|| bad("interface", format!("{name:?}: expected \"cs\" or \"me\"")))?,
        ),
    };
    let solver = Solver::parse(solver).ok_or_else(|| {
        bad(
            "solver",
            format!("{solver:?}: expected one of {}", Solver::NAMES.join(", ")),
        )
    })?;
    let input = input.map(|(names, time, columns)| InputTable {
        names,
        time,
        columns,
    });
    let options = SimulateOptions {
        start_time,
        stop_time,
        output_interval,
        relative_tolerance,
        start_values,
        input,
        output_variables: output,
        logging_on: debug_logging,
        max_rows,
        interface,
        solver,
        early_return,
    };
    let result = py.detach(|| {
        let fmu = Fmu::open(&fmu)?;
        fmu::host::simulate(&fmu, &options)
    });
    let result = match result {
        Ok(r) => r,
        Err(
            e @ (Error::Call { .. }
            | Error::Instantiate { .. }
            | Error::Events { .. }
            | Error::Solver { .. }),
        ) => {
            return Err(pyo3::exceptions::PyRuntimeError::new_err(format!(
                "simulating {}: {e}",
                fmu.display()
            )));
        }
        Err(Error::UnknownVariable(name)) => {
            let keyword = if options.start_values.iter().any(|(n, _)| *n == name) {
                "start_values"
            } else if options
                .output_variables
                .iter()
                .flatten()
                .any(|n| *n == name)
            {
                "output"
            } else {
                "input"
            };
            return Err(bad(
                keyword,
                format!(
                    "{} has no variable {name:?} (qimpc.info lists them)",
                    fmu.display()
                ),
            ));
        }
        Err(e) => {
            return Err(bad(&fmu.display().to_string(), error_text(&e)));
        }
    };
    for w in &result.warnings {
        log::warn!("{w}");
    }
    let mut columns = vec![(
        "time".to_string(),
        PyArray1::from_vec(py, result.rows.iter().map(|(t, _)| *t).collect()).into_any(),
    )];
    for (j, name) in result.names.iter().enumerate() {
        let cells = result.rows.iter().map(|(_, row)| &row[j]);
        let column = match result.rows.first().map(|(_, row)| &row[j]) {
            Some(Value::Integer(_)) => PyArray1::from_iter(
                py,
                cells.map(|v| if let Value::Integer(i) = v { *i } else { 0 }),
            )
            .into_any(),
            Some(Value::Boolean(_)) => {
                PyArray1::from_iter(py, cells.map(|v| matches!(v, Value::Boolean(true)))).into_any()
            }
            Some(Value::String(_)) => PyList::new(py, cells.map(|v| v.to_string()))?.into_any(),
            _ => PyArray1::from_iter(
                py,
                cells.map(|v| if let Value::Real(x) = v { *x } else { f64::NAN }),
            )
            .into_any(),
        };
        columns.push((name.clone(), column));
    }
    Ok(columns)
}

/// What `fmu` declares, as a dict with fmpy's attribute names.
#[pyfunction]
fn info<'py>(py: Python<'py>, fmu: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let md = py.detach(|| ModelDescription::read(&fmu)).map_err(|e| {
        pyo3::exceptions::PyValueError::new_err(format!(
            "cannot read the model description of {}: {}",
            fmu.display(),
            error_text(&e)
        ))
    })?;
    let platforms = fmu::host::platforms(&fmu).map_err(|e| {
        pyo3::exceptions::PyValueError::new_err(format!(
            "cannot list {}: {}",
            fmu.display(),
            error_text(&e)
        ))
    })?;
    let d = PyDict::new(py);
    d.set_item("fmiVersion", &md.fmi_version)?;
    d.set_item("modelName", &md.model_name)?;
    d.set_item("guid", &md.guid)?;
    d.set_item("description", &md.description)?;
    d.set_item("author", &md.author)?;
    d.set_item("version", &md.version)?;
    d.set_item("generationTool", &md.generation_tool)?;
    d.set_item("generationDateAndTime", &md.generation_date_and_time)?;
    d.set_item("numberOfEventIndicators", md.number_of_event_indicators)?;
    d.set_item("numberOfContinuousStates", md.number_of_continuous_states)?;
    d.set_item("platforms", platforms)?;
    d.set_item("logCategories", &md.log_categories)?;
    if md.has_co_simulation {
        let cs = &md.co_simulation;
        let c = PyDict::new(py);
        c.set_item("modelIdentifier", &cs.model_identifier)?;
        c.set_item("needsExecutionTool", cs.needs_execution_tool)?;
        c.set_item(
            "canHandleVariableCommunicationStepSize",
            cs.can_handle_variable_communication_step_size,
        )?;
        c.set_item("canInterpolateInputs", cs.can_interpolate_inputs)?;
        c.set_item("maxOutputDerivativeOrder", cs.max_output_derivative_order)?;
        c.set_item("canRunAsynchronuously", cs.can_run_asynchronuously)?;
        c.set_item(
            "canBeInstantiatedOnlyOncePerProcess",
            cs.can_be_instantiated_only_once_per_process,
        )?;
        c.set_item("canGetAndSetFMUstate", cs.can_get_and_set_fmu_state)?;
        c.set_item("canSerializeFMUstate", cs.can_serialize_fmu_state)?;
        c.set_item(
            "providesDirectionalDerivative",
            cs.provides_directional_derivative,
        )?;
        if md.is_fmi3() {
            c.set_item(
                "mightReturnEarlyFromDoStep",
                cs.might_return_early_from_do_step,
            )?;
            c.set_item("hasEventMode", cs.has_event_mode)?;
        }
        d.set_item("coSimulation", c)?;
    } else {
        d.set_item("coSimulation", py.None())?;
    }
    match &md.model_exchange {
        Some(me) => {
            let m = PyDict::new(py);
            m.set_item("modelIdentifier", &me.model_identifier)?;
            m.set_item("needsExecutionTool", me.needs_execution_tool)?;
            m.set_item(
                "completedIntegratorStepNotNeeded",
                !me.needs_completed_integrator_step,
            )?;
            m.set_item(
                "canBeInstantiatedOnlyOncePerProcess",
                me.can_be_instantiated_only_once_per_process,
            )?;
            m.set_item("canGetAndSetFMUstate", me.can_get_and_set_fmu_state)?;
            m.set_item("canSerializeFMUstate", me.can_serialize_fmu_state)?;
            m.set_item(
                "providesDirectionalDerivative",
                me.provides_directional_derivative,
            )?;
            d.set_item("modelExchange", m)?;
        }
        None => d.set_item("modelExchange", py.None())?,
    }
    match &md.default_experiment {
        Some(e) => {
            let x = PyDict::new(py);
            x.set_item("startTime", e.start_time)?;
            x.set_item("stopTime", e.stop_time)?;
            x.set_item("tolerance", e.tolerance)?;
            x.set_item("stepSize", e.step_size)?;
            d.set_item("defaultExperiment", x)?;
        }
        None => d.set_item("defaultExperiment", py.None())?,
    }
    let vars = PyList::empty(py);
    for v in &md.variables {
        let x = PyDict::new(py);
        x.set_item("name", &v.name)?;
        x.set_item("valueReference", v.value_reference)?;
        x.set_item("description", &v.description)?;
        x.set_item("causality", v.causality.name())?;
        x.set_item("variability", v.variability.name())?;
        x.set_item("initial", v.initial.map(|i| i.name()))?;
        x.set_item("type", v.ty.name())?;
        let start = match &v.start {
            None => py.None().into_bound(py),
            Some(Value::Real(r)) => r.into_pyobject(py)?.into_any(),
            Some(Value::Integer(i)) => i.into_pyobject(py)?.into_any(),
            Some(Value::Boolean(b)) => b.into_pyobject(py)?.to_owned().into_any(),
            Some(Value::String(s)) => s.into_pyobject(py)?.into_any(),
        };
        x.set_item("start", start)?;
        x.set_item("declaredType", &v.declared_type)?;
        x.set_item("unit", &v.unit)?;
        x.set_item("min", v.min)?;
        x.set_item("max", v.max)?;
        x.set_item("nominal", v.nominal)?;
        x.set_item("derivative", v.derivative)?;
        x.set_item("dimensions", &v.dimensions)?;
        vars.append(x)?;
    }
    d.set_item("modelVariables", vars)?;
    Ok(d)
}

/// Adds the functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate_columns, m)?)?;
    m.add_function(wrap_pyfunction!(info, m)?)?;
    Ok(())
}
