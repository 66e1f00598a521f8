"""An independent reference for paper §6.1: a finite-strain finite-element solution
of a hyperelastic disk pressed quasi-statically between two rigid, frictionless plates.

Nothing here is shared with softgrain's core: the grain is a triangulated
quarter disk (symmetry about both axes) with quadratic (P2) displacement
elements, assembled by scikit-fem (a test-only dependency); the plate is a
node-on-plane Signorini constraint solved by an active set; the load is
applied in increments of the centre displacement d, and each increment is
solved by Newton on the consistent tangent. Plane strain, per unit thickness.

Materials, with W the stored energy per reference area (paper eqs. 17–18) of the
in-plane F (F₃₃ = 1), each as softgrain's core has it (crates/core/src/material/):
- ``neo_hookean``: W = μ/2 (I₁ − 3) − μ ln J + λ/2 (ln J)², I₁ = tr C + 1,
  P = μ F + (λ ln J − μ) F⁻ᵀ;
- ``saint_venant_kirchhoff``: W = λ/2 (tr γ)² + μ γ:γ, P = F S, S = λ tr γ I + 2μ γ;
- ``linear_elastic``: W = λ/2 (tr ε)² + μ ε:ε with ε = sym(F − I), P = λ tr ε I + 2μ ε,
  the paper's small-strain law taken as a function of F. It is not objective (a rigid
  rotation strains it), but it is a hyperelastic W(F) like the others, so this FE with the
  same W is the same problem softgrain solves: linear elasticity in u, with the plate met
  at the deformed position y + u_y. W is convex in F (its tangent is constant and positive
  semi-definite), so that problem has one solution, and Newton only follows the contact.

The force F(d) is the plate's reaction per unit thickness (N/m): twice the
sum of the quarter's contact reactions.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.sparse.linalg import splu
from skfem import Basis, BilinearForm, ElementTriP2, ElementVector, FacetBasis, LinearForm, MeshQuad, asm
from skfem.helpers import ddot, det, grad, identity, inv, mul, trace, transpose


MAX_INCREMENT = 0.01
"""The largest load increment, as a fraction of D: Newton converges from the last
increment's solution in 3–5 iterations."""


def quarter_disk(radius: float, n: int, grading: float = 1.0) -> MeshQuad:
    """n × n quadrilaterals of the unit square mapped onto the quarter disk
    x, y ≥ 0, x² + y² ≤ R² by the elliptical map (s, t) ↦ (s√(1 − t²/2), t√(1 − s²/2)),
    which takes the square's edges s = 1 and t = 1 onto the arc, then split
    into triangles along the diagonal that keeps the arc's corner cell sound.
    With ``grading`` p > 1 the square's ticks are s_i = (i/n)^p and t_j = 1 − (1 − j/n)^p,
    which crowd the cells towards the pole (0, R), where a plate touches the disk (or
    sphere) first; the split is the uniform mesh's (which diagonal leaves a sliver at the
    corner is a matter of the connectivity, which the ticks do not change)."""
    ticks = np.linspace(0.0, 1.0, n + 1)
    quads = MeshQuad.init_tensor(ticks, ticks)
    split = quads.t if _sound(_mapped(quads, radius), quads.t) else quads.t[[1, 2, 3, 0]]
    if grading != 1.0:
        quads = MeshQuad.init_tensor(ticks**grading, 1 - (1 - ticks) ** grading)
    return MeshQuad(_mapped(quads, radius), split).to_meshtri()


def _mapped(quads: MeshQuad, radius: float) -> np.ndarray:
    """The nodes of a mesh of the unit square under `quarter_disk`'s map."""
    x, y = quads.p
    return np.vstack([x * np.sqrt(1 - y**2 / 2), y * np.sqrt(1 - x**2 / 2)]) * radius


def _sound(points: np.ndarray, quads: np.ndarray) -> bool:
    """Whether the quadrilaterals split along their first diagonal leave no triangle below
    10⁻³ of the mean area (the sliver at the arc's corner)."""
    tris = MeshQuad(points, quads).to_meshtri()
    a, b, c = (tris.p[:, tris.t[k]] for k in range(3))
    area = 0.5 * np.abs((b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0])
    return area.min() >= 1e-3 * area.mean()


def _neo_hookean_energy(F, lam: float, mu: float):
    J = det(F)
    return mu / 2 * (ddot(F, F) - 2) - mu * np.log(J) + lam / 2 * np.log(J) ** 2


def _neo_hookean_piola(F, lam: float, mu: float):
    J = det(F)
    return mu * F + (lam * np.log(J) - mu) * transpose(inv(F))


def _neo_hookean_tangent(F, du, dv, lam: float, mu: float):
    J = det(F)
    Finv = inv(F)
    Fit = transpose(Finv)
    return (mu * ddot(dv, du) + lam * ddot(Fit, du) * ddot(Fit, dv)
            - (lam * np.log(J) - mu) * ddot(mul(dv, Finv), transpose(mul(du, Finv))))  # fmt: skip


def _green_lagrange(F):
    return 0.5 * (mul(transpose(F), F) - identity(F))


def _svk_energy(F, lam: float, mu: float):
    gamma = _green_lagrange(F)
    return lam / 2 * trace(gamma) ** 2 + mu * ddot(gamma, gamma)


def _svk_stress(F, lam: float, mu: float):
    """S = λ tr γ I + 2μ γ, γ = (FᵀF − I)/2."""
    gamma = _green_lagrange(F)
    return lam * trace(gamma) * identity(F) + 2 * mu * gamma


def _svk_piola(F, lam: float, mu: float):
    return mul(F, _svk_stress(F, lam, mu))


def _svk_tangent(F, du, dv, lam: float, mu: float):
    dgamma = 0.5 * (mul(transpose(du), F) + mul(transpose(F), du))
    dS = lam * (dgamma[0, 0] + dgamma[1, 1]) * identity(F) + 2 * mu * dgamma
    return ddot(dv, mul(du, _svk_stress(F, lam, mu)) + mul(F, dS))


def _small_strain(F):
    """ε = sym(F − I)."""
    h = F - identity(F)
    return 0.5 * (h + transpose(h))


def _linear_elastic_energy(F, lam: float, mu: float):
    eps = _small_strain(F)
    return lam / 2 * trace(eps) ** 2 + mu * ddot(eps, eps)


def _linear_elastic_piola(F, lam: float, mu: float):
    eps = _small_strain(F)
    return lam * trace(eps) * identity(F) + 2 * mu * eps


def _linear_elastic_tangent(F, du, dv, lam: float, mu: float):
    return lam * trace(du) * trace(dv) + mu * ddot(dv, du + transpose(du))


LAWS = {
    "neo_hookean": (_neo_hookean_energy, _neo_hookean_piola, _neo_hookean_tangent),
    "saint_venant_kirchhoff": (_svk_energy, _svk_piola, _svk_tangent),
    "linear_elastic": (_linear_elastic_energy, _linear_elastic_piola, _linear_elastic_tangent),
}
"""The material laws by name: W(F, λ, μ), P(F, λ, μ) = ∂W/∂F and dv : (∂P/∂F) : du
(F, du, dv, λ, μ), on fields of 2 × 2 tensors (shape 2 × 2 × elements × points)."""


def _law(model: str):
    """The (W, P, tangent) of ``model``; a ValueError naming it and the laws there are if there is none."""
    if model not in LAWS:
        raise ValueError(f"unknown material law {model!r}; fe_disk has {', '.join(map(repr, LAWS))}")
    return LAWS[model]


def plate_force(d_values, diameter: float, lam: float, mu: float, **options) -> np.ndarray:
    """F (N/m) at each centre displacement in the increasing sequence ``d_values`` (m);
    ``options`` as for :func:`compress`."""
    return np.array([force for _, force, _ in compress(d_values, diameter, lam, mu, **options)])


REFERENCE_D_OVER = (0.01, 0.02, 0.05, 0.08, 0.1)
"""The d/D of `reference_force`."""


@lru_cache
def reference_force(lam: float, n: int = 16, diameter: float = 0.02, mu: float = 1.5e6) -> np.ndarray:
    """F (N/m) at d/D = `REFERENCE_D_OVER` for Neo-Hookean, computed once per session."""
    return plate_force(np.array(REFERENCE_D_OVER) * diameter, diameter, lam, mu, n=n)


def compress(d_values, diameter: float, lam: float, mu: float, n: int = 24,
             model: str = "neo_hookean", penalty: float | None = None):  # fmt: skip
    """Yield (d, F, (basis, u)) at each centre displacement in the increasing sequence
    ``d_values`` (m): F in N/m, u the quarter's nodal displacements on ``basis``.

    The plate y = R − d acts by a penalty k⟨y + u_y − (R − d)⟩₊ per unit length of
    the arc, integrated at the arc's quadrature points; k defaults to 10⁴ (λ + 2μ)/R,
    so the penetration is 10⁻⁴ R times the contact pressure over the P-wave modulus."""
    _, piola, tangent_of = _law(model)
    radius = diameter / 2
    basis, rim = quarter_bases(quarter_disk(radius, n), radius)
    k = penalty if penalty is not None else 1e4 * (lam + 2 * mu) / radius
    plate = [radius]

    @LinearForm
    def internal(v, w):
        return ddot(piola(grad(w["u"]) + identity(grad(w["u"])), lam, mu), grad(v))

    @BilinearForm
    def stiffness(du, dv, w):
        return tangent_of(grad(w["u"]) + identity(grad(w["u"])), grad(du), grad(dv), lam, mu)

    @LinearForm
    def contact(v, w):
        return k * np.maximum(w.x[1] + w["u"][1] - plate[0], 0.0) * v[1]

    @BilinearForm
    def contact_stiffness(du, dv, w):
        return k * (w.x[1] + w["u"][1] > plate[0]) * du[1] * dv[1]

    for d, u in load_path(d_values, diameter, plate, (basis, rim), (internal, stiffness, contact, contact_stiffness)):
        yield d, 2 * asm(contact, rim, u=rim.interpolate(u)).sum(), (basis, u)


def quarter_bases(mesh, radius: float):
    """P2 displacements on ``mesh`` (a `quarter_disk`) and on its arc, where the plate acts:
    the bulk integrated to order 4, the arc to order 8."""
    element = ElementVector(ElementTriP2())
    arc = mesh.facets_satisfying(lambda x: (x[0] > 1e-9 * radius) & (x[1] > 1e-9 * radius), boundaries_only=True)
    return Basis(mesh, element, intorder=4), FacetBasis(mesh, element, facets=arc, intorder=8)


def load_path(d_values, diameter: float, plate: list, bases, forms):
    """Yield (d, u) at each centre displacement in the increasing sequence ``d_values`` (m),
    u the nodal displacements of the quarter on ``bases``' first, (basis, rim), symmetric
    about both axes (u_x = 0 on x = 0, u_y = 0 on y = 0); ``forms`` are (internal,
    stiffness, contact, contact stiffness), the contact's on the rim, with the plate at
    ``plate[0]``, which this moves to R − d in increments of at most `MAX_INCREMENT` D."""
    (basis, rim), (internal, stiffness, contact, contact_stiffness) = bases, forms
    radius = diameter / 2
    symmetric = np.concatenate([basis.get_dofs(lambda x: x[0] < 1e-12 * radius).all("u^1"),
                                basis.get_dofs(lambda x: x[1] < 1e-12 * radius).all("u^2")])  # fmt: skip
    free = np.setdiff1d(np.arange(basis.N), symmetric)
    u = np.zeros(basis.N)
    residual = lambda u: asm(internal, basis, u=basis.interpolate(u)) + asm(contact, rim, u=rim.interpolate(u))  # noqa: E731
    tangent = lambda u: asm(stiffness, basis, u=basis.interpolate(u)) + asm(contact_stiffness, rim, u=rim.interpolate(u))  # noqa: E731
    reached = 0.0
    for d in d_values:
        for sub in np.linspace(reached, d, 1 + int(np.ceil((d - reached) / (MAX_INCREMENT * diameter))))[1:]:
            plate[0] = radius - sub
            u = _newton(residual, tangent, basis, u, free)
        reached = d
        yield d, u


def _newton(residual, tangent, basis, u, free, tol=1e-10, max_iterations=60):
    """Newton on the free dofs, halving a step that would invert an element or raise ‖R‖ tenfold."""
    r = residual(u)[free]
    r0 = np.linalg.norm(r)
    for _ in range(max_iterations):
        if np.linalg.norm(r) <= tol * r0 or r0 == 0.0:
            return u
        du = splu(tangent(u).tocsr()[free][:, free].tocsc()).solve(r)
        step = 1.0
        while True:
            trial = u.copy()
            trial[free] -= step * du
            F = grad(basis.interpolate(trial)) + identity(grad(basis.interpolate(trial)))
            if np.all(det(F) > 0):
                r_trial = residual(trial)[free]
                if np.linalg.norm(r_trial) < 10 * np.linalg.norm(r) or step < 1e-3:
                    break
            step /= 2
        u, r = trial, r_trial
    raise RuntimeError(f"Newton did not converge: ‖R‖ = {np.linalg.norm(r):.3e} from {r0:.3e}")
