//! Sparsity pattern of a grain's tangent and its assembly (Appendix A):
//! K = M/Δt² + Σ_p V⁰_p Gᵀ 𝔸̃ G, with 𝔸̃ the tangent ∂Π/∂F pushed by F_n.
//!
//! Two nodes couple when one point's stencil holds both, so each node's column
//! holds its active neighbours in the (2r + 1)² block around it, r the reach
//! of a stencil (1 bilinear, 2 quadratic B-spline). The pattern stores both
//! triangles (Cholesky reads the lower one; the LU fallback needs both).
//!
//! A point's unknowns are (k, c) = 2k + c for its k-th stencil node and
//! component c; a block over them, for a stencil of n nodes, is a row-major
//! slice of (2n)² entries, [(2k + c) 2n + 2l + d].

use crate::grid::{Mat2, Vec2, Window, MAX_STENCIL};
use crate::material::Tensor2;
/// The most unknowns of one point.
pub const MAX_DOFS: usize = 2 * MAX_STENCIL;
/// One value per unknown of a point (the first 2n are used).
pub type Dofs = [f64; MAX_DOFS];

#[derive(Clone)]
pub struct Pattern {
    /// CSC column pointers and row indices over dofs 2a + c (node a, component c).
    pub col_ptr: Vec<u32>,
    pub row_idx: Vec<u32>,
    /// Position of each diagonal entry.
    diag: Vec<u32>,
}

impl Pattern {
    pub fn new(window: &Window, active_of_local: &[u32], n_active: usize, reach: i64) -> Pattern {
        let mut col_ptr = vec![0u32];
        let mut row_idx = Vec::new();
        let mut diag = vec![0u32; 2 * n_active];
        let [nx, ny] = window.shape;
        for j in 0..ny {
            for i in 0..nx {
                let a = active_of_local[i + nx * j];
                if a == u32::MAX {
                    continue;
                }
                let mut neighbours = Vec::with_capacity(((2 * reach + 1) * (2 * reach + 1)) as usize);
                for dj in -reach..=reach {
                    for di in -reach..=reach {
                        let (ii, jj) = (i as i64 + di, j as i64 + dj);
                        if ii < 0 || jj < 0 || ii >= nx as i64 || jj >= ny as i64 {
                            continue;
                        }
                        let b = active_of_local[ii as usize + nx * jj as usize];
                        if b != u32::MAX {
                            neighbours.push(b);
                        }
                    }
                }
                neighbours.sort_unstable();
                for c in 0..2u32 {
                    for &b in &neighbours {
                        for cb in 0..2u32 {
                            if b == a && cb == c {
                                diag[(2 * a + c) as usize] = row_idx.len() as u32;
                            }
                            row_idx.push(2 * b + cb);
                        }
                    }
                    col_ptr.push(row_idx.len() as u32);
                }
            }
        }
        Pattern { col_ptr, row_idx, diag }
    }

    pub fn n_dofs(&self) -> usize {
        self.col_ptr.len() - 1
    }

    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// Position of entry (row, col); both dofs must couple.
    fn slot(&self, row: u32, col: u32) -> u32 {
        let (s, e) = (self.col_ptr[col as usize] as usize, self.col_ptr[col as usize + 1] as usize);
        let k = self.row_idx[s..e].binary_search(&row).expect("dofs of one cell couple");
        (s + k) as u32
    }

    /// Slots of the block of one point's stencil nodes (`u32::MAX` when a
    /// node is inactive), in the block's order (module docs).
    pub fn point_slots(&self, nodes: &[u32]) -> Vec<u32> {
        let dofs = 2 * nodes.len();
        let mut slots = vec![u32::MAX; dofs * dofs];
        for (k, &a) in nodes.iter().enumerate() {
            for (l, &b) in nodes.iter().enumerate() {
                if a == u32::MAX || b == u32::MAX {
                    continue;
                }
                for c in 0..2 {
                    for d in 0..2 {
                        slots[(2 * k + c) * dofs + 2 * l + d] = self.slot(2 * a + c as u32, 2 * b + d as u32);
                    }
                }
            }
        }
        slots
    }

    /// Adds m_a/Δt² on the diagonal of node a.
    pub fn add_mass(&self, values: &mut [f64], mass: &[f64], dt: f64) {
        for (a, &m) in mass.iter().enumerate() {
            values[self.diag[2 * a] as usize] += m / (dt * dt);
            values[self.diag[2 * a + 1] as usize] += m / (dt * dt);
        }
    }
}

/// In-plane g_i = F_nᵀ ∇N_i(x_p^n) for the N stencil nodes of a point.
#[inline(always)]
pub fn pulled_gradients<const N: usize>(f_n: &Tensor2, grad: &[Vec2; MAX_STENCIL]) -> [Vec2; N] {
    std::array::from_fn(|k| {
        let d = grad[k];
        Vec2::new(f_n[(0, 0)] * d.x + f_n[(1, 0)] * d.y, f_n[(0, 1)] * d.x + f_n[(1, 1)] * d.y)
    })
}

/// Internal force of one point on its N nodes: f_int,i = −V⁰ Π g_i (DESIGN §1).
#[inline(always)]
pub fn point_internal_force<const N: usize>(pi: &Mat2, g: &[Vec2; N], vol0: f64) -> [Vec2; N] {
    std::array::from_fn(|k| {
        let gk = g[k];
        -vol0 * Vec2::new(pi[(0, 0)] * gk.x + pi[(0, 1)] * gk.y, pi[(1, 0)] * gk.x + pi[(1, 1)] * gk.y)
    })
}

/// Adds `scale` Gᵀ𝔸G, one point's stiffness over its N nodes, to the upper
/// triangle (columns ≥ rows) of `block`: K[(k,a),(l,b)] = Σ_{D,E} g_k,D 𝔸_aDbE g_l,E.
/// 𝔸 of a hyperelastic law has major symmetry, so K is symmetric and its
/// upper triangle is all of it (`mirror_upper`).
#[inline(always)]
pub fn add_point_stiffness<const N: usize>(a4: &[[f64; 4]; 4], g: &[Vec2; N], scale: f64, block: &mut [f64]) {
    let dofs = 2 * N;
    let block = &mut block[..dofs * dofs];
    // t[(a,D)][(l,b)] = Σ_E 𝔸_aDbE g_l,E
    let mut t = [[0.0; MAX_DOFS]; 4];
    for (r, tr) in t.iter_mut().enumerate() {
        for (l, gl) in g.iter().enumerate() {
            for b in 0..2 {
                tr[2 * l + b] = a4[r][2 * b] * gl.x + a4[r][2 * b + 1] * gl.y;
            }
        }
    }
    for (k, gk) in g.iter().enumerate() {
        for a in 0..2 {
            let i = 2 * k + a;
            for j in i..dofs {
                block[i * dofs + j] += scale * (gk.x * t[2 * a][j] + gk.y * t[2 * a + 1][j]);
            }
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

/// The nearest positive semi-definite matrix to a point's symmetric
/// stiffness over its `n` nodes: its eigendecomposition with negative
/// eigenvalues set to zero (Teran et al., *Robust quasistatic finite elements
/// and flesh simulation*, SCA 2005). A sum of such blocks plus M/Δt² is
/// positive definite, so the Newton direction it gives descends the
/// incremental potential.
pub fn project_positive(block: &mut [f64], n: usize) {
    macro_rules! project {
        ($m:literal) => {{
            let k = nalgebra::SMatrix::<f64, $m, $m>::from_row_slice(block);
            let k = (k + k.transpose()) * 0.5;
            let eigen = k.symmetric_eigen();
            if eigen.eigenvalues.iter().all(|&l| l >= 0.0) {
                return;
            }
            let clamped = eigen.eigenvalues.map(|l| l.max(0.0));
            let projected = eigen.eigenvectors
                * nalgebra::SMatrix::<f64, $m, $m>::from_diagonal(&clamped)
                * eigen.eigenvectors.transpose();
            for i in 0..$m {
                for j in 0..$m {
                    block[i * $m + j] = projected[(i, j)];
                }
            }
        }};
    }
    match n {
        4 => project!(8),
        9 => project!(18),
        _ => unreachable!("stencils have 4 or 9 nodes"),
    }
}

#[cfg(test)]
mod tests {
    use super::project_positive;

    /// A symmetric 8×8 block with eigenvalues −3, −1, 0.5, 1, …, 6 in a
    /// rotated basis: the projection keeps the positive part (the same
    /// matrix with −3, −1 set to 0, to round-off 1e-12 of its size) and
    /// leaves a positive semi-definite block exactly as it was.
    #[test]
    fn projection_clamps_the_negative_eigenvalues_only() {
        let eigenvalues = [-3.0, -1.0, 0.5, 1.0, 2.0, 3.0, 5.0, 6.0];
        let q = nalgebra::SMatrix::<f64, 8, 8>::from_fn(|i, j| ((i * 3 + j * 5) as f64 * 0.7).sin()).qr().q();
        let block = |l: &[f64; 8]| {
            let m = q * nalgebra::SMatrix::<f64, 8, 8>::from_diagonal(&nalgebra::SVector::from(*l)) * q.transpose();
            std::array::from_fn::<f64, 64, _>(|k| m[(k / 8, k % 8)])
        };
        let mut k8 = block(&eigenvalues);
        project_positive(&mut k8, 4);
        let expected = block(&eigenvalues.map(|l: f64| l.max(0.0)));
        let error = k8.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(error < 1e-12 * 6.0, "projection off by {error:e}");
        let positive = block(&eigenvalues.map(|l: f64| l.abs()));
        let mut unchanged = positive;
        project_positive(&mut unchanged, 4);
        assert_eq!(unchanged, positive);
    }
}
