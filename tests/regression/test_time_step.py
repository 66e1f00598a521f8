"""Adaptive Δt on the §6.1 grain at h = D/10 (the [time] section of docs/scenario.md).

References: a retried step leaves no trace, so a run that retries must equal, bit for bit,
a run that is handed the same sequence of Δt and never fails; the walls' motion is
prescribed, so the stop conditions that follow from it (time.end, stop.wall_displacement)
are landed on to round-off of t (a few ulps); the CFL rule bounds every step's largest point
move; a run stopped and restarted takes the uninterrupted run's steps."""

import io
import math

import numpy as np
import pytest

from softgrain.config import load_scenario
from softgrain.errors import SolverError, StepTooLarge
from softgrain.observers import Progress
from softgrain.simulation import Simulation

from ..conftest import DEMO, ROOT

# 1 mm of top-wall travel at 0.5 m/s: 2 ms; Δt = 1 ms moves the top wall 0.25 cells a step.
COARSE = ["discretisation.cell_size=2e-3", "stop.wall_displacement=1e-3", "output.every=1", "output.vtk_every=0"]


def rows_of(overrides):
    sim = Simulation(load_scenario(DEMO, [*COARSE, *overrides]))
    rows = []
    sim.run([lambda _s, row: rows.append(row)])
    return sim, {c: np.array([r[c] for r in rows]) for c in sim.columns}


def test_a_failed_step_is_retried_from_the_unchanged_state():
    failing = ["time.dt=1e-3", "time.max_cell_fraction=0.2"]  # the CFL rule fails the first step
    sim, s = rows_of(failing)
    assert s["retries"][-1] >= 1, "the case no longer makes a step fail"
    dts = s["dt"][1:]
    # Each row's time is the last plus its Δt (t accumulates in the core: a relative 1e-12).
    np.testing.assert_allclose(np.diff(s["time"]), dts, rtol=1e-12)
    # Replay: the same Δt sequence, stepped by hand, never fails and ends in the same state.
    replay = Simulation(load_scenario(DEMO, [*COARSE, *failing]))
    for dt in dts:
        replay.model.set_dt(float(dt))
        replay.model.step()
    for key in ("x", "v", "F"):
        assert np.array_equal(replay.model.points()[key], sim.model.points()[key]), key


def test_the_progress_says_which_steps_were_retried_and_why():
    # At 0.1 ms the points under the top wall move about 0.021 cells, beyond the rule's 0.015.
    sim = Simulation(load_scenario(DEMO, [*COARSE, "time.dt=1e-4", "time.max_cell_fraction=0.015"]))
    stream = io.StringIO()
    sim.run([Progress(0.0, stream)])
    lines = stream.getvalue().splitlines()
    retried = [line for line in lines if line.startswith("retried")]
    assert len(retried) == sim.time_step.retries >= 1
    assert retried[0].startswith("retried step 1 at dt=1.0e-04: a material point would move 2.")
    assert "more than time.max_cell_fraction = 0.015" in retried[0]
    told = lines.index(retried[0])  # after the row of step 0, before that of the retried step
    assert lines[told - 1].split()[:2] == ["step", "0"] and lines[told + 1].split()[:2] == ["step", "1"]


def test_the_last_step_lands_on_the_wall_displacement_and_on_time_end():
    _, s = rows_of(["time.dt=3e-4"])  # 2 ms is 6 steps of 0.3 ms and one of 0.2 ms
    assert s["top_wall_displacement"][-1] == pytest.approx(1e-3, rel=1e-14, abs=0)
    assert s["dt"][-1] == pytest.approx(2e-4, rel=1e-9) and list(s["step"]) == list(range(8))
    _, s = rows_of(["time.dt=3e-4", "time.end=7e-4"])  # 0.3 + 0.3 + 0.1 ms
    assert s["time"][-1] == pytest.approx(7e-4, rel=1e-14, abs=0)
    assert list(s["step"]) == [0, 1, 2, 3]


def test_dt_grows_after_easy_steps_within_dt_max_and_the_cfl_rule():
    # At 50 µs the top wall moves 0.0125 cells a step: every step converges.
    _, s = rows_of(["time.dt=5e-5", "time.dt_max=2e-4"])
    assert s["retries"][-1] == 0
    assert s["dt"][1:9].tolist() == [5e-5] * 8 and s["dt"][9] == 1e-4 and s["dt"].max() == 2e-4
    # A CFL limit of 0.02 cells: the wall alone would move 0.025 cells at 0.1 ms, so Δt never
    # grows (a step in which a point outruns the wall may still be retried at half).
    _, s = rows_of(["time.dt=5e-5", "time.dt_max=2e-4", "time.max_cell_fraction=0.02"])
    assert s["dt"].max() == 5e-5


def test_the_cfl_rule_rejects_a_step_and_retries_it():
    # 0.025 cells at 0.1 ms, against a limit of 0.01: retried at 50 µs (0.0125) and 25 µs.
    sim, s = rows_of(["time.dt=1e-4", "time.max_cell_fraction=0.01", "stop.wall_displacement=1e-4"])
    assert s["retries"][1] == 2 and s["dt"][1] == 2.5e-5
    assert np.all(s["dt"][1:] <= 2.5e-5 * (1 + 1e-12))
    assert sim.last_report["largest_move"] <= 0.01


def test_below_dt_min_the_run_fails_naming_the_step_and_the_retries():
    scenario = load_scenario(DEMO, [*COARSE, "time.dt=1e-4", "time.dt_min=2.5e-5", "solver.newton_max_iterations=1"])
    sim = Simulation(scenario)
    with pytest.raises(SolverError) as e:
        sim.run()
    message = str(e.value)
    assert message.startswith("step 1 (t = 0 to 2.5e-05 s) failed: Newton did not converge"), message
    assert "at Δt = 2.5e-05 s, after 2 retries" in message and "time.dt_min = 2.5e-05 s" in message
    assert sim.model.step_count == 0 and sim.time_step.retries == 2


def test_a_run_stopped_and_restarted_takes_the_uninterrupted_steps(tmp_path):
    """Stopped mid-streak, after a retry, the checkpoint carries Δt, the streak and the retries."""
    # The CFL rule retries step 1 at 0.5 ms (0.25 cells of wall travel at 1 ms).
    overrides = [*COARSE, "time.dt=1e-3", "time.max_cell_fraction=0.2", "stop.wall_displacement=2e-3"]
    whole, s = rows_of(overrides[len(COARSE):])
    assert s["retries"][-1] >= 1, "the case no longer retries a step"
    part = Simulation(load_scenario(DEMO, overrides))
    rows = []
    checkpoint = tmp_path / "checkpoint.h5"
    assert not part.run([lambda _s, row: rows.append(row)], checkpoint=checkpoint, stop_after_steps=5)
    rest = Simulation.from_checkpoint(checkpoint)
    assert rest.time_step == part.time_step
    rest.run([lambda _s, row: rows.append(row)], resume=True)
    assert [r["step"] for r in rows] == list(s["step"])
    for c in ("time", "dt", "retries", "top_wall_force_y"):
        assert np.array_equal([r[c] for r in rows], s[c]), c
    assert np.array_equal(rest.model.points()["x"], whole.model.points()["x"])
    assert math.isfinite(rest.time_step.dt)


def test_the_last_step_lands_on_the_vertical_strain():
    """The box of the 30-grain compaction closes at a prescribed rate: ε = ln(h/h_i) = −0.002
    is reached by a cut last step (1 µs steps do not divide the 31 µm of travel), to
    round-off of h (1e-12 relative)."""
    small = DEMO.parents[1] / "compaction" / "small.toml"
    sim = Simulation(load_scenario(small, ["stop.vertical_strain=-0.002", "output.every=1", "solver.threads=1"]))
    rows = []
    sim.run([lambda _s, row: rows.append(row)])
    assert rows[-1]["vertical_strain"] == pytest.approx(-0.002, rel=1e-12, abs=0)
    assert rows[-1]["dt"] < 1e-6 and all(r["dt"] == 1e-6 for r in rows[1:-1])


def test_quasi_static_steps_stay_inside_the_rotation_limit_instead_of_failing(tmp_path):
    """The λ = 3 MPa grain pressed quasi-statically by 20 µm per 1 ms step: held at 1 ms
    (`time.dt_min`) its Newton solve fails where the core's rotation limit falls below Δt (at
    about 0.75 kN/m; `crates/core/tests/quasi_static.rs` checks where), and with the controller
    free to shorten Δt, every step is taken at or below the `stable_dt` its last step
    reported, with no retry; stopped where the limit holds Δt down and restarted from its
    checkpoint, the run takes the same steps to the bit."""
    qs = ["material.rubber.lambda=3e6", "time.integrator=quasi_static", "wall.top.velocity=[0,-0.02]",
          "time.dt=1e-3", "stop.wall_displacement=2e-3"]  # fmt: skip
    with pytest.raises(SolverError, match="Newton did not converge"):
        rows_of([*qs, "time.dt_min=1e-3"])
    sim = Simulation(load_scenario(DEMO, [*COARSE, *qs]))
    limits, dts = [math.inf], []
    def record(s, _row):
        dts.append(s.time_step.last)
        limits.append(s.last_report.get("stable_dt", math.inf))  # none before the first step
    sim.run([record])
    assert sim.time_step.retries == 0
    assert all(dt <= limit for dt, limit in zip(dts[1:], limits[1:-1])), list(zip(dts, limits))
    assert min(dts) < 1e-3, "the case no longer reaches the rotation limit"
    # Stopped where the limit holds Δt down and restarted, the run takes the same steps: the
    # checkpoint carries the limit the last step reported.
    part = Simulation(load_scenario(DEMO, [*COARSE, *qs]))
    rows = []
    checkpoint = tmp_path / "checkpoint.h5"
    held = next(k for k, (dt, limit) in enumerate(zip(dts[1:], limits[1:-1]), 1) if dt < 1e-3)
    assert not part.run([lambda _s, row: rows.append(row)], checkpoint=checkpoint, stop_after_steps=held + 3)
    assert math.isfinite(part.time_step.stable)
    rest = Simulation.from_checkpoint(checkpoint)
    assert rest.time_step == part.time_step
    rest.run([lambda _s, row: rows.append(row)], resume=True)
    assert [r["dt"] for r in rows[1:]] == dts[1:]
    assert np.array_equal(rest.model.points()["x"], sim.model.points()["x"])


def test_a_move_that_does_not_shrink_with_dt_is_named_an_overlap(tmp_path):
    """The CFL rule's failure says when halving Δt did not shrink the move. Point contacts hold
    the rim of each point that stands for no arc of its grain's outline (`SurfaceArc`), which
    is every point of the lattice layout, and in small.toml's jammed packing, laid out so, rims
    overlap walls and neighbours by up to a fifth of a cell at the start (its grains touch as
    rigid disks; a point's ellipse reaches past the disk's outline): the contact pushes that
    out within the first step at any Δt above the time a wave takes to cross a point
    (`contact::recovery_time`, 2.6 µs here; below it the push is spread over that time), so
    with the top wall at 1 mm/s a limit of 0.002 cells fails step 1 at 40, 20 and 10 µs
    (dt_min) with moves that fall by a fifth (0.20 to 0.16 cells). The ring layout's outer
    points hold the outline itself, which touches the walls without overlap. A genuine
    CFL failure of the §6.1 grain with the gap rule (its points' moves halve with Δt) must not
    get the hint."""
    small = ROOT / "examples" / "compaction" / "small.toml"
    sim = Simulation(load_scenario(small, ["solver.contact_detection=point", "discretisation.point_layout=lattice",
                                           "time.max_cell_fraction=0.002",
                                           "wall.top.velocity=[0,-1e-3]", "time.dt=4e-5", "time.dt_min=1e-5",
                                           "output.vtk_every=0", "solver.threads=1"]))  # fmt: skip
    with pytest.raises(StepTooLarge, match="the move does not shrink as Δt does") as failure:
        sim.run(checkpoint=tmp_path / "a.h5")
    assert failure.value.largest_move > failure.value.limit == 0.002
    sim = Simulation(load_scenario(DEMO, [*COARSE, "time.dt=1e-3", "time.dt_min=1.25e-4",
                                          "time.max_cell_fraction=1e-4", "solver.contact_detection=gap"]))  # fmt: skip
    with pytest.raises(StepTooLarge) as failure:
        sim.run(checkpoint=tmp_path / "b.h5")
    assert "does not shrink" not in str(failure.value) and len(sim.too_large) == 4
    assert sim.too_large[-1][1] < 0.2 * sim.too_large[0][1]  # the moves do scale with Δt here


def test_the_trapezoidal_rule_keeps_the_vibration_that_backward_euler_damps():
    """``time.theta`` reaches the core's step: over 1 mm of travel at Δt = 0.1 ms (h = 2 mm,
    about 1.2 steps a period of the grain's lowest mode, 2D/c_p = 0.12 ms), backward Euler damps
    the vibration that the wall's impact sets off by 1/√(1 + (ωΔt)²) ≈ 0.2 a step and θ = ½ not at
    all (`cargo test --test vibration theta`), so the θ = ½ run carries more kinetic energy over
    the second half of the travel, where both carry the grain's descent at about half the wall's
    speed besides. Measured 1.71× (printed); the test asserts 1.3×, above the 1 of a key the step
    ignored by far more than round-off moves either run; the descent's energy, common to both,
    keeps the ratio below that of the vibrations alone."""
    _, euler = rows_of(["time.dt=1e-4"])
    _, trapezoidal = rows_of(["time.dt=1e-4", "time.theta=0.5"])
    late = euler["top_wall_displacement"] > 0.5e-3
    assert np.array_equal(late, trapezoidal["top_wall_displacement"] > 0.5e-3)
    ratio = trapezoidal["kinetic_energy"][late].mean() / euler["kinetic_energy"][late].mean()
    print(f"mean kinetic energy past 0.5 mm, θ = ½ over θ = 1: {ratio:.3f}")
    assert ratio > 1.3
