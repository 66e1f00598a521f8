"""A scenario's stop conditions, defined once: what :meth:`Simulation.finished` stops at,
and what :func:`analysis.ended_early` checks the last row of a series against.

Each condition reads one column of the series (a quantity the simulation also measures
as it runs) and holds with the slack the time loop lands with: a relative 1e-9 of a step
for ``time.end`` (round-off in t must never add a step) and a relative 1e-12 for the
wall displacement and the vertical strain (a cut step lands on them to round-off of the
box); Φ is never landed on (``Simulation.time_to_stop`` says why), so it has none.

:class:`ProgressWatch` stops a run that makes no progress towards any of them (the rule is in its
docstring).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass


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


#: Steps without progress after which :class:`ProgressWatch` may stop a run, at the least.
STALL_STEPS = 10_000


@dataclass
class ProgressWatch:
    """The best progress of a run so far: the largest fraction done over its stop conditions
    (:meth:`Simulation.fractions`), and the step and time (s) it was reached at.

    A run is stopped for making no progress when all of these hold:

    * its best fraction has not grown for :data:`STALL_STEPS` steps, and for at least as many
      steps and as much simulated time as the run took to reach it (at least half of the run,
      in steps and in time, has made no progress);
    * none of its stop conditions holds;
    * the walls' prescribed motion brings none of them about from the present state
      (:meth:`Simulation.coming`).

    So no run that is merely slow is stopped: its fraction grows at every step, however little
    (``time.end``'s is t/end, the watched wall's travel and the box's height and area move with
    the prescribed wall velocities), and a run with ``time.end`` can never be stopped. A fraction
    that falls for a while does not stop a run either: towards ``stop.phi`` it is measured on the
    box's area at the grains' present volume, which falls while grains rebound after an impact
    (a few vibration periods, far fewer steps than the window) or while one side of the box grows
    faster than the other closes; in both, the box closes by the walls' motion, so the last
    condition is not met, and that run ends at Φ or when its walls meet (a failed step). What is
    left are the runs that can never end: a stop condition the walls move away from, in a
    scenario that validation did not see (one made or changed in Python), or that it cannot judge.
    """

    best: float = -math.inf
    step: int = 0
    time: float = 0.0

    def update(self, step: int, time: float, fraction: float) -> None:
        """Take the fraction done at ``step`` (``time``): a new best if it is larger (NaN never is)."""
        if fraction > self.best:
            self.best, self.step, self.time = float(fraction), int(step), float(time)

    def stalled(self, step: int, time: float) -> bool:
        """Whether the best is as old as the first rule asks, at ``step`` (``time``)."""
        return step - self.step >= max(STALL_STEPS, self.step) and time - self.time >= self.time

    def state(self) -> dict:
        """What a checkpoint stores (``restore`` takes it back)."""
        return asdict(self)

    def restore(self, state: dict) -> None:
        self.best, self.step, self.time = float(state["best"]), int(state["step"]), float(state["time"])
