"""The §6.1 grain's force curve does not depend on Δt: all five cases of the paper's §6.1
(examples/single_grain/*.toml: linear elastic, Neo-Hookean λ = 0, 3 and 100 MPa,
Saint-Venant–Kirchhoff) at h = D/10, top wall at 0.5 m/s to 2 mm of travel, with the
adaptive step at Δt = 100, 50, 25 and 12.5 µs (none of them retries a step), with the default
quadratic B-splines and point contacts. From 200 µs on a step moves the centre by more than
half a window: 100 µs is the largest Δt this measure can check.

Reference: convergence in Δt. The curve is F against d (the plate force against the centre
displacement from first contact, `softgrain.measures.force_displacement`), averaged over
windows of ±0.004 D at d/D = 0.01 … 0.05 as in test_single_grain.py, so that the grain's
rocking between the plates averages out. Backward Euler damps that rocking and the elastic
waves at first order in Δt, so the curves approach each other as Δt halves.
Measured on this grid (largest change over the windows against Δt/8, `pytest -s`): 9.4–11.8 %
at 100 µs, 3.1–4.8 % at 50 µs and 0.6–1.5 % at 25 µs. Asserted: the change falls at every
halving (bilinear shape functions with the gap rule do not: their Saint-Venant–Kirchhoff curve
reads 2.8 % at Δt and 3.4 % at Δt/2, the noise of points crossing cell edges), and it is below
2 % at Δt/4, 6 % at Δt/2 and 15 % at Δt; the margins over the measured worst cover another
platform's round-off moving the step at which a point meets a wall."""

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
DTS = (1e-4, 5e-5, 2.5e-5, 1.25e-5)
BOUNDS = (0.15, 0.06, 0.02)  # of the change against DTS[-1] at each of the others


def curve(case: str, dt: float) -> np.ndarray:
    overrides = ["discretisation.cell_size=2e-3", "stop.wall_displacement=2e-3", f"time.dt={dt!r}",
                 f"time.dt_max={dt!r}", "output.every=1", "output.vtk_every=0", "solver.threads=1"]  # fmt: skip
    series = run(load_scenario(ROOT / "examples" / "single_grain" / f"{case}.toml", overrides))
    assert series["retries"][-1] == 0, f"{case} at {dt:g} s retried a step"
    d, force = force_displacement(series)
    return np.array([force[np.abs(d / D - x) < 0.004].mean() for x in WINDOWS])


@pytest.mark.parametrize("case", CASES)
def test_the_force_curve_converges_as_dt_halves(case):
    *coarser, finest = (curve(case, dt) for dt in DTS)
    change = [float(np.max(np.abs(f - finest) / finest)) for f in coarser]
    print(f"{case}: largest change against Δt/8 = {DTS[-1]:g} s: "
          + ", ".join(f"{100 * c:.1f} % at {dt:g} s" for c, dt in zip(change, DTS)))  # fmt: skip
    assert all(a > b for a, b in zip(change, change[1:])), f"{case}: the changes {change} do not fall as Δt halves"
    for c, bound, dt in zip(change, BOUNDS, DTS):
        assert c < bound, f"{case}: Δt = {dt:g} s is {100 * c:.1f} % off Δt/8"
