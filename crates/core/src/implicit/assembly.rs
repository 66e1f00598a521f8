//! Sparsity pattern of a grain's tangent and its assembly (Appendix A):
//! K = M/Δt² + Σ_p V⁰_p Gᵀ 𝔸̃ G, with 𝔸̃ the tangent ∂Π/∂F pushed by F_n.
//!
//! Two nodes couple when one point's stencil holds both, so each node's column
//! holds its active neighbours in the (2r + 1)^D block around it, r the reach
//! of a stencil (1 bilinear, 2 quadratic B-spline); the pattern and the
//! point kernels are generic over the dimension D. K's values are assembled
//! straight into the one triangle of it that the Cholesky factorisation
//! reads, in the order of its fill-reducing permutation
//! (`linear_solve::Ordering`), so that no factorisation permutes K first;
//! the pattern also lists both triangles in the grain's own dof order, for
//! the LU fallback (`Pattern::full`).
//!
//! A point's unknowns are (k, c) = Dk + c for its k-th stencil node and
//! component c; a block over them, for a stencil of n nodes, is a row-major
//! slice of (Dn)² entries, [(Dk + c) Dn + Dl + d].

use super::linear_solve::Ordering;
use crate::dimension::{Dimension, DofsOf, Space};
use crate::grid::{Matrix, Vector, Window};
use crate::material::{PointResponse, Tensor2};

pub struct Pattern {
    /// CSC column pointers and row indices of both triangles over dofs
    /// D a + c (node a, component c < D).
    pub col_ptr: Vec<u32>,
    pub row_idx: Vec<u32>,
    /// The ordering and symbolic factor that K's stored values follow.
    pub ordering: Ordering,
    /// Where each entry of `row_idx` is stored: the stored triangle holds
    /// each entry of the lower one, and an entry of the upper one is its
    /// transposed entry's value.
    position: Vec<u32>,
    /// Stored position of each diagonal entry.
    diag: Vec<u32>,
    /// D, the unknowns of a node.
    components: usize,
}

impl Pattern {
    /// The pattern of the nodes of `window` that `active_of_local` numbers
    /// (`n_active` of them): two nodes couple where they are at most `reach`
    /// apart in every direction. Err where faer cannot analyse it
    /// (`Ordering::analyse`).
    pub fn new<const D: usize>(
        window: &Window<D>,
        active_of_local: &[u32],
        n_active: usize,
        reach: i64,
    ) -> Result<Pattern, String> {
        let mut col_ptr = vec![0u32];
        let mut row_idx = Vec::new();
        let (components, width) = (D as u32, (2 * reach + 1) as usize);
        let mut diag = vec![0u32; D * n_active];
        let offsets: Vec<[i64; D]> = (0..width.pow(D as u32))
            .map(|k| std::array::from_fn(|d| ((k / width.pow(d as u32)) % width) as i64 - reach))
            .collect();
        for l in 0..window.len() {
            let a = active_of_local[l];
            if a == u32::MAX {
                continue;
            }
            let node = window.node(l);
            let mut neighbours: Vec<u32> = offsets
                .iter()
                .filter_map(|o| window.local(std::array::from_fn(|d| node[d] + o[d])))
                .map(|m| active_of_local[m])
                .filter(|&b| b != u32::MAX)
                .collect();
            neighbours.sort_unstable();
            for c in 0..components {
                for &b in &neighbours {
                    for cb in 0..components {
                        if b == a && cb == c {
                            diag[(components * a + c) as usize] = row_idx.len() as u32;
                        }
                        row_idx.push(components * b + cb);
                    }
                }
                col_ptr.push(row_idx.len() as u32);
            }
        }
        let (ordering, lower_position) = Ordering::analyse(&col_ptr, &row_idx)?;
        let transposed = transposed_entries(&col_ptr, &row_idx);
        let position: Vec<u32> = (0..row_idx.len())
            .map(|k| match lower_position[k] {
                u32::MAX => lower_position[transposed[k] as usize],
                stored => stored,
            })
            .collect();
        for d in &mut diag {
            *d = position[*d as usize];
        }
        Ok(Pattern { col_ptr, row_idx, ordering, position, diag, components: D })
    }

    pub fn n_dofs(&self) -> usize {
        self.col_ptr.len() - 1
    }

    /// Stored values of K (`Ordering`).
    pub fn nnz(&self) -> usize {
        self.ordering.nnz()
    }

    /// Index in `row_idx` of entry (row, col); both dofs must couple.
    fn entry(&self, row: u32, col: u32) -> u32 {
        let (s, e) = (self.col_ptr[col as usize] as usize, self.col_ptr[col as usize + 1] as usize);
        let k = self.row_idx[s..e].binary_search(&row).expect("dofs of one cell couple");
        (s + k) as u32
    }

    /// K's stored values as values of both triangles of `col_ptr` and `row_idx`.
    pub fn full(&self, values: &[f64]) -> Vec<f64> {
        self.position.iter().map(|&k| values[k as usize]).collect()
    }

    /// Slots of the block of one point's stencil nodes in the block's order
    /// (module docs, with D unknowns a node): the stored position of each
    /// entry of the lower triangle, `u32::MAX` for the upper one (its value
    /// is the lower entry's) and where a node is inactive. A node's D columns
    /// list the same rows, each neighbour's D dofs in a row (`new`), so one
    /// search finds the D × D entries of a node pair.
    pub fn point_slots(&self, nodes: &[u32]) -> Vec<u32> {
        let d = self.components as u32;
        let dofs = self.components * nodes.len();
        let mut slots = vec![u32::MAX; dofs * dofs];
        for (k, &a) in nodes.iter().enumerate() {
            for (l, &b) in nodes.iter().enumerate() {
                if a == u32::MAX || b == u32::MAX || a < b {
                    continue;
                }
                let column = (d * b) as usize;
                let first = self.entry(d * a, d * b);
                let next_column = self.col_ptr[column + 1] - self.col_ptr[column];
                for c in 0..d {
                    // Of a node's own block, the entries above its diagonal are in the upper triangle.
                    for e in (0..d).filter(|&e| a != b || e <= c) {
                        let slot = (d as usize * k + c as usize) * dofs + d as usize * l + e as usize;
                        slots[slot] = self.position[(first + e * next_column + c) as usize];
                    }
                }
            }
        }
        slots
    }

    /// Adds m_a/Δt² on the diagonal of node a.
    pub fn add_mass(&self, values: &mut [f64], mass: &[f64], dt: f64) {
        for (a, &m) in mass.iter().enumerate() {
            for c in 0..self.components {
                values[self.diag[self.components * a + c] as usize] += m / (dt * dt);
            }
        }
    }
}

/// For each entry of a symmetric pattern, the index of its transposed entry:
/// columns read in order meet the rows of each column in order.
fn transposed_entries(col_ptr: &[u32], row_idx: &[u32]) -> Vec<u32> {
    let mut next: Vec<u32> = col_ptr[..col_ptr.len() - 1].to_vec();
    let mut transposed = vec![0; row_idx.len()];
    for col in 0..col_ptr.len() - 1 {
        for k in col_ptr[col]..col_ptr[col + 1] {
            let row = row_idx[k as usize] as usize;
            transposed[k as usize] = next[row];
            next[row] += 1;
        }
    }
    transposed
}

/// g_i = F_nᵀ ∇N_i(x_p^n) for the N stencil nodes of a point, over F_n's
/// D × D block (in-plane in 2D): component a is Σ_b F_n,ba ∂_b N_i, summed in
/// the order of b.
#[inline(always)]
pub fn pulled_gradients<const D: usize, const N: usize, const S: usize>(
    f_n: &Tensor2,
    grad: &[Vector<D>; S],
) -> [Vector<D>; N] {
    std::array::from_fn(|k| {
        let d = grad[k];
        Vector::<D>::from_fn(|a, _| (1..D).fold(f_n[(0, a)] * d[0], |s, b| s + f_n[(b, a)] * d[b]))
    })
}

/// Internal force of one point on its N nodes: f_int,i = −V⁰ Π g_i (DESIGN §1),
/// Π the D × D block of the first Piola–Kirchhoff stress.
#[inline(always)]
pub fn point_internal_force<const D: usize, const N: usize>(
    pi: &Matrix<D>,
    g: &[Vector<D>; N],
    vol0: f64,
) -> [Vector<D>; N] {
    std::array::from_fn(|k| {
        let gk = g[k];
        -vol0 * Vector::<D>::from_fn(|a, _| (1..D).fold(pi[(a, 0)] * gk[0], |s, b| s + pi[(a, b)] * gk[b]))
    })
}

/// The D × D block of a node pair (k, l) over components (a, b), row by row:
/// the point stiffnesses compute a block's entries together, which the
/// compiler keeps in registers.
pub type Pair<const D: usize> = [[f64; D]; D];

/// The pair block of entries `entry(a, b)`.
#[inline(always)]
fn pair_of<const D: usize>(entry: impl Fn(usize, usize) -> f64) -> Pair<D> {
    std::array::from_fn(|a| std::array::from_fn(|b| entry(a, b)))
}

/// x_a in every entry (a, b): a node's vector by the block's row component.
#[inline(always)]
pub fn by_row<const D: usize>(x: &[f64]) -> Pair<D> {
    pair_of(|a, _| x[a])
}

/// x_b in every entry (a, b): by its column component.
#[inline(always)]
pub fn by_column<const D: usize>(x: &[f64]) -> Pair<D> {
    pair_of(|_, b| x[b])
}

/// `init` + Σ_r a_r ⊙ b_r, entry by entry, summed in the order of r.
#[inline(always)]
pub fn products_from<const D: usize, const M: usize>(init: Pair<D>, a: &[Pair<D>; M], b: &[Pair<D>; M]) -> Pair<D> {
    pair_of(|i, j| (0..M).fold(init[i][j], |s, r| s + a[r][i][j] * b[r][i][j]))
}

/// Σ_r a_r ⊙ b_r, entry by entry.
#[inline(always)]
pub fn products<const D: usize, const M: usize>(a: &[Pair<D>; M], b: &[Pair<D>; M]) -> Pair<D> {
    products_from([[0.0; D]; D], a, b)
}

/// Adds `pair(k, l)` to the block of every node pair l ≥ k of a block over N
/// nodes (`Pair`): its upper triangle, and the entries below the diagonal of
/// each diagonal pair, which are never read (`mirror_upper` overwrites them).
#[inline(always)]
pub fn add_pair_blocks<const D: usize, const N: usize>(block: &mut [f64], pair: impl Fn(usize, usize) -> Pair<D>) {
    let dofs = D * N;
    let block = &mut block[..dofs * dofs];
    for k in 0..N {
        for l in k..N {
            let q = pair(k, l);
            for a in 0..D {
                for b in 0..D {
                    block[(D * k + a) * dofs + D * l + b] += q[a][b];
                }
            }
        }
    }
}

/// T_J[l] = `scale` Σ_L 𝔸_(a,J)(b,L) g_l,L over (a, b): the block of node
/// pair (k, l) of `scale` Gᵀ𝔸G is Σ_J g_k,J T_J[l].
#[inline(always)]
pub fn tangent_blocks<const D: usize, const N: usize>(
    response: &impl PointResponse<D>,
    g: &[Vector<D>; N],
    scale: f64,
) -> [[Pair<D>; D]; N] {
    std::array::from_fn(|l| {
        let gl = g[l];
        std::array::from_fn(|j| {
            pair_of(|a, b| {
                let row = D * a + j;
                scale * (1..D).fold(response.a(row, D * b) * gl[0], |s, c| s + response.a(row, D * b + c) * gl[c])
            })
        })
    })
}

/// g_k,J in every entry, for each J: the left factors of Σ_J g_k,J T_J[l].
#[inline(always)]
pub fn gradient_factors<const D: usize>(gk: &Vector<D>) -> [Pair<D>; D] {
    std::array::from_fn(|j| [[gk[j]; D]; D])
}

/// Adds `scale` Gᵀ𝔸G, one point's stiffness over its N nodes, to the upper
/// triangle (columns ≥ rows) of `block`: K[(k,a),(l,b)] = Σ_{J,L} g_k,J 𝔸_aJbL g_l,L.
/// 𝔸 of a hyperelastic law has major symmetry, so K is symmetric and its
/// upper triangle is all of it (`mirror_upper`).
#[inline(always)]
pub fn add_point_stiffness<const D: usize, const N: usize>(
    response: &impl PointResponse<D>,
    g: &[Vector<D>; N],
    scale: f64,
    block: &mut [f64],
) {
    let t = tangent_blocks(response, g, scale);
    add_pair_blocks::<D, N>(block, |k, l| products(&gradient_factors(&g[k]), &t[l]));
}

/// Adds `scale` times the upper triangle of `q` to that of `block` (blocks
/// over `dofs` unknowns).
#[inline(always)]
pub fn add_scaled_upper(block: &mut [f64], q: &[f64], scale: f64, dofs: usize) {
    for i in 0..dofs {
        let (row, q) = (&mut block[i * dofs..(i + 1) * dofs], &q[i * dofs..(i + 1) * dofs]);
        for j in i..dofs {
            row[j] += scale * q[j];
        }
    }
}

/// Copies the upper triangle of a symmetric block over `dofs` unknowns to its lower one.
#[inline(always)]
pub fn mirror_upper(block: &mut [f64], dofs: usize) {
    let block = &mut block[..dofs * dofs];
    for i in 0..dofs {
        for j in i + 1..dofs {
            block[j * dofs + i] = block[i * dofs + j];
        }
    }
}

/// The rows of ∂(ΔF)/∂u of a point with gradients `g`, (k, c) ↦ δ_ac g_k,J
/// for each (a, J), D² of them: the span of its standard stiffness Gᵀ𝔸G.
pub fn gradient_rows<const D: usize, const N: usize>(g: &[Vector<D>; N]) -> Vec<DofsOf<D>>
where
    Space<D>: Dimension<D>,
{
    (0..D * D)
        .map(|r| {
            let (a, j) = (r / D, r % D);
            let mut row = <Space<D> as Dimension<D>>::ZERO_DOFS;
            for k in 0..N {
                row.as_mut()[D * k + a] = g[k][j];
            }
            row
        })
        .collect()
}

/// The nearest positive semi-definite matrix to a point's symmetric
/// stiffness `block` over its N nodes: its eigendecomposition with negative
/// eigenvalues set to zero (Teran et al., *Robust quasistatic finite elements
/// and flesh simulation*, SCA 2005). A sum of such blocks plus M/Δt² is
/// positive definite, so the Newton direction it gives descends the
/// incremental potential.
///
/// The block's range lies in the span of `span` (the D² rows of ∂F/∂u and,
/// with F-bar, γ, over its D N unknowns), so it is decomposed in an
/// orthonormal basis Q of that span: block = Q S Qᵀ with S = Qᵀ block Q at
/// most 5 × 5 in 2D and 10 × 10 in 3D, whose projection is the block's (an
/// 18 × 18 eigendecomposition per point was two thirds of a quasi-static
/// step that needs the projection).
pub fn project_positive<const D: usize, const N: usize>(block: &mut [f64], span: &[DofsOf<D>])
where
    Space<D>: Dimension<D>,
{
    let dofs = D * N;
    let q = orthonormal(span, dofs);
    let r = q.len();
    // block Q, dofs × r, then S = Qᵀ block Q
    let mut bq = vec![0.0; dofs * r];
    for i in 0..dofs {
        let row = &block[i * dofs..(i + 1) * dofs];
        for (a, qa) in q.iter().enumerate() {
            bq[i * r + a] = (0..dofs).map(|j| row[j] * qa.as_ref()[j]).sum();
        }
    }
    let mut s = vec![0.0; r * r];
    for a in 0..r {
        for c in 0..r {
            s[a * r + c] = (0..dofs).map(|i| q[a].as_ref()[i] * bq[i * r + c]).sum();
        }
    }
    let Some(s) = clamped(&s, r) else { return };
    // Q S Qᵀ, by way of T = S Qᵀ (r × dofs)
    let mut t = vec![0.0; r * dofs];
    for a in 0..r {
        for j in 0..dofs {
            t[a * dofs + j] = (0..r).map(|c| s[a * r + c] * q[c].as_ref()[j]).sum();
        }
    }
    for i in 0..dofs {
        for j in 0..dofs {
            block[i * dofs + j] = (0..r).map(|a| q[a].as_ref()[i] * t[a * dofs + j]).sum();
        }
    }
}

/// The most vectors whose span holds a 2D point's stiffness: the four rows
/// of ∂F/∂u, and F-bar's γ.
const MAX_SPAN_2D: usize = 5;

/// The r × r symmetric `s` (row-major) with its negative eigenvalues set to
/// zero, row-major; None where it has none. Up to five rows in a fixed 5 × 5
/// matrix, zero beyond r (the 2D spans), else a dynamic one.
fn clamped(s: &[f64], r: usize) -> Option<Vec<f64>> {
    if r <= MAX_SPAN_2D {
        let mut m = nalgebra::SMatrix::<f64, MAX_SPAN_2D, MAX_SPAN_2D>::zeros();
        (0..r * r).for_each(|k| m[(k / r, k % r)] = s[k]);
        let m = (m + m.transpose()) * 0.5;
        let eigen = m.symmetric_eigen();
        if eigen.eigenvalues.iter().all(|&l| l >= 0.0) {
            return None;
        }
        let clamped = eigen.eigenvalues.map(|l| l.max(0.0));
        let m = eigen.eigenvectors
            * nalgebra::SMatrix::<f64, MAX_SPAN_2D, MAX_SPAN_2D>::from_diagonal(&clamped)
            * eigen.eigenvectors.transpose();
        return Some((0..r * r).map(|k| m[(k / r, k % r)]).collect());
    }
    let m = nalgebra::DMatrix::<f64>::from_row_slice(r, r, s);
    let eigen = ((&m + m.transpose()) * 0.5).symmetric_eigen();
    if eigen.eigenvalues.iter().all(|&l| l >= 0.0) {
        return None;
    }
    let clamped = eigen.eigenvalues.map(|l| l.max(0.0));
    let m = &eigen.eigenvectors * nalgebra::DMatrix::from_diagonal(&clamped) * eigen.eigenvectors.transpose();
    Some((0..r * r).map(|k| m[(k / r, k % r)]).collect())
}

/// An orthonormal basis of the span of `vectors` over their first `dofs`
/// unknowns (modified Gram–Schmidt, twice for orthogonality to round-off),
/// without the vectors that lie in the span of the ones before them to 1e-10
/// of their length.
fn orthonormal<V: Copy + AsRef<[f64]> + AsMut<[f64]>>(vectors: &[V], dofs: usize) -> Vec<V> {
    let dot = |a: &V, b: &V| (0..dofs).map(|i| a.as_ref()[i] * b.as_ref()[i]).sum::<f64>();
    let mut basis: Vec<V> = Vec::with_capacity(vectors.len());
    for v in vectors {
        let length = dot(v, v).sqrt();
        let mut w = *v;
        for _ in 0..2 {
            for b in &basis {
                let c = dot(&w, b);
                (0..dofs).for_each(|i| w.as_mut()[i] -= c * b.as_ref()[i]);
            }
        }
        let norm = dot(&w, &w).sqrt();
        if norm > 1e-10 * length {
            (0..dofs).for_each(|i| w.as_mut()[i] /= norm);
            basis.push(w);
        }
    }
    basis
}

#[cfg(test)]
mod tests {
    use super::{project_positive, Pattern};
    use crate::dimension::{Dimension, DofsOf, Space};
    use crate::grid::Window;

    /// `point_slots` of `nodes` (d unknowns a node) against a search for every
    /// entry: the stored position of each entry of the lower triangle, which
    /// is also its transposed entry's, and none for the upper one.
    fn assert_slots_are_each_entrys_own(pattern: &Pattern, nodes: &[u32], d: u32, what: &str) {
        let dofs = d as usize * nodes.len();
        for (i, &slot) in pattern.point_slots(nodes).iter().enumerate() {
            let (row, col) = (i / dofs, i % dofs);
            let (a, b) = (nodes[row / d as usize], nodes[col / d as usize]);
            let (row_dof, col_dof) = (d * a + row as u32 % d, d * b + col as u32 % d);
            let expected = if a == u32::MAX || b == u32::MAX || row_dof < col_dof {
                u32::MAX
            } else {
                pattern.position[pattern.entry(row_dof, col_dof) as usize]
            };
            assert_eq!(slot, expected, "{what}, entry ({row}, {col})");
            if expected != u32::MAX {
                let transposed = pattern.position[pattern.entry(col_dof, row_dof) as usize];
                assert_eq!(transposed, expected, "{what}: the transposed entry of ({row_dof}, {col_dof})");
            }
        }
    }

    /// The stored values are one per entry of the lower triangle.
    fn assert_one_value_per_lower_entry(pattern: &Pattern) {
        let lower = (0..pattern.n_dofs())
            .map(|col| {
                let range = pattern.col_ptr[col] as usize..pattern.col_ptr[col + 1] as usize;
                pattern.row_idx[range].iter().filter(|&&r| r as usize >= col).count()
            })
            .sum::<usize>();
        assert_eq!(pattern.nnz(), lower, "one stored value per entry of the lower triangle");
    }

    /// `Pattern::point_slots` finds each node pair's four entries with one
    /// search: against a search for every entry, on a 5 × 5 window with two
    /// nodes inactive, for 3 × 3 stencils (reach 2) with and without an
    /// inactive node among them. Each entry of the lower triangle has a
    /// stored slot of its own, which its transposed entry's value is
    /// (`Pattern::full`); an entry of the upper triangle has none.
    #[test]
    fn point_slots_are_each_entrys_own() {
        let window = Window { lower: [0, 0], shape: [5, 5] };
        let mut active_of_local = vec![u32::MAX; 25];
        let mut n_active = 0;
        for (l, a) in active_of_local.iter_mut().enumerate() {
            if l != 7 && l != 18 {
                *a = n_active;
                n_active += 1;
            }
        }
        let pattern = Pattern::new(&window, &active_of_local, n_active as usize, 2).unwrap();
        for lowest in [[0, 0], [1, 1], [2, 2], [0, 2]] {
            let nodes: Vec<u32> =
                (0..9).map(|k| active_of_local[lowest[0] + k % 3 + 5 * (lowest[1] + k / 3)]).collect();
            assert_slots_are_each_entrys_own(&pattern, &nodes, 2, &format!("stencil from {lowest:?}"));
        }
        assert_one_value_per_lower_entry(&pattern);
    }

    /// The same in 3D (three unknowns a node): on a 4 × 4 × 4 window with
    /// two nodes inactive and 3 × 3 × 3 stencils, each entry of the lower
    /// triangle of a point's 81 × 81 block has its own stored slot, which its
    /// transposed entry's value is, and an entry of the upper one has none;
    /// the pattern is symmetric, and stores one value per lower entry.
    #[test]
    fn point_slots_are_each_entrys_own_in_3d() {
        let window = Window { lower: [0, 0, 0], shape: [4, 4, 4] };
        let mut active_of_local = vec![u32::MAX; 64];
        let mut n_active = 0;
        for (l, a) in active_of_local.iter_mut().enumerate() {
            if l != 21 && l != 42 {
                *a = n_active;
                n_active += 1;
            }
        }
        let pattern = Pattern::new(&window, &active_of_local, n_active as usize, 2).unwrap();
        assert_eq!(pattern.n_dofs(), 3 * n_active as usize);
        for col in 0..pattern.n_dofs() {
            for &row in &pattern.row_idx[pattern.col_ptr[col] as usize..pattern.col_ptr[col + 1] as usize] {
                pattern.entry(col as u32, row); // panics where (col, row) is missing
            }
        }
        for lowest in [[0, 0, 0], [1, 1, 1], [0, 1, 0]] {
            let nodes: Vec<u32> = (0..27)
                .map(|k| active_of_local[lowest[0] + k % 3 + 4 * (lowest[1] + (k / 3) % 3) + 16 * (lowest[2] + k / 9)])
                .collect();
            assert_slots_are_each_entrys_own(&pattern, &nodes, 3, &format!("stencil from {lowest:?}"));
        }
        assert_one_value_per_lower_entry(&pattern);
    }

    /// A symmetric block whose range is the span of given vectors, with
    /// eigenvalues of both signs there: the projection keeps the positive part
    /// (the same matrix with the negative ones set to 0, to round-off 1e-12 of
    /// its size) and leaves a positive semi-definite block exactly as it was.
    /// In 2D an 8 × 8 block (4 nodes) and a span of 5 (eigenvalues −3, −1,
    /// 0.5, 2, 6), the fixed 5 × 5 eigendecomposition; in 3D a 24 × 24 block
    /// (8 nodes) and a span of 10, a trilinear point's with F-bar, the dynamic one.
    #[test]
    fn projection_clamps_the_negative_eigenvalues_only() {
        clamps_in::<2, 4>(&[-3.0, -1.0, 0.5, 2.0, 6.0]);
        clamps_in::<3, 8>(&[-3.0, -1.0, 0.5, 2.0, 6.0, -0.2, 1.0, 4.0, -5.0, 3.0]);
    }

    fn clamps_in<const D: usize, const N: usize>(eigenvalues: &[f64])
    where
        Space<D>: Dimension<D>,
    {
        let (dofs, m) = (D * N, eigenvalues.len());
        let span: Vec<DofsOf<D>> = (0..m)
            .map(|a| {
                let mut v = <Space<D> as Dimension<D>>::ZERO_DOFS;
                for i in 0..dofs {
                    v.as_mut()[i] = (1.3 * ((a + 1) * (i + 1)) as f64 + 0.4 * (i * i) as f64).sin();
                }
                v
            })
            .collect();
        let q = nalgebra::DMatrix::from_fn(dofs, m, |i, a| span[a].as_ref()[i]).qr().q();
        let block = |l: Vec<f64>| {
            let b = &q * nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_vec(l)) * q.transpose();
            (0..dofs * dofs).map(|k| b[(k / dofs, k % dofs)]).collect::<Vec<f64>>()
        };
        let mut projected = block(eigenvalues.to_vec());
        project_positive::<D, N>(&mut projected, &span);
        let expected = block(eigenvalues.iter().map(|l| l.max(0.0)).collect());
        let error = projected.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(error < 1e-12 * 6.0, "{D}D: projection off by {error:e}");
        let positive = block(eigenvalues.iter().map(|l| l.abs()).collect());
        let mut unchanged = positive.clone();
        project_positive::<D, N>(&mut unchanged, &span);
        assert_eq!(unchanged, positive, "{D}D: a positive semi-definite block changed");
    }
}
