"""MPI distribution of a run (``mpiexec -n N softgrain run ...``).

Grains are owned whole by one rank each, distributed by
:func:`softgrain.balance.balance` (the paper's largest-first greedy, §5.2,
then pairwise exchanges) on a weight that tracks their real cost: their
number of material points. Every rank builds the whole model from the
scenario, restores the checkpoint onto it when continuing a run, then keeps
the material points of its own grains only (``Model.set_partition``, at the
first step). One step is then a collective call of the native core
(``Model.step(comm)``): only contact-node data and contact forces cross
ranks, through :class:`MpiComm`.

Every rank runs the same time loop (:meth:`softgrain.simulation.Simulation.run`)
with the same control flow: :class:`DistributedModel` answers every question
the loop asks (points, contacts, grain volume, state) with the *global*
answer, gathered from the owners and identical on every rank, bit for bit
the answer of the same run on one process; a step that fails fails on every
rank with the same message; a stop signal seen by any rank stops every rank
after the same step. Only rank 0 writes files.

mpi4py is imported only when a run is distributed: a serial run needs neither
it nor an MPI library.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields
from typing import Any, Callable

import numpy as np

from .balance import balance, bisection, imbalance
from . import _native, errors
from .errors import OtherRankFailed, SoftgrainError, SolverError


class DistributionError(SoftgrainError):
    """A run that cannot be distributed over this many processes."""

#: Environment variables that say how many processes an MPI launcher started (MPICH's hydra and
#: other PMI launchers; Open MPI), read before mpi4py is imported.
SIZE_VARIABLES = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE")
RANK_VARIABLES = ("PMI_RANK", "OMPI_COMM_WORLD_RANK")
#: How many of them share this node (hydra; Open MPI).
LOCAL_SIZE_VARIABLES = ("MPI_LOCALNRANKS", "OMPI_COMM_WORLD_LOCAL_SIZE")

_TAG = 7  # every point-to-point message of a step; MPI keeps them in order per source
#: The column of a contact record (``state()["contacts"]``) that names its grain α: every rank's
#: records come in (α, β, node) order and each α is one rank's, so a stable sort on it merges them.
ALPHA = _native.contact_fields().index("alpha")

#: MPICH waits for messages by polling without pause, which is right with a core per process
#: but starves the computing processes of an oversubscribed node (3 processes on 2 cores:
#: a run 6 times slower). There, progress polling is throttled (usleep(1) after 64 polls
#: without progress) unless these are set already. Open MPI yields by itself when
#: oversubscribed.
OVERSUBSCRIBED_MPICH = {
    "MPIR_CVAR_CH4_PROGRESS_THROTTLE": "1",
    "MPIR_CVAR_CH4_PROGRESS_THROTTLE_NO_PROGRESS_COUNT": "64",
}


def _env_int(names: tuple[str, ...]) -> int | None:
    for name in names:
        value = os.environ.get(name, "").strip()
        if value.isdigit():
            return int(value)
    return None


def launched_size() -> int:
    """How many processes the MPI launcher started (1 outside mpiexec), from the environment:
    no import of mpi4py."""
    return _env_int(SIZE_VARIABLES) or 1


def launched_rank() -> int:
    """This process's rank according to the launcher's environment (0 outside mpiexec)."""
    return _env_int(RANK_VARIABLES) or 0


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _local_ranks() -> int:
    return _env_int(LOCAL_SIZE_VARIABLES) or launched_size()


def threads_per_rank() -> int:
    """Worker threads for a rank when the scenario says 0 (all cores): the cores shared out
    between the ranks on this node, at least 1."""
    return max(1, _cores() // max(1, _local_ranks()))


def oversubscribed() -> bool:
    """Whether this node runs more processes of the launch than it has cores."""
    return _local_ranks() > _cores()


def _mpi() -> Any:
    """mpi4py's MPI module (initialises MPI on first import: see OVERSUBSCRIBED_MPICH)."""
    if oversubscribed():
        for key, value in OVERSUBSCRIBED_MPICH.items():
            os.environ.setdefault(key, value)
    from mpi4py import MPI

    return MPI


@dataclass
class Traffic:
    """Messages and bytes sent and received by one rank (an allgather counts as size − 1
    messages each way), and how they split between the point-to-point exchanges and the
    allgathers."""

    messages_sent: int = 0
    bytes_sent: int = 0
    messages_received: int = 0
    bytes_received: int = 0
    exchange_calls: int = 0
    exchange_messages: int = 0  # sent + received
    exchange_bytes: int = 0  # sent + received
    allgather_calls: int = 0
    allgather_bytes_received: int = 0

    def add(self, other: "Traffic") -> None:
        for f in fields(self):
            setattr(self, f.name, getattr(self, f.name) + getattr(other, f.name))

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class MpiComm:
    """The communicator the native step calls (``exchange``, ``allgather``), with counters.

    ``world`` (default ``MPI.COMM_WORLD``) is duplicated twice, at the first collective use
    (:meth:`start`): one communicator for the step's traffic, one for the gathers of
    :class:`DistributedModel`, so neither can match the other's messages nor a user's.
    :attr:`step` counts this rank's traffic in the current (or last) step, :attr:`total` that of
    every step so far, :attr:`gathers` that of the gathers (outputs, checkpoints, agreement).
    """

    def __init__(self, world: Any = None):
        self.MPI = _mpi()
        self.world = world if world is not None else self.MPI.COMM_WORLD
        self.rank: int = self.world.Get_rank()
        self.size: int = self.world.Get_size()
        self._step_comm: Any = None
        self._gather_comm: Any = None
        self.step = Traffic()
        self.total = Traffic()
        self.gathers = Traffic()

    # -- set-up ----------------------------------------------------------
    def start(self) -> None:
        """Duplicate the communicators (collective: every rank calls it, at the same point)."""
        if self._step_comm is None:
            self._step_comm = self.world.Dup()
            self._gather_comm = self.world.Dup()

    @property
    def comm(self) -> Any:
        self.start()
        return self._step_comm

    def begin_step(self) -> None:
        self.step = Traffic()

    def end_step(self) -> None:
        self.total.add(self.step)

    # -- what the native step calls ----------------------------------------
    def exchange(self, send_to: list[int], payloads: list[bytes], recv_from: list[int]) -> list[bytes]:
        """Send ``payloads[i]`` to rank ``send_to[i]`` and return the message of each rank of
        ``recv_from``, in that order (nonblocking sends, then blocking receives in order: every
        send is posted before any receive waits, so matching lists cannot deadlock)."""
        MPI, comm = self.MPI, self.comm
        if len(send_to) != len(payloads):
            raise ValueError(f"exchange: {len(send_to)} destinations for {len(payloads)} payloads")
        kept = [bytes(p) for p in payloads]  # alive until the sends complete
        requests = [comm.Isend([p, MPI.BYTE], dest=int(d), tag=_TAG) for d, p in zip(send_to, kept)]
        received = []
        status = MPI.Status()
        for source in recv_from:
            message = comm.Mprobe(source=int(source), tag=_TAG, status=status)
            buf = bytearray(status.Get_count(MPI.BYTE))
            message.Recv([buf, MPI.BYTE])
            received.append(bytes(buf))
        MPI.Request.Waitall(requests)
        t = self.step
        sent, got = sum(len(p) for p in kept), sum(len(r) for r in received)
        t.messages_sent += len(kept)
        t.bytes_sent += sent
        t.messages_received += len(received)
        t.bytes_received += got
        t.exchange_calls += 1
        t.exchange_messages += len(kept) + len(received)
        t.exchange_bytes += sent + got
        return received

    def allgather(self, payload: bytes) -> list[bytes]:
        """Every rank's payload, by rank (counted as size − 1 messages each way)."""
        out = self.comm.allgather(bytes(payload))
        self._count_allgather(self.step, len(payload), out)
        return out

    def _count_allgather(self, t: Traffic, own: int, out: list) -> None:
        others, got = self.size - 1, sum(len(o) for o in out) - own
        t.messages_sent += others
        t.bytes_sent += others * own
        t.messages_received += others
        t.bytes_received += got
        t.allgather_calls += 1
        t.allgather_bytes_received += got

    # -- gathers of the time loop ------------------------------------------
    def gather_objects(self, obj: Any) -> list[Any]:
        """Every rank's ``obj`` (pickled), by rank: the gathers of outputs and agreements."""
        self.start()
        out = self._gather_comm.allgather(obj)
        t = self.gathers
        t.messages_sent += self.size - 1
        t.messages_received += self.size - 1
        return out

    def agree_signal(self, signum: int | None) -> int | None:
        """The stop signal every rank acts on: that of the lowest rank that got one (None: none
        did). Called once per step, before deciding to stop."""
        flags = self.gather_objects(int(signum or 0).to_bytes(1, "little"))
        got = [f[0] for f in flags if f[0]]
        return got[0] if got else None

    def agree(self, error: BaseException | None) -> None:
        """Make an outcome collective: if any rank got ``error``, every rank raises it (that of
        the lowest rank; the others raise an exception of the same class and message)."""
        from . import errors

        mine = None if error is None else (type(error).__name__, str(error))
        outcomes = self.gather_objects(mine)
        for rank, outcome in enumerate(outcomes):
            if outcome is None:
                continue
            if rank == self.rank and error is not None:
                raise error
            name, message = outcome
            cls = getattr(errors, name, None)
            if not (isinstance(cls, type) and issubclass(cls, errors.SoftgrainError)) or cls is errors.ScenarioError:
                cls = errors.OutputError
            raise cls(message)

    def abort(self, code: int) -> None:
        """End every process of the run at once (a second signal, an unexpected error)."""
        self.world.Abort(code)


def as_mpi_comm(comm: Any) -> MpiComm:
    """An :class:`MpiComm` for ``comm``: an MpiComm, or an mpi4py communicator."""
    return comm if isinstance(comm, MpiComm) else MpiComm(comm)


class DistributedModel:
    """A native model distributed over the ranks of ``comm``, seen through the interface of the
    native model, with global answers.

    ``build()`` builds the native model of the whole scenario (every grain, configured);
    ``native``: one already built. ``partition`` (the scenario's ``solver.partition``):
    ``"greedy"``, :func:`softgrain.balance.balance` (the paper's largest-first, then exchanges),
    or ``"bisection"``, :func:`softgrain.balance.bisection` of the grains' centres of mass, both
    weighted by the grains' material points. The partition (``owner[g]``, the rank of grain g) is
    computed at its first use, identically on every rank from the state then (the restored
    one, when continuing a run), and applied at the first step: until then every rank holds
    the whole model and answers every question locally — building a model and restoring a
    checkpoint onto it need no communication, so rank 0 can check a run before the others
    start. From the first step on, :meth:`points`, :meth:`contacts`, :meth:`state`,
    :meth:`grain_volumes` and :meth:`grain_volume` are collective (every rank must call them,
    in the same order); their answers are kept until the state changes, so calling them again
    (rank 0's observers do) costs nothing and needs no other rank.
    """

    def __init__(self, build: Callable[[], Any], comm: MpiComm, native: Any = None, partition: str = "greedy"):
        if partition not in ("greedy", "bisection"):
            raise ValueError(f"unknown partition {partition!r}: 'greedy' or 'bisection'")
        self._build = build
        self.native = native if native is not None else build()
        self.comm = comm
        #: Material points of each grain: the weight of the balance.
        self.points_per_grain = np.asarray(self.native.state()["points_per_grain"], dtype=np.int64)
        n = len(self.points_per_grain)
        if comm.size > n:
            raise DistributionError(
                f"{comm.size} processes for {n} grain{'s' if n != 1 else ''}: every process owns at least one "
                f"whole grain; run on at most {n} process{'es' if n != 1 else ''}"
            )
        self.partition = partition
        self._owner: np.ndarray | None = None
        self.partitioned = False
        self._cache: dict[str, Any] = {}

    @property
    def owner(self) -> np.ndarray:
        """The rank owning each grain. Every rank owns one at least: the greedy gives the P
        largest grains to P different ranks and no exchange leaves a rank empty; the bisection
        leaves a grain per rank."""
        if self._owner is None:
            w, size = self.points_per_grain, self.comm.size
            if self.partition == "bisection":
                pts = self.native.points()  # the whole model: the partition is not applied yet
                g, m = pts["grain_id"], pts["mass"]
                mass = np.bincount(g, weights=m, minlength=len(w))
                moments = [np.bincount(g, weights=m * pts["x"][:, k], minlength=len(w)) for k in range(2)]
                centres = np.stack(moments, axis=1) / mass[:, None]
                self._owner = bisection(centres, w, size)
            else:
                self._owner = balance(w, size)
        return self._owner

    # -- the partition ---------------------------------------------------
    def describe(self) -> str:
        """One line: ranks, grains and points per rank, imbalance of the points."""
        size = self.comm.size
        grains = np.bincount(self.owner, minlength=size).tolist()
        points = np.bincount(self.owner, weights=self.points_per_grain, minlength=size).astype(np.int64).tolist()
        imb = imbalance(self.points_per_grain, self.owner, size)
        return (
            f"MPI: {size} ranks ({self.partition} partition), grains per rank {grains}, points per rank {points}, "
            f"imbalance {100 * imb:.1f} % (max/mean - 1 of the points)"
        )

    def _partition(self) -> None:
        if not self.partitioned:
            self.native.set_partition(self.owner.tolist(), self.comm.rank)
            self.partitioned = True
            self._cache.clear()

    # -- what does not change with the partition -------------------------
    @property
    def time(self) -> float:
        return self.native.time

    @property
    def step_count(self) -> int:
        return self.native.step_count

    @property
    def n_grains(self) -> int:
        return self.native.n_grains

    def wall_displacements(self) -> list[float]:
        return self.native.wall_displacements()

    def __getattr__(self, name: str) -> Any:  # configure, time_explicit_update, ...
        if name == "native":
            raise AttributeError(name)
        return getattr(self.native, name)

    # -- the step ----------------------------------------------------------
    def step(self) -> dict:
        """One collective step. A failure on any rank raises SolverError on every rank, with the
        message(s) of the rank(s) that failed."""
        comm = self.comm
        comm.start()
        self._partition()
        self._cache.clear()
        comm.begin_step()
        failure = None
        try:
            report = self.native.step(comm)
        except SolverError as e:
            failure = e
        finally:
            comm.end_step()
        if failure is not None:
            failures = comm.gather_objects((type(failure).__name__, str(failure)))
            real = [(kind, message) for kind, message in failures if kind != OtherRankFailed.__name__]
            if not real:
                raise failure
            raise getattr(errors, real[0][0])("\n".join(dict.fromkeys(message for _, message in real)))
        return report

    def restore(self, state: dict) -> None:
        """Restore a global state (``state()`` of any run of this scenario, on any number of
        ranks): onto the whole model, rebuilt if it was partitioned; the partition follows at
        the next step. No communication."""
        if self.partitioned:
            self.native = self._build()
            self.partitioned = False
        self._cache.clear()
        self.native.restore(state)

    # -- global answers ----------------------------------------------------
    def _fetch(self) -> None:
        """Gather the points, the contacts and the grain volumes of every rank (one allgather)."""
        if "points" in self._cache:
            return
        n = self.native
        parts = self.comm.gather_objects((n.points(), n.contacts(), n.grain_volumes()))
        self._cache["points"] = _merge_by_key([p for p, _, _ in parts], "grain_id")
        self._cache["contacts"] = _merge_by_key([c for _, c, _ in parts], "alpha")
        self._cache["volumes"] = self._from_owners([v for _, _, v in parts])

    def _from_owners(self, per_rank: list[list[float]]) -> list[float]:
        return [float(per_rank[r][g]) for g, r in enumerate(self.owner)]

    def points(self) -> dict:
        """Every material point of every grain, grain by grain (as the native model's)."""
        if not self.partitioned:
            return self.native.points()
        self._fetch()
        return dict(self._cache["points"])

    def contacts(self) -> dict:
        """The last step's contact nodes with f_n > 0, ordered by (α, β, node) as the native
        model's: each rank gives those of its grains α in that order, so a stable sort by α
        of their concatenation is the order of the whole model."""
        if not self.partitioned:
            return self.native.contacts()
        self._fetch()
        return dict(self._cache["contacts"])

    def grain_volumes(self) -> list[float]:
        """The current volume Σ J V⁰ of each grain (m² per unit thickness)."""
        if not self.partitioned:
            return list(self.native.grain_volumes())
        if "volumes" not in self._cache:
            self._cache["volumes"] = self._from_owners(self.comm.gather_objects(list(self.native.grain_volumes())))
        return list(self._cache["volumes"])

    def grain_volume(self) -> float:
        """Σ of the grains' volumes in grain order, one addition after the other: the sum the
        native model computes over all its grains in a run on one process, to the bit."""
        if not self.partitioned:
            return self.native.grain_volume()
        total = 0.0
        for v in self.grain_volumes():  # not sum(): Python >= 3.12 compensates float sums
            total += v
        return total

    def state(self) -> dict:
        """The global state (what :meth:`restore` takes), as the native model of the whole run
        gives it: points grain by grain, contacts in (α, β, node) order."""
        if not self.partitioned:
            return self.native.state()
        if "state" not in self._cache:
            self._cache["state"] = _merge_states(self.comm.gather_objects(self.native.state()), len(self.owner))
        return dict(self._cache["state"])


def _merge_by_key(parts: list[dict], key: str) -> dict:
    """Concatenate every rank's arrays (rank order) and sort them stably by ``key``: each key
    value (a grain) comes from one rank only, in that rank's order."""
    merged = {name: np.concatenate([np.asarray(p[name]) for p in parts]) for name in parts[0]}
    order = np.argsort(merged[key], kind="stable")
    return {name: a[order] for name, a in merged.items()}


def _merge_states(parts: list[dict], n_grains: int) -> dict:
    counts = np.zeros(n_grains, dtype=np.int64)
    grain_of_point = []
    for p in parts:
        c = np.asarray(p["points_per_grain"], dtype=np.int64)
        if np.any((counts > 0) & (c > 0)):
            raise RuntimeError("two ranks hold material points of the same grain")
        counts += c
        grain_of_point.append(np.repeat(np.arange(n_grains), c))
    order = np.argsort(np.concatenate(grain_of_point), kind="stable")

    def points(name: str, shape: tuple[int, ...]) -> np.ndarray:
        return np.concatenate([np.asarray(p[name]).reshape(-1, *shape) for p in parts])[order]

    contacts = np.concatenate([np.asarray(p["contacts"]) for p in parts])
    first = parts[0]
    return {
        "time": first["time"],
        "step": first["step"],
        "points_per_grain": counts,
        "x": points("x", (2,)).ravel(),
        "v": points("v", (2,)).ravel(),
        "B": points("B", (2, 2)).ravel(),
        "F": points("F", (3, 3)),
        "contacts": contacts[np.argsort(contacts[:, ALPHA], kind="stable")] if len(contacts) else contacts,
    }
