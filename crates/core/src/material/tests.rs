//! Verification of every material law. References: the definitions
//! themselves — Π = ∂W/∂F and 𝔸 = ∂Π/∂F checked by central differences
//! (step 1e-6: truncation O(h²) ≈ 1e-12 relative, round-off ≈ 1e-16/h ≈ 1e-10,
//! so 1e-6 relative is a safe bound that still catches any wrong term, whose
//! error is O(1)); objectivity Π(QF) = Q Π(F) for finite-strain laws; and the
//! small-strain limit, where all three laws agree to O(ε²).

use super::*;

const LAME: Lame = Lame { lambda: 100e6, mu: 1.5e6 };

fn laws() -> Vec<(&'static str, Material)> {
    vec![
        ("linear", Material::LinearElastic(LinearElastic(LAME))),
        ("svk", Material::SaintVenantKirchhoff(SaintVenantKirchhoff(LAME))),
        ("nh", Material::NeoHookean(NeoHookean(LAME))),
    ]
}

/// A finite plane-strain deformation (J ≈ 0.83) and a general 3D one.
fn deformations() -> Vec<Tensor2> {
    vec![
        Tensor2::new(0.9, 0.15, 0.0, -0.05, 0.92, 0.0, 0.0, 0.0, 1.0),
        Tensor2::new(1.1, 0.2, -0.05, 0.03, 0.85, 0.1, 0.02, -0.04, 0.97),
    ]
}

fn rel_err(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / scale
}

#[test]
fn zero_stress_and_energy_at_identity() {
    for (name, m) in laws() {
        let pi = m.first_piola(&Tensor2::identity());
        assert!(pi.norm() < 1e-9, "{name}: Π(I) = {pi}");
        assert!(m.energy(&Tensor2::identity()).abs() < 1e-9, "{name}");
    }
}

#[test]
fn stress_is_derivative_of_energy() {
    let h = 1e-6;
    for (name, m) in laws() {
        for f in deformations() {
            let pi = m.first_piola(&f);
            let scale = pi.norm();
            for k in 0..3 {
                for l in 0..3 {
                    let mut fp = f;
                    let mut fm = f;
                    fp[(k, l)] += h;
                    fm[(k, l)] -= h;
                    let fd = (m.energy(&fp) - m.energy(&fm)) / (2.0 * h);
                    assert!(rel_err(fd, pi[(k, l)], scale) < 1e-6, "{name} Π[{k}{l}]: fd {fd} vs {}", pi[(k, l)]);
                }
            }
        }
    }
}

#[test]
fn tangent_is_derivative_of_stress() {
    let h = 1e-6;
    for (name, m) in laws() {
        for f in deformations() {
            let (pi, a) = m.stress_and_tangent(&f);
            assert!((pi - m.first_piola(&f)).norm() <= 1e-12 * pi.norm());
            let scale = a.norm();
            for k in 0..3 {
                for l in 0..3 {
                    let mut fp = f;
                    let mut fm = f;
                    fp[(k, l)] += h;
                    fm[(k, l)] -= h;
                    let d = (m.first_piola(&fp) - m.first_piola(&fm)) / (2.0 * h);
                    for i in 0..3 {
                        for j in 0..3 {
                            let an = a[(ij(i, j), ij(k, l))];
                            assert!(
                                rel_err(d[(i, j)], an, scale) < 1e-6,
                                "{name} A[{i}{j}{k}{l}]: fd {} vs {an}",
                                d[(i, j)]
                            );
                        }
                    }
                }
            }
            // Hyperelastic tangents have major symmetry: the grain's K is symmetric.
            assert!((a - a.transpose()).norm() < 1e-9 * scale, "{name}: tangent not symmetric");
        }
    }
}

#[test]
fn finite_strain_laws_are_objective() {
    let (s, c) = 0.7f64.sin_cos();
    let q = Tensor2::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    for (name, m) in laws().into_iter().skip(1) {
        for f in deformations() {
            let lhs = m.first_piola(&(q * f));
            let rhs = q * m.first_piola(&f);
            assert!((lhs - rhs).norm() < 1e-9 * rhs.norm(), "{name}: Π(QF) ≠ QΠ(F)");
            assert!(rel_err(m.energy(&(q * f)), m.energy(&f), m.energy(&f)) < 1e-12, "{name}: W(QF) ≠ W(F)");
        }
    }
}

/// At strain ε the finite-strain laws differ from Hooke by O(ε²) relative to
/// O(ε): with ε = 1e-6 the relative difference must be ≈ 1e-6, far below 1e-4.
#[test]
fn small_strain_limit_is_hooke() {
    let eps = 1e-6;
    let f = Tensor2::identity() + Tensor2::new(0.3, 0.5, 0.0, 0.1, -0.8, 0.0, 0.0, 0.0, 0.0) * eps;
    let hooke = laws()[0].1.first_piola(&f);
    for (name, m) in laws().into_iter().skip(1) {
        let pi = m.first_piola(&f);
        assert!((pi - hooke).norm() < 1e-4 * hooke.norm(), "{name}: {pi} vs Hooke {hooke}");
    }
}

#[test]
fn equivalent_strain_of_pure_shear_and_dilation() {
    // A pure dilation has no deviator; simple shear γ = [[0, g/2],[g/2, g²/2]] has a known γ_eq.
    assert!(equivalent_strain(&(Tensor2::identity() * 1.1)) < 1e-14);
    let g = 0.01;
    let f = Tensor2::new(1.0, g, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
    let gl = green_lagrange(&f);
    let tr = gl.trace() / 3.0;
    let dev2 = (gl[(0, 0)] - tr).powi(2) + (gl[(1, 1)] - tr).powi(2) + tr * tr + 2.0 * gl[(0, 1)].powi(2);
    assert!((equivalent_strain(&f) - (2.0 / 3.0 * dev2).sqrt()).abs() < 1e-15);
}

/// The in-plane response of a plane-strain F against the in-plane components
/// of the full 3×3 law (reference: `PlaneResponse::of` of `stress_and_tangent`,
/// the default every law inherits). A law's 2×2 fast path computes the same
/// formula in other arithmetic (the 2×2 inverse for the 3×3 one), so the two
/// agree to round-off, 1e-12 of |Π| and |𝔸|; a wrong term is O(1).
#[test]
fn plane_response_is_the_in_plane_part_of_the_full_one() {
    let plane_strain = [
        Tensor2::new(0.9, 0.15, 0.0, -0.05, 0.92, 0.0, 0.0, 0.0, 1.0),
        Tensor2::new(1.3, -0.4, 0.0, 0.25, 0.6, 0.0, 0.0, 0.0, 1.0),
    ];
    for (name, m) in laws() {
        for f in plane_strain {
            let (pi, a4) = m.stress_and_tangent(&f);
            let full = PlaneResponse::of(&pi, &a4);
            let plane = m.plane_stress_and_tangent(&f);
            let stress_error = (plane.pi - full.pi).norm() / full.pi.norm();
            let tangent_error =
                plane.a.iter().flatten().zip(full.a.iter().flatten()).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt()
                    / full.tangent_norm();
            assert!(
                stress_error < 1e-12 && tangent_error < 1e-12,
                "{name}: Π off by {stress_error:e}, 𝔸 by {tangent_error:e}"
            );
        }
    }
}
