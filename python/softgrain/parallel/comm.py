"""The communicator of a distributed run: :class:`MpiComm`, what the native step calls to move
bytes between ranks (``exchange``, ``allgather``, seen by the core as its ``Comm`` through the
binding's ``PyComm``), the gathers and agreements of the time loop, and the counts of both
(:class:`Traffic`)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from .. import errors
from .launcher import import_mpi

_TAG = 7  # every point-to-point message of a step; MPI keeps them in order per source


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
    :class:`~softgrain.parallel.distributed.DistributedModel`, so neither can match the
    other's messages nor a user's.
    :attr:`step` counts this rank's traffic in the current (or last) step, :attr:`total` that of
    every step so far, :attr:`gathers` that of the gathers (outputs, checkpoints, agreement).
    """

    def __init__(self, world: Any = None):
        self.MPI = import_mpi()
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

