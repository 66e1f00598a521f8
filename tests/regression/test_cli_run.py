"""`softgrain run` end to end on a test-sized §6.1 grain: the output contract
(series columns, ParaView files read back by VTK's own reader, the resolved
scenario), bad input stopping before anything is written, and a failing
step leaving valid outputs and a non-zero exit code. Several grains in
contact: tests/regression/test_grain_contacts.py."""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from softgrain.cli import main
from softgrain.config import load_scenario
from softgrain.io import read_series

from ..conftest import DEMO, ROOT, SMALL

CONTRACT = [
    "step", "time", "dt", "newton_iterations", "top_wall_displacement", "top_wall_force_y",
    "bottom_wall_force_y", "kinetic_energy", "strain_energy", "grain_volume",
]  # fmt: skip


def run(args):
    return main(["run", str(DEMO), "-q", *sum((["--set", s] for s in SMALL), []), *args])


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "out"
    assert run(["-o", str(out)]) == 0
    return out


def test_series_has_the_contract_columns_and_physical_values(out):
    s = read_series(out / "series.csv")
    for c in CONTRACT:
        assert c in s, c
    assert s["step"][0] == 0 and s["step"][-1] == 400
    # The stop condition: 0.2 mm of top-wall travel at 0.5 m/s.
    assert s["top_wall_displacement"][-1] == pytest.approx(2e-4, rel=1e-9)
    # Contact pushes, never pulls: the grain pushes the top wall up and the bottom one down.
    assert np.all(s["top_wall_force_y"] >= 0) and np.all(s["bottom_wall_force_y"] <= 0)
    assert s["top_wall_force_y"][-1] > 0
    assert np.all(s["grain_volume"] > 0) and np.all(s["strain_energy"] >= 0)


def test_paraview_series_reads_back_with_vtk(out):
    vtk = pytest.importorskip("vtk")
    from vtk.util.numpy_support import vtk_to_numpy

    frames = [d.get("file") for d in ET.parse(out / "points.pvd").getroot().iter("DataSet")]
    assert len(frames) >= 2
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(out / frames[-1]))
    reader.Update()
    grid = reader.GetOutput()
    n = grid.GetNumberOfPoints()
    assert n > 50
    data = grid.GetPointData()
    components = {
        "grain_id": 1, "displacement": 3, "velocity": 3, "cauchy_stress": 9, "J": 1, "gamma_eq": 1, "contact_force": 3,
    }  # fmt: skip
    for name, k in components.items():
        arr = data.GetArray(name)
        assert arr is not None, name
        assert arr.GetNumberOfComponents() == k and arr.GetNumberOfTuples() == n
    j = vtk_to_numpy(data.GetArray("J"))
    assert np.all(j > 0) and np.all(j < 1.01)
    # Displacements of the last frame are those of a compressed grain: downwards on top.
    disp = vtk_to_numpy(data.GetArray("displacement"))
    assert disp[:, 1].min() < 0
    # The contact force on the points sums to the grain's: minus the forces on the two walls.
    s = read_series(out / "series.csv")
    total = vtk_to_numpy(data.GetArray("contact_force")).sum(axis=0)
    walls = s["top_wall_force_y"][-1] + s["bottom_wall_force_y"][-1]
    assert total[1] == pytest.approx(-walls, rel=1e-9, abs=1e-9 * s["top_wall_force_y"][-1])
    assert total[2] == 0


def test_resolved_scenario_reloads_equal(out):
    assert load_scenario(out / "scenario.toml") == load_scenario(DEMO, SMALL)


def test_bad_input_writes_nothing(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["run", str(DEMO), "-o", str(out), "--set", "material.rubber.mu=-1"]) == 2
    err = capsys.readouterr().err
    assert "material[0].mu" in err and "-1" in err
    assert not out.exists()


def test_existing_output_is_not_overwritten(out, capsys):
    before = (out / "series.csv").read_bytes()
    assert run(["-o", str(out)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (out / "series.csv").read_bytes() == before


def test_failing_step_stops_cleanly(tmp_path, capsys):
    """One Newton iteration cannot meet eq. (16) (C1 = 1 at the first), so the
    first step that needs Newton at all (once the top plate pushes) fails: the
    run must stop naming that step, exit 2, and leave a readable series whose
    rows end before it. Retries are off (time.dt_min = time.dt): at a smaller Δt one
    iteration can be enough."""
    import re

    out = tmp_path / "fail"
    assert run(["-o", str(out), "--set", "solver.newton_max_iterations=1", "--set", "time.dt_min=1e-6"]) == 2
    err = capsys.readouterr().err
    assert "Newton did not converge" in err
    failed = int(re.search(r"step (\d+) \(t = ", err).group(1))
    s = read_series(out / "series.csv")
    assert s["step"][0] == 0 and s["step"][-1] < failed <= s["step"][-1] + 10  # output.every = 10


def test_overflowing_forces_fail_the_step_instead_of_passing_it(tmp_path, capsys):
    """Gravity of 1e160 m/s² keeps every residual entry finite but overflows its norm; the
    step must fail with the non-finite error, not exit Newton as if at round-off (it
    used to: every step did nothing, silently)."""
    out = tmp_path / "out"
    args = ["run", str(DEMO), "-o", str(out), "-q", "--set", "gravity=[0, -1e160]", "--set", "time.end=1e-5"]
    assert main(args) == 2
    assert "not finite" in capsys.readouterr().err


def test_box_walls_that_would_cross_fail_the_step(tmp_path, capsys):
    """A top wall that would pass the bottom one within a step (2000 m/s × 10 µs against a
    15.7 mm box) stops the run before that step, keeping the last good state (exit 2),
    instead of tunnelling through the grains and reporting a negative box height."""
    box = ROOT / "examples" / "compaction" / "small.toml"
    out = tmp_path / "out"
    args = ["run", str(box), "-o", str(out), "-q", "--set", "wall.3.velocity=[0, -2000]", "--set", "time.dt=1e-5",
            "--set", "discretisation.cell_size=5e-4", "--set", "time.end=1e-4"]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "walls would meet or cross" in err
    assert "step 1 (t = 0 to 1e-05 s) failed" in err and read_series(out / "series.csv")["step"][-1] == 0


def _files(directory):
    return {p.relative_to(directory): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}


def test_a_second_run_into_a_held_directory_is_refused_and_changes_nothing(tmp_path, capsys):
    """Issue 14: two runs into one directory at once both printed "wrote …" and left a mix of
    both. A run holds its directory (`io.hold_output_dir`) from before its first write to its
    end: a second run, with --overwrite or restarting it, is refused (exit 2, one line naming
    the holder) and every file stays as the first run has it."""
    import subprocess
    import sys
    import time

    from softgrain.io import LOCK

    out = tmp_path / "out"
    assert run(["-o", str(out)]) == 0
    assert not (out / LOCK).exists(), "released at the end of the run"
    before = _files(out)
    # A run in progress: softgrain itself, stopped only by the test (a long stop).
    first = subprocess.Popen(
        [sys.executable, "-m", "softgrain.cli", "run", str(DEMO), "-q", "-o", str(tmp_path / "first"),
         "--set", "discretisation.cell_size=2e-3", "--set", "stop.wall_displacement=1e-2",
         "--set", "output.checkpoint_every=10"],
        stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not (tmp_path / "first" / "checkpoint.h5").exists() and time.monotonic() < deadline:
            assert first.poll() is None, first.stderr.read().decode()
            time.sleep(0.1)
        held = _files(tmp_path / "first")
        capsys.readouterr()
        for args in (["-o", str(tmp_path / "first"), "--overwrite"], ["-o", str(tmp_path / "first") + "/"]):
            assert run(args) == 2
            err = capsys.readouterr().err
            assert f"in use by another softgrain run (process {first.pid} on " in err and len(err.splitlines()) == 1
        # Restarting the run while it runs: its own checkpoint, in place.
        assert main(["run", "--restart", str(tmp_path / "first" / "checkpoint.h5"), "-q"]) == 2
        assert "in use by another softgrain run" in capsys.readouterr().err
        assert (tmp_path / "first" / "scenario.toml").read_bytes() == held[Path("scenario.toml")]
        assert (tmp_path / "first" / "series.csv").exists() and first.poll() is None, "the first run goes on"
    finally:
        first.kill()
        first.wait()
    # Killed, its lock is stale: a new run takes the directory over, and releases it.
    assert run(["-o", str(tmp_path / "first"), "--overwrite"]) == 0
    assert not (tmp_path / "first" / LOCK).exists()
    assert _files(out) == before


def test_absurd_velocities_fail_the_step_without_a_numpy_warning(tmp_path, capsys):
    """Issue 14: a grain launched at 1e200 m/s printed numpy's overflow warning (of v² in the
    kinetic energy) before the failed step's clean message. The energy is recorded as inf,
    and the message is all the user sees."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert run(["-o", str(tmp_path / "out"), "--set", "grain.0.velocity=[1e200,0]"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("softgrain: step 1 ") and "Warning" not in err


def test_a_run_says_first_how_large_it_is(tmp_path, capsys):
    """Issue 14: the first line a run prints gives its grains, material points and the memory
    validation estimated for them (the same estimate that refuses what cannot fit)."""
    from softgrain.config import format_bytes, memory_estimate

    args = ["run", str(DEMO), "-o", str(tmp_path / "out"), *sum((["--set", s] for s in SMALL), [])]
    assert main(args + ["--set", "time.end=2e-6"]) == 0
    first = capsys.readouterr().err.splitlines()[0]
    points = int(first.split(", ")[1].split()[0].replace(",", ""))
    shapes = load_scenario(DEMO, SMALL).discretisation.shape_functions
    assert first == (f"softgrain: 1 grain, {points:,} material points, "
                     f"about {format_bytes(memory_estimate(points, shapes))} of memory")  # fmt: skip
    assert points == len(load_scenario(DEMO, SMALL).grains) * 316  # the D = 20 mm grain at h = 2 mm
