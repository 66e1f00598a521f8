"""The resolved scenario, :class:`Scenario`: its sections, its grains as columns (:class:`Grains`),
lookups by name, and the TOML that reproduces it (:meth:`Scenario.to_toml`)."""

from __future__ import annotations

from collections.abc import Iterator
from collections.abc import Sequence as SequenceABC
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import tomli_w
from pydantic import BaseModel

from ..errors import ScenarioError
from .messages import _names_text
from .packing import _PackedRows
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


class Grains(SequenceABC):
    """Every grain of a scenario, as columns: centres (n, 2), diameters (n,), each grain's material
    as an index into ``material_names``, velocities (n, 2) and angular velocities (n,), in SI
    units. A sequence of :class:`GrainConfig`, each made when it is asked for: a packing file of
    a million rows is 56 MB of arrays, not a million objects (1.1 GB and 9 s to make). Equal to
    another Grains, or to a list of GrainConfig, with the same grains in the same order."""

    def __init__(self, centers, diameters, materials, material_names, velocities, angular_velocities):
        self.centers = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
        self.diameters = np.asarray(diameters, dtype=np.float64)
        self.materials = np.asarray(materials, dtype=np.int64)
        self.material_names = tuple(material_names)
        self.velocities = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
        self.angular_velocities = np.asarray(angular_velocities, dtype=np.float64)
        for a in (self.centers, self.diameters, self.materials, self.velocities, self.angular_velocities):
            a.flags.writeable = False

    @classmethod
    def of(cls, tables: Sequence[GrainConfig], packed: _PackedRows | None = None) -> "Grains":
        """The ``[[grain]]`` tables' grains, then the packing file's rows."""
        names = list(dict.fromkeys([g.material for g in tables] + (list(packed.names) if packed else [])))
        code = {name: k for k, name in enumerate(names)}
        columns = [
            [g.center for g in tables], [g.diameter for g in tables], [code[g.material] for g in tables],
            [g.velocity for g in tables], [g.angular_velocity for g in tables],
        ]  # fmt: skip
        grains = cls(*(np.asarray(c, dtype=float) for c in columns[:2]), np.asarray(columns[2], dtype=np.int64),
                     names, *(np.asarray(c, dtype=float) for c in columns[3:]))  # fmt: skip
        if packed is None or len(packed.diameters) == 0:
            return grains
        n = len(packed.diameters)
        recode = np.array([code[name] for name in packed.names], dtype=np.int64).reshape(-1)
        return cls(
            np.concatenate([grains.centers, packed.centers]), np.concatenate([grains.diameters, packed.diameters]),
            np.concatenate([grains.materials, recode[packed.materials]]), names,
            np.concatenate([grains.velocities, np.broadcast_to(np.array(packed.velocity, dtype=float), (n, 2))]),
            np.concatenate([grains.angular_velocities, np.full(n, float(packed.angular_velocity))]),
        )  # fmt: skip

    def __len__(self) -> int:
        return len(self.diameters)

    def _grain(self, center, diameter, material, velocity, angular_velocity) -> GrainConfig:
        return GrainConfig.model_construct(  # validated when the scenario was
            center=tuple(center), diameter=diameter, material=self.material_names[material], velocity=tuple(velocity),
            angular_velocity=angular_velocity,
        )  # fmt: skip

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        i = range(len(self))[i]  # IndexError, negative indices
        return self._grain(self.centers[i].tolist(), float(self.diameters[i]), int(self.materials[i]),
                           self.velocities[i].tolist(), float(self.angular_velocities[i]))  # fmt: skip

    def __iter__(self) -> Iterator[GrainConfig]:
        columns = (self.centers.tolist(), self.diameters.tolist(), self.materials.tolist(), self.velocities.tolist(),
                   self.angular_velocities.tolist())  # fmt: skip
        return (self._grain(*g) for g in zip(*columns))

    def material_of(self, i: int) -> str:
        return self.material_names[int(self.materials[i])]

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Grains):
            if len(self) != len(other):
                return False
            mine, theirs = np.array(self.material_names, dtype=object), np.array(other.material_names, dtype=object)
            return (
                all(np.array_equal(getattr(self, a), getattr(other, a))
                    for a in ("centers", "diameters", "velocities", "angular_velocities"))
                and bool(np.all(mine[self.materials] == theirs[other.materials]))
            )  # fmt: skip
        if isinstance(other, (list, tuple)):
            return len(self) == len(other) and all(a == b for a, b in zip(self, other))
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Grains({len(self)} grains)" if len(self) > 3 else f"Grains({list(self)!r})"

    def toml_tables(self) -> list[str]:
        """The grains as ``[[grain]]`` tables, separated by blank lines, in pieces of
        :data:`TOML_CHUNK` grains: joined, the text tomli_w writes for them (:meth:`Scenario.to_toml`),
        a million in two seconds instead of a minute."""
        names = [tomli_w.dumps({"m": name})[len("m = ") : -1] for name in self.material_names]
        pieces = []
        for start in range(0, len(self), TOML_CHUNK):
            part = slice(start, start + TOML_CHUNK)
            c, v = self.centers[part], self.velocities[part]
            columns = (c[:, 0].tolist(), c[:, 1].tolist(), self.diameters[part].tolist(), self.materials[part].tolist(),
                       v[:, 0].tolist(), v[:, 1].tolist(), self.angular_velocities[part].tolist())  # fmt: skip
            pieces.append(("\n" if start else "") + "\n".join(
                f"[[grain]]\ncenter = [\n    {x},\n    {y},\n]\ndiameter = {d}\nmaterial = {names[m]}\n"
                f"velocity = [\n    {vx},\n    {vy},\n]\nangular_velocity = {w}\n"
                for x, y, d, m, vx, vy, w in zip(*columns)
            ))  # fmt: skip
        return pieces


#: Grains whose [[grain]] tables Grains.toml_tables writes as one piece of text.
TOML_CHUNK = 10_000


class _Labels(SequenceABC):
    """Where each grain came from: ``grain[i]`` for the ``[[grain]]`` tables, then ``FILE:LINE``
    for the packing file's rows; each label made when it is asked for."""

    def __init__(self, tables: int, packed: _PackedRows | None = None):
        self.tables, self.packed = tables, packed

    def __len__(self) -> int:
        return self.tables + (len(self.packed.lines) if self.packed is not None else 0)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return tuple(self[k] for k in range(*i.indices(len(self))))
        i = range(len(self))[i]
        return f"grain[{i}]" if i < self.tables else self.packed.label(i - self.tables)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, SequenceABC) and not isinstance(other, str):
            return len(self) == len(other) and all(a == b for a, b in zip(self, other))
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"_Labels({len(self)} grains)"


#: The array of tables that stands for the grains in the TOML that tomli_w writes (to_toml).
_GRAINS_STAND_IN = {"__softgrain_grains__": [0, 0]}


@dataclass(frozen=True)
class Scenario:
    """A validated, fully resolved scenario (defaults filled in, wall normals unit length).

    ``grains`` holds every grain (:class:`Grains`, columns): the ``[[grain]]`` tables, then
    the rows of the packing file. ``grain_labels`` says where each came from (``grain[3]``,
    ``pack.csv:7``) and ``packing`` is the ``[packing]`` table with the file's
    absolute path; neither takes part in comparisons, and :meth:`to_dict`
    writes every grain as a ``[[grain]]`` table (the packing file inlined).
    """

    time: TimeConfig
    stop: StopConfig
    solver: SolverConfig
    discretisation: DiscretisationConfig
    materials: list[MaterialConfig]
    grains: Grains
    walls: list[WallConfig]
    output: OutputConfig
    gravity: tuple[float, float] = (0.0, 0.0)
    frictions: list[FrictionConfig] = field(default_factory=list)
    grain_labels: Sequence[str] = field(default=(), compare=False, repr=False)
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
        if self.packing is None:
            return "".join(self._toml_pieces())
        first = len(self.grains) - self.packed_grains
        head = (
            f"# grain[{first}] to grain[{len(self.grains) - 1}] are the {self.packed_grains} rows of the packing file\n"
            f"# {self.packing.file}, inlined: this file needs no other file.\n"
        )
        return "".join([head, *self._toml_pieces()])

    def _toml_pieces(self) -> list[str]:
        """tomli_w's text of :meth:`to_dict`, in pieces, the grains' written by
        :meth:`Grains.toml_tables`: tomli_w writes the rest with one stand-in grain table, which
        they replace."""
        if len(self.grains) == 0:
            return [tomli_w.dumps(self.to_dict())]
        out = {"gravity": list(self.gravity)}
        for name in _TABLES:
            out[name] = _dump(getattr(self, name))
        out["material"] = [_dump(m) for m in self.materials]
        out["grain"] = [_GRAINS_STAND_IN]
        out["wall"] = [_dump(w) for w in self.walls]
        out["friction"] = [_dump(f) for f in self.frictions]
        head, stand_in, tail = tomli_w.dumps(out).partition(tomli_w.dumps({"grain": [_GRAINS_STAND_IN]}))
        assert stand_in and stand_in not in tail, "the stand-in grain table is written once"
        return [head, *self.grains.toml_tables(), tail]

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
