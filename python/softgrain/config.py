"""Scenario files: read, override, validate, resolve.

A scenario is a TOML file (or an already-parsed dict) that describes one run.
:func:`load_scenario` reads it, applies ``--set``-style overrides to the raw
dict, validates everything and returns a fully resolved :class:`Scenario`
(defaults filled in, wall normals normalised).  Every problem found is
collected and raised at once as a :class:`~softgrain.errors.ScenarioError`;
no other exception escapes loading.

Units are SI; the model is 2D plane strain, so masses and forces are per unit
out-of-plane thickness.  The sections below (:class:`TimeConfig` ...
:class:`OutputConfig`) are the one place where each key's type, unit, default,
allowed values and meaning are given (``_field``: ``doc``, ``unit``, ``expect``,
``rule``, ``absent``); docs/scenario.md is generated from them
(``python -m softgrain.docs``) and ``tests/unit/test_docs.py`` checks that it is
current.

Problem format: ``(key, value, allowed)`` with ``key`` a dotted path
(``time.dt``, ``material[0].lambda``, ``grain[2].center``), or ``FILE:LINE``
(``FILE:LINE.COLUMN``) for a row (a cell) of the packing file; ``value`` is
the value as given, or :data:`MISSING` for a required key that is absent.

The resolved scenario holds every grain in :attr:`Scenario.grains`, the packing
file's after the ``[[grain]]``s; :meth:`Scenario.to_toml` writes them all as
``[[grain]]`` tables (the packing file inlined), so the resolved file needs no
other file and reproduces the run even if the packing file changes.
"""

from __future__ import annotations

import csv
import difflib
import functools
import io
import itertools
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal, Sequence, get_args, get_origin

import numpy as np
import tomli_w
from annotated_types import Ge, Gt, Le, Lt
from pydantic import AllowInfNan, BaseModel, ConfigDict, Field, PlainValidator, ValidationError, field_validator
from pydantic_core import PydanticCustomError
from scipy.spatial import cKDTree

from . import _native
from .errors import ScenarioError
from .measures import find_box

__all__ = [
    "MISSING",
    "DiscretisationConfig",
    "FrictionConfig",
    "GrainConfig",
    "MaterialConfig",
    "OutputConfig",
    "PackingConfig",
    "Scenario",
    "SolverConfig",
    "StopConfig",
    "TimeConfig",
    "WallConfig",
    "load_scenario",
    "parse_override",
]

Problem = tuple[str, object, str]

#: Relative tolerance under which touching (grain-grain, grain-wall) is not an overlap.
TOUCH_TOL = 1e-12
#: A grain must span at least this many cells.
MIN_CELLS_PER_DIAMETER = 2.0
#: At most this many problems are listed per key pattern (e.g. ``grain[].center``).
MAX_LISTED = 20
#: Overlaps are looked for among each grain's this many nearest centres first (`_check_overlaps`).
NEAREST_FOR_OVERLAPS = 8
#: Every grain must lie within this many cells of the origin: beyond, material point positions lose
#: their precision against the cell size, and far enough (2^63 cells) the grid index overflows.
MAX_GRID_CELLS = 1e9
#: At most this many worker threads (the pool spawns every one of them when the model is built).
MAX_THREADS = 1024
#: Memory of a run per material point and before its first point (bytes): points, grid windows,
#: tangents, factors and the outputs' arrays. Measured by the peak RSS of one-step runs
#: (`/usr/bin/time -f %M softgrain run examples/single_grain/demo.toml --set time.end=2e-6 --set
#: discretisation.cell_size=H` for H = 1e-3 ... 6.25e-5 m: 2.2-2.5 kB per point from 20 000 to
#: 322 000 points in one grain, on 90 MB; the 300-grain λ = 100 MPa study: 2.1 kB on 201 526),
#: with a margin of a fifth.
MEMORY_PER_POINT = 3000
MEMORY_BASE = 100e6


class _Missing:
    """The value reported for a required key that is absent."""

    def __repr__(self) -> str:
        return "<missing>"


MISSING = _Missing()


# --------------------------------------------------------------------------- field types

def _vec2(value: object) -> tuple[float, float]:
    """Validate ``[x, y]``: a list or tuple of two finite numbers (bools excluded)."""
    if type(value) in (list, tuple) and len(value) == 2:  # fast path: two finite floats
        x, y = value
        if type(x) is float and type(y) is float and math.isfinite(x) and math.isfinite(y):
            return (x, y)
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise PydanticCustomError("vec2_type", "expected an array of 2 numbers")
    out = []
    for x in value:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise PydanticCustomError("vec2_type", "expected an array of 2 numbers")
        try:
            f = float(x)
        except OverflowError:
            f = math.inf
        if not math.isfinite(f):
            raise PydanticCustomError("vec2_finite", "expected finite numbers")
        out.append(f)
    return (out[0], out[1])


def _name_pair(value: object) -> tuple[str, str]:
    """Validate ``["a", "b"]``: a list or tuple of two non-empty strings."""
    if isinstance(value, (list, tuple)) and len(value) == 2 and all(isinstance(v, str) and v for v in value):
        return (value[0], value[1])
    raise PydanticCustomError("pair_type", "expected an array of 2 names")


Num = Annotated[float, AllowInfNan(False)]  # models are strict: int accepted, bool and str not
Vec2 = Annotated[tuple[float, float], PlainValidator(_vec2)]
NamePair = Annotated[tuple[str, str], PlainValidator(_name_pair)]
NAME_PATTERN = r"^[A-Za-z][A-Za-z0-9_]*$"

#: The names each key that selects a core variant allows, in order: the binding's
#: conversion tables (crates/py/src/convert.rs), the one place they are written.
CHOICES: dict[str, list[str]] = _native.choices()


def _choice(key: str) -> Any:
    """The Literal of the names ``key`` allows (``CHOICES``)."""
    return Literal[tuple(CHOICES[key])]


IntegratorName = _choice("time.integrator")
CouplingName = _choice("solver.coupling")
DetectionName = _choice("solver.contact_detection")
NormalName = _choice("solver.contact_normal")
PointLayoutName = _choice("discretisation.point_layout")
TransferName = _choice("discretisation.transfer")
AntiLockingName = _choice("discretisation.anti_locking")
ShapeFunctionsName = _choice("discretisation.shape_functions")
MaterialModelName = _choice("material.model")


def _field(
    default: Any = ...,
    unit: str = "",
    doc: str = "",
    expect: str | None = None,
    rule: str | None = None,
    absent: str | None = None,
    **kw: Any,
) -> Any:
    """A pydantic Field carrying the unit (and optionally the 'expected ...' text) for messages.

    ``doc`` (the field's description), ``rule`` (what else is allowed, across fields: checked in
    :func:`_cross_checks`) and ``absent`` (what an optional key left out means) are read only by
    the scenario reference, docs/scenario.md (:mod:`softgrain.docs`); ``doc`` may hold Markdown."""
    extra = {"unit": unit}
    if expect:
        extra["expect"] = expect
    if rule:
        extra["rule"] = rule
    if absent:
        extra["absent"] = absent
    return Field(default, description=doc, json_schema_extra=extra, **kw)


class _Section(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)


# --------------------------------------------------------------------------- sections

#: Upper bounds of the integer keys, far above any use and within the core's integers
#: (a larger value was an OverflowError traceback).
MAX_NEWTON_ITERATIONS = 10_000
MAX_CONTACT_ITERATIONS = 100_000
MAX_STEPS = 10**12

#: Halvings of time.dt that the default time.dt_min allows.
DEFAULT_HALVINGS = 10


class TimeConfig(_Section):
    dt: Num = _field(unit="s", doc="the first time step, and the largest unless `dt_max` is given", gt=0)
    end: Num | None = _field(
        None, unit="s", doc="end time; the run stops when it gets there (the last step is cut to land on it)",
        rule="> `dt`", gt=0,
    )  # fmt: skip
    dt_max: Num | None = _field(
        None, unit="s", doc="the largest time step: after easy steps Δt doubles back up to it", rule="≥ `dt`",
        absent="`dt`", gt=0,
    )  # fmt: skip
    dt_min: Num | None = _field(
        None, unit="s",
        doc="the smallest time step: a step that fails is retried from the unchanged state at half its Δt while "
        "that stays ≥ `dt_min`; below it the run fails as it always did, naming what failed. `dt_min = dt` turns "
        "retries off",
        rule="≤ `dt`", absent=f"`dt`/{2**DEFAULT_HALVINGS}", gt=0,
    )  # fmt: skip
    max_cell_fraction: Num = _field(
        0.5,
        doc="the MPM CFL rule: a step in which a material point would move more than this many cells fails before "
        "it commits and is retried at half its Δt; Δt only grows when the last step's largest move, scaled to the "
        "doubled Δt, stays within it",
        gt=0, le=1,
    )  # fmt: skip

    integrator: IntegratorName = _field(
        "dynamic",
        doc="`dynamic`: backward Euler, each step carries the momentum of the last. `quasi_static`: every step "
        "starts from rest, so the walls move by `velocity × Δt` a step and the grains relax to equilibrium with "
        "them; the only inertia left is the drag M u/Δt², which falls as (t_e/Δt)² for a grain of elastic time "
        "t_e = D/c_p (about 40 µs for a 3 mm grain with λ + 2μ = 6 MPa and 990 kg/m³). Point velocities are then "
        "the step's rate u/Δt",
    )

    @property
    def largest(self) -> float:
        """The largest Δt (s): time.dt_max, or time.dt."""
        return self.dt if self.dt_max is None else self.dt_max

    @property
    def smallest(self) -> float:
        """The smallest Δt (s): time.dt_min, or time.dt / 2^DEFAULT_HALVINGS."""
        return self.dt / 2**DEFAULT_HALVINGS if self.dt_min is None else self.dt_min


class StopConfig(_Section):
    wall: str | None = _field(
        None, doc="the wall whose displacement is watched", expect="the name of a [[wall]]",
        rule="required when `wall_displacement` is given",
    )  # fmt: skip
    wall_displacement: Num | None = _field(
        None, unit="m", doc="stop when that wall has moved this far along its normal", gt=0
    )
    phi: Num | None = _field(None, doc="stop when the packing fraction Φ of the box reaches it", gt=0, lt=1)
    vertical_strain: Num | None = _field(
        None, doc="stop when ε = ln(h/h_i) of the box falls to it (negative: compression)", lt=0, gt=-10
    )


class SolverConfig(_Section):
    coupling: CouplingName = _field(
        "delassus",
        doc="how contact forces are updated between grain solves: `\"paper\"` uses the local relations of eqs. "
        "(6)–(7) with the lumped nodal masses; `\"delassus\"` solves the contact problem with each grain's condensed "
        "compliance (its factorised tangent). The paper's update stalls where a contact node holds a sliver of mass "
        "(the §6.1 grain at h = 1 mm, Δt = 0.1 µs with `contact_detection = \"node\"`, see "
        "[method.md](method.md)); `\"delassus\"` converges in about two passes",
    )
    contact_detection: DetectionName = _field(
        "gap",
        doc="which grid nodes are potential contact nodes with a wall: `\"node\"` is the paper's rule (a node with "
        "grain mass on or beyond the wall plane: contact acts up to one cell before the material touches, over a "
        "whole row of nodes at once); `\"gap\"` takes the nodes of the material points whose surface (centre moved "
        "over the step, less half the point size) reaches the wall, on the wall side of each point: contact starts "
        "when the material touches",
    )
    contact_normal: NormalName = _field(
        "pair",
        doc="normal of a grain–grain contact, from the two grains' nodal mass gradients d_i = ∇m^β_i − ∇m^α_i "
        "(pointing from β to α): `\"node\"` is the paper's, each node its own d_i/‖d_i‖; `\"pair\"` normalises "
        "Σ_i d_i over the pair's shared nodes, one normal per pair. Per-node normals tilt at the rim of a contact "
        "patch, so a sliding contact ploughs into its own rim (a block sliding on a block decelerates at 1.21 μg "
        "instead of μg, `cargo test --test friction -- --nocapture`); one normal per pair assumes the pair touches "
        "in one place, as convex grains do",
    )
    newton_tol_displacement: Num = _field(
        1e-6, doc="ε₁ of eq. 16: relative displacement-increment tolerance", gt=0, lt=1
    )
    newton_tol_energy: Num = _field(1e-10, doc="ε₂ of eq. 16: relative energy tolerance", gt=0, lt=1)
    newton_tol_residual: Num = _field(
        1e-8,
        doc="residual guard: ‖R‖ below this fraction of the size of R's terms (inertia, internal, external and "
        "contact forces)",
        gt=0, lt=1,
    )  # fmt: skip
    newton_max_iterations: int = _field(
        25, doc="Newton iterations per step before the step fails", ge=1, le=MAX_NEWTON_ITERATIONS
    )
    newton_reuse_contraction: Num = _field(
        0.25,
        doc="a Newton iteration reuses the step's last factorised tangent (a chord step: no tangent assembled or "
        "factorised) while the previous iteration cut ‖R‖ below this fraction, in the first half of "
        "`newton_max_iterations`, also where E cannot resolve the step's decrease (the residual guard and the next "
        "iteration's contraction check it there, as they check a Newton step); 0 gives plain Newton, a fresh "
        "tangent at every iteration (quadratic near the solution, `cargo test --test newton_convergence`)",
        ge=0,
        lt=1,
    )
    contact_tol: Num = _field(
        1e-6,
        doc="the coupled iteration stops when both the relative change of the contact forces between iterations and "
        "their relative violation of the Signorini and Coulomb conditions, ‖f − proj(f − (m*/Δt) v)‖/‖f‖, are "
        "below it",
        gt=0, lt=1,
    )  # fmt: skip
    contact_max_iterations: int = _field(
        500, doc="grain solves per step in the coupled iteration before the step fails", ge=1,
        le=MAX_CONTACT_ITERATIONS,
    )  # fmt: skip
    threads: int = _field(
        0, doc="worker threads; 0 means all cores (the pool starts them all when the model is built)", ge=0,
        le=MAX_THREADS,
    )  # fmt: skip
    max_memory: Num | None = _field(
        None, unit="bytes",
        doc=f"a scenario whose estimated memory is above this is refused before anything is built: about "
        f"{MEMORY_PER_POINT / 1e3:g} kB per material point (measured 2.1–2.5 kB, `config.MEMORY_PER_POINT`) plus "
        f"{MEMORY_BASE / 1e6:g} MB, points estimated from the grains' areas. Set it to run beyond this machine's "
        "memory, e.g. on several MPI nodes",
        absent="none (this machine's physical memory)", gt=0,
    )  # fmt: skip
    partition: Literal["greedy", "bisection"] = _field(
        "greedy",
        doc="how an MPI run gives whole grains to ranks, weighted by their material points: `\"greedy\"` is the "
        "paper's largest-first balancing (§5.2) followed by pairwise exchanges, and ignores where grains are, so "
        "nearly every contact pair crosses ranks; `\"bisection\"` splits the grains recursively across their longer "
        "extent at the weighted median, keeping neighbours together (on `packing_300.csv` it cuts 26 of 653 "
        "neighbour pairs on 2 ranks against 342 for the greedy alone, `pytest -s tests/unit/test_balance.py`) at a "
        "coarser balance. Results are the same bit for bit either way; only the traffic differs",
    )


class DiscretisationConfig(_Section):
    cell_size: Num = _field(
        unit="m",
        doc=f"spacing of the common background grid; every grain must span at least {MIN_CELLS_PER_DIAMETER:g} "
        "cells",
        rule=f"≤ diameter/{MIN_CELLS_PER_DIAMETER:g} for every grain", gt=0,
    )  # fmt: skip
    points_per_cell: int = _field(
        2, doc="material points per cell per direction (so about `points_per_cell²` per cell)", ge=1, le=8
    )
    point_layout: PointLayoutName = _field(
        "rings",
        doc="how a disk is filled with material points: `\"rings\"`, concentric rings of width h/`points_per_cell` "
        "with equal-area points (total area exactly πR², outer ring on the circle); `\"lattice\"`, the centres of "
        "the `points_per_cell²` sub-cells of each cell inside the disk (area off by the boundary sub-cells, and "
        "flat facets of width ~√(R h/ppc) that make the first contact a flat punch: on the §6.1 grain at h = D/20 "
        "the plate force at d/D = 0.01 is 41 % above the classical solution with the lattice, 4 % with rings; "
        "measured with `softgrain run examples/single_grain/demo.toml -o out --set "
        "discretisation.point_layout=lattice`)",
    )
    transfer: TransferName = _field(
        "flip",
        doc="how velocity passes between points and grid: `\"flip\"`, the point gains the grid's velocity increment "
        "(blended with PIC by `pic_fraction`); `\"apic\"`, the point takes the grid's velocity and its affine part "
        "B_p, which the next P2G gives back (Jiang et al. 2015): linear and angular momentum are conserved and a "
        "rigid rotation is carried exactly (see \"Rotation\" in [method.md](method.md))",
    )
    pic_fraction: Num = _field(
        0.0, doc="PIC/FLIP blend of the velocity update: 0 is pure FLIP, 1 is pure PIC",
        rule="only with `transfer = \"flip\"`", ge=0, le=1,
    )  # fmt: skip
    anti_locking: AntiLockingName = _field(
        "fbar",
        doc="`\"fbar\"`: the volume change of a step is averaged over the points of each grid cell (F-bar, with its "
        "consistent tangent), which removes the volumetric locking of bilinear MPM at ν → 0.5; `\"none\"`: each "
        "point's own F, as in the paper. On the §6.1 grain (λ = 100 MPa, ν = 0.49, h = D/10) F-bar lowers the plate "
        "force by 17–26 %, from 14–34 % above the classical solution to within 5.6 % of it "
        "(`pytest -s tests/verification/test_single_grain.py -k fbar`)",
    )
    shape_functions: ShapeFunctionsName = _field(
        "bilinear",
        doc="the grid's shape functions, for every grain and every phase (P2G, the implicit step and its tangent, "
        "G2P, contact nodes and normals): `\"bilinear\"`, the paper's, 2 × 2 nodes per point; "
        "`\"quadratic_bspline\"`, C¹ tensor-product quadratic B-splines, 3 × 3 nodes per point, two to four times "
        "the cost of a step. Bilinear ∇N jumps where a point crosses a cell edge, and under large compression each "
        "crossing loses part of the deformation from F (see \"The single grain at large strain\" in "
        "[method.md](method.md))",
    )


class MaterialConfig(_Section):
    name: str = _field(
        doc="the name grains refer to", expect="a non-empty string", rule="unique among materials", min_length=1
    )
    model: MaterialModelName = _field(doc="constitutive model")
    lam: Num = _field(
        unit="Pa",
        doc="first Lamé parameter. The bound keeps the bulk modulus λ + 2μ/3 positive, that is Poisson's ratio > −1.",
        rule="> −2/3 · `mu`", alias="lambda",
    )  # fmt: skip
    mu: Num = _field(unit="Pa", doc="shear modulus (second Lamé parameter)", gt=0)
    density: Num = _field(unit="kg/m^3", doc="mass density in the reference configuration", gt=0)


class GrainConfig(_Section):
    center: Vec2 = _field(unit="m", doc="initial centre `[x, y]`")
    diameter: Num = _field(unit="m", doc="initial diameter of the disc", gt=0)
    material: str = _field(doc="the grain's material", expect="the name of a [[material]]", min_length=1)
    velocity: Vec2 = _field((0.0, 0.0), unit="m/s", doc="initial rigid velocity `[vx, vy]`")
    angular_velocity: Num = _field(
        0.0, unit="rad/s", doc="initial angular velocity about the grain's centre of mass, counter-clockwise"
    )


class FrictionConfig(_Section):
    materials: NamePair = _field(
        doc="the pair of materials",
        expect='an array of 2 material names, e.g. ["rubber", "steel"]',
        rule="two `name`s of `[[material]]`s, which may be equal (`[\"rubber\", \"rubber\"]`); each pair at most "
        "once, in either order",
    )
    coefficient: Num = _field(
        doc="Coulomb coefficient between a grain of one material and a grain of the other", ge=0
    )


#: Columns of a packing file (``material`` is optional).
PACKING_COLUMNS = ("x", "y", "diameter", "material")


class PackingConfig(_Section):
    file: str = _field(
        doc="the packing file; a relative path is read from the directory of the scenario file (from the working "
        "directory when the scenario is a dict)",
        expect="a path to a CSV file (relative paths: from the scenario file's directory)",
        rule="a readable UTF-8 CSV file as above, with at least one grain",
        min_length=1,
    )
    material: str | None = _field(
        None, doc="the material of the rows without one", expect="the name of a [[material]]",
        rule="required when the file has no `material` column or a row leaves it empty", min_length=1,
    )  # fmt: skip
    velocity: Vec2 = _field(
        (0.0, 0.0), unit="m/s", doc="initial rigid velocity `[vx, vy]` of every grain of the file"
    )
    angular_velocity: Num = _field(
        0.0, unit="rad/s",
        doc="initial angular velocity of every grain of the file, about its centre of mass, counter-clockwise",
    )  # fmt: skip


class WallConfig(_Section):
    name: str = _field(
        doc="used in CSV column names such as `top_wall_force_y`, and by `stop.wall`",
        expect=f"a name matching {NAME_PATTERN}", rule="unique among walls", pattern=NAME_PATTERN,
    )  # fmt: skip
    point: Vec2 = _field(unit="m", doc="a point on the wall line (at t = 0)")
    normal: Vec2 = _field(
        doc="the inward normal. It is normalised to unit length on load, and the normalised value is stored.",
        rule="non-zero",
    )
    velocity: Vec2 = _field((0.0, 0.0), unit="m/s", doc="prescribed constant velocity of the wall")
    friction: Num = _field(0.0, doc="Coulomb friction coefficient between the wall and grains", ge=0)

    @field_validator("normal")
    @classmethod
    def _unit_normal(cls, n: tuple[float, float]) -> tuple[float, float]:
        return _normalised(n)


class OutputConfig(_Section):
    every: int = _field(100, unit="steps", doc="steps between rows of `series.csv`", ge=1, le=MAX_STEPS)
    vtk_every: int = _field(
        1000, unit="steps", doc="steps between VTK frames; 0 means only the first and last frames", ge=0,
        le=MAX_STEPS,
    )  # fmt: skip
    progress_every: Num = _field(
        1.0, unit="s",
        doc="real (wall-clock) time between progress lines (step, time, Δt, iterations, Z, Φ, wall forces, the "
        "fraction done by the nearest stop condition, towards `stop.phi` as the box area to shed, and the ETA from "
        "the pace so far)",
        ge=0,
    )  # fmt: skip
    checkpoint_every: int = _field(
        1000, unit="steps",
        doc="steps between writes of `checkpoint.h5` (each replaces the last, atomically); 0 means only at the end, "
        "on SIGINT/SIGTERM and at a failed step. The results do not depend on it",
        ge=0, le=MAX_STEPS,
    )  # fmt: skip


def _normalised(n: tuple[float, float]) -> tuple[float, float]:
    """``n / |n|``; idempotent (an already-unit vector is returned unchanged)."""
    x, y = n
    if x == 0.0 and y == 0.0:
        raise PydanticCustomError("zero_vector", "must be a non-zero vector")
    if abs(math.hypot(x, y) - 1.0) <= 4e-16:
        return (x, y)
    scale = max(abs(x), abs(y))  # pre-scaling keeps the precision of subnormal components
    x, y = x / scale, y / scale
    h = math.hypot(x, y)
    return (x / h, y / h)


class _TopLevel(BaseModel):
    """Shape of the top level only; the tables are validated one by one."""

    model_config = ConfigDict(strict=True, extra="forbid")
    gravity: Vec2 = _field((0.0, 0.0), unit="m/s^2", doc="gravitational acceleration `[gx, gy]`")
    time: dict = _field(doc="time stepping", expect="a table [time]")
    stop: dict = _field({}, doc="stop conditions", expect="a table [stop]")
    solver: dict = _field({}, doc="solver settings", expect="a table [solver]")
    discretisation: dict = _field(doc="grid and material points", expect="a table [discretisation]")
    material: list[dict] = _field(doc="materials", expect="an array of tables [[material]] (at least one)", min_length=1)
    grain: list[dict] = _field(
        [], doc="grains", expect="an array of tables [[grain]]", rule="at least one grain in total with `[packing]`"
    )
    wall: list[dict] = _field([], doc="rigid walls", expect="an array of tables [[wall]]")
    friction: list[dict] = _field([], doc="friction between materials", expect="an array of tables [[friction]]")
    packing: dict | None = _field(None, doc="more grains from a CSV file", expect="a table [packing]")
    output: dict = _field({}, doc="what is written, and how often", expect="a table [output]")


_TABLES: dict[str, type[_Section]] = {
    "time": TimeConfig,
    "stop": StopConfig,
    "solver": SolverConfig,
    "discretisation": DiscretisationConfig,
    "output": OutputConfig,
}
_ARRAYS: dict[str, type[_Section]] = {
    "material": MaterialConfig,
    "grain": GrainConfig,
    "wall": WallConfig,
    "friction": FrictionConfig,
}
#: Optional tables that are not part of the resolved Scenario (consumed on load); ``--set`` may create them.
_INPUT_TABLES = ("packing",)


# --------------------------------------------------------------------------- scenario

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


# --------------------------------------------------------------------------- loading

def load_scenario(source: str | os.PathLike | dict, overrides: Sequence[str] = ()) -> Scenario:
    """Read ``source`` (a .toml path or a parsed dict), apply ``overrides``, validate, resolve.

    ``overrides`` are ``"dotted.key=value"`` strings (see :func:`parse_override`);
    elements of ``[[material]]`` and ``[[wall]]`` can be chosen by index or by
    name, elements of ``[[grain]]`` and ``[[friction]]`` by index.  A relative
    ``packing.file`` is read from the directory of the scenario file (from the
    working directory when ``source`` is a dict).  Raises ScenarioError only.
    """
    raw, where = _read_source(source)
    overrides = _override_list(overrides, where)
    if overrides and where is None:
        raw = _copy_tree(raw)  # never modify the caller's dict
    problems: list[Problem] = []
    for text in overrides:
        problems += _apply_override(raw, text)
    if problems:
        raise ScenarioError(problems, where)
    return _validate(raw, where)


def _override_list(overrides: object, where: str | None) -> list:
    if overrides is None:
        return []
    if isinstance(overrides, str):
        return [overrides]
    try:
        return list(overrides)  # type: ignore[call-overload]
    except TypeError:
        raise ScenarioError([("<overrides>", overrides, "expected a list of KEY=VALUE strings")], where) from None


def _copy_tree(value: Any) -> Any:
    """Copy the dicts and lists of a parsed document (leaves are shared)."""
    if isinstance(value, dict):
        return {k: _copy_tree(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy_tree(v) for v in value]
    return value


#: The largest scenario file read (bytes): far above any scenario, and a bound on what a
#: path to a device or a pipe can make the reader take in.
MAX_SCENARIO_BYTES = 64 << 20


def _read_source(source: object) -> tuple[dict, str | None]:
    """The raw document and the file it came from (None for a dict)."""
    if isinstance(source, dict):
        return source, None
    if not isinstance(source, (str, os.PathLike)):
        raise ScenarioError([("<source>", source, "expected a path to a .toml file or a dict")])
    path = os.fspath(source)
    if isinstance(path, bytes):
        path = os.fsdecode(path)
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_SCENARIO_BYTES + 1)
        if len(data) > MAX_SCENARIO_BYTES:
            raise ScenarioError([(path, path, f"larger than {MAX_SCENARIO_BYTES >> 20} MiB: not a scenario file "
                                  "(a device or a pipe?); list many grains in a [packing] file")], path)  # fmt: skip
        text = data.decode("utf-8-sig")  # -sig: a byte-order mark, as some editors write, is not TOML
    except FileNotFoundError:
        raise ScenarioError([(path, path, "file not found")], path) from None
    except UnicodeDecodeError as e:
        raise ScenarioError([(path, path, f"not UTF-8 text ({e.reason} at byte {e.start})")], path) from None
    except (OSError, ValueError) as e:  # ValueError: a NUL in the path
        raise ScenarioError([(path, path, f"cannot read the file: {getattr(e, 'strerror', None) or e}")], path) from None
    try:
        return tomllib.loads(text), path
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError([_syntax_problem(path, text, e)], path) from None


def _syntax_problem(path: str, text: str, error: tomllib.TOMLDecodeError) -> Problem:
    """One problem ``("FILE:LINE", line text, "TOML syntax error: ...")``."""
    m = re.search(r"at line (\d+), column (\d+)", str(error))
    if not m:
        return (path, path, f"TOML syntax error: {error}")
    line = int(m.group(1))
    lines = text.splitlines()
    content = lines[line - 1] if 0 < line <= len(lines) else ""
    return (f"{path}:{line}", content, f"TOML syntax error in {path}, line {line}: {error}")


# --------------------------------------------------------------------------- overrides

def parse_override(text: str) -> tuple[list[str], object]:
    """Split ``"a.b.c=value"`` into ``(["a", "b", "c"], value)``.

    The value is parsed as a TOML value (``2e-7``, ``[0, -1]``, ``"x"``,
    ``true``); anything that is not valid TOML is kept as a plain string.
    Raises ScenarioError if there is no ``=`` or the key is empty.
    """
    if not isinstance(text, str) or "=" not in text:
        raise ScenarioError([(str(text), text, "expected an override KEY=VALUE, e.g. time.dt=2e-7")])
    key, _, value_text = text.partition("=")
    path = [part.strip() for part in key.split(".")]
    if not all(path):
        raise ScenarioError([(key.strip() or text, text, "expected a dotted key such as material.rubber.lambda")])
    return path, _parse_value(value_text.strip())


def _parse_value(text: str) -> object:
    try:
        parsed = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        return text
    return parsed["v"] if list(parsed) == ["v"] else text


class _PathError(Exception):
    def __init__(self, allowed: str):
        super().__init__(allowed)
        self.allowed = allowed


def _apply_override(raw: dict, text: object) -> list[Problem]:
    """Apply one override to ``raw`` in place; the problems found (empty if none)."""
    try:
        path, value = parse_override(text)  # type: ignore[arg-type]
    except ScenarioError as e:
        return e.problems
    try:
        node: Any = raw
        for depth, part in enumerate(path[:-1]):
            node = _descend(node, part, ".".join(path[: depth + 1]), at_root=depth == 0)
        _assign(node, path[-1], value, ".".join(path))
    except _PathError as e:
        return [(".".join(path), value, e.allowed)]
    return []


def _descend(node: Any, part: str, where: str, at_root: bool) -> Any:
    """The table or array that ``part`` names inside ``node`` (a dict or a list).

    An optional top-level table that is absent is created.
    """
    if isinstance(node, list):
        child = node[_element_index(node, part, where)]
    else:
        if part not in node and at_root and (part in _TABLES or part in _INPUT_TABLES):
            node[part] = {}
        if part not in node:
            known = [str(k) for k, v in node.items() if isinstance(v, (dict, list))]
            known_text = f"; {_known_text(part, known)}" if known else ""
            raise _PathError(f"unknown table '{where}'{known_text}")
        child = node[part]
    if not isinstance(child, (dict, list)):
        raise _PathError(f"'{where}' is not a table or an array")
    return child


def _assign(node: Any, part: str, value: object, where: str) -> None:
    """Set ``part`` of ``node`` (a dict or a list) to ``value``."""
    if isinstance(node, list):
        node[_element_index(node, part, where)] = value
    else:
        node[part] = value


def _element_index(items: list, part: str, where: str) -> int:
    """Index of the element of an array of tables named by ``part`` (an index or a ``name``)."""
    if part.isdecimal():
        if int(part) < len(items):
            return int(part)
    else:
        for i, item in enumerate(items):
            if isinstance(item, dict) and item.get("name") == part:
                return i
    names = [item["name"] for item in items if isinstance(item, dict) and isinstance(item.get("name"), str)]
    indices = f"an index 0..{len(items) - 1}" if items else "no elements (the array is empty)"
    by_name = f" or a name ({_known_text(part, names)})" if names else ""
    raise _PathError(f"no element '{part}' in '{where.rpartition('.')[0]}'; allowed: {indices}{by_name}")


# --------------------------------------------------------------------------- validation

def _validate(raw: object, where: str | None) -> Scenario:
    if not isinstance(raw, dict):
        raise ScenarioError([("<top level>", raw, "expected a table of scenario keys")], where)
    top, problems = _check(_TopLevel, raw, ())
    tables = {}
    for name, model in _TABLES.items():
        value = raw.get(name, {})
        if name not in raw and _TopLevel.model_fields[name].is_required():
            tables[name], found = None, []  # reported once, on the table
        else:
            tables[name], found = _check(model, value, (name,)) if isinstance(value, dict) else (None, [])
        problems += found
    arrays: dict[str, list] = {}
    for name, model in _ARRAYS.items():
        value = raw.get(name, [])
        items = value if isinstance(value, list) else []
        arrays[name] = []
        for i, item in enumerate(items):
            obj, found = _check(model, item, (name, i)) if isinstance(item, dict) else (None, [])
            arrays[name].append(obj)
            problems += found
    packing, packed, found = _packing(raw, where)
    problems += found
    problems += _cross_checks(raw, tables, arrays, packed)
    if problems:
        raise ScenarioError(_capped(problems), where)
    labels = tuple(f"grain[{i}]" for i in range(len(arrays["grain"])))
    return Scenario(
        materials=arrays["material"],
        grains=arrays["grain"] + (packed.grains() if packed else []),
        walls=arrays["wall"],
        gravity=top.gravity,
        frictions=arrays["friction"],
        grain_labels=labels + (packed.labels() if packed else ()),
        packing=packing,
        packed_grains=len(packed.diameters) if packed else 0,
        **tables,
    )


# --------------------------------------------------------------------------- packing file

def _packing(raw: dict, where: str | None) -> tuple[PackingConfig | None, _PackedRows | None, list]:
    """The [packing] table (its file made absolute), its grains (None where the file gave none) and the
    problems."""
    table = raw.get("packing")
    if not isinstance(table, dict):
        return None, None, []  # absent, or the wrong type (reported with the top level)
    packing, problems = _check(PackingConfig, table, ("packing",))
    if packing is None:
        return None, None, problems
    names = _material_names(raw)
    if names is not None and packing.material is not None and packing.material not in names:
        problems.append(
            ("packing.material", packing.material, f"unknown material; {_known_text(packing.material, names)}")
        )
    path = packing.file if where is None else os.path.join(os.path.dirname(where), packing.file)
    packed, found = _read_packing(path, packing, names)
    resolved = packing.model_copy(update={"file": os.path.abspath(path)})
    return resolved, packed, problems + found


#: The largest packing file read (characters): a row of three full-precision numbers takes about
#: 64, so this holds some 4 million rows, four times `softgrain pack`'s largest packing; a bound
#: on what a path to a device or a pipe can make the reader take in.
MAX_PACKING_CHARS = 256 << 20
#: Characters of a packing file split into rows at a time (about 16 000 rows): bounds the memory
#: the cells' strings take while their columns become arrays.
PACKING_CHUNK_CHARS = 1 << 20


@dataclass(frozen=True)
class _PackedRows:
    """The valid rows of a packing file as arrays: line numbers, centres (n, 2), diameters, and
    each row's material as an index into ``names``; with the file's velocity and spin."""

    path: str
    lines: np.ndarray
    centers: np.ndarray
    diameters: np.ndarray
    materials: np.ndarray
    names: list[str]
    velocity: tuple[float, float]
    angular_velocity: float

    def label(self, k: int) -> str:
        """``FILE:LINE`` of row ``k``."""
        return f"{self.path}:{self.lines[k]}"

    def labels(self) -> tuple[str, ...]:
        return tuple(f"{self.path}:{line}" for line in self.lines.tolist())

    def grains(self) -> list[GrainConfig]:
        """The rows as grains (built once the scenario is valid: a million take about 9 s and 1.2 GB)."""
        names = [self.names[m] for m in range(len(self.names))]
        v, w, construct = self.velocity, self.angular_velocity, GrainConfig.model_construct
        return [
            construct(center=(x, y), diameter=d, material=names[m], velocity=v, angular_velocity=w)  # checked
            for (x, y), d, m in zip(self.centers.tolist(), self.diameters.tolist(), self.materials.tolist())
        ]


class _CsvError(Exception):
    """A packing file that is not CSV: the line where reading stopped and csv's message."""

    def __init__(self, line: int, message: str):
        super().__init__(message)
        self.line = line


def _packing_records(text: str, width=lambda: 0):
    """The non-blank records of a packing file's text (a record all of whose cells are blank is
    skipped), in chunks ``(line numbers, records, columns)``: each record a list of stripped cells,
    those that ``csv.reader(skipinitialspace=True)`` reads, at the line where it ends (``\\n``,
    ``\\r\\n`` and ``\\r`` line ends). A chunk of lines of ``width()`` cells each, none blank, comes as
    its columns (records None), others as records (columns None). Raises :class:`_CsvError`.

    Without a ``"`` nothing is quoted, and a record is a line split at its commas: csv's only error
    there, a cell above its field size limit, is checked on long lines. With one, csv reads it."""
    if '"' in text:
        yield from _csv_records(text)
        return
    limit = csv.field_size_limit()
    first = 1
    for lines in _line_chunks(text):
        for k, line in enumerate(lines) if max(map(len, lines)) > limit else ():
            if len(line) > limit and any(len(cell.lstrip(" ")) > limit for cell in line.rstrip("\r\n").split(",")):
                raise _CsvError(first + k, f"field larger than field limit ({limit})")
        columns = _columns(lines, width())
        if columns is not None:
            yield range(first, first + len(lines)), None, columns
        else:
            records = [line.rstrip("\r\n").split(",") for line in lines]
            if _needs_strip("".join(lines)):
                records = [[cell.strip() for cell in record] for record in records]
            keep = [k for k, record in enumerate(records) if any(record)]  # blank lines are skipped
            if len(keep) < len(records):
                records = [records[k] for k in keep]
            if keep:
                yield [first + k for k in keep], records, None
        first += len(lines)


#: The line ends of str.splitlines() that are not csv's (\n, \r\n, \r).
_OTHER_LINE_ENDS = "\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"


def _line_chunks(text: str):
    """The lines of ``text``, with their ends, in lists of about PACKING_CHUNK_CHARS characters:
    those of ``io.StringIO(text, newline="")`` (lines end at \\n, \\r\\n or \\r), which would hold
    the text as 4 bytes a character."""
    start = 0
    while start < len(text):
        end = text.find("\n", start + PACKING_CHUNK_CHARS)  # a line ends there, whether \n or \r\n
        if end < 0:
            end = text.find("\r", start + PACKING_CHUNK_CHARS)  # no \n after it: a line ends there
        end = len(text) if end < 0 else end + 1
        chunk = text[start:end]
        if any(c in chunk for c in _OTHER_LINE_ENDS):
            yield io.StringIO(chunk, newline="").readlines()
        else:
            yield chunk.splitlines(keepends=True)
        start = end


def _needs_strip(text: str) -> bool:
    """Whether ``text`` holds white space that str.strip() removes, other than line ends."""
    return not text.isascii() or any(c in text for c in " \t\x0b\x0c\x1c\x1d\x1e\x1f")


def _columns(lines: list[str], width: int) -> list[list[str]] | None:
    """The stripped cells of ``lines`` (a chunk of a text without quotes) by column, if every line
    holds ``width`` cells and none is empty (so that no line is blank); else None."""
    if width < 1 or set(map(str.count, lines, itertools.repeat(","))) != {width - 1}:
        return None
    joined = "".join(lines)
    if "\r" in joined:
        joined = joined.replace("\r\n", "\n").replace("\r", "\n")
    cells = joined.removesuffix("\n").replace("\n", ",").split(",")
    if _needs_strip(joined):
        cells = list(map(str.strip, cells))
    columns = [cells[k::width] for k in range(width)]
    return None if any("" in column for column in columns) else columns


def _csv_records(text: str):
    """:func:`_packing_records` of a text with quotes: csv reads it."""
    reader = csv.reader(itertools.chain.from_iterable(_line_chunks(text)), skipinitialspace=True)
    numbers: list[int] = []
    records: list[list[str]] = []
    try:
        for record in reader:
            if any(cell.strip() for cell in record):  # blank lines are skipped
                numbers.append(reader.line_num)
                records.append([cell.strip() for cell in record])
                if len(numbers) >= max(PACKING_CHUNK_CHARS >> 6, 1):
                    yield numbers, records, None
                    numbers, records = [], []
    except csv.Error as e:
        raise _CsvError(reader.line_num, str(e)) from None
    if numbers:
        yield numbers, records, None


def _read_packing(path: str, packing: PackingConfig, materials: list[str] | None) -> tuple[_PackedRows | None, list]:
    """The valid rows of the packing file ``path`` and the problems of the others, which name the
    file and line; of each key pattern only the first :data:`MAX_LISTED` are made, the others
    counted (:class:`_Unlisted`)."""
    key, given = "packing.file", packing.file
    try:
        with open(path, encoding="utf-8-sig", newline="") as f:
            text = f.read(MAX_PACKING_CHARS + 1)
        if len(text) > MAX_PACKING_CHARS:
            return None, [(key, given, f"packing file {path} is larger than {MAX_PACKING_CHARS >> 20} Mi characters "
                           f"(some {MAX_PACKING_CHARS // 64:.0e} rows): not a packing file (a device or a pipe?)")]  # fmt: skip
    except FileNotFoundError:
        relative = "" if os.path.isabs(given) else " (a relative path is read from the scenario file's directory)"
        return None, [(key, given, f"packing file {path} not found{relative}")]
    except UnicodeDecodeError as e:
        return None, [(key, given, f"packing file {path} is not UTF-8 text ({e.reason} at byte {e.start})")]
    except (OSError, ValueError) as e:  # a directory, no permission, a NUL in the name
        return None, [(key, given, f"cannot read the packing file {path}: {getattr(e, 'strerror', None) or e}")]
    expect = "a header line x,y,diameter[,material] (SI units, m), then one line per grain"
    rows: _RowReader | None = None
    problems: list = []
    try:
        for numbers, records, columns in _packing_records(text, lambda: len(rows.header) if rows else 0):
            if rows is None and not problems:  # the first record is the header
                header = records[0]
                problems = _packing_header(path, numbers[0], header, packing)
                rows = None if problems else _RowReader(path, header, packing, materials)
                numbers, records = numbers[1:], records[1:]
            if rows is not None:
                rows.read(numbers, records, columns)
    except _CsvError as e:
        return None, [(f"{path}:{e.line}", "", f"not a CSV file ({e}); expected {expect}")]
    if rows is None and not problems:
        return None, [(key, given, f"packing file {path} is empty; expected {expect}")]
    if problems:
        return None, problems
    if rows.count == 0:
        return None, [(key, given, f"packing file {path} has a header but no grain; expected {expect}")]
    return rows.result()


def _packing_header(path: str, line: int, header: list[str], packing: PackingConfig) -> list[Problem]:
    key, given = "packing.file", packing.file
    where = f"the header of {path} (line {line})"
    columns = ", ".join(PACKING_COLUMNS)
    delimiters = [d for d in ";\t|" if any(d in name for name in header)]
    if delimiters:
        found = " or ".join(repr(d) for d in delimiters)
        return [(key, given, f"{where} holds {found}: columns must be separated by commas, "
                 f"as in x,y,diameter (and optionally material)")]  # fmt: skip
    problems, suggested = [], set()
    for k, name in enumerate(header):
        if name not in PACKING_COLUMNS:
            close = difflib.get_close_matches(name, PACKING_COLUMNS, n=1, cutoff=0.6)
            hint = f"did you mean '{close[0]}'? " if close else ""
            suggested.update(close)
            problems.append((key, given, f"unknown column '{name}' in {where}; {hint}allowed columns: {columns}"))
        elif name in header[:k]:
            problems.append((key, given, f"column '{name}' appears twice in {where}"))
    for name in PACKING_COLUMNS[:3]:
        if name not in header and name not in suggested:  # a misspelt column is reported with its suggestion
            must = "the header must name x, y, diameter (and optionally material)"
            problems.append((key, given, f"missing column '{name}' in {where}: {must}"))
    if not problems and "material" not in header and packing.material is None:
        problems.append(
            ("packing.material", MISSING, f"required: {path} has no material column; give the name of a [[material]]")
        )
    return problems


class _Records:
    """The records of a chunk given by columns, one made when asked for."""

    def __init__(self, columns: list[list[str]]):
        self.columns = columns

    def __getitem__(self, k: int) -> list[str]:
        return [column[k] for column in self.columns]


#: The problems a packing row can have, in the order a row lists them: its number of fields
#: (then nothing else), its three numbers, its material.
_ROW_PROBLEMS = ("fields", "x", "y", "diameter", "material")


class _RowReader:
    """Checks the rows of a packing file chunk by chunk, as arrays, keeping the valid ones; of the
    problems of each key pattern (``FILE:[].x`` ...) only the first :data:`MAX_LISTED` are made."""

    def __init__(self, path: str, header: list[str], packing: PackingConfig, materials: list[str] | None):
        self.path, self.header, self.packing, self.materials = path, header, packing, materials
        self.column = {name: header.index(name) for name in PACKING_COLUMNS if name in header}
        self.known = None if materials is None else set(materials)  # None: not checked
        self.codes: dict[str, int] = {}  # a material cell's text -> its index in self.cells
        self.cells: list[str] = []
        self.refused = np.ones(1, dtype=bool)  # whether each code is refused, then code -1's (no row of its own)
        self.count = 0  # rows read
        self.listed = _Lister()
        self.parts: list[tuple] = []  # the valid rows of each chunk: lines, x, y, diameters, codes

    def _code(self, cells: Sequence[str]) -> np.ndarray:
        """The codes of these material cells, new ones added."""
        codes = self.codes
        new = sorted(set(cells).difference(codes))
        if new:
            codes.update(zip(new, range(len(codes), len(codes) + len(new))))
            self.cells += new
            refused = [self.packing.material is None if not m else self.known is not None and m not in self.known
                       for m in new]  # fmt: skip
            self.refused = np.concatenate([self.refused[:-1], refused, [True]])
        return np.fromiter(map(codes.__getitem__, cells), np.int64, len(cells))

    def read(self, numbers: Sequence[int], records: list[list[str]] | None, columns: list[list[str]] | None) -> None:
        """Check the rows at lines ``numbers``: their ``records`` (lists of cells), or the ``columns`` of
        their cells when each has as many as the header."""
        n = len(numbers)
        if n == 0:
            return
        self.count += n
        lines = np.array(numbers, dtype=np.int64)
        if columns is not None:
            fits = np.ones(n, dtype=bool)
            records = _Records(columns)
        else:
            fits = np.fromiter(map(len, records), np.int64, n) == len(self.header)
        ok = np.flatnonzero(fits)
        if columns is None:
            fitting = records if len(ok) == n else [records[k] for k in ok]
            columns = list(zip(*fitting)) if fitting else [()] * len(self.header)
        values, bad = {}, {"fields": ~fits}
        for name in ("x", "y", "diameter"):
            v = np.full(n, np.nan)
            v[ok] = _csv_numbers(columns[self.column[name]])
            values[name] = v
            bad[name] = fits & ~(v > 0) if name == "diameter" else fits & np.isnan(v)
        code = np.full(n, -1, dtype=np.int64)
        if "material" in self.column:
            code[ok] = self._code(columns[self.column["material"]])
        else:
            code[ok] = self._code([""])[0]
        bad["material"] = fits & self.refused[code]
        good = fits & ~(bad["x"] | bad["y"] | bad["diameter"] | bad["material"])
        self.parts.append((lines[good], values["x"][good], values["y"][good], values["diameter"][good], code[good]))
        made, skipped = [], []
        for order, kind in enumerate(_ROW_PROBLEMS):
            rows = np.flatnonzero(bad[kind])
            if len(rows) == 0:
                continue
            pattern = _pattern(self._problem(kind, int(rows[0]), lines, records)[0])  # the same on every line
            room = self.listed.room(pattern)
            made += [(int(k), order, pattern, self._problem(kind, int(k), lines, records)) for k in rows[:room]]
            skipped.append((pattern, max(len(rows) - room, 0)))
        for _, _, pattern, problem in sorted(made, key=lambda m: m[:2]):  # in the order of the rows
            self.listed.add(pattern, problem)
        for pattern, count in skipped:
            self.listed.skip(pattern, count)

    def _problem(self, kind: str, k: int, lines: np.ndarray, records: list[list[str]]) -> Problem:
        path, line, cells = self.path, int(lines[k]), records[k]
        label = f"{path}:{line}"
        if kind == "fields":
            header = self.header
            return (label, ",".join(cells), f"{len(cells)} fields, the header has {len(header)} ({','.join(header)})")
        if kind != "material":
            wanted = "a finite number" + (" > 0" if kind == "diameter" else "")
            return (f"{label}.{kind}", cells[self.column[kind]], f"column '{kind}' of {path}, line {line}: expected {wanted} (m)")  # fmt: skip
        material = cells[self.column["material"]] if "material" in self.column else ""
        if not material:
            return (f"{label}.material", MISSING, f"no material in {path}, line {line}, and no packing.material; "
                    "give the name of a [[material]]")  # fmt: skip
        return (f"{label}.material", material,
                f"unknown material in {path}, line {line}; {_known_text(material, self.materials)}")  # fmt: skip

    def result(self) -> tuple[_PackedRows, list]:
        lines, x, y, d, code = (np.concatenate(a) for a in zip(*self.parts))
        names = [m or self.packing.material or "" for m in self.cells]
        packed = _PackedRows(
            path=self.path, lines=lines, centers=np.column_stack([x, y]), diameters=d, materials=code, names=names,
            velocity=self.packing.velocity, angular_velocity=self.packing.angular_velocity,
        )  # fmt: skip
        return packed, self.listed.result()


#: A number as a CSV cell may write it: ASCII digits, an optional sign, point and exponent. Python's
#: float() also reads ``0.0_05`` (as 0.005), other scripts' digits and surrounding whitespace.
CSV_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
#: A character that no cell CSV_NUMBER matches holds. Of the cells made of the others alone, float()
#: reads exactly those that CSV_NUMBER matches (`tests/unit/test_config.py` tries every one of up
#: to five characters).
_NOT_IN_A_NUMBER = re.compile(r"[^0-9+\-.eE]")


def _csv_number(text: str) -> float | None:
    """A finite number from a CSV cell, or None."""
    if not CSV_NUMBER.fullmatch(text):
        return None
    value = float(text)
    return value if math.isfinite(value) else None


def _csv_numbers(cells: Sequence[str]) -> np.ndarray:
    """:func:`_csv_number` of each cell, NaN for None: float() of them all at once where no cell
    holds a character outside CSV_NUMBER's, else cell by cell."""
    n = len(cells)
    if not _NOT_IN_A_NUMBER.search("".join(cells)):
        try:
            values = np.fromiter(map(float, cells), np.float64, n)
        except ValueError:  # an empty cell, or one such as "1e" or "+-1"
            pass
        else:
            values[~np.isfinite(values)] = np.nan
            return values
    return np.fromiter((math.nan if (v := _csv_number(c)) is None else v for c in cells), np.float64, n)



def _check(model: type[BaseModel], raw: dict, prefix: tuple) -> tuple[Any, list[Problem]]:
    """Validate ``raw`` against ``model``: ``(object, [])`` or ``(None, problems)``."""
    try:
        return model.model_validate(raw), []
    except ValidationError as e:
        return None, [_translate(err, model, prefix) for err in e.errors(include_url=False)]


def _key(loc: Sequence[object]) -> str:
    """``("material", 0, "lambda")`` -> ``"material[0].lambda"``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


@functools.cache
def _fields(model: type[BaseModel]) -> dict[str, Any]:
    """Field infos by their TOML key (the alias where there is one)."""
    return {(f.alias or name): f for name, f in model.model_fields.items()}


def _translate(err: dict, model: type[BaseModel], prefix: tuple) -> Problem:
    """A pydantic error as a readable ``(key, value, allowed)``."""
    kind, loc, value = err["type"], tuple(err["loc"]), err.get("input")
    if kind == "invalid_key":
        return (_key(prefix + (str(value),)), value, "keys must be strings")
    key = _key(prefix + loc)
    if kind == "extra_forbidden":
        return (key, value, _unknown_key_text(str(loc[-1]), list(_fields(model))))
    field = _fields(model).get(str(loc[0])) if loc else None
    expect = _expect(field, element=len(loc) > 1) if field is not None else "a valid value"
    if kind == "missing":
        return (key, MISSING, f"required key missing; expected {expect}")
    if kind == "zero_vector":
        return (key, value, "must be a non-zero vector")
    if kind.endswith("_type"):
        return (key, value, f"expected {expect}; got {_type_text(value)}")
    return (key, value, f"expected {expect}")


def _unknown_key_text(key: str, allowed: list[str]) -> str:
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    if close:
        return f"unknown key; did you mean '{close[0]}'?"
    return f"unknown key; allowed keys: {', '.join(allowed)}"


def _expect(field: Any, element: bool = False) -> str:
    """``"a number > 0 (s)"``: what a field accepts, from its type, constraints and unit."""
    extra = field.json_schema_extra or {}
    if element:
        return "a table"
    if "expect" in extra:
        return extra["expect"]
    text = _kind_text(field.annotation)
    bounds = _bounds_text(field.metadata)
    if bounds:
        text += " " + bounds
    return text + (f" ({extra['unit']})" if extra.get("unit") else "")


def _kind_text(annotation: Any) -> str:
    args = [a for a in get_args(annotation) if a is not type(None)]
    if get_origin(annotation) is Annotated:
        return _kind_text(args[0])
    if get_origin(annotation) is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if get_origin(annotation) is tuple:
        return "an array [x, y] of 2 finite numbers"
    if args and get_origin(annotation) is not list:  # Optional[X]
        return _kind_text(args[0])
    return {float: "a finite number", int: "an integer", str: "a string"}.get(annotation, "a valid value")


def _bounds_text(metadata: list) -> str:
    lo = next((("(", m.gt) for m in metadata if isinstance(m, Gt)), None) or next(
        (("[", m.ge) for m in metadata if isinstance(m, Ge)), None
    )
    hi = next(((")", m.lt) for m in metadata if isinstance(m, Lt)), None) or next(
        (("]", m.le) for m in metadata if isinstance(m, Le)), None
    )
    if lo and hi:
        return f"in {lo[0]}{lo[1]:g}, {hi[1]:g}{hi[0]}"
    if lo:
        return f"{'>' if lo[0] == '(' else '>='} {lo[1]:g}"
    if hi:
        return f"{'<' if hi[0] == ')' else '<='} {hi[1]:g}"
    return ""


def _type_text(value: object) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, (list, tuple)):
        items = f"an array of {len(value)} item{'s' if len(value) != 1 else ''}"
        odd = next(((k, v) for k, v in enumerate(value) if isinstance(v, (bool, str, list, tuple, dict))), None)
        return items if odd is None else f"{items}, of which item {odd[0]} is {_type_text(odd[1])}"
    if isinstance(value, dict):
        return "a table"
    if value is None:
        return "nothing (None)"
    return type(value).__name__


def _names_text(names: Sequence[str]) -> str:
    return ", ".join(repr(n) for n in names) if names else "(none defined)"


def _known_text(name: str, names: Sequence[str]) -> str:
    """``"did you mean 'top'? known: 'bottom', 'top'"`` (the suggestion only when one is close)."""
    close = difflib.get_close_matches(name, list(names), n=1, cutoff=0.6)
    hint = f"did you mean '{close[0]}'? " if close else ""
    return f"{hint}known: {_names_text(names)}"


@dataclass(frozen=True)
class _Unlisted:
    """``count`` problems of the key pattern ``pattern`` found and not made (:class:`_Lister`), which
    :func:`_capped` counts."""

    pattern: str
    count: int


class _Lister:
    """Problems as :func:`_capped` lists them: of each key pattern the first :data:`MAX_LISTED` are
    kept, the others only counted, so that a million grains behind a wall make 20 messages."""

    def __init__(self) -> None:
        self.problems: list[Problem] = []
        self.counts: dict[str, int] = {}

    def room(self, pattern: str) -> int:
        """How many more problems of ``pattern`` are kept."""
        return max(MAX_LISTED - self.counts.get(pattern, 0), 0)

    def add(self, pattern: str, problem: Problem) -> None:
        self.counts[pattern] = self.counts.get(pattern, 0) + 1
        if self.counts[pattern] <= MAX_LISTED:
            self.problems.append(problem)

    def skip(self, pattern: str, count: int) -> None:
        """``count`` more problems of ``pattern``, not made: beyond the kept ones."""
        if count:
            assert self.room(pattern) == 0
            self.counts[pattern] += count

    def result(self) -> list:
        """The kept problems, then an :class:`_Unlisted` for each pattern with more."""
        return self.problems + [_Unlisted(p, c - MAX_LISTED) for p, c in self.counts.items() if c > MAX_LISTED]


def _list_each(lister: _Lister, grains: _GrainArrays, owners: np.ndarray, what: str, make) -> None:
    """Add to ``lister`` the problems ``make(t)`` of the grains at positions ``owners[t]`` (in order,
    the [[grain]]s' first), on their ``what``; only those kept are made."""
    owners = np.asarray(owners, dtype=np.int64)
    tables = int(np.count_nonzero(grains.index[owners] < grains.tables))
    for start, stop in ((0, tables), (tables, len(owners))):
        if stop > start:
            pattern = _pattern(grains.key(int(grains.index[owners[start]]), what))  # one per part
            kept = min(lister.room(pattern), stop - start)
            for t in range(start, start + kept):
                lister.add(pattern, make(t))
            lister.skip(pattern, stop - start - kept)


def _capped(problems: list) -> list[Problem]:
    """At most MAX_LISTED problems per key pattern (``grain[].center``); the last listed says how many more.
    An :class:`_Unlisted` in ``problems`` counts the problems of its pattern that were not made."""
    counts: dict[str, int] = {}
    for problem in problems:
        if isinstance(problem, _Unlisted):
            counts[problem.pattern] = counts.get(problem.pattern, 0) + problem.count
            continue
        pattern = _pattern(problem[0])
        counts[pattern] = counts.get(pattern, 0) + 1
    out, seen = [], {}
    for problem in problems:
        if isinstance(problem, _Unlisted):
            continue
        key, value, allowed = problem
        pattern = _pattern(key)
        seen[pattern] = seen.get(pattern, 0) + 1
        if seen[pattern] < MAX_LISTED or counts[pattern] == MAX_LISTED:
            out.append((key, value, allowed))
        elif seen[pattern] == MAX_LISTED:
            more = counts[pattern] - MAX_LISTED
            out.append((key, value, f"{allowed} (and {more} more problems with {pattern} not listed)"))
    return out


def _pattern(key: str) -> str:
    """``grain[3].center`` -> ``grain[].center``; ``pack.csv:7.x`` -> ``pack.csv:[].x``."""
    return re.sub(r":\d+(?=$|\.)", ":[]", re.sub(r"\[\d+\]", "[]", key))


# --------------------------------------------------------------------------- cross-field checks

def _cross_checks(
    raw: dict, tables: dict[str, Any], arrays: dict[str, list], packed: _PackedRows | None
) -> list[Problem]:
    """Checks across fields. ``packed`` are the packing file's valid rows (None: no file, or none)."""
    grains = _GrainArrays.of(arrays["grain"], packed)
    walls = [w for w in arrays["wall"] if w is not None]
    material_names = _material_names(raw)
    with np.errstate(all="ignore"):
        return (
            _check_stop_condition(raw, tables["time"], tables["stop"])
            + _check_some_grain(raw)
            + _check_names(arrays["material"], "material")
            + _check_names(arrays["wall"], "wall")
            + _check_stop_wall(tables["stop"], _raw_names(raw, "wall"))
            + _check_stop_box(tables["stop"], walls)
            + _check_stop_reachable(tables["stop"], walls)
            + _check_lambda(arrays["material"])
            + _check_grain_materials(arrays["grain"], material_names)
            + _check_friction_pairs(arrays["friction"], material_names)
            + _check_cell_size(tables["discretisation"], grains)
            + _check_memory(tables["solver"], tables["discretisation"], grains)
            + _check_transfer(tables["discretisation"])
            + _check_grid_range(tables["discretisation"], grains)
            + _check_grain_walls(grains, walls)
            + _check_overlaps(grains)
        )


@dataclass(frozen=True)
class _GrainArrays:
    """The grains that passed validation as arrays: indices into all grains (the ``[[grain]]``s, then
    the packing file's rows), centres (n, 2) and diameters; ``tables`` is the number of ``[[grain]]``s
    and ``packed`` the packing file's rows, which name the grains (``grain[3]``, ``FILE:LINE``)."""

    index: np.ndarray
    centers: np.ndarray
    diameters: np.ndarray
    tables: int
    packed: _PackedRows | None

    @staticmethod
    def of(grains: list[GrainConfig | None], packed: _PackedRows | None) -> _GrainArrays:
        valid = [(i, g) for i, g in enumerate(grains) if g is not None]
        index = np.array([i for i, _ in valid], dtype=np.int64)
        centers = np.array([g.center for _, g in valid], dtype=float).reshape(-1, 2)
        diameters = np.array([g.diameter for _, g in valid], dtype=float)
        if packed is not None and len(packed.diameters):
            index = np.concatenate([index, len(grains) + np.arange(len(packed.diameters))])
            centers = np.concatenate([centers, packed.centers])
            diameters = np.concatenate([diameters, packed.diameters])
        return _GrainArrays(index=index, centers=centers, diameters=diameters, tables=len(grains), packed=packed)

    def label(self, i: int) -> str:
        """``grain[3]``, or ``FILE:LINE`` for a row of the packing file."""
        return f"grain[{i}]" if i < self.tables else self.packed.label(i - self.tables)

    def key(self, i: int, what: str) -> str:
        """The problem key of ``field`` of grain ``i``: ``grain[3].center``, or ``FILE:LINE`` for a packing row
        (``FILE:LINE.diameter`` for its diameter)."""
        label = self.label(i)
        if i < self.tables or what == "diameter":
            return f"{label}.{what}"
        return label

    def name(self, i: int) -> str:
        """``grain[3]``, or ``the grain of FILE:LINE``."""
        label = self.label(i)
        return label if i < self.tables else f"the grain of {label}"


def _material_names(raw: dict) -> list[str] | None:
    """The names of the raw [[material]]s; None when the array is absent, empty or not an array (a problem
    of its own), so that references to materials cannot be checked (and are not reported as unknown)."""
    items = raw.get("material")
    return _raw_names(raw, "material") if isinstance(items, list) and items else None


def _raw_names(raw: dict, array: str) -> list[str]:
    """The string names in a raw array of tables (including elements that failed validation)."""
    items = raw.get(array, [])
    if not isinstance(items, list):
        return []
    return [item["name"] for item in items if isinstance(item, dict) and isinstance(item.get("name"), str)]


def _given(raw: dict, table: str, key: str) -> bool:
    section = raw.get(table)
    return isinstance(section, dict) and section.get(key) is not None


def _check_stop_condition(raw: dict, time: TimeConfig | None, stop: StopConfig | None) -> list[Problem]:
    problems = []
    if not _given(raw, "time", "end") and not any(
        _given(raw, "stop", k) for k in ("wall_displacement", "phi", "vertical_strain")
    ):
        problems.append(
            ("time.end", MISSING, "give time.end or one of stop.wall_displacement, stop.phi, stop.vertical_strain "
                                  "(the run must stop)")
        )  # fmt: skip
    if time is not None and time.end is not None and time.end <= time.dt:
        problems.append(("time.end", time.end, f"must be > time.dt = {time.dt:g} s"))
    if time is not None and time.dt_max is not None and time.dt_max < time.dt:
        problems.append(("time.dt_max", time.dt_max, f"must be >= time.dt = {time.dt:g} s"))
    if time is not None and time.dt_min is not None and time.dt_min > time.dt:
        problems.append(("time.dt_min", time.dt_min, f"must be <= time.dt = {time.dt:g} s"))
    if stop is not None and stop.wall_displacement is not None and stop.wall is None:
        problems.append(("stop.wall", MISSING, "required when stop.wall_displacement is given: name a [[wall]]"))
    return problems


def _check_stop_wall(stop: StopConfig | None, wall_names: list[str]) -> list[Problem]:
    if stop is None or stop.wall is None or stop.wall in wall_names:
        return []
    return [("stop.wall", stop.wall, f"must name a [[wall]]; {_known_text(stop.wall, wall_names)}")]


def _check_stop_box(stop: StopConfig | None, walls: list[WallConfig]) -> list[Problem]:
    """stop.phi and stop.vertical_strain are measured on the box of four axis-aligned walls."""
    if stop is None or walls is None or find_box([w.normal for w in walls if w is not None]) is not None:
        return []
    box = "four [[wall]]s with normals [1, 0], [-1, 0], [0, 1], [0, -1] (one each) bounding the box"
    return [(f"stop.{k}", getattr(stop, k), f"needs {box}") for k in ("phi", "vertical_strain")
            if getattr(stop, k) is not None]  # fmt: skip


def _check_stop_reachable(stop: StopConfig | None, walls: list[WallConfig]) -> list[Problem]:
    """Stop conditions that the walls' prescribed motion can never bring about: a run
    waiting for one would never end. The watched wall must move along its normal (its
    displacement is measured along it); stop.vertical_strain needs the box to get lower,
    stop.phi some wall of the box to move in (the grains' volume only shrinks under load)."""
    if stop is None:
        return []
    problems = []
    watched = [w for w in walls if w.name == stop.wall]
    if stop.wall_displacement is not None and watched:
        w = watched[0]
        if float(np.dot(w.velocity, w.normal)) <= 0:
            problems.append(("stop.wall_displacement", stop.wall_displacement,
                             f"is never reached: wall {w.name!r} moves at {list(w.velocity)} m/s, not along its "
                             f"normal {list(w.normal)} (into the domain); move it along the normal, or stop by time.end"))  # fmt: skip
    box = find_box([w.normal for w in walls])
    if box is None:
        return problems
    v = np.array([w.velocity for w in walls], dtype=float)
    inward = [float(np.dot(walls[i].velocity, walls[i].normal)) for i in (box.left, box.right, box.bottom, box.top)]
    if stop.vertical_strain is not None and v[box.top, 1] - v[box.bottom, 1] >= 0:
        problems.append(("stop.vertical_strain", stop.vertical_strain,
                         "is never reached: the box's top and bottom walls do not approach each other"))  # fmt: skip
    if stop.phi is not None and max(inward) <= 0:
        problems.append(("stop.phi", stop.phi, "is never reached: no wall of the box moves in"))
    return problems


def _check_names(items: list, array: str) -> list[Problem]:
    first: dict[str, int] = {}
    problems = []
    for i, item in enumerate(items):
        if item is None:
            continue
        if item.name in first:
            problems.append(
                (f"{array}[{i}].name", item.name, f"duplicate name; {array}[{first[item.name]}] has the same name")
            )
        else:
            first[item.name] = i
    return problems


def _check_lambda(materials: list[MaterialConfig | None]) -> list[Problem]:
    problems = []
    for i, m in enumerate(materials):
        if m is not None and not m.lam > -2.0 / 3.0 * m.mu:
            bound = -2.0 / 3.0 * m.mu
            problems.append(
                (
                    f"material[{i}].lambda",
                    m.lam,
                    f"lambda = {m.lam:g} Pa is not above the bound -2/3*mu = {bound:g} Pa "
                    f"(mu = {m.mu:g} Pa): the bulk modulus lambda + 2/3*mu must be > 0 (Poisson ratio > -1)",
                )
            )
    return problems


def _check_some_grain(raw: dict) -> list[Problem]:
    """At least one grain: a [[grain]] or a [packing] file (whose emptiness is its own problem)."""
    grains = raw.get("grain", [])
    if "packing" in raw or not isinstance(grains, list) or grains:
        return []  # a packing file without grains, or grain of the wrong type, is reported elsewhere
    expect = "an array of tables [[grain]] (at least one), or a [packing] file: at least one grain in total"
    if "grain" not in raw:
        return [("grain", MISSING, f"required key missing; expected {expect}")]
    return [("grain", raw["grain"], f"expected {expect}")]


def _check_friction_pairs(frictions: list[FrictionConfig | None], names: list[str] | None) -> list[Problem]:
    """Both materials of a pair are known (``names`` None: not checked); each unordered pair is given once."""
    known, first, problems = set(names or ()), {}, []
    for i, f in enumerate(frictions):
        if f is None:
            continue
        key = f"friction[{i}].materials"
        unknown = [m for m in f.materials if m not in known] if names is not None else []
        for m in dict.fromkeys(unknown):
            problems.append((key, f.materials, f"unknown material '{m}'; {_known_text(m, names)}"))
        pair = frozenset(f.materials)
        if unknown:
            continue
        if pair in first:
            problems.append(
                (key, f.materials, f"duplicate pair; friction[{first[pair]}] gives the same pair (in either order)")
            )
        else:
            first[pair] = i
    return problems


def _check_grain_materials(grains: list[GrainConfig | None], names: list[str] | None) -> list[Problem]:
    if names is None:
        return []  # no [[material]] to check against: reported on 'material'
    known = set(names)
    return [
        (f"grain[{i}].material", g.material, f"unknown material; {_known_text(g.material, names)}")
        for i, g in enumerate(grains)
        if g is not None and g.material not in known
    ]


def _check_cell_size(disc: DiscretisationConfig | None, grains: _GrainArrays) -> list[Problem]:
    if disc is None or len(grains.diameters) == 0:
        return []
    h, d = disc.cell_size, grains.diameters
    too_small = d < MIN_CELLS_PER_DIAMETER * h * (1.0 - TOUCH_TOL)
    if not too_small.any():
        return []
    worst = int(np.argmin(d))
    count = int(too_small.sum())
    return [
        (
            "discretisation.cell_size",
            h,
            f"must be smaller than every grain's diameter, and a grain must span at least "
            f"{MIN_CELLS_PER_DIAMETER:g} cells (cell_size <= diameter/{MIN_CELLS_PER_DIAMETER:g}); "
            f"{grains.key(int(grains.index[worst]), 'diameter')} = {d[worst]:g} m spans only {d[worst] / h:.3g} cells"
            + (f" ({count} grains are too small)" if count > 1 else ""),
        )
    ]


@dataclass(frozen=True)
class Resources:
    """What a run will hold, estimated from the grains' sizes before anything is built."""

    points: int
    nodes: int
    memory: float  # bytes

    def __str__(self) -> str:
        return f"about {self.points:,} material points, {self.nodes:,} grid nodes and {format_bytes(self.memory)} of memory"


def memory_estimate(points: float) -> float:
    """Bytes a run of this many material points holds (:data:`MEMORY_PER_POINT`)."""
    return MEMORY_BASE + MEMORY_PER_POINT * points


def format_bytes(n: float) -> str:
    unit, size = next(((u, x) for u, x in (("TB", 1e12), ("GB", 1e9)) if n >= x), ("MB", 1e6))
    return f"{n / size:.3g} {unit}"


def estimate_resources(cell_size: float, points_per_cell: int, diameters: np.ndarray) -> Resources:
    """Material points (a disk's area over the cell's, times points_per_cell²), the nodes of
    the grains' grid windows (each (d/h + 3)², the stencil's reach included) and memory
    (:data:`MEMORY_PER_POINT`). Floats throughout: a tiny cell size must give a huge
    number, not an overflow."""
    cells = np.asarray(diameters, dtype=float) / cell_size
    points = float(np.sum(np.pi / 4 * cells**2)) * points_per_cell**2
    nodes = float(np.sum((cells + 3.0) ** 2))
    return Resources(int(min(points, 1e30)), int(min(nodes, 1e30)), memory_estimate(points))


def machine_memory() -> float:
    """Physical memory of this machine (bytes); inf where the OS does not say."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def _check_memory(solver: SolverConfig | None, disc: DiscretisationConfig | None, grains: _GrainArrays) -> list[Problem]:
    if solver is None or disc is None or len(grains.diameters) == 0:
        return []
    need = estimate_resources(disc.cell_size, disc.points_per_cell, grains.diameters)
    limit, whose = (solver.max_memory, "solver.max_memory") if solver.max_memory else (machine_memory(), "this machine's memory")
    if need.memory <= limit:
        return []
    return [("discretisation.cell_size", disc.cell_size,
             f"the run would need {need}, more than {whose} ({format_bytes(limit)}): raise cell_size or lower "
             f"points_per_cell, or set solver.max_memory (bytes) if you know it fits")]  # fmt: skip


def _check_transfer(disc: DiscretisationConfig | None) -> list[Problem]:
    if disc is None or disc.transfer == "flip" or disc.pic_fraction == 0:
        return []
    allowed = 'only with transfer = "flip" (APIC takes the grid velocity and its affine part); leave it out'
    return [("discretisation.pic_fraction", disc.pic_fraction, allowed)]


def _check_grid_range(disc: DiscretisationConfig | None, grains: _GrainArrays) -> list[Problem]:
    """Every grain within MAX_GRID_CELLS cells of the origin (|x|, |y| of its every point)."""
    if disc is None or len(grains.diameters) == 0:
        return []
    h = disc.cell_size
    cells = (np.abs(grains.centers).max(axis=1) + 0.5 * grains.diameters) / h
    far = np.flatnonzero(~(cells <= MAX_GRID_CELLS))

    def problem(t: int) -> Problem:
        k = far[t]
        i = int(grains.index[k])
        return (
            grains.key(i, "center"),
            tuple(grains.centers[k].tolist()),
            f"{grains.name(i)} reaches {cells[k]:.3g} cells (discretisation.cell_size = {h:g} m) from the "
            f"origin; every grain must lie within {MAX_GRID_CELLS:g} cells of the origin, where the positions "
            "of its material points keep their precision: move the scenario closer to the origin",
        )

    lister = _Lister()
    _list_each(lister, grains, far, "center", problem)
    return lister.result()


def _pow2_exponent(*arrays: np.ndarray) -> int:
    """``e`` such that every value times ``2**-e`` is at most 1 in magnitude.

    Scaling by a power of two is exact and keeps squares and sums of huge or
    tiny coordinates from overflowing or underflowing.
    """
    largest = max((float(np.max(np.abs(a))) for a in arrays if a.size), default=0.0)
    return math.frexp(largest)[1] if largest > 0 else 0


def _unscaled(x: float, e: int) -> float:
    return float(np.ldexp(x, e))


def _check_grain_walls(grains: _GrainArrays, walls: list[WallConfig]) -> list[Problem]:
    """Every grain must lie on the inner side of every wall: (center - point).n >= radius."""
    lister = _Lister()
    for wall in walls:
        point, n = np.array(wall.point), np.array(wall.normal)
        e = _pow2_exponent(grains.centers, grains.diameters, point)
        c, r, p = np.ldexp(grains.centers, -e), np.ldexp(grains.diameters, -e - 1), np.ldexp(point, -e)
        along, offset = c @ n, float(p @ n)
        distance = along - offset
        tol = TOUCH_TOL * (r + np.abs(along) + abs(offset))
        crossing = np.flatnonzero(distance < r - tol)

        def problem(t: int, crossing=crossing, distance=distance, r=r, e=e, wall=wall) -> Problem:
            k = crossing[t]
            d, i = _unscaled(distance[k], e), int(grains.index[k])
            where = "is behind" if d < 0 else "crosses"
            return (
                grains.key(i, "center"),
                tuple(grains.centers[k].tolist()),
                f"{grains.name(i)} {where} wall '{wall.name}': signed distance of the centre from the wall "
                f"{d:g} m must be >= the radius {_unscaled(r[k], e):g} m",
            )

        _list_each(lister, grains, crossing, "center", problem)
    return lister.result()


#: Grains whose nearest centres the overlap search takes at a time (bounds its arrays' memory).
OVERLAP_CHUNK = 1 << 16


def _check_overlaps(grains: _GrainArrays) -> list[Problem]:
    """Pairs i < j closer than the sum of their radii (touching allowed), in the order of j, then i."""
    n = len(grains.diameters)
    if n < 2:
        return []
    e = _pow2_exponent(grains.centers, grains.diameters)
    c, r = np.ldexp(grains.centers, -e), np.ldexp(grains.diameters, -e - 1)
    tree = cKDTree(c)
    # Among each grain's nearest centres first: enough overlaps there (a pile of rows, n²/2 pairs)
    # are reported from them alone, at O(n log n).
    k = min(NEAREST_FOR_OVERLAPS + 1, n)
    found, unsure = [], []
    for start in range(0, n, OVERLAP_CHUNK):
        stop = min(start + OVERLAP_CHUNK, n)
        distance, near = tree.query(c[start:stop], k=k)
        own = np.arange(start, stop)[:, None]
        # Only pairs the tree finds within the sum of the radii (to rounding) can overlap.
        maybe = (near != own) & (distance <= (r[start:stop, None] + r[near]) * (1 + 1e-9))
        found.append(_overlapping_pairs(c, r, np.broadcast_to(own, near.shape)[maybe], near[maybe]))
        # A pair that overlaps is closer than twice the larger radius: the larger grain's nearest
        # centres hold the other unless its k-th nearest is closer than that.
        if k < n:
            unsure.append(start + np.flatnonzero(distance[:, -1] <= 2.0 * r[start:stop]))
    bad = _unique_pairs(c, r, found, n)
    if len(bad[0]) > MAX_LISTED:
        return _overlap_problems(grains, e, bad, complete=False)
    # Else all of them: search 2 r around each grain whose nearest centres may not hold them all.
    unsure = np.concatenate(unsure) if unsure else np.zeros(0, dtype=np.int64)
    for start in range(0, len(unsure), OVERLAP_CHUNK):
        some = unsure[start : start + OVERLAP_CHUNK]
        neighbours = tree.query_ball_point(c[some], r=2.0 * r[some], return_sorted=False)
        counts = np.fromiter(map(len, neighbours), dtype=np.int64, count=len(some))
        b = np.fromiter(itertools.chain.from_iterable(neighbours), dtype=np.int64, count=int(counts.sum()))
        found.append(_overlapping_pairs(c, r, np.repeat(some, counts), b))  # fmt: skip
    return _overlap_problems(grains, e, _unique_pairs(c, r, found, n), complete=True)


def _overlapping_pairs(c: np.ndarray, r: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Of the candidate pairs (a, b) (either order, repeats allowed), those that overlap as (lo, hi),
    lo < hi, repeats kept."""
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    lo, hi = lo[lo != hi], hi[lo != hi]
    gap = np.hypot(*(c[lo] - c[hi]).T)
    reach = r[lo] + r[hi]
    scale = reach + np.abs(c[lo]).max(axis=1) + np.abs(c[hi]).max(axis=1)
    bad = gap < reach - TOUCH_TOL * scale
    return lo[bad], hi[bad]


def _unique_pairs(c: np.ndarray, r: np.ndarray, found: list[tuple], n: int) -> tuple:
    """The overlapping pairs of ``found`` (of ``_overlapping_pairs``) once each, sorted by (lo, hi):
    (lo, hi, centre distance, sum of radii), scaled like ``c`` and ``r``."""
    lo = np.concatenate([f[0] for f in found])
    hi = np.concatenate([f[1] for f in found])
    lo, hi = np.divmod(np.unique(lo * n + hi), n)
    return lo, hi, np.hypot(*(c[lo] - c[hi]).T).reshape(-1), r[lo] + r[hi]


def _overlap_problems(grains: _GrainArrays, e: int, bad: tuple, complete: bool) -> list[Problem]:
    """The problems of the overlapping pairs ``bad`` (of ``_unique_pairs``), in the order of j,
    then i (indices into all grains); at most MAX_LISTED unless ``complete`` (then the first
    MAX_LISTED of each key pattern, and the others counted)."""
    lo, hi, gap, reach = bad
    i_all, j_all = np.minimum(grains.index[lo], grains.index[hi]), np.maximum(grains.index[lo], grains.index[hi])
    order = np.lexsort((i_all, j_all))
    kj = np.where(grains.index[hi] == j_all, hi, lo)

    def problem(t: int) -> Problem:
        k = order[t]
        i, j = int(i_all[k]), int(j_all[k])
        return (
            grains.key(j, "center"),
            tuple(grains.centers[kj[k]].tolist()),
            f"{grains.name(j)} overlaps {grains.name(i)}: centre distance {_unscaled(gap[k], e):g} m "
            f"< sum of radii {_unscaled(reach[k], e):g} m",
        )

    if complete:
        lister = _Lister()
        _list_each(lister, grains, kj[order], "center", problem)
        return lister.result()
    problems = [problem(t) for t in range(MAX_LISTED)]
    key, value, allowed = problems[-1]
    more = f"(and at least {len(order) - MAX_LISTED} more overlapping pairs not listed, among near neighbours)"
    problems[-1] = (key, value, f"{allowed} {more}")
    return problems
