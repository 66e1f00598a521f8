"""Where a Saint-Venant–Kirchhoff grain has left the range in which its law is stable.

Saint-Venant–Kirchhoff (W = λ/2 (tr γ)² + μ γ:γ, S = λ tr γ I + 2μ γ, Π = F S) is not
polyconvex and loses stability in compression. In plane strain (F₃₃ = 1), with the
in-plane F of a point, two local tests say so:

- **strong ellipticity**: the acoustic tensor
  Q(n) = (n·S n) I + (λ + μ) (F n) ⊗ (F n) + μ F Fᵀ  (Q_ik = 𝔸_iJkL n_J n_L, 𝔸 = ∂Π/∂F)
  is positive definite for every direction n. The stress enters as n·S n I, so a
  compressive S of the order of μ makes it fail: under equibiaxial in-plane compression
  F = diag(a, a) its smallest eigenvalue is (λ + 2μ) a² − (λ + μ), zero at
  a = √((λ + μ)/(λ + 2μ)) (0.993 for λ = 100 MPa, μ = 1.5 MPa); in uniaxial plane-strain
  compression (lateral stress free) at a = 0.632 for the same λ, μ. Past it, a body can
  form shear bands: the incremental problem has no unique solution.
- **the limit point**: the Hessian of W in the principal stretches,
  H = [[S₁ + (λ + 2μ) a₁², λ a₁ a₂], [λ a₁ a₂, S₂ + (λ + 2μ) a₂²]], is positive definite.
  In uniaxial plane-strain compression its determinant is 4μ(λ + μ) a₂² (3a₁² − 1)/2,
  zero at a₁ = 1/√3 = 0.577 for every λ, μ: the compressive stress Π₁₁ = a₁ E* (a₁² − 1)/2
  (E* = 4μ(λ + μ)/(λ + 2μ)) peaks there and falls beyond, so the point collapses.

The references of these numbers are the formulas above (tests/unit/test_stability.py);
the core's own tangent is checked against them in
crates/core/src/material/saint_venant_kirchhoff.rs.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: Directions n of the acoustic tensor, evenly over half a turn (Q(−n) = Q(n)): the
#: smallest eigenvalue over them is within 0.01 % of the true minimum for the states of
#: the docs' examples, and its sign is wrong only for a point within that of the threshold.
DIRECTIONS = 180

SVK = "saint_venant_kirchhoff"


def _in_plane(F: np.ndarray) -> np.ndarray:
    return np.asarray(F, dtype=float)[..., :2, :2]


def second_piola(F: np.ndarray, lam: float, mu: float) -> np.ndarray:
    """In-plane S of Saint-Venant–Kirchhoff for plane-strain F (..., 2 or 3, 2 or 3)."""
    F = _in_plane(F)
    gamma = 0.5 * (np.einsum("...ki,...kj->...ij", F, F) - np.eye(2))
    return lam * np.trace(gamma, axis1=-2, axis2=-1)[..., None, None] * np.eye(2) + 2 * mu * gamma


def acoustic_minimum(F: np.ndarray, lam: float, mu: float, directions: int = DIRECTIONS) -> np.ndarray:
    """The smallest eigenvalue of Saint-Venant–Kirchhoff's in-plane acoustic tensor Q(n)
    (Pa) over ``directions`` directions n, per F: negative where strong ellipticity is lost."""
    F = _in_plane(F)
    S = second_piola(F, lam, mu)
    theta = np.arange(directions) * np.pi / directions
    n = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    nSn = np.einsum("tj,...jl,tl->...t", n, S, n)
    Fn = np.einsum("...ij,tj->...ti", F, n)
    b = np.einsum("...ik,...jk->...ij", F, F)
    Q = (nSn[..., None, None] * np.eye(2) + (lam + mu) * Fn[..., :, None] * Fn[..., None, :]
         + mu * b[..., None, :, :])  # fmt: skip
    return np.linalg.eigvalsh(Q)[..., 0].min(axis=-1)


def stretch_hessian_minimum(F: np.ndarray, lam: float, mu: float) -> np.ndarray:
    """The smallest eigenvalue of ∂²W/∂a_i∂a_j (Pa), a the in-plane principal stretches of F:
    negative past the law's limit point."""
    a = np.linalg.svd(_in_plane(F), compute_uv=False)
    gamma = 0.5 * (a**2 - 1)
    s = lam * gamma.sum(axis=-1, keepdims=True) + 2 * mu * gamma
    H = np.empty(a.shape[:-1] + (2, 2))
    H[..., 0, 0] = s[..., 0] + (lam + 2 * mu) * a[..., 0] ** 2
    H[..., 1, 1] = s[..., 1] + (lam + 2 * mu) * a[..., 1] ** 2
    H[..., 0, 1] = H[..., 1, 0] = lam * a[..., 0] * a[..., 1]
    return np.linalg.eigvalsh(H)[..., 0]


def equibiaxial_critical_stretch(lam: float, mu: float) -> float:
    """The stretch a of F = diag(a, a) at which strong ellipticity is lost: √((λ + μ)/(λ + 2μ))."""
    return float(np.sqrt((lam + mu) / (lam + 2 * mu)))


def uniaxial_path(a: float | np.ndarray, lam: float, mu: float) -> np.ndarray:
    """F = diag(a, b) of uniaxial plane-strain compression with the lateral stress free
    (S₂₂ = 0: γ₂₂ = −λ γ₁₁/(λ + 2μ))."""
    a = np.asarray(a, dtype=float)
    b = np.sqrt(1 - 2 * lam / (lam + 2 * mu) * 0.5 * (a**2 - 1))
    F = np.zeros(a.shape + (2, 2))
    F[..., 0, 0], F[..., 1, 1] = a, b
    return F


def uniaxial_critical_stretch(lam: float, mu: float) -> float:
    """The stretch at which uniaxial plane-strain compression loses strong ellipticity
    (bisection on :func:`acoustic_minimum` along :func:`uniaxial_path`, between the
    limit point 1/√3, where it has long been lost, and 1)."""
    lo, hi = 1 / np.sqrt(3), 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if acoustic_minimum(uniaxial_path(mid, lam, mu), lam, mu, directions=4 * DIRECTIONS) > 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def svk_instability(scenario, points: Callable[[], dict]) -> str | None:
    """A sentence for each Saint-Venant–Kirchhoff grain of ``scenario`` some of whose
    material points (``points()``, called only when the scenario has such a grain:
    ``Model.points()``, with ``grain_id``, ``F``, ``x``) have lost strong ellipticity or
    passed the law's limit point, joined; None when there is none."""
    grains = scenario.grains
    codes = [k for k, name in enumerate(grains.material_names) if scenario.material(name).model == SVK]
    svk = np.flatnonzero(np.isin(grains.materials, codes)).tolist()
    if not svk:
        return None
    points = points()
    grain_id = np.asarray(points["grain_id"])
    sentences = []
    for g in svk:
        m = scenario.material(grains.material_of(g))
        mine = np.flatnonzero(grain_id == g)
        if mine.size == 0:
            continue
        F = _in_plane(points["F"][mine])
        q = acoustic_minimum(F, m.lam, m.mu)
        h = stretch_hessian_minimum(F, m.lam, m.mu)
        lost, past = int(np.sum(q <= 0)), int(np.sum(h <= 0))
        if lost == 0 and past == 0:
            continue
        worst = int(np.argmin(q))
        a = np.linalg.svd(F[worst], compute_uv=False)
        pressure = -0.5 * np.trace(second_piola(F[worst], m.lam, m.mu))
        x = 1e3 * np.asarray(points["x"][mine[worst]])
        smallest = float(np.linalg.svd(F, compute_uv=False)[:, 1].min())
        clauses = []
        if lost:
            clauses.append(
                f"{lost} of {mine.size} have lost strong ellipticity (the acoustic tensor's smallest eigenvalue is "
                f"{q[worst] / m.mu:.2f} μ at ({x[0]:.2f}, {x[1]:.2f}) mm: principal stretches {a[0]:.3f} and "
                f"{a[1]:.3f}, in-plane pressure {pressure / m.mu:.2f} μ; the law loses it once the pressure passes "
                f"about μ, at the stretch {equibiaxial_critical_stretch(m.lam, m.mu):.3f} in equibiaxial and "
                f"{uniaxial_critical_stretch(m.lam, m.mu):.3f} in uniaxial plane-strain compression)"
            )
        if past:
            clauses.append(
                f"{past} of {mine.size} {'is' if past == 1 else 'are'} past the limit point of its stress (the "
                f"Hessian of W in the principal stretches is not positive definite; in uniaxial plane strain at the "
                f"stretch 1/√3 = {1 / np.sqrt(3):.3f}; the smallest stretch here is {smallest:.3f})"
            )
        sentences.append(
            f"grain {g} is Saint-Venant–Kirchhoff (λ = {m.lam / 1e6:.4g} MPa, μ = {m.mu / 1e6:.4g} MPa), a law "
            f"that loses stability in compression, and its material points are past it: {', and '.join(clauses)}. "
            "This failure may be the material's, not the solver's: use neo_hookean for large compression "
            '(docs/method.md, "Saint-Venant–Kirchhoff in compression").'
        )
    return "\n".join(sentences) or None
