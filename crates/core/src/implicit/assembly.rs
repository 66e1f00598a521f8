//! Sparsity pattern of a grain's tangent and its assembly (Appendix A):
//! K = M/Δt² + Σ_p V⁰_p Gᵀ 𝔸̃ G, with 𝔸̃ the tangent ∂Π/∂F pushed by F_n.
//!
//! Two nodes couple when they share a cell, so each node's column holds its
//! active neighbours in the 3×3 block around it. The pattern stores both
//! triangles (Cholesky reads the lower one; the LU fallback needs both).

use crate::grid::{Vec2, Window};
use crate::material::{ij, Tensor2, Tensor4};

pub struct Pattern {
    /// CSC column pointers and row indices over dofs 2a + c (node a, component c).
    pub col_ptr: Vec<u32>,
    pub row_idx: Vec<u32>,
    /// Position of each diagonal entry.
    diag: Vec<u32>,
}

impl Pattern {
    pub fn new(window: &Window, active_of_local: &[u32], n_active: usize) -> Pattern {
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
                let mut neighbours = Vec::with_capacity(9);
                for dj in -1i64..=1 {
                    for di in -1i64..=1 {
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

    /// Slots of the 8×8 block of one point's four nodes (`u32::MAX` when a
    /// node is inactive), indexed [(2k + c) * 8 + (2l + d)] for rows (k, c), columns (l, d).
    pub fn point_slots(&self, nodes: &[u32; 4]) -> [u32; 64] {
        let mut slots = [u32::MAX; 64];
        for (k, &a) in nodes.iter().enumerate() {
            for (l, &b) in nodes.iter().enumerate() {
                if a == u32::MAX || b == u32::MAX {
                    continue;
                }
                for c in 0..2 {
                    for d in 0..2 {
                        slots[(2 * k + c) * 8 + 2 * l + d] = self.slot(2 * a + c as u32, 2 * b + d as u32);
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

/// In-plane g_i = F_nᵀ ∇N_i(x_p^n) for the four nodes of a point.
pub fn pulled_gradients(f_n: &Tensor2, grad: &[Vec2; 4]) -> [Vec2; 4] {
    std::array::from_fn(|k| {
        let g = grad[k];
        Vec2::new(f_n[(0, 0)] * g.x + f_n[(1, 0)] * g.y, f_n[(0, 1)] * g.x + f_n[(1, 1)] * g.y)
    })
}

/// Internal force of one point on its nodes: f_int,i = −V⁰ Π g_i (DESIGN §1).
pub fn point_internal_force(pi: &Tensor2, g: &[Vec2; 4], vol0: f64) -> [Vec2; 4] {
    std::array::from_fn(|k| {
        let gk = g[k];
        -vol0 * Vec2::new(pi[(0, 0)] * gk.x + pi[(0, 1)] * gk.y, pi[(1, 0)] * gk.x + pi[(1, 1)] * gk.y)
    })
}

/// Stiffness block of one point: K[(k,a),(l,b)] = V⁰ Σ_{D,E} g_k,D 𝔸_aDbE g_l,E.
pub fn point_stiffness(a4: &Tensor4, g: &[Vec2; 4], vol0: f64) -> [f64; 64] {
    // t[(a,D)][(l,b)] = Σ_E 𝔸_aDbE g_l,E
    let mut t = [[0.0; 8]; 4];
    for a in 0..2 {
        for d in 0..2 {
            for l in 0..4 {
                for b in 0..2 {
                    t[2 * a + d][2 * l + b] = a4[(ij(a, d), ij(b, 0))] * g[l].x + a4[(ij(a, d), ij(b, 1))] * g[l].y;
                }
            }
        }
    }
    let mut k8 = [0.0; 64];
    for k in 0..4 {
        for a in 0..2 {
            let row = &mut k8[(2 * k + a) * 8..(2 * k + a) * 8 + 8];
            for (col, v) in row.iter_mut().enumerate() {
                *v = vol0 * (g[k].x * t[2 * a][col] + g[k].y * t[2 * a + 1][col]);
            }
        }
    }
    k8
}

/// Internal force of one point for a general ∂F/∂u (`b`, rows (a, D) =
/// 2a + D, columns (k, c) = 2k + c): f_kc = −V⁰ Σ Π_aD b[aD][kc].
pub fn point_force(pi: &Tensor2, b: &[[f64; 8]; 4], vol0: f64) -> [Vec2; 4] {
    let mut force = [Vec2::zeros(); 4];
    for col in 0..8 {
        let f: f64 = (0..4).map(|r| pi[(r / 2, r % 2)] * b[r][col]).sum();
        force[col / 2][col % 2] = -vol0 * f;
    }
    force
}

/// Stiffness of one point for a general ∂F/∂u (`b` as in `point_force`):
/// K[(k,c),(l,e)] = V⁰ Σ b[aD][kc] 𝔸_aDbE b[bE][le].
pub fn point_stiffness_of(a4: &Tensor4, b: &[[f64; 8]; 4], vol0: f64) -> [f64; 64] {
    let row = |r: usize| ij(r / 2, r % 2);
    // ab[r][le] = Σ_s 𝔸[r, s] b[s][le]
    let mut ab = [[0.0; 8]; 4];
    for r in 0..4 {
        for col in 0..8 {
            ab[r][col] = (0..4).map(|s| a4[(row(r), row(s))] * b[s][col]).sum();
        }
    }
    let mut k8 = [0.0; 64];
    for i in 0..8 {
        for j in 0..8 {
            k8[i * 8 + j] = vol0 * (0..4).map(|r| b[r][i] * ab[r][j]).sum::<f64>();
        }
    }
    k8
}

/// The nearest positive semi-definite matrix to a point's symmetric 8×8
/// stiffness: its eigendecomposition with negative eigenvalues set to zero
/// (Teran et al., *Robust quasistatic finite elements and flesh simulation*,
/// SCA 2005). A sum of such blocks plus M/Δt² is positive definite, so the
/// Newton direction it gives descends the incremental potential.
pub fn project_positive(k8: &mut [f64; 64]) {
    let k = nalgebra::SMatrix::<f64, 8, 8>::from_row_slice(k8);
    let k = (k + k.transpose()) * 0.5;
    let eigen = k.symmetric_eigen();
    if eigen.eigenvalues.iter().all(|&l| l >= 0.0) {
        return;
    }
    let clamped = eigen.eigenvalues.map(|l| l.max(0.0));
    let projected =
        eigen.eigenvectors * nalgebra::SMatrix::<f64, 8, 8>::from_diagonal(&clamped) * eigen.eigenvectors.transpose();
    for i in 0..8 {
        for j in 0..8 {
            k8[i * 8 + j] = projected[(i, j)];
        }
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
        project_positive(&mut k8);
        let expected = block(&eigenvalues.map(|l: f64| l.max(0.0)));
        let error = k8.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(error < 1e-12 * 6.0, "projection off by {error:e}");
        let positive = block(&eigenvalues.map(|l: f64| l.abs()));
        let mut unchanged = positive;
        project_positive(&mut unchanged);
        assert_eq!(unchanged, positive);
    }
}
