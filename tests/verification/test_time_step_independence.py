"""The §6.1 grain's force curve does not depend on Δt: all five cases of the paper's §6.1
(examples/single_grain/*.toml: linear elastic, Neo-Hookean λ = 0, 3 and 100 MPa,
Saint-Venant–Kirchhoff) at h = D/10, top wall at 0.5 m/s to 2 mm of travel, with the
adaptive step at Δt = 100 µs, 50 µs and 25 µs (none of them retries a step). The runs get
through at up to 400 µs without a retry, but from 200 µs on a step moves the centre by more
than half a window and the windows' means differ by 12–25 % from 25 µs
(λ = 0 … 100 MPa): 100 µs is the largest Δt this measure can check.

Reference: convergence in Δt. The curve is F against d (the plate force against the centre
displacement from first contact, `softgrain.measures.force_displacement`), averaged over
windows of ±0.004 D at d/D = 0.01 … 0.05 as in test_single_grain.py, so that the grain's
rocking between the plates averages out. Backward Euler damps that rocking and the elastic
waves at first order in Δt, so the curves approach each other as Δt halves.
Measured on this grid (largest change over the windows, `pytest -s`): 2.6–12.1 % at 100 µs
(the most for λ = 0 and 3 MPa, whose waves are slowest), 1.0–1.9 % at 50 µs. Asserted: at
Δt/2 within 3 % of Δt/4 and at Δt within 15 %; the margins over the measured worst cover
another platform's round-off moving the step at which a row of contact nodes switches on."""

import numpy as np
import pytest

from softgrain.config import load_scenario
from softgrain.measures import force_displacement
from softgrain.simulation import run

from ..conftest import ROOT

D = 0.02
WINDOWS = np.array([0.01, 0.02, 0.03, 0.04, 0.05])
CASES = ["linear_elastic", "neo_hookean_lambda0", "neo_hookean_lambda3", "neo_hookean_lambda100",
         "saint_venant_kirchhoff"]  # fmt: skip
DTS = (1e-4, 5e-5, 2.5e-5)


def curve(case: str, dt: float) -> np.ndarray:
    overrides = ["discretisation.cell_size=2e-3", "stop.wall_displacement=2e-3", f"time.dt={dt!r}",
                 f"time.dt_max={dt!r}", "output.every=1", "output.vtk_every=0", "solver.threads=1"]  # fmt: skip
    series = run(load_scenario(ROOT / "examples" / "single_grain" / f"{case}.toml", overrides))
    assert series["retries"][-1] == 0, f"{case} at {dt:g} s retried a step"
    d, force = force_displacement(series)
    return np.array([force[np.abs(d / D - x) < 0.004].mean() for x in WINDOWS])


@pytest.mark.parametrize("case", CASES)
def test_the_force_curve_converges_as_dt_halves(case):
    f_dt, f_half, f_quarter = (curve(case, dt) for dt in DTS)
    change = [float(np.max(np.abs(f - f_quarter) / f_quarter)) for f in (f_dt, f_half)]
    print(f"{case}: largest change against Δt/4 = {DTS[2]:g} s: {100 * change[0]:.1f} % at {DTS[0]:g} s, "
          f"{100 * change[1]:.1f} % at {DTS[1]:g} s")  # fmt: skip
    assert change[1] < 0.03, f"{case}: Δt/2 is {100 * change[1]:.1f} % off Δt/4"
    assert change[0] < 0.15, f"{case}: Δt is {100 * change[0]:.1f} % off Δt/4"
