//! Linear Hookean material (small strain): the law of the paper's
//! infinitesimal-strain comparison (§6.1). Π = σ(ε), ε = sym(F − I); it is not
//! objective under finite rotations, by design.

use super::{ij, Hyperelastic, Lame, Tensor2, Tensor4};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearElastic(pub Lame);

impl LinearElastic {
    fn strain(f: &Tensor2) -> Tensor2 {
        let h = f - Tensor2::identity();
        0.5 * (h + h.transpose())
    }
}

impl Hyperelastic for LinearElastic {
    fn first_piola(&self, f: &Tensor2) -> Tensor2 {
        let Lame { lambda, mu } = self.0;
        let eps = Self::strain(f);
        Tensor2::identity() * (lambda * eps.trace()) + eps * (2.0 * mu)
    }

    fn stress_and_tangent(&self, f: &Tensor2) -> (Tensor2, Tensor4) {
        let Lame { lambda, mu } = self.0;
        let d = |a: usize, b: usize| if a == b { 1.0 } else { 0.0 };
        let mut a = Tensor4::zeros();
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    for l in 0..3 {
                        a[(ij(i, j), ij(k, l))] =
                            lambda * d(i, j) * d(k, l) + mu * (d(i, k) * d(j, l) + d(i, l) * d(j, k));
                    }
                }
            }
        }
        (self.first_piola(f), a)
    }

    fn energy(&self, f: &Tensor2) -> f64 {
        let Lame { lambda, mu } = self.0;
        let eps = Self::strain(f);
        0.5 * lambda * eps.trace().powi(2) + mu * eps.component_mul(&eps).sum()
    }

    /// W, and ‖σ‖ ‖F‖: ε = sym(F − I) carries the rounding of F.
    fn energy_scale(&self, f: &Tensor2) -> f64 {
        self.energy(f).abs() + self.first_piola(f).norm() * f.norm()
    }
}
