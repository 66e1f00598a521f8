//! Sparse direct solve of K Δu = R with faer: Cholesky (K is symmetric and,
//! while M/Δt² dominates, positive definite), LU where a pivot is not positive.
//! The symbolic analysis depends only on the pattern, so it is done once and
//! kept while the grain's active nodes do not change.

use super::assembly::Pattern;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, Lu, SymbolicLlt, SymbolicLu};
use faer::sparse::linalg::LltError;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{MatMut, Side};

#[derive(Default)]
pub struct LinearSolver {
    llt: Option<SymbolicLlt<u32>>,
    lu: Option<SymbolicLu<u32>>,
    /// The last numeric factorisation, kept for the contact compliance.
    last: Option<Factor>,
}

enum Factor {
    Llt(Llt<u32, f64>),
    Lu(Lu<u32, f64>),
}

/// Which factorisation solved the last system.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Factorisation {
    Cholesky,
    Lu,
}

impl LinearSolver {
    pub fn new() -> Self {
        Self::default()
    }

    /// Factorises K (`values` on `pattern`) and keeps the factorisation.
    pub fn factorise(&mut self, pattern: &Pattern, values: &[f64]) -> Result<Factorisation, String> {
        let n = pattern.n_dofs();
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &pattern.col_ptr, None, &pattern.row_idx);
        let k = SparseColMatRef::new(sym, values);
        if self.llt.is_none() {
            self.llt = Some(SymbolicLlt::try_new(sym, Side::Lower).map_err(|e| format!("{e:?}"))?);
        }
        match Llt::try_new_with_symbolic(self.llt.clone().unwrap(), k, Side::Lower) {
            Ok(llt) => {
                self.last = Some(Factor::Llt(llt));
                Ok(Factorisation::Cholesky)
            }
            Err(LltError::Numeric(_)) => {
                if self.lu.is_none() {
                    self.lu = Some(SymbolicLu::try_new(sym).map_err(|e| format!("{e:?}"))?);
                }
                let lu = Lu::try_new_with_symbolic(self.lu.clone().unwrap(), k).map_err(|e| format!("{e:?}"))?;
                self.last = Some(Factor::Lu(lu));
                Ok(Factorisation::Lu)
            }
            Err(e) => Err(format!("{e:?}")),
        }
    }

    /// This solver's symbolic analyses without its last factorisation: what a
    /// new step on the same pattern inherits, so that no step ever uses the
    /// previous step's K and a run restarted from a checkpoint (which starts
    /// with no solver) takes exactly the same path.
    pub fn symbolic_only(self) -> Self {
        LinearSolver { last: None, ..self }
    }

    pub fn has_factorisation(&self) -> bool {
        self.last.is_some()
    }

    /// Solves K X = rhs in place with the last factorisation (None before the
    /// first), for the columns of `rhs` (column-major, `n` rows each): one
    /// pass through the factor serves them all.
    pub fn solve_last(&self, rhs: &mut [f64], n: usize) -> Option<()> {
        let x = MatMut::from_column_major_slice_mut(rhs, n, rhs.len() / n);
        match self.last.as_ref()? {
            Factor::Llt(f) => f.solve_in_place(x),
            Factor::Lu(f) => f.solve_in_place(x),
        }
        Some(())
    }
}
