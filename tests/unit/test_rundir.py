"""softgrain.rundir: the run-directory reader that `softgrain plot` and `softgrain analyse` share."""

from __future__ import annotations

import os
import socket
import subprocess
import sys

import pytest

from softgrain.cli import main
from softgrain.errors import OutputError
from softgrain.io import LOCK
from softgrain.rundir import RunDir, read_points_frame
from tests.unit.test_analysis import make_compaction_run, write_frame


def test_open_checks_the_files_before_reading(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(OutputError, match=r"has no series\.csv; is it a softgrain run\?"):
        RunDir.open(tmp_path / "empty")
    run = make_compaction_run(tmp_path / "run", 3e6, frames=False)
    (run / "scenario.toml").unlink()
    assert RunDir.open(run).path == run  # the scenario is needed only with scenario=True
    with pytest.raises(OutputError, match=r"has no scenario\.toml; is it a softgrain run\?"):
        RunDir.open(run, scenario=True)
    with pytest.raises(OutputError, match="cannot read"):
        RunDir.open(run).scenario_table()


def test_series_scenario_and_frames(tmp_path):
    path = make_compaction_run(tmp_path / "run", 3e6)
    run = RunDir.open(path, scenario=True)
    assert run.series is run.series and "phi" in run.series  # read once
    assert run.scenario_table()["material"][0]["lambda"] == run.scenario().materials[0].lam == 3e6
    frames = run.frames()
    assert list(frames) == sorted(frames) and len(frames) >= 2
    assert all(p.parent == path / "frames" and int(p.stem.removeprefix("points_")) == s for s, p in frames.items())
    (path / "frames" / "points_x.vtu").write_text("")  # not a frame's name: ignored
    assert run.frames() == frames
    assert RunDir(tmp_path / "nothing").frames() == {}


def test_bad_toml_and_frame(tmp_path):
    path = make_compaction_run(tmp_path / "run", 3e6, frames=False)
    (path / "scenario.toml").write_text("x = [")
    with pytest.raises(OutputError, match="cannot read .*scenario.toml: TOML syntax error: Invalid value"):
        RunDir.open(path).scenario_table()
    write_frame(tmp_path / "f.vtu", 0.1)
    x, data = read_points_frame(tmp_path / "f.vtu")
    assert x.shape == (len(data["J"]), 2)
    with pytest.raises(OutputError, match="cannot read ParaView frame"):
        read_points_frame(tmp_path / "missing.vtu")


@pytest.mark.parametrize("command", ["analyse", "plot"])
def test_a_series_cut_to_its_header_is_refused(tmp_path, capsys, command):
    """Issue 14: a series.csv with its header and no row was analysed as "not a compaction run in
    a box" (exit 0, analysis.json written), and plotted as a single grain (an empty Fig. 9). Both
    refuse it: exit code 2, one line naming the file, nothing written."""
    run = make_compaction_run(tmp_path / "run", 3e6, frames=False)
    series = run / "series.csv"
    series.write_text(series.read_text().partition("\n")[0] + "\n")
    before = sorted(p.name for p in run.iterdir())
    assert main([command, str(run)]) == 2
    err = capsys.readouterr().err
    assert err == (f"softgrain: time series {series} has a header but no row (a run writes one at step 0: was the "
                   "file cut?): nothing to read\n")
    assert sorted(p.name for p in run.iterdir()) == before


def _files(run) -> dict[str, bytes]:
    return {p.relative_to(run).as_posix(): p.read_bytes() for p in sorted(run.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("command", ["analyse", "plot"])
def test_a_run_directory_held_by_a_running_run_is_refused(tmp_path, capsys, command):
    """Issue 14: `analyse` on the directory of a run still running read its series as it was
    being written, said "the run ended early" and wrote analysis.json there. A directory whose
    lock names a live process (here this one) is refused, naming it, and nothing is written."""
    run = make_compaction_run(tmp_path / "run", 3e6, frames=False)
    lock = run / LOCK
    lock.write_text(f"{os.getpid()} {socket.gethostname()}\n")
    before = _files(run)
    assert main([command, str(run)]) == 2
    err = capsys.readouterr().err
    assert err == (f"softgrain: run directory {run} is in use by a softgrain run that has not ended (process "
                   f"{os.getpid()} on {socket.gethostname()}, {lock}): its outputs are still being written; read "
                   f"them once it ends; if no run is using it, remove {lock}\n")  # fmt: skip
    assert _files(run) == before


def test_a_stale_lock_does_not_stop_analyse_and_stays(tmp_path):
    """The lock of a run killed on this host (its pid gone) holds nothing: the run's outputs
    are analysed, and the lock is left for the restart, which takes it over."""
    run = make_compaction_run(tmp_path / "run", 3e6, frames=False)
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    (run / LOCK).write_text(f"{gone.pid} {socket.gethostname()}\n")
    assert main(["analyse", str(run)]) == 0
    assert (run / "analysis.json").is_file()
    assert (run / LOCK).read_text() == f"{gone.pid} {socket.gethostname()}\n"
