"""Saint-Venant–Kirchhoff's loss of stability in compression (softgrain.stability) against
its references: the acoustic tensor against the definition Q_ik = 𝔸_iJkL n_J n_L with 𝔸 the
central-difference derivative of Π = F S (step 1e-6: truncation and round-off ~1e-9 of
λ + 2μ, a wrong term ~μ = 0.015 (λ + 2μ)); the critical stretches against the closed forms
of the module's docstring (round-off: 1e-12 of λ + 2μ)."""

import numpy as np
import pytest

from softgrain.stability import (
    acoustic_minimum,
    equibiaxial_critical_stretch,
    second_piola,
    stretch_hessian_minimum,
    uniaxial_critical_stretch,
    uniaxial_path,
)

LAM, MU = 100e6, 1.5e6
SCALE = LAM + 2 * MU


def first_piola(F):
    return F @ second_piola(F, LAM, MU)


def acoustic_by_differences(F, n):
    """Q(n) from the central-difference tangent of Π(F) (plane strain, in-plane)."""
    A = np.zeros((2, 2, 2, 2))
    h = 1e-6
    for k in range(2):
        for L in range(2):
            dF = np.zeros((2, 2))
            dF[k, L] = h
            A[:, :, k, L] = (first_piola(F + dF) - first_piola(F - dF)) / (2 * h)
    return np.einsum("iJkL,J,L->ik", A, n, n)


@pytest.mark.parametrize("F", [np.diag([0.9, 1.08]), np.array([[0.85, 0.12], [-0.04, 1.1]]), np.diag([0.97, 0.97])])
def test_acoustic_minimum_is_that_of_the_tangent(F):
    theta = np.arange(720) * np.pi / 720
    brute = min(np.linalg.eigvalsh(acoustic_by_differences(F, np.array([np.cos(t), np.sin(t)])))[0] for t in theta)
    assert acoustic_minimum(F, LAM, MU, directions=720) == pytest.approx(brute, abs=1e-9 * SCALE)


def test_equibiaxial_compression_loses_ellipticity_at_the_closed_form_stretch():
    critical = equibiaxial_critical_stretch(LAM, MU)
    assert critical == pytest.approx(np.sqrt(101.5 / 103), rel=1e-15)
    for a in (1.0, critical * (1 + 1e-4), critical, critical * (1 - 1e-4), 0.9):
        expected = (LAM + 2 * MU) * a**2 - (LAM + MU)
        assert acoustic_minimum(np.diag([a, a]), LAM, MU) == pytest.approx(expected, abs=1e-12 * SCALE)
    assert acoustic_minimum(np.diag([critical * (1 + 1e-4)] * 2), LAM, MU) > 0
    assert acoustic_minimum(np.diag([critical * (1 - 1e-4)] * 2), LAM, MU) < 0


def test_uniaxial_plane_strain_limit_point_is_one_over_root_three():
    limit = 1 / np.sqrt(3)
    for a in (0.9, limit * (1 + 1e-4), limit, limit * (1 - 1e-4), 0.5):
        F = uniaxial_path(a, LAM, MU)
        assert second_piola(F, LAM, MU)[1, 1] == pytest.approx(0.0, abs=1e-12 * SCALE)  # lateral stress free
        b = F[1, 1]
        # det H = 4μ(λ + μ) b² (3a² − 1)/2 and tr H = S₁₁ + (λ + 2μ)(a² + b²), S₁₁ = E* (a² − 1)/2
        det = 4 * MU * (LAM + MU) * b**2 * (3 * a**2 - 1) / 2
        trace = 4 * MU * (LAM + MU) / (LAM + 2 * MU) * (a**2 - 1) / 2 + (LAM + 2 * MU) * (a**2 + b**2)
        smaller = 2 * det / (trace + np.sqrt(trace**2 - 4 * det))
        assert stretch_hessian_minimum(F, LAM, MU) == pytest.approx(smaller, abs=1e-12 * SCALE)
    assert stretch_hessian_minimum(uniaxial_path(limit * (1 + 1e-4), LAM, MU), LAM, MU) > 0
    assert stretch_hessian_minimum(uniaxial_path(limit * (1 - 1e-4), LAM, MU), LAM, MU) < 0


def _stretch_hessian(a, b):
    """∂²W/∂a_i∂a_j by central differences of W(a, b) = λ/2 (γ₁ + γ₂)² + μ (γ₁² + γ₂²)."""
    def W(x, y):
        g1, g2 = (x**2 - 1) / 2, (y**2 - 1) / 2
        return LAM / 2 * (g1 + g2) ** 2 + MU * (g1**2 + g2**2)

    h = 1e-4
    H = np.empty((2, 2))
    H[0, 0] = (W(a + h, b) - 2 * W(a, b) + W(a - h, b)) / h**2
    H[1, 1] = (W(a, b + h) - 2 * W(a, b) + W(a, b - h)) / h**2
    H[0, 1] = H[1, 0] = (W(a + h, b + h) - W(a + h, b - h) - W(a - h, b + h) + W(a - h, b - h)) / (4 * h**2)
    return H


def test_stretch_hessian_is_the_second_derivative_of_the_energy():
    for a, b in ((0.9, 1.1), (0.7, 1.2), (0.55, 1.3)):
        H = _stretch_hessian(a, b)
        assert stretch_hessian_minimum(np.diag([a, b]), LAM, MU) == pytest.approx(np.linalg.eigvalsh(H)[0],
                                                                                  abs=1e-6 * SCALE)  # fmt: skip


def test_uniaxial_compression_loses_ellipticity_between_the_limit_point_and_one():
    critical = uniaxial_critical_stretch(LAM, MU)
    assert 1 / np.sqrt(3) < critical < 1
    assert critical == pytest.approx(0.6315, abs=1e-4)  # the bisection's root, as docs/method.md quotes it
    assert acoustic_minimum(uniaxial_path(critical * 1.001, LAM, MU), LAM, MU) > 0
    assert acoustic_minimum(uniaxial_path(critical * 0.999, LAM, MU), LAM, MU) < 0
