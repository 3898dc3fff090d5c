//! `qimpc.Circuit`: the variational circuit of docs/algorithm.md section 1
//! on numpy arrays: readouts, Jacobians, vector-Jacobian products and the
//! drawing, exact or from shots.

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use qimpc::circuit::{self, CircuitSpec, Encoding, Entangler, GradientMethod, Workspace};
use qimpc::sim::sample::ShotRng;
use rand::SeedableRng;

use crate::arrays::Vector;
use crate::value_error;

/// A kebab-case name (`rxyz`, `parameter-shift`) as the serde enum `T`.
fn parse_name<T: serde::de::DeserializeOwned>(what: &str, name: &str, names: &str) -> PyResult<T> {
    serde_json::from_value(serde_json::Value::String(name.to_string())).map_err(|_| {
        pyo3::exceptions::PyValueError::new_err(format!("{what}: `{name}` is not one of {names}"))
    })
}

/// A variational circuit: `qubits` qubits, `layers` layers of RX RY RZ
/// rotations, the input encoding and the entangler, read out as <Z_w> on
/// the `readout` qubits. `shots=0` gives exact expectation values; with
/// shots the readouts (and parameter-shift gradients) are sampled from a
/// generator seeded by `seed`.
#[pyclass(module = "qimpc", name = "Circuit")]
pub struct Circuit {
    spec: CircuitSpec,
    /// The circuit for the current number of inputs, and its buffers.
    built: Option<(circuit::Circuit, Workspace)>,
    method: GradientMethod,
    shots: u64,
    rng: ShotRng,
}

impl Circuit {
    /// The circuit for `n_inputs` encoded inputs (rebuilt when it
    /// changes), its buffers and the shot generator.
    fn parts(
        &mut self,
        n_inputs: usize,
    ) -> PyResult<(&circuit::Circuit, &mut Workspace, &mut ShotRng)> {
        if self.built.as_ref().map(|(c, _)| c.n_inputs()) != Some(n_inputs) {
            self.spec.n_inputs = n_inputs;
            let c = circuit::Circuit::new(&self.spec).map_err(|e| value_error(&e))?;
            let ws = c.workspace().map_err(|e| value_error(&e))?;
            self.built = Some((c, ws));
        }
        let (c, ws) = self.built.as_mut().expect("built above");
        Ok((&*c, ws, &mut self.rng))
    }

    fn default_params(&self) -> Vec<f64> {
        let n = 3 * self.spec.n_qubits * self.spec.layers;
        (0..n).map(|j| 0.1 * (j + 1) as f64).collect()
    }
}

#[pymethods]
impl Circuit {
    #[new]
    #[pyo3(signature = (qubits, layers=2, *, encoding="rxyz", entangler="ring", reupload=false,
                        readout=None, gradient=None, shots=0, seed=0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        qubits: usize,
        layers: usize,
        encoding: &str,
        entangler: &str,
        reupload: bool,
        readout: Option<Vec<usize>>,
        gradient: Option<&str>,
        shots: u64,
        seed: u64,
    ) -> PyResult<Self> {
        let spec = CircuitSpec {
            n_qubits: qubits,
            layers,
            encoding: parse_name::<Encoding>("encoding", encoding, "rxyz, hadamard-ry, ry")?,
            entangler: parse_name::<Entangler>("entangler", entangler, "ring, chain, none")?,
            reupload,
            n_inputs: 0,
            readout_qubits: readout.unwrap_or_else(|| vec![0]),
        };
        let method = match gradient {
            Some(g) => parse_name::<GradientMethod>(
                "gradient",
                g,
                "adjoint, parameter-shift, spsa, finite-difference",
            )?,
            None if shots > 0 => GradientMethod::ParameterShift,
            None => GradientMethod::Adjoint,
        };
        if let Some(why) = method.refuses_shots(shots) {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "gradient: {why}"
            )));
        }
        let c = Circuit {
            spec,
            built: None,
            method,
            shots,
            rng: ShotRng::seed_from_u64(seed),
        };
        // Checks the description now (the buffers come with the first call).
        c.spec.validate().map_err(|e| value_error(&e))?;
        Ok(c)
    }

    /// Number of qubits n.
    #[getter]
    fn qubits(&self) -> usize {
        self.spec.n_qubits
    }
    /// Number of layers L.
    #[getter]
    fn layers(&self) -> usize {
        self.spec.layers
    }
    /// Number of parameters, 3 n L.
    #[getter]
    fn n_params(&self) -> usize {
        3 * self.spec.n_qubits * self.spec.layers
    }
    /// The readout qubits.
    #[getter]
    fn readout(&self) -> Vec<usize> {
        self.spec.readout_qubits.clone()
    }
    /// Shots per execution (0: exact).
    #[getter]
    fn shots(&self) -> u64 {
        self.shots
    }
    /// The gradient method of `jacobian` and `vjp`.
    #[getter]
    fn gradient(&self) -> String {
        serde_json::to_value(self.method)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default()
    }

    /// The readouts <Z_w> at the normalised input `x` and `params`
    /// (sampled when `shots > 0`).
    fn expval<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        params: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (x, params) = (Vector::extract(x, "x")?, Vector::extract(params, "params")?);
        let (x, params) = (x.as_slice(), params.as_slice());
        let shots = self.shots;
        let (c, ws, rng) = self.parts(x.len())?;
        let mut z = vec![0.0; c.n_readouts()];
        py.detach(|| c.expvals_sampled(ws, &x, &params, shots, rng, &mut z))
            .map_err(|e| value_error(&e))?;
        Ok(PyArray1::from_vec(py, z))
    }

    /// `(expvals, d_params, d_x)`: the readouts (m,), d<Z_w>/dparams_j
    /// (m, 3nL) and d<Z_w>/dx_i (m, len(x)).
    #[allow(clippy::type_complexity)]
    fn jacobian<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        params: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
    )> {
        let (x, params) = (Vector::extract(x, "x")?, Vector::extract(params, "params")?);
        let (x, params) = (x.as_slice(), params.as_slice());
        let (shots, method) = (self.shots, self.method);
        let (c, ws, rng) = self.parts(x.len())?;
        let n_params = c.n_params();
        let n_x = x.len();
        let jac = py
            .detach(|| c.jacobian(ws, method, &x, &params, shots, rng))
            .map_err(|e| value_error(&e))?;
        let matrix = |rows: &[Vec<f64>], cols: usize| -> PyResult<Bound<'py, PyArray2<f64>>> {
            let flat: Vec<f64> = rows.iter().flatten().copied().collect();
            PyArray1::from_vec(py, flat).reshape([rows.len(), cols])
        };
        Ok((
            PyArray1::from_vec(py, jac.expvals),
            matrix(&jac.d_params, n_params)?,
            matrix(&jac.d_x, n_x)?,
        ))
    }

    /// `(expvals, d_params, d_x)` of the vector-Jacobian product: the
    /// readouts and the gradients of sum_w cotangent_w <Z_w> in the
    /// parameters (3nL,) and in the inputs (len(x),).
    #[allow(clippy::type_complexity)]
    fn vjp<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        params: &Bound<'py, PyAny>,
        cotangent: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let (x, params) = (Vector::extract(x, "x")?, Vector::extract(params, "params")?);
        let cot = Vector::extract(cotangent, "cotangent")?;
        let (x, params, cot) = (x.as_slice(), params.as_slice(), cot.as_slice());
        let (shots, method) = (self.shots, self.method);
        let (c, ws, rng) = self.parts(x.len())?;
        let mut z = vec![0.0; c.n_readouts()];
        let mut dp = vec![0.0; c.n_params()];
        let mut dx = vec![0.0; x.len()];
        py.detach(|| {
            c.vjp_with(
                ws, method, &x, &params, &cot, shots, rng, &mut z, &mut dp, &mut dx,
            )
        })
        .map_err(|e| value_error(&e))?;
        Ok((
            PyArray1::from_vec(py, z),
            PyArray1::from_vec(py, dp),
            PyArray1::from_vec(py, dx),
        ))
    }

    /// The circuit as text, laid out as PennyLane's `qml.draw`, angles
    /// rounded to `decimals` (None: gate names only). `params` default to
    /// 0.1 (j + 1), as `qimpc-cosim circuit`.
    #[pyo3(signature = (x=None, params=None, decimals=Some(2)))]
    fn draw(
        &mut self,
        x: Option<&Bound<'_, PyAny>>,
        params: Option<&Bound<'_, PyAny>>,
        decimals: Option<usize>,
    ) -> PyResult<String> {
        let x = match x {
            Some(x) => Vector::extract(x, "x")?.as_slice().into_owned(),
            None => Vec::new(),
        };
        let params = match params {
            Some(p) => Vector::extract(p, "params")?.as_slice().into_owned(),
            None => self.default_params(),
        };
        let (c, _, _) = self.parts(x.len())?;
        c.draw(&x, &params, decimals).map_err(|e| value_error(&e))
    }

    fn __repr__(&self) -> String {
        format!(
            "Circuit(qubits={}, layers={}, encoding={}, entangler={}, reupload={}, readout={:?}, gradient={:?}, shots={})",
            self.spec.n_qubits,
            self.spec.layers,
            serde_json::to_value(self.spec.encoding).unwrap_or_default(),
            serde_json::to_value(self.spec.entangler).unwrap_or_default(),
            if self.spec.reupload { "True" } else { "False" },
            self.spec.readout_qubits,
            self.gradient(),
            self.shots
        )
    }
}
