"""The scenario schema: one pydantic model per section (:class:`TimeConfig` ... :class:`OutputConfig`),
the top level's shape, the field types (``Num``, ``Vec2``, ``NamePair``), ``_field`` (a key's unit,
meaning, ``expect``, ``rule`` and ``absent``), the names each variant key allows (``CHOICES``) and
the limits that the schema and the checks share."""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np

from pydantic import AllowInfNan, BaseModel, ConfigDict, Field, PlainValidator, field_validator
from pydantic_core import PydanticCustomError

from .. import _native

#: Relative tolerance under which touching (grain-grain, grain-wall) is not an overlap.
TOUCH_TOL = 1e-12
#: A grain must span at least this many cells.
MIN_CELLS_PER_DIAMETER = 2.0
#: Every grain must lie within this many cells of the origin: beyond, material point positions lose
#: their precision against the cell size, and far enough (2^63 cells) the grid index overflows.
MAX_GRID_CELLS = 1e9
#: At most this many worker threads (the pool spawns every one of them when the model is built).
MAX_THREADS = 1024
#: Memory of a run per material point, by shape functions, and before its first point (bytes):
#: points, grid windows, tangents, factors and the outputs' arrays. Measured by the peak RSS of
#: one-step runs (`/usr/bin/time -f %M softgrain run examples/single_grain/demo.toml --set
#: time.end=2e-6 --set discretisation.cell_size=H` for H = 1e-3 ... 6.25e-5 m: bilinear, 2.2-2.5 kB
#: per point from 20 000 to 322 000 points in one grain, on 90 MB, and 2.1 kB on the 201 526 of the
#: 300-grain λ = 100 MPa study; with `--set discretisation.shape_functions=quadratic_bspline`, whose
#: nine-node stencils make blocks of 18 × 18 and fill the factor more, 2.2 kB on 20 108 points,
#: 4.6 kB on 125 664 and 4.35 kB on 321 698, and 3.8 kB on the 300 grains of `lambda_3.toml`), with a
#: margin of a fifth.
MEMORY_PER_POINT = {"bilinear": 3000, "quadratic_bspline": 5500}
MEMORY_BASE = 100e6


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
    for k, x in enumerate(value):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise _item_error("vec2_type", "expected an array of 2 numbers", k, "a finite number")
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
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise PydanticCustomError("pair_type", "expected an array of 2 names")
    for k, v in enumerate(value):
        if not (isinstance(v, str) and v):
            raise _item_error("pair_type", "expected an array of 2 names", k, "a non-empty string")
    return (value[0], value[1])


def _item_error(kind: str, message: str, index: int, item: str) -> PydanticCustomError:
    """The error of an array whose item ``index`` is not ``item`` (what each item must be), which the
    message names (:func:`.messages._type_text`)."""
    return PydanticCustomError(kind, message, {"index": index, "item": item})


Num = Annotated[float, AllowInfNan(False)]  # models are strict: int accepted, bool and str not
Vec2 = Annotated[tuple[float, float], PlainValidator(_vec2)]
NamePair = Annotated[tuple[str, str], PlainValidator(_name_pair)]
NAME_PATTERN = r"^[A-Za-z][A-Za-z0-9_]*$"

#: The names each key that selects a core variant allows, in order: the binding's
#: conversion tables (crates/py/src/convert.rs), the one place they are written.
CHOICES: dict[str, list[str]] = _native.choices()

#: The core's defaults of the keys that its step parameters and grid carry (`StepParams::with_dt`,
#: `Grid::new`, through the binding; a choice by its name): the defaults below, written once.
CORE_DEFAULTS: dict[str, float | int | str] = _native.step_defaults()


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
    :func:`.checks._cross_checks`) and ``absent`` (what an optional key left out means) are read only by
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
#: The smallest time.dt and time.dt_min (s). The step's inertia M/Δt² (and the contact's Δt²/M)
#: then stay within 1e±200 times the masses, far from float64's overflow and underflow at any
#: length scale; below about 1e-154 s, 1/Δt² is infinite and every step fails. Lengths and
#: times scaled down together (a grain of 1e-9 m) still take Δt of 1e-16 s.
MIN_DT = 1e-100


class TimeConfig(_Section):
    dt: Num = _field(
        unit="s",
        doc="the first time step, and the largest unless `dt_max` is given. The bound keeps the step's inertia "
        "M/Δt² far from float64's overflow (below about 1e-154 s, 1/Δt² is infinite and every step fails)",
        ge=MIN_DT,
    )  # fmt: skip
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
        rule="≤ `dt`", absent=f"`dt`/{2**DEFAULT_HALVINGS}, not below 1e-100 s", ge=MIN_DT,
    )  # fmt: skip
    max_cell_fraction: Num = _field(
        CORE_DEFAULTS["time.max_cell_fraction"],
        doc="the MPM CFL rule: a step in which a material point would move more than this many cells fails before "
        "it commits and is retried at half its Δt; Δt only grows when the last step's largest move, scaled to the "
        "doubled Δt, stays within it",
        gt=0, le=1,
    )  # fmt: skip

    integrator: IntegratorName = _field(
        CORE_DEFAULTS["time.integrator"],
        doc="`dynamic`: each step carries the momentum of the last, by backward Euler or the θ-method of `theta`. "
        "`quasi_static`: every step "
        "starts from rest, so the walls move by `velocity × Δt` a step and the grains relax to equilibrium with "
        "them; the only inertia left is the drag M u/Δt², which falls as (t_e/Δt)² for a grain of elastic time "
        "t_e = D/c_p (about 40 µs for a 3 mm grain with λ + 2μ = 6 MPa and 990 kg/m³). On a grain whose centre "
        "moves at v_c the forces on it add up to that drag, m v_c/Δt, instead of zero (`cargo test --test "
        "quasi_static`): a fast wall with short steps is not static. Point velocities are then the step's rate "
        "u/Δt",
    )
    theta: Num = _field(
        CORE_DEFAULTS["time.theta"],
        doc="θ of Moreau and Jean's θ-method for a dynamic step: u = Δt (θ v_{n+1} + (1 − θ) v_n), the forces of "
        "the step weighted θ at its end and 1 − θ at its start, the contact impulse acting on v_{n+1}. 1 is backward "
        "Euler, which damps a vibration of period T by 1/√(1 + (2πΔt/T)²) a step; ½ is the trapezoidal rule, which "
        "keeps a linear vibration's amplitude at any Δt (see [method.md](method.md#the-θ-method))",
        rule='1 with `integrator = "quasi_static"`', ge=0.5, le=1,
    )  # fmt: skip

    @property
    def largest(self) -> float:
        """The largest Δt (s): time.dt_max, or time.dt."""
        return self.dt if self.dt_max is None else self.dt_max

    @property
    def smallest(self) -> float:
        """The smallest Δt (s): time.dt_min, or time.dt / 2^DEFAULT_HALVINGS but not below MIN_DT."""
        return max(self.dt / 2**DEFAULT_HALVINGS, MIN_DT) if self.dt_min is None else self.dt_min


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
        CORE_DEFAULTS["solver.coupling"],
        doc="how contact forces are updated between grain solves: `\"paper\"` uses the local relations of eqs. "
        "(6)–(7) with the lumped nodal masses; `\"delassus\"` solves the contact problem with each grain's condensed "
        "compliance (its factorised tangent). The paper's update stalls where a contact node holds a sliver of mass "
        "(the §6.1 grain at h = 1 mm, Δt = 0.1 µs with `contact_detection = \"node\"`, see "
        "[method.md](method.md)); `\"delassus\"` converges in about two passes",
    )
    contact_detection: DetectionName = _field(
        CORE_DEFAULTS["solver.contact_detection"],
        doc="where a grain meets a wall or another grain: `\"node\"` is the paper's rule (a node with "
        "grain mass on or beyond the wall plane, or with both grains' mass: contact acts up to one cell before the "
        "material touches, over a whole row of nodes at once); `\"gap\"` takes the nodes of the material points "
        "whose surface (centre moved over the step, less half the point size) reaches the wall or the partner's "
        "points, on the wall side of each point: contact starts when the material touches; `\"point\"`, the default, "
        "holds each "
        "material point whose surface comes within half its size of the wall, or of the other grain's surface "
        "(each grain's points against the other's), at the material on its rim that faces the wall or the "
        "partner, which the point's own motion carries, so no point goes into a wall or another grain and the "
        "force acts where the material touches; with quadratic B-splines it meets the finite-strain FE "
        "reference within 2.8 % at h = D/20 (see [method.md](method.md#contacts-at-material-points)). A grain "
        "held at points between frictionless plates starts to turn at large strain (from d/D ≈ 0.038 at "
        "h = D/10), which its force does not feel, and a frictionless stack of two disks slides apart sooner "
        "than with `\"gap\"` (`tests/verification/test_pair_fe.py`). Point contacts are made for B-splines: with "
        "bilinear shape functions a block sliding down a frictional incline (`crates/core/tests/friction.rs`) "
        "fails its contact update at Δt = 0.1 ms (the adaptive step retries it at half), where the gap rule and "
        "B-spline point contacts run",
    )
    contact_normal: NormalName = _field(
        CORE_DEFAULTS["solver.contact_normal"],
        doc="normal of a grain–grain contact, from the two grains' nodal mass gradients d_i = ∇m^β_i − ∇m^α_i "
        "(pointing from β to α): `\"node\"` is the paper's, each node its own d_i/‖d_i‖ (with point contacts, "
        "each point's d interpolated over its stencil's shared nodes, or the pair's Σ_i d_i where that faces away "
        "from it); `\"pair\"` normalises Σ_i d_i over the pair's shared nodes, one normal per pair. Per-node "
        "normals tilt at the rim of a contact patch, so a sliding contact ploughs into its own rim (a block sliding "
        "on a block decelerates at 1.21 μg instead of μg, `cargo test --test friction -- --nocapture`); one normal "
        "per pair assumes the pair touches in one place, as convex grains do",
    )
    newton_tol_displacement: Num = _field(
        CORE_DEFAULTS["solver.newton_tol_displacement"], doc="ε₁ of eq. 16: relative displacement-increment tolerance", gt=0, lt=1
    )
    newton_tol_energy: Num = _field(
        CORE_DEFAULTS["solver.newton_tol_energy"], doc="ε₂ of eq. 16: relative energy tolerance", gt=0, lt=1
    )
    newton_tol_residual: Num = _field(
        CORE_DEFAULTS["solver.newton_tol_residual"],
        doc="residual guard: ‖R‖ below this fraction of the size of R's terms (inertia, internal, external and "
        "contact forces)",
        gt=0, lt=1,
    )  # fmt: skip
    newton_max_iterations: int = _field(
        CORE_DEFAULTS["solver.newton_max_iterations"], doc="Newton iterations per step before the step fails", ge=1, le=MAX_NEWTON_ITERATIONS
    )
    newton_reuse_contraction: Num = _field(
        CORE_DEFAULTS["solver.newton_reuse_contraction"],
        doc="a Newton iteration reuses the step's last factorised tangent (a chord step: no tangent assembled or "
        "factorised) while the previous iteration cut ‖R‖ below this fraction, in the first half of "
        "`newton_max_iterations`, also where E cannot resolve the step's decrease (the residual guard and the next "
        "iteration's contraction check it there, as they check a Newton step); 0 gives plain Newton, a fresh "
        "tangent at every iteration (quadratic near the solution, `cargo test --test newton_convergence`)",
        ge=0,
        lt=1,
    )
    contact_tol: Num = _field(
        CORE_DEFAULTS["solver.contact_tol"],
        doc="the coupled iteration stops when both the relative change of the contact forces between iterations and "
        "their relative violation of the Signorini and Coulomb conditions, ‖f − proj(f − (m*/Δt) v)‖/‖f‖, are "
        "below it",
        gt=0, lt=1,
    )  # fmt: skip
    contact_max_iterations: int = _field(
        CORE_DEFAULTS["solver.contact_max_iterations"], doc="grain solves per step in the coupled iteration before the step fails", ge=1,
        le=MAX_CONTACT_ITERATIONS,
    )  # fmt: skip
    threads: int = _field(
        0, doc="worker threads; 0 means all cores (the pool starts them all when the model is built)", ge=0,
        le=MAX_THREADS,
    )  # fmt: skip
    max_memory: Num | None = _field(
        None, unit="bytes",
        doc=f"a scenario whose estimated memory is above this is refused before anything is built: about "
        f"{MEMORY_PER_POINT['bilinear'] / 1e3:g} kB per material point with bilinear shape functions (measured "
        f"2.1–2.5 kB) and {MEMORY_PER_POINT['quadratic_bspline'] / 1e3:g} kB with quadratic B-splines (measured "
        f"2.2–4.6 kB; `config.MEMORY_PER_POINT`) plus {MEMORY_BASE / 1e6:g} MB, points estimated from the grains' "
        "areas. Set it to run beyond this machine's memory, e.g. on several MPI nodes",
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
        "with equal-area points (total area exactly πR², outer ring on the circle; each outer point stands for the "
        "circle's arc between its neighbours, which its point contacts hold, so that the disk rolls on its circle: "
        "see \"The surface of a grain\" in [method.md](method.md)); `\"lattice\"`, the centres of "
        "the `points_per_cell²` sub-cells of each cell inside the disk (area off by the boundary sub-cells, and "
        "flat facets of width ~√(R h/ppc) that make the first contact a flat punch: on the §6.1 grain at h = D/20 "
        "the plate force at d/D = 0.01 is 41 % above the classical solution with the lattice, 0.6 % below it with rings; "
        "measured with `softgrain run examples/single_grain/demo.toml -o out --set "
        "discretisation.point_layout=lattice`)",
    )
    transfer: TransferName = _field(
        CORE_DEFAULTS["discretisation.transfer"],
        doc="how velocity passes between points and grid: `\"flip\"`, the point gains the grid's velocity increment "
        "(blended with PIC by `pic_fraction`); `\"apic\"`, the point takes the grid's velocity and its affine part "
        "B_p, which the next P2G gives back (Jiang et al. 2015): linear and angular momentum are conserved and a "
        "rigid rotation is carried exactly (see \"Rotation\" in [method.md](method.md))",
    )
    pic_fraction: Num = _field(
        CORE_DEFAULTS["discretisation.pic_fraction"], doc="PIC/FLIP blend of the velocity update: 0 is pure FLIP, 1 is pure PIC",
        rule="only with `transfer = \"flip\"`", ge=0, le=1,
    )  # fmt: skip
    anti_locking: AntiLockingName = _field(
        CORE_DEFAULTS["discretisation.anti_locking"],
        doc="`\"fbar\"`: the volume change of a step is averaged over the points of each grid cell (F-bar, with its "
        "consistent tangent), which removes the volumetric locking of bilinear MPM at ν → 0.5; `\"none\"`: each "
        "point's own F, as in the paper. On the §6.1 grain (λ = 100 MPa, ν = 0.49, h = D/10) F-bar lowers the plate "
        "force by 17–26 %, from 14–34 % above the classical solution to within 5.6 % of it "
        "(`pytest -s tests/verification/test_single_grain.py -k fbar`)",
    )
    shape_functions: ShapeFunctionsName = _field(
        CORE_DEFAULTS["discretisation.shape_functions"],
        doc="the grid's shape functions, for every grain and every phase (P2G, the implicit step and its tangent, "
        "G2P, contact nodes and normals): `\"quadratic_bspline\"`, C¹ tensor-product quadratic B-splines, 3 × 3 nodes "
        "per point, which converge to the finite-strain FE reference as h is refined (with point contacts within 2.4 % "
        "of it at h = D/20 to d/D = 0.1) at two to three times the cost of a step; `\"bilinear\"`, the paper's, 2 × 2 "
        "nodes per point, whose ∇N jumps where a point crosses a cell edge, so that under large compression each "
        "crossing loses part of the deformation from F (30–40 % of the force at d/D = 0.1, not less on finer grids: "
        "see \"The single grain at large strain\" in [method.md](method.md)). With bilinear, use `solver.contact_detection "
        "= \"gap\"`",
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

    @property
    def inward_speed(self) -> float:
        """The wall's speed along its normal, into the domain (m/s): the rate of the displacement
        that `stop.wall_displacement` measures (the core's `Wall::displacement`)."""
        return float(np.dot(self.velocity, self.normal))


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


def _array_of_tables(name: str, at_least_one: bool = False, alternative: str = "") -> str:
    """The ``expect`` of a top-level array of tables: ``an array of tables [[name]]``, then ``(at least
    one)`` where it may not be empty, and ``alternative``, what may stand in for its elements."""
    return f"an array of tables [[{name}]]" + (" (at least one)" if at_least_one else "") + alternative


class _TopLevel(BaseModel):
    """Shape of the top level only; the tables are validated one by one."""

    model_config = ConfigDict(strict=True, extra="forbid")
    gravity: Vec2 = _field((0.0, 0.0), unit="m/s^2", doc="gravitational acceleration `[gx, gy]`")
    time: dict = _field(doc="time stepping", expect="a table [time]")
    stop: dict = _field({}, doc="stop conditions", expect="a table [stop]")
    solver: dict = _field({}, doc="solver settings", expect="a table [solver]")
    discretisation: dict = _field(doc="grid and material points", expect="a table [discretisation]")
    material: list[dict] = _field(doc="materials", expect=_array_of_tables("material", at_least_one=True), min_length=1)
    grain: list[dict] = _field(
        [], doc="grains", expect=_array_of_tables("grain", at_least_one=True, alternative=", or a [packing] file"),
        rule="at least one grain in total with `[packing]`",
    )  # fmt: skip
    wall: list[dict] = _field([], doc="rigid walls", expect=_array_of_tables("wall"))
    friction: list[dict] = _field([], doc="friction between materials", expect=_array_of_tables("friction"))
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
