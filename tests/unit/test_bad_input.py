"""THE catalogue of bad input: every kind of invalid input a user can give, each case
expecting one clear error that names the key (or the file and the line), and, through
`softgrain run`, exit code 2, one message and nothing written.

Three tables:

* ``SCENARIO_CASES``: a change to a valid scenario file (its dict, its TOML text, a
  packing file beside it, ``--set`` overrides), each bad input once. Each is checked by
  ``load_scenario``: one ``ScenarioError`` whose problems are exactly those listed (key
  and value as given), the message saying what is allowed. ``CLI_CASES``, one of each way
  in and each kind of check, are checked through ``softgrain run`` as well (exit code 2,
  ``softgrain: invalid scenario in FILE:`` then one line per problem, no traceback, the
  output directory never created, no file added or changed): in this process through
  ``cli.main``, and one as a process of its own. The scenario is loaded before
  anything is built or written, so every ScenarioError takes the same way out.
* ``OUTPUT_CASES``: output directories that exist, are files, or cannot be written
  (``OutputError``).
* ``CHECKPOINT_CASES``: ``softgrain run --restart`` of checkpoints that are missing,
  not HDF5, truncated, corrupt, of another version or that do not match their model
  (``CheckpointError``), or into the directory of another run.

Each of the last two is checked through ``softgrain run`` (exit code 2, one line
``softgrain: ...`` naming the file or directory, nothing under the test's directory
created or changed, not even an empty output directory) and, where it has one, through
its Python call (the error type).

The comment beside a case names the deeper test of the same input, where there is one.
Then property-based tests (``SOFTGRAIN_FUZZ=10`` runs ten times their examples): random
packing files are accepted or rejected with a ScenarioError, never another exception;
and random small scenarios that load build a native model and step without any exception
but softgrain's own (a Rust panic is a ``pyo3_runtime.PanicException``, a BaseException,
and fails the test).
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import threading
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import h5py
import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from softgrain import checkpoint as ckpt
from softgrain import config
from softgrain.cli import main
from softgrain.analysis import write_analysis
from softgrain.config import load_scenario
from softgrain.errors import CheckpointError, OutputError, ScenarioError, SoftgrainError, SolverError
from softgrain.io import prepare_output_dir, read_series
from softgrain.simulation import Simulation

from ..conftest import DEMO, SMALL


def base() -> dict:
    """A valid scenario that builds in milliseconds: one D = 20 mm rubber grain (316 points
    at h = 2 mm) between a fixed bottom wall and a top wall moving down."""
    return {
        "time": {"dt": 1e-6},
        "stop": {"wall": "top", "wall_displacement": 2e-3},
        "discretisation": {"cell_size": 2e-3},
        "material": [{"name": "rubber", "model": "neo_hookean", "lambda": 100e6, "mu": 1.5e6, "density": 990}],
        "grain": [{"center": [0.0, 0.01], "diameter": 0.02, "material": "rubber"}],
        "wall": [
            {"name": "bottom", "point": [0.0, 0.0], "normal": [0, 1]},
            {"name": "top", "point": [0.0, 0.02], "normal": [0, -1], "velocity": [0, -0.5]},
        ],
    }


#: A packing file with one grain that fits beside grain[0], between the two walls.
GOOD_PACK = "x,y,diameter\n0.05,0.01,0.02\n"


@dataclass(frozen=True)
class Case:
    """A bad scenario: ``change`` edits the base dict, ``text`` edits its TOML text,
    ``pack`` is the text (or bytes) of ``pack.csv`` beside it (then a ``[packing]`` table
    on it, material ``rubber``, is added), ``sets`` are ``--set`` overrides. ``problems``:
    the problems expected, exactly, each as its line of the message starts, the key and
    the value as given (``time.dt = 'abc'``, ``time.dt = <missing>``); ``says``: substrings
    of the message, what is allowed. ``{pack}``, ``{dir}`` and ``{scenario}`` stand for the
    paths of the packing file, of the directory of both and of the scenario file."""

    change: Callable[[dict], object] | None = None
    problems: tuple[str, ...] = ()
    says: tuple[str, ...] = ()
    sets: tuple[str, ...] = ()
    pack: str | bytes | None = None
    text: Callable[[str], str] | None = None


def _parent(raw: dict, path: str) -> tuple[dict | list, str | int]:
    """The table or array holding the dotted ``path`` (list indices as numbers; missing
    tables made on the way) and the last part of ``path``."""
    *parents, last = path.split(".")
    node = raw
    for p in parents:
        node = node[int(p)] if isinstance(node, list) else node.setdefault(p, {})
    return node, int(last) if isinstance(node, list) else last


def _set(path: str, value: object) -> Callable[[dict], None]:
    """A change setting the dotted ``path`` to ``value``."""

    def change(raw: dict) -> None:
        node, last = _parent(raw, path)
        node[last] = value

    return change


def _delete(path: str) -> Callable[[dict], None]:
    def change(raw: dict) -> None:
        node, last = _parent(raw, path)
        del node[last]

    return change


def _rename(path: str, new: str) -> Callable[[dict], None]:
    """A change renaming the key at the dotted ``path`` to ``new``, its value kept."""

    def change(raw: dict) -> None:
        node, last = _parent(raw, path)
        node[new] = node.pop(last)

    return change


def _grain(center, diameter=0.02, material="rubber") -> Callable[[dict], None]:
    return lambda raw: raw["grain"].append({"center": list(center), "diameter": diameter, "material": material})


def _friction(materials: object, coefficient: object = 0.3) -> Callable[[dict], None]:
    """A change giving one [[friction]] table of ``materials`` and ``coefficient`` (None: none)."""
    table = {"materials": materials} | ({} if coefficient is None else {"coefficient": coefficient})
    return lambda raw: raw.__setitem__("friction", [dict(table)])


def _two_pairs(raw: dict) -> None:
    """A second material, steel, and the pair rubber-steel given twice, in either order."""
    raw["material"].append({"name": "steel", "model": "linear_elastic", "lambda": 1e11, "mu": 8e10, "density": 7800})
    raw["friction"] = [
        {"materials": ["rubber", "steel"], "coefficient": 0.3},
        {"materials": ["steel", "rubber"], "coefficient": 0.4},
    ]


def _each(name: str, path: str, values: list, says: tuple[str, ...], also: tuple[str, ...] = ()) -> dict[str, Case]:
    """The cases ``name (VALUE)`` setting ``path`` (as `_set`) to each of ``values``: each a
    problem on its key (``grain.0.center``: ``grain[0].center``) with that value, and ``also``."""
    key = re.sub(r"\.(\d+)", r"[\1]", path)
    return {f"{name} ({v!r})": Case(_set(path, v), (f"{key} = {v!r}", *also), says) for v in values}


def _still_box(stop: dict) -> Callable[[dict], None]:
    """The base's grain in a box of four walls none of which moves, stopped by ``stop``."""

    def change(raw: dict) -> None:
        raw["wall"] = [
            {"name": "left", "point": [-0.02, 0.0], "normal": [1, 0]},
            {"name": "right", "point": [0.02, 0.0], "normal": [-1, 0]},
            {"name": "bottom", "point": [0.0, 0.0], "normal": [0, 1]},
            {"name": "top", "point": [0.0, 0.02], "normal": [0, -1]},
        ]
        raw["stop"] = stop

    return change


def _moving_box(stop: dict, bottom: list, top: list, left: list = (0, 0)) -> Callable[[dict], None]:
    """The base's grain in a box of four walls, the bottom, top and left ones moving at these
    velocities (m/s), stopped by ``stop``."""

    def change(raw: dict) -> None:
        _still_box(stop)(raw)
        for wall, velocity in zip(raw["wall"], (left, (0, 0), bottom, top)):
            wall["velocity"] = list(velocity)

    return change


_PACK_LINE = "{pack}, line"

SCENARIO_CASES: dict[str, Case] = {
    # -- unknown keys --------------------------------------------------------------------
    "unknown top-level key": Case(
        _set("colour", "red"), ("colour = 'red'",), ("unknown key; allowed keys: gravity, time",)),
    "unknown key in a table": Case(
        _set("solver.frobnicate", 1), ("solver.frobnicate = 1",), ("unknown key; allowed keys: coupling",)),
    "unknown key by --set": Case(
        sets=("output.colour=1",), problems=("output.colour = 1",), says=("unknown key; allowed keys: every",)),
    "unknown table by --set": Case(
        sets=("tme.dt=1e-6",), problems=("tme.dt = 1e-06",), says=("unknown table 'tme'", "did you mean 'time'?")),
    "unknown table by --set, nothing like it": Case(
        sets=("foo.bar=1",), problems=("foo.bar = 1",),  # was: the file's order ('material', 'grain', ..., 'time')
        says=("foo.bar = 1: unknown table 'foo'; known: 'time', 'stop', 'solver', 'discretisation', 'material', "
              "'grain', 'wall', 'packing', 'output'",)),
    "misspelt table by --set": Case(
        sets=("tiem.dt=1e-6",), problems=("tiem.dt = 1e-06",),
        says=("unknown table 'tiem'; did you mean 'time'? known: 'time', 'stop', 'solver', 'discretisation', "
              "'material', 'grain', 'wall', 'packing', 'output'",)),
    "override without =": Case(  # test_config.py::test_parse_override_rejects
        sets=("time.dt",), problems=("time.dt = 'time.dt'",), says=("expected an override KEY=VALUE",)),
    "override of an element out of range": Case(
        sets=("grain.3.diameter=0.01",), problems=("grain.3.diameter = 0.01",),
        says=("no element '3' in 'grain'; allowed: an index 0..0",)),
    "override of a wall no wall is named": Case(
        sets=("wall.left.friction=1",), problems=("wall.left.friction = 1",),
        says=("no element 'left' in 'wall'; allowed: an index 0..1 or a name (known: 'bottom', 'top')",)),
    "override of a material no material is named": Case(
        sets=("material.steel.mu=1",), problems=("material.steel.mu = 1",),
        says=("no element 'steel' in 'material'; allowed: an index 0..0 or a name (known: 'rubber')",)),
    "override inside a number": Case(
        sets=("time.dt.x=1",), problems=("time.dt.x = 1",), says=("'time.dt' is not a table or an array",)),
    "override of an empty dotted key": Case(
        sets=("time..dt=1",), problems=("time..dt = 'time..dt=1'",),
        says=("expected a dotted key such as material.rubber.lambda",)),
    # -- misspelt keys: a suggestion -----------------------------------------------------
    "misspelt optional key": Case(
        _set("solver.newton_max_iteration", 10), ("solver.newton_max_iteration = 10",),
        ("did you mean 'newton_max_iterations'?",)),
    "misspelt required key": Case(
        _set("discretisation", {"cel_size": 2e-3}),
        ("discretisation.cel_size = 0.002", "discretisation.cell_size = <missing>"),
        ("did you mean 'cell_size'?", "discretisation.cell_size = <missing>: required key missing")),
    "misspelt key by --set": Case(
        sets=("time.dtt=1e-6",), problems=("time.dtt = 1e-06",), says=("did you mean 'dt'?",)),
    "misspelt array of tables": Case(
        _rename("grain", "grains"), (f"grains = {base()['grain']!r}", "grain = <missing>"),
        ("unknown key; did you mean 'grain'?", "grain = <missing>: required key missing")),
    "misspelt [[wall]]": Case(
        _rename("wall", "walls"), (f"walls = {base()['wall']!r}", "stop.wall = 'top'"),
        ("unknown key; did you mean 'wall'?", "stop.wall = 'top': must name a [[wall]]; known: (none defined)")),
    "lambda by its attribute name": Case(
        _rename("material.0.lambda", "lam"), ("material[0].lam = 100000000.0", "material[0].lambda = <missing>"),
        ("unknown key; did you mean 'lambda'?", "material[0].lambda = <missing>: required key missing")),
    "misspelt wall name in stop.wall": Case(
        _set("stop.wall", "tpo"), ("stop.wall = 'tpo'",), ("must name a [[wall]]", "did you mean 'top'?")),
    # -- resources: refused before anything is built (issue 14) ---------------------------
    "cell size whose points cannot fit in memory": Case(
        _set("discretisation.cell_size", 1e-9), ("discretisation.cell_size = 1e-09",),
        ("the run would need about 1,256,637,061,435,917 material points", "more than this machine's memory")),
    "memory above solver.max_memory": Case(
        sets=("solver.max_memory=1e6",), problems=("discretisation.cell_size = 0.002",),
        says=("more than solver.max_memory (1 MB)", "or set solver.max_memory (bytes) if you know it fits")),
    # -- stops that never come: the run would never end (issue 14) ------------------------
    "watched wall moving away": Case(
        _set("wall.1.velocity", [0, 0.5]), ("stop.wall_displacement = 0.002",),
        ("stop.wall_displacement = 0.002: is never reached: wall 'top' moves at [0.0, 0.5] m/s, not along its "
         "normal [0.0, -1.0]",)),
    "watched wall at rest": Case(
        _set("stop.wall", "bottom"), ("stop.wall_displacement = 0.002",), ("wall 'bottom' moves at [0.0, 0.0] m/s",)),
    "vertical strain of a box that does not get lower": Case(
        _still_box({"vertical_strain": -0.1}), ("stop.vertical_strain = -0.1",),
        ("is never reached: the box's top and bottom walls do not approach each other",)),
    "packing fraction of a box no wall of which moves in": Case(
        _still_box({"phi": 0.9}), ("stop.phi = 0.9",),
        ("stop.phi = 0.9: is never reached: no wall of the box moves in",)),
    "packing fraction of a box that gets no smaller": Case(  # the top moves in, the bottom away faster
        _moving_box({"phi": 0.9}, bottom=(0, -0.5), top=(0, -0.1)), ("stop.phi = 0.9",),
        ("stop.phi = 0.9: is never reached: the box gets no smaller (its width changes at +0 m/s, its height at "
         "+0.4 m/s): a wall that moves in is outpaced by the wall opposite",)),
    # Issue 14: a stop reached only after more than MAX_STEPS steps passed validation, and the run
    # never ended (its progress grows at every step: not a stall).
    "watched wall moving in at 1e-300 m/s": Case(
        _set("wall.1.velocity", [0, -1e-300]), ("stop.wall_displacement = 0.002",),
        ("stop.wall_displacement = 0.002: is reached after 2e+297 s (wall 'top' moving in at 1e-300 m/s), more than "
         "1e+12 steps of at most time.dt_max = 1e-06 s, and no other stop comes sooner: the run would never end",)),
    "end time beyond every step count": Case(
        _set("time.end", 1e300), ("stop.wall_displacement = 0.002", "time.end = 1e+300"),
        ("time.end = 1e+300: is reached after 1e+300 s (the run's end time)",), sets=("wall.1.velocity=[0, -1e-300]",)),
    "vertical strain of a box that gets lower at 1e-20 m/s": Case(
        _moving_box({"vertical_strain": -0.1}, bottom=(0, 0), top=(0, -1e-20)), ("stop.vertical_strain = -0.1",),
        ("is reached after 1.9e+17 s (the box's height of 0.02 m falling at 1e-20 m/s)",)),
    "packing fraction without a box": Case(
        _set("stop", {"phi": 0.9}), ("stop.phi = 0.9",),
        ("needs four [[wall]]s with normals [1, 0], [-1, 0], [0, 1], [0, -1] (one each) bounding the box",)),
    "packing fraction of one": Case(
        _set("stop", {"phi": 1.0}), ("stop.phi = 1.0",), ("expected a finite number in (0, 1)",)),
    "packing fraction of zero": Case(
        _set("stop", {"phi": 0.0}), ("stop.phi = 0.0",), ("expected a finite number in (0, 1)",)),
    "vertical strain of extension": Case(
        _set("stop", {"vertical_strain": 0.1}), ("stop.vertical_strain = 0.1",),
        ("expected a finite number in (-10, 0)",)),
    "misspelt element name by --set": Case(
        sets=("material.rubbr.mu=1e6",), problems=("material.rubbr.mu = 1000000.0",), says=("did you mean 'rubber'?",)),
    # -- wrong types ---------------------------------------------------------------------
    **_each("string for the time step", "time.dt", ["1e-6", "abc"],
            ("expected a finite number >= 1e-100 (s); got a string",)),
    "boolean for a number": Case(
        _set("material.0.density", True), ("material[0].density = True",), ("got a boolean",)),
    "boolean for the time step": Case(
        _set("time.dt", True), ("time.dt = True",), ("expected a finite number >= 1e-100 (s); got a boolean",)),
    "float for an integer": Case(
        _set("output.every", 2.5), ("output.every = 2.5",), ("expected an integer in [1, 1e+12]",)),
    "float for points per cell": Case(
        _set("discretisation.points_per_cell", 2.0), ("discretisation.points_per_cell = 2.0",),
        ("expected an integer in [1, 8]; got a number",)),
    "number for a vector": Case(
        _set("grain.0.center", 0.01), ("grain[0].center = 0.01",), ("expected an array [x, y] of 2 finite numbers",)),
    **_each("bad centre", "grain.0.center", [[0.0], [0, 0.01, 0], "0 0.01", [0, "x"], [0, math.nan], [True, 0.01]],
            ("expected an array [x, y] of 2 finite numbers (m)",)),
    "centre of nested arrays": Case(  # was: "got an array of 2 items", as if it were the right shape
        _set("grain.0.center", [[0.0], [0.01]]), ("grain[0].center = [[0.0], [0.01]]",),
        ("got an array of 2 items, of which item 0 is an array of 1 item",)),
    "vector of three": Case(
        _set("wall.1.velocity", [0, -0.5, 0]), ("wall[1].velocity = [0, -0.5, 0]",), ("expected an array [x, y]",)),
    "table for an array of tables": Case(
        lambda raw: raw.__setitem__("grain", raw["grain"][0]), (f"grain = {base()['grain'][0]!r}",),
        ("expected an array of tables [[grain]] (at least one), or a [packing] file; got a table",)),  # was: "[[grain]]; got"
    "table for [[friction]]": Case(
        lambda raw: raw.__setitem__("friction", {"materials": ["rubber", "rubber"], "coefficient": 0.3}),
        ("friction = {'materials': ['rubber', 'rubber'], 'coefficient': 0.3}",),
        ("expected an array of tables [[friction]]; got a table",)),
    "table for [[material]]": Case(
        lambda raw: raw.__setitem__("material", raw["material"][0]), (f"material = {base()['material'][0]!r}",),
        ("expected an array of tables [[material]] (at least one); got a table",)),
    "number for a table": Case(
        _set("time", 5), ("time = 5",), ("expected a table [time]; got an integer",)),
    "unknown shape functions": Case(
        _set("discretisation.shape_functions", "gimp"), ("discretisation.shape_functions = 'gimp'",),
        ("one of 'bilinear', 'quadratic_bspline'",)),
    "unknown transfer": Case(
        _set("discretisation.transfer", "affine"), ("discretisation.transfer = 'affine'",), ("one of 'flip', 'apic'",)),
    "PIC blend with APIC": Case(
        sets=("discretisation.transfer=apic", "discretisation.pic_fraction=0.5"),
        problems=("discretisation.pic_fraction = 0.5",),
        says=('only with transfer = "flip"',)),
    "infinite angular velocity": Case(
        _set("grain.0.angular_velocity", math.inf), ("grain[0].angular_velocity = inf",),
        ("expected a finite number",)),
    **_each("unknown coupling", "solver.coupling", ["fast", "staggered"], ("expected one of 'delassus', 'paper'",)),
    **_each("unknown constitutive model", "material.0.model", ["hooke", "hookean"],
            ("expected one of 'linear_elastic', 'saint_venant_kirchhoff', 'neo_hookean'",)),
    "array element not a table": Case(
        lambda raw: raw["grain"].append(3), ("grain[1] = 3",), ("expected a table",)),
    # -- missing required keys -----------------------------------------------------------
    "missing time.dt": Case(
        _delete("time.dt"), ("time.dt = <missing>",),
        ("time.dt = <missing>: required key missing; expected a finite number >= 1e-100",)),
    "missing shear modulus": Case(
        _delete("material.0.mu"), ("material[0].mu = <missing>",),
        ("material[0].mu = <missing>: required key missing",)),
    "missing density": Case(
        _delete("material.0.density"), ("material[0].density = <missing>",),
        ("required key missing; expected a finite number > 0 (kg/m^3)",)),
    "missing lambda": Case(
        _delete("material.0.lambda"), ("material[0].lambda = <missing>",),
        ("required key missing; expected a finite number (Pa)",)),
    "missing constitutive model": Case(
        _delete("material.0.model"), ("material[0].model = <missing>",),
        ("required key missing; expected one of 'linear_elastic', 'saint_venant_kirchhoff', 'neo_hookean'",)),
    "missing material name": Case(
        _delete("material.0.name"), ("material[0].name = <missing>", "grain[0].material = 'rubber'"),
        ("required key missing; expected a non-empty string", "unknown material; known: (none defined)")),
    "missing grain centre": Case(
        _delete("grain.0.center"), ("grain[0].center = <missing>",),
        ("grain[0].center = <missing>: required key missing",)),
    "missing wall normal": Case(
        _delete("wall.0.normal"), ("wall[0].normal = <missing>",), ("wall[0].normal = <missing>",)),
    "missing [time]": Case(
        _delete("time"), ("time = <missing>",), ("required key missing; expected a table [time]",)),
    "missing [discretisation]": Case(
        _delete("discretisation"), ("discretisation = <missing>",),
        ("required key missing; expected a table [discretisation]",)),
    "missing [[material]]": Case(
        _delete("material"), ("material = <missing>",), ("material = <missing>: required key missing",)),
    "missing [[grain]]": Case(
        _delete("grain"), ("grain = <missing>",),
        ("required key missing; expected an array of tables [[grain]] (at least one), or a [packing] file",)),
    "no grain at all": Case(
        _set("grain", []), ("grain = []",), ("or a [packing] file: at least one grain in total",)),
    "no stop condition": Case(
        _delete("stop"), ("time.end = <missing>",),
        ("give time.end or one of stop.wall_displacement, stop.phi, stop.vertical_strain",)),
    "stop displacement without a wall": Case(
        _delete("stop.wall"), ("stop.wall = <missing>",), ("required when stop.wall_displacement is given",)),
    # -- zero or negative sizes, moduli, densities ---------------------------------------
    "zero cell size": Case(
        _set("discretisation.cell_size", 0.0), ("discretisation.cell_size = 0.0",),
        ("expected a finite number > 0 (m)",)),
    "negative cell size": Case(
        _set("discretisation.cell_size", -2e-3), ("discretisation.cell_size = -0.002",), ("> 0 (m)",)),
    "zero diameter": Case(
        _set("grain.0.diameter", 0), ("grain[0].diameter = 0",), ("expected a finite number > 0 (m)",)),
    "negative diameter": Case(
        _set("grain.0.diameter", -0.02), ("grain[0].diameter = -0.02",), ("> 0 (m)",)),
    "zero shear modulus": Case(
        _set("material.0.mu", 0), ("material[0].mu = 0",), ("expected a finite number > 0 (Pa)",)),
    "negative shear modulus": Case(  # test_cli_run.py::test_bad_input_writes_nothing
        _set("material.0.mu", -1.5e6), ("material[0].mu = -1500000.0",), ("> 0 (Pa)",)),
    "lambda below the bulk bound": Case(
        _set("material.0.lambda", -2e6), ("material[0].lambda = -2000000.0",),
        ("lambda = -2e+06 Pa is not above the bound -2/3*mu = -1e+06 Pa",)),
    "lambda at the bulk bound": Case(
        _set("material.0.lambda", -1e6), ("material[0].lambda = -1000000.0",),
        ("lambda = -1e+06 Pa is not above the bound -2/3*mu = -1e+06 Pa",)),
    **_each("density not > 0", "material.0.density", [0, -990, -990.0], ("expected a finite number > 0 (kg/m^3)",)),
    "nan modulus by --set": Case(
        sets=("material.rubber.mu=nan",), problems=("material[0].mu = nan",),
        says=("expected a finite number > 0 (Pa)",)),
    "infinite density by --set": Case(
        sets=("material.0.density=inf",), problems=("material[0].density = inf",), says=("finite number",)),
    "zero wall normal": Case(
        _set("wall.0.normal", [0, 0]), ("wall[0].normal = [0, 0]",), ("must be a non-zero vector",)),
    "zero normal of the moving wall": Case(
        _set("wall.1.normal", [0, 0.0]), ("wall[1].normal = [0, 0.0]",), ("must be a non-zero vector",)),
    "duplicate wall name": Case(
        _set("wall.1.name", "bottom"), ("wall[1].name = 'bottom'", "stop.wall = 'top'"),
        ("duplicate name; wall[0] has the same name", "stop.wall = 'top': must name a [[wall]]")),
    **_each("bad wall name", "wall.1.name", ["top wall", "1top", "", "top-wall"],
            ("expected a name matching ^[A-Za-z][A-Za-z0-9_]*$", "stop.wall = 'top': must name a [[wall]]"),
            also=("stop.wall = 'top'",)),
    "duplicate material name": Case(
        lambda raw: raw["material"].append(dict(raw["material"][0])), ("material[1].name = 'rubber'",),
        ("duplicate name; material[0] has the same name",)),
    "negative wall friction": Case(
        _set("wall.0.friction", -0.1), ("wall[0].friction = -0.1",), ("expected a finite number >= 0",)),
    **{f"bad friction coefficient ({c!r})": Case(
        _friction(["rubber", "rubber"], c), (f"friction[0].coefficient = {c!r}",), ("expected a finite number >= 0",))
       for c in [-1, -0.1, math.nan, "0.3"]},
    "missing friction coefficient": Case(
        _friction(["rubber", "rubber"], None), ("friction[0].coefficient = <missing>",),
        ("required key missing; expected a finite number >= 0",)),
    **{f"friction materials not two names ({m!r})": Case(
        _friction(m), (f"friction[0].materials = {m!r}",),
        (f'expected an array of 2 material names, e.g. ["rubber", "steel"]; got {got}',))
       for m, got in [(["rubber"], "an array of 1 item"), ("rubber", "a string"),
                      (["rubber", "rubber", "rubber"], "an array of 3 items")]},
    **{f"friction material not a name ({m!r})": Case(  # was: "of which item 0 is a string", whichever was wrong
        _friction(m), (f"friction[0].materials = {m!r}",),
        (f"got an array of 2 items, of which item {got}, not a non-empty string",))
       for m, got in [(["rubber", 1], "1 is an integer (1)"), ([1, "rubber"], "0 is an integer (1)"),
                      (["", "rubber"], "0 is an empty string ('')"), (["rubber", ""], "1 is an empty string ('')"),
                      (["rubber", ["steel"]], "1 is an array of 1 item (['steel'])")]},
    "friction pair given twice": Case(
        _two_pairs, ("friction[1].materials = ('steel', 'rubber')",),
        ("duplicate pair; friction[0] gives the same pair (in either order)",)),
    "points per cell out of range": Case(
        _set("discretisation.points_per_cell", 0), ("discretisation.points_per_cell = 0",), ("in [1, 8]",)),
    "points per cell above the range": Case(
        _set("discretisation.points_per_cell", 9), ("discretisation.points_per_cell = 9",),
        ("expected an integer in [1, 8]",)),
    "negative thread count": Case(
        sets=("solver.threads=-1",), problems=("solver.threads = -1",), says=("expected an integer in [0, 1024]",)),
    "absurd thread count": Case(  # would hang building the thread pool (rayon spawns every thread)
        sets=("solver.threads=100000",), problems=("solver.threads = 100000",), says=("in [0, 1024]",)),
    "huge newton_max_iterations": Case(  # issue 14: an OverflowError traceback, exit 1
        sets=("solver.newton_max_iterations=100000000000000000000000000000",),
        problems=("solver.newton_max_iterations = 100000000000000000000000000000",),
        says=("in [1, 10000]",)),
    # Issue 14 (the hostile reading): an integer of more than Python's 4300 digits was a ValueError
    # traceback from tomllib, exit 1.
    "integer of 5000 digits by --set": Case(
        sets=(f"solver.threads={'9' * 5000}",), problems=("solver.threads = '999999999999...(5000 digits)'",),
        says=("an integer of 5000 digits, more than the 4300 that are read; every integer key has a bound",)),
    "integer of 5000 digits in the file": Case(
        text=lambda t: f"x = {'9' * 5000}\n{t}", problems=("{scenario}:1 = '999999999999...(5000 digits)'",),
        says=("an integer of 5000 digits, more than the 4300 that are read",)),
    "huge contact_max_iterations": Case(
        sets=("solver.contact_max_iterations=18446744073709551616",),
        problems=("solver.contact_max_iterations = 18446744073709551616",),
        says=("in [1, 100000]",)),
    "huge output.every": Case(
        sets=("output.every=18446744073709551616",), problems=("output.every = 18446744073709551616",),
        says=("in [1, 1e+12]",)),
    # -- time step -----------------------------------------------------------------------
    **_each("time step not a finite number >= 1e-100", "time.dt", [0, 0.0, -1e-7, -1e-6, math.nan, math.inf, -math.inf],
            ("expected a finite number >= 1e-100 (s)",)),
    "negative time step by --set": Case(
        sets=("time.dt=-1",), problems=("time.dt = -1",), says=("time.dt = -1: expected a finite number >= 1e-100 (s)",)),
    "infinite time step by --set": Case(
        sets=("time.dt=inf",), problems=("time.dt = inf",), says=("time.dt = inf: expected a finite number >= 1e-100 (s)",)),
    "time step whose square overflows": Case(  # issue 14: 1/Δt² overflowed, the step failed, "reduce time.dt"
        sets=("time.dt=1e-300",), problems=("time.dt = 1e-300",),
        says=("time.dt = 1e-300: expected a finite number >= 1e-100 (s)",)),
    "time step that underflows to zero by --set": Case(  # issue 14: was "time.dt = 0.0", not what was written
        sets=("time.dt=1e-400",), problems=("time.dt = '1e-400'",),
        says=("time.dt = '1e-400': 1e-400 is nearer 0 than the smallest positive double (about 4.9e-324) and would "
              "be read as 0.0, not the number written",)),
    "modulus that overflows to infinity by --set": Case(  # was "lambda = inf"
        sets=("material.rubber.lambda=1e400",), problems=("material.rubber.lambda = '1e400'",),
        says=("1e400 is larger than the largest double (about 1.8e308) and would be read as inf",)),
    # -- end before start ----------------------------------------------------------------
    "end equal to dt": Case(
        _set("time.end", 1e-6), ("time.end = 1e-06",), ("time.end = 1e-06: must be > time.dt = 1e-06 s",)),
    "end below dt": Case(
        _set("time.end", 5e-7), ("time.end = 5e-07",), ("must be > time.dt",)),
    "zero end": Case(
        _set("time.end", 0.0), ("time.end = 0.0",), ("time.end = 0.0: expected a finite number > 0 (s)",)),
    "negative end": Case(
        _set("time.end", -1.0), ("time.end = -1.0",), ("> 0 (s)",)),
    # -- adaptive time step --------------------------------------------------------------
    "largest step below the first": Case(
        _set("time.dt_max", 5e-7), ("time.dt_max = 5e-07",), ("time.dt_max = 5e-07: must be >= time.dt = 1e-06 s",)),
    "smallest step above the first": Case(
        _set("time.dt_min", 2e-6), ("time.dt_min = 2e-06",), ("time.dt_min = 2e-06: must be <= time.dt = 1e-06 s",)),
    "zero smallest step": Case(
        _set("time.dt_min", 0.0), ("time.dt_min = 0.0",), ("time.dt_min = 0.0: expected a finite number >= 1e-100 (s)",)),
    "smallest step whose square overflows": Case(  # issue 14: retries halved Δt down to it, 1/Δt² overflowed
        _set("time.dt_min", 1e-300), ("time.dt_min = 1e-300",),
        ("time.dt_min = 1e-300: expected a finite number >= 1e-100 (s)",)),
    "zero cell fraction": Case(
        _set("time.max_cell_fraction", 0.0), ("time.max_cell_fraction = 0.0",),
        ("time.max_cell_fraction = 0.0: expected a finite number in (0, 1]",)),
    "cell fraction above one cell": Case(
        sets=("time.max_cell_fraction=1.5",), problems=("time.max_cell_fraction = 1.5",),
        says=("time.max_cell_fraction = 1.5: expected a finite number in (0, 1]",)),
    "chord reuse at no contraction": Case(
        sets=("solver.newton_reuse_contraction=1",), problems=("solver.newton_reuse_contraction = 1",),
        says=("solver.newton_reuse_contraction = 1: expected a finite number in [0, 1)",)),
    "negative chord contraction": Case(
        sets=("solver.newton_reuse_contraction=-0.1",), problems=("solver.newton_reuse_contraction = -0.1",),
        says=("solver.newton_reuse_contraction = -0.1: expected a finite number in [0, 1)",)),
    "unknown integrator": Case(
        sets=("time.integrator=implicit",), problems=("time.integrator = 'implicit'",),
        says=("one of 'dynamic', 'quasi_static'",)),
    "theta below the trapezoidal rule": Case(  # θ < ½ amplifies a vibration every step
        sets=("time.theta=0.4",), problems=("time.theta = 0.4",),
        says=("time.theta = 0.4: expected a finite number in [0.5, 1]",)),
    "theta above backward Euler": Case(
        sets=("time.theta=1.5",), problems=("time.theta = 1.5",), says=("in [0.5, 1]",)),
    "theta in a quasi-static run": Case(
        sets=("time.integrator=quasi_static", "time.theta=0.5"), problems=("time.theta = 0.5",),
        says=('only with integrator = "dynamic"',)),
    # -- grains and walls ----------------------------------------------------------------
    "grain crossing a wall": Case(
        _set("grain.0.center", [0.0, 0.005]), ("grain[0].center = (0.0, 0.005)",),
        ("grain[0] crosses wall 'bottom': signed distance of the centre from the wall 0.005 m must be >= the "
         "radius 0.01 m",)),
    "grain outside the box": Case(
        _set("grain.0.center", [0.0, -0.05]), ("grain[0].center = (0.0, -0.05)",),
        ("grain[0] is behind wall 'bottom'",)),
    "grain too far from the origin": Case(  # built, it panicked in Rust ("stencil inside its window")
        _set("grain.0.center", [1e300, 0.01]), ("grain[0].center = (1e+300, 0.01)",),
        ("grain[0] reaches 5e+302 cells (discretisation.cell_size = 0.002 m) from the origin",
         "within 1e+09 cells of the origin")),
    "packing grain crossing a wall": Case(
        pack="x,y,diameter\n0.05,0.015,0.02\n", problems=("{pack}:2 = (0.05, 0.015)",),
        says=("the grain of {pack}:2 crosses wall 'top'",)),
    "packing grain crossing the bottom wall": Case(
        pack="x,y,diameter\n0.05,0.005,0.02\n", problems=("{pack}:2 = (0.05, 0.005)",),
        says=("the grain of {pack}:2 crosses wall 'bottom': signed distance of the centre from the wall 0.005 m "
              "must be >= the radius 0.01 m",)),
    "overlapping grains": Case(  # test_config.py::test_thirty_thousand_touching_grains
        _grain([0.015, 0.01]), ("grain[1].center = (0.015, 0.01)",),
        ("grain[1] overlaps grain[0]: centre distance 0.015 m < sum of radii 0.02 m",)),
    "packing grain overlapping a grain": Case(
        pack="x,y,diameter\n0.015,0.01,0.02\n", problems=("{pack}:2 = (0.015, 0.01)",),
        says=("the grain of {pack}:2 overlaps grain[0]",)),
    "packing number with an underscore": Case(  # float() reads 0.0_5 as 0.05
        pack="x,y,diameter\n0.0_5,0.01,0.02\n", problems=("{pack}:2.x = '0.0_5'",),
        says=("{pack}:2.x = '0.0_5': column 'x' of {pack}, line 2: expected a finite number (m)",)),
    "packing file separated by semicolons": Case(  # was: unknown column 'x;y;diameter', did you mean 'diameter'?
        pack="x;y;diameter\n0.05;0.01;0.02\n", problems=("packing.file = 'pack.csv'",),
        says=("holds ';': columns must be separated by commas",)),
    "packing file separated by spaces": Case(  # was: unknown column 'x y diameter', did you mean 'diameter'?
        pack="x y diameter\n0.05 0.01 0.02\n", problems=("packing.file = 'pack.csv'",),
        says=("holds ' ': columns must be separated by commas",)),
    "packing grains overlapping each other": Case(
        pack="x,y,diameter\n0.05,0.01,0.02\n0.06,0.01,0.02\n", problems=("{pack}:3 = (0.06, 0.01)",),
        says=("the grain of {pack}:3 overlaps the grain of {pack}:2: centre distance 0.01 m < sum of radii 0.02 m",)),
    # -- too few material points per grain -----------------------------------------------
    "cell coarser than half a grain": Case(
        _set("discretisation.cell_size", 0.011), ("discretisation.cell_size = 0.011",),
        ("a grain must span at least 2 cells", "grain[0].diameter = 0.02 m spans only 1.82 cells")),
    "cell of three quarters of a grain": Case(
        _set("discretisation.cell_size", 0.015), ("discretisation.cell_size = 0.015",),
        ("a grain must span at least 2 cells", "grain[0].diameter = 0.02 m spans only 1.33 cells")),
    "cell larger than a grain": Case(
        _set("discretisation.cell_size", 0.03), ("discretisation.cell_size = 0.03",),
        ("must be smaller than every grain's diameter", "grain[0].diameter = 0.02 m spans only 0.667 cells")),
    "packing grain too small for the grid": Case(
        pack="x,y,diameter\n0.05,0.01,0.003\n", problems=("discretisation.cell_size = 0.002",),
        says=("a grain must span at least 2 cells", "{pack}:2.diameter = 0.003 m spans only 1.5 cells")),
    # -- unknown material names ----------------------------------------------------------
    "unknown material of a grain": Case(
        _set("grain.0.material", "rubbr"), ("grain[0].material = 'rubbr'",),
        ("unknown material; did you mean 'rubber'? known: 'rubber'",)),
    "unknown material of a friction pair": Case(
        _friction(["rubber", "steel"]), ("friction[0].materials = ('rubber', 'steel')",),
        ("unknown material 'steel'", "known: 'rubber'")),
    "misspelt material of a friction pair": Case(
        _friction(["rubber", "stell"]), ("friction[0].materials = ('rubber', 'stell')",),
        ("unknown material 'stell'; known: 'rubber'",)),
    **{f"unknown packing material ({name!r})": Case(
        lambda raw, name=name: raw["packing"].update(material=name), (f"packing.material = {name!r}",),
        ("unknown material; known: 'rubber'",), pack=GOOD_PACK)
       for name in ["stel", "steel"]},
    "unknown material in a packing row": Case(
        pack="x,y,diameter,material\n0.05,0.01,0.02,rubbr\n", problems=("{pack}:2.material = 'rubbr'",),
        says=("unknown material in {pack}, line 2; did you mean 'rubber'?",)),
    # -- packing files -------------------------------------------------------------------
    "packing file missing a column": Case(
        pack="x,y\n0.05,0.01\n", problems=("packing.file = 'pack.csv'",),
        says=("missing column 'diameter' in the header of {pack} (line 1)",)),
    "packing file with an unknown column": Case(
        pack="x,y,diamter\n0.05,0.01,0.02\n", problems=("packing.file = 'pack.csv'",),
        says=("unknown column 'diamter' in the header of {pack} (line 1); did you mean 'diameter'?",)),
    "packing file with a column twice": Case(
        pack="x,y,x,diameter\n0.05,0.01,0.05,0.02\n", problems=("packing.file = 'pack.csv'",),
        says=("column 'x' appears twice in the header of {pack} (line 1)",)),
    "packing cell not a number": Case(
        pack="x,y,diameter\n\n0.05,abc,0.02\n", problems=("{pack}:3.y = 'abc'",),
        says=("{pack}:3.y = 'abc': column 'y' of {pack}, line 3: expected a finite number (m)",)),
    "packing cell nan": Case(
        pack="x,y,diameter\nnan,0.01,0.02\n", problems=("{pack}:2.x = 'nan'",), says=(_PACK_LINE + " 2",)),
    "packing cell empty": Case(
        pack="x,y,diameter\n0.05,0.01,\n", problems=("{pack}:2.diameter = ''",),
        says=("expected a finite number > 0 (m)",)),
    **{f"packing x not a number ({cell!r})": Case(
        pack=f"x,y,diameter\n0.05,0.01,0.02\n{cell},0.01,0.02\n", problems=(f"{{pack}}:3.x = {cell!r}",),
        says=("column 'x' of {pack}, line 3: expected a finite number (m)",))
       for cell in ["abc", "nan", "inf", ""]},
    "packing diameter zero": Case(
        pack="x,y,diameter\n0.05,0.01,0\n", problems=("{pack}:2.diameter = '0'",),
        says=("column 'diameter' of {pack}, line 2: expected a finite number > 0 (m)",)),
    "packing diameter negative": Case(
        pack="x,y,diameter\n0.05,0.01,-0.01\n", problems=("{pack}:2.diameter = '-0.01'",),
        says=("column 'diameter' of {pack}, line 2: expected a finite number > 0 (m)",)),
    "packing row with too many fields": Case(
        pack="x,y,diameter\n0.05,0.01,0.02,1\n", problems=("{pack}:2 = '0.05,0.01,0.02,1'",),
        says=("4 fields, the header has 3",)),
    "empty packing file": Case(
        pack="", problems=("packing.file = 'pack.csv'",),
        says=("packing file {pack} is empty; expected a header line x,y,diameter[,material]",)),
    "packing file of blank lines": Case(
        pack="\n\n", problems=("packing.file = 'pack.csv'",),
        says=("packing file {pack} is empty; expected a header line x,y,diameter[,material]",)),
    "packing file with a header only": Case(
        pack="x,y,diameter\n", problems=("packing.file = 'pack.csv'",), says=("has a header but no grain",)),
    "packing file not UTF-8": Case(
        pack=b"x,y,diameter\n0.05,0.01,0.02\xff\n", problems=("packing.file = 'pack.csv'",),
        says=("is not UTF-8 text",)),
    "packing file with a NUL byte": Case(
        pack="x,y,diameter\n0.05,0.01\x00,0.02\n", problems=("{pack}:2.y = '0.01\\x00'",),
        says=("'0.01\\x00': column 'y'",)),
    "packing file not found": Case(
        lambda raw: raw["packing"].update(file="nope.csv"), ("packing.file = 'nope.csv'",),
        ("{dir}/nope.csv not found (a relative path is read from the scenario file's directory)",), pack=GOOD_PACK),
    "packing file a directory": Case(
        lambda raw: raw["packing"].update(file="."), ("packing.file = '.'",),
        ("cannot read the packing file {dir}/.: Is a directory",), pack=GOOD_PACK),
    "packing without a material": Case(
        lambda raw: raw["packing"].pop("material"), ("packing.material = <missing>",), ("has no material column",),
        pack=GOOD_PACK),
    "packing row without a material, and no default": Case(
        lambda raw: raw["packing"].pop("material"), ("{pack}:2.material = <missing>",),
        ("no material in {pack}, line 2, and no packing.material; give the name of a [[material]]",),
        pack="x,y,diameter,material\n0.05,0.01,0.02,\n"),
    "packing table without a file": Case(
        _set("packing", {}), ("packing.file = <missing>",), ("required key missing; expected a path to a CSV file",)),
    "packing file of an empty name": Case(
        _set("packing", {"file": ""}), ("packing.file = ''",), ("expected a path to a CSV file",)),
    "unknown key in [packing]": Case(
        _set("packing", {"file": "p.csv", "speed": 1}), ("packing.speed = 1",),
        ("unknown key; allowed keys: file, material, velocity, angular_velocity",)),
    "string for [packing]": Case(
        _set("packing", "pack.csv"), ("packing = 'pack.csv'",), ("expected a table [packing]; got a string",)),
    # -- the scenario file itself --------------------------------------------------------
    "TOML syntax error": Case(  # test_config.py::test_toml_syntax_error_names_file_and_line
        text=lambda t: t.replace("[discretisation]", "[discretisation"),
        problems=("{scenario}:{line} = '[discretisation'",),
        says=("TOML syntax error in {scenario}, line {line}",)),
}

#: One of each way in (the dict, ``--set``, a packing file, the TOML text) and each kind of
#: check (schema, overrides, geometry, stops, resources), and each case that once ended in a
#: traceback, a hang or a panic: these go through ``softgrain run`` too.
CLI_CASES = (
    "unknown top-level key",
    "unknown table by --set",
    "misspelt array of tables",
    "huge newton_max_iterations",
    "integer of 5000 digits by --set",
    "integer of 5000 digits in the file",
    "time step whose square overflows",
    "time step that underflows to zero by --set",
    "absurd thread count",
    "watched wall moving away",
    "cell size whose points cannot fit in memory",
    "grain too far from the origin",
    "overlapping grains",
    "packing cell not a number",
    "packing file not UTF-8",
    "packing file not found",
    "TOML syntax error",
)
#: Of these, the one run as a process of its own (``python -m softgrain.cli``).
PROCESS_CASE = "unknown table by --set"


def _write_case(case: Case, tmp_path: Path) -> tuple[Path, dict[str, str]]:
    """Write the case's scenario (``s.toml``) and packing file into ``tmp_path/in``;
    returns the scenario path and the placeholders of its problems and messages."""
    where = tmp_path / "in"
    where.mkdir()
    raw = base()
    pack = where / "pack.csv"
    if case.pack is not None:
        data = case.pack.encode() if isinstance(case.pack, str) else case.pack
        pack.write_bytes(data)
        raw["packing"] = {"file": "pack.csv", "material": "rubber"}
    if case.change is not None:
        case.change(raw)
    text = tomli_w.dumps(raw)
    line = ""
    if case.text is not None:
        text = case.text(text)
        line = str(next(i for i, s in enumerate(text.splitlines(), 1) if s.startswith("[discretisation")))
    path = where / "s.toml"
    path.write_text(text)
    return path, {"pack": str(pack), "dir": str(where), "scenario": str(path), "line": line}


def _fill(text: str, subs: dict[str, str]) -> str:
    """``text`` with each ``{name}`` of ``subs`` replaced (not str.format: values show braces)."""
    for name, value in subs.items():
        text = text.replace("{" + name + "}", value)
    return text


def _expected(case: Case, subs: dict[str, str]) -> list[str]:
    """The case's problems, ``KEY = VALUE`` each, sorted."""
    return sorted(_fill(problem, subs) for problem in case.problems)


def _run_args(case: Case, scenario: Path, out: Path) -> list[str]:
    return ["run", str(scenario), "-o", str(out), "-q"] + [a for s in case.sets for a in ("--set", s)]


def _assert_refused(err: str, scenario: Path, case: Case, subs: dict[str, str]) -> None:
    """``err``, what softgrain run printed refusing the case, is ``softgrain: invalid scenario
    in FILE:`` then one line per problem, each once, saying what the case says; no traceback."""
    lines = err.splitlines()
    assert lines[0] == f"softgrain: invalid scenario in {scenario}:", err
    expected = _expected(case, subs)
    assert len(lines) == 1 + len(expected), err
    for problem in expected:
        assert sum(line.startswith(f"  {problem}: ") for line in lines[1:]) == 1, err
    for says in case.says:
        assert _fill(says, subs) in err, err
    assert "Traceback" not in err


def _tree(root: Path) -> dict[str, bytes | None]:
    """Every file (bytes) and directory (None) under ``root``, by relative path."""
    return {
        p.relative_to(root).as_posix(): (p.read_bytes() if p.is_file() else None) for p in sorted(root.rglob("*"))
    }


@pytest.mark.parametrize("name", list(SCENARIO_CASES))
def test_scenario_case_is_one_scenario_error_naming_the_key(name, tmp_path):
    case = SCENARIO_CASES[name]
    path, subs = _write_case(case, tmp_path)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, list(case.sets))
    message = str(info.value)
    assert message.startswith(f"invalid scenario in {path}:\n"), message
    shown = sorted(f"{key} = {value!r}" for key, value, _ in info.value.problems)
    assert shown == _expected(case, subs), message  # these problems, each once, no other
    for problem in shown:
        assert f"\n  {problem}: " in message, message  # at the start of its line
    for says in case.says:
        assert _fill(says, subs) in message, message
    for _, _, allowed in info.value.problems:
        assert isinstance(allowed, str) and allowed


@pytest.mark.parametrize("name", CLI_CASES)
def test_scenario_case_through_the_command_line_writes_nothing(name, tmp_path, capsys):
    case = SCENARIO_CASES[name]
    path, subs = _write_case(case, tmp_path)
    before = _tree(tmp_path)
    assert main(_run_args(case, path, tmp_path / "out")) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    _assert_refused(captured.err, path, case, subs)
    assert _tree(tmp_path) == before  # not even the output directory


def test_scenario_case_through_a_softgrain_process(tmp_path):
    """PROCESS_CASE through ``python -m softgrain.cli run``, a process of its own started in
    another directory: the exit status and the output a user sees. One is enough: each such
    process takes most of a second to import softgrain, and the CLI_CASES, through the same
    ``main``, cover the rest."""
    case = SCENARIO_CASES[PROCESS_CASE]
    path, subs = _write_case(case, tmp_path)
    before = _tree(tmp_path)
    command = [sys.executable, "-m", "softgrain.cli", *_run_args(case, path, tmp_path / "out")]
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stdout == ""
    _assert_refused(done.stderr, path, case, subs)
    assert _tree(tmp_path) == before


#: ``softgrain pack`` options: the arguments and the lines of the message after its first.
PACK_CASES = {
    "pack grain count not an integer": (["-n", "3.5"], ("--grains = '3.5': the number of grains must be an integer",)),
    "pack diameter below the smallest": (["--d-min", "1e-200"], ("--d-min = '1e-200': a diameter must be a number in",)),
    "pack diameters the wrong way round": (["--d", "3e-3", "2e-3"], ("--d-max = '2e-3': must be > --d-min = 0.003 m",)),
    "pack aspect and seed out of range": (["--aspect", "0", "--seed", "-2"],
                                          ("--aspect = '0': the box aspect ratio", "--seed = '-2': the random seed")),
}  # fmt: skip


@pytest.mark.parametrize("name", list(PACK_CASES))
def test_pack_option_case_is_one_message_naming_the_options_exit_2_and_writes_nothing(name, tmp_path, capsys):
    """Issue 14: the message began "invalid scenario in softgrain pack:", though pack reads no
    scenario: it names what it checked, the command-line options, each as typed."""
    args, lines = PACK_CASES[name]
    assert main(["pack", *args, "-o", str(tmp_path / "p.csv")]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.splitlines()[0] == "softgrain: invalid command-line options in softgrain pack:", captured.err
    assert "scenario" not in captured.err, captured.err
    assert [line.partition(":")[0] for line in captured.err.splitlines()[1:]] == [
        "  " + line.partition(":")[0] for line in lines], captured.err  # fmt: skip
    for line in lines:
        assert f"\n  {line}" in captured.err, captured.err
    assert list(tmp_path.iterdir()) == []


#: The FIFOs of _fifo that a reader opened.
_OPENED: list[Path] = []


def _fifo(path: Path) -> Path:
    """A named pipe at ``path`` with no writer: opening it to read waits for one. Against a
    regression hanging the suite, a thread opens it to write (and closes it at once: the reader
    sees an empty file) whenever a reader is waiting, for a minute, and notes it in _OPENED."""
    os.mkfifo(path)

    def unblock() -> None:
        for _ in range(600):
            try:
                os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
                _OPENED.append(path)
            except OSError:  # no reader (ENXIO), or the test's directory is gone
                pass
            time.sleep(0.1)

    threading.Thread(target=unblock, daemon=True).start()
    return path


def _assert_no_fifo_opened(root: Path) -> None:
    time.sleep(0.15)  # the unblocking thread's period
    assert not [p for p in _OPENED if root in p.parents], "a reader opened the FIFO"


def _latin1(where: Path) -> Path:
    (where / "latin1.toml").write_bytes("[time]\ndt = 1e-6 # µs\n".encode("latin-1"))
    return where / "latin1.toml"


@pytest.mark.parametrize(
    "make, says",
    [
        (lambda d: d / "nope.toml", "file not found"),
        (lambda d: d, "cannot read the file: Is a directory"),
        (_latin1, "not UTF-8 text (invalid start byte at byte 19)"),
        (lambda d: _fifo(d / "fifo.toml"), "a named pipe (FIFO), not a regular file; expected a scenario file (TOML)"),
        (lambda d: Path("/dev/zero"), "a character device, not a regular file; expected a scenario file (TOML)"),
    ],
    ids=["missing", "a directory", "not UTF-8", "a FIFO", "a device"],
)
def test_unreadable_scenario_file(tmp_path, capsys, make, says):
    """The scenario file itself: one problem whose key is the path; through softgrain run,
    exit code 2 and nothing written. Issue 14: a FIFO with no writer waited for ever in open(),
    and /dev/zero was read to 64 MiB; neither is opened now."""
    (tmp_path / "in").mkdir()
    path = make(tmp_path / "in")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert [p[0] for p in info.value.problems] == [str(path)] and says in str(info.value)
    before = _tree(tmp_path)
    assert main(["run", str(path), "-o", str(tmp_path / "out")]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2 and lines[0] == f"softgrain: invalid scenario in {path}:", lines
    assert lines[1].startswith(f"  {path} = ") and says in lines[1], lines
    assert _tree(tmp_path) == before
    _assert_no_fifo_opened(tmp_path)


def test_a_scenario_file_too_large_is_refused(tmp_path, monkeypatch):
    """Issue 14: a scenario file was read without a bound. One larger than MAX_WRITTEN_SCENARIO_BYTES
    (lowered here to 1 KiB) is refused before it is read, naming the path and the bounds
    (test_grain_tables.py: a run's own scenario.toml between the two bounds)."""
    monkeypatch.setattr(config.load, "MAX_SCENARIO_BYTES", 1 << 10)
    monkeypatch.setattr(config.load, "MAX_WRITTEN_SCENARIO_BYTES", 1 << 10)
    path = tmp_path / "big.toml"
    path.write_text("# padding\n" * 200)
    with pytest.raises(ScenarioError, match="0.00191 MiB: a scenario file larger than 0.000977 MiB is read only as "):
        load_scenario(path)


def test_a_packing_file_too_large_is_refused_after_a_bounded_read(tmp_path, monkeypatch):
    """Issue 14: the packing file was read whole, without a bound. One larger than
    `MAX_PACKING_CHARS` (lowered here to 1 Mi, so that the test does not write 256 MiB) is refused
    once that much is read, naming the file."""
    monkeypatch.setattr(config.packing, "MAX_PACKING_CHARS", 1 << 20)
    (tmp_path / "pack.csv").write_text("x,y,diameter\n" + "0.05,0.01,0.02\n" * 80_000)
    raw = base()
    raw["packing"] = {"file": str(tmp_path / "pack.csv"), "material": "rubber"}
    with pytest.raises(ScenarioError, match="pack.csv is larger than 1 Mi characters"):
        load_scenario(raw)


@pytest.mark.parametrize("kind", ["FIFO", "device"])
def test_a_packing_file_that_is_not_a_regular_file_is_refused_unread(tmp_path, capsys, kind):
    """Issue 14: a packing file that is a FIFO with no writer waited for ever in open(); one that is
    a device was read to its bound. Refused before it is opened: through softgrain run, exit code 2,
    the problem's line and nothing written."""
    pack = _fifo(tmp_path / "pack.csv") if kind == "FIFO" else Path("/dev/zero")
    raw = base()
    raw["packing"] = {"file": str(pack), "material": "rubber"}
    (tmp_path / "s.toml").write_text(tomli_w.dumps(raw))
    before = _tree(tmp_path)
    assert main(["run", str(tmp_path / "s.toml"), "-o", str(tmp_path / "out"), "-q"]) == 2
    lines = capsys.readouterr().err.splitlines()
    what = "a named pipe (FIFO)" if kind == "FIFO" else "a character device"
    assert lines == [f"softgrain: invalid scenario in {tmp_path / 's.toml'}:",
                     f"  packing.file = '{pack}': packing file {pack} is {what}, not a regular file; expected a "
                     f"packing file (CSV)"]  # fmt: skip
    assert _tree(tmp_path) == before
    _assert_no_fifo_opened(tmp_path)


def test_a_scenario_with_a_byte_order_mark_loads(tmp_path):
    """Issue 14: a UTF-8 byte-order mark at the start (some Windows editors write one) was a
    TOML syntax error; it loads as the same scenario."""
    path, _ = _write_case(Case(pack=GOOD_PACK), tmp_path)
    marked = path.with_name("marked.toml")
    marked.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert load_scenario(marked).grains == load_scenario(path).grains


def test_scenario_path_with_a_nul_byte():
    """Was a ValueError (embedded null byte) escaping load_scenario."""
    with pytest.raises(ScenarioError, match="cannot read the file: embedded null byte"):
        load_scenario("scenario\0.toml")


def test_the_base_scenario_is_valid(tmp_path, capsys):
    """The control: the scenario every case changes loads, and runs (two steps)."""
    path, _ = _write_case(Case(pack=GOOD_PACK), tmp_path)
    assert len(load_scenario(path).grains) == 2
    out = tmp_path / "out"
    assert main(["run", str(path), "-o", str(out), "-q", "--set", "time.end=2e-6"]) == 0
    assert (out / "series.csv").is_file() and (out / "checkpoint.h5").is_file()


# --------------------------------------------------------------------------- runs that can never end

#: A run towards stop.phi in a box that grows (the top wall moves in at 0.1 m/s, the bottom one
#: away at 0.5 m/s): validation refuses it ("packing fraction of a box that gets no smaller").
NEVER_ENDS = Case(lambda raw: (_moving_box({"phi": 0.9}, bottom=(0, -0.5), top=(0, -0.1))(raw),
                               _set("output.every", 10)(raw)))


@pytest.fixture
def unseen_by_validation(monkeypatch):
    """Validation's check of the walls' motion switched off (a scenario made in Python, or a stop
    it cannot judge), and a window of 20 steps without progress instead of 10 000."""
    from softgrain import stops

    monkeypatch.setattr(config.checks, "_check_stop_reachable", lambda *args: [])
    monkeypatch.setattr(stops, "STALL_STEPS", 20)


def _no_progress_message(err: str, out: Path, step: int, since: int) -> None:
    """``err`` is the one message of a run stopped for making no progress at ``step``, its best at
    step ``since``: the condition, its value and fraction, the stretch, the checkpoint; no traceback."""
    lines = [line for line in err.splitlines() if not line.startswith("softgrain: 1 grain")]
    assert len(lines) == 2, err
    assert re.fullmatch(
        r"softgrain: the run makes no progress towards its stop condition: stop\.phi = 0\.9 is now 0\.\d+ "
        rf"\(-0\.\d+ % of the way\); the most done, 0 %, was at step {since} \(t = [-\de.]+ s\), and the "
        rf"{step - since} steps \([-\de.]+ s\) since have done no better; the walls' motion never brings it "
        r"about, so the run would never end: change the walls' velocities or the stop condition", lines[0]), err
    assert lines[1].startswith(f"the outputs and the state of its last step (step {step}, t = "), err
    assert lines[1].endswith(f" s) are in {out / 'checkpoint.h5'}"), err
    assert "Traceback" not in err


def test_a_run_that_makes_no_progress_stops_with_its_outputs_written(tmp_path, capsys, unseen_by_validation):
    """Issue 14: a stop condition that cannot be met ran forever, showing "-6450.0 %  ETA nan s".
    The run stops once 20 steps (here) have done no better than step 0 and the walls' motion brings
    no stop condition about: exit code 2, one message naming the condition, its value, how far it
    is and for how long nothing moved; series.csv ends with the row of that step and the checkpoint
    holds it; nothing outside the output directory is written; a restart stops again, at once,
    appending one row."""
    path, _ = _write_case(NEVER_ENDS, tmp_path)
    out = tmp_path / "out"
    before = _tree(tmp_path)
    assert main(["run", str(path), "-o", str(out), "-q"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    _no_progress_message(captured.err, out, step=20, since=0)
    series = read_series(out / "series.csv")
    assert list(series["step"]) == [0, 10, 20] and series["phi"][-1] < series["phi"][0]
    assert ckpt.read_checkpoint(out / "checkpoint.h5").step == 20
    assert {k: v for k, v in _tree(tmp_path).items() if not k.startswith("out")} == before
    assert main(["run", "--restart", str(out / "checkpoint.h5"), "-q"]) == 2  # its best is still step 0's
    _no_progress_message(capsys.readouterr().err, out, step=21, since=0)
    assert list(read_series(out / "series.csv")["step"]) == [0, 10, 20, 21]
    assert ckpt.read_checkpoint(out / "checkpoint.h5").step == 21


def test_a_run_stopped_and_restarted_stops_for_no_progress_where_the_whole_run_does(tmp_path, unseen_by_validation):
    """The best progress so far is in the checkpoint: a run stopped at step 15 and restarted stops
    at step 20 too, with the outputs of the run done in one go."""
    from softgrain.cli import run_in_directory
    from softgrain.errors import NoProgress

    scenario = load_scenario(_write_case(NEVER_ENDS, tmp_path)[0])
    whole, parts = tmp_path / "whole", tmp_path / "parts"
    for out in (whole, parts):
        out.mkdir()
        (out / "scenario.toml").write_text(scenario.to_toml())
    with pytest.raises(NoProgress, match="the 20 steps"):
        run_in_directory(Simulation(scenario), whole, quiet=True)
    assert run_in_directory(Simulation(scenario), parts, quiet=True, stop_after_steps=15) == 0
    with pytest.raises(NoProgress, match="the 20 steps"):
        run_in_directory(Simulation.from_checkpoint(parts / "checkpoint.h5"), parts, quiet=True, resume=True)
    assert (whole / "series.csv").read_bytes() == (parts / "series.csv").read_bytes()


def _run_until(case: Case, tmp_path: Path, steps: int) -> Simulation:
    """The case's scenario (validated) run for ``steps`` steps, with a window of 5 steps
    without progress; it must not stop for making none."""
    from softgrain import stops

    sim = Simulation(load_scenario(_write_case(case, tmp_path)[0]))
    old, stops.STALL_STEPS = stops.STALL_STEPS, 5
    try:
        assert sim.run(stop_after_steps=steps) is False  # stopped by stop_after_steps, not by NoProgress
    finally:
        stops.STALL_STEPS = old
    return sim


def test_a_slow_run_is_not_stopped_for_making_no_progress(tmp_path):
    """The control: a wall at 1 µm/s, 2 mm of travel to go (2000 s of simulated time, 2e9 steps
    of 1 µs: one at 1 nm/s, 2e12 steps, is refused by validation as never ending): its fraction
    done grows at every step, however little, so the run goes on."""
    sim = _run_until(Case(_set("wall.1.velocity", [0, -1e-6])), tmp_path, 40)
    assert sim.progress_watch.step == 40 and 0 < sim.progress() < 1e-7


def test_a_run_with_an_end_time_is_not_stopped(tmp_path, unseen_by_validation):
    """The control: the box of NEVER_ENDS with time.end as well, 40 steps with a window of 20:
    t/end grows at every step, so the run goes on (to its end)."""
    sim = Simulation(load_scenario(_write_case(NEVER_ENDS, tmp_path)[0], ["time.end=1"]))
    assert sim.run(stop_after_steps=40) is False and sim.progress_watch.step == 40


def test_a_box_that_grows_before_it_closes_is_not_stopped(tmp_path):
    """The control: towards stop.phi, the top moving up faster than the left wall moves in makes
    the box's area grow at first (the fraction done falls below 0 and stays there for 40 steps),
    but the box's width shrinks, so its walls bring Φ about: the run goes on."""
    sim = _run_until(Case(_moving_box({"phi": 0.9}, bottom=(0, 0), top=(0, 5.0), left=(0.1, 0))), tmp_path, 40)
    assert sim.progress_watch.step == 0 and sim.fractions()[0] < 0 and sim.coming()


# --------------------------------------------------------------------------- output directories

@dataclass(frozen=True)
class FileCase:
    """A bad output directory or checkpoint: ``setup(tmp, good)`` prepares the files in
    ``tmp`` (``good``: a valid checkpoint) and returns the ``softgrain`` arguments;
    ``api(tmp, good)``, where given, is the same through Python and raises ``error``;
    ``says``: substrings of the one message line (``{tmp}`` stands for ``tmp``)."""

    setup: Callable[[Path, Path], list[str]]
    api: Callable[[Path, Path], object] | None
    error: type[SoftgrainError]
    says: tuple[str, ...]
    skip: str | None = None
    patch: bool = False  # the probe write in the output directory fails (PermissionError)


def _scenario_args(out: Path, *extra: str) -> list[str]:
    return ["run", str(DEMO), "-o", str(out), "-q", *[a for s in SMALL for a in ("--set", s)], *extra]


def _existing(tmp: Path, _good: Path) -> list[str]:
    (tmp / "out").mkdir()
    (tmp / "out" / "series.csv").write_text("step\n0\n")
    return _scenario_args(tmp / "out")


def _a_file(tmp: Path, _good: Path) -> list[str]:
    (tmp / "out").write_text("not a directory")
    return _scenario_args(tmp / "out")


def _under_a_file(tmp: Path, _good: Path) -> list[str]:
    (tmp / "file").write_text("x")
    return _scenario_args(tmp / "file" / "out")


def _read_only(tmp: Path, _good: Path) -> list[str]:
    (tmp / "locked").mkdir()
    (tmp / "locked").chmod(0o500)
    return _scenario_args(tmp / "locked" / "out")


def _unwritable(tmp: Path, _good: Path) -> list[str]:
    return _scenario_args(tmp / "out")


_IS_ROOT = os.name == "posix" and os.geteuid() == 0

OUTPUT_CASES: dict[str, FileCase] = {
    "output directory exists": FileCase(  # test_cli_run.py::test_existing_output_is_not_overwritten, test_io.py
        _existing, lambda tmp, _: prepare_output_dir(tmp / "out", overwrite=False), OutputError,
        ("output directory {tmp}/out already exists and is not empty; pass --overwrite",)),
    "output path is a file": FileCase(  # test_io.py::test_prepare_output_dir_parent_is_a_file
        _a_file, lambda tmp, _: prepare_output_dir(tmp / "out", overwrite=True), OutputError,
        ("output path {tmp}/out exists and is not a directory",)),
    "output directory under a file": FileCase(  # test_io.py::test_prepare_output_dir_parent_is_a_file
        _under_a_file, lambda tmp, _: prepare_output_dir(tmp / "file" / "out", overwrite=False), OutputError,
        ("cannot create or write output directory {tmp}/file/out: Not a directory",)),
    "output directory not writable": FileCase(  # test_io.py::test_prepare_output_dir_not_writable
        _read_only, lambda tmp, _: prepare_output_dir(tmp / "locked" / "out", overwrite=False), OutputError,
        ("cannot create or write output directory {tmp}/locked/out: Permission denied",),
        skip="root ignores permissions" if _IS_ROOT else None),
    # test_io.py::test_prepare_output_dir_unwritable_reports_os_reason
    "output directory refuses the probe write": FileCase(
        _unwritable, lambda tmp, _: prepare_output_dir(tmp / "out", overwrite=False), OutputError,
        ("cannot create or write output directory {tmp}/out: Permission denied",), patch=True),
}


# --------------------------------------------------------------------------- checkpoints

@pytest.fixture(scope="module")
def good_checkpoint(tmp_path_factory) -> Path:
    """A checkpoint of the test-sized §6.1 grain after 3 steps."""
    path = tmp_path_factory.mktemp("good") / "checkpoint.h5"
    assert Simulation(load_scenario(DEMO, SMALL)).run(checkpoint=path, stop_after_steps=3) is False
    return path


def _checkpoint_from(make: Callable[[Path, Path], None]) -> Callable[[Path, Path], list[str]]:
    def setup(tmp: Path, good: Path) -> list[str]:
        (tmp / "run").mkdir()
        make(tmp / "run" / "checkpoint.h5", good)
        return ["run", "--restart", str(tmp / "run" / "checkpoint.h5"), "-q"]

    return setup


def _bytes(data: Callable[[bytes], bytes]) -> Callable[[Path, Path], None]:
    return lambda path, good: path.write_bytes(data(good.read_bytes()))


def _flip_in_x(path: Path, good: Path) -> None:
    with h5py.File(good, "r") as f:
        offset = f["model/x"].id.get_offset()
    data = bytearray(good.read_bytes())
    data[offset + 3] ^= 0x10
    path.write_bytes(bytes(data))


def _rewritten(change: Callable[[dict], None]) -> Callable[[Path, Path], None]:
    def make(path: Path, good: Path) -> None:
        tree = ckpt.read_tree(good)
        change(tree)
        ckpt.write_tree(path, tree)  # a new, valid checksum

    return make


def _scenario_key(key: str, value: object) -> Callable[[dict], None]:
    def change(tree: dict) -> None:
        raw = tomllib.loads(tree["scenario"])
        _set(key, value)(raw)
        tree["scenario"] = tomli_w.dumps(raw)

    return change


def _another_run(tmp: Path, good: Path) -> list[str]:
    other = tmp / "other"
    other.mkdir()
    (other / "scenario.toml").write_text(load_scenario(DEMO, [*SMALL, "time.dt=2e-6"]).to_toml())
    (other / "series.csv").write_text("step\n0\n")
    return ["run", "--restart", str(good), "-o", str(other), "-q"]


def _broken_run(tmp: Path, good: Path) -> list[str]:
    other = tmp / "other"
    other.mkdir()
    (other / "scenario.toml").write_text("[time]\ndt = -1\n")
    (other / "series.csv").write_text("step\n0\n")
    return ["run", "--restart", str(good), "-o", str(other), "-q"]


def _restored(where: str) -> Callable[[Path, Path], object]:
    return lambda tmp, good: Simulation.from_checkpoint(tmp / where / "checkpoint.h5" if where else good)


_CK = "checkpoint {tmp}/run/checkpoint.h5: "

CHECKPOINT_CASES: dict[str, FileCase] = {
    "checkpoint missing": FileCase(  # test_checkpoint.py::test_missing_file_and_directory
        lambda tmp, _: ["run", "--restart", str(tmp / "run" / "checkpoint.h5")], _restored("run"), CheckpointError,
        (_CK + "no such file",)),
    "checkpoint empty": FileCase(  # test_checkpoint.py::test_not_hdf5
        _checkpoint_from(_bytes(lambda d: b"")), _restored("run"), CheckpointError, (_CK + "not an HDF5 file",)),
    "checkpoint of random bytes": FileCase(  # test_checkpoint.py::test_not_hdf5
        _checkpoint_from(_bytes(lambda d: bytes(np.random.default_rng(6).integers(0, 256, 4096, np.uint8)))),
        _restored("run"), CheckpointError, (_CK + "not an HDF5 file",)),
    "checkpoint truncated": FileCase(  # test_checkpoint.py::test_truncated
        _checkpoint_from(_bytes(lambda d: d[: len(d) // 2])), _restored("run"), CheckpointError,
        (_CK + "cannot be read as HDF5 (truncated or corrupt?)",)),
    "checkpoint with a changed byte": FileCase(  # test_checkpoint.py::test_a_changed_byte_in_the_data_is_found
        _checkpoint_from(_flip_in_x), _restored("run"), CheckpointError, (_CK + "checksum mismatch",)),
    "checkpoint of another format version": FileCase(  # test_checkpoint.py::test_another_format_version
        _checkpoint_from(_rewritten(lambda t: t.update({"@format_version": 4}))), _restored("run"), CheckpointError,
        (_CK + "format version 4",)),
    "checkpoint missing an entry": FileCase(  # test_checkpoint.py::test_a_missing_entry
        _checkpoint_from(_rewritten(lambda t: t.pop("model/v"))), _restored("run"), CheckpointError,
        (_CK + "malformed: 'model/v' is missing",)),
    "checkpoint with an invalid scenario": FileCase(  # test_checkpoint.py::test_an_invalid_scenario
        _checkpoint_from(_rewritten(_scenario_key("material.0.mu", -1.0))), _restored("run"), CheckpointError,
        (_CK + "its scenario is not valid", "material[0].mu")),
    "checkpoint whose scenario holds an integer of 5000 digits": FileCase(  # was a ValueError traceback
        _checkpoint_from(_rewritten(lambda t: t.update(scenario=f"x = {'9' * 5000}\n{t['scenario']}"))),
        _restored("run"), CheckpointError, (_CK + "its scenario is not valid TOML: Exceeds the limit (4300 digits)",)),
    "checkpoint not matching its model": FileCase(  # test_checkpoint.py::test_a_scenario_that_builds_another_model
        _checkpoint_from(_rewritten(_scenario_key("discretisation.cell_size", 1e-3))), _restored("run"),
        CheckpointError,
        ("checkpoint {tmp}/run/checkpoint.h5 does not match the model its scenario builds: grain[0] has",)),
    # test_checkpoint.py::test_cli_restart_refuses_the_directory_of_another_run
    "checkpoint into another run's directory": FileCase(
        _another_run, None, OutputError,
        ("output directory {tmp}/other holds the outputs of another run", "(first at time.dt)")),
}

def _run_without_its_scenario(tmp: Path, good: Path) -> list[str]:
    run = tmp / "run"
    run.mkdir()
    (run / "checkpoint.h5").write_bytes(good.read_bytes())
    (run / "series.csv").write_text("step\n0\n")
    return ["run", "--restart", str(run / "checkpoint.h5"), "-q"]


CHECKPOINT_CASES["checkpoint in its own directory, whose scenario.toml is gone"] = FileCase(
    # was: "holds no scenario.toml of a softgrain run; continue ... in its own directory", which it is
    _run_without_its_scenario, None, OutputError,
    ("{tmp}/run/scenario.toml is missing from the directory of the run of {tmp}/run/checkpoint.h5", "put it back"),
)
CHECKPOINT_CASES["checkpoint into a directory with a bad scenario.toml"] = FileCase(
    _broken_run, None, OutputError,  # was several lines: the ScenarioError quoted whole
    ("output directory {tmp}/other: its scenario.toml cannot be read back: ", "time.dt = -1: expected a finite number"),
)



# Issue 14: a FIFO with no writer where softgrain reads a file waited for ever in open() (h5py's,
# ElementTree's, read_text's); each is refused before it is opened, naming the path and what it is.
def _fifo_checkpoint(tmp: Path, _good: Path) -> list[str]:
    (tmp / "run").mkdir()
    _fifo(tmp / "run" / "checkpoint.h5")
    return ["run", "--restart", str(tmp / "run" / "checkpoint.h5"), "-q"]


def _run_with_a_fifo(name: str) -> Callable[[Path, Path], list[str]]:
    """The good checkpoint's run directory, its scenario.toml the checkpoint's, ``name`` a FIFO."""

    def setup(tmp: Path, good: Path) -> list[str]:
        run = tmp / "run"
        run.mkdir()
        (run / "checkpoint.h5").write_bytes(good.read_bytes())
        for file, text in (("scenario.toml", ckpt.read_checkpoint(good).scenario_toml), ("series.csv", "step\n0\n")):
            if file != name:
                (run / file).write_text(text, encoding="utf-8")
        _fifo(run / name)
        return ["run", "--restart", str(run / "checkpoint.h5"), "-q"]

    return setup


def _reading_a_fifo(command: str, name: str) -> Callable[[Path, Path], list[str]]:
    """``softgrain analyse`` or ``plot`` of a run directory whose ``name`` is a FIFO."""

    def setup(tmp: Path, _good: Path) -> list[str]:
        run = tmp / "run"
        run.mkdir()
        for file, text in (("scenario.toml", load_scenario(DEMO, SMALL).to_toml()), ("series.csv", "step\n0\n")):
            if file != name:
                (run / file).write_text(text, encoding="utf-8")
        _fifo(run / name)
        return [command, str(run)]

    return setup


def _fifo_lock(tmp: Path, _good: Path) -> list[str]:
    (tmp / "out").mkdir()
    _fifo(tmp / "out" / ".softgrain.lock")
    return _scenario_args(tmp / "out")


_NOT_REGULAR = "is a named pipe (FIFO), not a regular file; expected "
CHECKPOINT_CASES |= {
    "checkpoint that is a FIFO": FileCase(
        _fifo_checkpoint, _restored("run"), CheckpointError,
        (_CK + _NOT_REGULAR + "a softgrain checkpoint (HDF5)",)),
    "restart whose scenario.toml is a FIFO": FileCase(
        _run_with_a_fifo("scenario.toml"), None, OutputError,
        ("{tmp}/run/scenario.toml " + _NOT_REGULAR + "the scenario.toml of the run of {tmp}/run/checkpoint.h5",)),
    "restart whose series.csv is a FIFO": FileCase(
        _run_with_a_fifo("series.csv"), None, OutputError, ("{tmp}/run/series.csv " + _NOT_REGULAR,)),
    "restart whose points.pvd is a FIFO": FileCase(
        _run_with_a_fifo("points.pvd"), None, OutputError, ("{tmp}/run/points.pvd " + _NOT_REGULAR,)),
}  # fmt: skip
OUTPUT_CASES |= {
    "output directory whose lock is a FIFO": FileCase(
        _fifo_lock, None, OutputError, ("is in use by another softgrain run (a run whose lock cannot be read",)),
    "analyse of a run whose scenario.toml is a FIFO": FileCase(
        _reading_a_fifo("analyse", "scenario.toml"), None, OutputError,
        ("{tmp}/run/scenario.toml " + _NOT_REGULAR + "the scenario.toml a run wrote",)),
    "analyse of a run whose analysis.json is a FIFO": FileCase(  # issue 14: the FIFO was replaced by the file
        _reading_a_fifo("analyse", "analysis.json"), lambda tmp, _good: write_analysis(tmp / "run", {}), OutputError,
        ("run directory {tmp}/run holds {tmp}/run/analysis.json, which " + _NOT_REGULAR.partition(";")[0] + ": "
         "softgrain writes its own analysis.json there",)),
    "plot of a run whose series.csv is a FIFO": FileCase(
        _reading_a_fifo("plot", "series.csv"), None, OutputError,
        ("{tmp}/run/series.csv " + _NOT_REGULAR + "the series.csv a run wrote",)),
}  # fmt: skip


# Issue 14 (the hostile reading): a file named frames or contacts in an output directory reused with
# --overwrite (or continued by --restart) was a FileExistsError traceback, exit 1, after
# scenario.toml and series.csv were written; one of softgrain's own names held by a directory or a
# FIFO was replaced or a traceback. Refused before anything is removed or written.
def _holding_own_name(name: str, make: Callable[[Path], None]) -> Callable[[Path, Path], list[str]]:
    def setup(tmp: Path, _good: Path) -> list[str]:
        (tmp / "out").mkdir()
        make(tmp / "out" / name)
        return _scenario_args(tmp / "out", "--overwrite")

    return setup


def _restart_with_frames_a_file(tmp: Path, good: Path) -> list[str]:
    run = tmp / "run"
    run.mkdir()
    (run / "checkpoint.h5").write_bytes(good.read_bytes())
    (run / "scenario.toml").write_text(ckpt.read_checkpoint(good).scenario_toml, encoding="utf-8")
    (run / "frames").write_text("mine")
    return ["run", "--restart", str(run / "checkpoint.h5"), "-q"]


def _a_dir_with_a_file(path: Path) -> None:
    path.mkdir()
    (path / "mine.txt").write_text("mine")


OUTPUT_CASES |= {
    "output directory whose frames is a file": FileCase(
        _holding_own_name("frames", lambda p: p.write_text("mine")), None, OutputError,
        ("output directory {tmp}/out holds {tmp}/out/frames, which is a file, not a directory: softgrain writes its "
         "frames/ there; move it away",)),
    "output directory whose contacts is a FIFO": FileCase(
        _holding_own_name("contacts", _fifo), None, OutputError,
        ("holds {tmp}/out/contacts, which is a named pipe (FIFO), not a directory",)),
    "output directory whose series.csv is a directory": FileCase(
        _holding_own_name("series.csv", _a_dir_with_a_file), None, OutputError,
        ("holds {tmp}/out/series.csv, which is a directory, not a regular file: softgrain writes its own series.csv",)),
}  # fmt: skip
CHECKPOINT_CASES["restart whose frames is a file"] = FileCase(
    _restart_with_frames_a_file, None, OutputError,
    ("output directory {tmp}/run holds {tmp}/run/frames, which is a file, not a directory",))
FILE_CASES = {**OUTPUT_CASES, **CHECKPOINT_CASES}


@pytest.mark.parametrize("name", list(FILE_CASES))
def test_file_case_is_one_line_exit_2_and_writes_nothing(name, tmp_path, good_checkpoint, capsys, monkeypatch):
    case = FILE_CASES[name]
    if case.skip:
        pytest.skip(case.skip)
    work = tmp_path / "work"
    work.mkdir()
    argv = case.setup(work, good_checkpoint)
    before, good_before = _tree(tmp_path), good_checkpoint.read_bytes()
    if case.patch:
        from softgrain import io as sio

        def denied(*args, **kwargs):
            raise PermissionError(13, "Permission denied")

        monkeypatch.setattr(sio.tempfile, "TemporaryFile", denied)
    try:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("softgrain: "), err
        assert "Traceback" not in err
        for says in case.says:
            assert says.format(tmp=work) in err, err
        assert _tree(tmp_path) == before  # not even an empty output directory is left
        assert good_checkpoint.read_bytes() == good_before
        _assert_no_fifo_opened(tmp_path)
        if case.api is not None:
            with pytest.raises(case.error) as info:
                case.api(work, good_checkpoint)
            assert case.says[0].format(tmp=work).removeprefix("softgrain: ") in str(info.value)
    finally:
        if (work / "locked").exists():
            (work / "locked").chmod(0o700)


def test_an_existing_output_directory_is_reused_with_overwrite(tmp_path):
    """The control of the first output case: with --overwrite the run goes ahead, replacing
    softgrain's own files only."""
    argv = _existing(tmp_path, tmp_path)
    (tmp_path / "out" / "notes.txt").write_text("mine")
    assert main([*argv, "--overwrite", "--set", "time.end=2e-6", "--set", "output.every=1"]) == 0
    assert (tmp_path / "out" / "notes.txt").read_text() == "mine"
    assert list(read_series(tmp_path / "out" / "series.csv")["step"]) == [0, 1, 2]


# --------------------------------------------------------------------------- property: packing files

#: SOFTGRAIN_FUZZ=10 runs ten times the examples of the property-based tests below (a bug hunt).
FUZZ = float(os.environ.get("SOFTGRAIN_FUZZ", "1"))
_FIXTURE = HealthCheck.function_scoped_fixture  # tmp_path is only a scratch directory, rewritten each example

_HEADER_NAMES = ["x", "y", "diameter", "material", "X", "diam", "", " x", "x ", '"y"', "z", "\ufeffx", "durchmesser"]
_CELLS = st.one_of(
    st.sampled_from(["", " ", "nan", "NaN", "inf", "-inf", "1e309", "-1e309", "1e308", "-0", "0", "5e-324",
                     "1_0", "0x10", "١٢", "１２", "+.5", ".", "-", "e3", "rubber", "rubbr", "'0.1'", '"0.1"',
                     "0.01", "0.02", "0.05", "-0.01", "1e-3", "3e-3", "0.015", "0.1", "\u00a0", "é", "💥"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(min_value=-0.2, max_value=0.2).map(repr),
    st.integers(min_value=-10**30, max_value=10**30).map(str),
    st.text(st.characters(exclude_categories=("Cs",)), max_size=6),
)


@st.composite
def packing_files(draw) -> bytes:
    """CSV text: a header of column names (usually the right ones, in any order), rows of
    cells, then noise: a BOM, CRLF or CR line ends, blank lines, extra or missing commas,
    quoting, a trailing line without a newline."""
    if draw(st.integers(0, 3)) > 0:
        columns = draw(st.permutations(["x", "y", "diameter"] + (["material"] if draw(st.booleans()) else [])))
    else:
        columns = draw(st.lists(st.sampled_from(_HEADER_NAMES), min_size=0, max_size=5))
    rows = []
    good = draw(st.booleans())  # rows of valid grains (disjoint, inside the walls), now and then a bad cell
    for i in range(draw(st.sampled_from([1, 2, 3, 4, 0] if good else [0, 1, 2, 3, 4]))):
        n = len(columns) + (0 if good else draw(st.sampled_from([0, 0, 0, 0, -1, 1])))
        cells = [draw(_CELLS) for _ in range(max(n, 0))]
        if good:
            value = {"x": 0.03 * i, "y": draw(st.floats(-0.05, 0.15)), "diameter": draw(st.floats(0.004, 0.02)),
                     "material": draw(st.sampled_from(["", "rubber"]))}  # fmt: skip
            for k, name in enumerate(columns):
                if name in value and draw(st.integers(0, 19)) > 0:
                    v = value[name]
                    cells[k] = v if isinstance(v, str) else draw(st.sampled_from([repr(v), f" {v:.6e} ", f"{v:+g}"]))
        rows.append(cells)
    lines = [",".join(columns)] + [",".join(r) for r in rows]
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 2]))):
        lines.insert(draw(st.integers(0, len(lines))), draw(st.sampled_from(["", " ", ",,,", '"', "#", "x,y"])))
    end = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    text = end.join(lines) + (end if draw(st.booleans()) else "")
    if draw(st.booleans()):
        text = "\ufeff" + text
    data = text.encode("utf-8")
    data += draw(st.sampled_from([b""] * 17 + [b"\xff", b"\x00", b"\xc3"]))  # now and then, not UTF-8 or a NUL
    return data


def _load_with_packing(tmp_path: Path, data: bytes, table: dict | None = None) -> object:
    (tmp_path / "pack.csv").write_bytes(data)
    raw = base()
    raw["wall"] = [
        {"name": "bottom", "point": [0.0, -0.1], "normal": [0, 1]},
        {"name": "top", "point": [0.0, 0.2], "normal": [0, -1], "velocity": [0, -0.5]},
    ]
    raw["grain"] = []
    raw["packing"] = table or {"file": "pack.csv", "material": "rubber"}
    (tmp_path / "s.toml").write_text(tomli_w.dumps(raw))
    return load_scenario(tmp_path / "s.toml")


@pytest.mark.parametrize("end", ["\n", "\r\n", "\r"], ids=["LF", "CRLF", "CR"])
@pytest.mark.parametrize("bom", ["", "\ufeff"], ids=["", "BOM"])
def test_packing_file_line_ends_and_bom(tmp_path, end, bom):
    """Found by the property test below: a file with CR line ends (no LF) was rejected as
    'not a CSV file (new-line character seen in unquoted field ...)'. Every line end reads,
    and a problem names the right line."""
    text = bom + end.join(["x,y,diameter", "0.0,0.05,0.01", "", "0.03,0.05,0.01"]) + end
    s = _load_with_packing(tmp_path, text.encode())
    pack = str(tmp_path / "pack.csv")
    assert s.grain_labels == (f"{pack}:2", f"{pack}:4")
    with pytest.raises(ScenarioError) as info:
        _load_with_packing(tmp_path, text.replace("0.03,", "abc,").encode())
    assert [p[0] for p in info.value.problems] == [f"{pack}:4.x"]


@settings(max_examples=int(400 * FUZZ), deadline=None, suppress_health_check=[_FIXTURE])
@given(data=packing_files(), with_default=st.booleans())
def test_random_packing_files_load_or_raise_one_scenario_error(tmp_path, data, with_default):
    table = {"file": "pack.csv", "material": "rubber"} if with_default else {"file": "pack.csv"}
    try:
        s = _load_with_packing(tmp_path, data, table)
    except ScenarioError as e:
        event("rejected")
        assert e.problems and all(isinstance(k, str) and isinstance(a, str) and a for k, _, a in e.problems)
        pack = str(tmp_path / "pack.csv")
        for key, _, allowed in e.problems:  # a problem of the file names the file
            assert key.startswith(("packing.", pack, "discretisation.")) or pack in allowed, (key, allowed)
        return
    event("accepted")
    assert s.grains and all(math.isfinite(g.diameter) and g.diameter > 0 for g in s.grains)
    assert all(math.isfinite(c) for g in s.grains for c in g.center)
    assert tomllib.loads(s.to_toml())  # and the resolved scenario is TOML


# --------------------------------------------------------------------------- property: build and step

_LAYOUTS = st.sampled_from(["rings", "lattice"])


_SPEEDS = st.floats(-5, 5) | st.sampled_from([0.0, 1e3, -1e5])  # m/s; now and then far more than a cell a step


@st.composite
def small_scenarios(draw) -> tuple[dict, bytes | None]:
    """A small scenario, often valid: 1-4 grains of 2-8 cells across (at most ~450 points
    each) in slots of 9 cells, lengths and times scaled by 10^k, the whole moved off the
    origin now and then, random models, moduli, densities, solver choices, walls (a box,
    or random half-planes), velocities, gravity, stop conditions; the last grains from a
    packing file. Some are invalid (overlaps, walls crossing grains, too far from the
    origin): they must be rejected with a ScenarioError and never reach the native model."""
    scale = 10.0 ** draw(st.integers(-6, 4))
    h = scale * 1e-3
    ppc = draw(st.integers(1, 3))
    n = draw(st.integers(1, 4))
    slot = 9 * h
    offset = draw(st.sampled_from([0.0] * 6 + [1e3, -1e6, 1e8, 9.9e8, -2e9, 1e12, 1e300])) * h
    offset = np.array([offset, draw(st.sampled_from([0.0, 1.0, -1.0])) * offset])
    jitter = st.floats(-3.0, 3.0) if draw(st.integers(0, 4)) == 0 else st.floats(-0.5, 0.5)
    grains = []
    for i in range(n):
        centre = np.array([(i % 2 + 0.5) * slot, (i // 2 + 0.5) * slot]) + h * np.array([draw(jitter), draw(jitter)])
        grains.append({
            "center": (centre + offset).tolist(),
            "diameter": h * draw(st.floats(2.0, 8.0)),
            "material": draw(st.sampled_from(["a", "b"])),
            "velocity": [draw(_SPEEDS), draw(_SPEEDS)],
            "angular_velocity": draw(_SPEEDS) / h,
        })  # fmt: skip
    width, height = 2 * slot, 2 * slot
    models = st.sampled_from(["linear_elastic", "saint_venant_kirchhoff", "neo_hookean"])
    materials = []
    for name in ("a", "b"):
        mu = 10.0 ** draw(st.floats(-3, 15))
        lam = mu * draw(st.sampled_from([-0.6, -0.66, 0.0, 1.0, 30.0, 1000.0, 1e6]))
        materials.append({"name": name, "model": draw(models), "lambda": lam, "mu": mu,
                          "density": 10.0 ** draw(st.floats(-3, 8))})  # fmt: skip
    walls = []
    kind = draw(st.sampled_from(["box", "none", "random"]))
    if kind == "box":
        walls = [
            {"name": "bottom", "point": [0.0, 0.0], "normal": [0, 1]},
            {"name": "left", "point": [0.0, 0.0], "normal": [1, 0], "friction": draw(st.floats(0, 1))},
            {"name": "right", "point": [width, 0.0], "normal": [-1, 0]},
            {"name": "top", "point": [0.0, height], "normal": [0, -1], "velocity": [0, -abs(draw(_SPEEDS))]},
        ]
    elif kind == "random":
        for k in range(draw(st.integers(1, 3))):
            angle = draw(st.floats(0, 2 * math.pi))
            normal = [math.cos(angle), math.sin(angle)]
            centre = np.array([width / 2, height / 2])
            point = (centre - np.array(normal) * draw(st.floats(0.5, 3)) * width).tolist()
            walls.append({"name": f"w{k}", "point": point, "normal": normal, "friction": draw(st.floats(0, 2)),
                          "velocity": [draw(_SPEEDS), draw(_SPEEDS)]})  # fmt: skip
    for w in walls:
        w["point"] = (np.array(w["point"]) + offset).tolist()
    dt = 10.0 ** draw(st.floats(-10, -2)) * scale
    raw = {
        "gravity": [draw(st.floats(-1e4, 1e4)), draw(st.floats(-1e4, 1e4))],
        "time": {"dt": dt, "end": dt * draw(st.sampled_from([3, 1.5, 1.0001]))},
        "solver": {
            "coupling": draw(st.sampled_from(["delassus", "paper"])),
            "contact_detection": draw(st.sampled_from(["gap", "node"])),
            "contact_normal": draw(st.sampled_from(["pair", "node"])),
            "newton_max_iterations": draw(st.integers(1, 25)),
            "newton_tol_displacement": 10.0 ** draw(st.floats(-12, -0.01)),
            "contact_max_iterations": draw(st.integers(1, 40)),
            "contact_tol": 10.0 ** draw(st.floats(-12, -0.01)),
            "threads": draw(st.sampled_from([1, 1, 2])),
        },
        "discretisation": {
            "cell_size": h, "points_per_cell": ppc, "point_layout": draw(_LAYOUTS),
            "pic_fraction": draw(st.floats(0, 1)), "anti_locking": draw(st.sampled_from(["fbar", "none"])),
            "shape_functions": draw(st.sampled_from(["bilinear", "quadratic_bspline"])),
        },  # fmt: skip
        "material": materials,
        "friction": [{"materials": ["a", "b"], "coefficient": draw(st.floats(0, 2))}] if draw(st.booleans()) else [],
        "grain": grains,
        "wall": walls,
        "output": {"every": draw(st.integers(1, 3)), "vtk_every": 0},
    }
    if kind == "box":
        raw["stop"] = draw(st.sampled_from([{}, {"phi": 0.9}, {"vertical_strain": -0.1}, {"phi": 0.01}]))
    elif walls and draw(st.booleans()):
        raw["stop"] = {"wall": walls[0]["name"], "wall_displacement": draw(st.floats(1e-9, 1.0)) * h}
    pack = None
    if draw(st.booleans()) and len(grains) > 1:  # the last grains from a packing file
        k = draw(st.integers(1, len(grains) - 1))
        moved = raw["grain"][k:]
        raw["grain"] = raw["grain"][:k]
        rows = [f"{g['center'][0]!r},{g['center'][1]!r},{g['diameter']!r},{g['material']}" for g in moved]
        pack = ("x,y,diameter,material\n" + "\n".join(rows) + "\n").encode()
        raw["packing"] = {"file": "pack.csv", "velocity": moved[0]["velocity"],
                          "angular_velocity": moved[0]["angular_velocity"]}  # fmt: skip
    if draw(st.booleans()):
        raw["discretisation"].update(transfer="apic", pic_fraction=0.0)
    if draw(st.booleans()):
        raw["time"]["theta"] = draw(st.floats(0.5, 1))
    return raw, pack


@settings(max_examples=int(200 * FUZZ), deadline=None, suppress_health_check=[_FIXTURE, HealthCheck.too_slow])
@given(case=small_scenarios())
def test_small_scenarios_build_and_step_without_a_panic(tmp_path, case):
    """A small random scenario that loads either builds and steps twice, or fails with one
    of the two errors that only the model can find: a grain the grid cannot discretise
    (ScenarioError) or a step that fails (SolverError, with a message). Any other error,
    or a panic, fails the test."""
    raw, pack = case
    if pack is not None:
        (tmp_path / "pack.csv").write_bytes(pack)
    (tmp_path / "s.toml").write_text(tomli_w.dumps(raw))
    try:
        scenario = load_scenario(tmp_path / "s.toml")
    except ScenarioError:
        event("rejected on load")
        return
    try:
        sim = Simulation(scenario)
    except ScenarioError as e:  # the one check that needs the grid: a grain it cannot hold
        assert e.problems and all("cannot discretise this grain" in allowed for _, _, allowed in e.problems), e
        event("rejected on build")
        return
    assert len(sim.model.points()["J"]) < 12_000
    rows = []
    try:
        sim.run([lambda _s, row: rows.append(row)], stop_after_steps=2)
    except SolverError as e:  # a failed step: it says which and what to do
        assert str(e).strip(), "a solver error with no message"
        event("built, then SolverError")
        return
    sim.progress()
    event("stepped")
    assert rows and rows[0]["step"] == 0


@settings(max_examples=int(40 * FUZZ), deadline=None, suppress_health_check=[_FIXTURE])
@given(data=packing_files())
def test_random_packing_files_that_load_also_build(tmp_path, data):
    """(a) then (b): a packing file that loads builds a model and steps, or fails with a
    grain the grid cannot discretise (ScenarioError) or a failed step (SolverError); never
    a panic or another error."""
    try:
        s = _load_with_packing(tmp_path, data)
    except ScenarioError:
        return
    assume(sum(g.diameter**2 for g in s.grains) < 400 * s.discretisation.cell_size**2)  # < ~2000 points
    try:
        sim = Simulation(s)
    except ScenarioError as e:  # a grain the grid cannot hold
        assert e.problems and all("cannot discretise this grain" in allowed for _, _, allowed in e.problems), e
        return
    try:
        sim.model.step()
    except SolverError as e:
        assert str(e).strip(), "a solver error with no message"
