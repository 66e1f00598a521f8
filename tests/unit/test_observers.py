"""The progress line: what it shows before there is a pace, and at round-off forces."""

import io
import math
from types import SimpleNamespace

import pytest

from softgrain.config import load_scenario
from softgrain.observers import Progress
from softgrain.simulation import Simulation


def _line(done: float, pushes: dict[str, float]) -> str:
    """One progress line of a stub run `done` finished, with walls of normal +y pushed by `pushes` (N/m)."""
    walls = [SimpleNamespace(name=name, normal=(0.0, 1.0)) for name in pushes]
    sim = SimpleNamespace(retried=[], finished=lambda: False, progress=lambda: done, scenario=SimpleNamespace(walls=walls))
    row = {"step": 0, "time": 0.0, "dt": 1e-6, "newton_iterations": 0, "contact_iterations": 0,
           "coordination_number": 0.0, "phi": float("nan")}  # fmt: skip
    for name, push in pushes.items():
        row[f"{name}_wall_force_x"], row[f"{name}_wall_force_y"] = 0.0, -push
    stream = io.StringIO()
    Progress(0.0, stream)(sim, row)
    return stream.getvalue()


def test_the_first_line_has_no_negative_percentage_and_no_nan_eta():
    """Issue 14: step 0 printed "-0.0%" (Φ's round-off below its start) and "ETA nan s"."""
    line = _line(-1e-17, {"top": 0.0})
    assert "  0.0%" in line and "-0.0" not in line
    assert "ETA      – s" in line and "nan" not in line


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
