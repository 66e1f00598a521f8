"""A scenario's stop conditions, defined once: what :meth:`Simulation.finished` stops at,
and what :func:`analysis.ended_early` checks the last row of a series against.

Each condition reads one column of the series (a quantity the simulation also measures
as it runs) and holds with the slack the time loop lands with: a relative 1e-9 of a step
for ``time.end`` (round-off in t must never add a step) and a relative 1e-12 for the
wall displacement and the vertical strain (a cut step lands on them to round-off of the
box); Φ is never landed on (:meth:`Stops.time_to_stop` says why), so it has none.

:class:`Stops` measures them on a running model: whether one holds, how far the run is
towards each, and the Δt that lands on the nearest. :class:`ProgressWatch` stops a run that
makes no progress towards any of them (the rule is in its docstring).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from .errors import SolverError
from .measures import Measures, box_size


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


class Stops:
    """The stop conditions of a run, measured on its model (through its :class:`Measures`)."""

    def __init__(self, scenario, measures: Measures):
        self.scenario = scenario
        self.measures = measures
        self.model = measures.model
        #: The conditions, in the order of :func:`stop_conditions`.
        self.conditions = stop_conditions(scenario)

    def measured(self, column: str) -> float:
        """The current value of the series column a stop condition reads."""
        if column == "time":
            return self.model.time
        if column == "phi":
            return self.measures.phi()
        if column == "vertical_strain":
            return self.measures.vertical_strain()
        walls = [f"{w.name}_wall_displacement" for w in self.scenario.walls]
        return float(self.model.wall_displacements()[walls.index(column)])

    def finished(self, last_dt: float) -> bool:
        """Whether one of the conditions holds, the last step taken at ``last_dt``."""
        return any(c.holds(self.measured(c.column), last_dt) for c in self.conditions)

    def fractions(self) -> list[float]:
        """The fraction done towards each condition, in the order of :attr:`conditions`: 0 at
        the start, 1 where it holds, below 0 while the run moves away from it (NaN where it
        cannot be measured)."""
        return [self._fraction(c.column) for c in self.conditions]

    def _fraction(self, column: str) -> float:
        stop = self.scenario.stop
        if column == "time":
            return self.model.time / self.scenario.time.end
        if column == "phi":
            # Of the box area to shed (at the current grain volume), not of Φ: the area goes
            # linearly with a wall moving at a constant speed, Φ as its inverse, so that an
            # ETA from Φ ran long (40 % on the paper's compaction).
            area_i, area = (np.prod(self.measures.box_size(t)) for t in (0.0, self.model.time))
            with np.errstate(all="ignore"):
                return float((area_i - area) / (area_i - self.model.grain_volume() / stop.phi))
        if column == "vertical_strain":
            return self.measures.vertical_strain() / stop.vertical_strain
        return self.measured(column) / stop.wall_displacement

    def progress(self) -> float:
        """Fraction of the run done, by the nearest condition: the largest of
        :meth:`fractions` that is a number, within [0, 1]."""
        return min(1.0, max(0.0, self.best_fraction(default=0.0)))

    def best_fraction(self, default: float = math.nan) -> float:
        """The largest of :meth:`fractions` that is a number (``default`` if none is)."""
        return max((f for f in self.fractions() if math.isfinite(f)), default=default)

    def _wall_rates(self) -> tuple[float, float]:
        """How fast the box's width and height change (m/s): the box is affine in time, so
        :func:`box_size` of the walls' velocities."""
        velocities = np.array([w.velocity for w in self.scenario.walls]).reshape(-1, 2)
        return box_size(self.measures.box, velocities)

    def coming(self) -> bool:
        """Whether the walls' prescribed motion alone brings one of the conditions about
        from the present state: ``time.end`` always; ``stop.wall_displacement`` when the
        watched wall moves along its normal; ``stop.vertical_strain`` when the box's top and
        bottom approach (:meth:`time_to_stop`); ``stop.phi`` when the box's width or height
        shrinks (the area then goes to zero, below any grain volume over Φ)."""
        if math.isfinite(self.time_to_stop()):
            return True
        if self.scenario.stop.phi is None or self.measures.box is None:
            return False
        return min(self._wall_rates()) < 0

    def time_to_stop(self) -> float:
        """Time (s) until the nearest condition that follows from the walls' prescribed
        motion (time.end, stop.wall_displacement, stop.vertical_strain); inf if none. Not
        stop.phi: Φ depends on the grain volume a step ends with, and a step cut by the box's
        motion at the current grain volume lands short where grains compress, then again and
        again by ever shorter steps."""
        t, stop, walls = self.model.time, self.scenario.stop, self.scenario.walls
        times = [math.inf]
        if self.scenario.time.end is not None:
            times.append(self.scenario.time.end - t)
        if stop.wall_displacement is not None:
            i = [w.name for w in walls].index(stop.wall)
            speed = walls[i].inward_speed
            if speed > 0:
                times.append((stop.wall_displacement - self.model.wall_displacements()[i]) / speed)
        if self.measures.box is not None and stop.vertical_strain is not None:
            height, rate = self.measures.box_size(t)[1], self._wall_rates()[1]
            if rate < 0:
                times.append((self.measures.initial_height * math.exp(stop.vertical_strain) - height) / rate)
        return min(x for x in times if x > 0)

    def landing_dt(self, dt: float) -> float:
        """``dt`` cut to land on the nearest condition (a cut of less than a relative 1e-9
        is round-off of t and is not made)."""
        remaining = self.time_to_stop()
        return remaining if remaining < dt * (1 - 1e-9) else dt

    def check_box_ahead(self, dt: float) -> None:
        """SolverError if a step of ``dt`` would make the box's opposite walls meet or cross
        (walls tunnel through grains that fill less than a step's travel)."""
        if self.measures.box is None:
            return
        width, height = self.measures.box_size(self.model.time + dt)
        if width <= 0 or height <= 0:
            raise SolverError(
                f"the box's walls would meet or cross in this step (width {width:.4g} m, height {height:.4g} m): "
                "stop the run before (stop.phi, stop.vertical_strain, time.end) or move the walls slower"
            )

    def now_text(self) -> str:
        """Each condition, its present value and its fraction done, as the message of
        :class:`~softgrain.errors.NoProgress` says them."""
        units = {"time": " s", "phi": "", "vertical_strain": ""}
        texts = []
        for c, fraction in zip(self.conditions, self.fractions()):
            value, unit = self.measured(c.column), units.get(c.column, " m")
            if math.isfinite(value) and math.isfinite(fraction):
                texts.append(f"{c.text} is now {value:.6g}{unit} ({100 * fraction:.3g} % of the way)")
            else:
                texts.append(f"{c.text} is not measured")
        return "; ".join(texts)


#: Steps without progress after which :class:`ProgressWatch` may stop a run, at the least.
STALL_STEPS = 10_000


@dataclass
class ProgressWatch:
    """The best progress of a run so far: the largest fraction done over its stop conditions
    (:meth:`Stops.fractions`), and the step and time (s) it was reached at.

    A run is stopped for making no progress when all of these hold:

    * its best fraction has not grown for :data:`STALL_STEPS` steps, and for at least as many
      steps and as much simulated time as the run took to reach it (at least half of the run,
      in steps and in time, has made no progress);
    * none of its stop conditions holds;
    * the walls' prescribed motion brings none of them about from the present state
      (:meth:`Stops.coming`).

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
