"""The small compaction (examples/compaction/small.toml: 30 grains from the
bundled DEM packing, top wall at 2 m/s) run past jamming, end to end through
the command line: run, analyse, plot. The runs take the adaptive step from
Δt = 10 µs (`LARGE_STEPS`) instead of the file's 1 µs, which `make demo` runs:
a tenth of the steps, so that the suite stays within its minutes, and the
stiffer test of the two for what is asserted below (a point moves ten times
as far in a step).

References and tolerances:
- eq. (20), ln(V_S/V_Si) = ln(Φ/Φ_i) + ε with the box width fixed, is an
  identity between the reported columns: round-off (1e-12);
- the top wall only moves in, so Φ grows at every row (V_S shrinks far less
  than V: strict monotonicity);
- σ > 0 from jamming on, and it grows with Φ after jamming (a positive
  least-squares slope; the dynamics make it wiggle, so not row by row);
- grains never interpenetrate beyond one cell: no material point lies deeper
  than h inside the convex hull of another grain's points (the grid contact
  may act up to a cell early or late, never more), at every ParaView frame;
- at λ = 100 MPa the grains barely change volume while at λ = 0 they shrink:
  the volumetric strain goes as the pressure over the 2D bulk modulus
  K_p = λ + μ, 68 times larger at λ = 100 MPa, so at the same Φ the grain
  volume change must be below a tenth of the λ = 0 one, which must exceed 1 %.
"""

import json
import struct

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from softgrain.cli import main
from softgrain.io import read_series

from ..conftest import ROOT

SMALL = ROOT / "examples" / "compaction" / "small.toml"
H = 4e-4  # the example's cell size
#: Δt from 10 µs, and rows and frames as often in time as the file's.
LARGE_STEPS = ["time.dt=1e-5", "output.every=2", "output.vtk_every=20"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("compaction")
    out = {}
    for name, sets in (("lambda3", []), ("lambda0", ["material.0.lambda=0", "stop.phi=0.84"]),
                       ("lambda100", ["material.0.lambda=1e8", "stop.phi=0.84"])):  # fmt: skip
        sets = LARGE_STEPS + sets
        args = ["run", str(SMALL), "-o", str(base / name), "-q"] + [a for s in sets for a in ("--set", s)]
        assert main(args) == 0, name
        out[name] = base / name
    return out


def test_compacts_past_jamming(runs):
    s = read_series(runs["lambda3"] / "series.csv")
    assert s["phi"][-1] >= 0.88 and np.all(np.diff(s["phi"]) > 0)
    lhs = s["log_volume_ratio"]
    rhs = np.log(s["phi"] / s["phi"][0]) + s["vertical_strain"]
    assert np.max(np.abs(lhs - rhs)) < 1e-12, "eq. (20)"
    assert main(["analyse", str(runs["lambda3"])]) == 0
    result = json.loads((runs["lambda3"] / "analysis.json").read_text())
    phi0 = result["phi0"]
    assert s["phi"][0] < phi0 < s["phi"][-1], "the packing jams during the run"
    jammed = s["phi"] >= phi0
    assert np.all(s["stress"][jammed] > 0)
    assert np.polyfit(s["phi"][jammed], s["stress"][jammed], 1)[0] > 0, "σ grows with Φ after jamming"
    assert np.isfinite(result["alpha"]) and np.isfinite(result["c1"]) and np.isfinite(result["c2"])


def test_grains_never_interpenetrate_beyond_one_cell(runs):
    import meshio

    frames = sorted((runs["lambda3"] / "frames").glob("points_*.vtu"))
    assert len(frames) >= 5
    worst = -np.inf
    for frame in frames:
        mesh = meshio.read(frame)
        x, grain = mesh.points[:, :2], np.asarray(mesh.point_data["grain_id"]).astype(int).ravel()
        for g in np.unique(grain):
            hull = ConvexHull(x[grain == g])
            others = x[grain != g]
            # Depth inside the hull: −max over facets of (n·x + b), > 0 inside.
            depth = -np.max(others @ hull.equations[:, :2].T + hull.equations[:, 2], axis=1)
            worst = max(worst, float(depth.max()))
    print(f"deepest point of one grain inside another's hull: {worst / H:.3f} h (negative: outside)")
    assert worst < H


def test_incompressible_grains_keep_their_volume(runs):
    v0 = read_series(runs["lambda0"] / "series.csv")["log_volume_ratio"][-1]
    v100 = read_series(runs["lambda100"] / "series.csv")["log_volume_ratio"][-1]
    print(f"ln(V_S/V_Si) at phi = 0.84: {v0:.4g} (λ = 0), {v100:.4g} (λ = 100 MPa)")
    assert v0 < -0.01
    assert abs(v100) < 0.1 * abs(v0)


def test_plots_overlay_the_runs(runs, tmp_path):
    assert main(["plot", *(str(p) for p in runs.values()), "-o", str(tmp_path)]) == 0
    for name in ("fig10_snapshots", "fig11_strain", "fig12_coordination", "fig13_stress", "fig14_gamma_eq",
                 "fig15_jacobian"):  # fmt: skip
        png = (tmp_path / f"{name}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and struct.unpack(">II", png[16:24])[0] > 100, name
