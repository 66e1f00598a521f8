"""The progress line: what it shows before there is a pace, and at round-off forces."""

import io
import math
import re
from types import SimpleNamespace

import pytest

from softgrain.config import load_scenario
from softgrain.observers import Progress
from softgrain.simulation import Simulation


def _lines(done: list[float], pushes: dict[str, float]) -> list[str]:
    """The progress lines of a stub run `done[k]` finished at its k-th line, with walls of normal +y
    pushed by `pushes` (N/m)."""
    walls = [SimpleNamespace(name=name, normal=(0.0, 1.0)) for name in pushes]
    fractions = iter(done)
    sim = SimpleNamespace(retried=[], finished=lambda: False, progress=lambda: next(fractions),
                          scenario=SimpleNamespace(walls=walls))  # fmt: skip
    row = {"step": 0, "time": 0.0, "dt": 1e-6, "newton_iterations": 0, "contact_iterations": 0,
           "coordination_number": 0.0, "phi": float("nan")}  # fmt: skip
    for name, push in pushes.items():
        row[f"{name}_wall_force_x"], row[f"{name}_wall_force_y"] = 0.0, -push
    stream = io.StringIO()
    progress = Progress(0.0, stream)
    for _ in done:
        progress(sim, row)
    return stream.getvalue().splitlines()


def _line(done: float, pushes: dict[str, float]) -> str:
    """One progress line of a stub run `done` finished, with walls of normal +y pushed by `pushes` (N/m)."""
    return _lines([done], pushes)[0]


def test_the_first_line_has_no_negative_percentage_and_no_nan_eta():
    """Issue 14: step 0 printed "-0.0%" (Φ's round-off below its start) and "ETA nan s"."""
    line = _line(-1e-17, {"top": 0.0})
    assert "  0.0%" in line and "-0.0" not in line
    assert "ETA      – s" in line and "nan" not in line


@pytest.mark.parametrize(
    "done",
    [[0.0, -64.5], [0.2, 0.1], [float("nan"), float("nan")], [0.0, float("nan")], [0.0, 5e-324], [-math.inf, 0.5]],
    ids=["moving away", "going back", "NaN", "NaN later", "inf ETA", "-inf at first"],
)
def test_no_negative_percentage_and_no_nan_or_inf_eta(done):
    """Issue 14: a run moving away from its stop showed "-6450.0 %  ETA nan s". Whatever the
    fraction done (below 0, falling, NaN, a pace so slow that the ETA overflows), the percentage
    is within [0, 100] and the ETA a number of seconds or "–"."""
    for line in _lines(done, {"top": 1.0}):
        percent, eta = re.search(r"  ([-\d.a-z]+)%  ETA (.*) s$", line).groups()
        assert 0.0 <= float(percent) <= 100.0 and "-" not in percent, line
        assert eta.strip() == "–" or float(eta) >= 0, line
        assert "nan" not in line and "inf" not in line, line


def test_round_off_wall_forces_show_as_zero():
    """Issue 14: "F_bottom=1.383e-251" beside a top wall carrying 2.8 kN/m; a push below
    1e-9 of the largest is the contact solver's round-off, shown as 0 (the series keeps it)."""
    line = _line(0.5, {"bottom": 1.383e-251, "top": 2810.0, "left": -3e-5})
    assert "F_bottom=0 " in line and "F_top=2810 " in line and "F_left=-3e-05 " in line


def test_a_run_past_its_end_shows_at_most_100_percent():
    assert "100.0%" in _line(1.2, {"top": 1.0})


def test_the_fraction_done_towards_a_packing_fraction_goes_with_the_wall():
    """Issue 14: towards `stop.phi` the fraction done was read on Φ, which grows as the inverse
    of the box area, so that the ETA ran long (40 % on the paper's compaction). Reference: a grain
    that touches nothing keeps its volume V_S, so the box reaches Φ_stop when its height is
    V_S / (Φ_stop W), and with the top wall at a constant speed the fraction done is t / t_stop.
    A 20 mm disk in a 0.1 m box, Φ from 0.0314 to twice that, the top at 1 m/s: after 10 ms the
    fraction is 0.2 (Φ's own fraction would be 0.11); to round-off, as V_S is constant."""
    raw = {
        "time": {"dt": 1e-3},
        "stop": {"phi": 0.02 * math.pi},
        "discretisation": {"cell_size": 4e-3},
        "material": [{"name": "rubber", "model": "neo_hookean", "lambda": 3e6, "mu": 1.5e6, "density": 990}],
        "grain": [{"center": [0.05, 0.05], "diameter": 0.02, "material": "rubber"}],
        "wall": [{"name": "bottom", "point": [0, 0], "normal": [0, 1]},
                 {"name": "left", "point": [0, 0], "normal": [1, 0]},
                 {"name": "right", "point": [0.1, 0], "normal": [-1, 0]},
                 {"name": "top", "point": [0, 0.1], "normal": [0, -1], "velocity": [0, -1]}],
    }  # fmt: skip
    sim = Simulation(load_scenario(raw))
    sim.run(stop_after_steps=10)
    t_stop = (0.1 - sim.model.grain_volume() / (raw["stop"]["phi"] * 0.1)) / 1.0
    assert sim.model.time == pytest.approx(0.01) and t_stop == pytest.approx(0.05)
    assert sim.progress() == pytest.approx(sim.model.time / t_stop, rel=1e-9)
