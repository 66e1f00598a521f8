"""Distributed runs (`mpiexec -n N softgrain run`) are the run on one process, bit for bit.

The scenario: examples/compaction/small.toml (30 grains) cut to 60 steps of 1 µs, in which
grains press on each other and on the top, left and right walls; one thread per rank.
On 2 and 3 ranks (3 oversubscribe a two-core machine: MPICH's hydra allows it) every
output file and the final state are those of the serial run, byte for byte; a run stopped
on 2 ranks continues, on 2, 3 or 1, to the same files and state; a signal seen by one rank
stops every rank after the same step; a bad scenario or checkpoint is reported once, with
exit code 2, without a hang; a failing step stops every rank with the serial run's message,
exit code 2 and a checkpoint of the last good state.

Reference: bitwise equality. Each grain is solved by one rank exactly as on one process,
and every global quantity (points, contacts, grain volume) is gathered in grain order and
reduced in the serial order (softgrain.parallel).
"""

import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from softgrain.checkpoint import CONTACT_FIELDS, read_checkpoint
from softgrain.io import read_series

from ..conftest import DEMO, ROOT
from .test_restart import assert_same_state, files, model_state

SMALL = ROOT / "examples" / "compaction" / "small.toml"
#: Each rank (each thread) wants a core: beside another test's work, a rank waiting at a
#: collective spins on the core the other rank needs (a 2-rank run took 51 s instead of 9 s).
pytestmark = pytest.mark.whole_machine
SHORT = ["time.end=6e-5", "output.every=10", "output.vtk_every=20", "output.checkpoint_every=25", "solver.threads=1"]
STEPS = 60
MPIEXEC = Path(sys.executable).parent / "mpiexec"
SOFTGRAIN = [sys.executable, "-m", "softgrain.cli"]
TIMEOUT = 120  # s: a hang fails the test instead of the CI job

try:
    import mpi4py  # noqa: F401
except ImportError:
    pytest.skip("mpi4py is not installed (requirements.txt pins it)", allow_module_level=True)
if not MPIEXEC.exists():
    MPIEXEC = Path(shutil.which("mpiexec") or MPIEXEC)
if not MPIEXEC.exists():
    pytest.skip("no mpiexec beside the Python interpreter nor on PATH (the mpich wheel provides it)",
                allow_module_level=True)  # fmt: skip


def sets(overrides):
    return sum((["--set", s] for s in overrides), [])


def launch(n: int, command: list[str], timeout: float = TIMEOUT) -> subprocess.CompletedProcess:
    """``command`` on n MPI processes (n = 1: plainly, no MPI), output captured; the whole
    process group is killed if it runs past ``timeout``."""
    cmd = [str(MPIEXEC), "-n", str(n), *command] if n > 1 else command
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)  # fmt: skip
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        pytest.fail(f"{' '.join(cmd)} did not finish within {timeout} s (a hang?)\n{err}")
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def run(n: int, out: Path, *args: str, overrides=SHORT) -> subprocess.CompletedProcess:
    return launch(n, [*SOFTGRAIN, "run", str(SMALL), "-o", str(out), "-q", *sets(overrides), *args])


def restart(n: int, checkpoint: Path, *args: str) -> subprocess.CompletedProcess:
    return launch(n, [*SOFTGRAIN, "run", "--restart", str(checkpoint), "-q", *args])


#: A run on the ranks of an mpiexec launch, through the Python API: stopped after a number of
#: steps (argv[3] > 0), or by SIGTERM sent to rank 1 alone after step 30 (argv[3] == "signal").
DRIVER = """
import os, signal, sys
from pathlib import Path
from mpi4py import MPI
from softgrain.cli import run_in_directory
from softgrain.config import load_scenario
from softgrain.io import atomic_write_text, prepare_output_dir
from softgrain.simulation import Simulation

scenario_path, out, how, *overrides = sys.argv[1:]
comm = MPI.COMM_WORLD
scenario = load_scenario(scenario_path, overrides)
if comm.rank == 0:
    atomic_write_text(prepare_output_dir(out, overwrite=False) / "scenario.toml", scenario.to_toml())
comm.Barrier()
sim = Simulation(scenario, comm=comm)
if how == "signal" and comm.rank == 1:
    native_step = sim.model.step

    def step():
        report = native_step()
        if sim.model.step_count == 30:
            os.kill(os.getpid(), signal.SIGTERM)
        return report

    sim.model.step = step
steps = None if how == "signal" else int(how)
sys.exit(run_in_directory(sim, Path(out), quiet=True, stop_after_steps=steps))
"""


def drive(tmp_path: Path, n: int, out: Path, how: str) -> subprocess.CompletedProcess:
    script = tmp_path / "driver.py"
    script.write_text(DRIVER)
    return launch(n, [sys.executable, str(script), str(SMALL), str(out), how, *SHORT])


def assert_same_run(out: Path, reference: Path, same_scenario: bool = True) -> None:
    """Every output file and the checkpoint's state the same, byte for byte (but the scenario,
    if ``same_scenario`` is False: the partition is a scenario key)."""
    assert (out / "series.csv").read_text() == (reference / "series.csv").read_text()
    ours, theirs = files(out), files(reference)
    ck, ck_ref = model_state(out / "checkpoint.h5"), model_state(reference / "checkpoint.h5")
    if not same_scenario:
        for tree in (ours, theirs, ck, ck_ref):
            tree.pop("scenario.toml", None)
            tree.pop("scenario", None)
    assert ours == theirs
    assert_same_state(ck, ck_ref)


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """The run on one process."""
    out = tmp_path_factory.mktemp("serial") / "out"
    done = run(1, out)
    assert done.returncode == 0, done.stderr
    assert read_series(out / "series.csv")["step"][-1] == STEPS
    s = read_series(out / "series.csv")
    assert s["active_contacts"][-1] > 0 and s["coordination_number"][-1] > 0  # grains touch each other ...
    assert s["top_wall_force_y"][-1] > 0 and s["left_wall_force_x"][-1] != 0  # ... and the walls
    return out


@pytest.fixture(scope="module")
def stopped(tmp_path_factory):
    """A run on 2 ranks stopped after step 37 (not an output step)."""
    tmp = tmp_path_factory.mktemp("stopped")
    out = tmp / "out"
    done = drive(tmp, 2, out, "37")
    assert done.returncode == 0, done.stderr
    assert read_checkpoint(out / "checkpoint.h5").step == 37
    assert read_series(out / "series.csv")["step"][-1] == 37
    return out


@pytest.mark.parametrize("ranks, partition", [(2, "greedy"), (3, "greedy"), (3, "bisection")])
def test_a_run_on_several_ranks_is_the_serial_run_bit_for_bit(serial, tmp_path, ranks, partition):
    out = tmp_path / "out"
    done = run(ranks, out, overrides=[*SHORT, f"solver.partition={partition}"])
    assert done.returncode == 0, done.stderr
    assert_same_run(out, serial, same_scenario=partition == "greedy")


def test_an_apic_run_on_two_ranks_is_the_serial_run_bit_for_bit(tmp_path):
    """The affine velocities travel with their grains: an APIC run, whose P2G reads them,
    is the same on 2 ranks as on one, outputs and checkpoint (B included)."""
    apic = [*SHORT, "discretisation.transfer=apic"]
    for n in (1, 2):
        done = run(n, tmp_path / f"n{n}", overrides=apic)
        assert done.returncode == 0, done.stderr
    assert np.any(read_checkpoint(tmp_path / "n1" / "checkpoint.h5").state["B"] != 0)
    assert_same_run(tmp_path / "n2", tmp_path / "n1")


def test_a_quadratic_b_spline_run_on_two_ranks_is_the_serial_run_bit_for_bit(tmp_path):
    """With 3 × 3 stencils the contact sides that cross ranks carry nine nodes per point:
    the run is the same on 2 ranks as on one, outputs and checkpoint."""
    spline = [*SHORT, "discretisation.shape_functions=quadratic_bspline"]
    for n in (1, 2):
        done = run(n, tmp_path / f"n{n}", overrides=spline)
        assert done.returncode == 0, done.stderr
    assert_same_run(tmp_path / "n2", tmp_path / "n1")


def test_a_run_with_point_contacts_on_two_and_three_ranks_is_the_serial_run_bit_for_bit(tmp_path):
    """Contacts held at material points, with quadratic B-splines (the defaults, which
    small.toml does not use): a wall's stay with their grain's owner; a pair's, at points of α
    or of β, carry both grains' weights (nine nodes a point) to β's owner. The run is the same
    on 2 and 3 ranks as on one, outputs and checkpoint, and its checkpoint holds pairs held at
    points of β."""
    point = [*SHORT, "solver.contact_detection=point", "discretisation.shape_functions=quadratic_bspline"]
    for n in (1, 2, 3):
        done = run(n, tmp_path / f"n{n}", overrides=point)
        assert done.returncode == 0, done.stderr
    contacts = read_checkpoint(tmp_path / "n1" / "checkpoint.h5").state["contacts"]
    column = {name: contacts[:, CONTACT_FIELDS.index(name)] for name in CONTACT_FIELDS}
    assert np.any((column["beta_kind"] == 0) & (column["point_grain"] == column["beta"])), "a point of β"
    for n in (2, 3):
        assert_same_run(tmp_path / f"n{n}", tmp_path / "n1")


@pytest.mark.parametrize("ranks", [2, 3, 1])
def test_a_run_stopped_on_two_ranks_continues_on_any_number_of_ranks(serial, stopped, tmp_path, ranks):
    """The checkpoint holds the global state: written by 2 ranks, it restarts on 2, 3 or 1, and
    the outputs and final state are those of the run done in one go."""
    out = tmp_path / "out"
    shutil.copytree(stopped, out)
    done = restart(ranks, out / "checkpoint.h5")
    assert done.returncode == 0, done.stderr
    assert_same_run(out, serial)


def test_a_signal_on_one_rank_stops_every_rank_after_the_same_step(serial, tmp_path):
    out = tmp_path / "out"
    done = drive(tmp_path, 2, out, "signal")
    assert done.returncode == 128 + signal.SIGTERM, done.stderr
    assert done.stderr.count("stopped by SIGTERM after step 30 (t = ") == 1, done.stderr
    assert "mpiexec -n 2 softgrain run --restart" in done.stderr
    assert read_checkpoint(out / "checkpoint.h5").step == 30
    assert read_series(out / "series.csv")["step"][-1] == 30
    again = restart(2, out / "checkpoint.h5")
    assert again.returncode == 0, again.stderr
    assert_same_run(out, serial)


def test_sigterm_to_mpiexec_stops_the_run_cleanly(tmp_path):
    """What a batch system does: mpiexec passes the signal on to every rank; the run stops
    after a step, writes its checkpoint, and every rank exits with 143."""
    out = tmp_path / "out"
    longer = [*SHORT[1:], "time.end=2e-4"]
    cmd = [str(MPIEXEC), "-n", "2", *SOFTGRAIN, "run", str(SMALL), "-o", str(out), "-q", *sets(longer)]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})  # fmt: skip
    try:
        frame = out / "frames" / "points_00000020.vtu"  # after step 20: every rank is in the loop
        deadline = TIMEOUT
        while not frame.exists() and proc.poll() is None and deadline > 0:
            try:
                proc.wait(timeout=0.005)
            except subprocess.TimeoutExpired:
                deadline -= 0.005
        assert proc.poll() is None, "the run ended before it could be signalled"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=TIMEOUT)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 128 + signal.SIGTERM, err
    m = re.findall(r"stopped by SIGTERM after step (\d+) \(t = ", err)
    assert len(m) == 1, err
    k = int(m[0])
    assert 20 <= k < 200
    assert read_checkpoint(out / "checkpoint.h5").step == k
    assert read_series(out / "series.csv")["step"][-1] == k


def test_a_bad_scenario_checkpoint_or_process_count_is_reported_once_without_a_hang(tmp_path):
    out = tmp_path / "out"
    done = run(2, out, overrides=[*SHORT, "time.dt=-1"])
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("invalid scenario") == 1, done.stderr
    assert "time.dt = -1" in done.stderr
    assert not out.exists()  # nothing written
    missing = restart(2, tmp_path / "nowhere" / "checkpoint.h5")
    assert missing.returncode == 2, missing.stderr
    assert missing.stderr.count("no such file") == 1, missing.stderr
    alone = launch(2, [*SOFTGRAIN, "run", str(DEMO), "-o", str(out), "-q"])  # one grain for two processes
    assert alone.returncode == 2, alone.stderr
    assert alone.stderr.count("2 processes for 1 grain") == 1, alone.stderr
    assert not out.exists()


def test_a_failing_step_stops_every_rank_with_the_serial_message(tmp_path):
    """A CFL limit of 0.006 cells is first broken at step 43, by a grain of one rank: every rank
    stops there with the message of the run on one process, exit code 2, the series and the
    checkpoint at the last good step. Retries are off (time.dt_min = time.dt)."""
    failing = [*SHORT, "time.max_cell_fraction=0.006", "output.checkpoint_every=1000", "time.dt_min=1e-6"]
    outs, messages = {}, {}
    for ranks in (1, 2):
        out = tmp_path / f"ranks{ranks}"
        done = run(ranks, out, overrides=failing)
        assert done.returncode == 2, done.stderr
        assert done.stderr.count("failed: ") == 1, done.stderr
        messages[ranks] = done.stderr.replace(str(out), "OUT")
        outs[ranks] = out
    assert messages[2] == messages[1]
    failed = int(re.search(r"step (\d+) \(t = [^)]*\) failed: a material point would move", messages[1]).group(1))
    assert failed > 1
    assert read_checkpoint(outs[2] / "checkpoint.h5").step == failed - 1
    assert read_series(outs[2] / "series.csv")["step"][-1] == failed - 1
    assert_same_run(outs[2], outs[1])
    assert np.all(np.diff(read_series(outs[2] / "series.csv")["step"]) > 0)


def two_ranks_are_one(tmp_path: Path, overrides: list[str]) -> dict:
    """Runs small.toml with ``overrides`` on 1 and on 2 ranks, asserts they wrote the same, byte
    for byte, and returns the serial run's series."""
    outs = {}
    for ranks in (1, 2):
        outs[ranks] = tmp_path / f"ranks{ranks}"
        done = run(ranks, outs[ranks], overrides=overrides)
        assert done.returncode == 0, done.stderr
    assert_same_run(outs[2], outs[1])
    return read_series(outs[1] / "series.csv")


def test_retried_steps_are_the_same_on_every_rank(tmp_path):
    """With retries on, the steps that move a point more than 0.004 cells at 1 µs (the CFL
    rule, an agreed maximum over the ranks) are retried at half, from the unchanged state, on
    every rank alike: the run gets to its end, and 2 ranks write what 1 does, byte for byte."""
    series = two_ranks_are_one(tmp_path, [*SHORT, "time.max_cell_fraction=0.004"])
    assert series["retries"][-1] > 0 and series["dt"].min() < 1e-6


def test_steps_held_below_the_rotation_limit_are_the_same_on_every_rank(tmp_path):
    """Quasi-static steps from 0.1 ms (the first is retried at 50 µs), longer than the
    compressed grains' rotation limit (docs/method.md) from the fifth on: the limit (an agreed
    maximum of its inverse over the ranks) shortens the steps alike on every rank, and 2 ranks
    write what 1 does, byte for byte."""
    held = [*SHORT, "time.end=4e-4", "time.dt=1e-4", "time.integrator=quasi_static", "output.every=1",
            "output.vtk_every=0", "output.checkpoint_every=0"]  # fmt: skip
    series = two_ranks_are_one(tmp_path, held)
    assert series["dt"].min() < 4.9e-5, "the case no longer reaches the rotation limit"
