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

/// Saint-Venant–Kirchhoff's loss of stability in compression, from the core's
/// tangent, against the closed forms of `python/softgrain/stability.py` (plane
/// strain, F = diag(a, b, 1)). The acoustic tensor of the tangent,
/// Q_ik(n) = 𝔸_iJkL n_J n_L = (n·S n) δ_ik + (λ + μ)(Fn)_i(Fn)_k + μ (F Fᵀ)_ik, has
/// under equibiaxial compression (a = b) the smallest eigenvalue
/// (λ + 2μ) a² − (λ + μ) for every n: zero at a² = (λ + μ)/(λ + 2μ). Along
/// uniaxial compression with the lateral stress free (S₂₂ = 0), the stiffness
/// dΠ₁₁/da = 𝔸₁₁₁₁ − 𝔸₁₁₂₂²/𝔸₂₂₂₂ is E* (3a² − 1)/2, E* = 4μ(λ + μ)/(λ + 2μ):
/// zero at a = 1/√3, the limit point. Tolerance: the entries are of order
/// λ + 2μ, and the tangent is a few products of them, so 1e-12 (λ + 2μ) is some
/// hundred round-offs while a wrong term is of order μ = 0.015 (λ + 2μ).
#[cfg(test)]
mod stability_tests {
    use super::*;
    use crate::material::PlaneResponse;

    const LAME: Lame = Lame { lambda: 100e6, mu: 1.5e6 };

    fn plane(a: f64, b: f64) -> PlaneResponse {
        let f = Tensor2::new(a, 0.0, 0.0, 0.0, b, 0.0, 0.0, 0.0, 1.0);
        SaintVenantKirchhoff(LAME).plane_stress_and_tangent(&f)
    }

    /// Smallest eigenvalue of the 2×2 acoustic tensor of the in-plane tangent,
    /// over directions every 0.5°.
    fn acoustic_minimum(r: &PlaneResponse) -> f64 {
        (0..360)
            .map(|k| {
                let t = k as f64 * std::f64::consts::PI / 360.0;
                let n = [t.cos(), t.sin()];
                let q = |i: usize, k: usize| -> f64 {
                    let mut s = 0.0;
                    for j in 0..2 {
                        for l in 0..2 {
                            s += r.a[2 * i + j][2 * k + l] * n[j] * n[l];
                        }
                    }
                    s
                };
                let (q11, q12, q22) = (q(0, 0), 0.5 * (q(0, 1) + q(1, 0)), q(1, 1));
                0.5 * (q11 + q22) - (0.25 * (q11 - q22).powi(2) + q12 * q12).sqrt()
            })
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn svk_loses_strong_ellipticity_at_the_equibiaxial_critical_stretch() {
        let Lame { lambda, mu } = LAME;
        let scale = lambda + 2.0 * mu;
        let critical = ((lambda + mu) / (lambda + 2.0 * mu)).sqrt();
        for a in [1.0, 0.999, critical * (1.0 + 1e-4), critical, critical * (1.0 - 1e-4), 0.95, 0.8] {
            let q = acoustic_minimum(&plane(a, a));
            let expected = (lambda + 2.0 * mu) * a * a - (lambda + mu);
            assert!((q - expected).abs() < 1e-12 * scale, "a = {a}: min eig Q = {q:e}, expected {expected:e}");
        }
        assert!(acoustic_minimum(&plane(critical * (1.0 + 1e-4), critical * (1.0 + 1e-4))) > 0.0);
        assert!(acoustic_minimum(&plane(critical * (1.0 - 1e-4), critical * (1.0 - 1e-4))) < 0.0);
    }

    #[test]
    fn svk_uniaxial_plane_strain_stress_peaks_at_one_over_root_three() {
        let Lame { lambda, mu } = LAME;
        let scale = lambda + 2.0 * mu;
        let modulus = 4.0 * mu * (lambda + mu) / (lambda + 2.0 * mu);
        // γ₂₂ = −λ γ₁₁/(λ + 2μ): S₂₂ = 0.
        let lateral = |a: f64| (1.0 - lambda / (lambda + 2.0 * mu) * (a * a - 1.0)).sqrt();
        // dΠ₁₁/da with Π₂₂ held at 0: the Schur complement of the normal block.
        let stiffness = |a: f64| {
            let r = plane(a, lateral(a));
            assert!(r.pi[(1, 1)].abs() < 1e-12 * scale, "a = {a}: lateral stress {:e}", r.pi[(1, 1)]);
            r.a[0][0] - r.a[0][3] * r.a[3][0] / r.a[3][3]
        };
        let limit = 1.0 / 3f64.sqrt();
        for a in [0.95, 0.8, 0.6, limit * (1.0 + 1e-4), limit, limit * (1.0 - 1e-4), 0.5] {
            let (k, expected) = (stiffness(a), modulus * (3.0 * a * a - 1.0) / 2.0);
            assert!((k - expected).abs() < 1e-12 * scale, "a = {a}: dΠ11/da = {k:e}, expected {expected:e}");
        }
        assert!(stiffness(limit * (1.0 + 1e-4)) > 0.0 && stiffness(limit * (1.0 - 1e-4)) < 0.0);
    }
}
