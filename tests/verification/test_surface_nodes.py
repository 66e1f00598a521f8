"""Issue 12: the §6.1 grain of λ = 3 MPa at h = D/40 with quadratic B-splines and point contacts,
quasi-statically (test_single_grain_fe.py's loading), steps through its flattened top row's
crossing of a half-cell line without a retry, and its force stays at the FE's.

When the row of points under the plate crosses y = (k + ½) h, where a point's B-spline stencil
changes, the few points not yet across still reach the node row beyond the surface at the edge of
its support: nodes of 1e-8 to 9e-6 of the grain's largest nodal mass that only those points'
strains constrain (with F-bar, only their cell's mean volume change). Compressed, Newton crept
along them (those nodes moved by 10²–10³ cells in the failed iterations): the first crossing under
load, at d/D ≈ 0.053, was retried three times, down to Δt/8, and the window mean of the force about
d/D = 0.05 read 4.7 % above the FE, because the retried steps crowd its samples towards the
window's top. The core now drops B-spline nodes below 1e-5 of the largest nodal mass and restricts
the shape functions of the points that reach them to the nodes kept, keeping mass and momenta
exact (`BSPLINE_MASS_CUTOFF` in crates/core/src/implicit/mod.rs, `Grid::restricted`;
docs/method.md, "Contacts at material points", its D/40 paragraph).

Reference: the step is within the controller's rotation limit (Δt stays 0.25 ms, the last step's
shortened to end the run), where
each grain's step has a minimum (docs/method.md, "The rotation limit"), so a retry there is a
failure of the discretisation, and none is allowed. The force is held to test_single_grain_fe.py's
D/20 tolerance (5 % at d/D = 0.02, 4 % at 0.05) against its 8 × 8 FE: refinement to D/40 must not
do worse than D/20 (both ratios are window means over tens of steps, far from the last bits of a
run). Measured 1.008 and 1.001 (with the defect: 1.008 and 1.047, 3 retries). About 6 s.
"""

import numpy as np

from softgrain.config import load_scenario
from softgrain.simulation import Simulation

from ..conftest import ROOT
from .test_single_grain_fe import AT, FINE, TOLERANCE, fe_force, loading, window_means

CELL = 5e-4
"""h = D/40 (m)."""

UP_TO = 0.05
"""The run stops past the window of d/D = 0.05 (at d/D ≈ 0.057), beyond the crossing at 0.053."""


def test_the_top_rows_crossing_needs_no_retry_and_keeps_the_force():
    sim = Simulation(load_scenario(ROOT / "examples" / "single_grain" / "neo_hookean_lambda3.toml",
                                   loading(CELL, UP_TO)))  # fmt: skip
    rows: list[dict] = []
    sim.run([lambda _s, row: rows.append(row)])
    series = {c: np.array([r[c] for r in rows]) for c in sim.columns}
    ratios = (window_means(series, UP_TO) / fe_force("neo_hookean_lambda3"))[AT <= UP_TO]
    print(f"\nh = D/40: F/F_FE at d/D = {AT[AT <= UP_TO]}: {np.round(ratios, 3)}, {len(sim.retried)} retried steps")
    assert sim.retried == [], f"retried steps: {[(step, dt) for step, dt, _ in sim.retried]}"
    allowed = np.where(AT[AT <= UP_TO] < 0.05, *TOLERANCE[FINE])
    assert np.all(np.abs(ratios - 1) < allowed), f"F/F_FE = {np.round(ratios, 3)}, allowed ±{TOLERANCE[FINE]}"
