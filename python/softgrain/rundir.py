"""Reading a run's output directory: the one reader of ``softgrain plot`` and ``softgrain analyse``.

A run directory (``softgrain run -o OUT``) holds ``series.csv`` (:func:`softgrain.io.read_series`),
``scenario.toml`` (the run's scenario as it ran) and the ParaView frames ``frames/points_<step>.vtu``.
:meth:`RunDir.open` checks that it is one (it has ``series.csv``; with ``scenario=True`` also
``scenario.toml``) and that no running run holds it (:func:`softgrain.io.check_not_held`: its
outputs are still being written), and the rest is read on demand: :attr:`RunDir.series` (read once),
:meth:`RunDir.scenario_table` (the TOML as it stands, for the figures' few keys),
:meth:`RunDir.scenario` (validated, :func:`softgrain.config.load_scenario`), :meth:`RunDir.frames`
and :func:`read_points_frame`. Every failure is an OutputError naming the file (a ScenarioError
for an invalid scenario from :meth:`RunDir.scenario`).
"""

from __future__ import annotations

import re
from functools import cached_property
from pathlib import Path

import numpy as np

from softgrain.errors import OutputError, ScenarioError
from softgrain.io import check_not_held, read_series, special_kind

SERIES = "series.csv"
SCENARIO = "scenario.toml"
FRAMES = "frames"
_FRAME = re.compile(r"points_(\d+)\.vtu")


class RunDir:
    """One run's output directory (see the module docstring); make it with :meth:`open`."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    @classmethod
    def open(cls, path: str | Path, *, scenario: bool = False) -> RunDir:
        """The run directory ``path``; OutputError if it has no ``series.csv`` (or, with
        ``scenario``, no ``scenario.toml``), or if a running run holds it
        (:func:`softgrain.io.check_not_held`), before anything is read."""
        run = cls(path)
        for name in (SERIES, SCENARIO):
            kind = special_kind(run.path / name)
            if kind is not None:
                raise OutputError(f"{run.path / name} is {kind}, not a regular file; expected the {name} a run wrote")
        if not run.series_path.is_file():
            raise OutputError(f"run directory {run.path} has no {SERIES}; is it a softgrain run?")
        check_not_held(run.path)
        if scenario:
            run.require_scenario()
        return run

    def require_scenario(self) -> None:
        """OutputError if the directory has no ``scenario.toml``."""
        if not self.scenario_path.is_file():
            raise OutputError(f"run directory {self.path} has no {SCENARIO}; is it a softgrain run?")

    @property
    def series_path(self) -> Path:
        return self.path / SERIES

    @property
    def scenario_path(self) -> Path:
        return self.path / SCENARIO

    @cached_property
    def series(self) -> dict[str, np.ndarray]:
        """``series.csv`` by column (:func:`softgrain.io.read_series`), read at the first use;
        OutputError if it has no row: a run writes its first at step 0, so the file was cut."""
        series = read_series(self.series_path)
        if len(next(iter(series.values()), ())) == 0:
            raise OutputError(f"time series {self.series_path} has a header but no row (a run writes one at step 0: "
                              "was the file cut?): nothing to read")  # fmt: skip
        return series

    def scenario_table(self) -> dict:
        """``scenario.toml`` as its TOML table, unvalidated (:func:`softgrain.config.read_scenario_file`:
        read as :meth:`scenario` reads it, within the same bounds); OutputError if it cannot be read or parsed."""
        from softgrain.config import read_scenario_file

        try:
            return read_scenario_file(str(self.scenario_path))
        except ScenarioError as e:
            (_, _, why), = e.problems
            raise OutputError(f"cannot read {self.scenario_path}: {why}") from None

    def scenario(self):
        """``scenario.toml`` loaded and validated (:func:`softgrain.config.load_scenario`; ScenarioError)."""
        from softgrain.config import load_scenario

        return load_scenario(self.scenario_path)

    def frames(self) -> dict[int, Path]:
        """``frames/points_<step>.vtu`` by step, in step order."""
        found = {}
        for p in (self.path / FRAMES).glob("points_*.vtu"):
            m = _FRAME.fullmatch(p.name)
            if m and p.is_file():  # not a FIFO that reading would wait on
                found[int(m.group(1))] = p
        return dict(sorted(found.items()))


def read_points_frame(path: str | Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Material-point positions (N, 2) and point data of a ``.vtu`` frame (meshio)."""
    import meshio

    try:
        mesh = meshio.read(path)
    except Exception as e:  # meshio raises assorted errors on unreadable files
        raise OutputError(f"cannot read ParaView frame {path}: {e}") from e
    return np.asarray(mesh.points)[:, :2], {k: np.asarray(v) for k, v in mesh.point_data.items()}
