"""Issue 12: grain–grain contact against the finite-strain FE reference (`fe_disk.py`), by symmetry.

Two equal disks of a §6.1 example (D = 20 mm, its material) stacked between two frictionless plates:
the bottom plate at y = 0, disk 1 centred at D/2, disk 2 at 3D/2, the top plate at 2D. Both plates
move towards y = D, each by t (10 µm per 0.25 ms step, test_single_grain_fe.py's loading, run by its
`loading` and measured by its `window_means`), so the plates close by d_total = 2t. The stack is
symmetric about y = D, where the disks meet: there the normal displacement is zero and, the contact
being frictionless, the shear traction is zero. So each disk is the single disk between a rigid
frictionless plate and the rigid frictionless plane y = D: each disk is compressed by d_total/2 = t,
and its centre approaches each of its two plates by d = d_total/4 = t/2, the FE's d (half a disk's
compression, as for the single disk pressed by a top plate travelling 2d). `force_displacement`
reads d = t/2 from the top plate's travel, so F(d)/F_FE(d) is the single test's measure unchanged.

Why both plates move: with the bottom plate fixed and the top one moving down by d_total, the plane
of symmetry is y = D − d_total/2, which crosses the grid (a cell at D/10 by d/D = 0.05), and the
quasi-static drag −M Δx_c/Δt² acts on disk 2 three times as on disk 1; the discrete problem is then
not symmetric: the centres' mirror asymmetry about that plane reads 1.2e-2 h by d/D = 0.024 (λ = 3
MPa, D/10, a throwaway run) against 5e-14 h here, with 12 retried steps. With both plates moving the
plane stays at y = D, a grid line (D/h = 10 is an integer), about which the grid, both disks' point
layouts ("rings", symmetric about both axes) and the loading are mirror images; and disk 2 sees the
grid exactly as the single disk does (translated by D = 10 h: the plane y = D in place of the fixed
plate y = 0, the top plate moving down 10 µm a step), so stack against single isolates the pair
contact from the grid. What still breaks the symmetry: the contact solve, which visits the points of
a pair in their order (mirror-image points are not in mirror order) and settles how the force splits
between mirror-image contacts to its tolerance, and the order of floating-point sums. Measured
(`stack`): with B-splines the centres stay mirror images about y = D and on one vertical line to
≤ 1e-12 h up to d/D = 0.024, both rules and both h; with bilinear shape functions the mirror
asymmetry reaches 1e-3–1e-2 h by d/D = 0.054, both rules (not investigated).

What limits the comparison to d/D ≤ 0.05: the stack of two frictionless disks is laterally unstable
(sliding apart lowers it, so a displacement-controlled stack gains energy; only the quasi-static drag
M/Δt² holds it). With the gap rule and B-splines the centres' lateral offset grows from round-off by
e^0.04 a step at d/D = 0.05–0.07 and e^0.15 at 0.09–0.11 (λ = 3 MPa, D/10: 2e-11 h at d/D = 0.054,
8e-4 h at 0.11), of the order the continuum's negative stiffness of about F/D gives against M/Δt²
(e^0.03 and e^0.07). With `"point"` and B-splines it stays within 8e-8 h to d/D = 0.054 (both λ, D/10
and D/20), and then leaves round-off earlier than with the gap rule: at D/10 the λ = 3 MPa stack has
slid off by d/D = 0.08 (offset 6 h), λ = 100 MPa holds to 0.08 (1e-3 h) and has slid off by 0.1
(runs of `report` with `UP_TO = 0.1`): the buckling of a stack that nothing holds sideways, of which
the FE reference is the symmetric branch. Before point
contacts held the rims of the points (`contact::rim_offset`), the stack slid apart from d/D ≈ 0.035
at λ = 100 MPa, D/10 (0.37 h by 0.054).

Measured (`pytest -s` prints the D/10 rows; the D/20 ones by `report(case, 1e-3, shapes, contact)`
of this module, 20–60 s each): F/F_FE of the stack at d/D = 0.02, 0.05, against the test's 8 × 8 FE,
with the single disk's in parentheses, and the centres' largest mirror asymmetry and lateral offset
up to d/D = 0.054, in h:

| λ | h | rule | shape functions | stack (single) | mirror, offset |
|---|---|---|---|---|---|
| 3 MPa | D/10 | gap | bilinear | 0.950, 0.868 (0.942, 0.860) | 1.0e-2, 7e-16 |
| 3 MPa | D/10 | gap | B-spline | 0.687, 0.844 (0.663, 0.827) | 1e-12, 1.2e-11 |
| 3 MPa | D/10 | point | bilinear | 1.076, 0.881 (1.061, 0.861) | 3.8e-3, 3.5e-4 |
| 3 MPa | D/10 | point | B-spline | 0.935, 0.982 (0.923, 0.979) | 6e-14, 6.9e-10 |
| 3 MPa | D/20 | gap | bilinear | 0.961, 0.829 (0.949, 0.820) | 3.8e-5, 1.1e-3 |
| 3 MPa | D/20 | gap | B-spline | 0.918, 0.885 (0.888, 0.868) | 6e-13, 6e-11 |
| 3 MPa | D/20 | point | bilinear | 0.982, 0.883 (0.976, 0.876) | 3.0e-3, 1.1e-4 |
| 3 MPa | D/20 | point | B-spline | 1.016, 1.001 (1.004, 0.997) | 2e-13, 6e-13 |
| 100 MPa | D/10 | gap | bilinear | 0.894, 0.923 (0.880, 0.911) | 2.6e-3, 3.5e-2 |
| 100 MPa | D/10 | gap | B-spline | 0.687, 0.804 (0.673, 0.797) | 8e-13, 1.6e-12 |
| 100 MPa | D/10 | point | bilinear | 1.039, 0.894 (1.035, 0.898) | 4.3e-3, 9.0e-3 |
| 100 MPa | D/10 | point | B-spline | 0.895, 0.930 (0.885, 0.927) | 1.3e-9, 7.5e-8 |
| 100 MPa | D/20 | gap | bilinear | 0.987, 0.903 (0.975, 0.885) | 5.3e-3, 4.4e-3 |
| 100 MPa | D/20 | gap | B-spline | 0.927, 0.910 (0.901, 0.901) | 5e-13, 1.6e-9 |
| 100 MPa | D/20 | point | bilinear | 1.002, 0.899 (0.996, 0.915) | 4.0e-3, 3.9e-3 |
| 100 MPa | D/20 | point | B-spline | 1.003, 0.982 (0.995, 0.980) | 2e-13, 1.9e-9 |

The table is of commit b491148, where each point held its ellipse's rim. At fb39c59, where the outer
points hold the disks' outlines, the D/10 `"point"` rows read (mirror and offset up to d/D = 0.05):
λ = 3 MPa bilinear 1.032, 0.912 (1.032, 0.888), 8.8e-7, 0.12; B-spline 0.972, 0.979 (0.959, 0.976),
6e-14, 3.8e-8; λ = 100 MPa B-spline 0.923, 0.940 (0.914, 0.937), 6e-14, 2.5e-12.

The pair contact bears as the wall contact does: with `"gap"` the stacked disk is 0.9–3.5 % stiffer
than the single one, with `"point"` 0.3–1.3 % stiffer (B-splines) and within 2.3 % either way
(bilinear, where the mirror asymmetry moves the interface). Against the FE the stack's errors are the
single disk's moved by that difference, so the rules and shape functions compare as they do for the
single disk (docs/method.md's table, which goes on to d/D = 0.1). With B-splines and `"point"` the
stack is within 2 % of the FE at D/20 (1.6 % at d/D = 0.02, λ = 3 MPa), where the gap rule is 7–12 %
low.

Cost: 15–25 s on one worker (the two stacks and singles of the assertions, and the three other
rules' at λ = 3 MPa, D/10); the D/20 rows are not run (20–60 s each)."""

import tomllib
from functools import lru_cache

import numpy as np
import pytest

from softgrain.config import load_scenario
from softgrain.simulation import run

from ..conftest import ROOT
from .test_single_grain_fe import AT, COARSE, D, TOLERANCE, fe_force, loading, window_means

UP_TO = 0.05
"""The largest d/D run (its window ends at 0.054)."""


def stack_scenario(case: str, cell: float, shapes: str, contact: str):
    """The example `case` with a second grain on the first and both plates moving."""
    raw = tomllib.loads((ROOT / "examples" / "single_grain" / f"{case}.toml").read_text())
    (grain,) = raw["grain"]
    assert grain["center"] == [0.0, D / 2] and grain["diameter"] == D
    raw["grain"].append({**grain, "center": [0.0, 1.5 * D]})
    walls = {w["name"]: w for w in raw["wall"]}
    assert walls["bottom"]["point"] == [0.0, 0.0] and walls["top"]["point"] == [0.0, D]
    walls["top"]["point"] = [0.0, 2 * D]
    return load_scenario(raw, [*loading(cell, UP_TO, shapes, contact), "wall.bottom.velocity=[0,0.04]"])


@lru_cache
def single(case: str, cell: float, shapes: str = "quadratic_bspline", contact: str = "point") -> np.ndarray:
    """F/F_FE of the single disk at `AT` (NaN beyond `UP_TO`)."""
    example = ROOT / "examples" / "single_grain" / f"{case}.toml"
    return window_means(run(load_scenario(example, loading(cell, UP_TO, shapes, contact))), UP_TO) / fe_force(case)


@lru_cache
def stack(case: str, cell: float, shapes: str = "quadratic_bspline", contact: str = "point"):
    """F/F_FE of the stack at `AT`, and over the rows up to each d/D of `AT` the largest
    mirror asymmetry |(y₁ + y₂)/2 − y_m| and lateral offset |x₂ − x₁| of the centres (m)."""
    centres = []
    record = lambda sim, _row: centres.append(sim.model.grain_centers())  # noqa: E731
    series = run(stack_scenario(case, cell, shapes, contact), [record])
    c = np.array(centres)
    plane = D + (series["bottom_wall_displacement"] - series["top_wall_displacement"]) / 2
    mirror = np.abs((c[:, 0, 1] + c[:, 1, 1]) / 2 - plane)
    offset = np.abs(c[:, 1, 0] - c[:, 0, 0])
    d = series["top_wall_displacement"] / 2
    upto = [d / D <= x for x in AT]

    def worst(a):
        return np.array([a[m].max() if x <= UP_TO else np.nan for x, m in zip(AT, upto)])

    ratios = window_means(series, UP_TO) / fe_force(case)
    return ratios, worst(mirror), worst(offset), series["retries"][-1]


def report(case: str, cell: float, shapes: str = "quadratic_bspline", contact: str = "point"):
    """Prints the stack's and the single disk's F/F_FE and the stack's symmetry; returns the stack's
    and the single's F/F_FE, and the mirror asymmetry and lateral offset (m)."""
    ratios, mirror, offset, retries = stack(case, cell, shapes, contact)
    alone = single(case, cell, shapes, contact)
    print(f"\n{case}, h = D/{D / cell:.0f}, {shapes}, {contact!r}: d/D = {AT}\n"
          f"  stack F/F_FE {np.round(ratios, 4)}, single {np.round(alone, 4)}, "
          f"stack/single {np.round(ratios / alone, 4)}\n"
          f"  mirror asymmetry/h {mirror / cell}, lateral offset/h {offset / cell}, "
          f"{retries} retried steps")  # fmt: skip
    return ratios, alone, mirror, offset


COMPARED = {"neo_hookean_lambda3": (0.02, 0.05), "neo_hookean_lambda100": (0.02, 0.05)}
"""The d/D compared for each case at h = D/10."""

PAIR_TOLERANCE = 0.03
"""|F_stack/F_single − 1| allowed: measured 1.013, 1.003 (λ = 3 MPa) and 1.010, 1.003 (λ = 100 MPa)
at h = D/10. The worst, 1.3 %, plus 1.7 points for the loading: a step retried at half Δt loads the
disk at half the travel per step, which at D/10 moves F by up to 1.2 points (test_single_grain_fe.py),
and the stack's and the single disk's retries need not fall in the same window."""

MIRROR_TOLERANCE = OFFSET_TOLERANCE = 1e-3
"""The largest mirror asymmetry |(y₁ + y₂)/2 − D| and lateral offset |x₂ − x₁| of the centres, in h,
up to each compared d/D. Measured at commit fb39c59, where the disks' outer points hold their outlines:
≤ 1e-12 h to d/D = 0.024 (round-off), and by 0.05 6e-14 h and 4e-8 h for λ = 3 MPa, 6e-14 h and
2.5e-12 h for λ = 100 MPa. Not to the end of the 0.05 window (0.054): there the λ = 3 MPa stack buckles,
its offset growing twenty-fold a step from 2e-7 h at d/D = 0.052 to 2e-3 h at 0.054 and 1.8e-2 h at
0.056; while the points' rims held the contacts, their polygon's vertices held it to 7e-10 h at
0.054 (commit b491148). The window's force does not feel it. A mirror error of 1e-3 h (2 µm at D/10) moves the
interface, and so each disk's compression, by about that much: 0.5 % of d at d/D = 0.02, below what
`PAIR_TOLERANCE` allows. An offset of 1e-3 h tilts the line of centres by 1e-4 rad."""


@pytest.mark.parametrize("case", COMPARED)
def test_the_stack_stays_symmetric(case):
    """The two centres stay mirror images about y = D and on one vertical line up to the last
    compared d/D."""
    _, mirror, offset, _ = stack(case, COARSE)
    upto = np.isin(AT, COMPARED[case])
    assert np.all(mirror[upto] < MIRROR_TOLERANCE * COARSE), f"{case}: mirror asymmetry/h {mirror / COARSE}"
    assert np.all(offset[upto] < OFFSET_TOLERANCE * COARSE), f"{case}: lateral offset/h {offset / COARSE}"


@pytest.mark.parametrize("case", COMPARED)
def test_the_pair_contact_bears_as_the_wall_contact(case):
    """Each stacked disk carries the single disk's force within `PAIR_TOLERANCE` (the pair contact
    at y = D in place of the plate at y = 0, the grid the same)."""
    ratios, alone, _, _ = report(case, COARSE)
    at = np.isin(AT, COMPARED[case])
    assert np.all(np.abs(ratios[at] / alone[at] - 1) < PAIR_TOLERANCE), (
        f"{case}: stack/single {np.round(ratios / alone, 4)} at d/D = {AT}")


@pytest.mark.parametrize("case", COMPARED)
def test_the_stack_is_within_the_single_grain_tolerance_of_the_fe(case):
    """The stack's F/F_FE is within test_single_grain_fe.py's `TOLERANCE` for h = D/10: that
    tolerance is the single disk's worst case (λ = 100 MPa) plus the loading's margin, and the stacked
    disk is within 1.3 % of the single one, above it, so towards the FE (both read below it)."""
    ratios, _, _, _ = stack(case, COARSE)
    at = np.isin(AT, COMPARED[case])
    allowed = np.where(AT[at] < 0.05, *TOLERANCE[COARSE])
    assert np.all(np.abs(ratios[at] - 1) < allowed), f"{case}: F/F_FE {np.round(ratios, 4)} at d/D = {AT}"


@pytest.mark.parametrize("shapes, contact", [("bilinear", "gap"), ("quadratic_bspline", "gap"), ("bilinear", "point")])
def test_the_other_rules_on_the_stack(shapes, contact):
    """Measured, not asserted (`pytest -s` prints them; the module docstring has the table): the stack
    and the single disk for λ = 3 MPa at h = D/10 with the other shape functions and contact rules."""
    report("neo_hookean_lambda3", COARSE, shapes, contact)
