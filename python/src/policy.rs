//! `qimpc.Policy`: a saved policy (`policy.json`, [`PolicyFile`]): load,
//! save, act on a plant state, draw.

use std::path::PathBuf;

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use qimpc::export::{ControllerExport, export_controller, spec::Kind};
use qimpc::policy_file::PolicyFile;
use qimpc::vqc::VqcPolicy;

use crate::arrays::Vector;
use crate::value_error;

/// A trained VQC policy: the circuit, normalisation, action map, bounds
/// and parameters of one seed of a run, for the plant it was trained on.
#[pyclass(module = "qimpc", name = "Policy")]
pub struct Policy {
    pub(crate) file: PolicyFile,
    /// Where it was loaded from or last saved to.
    pub(crate) path: Option<PathBuf>,
}

impl Policy {
    fn vqc(&self) -> PyResult<VqcPolicy> {
        VqcPolicy::new(self.file.vqc.clone()).map_err(|e| value_error(&e))
    }
}

#[pymethods]
impl Policy {
    /// Reads a `policy.json` (of a run, or saved with `save`).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let file = PolicyFile::load(&path).map_err(|e| value_error(&e))?;
        Ok(Policy {
            file,
            path: Some(path),
        })
    }

    /// Parses the JSON text of a `policy.json`.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        let file = PolicyFile::parse(text, "<json>").map_err(|e| value_error(&e))?;
        Ok(Policy { file, path: None })
    }

    /// Writes it to `path` (atomically) as `policy.json` format.
    fn save(&mut self, path: PathBuf) -> PyResult<()> {
        self.file.save(&path).map_err(|e| value_error(&e))?;
        self.path = Some(path);
        Ok(())
    }

    /// The JSON text of the policy file.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string_pretty(&self.file).map_err(|e| value_error(&e))
    }

    /// The controls u = pi(x; theta) for the plant state `x` (one value per
    /// name in `states`), inside the control bounds.
    fn act<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = Vector::extract(x, "x")?;
        let x = x.as_slice();
        if x.len() != self.file.states.len() {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "x: expected {} values (states {}), got {}",
                self.file.states.len(),
                self.file.states.join(", "),
                x.len()
            )));
        }
        let mut vqc = self.vqc()?;
        let u = vqc
            .try_act(&x, &self.file.parameters)
            .map_err(|e| value_error(&e))?;
        Ok(PyArray1::from_vec(py, u))
    }

    /// The circuit drawn at plant state `x` with the trained parameters.
    #[pyo3(signature = (x, decimals=Some(2)))]
    fn draw(&self, x: &Bound<'_, PyAny>, decimals: Option<usize>) -> PyResult<String> {
        let x = Vector::extract(x, "x")?;
        self.vqc()?
            .draw(&x.as_slice(), &self.file.parameters, decimals)
            .map_err(|e| value_error(&e))
    }

    /// Runs the policy frozen in closed loop with the plant `fmu`, as
    /// `qimpc-cosim evaluate`: `qimpc.run(fmu, init_policy=<its file>,
    /// evaluate=True, **kwargs)`. Needs a file: load it, or `save` it first.
    #[pyo3(signature = (fmu, **kwargs))]
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        fmu: &Bound<'py, PyAny>,
        kwargs: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let Some(path) = &self.path else {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "this policy has no file: save it first (policy.save(path))",
            ));
        };
        let kw = match kwargs {
            Some(k) => k.copy()?,
            None => PyDict::new(py),
        };
        kw.set_item("init_policy", path)?;
        kw.set_item("evaluate", true)?;
        py.import("qimpc")?.getattr("run")?.call((fmu,), Some(&kw))
    }

    /// Writes the controller FMU `path` (an FMI 2.0 Co-Simulation FMU), as
    /// `qimpc-cosim export-controller`: `kind` "policy" (the frozen policy)
    /// or "receding" (QI-MPC inside the FMU: needs `plant`, its prediction
    /// model; `config` the experiment TOML, default the one beside the
    /// plant); `plant` checks the names against
    /// a plant FMU and copies its DefaultExperiment; `library` is the
    /// controller library (default: $QIMPC_CONTROLLER_LIBRARY, else the one
    /// the wheel carries, else libqimpc_controller.so beside this package
    /// or beside `qimpc-cosim` on PATH). Returns the path written.
    #[pyo3(signature = (path, plant=None, kind="policy", library=None, config=None))]
    fn export_controller(
        &self,
        py: Python<'_>,
        path: PathBuf,
        plant: Option<PathBuf>,
        kind: &str,
        library: Option<PathBuf>,
        config: Option<PathBuf>,
    ) -> PyResult<PathBuf> {
        let kind = match kind {
            "policy" => Kind::Policy,
            "receding" => Kind::Receding,
            other => {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "kind: {other:?}: expected \"policy\" or \"receding\""
                )));
            }
        };
        let mut search = Vec::new();
        if let Ok(file) = py
            .import("qimpc")?
            .getattr("__file__")?
            .extract::<PathBuf>()
        {
            search.extend(file.parent().map(PathBuf::from));
        }
        if let Some(paths) = std::env::var_os("PATH") {
            search
                .extend(std::env::split_paths(&paths).filter(|d| d.join("qimpc-cosim").is_file()));
        }
        // Kept until the export is written: the bundled library's copy.
        let (library, _bundled) = crate::library::resolve(library, &search)?;
        let origin = self
            .path
            .as_ref()
            .map_or("<policy>".to_string(), |p| p.display().to_string());
        let export = ControllerExport {
            policy: &self.file,
            origin: &origin,
            kind,
            plant: plant.as_deref(),
            config: config.as_deref(),
            library: Some(&library),
            search: &search,
        };
        py.detach(|| export_controller(&export, &path))
            .map_err(|e| value_error(&e))?;
        Ok(path)
    }

    /// The plant states it reads, in the order `act` takes them.
    #[getter]
    fn states(&self) -> Vec<String> {
        self.file.states.clone()
    }
    /// The controls it sets, in the order `act` returns them.
    #[getter]
    fn controls(&self) -> Vec<String> {
        self.file.controls.clone()
    }
    /// The trained parameters theta.
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.file.parameters)
    }
    /// The plant's model name and GUID.
    #[getter]
    fn plant(&self) -> (String, String) {
        (
            self.file.plant.model_name.clone(),
            self.file.plant.guid.clone(),
        )
    }
    /// The mode and seed that trained it.
    #[getter]
    fn trained(&self) -> (String, u64) {
        (self.file.trained.mode.clone(), self.file.trained.seed)
    }
    /// The file it was loaded from or last saved to, if any.
    #[getter]
    fn path(&self) -> Option<PathBuf> {
        self.path.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "Policy(plant={:?}, states={:?}, controls={:?}, qubits={}, layers={}, trained={}/seed {})",
            self.file.plant.model_name,
            self.file.states,
            self.file.controls,
            self.file.vqc.n_qubits,
            self.file.vqc.layers,
            self.file.trained.mode,
            self.file.trained.seed
        )
    }
}
