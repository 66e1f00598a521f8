"""The packing file: reading its CSV text in chunks, its header, and checking its rows as arrays
(``_read_packing`` → ``_PackedRows`` and the problems, which name the file and line)."""

from __future__ import annotations

import csv
import difflib
import io
import itertools
import math
import os
import re
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..io import NotARegularFile, open_input
from .messages import MISSING, Problem, _known_text, _Lister, _pattern
from .schema import GrainConfig, PackingConfig

#: Columns of a packing file (``material`` is optional).
PACKING_COLUMNS = ("x", "y", "diameter", "material")
#: The largest packing file read (characters): a row of three full-precision numbers takes about
#: 64, so this holds some 4 million rows, four times `softgrain pack`'s largest packing (a path
#: to a device or a pipe is refused before it is opened: softgrain.io.open_input).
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
        """The rows as grains (a Scenario keeps them as columns: :class:`~softgrain.config.scenario.Grains`)."""
        v, w, construct = self.velocity, self.angular_velocity, GrainConfig.model_construct
        return [
            construct(center=(x, y), diameter=d, material=self.names[m], velocity=v, angular_velocity=w)  # checked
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
        with open_input(path, "a packing file (CSV)", encoding="utf-8-sig", newline="") as f:
            text = f.read(MAX_PACKING_CHARS + 1)
        if len(text) > MAX_PACKING_CHARS:
            return None, [(key, given, f"packing file {path} is larger than {MAX_PACKING_CHARS >> 20} Mi characters "
                           f"(some {MAX_PACKING_CHARS // 64:.0e} rows), the most that is read")]  # fmt: skip
    except FileNotFoundError:
        relative = "" if os.path.isabs(given) else " (a relative path is read from the scenario file's directory)"
        return None, [(key, given, f"packing file {path} not found{relative}")]
    except NotARegularFile as e:
        return None, [(key, given, f"packing file {path} is {e.strerror}")]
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


#: The refusal of a packing file with a ``z`` column (``softgrain pack --dimension 3`` writes one).
PACKING_3D = "a 3D packing (z column); softgrain runs 2D scenarios only until issue 15's core is done"


def _packing_header(path: str, line: int, header: list[str], packing: PackingConfig) -> list[Problem]:
    key, given = "packing.file", packing.file
    where = f"the header of {path} (line {line})"
    if "z" in (name.strip() for name in header):
        return [(key, given, f"packing file {path} is {PACKING_3D}")]
    columns = ", ".join(PACKING_COLUMNS)
    # A space inside a name, not around it (a name padded with spaces is reported as unknown).
    delimiters = [d for d in ";\t| " if any(d in name.strip(" ") for name in header)]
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
