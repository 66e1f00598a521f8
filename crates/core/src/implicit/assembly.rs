//! Sparsity pattern of a grain's tangent and its assembly (Appendix A):
//! K = M/Δt² + Σ_p V⁰_p Gᵀ 𝔸̃ G, with 𝔸̃ the tangent ∂Π/∂F pushed by F_n.
//!
//! Two nodes couple when one point's stencil holds both, so each node's column
//! holds its active neighbours in the (2r + 1)^D block around it, r the reach
//! of a stencil (1 bilinear, 2 quadratic B-spline); the pattern is generic
//! over the dimension D, the point kernels below are 2D. K's values are assembled
//! straight into the one triangle of it that the Cholesky factorisation
//! reads, in the order of its fill-reducing permutation
//! (`linear_solve::Ordering`), so that no factorisation permutes K first;
//! the pattern also lists both triangles in the grain's own dof order, for
//! the LU fallback (`Pattern::full`).
//!
//! A point's unknowns are (k, c) = 2k + c for its k-th stencil node and
//! component c; a block over them, for a stencil of n nodes, is a row-major
//! slice of (2n)² entries, [(2k + c) 2n + 2l + d].

use super::linear_solve::Ordering;
use crate::grid::{Matrix, Vec2, Vector, Window, MAX_STENCIL};
use crate::material::Tensor2;
/// The most unknowns of one point.
pub const MAX_DOFS: usize = 2 * MAX_STENCIL;
/// One value per unknown of a point (the first 2n are used).
pub type Dofs = [f64; MAX_DOFS];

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

/// The 2×2 block of a node pair (k, l) over components (b, e), as
/// [(0,0), (0,1), (1,0), (1,1)]: the point stiffnesses compute a block's
/// four entries together, which the compiler keeps in one vector.
pub type Quad = [f64; 4];

/// [x₀, x₀, x₁, x₁]: a node's vector by the block's row component b.
#[inline(always)]
pub fn by_row(x0: f64, x1: f64) -> Quad {
    [x0, x0, x1, x1]
}

/// [x₀, x₁, x₀, x₁]: by its column component e.
#[inline(always)]
pub fn by_column(x0: f64, x1: f64) -> Quad {
    [x0, x1, x0, x1]
}

/// Σ_r a_r ⊙ b_r, entry by entry.
#[inline(always)]
pub fn products<const M: usize>(a: [Quad; M], b: [Quad; M]) -> Quad {
    std::array::from_fn(|q| (0..M).fold(0.0, |s, r| s + a[r][q] * b[r][q]))
}

/// Adds `pair(k, l)` to the block of every node pair l ≥ k of a block over N
/// nodes (`Quad`): its upper triangle, and the entry (1, 0) of each diagonal
/// pair, below the diagonal, which is never read (`mirror_upper` overwrites it).
#[inline(always)]
pub fn add_pair_blocks<const N: usize>(block: &mut [f64], pair: impl Fn(usize, usize) -> Quad) {
    let dofs = 2 * N;
    let block = &mut block[..dofs * dofs];
    for k in 0..N {
        for l in k..N {
            let q = pair(k, l);
            let (upper, lower) = ((2 * k) * dofs + 2 * l, (2 * k + 1) * dofs + 2 * l);
            block[upper] += q[0];
            block[upper + 1] += q[1];
            block[lower] += q[2];
            block[lower + 1] += q[3];
        }
    }
}

/// T_D[l] = `scale` Σ_E 𝔸_(b,D)(e,E) g_l,E over (b, e): the block of node
/// pair (k, l) of `scale` Gᵀ𝔸G is Σ_D g_k,D T_D[l].
#[inline(always)]
pub fn tangent_quads<const N: usize>(a4: &[[f64; 4]; 4], g: &[Vec2; N], scale: f64) -> [[Quad; 2]; N] {
    std::array::from_fn(|l| {
        let gl = g[l];
        std::array::from_fn(|d| {
            std::array::from_fn(|q| {
                let (b, e) = (q / 2, q % 2);
                scale * (a4[2 * b + d][2 * e] * gl.x + a4[2 * b + d][2 * e + 1] * gl.y)
            })
        })
    })
}

/// Adds `scale` Gᵀ𝔸G, one point's stiffness over its N nodes, to the upper
/// triangle (columns ≥ rows) of `block`: K[(k,a),(l,b)] = Σ_{D,E} g_k,D 𝔸_aDbE g_l,E.
/// 𝔸 of a hyperelastic law has major symmetry, so K is symmetric and its
/// upper triangle is all of it (`mirror_upper`).
#[inline(always)]
pub fn add_point_stiffness<const N: usize>(a4: &[[f64; 4]; 4], g: &[Vec2; N], scale: f64, block: &mut [f64]) {
    let t = tangent_quads(a4, g, scale);
    add_pair_blocks::<N>(block, |k, l| {
        let gk = g[k];
        products([[gk.x; 4], [gk.y; 4]], t[l])
    });
}

/// Adds `scale` times the upper triangle of `q` to that of `block` (blocks over N nodes).
#[inline(always)]
pub fn add_scaled_upper<const N: usize>(block: &mut [f64], q: &[f64], scale: f64) {
    let dofs = 2 * N;
    for i in 0..dofs {
        let (row, q) = (&mut block[i * dofs..(i + 1) * dofs], &q[i * dofs..(i + 1) * dofs]);
        for j in i..dofs {
            row[j] += scale * q[j];
        }
    }
}

/// Copies the upper triangle of a symmetric block over N nodes to its lower one.
#[inline(always)]
pub fn mirror_upper<const N: usize>(block: &mut [f64]) {
    let dofs = 2 * N;
    let block = &mut block[..dofs * dofs];
    for i in 0..dofs {
        for j in i + 1..dofs {
            block[j * dofs + i] = block[i * dofs + j];
        }
    }
}

/// The most vectors whose span holds a point's stiffness (`project_positive`):
/// the four rows of ∂F/∂u, and F-bar's γ.
pub const MAX_SPAN: usize = 5;

/// The rows of ∂(ΔF)/∂u of a point with gradients `g`, (k, c) ↦ δ_bc g_k,D
/// for each (b, D): the span of its standard stiffness Gᵀ𝔸G.
#[inline(always)]
pub fn gradient_rows<const N: usize>(g: &[Vec2; N]) -> [Dofs; 4] {
    std::array::from_fn(|r| {
        let (b, d) = (r / 2, r % 2);
        let mut row = [0.0; MAX_DOFS];
        for k in 0..N {
            row[2 * k + b] = g[k][d];
        }
        row
    })
}

/// The nearest positive semi-definite matrix to a point's symmetric
/// stiffness `block` over its N nodes: its eigendecomposition with negative
/// eigenvalues set to zero (Teran et al., *Robust quasistatic finite elements
/// and flesh simulation*, SCA 2005). A sum of such blocks plus M/Δt² is
/// positive definite, so the Newton direction it gives descends the
/// incremental potential.
///
/// The block's range lies in the span of `span` (at most `MAX_SPAN` vectors
/// over its 2N unknowns), so it is decomposed in an orthonormal basis Q of
/// that span: block = Q S Qᵀ with S = Qᵀ block Q at most 5 × 5, whose
/// projection is the block's (an 18 × 18 eigendecomposition per point was
/// two thirds of a quasi-static step that needs the projection).
pub fn project_positive<const N: usize>(block: &mut [f64], span: &[Dofs]) {
    let dofs = 2 * N;
    let (basis, r) = orthonormal::<N>(span);
    let q = &basis[..r];
    // block Q, dofs × r, then S = Qᵀ block Q
    let mut bq = [[0.0; MAX_SPAN]; MAX_DOFS];
    for i in 0..dofs {
        let row = &block[i * dofs..(i + 1) * dofs];
        for (a, qa) in q.iter().enumerate() {
            bq[i][a] = (0..dofs).map(|j| row[j] * qa[j]).sum();
        }
    }
    let mut s = nalgebra::SMatrix::<f64, MAX_SPAN, MAX_SPAN>::zeros();
    for a in 0..r {
        for c in 0..r {
            s[(a, c)] = (0..dofs).map(|i| q[a][i] * bq[i][c]).sum();
        }
    }
    let s = (s + s.transpose()) * 0.5;
    let eigen = s.symmetric_eigen();
    if eigen.eigenvalues.iter().all(|&l| l >= 0.0) {
        return;
    }
    let clamped = eigen.eigenvalues.map(|l| l.max(0.0));
    let s = eigen.eigenvectors
        * nalgebra::SMatrix::<f64, MAX_SPAN, MAX_SPAN>::from_diagonal(&clamped)
        * eigen.eigenvectors.transpose();
    // Q S Qᵀ, by way of T = S Qᵀ (r × dofs)
    let mut t = [[0.0; MAX_DOFS]; MAX_SPAN];
    for a in 0..r {
        for j in 0..dofs {
            t[a][j] = (0..r).map(|c| s[(a, c)] * q[c][j]).sum();
        }
    }
    for i in 0..dofs {
        for j in 0..dofs {
            block[i * dofs + j] = (0..r).map(|a| q[a][i] * t[a][j]).sum();
        }
    }
}

/// An orthonormal basis of the span of `vectors` (at most `MAX_SPAN`) over 2N
/// unknowns, and how many vectors it has (modified Gram–Schmidt, twice for
/// orthogonality to round-off), without the vectors that lie in the span of
/// the ones before them to 1e-10 of their length.
fn orthonormal<const N: usize>(vectors: &[Dofs]) -> ([Dofs; MAX_SPAN], usize) {
    let dofs = 2 * N;
    let dot = |a: &Dofs, b: &Dofs| (0..dofs).map(|i| a[i] * b[i]).sum::<f64>();
    let (mut basis, mut count) = ([[0.0; MAX_DOFS]; MAX_SPAN], 0);
    for v in vectors {
        let length = dot(v, v).sqrt();
        let mut w = *v;
        for _ in 0..2 {
            for b in &basis[..count] {
                let c = dot(&w, b);
                (0..dofs).for_each(|i| w[i] -= c * b[i]);
            }
        }
        let norm = dot(&w, &w).sqrt();
        if norm > 1e-10 * length {
            (0..dofs).for_each(|i| w[i] /= norm);
            basis[count] = w;
            count += 1;
        }
    }
    (basis, count)
}

#[cfg(test)]
mod tests {
    use super::{project_positive, Dofs, Pattern};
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

    /// A symmetric 8 × 8 block (4 nodes) whose range is the span of 5 given
    /// vectors, with eigenvalues −3, −1, 0.5, 2, 6 there: the projection keeps
    /// the positive part (the same matrix with −3, −1 set to 0, to round-off
    /// 1e-12 of its size) and leaves a positive semi-definite block exactly
    /// as it was.
    #[test]
    fn projection_clamps_the_negative_eigenvalues_only() {
        let span: [Dofs; 5] = std::array::from_fn(|a| {
            std::array::from_fn(|i| {
                if i < 8 {
                    (1.3 * ((a + 1) * (i + 1)) as f64 + 0.4 * (i * i) as f64).sin()
                } else {
                    0.0
                }
            })
        });
        let vectors = nalgebra::SMatrix::<f64, 8, 5>::from_fn(|i, a| span[a][i]);
        let q = vectors.qr().q();
        let block = |l: [f64; 5]| {
            let m = q * nalgebra::SMatrix::<f64, 5, 5>::from_diagonal(&nalgebra::SVector::from(l)) * q.transpose();
            std::array::from_fn::<f64, 64, _>(|k| m[(k / 8, k % 8)])
        };
        let eigenvalues = [-3.0, -1.0, 0.5, 2.0, 6.0];
        let mut k8 = block(eigenvalues);
        project_positive::<4>(&mut k8, &span);
        let expected = block(eigenvalues.map(|l: f64| l.max(0.0)));
        let error = k8.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(error < 1e-12 * 6.0, "projection off by {error:e}");
        let positive = block(eigenvalues.map(|l: f64| l.abs()));
        let mut unchanged = positive;
        project_positive::<4>(&mut unchanged, &span);
        assert_eq!(unchanged, positive);
    }
}
