"""The checks across fields (``_cross_checks``): stop conditions, names and references, λ, the
cell size, the memory estimate (``estimate_resources``), the grid's range, grains against walls
and overlapping grains."""

from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..measures import find_box
from .messages import MAX_LISTED, MISSING, Problem, _expect, _fields, _known_text, _Lister, _pattern
from .packing import _PackedRows
from .schema import (
    MAX_GRID_CELLS, MAX_STEPS, MEMORY_BASE, MEMORY_PER_POINT, MIN_CELLS_PER_DIAMETER, TOUCH_TOL, DiscretisationConfig,
    FrictionConfig, GrainConfig, MaterialConfig, SolverConfig, StopConfig, TimeConfig, WallConfig, _TopLevel,
)  # fmt: skip

#: Overlaps are looked for among each grain's this many nearest centres first (`_check_overlaps`).
NEAREST_FOR_OVERLAPS = 8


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
            + _check_stop_in_reach(tables["time"], tables["stop"], walls)
            + _check_lambda(arrays["material"])
            + _check_grain_materials(arrays["grain"], material_names)
            + _check_friction_pairs(arrays["friction"], material_names)
            + _check_cell_size(tables["discretisation"], grains)
            + _check_memory(tables["solver"], tables["discretisation"], grains)
            + _check_transfer(tables["discretisation"])
            + _check_theta(tables["time"])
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
    stop.phi the box's width or height to shrink (the grains' volume only shrinks under load; a
    box that gets no smaller never reaches a Φ above its initial one)."""
    if stop is None:
        return []
    problems = []
    watched = [w for w in walls if w.name == stop.wall]
    if stop.wall_displacement is not None and watched:
        w = watched[0]
        if w.inward_speed <= 0:
            problems.append(("stop.wall_displacement", stop.wall_displacement,
                             f"is never reached: wall {w.name!r} moves at {list(w.velocity)} m/s, not along its "
                             f"normal {list(w.normal)} (into the domain); move it along the normal, or stop by time.end"))  # fmt: skip
    box = find_box([w.normal for w in walls])
    if box is None:
        return problems
    v = np.array([w.velocity for w in walls], dtype=float)
    inward = [walls[i].inward_speed for i in (box.left, box.right, box.bottom, box.top)]
    if stop.vertical_strain is not None and v[box.top, 1] - v[box.bottom, 1] >= 0:
        problems.append(("stop.vertical_strain", stop.vertical_strain,
                         "is never reached: the box's top and bottom walls do not approach each other"))  # fmt: skip
    width_rate, height_rate = v[box.right, 0] - v[box.left, 0], v[box.top, 1] - v[box.bottom, 1]
    if stop.phi is not None and max(inward) <= 0:
        problems.append(("stop.phi", stop.phi, "is never reached: no wall of the box moves in"))
    elif stop.phi is not None and width_rate >= 0 and height_rate >= 0:
        rates = f"its width changes at {width_rate:+g} m/s, its height at {height_rate:+g} m/s"
        problems.append(("stop.phi", stop.phi, f"is never reached: the box gets no smaller ({rates}): a wall that "
                         "moves in is outpaced by the wall opposite"))  # fmt: skip
    return problems


def _check_stop_in_reach(time: TimeConfig | None, stop: StopConfig | None, walls: list[WallConfig]) -> list[Problem]:
    """Stop conditions that the walls' prescribed motion brings about only after more than
    MAX_STEPS steps of the largest Δt (``time.dt_max``, else ``time.dt``): a watched wall moving
    in at 1e-300 m/s, ``time.end = 1e300``. Such a run is merely slow for :class:`ProgressWatch`
    (its fraction grows at every step) and would never end. Refused when every condition it has is
    that far: one within reach ends it. ``stop.phi`` is not judged (the grains' volume may shrink),
    nor are conditions that are never reached (:func:`_check_stop_reachable`)."""
    if time is None or (stop is not None and stop.phi is not None):
        return []
    dt = time.dt_max if time.dt_max is not None else time.dt
    far = []  # (key, value, the simulated time it needs at least (s), why)
    if time.end is not None:
        far.append(("time.end", time.end, time.end, "the run's end time"))
    if stop is not None and stop.wall_displacement is not None:
        watched = [w for w in walls if w.name == stop.wall]
        speed = float(np.dot(watched[0].velocity, watched[0].normal)) if watched else 0.0
        if not speed > 0:
            return []
        far.append(("stop.wall_displacement", stop.wall_displacement, stop.wall_displacement / speed,
                    f"wall {stop.wall!r} moving in at {speed:.3g} m/s"))  # fmt: skip
    if stop is not None and stop.vertical_strain is not None:
        box = find_box([w.normal for w in walls])
        if box is None:
            return []
        top, bottom = walls[box.top], walls[box.bottom]
        height, rate = top.point[1] - bottom.point[1], top.velocity[1] - bottom.velocity[1]
        if not (height > 0 and rate < 0):
            return []
        far.append(("stop.vertical_strain", stop.vertical_strain, -height * math.expm1(stop.vertical_strain) / -rate,
                    f"the box's height of {height:.3g} m falling at {-rate:.3g} m/s"))  # fmt: skip
    if not far or any(seconds / dt <= MAX_STEPS for _, _, seconds, _ in far):
        return []
    return [(key, value, f"is reached after {seconds:.3g} s ({why}), more than {MAX_STEPS:.0e} steps of at most "
             f"time.dt_max = {dt:g} s, and no other stop comes sooner: the run would never end; choose a stop that "
             f"comes sooner, or move the walls faster")  # fmt: skip
            for key, value, seconds, why in far]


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
    expect = f"{_expect(_fields(_TopLevel)['grain'])}: at least one grain in total"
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


def memory_estimate(points: float, shape_functions: str) -> float:
    """Bytes a run of this many material points holds with these shape functions
    (:data:`MEMORY_PER_POINT`)."""
    return MEMORY_BASE + MEMORY_PER_POINT[shape_functions] * points


def format_bytes(n: float) -> str:
    unit, size = next(((u, x) for u, x in (("TB", 1e12), ("GB", 1e9)) if n >= x), ("MB", 1e6))
    return f"{n / size:.3g} {unit}"


def estimate_resources(disc: DiscretisationConfig, diameters: np.ndarray) -> Resources:
    """Material points (a disk's area over the cell's, times points_per_cell²), the nodes of
    the grains' grid windows (each (d/h + 3)², the stencil's reach included) and memory
    (:func:`memory_estimate`). Floats throughout: a tiny cell size must give a huge
    number, not an overflow."""
    cells = np.asarray(diameters, dtype=float) / disc.cell_size
    points = float(np.sum(np.pi / 4 * cells**2)) * disc.points_per_cell**2
    nodes = float(np.sum((cells + 3.0) ** 2))
    return Resources(int(min(points, 1e30)), int(min(nodes, 1e30)), memory_estimate(points, disc.shape_functions))


def machine_memory() -> float:
    """Physical memory of this machine (bytes); inf where the OS does not say."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def _check_memory(solver: SolverConfig | None, disc: DiscretisationConfig | None, grains: _GrainArrays) -> list[Problem]:
    if solver is None or disc is None or len(grains.diameters) == 0:
        return []
    need = estimate_resources(disc, grains.diameters)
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


def _check_theta(time: TimeConfig | None) -> list[Problem]:
    if time is None or time.integrator == "dynamic" or time.theta == 1:
        return []
    allowed = 'only with integrator = "dynamic" (a quasi-static step carries no momentum); leave it out'
    return [("time.theta", time.theta, allowed)]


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
    from scipy.spatial import cKDTree  # half a second to import: only scenarios of several grains need it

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
