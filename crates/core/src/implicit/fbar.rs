//! F-bar kinematics against volumetric locking (the incremental, cell-averaged
//! form used for implicit MPM by Coombs, Charlton, Cortis & Augarde, Comput.
//! Methods Appl. Mech. Eng. 333, 2018): within each grid cell the volume
//! change of the step is replaced by its average over the cell's points,
//!
//!   ΔF̄_p = (ΔJ̄_c / ΔJ_p)^{1/2} ΔF_p,   ΔJ̄_c = Σ_{q∈c} V_q^n ΔJ_q / Σ_{q∈c} V_q^n,
//!
//! (exponent 1/2: the in-plane part of a plane-strain F), and F_{n+1} = ΔF̄ F_n.
//! A nearly incompressible grain then has one volume constraint per cell
//! instead of one per point.

use super::assembly::Dofs;
use crate::grid::{Mat2, Vec2};
use crate::material::Tensor2;

/// How a point's F follows the nodal displacement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kinematics {
    /// F_{n+1} = (I + Σ u_i ⊗ ∇N_i) F_n.
    Standard,
    /// Cell-averaged volume change (module docs).
    FBar,
}

/// The volume weights V_q^n / Σ V^n of the points in their cells (the cell
/// of each point is `GrainSystem`'s).
pub struct Cells {
    pub weight: Vec<f64>,
    pub count: usize,
}

impl Cells {
    /// The weights of the points in their cells (`cell_of_point`, of `count` cells).
    pub fn new(cell_of_point: &[usize], count: usize, volumes: &[f64]) -> Cells {
        let mut total = vec![0.0; count];
        for (p, &c) in cell_of_point.iter().enumerate() {
            total[c] += volumes[p];
        }
        let weight = cell_of_point.iter().enumerate().map(|(p, &c)| volumes[p] / total[c]).collect();
        Cells { weight, count }
    }

    /// ΔJ̄ of every cell from the points' ΔJ.
    pub fn mean(&self, cell_of_point: &[usize], dj: &[f64]) -> Vec<f64> {
        let mut m = vec![0.0; self.count];
        for (p, &c) in cell_of_point.iter().enumerate() {
            m[c] += self.weight[p] * dj[p];
        }
        m
    }
}

/// h_q[k, b] = ∂ ln ΔJ_q / ∂u_kb = Σ_B (ΔF_q⁻¹)_Bb ∇N_k,B(x_q), in-plane,
/// for the `grad.len()` nodes of the point's stencil, into `h`.
#[inline(always)]
pub fn log_jacobian_gradient(finc: &Tensor2, grad: &[Vec2], h: &mut [f64]) {
    let det = finc[(0, 0)] * finc[(1, 1)] - finc[(0, 1)] * finc[(1, 0)];
    let inv = [[finc[(1, 1)] / det, -finc[(0, 1)] / det], [-finc[(1, 0)] / det, finc[(0, 0)] / det]];
    for (k, g) in grad.iter().enumerate() {
        for b in 0..2 {
            h[2 * k + b] = inv[0][b] * g.x + inv[1][b] * g.y;
        }
    }
}

/// ∂F_{n+1,aD}/∂u_kb of one point under F-bar, into `b` as rows (a, D) = 2a + D
/// of columns (k, b) = 2k + b (row-major, 2n columns):
/// β δ_ab g_k,D + F_{n+1,aD} ½ (H̄_kb/ΔJ̄ − h_p,kb), with g_k = F_nᵀ ∇N_k,
/// β = (ΔJ̄/ΔJ_p)^{1/2} and H̄ = ∂ΔJ̄/∂u.
#[inline(always)]
pub fn deformation_gradient_derivative<const N: usize>(
    beta: f64,
    g: &[Vec2; N],
    f_new: &Tensor2,
    (h_bar, dj_bar): (&[f64], f64),
    h_p: &[f64],
    b: &mut [f64],
) {
    let dofs = 2 * N;
    let b = &mut b[..4 * dofs];
    let (h_bar, h_p) = (&h_bar[..dofs], &h_p[..dofs]);
    // 2 ∂ ln β/∂u per column
    let dlog: Dofs = std::array::from_fn(|col| if col < dofs { h_bar[col] / dj_bar - h_p[col] } else { 0.0 });
    for a in 0..2 {
        for d in 0..2 {
            let half_f = f_new[(a, d)] * 0.5;
            for k in 0..N {
                for c in 0..2 {
                    let col = 2 * k + c;
                    let mut v = half_f * dlog[col];
                    if a == c {
                        v += beta * g[k][d];
                    }
                    b[(2 * a + d) * dofs + col] = v;
                }
            }
        }
    }
}

/// Ḡ_c[kb, le] = ∂H̄_kb/∂u_le = Σ_q w_q ΔJ_q (h_q,kb h_q,le − h_q,ke h_q,lb),
/// one point's contribution (weight `w` = w_q ΔJ_q) over its N nodes, a
/// block of (2N)² (`assembly` module docs).
#[inline(always)]
pub fn add_jacobian_hessian<const N: usize>(g_bar: &mut [f64], h: &[f64], w: f64) {
    let dofs = 2 * N;
    let (g_bar, h) = (&mut g_bar[..dofs * dofs], &h[..dofs]);
    for i in 0..dofs {
        for j in 0..dofs {
            let (k, b, l, e) = (i / 2, i % 2, j / 2, j % 2);
            g_bar[i * dofs + j] += w * (h[i] * h[j] - h[2 * k + e] * h[2 * l + b]);
        }
    }
}

/// The stiffness from the curvature of the F-bar map, V⁰ Π : ∂²F/∂u∂u, with
/// F = β Φ (Φ = ΔF F_n linear in u), ln β = ½(ln ΔJ̄ − ln ΔJ_p) and
/// γ = ∂ ln β/∂u:
///   Π:∂²F/∂u_i∂u_j = (γ_i γ_j + ∂γ_i/∂u_j) Π:F + β γ_i (Π g_l)_e + β γ_j (Π g_k)_b,
///   ∂γ_i/∂u_j = ½(Ḡ_ij/ΔJ̄ − H̄_i H̄_j/ΔJ̄² + h_p,ke h_p,lb),
/// for i = (k, b), j = (l, e), added to `block`. Standard kinematics has no
/// such term (F is linear in u there); with it the F-bar tangent is consistent.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn add_geometric_stiffness<const N: usize>(
    block: &mut [f64],
    pi: &Mat2,
    f_new: &Tensor2,
    beta: f64,
    g: &[Vec2; N],
    h_p: &[f64],
    h_bar: &[f64],
    g_bar: &[f64],
    dj_bar: f64,
    vol0: f64,
) {
    let dofs = 2 * N;
    let (block, g_bar) = (&mut block[..dofs * dofs], &g_bar[..dofs * dofs]);
    let (h_p, h_bar) = (&h_p[..dofs], &h_bar[..dofs]);
    let pi_f: f64 = (0..2).flat_map(|a| (0..2).map(move |d| (a, d))).map(|(a, d)| pi[(a, d)] * f_new[(a, d)]).sum();
    let gamma: Dofs = std::array::from_fn(|i| if i < dofs { 0.5 * (h_bar[i] / dj_bar - h_p[i]) } else { 0.0 });
    // (Π g_k)_b for every (k, b)
    let pg: Dofs =
        std::array::from_fn(|i| if i < dofs { pi[(i % 2, 0)] * g[i / 2].x + pi[(i % 2, 1)] * g[i / 2].y } else { 0.0 });
    for i in 0..dofs {
        for j in 0..dofs {
            let (k, b, l, e) = (i / 2, i % 2, j / 2, j % 2);
            let dgamma = 0.5
                * (g_bar[i * dofs + j] / dj_bar - h_bar[i] * h_bar[j] / (dj_bar * dj_bar)
                    + h_p[2 * k + e] * h_p[2 * l + b]);
            block[i * dofs + j] +=
                vol0 * ((gamma[i] * gamma[j] + dgamma) * pi_f + beta * (gamma[i] * pg[j] + gamma[j] * pg[i]));
        }
    }
}
