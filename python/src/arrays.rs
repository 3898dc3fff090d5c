//! float64 vectors from Python: a contiguous float64 numpy array is read in
//! place; anything else (a list, an int array, a strided view) is converted.

use std::borrow::Cow;

use numpy::{PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// A 1-D float64 input, borrowed from a numpy array when it can be.
pub enum Vector<'py> {
    /// A contiguous float64 array (read-only borrow).
    Array(PyReadonlyArray1<'py, f64>),
    /// A converted copy.
    Owned(Vec<f64>),
}

impl<'py> Vector<'py> {
    /// Reads `obj` (named `what` in the error) as a float64 vector.
    pub fn extract(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Self> {
        if let Ok(a) = obj.extract::<PyReadonlyArray1<'py, f64>>()
            && a.is_contiguous()
        {
            return Ok(Vector::Array(a));
        }
        obj.extract::<Vec<f64>>().map(Vector::Owned).map_err(|e| {
            pyo3::exceptions::PyTypeError::new_err(format!(
                "{what}: expected a 1-D sequence of numbers ({e})"
            ))
        })
    }

    /// The values.
    pub fn as_slice(&self) -> Cow<'_, [f64]> {
        match self {
            Vector::Array(a) => a
                .as_slice()
                .map(Cow::Borrowed)
                .unwrap_or_else(|_| Cow::Owned(a.as_array().to_vec())),
            Vector::Owned(v) => Cow::Borrowed(v),
        }
    }
}
