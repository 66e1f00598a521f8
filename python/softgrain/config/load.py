"""Loading: :func:`load_scenario` reads the TOML file (or takes a dict), applies the overrides,
validates every table, reads the ``[packing]`` file, runs the checks across fields and resolves
the :class:`~softgrain.config.Scenario`; every problem is raised at once."""

from __future__ import annotations

import os
import re
import tomllib
from typing import Sequence

from ..errors import ScenarioError
from .checks import _cross_checks, _material_names
from .grain_tables import loads, paused_gc, read_written
from .messages import Problem, _capped, _check, _known_text, _too_many_digits
from .overrides import _apply_override, _copy_tree, _override_list
from .packing import _PackedRows, _read_packing
from .scenario import Grains, Scenario, _Labels
from .schema import _ARRAYS, _TABLES, _TopLevel, PackingConfig

def load_scenario(source: str | os.PathLike | dict, overrides: Sequence[str] = ()) -> Scenario:
    """Read ``source`` (a .toml path or a parsed dict), apply ``overrides``, validate, resolve.

    ``overrides`` are ``"dotted.key=value"`` strings (see :func:`parse_override`);
    elements of ``[[material]]`` and ``[[wall]]`` can be chosen by index or by
    name, elements of ``[[grain]]`` and ``[[friction]]`` by index.  A relative
    ``packing.file`` is read from the directory of the scenario file (from the
    working directory when ``source`` is a dict).  Raises ScenarioError only.
    """
    with paused_gc():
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


#: The largest scenario file read as TOML in general (bytes): far above any scenario written by
#: hand (list many grains in a [packing] file), and some 20 s for tomllib.
MAX_SCENARIO_BYTES = 64 << 20
#: The largest scenario file read at all (bytes): one larger than MAX_SCENARIO_BYTES is read only
#: as softgrain writes one (a run's ``scenario.toml``, every grain a ``[[grain]]`` table as
#: :meth:`Grains.toml_tables` writes it, read by :mod:`.grain_tables`; 163 MiB for 10^6 grains,
#: 4.7 s), the rest of it within MAX_SCENARIO_BYTES: this bound is some 6 million grains.
MAX_WRITTEN_SCENARIO_BYTES = 1 << 30


def _read_source(source: object) -> tuple[dict, str | None]:
    """The raw document and the file it came from (None for a dict)."""
    if isinstance(source, dict):
        return source, None
    if not isinstance(source, (str, os.PathLike)):
        raise ScenarioError([("<source>", source, "expected a path to a .toml file or a dict")])
    path = os.fspath(source)
    if isinstance(path, bytes):
        path = os.fsdecode(path)
    return read_scenario_file(path), path


def read_scenario_file(path: str) -> dict:
    """The TOML table of the scenario file ``path``, unvalidated: what ``tomllib`` reads
    (:func:`.grain_tables.loads`). A ScenarioError whose one problem's key is the path (the
    line, for a syntax error) if it is not a regular file (a FIFO, a device: refused before it
    is read, :func:`softgrain.io.open_input`), cannot be read, is not UTF-8, not TOML, or is
    larger than the bounds above."""
    from ..io import NotARegularFile, open_input

    try:
        with open_input(path, "a scenario file (TOML)") as f:
            size = os.fstat(f.fileno()).st_size
            if size > MAX_WRITTEN_SCENARIO_BYTES:
                raise ScenarioError([_too_large(path, size)], path)
            data = f.read(MAX_WRITTEN_SCENARIO_BYTES + 1)
        if len(data) > MAX_WRITTEN_SCENARIO_BYTES:  # it grew while it was read
            raise ScenarioError([_too_large(path, len(data))], path)
        text = data.decode("utf-8-sig")  # -sig: a byte-order mark, as some editors write, is not TOML
    except FileNotFoundError:
        raise ScenarioError([(path, path, "file not found")], path) from None
    except NotARegularFile as e:
        raise ScenarioError([(path, path, e.strerror)], path) from None
    except UnicodeDecodeError as e:
        raise ScenarioError([(path, path, f"not UTF-8 text ({e.reason} at byte {e.start})")], path) from None
    except (OSError, ValueError) as e:  # ValueError: a NUL in the path
        raise ScenarioError([(path, path, f"cannot read the file: {getattr(e, 'strerror', None) or e}")], path) from None
    if len(data) > MAX_SCENARIO_BYTES:
        written = read_written(text)
        if written is None or written[1] > MAX_SCENARIO_BYTES:
            raise ScenarioError([_too_large(path, len(data))], path)
        return written[0]
    try:
        return loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError([_syntax_problem(path, text, e)], path) from None
    except ValueError:  # tomllib: an integer of more digits than Python converts
        line, shown, allowed = _too_many_digits(text) or (0, path, "not a TOML value that can be read")
        raise ScenarioError([(f"{path}:{line}" if line else path, shown, allowed)], path) from None


def _too_large(path: str, size: int) -> Problem:
    return (path, path, f"{_mib(size)}: a scenario file larger than {_mib(MAX_SCENARIO_BYTES)} is read only as "
            f"softgrain writes one (a run's scenario.toml, its [[grain]] tables as written), at most "
            f"{_mib(MAX_WRITTEN_SCENARIO_BYTES)}; list many grains in a [packing] file")  # fmt: skip


def _mib(size: int) -> str:
    return f"{size / (1 << 20):.3g} MiB"


def _syntax_problem(path: str, text: str, error: tomllib.TOMLDecodeError) -> Problem:
    """One problem ``("FILE:LINE", line text, "TOML syntax error: ...")``."""
    m = re.search(r"at line (\d+), column (\d+)", str(error))
    if not m:
        return (path, path, f"TOML syntax error: {error}")
    line = int(m.group(1))
    lines = text.splitlines()
    content = lines[line - 1] if 0 < line <= len(lines) else ""
    return (f"{path}:{line}", content, f"TOML syntax error in {path}, line {line}: {error}")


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
    return Scenario(
        materials=arrays["material"],
        grains=Grains.of(arrays["grain"], packed),
        walls=arrays["wall"],
        gravity=top.gravity,
        frictions=arrays["friction"],
        grain_labels=_Labels(len(arrays["grain"]), packed),
        packing=packing,
        packed_grains=len(packed.diameters) if packed else 0,
        **tables,
    )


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
