"""Paper §6.1 at test size: a Neo-Hookean disk (D = 20 mm) between a fixed
bottom plate and a top plate moving down at 0.5 m/s (Δt = 1 µs).

Reference: the classical small-strain solution for an elastic cylinder
compressed between two rigid plates (Johnson, *Contact Mechanics*, 1985;
Puttock & Thwaite, 1969), δ = (2P/πE*)(2 ln(4R/b) − 1), b = √(4PR/πE*), with
δ = 2d the approach of the plates and d the displacement of the centre,
measured from first contact (`softgrain.plot.force_displacement`: the first
output row with a plate force; gap-based detection starts contact when the
material touches). F is the mean of the two plate forces, averaged over
windows of ±0.004 D in d so that the grain's rocking between the plates
(period ≈ 1 ms) averages out.
"""

import numpy as np
import pytest

from softgrain.config import load_scenario
from softgrain.plot import force_displacement
from softgrain.reference import cylinder_plates_force
from softgrain.simulation import run

from ..conftest import DEMO

D = 0.02
WINDOWS = [0.01, 0.02, 0.03, 0.04, 0.05]


def compress(cell: float, lam: float = 100e6, travel: float = 2e-3, anti_locking: str = "fbar") -> dict:
    overrides = [f"discretisation.cell_size={cell}", f"material.rubber.lambda={lam}",
                 f"stop.wall_displacement={travel}", "output.every=10", f"discretisation.anti_locking={anti_locking}"]  # fmt: skip
    return run(load_scenario(DEMO, overrides))


def force_ratios(series: dict, lam: float = 100e6) -> np.ndarray:
    """F / F_classical at each d/D window (NaN where the run has no data)."""
    d, force = force_displacement(series)
    out = []
    for x in WINDOWS:
        m = np.abs(d / D - x) < 0.004
        out.append(force[m].mean() / cylinder_plates_force(x * D, D, lam, 1.5e6) if m.any() else np.nan)
    return np.array(out)


@pytest.fixture(scope="module")
def ratios():
    return {cell: force_ratios(compress(cell)) for cell in (2e-3, 1e-3)}


def test_refinement_keeps_the_force_within_five_percent(ratios):
    """Over 0.01 ≤ d/D ≤ 0.04 (both runs reach it) the forces at h = D/10 and h = D/20 agree
    within 5 % of each other and of the classical solution. Five per cent is the classical
    solution's own reach at these indentations (small-strain contact of a cylinder between
    plates; it neglects the finite strain and the shape change of the grain); the two grids
    differ by 0.6–3.1 % and lie 0.1–3.2 % from it (the printed table)."""
    coarse, fine = (ratios[c][:4] for c in (2e-3, 1e-3))
    print("\nF/F_classical at d/D =", WINDOWS)
    for cell, r in ratios.items():
        print(f"  h = {cell * 1e3:g} mm: " + "  ".join(f"{v:.3f}" for v in r))
    assert np.all(np.isfinite(coarse)) and np.all(np.isfinite(fine))
    assert np.all(np.abs(fine / coarse - 1) < 0.05)
    assert np.all(np.abs(coarse - 1) < 0.05) and np.all(np.abs(fine - 1) < 0.05)


def test_force_within_ten_percent_of_the_classical_solution(ratios):
    """At h = D/20 the force is within 10 % of the classical solution over
    0.01 ≤ d/D ≤ 0.05: 10 % is the issue's criterion; the discretisation
    error measured at h = D/10 is about twice that at small d, so D/20 is the
    coarsest grid expected to meet it."""
    fine = ratios[1e-3]
    assert np.all(np.isfinite(fine))
    assert np.all(np.abs(fine - 1) < 0.10), fine


def test_neo_hookean_stress_grows_with_lambda():
    """Paper Fig. 9: at a given γ_yy, |S_yy| increases with λ (0, 3, 100 MPa);
    compared at γ_yy = −0.5 % (reached by all three runs)."""
    s_at = []
    for lam in (0.0, 3e6, 100e6):
        s = compress(2e-3, lam, travel=1e-3)
        g, syy = -s["gamma_yy_mean"], -s["S_yy_mean"]
        order = np.argsort(g)
        s_at.append(np.interp(0.005, g[order], syy[order]))
    print("\n-S_yy at -gamma_yy = 0.5 %:", s_at)
    assert s_at[0] < s_at[1] < s_at[2]


def test_fbar_relieves_volumetric_locking():
    """At ν = 0.49 standard bilinear MPM locks: F-bar must bring the force of
    the λ = 100 MPa grain closer to the classical solution at every d/D
    (h = D/10, where locking is strongest)."""
    locked = force_ratios(compress(2e-3, anti_locking="none"))
    fbar = force_ratios(compress(2e-3, anti_locking="fbar"))
    print("\nF/F_classical, h = 2 mm, none:", np.round(locked, 3), " fbar:", np.round(fbar, 3))
    ok = np.isfinite(locked) & np.isfinite(fbar)
    assert ok.sum() >= 4
    assert np.all(np.abs(fbar[ok] - 1) < np.abs(locked[ok] - 1))


def quasi_static_force_ratios(shape: str, lam: float, fe: np.ndarray, at: np.ndarray) -> np.ndarray:
    """F/F_FE at `at` (d/D) for the §6.1 grain compressed quasi-statically at h = D/10."""
    overrides = [f"discretisation.shape_functions={shape}", f"material.rubber.lambda={lam}",
                 "discretisation.cell_size=2e-3", "time.integrator=quasi_static", "time.dt=1e-3",
                 "wall.top.velocity=[0,-0.02]", f"stop.wall_displacement={2.1 * 0.1 * D}", "output.every=1"]  # fmt: skip
    d, force = force_displacement(run(load_scenario(DEMO, overrides)))
    return np.array([force[np.abs(d / D - x) < 0.004].mean() for x in at]) / fe


def test_quadratic_b_splines_keep_more_of_the_large_strain_force():
    """Issue 12 §3, pinned: quasi-statically (no inertia, so nothing but the grain carries the
    plates' force), bilinear MPM falls away from the finite-strain FE reference
    (`fe_disk.py`, converged to 0.3 %) as the grain flattens, because a point's F takes the
    gradient of the cell it is in and each cell crossing loses part of the deformation
    (`benchmarks/shape_functions.py` shows it growing as h is refined). At h = D/10 and
    λ = 3 MPa bilinear is 12 % below the FE at d/D = 0.05 and 32–34 % below at 0.08–0.1
    (measured); C¹ quadratic B-splines are 17 %, 28 % and 22 % below. Asserted: the bilinear
    error grows by more than 15 points from d/D = 0.05 to 0.1, and beyond d/D = 0.08 the
    splines are closer to the FE than bilinear by more than 3 points."""
    from .fe_disk import REFERENCE_D_OVER, reference_force

    at = np.array(REFERENCE_D_OVER[2:])
    fe = reference_force(3e6)[2:]
    bilinear = quasi_static_force_ratios("bilinear", 3e6, fe, at)
    spline = quasi_static_force_ratios("quadratic_bspline", 3e6, fe, at)
    print("\nF/F_FE at d/D =", at, " bilinear:", np.round(bilinear, 3), " quadratic B-spline:", np.round(spline, 3))
    assert (1 - bilinear[2]) - (1 - bilinear[0]) > 0.15
    assert np.all(np.abs(1 - spline[1:]) < np.abs(1 - bilinear[1:]) - 0.03)
