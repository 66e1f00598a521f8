"""Adaptive Δt: retry a failed step at half its size, grow Δt back after easy steps.

The native step either commits or leaves the model exactly as it was (a Newton or
contact iteration that does not converge, an inverted point, or a material point
that would move more than ``time.max_cell_fraction`` cells: the MPM CFL rule). So
a failed step is retried from the unchanged state at half its Δt, down to
``time.dt_min``; after :data:`GROW_AFTER` steps in a row without a retry, Δt
doubles, up to ``time.dt_max``, unless the last step's largest point move,
scaled to the doubled Δt, would break the CFL rule. Each failure doubles the
steps that growth then waits for (up to :data:`MAX_GROW_AFTER`), and each growth
halves them again (down to :data:`GROW_AFTER`): a run whose larger Δt keeps
failing tries it less often, instead of failing every few steps, and a run
whose hard moment has passed is back at its largest Δt within a few dozen
steps. No attempt is longer than the rotation limit the last step reported
(the core's ``StepReport::stable_dt``; docs/method.md, "The rotation limit")
times a scale of its own: the limit caps each attempt, not the Δt above, so
the steps follow it as it moves. An attempt that the limit set and that fails
halves the scale, not Δt, and growth doubles the scale back to 1 before Δt:
a limit that rises after such a failure is followed at once, instead of from
half its old value by a doubling every few dozen steps.

The controller is deterministic and its inputs (a step's success, its Δt, its
largest move and the rotation limit) are the same on every MPI rank, so every rank takes the same Δt.
Its state is part of a checkpoint, so a restarted run takes the steps the
uninterrupted one takes.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from .config import TimeConfig

#: Steps in a row without a retry after which Δt doubles, at least and at most.
#: A failed attempt costs a few steps (a contact iteration gives up after
#: 20 stalled passes; a step takes about 5), so trying the larger Δt at most
#: every 32 steps wastes some 15 % at worst, while a larger bound left the
#: λ = 100 MPa compaction at 2.5 µs for its last 40 steps after 15 retries.
GROW_AFTER = 8
MAX_GROW_AFTER = 32


@dataclass
class TimeStep:
    """The state of the adaptive Δt of a run."""

    largest: float
    smallest: float
    max_cell_fraction: float
    #: Δt of the next attempt (s) unless the rotation limit is shorter (:attr:`attempt`).
    dt: float
    #: Δt of the last step taken (s; the first step's before any).
    last: float
    #: Steps taken since the last retry or growth.
    streak: int = 0
    #: Failed attempts retried since the run began.
    retries: int = 0
    #: Steps in a row without a retry that the next growth waits for.
    grow_after: int = GROW_AFTER
    #: The rotation limit the last step reported (s; the core's ``StepReport::stable_dt``).
    stable: float = math.inf
    #: What of the rotation limit an attempt may take (1, or halved by failures it set).
    stable_scale: float = 1.0

    @classmethod
    def of(cls, time: TimeConfig) -> "TimeStep":
        return cls(time.largest, time.smallest, time.max_cell_fraction, dt=time.dt, last=time.dt)

    @property
    def attempt(self) -> float:
        """Δt of the next attempt (s), before it is cut to land on a stop condition: ``dt``,
        but no longer than ``stable_scale`` times the rotation limit ``stable`` (beyond it a
        compressed grain's step has no minimum to converge to), nor shorter than
        ``time.dt_min``."""
        return max(min(self.dt, self.limited), self.smallest)

    @property
    def limited(self) -> float:
        """The rotation limit's cap on an attempt (s)."""
        return self.stable_scale * self.stable

    def succeeded(self, dt: float, largest_move: float, stable_dt: float = math.inf) -> None:
        """A step of ``dt`` committed, its points moving at most ``largest_move`` cells, after
        which the next step should not exceed ``stable_dt`` (the core's rotation limit)."""
        self.last, self.stable = dt, stable_dt
        self.streak += 1
        if self.streak < self.grow_after:
            return
        if self.stable_scale < 1.0:  # first give back what failures took from the limit
            scale, grown = min(2.0 * self.stable_scale, 1.0), self.dt
            attempt = min(grown, scale * self.stable)
        elif self.dt < self.largest:
            scale, grown = 1.0, min(2.0 * self.dt, self.largest)
            attempt = grown
        else:
            return
        if largest_move * (attempt / dt) <= self.max_cell_fraction:
            self.stable_scale, self.dt, self.streak = scale, grown, 0
            self.grow_after = max(GROW_AFTER, self.grow_after // 2)

    def can_retry(self, dt: float) -> bool:
        """Whether a failed step of ``dt`` would be retried (at ``dt``/2 ≥ ``time.dt_min``)."""
        return 0.5 * dt >= self.smallest

    def failed(self, dt: float) -> bool:
        """A step of ``dt`` failed: the next attempt is at ``dt``/2, by halving the rotation
        limit's scale where the limit set ``dt``, else Δt. False, changing nothing, when that
        is below ``time.dt_min`` (the run must fail)."""
        if not self.can_retry(dt):
            return False
        if dt == self.limited < self.dt:
            self.stable_scale *= 0.5
        else:
            self.dt = 0.5 * dt
        self.streak = 0
        self.retries += 1
        self.grow_after = min(MAX_GROW_AFTER, 2 * self.grow_after)
        return True

    def state(self) -> dict:
        """What a checkpoint stores (``restore`` takes it back)."""
        return asdict(self)

    def restore(self, state: dict) -> None:
        self.dt, self.last = float(state["dt"]), float(state["last"])
        self.streak, self.retries = int(state["streak"]), int(state["retries"])
        self.grow_after = int(state["grow_after"])
        self.stable = float(state.get("stable", math.inf))  # none in checkpoints from before the limit
        self.stable_scale = float(state.get("stable_scale", 1.0))  # nor from before its scale
