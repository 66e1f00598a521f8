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
the loop asks (:class:`softgrain.model.ModelInterface`: points, contacts, grain
volume, state) with the *global* answer, gathered from the owners and identical
on every rank, bit for bit the answer of the same run on one process; a step
that fails fails on every rank with the same message; a stop signal seen by any
rank stops every rank after the same step. Only rank 0 writes files.

mpi4py is imported only when a run is distributed: a serial run needs neither
it nor an MPI library.

One concern a module: :mod:`.launcher` the launcher's environment (ranks, threads
per rank, the import of mpi4py), :mod:`.comm` the communicator :class:`MpiComm`,
:mod:`.distributed` the distributed model :class:`DistributedModel`. Their public
names are re-exported here.
"""

from .comm import MpiComm, Traffic, as_mpi_comm
from .distributed import ALPHA, DistributedModel, DistributionError
from .launcher import (
    LOCAL_SIZE_VARIABLES,
    OVERSUBSCRIBED_MPICH,
    RANK_VARIABLES,
    SIZE_VARIABLES,
    import_mpi,
    launched_rank,
    launched_size,
    oversubscribed,
    threads_per_rank,
)

__all__ = [
    "ALPHA",
    "DistributedModel",
    "DistributionError",
    "LOCAL_SIZE_VARIABLES",
    "MpiComm",
    "OVERSUBSCRIBED_MPICH",
    "RANK_VARIABLES",
    "SIZE_VARIABLES",
    "Traffic",
    "as_mpi_comm",
    "import_mpi",
    "launched_rank",
    "launched_size",
    "oversubscribed",
    "threads_per_rank",
]
