"""Issue 12 §3, the single grain at large strain: the §6.1 disk compressed quasi-statically
between frictionless plates against the finite-strain FE reference (`fe_disk.py`). Its own
file, apart from `test_single_grain.py`, so that the two run on different test workers."""

import numpy as np

from softgrain.config import load_scenario
from softgrain.measures import force_displacement
from softgrain.simulation import run

from ..conftest import DEMO

D = 0.02


def quasi_static_force_ratios(shape: str, lam: float, fe: np.ndarray, at: np.ndarray) -> np.ndarray:
    """F/F_FE at `at` (d/D) for the §6.1 grain compressed quasi-statically at h = D/10, in steps
    of a fixed 0.25 ms (5 µm of plate travel; `time.dt_min` forbids retries): bilinear MPM's force
    depends on Δt here, so an adaptive Δt would tie the numbers to the solver's retry path.
    Contacts by the gap rule for both, so that only the shape functions differ."""
    overrides = [f"discretisation.shape_functions={shape}", f"material.rubber.lambda={lam}", "solver.contact_detection=gap",
                 "discretisation.cell_size=2e-3", "time.integrator=quasi_static",
                 "time.dt=2.5e-4", "time.dt_min=2.5e-4",
                 "wall.top.velocity=[0,-0.02]", f"stop.wall_displacement={2.1 * 0.1 * D}", "output.every=1"]  # fmt: skip
    d, force = force_displacement(run(load_scenario(DEMO, overrides)))
    return np.array([force[np.abs(d / D - x) < 0.004].mean() for x in at]) / fe


def test_quadratic_b_splines_keep_more_of_the_large_strain_force():
    """Issue 12 §3, pinned: quasi-statically (no inertia, so nothing but the grain carries the
    plates' force), bilinear MPM falls away from the finite-strain FE reference
    (`fe_disk.py`, converged to 0.3 %) as the grain flattens, because a point's F takes the
    gradient of the cell it is in and each cell crossing loses part of the deformation
    (`benchmarks/shape_functions.py` shows it growing as h is refined). At h = D/10,
    λ = 3 MPa and Δt = 0.25 ms bilinear is 18 % below the FE at d/D = 0.05 and 35 % below at
    0.08–0.1 (measured); C¹ quadratic B-splines are 18 %, 28 % and 22 % below. The bilinear
    deficit also grows as Δt is refined (at 0.125 ms: 20 %, 38 % and 39 %), the splines' moves
    by under 0.6 points. Asserted: the bilinear error grows by more than 15 points from
    d/D = 0.05 to 0.1, and beyond d/D = 0.08 the splines are closer to the FE than bilinear by
    more than 3 points."""
    from .fe_disk import REFERENCE_D_OVER, reference_force

    at = np.array(REFERENCE_D_OVER[2:])
    fe = reference_force(3e6)[2:]
    bilinear = quasi_static_force_ratios("bilinear", 3e6, fe, at)
    spline = quasi_static_force_ratios("quadratic_bspline", 3e6, fe, at)
    print("\nF/F_FE at d/D =", at, " bilinear:", np.round(bilinear, 3), " quadratic B-spline:", np.round(spline, 3))
    assert (1 - bilinear[2]) - (1 - bilinear[0]) > 0.15
    assert np.all(np.abs(1 - spline[1:]) < np.abs(1 - bilinear[1:]) - 0.03)
