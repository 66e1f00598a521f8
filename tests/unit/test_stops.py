"""The stop conditions (`softgrain.stops`): one definition, read by the time loop from the
running simulation and by the analysis from a series' last row."""

from softgrain.config import load_scenario
from softgrain.simulation import Simulation
from softgrain.stops import stop_conditions

from ..conftest import ROOT

COMPACTION = ROOT / "examples" / "compaction" / "small.toml"
ALL_FOUR = ["time.end=1e-3", "stop.wall=top", "stop.wall_displacement=1e-3", "stop.phi=0.9",
            "stop.vertical_strain=-0.1"]  # fmt: skip


def test_each_condition_reads_what_the_series_records():
    """The time loop stops on `Simulation.measured`, the analysis reads the series: for every
    condition the two are the same quantity (reference: the series row of the same state,
    which `Simulation.row` computes on its own). To round-off: the row's Φ sums the grain
    volume over the points in another order than the native model does (they differ in
    the last bits), so 1e-12 relative."""
    sim = Simulation(load_scenario(COMPACTION, ALL_FOUR))
    sim.run([], stop_after_steps=3)  # so that the top wall has moved and t > 0
    conditions = stop_conditions(sim.scenario)
    assert [c.column for c in conditions] == ["time", "top_wall_displacement", "phi", "vertical_strain"]
    row = sim.row()
    assert row["time"] > 0 and row["top_wall_displacement"] > 0 and row["bottom_wall_displacement"] == 0
    for c in conditions:
        assert c.column in sim.columns
        assert abs(sim.measured(c.column) - row[c.column]) <= 1e-12 * abs(row[c.column]), c.text


def test_each_condition_holds_with_the_slack_the_time_loop_lands_with():
    """Reference: the slack of the module docs. time.end holds a relative 1e-9 of a step
    short of it, not 1e-8; the wall displacement and the vertical strain a relative 1e-12
    short, not 1e-11; Φ only at or past its value."""
    by_column = {c.column: c for c in stop_conditions(load_scenario(COMPACTION, ALL_FOUR))}
    dt = 1e-5
    assert by_column["time"].holds(1e-3 - 0.5e-9 * dt, dt) and not by_column["time"].holds(1e-3 - 1e-8 * dt, dt)
    wall = by_column["top_wall_displacement"]
    assert wall.holds(1e-3 * (1 - 0.5e-12), dt) and not wall.holds(1e-3 * (1 - 1e-11), dt)
    strain = by_column["vertical_strain"]
    assert strain.holds(-0.1 * (1 - 0.5e-12), dt) and not strain.holds(-0.1 * (1 - 1e-11), dt)
    assert by_column["phi"].holds(0.9, dt) and not by_column["phi"].holds(0.9 - 1e-15, dt)
