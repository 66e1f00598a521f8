"""Problems as :class:`~softgrain.errors.ScenarioError` lists them, ``(key, value, allowed)``:
pydantic's errors translated (``_check``, ``_translate``, ``_expect``), the suggestions of a close
name (``_known_text``), :data:`MISSING`, and the cap of :data:`MAX_LISTED` problems per key
pattern (``_Lister``, ``_capped``)."""

from __future__ import annotations

import difflib
import functools
import re
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Sequence, get_args, get_origin

from annotated_types import Ge, Gt, Le, Lt
from pydantic import BaseModel, ValidationError

Problem = tuple[str, object, str]

#: At most this many problems are listed per key pattern (e.g. ``grain[].center``).
MAX_LISTED = 20


class _Missing:
    """The value reported for a required key that is absent."""

    def __repr__(self) -> str:
        return "<missing>"


MISSING = _Missing()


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
        ctx = err.get("ctx") or {}
        return (key, value, f"expected {expect}; got {_type_text(value, ctx.get('index'), ctx.get('item'))}")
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


def bounds(metadata: list) -> tuple[tuple[str, float] | None, tuple[str, float] | None]:
    """A field's lower and upper bounds from its constraints, each as (bracket, value): "(" or "["
    for > or ≥, ")" or "]" for < or ≤; None where it has none."""
    lo = next((("(", m.gt) for m in metadata if isinstance(m, Gt)), None) or next(
        (("[", m.ge) for m in metadata if isinstance(m, Ge)), None
    )
    hi = next(((")", m.lt) for m in metadata if isinstance(m, Lt)), None) or next(
        (("]", m.le) for m in metadata if isinstance(m, Le)), None
    )
    return lo, hi


def _bounds_text(metadata: list) -> str:
    lo, hi = bounds(metadata)
    if lo and hi:
        return f"in {lo[0]}{lo[1]:g}, {hi[1]:g}{hi[0]}"
    if lo:
        return f"{'>' if lo[0] == '(' else '>='} {lo[1]:g}"
    if hi:
        return f"{'<' if hi[0] == ')' else '<='} {hi[1]:g}"
    return ""


def _type_text(value: object, index: int | None = None, item: str = "") -> str:
    """``"an integer"``, ``"an array of 2 items, of which item 1 is an integer (1), not a non-empty
    string"``: what ``value`` is; of an array, its item ``index`` (its validator's first wrong one) and
    ``item``, what each item must be."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string" if value else "an empty string"
    if isinstance(value, (list, tuple)):
        items = f"an array of {len(value)} item{'s' if len(value) != 1 else ''}"
        if index is None:
            return items
        return f"{items}, of which item {index} is {_type_text(value[index])} ({value[index]!r}), not {item}"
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


def _too_many_digits(text: str) -> tuple[int, str, str] | None:
    """The first decimal integer of ``text`` with more digits than Python converts to an int
    (``sys.get_int_max_str_digits()``, 4300: tomllib raises a ValueError on it): its line, the
    integer shortened for a message, and what is allowed; None if there is none."""
    import re
    import sys

    limit = sys.get_int_max_str_digits()
    m = re.search(rf"[0-9][0-9_]{{{limit},}}", text) if limit else None
    if m is None:
        return None
    digits = m.group().replace("_", "")
    shown = f"{digits[:12]}...({len(digits)} digits)"
    return text.count("\n", 0, m.start()) + 1, shown, (f"an integer of {len(digits)} digits, more than the {limit} that are read; every integer key has "
                   f"a bound far below (docs/scenario.md)")  # fmt: skip
