"""Issue 12 §3: the five §6.1 cases (examples/single_grain/*.toml) against the finite-strain FE
reference (`fe_disk.py`) up to d/D = 0.1, with the tolerance each resolution earns.

The combination that meets the reference: quadratic B-splines with wall contacts held at the
material points (`solver.contact_detection = "point"`), quasi-statically (`time.integrator =
"quasi_static"`: no inertia, so the grain alone carries the plates' force; docs/method.md,
"Wall contacts at material points"). Each example is run as it is, with only the grid, the
shape functions, the contact rule and the loading overridden: the top plate moves 10 µm per
step of 0.25 ms (`time.dt_max` holds it there; Δt halves where the rotation limit of
docs/method.md falls below it, and a step that fails is retried at half its Δt, which λ = 100 MPa
needs once past d/D = 0.095). F is the mean of the two plate forces averaged over
±0.004 D about each d/D (`benchmarks/shape_functions.py`'s measure), F_FE the reference's force at
that d/D with 8 × 8 quadrilaterals per quarter: within 1.1 % of 16 × 16 at d/D = 0.02 and
0.6 % from 0.05 on (measured for all five cases; 16 × 16 costs 10 s a law instead of 3), always
below it.

Runs in its own file so that pytest-xdist's `--dist loadfile` gives it a worker of its own.
"""

from functools import lru_cache

import numpy as np
import pytest

from softgrain.config import load_scenario
from softgrain.measures import force_displacement
from softgrain.simulation import run

from ..conftest import ROOT
from .fe_disk import plate_force

D, MU = 0.02, 1.5e6
AT = np.array([0.02, 0.05, 0.08, 0.1])
"""The d/D compared: one small indentation, where a contact patch is a few points wide and the
force furthest from the FE, and three at large strain."""

CASES = {
    "neo_hookean_lambda0": (0.0, "neo_hookean", 0.1),
    "neo_hookean_lambda3": (3e6, "neo_hookean", 0.1),
    "neo_hookean_lambda100": (100e6, "neo_hookean", 0.1),
    "saint_venant_kirchhoff": (100e6, "saint_venant_kirchhoff", 0.08),
    "linear_elastic": (100e6, "linear_elastic", 0.1),
}
"""Each case's Lamé λ and law for the FE, and the largest d/D compared. Saint-Venant–Kirchhoff
stops at 0.08: the FE loses strong ellipticity only at d/D ≈ 0.125, but softgrain's points
under the plates carry more pressure and lose it first (21 of 1258 points at h = D/20 by
d/D ≈ 0.097, the step that fails when retries are forbidden), after which the solution is not
unique (docs/method.md, "Saint-Venant–Kirchhoff in compression"). At d/D = 0.1 it measured
1.067 at h = D/10 and 1.029 at D/20, not asserted. The linear elastic law, W = λ/2 (tr ε)² + μ ε:ε
with ε = sym(F − I), is not objective, but both codes minimise the same W(F) (fe_disk.py), and
it is convex in F, so the FE problem (linear in u but for the plate, met at y + u_y) has one
solution at every d/D: it is compared to 0.1. That solution is not the finite-strain one of an
objective material: its points under the plates' edges rotate by up to 0.35 rad at d/D = 0.1,
where a rotation alone strains the law by 1 − cos θ = 0.06 against the largest |ε| = 0.31, and
its FE force is 16 % below Neo-Hookean's at the same λ (5.5 % at 0.05)."""

COARSE, FINE = 2e-3, 1e-3
"""h = D/10 and D/20 (m)."""

TOLERANCE = {COARSE: (0.15, 0.10), FINE: (0.05, 0.04)}
"""|F/F_FE − 1| allowed at d/D = 0.02 and at d/D ≥ 0.05, for each h. Measured against the 16 × 16
FE (`benchmarks/shape_functions.py`'s), at d/D = 0.02, 0.05, 0.08, 0.1:

| case | h = D/10 | h = D/20 |
|---|---|---|
| neo_hookean_lambda0 | 0.956, 0.976, 0.977, 0.976 | 1.001, 1.000, 0.993, 0.993 |
| neo_hookean_lambda3 | 0.924, 0.976, 0.970, 0.970 | 0.994, 0.993, 0.984, 0.993 |
| neo_hookean_lambda100 | 0.890, 0.924, 0.955, 0.970 | 0.991, 0.983, 0.990, 0.986 |
| saint_venant_kirchhoff | 0.929, 0.977, 1.000, (1.011) | 0.992, 0.991, 0.999, (1.006) |
| linear_elastic | 0.938, 0.953, 1.000, 1.000 | 0.993, 0.991, 0.991, 0.991 |

(`.venv/bin/python benchmarks/shape_functions.py --cases neo_hookean_lambda0 neo_hookean_lambda3
neo_hookean_lambda100 saint_venant_kirchhoff linear_elastic --cells 2e-3 1e-3 --threads 1 --dt 2.5e-4
--travel-per-step 1e-5 --set time.dt_max=2.5e-4 --shapes quadratic_bspline --set
solver.contact_detection=point`, this test's loading; the D/20 runs of λ = 100 MPa and SVK, 20 s and
more each, are not in the test). Against the test's 8 × 8 FE they read up to 1.2 % higher at d/D =
0.02 and 0.6 % from 0.05 on (`pytest -s` prints them). The force approaches the FE from below as h
falls, the contact holding each point's rim where the plate touches it
(docs/method.md, "Contacts at material points"). The table is of commit b491148, before the outer
points held the disk's outline (docs/method.md, "The surface of a grain"); at fb39c59, against the
8 × 8 FE (`pytest -s`): at D/10 λ = 0 0.994, 0.979, 0.977, 0.979, λ = 3 MPa 0.959, 0.975, 0.955,
0.969, λ = 100 MPa 0.914, 0.937, 0.942, 0.951, SVK 0.942, 0.966, 0.993, linear elastic 0.948,
0.961, 1.015, 1.001; at D/20 λ = 0 1.012, 1.004, 0.993, 0.999, λ = 3 MPa 1.000, 0.995, 0.985,
0.983, linear elastic 1.011, 0.997, 1.001, 0.993: all within the same tolerances. The worst as the test reads it: at D/10, λ = 100 MPa,
10.4 % at d/D = 0.02 and 7.4 % from 0.05 on; at D/20, λ = 0 1.2 % at 0.02 and λ = 100 MPa 1.5 %
from 0.05 on (λ = 3 MPa: 0.4 % and 1.2 %). Each tolerance is the worst measured when it was set,
before B-spline nodes with a sliver of the grain's mass were dropped (`BSPLINE_MASS_CUTOFF` in
crates/core/src/implicit/mod.rs; 11.5 and 7.3 % at D/10, 2.6 and 1.4 % at D/20), plus 2.4–3.5
points for the loading: the force depends
on the plate travel per step and on where retried steps halve Δt (λ = 100 MPa at D/10 moved by up to
3.6–5.1 points between 5 and 20 µm per step with the contact at the point's centre, towards the FE;
λ = 3 MPa by ≤ 1.2 points; at D/20 by ≤ 1.1 points). With the contact rule switched to "gap" every
case fails at D/10: λ = 0 reads 0.702, 0.849, 0.724, 0.789, λ = 3 MPa 0.663, 0.827, 0.725, 0.783,
λ = 100 MPa 0.673, 0.797, 0.728, 0.766, SVK 0.697, 0.838, 0.804 (a throwaway run of this test)."""

CONVERGED = ("neo_hookean_lambda0", "neo_hookean_lambda3", "linear_elastic")
"""The cases run at h = D/20 as well (λ = 0, λ = 3 MPa and linear elastic: 15, 20 and 8 s,
`pytest --durations` at commit 94ffeaf; λ = 100 MPa and SVK took 35 s when last measured, before
the grains' outline): no locking, and the largest errors; and the linear elastic one, whose
constant tangent keeps its D/20 run at λ = 100 MPa cheap."""


@lru_cache
def fe_force(case: str) -> np.ndarray:
    lam, model, _ = CASES[case]
    return plate_force(AT * D, D, lam, MU, n=8, model=model)


def loading(cell: float, up_to: float, shapes: str = "quadratic_bspline", contact: str = "point") -> list[str]:
    """The overrides of the module docstring: grid, shape functions, contact rule, and the quasi-static
    loading (the top plate 10 µm per 0.25 ms step) run until the window of d/D = `up_to` is passed."""
    return [f"discretisation.shape_functions={shapes}", f"solver.contact_detection={contact}",
            f"discretisation.cell_size={cell!r}", "time.integrator=quasi_static", "time.dt=2.5e-4",
            "time.dt_max=2.5e-4", "wall.top.velocity=[0,-0.04]", f"stop.wall_displacement={2.1 * (up_to + 0.004) * D!r}",
            "output.every=1", "output.vtk_every=0", "solver.threads=1"]  # fmt: skip


def window_means(series: dict, up_to: float) -> np.ndarray:
    """F (N/m) averaged over ±0.004 D about each d/D of `AT` (NaN beyond `up_to`), d and F as
    `force_displacement` reads them from the series."""
    d, force = force_displacement(series)
    return np.array([force[np.abs(d / D - x) < 0.004].mean() if x <= up_to + 1e-12 else np.nan for x in AT])


@lru_cache
def force_ratios(case: str, cell: float) -> np.ndarray:
    """F/F_FE at `AT` (NaN beyond the case's largest d/D) for the case at cell size `cell`."""
    up_to = CASES[case][2]
    series = run(load_scenario(ROOT / "examples" / "single_grain" / f"{case}.toml", loading(cell, up_to)))
    ratios = window_means(series, up_to) / fe_force(case)
    print(f"\n{case}, h = D/{D / cell:.0f}: F/F_FE at d/D = {AT}: {np.round(ratios, 3)} "
          f"({series['retries'][-1]} retried steps)")  # fmt: skip
    return ratios


def check_tolerance(case: str, cell: float) -> None:
    ratios = force_ratios(case, cell)
    valid = ~np.isnan(ratios)
    assert valid.sum() >= 3, f"{case}: the run did not reach d/D = {AT[valid.sum()]}"
    error = np.abs(ratios[valid] - 1)
    allowed = np.where(AT[valid] < 0.05, *TOLERANCE[cell])
    assert np.all(error < allowed), (
        f"{case}, h = D/{D / cell:.0f}: F/F_FE = {np.round(ratios, 3)} at d/D = {AT}, allowed ±{TOLERANCE[cell]}")


@pytest.mark.parametrize("case", CASES)
def test_force_within_the_tolerance_of_h_D10(case):
    """At h = D/10 every case is within `TOLERANCE` of the FE from d/D = 0.02 to its largest."""
    check_tolerance(case, COARSE)


@pytest.mark.parametrize("case", CONVERGED)
def test_refining_to_h_D20_brings_the_force_to_the_fe(case):
    """At h = D/20 the case is within the finer `TOLERANCE`, and its largest error over the d/D
    compared is smaller than at D/10 (measured: 1.2 against 2.3 %, 1.7 against 4.5 %, 1.1 against
    5.2 % for λ = 0, λ = 3 MPa and linear elastic; 1.2 against 3.3 %, 1.2 against 6.6 %, 0.8 against
    5.4 % with each point's rim, b491148). Not at every d/D: the linear elastic grain is within
    1.5 % at d/D = 0.08 and 0.1 at D/10 already, where D/20 reads 0.1 and 0.7 % off.

    No order is asserted: past D/20 the error falls slowly. Against the FE extrapolated from 8, 16
    and 32 quadrilaterals per quarter (1.5–1.6 % above the 8 × 8 at d/D = 0.02), the largest error
    over the d/D compared is 4.9, 0.79, 0.57 % for λ = 0 at D/10, D/20, D/40; 8.0, 1.7, 1.05 % for
    λ = 3 MPa; 6.7, 1.3, 1.1 % linear elastic (observed orders 2.3–2.6, then 0.2–0.7; before
    B-spline nodes with a sliver of the grain's mass were dropped, 5.7, 1.2, 0.75; 9.1, 1.7, 3.9 with
    7 retried steps at D/40; 8.0, 2.1, 1.3). The order is asserted where the reference is exact:
    crates/core/tests/vibration.rs, the disk's breathing mode."""
    check_tolerance(case, FINE)
    coarse, fine = (np.nanmax(np.abs(force_ratios(case, cell) - 1)) for cell in (COARSE, FINE))
    assert fine < coarse, f"{case}: largest |F/F_FE − 1| {fine:.3f} at D/20, {coarse:.3f} at D/10"
