//! The core's `State` as a dict of numpy arrays (`Model.state()`, `Model.restore`)
//! and the names of a contact record's columns (`contact_fields()`).

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use softgrain_core::state::{ContactRecord, State, CONTACT_FIELDS};

use crate::errors::value_error;

/// The columns of `Model.state()["contacts"]`, in order: the core's `CONTACT_FIELDS`,
/// which a checkpoint's /model/contacts names in its `fields` attribute.
#[pyfunction]
pub fn contact_fields() -> Vec<&'static str> {
    CONTACT_FIELDS.to_vec()
}

/// `time`, `step`, `points_per_grain` (int64), `x`, `v` and `B` flat (2, 2 and 4 floats a
/// point, B row by row), `F` (N, 3, 3) and `contacts` (M, len(contact_fields())).
pub fn to_dict<'py>(py: Python<'py>, s: &State) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("time", s.time)?;
    d.set_item("step", s.step)?;
    let counts: Vec<i64> = s.points_per_grain.iter().map(|&n| n as i64).collect();
    d.set_item("points_per_grain", PyArray1::from_vec(py, counts))?;
    d.set_item("x", PyArray1::from_slice(py, &s.x))?;
    d.set_item("v", PyArray1::from_slice(py, &s.v))?;
    d.set_item("B", PyArray1::from_slice(py, &s.b))?;
    d.set_item("F", PyArray1::from_slice(py, &s.f).reshape([s.f.len() / 9, 3, 3])?)?;
    let rows: Vec<f64> = s.contacts.iter().flat_map(|r| r.0).collect();
    d.set_item("contacts", PyArray1::from_vec(py, rows).reshape([s.contacts.len(), CONTACT_FIELDS.len()])?)?;
    Ok(d)
}

/// The `State` of a dict as `to_dict` writes it (float64 arrays of any shape, read in C order).
pub fn from_dict(d: &Bound<'_, PyDict>) -> PyResult<State> {
    let item = |key: &str| d.get_item(key)?.ok_or_else(|| value_error(format!("the state has no '{key}'")));
    let floats = |key: &str| -> PyResult<Vec<f64>> {
        Ok(item(key)?.extract::<PyReadonlyArrayDyn<f64>>()?.as_array().iter().copied().collect())
    };
    Ok(State {
        time: item("time")?.extract()?,
        step: item("step")?.extract()?,
        points_per_grain: item("points_per_grain")?.extract()?,
        x: floats("x")?,
        v: floats("v")?,
        b: floats("B")?,
        f: floats("F")?,
        contacts: ContactRecord::rows(&floats("contacts")?).map_err(|e| value_error(e.to_string()))?,
    })
}
