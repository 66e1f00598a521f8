"""The time loop: build the native model from a scenario, step it until a
stop condition holds, and hand each output step to the observers.

Observers are callables ``observer(sim, row)`` called at every output row
(``output.every`` steps, plus the first and last); ``row`` is the dict of the
series columns. The built-in ones (:mod:`softgrain.observers`) write
``series.csv``, the ParaView series, the contact network files and the
progress line.
"""

from __future__ import annotations

from typing import Callable, Iterable

import numpy as np

from . import _native
from .config import Scenario
from .errors import ScenarioError, SolverError

Observer = Callable[["Simulation", dict], None]


def series_columns(scenario: Scenario) -> list[str]:
    """Columns of series.csv, in order (units in the README)."""
    walls = [f"{w.name}_wall_{q}" for w in scenario.walls for q in ("displacement", "force_x", "force_y")]
    return [
        "step", "time", "dt", "newton_iterations", "contact_iterations", "active_contact_nodes",
        "active_contacts", "coordination_number",
        *walls,
        "kinetic_energy", "strain_energy", "grain_volume", "S_yy_mean", "gamma_yy_mean",
    ]  # fmt: skip


class Simulation:
    """One run of a validated scenario."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        s = scenario.solver
        self.model = _native.Model(scenario.discretisation.cell_size, threads=s.threads)
        d = scenario.discretisation
        labels = scenario.grain_labels or [f"grain[{i}]" for i in range(len(scenario.grains))]
        for g, label in zip(scenario.grains, labels):
            m = scenario.material(g.material)
            try:
                self.model.add_disk(
                    g.center, g.diameter, d.point_layout, d.points_per_cell, m.density, g.velocity, m.model, m.lam,
                    m.mu, material_id=scenario.material_index(g.material),
                )  # fmt: skip
            except ValueError as e:
                raise ScenarioError([(label, g.diameter, f"cannot discretise this grain: {e}")]) from None
        self.model.set_friction(scenario.friction_table())
        for w in scenario.walls:
            self.model.add_wall(w.name, w.point, w.normal, w.velocity, w.friction)
        self.model.configure(
            dt=scenario.time.dt,
            coupling=s.coupling,
            detection=s.contact_detection,
            normal=s.contact_normal,
            anti_locking=scenario.discretisation.anti_locking,
            tol_displacement=s.newton_tol_displacement,
            tol_energy=s.newton_tol_energy,
            tol_residual=s.newton_tol_residual,
            max_iterations=s.newton_max_iterations,
            contact_tol=s.contact_tol,
            contact_max_iterations=s.contact_max_iterations,
            pic_fraction=scenario.discretisation.pic_fraction,
            gravity=scenario.gravity,
        )
        self.initial_positions = self.model.points()["x"]
        self.columns = series_columns(scenario)
        self.last_report: dict = {"newton_iterations": 0, "contact_iterations": 0, "active_contact_nodes": 0,
                                  "active_contacts": 0, "grain_contacts": 0,
                                  "wall_forces": np.zeros((len(scenario.walls), 2))}  # fmt: skip

    # -- stop conditions -------------------------------------------------
    def progress(self) -> float:
        """Fraction of the run done, by the nearest stop condition (0..1)."""
        fractions = []
        if self.scenario.time.end is not None:
            fractions.append(self.model.time / self.scenario.time.end)
        stop = self.scenario.stop
        if stop.wall_displacement is not None:
            i = [w.name for w in self.scenario.walls].index(stop.wall)
            fractions.append(self.model.wall_displacements()[i] / stop.wall_displacement)
        return min(1.0, max(fractions))

    def finished(self) -> bool:
        # Half a step of slack so that accumulated round-off in t never adds a step.
        end = self.scenario.time.end
        if end is not None and self.model.time >= end - 0.5 * self.scenario.time.dt:
            return True
        stop = self.scenario.stop
        if stop.wall_displacement is not None:
            i = [w.name for w in self.scenario.walls].index(stop.wall)
            return self.model.wall_displacements()[i] >= stop.wall_displacement * (1 - 1e-12)
        return False

    # -- measurements ----------------------------------------------------
    def row(self) -> dict:
        """The series row of the current state."""
        r = self.last_report
        pts = self.model.points()
        vol0 = pts["vol0"]
        row = {
            "step": self.model.step_count,
            "time": self.model.time,
            "dt": self.scenario.time.dt,
            "newton_iterations": r["newton_iterations"],
            "contact_iterations": r["contact_iterations"],
            "active_contact_nodes": r["active_contact_nodes"],
            "active_contacts": r["active_contacts"],
            "coordination_number": 2.0 * r["grain_contacts"] / len(self.scenario.grains),
        }
        for w, disp, force in zip(self.scenario.walls, self.model.wall_displacements(), r["wall_forces"]):
            row[f"{w.name}_wall_displacement"] = disp
            row[f"{w.name}_wall_force_x"] = float(force[0])
            row[f"{w.name}_wall_force_y"] = float(force[1])
        row["kinetic_energy"] = float(0.5 * np.sum(pts["mass"] * np.sum(pts["v"] ** 2, axis=1)))
        row["strain_energy"] = float(np.sum(vol0 * pts["energy_density"]))
        row["grain_volume"] = float(np.sum(vol0 * pts["J"]))
        row["S_yy_mean"] = float(np.sum(vol0 * pts["second_piola"][:, 1, 1]) / np.sum(vol0))
        row["gamma_yy_mean"] = float(np.sum(vol0 * pts["green_lagrange"][:, 1, 1]) / np.sum(vol0))
        return row

    # -- the loop ----------------------------------------------------------
    def run(self, observers: Iterable[Observer] = ()) -> None:
        """Steps until a stop condition holds; observers see every output row.

        A failing step raises :class:`SolverError` naming the step and time;
        the model keeps the last good state.
        """
        observers = list(observers)
        every = self.scenario.output.every

        def notify() -> None:
            row = self.row()
            for obs in observers:
                obs(self, row)

        notify()
        while not self.finished():
            try:
                self.last_report = self.model.step()
            except SolverError as e:
                t = self.model.time
                raise SolverError(f"step {self.model.step_count + 1} (t = {t:.6g} s) failed: {e}") from None
            if self.model.step_count % every == 0 or self.finished():
                notify()


def run(scenario: Scenario, observers: Iterable[Observer] = ()) -> dict[str, np.ndarray]:
    """Runs a scenario in memory; returns the series as arrays (notebook use)."""
    rows: list[dict] = []
    sim = Simulation(scenario)
    sim.run([lambda _s, row: rows.append(row), *observers])
    return {c: np.array([r[c] for r in rows]) for c in sim.columns}
