"""Paper §6.1 at test size: a Neo-Hookean disk (D = 20 mm) between a fixed
bottom plate and a top plate moving down at 0.5 m/s (Δt = 1 µs).

Reference: the classical small-strain solution for an elastic cylinder
compressed between two rigid plates (Johnson, *Contact Mechanics*, 1985;
Puttock & Thwaite, 1969), δ = (2P/πE*)(2 ln(4R/b) − 1), b = √(4PR/πE*), with
δ = 2d the approach of the plates and d the displacement of the centre,
measured from first contact (`softgrain.measures.force_displacement`: the first
output row with a plate force; the default point contacts start when the
material touches). F is the mean of the two plate forces, averaged over
windows of ±0.004 D in d so that the grain's rocking between the plates
(period ≈ 1 ms) averages out.

No convergence order is asserted here, because none exists: the classical solution is a
small-strain one, which the finite-strain grain does not converge to, and bilinear MPM does not
converge to the finite-strain solution either (docs/method.md, "The single grain at large
strain"). What is asserted is agreement within the classical solution's own reach. The single
grain's convergence order is asserted in crates/core/tests/vibration.rs, where the reference is
exact: the breathing period of a free disk against its Bessel root, second order with quadratic
B-splines (measured 2.02 and 1.93 over D/h = 10, 20, 40; bilinear reads 1.20 and 0.43 there).
test_single_grain_fe.py does not assert one either: against the FE (extrapolated from 8, 16 and
32 quadrilaterals per quarter), B-splines with point contacts reduce the largest error from D/10
to D/20 to D/40 (4.9 → 0.79 → 0.57 % for λ = 0, 8.0 → 1.7 → 1.05 % for λ = 3 MPa, 6.7 → 1.3 →
1.1 % linear elastic; docs/method.md), by less than an order would, so none is asserted.
"""

import numpy as np
import pytest

from softgrain.config import load_scenario
from softgrain.measures import force_displacement
from softgrain.reference import cylinder_plates_force, e_star
from softgrain.simulation import run

from ..conftest import DEMO

D = 0.02
WINDOWS = [0.01, 0.02, 0.03, 0.04, 0.05]


def compress(cell: float, lam: float = 100e6, travel: float = 2e-3, anti_locking: str = "fbar", *sets: str) -> dict:
    overrides = [f"discretisation.cell_size={cell}", f"material.rubber.lambda={lam}",
                 f"stop.wall_displacement={travel}", "output.every=10", f"discretisation.anti_locking={anti_locking}",
                 *sets]  # fmt: skip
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
def runs():
    """The λ = 100 MPa grain with F-bar at h = D/10 and D/20, shared by the tests below."""
    return {cell: compress(cell) for cell in (2e-3, 1e-3)}


@pytest.fixture(scope="module")
def ratios(runs):
    return {cell: force_ratios(series) for cell, series in runs.items()}


def resolved(cell: float) -> np.ndarray:
    """The windows whose classical contact, 2b = 2√(4PR/πE*) wide, spans at least 1.5 cells:
    narrower, a grid carries it on the two or three outer points under one cell, which bear like
    a small flat punch (at h = D/10 and d/D = 0.01, 2b is 1.1 cells and the force 4–5 % above
    the classical solution with either contact surface, points' rims or boundary arcs; at
    d/D = 0.005 it is 18–20 % above)."""
    x = np.array(WINDOWS)
    force = cylinder_plates_force(x * D, D, 100e6, 1.5e6)
    return 2 * np.sqrt(4 * force * D / 2 / (np.pi * e_star(100e6, 1.5e6))) >= 1.5 * cell


def test_refinement_keeps_the_force_within_five_percent(ratios):
    """Over 0.01 ≤ d/D ≤ 0.04 (both runs reach it), wherever the contact spans 1.5 cells
    (`resolved`: from d/D = 0.02 at h = D/10, from 0.01 at D/20), the forces at h = D/10 and
    h = D/20 agree within 5 % of each other and of the classical solution. Five per cent is
    the classical solution's own reach at these indentations (small-strain contact of a
    cylinder between plates; it neglects the finite strain and the shape change of the grain);
    with the default quadratic B-splines and point contacts the two grids differ by 0.6–1.6 %
    there and lie 0.5–3.2 % from it (the printed table)."""
    coarse, fine = (ratios[c][:4] for c in (2e-3, 1e-3))
    print("\nF/F_classical at d/D =", WINDOWS)
    for cell, r in ratios.items():
        print(f"  h = {cell * 1e3:g} mm: " + "  ".join(f"{v:.3f}" for v in r))
    both, fine_resolved = resolved(2e-3)[:4], resolved(1e-3)[:4]
    assert both.sum() == 3 and fine_resolved.all()
    assert np.all(np.isfinite(coarse)) and np.all(np.isfinite(fine))
    assert np.all(np.abs(fine[both] / coarse[both] - 1) < 0.05)
    assert np.all(np.abs(coarse[both] - 1) < 0.05) and np.all(np.abs(fine - 1) < 0.05)


def test_force_within_ten_percent_of_the_classical_solution(ratios):
    """At h = D/20 the force is within 10 % of the classical solution over
    0.01 ≤ d/D ≤ 0.05: 10 % is the issue's criterion; the discretisation
    error measured at h = D/10 is about twice that at small d, so D/20 is the
    coarsest grid expected to meet it."""
    fine = ratios[1e-3]
    assert np.all(np.isfinite(fine))
    assert np.all(np.abs(fine - 1) < 0.10), fine


def test_neo_hookean_stress_grows_with_lambda(runs):
    """Paper Fig. 9: at a given γ_yy, |S_yy| increases with λ (0, 3, 100 MPa);
    compared at γ_yy = −0.5 % (reached by all three runs; λ = 100 MPa's is the shared run)."""
    s_at = []
    for s in (compress(2e-3, 0.0, travel=1e-3), compress(2e-3, 3e6, travel=1e-3), runs[2e-3]):
        g, syy = -s["gamma_yy_mean"], -s["S_yy_mean"]
        order = np.argsort(g)
        s_at.append(np.interp(0.005, g[order], syy[order]))
    print("\n-S_yy at -gamma_yy = 0.5 %:", s_at)
    assert s_at[0] < s_at[1] < s_at[2]


def test_fbar_relieves_volumetric_locking():
    """At ν = 0.49 standard bilinear MPM locks: F-bar must bring the force of
    the λ = 100 MPa grain closer to the classical solution at every d/D
    (h = D/10, where locking is strongest; bilinear shape functions and the gap rule)."""
    paper = ("discretisation.shape_functions=bilinear", "solver.contact_detection=gap")
    locked, fbar = (force_ratios(compress(2e-3, 100e6, 2e-3, kind, *paper)) for kind in ("none", "fbar"))
    print("\nF/F_classical, h = 2 mm, none:", np.round(locked, 3), " fbar:", np.round(fbar, 3))
    ok = np.isfinite(locked) & np.isfinite(fbar)
    assert ok.sum() >= 4
    assert np.all(np.abs(fbar[ok] - 1) < np.abs(locked[ok] - 1))
