//! Hyperelastic materials: first Piola–Kirchhoff stress Π(F), its consistent
//! tangent 𝔸 = ∂Π/∂F and the stored energy W(F), per unit reference volume.
//!
//! Every law works on the full 3×3 deformation gradient; plane strain is the
//! special case F₃₃ = 1, F₁₃ = F₂₃ = F₃₁ = F₃₂ = 0, so the out-of-plane stress
//! Π₃₃ is available for output and 3D needs no new material code.
//!
//! The tangent is stored as a 9×9 matrix with `A[(3i + J, 3k + L)] = ∂Π_iJ/∂F_kL`.

mod linear_elastic;
mod neo_hookean;
mod saint_venant_kirchhoff;

use nalgebra::{Matrix2, Matrix3, SMatrix};

pub use linear_elastic::LinearElastic;
pub use neo_hookean::NeoHookean;
pub use saint_venant_kirchhoff::SaintVenantKirchhoff;

/// 3×3 second-order tensor.
pub type Tensor2 = Matrix3<f64>;
/// Fourth-order tensor ∂Π/∂F in 9×9 matrix form (see module docs).
pub type Tensor4 = SMatrix<f64, 9, 9>;

/// The in-plane part of the response to a plane-strain F (F₃₃ = 1, no
/// out-of-plane shear), all that a 2D grain reads: Π_aD and 𝔸_aDbE over
/// rows r = 2a + D (a, D, b, E ∈ {0, 1}).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneResponse {
    pub pi: Matrix2<f64>,
    pub a: [[f64; 4]; 4],
}

impl PlaneResponse {
    /// The in-plane components of a full response.
    pub fn of(pi: &Tensor2, a4: &Tensor4) -> PlaneResponse {
        let row = |r: usize| ij(r / 2, r % 2);
        PlaneResponse {
            pi: pi.fixed_view::<2, 2>(0, 0).into_owned(),
            a: std::array::from_fn(|r| std::array::from_fn(|s| a4[(row(r), row(s))])),
        }
    }

    /// Frobenius norm of the in-plane 𝔸.
    pub fn tangent_norm(&self) -> f64 {
        self.a.iter().flatten().map(|x| x * x).sum::<f64>().sqrt()
    }
}

/// The whole response, all that a 3D grain reads: Π and 𝔸 over rows
/// r = 3a + J, the tangent's own layout (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolidResponse {
    pub pi: Tensor2,
    pub a: Tensor4,
}

/// The response a D-dimensional grain reads at a point: Π's D × D block and
/// 𝔸 over its rows r = D a + J (a, J < D) — `PlaneResponse` in 2D,
/// `SolidResponse` in 3D (`dimension::Dimension::response`).
pub trait PointResponse<const D: usize>: Copy {
    /// Π_aJ for a, J < D.
    fn pi(&self) -> SMatrix<f64, D, D>;
    /// Frobenius norm of 𝔸 over those components.
    fn tangent_norm(&self) -> f64;
    /// 𝔸 at rows r = D a + J and s = D b + L: ∂Π_aJ/∂F_bL.
    fn a(&self, r: usize, s: usize) -> f64;
}

impl PointResponse<2> for PlaneResponse {
    #[inline(always)]
    fn pi(&self) -> Matrix2<f64> {
        self.pi
    }
    #[inline(always)]
    fn tangent_norm(&self) -> f64 {
        PlaneResponse::tangent_norm(self)
    }
    #[inline(always)]
    fn a(&self, r: usize, s: usize) -> f64 {
        self.a[r][s]
    }
}

impl PointResponse<3> for SolidResponse {
    #[inline(always)]
    fn pi(&self) -> Matrix3<f64> {
        self.pi
    }
    #[inline(always)]
    fn tangent_norm(&self) -> f64 {
        self.a.norm()
    }
    #[inline(always)]
    fn a(&self, r: usize, s: usize) -> f64 {
        self.a[(r, s)]
    }
}

/// Row of component `(i, j)` of a 3×3 tensor in the 9×9 tangent.
#[inline]
pub const fn ij(i: usize, j: usize) -> usize {
    3 * i + j
}

/// A hyperelastic law. Implementations are pure functions of F.
pub trait Hyperelastic {
    /// First Piola–Kirchhoff stress Π (Pa).
    fn first_piola(&self, f: &Tensor2) -> Tensor2;
    /// Stress and consistent tangent ∂Π/∂F together (they share work).
    fn stress_and_tangent(&self, f: &Tensor2) -> (Tensor2, Tensor4);
    /// Stored energy density W (J/m³ of reference volume).
    fn energy(&self, f: &Tensor2) -> f64;
    /// The size of the terms `energy` computes W from, before they cancel
    /// (J/m³): W's rounding error is a few ε times this. Near F = I, W is a
    /// difference of terms of order the stress, so this is what says whether
    /// a change of W is resolved at all.
    fn energy_scale(&self, f: &Tensor2) -> f64;
    /// Π and 𝔸 of a plane-strain F, in-plane components only; a law may
    /// override it with a cheaper 2×2 computation.
    fn plane_stress_and_tangent(&self, f: &Tensor2) -> PlaneResponse {
        let (pi, a4) = self.stress_and_tangent(f);
        PlaneResponse::of(&pi, &a4)
    }
    /// `energy` and `energy_scale` together, for a law whose two share work.
    fn energy_and_scale(&self, f: &Tensor2) -> (f64, f64) {
        (self.energy(f), self.energy_scale(f))
    }
}

/// The materials a scenario can name. Adding one touches only this module.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Material {
    LinearElastic(LinearElastic),
    SaintVenantKirchhoff(SaintVenantKirchhoff),
    NeoHookean(NeoHookean),
}

/// Calls `$call` on the law of `$material`: a match, not a vtable, so that
/// the point kernels inline the law they run.
macro_rules! on_law {
    ($material:expr, $law:ident => $call:expr) => {
        match $material {
            Material::LinearElastic($law) => $call,
            Material::SaintVenantKirchhoff($law) => $call,
            Material::NeoHookean($law) => $call,
        }
    };
}

impl Material {
    /// P-wave modulus M_p = λ + 2μ (DESIGN §1) of the law at rest.
    pub fn p_wave_modulus(&self) -> f64 {
        let Lame { lambda, mu } = on_law!(self, law => law.0);
        lambda + 2.0 * mu
    }
}

impl Hyperelastic for Material {
    #[inline]
    fn first_piola(&self, f: &Tensor2) -> Tensor2 {
        on_law!(self, law => law.first_piola(f))
    }
    #[inline]
    fn stress_and_tangent(&self, f: &Tensor2) -> (Tensor2, Tensor4) {
        on_law!(self, law => law.stress_and_tangent(f))
    }
    #[inline]
    fn plane_stress_and_tangent(&self, f: &Tensor2) -> PlaneResponse {
        on_law!(self, law => law.plane_stress_and_tangent(f))
    }
    #[inline]
    fn energy(&self, f: &Tensor2) -> f64 {
        on_law!(self, law => law.energy(f))
    }
    #[inline]
    fn energy_scale(&self, f: &Tensor2) -> f64 {
        on_law!(self, law => law.energy_scale(f))
    }
    #[inline]
    fn energy_and_scale(&self, f: &Tensor2) -> (f64, f64) {
        on_law!(self, law => law.energy_and_scale(f))
    }
}

/// Lamé parameters λ, μ (Pa).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lame {
    pub lambda: f64,
    pub mu: f64,
}

/// Second Piola–Kirchhoff stress S = F⁻¹ Π.
pub fn second_piola(f: &Tensor2, pi: &Tensor2) -> Tensor2 {
    f.try_inverse().unwrap_or_else(Tensor2::zeros) * pi
}

/// Cauchy stress σ = Π Fᵀ / J (eq. 9).
pub fn cauchy(f: &Tensor2, pi: &Tensor2) -> Tensor2 {
    pi * f.transpose() / f.determinant()
}

/// Green–Lagrange strain γ = ½(FᵀF − I).
pub fn green_lagrange(f: &Tensor2) -> Tensor2 {
    0.5 * (f.transpose() * f - Tensor2::identity())
}

/// Equivalent strain γ_eq = sqrt(2/3 γ_d : γ_d), γ_d the deviator of the 3×3
/// Green–Lagrange strain (eq. 24).
pub fn equivalent_strain(f: &Tensor2) -> f64 {
    let g = green_lagrange(f);
    let gd = g - Tensor2::identity() * (g.trace() / 3.0);
    (2.0 / 3.0 * gd.component_mul(&gd).sum()).sqrt()
}

#[cfg(test)]
mod tests;
