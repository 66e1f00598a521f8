"""The resolved scenario, :class:`Scenario`: its sections, lookups by name, and the TOML that
reproduces it (:meth:`Scenario.to_toml`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import tomli_w
from pydantic import BaseModel

from ..errors import ScenarioError
from .messages import _names_text
from .schema import (
    _TABLES, DiscretisationConfig, FrictionConfig, GrainConfig, MaterialConfig, OutputConfig, PackingConfig,
    SolverConfig, StopConfig, TimeConfig, WallConfig,
)  # fmt: skip

def _plain(value: Any) -> Any:
    """Tuples to lists, recursively (TOML-ready)."""
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _dump(section: BaseModel) -> dict:
    return _plain(section.model_dump(by_alias=True, exclude_none=True))


@dataclass(frozen=True)
class Scenario:
    """A validated, fully resolved scenario (defaults filled in, wall normals unit length).

    ``grains`` holds every grain: the ``[[grain]]`` tables, then the rows of the
    packing file. ``grain_labels`` says where each came from (``grain[3]``,
    ``pack.csv:7``) and ``packing`` is the ``[packing]`` table with the file's
    absolute path; neither takes part in comparisons, and :meth:`to_dict`
    writes every grain as a ``[[grain]]`` table (the packing file inlined).
    """

    time: TimeConfig
    stop: StopConfig
    solver: SolverConfig
    discretisation: DiscretisationConfig
    materials: list[MaterialConfig]
    grains: list[GrainConfig]
    walls: list[WallConfig]
    output: OutputConfig
    gravity: tuple[float, float] = (0.0, 0.0)
    frictions: list[FrictionConfig] = field(default_factory=list)
    grain_labels: tuple[str, ...] = field(default=(), compare=False, repr=False)
    packing: PackingConfig | None = field(default=None, compare=False, repr=False)
    packed_grains: int = field(default=0, compare=False, repr=False)

    def to_dict(self) -> dict:
        """Plain, TOML-ready dict with the TOML key names (``lambda``, ``material``, ``grain``, ``wall``,
        ``friction``); every grain is a ``[[grain]]`` table, those of the packing file included."""
        out = {"gravity": list(self.gravity)}
        for name in _TABLES:
            out[name] = _dump(getattr(self, name))
        out["material"] = [_dump(m) for m in self.materials]
        out["grain"] = [_dump(g) for g in self.grains]
        out["wall"] = [_dump(w) for w in self.walls]
        out["friction"] = [_dump(f) for f in self.frictions]
        return out

    def to_toml(self) -> str:
        """The scenario as TOML text; :func:`load_scenario` of it gives an equal Scenario.

        The grains of a packing file are written as ``[[grain]]`` tables; a
        comment at the top names the file they came from.
        """
        text = tomli_w.dumps(self.to_dict())
        if self.packing is None:
            return text
        first = len(self.grains) - self.packed_grains
        head = (
            f"# grain[{first}] to grain[{len(self.grains) - 1}] are the {self.packed_grains} rows of the packing file\n"
            f"# {self.packing.file}, inlined: this file needs no other file.\n"
        )
        return head + text

    def material(self, name: str) -> MaterialConfig:
        """The material called ``name`` (ScenarioError if there is none)."""
        return _by_name(self.materials, name, "material")

    def material_index(self, name: str) -> int:
        """Index of the material called ``name`` in ``materials`` (ScenarioError if there is none)."""
        return self.materials.index(self.material(name))

    def friction_table(self) -> list[list[float]]:
        """Coulomb coefficients between grains by material index: symmetric, 0 for pairs not given."""
        index = {m.name: i for i, m in enumerate(self.materials)}
        table = [[0.0] * len(self.materials) for _ in self.materials]
        for f in self.frictions:
            i, j = index[f.materials[0]], index[f.materials[1]]
            table[i][j] = table[j][i] = f.coefficient
        return table

    def wall(self, name: str) -> WallConfig:
        """The wall called ``name`` (ScenarioError if there is none)."""
        return _by_name(self.walls, name, "wall")


def _by_name(items: Sequence[Any], name: str, what: str) -> Any:
    for item in items:
        if item.name == name:
            return item
    raise ScenarioError([(what, name, f"no such {what}; known: {_names_text([i.name for i in items])}")])
