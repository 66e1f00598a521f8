"""The model as the time loop sees it: :class:`ModelInterface`, everything
:class:`softgrain.simulation.Simulation` (its loop, rows, stop conditions and checkpoints), the
observers and the benchmarks call on ``sim.model``; the names of a step report's counts
(:data:`REPORT_COUNTS`); and :func:`build_model`, the native model of a scenario.

Two classes satisfy it: the native model of one process (``softgrain._native.Model``, which
has more: the building calls ``configure``, ``add_disk``, ``set_friction``, ``add_wall``, which
``build_model`` makes before it is the loop's, ``set_partition`` and the
benchmarks' ``time_explicit_update``), and
:class:`softgrain.parallel.distributed.DistributedModel`, the native model distributed over
MPI ranks, whose answers are the global ones.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from . import _native
from .errors import ScenarioError

if TYPE_CHECKING:
    from .config import Scenario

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


def build_model(scenario: Scenario, threads: int) -> _native.Model:
    """The native model of the whole scenario, every grain, wall and setting, solved with
    ``threads`` threads (0: all cores). A grain the grid cannot discretise is a ScenarioError
    naming it (validation cannot see it: it depends on where the grain lies on the grid)."""
    s, d, grains = scenario.solver, scenario.discretisation, scenario.grains
    model = _native.Model(d.cell_size, threads=threads)
    # Before the grains: a grain's initial spin is carried as the transfer carries it.
    model.configure(
        dt=scenario.time.dt,
        coupling=s.coupling,
        detection=s.contact_detection,
        normal=s.contact_normal,
        anti_locking=d.anti_locking,
        shape_functions=d.shape_functions,
        tol_displacement=s.newton_tol_displacement,
        tol_energy=s.newton_tol_energy,
        tol_residual=s.newton_tol_residual,
        max_iterations=s.newton_max_iterations,
        reuse_contraction=s.newton_reuse_contraction,
        contact_tol=s.contact_tol,
        contact_max_iterations=s.contact_max_iterations,
        pic_fraction=d.pic_fraction,
        gravity=scenario.gravity,
        max_cell_fraction=scenario.time.max_cell_fraction,
        integrator=scenario.time.integrator,
        theta=scenario.time.theta,
        transfer=d.transfer,
    )
    materials = [scenario.material(name) for name in grains.material_names]
    indices = [scenario.material_index(name) for name in grains.material_names]
    columns = (grains.centers.tolist(), grains.diameters.tolist(), grains.materials.tolist(),
               grains.velocities.tolist(), grains.angular_velocities.tolist())  # fmt: skip
    for i, (center, diameter, k, velocity, spin) in enumerate(zip(*columns)):
        m = materials[k]
        try:
            model.add_disk(
                tuple(center), diameter, d.point_layout, d.points_per_cell, m.density, tuple(velocity), m.model,
                m.lam, m.mu, material_id=indices[k], angular_velocity=spin,
            )  # fmt: skip
        except ValueError as e:
            label = scenario.grain_labels[i] if scenario.grain_labels else f"grain[{i}]"
            raise ScenarioError([(label, diameter, f"cannot discretise this grain: {e}")]) from None
    model.set_friction(scenario.friction_table())
    for w in scenario.walls:
        model.add_wall(w.name, w.point, w.normal, w.velocity, w.friction)
    return model
