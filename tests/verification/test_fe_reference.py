"""The finite-strain FE reference of paper §6.1 (`fe_disk.py`) checked on its own, before
softgrain is measured against it.

References: each law's stress and tangent against central differences of its energy and
stress, the classical small-strain solution of an elastic cylinder between rigid
plates (`softgrain.reference.cylinder_plates_force`, exact as d → 0), the FE's own mesh
convergence, and its insensitivity to the contact penalty.
"""

import numpy as np
import pytest

from softgrain.reference import cylinder_plates_force

from .fe_disk import LAWS, REFERENCE_D_OVER, plate_force, reference_force

D, MU = 0.02, 1.5e6
D_OVER = np.array(REFERENCE_D_OVER)
LATE = D_OVER >= 0.05


def _deformations(count: int = 20, seed: int = 12) -> np.ndarray:
    """``count`` deformation gradients F = I + H, |H_ij| ≤ 0.3 (J ≥ 0.4), as a field of
    shape 2 × 2 × 1 × count."""
    return np.eye(2)[:, :, None, None] + np.random.default_rng(seed).uniform(-0.3, 0.3, (2, 2, 1, count))


def _unit(i: int, j: int, like: np.ndarray) -> np.ndarray:
    e = np.zeros_like(like)
    e[i, j] = 1.0
    return e


@pytest.mark.parametrize("model", LAWS)
def test_stress_and_tangent_are_the_derivatives_of_the_energy(model):
    """P = ∂W/∂F and dv : (∂P/∂F) : du against central differences (step 10⁻⁶) at 20 random
    F, to 10⁻⁸ of the largest component (measured ≤ 1.1 × 10⁻¹⁰ for all three laws, the
    differences' rounding): the law the FE assembles is the W it is named after."""
    energy, piola, tangent = LAWS[model]
    lam, step = 3e6, 1e-6
    F = _deformations()
    P = piola(F, lam, MU)
    units = [(i, j, _unit(i, j, F)) for i in range(2) for j in range(2)]
    dW = np.array([(energy(F + step * e, lam, MU) - energy(F - step * e, lam, MU)) / (2 * step) for *_, e in units])
    assert np.max(np.abs(dW - P.reshape(dW.shape))) < 1e-8 * np.max(np.abs(P))
    for *_, du in units:
        dP = (piola(F + step * du, lam, MU) - piola(F - step * du, lam, MU)) / (2 * step)
        A = np.array([[tangent(F, du, _unit(i, j, F), lam, MU) for j in range(2)] for i in range(2)])
        assert np.max(np.abs(dP - A)) < 1e-8 * np.max(np.abs(A)), f"{model}: ∂P/∂F against its differences"


@pytest.mark.parametrize(("model", "lam"), [("neo_hookean", 100e6), ("neo_hookean", 3e6), ("linear_elastic", 100e6)])
def test_small_indentation_matches_the_classical_solution(model, lam):
    """At d/D ≤ 0.02 the finite-strain FE is within 2 % of the small-strain solution:
    measured 0.3–1.3 % (h-convergence of the contact onset and the first finite-strain
    terms, both O(d/D) there; for the linear elastic law only the contact's geometry is
    finite)."""
    early = D_OVER[:2]
    ratio = plate_force(early * D, D, lam, MU, n=16, model=model) / cylinder_plates_force(early * D, D, lam, MU)
    print(f"\n{model}, λ = {lam:.0e}: F_FE/F_classical at d/D = 0.01, 0.02:", np.round(ratio, 4))
    assert np.all(np.abs(ratio - 1) < 0.02)


def test_two_meshes_agree():
    """Halving the elements' size changes F by less than 1 % from d/D = 0.05 on, at
    λ = 3 MPa (measured 0.2–0.6 %, against 0.08–0.3 % at λ = 100 MPa, from 8 × 8 to 16 × 16
    quadrilaterals per quarter; 32 × 32 moves the 16 × 16 result by at most 0.17 %:
    `benchmarks/shape_functions.py --fe-convergence`), so 16 × 16 is a reference to about 0.3 %."""
    lam = 3e6
    change = reference_force(lam, 16)[LATE] / reference_force(lam, 8)[LATE] - 1
    print(f"\nλ = {lam:.0e}: F(n = 16)/F(n = 8) − 1 at d/D =", D_OVER[LATE], np.round(change, 5))
    assert np.all(np.abs(change) < 0.01)


def test_the_penalty_is_stiff_enough():
    """Ten times the plate's penalty moves F by less than 0.05 % (measured 0.01 %):
    the penetration it allows is negligible."""
    base = reference_force(3e6, 8)[LATE]
    stiff = plate_force(D_OVER[LATE] * D, D, 3e6, MU, n=8, penalty=1e5 * (3e6 + 2 * MU) / (D / 2))
    assert np.all(np.abs(stiff / base - 1) < 5e-4)


def test_an_unknown_law_is_refused():
    """A law fe_disk does not have is a ValueError naming it and the laws it has, before any work
    (any name but neo_hookean was taken for Saint-Venant-Kirchhoff)."""
    says = "unknown material law 'mooney_rivlin'; fe_disk has 'neo_hookean', 'saint_venant_kirchhoff', 'linear_elastic'"
    with pytest.raises(ValueError, match=f"^{says}$"):
        plate_force([1e-4], D, 3e6, MU, n=2, model="mooney_rivlin")
