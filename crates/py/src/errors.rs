//! The one mapping of core errors onto softgrain's Python exception tree.

use pyo3::prelude::*;
use softgrain_core::error::{NewtonRecord, SolverError};

/// The class of `softgrain.errors` that each kind of core failure raises: a
/// subclass of `softgrain.errors.SolverError` of the same name, or for the
/// kinds named after an action, the action's failure.
fn class_name(err: &SolverError) -> &'static str {
    match err {
        SolverError::NewtonNotConverged { .. } => "NewtonNotConverged",
        SolverError::NonPositiveJacobian { .. } => "NonPositiveJacobian",
        SolverError::NotFinite { .. } => "NotFinite",
        SolverError::Factorisation { .. } => "FactorisationFailed",
        SolverError::ContactNotConverged { .. } => "ContactNotConverged",
        SolverError::NoDualAscent { .. } => "NoDualAscent",
        SolverError::NoResidualDecrease { .. } => "NoResidualDecrease",
        SolverError::StepTooLarge { .. } => "StepTooLarge",
        SolverError::OtherRank { .. } => "OtherRankFailed",
        SolverError::Communication { .. } => "CommunicationFailed",
        SolverError::Interrupted => "StepInterrupted",
    }
}

/// A core SolverError as its class of `softgrain.errors` (message intact);
/// `SolverError` itself should that class be missing (a kind added to the
/// core before its class), so that a failure never surfaces as another error.
/// A `StepTooLarge` also carries its `largest_move` and `limit` (cells).
pub fn solver_error(py: Python<'_>, err: SolverError) -> PyErr {
    let cls =
        py.import("softgrain.errors").and_then(|m| m.getattr(class_name(&err)).or_else(|_| m.getattr("SolverError")));
    let exc = cls.and_then(|c| c.call1((err.to_string(),))).and_then(|exc| {
        if let SolverError::StepTooLarge { largest_move, limit } = err {
            exc.setattr("largest_move", largest_move)?;
            exc.setattr("limit", limit)?;
        }
        Ok(exc)
    });
    match exc {
        Ok(exc) => PyErr::from_value(exc),
        Err(e) => e,
    }
}

/// One failure of each kind, with its class name and message
/// (`softgrain._native.solver_error_kinds()`): what tests/unit/test_errors.py
/// checks the Python classes against.
#[pyfunction]
pub fn solver_error_kinds() -> Vec<(&'static str, String)> {
    let record = NewtonRecord { residual_norm: 1.0, increment_norm: 1.0, c1: 1.0, c2: 1.0 };
    [
        SolverError::NewtonNotConverged { grain: 0, history: vec![record] },
        SolverError::NonPositiveJacobian { grain: 0, point: 0, jacobian: -1.0 },
        SolverError::NotFinite { grain: 0, quantity: "residual" },
        SolverError::Factorisation { grain: 0, message: "a pivot".to_string() },
        SolverError::ContactNotConverged { history: vec![1.0] },
        SolverError::NoDualAscent { updates: 1 },
        SolverError::NoResidualDecrease { updates: 1 },
        SolverError::StepTooLarge { largest_move: 1.0, limit: 0.5 },
        SolverError::OtherRank { ranks: vec![1] },
        SolverError::Communication { message: "a message".to_string() },
        SolverError::Interrupted,
    ]
    .into_iter()
    .map(|e| (class_name(&e), e.to_string()))
    .collect()
}

/// A bad argument from the Python layer (validated scenarios never hit it).
pub fn value_error(msg: impl Into<String>) -> PyErr {
    pyo3::exceptions::PyValueError::new_err(msg.into())
}
