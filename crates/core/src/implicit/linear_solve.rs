//! Sparse direct solve of K Δu = R with faer: Cholesky (K is symmetric and,
//! while M/Δt² dominates, positive definite), LU where a pivot is not positive.
//! The symbolic analysis depends only on the pattern, so it is done once with
//! it (`Ordering`) and kept while the grain's active nodes do not change; so
//! are the factor's storage and the factorisation's workspace.

use super::assembly::Pattern;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::cholesky::supernodal::{factorize_supernodal_numeric_llt, SupernodalLltRef};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, simplicial::factorize_simplicial_numeric_llt, CholeskySymbolicParams, LltRef,
    SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::utils::{permute_self_adjoint_scratch, permute_self_adjoint_to_unsorted};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

#[derive(Default)]
pub struct LinearSolver {
    llt: Option<Cholesky>,
    lu: Option<SymbolicLu<u32>>,
    /// Which factorisation holds K's last values (kept for the contact compliance).
    last: Option<Factor>,
    /// Numeric factorisations so far: what the last one is, for those that
    /// keep results of it (`GrainSystem::compliance`).
    generation: u64,
}

/// Storage for L's values (on the pattern's `Ordering`) and the workspace
/// of the numeric factorisation.
struct Cholesky {
    values: Vec<f64>,
    workspace: MemBuffer,
}

/// A pattern's fill-reducing permutation P (AMD) and symbolic Cholesky factor,
/// and the layout of K that faer's numeric factorisation reads: the triangle
/// of P K Pᵀ it factorises (upper column by column, lower supernodally),
/// exactly as `SymbolicCholesky::factorize_numeric_llt` would permute K's
/// lower triangle before each factorisation. K is assembled in this layout,
/// which leaves that permutation out (on the §6.1 grain with quadratic
/// B-splines at h = 1 mm it was 3 % of a step).
pub struct Ordering {
    symbolic: SymbolicCholesky<u32>,
    col_ptr: Vec<u32>,
    row_idx: Vec<u32>,
}

enum Factor {
    Llt,
    Lu(Lu<u32, f64>),
}

/// Grains of at least this many dofs, or whose tangent couples each dof to at
/// least `SUPERNODAL_MIN_ENTRIES` others on average, are factorised
/// supernodally (dense blocks of L), the others column by column
/// (simplicial). On the §6.1 grain with bilinear shape functions
/// (`benchmarks/single_grain.py`, 316, 1258 and 5030 material points at h = 2,
/// 1 and 0.5 mm; 18 entries a column inside the grain) supernodal factorises
/// 2.4× faster at h = 0.5 mm (about 2700 dofs) and a Newton iteration costs
/// 30 % less; at h = 1 mm (about 800 dofs) it factorises 1.5× faster, 9 % per
/// iteration, and at h = 2 mm (about 220 dofs) its slower triangular solves
/// cancel the gain. faer's own rule (a flop count per entry of L above 40)
/// picks simplicial for all three. The dof threshold sits above the bilinear
/// grains of the paper's study (200–830 dofs), which keep the factorisation
/// their committed results were computed with. Quadratic B-splines couple a
/// node to 5 × 5 (50 entries a column), and there supernodal is faster at
/// every size measured: a Newton iteration of the §6.1 grain costs 0.50
/// against 0.69 µs per point at h = 2 mm and 0.46–0.49 against 0.83 at 1 mm
/// (its factorisation 0.07 against 0.19 and 0.08 against 0.33, and the
/// compliance solves of the contact update gain too; interleaved runs on an
/// idle machine).
const SUPERNODAL_MIN_DOFS: usize = 1000;
const SUPERNODAL_MIN_ENTRIES: usize = 30;

impl Ordering {
    /// The ordering of the symmetric pattern of both triangles `col_ptr`,
    /// `row_idx`, and the stored position of each of its lower triangle's
    /// entries (`u32::MAX` for the upper one's).
    pub fn analyse(col_ptr: &[u32], row_idx: &[u32]) -> Result<(Ordering, Vec<u32>), String> {
        let n = col_ptr.len() - 1;
        let sym = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
        let entries = sym.compute_nnz();
        let threshold = if n >= SUPERNODAL_MIN_DOFS || entries >= SUPERNODAL_MIN_ENTRIES * n {
            SupernodalThreshold::FORCE_SUPERNODAL
        } else {
            SupernodalThreshold::FORCE_SIMPLICIAL
        };
        let params = CholeskySymbolicParams { supernodal_flop_ratio_threshold: threshold, ..Default::default() };
        let symbolic = factorize_symbolic_cholesky(sym, Side::Lower, SymmetricOrdering::Amd, params)
            .map_err(|e| format!("{e:?}"))?;
        let out_side = match symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(_) => Side::Upper,
            SymbolicCholeskyRaw::Supernodal(_) => Side::Lower,
        };
        // Permuting the entries' own indices, as values, says where each goes.
        let index: Vec<f64> = (0..entries).map(|k| k as f64).collect();
        let (mut moved, mut new_col_ptr, mut new_row_idx) =
            (vec![0.0; entries], vec![0u32; n + 1], vec![0u32; entries]);
        let perm = symbolic.perm().expect("an AMD ordering");
        let mut workspace = MemBuffer::try_new(permute_self_adjoint_scratch::<u32>(n)).map_err(|e| format!("{e:?}"))?;
        let stored = permute_self_adjoint_to_unsorted(
            &mut moved,
            &mut new_col_ptr,
            &mut new_row_idx,
            SparseColMatRef::new(sym, &index),
            perm,
            Side::Lower,
            out_side,
            MemStack::new(&mut workspace),
        )
        .compute_nnz();
        let mut position = vec![u32::MAX; entries];
        for (p, &k) in moved[..stored].iter().enumerate() {
            position[k as usize] = p as u32;
        }
        new_row_idx.truncate(stored);
        Ok((Ordering { symbolic, col_ptr: new_col_ptr, row_idx: new_row_idx }, position))
    }

    /// Stored values of K.
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// Whether the Cholesky factor is supernodal (`SUPERNODAL_MIN_DOFS`, `SUPERNODAL_MIN_ENTRIES`).
    #[cfg(test)]
    pub fn is_supernodal(&self) -> bool {
        matches!(self.symbolic.raw(), SymbolicCholeskyRaw::Supernodal(_))
    }
}

impl LinearSolver {
    pub fn new() -> Self {
        Self::default()
    }

    /// Factorises K (`values` stored as `pattern` says) by Cholesky and
    /// keeps the factorisation; false, keeping none, where a pivot is not
    /// positive (K is not positive definite). Newton then projects K instead
    /// (`GrainSystem::descent_direction`): an LU of it would be thrown away.
    pub fn cholesky(&mut self, pattern: &Pattern, values: &[f64]) -> Result<bool, String> {
        let Ordering { symbolic, col_ptr, row_idx } = &pattern.ordering;
        if self.llt.is_none() {
            let scratch = symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default());
            let workspace = MemBuffer::try_new(scratch).map_err(|e| format!("{e:?}"))?;
            self.llt = Some(Cholesky { values: vec![0.0; symbolic.len_val()], workspace });
        }
        self.generation += 1;
        let c = self.llt.as_mut().expect("allocated above");
        let n = pattern.n_dofs();
        let k =
            SparseColMatRef::new(SymbolicSparseColMatRef::new_unsorted_checked(n, n, col_ptr, None, row_idx), values);
        let stack = MemStack::new(&mut c.workspace);
        let numeric = match symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => {
                factorize_simplicial_numeric_llt(&mut c.values, k, Default::default(), s, stack).map(|_| ())
            }
            SymbolicCholeskyRaw::Supernodal(s) => factorize_supernodal_numeric_llt(
                &mut c.values,
                k,
                Default::default(),
                s,
                Par::Seq,
                stack,
                Default::default(),
            )
            .map(|_| ()),
        };
        // The only error of the numeric factorisation: a pivot that is not positive.
        self.last = numeric.is_ok().then_some(Factor::Llt);
        Ok(numeric.is_ok())
    }

    /// Factorises K and keeps the factorisation: Cholesky, else LU (of both
    /// triangles in the grain's own dof order).
    pub fn factorise(&mut self, pattern: &Pattern, values: &[f64]) -> Result<(), String> {
        if self.cholesky(pattern, values)? {
            return Ok(());
        }
        let n = pattern.n_dofs();
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &pattern.col_ptr, None, &pattern.row_idx);
        if self.lu.is_none() {
            self.lu = Some(SymbolicLu::try_new(sym).map_err(|e| format!("{e:?}"))?);
        }
        let full = pattern.full(values);
        let k = SparseColMatRef::new(sym, &full);
        let lu = Lu::try_new_with_symbolic(self.lu.clone().unwrap(), k).map_err(|e| format!("{e:?}"))?;
        self.last = Some(Factor::Lu(lu));
        Ok(())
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

    /// Changes whenever the factorisation does.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Solves K X = rhs in place with the last factorisation (None before the
    /// first), for the columns of `rhs` (column-major, `n` rows each): one
    /// pass through the factor serves them all.
    pub fn solve_last(&self, pattern: &Pattern, rhs: &mut [f64], n: usize) -> Option<()> {
        let x = MatMut::from_column_major_slice_mut(rhs, n, rhs.len() / n);
        match self.last.as_ref()? {
            Factor::Llt => {
                let (c, symbolic) = (self.llt.as_ref()?, &pattern.ordering.symbolic);
                let scratch = symbolic.solve_in_place_scratch::<f64>(x.ncols(), Par::Seq);
                let mut workspace = MemBuffer::new(scratch);
                LltRef::new(symbolic, &c.values).solve_in_place_with_conj(
                    Conj::No,
                    x,
                    Par::Seq,
                    MemStack::new(&mut workspace),
                );
            }
            Factor::Lu(f) => f.solve_in_place(x),
        }
        Some(())
    }

    /// Solves L Y = P rhs in place with the last factorisation, K = Pᵀ L Lᵀ P,
    /// for the columns of `rhs` (column-major, `n` rows each): half of
    /// `solve_last`, for the products dᵢᵀ K⁻¹ dⱼ = yᵢ · yⱼ. None when the last
    /// factorisation is an LU.
    pub fn forward_last(&self, pattern: &Pattern, rhs: &mut [f64], n: usize) -> Option<()> {
        let (Factor::Llt, Some(c)) = (self.last.as_ref()?, self.llt.as_ref()) else { return None };
        let (k, symbolic) = (rhs.len() / n, &pattern.ordering.symbolic);
        if let Some(perm) = symbolic.perm() {
            let fwd = perm.arrays().0;
            let mut permuted = vec![0.0; rhs.len()];
            for (column, out) in rhs.chunks_exact(n).zip(permuted.chunks_exact_mut(n)) {
                for (y, f) in out.iter_mut().zip(fwd) {
                    *y = column[*f as usize];
                }
            }
            rhs.copy_from_slice(&permuted);
        }
        let x = MatMut::from_column_major_slice_mut(rhs, n, k);
        match symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => {
                solve_lower_triangular_in_place(SparseColMatRef::new(s.factor(), &c.values), Conj::No, x, Par::Seq)
            }
            SymbolicCholeskyRaw::Supernodal(s) => {
                let mut workspace = MemBuffer::new(symbolic.solve_in_place_scratch::<f64>(k, Par::Seq));
                SupernodalLltRef::new(s, &c.values).l_solve_with_conj(
                    Conj::No,
                    x,
                    Par::Seq,
                    MemStack::new(&mut workspace),
                );
            }
        }
        Some(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::assembly::Pattern;
    use super::LinearSolver;
    use crate::grid::Window;

    /// The LU fallback: a symmetric K with a negative pivot (its stored
    /// values pseudo-random, its diagonal shifted down by `add_mass` with a
    /// negative mass) fails Cholesky, and `factorise` solves it by LU of both
    /// triangles (`Pattern::full`): K x = r to round-off, K's products taken
    /// from `full` entry by entry, and x against a dense LU of the same K.
    #[test]
    fn an_indefinite_k_is_solved_by_lu() {
        let window = Window { lower: [0, 0], shape: [4, 3] };
        let active_of_local: Vec<u32> = (0..12).collect();
        let pattern = Pattern::new(&window, &active_of_local, 12, 2).unwrap();
        let n = pattern.n_dofs();
        let mut values: Vec<f64> = (0..pattern.nnz()).map(|k| ((k * 7919) as f64 * 0.618).sin()).collect();
        pattern.add_mass(&mut values, &[20.0; 12], 1.0);
        let mut indefinite = values.clone();
        pattern.add_mass(&mut indefinite, &[-40.0; 12], 1.0);
        let mut solver = LinearSolver::new();
        assert_eq!(solver.cholesky(&pattern, &indefinite), Ok(false), "K is not positive definite");
        solver.factorise(&pattern, &indefinite).unwrap();
        let r: Vec<f64> = (0..n).map(|i| (i as f64 * 1.3).cos()).collect();
        let mut x = r.clone();
        solver.solve_last(&pattern, &mut x, n).unwrap();
        let full = pattern.full(&indefinite);
        let mut dense = nalgebra::DMatrix::<f64>::zeros(n, n);
        for col in 0..n {
            for k in pattern.col_ptr[col] as usize..pattern.col_ptr[col + 1] as usize {
                dense[(pattern.row_idx[k] as usize, col)] = full[k];
            }
        }
        assert_eq!(dense, dense.transpose(), "both triangles hold the same values");
        let kx = &dense * nalgebra::DVector::from_column_slice(&x);
        let residual = (kx - nalgebra::DVector::from_column_slice(&r)).norm();
        assert!(residual < 1e-10, "‖Kx − r‖ = {residual:e}");
        let reference = dense.lu().solve(&nalgebra::DVector::from_column_slice(&r)).unwrap();
        assert!((reference - nalgebra::DVector::from_column_slice(&x)).norm() < 1e-10 * x.len() as f64);
    }
}
