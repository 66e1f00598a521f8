"""The MPI launcher's environment: how a process learns, before mpi4py is imported, that an
MPI launcher (``mpiexec``) started it, how many processes it started and how many share this
node; the worker threads a rank gets; and the import of mpi4py with the polling settings of an
oversubscribed node."""

from __future__ import annotations

import os
from typing import Any

#: Environment variables that say how many processes an MPI launcher started (MPICH's hydra and
#: other PMI launchers; Open MPI), read before mpi4py is imported.
SIZE_VARIABLES = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE")
RANK_VARIABLES = ("PMI_RANK", "OMPI_COMM_WORLD_RANK")
#: How many of them share this node (hydra; Open MPI).
LOCAL_SIZE_VARIABLES = ("MPI_LOCALNRANKS", "OMPI_COMM_WORLD_LOCAL_SIZE")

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


def import_mpi() -> Any:
    """mpi4py's MPI module (initialises MPI on first import: see OVERSUBSCRIBED_MPICH)."""
    if oversubscribed():
        for key, value in OVERSUBSCRIBED_MPICH.items():
            os.environ.setdefault(key, value)
    from mpi4py import MPI

    return MPI
