"""Runs that lose nothing: a run stopped (by the test hook, SIGINT or SIGTERM) and
continued with `softgrain run --restart` writes the same files, byte for byte, and ends
in the same state, bit for bit, as the run done in one go; a restart from an older
checkpoint first drops what was written after it; a failed step leaves valid outputs
and a checkpoint of the last good state.

The scenario: the five grains of examples/grain_box at h = 2 mm, 200 steps, settling in
contact (grain-grain and wall contacts, friction, warm-started contact forces)."""

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from softgrain.checkpoint import CONTACT_FIELDS, read_checkpoint, read_tree
from softgrain.cli import main, run_in_directory
from softgrain.config import load_scenario
from softgrain.io import LOCK, TMP_MARKER, atomic_write_text, prepare_output_dir, read_series
from softgrain.simulation import Simulation

from ..conftest import DEMO, ROOT, SMALL

BOX = ROOT / "examples" / "grain_box" / "settle.toml"
BOX_SMALL = [
    "discretisation.cell_size=2e-3", "time.end=0.02", "output.every=10", "output.vtk_every=50",
    "output.checkpoint_every=30",
]  # fmt: skip
STEPS = 200


def sets(overrides):
    return sum((["--set", s] for s in overrides), [])


def start(out: Path, extra: tuple[str, ...] = ()) -> tuple[Simulation, Path]:
    """A run of BOX_SMALL (and ``extra`` overrides) set up as `softgrain run` does it."""
    scenario = load_scenario(BOX, [*BOX_SMALL, *extra])
    out = prepare_output_dir(out, overwrite=False)
    atomic_write_text(out / "scenario.toml", scenario.to_toml())
    return Simulation(scenario), out


def files(out: Path) -> dict[str, bytes]:
    """Every output file but the checkpoint, by relative path."""
    return {
        p.relative_to(out).as_posix(): p.read_bytes()
        for p in sorted(out.rglob("*"))
        if p.is_file() and p.name != "checkpoint.h5"
    }


def model_state(checkpoint: Path) -> dict:
    """The checkpoint's entries but the wall-clock time and the checksum."""
    tree = read_tree(checkpoint)
    return {k: v for k, v in tree.items() if k not in ("loop@wall_seconds", "@sha256")}


def assert_same_state(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]) if not isinstance(a[k], str) else a[k] == b[k], k


@pytest.fixture(scope="module")
def one_go(tmp_path_factory):
    """The run done in one go, in process (its simulation kept for the final points)."""
    sim, out = start(tmp_path_factory.mktemp("one_go") / "out")
    assert run_in_directory(sim, out, quiet=True) == 0
    return sim, out


@pytest.mark.parametrize("k", [0, 50, 87])
def test_stopped_and_restarted_run_is_the_run_done_in_one_go(one_go, tmp_path, k):
    """k = 87: not an output step (its stop row goes on restart); k = 50: a series row and a
    frame; k = 0: before the first step."""
    reference, ref_out = one_go
    sim, out = start(tmp_path / "out")
    assert run_in_directory(sim, out, quiet=True, stop_after_steps=k) == 0
    assert read_series(out / "series.csv")["step"][-1] == k  # the row of the last step done
    assert read_checkpoint(out / "checkpoint.h5").step == k
    again = Simulation.from_checkpoint(out / "checkpoint.h5")
    assert again.model.step_count == k
    assert run_in_directory(again, out, quiet=True, resume=True) == 0
    assert again.model.step_count == STEPS
    assert files(out) == files(ref_out)
    ours, theirs = again.model.points(), reference.model.points()
    for name in theirs:
        assert np.array_equal(ours[name], theirs[name]), name
    assert_same_state(model_state(out / "checkpoint.h5"), model_state(ref_out / "checkpoint.h5"))


def test_an_apic_run_restarts_bit_for_bit(tmp_path):
    """Under APIC the next P2G reads each point's affine velocity B: the checkpoint holds it,
    and a run stopped at step 50 continues to the files and state of the run in one go."""
    apic = ("discretisation.transfer=apic", "time.end=0.01")
    reference, ref_out = start(tmp_path / "one_go", apic)
    assert run_in_directory(reference, ref_out, quiet=True) == 0
    sim, out = start(tmp_path / "out", apic)
    assert run_in_directory(sim, out, quiet=True, stop_after_steps=50) == 0
    assert np.any(read_checkpoint(out / "checkpoint.h5").state["B"] != 0)
    again = Simulation.from_checkpoint(out / "checkpoint.h5")
    assert run_in_directory(again, out, quiet=True, resume=True) == 0
    assert files(out) == files(ref_out)
    assert_same_state(model_state(out / "checkpoint.h5"), model_state(ref_out / "checkpoint.h5"))


def test_a_run_with_point_contacts_restarts_bit_for_bit(tmp_path):
    """A contact held at a material point is warm-started under its point's key (grain and
    point): the checkpoint holds both, for the walls' contacts and for the pairs', whose
    points are α's or β's (both carry forces at step 60), and a run stopped there continues
    to the files and state of the run in one go."""
    point = ("solver.contact_detection=point", "time.end=0.01")
    reference, ref_out = start(tmp_path / "one_go", point)
    assert run_in_directory(reference, ref_out, quiet=True) == 0
    sim, out = start(tmp_path / "out", point)
    assert run_in_directory(sim, out, quiet=True, stop_after_steps=60) == 0
    contacts = read_checkpoint(out / "checkpoint.h5").state["contacts"]
    column = {name: contacts[:, CONTACT_FIELDS.index(name)] for name in CONTACT_FIELDS}
    at_point, of_pair = column["point"] >= 0, column["beta_kind"] == 0
    assert np.any(at_point & ~of_pair), "a wall holds a point"
    for grain in ("alpha", "beta"):
        assert np.any(at_point & of_pair & (column["point_grain"] == column[grain])), f"a pair holds {grain}'s point"
    again = Simulation.from_checkpoint(out / "checkpoint.h5")
    assert run_in_directory(again, out, quiet=True, resume=True) == 0
    assert files(out) == files(ref_out)
    assert_same_state(model_state(out / "checkpoint.h5"), model_state(ref_out / "checkpoint.h5"))


def test_a_series_of_an_earlier_softgrain_is_named_as_such_on_restart(tmp_path, capsys):
    """A run begun by a softgrain whose series.csv lacked a column this one writes
    (angular_momentum came later) cannot be continued by this one: the error says which
    column and why, instead of calling the file another run's, and leaves the file as it was."""
    sim, out = start(tmp_path / "out")
    assert run_in_directory(sim, out, quiet=True, stop_after_steps=20) == 0
    series = out / "series.csv"
    rows = [line.split(",") for line in series.read_text().splitlines()]
    k = rows[0].index("angular_momentum")
    series.write_text("".join(",".join(r[:k] + r[k + 1 :]) + "\n" for r in rows))
    before = series.read_bytes()
    assert main(["run", "--restart", str(out / "checkpoint.h5"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "lacks the column(s) angular_momentum" in err and "earlier softgrain" in err, err
    assert series.read_bytes() == before


def test_a_restart_removes_the_temporary_files_a_killed_run_left(one_go, tmp_path):
    """Issue 14: a run killed while writing its checkpoint or a frame leaves the temporary
    file of that write (`.checkpoint.h5.sgtmp-…`), which no restart removed. The restart
    removes softgrain's temporaries in the run directory and in frames/ and contacts/,
    leaves a user's files there alone, and still ends with the files of the run in one go."""
    _, ref_out = one_go
    sim, out = start(tmp_path / "out")
    assert run_in_directory(sim, out, quiet=True, stop_after_steps=50) == 0
    left = [out / ".checkpoint.h5.sgtmp-k1ll3d.h5", out / "frames" / ".points_00000100.vtu.sgtmp-x.vtu"]
    for tmp in left:
        tmp.write_bytes(b"half a file")
    notes = out / "frames" / "notes.txt"
    notes.write_text("mine")
    assert main(["run", "--restart", str(out / "checkpoint.h5"), "-q"]) == 0
    assert not any(tmp.exists() for tmp in left)
    assert notes.read_text() == "mine"
    notes.unlink()
    assert files(out) == files(ref_out)


def test_a_restart_takes_the_scenario_toml_the_run_wrote_without_reading_it_again(one_go, tmp_path, monkeypatch):
    """Issue 14: a restart parsed and validated the run directory's scenario.toml again to compare
    it with the checkpoint's: 54 s for 10^6 grains, whose 172 MiB load_scenario refuses to read
    from a file (MAX_SCENARIO_BYTES, 64 MiB), so such a run could not be continued in its own
    directory. A scenario.toml that is the checkpoint's text, byte for byte, is taken as the
    run's unread: here with the limit below this run's file, the restart completes the run."""
    from softgrain.config import load

    _, ref_out = one_go
    sim, out = start(tmp_path / "out")
    assert run_in_directory(sim, out, quiet=True, stop_after_steps=50) == 0
    monkeypatch.setattr(load, "MAX_SCENARIO_BYTES", (out / "scenario.toml").stat().st_size - 1)
    assert main(["run", "--restart", str(out / "checkpoint.h5"), "-q"]) == 0
    assert files(out) == files(ref_out)


def test_a_torn_series_is_refused_on_restart(tmp_path, capsys):
    """Issue 14: a series.csv whose last row was cut in the middle of a number (no line break
    at the end) was continued, keeping the wrong value. The restart refuses it, naming the
    line, and leaves the file as it was."""
    sim, out = start(tmp_path / "out")
    assert run_in_directory(sim, out, quiet=True, stop_after_steps=20) == 0
    series = out / "series.csv"
    series.write_bytes(series.read_bytes()[:-3])
    before = series.read_bytes()
    torn = before.count(b"\n") + 1
    assert main(["run", "--restart", str(out / "checkpoint.h5"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "cut short" in err and f"line {torn}:" in err, err
    assert series.read_bytes() == before


@pytest.mark.parametrize("edit", ["a row removed", "a row repeated"])
def test_a_series_whose_rows_were_removed_or_added_is_refused_on_restart(tmp_path, capsys, edit):
    """Issue 14 (the hostile reading): a series.csv with a row removed from its middle (or one
    repeated) was continued with exit 0, the gap kept. The restart refuses it, naming the first row
    off the schedule and the way out, and leaves the file as it was."""
    sim, out = start(tmp_path / "out")
    assert run_in_directory(sim, out, quiet=True, stop_after_steps=20) == 0
    capsys.readouterr()
    series = out / "series.csv"
    lines = series.read_text().splitlines(keepends=True)
    assert len(lines) == 4  # the header and the rows at steps 0, 10, 20
    lines[2:3] = [] if edit == "a row removed" else [lines[2], lines[2]]
    series.write_text("".join(lines))
    before = files(out)
    assert main(["run", "--restart", str(out / "checkpoint.h5"), "-q"]) == 2
    err = capsys.readouterr().err
    rows = 2 if edit == "a row removed" else 4
    wrong = "row 2 is not at step 10" if edit == "a row removed" else "row 3 is not at step 20"
    assert err == (f"softgrain: {series} holds {rows} rows up to step 20, where the run wrote 3 (one every 10 steps "
                   f"from 0): rows were removed or added ({wrong}); put back the series the run wrote, or continue "
                   f"in an empty directory (-o), where every output starts afresh at step 20\n"), err
    assert files(out) == before


def test_a_garbled_collection_is_refused_on_restart_before_anything_is_written(tmp_path, capsys):
    """Issue 14 (the hostile reading): a restart whose points.pvd was not XML any more was refused,
    but only after it had rewritten series.csv without the rows it replays. The collection is read
    with the other checks, before anything is written."""
    sim, out = start(tmp_path / "out")
    assert run_in_directory(sim, out, quiet=True, stop_after_steps=25) == 0
    capsys.readouterr()
    (out / "points.pvd").write_text("<VTKFile><Collection><DataSet")
    before = files(out)
    assert main(["run", "--restart", str(out / "checkpoint.h5"), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"softgrain: cannot read ParaView collection {out / 'points.pvd'}: unclosed token"), err
    assert files(out) == before


@pytest.mark.parametrize("deleted, count", [("series.csv", "3 rows"), ("points.pvd", "1 frame")])
def test_a_restart_whose_series_or_collection_was_deleted_is_refused(tmp_path, capsys, deleted, count):
    """Issue 14: after series.csv or points.pvd was deleted, a restart continued with exit 0 and
    a file that starts in the middle of the run. It is refused, naming the file, what the run
    had written of it and the way out, and nothing in the directory changes."""
    sim, out = start(tmp_path / "out")
    assert run_in_directory(sim, out, quiet=True, stop_after_steps=20) == 0
    (out / deleted).unlink()
    before = files(out)
    assert main(["run", "--restart", str(out / "checkpoint.h5"), "-q"]) == 2
    err = capsys.readouterr().err
    assert f"{out / deleted} is missing, though the run wrote {count} of it before its checkpoint at step 20" in err
    assert "continue in an empty directory (-o)" in err, err
    assert files(out) == before


def test_a_restart_after_frames_were_deleted_drops_them_from_the_collection(one_go, tmp_path, capsys):
    """Issue 14: after frames/ was deleted, a restart continued with a points.pvd naming frames
    that are not there (ParaView fails on the first). The collection now drops them, the restart
    says so, and every other output is the run's in one go."""
    _, ref_out = one_go
    sim, out = start(tmp_path / "out")
    assert run_in_directory(sim, out, quiet=True, stop_after_steps=120) == 0
    shutil.rmtree(out / "frames")
    assert main(["run", "--restart", str(out / "checkpoint.h5"), "-q"]) == 0
    err = capsys.readouterr().err
    assert "3 frame(s) that" in err and "are missing (first frames/points_00000000.vtu)" in err, err
    named = re.findall(r'file="([^"]+)"', (out / "points.pvd").read_text())
    assert named == ["frames/points_00000150.vtu", "frames/points_00000200.vtu"]
    assert all((out / f).is_file() for f in named)
    ours, theirs = files(out), files(ref_out)
    assert {k for k in theirs if k not in ours} == {f"frames/points_{s:08d}.vtu" for s in (0, 50, 100)}
    assert all(ours[k] == theirs[k] for k in ours if k != "points.pvd")


def test_a_restart_after_contacts_were_deleted_says_so_and_continues_without_them(one_go, tmp_path, capsys):
    """Issue 14: after contacts/ was deleted, a restart continued silently, the contact network
    then starting in the middle of the run. Like deleted frames, the missing files are told in
    one line; the network continues without them, every other output is the run's in one go,
    and the checkpoint counts only the files there, so a later restart tells nothing again."""
    _, ref_out = one_go
    sim, out = start(tmp_path / "out")
    assert run_in_directory(sim, out, quiet=True, stop_after_steps=120) == 0
    shutil.rmtree(out / "contacts")
    capsys.readouterr()
    assert main(["run", "--restart", str(out / "checkpoint.h5"), "-q"]) == 0
    told = [line for line in capsys.readouterr().err.splitlines() if line.startswith("softgrain:")]
    assert told == [f"softgrain: 3 of the 3 contact file(s) that the run wrote to {out / 'contacts'} before its "
                    "checkpoint at step 120 are missing: the contact network continues without them"]  # fmt: skip
    ours, theirs = files(out), files(ref_out)
    assert {k for k in theirs if k not in ours} == {f"contacts/contacts_{s:08d}.csv" for s in (0, 50, 100)}
    assert all(ours[k] == theirs[k] for k in ours)
    assert read_checkpoint(out / "checkpoint.h5").observers["contact_network"]["files"] == 2


def test_restart_from_an_older_checkpoint_drops_what_came_after(one_go, tmp_path, capsys):
    """As after a crash (kill -9) that leaves outputs beyond the last checkpoint: the
    series rows, frames and contact files after the checkpoint's step go, the rest is
    computed again, through the command line."""
    _, ref_out = one_go
    sim, out = start(tmp_path / "out")
    assert run_in_directory(sim, out, quiet=True, stop_after_steps=120) == 0
    old = tmp_path / "at120" / "checkpoint.h5"
    old.parent.mkdir()
    shutil.copy(out / "checkpoint.h5", old)
    assert main(["run", "--restart", str(out / "checkpoint.h5"), "-q"]) == 0  # to the end
    assert files(out) == files(ref_out)
    assert main(["run", "--restart", str(old), "-o", str(out), "-q"]) == 0
    assert files(out) == files(ref_out)
    assert_same_state(model_state(out / "checkpoint.h5"), model_state(ref_out / "checkpoint.h5"))
    # A finished run has nothing left to do, and leaves its outputs alone.
    capsys.readouterr()
    assert main(["run", "--restart", str(out / "checkpoint.h5")]) == 0
    assert "nothing to continue" in capsys.readouterr().err
    assert files(out) == files(ref_out)


def test_restart_into_an_empty_directory_starts_the_outputs_there(one_go, tmp_path):
    ref_sim, ref_out = one_go
    sim, out = start(tmp_path / "first")
    assert run_in_directory(sim, out, quiet=True, stop_after_steps=95) == 0
    other = tmp_path / "other"
    assert main(["run", "--restart", str(out / "checkpoint.h5"), "-o", str(other), "-q"]) == 0
    s, ref = read_series(other / "series.csv"), read_series(ref_out / "series.csv")
    assert s["step"][0] == 100 and s["step"][-1] == STEPS
    for c in ref:
        assert np.array_equal(s[c], ref[c][-len(s[c]) :], equal_nan=True), c
    assert (other / "scenario.toml").read_text() == (ref_out / "scenario.toml").read_text()
    # The same state; only the writers' counts (rows, frames) differ.
    ours, theirs = (
        {k: v for k, v in model_state(d / "checkpoint.h5").items() if not k.startswith("observers/")}
        for d in (other, ref_out)
    )
    assert_same_state(ours, theirs)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_cleanly_and_the_restart_completes_the_run(one_go, tmp_path, signum):
    """`softgrain run` in a subprocess, sent the signal once the first series rows are on
    disk: it finishes its step, writes the row and the checkpoint, exits 128 + signal; the
    restart completes the run, identical to the run done in one go."""
    _, ref_out = one_go
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "softgrain.cli", "run"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [*cmd, str(BOX), "-o", str(out), "-q", *sets(BOX_SMALL)], stderr=subprocess.PIPE, text=True, env=env
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        series = out / "series.csv"
        if series.exists() and len(series.read_text().splitlines()) >= 3:
            break
        time.sleep(0.005)
    assert proc.poll() is None, "the run ended before it could be signalled"
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum, err
    name = signal.Signals(signum).name
    m = re.search(rf"stopped by {name} after step (\d+) \(t = ", err)
    assert m, err
    k = int(m.group(1))
    assert 0 < k < STEPS
    assert "--restart" in err and str(out / "checkpoint.h5") in err
    assert read_checkpoint(out / "checkpoint.h5").step == k
    assert read_series(out / "series.csv")["step"][-1] == k
    restart = [*cmd, "--restart", str(out / "checkpoint.h5"), "-q"]
    done = subprocess.run(restart, capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    assert files(out) == files(ref_out)
    assert_same_state(model_state(out / "checkpoint.h5"), model_state(ref_out / "checkpoint.h5"))


def test_a_second_signal_stops_the_run_inside_its_step(tmp_path):
    """Issue 14: a second SIGINT during a long step waited for the step's end. Now the step
    stops at its grains' next Newton iteration, with the model as it was. A grain of 255 000
    points (h = 0.07 mm) takes about 2 s per step on the project's 2-core machine. The signals
    go 0.1 s and 0.2 s after step 1's checkpoint is on disk, so into step 2 (the loop gets from
    the checkpoint to the step in well under a millisecond) and long before its end on a
    machine ten times faster: the message names step 2 (had step 2 run to its end it would
    name step 3), and the series and the checkpoint end at step 1. (With h = 0.1 mm, 0.7 s a
    step, and the signals 0.5 s and 0.7 s after, on a quiet day the second came after step 2
    had ended.)"""
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    big = ["discretisation.cell_size=7e-5", "output.every=1", "output.checkpoint_every=1", "time.end=1e-5"]
    proc = subprocess.Popen([sys.executable, "-m", "softgrain.cli", "run", str(DEMO), "-o", str(out), "-q",
                             *sets(big)], stderr=subprocess.PIPE, text=True, env=env)  # fmt: skip
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None and not (out / "checkpoint.h5").exists():
        time.sleep(0.005)
    time.sleep(0.1)
    assert proc.poll() is None, "the run ended before it could be signalled"
    proc.send_signal(signal.SIGINT)
    time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "SIGINT again: stopped at once, in step 2;" in err, err
    assert read_series(out / "series.csv")["step"].tolist() == [0, 1]
    assert read_checkpoint(out / "checkpoint.h5").step == 1
    assert not list(out.rglob(f"*{TMP_MARKER}*")) and not (out / LOCK).exists()


def test_a_failed_step_keeps_valid_outputs_and_a_checkpoint_of_the_last_good_state(tmp_path, capsys):
    """One Newton iteration cannot meet eq. (16): the first step that needs Newton fails.
    The series ends with the last good step, the checkpoint holds that state and restores;
    continuing it fails again at the same step (the run is deterministic). Retries are off
    (time.dt_min = time.dt)."""
    out = tmp_path / "fail"
    args = ["run", str(DEMO), "-o", str(out), "-q", *sets([*SMALL, "solver.newton_max_iterations=1", "time.dt_min=1e-6"])]
    assert main(args) == 2
    err = capsys.readouterr().err
    failed = int(re.search(r"step (\d+) \(t = ", err).group(1))
    assert "Newton did not converge" in err
    assert f"the last good state (step {failed - 1}," in err and str(out / "checkpoint.h5") in err
    s = read_series(out / "series.csv")
    assert s["step"][0] == 0 and s["step"][-1] == failed - 1
    assert np.all(np.diff(s["step"]) > 0)
    ck = read_checkpoint(out / "checkpoint.h5")
    assert ck.step == failed - 1 and ck.last_row_step == failed - 1
    sim = Simulation.from_checkpoint(out / "checkpoint.h5")
    assert sim.model.step_count == failed - 1
    row = sim.row()
    assert all(np.array_equal(row[c], s[c][-1], equal_nan=True) for c in s), "the restored row is the last one"
    assert main(["run", "--restart", str(out / "checkpoint.h5"), "-q"]) == 2
    assert f"step {failed} (t = " in capsys.readouterr().err
    assert read_series(out / "series.csv")["step"][-1] == failed - 1
