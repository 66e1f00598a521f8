"""Reading a scenario's TOML text: :func:`loads` is ``tomllib.loads``, but reads the ``[[grain]]``
tables a tenth of the time when they are exactly as :meth:`Grains.toml_tables` writes them (a
run's ``scenario.toml``, a checkpoint's scenario): 10^6 grains, 163 MiB, take 54-58 s through
tomllib, 4.7 s here. Anything else (a table written by hand, another spacing, a comment, an integer where
the writer writes a float) is read by tomllib, whole: the result is always what tomllib gives.

The strict reader takes the first line ``[[grain]]`` and the grain tables that follow it, each
in the writer's form; the text before them (``head``) and after (``tail``) are read by tomllib.
That is the document tomllib reads when all of the following hold, else tomllib reads it whole:

- ``head`` alone is valid TOML: it ends at the top level, not inside a multi-line string or
  array, so the first ``[[grain]]`` is a table header;
- ``tail`` is empty or starts (after blank lines) with a table header, so none of its lines
  belong to the last grain table;
- ``head + tail`` is valid TOML and holds no key ``grain``: no grain tables other than the
  block's, and no other use of the name.

Numbers are Python's ``repr`` of a float (what the writer writes), which tomllib reads with
``float`` as well; a material name is a TOML basic string, each distinct one read by tomllib.
"""

from __future__ import annotations

import contextlib
import gc
import re
import tomllib
from collections.abc import Iterator

_FLOAT = r"-?(?:(?:0|[1-9][0-9]*)(?:\.[0-9]+(?:e[+-][0-9]+)?|e[+-][0-9]+)|inf|nan)"
_STRING = r'"[^"\\\n]*(?:\\.[^"\\\n]*)*"'


def _record(f: str, s: str) -> str:
    """One grain table of :meth:`Grains.toml_tables` with ``f`` for each number, ``s`` for the material."""
    return (
        rf"\[\[grain\]\]\ncenter = \[\n    {f},\n    {f},\n\]\ndiameter = {f}\nmaterial = {s}\n"
        rf"velocity = \[\n    {f},\n    {f},\n\]\nangular_velocity = {f}\n"
    )


#: One grain table, its seven values as groups: splitting the text from the first grain table
#: on it gives what lies between the tables (a blank line each), and after the last (``tail``).
_GRAIN = re.compile(_record(f"({_FLOAT})", f"({_STRING})"))
_FIELDS = 7
_FIRST = re.compile(r"^\[\[grain\]\]\n", re.MULTILINE)
_TAIL = re.compile(r"\n*(?:\[|\Z)")


def loads(text: str) -> dict:
    """``tomllib.loads(text)``, the same dict (keys in the same order) and the same errors."""
    written = read_written(text)
    return tomllib.loads(text) if written is None else written[0]


def read_written(text: str) -> tuple[dict, int] | None:
    """The document and the length of what is not its grain tables (``head`` and ``tail``), its
    grain tables read by the strict reader; None where that does not apply (see the module
    docstring), as for a text with no grain table."""
    first = _FIRST.search(text)
    if first is None:
        return None
    parts = _GRAIN.split(text[first.start() :])
    between, tail = parts[0 : -1 : _FIELDS + 1], parts[-1]
    if len(parts) == 1 or between[0] != "" or any(gap != "\n" for gap in between[1:]) or not _TAIL.match(tail):
        return None
    head = text[: first.start()]
    try:
        alone = tomllib.loads(head)
        rest = tomllib.loads(head + tail)
    except tomllib.TOMLDecodeError:
        return None
    if "grain" in rest:
        return None
    grains = _grains([parts[k :: _FIELDS + 1] for k in range(1, _FIELDS + 1)])
    if grains is None:
        return None
    ordered = {k: rest[k] for k in alone}
    ordered["grain"] = grains
    ordered.update((k, v) for k, v in rest.items() if k not in ordered)
    return ordered, len(head) + len(tail)


def _grains(columns: list[list[str]]) -> list[dict] | None:
    """The grain tables of the seven ``columns`` of strings; None if a material name is not a
    string tomllib reads."""
    x, y, d, m, vx, vy, w = columns
    names: dict[str, str] = {}
    for token in set(m):
        try:
            names[token] = tomllib.loads(f"m = {token}")["m"]
        except tomllib.TOMLDecodeError:
            return None
    x, y, d, vx, vy, w = (list(map(float, c)) for c in (x, y, d, vx, vy, w))
    with paused_gc():
        return [
            {"center": [a, b], "diameter": c, "material": names[n], "velocity": [e, f], "angular_velocity": g}
            for a, b, c, n, e, f, g in zip(x, y, d, m, vx, vy, w)
        ]


@contextlib.contextmanager
def paused_gc() -> Iterator[None]:
    """The cyclic garbage collector off inside: making millions of lists, dicts and models, none
    of them garbage, it would run again and again over all of them (10^6 grains: 11 s of 13 to
    make their tables, 6 s of 12 to validate them)."""
    paused = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if paused:
            gc.enable()
