"""The progress line: what it shows before there is a pace, and at round-off forces."""

import io
from types import SimpleNamespace

from softgrain.observers import Progress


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
