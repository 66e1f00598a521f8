"""The scenario reference, docs/scenario.md, generated from the schema (:mod:`softgrain.config`).

Each section's table has one row per field of its model, in the model's order: the key
(the alias where there is one), the type from the annotation, the unit (``unit`` of the
field), the default (the field's default, ``absent`` for an optional key left out, or
**required**), what is allowed (the constraints or the ``Literal`` values, or ``expect``
where the field gives one, then ``rule``: what is checked across fields) and the meaning
(the field's description). The prose around the tables is here, per section.

``python -m softgrain.docs`` writes docs/scenario.md; ``--check`` only compares it
(exit code 1 when it is stale). ``tests/unit/test_docs.py`` checks it too.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, get_args, get_origin

from annotated_types import MinLen
from pydantic import BaseModel

from . import config
from .config import (
    DiscretisationConfig, FrictionConfig, GrainConfig, MaterialConfig, OutputConfig, PackingConfig, SolverConfig,
    StopConfig, TimeConfig, WallConfig, _TopLevel,
)  # fmt: skip
from .config.messages import bounds
from .timestep import GROW_AFTER, MAX_GROW_AFTER

#: Where the generated reference lives, from the repository root.
SCENARIO_MD = Path("docs") / "scenario.md"
#: The command that writes it.
COMMAND = ".venv/bin/python -m softgrain.docs"
#: The columns of every key table.
COLUMNS = ("key", "type", "unit", "default", "allowed", "meaning")


@dataclass(frozen=True)
class Section:
    """One table of the reference: ``name`` as TOML writes it (``[time]``, ``[[grain]]``,
    or ``""`` for the top level), its model, and the prose before and after its table."""

    name: str
    model: type[BaseModel]
    before: str = ""
    after: str = ""

    @property
    def key(self) -> str:
        """The top-level key of the section (``time``, ``grain``), ``""`` for the top level."""
        return self.name.strip("[]")

    @property
    def heading(self) -> str:
        if not self.name:
            return "Top level"
        field = _TopLevel.model_fields[self.key]
        extra = field.json_schema_extra or {}
        if get_origin(field.annotation) is list:
            if "rule" in extra:
                how = f"; {extra['rule']}"
            elif any(isinstance(m, MinLen) and m.min_length > 0 for m in field.metadata):
                how = ", at least one"
            else:
                how = ", may be empty"
            return f"`{self.name}` (array of tables{how})"
        if field.is_required():
            return f"`{self.name}` (required)"
        if all(f.default is not None or "absent" in (f.json_schema_extra or {}) for f in self.model.model_fields.values()):
            return f"`{self.name}` (optional; every key has a default)"
        return f"`{self.name}` (optional)"


# --------------------------------------------------------------------------- cells

def _cell(text: str) -> str:
    """Text fit for a Markdown table cell: ``|`` escaped, no line breaks."""
    return " ".join(text.split()).replace("|", "\\|")


def _code_names(text: str) -> str:
    """``expect`` texts are written for messages: put table names and patterns in code spans."""
    text = re.sub(r"(\^\S+\$)", r"`\1`", text)
    return re.sub(r"(?<![`\w])(\[\[?[a-z_]+\]\]?)(?![`\w(])", r"`\1`", text)


def _unit(text: str) -> str:
    return text.replace("^2", "²").replace("^3", "³") if text else "–"


def _kind(annotation: Any) -> str:
    """The TOML type of an annotation: number, integer, string, [number, number], table ..."""
    origin, args = get_origin(annotation), [a for a in get_args(annotation) if a is not type(None)]
    if origin is Annotated:
        return _kind(args[0])
    if origin is Literal or annotation is str:
        return "string"
    if annotation is float:
        return "number"
    if annotation is int:
        return "integer"
    if annotation is dict:
        return "table"
    if origin is list:
        return "array of tables"
    if origin is tuple:
        return "[" + ", ".join(_kind(a) for a in args) + "]"
    if len(args) == 1:  # X | None
        return _kind(args[0])
    raise TypeError(f"no TOML type for {annotation!r}")


def number(x: float | int) -> str:
    """``1e-6``, ``0.25``, ``10⁴``: a bound or default as the reference writes it."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise TypeError(x)
    if isinstance(x, int) and x >= 10_000 and 10 ** (len(str(x)) - 1) == x:
        return "10" + str(len(str(x)) - 1).translate(str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹"))
    if isinstance(x, int):
        return str(x)
    return re.sub(r"e([+-])0*(\d)", lambda m: "e" + ("-" if m.group(1) == "-" else "") + m.group(2), repr(x))


def _default(field: Any) -> str:
    extra = field.json_schema_extra or {}
    if field.is_required():
        return "**required**"
    value = field.default
    if value is None:
        return extra.get("absent", "none")
    if isinstance(value, dict) and not value:
        return "empty"
    if isinstance(value, list) and not value:
        return "empty"
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, tuple):
        return "`[" + ", ".join(f"{v:g}" for v in value) + "]`"
    return f"`{number(value)}`"


def _constraints(field: Any) -> str:
    """What the field's type and constraints allow, as the reference writes it."""
    annotation = field.annotation
    args = [a for a in get_args(annotation) if a is not type(None)]
    if get_origin(annotation) is Literal:
        return ", ".join(f'`"{a}"`' for a in args)
    meta = field.metadata
    lo, hi = bounds(meta)
    if lo and hi:
        return f"in {lo[0]}{number(lo[1])}, {number(hi[1])}{hi[0]}"
    kind = _kind(annotation)
    parts = ["finite"] if kind in ("number", "[number, number]") else []
    if lo:
        parts.append(f"{'>' if lo[0] == '(' else '≥'} {number(lo[1])}")
    if hi:
        parts.append(f"{'<' if hi[0] == ')' else '≤'} {number(hi[1])}")
    pattern = next((m.pattern for m in meta if getattr(m, "pattern", None)), None)
    if pattern:
        parts.append(f"matches `{pattern}`")
    least = next((m.min_length for m in meta if isinstance(m, MinLen) and m.min_length > 0), None)
    if least:
        parts.append("non-empty" if kind == "string" else f"at least {least}")
    return ", ".join(parts)


def _allowed(field: Any) -> str:
    extra = field.json_schema_extra or {}
    parts = [_code_names(extra["expect"]) if "expect" in extra else _constraints(field), extra.get("rule", "")]
    return "; ".join(p for p in parts if p) or "–"


# --------------------------------------------------------------------------- text

INTRODUCTION = f"""\
<!-- Generated from python/softgrain/config/schema.py by `{COMMAND}`: edit the schema's
field texts (or python/softgrain/docs.py for the prose), not this file. -->

# Scenario reference

A scenario is a TOML file that describes one run: time stepping, stopping
rule, solver settings, discretisation, materials, friction between them,
grains (in the file or from a packing file) and rigid walls.
`softgrain.config.load_scenario(path_or_dict, overrides)` reads it, applies
overrides ([usage.md](usage.md#overrides---set)), checks everything and returns a fully
resolved `Scenario`, with defaults filled in and wall normals normalised. What a problem
is reported as: [usage.md](usage.md#errors).

All quantities are SI. The model is 2D plane strain, so masses, forces and
energies are per unit out-of-plane thickness (kg/m, N/m, J/m).

Numbers: integers are accepted where a number is expected (`990` means
`990.0`). Booleans and strings are not. `nan` and `inf` are rejected
everywhere. Vectors are arrays of two finite numbers, `[x, y]`.

Every table below is generated from the schema, `python/softgrain/config/schema.py`: a key's
type, unit, default and allowed values are those that validation applies.

## Example

```toml
gravity = [0.0, 0.0]

[time]
dt = 1e-7

[stop]
wall = "top"
wall_displacement = 2e-3

[discretisation]
cell_size = 1e-3

[[material]]
name = "rubber"
model = "neo_hookean"
lambda = 100e6
mu = 1.5e6
density = 990

[[grain]]
center = [0.0, 0.01]
diameter = 0.02
material = "rubber"

[[wall]]
name = "bottom"
point = [0.0, 0.0]
normal = [0.0, 1.0]

[[wall]]
name = "top"
point = [0.0, 0.02]
normal = [0.0, -1.0]
velocity = [0.0, -0.5]
```
"""

SECTIONS = (
    Section("", _TopLevel, after="Any other key is an error. A misspelt key gets a suggestion."),
    Section("[time]", TimeConfig, after=f"""\
Δt adapts (`python/softgrain/timestep.py`): a step that fails (Newton or the
contact iteration not converging, an inverted point, the CFL rule) is retried
from the unchanged state at half its Δt, down to `dt_min`; after
{GROW_AFTER} consecutive steps without a retry Δt doubles, up to `dt_max`, when the CFL
rule allows it. Each failure doubles the steps the next growth waits for (up to
{MAX_GROW_AFTER}) and each growth halves them (down to {GROW_AFTER}), so a Δt that keeps failing is tried
less often, and a run is back at its largest Δt within a few dozen steps once
its hard moment has passed. A compressed grain's step also has a largest Δt of its
own, the rotation limit ([method.md](method.md#the-rotation-limit)): no step is longer
than the margin of it the last step reported (`step::STABLE_FRACTION` of it, but none
shorter than `dt_min`), and that is not a retry. A run whose steps never fail and whose `dt_max` is `dt` steps
exactly as with a fixed Δt. The last step is
cut to land on `time.end`, `stop.wall_displacement` and `stop.vertical_strain`,
which follow from the walls' prescribed motion. `stop.phi` is not landed on: Φ
depends on the grain volume that a step ends with, so the run stops after the
first step that reaches it, as with a fixed Δt. `series.csv` has the Δt of each row's last step (`dt`) and the retries
so far (`retries`); the progress line shows Δt, and each retried step gets a line
before the next one: `retried step 12 at dt=2.0e-05: Newton did not converge for
grain 293 in 25 iterations (‖R‖, C1, C2):`."""),
    Section("[stop]", StopConfig, before="""\
The run stops at the first condition met. Give at least one of `time.end`,
`stop.wall_displacement`, `stop.phi` and `stop.vertical_strain`. If none is
given, the problem is reported on `time.end`. `phi` and `vertical_strain` are
measured on the box: they need four walls with normals [1, 0], [−1, 0],
[0, 1] and [0, −1]. A condition the walls' prescribed motion can never bring about
is refused: the watched wall must move along its normal, `vertical_strain` needs the
top and bottom walls to approach, `phi` some wall of the box to move in."""),
    Section("[solver]", SolverConfig),
    Section("[discretisation]", DiscretisationConfig),
    Section("[[material]]", MaterialConfig, after="""\
In Python the Lamé parameter is `MaterialConfig.lam`, because `lambda` is a
keyword. The TOML key stays `lambda`."""),
    Section("[[friction]]", FrictionConfig, before="""\
Coulomb friction between grains, by pair of materials. A pair that is not
given is frictionless (coefficient 0). Friction against a wall is the wall's
`friction`."""),
    Section("[[grain]]", GrainConfig, before=f"""\
Every grain (these and the packing file's) must lie within {number(int(config.MAX_GRID_CELLS))} cells of the
origin (|x| or |y| plus the radius at most {number(int(config.MAX_GRID_CELLS))} `cell_size`): beyond that,
positions lose their precision against the cell.""", after=f"""\
Grains must not overlap, but they may touch: two grains touch when
|cᵢ − cⱼ| = rᵢ + rⱼ, within a relative tolerance of {config.TOUCH_TOL:g}. Each grain must
lie on the inner side of every wall, where it may touch the wall. These
checks, and `discretisation.cell_size`, apply to the grains of the packing
file too."""),
    Section("[packing]", PackingConfig, before=f"""\
More grains, from a CSV file: one header line naming the columns `x`, `y`,
`diameter` (m; in any order) and optionally `material`, then one line per
grain (blank lines are skipped, spaces around a value are ignored, LF, CRLF
and CR line ends are accepted and a UTF-8 byte-order mark is skipped; any other
column is an error; a `z` column, that of a 3D packing from `softgrain pack --dimension 3`,
is refused as "a 3D packing (z column); softgrain runs 2D scenarios only until issue 15's
core is done"). Columns are separated by commas (a header separated by `;`, tabs,
`|` or spaces is refused as such), and a number is written
with ASCII digits, an optional sign, decimal point and exponent (`0.0_05`, which
Python's `float` reads as 0.005, is an error). A file of more than {config.MAX_PACKING_CHARS >> 20} Mi
characters (some 4 million rows) is refused: reading stops there. A row's `material`, when the column is there and the cell
is not empty, is the `name` of a `[[material]]`. The grains of the file come
after the `[[grain]]` tables (grain indices in the outputs count those first).

```
x,y,diameter,material
0.010,0.010,0.020,soft
0.031,0.011,0.022,stiff
0.051,0.009,0.018,
```""", after="""\
The resolved `scenario.toml` of a run holds the file's grains as `[[grain]]`
tables (a comment names the file): it needs no other file, and reproduces the
run even if the packing file changes later."""),
    Section("[[wall]]", WallConfig, before="""\
A wall is a rigid half-plane. Its boundary is the line through `point`
perpendicular to `normal`. The normal points into the domain, towards the
grains.""", after=f"""\
For every wall and grain, the signed distance s = (center − point) · n̂ must
satisfy s ≥ radius, within a relative tolerance of {config.TOUCH_TOL:g}."""),
    Section("[output]", OutputConfig),
)


def slug(heading: str) -> str:
    """The anchor GitHub gives a Markdown heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _meaning(model: type[BaseModel], key: str, field: Any) -> str:
    text = field.description or "–"
    section = next((s for s in SECTIONS if s.name and s.key == key), None) if model is _TopLevel else None
    return f"{text}: [`{section.name}`](#{slug(section.heading)})" if section else text


def rows(model: type[BaseModel]) -> list[tuple[str, ...]]:
    """The table of a section: one ``COLUMNS`` tuple per field, in the model's order."""
    out = []
    for name, field in model.model_fields.items():
        extra, key = field.json_schema_extra or {}, field.alias or name
        out.append((
            f"`{key}`", _kind(field.annotation), _unit(extra.get("unit", "")), _default(field), _allowed(field),
            _meaning(model, key, field),
        ))  # fmt: skip
    return out


def table(model: type[BaseModel]) -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows(model)]
    return "\n".join(lines)


def scenario_reference() -> str:
    """The text of docs/scenario.md."""
    parts = [INTRODUCTION]
    for section in SECTIONS:
        parts.append(f"## {section.heading}\n")
        if section.before:
            parts.append(section.before + "\n")
        parts.append(table(section.model) + "\n")
        if section.after:
            parts.append(section.after + "\n")
    return "\n".join(parts)


def repository_root() -> Path:
    """The checkout this package is in (python/softgrain/ two levels down)."""
    return Path(__file__).resolve().parents[2]


def main(argv: list[str] | None = None) -> int:
    """Write docs/scenario.md (``--check``: only say whether it is current, exit code 1 if not)."""
    args = sys.argv[1:] if argv is None else argv
    path = repository_root() / SCENARIO_MD
    text = scenario_reference()
    if args == ["--check"]:
        current = path.is_file() and path.read_text(encoding="utf-8") == text
        print(f"{path}: {'current' if current else f'stale; run {COMMAND}'}")
        return 0 if current else 1
    if args:
        print(f"usage: {COMMAND} [--check]", file=sys.stderr)
        return 2
    path.write_text(text, encoding="utf-8")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
