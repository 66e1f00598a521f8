//! The common background grid (paper §2, Fig. 1): one origin, one spacing and
//! one kind of shape functions for every grain, so each grain's own grid is a
//! window onto it and moving data to the common grid is an index offset.

//!
//! Grid, stencils and windows are generic over the dimension D (2, plane
//! strain, which the implicit solver, contact and the step still assume; 3
//! for spheres): nodes are D integer coordinates, shape functions are tensor
//! products of D one-dimensional ones, and a stencil holds up to S of them
//! (S a parameter, since stable Rust cannot size an array 3^D: 9 in 2D, 27
//! in 3D).

/// A vector of D components (m, m/s, N, …).
pub type Vector<const D: usize> = nalgebra::SVector<f64, D>;
pub type Vec2 = Vector<2>;
pub type Vec3 = Vector<3>;

/// A D×D matrix (the affine velocity of APIC).
pub type Matrix<const D: usize> = nalgebra::SMatrix<f64, D, D>;
pub type Mat2 = Matrix<2>;

/// Integer coordinates of a node of the common grid.
pub type NodeIndex<const D: usize = 2> = [i64; D];

/// The shape functions N_i of the common grid (one choice for every grain).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ShapeFunctions {
    /// The paper's: bilinear on each cell (trilinear in 3D), 2^D nodes per
    /// point. ∇N jumps where a point crosses a cell edge.
    Bilinear,
    /// Tensor products of the quadratic B-spline (Steffen, Kirby & Berzins,
    /// *Analysis and reduction of quadrature errors in the material point
    /// method*, IJNME 76, 2008): C¹, 3^D nodes per point, so ∇N is
    /// continuous as points move through the grid. The scenario's default.
    #[default]
    QuadraticBSpline,
}

impl ShapeFunctions {
    /// How many nodes apart two nodes of one stencil can be, per direction.
    pub fn reach(self) -> i64 {
        match self {
            ShapeFunctions::Bilinear => 1,
            ShapeFunctions::QuadraticBSpline => 2,
        }
    }
}

/// The most nodes a point's shape functions reach in 2D (3 × 3, quadratic B-splines).
pub const MAX_STENCIL: usize = 9;
/// The same in 3D (3 × 3 × 3).
pub const MAX_STENCIL_3D: usize = 27;

/// The common grid: node (i, j[, k]) sits at `origin + h (i, j[, k])`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid<const D: usize = 2> {
    pub origin: Vector<D>,
    /// Node spacing h (m).
    pub h: f64,
    pub shape: ShapeFunctions,
}

/// The shape functions of one point: the `len` = w^D nodes it reaches, a
/// block of w per direction from `lowest` (`node`), with their weights N_i(x)
/// and gradients ∇N_i(x); the first `len` of the S entries are used.
#[derive(Debug, Clone, Copy)]
pub struct Stencil<const D: usize = 2, const S: usize = MAX_STENCIL> {
    pub len: usize,
    pub lowest: NodeIndex<D>,
    pub n: [f64; S],
    pub grad: [Vector<D>; S],
}

/// The k-th node of a stencil of `len` nodes from `lowest`, x fastest, then y, then z.
pub fn stencil_node<const D: usize>(lowest: NodeIndex<D>, len: usize, k: usize) -> NodeIndex<D> {
    let w = if len == 1 << D { 2 } else { 3 };
    let mut stride = 1;
    std::array::from_fn(|d| {
        let i = lowest[d] + ((k / stride) % w) as i64;
        stride *= w;
        i
    })
}

impl<const D: usize, const S: usize> Stencil<D, S> {
    /// The k-th node, x fastest from the lowest.
    pub fn node(&self, k: usize) -> NodeIndex<D> {
        stencil_node(self.lowest, self.len, k)
    }

    /// The highest node (the last).
    fn highest(&self) -> NodeIndex<D> {
        self.node(self.len - 1)
    }
}

impl<const D: usize> Grid<D> {
    /// A grid with bilinear shape functions (the paper's; `with_shape` picks another).
    pub fn new(origin: Vector<D>, h: f64) -> Grid<D> {
        Grid { origin, h, shape: ShapeFunctions::Bilinear }
    }

    pub fn with_shape(self, shape: ShapeFunctions) -> Grid<D> {
        Grid { shape, ..self }
    }

    pub fn node_position(&self, node: NodeIndex<D>) -> Vector<D> {
        self.origin + Vector::<D>::from_fn(|d, _| node[d] as f64) * self.h
    }

    /// The shape functions at `x` in a stencil of capacity S ≥ 3^D (`stencil`
    /// picks it for D = 2 and 3): nodes x fastest from the lowest.
    pub fn stencil_sized<const S: usize>(&self, x: &Vector<D>) -> Stencil<D, S> {
        let s = (x - self.origin) / self.h;
        match self.shape {
            ShapeFunctions::Bilinear => {
                // the cell holding x and its local coordinates in [0, 1)^D
                let c: [f64; D] = std::array::from_fn(|d| s[d].floor());
                let weights = |t: f64| ([1.0 - t, t], [-1.0 / self.h, 1.0 / self.h]);
                tensor_stencil(c.map(|c| c as i64), std::array::from_fn(|d| weights(s[d] - c[d])))
            }
            ShapeFunctions::QuadraticBSpline => {
                // nodes base, base + 1, base + 2 with base the node below x − h/2
                let c: [f64; D] = std::array::from_fn(|d| (s[d] - 0.5).floor());
                let weights = |t: f64| {
                    // t = s − base ∈ [0.5, 1.5): distances t, t − 1, 2 − t from the three nodes
                    let (a, b, c) = (1.5 - t, t - 1.0, t - 0.5);
                    ([0.5 * a * a, 0.75 - b * b, 0.5 * c * c], [-a / self.h, -2.0 * b / self.h, c / self.h])
                };
                tensor_stencil(c.map(|c| c as i64), std::array::from_fn(|d| weights(s[d] - c[d])))
            }
        }
    }

    /// The inertia of the shape functions at `x`, D = Σ_i N_i(x) (x_i − x) ⊗ (x_i − x)
    /// (APIC, Jiang et al., *The affine particle-in-cell method*, ACM TOG 2015, §5):
    /// an affine velocity field v_p + C (y − x) transfers to the nodes with the
    /// point's affine velocity B = C D. Bilinear N give D = h² diag(ξ(1 − ξ), η(1 − η)),
    /// zero on a grid line; quadratic B-splines D = h²/4 I.
    pub fn affine_inertia(&self, x: &Vector<D>) -> Matrix<D> {
        self.inertia_of(x, &self.stencil_sized::<MAX_STENCIL_3D>(x))
    }

    /// D = Σ_i N_i (x_i − x) ⊗ (x_i − x) of the shape functions `st` at `x`
    /// (`affine_inertia` for the grid's own; also for `restricted` ones).
    pub fn inertia_of<const S: usize>(&self, x: &Vector<D>, st: &Stencil<D, S>) -> Matrix<D> {
        (0..st.len)
            .map(|k| {
                let d = self.node_position(st.node(k)) - x;
                d * d.transpose() * st.n[k]
            })
            .sum()
    }

    /// The shape functions at `x` (whose full stencil is `st`) restricted to
    /// the nodes that `keep` flags, by moving least squares with the full
    /// shape functions as weights (Lancaster & Salkauskas, *Surfaces generated
    /// by moving least squares methods*, Math. Comp. 37, 1981; the gradient as
    /// in Belytschko, Lu & Gu, *Element-free Galerkin methods*, IJNME 37, 1994):
    /// with p(y) = [1, (y − x)/h] and M(y) = Σ_kept N_k(y) p_k p_kᵀ, p_k = p(x_k),
    ///
    ///   N'_k = N_k p_kᵀ M⁻¹ p(x),
    ///   ∇N'_k = ∇N_k p_kᵀ M⁻¹ e₀ − N_k p_kᵀ M⁻¹ (∂M) M⁻¹ e₀ + N_k p_kᵀ M⁻¹ ∂p,
    ///
    /// zero at the nodes dropped. Σ_k N'_k p_k = p(x) identically in x, so the
    /// restriction keeps the partition of unity and linear reproduction and,
    /// differentiated, Σ ∇N'_k = 0 and Σ x_k ⊗ ∇N'_k = I: mass, linear and
    /// angular momentum of the transfers and rigid motions stay exact. Over
    /// the full stencil of a quadratic B-spline M = diag(1, ¼, ¼) and
    /// Σ N_k p_k = e₀, so N' = N. The kept nodes must span linear fields
    /// (a 2 × 2 block of them does).
    ///
    /// In 3D p(y) = [1, (y − x)/h] has four entries. P = D + 1, the size of
    /// p (stable Rust cannot write D + 1 as a type; `Restrict` fixes it).
    pub fn restricted<const P: usize, const S: usize>(
        &self,
        x: &Vector<D>,
        st: &Stencil<D, S>,
        keep: &[bool],
    ) -> Stencil<D, S> {
        assert_eq!(P, D + 1, "p = [1, (y − x)/h] has D + 1 entries");
        type Square<const P: usize> = nalgebra::SMatrix<f64, P, P>;
        type Column<const P: usize> = nalgebra::SVector<f64, P>;
        let p: Vec<Column<P>> = (0..st.len)
            .map(|k| {
                let d = (self.node_position(st.node(k)) - x) / self.h;
                Column::<P>::from_fn(|i, _| if i == 0 { 1.0 } else { d[i - 1] })
            })
            .collect();
        let (mut m, mut dm) = (Square::<P>::zeros(), [Square::<P>::zeros(); D]);
        for k in (0..st.len).filter(|&k| keep[k]) {
            let pp = p[k] * p[k].transpose();
            m += pp * st.n[k];
            for (a, dm) in dm.iter_mut().enumerate() {
                *dm += pp * st.grad[k][a];
            }
        }
        let m_inv = m.try_inverse().expect("the kept nodes span linear fields");
        let c = m_inv.column(0).into_owned();
        // ∂_a (M⁻¹ p)(x) = −M⁻¹ (∂_a M) M⁻¹ e₀ + M⁻¹ e_{a+1} / h
        let dc: [Column<P>; D] = std::array::from_fn(|a| -(m_inv * (dm[a] * c)) + m_inv.column(a + 1) / self.h);
        let mut out = Stencil { n: [0.0; S], grad: [Vector::<D>::zeros(); S], ..*st };
        for k in (0..st.len).filter(|&k| keep[k]) {
            let pc = p[k].dot(&c);
            out.n[k] = st.n[k] * pc;
            out.grad[k] = st.grad[k] * pc + Vector::<D>::from_fn(|a, _| p[k].dot(&dc[a])) * st.n[k];
        }
        out
    }

    /// APIC's a_i = N_i D⁻¹ (x_i − x) for any stencil `st` at `x` whose shape
    /// functions reproduce linear fields, with D = Σ_i N_i (x_i − x) ⊗ (x_i − x)
    /// its own inertia: for the `restricted` shape functions, whose D is not
    /// the B-spline's h²/4 I. Σ_i N_i (x_i − x) = 0 makes Σ_i x_i × N_i B D⁻¹ (x_i − x)
    /// the affine spin of B, so P2G conserves angular momentum with them too.
    pub fn affine_weights_of<const S: usize>(&self, x: &Vector<D>, st: &Stencil<D, S>) -> [Vector<D>; S] {
        let offset = |k: usize| self.node_position(st.node(k)) - x;
        let d_inv = self.inertia_of(x, st).try_inverse().expect("shape functions that reproduce linear fields");
        std::array::from_fn(|k| if k < st.len { d_inv * offset(k) * st.n[k] } else { Vector::<D>::zeros() })
    }

    /// The vectors a_i with which APIC's P2G adds m_p B_p a_i to node i's
    /// momentum, a_i = N_i D⁻¹ (x_i − x). For bilinear N, N_i (x_i − x) = D ∇N_i,
    /// so a_i = ∇N_i and D⁻¹, singular on grid lines, is never formed.
    pub fn affine_weights<const S: usize>(&self, x: &Vector<D>, st: &Stencil<D, S>) -> [Vector<D>; S] {
        match self.shape {
            ShapeFunctions::Bilinear => st.grad,
            ShapeFunctions::QuadraticBSpline => {
                let scale = 4.0 / (self.h * self.h);
                std::array::from_fn(|k| {
                    if k < st.len {
                        (self.node_position(st.node(k)) - x) * (st.n[k] * scale)
                    } else {
                        Vector::<D>::zeros()
                    }
                })
            }
        }
    }
}

/// The moving-least-squares restriction (`Grid::restricted`) of a D-dimensional
/// grid, with its P = D + 1 fixed: what code generic over D calls.
pub trait Restrict<const D: usize, const S: usize> {
    fn restrict(&self, x: &Vector<D>, st: &Stencil<D, S>, keep: &[bool]) -> Stencil<D, S>;
}

impl<const S: usize> Restrict<2, S> for Grid<2> {
    fn restrict(&self, x: &Vec2, st: &Stencil<2, S>, keep: &[bool]) -> Stencil<2, S> {
        self.restricted::<3, S>(x, st, keep)
    }
}

impl<const S: usize> Restrict<3, S> for Grid<3> {
    fn restrict(&self, x: &Vec3, st: &Stencil<3, S>, keep: &[bool]) -> Stencil<3, S> {
        self.restricted::<4, S>(x, st, keep)
    }
}

impl Grid<3> {
    /// The shape functions at `x`: nodes x fastest, then y, then z, from the lowest.
    pub fn stencil(&self, x: &Vec3) -> Stencil<3, MAX_STENCIL_3D> {
        self.stencil_sized(x)
    }
}

impl Grid<2> {
    /// The shape functions at `x`: nodes in x-fastest order from the lowest.
    pub fn stencil(&self, x: &Vec2) -> Stencil {
        self.stencil_sized(x)
    }
}

/// The tensor-product stencil from the lowest node and each direction's M
/// weights and derivatives (nodes x fastest): N = Π_d w_d, and ∂N/∂x_d the same
/// product with w_d's derivative in place of w_d, multiplied in the order of d.
fn tensor_stencil<const D: usize, const M: usize, const S: usize>(
    lowest: NodeIndex<D>,
    weights: [([f64; M], [f64; M]); D],
) -> Stencil<D, S> {
    let len = M.pow(D as u32);
    assert!(len <= S, "a stencil of {len} nodes in one of capacity {S}");
    let mut st = Stencil { len, lowest, n: [0.0; S], grad: [Vector::<D>::zeros(); S] };
    for k in 0..len {
        let mut index = [0; D];
        let mut rest = k;
        for i in &mut index {
            (*i, rest) = (rest % M, rest / M);
        }
        st.n[k] = (0..D).fold(1.0, |p, d| p * weights[d].0[index[d]]);
        st.grad[k] = Vector::<D>::from_fn(|a, _| {
            (0..D).fold(1.0, |p, d| p * if d == a { weights[d].1[index[d]] } else { weights[d].0[index[d]] })
        });
    }
    st
}

/// A box of common-grid nodes: a grain's own grid for one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window<const D: usize = 2> {
    pub lower: NodeIndex<D>,
    pub shape: [usize; D],
}

impl<const D: usize> Window<D> {
    /// The smallest window holding every node of the given stencils.
    pub fn enclosing<'a, const S: usize>(stencils: impl IntoIterator<Item = &'a Stencil<D, S>>) -> Window<D> {
        let (mut lo, mut hi) = ([i64::MAX; D], [i64::MIN; D]);
        for st in stencils {
            let top = st.highest();
            for d in 0..D {
                lo[d] = lo[d].min(st.lowest[d]);
                hi[d] = hi[d].max(top[d]);
            }
        }
        if lo[0] > hi[0] {
            return Window { lower: [0; D], shape: [0; D] };
        }
        Window { lower: lo, shape: std::array::from_fn(|d| (hi[d] - lo[d] + 1) as usize) }
    }

    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether any node of the stencil lies in the window.
    pub fn meets<const S: usize>(&self, st: &Stencil<D, S>) -> bool {
        let top = st.highest();
        (0..D).all(|d| st.lowest[d] < self.lower[d] + self.shape[d] as i64 && top[d] >= self.lower[d])
    }

    /// Local index (x fastest) of a common-grid node, if inside.
    pub fn local(&self, node: NodeIndex<D>) -> Option<usize> {
        let (mut local, mut stride) = (0, 1);
        for d in 0..D {
            let i = node[d] - self.lower[d];
            if i < 0 || i >= self.shape[d] as i64 {
                return None;
            }
            local += i as usize * stride;
            stride *= self.shape[d];
        }
        Some(local)
    }

    /// Common-grid node of a local index.
    pub fn node(&self, local: usize) -> NodeIndex<D> {
        let mut rest = local;
        std::array::from_fn(|d| {
            let i = rest % self.shape[d];
            rest /= self.shape[d];
            self.lower[d] + i as i64
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHAPES: [ShapeFunctions; 2] = [ShapeFunctions::Bilinear, ShapeFunctions::QuadraticBSpline];
    const POINTS: [[f64; 2]; 4] = [[0.0031, -0.0211], [-0.5, 0.25], [0.0, 0.0], [-0.013 + 0.85e-3, 0.002]];

    /// Σ N_i = 1, Σ N_i x_i = x, Σ x_i ⊗ ∇N_i = I and |Σ ∇N_i| < `sum_grad`
    /// for the shape functions `st` at `x`: the round-off of sums of up to 27
    /// terms (N ~ 1, x_i ~ 1e-2, ∇N ~ 1/h).
    fn assert_reproduces_linear_fields<const D: usize, const S: usize>(
        grid: &Grid<D>,
        x: &Vector<D>,
        st: &Stencil<D, S>,
        sum_grad: f64,
        what: &str,
    ) {
        let (mut sum_n, mut xr, mut grad_x, mut sum) =
            (0.0, Vector::<D>::zeros(), Matrix::<D>::zeros(), Vector::<D>::zeros());
        for k in 0..st.len {
            let xi = grid.node_position(st.node(k));
            sum_n += st.n[k];
            xr += xi * st.n[k];
            grad_x += xi * st.grad[k].transpose();
            sum += st.grad[k];
        }
        assert!((sum_n - 1.0).abs() < 1e-14, "{what}: Σ N = {sum_n}");
        assert!((xr - x).norm() < 1e-13, "{what}: Σ N x off by {:e}", (xr - x).norm());
        assert!((grad_x - Matrix::<D>::identity()).norm() < 1e-11, "{what}: Σ x ⊗ ∇N = {grad_x}");
        assert!(sum.norm() < sum_grad, "{what}: Σ ∇N = {sum}");
    }

    /// The B-spline stencil at `x` restricted to the nodes `keep` flags
    /// (`Restrict`): N' = N over the whole stencil, N' and ∇N' vanish at the
    /// nodes dropped, the restriction reproduces linear fields (to the
    /// tolerances of `assert_reproduces_linear_fields`, Σ ∇N' to 1e-9/h), and
    /// ∇N' is the derivative of N' (central differences of step 1e-6 h with
    /// the same nodes kept: truncation ~1e-12 relative, round-off ~1e-10 of
    /// |∇N| ~ 1/h). `x` must not be near a stencil switch.
    fn assert_restriction_reproduces<const D: usize, const S: usize>(grid: &Grid<D>, x: Vector<D>, keep: &[bool; S])
    where
        Grid<D>: Restrict<D, S>,
    {
        let h = grid.h;
        let st: Stencil<D, S> = grid.stencil_sized(&x);
        let all = grid.restrict(&x, &st, &[true; S]);
        for k in 0..S {
            assert!((all.n[k] - st.n[k]).abs() < 1e-14 && (all.grad[k] - st.grad[k]).norm() < 1e-11 / h);
        }
        let r = grid.restrict(&x, &st, keep);
        for k in (0..S).filter(|&k| !keep[k]) {
            assert!(r.n[k] == 0.0 && r.grad[k] == Vector::<D>::zeros(), "node {k} is dropped");
        }
        assert_reproduces_linear_fields(grid, &x, &r, 1e-9 / h, "restricted");
        let delta = 1e-6 * h;
        for a in 0..D {
            let e = Vector::<D>::from_fn(|i, _| if i == a { delta } else { 0.0 });
            let (sp, sm): (Stencil<D, S>, Stencil<D, S>) = (grid.stencil_sized(&(x + e)), grid.stencil_sized(&(x - e)));
            assert_eq!((sp.lowest, sm.lowest), (st.lowest, st.lowest));
            let (rp, rm) = (grid.restrict(&(x + e), &sp, keep), grid.restrict(&(x - e), &sm, keep));
            for k in 0..S {
                let fd = (rp.n[k] - rm.n[k]) / (2.0 * delta);
                assert!((fd - r.grad[k][a]).abs() < 1e-8 / h, "node {k}, ∂{a}: {fd} vs {}", r.grad[k][a]);
            }
        }
    }

    /// `Window::meets` is whether any of a stencil's nodes is in the window
    /// (`Window::local`), for both kinds of stencils at points around and
    /// across a window's edges.
    #[test]
    fn a_window_meets_the_stencils_with_a_node_in_it() {
        let window = Window { lower: [2, -1], shape: [3, 2] };
        for shape in SHAPES {
            let grid = Grid::new(Vec2::zeros(), 1.0).with_shape(shape);
            for i in -8..16 {
                for j in -8..10 {
                    let st = grid.stencil(&Vec2::new(0.37 * i as f64, 0.41 * j as f64 - 1.0));
                    let any = (0..st.len).any(|k| window.local(st.node(k)).is_some());
                    assert_eq!(window.meets(&st), any, "{shape:?} stencil from {:?}", st.lowest);
                }
            }
        }
    }

    /// Both kinds of shape functions are a partition of unity and reproduce
    /// linear fields exactly (Σ N_i x_i = x, Σ ∇N_i ⊗ x_i = I), at cell
    /// centres and on grid lines too: round-off tolerance.
    #[test]
    fn shape_functions_reproduce_linear_fields() {
        for shape in SHAPES {
            let grid = Grid::new(Vec2::new(-0.013, 0.002), 1.7e-3).with_shape(shape);
            for x in POINTS.map(|[a, b]| Vec2::new(a, b)) {
                assert_reproduces_linear_fields(&grid, &x, &grid.stencil(&x), 1e-9, &format!("{shape:?}"));
            }
        }
    }

    /// The quadratic B-spline and its gradient are continuous where a point
    /// crosses from one stencil to the next (x − h/2 on a grid line), unlike
    /// the bilinear gradient: the field Σ N_i f_i of arbitrary nodal values
    /// and its gradient, just below and above the switch, agree to 1e-9 of
    /// their size (the step taken is 1e-12 h), while the bilinear gradient jumps.
    #[test]
    fn quadratic_b_spline_gradients_are_continuous() {
        let f = |node: NodeIndex| ((node[0] * 7 + node[1] * 3) as f64 * 0.37).sin();
        let field = |grid: &Grid, x: Vec2| {
            let st = grid.stencil(&x);
            (0..st.len)
                .fold((0.0, Vec2::zeros()), |(v, g), k| (v + st.n[k] * f(st.node(k)), g + st.grad[k] * f(st.node(k))))
        };
        let (h, eps) = (1.7e-3, 1e-12 * 1.7e-3);
        let spline = Grid::new(Vec2::zeros(), h).with_shape(ShapeFunctions::QuadraticBSpline);
        let switch = Vec2::new(2.5 * h, 0.3 * h);
        let (below, above) =
            (field(&spline, switch - Vec2::new(eps, 0.0)), field(&spline, switch + Vec2::new(eps, 0.0)));
        assert!((below.0 - above.0).abs() < 1e-9);
        assert!((below.1 - above.1).norm() < 1e-9 / h, "{} vs {}", below.1, above.1);
        let bilinear = Grid::new(Vec2::zeros(), h);
        let line = Vec2::new(2.0 * h, 0.3 * h);
        let (below, above) =
            (field(&bilinear, line - Vec2::new(eps, 0.0)), field(&bilinear, line + Vec2::new(eps, 0.0)));
        assert!((below.1 - above.1).norm() > 0.1 / h);
    }

    /// APIC's weights: a_i = N_i D⁻¹ (x_i − x) reproduce D a_i = N_i (x_i − x) for
    /// both shapes (for bilinear N, a_i = ∇N_i), and D has its closed form
    /// (bilinear h² diag(ξ(1 − ξ), η(1 − η)); quadratic B-spline h²/4 I):
    /// round-off of sums of nine terms of size h².
    #[test]
    fn affine_weights_map_to_weighted_offsets() {
        for shape in SHAPES {
            let grid = Grid::new(Vec2::new(-0.013, 0.002), 1.7e-3).with_shape(shape);
            for x in POINTS[..3].iter().map(|&[a, b]| Vec2::new(a, b)) {
                let (st, d) = (grid.stencil(&x), grid.affine_inertia(&x));
                let s = (x - grid.origin) / grid.h;
                let (xi, eta) = (s.x - s.x.floor(), s.y - s.y.floor());
                let closed = match shape {
                    ShapeFunctions::Bilinear => Mat2::new(xi * (1.0 - xi), 0.0, 0.0, eta * (1.0 - eta)),
                    ShapeFunctions::QuadraticBSpline => Mat2::identity() * 0.25,
                } * grid.h
                    * grid.h;
                assert!((d - closed).norm() < 1e-12 * grid.h * grid.h, "{shape:?}: D = {d} vs {closed}");
                let a = grid.affine_weights(&x, &st);
                for k in 0..st.len {
                    let offset = (grid.node_position(st.node(k)) - x) * st.n[k];
                    assert!((offset - d * a[k]).norm() < 1e-12 * grid.h, "{shape:?} node {k}");
                }
            }
        }
    }

    /// Shape functions restricted to part of a quadratic B-spline stencil
    /// (its top row dropped, as beyond a grain's surface, or its top row and
    /// right column) keep the partition of unity and linear reproduction, and
    /// their gradient is the derivative of N' (central differences of step
    /// 1e-6 h with the same nodes kept: truncation ~1e-12 relative, round-off
    /// ~1e-10 of |∇N| ~ 1/h); over the whole stencil N' = N. Round-off
    /// tolerances as in `shape_functions_reproduce_linear_fields`.
    #[test]
    fn restricted_shape_functions_reproduce_linear_fields() {
        let (h, origin) = (1.7e-3, Vec2::new(-0.013, 0.002));
        let grid = Grid::new(origin, h).with_shape(ShapeFunctions::QuadraticBSpline);
        let top_row: [bool; 9] = std::array::from_fn(|k| k < 6);
        let top_and_right: [bool; 9] = std::array::from_fn(|k| k < 6 && k % 3 != 2);
        // points just above a half-cell line, where the top row carries N = ε²/2, and inside a cell
        for s in [[3.3, 2.5031], [0.51, 0.5002], [4.2, 7.9]] {
            for keep in [top_row, top_and_right] {
                assert_restriction_reproduces(&grid, origin + Vec2::from(s) * h, &keep);
            }
        }
    }

    #[test]
    fn shape_functions_reproduce_linear_fields_in_3d() {
        for shape in SHAPES {
            let grid = Grid::new(Vec3::new(-0.013, 0.002, 0.0071), 1.7e-3).with_shape(shape);
            let points =
                [[0.0031, -0.0211, 0.004], [-0.5, 0.25, 0.125], [0.0, 0.0, 0.0], [-0.013 + 0.85e-3, 0.002, 0.0071]];
            for x in points.map(|[a, b, c]| Vec3::new(a, b, c)) {
                let st = grid.stencil(&x);
                assert_eq!(st.len, if shape == ShapeFunctions::Bilinear { 8 } else { 27 });
                assert_reproduces_linear_fields(&grid, &x, &st, 1e-9, &format!("{shape:?}"));
            }
        }
    }

    /// A 3D stencil is the tensor product of the 1D shape functions: each
    /// node's weight is w(s_x − i) w(s_y − j) w(s_z − k) in grid units, with
    /// w the hat or the quadratic B-spline written out here, and the nodes
    /// run x fastest from the lowest; exact to round-off. The B-spline's
    /// gradient stays continuous where z crosses a stencil switch, as in 2D
    /// (`quadratic_b_spline_gradients_are_continuous`).
    #[test]
    fn a_3d_stencil_is_the_product_of_its_directions() {
        let hat = |r: f64| (1.0 - r.abs()).max(0.0);
        let spline = |r: f64| match r.abs() {
            r if r < 0.5 => 0.75 - r * r,
            r if r < 1.5 => 0.5 * (1.5 - r) * (1.5 - r),
            _ => 0.0,
        };
        let h = 1.7e-3;
        let s = [3.31, 0.77, 5.62];
        for (shape, w) in
            [(ShapeFunctions::Bilinear, hat as fn(f64) -> f64), (ShapeFunctions::QuadraticBSpline, spline)]
        {
            let grid = Grid::new(Vec3::zeros(), h).with_shape(shape);
            let st = grid.stencil(&(Vec3::from(s) * h));
            let width: usize = if shape == ShapeFunctions::Bilinear { 2 } else { 3 };
            for k in 0..st.len {
                let node = st.node(k);
                assert_eq!(node, std::array::from_fn(|d| st.lowest[d] + ((k / width.pow(d as u32)) % width) as i64));
                let expected: f64 = (0..3).map(|d| w(s[d] - node[d] as f64)).product();
                assert!((st.n[k] - expected).abs() < 1e-15, "{shape:?} node {node:?}: {} vs {expected}", st.n[k]);
            }
        }
        let f = |node: NodeIndex<3>| ((node[0] * 7 + node[1] * 3 - node[2] * 5) as f64 * 0.37).sin();
        let grid = Grid::new(Vec3::zeros(), h).with_shape(ShapeFunctions::QuadraticBSpline);
        let gradient = |x: Vec3| {
            let st = grid.stencil(&x);
            (0..st.len).fold(Vec3::zeros(), |g, k| g + st.grad[k] * f(st.node(k)))
        };
        let (switch, eps) = (Vec3::new(0.3 * h, 1.1 * h, 2.5 * h), Vec3::new(0.0, 0.0, 1e-12 * h));
        assert_ne!(grid.stencil(&(switch - eps)).lowest, grid.stencil(&(switch + eps)).lowest);
        assert!((gradient(switch - eps) - gradient(switch + eps)).norm() < 1e-9 / h);
    }

    /// 3D windows: local and node indices round-trip, and `meets` is whether
    /// any of a stencil's nodes is in the window, as in 2D.
    #[test]
    fn windows_in_3d() {
        let window = Window { lower: [2, -1, 0], shape: [3, 2, 4] };
        for local in 0..window.len() {
            assert_eq!(window.local(window.node(local)), Some(local));
        }
        assert_eq!(window.local([2, -1, 4]), None);
        for shape in SHAPES {
            let grid = Grid::new(Vec3::zeros(), 1.0).with_shape(shape);
            for i in -4..10 {
                for k in -3..8 {
                    let st = grid.stencil(&Vec3::new(0.37 * i as f64, 0.41 * k as f64 - 1.0, 0.53 * k as f64));
                    let any = (0..st.len).any(|n| window.local(st.node(n)).is_some());
                    assert_eq!(window.meets(&st), any, "{shape:?} stencil from {:?}", st.lowest);
                }
            }
        }
    }

    /// The same in 3D: a quadratic B-spline stencil of 27 nodes with its top
    /// layer dropped (z), or its top layer and the x-highest column, keeps the
    /// partition of unity and linear reproduction, and ∇N' is the derivative
    /// of N' (central differences as in 2D); over the whole stencil N' = N.
    #[test]
    fn restricted_shape_functions_reproduce_linear_fields_in_3d() {
        let (h, origin) = (1.7e-3, Vec3::new(-0.013, 0.002, 0.004));
        let grid = Grid::new(origin, h).with_shape(ShapeFunctions::QuadraticBSpline);
        let top: [bool; 27] = std::array::from_fn(|k| k < 18);
        let top_and_side: [bool; 27] = std::array::from_fn(|k| k < 18 && k % 3 != 2);
        for s in [[3.3, 2.6, 2.5031], [0.51, 4.4, 0.5002], [4.2, 7.9, 1.3]] {
            for keep in [top, top_and_side] {
                assert_restriction_reproduces(&grid, origin + Vec3::from(s) * h, &keep);
            }
        }
    }

    #[test]
    fn affine_weights_map_to_weighted_offsets_in_3d() {
        for shape in SHAPES {
            let grid = Grid::new(Vec3::new(-0.013, 0.002, 0.003), 1.7e-3).with_shape(shape);
            let x = Vec3::new(0.0031, -0.0211, 0.0077);
            let (st, d) = (grid.stencil(&x), grid.affine_inertia(&x));
            let s = (x - grid.origin) / grid.h;
            let closed = match shape {
                ShapeFunctions::Bilinear => {
                    Matrix::<3>::from_diagonal(&s.map(|t| (t - t.floor()) * (1.0 - (t - t.floor()))))
                }
                ShapeFunctions::QuadraticBSpline => Matrix::<3>::identity() * 0.25,
            } * grid.h
                * grid.h;
            assert!((d - closed).norm() < 1e-12 * grid.h * grid.h, "{shape:?}: D = {d} vs {closed}");
            let a = grid.affine_weights(&x, &st);
            for k in 0..st.len {
                let offset = (grid.node_position(st.node(k)) - x) * st.n[k];
                assert!((offset - d * a[k]).norm() < 1e-12 * grid.h, "{shape:?} node {k}");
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
