"""The time loop: build the native model from a scenario, step it until a
stop condition holds, and hand each output step to the observers.

Observers are callables ``observer(sim, row)`` called at every output row
(``output.every`` steps, plus the first and last, plus the last step done
when a run stops early); ``row`` is the dict of the series columns. The
built-in ones (:mod:`softgrain.observers`) write ``series.csv``, the ParaView
series, the contact network files and the progress line. An observer with a
``flush()`` method is flushed before every checkpoint, so that a checkpoint
never holds a state the outputs on disk have not reached; one with a
``checkpoint_name`` and ``checkpoint_state()`` has that state stored in the
checkpoint (see :mod:`softgrain.checkpoint`).

Distributed over MPI ranks (``Simulation(scenario, comm=MPI.COMM_WORLD)``,
:mod:`softgrain.parallel`), every rank runs the same loop and sees the same
rows; each rank calls its own observers (give the file writers to rank 0
only), an error in any rank's observers is raised on every rank, and only
rank 0 writes checkpoints.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import time as wallclock
from collections.abc import Iterator
from typing import Any, Callable, Iterable, NoReturn

import numpy as np

from .config import Scenario
from .errors import CheckpointError, NoProgress, ScenarioError, SoftgrainError, SolverError, StepTooLarge
from .measures import Measures
from .model import REPORT_COUNTS, ModelInterface, build_model
from .stability import svk_instability
from .stops import ProgressWatch, Stops
from .timestep import TimeStep

Observer = Callable[["Simulation", dict], None]


def overlap_hint(too_large: list[tuple[float, float]]) -> str:
    """What to say when the CFL rule failed a step at Δt falling by 4 or more (``too_large``:
    its attempts' (Δt, largest move)) and the move fell by less than half: a move that does not
    scale with Δt is the material's own overlap at the start of the step, pushed out within one
    step by the velocity Signorini condition (g + Δt v_n ≥ 0) at any Δt above the time a wave takes
    to cross a point (below it, over that time), and halving Δt does not remove it. "" otherwise."""
    if len(too_large) < 3 or too_large[0][0] < 4.0 * too_large[-1][0] or too_large[-1][1] < 0.5 * too_large[0][1]:
        return ""
    (dt0, move0), (dt1, move1) = too_large[0], too_large[-1]
    return (f"\nthe move does not shrink as Δt does ({move0:.4g} cells at Δt = {dt0:.4g} s, {move1:.4g} at {dt1:.4g} s): "
            "material points start the step overlapping a wall or another grain by about that much, which the "
            "contact pushes out within one step at steps longer than a wave takes to cross a point; check the "
            "initial positions, or allow the move "
            "with time.max_cell_fraction")  # fmt: skip


class Simulation:
    """One run of a validated scenario."""

    def __init__(self, scenario: Scenario, *, comm: Any = None):
        """``comm``: an mpi4py communicator (or a :class:`softgrain.parallel.MpiComm`) of more
        than one rank distributes the run over its ranks (every rank builds the Simulation, then
        runs it); None or a communicator of one rank runs it in this process."""
        self.scenario = scenario
        #: The :class:`~softgrain.parallel.MpiComm` of a distributed run (None: one process).
        self.parallel = None
        if comm is not None:
            from .parallel.comm import as_mpi_comm

            mpi = as_mpi_comm(comm)
            self.parallel = mpi if mpi.size > 1 else None
        native = self._build_model()
        pts = native.points()
        #: What the loop steps and reads: the native model, or distributed, a DistributedModel.
        self.model: ModelInterface
        if self.parallel is not None:
            from .parallel.distributed import DistributedModel

            self.model = DistributedModel(
                self._build_model, self.parallel, native=native, partition=scenario.solver.partition
            )
        else:
            self.model = native
        self.initial_positions = pts["x"]
        self.initial_mass = pts["mass"]
        #: Material points of each grain, as the scenario builds them.
        self.initial_points_per_grain = np.bincount(pts["grain_id"], minlength=len(scenario.grains))
        #: The series row and the box's measures (:mod:`softgrain.measures`).
        self.measures = Measures(scenario, self.model, pts)
        #: The series columns, in order.
        self.columns = self.measures.columns
        #: The box of the compaction measures (None without four axis-aligned walls).
        self.box = self.measures.box
        #: The adaptive Δt (:mod:`softgrain.timestep`).
        self.time_step = TimeStep.of(scenario.time)
        #: The stop conditions, measured on the model (:mod:`softgrain.stops`).
        self.stops = Stops(scenario, self.measures)
        #: The best progress so far, which stops a run that makes none (:class:`ProgressWatch`).
        self.progress_watch = ProgressWatch()
        #: The retried attempts of this process, as (step, Δt, the first line of the failure).
        self.retried: list[tuple[int, float, str]] = []
        #: (Δt, largest move in cells) of the attempts at the coming step that the CFL rule failed.
        self.too_large: list[tuple[float, float]] = []
        #: The last step's report (no step yet: zero counts and wall forces; restored: as much
        #: of it as a checkpoint keeps).
        self.last_report: dict = {**dict.fromkeys(REPORT_COUNTS, 0), "wall_forces": np.zeros((len(scenario.walls), 2))}
        #: The resolved scenario as TOML text (that of the checkpoint, once restored).
        self.scenario_toml = scenario.to_toml()
        #: Step of the last series row handed to the observers (-1: none yet).
        self.last_row_step = -1
        #: Wall-clock seconds spent stepping, over every part of a restarted run.
        self.wall_seconds = 0.0
        #: The signal that stopped the last :meth:`run` early (None: not stopped by a signal).
        self.stop_signal: int | None = None
        #: The checkpoint this simulation was restored from (None: it starts at t = 0).
        self.restored_from = None

    @property
    def is_root(self) -> bool:
        """Whether this process writes the files: rank 0 of a distributed run, or the only one."""
        return self.parallel is None or self.parallel.rank == 0

    def _build_model(self):
        """The native model of the whole scenario (:func:`softgrain.model.build_model`); with
        ``solver.threads = 0``, distributed, each rank takes its share of the node's cores."""
        threads = self.scenario.solver.threads
        if threads == 0 and self.parallel is not None:
            from .parallel.launcher import threads_per_rank

            threads = threads_per_rank()
        return build_model(self.scenario, threads)

    # -- checkpoints -------------------------------------------------------
    @classmethod
    def from_checkpoint(cls, path: str | os.PathLike, *, comm: Any = None) -> "Simulation":
        """The simulation of a checkpoint file, restored to its state (CheckpointError if the
        file is unreadable or does not match the model its scenario builds). ``comm``: as for
        the constructor; every rank reads the file (it holds the global state, whatever the
        number of ranks that wrote it), and none communicates before the first step."""
        from .checkpoint import read_checkpoint

        ck = read_checkpoint(path)
        try:
            sim = cls(ck.scenario, comm=comm)
        except ScenarioError as e:
            raise CheckpointError(
                f"checkpoint {ck.path}: its scenario does not build a model: {e.one_line()}"
            ) from None
        sim.restore(ck)
        return sim

    def restore(self, ck) -> None:
        """Restore a :class:`~softgrain.checkpoint.Checkpoint` onto this simulation, or raise
        CheckpointError naming the first difference between the model the checkpoint holds and
        the one this scenario builds (grains, point counts, initial positions, masses).

        :meth:`from_checkpoint` builds the simulation from the checkpoint's own scenario. Called
        on a simulation of another scenario that builds the same points (other solver settings,
        a smaller ``time.dt`` after a failed step), it continues with that scenario: the run is
        then no longer the one of the checkpoint."""
        where = f"checkpoint {ck.path} does not match the model its scenario builds"
        built = self.initial_points_per_grain
        grain = np.repeat(np.arange(len(built)), built)
        counts = np.asarray(ck.state["points_per_grain"], dtype=np.int64)
        if len(counts) != len(built):
            grains = lambda n: f"{n} grain" + ("" if n == 1 else "s")  # noqa: E731
            raise CheckpointError(
                f"{where}: the checkpoint holds {grains(len(counts))}, the scenario builds {grains(len(built))}"
            )
        for g, (a, b) in enumerate(zip(counts, built)):
            if a != b:
                raise CheckpointError(
                    f"{where}: grain[{g}] has {a} material points in the checkpoint, {b} from the scenario"
                )
        for name, ours, theirs, unit in (
            ("initial positions", self.initial_positions, ck.initial_positions, " m"),
            ("masses", self.initial_mass, ck.mass, " kg/m"),
        ):
            if not np.array_equal(ours, theirs):
                diff = np.abs(np.asarray(ours) - np.asarray(theirs)).reshape(len(grain), -1).max(axis=1)
                g = int(np.argmax(diff > 0))
                raise CheckpointError(
                    f"{where}: the {name} of grain[{g}]'s points differ, by up to {diff[grain == g].max():.3g}{unit}"
                )
        try:
            self.model.restore(ck.state)
        except ValueError as e:
            raise CheckpointError(f"{where}: {e}") from None
        self.last_report = dict(ck.last_report)
        self.last_row_step = ck.last_row_step
        self.wall_seconds = ck.wall_seconds
        if ck.time_step is not None:
            if ck.scenario.time == self.scenario.time:
                self.time_step.restore(ck.time_step)
            else:  # other [time] settings: Δt starts afresh from them; the count of retries goes on
                self.time_step.retries = int(ck.time_step["retries"])
        if ck.progress_watch is not None and (ck.scenario.stop, ck.scenario.time.end) == (
            self.scenario.stop, self.scenario.time.end
        ):  # the same stop conditions: their best so far goes on
            self.progress_watch.restore(ck.progress_watch)
        if ck.scenario == self.scenario:
            self.scenario_toml = ck.scenario_toml  # the same text, comments included
        self.restored_from = ck

    def restored_observers(self, name: str) -> dict:
        """The state the observer called ``name`` left in the checkpoint restored (``{}`` if none)."""
        return dict(self.restored_from.observers.get(name, {})) if self.restored_from is not None else {}

    def save_checkpoint(self, path: str | os.PathLike, observers: Iterable = ()) -> None:
        """Flush the observers, then write the checkpoint of the current state to ``path``
        (atomically: a crash while writing keeps the previous checkpoint). Distributed: every
        rank calls it (the state is gathered), rank 0 writes the file."""
        from .checkpoint import write_checkpoint

        observers = list(observers)
        self.model.state()  # distributed: the collective gather, before anything can fail on one rank

        def flush_and_write() -> None:
            for obs in observers:
                flush = getattr(obs, "flush", None)
                if flush is not None:
                    flush()
            if self.is_root:
                write_checkpoint(path, self, observers)

        self.collectively(flush_and_write)

    def collectively(self, action: Callable[[], None]) -> None:
        """Run ``action`` (this rank's outputs); distributed, an error on any rank is raised
        on every rank, so that every rank goes on the same way."""
        if self.parallel is None:
            action()
            return
        error = None
        try:
            action()
        except (SoftgrainError, OSError) as e:
            error = e
        self.parallel.agree(error)

    def is_output_step(self, step: int) -> bool:
        """Whether ``step`` gets a series row in a run that has not finished there
        (every ``output.every`` steps, from 0)."""
        return step % self.scenario.output.every == 0

    # -- what the loop and the observers read ------------------------------
    def wall_points(self, t: float) -> np.ndarray:
        """Each wall's point at time t (m), as the core moves it (`Wall::point_at`)."""
        return self.model.wall_points(t)

    def phi(self) -> float:
        """Packing fraction Φ = V_S/V of the box now (NaN without a box)."""
        return self.measures.phi()

    def row(self) -> dict:
        """The series row of the current state (:meth:`Measures.row`)."""
        return self.measures.row(self.last_report, self.time_step)

    def finished(self) -> bool:
        """Whether one of the scenario's stop conditions holds (:mod:`softgrain.stops`)."""
        return self.stops.finished(self.time_step.last)

    def measured(self, column: str) -> float:
        """The current value of the series column a stop condition reads."""
        return self.stops.measured(column)

    def fractions(self) -> list[float]:
        """The fraction done towards each stop condition (:meth:`Stops.fractions`)."""
        return self.stops.fractions()

    def progress(self) -> float:
        """Fraction of the run done, by the nearest stop condition, within [0, 1]."""
        return self.stops.progress()

    def coming(self) -> bool:
        """Whether the walls' prescribed motion alone brings a stop condition about (:meth:`Stops.coming`)."""
        return self.stops.coming()

    def next_dt(self) -> float:
        """Δt of the next attempt: the adaptive one, cut to land on the nearest stop condition."""
        return self.stops.landing_dt(self.time_step.attempt)

    # -- the loop ----------------------------------------------------------
    def run(
        self,
        observers: Iterable[Observer] = (),
        *,
        checkpoint: str | os.PathLike | None = None,
        stop: "StopRequest | None" = None,
        stop_after_steps: int | None = None,
        resume: bool = False,
    ) -> bool:
        """Steps until a stop condition holds; observers see every output row. Returns True
        when the run got to its end, False when it stopped early (``stop``, ``stop_after_steps``).

        ``checkpoint``: a file written every ``output.checkpoint_every`` steps, at the end, when
        the run stops early and when a step fails (then with the last good state).
        ``stop``: a :class:`StopRequest`; once it is set (by a signal, see
        :func:`stop_on_signals`) the run stops after the current step: the observers get the
        row of that step, the checkpoint is written, and :attr:`stop_signal` says which signal
        (distributed: the ranks agree on it before every step, so a request on any rank stops
        every rank after the same step).
        ``stop_after_steps``: stop the same way after that many steps of this call (tests).
        ``resume``: continue a restored run; its row at the current step was handed out before,
        so the first row comes after the next step.

        A failing step raises :class:`SolverError` naming the step and time; the model keeps
        the last good state, the observers get its row and the checkpoint holds it. A run that
        makes no progress towards any stop condition (:class:`~softgrain.stops.ProgressWatch`)
        raises :class:`NoProgress` the same way, after the step that shows it.
        """
        observers = list(observers)
        every = self.scenario.output.every
        checkpoint_every = self.scenario.output.checkpoint_every
        self.stop_signal = None

        def notify() -> None:
            row = self.row()  # distributed: gathers the points and contacts (the observers' reads)
            self.collectively(lambda: [obs(self, row) for obs in observers])
            self.last_row_step = self.model.step_count

        def save() -> None:
            if checkpoint is not None:
                self.save_checkpoint(checkpoint, observers)

        def stop_outputs() -> None:
            if self.last_row_step != self.model.step_count:
                notify()
            if checkpoint is not None:
                save()  # flushes the observers first
            else:
                self.collectively(lambda: [getattr(obs, "flush", lambda: None)() for obs in observers])

        if not resume:
            notify()
        elif not self.is_output_step(self.model.step_count):
            # A row at this step was the stop row of the interrupted part; the writers that
            # continue its outputs drop it (observers.replayed), so it is handed out again if
            # this part stops here too.
            self.last_row_step = min(self.last_row_step, self.model.step_count // every * every)
        self.watch_progress()
        taken = 0
        while not self.finished():
            signum = stop.signum if stop is not None else None
            if self.parallel is not None:
                signum = self.parallel.agree_signal(signum)  # a signal on any rank stops them all here
            signalled = signum is not None
            if signalled or (stop_after_steps is not None and taken >= stop_after_steps):
                self.stop_signal = signum
                stop_outputs()
                return False
            started = wallclock.perf_counter()
            dt = self.next_dt()
            try:
                self.stops.check_box_ahead(dt)
            except SolverError as e:
                self._fail(e, checkpoint, stop_outputs, dt)
            try:
                self.model.set_dt(dt, give_up_on_stall=self.time_step.can_retry(dt))
                self.last_report = self.model.step()
            except SolverError as e:
                self.wall_seconds += wallclock.perf_counter() - started
                if isinstance(e, StepTooLarge):
                    self.too_large.append((dt, e.largest_move))
                if self.time_step.failed(dt):
                    self.retried.append((self.model.step_count + 1, dt, str(e).splitlines()[0]))
                    continue
                self._fail(e, checkpoint, stop_outputs, dt, in_solver=True)
            self.time_step.succeeded(dt, self.last_report["largest_move"], self.last_report["stable_dt"])
            self.too_large.clear()
            self.wall_seconds += wallclock.perf_counter() - started
            taken += 1
            step = self.model.step_count
            if step % every == 0 or self.finished():
                notify()
            if self.watch_progress():
                self._no_progress(checkpoint, stop_outputs)
            if checkpoint_every > 0 and step % checkpoint_every == 0 and not self.finished():
                save()
        save()
        return True

    def watch_progress(self) -> bool:
        """Take this step's progress into :attr:`progress_watch`; whether the run makes no
        progress and never will (the rule: :class:`~softgrain.stops.ProgressWatch`)."""
        step, t = self.model.step_count, self.model.time
        self.progress_watch.update(step, t, self.stops.best_fraction())
        return self.progress_watch.stalled(step, t) and not self.finished() and not self.coming()

    def _no_progress(self, checkpoint, stop_outputs: Callable[[], None]) -> NoReturn:
        """Raise :class:`NoProgress` for a run that makes none, after writing the outputs (and
        checkpoint) of its last step: each stop condition, its present value, its fraction done,
        and the stretch without progress."""
        watch, step, t = self.progress_watch, self.model.step_count, self.model.time
        now = self.stops.now_text()
        best = f"{100 * watch.best:.3g} %" if math.isfinite(watch.best) else "nothing"
        several = len(self.stops.conditions) > 1
        since = f"{step - watch.step:,} steps ({t - watch.time:.6g} s)"
        message = (
            f"the run makes no progress towards its stop condition{'s' * several}: {now}; the most done, {best}, was "
            f"at step {watch.step} (t = {watch.time:.6g} s), and the {since} since have done no better; the walls' "
            f"motion never brings {'any of them' if several else 'it'} about, so the run would never end: change the "
            "walls' velocities or the stop condition"
        )
        message += self._write_last(stop_outputs, checkpoint, f"the last step ({step})",
                                    f"the outputs and the state of its last step (step {step}, t = {t:.6g} s) are in")  # fmt: skip
        raise NoProgress(message)

    def _fail(
        self, error: SolverError, checkpoint, stop_outputs: Callable[[], None], dt: float, in_solver: bool = False
    ) -> NoReturn:
        """Raise the SolverError of a failed step that is not retried (of the failure's own
        class, :mod:`softgrain.errors`), after writing the outputs (and checkpoint) of the last
        good state. ``dt``: the Δt the step failed at;
        ``in_solver``: the solver failed it, at the smallest Δt the retries allow."""
        good, t = self.model.step_count, self.model.time
        message = f"step {good + 1} (t = {t:.6g} to {t + dt:.6g} s) failed: {error}"
        if in_solver and dt < self.time_step.largest:
            message += (f"\n(at Δt = {dt:.4g} s, after {self.time_step.retries} retries in the run; "
                        f"half of it is below time.dt_min = {self.time_step.smallest:.4g} s)")  # fmt: skip
        if isinstance(error, StepTooLarge):
            message += overlap_hint(self.too_large)
        if in_solver:
            try:
                unstable = svk_instability(self.scenario, self.model.points)
            except Exception as again:  # the diagnosis must not hide the failure it explains
                unstable = f"(the points could not be checked for Saint-Venant–Kirchhoff's instability: {again})"
            if unstable:
                message += "\n" + unstable
        message += self._write_last(stop_outputs, checkpoint, f"the last good step ({good})",
                                    f"the last good state (step {good}, t = {t:.6g} s) is in")  # fmt: skip
        failure = type(error)(message)
        failure.__dict__.update(error.__dict__)  # what the error carries (StepTooLarge's move and limit)
        raise failure from None

    @staticmethod
    def _write_last(stop_outputs: Callable[[], None], checkpoint, step: str, state_is: str) -> str:
        """Write the outputs of the state a run ends in; the line its message gains: where the
        checkpoint is (after ``state_is``), or that writing them (of ``step``) failed too."""
        try:
            stop_outputs()
        except (SoftgrainError, OSError) as again:
            return f"\nwriting the outputs of {step} failed too: {again}"
        return f"\n{state_is} {checkpoint}" if checkpoint is not None else ""


class StopRequest:
    """Asks :meth:`Simulation.run` to stop after the current step: set :attr:`signum`
    (by hand, or by the handlers of :func:`stop_on_signals`)."""

    def __init__(self) -> None:
        #: The signal that asked to stop (None: not asked).
        self.signum: int | None = None
        #: A second signal, which stopped the run at once (KeyboardInterrupt).
        self.again: int | None = None

    def request(self, signum: int = signal.SIGINT) -> None:
        self.signum = signum


@contextlib.contextmanager
def stop_on_signals(signums: Iterable[int] = (signal.SIGINT, signal.SIGTERM)) -> Iterator[StopRequest]:
    """While active, SIGINT and SIGTERM set the yielded :class:`StopRequest` instead of
    ending the process, so the run stops cleanly after its current step; a second signal
    raises KeyboardInterrupt at once (outputs stay valid: every file is written atomically).
    The previous handlers come back on exit. Outside the main thread (where Python allows no
    handlers) nothing is installed."""
    request = StopRequest()

    def handler(signum: int, _frame: object) -> None:
        if request.signum is not None:
            request.again = signum
            raise KeyboardInterrupt(f"second signal {signal.Signals(signum).name}")
        request.signum = signum

    previous: dict[int, object] = {}
    try:
        for s in signums:
            previous[s] = signal.signal(s, handler)
    except ValueError:  # not the main thread
        pass
    try:
        yield request
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def run(scenario: Scenario, observers: Iterable[Observer] = ()) -> dict[str, np.ndarray]:
    """Runs a scenario in memory; returns the series as arrays (notebook use)."""
    rows: list[dict] = []
    sim = Simulation(scenario)
    sim.run([lambda _s, row: rows.append(row), *observers])
    return {c: np.array([r[c] for r in rows]) for c in sim.columns}
