"""Issue 15's reference for the single sphere (`fe_sphere.py`, an axisymmetric finite-strain
FE) against Hertz's law, which it must meet as the deformation vanishes: the check of the
reference itself, before softgrain's 3D grains are compared with it.

Hertz is the first term of an expansion in a/R (a = √(R d) the contact radius): the sphere's
centre is R from the contact, not at infinity, and a point load F on a half-space still
moves the material at depth R by F(1 + ν)(3 − 2ν)/(2π E R) (Boussinesq), a fraction
(2/3π)(3 − 2ν)/(1 − ν) a/R of Hertz's approach, which the sphere's finite section changes.
F ∝ δ^{3/2} then puts F_FE/F_Hertz − 1 at 3/2 of that, 1.11 a/R for ν = 1/3 on a half-space.
So F_FE/F_Hertz − 1 is linear in a/R for small a/R, and the test fits c₀ + c₁ a/R to it at
d/D = 0.001, 0.0025, 0.005 (a/R = 0.045 to 0.1): c₀ must be 1.

Measured (λ = 3 MPa, μ = 1.5 MPa, ν = 1/3; grading 3): F_FE/F_Hertz at d/D = 0.0005, 0.001,
0.0025, 0.005 (a/R = 0.032, 0.045, 0.071, 0.1) is 1.0101, 1.0163, 1.0290, 1.0448 with n = 48 and
1.0095, 1.0168, 1.0294, 1.0452 with n = 64: converged to 0.06 %; the fit over all four gives
c₀ = 0.9933 and c₁ = 0.518 at n = 64. The test's n = 40 reads 1.0158, 1.0282, 1.0444 at its three
d (within 0.12 % of n = 64) and fits c₀ = 0.9922, c₁ = 0.518 in 10 s; n = 32 fits 0.987. c₁ has
the sign of the half-space estimate above and half its size.

Far beyond Hertz, where softgrain's 3D grains will be compared with it, the reference is checked
by refinement (grading 2): F at d/D = 0.02, 0.05, 0.1 is 5.263, 22.455, 70.767 N with n = 16,
5.285, 22.475, 70.779 with n = 24, 5.285, 22.487, 70.896 with n = 32 and 5.288, 22.493, 70.885
with n = 40 (each `plate_force(d, D, 3e6, MU, n=n, grading=2.0)`, 3 to 34 s): n = 32 is within
0.06 % of n = 40, n = 16 within 0.42 % of n = 32. F/F_Hertz there is 1.10, 1.19, 1.32, above the small-deformation fit, whose a/R term
alone gives 1.10, 1.16, 1.23.
"""

import numpy as np

from .fe_sphere import hertz_force, plate_force

D, MU = 0.02, 1.5e6
D_OVER = np.array([0.001, 0.0025, 0.005])


def test_the_fe_sphere_meets_hertz_as_the_contact_shrinks():
    """c₀ within 1.5 % of 1: converged, the linear fit's intercept is 0.7 % below 1 (the
    (a/R)² remainder over a/R = 0.03–0.1), and n = 40 moves it by 0.1 % more (module
    docstring); so twice the converged remainder. c₁ between 0.2 and 1.2: positive, as the
    half-space estimate, and not above it (1.11)."""
    d = D_OVER * D
    ratio = plate_force(d, D, 3e6, MU, n=40, grading=3.0) / hertz_force(d, D, 3e6, MU)
    c1, c0 = np.polyfit(np.sqrt(2 * d / D), ratio, 1)
    print(f"\nF_FE/F_Hertz at d/D = {D_OVER}: {np.round(ratio, 4)}; fit {c0:.4f} + {c1:.3f} a/R")
    assert abs(c0 - 1) < 0.015, f"F_FE/F_Hertz extrapolates to {c0:.4f} at a = 0"
    assert 0.2 < c1 < 1.2, f"F_FE/F_Hertz − 1 grows as {c1:.3f} a/R"


def test_the_fe_sphere_converges_far_beyond_hertz():
    """n = 16 within 1 % of n = 32 at d/D = 0.02, 0.05, 0.1 (measured 0.42 % at most, and
    n = 32 within 0.06 % of n = 40: module docstring), so twice the coarse mesh's error; and
    the finite sphere stiffer than Hertz's half-spaces by more as the contact grows
    (F/F_Hertz above 1 and rising with d)."""
    d = np.array([0.02, 0.05, 0.1]) * D
    coarse, fine = (plate_force(d, D, 3e6, MU, n=n, grading=2.0) for n in (16, 32))
    ratio = fine / hertz_force(d, D, 3e6, MU)
    print(f"\nF (N) at d/D = {d / D}: n = 16 {np.round(coarse, 3)}, n = 32 {np.round(fine, 3)}; "
          f"F/F_Hertz {np.round(ratio, 3)}")  # fmt: skip
    assert np.all(np.abs(coarse / fine - 1) < 0.01), f"n = 16 is {np.abs(coarse / fine - 1).max():.2%} off n = 32"
    assert np.all(ratio > 1) and np.all(np.diff(ratio) > 0), f"F/F_Hertz = {ratio}"
