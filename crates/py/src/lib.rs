//! Thin PyO3 layer over softgrain-core: one class per core concept, one
//! error mapping, numpy arrays at the boundary, coarse calls only.

mod comm;
mod convert;
mod errors;
mod model;
mod state;

use pyo3::prelude::*;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<model::PyModel>()?;
    m.add_function(wrap_pyfunction!(convert::choices, m)?)?;
    m.add_function(wrap_pyfunction!(convert::step_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(state::contact_fields, m)?)?;
    m.add_function(wrap_pyfunction!(model::report_counts, m)?)?;
    m.add_function(wrap_pyfunction!(errors::solver_error_kinds, m)?)?;
    Ok(())
}
