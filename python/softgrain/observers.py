"""Built-in observers: the series file, the ParaView series, the contact network, progress.

Each file writer can continue the outputs of a restarted run (``resume=sim``, a simulation
restored from a checkpoint at step k): it first removes what the run wrote after step k,
and what it wrote at step k only because it stopped there (see :func:`replayed`), so that
the outputs of a run stopped and restarted are those of the run done in one go.
"""

from __future__ import annotations

import re
import sys
import time as wallclock
from pathlib import Path

import numpy as np

from .errors import OutputError
from .io import PvdSeries, SeriesWriter, write_points_vtu, write_table_csv
from .network import CONTACT_COLUMNS, contact_pairs, contact_rows


def frame_due(sim, step: int, vtk_every: int) -> bool:
    """Whether ``step`` gets a ParaView frame (and a contact network file): the first, every
    ``vtk_every`` steps, and the last."""
    return step == 0 or sim.finished() or (vtk_every > 0 and step % vtk_every == 0)


def replayed(sim, step: int) -> bool:
    """Whether the outputs of ``step`` go when ``sim``, restored at step k, continues a run:
    those after k, which it computes again, and those of k itself unless k is on the
    ``output.every`` schedule (a row there was the stop row of an interrupted run; the
    run done in one go has none)."""
    k = sim.model.step_count
    return step > k or (step == k and not sim.is_output_step(k))


def _file_step(path: Path | str, prefix: str) -> int | None:
    m = re.fullmatch(rf"{prefix}_(\d+)\.\w+", Path(path).name)
    return int(m.group(1)) if m else None


def _remove_replayed(sim, directory: Path, prefix: str, pattern: str) -> None:
    for f in sorted(directory.glob(pattern)):
        step = _file_step(f, prefix)
        if step is not None and replayed(sim, step):
            try:
                f.unlink()
            except OSError as e:
                raise OutputError(f"cannot remove {f} (written after the checkpoint): {e.strerror or e}") from e


def contact_files(directory: Path, step: int) -> list[Path]:
    """The contact network files ``contacts_<s>.csv`` in ``directory`` with s <= ``step``."""
    return [f for f in directory.glob("contacts_*.csv") if (s := _file_step(f, "contacts")) is not None and s <= step]


class SeriesFile:
    """Writes every row to ``series.csv`` (atomic rewrites). ``resume=sim``: continue the
    file of a restored run (its columns must be the run's)."""

    checkpoint_name = "series"

    def __init__(self, path: Path, columns: list[str], resume=None):
        path = Path(path)
        if resume is None or not path.exists():
            self.writer = SeriesWriter(path, columns)
            return
        self.writer = SeriesWriter.open_existing(path)
        if self.writer.columns != list(columns):
            missing = [c for c in columns if c not in self.writer.columns]
            if missing and set(self.writer.columns) < set(columns):
                raise OutputError(
                    f"{path} lacks the column(s) {', '.join(missing)} that this softgrain writes: it was "
                    f"written by an earlier softgrain; continue the run with that version, or run it again"
                )
            raise OutputError(
                f"{path} has other columns than this run's series: {self.writer.columns} "
                f"instead of {list(columns)}; it belongs to another run"
            )
        self.writer.drop_rows_where("step", lambda step: replayed(resume, int(step)))
        k, every = resume.model.step_count, resume.scenario.output.every
        last, expected = self.writer.last_value("step"), k // every * every
        if last is not None and last != expected:
            raise OutputError(
                f"{path} ends at step {int(last)}, but the checkpoint is at step {k} (its last row "
                f"is at step {expected}): the series does not belong to this checkpoint"
            )
        steps, schedule = self.writer.values("step"), range(0, expected + 1, every)
        if steps != list(schedule):
            at = next(n for n, (s, t) in enumerate(zip([*steps, None], [*schedule, None])) if s != t)
            raise OutputError(
                f"{path} holds {len(steps)} rows up to step {expected}, where the run wrote {len(schedule)} (one "
                f"every {every} steps from 0): rows were removed or added (row {at + 1} is not at step "
                f"{at * every}); put back the series the run wrote, or continue in an empty directory (-o), "
                f"where every output starts afresh at step {k}"
            )
        self.writer.flush()

    def __call__(self, sim, row: dict) -> None:
        self.writer.append(row)

    def flush(self) -> None:
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()

    def checkpoint_state(self) -> dict:
        return {"rows": len(self.writer)}


class ParaviewFrames:
    """A ``.vtu`` frame of the material points every ``vtk_every`` steps (and
    the first and last), collected in ``points.pvd``."""

    checkpoint_name = "paraview_frames"

    def __init__(self, out: Path, vtk_every: int, resume=None):
        self.out = out
        self.frames = out / "frames"
        self.frames.mkdir(exist_ok=True)
        self.vtk_every = vtk_every
        self.last_step = -1
        #: Frames the collection named that were no longer there on restart: dropped from it.
        self.missing: list[str] = []
        path = out / "points.pvd"
        if resume is None or not path.exists():
            self.pvd = PvdSeries(path)
        else:
            self.pvd = PvdSeries.open_existing(path)
            t = resume.model.time
            keep = []
            for time, file in self.pvd.entries:
                step = _file_step(file, "points")
                if not (replayed(resume, step) if step is not None else time > t):
                    if (out / file).is_file():
                        keep.append((time, file))
                    else:
                        self.missing.append(file)
            self.pvd.entries = keep
            self.pvd.write()  # before the files go: the collection never names a missing frame
        if resume is not None:
            _remove_replayed(resume, self.frames, "points", "points_*.vtu")
            self.last_step = int(resume.restored_observers(self.checkpoint_name).get("last_step", -1))

    def checkpoint_state(self) -> dict:
        return {"last_step": self.last_step, "frames": len(self.pvd.entries)}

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
            "angular_velocity": pts["angular_velocity"],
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

    checkpoint_name = "contact_network"

    def __init__(self, out: Path, vtk_every: int, resume=None):
        self.dir = out / "contacts"
        self.dir.mkdir(exist_ok=True)
        self.vtk_every = vtk_every
        self.last_step = -1
        #: The contact files in ``contacts/``: those a restart keeps (counted again, so that files
        #: deleted before it are told once, by the restart's check), then every one written.
        self.files = 0
        if resume is not None:
            _remove_replayed(resume, self.dir, "contacts", "contacts_*.csv")
            self.last_step = int(resume.restored_observers(self.checkpoint_name).get("last_step", -1))
            self.files = len(contact_files(self.dir, resume.model.step_count))

    def checkpoint_state(self) -> dict:
        return {"last_step": self.last_step, "files": self.files}

    def __call__(self, sim, row: dict) -> None:
        step = row["step"]
        if frame_due(sim, step, self.vtk_every) and step != self.last_step:
            self.write(sim, step)

    def write(self, sim, step: int) -> None:
        pairs = contact_pairs(sim.model.contacts(), sim.model.grain_centers())
        rows = contact_rows(pairs, step, sim.model.time, [w.name for w in sim.scenario.walls])
        write_table_csv(self.dir / f"contacts_{step:08d}.csv", CONTACT_COLUMNS, rows)
        self.last_step = step
        self.files += 1


class Progress:
    """A progress line on stderr every ``every_seconds`` of wall time: step,
    time, Δt, Newton and contact iterations, the coordination number (and Φ
    in a box), the grains' push on each wall along its normal (−F·n, N/m),
    ETA (from the pace since the first line, so a restarted run estimates
    from its own part; "–" until there is a pace); before it, a line for each
    step retried since the last one, saying what failed. The fraction done is
    shown within [0, 100] % (0 where it is not a number), the ETA as "–" where it
    is not a finite number of seconds ahead (no pace yet, or a run going back),
    and a wall push below 1e-9 of the largest (the contact solver's round-off,
    such as 1e-251 N/m) as 0."""

    def __init__(self, every_seconds: float, stream=None):
        self.every = every_seconds
        self.stream = stream or sys.stderr
        self.start = wallclock.monotonic()
        self.start_done: float | None = None
        self.last = -float("inf")
        self.retries_told = 0

    def __call__(self, sim, row: dict) -> None:
        now = wallclock.monotonic()
        if now - self.last < self.every and not sim.finished():
            return
        self.last = now
        for step, dt, why in sim.retried[self.retries_told:]:
            print(f"retried step {step} at dt={dt:.1e}: {why}", file=self.stream)
        self.retries_told = len(sim.retried)
        done = sim.progress()
        done = min(max(done, 0.0), 1.0) if np.isfinite(done) else 0.0  # never a negative or NaN percentage
        if self.start_done is None:
            self.start_done = done
        elapsed = now - self.start
        eta = elapsed * (1 - done) / (done - self.start_done) if done > self.start_done else float("nan")
        eta_text = f"{eta:6.0f} s" if np.isfinite(eta) and eta >= 0 else "     – s"
        push = {w.name: -(row[f"{w.name}_wall_force_x"] * w.normal[0] + row[f"{w.name}_wall_force_y"] * w.normal[1])
                for w in sim.scenario.walls}  # fmt: skip
        floor = 1e-9 * max((abs(f) for f in push.values()), default=0.0)
        # + 0.0: no "-0"
        forces = " ".join(f"F_{name}={(f if abs(f) > floor else 0.0) + 0.0:.4g}" for name, f in push.items())
        percent = 100 * done + 0.0
        packing = f"  Z={row['coordination_number']:.2f}" + (f"  phi={row['phi']:.4f}" if np.isfinite(row["phi"]) else "")
        print(
            f"step {row['step']:>8d}  t={row['time']:.4e} s  dt={row['dt']:.1e}  newton={row['newton_iterations']}"
            f"  contact={row['contact_iterations']}{packing}  {forces} N/m  {percent:5.1f}%  ETA {eta_text}",
            file=self.stream,
            flush=True,
        )
