"""An independent reference for issue 15's single sphere: a finite-strain finite-element
solution of a Neo-Hookean sphere pressed quasi-statically between two rigid, frictionless
plates, and Hertz's law that it meets at small deformation.

The sphere is axisymmetric, so the FE solves on a quarter of its meridian section, the
quarter disk r, z ≥ 0 of `fe_disk.quarter_disk` (symmetric about the axis r = 0 and the
equator z = 0), with quadratic (P2) elements for (u_r, u_z) assembled by scikit-fem (a
test-only dependency), every integral weighted by 2πr. The deformation gradient of an
axisymmetric displacement is block-diagonal,

    F = [[1 + ∂u_r/∂r, ∂u_r/∂z, 0], [∂u_z/∂r, 1 + ∂u_z/∂z, 0], [0, 0, 1 + u_r/r]],

the in-plane block F₂ and the hoop stretch F_θ, and the law is softgrain's 3D Neo-Hookean
(crates/core/src/material/), W = μ/2 (I₁ − 3) − μ ln J + λ/2 (ln J)², J = det F₂ F_θ, with
P = μ F + (λ ln J − μ) F⁻ᵀ. The plate z = R − d acts by a penalty on the arc as in
`fe_disk.compress`; the load goes in increments of the centre displacement d, each solved
by Newton on the consistent tangent (`fe_disk.load_path`). The force F(d) is the plate's
reaction (N): the revolved quarter holds the whole contact, so the arc's reactions times 2πr.

Hertz, for a sphere of radius R on a rigid plane: F = (4/3) E* √R δ^{3/2}, E* = E/(1 − ν²),
with δ the approach of distant points, here of the plate and the centre, d (Johnson, *Contact
Mechanics*, 1985, §4.2); issue 15 writes it δ = (9F²/(16 E*² R))^{1/3}.
"""

from __future__ import annotations

import numpy as np
from skfem import BilinearForm, LinearForm, asm
from skfem.helpers import ddot, det, grad, identity, inv, mul, transpose

from .fe_disk import load_path, quarter_bases, quarter_disk


def hertz_force(d, diameter: float, lam: float, mu: float):
    """Hertz's F (N) of a sphere of ``diameter`` pressed by d (m) at each of two rigid plates."""
    young, poisson = mu * (3 * lam + 2 * mu) / (lam + mu), lam / (2 * (lam + mu))
    return 4 / 3 * young / (1 - poisson**2) * np.sqrt(diameter / 2) * np.asarray(d) ** 1.5


def _kinematics(w, r):
    """The in-plane block F₂, the hoop stretch F_θ = 1 + u_r/r and ln J at the quadrature points."""
    f2 = grad(w["u"]) + identity(grad(w["u"]))
    f_theta = 1 + w["u"][0] / r
    return f2, f_theta, np.log(det(f2) * f_theta)


def compress(d_values, diameter: float, lam: float, mu: float, n: int = 32, grading: float = 2.0,
             penalty: float | None = None):  # fmt: skip
    """Yield (d, F) at each centre displacement in the increasing sequence ``d_values`` (m),
    F in N. The plate z = R − d acts by k⟨z + u_z − (R − d)⟩₊ per unit area of the
    surface, k = 10⁴ (λ + 2μ)/R by default."""
    radius = diameter / 2
    basis, rim = quarter_bases(quarter_disk(radius, n, grading), radius)
    k = penalty if penalty is not None else 1e4 * (lam + 2 * mu) / radius
    plate = [radius]

    @LinearForm
    def internal(v, w):
        r = w.x[0]
        f2, f_theta, log_j = _kinematics(w, r)
        c = lam * log_j - mu
        p2 = mu * f2 + c * transpose(inv(f2))
        p_theta = mu * f_theta + c / f_theta
        return (ddot(p2, grad(v)) + p_theta * v[0] / r) * 2 * np.pi * r

    @BilinearForm
    def stiffness(du, dv, w):
        r = w.x[0]
        f2, f_theta, log_j = _kinematics(w, r)
        c = lam * log_j - mu
        f2_inv = inv(f2)
        (d2u, dtu), (d2v, dtv) = (grad(du), du[0] / r), (grad(dv), dv[0] / r)
        volume_u = ddot(transpose(f2_inv), d2u) + dtu / f_theta
        volume_v = ddot(transpose(f2_inv), d2v) + dtv / f_theta
        # μ dF:dF' + λ (F⁻ᵀ:dF)(F⁻ᵀ:dF') − c tr(F⁻¹ dF F⁻¹ dF'), block by block
        turn = ddot(mul(d2v, f2_inv), transpose(mul(d2u, f2_inv))) + dtu * dtv / f_theta**2
        return (mu * (ddot(d2u, d2v) + dtu * dtv) + lam * volume_u * volume_v - c * turn) * 2 * np.pi * r

    @LinearForm
    def contact(v, w):
        return k * np.maximum(w.x[1] + w["u"][1] - plate[0], 0.0) * v[1] * 2 * np.pi * w.x[0]

    @BilinearForm
    def contact_stiffness(du, dv, w):
        return k * (w.x[1] + w["u"][1] > plate[0]) * du[1] * dv[1] * 2 * np.pi * w.x[0]

    for d, u in load_path(d_values, diameter, plate, (basis, rim), (internal, stiffness, contact, contact_stiffness)):
        yield d, asm(contact, rim, u=rim.interpolate(u)).sum()


def plate_force(d_values, diameter: float, lam: float, mu: float, **options) -> np.ndarray:
    """F (N) at each centre displacement in the increasing sequence ``d_values`` (m)."""
    return np.array([force for _, force in compress(d_values, diameter, lam, mu, **options)])
