//! F-bar kinematics against volumetric locking (the incremental, cell-averaged
//! form used for implicit MPM by Coombs, Charlton, Cortis & Augarde, Comput.
//! Methods Appl. Mech. Eng. 333, 2018): within each grid cell the volume
//! change of the step is replaced by its average over the cell's points,
//!
//!   ΔF̄_p = (ΔJ̄_c / ΔJ_p)^{1/D} ΔF_p,   ΔJ̄_c = Σ_{q∈c} V_q^n ΔJ_q / Σ_{q∈c} V_q^n,
//!
//! (exponent 1/2 in 2D: the in-plane part of a plane-strain F), and
//! F_{n+1} = ΔF̄ F_n (`GrainSystem::deformations`).
//! A nearly incompressible grain then has one volume constraint per cell
//! instead of one per point.

use super::assembly::{add_pair_blocks, by_column, by_row, gradient_factors, products, products_from, tangent_blocks};
use crate::dimension::{Dimension, Space};
use crate::grid::{Matrix, Vector};
use crate::material::{PointResponse, Tensor2};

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

/// h_q[k, b] = ∂ ln ΔJ_q / ∂u_kb = Σ_B (ΔF_q⁻¹)_Bb ∇N_k,B(x_q), over the
/// D × D block of ΔF, for the `grad.len()` nodes of the point's stencil,
/// into `h`.
#[inline(always)]
pub fn log_jacobian_gradient<const D: usize>(finc: &Tensor2, grad: &[Vector<D>], h: &mut [f64]) {
    let inv: Matrix<D> = if D == 2 {
        let det = finc[(0, 0)] * finc[(1, 1)] - finc[(0, 1)] * finc[(1, 0)];
        let inv = [[finc[(1, 1)] / det, -finc[(0, 1)] / det], [-finc[(1, 0)] / det, finc[(0, 0)] / det]];
        Matrix::<D>::from_fn(|r, c| inv[r][c])
    } else {
        let block: Matrix<D> = finc.fixed_view::<D, D>(0, 0).into_owned();
        block.try_inverse().unwrap_or_else(|| Matrix::<D>::from_element(f64::NAN))
    };
    for (k, g) in grad.iter().enumerate() {
        for b in 0..D {
            h[D * k + b] = (1..D).fold(inv[(0, b)] * g[0], |s, c| s + inv[(c, b)] * g[c]);
        }
    }
}

/// γ = ∂ ln β/∂u = (H̄/ΔJ̄ − h_p)/D of one point, with β = (ΔJ̄/ΔJ_p)^{1/D}
/// and H̄ = ∂ΔJ̄/∂u of its cell. The F-bar F_{n+1} = β ΔF F_n then has
/// ∂F_aJ/∂u_kc = γ_kc F_aJ + β δ_ac g_k,J, g_k = F_nᵀ ∇N_k.
#[inline(always)]
pub fn log_beta_gradient<const D: usize, const N: usize>(
    h_bar: &[f64],
    dj_bar: f64,
    h_p: &[f64],
) -> <Space<D> as Dimension<D>>::Dofs
where
    Space<D>: Dimension<D>,
{
    let (h_bar, h_p, share) = (&h_bar[..D * N], &h_p[..D * N], share::<D>());
    // A loop, not `array::from_fn`, which the compiler keeps out of line here
    // (a call per point and iterate).
    let mut gamma = <Space<D> as Dimension<D>>::ZERO_DOFS;
    let g = gamma.as_mut();
    for i in 0..D * N {
        g[i] = share * (h_bar[i] / dj_bar - h_p[i]);
    }
    gamma
}

/// (Π g_k)_c for every unknown (k, c) of a point.
#[inline(always)]
pub fn stress_on_gradients<const D: usize, const N: usize>(
    pi: &Matrix<D>,
    g: &[Vector<D>; N],
) -> <Space<D> as Dimension<D>>::Dofs
where
    Space<D>: Dimension<D>,
{
    let mut pg = <Space<D> as Dimension<D>>::ZERO_DOFS;
    let out = pg.as_mut();
    for k in 0..N {
        for c in 0..D {
            out[D * k + c] = (1..D).fold(pi[(c, 0)] * g[k][0], |s, b| s + pi[(c, b)] * g[k][b]);
        }
    }
    pg
}

/// Π : F over the D × D components.
#[inline(always)]
pub fn stress_power<const D: usize>(pi: &Matrix<D>, f_new: &Tensor2) -> f64 {
    (1..D * D).fold(pi[(0, 0)] * f_new[(0, 0)], |s, r| s + pi[(r / D, r % D)] * f_new[(r / D, r % D)])
}

/// Internal force of one point on its N nodes under F-bar,
/// f_kc = −V⁰ Π : ∂F/∂u_kc = −V⁰ (Π:F γ_kc + β (Π g_k)_c).
#[inline(always)]
pub fn point_force<const D: usize, const N: usize>(
    pi: &Matrix<D>,
    f_new: &Tensor2,
    beta: f64,
    g: &[Vector<D>; N],
    gamma: &[f64],
    vol0: f64,
) -> [Vector<D>; N]
where
    Space<D>: Dimension<D>,
{
    let (pi_f, pg) = (stress_power(pi, f_new), stress_on_gradients(pi, g));
    let pg = pg.as_ref();
    std::array::from_fn(|k| -vol0 * Vector::<D>::from_fn(|c, _| pi_f * gamma[D * k + c] + beta * pg[D * k + c]))
}

/// 1/D, the exponent of F-bar's β and the share of γ = ∂ ln β/∂u (½ in 2D).
#[inline(always)]
fn share<const D: usize>() -> f64 {
    if D == 2 {
        0.5
    } else {
        1.0 / D as f64
    }
}

/// Adds `w` times one point's share of Ḡ_c = ∂H̄/∂u (`w` = w_q ΔJ_q):
/// Ḡ_c[kb, le] = Σ_q w_q ΔJ_q (h_q,kb h_q,le − h_q,ke h_q,lb), to the upper
/// triangle of `g_bar`, a block over the cell's N nodes (`assembly` module docs).
#[inline(always)]
pub fn add_jacobian_hessian<const D: usize, const N: usize>(g_bar: &mut [f64], h: &[f64], w: f64) {
    add_pair_blocks::<D, N>(g_bar, |k, l| {
        let hk: [f64; D] = std::array::from_fn(|c| w * h[D * k + c]);
        let minus: [f64; D] = std::array::from_fn(|c| -hk[c]);
        let hl = &h[D * l..D * l + D];
        products(&[by_row(&hk), by_column(&minus)], &[by_column(hl), by_row(hl)])
    });
}

/// The cell's part of ∂γ/∂u, Q_c = (Ḡ_c/ΔJ̄ − H̄ H̄ᵀ/ΔJ̄²)/D, in place of
/// Ḡ_c (upper triangle); ∂γ_i/∂u_j = Q_c,ij + h_p,ke h_p,lb/D.
#[inline(always)]
pub fn cell_curvature<const D: usize, const N: usize>(g_bar: &mut [f64], h_bar: &[f64], dj_bar: f64) {
    let dofs = D * N;
    let (q, h_bar) = (&mut g_bar[..dofs * dofs], &h_bar[..dofs]);
    for i in 0..dofs {
        for j in i..dofs {
            q[i * dofs + j] = share::<D>() * (q[i * dofs + j] / dj_bar - h_bar[i] * h_bar[j] / (dj_bar * dj_bar));
        }
    }
}

/// A point's share of its cell's term Π̄ Q_c (`cell_curvature`, Π̄ = Σ_q V⁰_q
/// Π_q:F_q, the `cell_power`), added to the upper triangle of `block`: with
/// Ḡ_c = Σ_q w_q Hess ΔJ_q (`add_jacobian_hessian`, w_q = `weight` of each
/// point), Π̄ Q_c = Σ_q [Π̄ w_q Hess ΔJ_q/(D ΔJ̄) − V⁰_q Π_q:F_q H̄H̄ᵀ/(D ΔJ̄²)],
/// and the point q's term lies in the span of its ∂F/∂u and γ (h_q is a
/// combination of its gradients, and H̄ of γ and h_q): where the projected
/// tangent projects each point's block in that span, the cell's share
/// goes with it (`assembly::project_positive`).
#[inline(always)]
pub fn add_cell_curvature_share<const D: usize, const N: usize>(
    block: &mut [f64],
    (h_p, weight): (&[f64], f64),
    (h_bar, dj_bar): (&[f64], f64),
    (cell_power, point_power): (f64, f64),
) {
    add_jacobian_hessian::<D, N>(block, h_p, share::<D>() * cell_power * weight / dj_bar);
    let c = -share::<D>() * point_power / (dj_bar * dj_bar);
    add_pair_blocks::<D, N>(block, |k, l| {
        let scaled: [f64; D] = std::array::from_fn(|e| c * h_bar[D * k + e]);
        products(&[by_row(&scaled)], &[by_column(&h_bar[D * l..D * l + D])])
    });
}

/// One point's F-bar stiffness V⁰ (Bᵀ𝔸B + Π : ∂²F/∂u²), B = ∂F/∂u = f γᵀ + β G
/// (f = F_{n+1} as a vector over (a, J), G the standard ∂F/∂u of g), less
/// its part V⁰ Π:F Q_c (`cell_curvature`), which the cell adds once for the
/// sum of its points' V⁰ Π:F; added to the upper triangle of `block`:
///   Bᵀ𝔸B = β² Gᵀ𝔸G + β (γ vᵀ + v γᵀ) + (f·𝔸f) γγᵀ with v = Gᵀ𝔸f,
///   Π:∂²F_ij = (γ_i γ_j + ∂γ_i/∂u_j) Π:F + β (γ_i (Π g_l)_e + γ_j (Π g_k)_b),
/// for i = (k, b), j = (l, e) and ∂γ_i/∂u_j = Q_c,ij + h_p,ke h_p,lb/D.
/// Standard kinematics is β = 1, γ = 0 (`assembly::add_point_stiffness`).
#[inline(always)]
pub fn add_point_stiffness<const D: usize, const N: usize>(
    block: &mut [f64],
    response: &impl PointResponse<D>,
    f_new: &Tensor2,
    beta: f64,
    g: &[Vector<D>; N],
    (gamma, h_p): (&[f64], &[f64]),
    vol0: f64,
) where
    Space<D>: Dimension<D>,
{
    let dofs = D * N;
    let f: [f64; 9] = std::array::from_fn(|r| if r < D * D { f_new[(r / D, r % D)] } else { 0.0 });
    let af: [f64; 9] = std::array::from_fn(|r| {
        if r < D * D {
            (1..D * D).fold(response.a(r, 0) * f[0], |s, c| s + response.a(r, c) * f[c])
        } else {
            0.0
        }
    });
    let f_af = (1..D * D).fold(f[0] * af[0], |s, r| s + f[r] * af[r]);
    let pi = response.pi();
    let pi_f = stress_power(&pi, f_new);
    let pg = stress_on_gradients(&pi, g);
    // The block of node pair (k, l) is Σ_J g_k,J T_J[l] + γ_k u_l + vp_k w_l
    // + Π:F h_k,e h_l,b/D, with vp = v + Π g (the two terms that pair with
    // β γ), u = β vp + (f·𝔸f + Π:F) γ and w = β γ, all times V⁰.
    let t = tangent_blocks(response, g, vol0 * beta * beta);
    let (mut vp, mut u, mut w) = (
        <Space<D> as Dimension<D>>::ZERO_DOFS,
        <Space<D> as Dimension<D>>::ZERO_DOFS,
        <Space<D> as Dimension<D>>::ZERO_DOFS,
    );
    let (vp, u, w) = (vp.as_mut(), u.as_mut(), w.as_mut());
    for j in 0..dofs {
        let (l, e) = (j / D, j % D);
        vp[j] = (1..D).fold(g[l][0] * af[D * e], |s, c| s + g[l][c] * af[D * e + c]) + pg.as_ref()[j];
        u[j] = vol0 * (beta * vp[j] + (f_af + pi_f) * gamma[j]);
        w[j] = vol0 * beta * gamma[j];
    }
    let half = share::<D>() * vol0 * pi_f;
    add_pair_blocks::<D, N>(block, |k, l| {
        let (i, j) = (D * k, D * l);
        let h_k: [f64; D] = std::array::from_fn(|e| half * h_p[i + e]);
        let by_k = [by_row(&gamma[i..i + D]), by_row(&vp[i..i + D]), by_column(&h_k)];
        let by_l = [by_column(&u[j..j + D]), by_column(&w[j..j + D]), by_row(&h_p[j..j + D])];
        products_from(products(&gradient_factors(&g[k]), &t[l]), &by_k, &by_l)
    });
}
