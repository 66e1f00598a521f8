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

The package, one concern a module: :mod:`.schema` (the sections, the field types, ``CHOICES``
and the limits), :mod:`.messages` (pydantic's errors as problems, suggestions, the cap per key
pattern), :mod:`.overrides` (``--set``), :mod:`.packing` (the packing file's reader),
:mod:`.checks` (the checks across fields: stops, names, memory, grid range, walls, overlaps),
:mod:`.scenario` (:class:`Scenario`) and :mod:`.load` (:func:`load_scenario`). Each imports only
modules before it in that order; this one re-exports the names that callers import from
``softgrain.config``.
"""

from __future__ import annotations

from . import checks, grain_tables, load, messages, overrides, packing, scenario, schema  # noqa: F401 (softgrain.config.packing, ...)
from .checks import estimate_resources, format_bytes, memory_estimate
from .load import load_scenario, read_scenario_file
from .messages import MAX_LISTED, MISSING, _capped, _known_text
from .overrides import parse_override
from .packing import (
    CSV_NUMBER, MAX_PACKING_CHARS, PACKING_CHUNK_CHARS, PACKING_COLUMNS, _csv_numbers, _packing_header, _read_packing,
)  # fmt: skip
from .scenario import Grains, Scenario
from .schema import (
    _ARRAYS, _TABLES, CHOICES, MAX_GRID_CELLS, MEMORY_PER_POINT, TOUCH_TOL, DiscretisationConfig, FrictionConfig,
    GrainConfig, MaterialConfig, OutputConfig, PackingConfig, SolverConfig, StopConfig, TimeConfig, WallConfig,
    _TopLevel,
)  # fmt: skip

__all__ = [
    "MISSING",
    "DiscretisationConfig",
    "FrictionConfig",
    "GrainConfig",
    "Grains",
    "MaterialConfig",
    "OutputConfig",
    "PackingConfig",
    "Scenario",
    "SolverConfig",
    "StopConfig",
    "TimeConfig",
    "WallConfig",
    "load_scenario",
    "read_scenario_file",
    "parse_override",
]
