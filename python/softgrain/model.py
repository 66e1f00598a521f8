"""The model as the time loop sees it: :class:`ModelInterface`, everything
:class:`softgrain.simulation.Simulation` (its loop, rows, stop conditions and checkpoints), the
observers and the benchmarks call on ``sim.model``.

Two classes satisfy it: the native model of one process (``softgrain._native.Model``, which
has more: the building calls ``configure``, ``add_disk``, ``set_friction``, ``add_wall``, which
``Simulation._build_model`` makes before it is the loop's, ``set_partition`` and the
benchmarks' ``time_explicit_update``), and
:class:`softgrain.parallel.distributed.DistributedModel`, the native model distributed over
MPI ranks, whose answers are the global ones.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from . import _native

#: The integer entries of a step report (:meth:`ModelInterface.step`), in order: the core's
#: ``REPORT_COUNTS`` (``crates/core/src/step.rs``).
REPORT_COUNTS = tuple(_native.report_counts())


@runtime_checkable
class ModelInterface(Protocol):
    """A model of the whole scenario that the time loop steps and reads."""

    @property
    def time(self) -> float:
        """The time of the current state (s)."""
        ...

    @property
    def step_count(self) -> int:
        """The steps taken to the current state."""
        ...

    @property
    def n_grains(self) -> int:
        """The number of grains."""
        ...

    def set_dt(self, dt: float, give_up_on_stall: bool = False) -> None:
        """The Δt of the next steps (s); ``give_up_on_stall``: a failed step will be retried
        at a smaller Δt, so a stalling contact iteration fails at once."""
        ...

    def step(self) -> dict:
        """One step from the current state: the step report (a dict: the counts of
        :data:`REPORT_COUNTS`, ``largest_move``, ``stable_dt``, ``timings`` and ``wall_forces``),
        or a :class:`softgrain.errors.SolverError` with the state unchanged."""
        ...

    def points(self) -> dict:
        """Every material point of every grain, grain by grain: a dict of numpy arrays."""
        ...

    def contacts(self) -> dict:
        """The last step's contact nodes with f_n > 0, in (α, β, node) order."""
        ...

    def grain_volumes(self) -> list[float]:
        """The current volume Σ J V⁰ of each grain (m² per unit thickness)."""
        ...

    def grain_volume(self) -> float:
        """The sum of the grains' volumes, in grain order (m² per unit thickness)."""
        ...

    def grain_centers(self) -> np.ndarray:
        """Each grain's centre of mass, (n, 2) m."""
        ...

    def wall_displacements(self) -> list[float]:
        """Each wall's displacement along its inward normal since t = 0 (m)."""
        ...

    def wall_points(self, t: float) -> np.ndarray:
        """Each wall's point at time ``t`` (s), (W, 2) m."""
        ...

    def state(self) -> dict:
        """What a checkpoint holds of the model (``softgrain._native.contact_fields()`` names
        the columns of its contact records)."""
        ...

    def restore(self, state: dict) -> None:
        """Put the model in ``state`` (a :meth:`state` of a model of the same scenario), or
        raise ValueError with the model unchanged."""
        ...
