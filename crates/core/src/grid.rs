//! The common background grid (paper §2, Fig. 1): one origin and one spacing
//! for every grain, so each grain's own grid is a window onto it and moving
//! data to the common grid is an index offset.

use nalgebra::Vector2;

pub type Vec2 = Vector2<f64>;

/// A 2×2 matrix (the affine velocity of APIC).
pub type Mat2 = nalgebra::Matrix2<f64>;

/// Integer coordinates of a node of the common grid.
pub type NodeIndex = [i64; 2];

/// The common grid: node (i, j) sits at `origin + h (i, j)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    pub origin: Vec2,
    /// Node spacing h (m).
    pub h: f64,
}

/// Bilinear shape functions of one point: the four nodes of its cell with
/// their weights N_i(x) and gradients ∇N_i(x).
#[derive(Debug, Clone, Copy)]
pub struct Stencil {
    pub nodes: [NodeIndex; 4],
    pub n: [f64; 4],
    pub grad: [Vec2; 4],
}

impl Grid {
    pub fn node_position(&self, node: NodeIndex) -> Vec2 {
        self.origin + Vec2::new(node[0] as f64, node[1] as f64) * self.h
    }

    /// The cell holding `x` (lower-left node) and the local coordinates in [0, 1)².
    fn cell_of(&self, x: &Vec2) -> (NodeIndex, [f64; 2]) {
        let s = (x - self.origin) / self.h;
        let c = [s.x.floor(), s.y.floor()];
        ([c[0] as i64, c[1] as i64], [s.x - c[0], s.y - c[1]])
    }

    /// Bilinear (four-node quadrangle) shape functions at `x`; nodes are in the
    /// order (0,0), (1,0), (0,1), (1,1) of the cell.
    pub fn stencil(&self, x: &Vec2) -> Stencil {
        let (c, [xi, eta]) = self.cell_of(x);
        let wx = [1.0 - xi, xi];
        let wy = [1.0 - eta, eta];
        let dx = [-1.0 / self.h, 1.0 / self.h];
        let mut st = Stencil { nodes: [[0; 2]; 4], n: [0.0; 4], grad: [Vec2::zeros(); 4] };
        for b in 0..2 {
            for a in 0..2 {
                let k = 2 * b + a;
                st.nodes[k] = [c[0] + a as i64, c[1] + b as i64];
                st.n[k] = wx[a] * wy[b];
                st.grad[k] = Vec2::new(dx[a] * wy[b], wx[a] * dx[b]);
            }
        }
        st
    }

    /// The inertia of the shape functions at `x`, D = Σ_i N_i(x) (x_i − x) ⊗ (x_i − x)
    /// (APIC, Jiang et al., *The affine particle-in-cell method*, ACM TOG 2015, §5):
    /// an affine velocity field v_p + C (y − x) transfers to the nodes with the
    /// point's affine velocity B = C D. Bilinear N give D = h² diag(ξ(1 − ξ), η(1 − η)),
    /// zero on a grid line, and N_i (x_i − x) = D ∇N_i, so that P2G never needs D⁻¹.
    pub fn affine_inertia(&self, x: &Vec2) -> Mat2 {
        let st = self.stencil(x);
        (0..4)
            .map(|k| {
                let d = self.node_position(st.nodes[k]) - x;
                d * d.transpose() * st.n[k]
            })
            .sum()
    }
}

/// A rectangular block of common-grid nodes: a grain's own grid for one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub lower: NodeIndex,
    pub shape: [usize; 2],
}

impl Window {
    /// The smallest window holding every node of the given stencils.
    pub fn enclosing<'a>(stencils: impl IntoIterator<Item = &'a Stencil>) -> Window {
        let (mut lo, mut hi) = ([i64::MAX; 2], [i64::MIN; 2]);
        for st in stencils {
            for node in &st.nodes {
                for d in 0..2 {
                    lo[d] = lo[d].min(node[d]);
                    hi[d] = hi[d].max(node[d]);
                }
            }
        }
        if lo[0] > hi[0] {
            return Window { lower: [0, 0], shape: [0, 0] };
        }
        Window { lower: lo, shape: [(hi[0] - lo[0] + 1) as usize, (hi[1] - lo[1] + 1) as usize] }
    }

    pub fn len(&self) -> usize {
        self.shape[0] * self.shape[1]
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Local (row-major in x) index of a common-grid node, if inside.
    pub fn local(&self, node: NodeIndex) -> Option<usize> {
        let i = node[0] - self.lower[0];
        let j = node[1] - self.lower[1];
        if i < 0 || j < 0 || i >= self.shape[0] as i64 || j >= self.shape[1] as i64 {
            return None;
        }
        Some(i as usize + self.shape[0] * j as usize)
    }

    /// Common-grid node of a local index.
    pub fn node(&self, local: usize) -> NodeIndex {
        [self.lower[0] + (local % self.shape[0]) as i64, self.lower[1] + (local / self.shape[0]) as i64]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bilinear shape functions are a partition of unity and reproduce linear
    /// fields exactly (Σ N_i x_i = x, Σ ∇N_i ⊗ x_i = I): round-off tolerance.
    #[test]
    fn shape_functions_reproduce_linear_fields() {
        let grid = Grid { origin: Vec2::new(-0.013, 0.002), h: 1.7e-3 };
        for x in [Vec2::new(0.0031, -0.0211), Vec2::new(-0.5, 0.25), Vec2::new(0.0, 0.0)] {
            let st = grid.stencil(&x);
            let sum_n: f64 = st.n.iter().sum();
            let mut xr = Vec2::zeros();
            let mut grad_x = nalgebra::Matrix2::<f64>::zeros();
            let mut sum_grad = Vec2::zeros();
            for k in 0..4 {
                let xi = grid.node_position(st.nodes[k]);
                xr += xi * st.n[k];
                grad_x += xi * st.grad[k].transpose();
                sum_grad += st.grad[k];
            }
            assert!((sum_n - 1.0).abs() < 1e-14);
            assert!((xr - x).norm() < 1e-13);
            assert!((grad_x - nalgebra::Matrix2::identity()).norm() < 1e-11);
            assert!(sum_grad.norm() < 1e-9);
        }
    }

    /// APIC's identity for bilinear shape functions, N_i (x_i − x) = D ∇N_i
    /// (`Grid::affine_inertia`), and D's closed form: round-off of sums of
    /// four terms of size h².
    #[test]
    fn affine_inertia_maps_shape_gradients_to_weighted_offsets() {
        let grid = Grid { origin: Vec2::new(-0.013, 0.002), h: 1.7e-3 };
        for x in [Vec2::new(0.0031, -0.0211), Vec2::new(-0.5, 0.25), Vec2::new(0.0, 0.0)] {
            let (st, d) = (grid.stencil(&x), grid.affine_inertia(&x));
            let s = (x - grid.origin) / grid.h;
            let (xi, eta) = (s.x - s.x.floor(), s.y - s.y.floor());
            let closed = Mat2::new(xi * (1.0 - xi), 0.0, 0.0, eta * (1.0 - eta)) * grid.h * grid.h;
            assert!((d - closed).norm() < 1e-12 * grid.h * grid.h, "D = {d} vs {closed}");
            for k in 0..4 {
                let offset = (grid.node_position(st.nodes[k]) - x) * st.n[k];
                assert!((offset - d * st.grad[k]).norm() < 1e-12 * grid.h, "node {k}");
            }
        }
    }

    #[test]
    fn window_round_trips_node_indices() {
        let w = Window { lower: [-3, 5], shape: [4, 3] };
        for local in 0..w.len() {
            assert_eq!(w.local(w.node(local)), Some(local));
        }
        assert_eq!(w.local([1, 5]), None);
        assert_eq!(w.local([-3, 8]), None);
    }
}
