"""The distributed model: :class:`DistributedModel`, the native model of the whole scenario
partitioned over the ranks of an :class:`~softgrain.parallel.comm.MpiComm` (the partition from
:mod:`softgrain.balance`), whose answers (points, contacts, grain volumes, state) are the global
ones, gathered from the owners and merged into the order of the run on one process; the
collective step, which fails on every rank alike."""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from .. import _native, errors
from ..balance import balance, bisection, imbalance
from ..errors import OtherRankFailed, SoftgrainError, SolverError
from .comm import MpiComm


class DistributionError(SoftgrainError):
    """A run that cannot be distributed over this many processes."""


#: The column of a contact record (``state()["contacts"]``) that names its grain α: every rank's
#: records come in (α, β, node) order and each α is one rank's, so a stable sort on it merges them.
ALPHA = _native.contact_fields().index("alpha")


class DistributedModel:
    """A native model distributed over the ranks of ``comm``, with global answers: a
    :class:`softgrain.model.ModelInterface`, as the native model of one process is.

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

    def wall_points(self, t: float) -> np.ndarray:
        return self.native.wall_points(t)

    # -- the step ----------------------------------------------------------
    def set_dt(self, dt: float, give_up_on_stall: bool = False) -> None:
        """The Δt of the next steps (the native model's ``set_dt``; no communication)."""
        self.native.set_dt(dt, give_up_on_stall=give_up_on_stall)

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
        """Gather the points, the contacts, the grain volumes and the grain centres of every rank
        (one allgather)."""
        if "points" in self._cache:
            return
        n = self.native
        parts = self.comm.gather_objects((n.points(), n.contacts(), n.grain_volumes(), n.grain_centers()))
        self._cache["points"] = _merge_by_key([p for p, _, _, _ in parts], "grain_id")
        self._cache["contacts"] = _merge_by_key([c for _, c, _, _ in parts], "alpha")
        self._cache["volumes"] = self._from_owners([v for _, _, v, _ in parts])
        self._cache["centers"] = np.array([parts[r][3][g] for g, r in enumerate(self.owner)]).reshape(-1, 2)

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

    def grain_centers(self) -> np.ndarray:
        """Each grain's centre of mass (n, 2) m, from its owner (`Grain::center`)."""
        if not self.partitioned:
            return self.native.grain_centers()
        self._fetch()
        return self._cache["centers"].copy()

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
