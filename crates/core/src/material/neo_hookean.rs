//! Compressible Neo-Hookean: S = (λ ln J − μ) C⁻¹ + μ I (eq. 18), so
//! Π = F S = μ (F − F⁻ᵀ) + λ ln J F⁻ᵀ.

use super::{Hyperelastic, Lame, PlaneResponse, Tensor2, Tensor4};
use nalgebra::Matrix2;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeoHookean(pub Lame);

impl NeoHookean {
    /// F⁻¹ and ln J; J ≤ 0 gives NaN, which the grain solver reports.
    fn inverse_and_log_j(f: &Tensor2) -> (Tensor2, f64) {
        let j = f.determinant();
        let inv = f.try_inverse().unwrap_or_else(|| Tensor2::from_element(f64::NAN));
        (inv, j.ln())
    }
}

impl Hyperelastic for NeoHookean {
    fn first_piola(&self, f: &Tensor2) -> Tensor2 {
        let Lame { lambda, mu } = self.0;
        let (inv, ln_j) = Self::inverse_and_log_j(f);
        (f - inv.transpose()) * mu + inv.transpose() * (lambda * ln_j)
    }

    /// ∂Π_iJ/∂F_kL = μ δ_ik δ_JL + (μ − λ ln J) F⁻¹_Jk F⁻¹_Li + λ F⁻¹_Ji F⁻¹_Lk.
    fn stress_and_tangent(&self, f: &Tensor2) -> (Tensor2, Tensor4) {
        let Lame { lambda, mu } = self.0;
        let (inv, ln_j) = Self::inverse_and_log_j(f);
        let c = mu - lambda * ln_j;
        let columns: [[f64; 3]; 3] = inv.into();
        let f_inv = |r: usize, s: usize| columns[s][r];
        let a = Tensor4::from_fn(|row, col| {
            let (i, j, k, l) = (row / 3, row % 3, col / 3, col % 3);
            let v = c * f_inv(j, k) * f_inv(l, i) + lambda * f_inv(j, i) * f_inv(l, k);
            if i == k && j == l {
                v + mu
            } else {
                v
            }
        });
        let pi = (f - inv.transpose()) * mu + inv.transpose() * (lambda * ln_j);
        (pi, a)
    }

    /// The same law on the in-plane 2×2 block of F: with F₃₃ = 1, J and the
    /// in-plane F⁻¹ are those of the block.
    #[inline]
    fn plane_stress_and_tangent(&self, f: &Tensor2) -> PlaneResponse {
        let Lame { lambda, mu } = self.0;
        let f2: Matrix2<f64> = f.fixed_view::<2, 2>(0, 0).into_owned();
        let j = f2.determinant();
        let inv = Matrix2::new(f2[(1, 1)], -f2[(0, 1)], -f2[(1, 0)], f2[(0, 0)]) / j;
        let ln_j = j.ln();
        let c = mu - lambda * ln_j;
        let a = std::array::from_fn(|row| {
            std::array::from_fn(|col| {
                let (i, jj, k, l) = (row / 2, row % 2, col / 2, col % 2);
                let v = c * inv[(jj, k)] * inv[(l, i)] + lambda * inv[(jj, i)] * inv[(l, k)];
                if i == k && jj == l {
                    v + mu
                } else {
                    v
                }
            })
        });
        let pi = (f2 - inv.transpose()) * mu + inv.transpose() * (lambda * ln_j);
        PlaneResponse { pi, a }
    }

    /// W = μ/2 (tr C − 3) − μ ln J + λ/2 (ln J)².
    fn energy(&self, f: &Tensor2) -> f64 {
        self.energy_and_scale(f).0
    }

    fn energy_scale(&self, f: &Tensor2) -> f64 {
        self.energy_and_scale(f).1
    }

    /// W, and as its scale μ/2 (tr C + 3), μ |ln J| and λ/2 (ln J)², and
    /// ∂W/∂J times the rounding of J (of order ‖F‖³).
    #[inline]
    fn energy_and_scale(&self, f: &Tensor2) -> (f64, f64) {
        let Lame { lambda, mu } = self.0;
        let j = f.determinant();
        let ln_j = j.ln();
        let tr_c = (f.transpose() * f).trace();
        let energy = 0.5 * mu * (tr_c - 3.0) - mu * ln_j + 0.5 * lambda * ln_j * ln_j;
        let abs_ln_j = ln_j.abs();
        let scale = 0.5 * mu * (tr_c + 3.0)
            + mu * abs_ln_j
            + 0.5 * lambda.abs() * abs_ln_j * abs_ln_j
            + (mu + lambda.abs() * abs_ln_j) * f.norm().powi(3) / j;
        (energy, scale)
    }
}
