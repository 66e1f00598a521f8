"""``--set``-style overrides: ``"dotted.key=value"`` parsed (:func:`parse_override`) and applied
to the raw document, elements of arrays of tables chosen by index or by name."""

from __future__ import annotations

import math
import re
import tomllib
from typing import Any

from ..errors import ScenarioError
from .messages import Problem, _fields, _known_text, _too_many_digits
from .schema import _INPUT_TABLES, _TABLES, _TopLevel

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
    try:
        value = _parse_value(value_text.strip())
    except ValueError:  # tomllib: an integer of more digits than Python converts
        _, shown, allowed = _too_many_digits(value_text) or (0, value_text.strip(), "not a value that can be read")
        raise ScenarioError([(".".join(path), shown, allowed)]) from None
    unrepresentable = _unrepresentable(value_text.strip(), value)
    if unrepresentable:
        raise ScenarioError([(".".join(path), value_text.strip(), unrepresentable)])
    return path, value


#: A TOML float literal: sign, digits (with underscores), fraction, exponent.
_FLOAT_LITERAL = re.compile(r"[+-]?[0-9_]+(\.[0-9_]+)?([eE][+-]?[0-9_]+)?")


def _unrepresentable(text: str, value: object) -> str | None:
    """What to say of a number written as ``text`` that no double holds: a literal with a digit
    other than 0 that reads as 0.0 (``1e-400`` underflows), or a finite literal that reads as an
    infinity (``1e400`` overflows); None for any other value. Validation would see only the 0.0
    or the inf, and a message quoting it would not be what was written."""
    if not isinstance(value, float) or not _FLOAT_LITERAL.fullmatch(text):
        return None
    mantissa = re.split(r"[eE]", text)[0]
    if value == 0.0 and re.search(r"[1-9]", mantissa):
        return (f"{text} is nearer 0 than the smallest positive double (about 4.9e-324) and would be read as "
                f"{value!r}, not the number written; write 0 if 0 is meant")  # fmt: skip
    if math.isinf(value):
        return (f"{text} is larger than the largest double (about 1.8e308) and would be read as {value!r}, "
                "not the number written")  # fmt: skip
    return None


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
            known = _known_tables(node, at_root)
            known_text = f"; {_known_text(part, known)}" if known else ""
            raise _PathError(f"unknown table '{where}'{known_text}")
        child = node[part]
    if not isinstance(child, (dict, list)):
        raise _PathError(f"'{where}' is not a table or an array")
    return child


def _known_tables(node: dict, at_root: bool) -> list[str]:
    """The tables and arrays an override can go into from ``node``. At the top level the schema's, in its
    order (that of docs/scenario.md and of "allowed keys"), not the file's: those present and those made
    when absent. Below it, those present, sorted."""
    if at_root:
        made = (*_TABLES, *_INPUT_TABLES)
        return [k for k in _fields(_TopLevel) if k in made or isinstance(node.get(k), (dict, list))]
    return sorted(str(k) for k, v in node.items() if isinstance(v, (dict, list)))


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
