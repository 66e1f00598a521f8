"""softgrain's exception tree: every error a user can see is one of these."""

from __future__ import annotations

import math


class SoftgrainError(Exception):
    """Base class of every error softgrain raises on purpose."""


class ScenarioError(SoftgrainError):
    """A scenario (file, dict or --set override) is invalid.

    ``problems`` lists every problem found, each as ``(key, value, allowed)``:
    the dotted key (``material[0].lambda``), the offending value as given, and
    a sentence saying what is allowed. ``what`` names the kind of input in the message's
    first line ("invalid scenario in run.toml:").
    """

    what = "scenario"

    def __init__(self, problems: list[tuple[str, object, str]], source: str | None = None):
        self.problems = list(problems)
        self.source = source
        where = f" in {source}" if source else ""
        lines = [f"invalid {self.what}{where}:"]
        for key, value, allowed in self.problems:
            lines.append(f"  {key} = {value!r}: {allowed}")
        super().__init__("\n".join(lines))

    def one_line(self) -> str:
        """The problems on one line, ``key = value: allowed; ...``, for a message that quotes this one."""
        return "; ".join(f"{key} = {value!r}: {allowed}" for key, value, allowed in self.problems)


class ParameterError(ScenarioError):
    """The parameters of a command or function that reads no scenario are invalid: the options
    of ``softgrain pack`` (keys ``--d-min``, ...) or the arguments of ``softgrain.pack.pack``.
    A ScenarioError, with ``problems`` of the same form; its message says what was given."""

    def __init__(self, problems: list[tuple[str, object, str]], source: str | None = None, what: str = "parameters"):
        self.what = what
        super().__init__(problems, source)


class OutputError(SoftgrainError):
    """An output directory or file cannot be created, read back or would be overwritten."""


class SolverError(SoftgrainError):
    """A step failed (Newton or contact non-convergence, J <= 0, NaN). The core's failures
    come as one subclass per kind (below), which crates/py/src/errors.rs maps them to."""


class NewtonNotConverged(SolverError):
    """Newton did not converge for a grain in solver.newton_max_iterations."""


class NonPositiveJacobian(SolverError):
    """A material point would be inverted (J = det F <= 0)."""


class NotFinite(SolverError):
    """A residual, increment or energy of a grain is NaN or infinite."""


class FactorisationFailed(SolverError):
    """A grain's tangent could not be factorised."""


class ContactNotConverged(SolverError):
    """The contact iteration did not converge in solver.contact_max_iterations."""


class NoDualAscent(SolverError):
    """The frictionless contact update could not raise the dual function."""


class NoResidualDecrease(SolverError):
    """The frictional contact update could not lower the natural residual."""


class StepTooLarge(SolverError):
    """A material point would move more than time.max_cell_fraction cells: ``largest_move``
    cells, beyond ``limit``."""

    largest_move: float = math.nan
    limit: float = math.nan


class OtherRankFailed(SolverError):
    """The step failed on another MPI rank, which reports why."""


class CommunicationFailed(SolverError):
    """Moving data between MPI ranks failed."""


class StepInterrupted(SolverError):
    """A signal stopped the step before its end; the model is as it was."""


class NoProgress(SoftgrainError):
    """A run made no progress towards any of its stop conditions for a long stretch, and the
    walls' motion brings none of them about (:class:`softgrain.stops.ProgressWatch`): it would
    never end. Raised after the outputs and the checkpoint of its last step are written; the
    message names each condition, its present value and how long nothing moved."""


class CheckpointError(OutputError):
    """A checkpoint cannot be read or restored: not a softgrain checkpoint, corrupt or
    truncated, of another format version, or not matching the model its scenario builds.
    The message names the file and what is wrong."""
