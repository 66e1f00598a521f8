"""Every example scenario runs, at a test size (coarse grid, 200 steps): the
examples in the repository cannot rot.

Compressions (stopped by a wall's displacement) run with the §6.1 test size
(Δt = 1 µs, 0.1 mm of wall travel) and must push the top wall; compactions
(stopped by the packing fraction) run 20 steps of 1 µs at h = 0.5 mm and must
move the top wall in against the grains and report a packing fraction in (0, 1)
(whether it grows over so few steps depends on the grains: compressible ones
lose more volume where the first contacts load them than the box loses area);
the others (stopped by time.end) run 200
of their own steps and must end with grains in contact."""

from pathlib import Path

import numpy as np
import pytest

from softgrain.cli import main
from softgrain.config import load_scenario
from softgrain.io import read_series

from ..conftest import ROOT, SMALL

EXAMPLES = sorted((ROOT / "examples").glob("*/*.toml"))


@pytest.mark.parametrize("scenario", EXAMPLES, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_example_runs_small(scenario: Path, tmp_path):
    out = tmp_path / "out"
    stop = load_scenario(scenario).stop
    compression = stop.wall_displacement is not None
    compaction = stop.phi is not None
    steps = 20 if compaction else 200
    if compression:
        overrides = [*SMALL, "stop.wall_displacement=1e-4"]
    elif compaction:
        overrides = ["discretisation.cell_size=5e-4", "time.dt=1e-6", f"time.end={steps * 1e-6!r}", "output.every=5"]
    else:
        dt = load_scenario(scenario).time.dt
        overrides = [o for o in SMALL if o.startswith(("discretisation.", "output."))] + [f"time.end={200 * dt!r}"]
    assert main(["run", str(scenario), "-o", str(out), "-q", *sum((["--set", s] for s in overrides), [])]) == 0
    s = read_series(out / "series.csv")
    assert s["step"][-1] == steps
    if compression:
        assert s["top_wall_force_y"][-1] > 0
    elif compaction:
        assert s["top_wall_force_y"][-1] > 0 and s["top_wall_displacement"][-1] > 0
        assert np.all((0 < s["phi"]) & (s["phi"] < 1))
    else:
        assert s["active_contacts"][-1] > 0 and s["coordination_number"].max() > 0
        assert len(list((out / "contacts").glob("contacts_*.csv"))) == len(list((out / "frames").glob("*.vtu")))
        assert np.isfinite(s["kinetic_energy"]).all()
