//! Saint-Venant–Kirchhoff: S = λ tr(γ) I + 2μ γ (eq. 17, with the standard 2μ
//! where the paper prints μ), Π = F S.

use super::{green_lagrange, ij, Hyperelastic, Lame, Tensor2, Tensor4};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SaintVenantKirchhoff(pub Lame);

impl SaintVenantKirchhoff {
    fn second_piola(&self, f: &Tensor2) -> Tensor2 {
        let Lame { lambda, mu } = self.0;
        let g = green_lagrange(f);
        Tensor2::identity() * (lambda * g.trace()) + g * (2.0 * mu)
    }
}

impl Hyperelastic for SaintVenantKirchhoff {
    fn first_piola(&self, f: &Tensor2) -> Tensor2 {
        f * self.second_piola(f)
    }

    /// ∂Π_iJ/∂F_kL = δ_ik S_JL + λ F_iJ F_kL + μ (F_iL F_kJ + (F Fᵀ)_ik δ_JL).
    fn stress_and_tangent(&self, f: &Tensor2) -> (Tensor2, Tensor4) {
        let Lame { lambda, mu } = self.0;
        let s = self.second_piola(f);
        let b = f * f.transpose();
        let mut a = Tensor4::zeros();
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    for l in 0..3 {
                        let mut v = lambda * f[(i, j)] * f[(k, l)] + mu * f[(i, l)] * f[(k, j)];
                        if i == k {
                            v += s[(j, l)];
                        }
                        if j == l {
                            v += mu * b[(i, k)];
                        }
                        a[(ij(i, j), ij(k, l))] = v;
                    }
                }
            }
        }
        (f * s, a)
    }

    fn energy(&self, f: &Tensor2) -> f64 {
        let Lame { lambda, mu } = self.0;
        let g = green_lagrange(f);
        0.5 * lambda * g.trace().powi(2) + mu * g.component_mul(&g).sum()
    }

    /// W, and ‖S‖ ‖C‖: γ = ½(C − I) carries the rounding of C.
    fn energy_scale(&self, f: &Tensor2) -> f64 {
        self.energy(f).abs() + self.second_piola(f).norm() * (f.transpose() * f).norm()
    }
}
