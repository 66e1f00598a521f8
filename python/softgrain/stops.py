"""A scenario's stop conditions, defined once: what :meth:`Simulation.finished` stops at,
and what :func:`analysis.ended_early` checks the last row of a series against.

Each condition reads one column of the series (a quantity the simulation also measures
as it runs) and holds with the slack the time loop lands with: a relative 1e-9 of a step
for ``time.end`` (round-off in t must never add a step) and a relative 1e-12 for the
wall displacement and the vertical strain (a cut step lands on them to round-off of the
box); Φ is never landed on (``Simulation.time_to_stop`` says why), so it has none.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class StopCondition:
    #: How a message names it: the key and its value.
    text: str
    #: The series column it reads.
    column: str
    #: Whether it holds, from that column's value and the last step's Δt.
    holds: Callable[[float, float], bool]


def stop_conditions(scenario) -> list[StopCondition]:
    """The conditions of ``scenario`` (``time.end`` and ``[stop]``), in that order."""
    stop, end = scenario.stop, scenario.time.end
    travel, phi, strain = stop.wall_displacement, stop.phi, stop.vertical_strain
    conditions = []
    if end is not None:
        conditions.append(StopCondition(f"time.end = {end:g} s", "time", lambda t, dt: t >= end - 1e-9 * dt))
    if travel is not None:
        conditions.append(StopCondition(f"stop.wall_displacement = {travel:g} m", f"{stop.wall}_wall_displacement",
                                        lambda d, _dt: d >= travel * (1 - 1e-12)))  # fmt: skip
    if phi is not None:
        conditions.append(StopCondition(f"stop.phi = {phi:g}", "phi", lambda value, _dt: value >= phi))
    if strain is not None:
        conditions.append(StopCondition(f"stop.vertical_strain = {strain:g}", "vertical_strain",
                                        lambda eps, _dt: eps <= strain * (1 - 1e-12)))  # fmt: skip
    return conditions
