"""Built-in observers: the series file, the ParaView series, the contact network, progress."""

from __future__ import annotations

import sys
import time as wallclock
from pathlib import Path

import numpy as np

from .io import PvdSeries, SeriesWriter, write_points_vtu, write_table_csv
from .network import CONTACT_COLUMNS, contact_pairs, contact_rows, grain_centers


def frame_due(sim, step: int, vtk_every: int) -> bool:
    """Whether ``step`` gets a ParaView frame (and a contact network file): the first, every
    ``vtk_every`` steps, and the last."""
    return step == 0 or sim.finished() or (vtk_every > 0 and step % vtk_every == 0)


class SeriesFile:
    """Writes every row to ``series.csv`` (atomic rewrites)."""

    def __init__(self, path: Path, columns: list[str]):
        self.writer = SeriesWriter(path, columns)

    def __call__(self, sim, row: dict) -> None:
        self.writer.append(row)

    def close(self) -> None:
        self.writer.close()


class ParaviewFrames:
    """A ``.vtu`` frame of the material points every ``vtk_every`` steps (and
    the first and last), collected in ``points.pvd``."""

    def __init__(self, out: Path, vtk_every: int):
        self.out = out
        self.frames = out / "frames"
        self.frames.mkdir(exist_ok=True)
        self.pvd = PvdSeries(out / "points.pvd")
        self.vtk_every = vtk_every
        self.last_step = -1

    def __call__(self, sim, row: dict) -> None:
        step = row["step"]
        if frame_due(sim, step, self.vtk_every) and step != self.last_step:
            self.write(sim, step)

    def write(self, sim, step: int) -> None:
        pts = sim.model.points()
        data = {
            "grain_id": pts["grain_id"],
            "displacement": pts["x"] - sim.initial_positions,
            "velocity": pts["v"],
            "cauchy_stress": pts["cauchy_stress"],
            "J": pts["J"],
            "gamma_eq": pts["gamma_eq"],
            "contact_force": pts["contact_force"],
        }
        path = self.frames / f"points_{step:08d}.vtu"
        write_points_vtu(path, pts["x"], data)
        self.pvd.add(sim.model.time, path)
        self.last_step = step


class ContactNetwork:
    """``contacts/contacts_<step>.csv`` at every ParaView frame step: one row per contact pair
    (:data:`~softgrain.network.CONTACT_COLUMNS`), written atomically."""

    def __init__(self, out: Path, vtk_every: int):
        self.dir = out / "contacts"
        self.dir.mkdir(exist_ok=True)
        self.vtk_every = vtk_every
        self.last_step = -1

    def __call__(self, sim, row: dict) -> None:
        step = row["step"]
        if frame_due(sim, step, self.vtk_every) and step != self.last_step:
            self.write(sim, step)

    def write(self, sim, step: int) -> None:
        centers = grain_centers(sim.model.points(), len(sim.scenario.grains))
        pairs = contact_pairs(sim.model.contacts(), centers)
        rows = contact_rows(pairs, step, sim.model.time, [w.name for w in sim.scenario.walls])
        write_table_csv(self.dir / f"contacts_{step:08d}.csv", CONTACT_COLUMNS, rows)
        self.last_step = step


class Progress:
    """A progress line on stderr every ``every_seconds`` of wall time: step,
    time, Δt, Newton iterations, wall forces, ETA."""

    def __init__(self, every_seconds: float, stream=None):
        self.every = every_seconds
        self.stream = stream or sys.stderr
        self.start = wallclock.monotonic()
        self.last = -float("inf")

    def __call__(self, sim, row: dict) -> None:
        now = wallclock.monotonic()
        if now - self.last < self.every and not sim.finished():
            return
        self.last = now
        done = sim.progress()
        elapsed = now - self.start
        eta = elapsed * (1 - done) / done if done > 0 else float("nan")
        forces = " ".join(f"F_{w.name}={row[f'{w.name}_wall_force_y']:.4g}" for w in sim.scenario.walls)
        print(
            f"step {row['step']:>8d}  t={row['time']:.4e} s  dt={row['dt']:.1e}  newton={row['newton_iterations']}"
            f"  contact={row['contact_iterations']}  {forces} N/m  {100 * done:5.1f}%  ETA {eta:6.0f} s",
            file=self.stream,
            flush=True,
        )
