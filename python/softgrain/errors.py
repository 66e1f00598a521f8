"""softgrain's exception tree: every error a user can see is one of these."""

from __future__ import annotations


class SoftgrainError(Exception):
    """Base class of every error softgrain raises on purpose."""


class ScenarioError(SoftgrainError):
    """A scenario (file, dict or --set override) is invalid.

    ``problems`` lists every problem found, each as ``(key, value, allowed)``:
    the dotted key (``material[0].lambda``), the offending value as given, and
    a sentence saying what is allowed.
    """

    def __init__(self, problems: list[tuple[str, object, str]], source: str | None = None):
        self.problems = list(problems)
        self.source = source
        where = f" in {source}" if source else ""
        lines = [f"invalid scenario{where}:"]
        for key, value, allowed in self.problems:
            lines.append(f"  {key} = {value!r}: {allowed}")
        super().__init__("\n".join(lines))

    def one_line(self) -> str:
        """The problems on one line, ``key = value: allowed; ...``, for a message that quotes this one."""
        return "; ".join(f"{key} = {value!r}: {allowed}" for key, value, allowed in self.problems)


class OutputError(SoftgrainError):
    """An output directory or file cannot be created, read back or would be overwritten."""


class SolverError(SoftgrainError):
    """A step failed (Newton or contact non-convergence, J <= 0, NaN)."""


class CheckpointError(OutputError):
    """A checkpoint cannot be read or restored: not a softgrain checkpoint, corrupt or
    truncated, of another format version, or not matching the model its scenario builds.
    The message names the file and what is wrong."""
