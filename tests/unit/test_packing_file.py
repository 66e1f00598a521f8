"""Issue 14: reading and checking a packing file as arrays (softgrain.config._read_packing).

A file of 10^6 valid rows with one grain behind a wall took 45 s and 2 GB to be refused: the
reader made a csv record, a regex match per number and a GrainConfig per row, and every check
made a message per problem. These tests hold the array reader to the rules of the row-by-row
reader it replaced (kept below as ``old_read_packing``), on edge cases and on random files, and
check that large files are refused with the messages of a small one. Timings are in
benchmarks/packing_file.py."""

from __future__ import annotations

import csv
import io
import itertools
import math
import re
import tomllib

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings

from softgrain import config
from softgrain.config import (
    CSV_NUMBER, MAX_LISTED, MISSING, PACKING_CHUNK_CHARS, GrainConfig, PackingConfig, load_scenario,
)  # fmt: skip
from softgrain.errors import ScenarioError

from .test_bad_input import FUZZ, packing_files


# --------------------------------------------------------------------------- the old reader

def old_read_packing(path: str, packing: PackingConfig, materials: list[str] | None) -> tuple[list, list]:
    """The reader of commit 32870dc, row by row (csv.reader, CSV_NUMBER per cell, a GrainConfig per
    row), less the file's opening: ``(label, GrainConfig)`` of the valid rows, and the problems."""
    key, given = "packing.file", packing.file
    with open(path, encoding="utf-8-sig", newline="") as f:
        text = f.read()
    expect = "a header line x,y,diameter[,material] (SI units, m), then one line per grain"
    records = []
    reader = csv.reader(io.StringIO(text, newline=""), skipinitialspace=True)
    try:
        for record in reader:
            if any(cell.strip() for cell in record):
                records.append((reader.line_num, [cell.strip() for cell in record]))
    except csv.Error as e:
        return [], [(f"{path}:{reader.line_num}", "", f"not a CSV file ({e}); expected {expect}")]
    if not records:
        return [], [(key, given, f"packing file {path} is empty; expected {expect}")]
    (header_line, header), rows = records[0], records[1:]
    problems = config._packing_header(path, header_line, header, packing)
    if problems:
        return [], problems
    if not rows:
        return [], [(key, given, f"packing file {path} has a header but no grain; expected {expect}")]
    column = {name: header.index(name) for name in config.PACKING_COLUMNS if name in header}
    known = None if materials is None else set(materials)
    packed = []
    for line, cells in rows:
        label = f"{path}:{line}"
        if len(cells) != len(header):
            problems.append(
                (label, ",".join(cells), f"{len(cells)} fields, the header has {len(header)} ({','.join(header)})")
            )
            continue
        values, bad = {}, False
        for name in ("x", "y", "diameter"):
            text, positive = cells[column[name]], name == "diameter"
            value = old_csv_number(text)
            if value is None or (positive and not value > 0):
                wanted = "a finite number" + (" > 0" if positive else "")
                problems.append((f"{label}.{name}", text, f"column '{name}' of {path}, line {line}: expected {wanted} (m)"))
                bad = True
            values[name] = value
        material = cells[column["material"]] if "material" in column else ""
        if not material:
            material = packing.material
            if material is None:
                problems.append((f"{label}.material", MISSING, f"no material in {path}, line {line}, and no "
                                 "packing.material; give the name of a [[material]]"))  # fmt: skip
                bad = True
        elif known is not None and material not in known:
            allowed = f"unknown material in {path}, line {line}; {config._known_text(material, materials)}"
            problems.append((f"{label}.material", material, allowed))
            bad = True
        if not bad:
            grain = GrainConfig.model_construct(center=(values["x"], values["y"]), diameter=values["diameter"],
                                                material=material, velocity=packing.velocity,
                                                angular_velocity=packing.angular_velocity)  # fmt: skip
            packed.append((label, grain))
    return packed, problems


#: CSV_NUMBER of commit 32870dc: its \d also matched other scripts' digits ('١٢' read as 12).
OLD_CSV_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


def old_csv_number(text: str) -> float | None:
    """The old rule, ASCII digits only (as its comment and docs/scenario.md say)."""
    if not OLD_CSV_NUMBER.fullmatch(text) or not text.isascii():
        return None
    value = float(text)
    return value if math.isfinite(value) else None


def both_readers(tmp_path, data: bytes, material: str | None = "rubber", materials=("rubber", "steel")):
    """(old, new) of a file: each ``(labels, [(center, diameter, material)], capped problems)``."""
    path = tmp_path / "pack.csv"
    path.write_bytes(data)
    packing = PackingConfig(file="pack.csv", material=material, velocity=(0.0, -1.0))
    names = None if materials is None else list(materials)
    old_rows, old_problems = old_read_packing(str(path), packing, names)
    old = ([label for label, _ in old_rows], [(g.center, g.diameter, g.material) for _, g in old_rows],
           config._capped(old_problems))  # fmt: skip
    packed, new_problems = config._read_packing(str(path), packing, names)
    rows = ([], []) if packed is None else (list(packed.labels()), packed.grains())
    new = (rows[0], [(g.center, g.diameter, g.material) for g in rows[1]], config._capped(new_problems))
    if packed is not None:
        assert all(g.velocity == (0.0, -1.0) and g.angular_velocity == 0.0 for g in rows[1])
    return old, new


EDGE_CASES = {
    "numbers as CSV_NUMBER writes them": "x,y,diameter\n1e-3,.5,+1.\n-0,0.,2E+2\n",
    "numbers it rejects": "x,y,diameter\n0.0_05,nan,inf\n1e309,-inf,0x10\n١٢,１２,1 2\n",
    "a diameter not > 0": "x,y,diameter\n0,0,0\n0,0,-1e-3\n0,0,5e-324\n",
    "empty cells": "x,y,diameter\n,0.1,0.01\n0.1,,\n",
    "a quoted comma": 'x,y,diameter\n"1,5",0.1,0.01\n"0.2", "0.3" ,0.01\n',
    "blank lines and blank records": "\n  \nx,y,diameter\n\n0.1,0.1,0.01\n , ,\n,,\n0.2,0.1,0.01\n\n",
    "CRLF": "x,y,diameter\r\n0.1,0.1,0.01\r\n\r\nabc,0.1,0.01\r\n",
    "CR": "x,y,diameter\r0.1,0.1,0.01\r\rabc,0.1,0.01\r",
    "a BOM": "\ufeffx,y,diameter\n0.1,0.1,0.01\n",
    "spaces and tabs": "x , y,diameter\n 0.1 ,\t0.1\t, 0.01\n\u00a00.2\u00a0,0.1,0.01\n",
    "missing and extra fields": "x,y,diameter\n0.1,0.1\n0.1,0.1,0.01,rubber\n0.1\n,\n",
    "materials": "x,y,diameter,material\n0.1,0.1,0.01,steel\n0.2,0.1,0.01,\n0.3,0.1,0.01,stel\n0.4,0.1,0.01,Rubber\n",
    "material first": "material,diameter,x,y\nsteel,0.01,0.1,0.1\n,0.01,0.2,0.1\n",
    "a NUL": "x,y,diameter\n0.01\x00,0.1,0.01\n",
    "no row": "x,y,diameter\n\n\n",
    "empty": "",
    "a bad header": "x,y,diamter\n0.1,0.1,0.01\n",
    "no final line end": "x,y,diameter\n0.1,0.1,0.01",
    "a field above csv's limit": "x,y,diameter\n" + "1" * 131073 + ",0.1,0.01\n",
    "an unclosed quote": 'x,y,diameter\n0.1,0.1,0.01\n"0.2,0.1,0.01\n',
    "mixed line ends": "x,y,diameter\r\n0.1,0.1,0.01\r0.2,0.1,0.01\n\r\n0.3,0.1,0.01\r\n\r\r0.4,0.1,0.01\n",
    "line ends of splitlines only": "x,y,diameter\n0.1,0.1,0.01\x0c\n0.2\u2028,0.1,0.01\n0.3,0.1\x1c,0.01\x85\n",
    "quotes and line ends": 'x,y,diameter\r\n"0.1",0.1,0.01\r"0.2\n",0.1,0.01\r\n0.3,0.1,0.01\n',
}


@pytest.mark.parametrize("name", list(EDGE_CASES))
@pytest.mark.parametrize("material", ["rubber", None])
def test_the_array_reader_follows_the_old_rules_on_edge_cases(tmp_path, name, material):
    old, new = both_readers(tmp_path, EDGE_CASES[name].encode(), material)
    assert new == old


@pytest.mark.parametrize("name", list(EDGE_CASES))
@pytest.mark.parametrize("size", [1, 5, 16])
def test_the_array_reader_follows_the_old_rules_in_small_chunks(tmp_path, monkeypatch, name, size):
    """The text is split into lines a chunk of about PACKING_CHUNK_CHARS characters at a time, cut
    after a line end: every cut, whatever the line ends."""
    monkeypatch.setattr(config.packing, "PACKING_CHUNK_CHARS", size)
    old, new = both_readers(tmp_path, EDGE_CASES[name].encode())
    assert new == old


def test_the_edge_cases_read_as_the_rules_say(tmp_path):
    """A few outcomes spelt out: which numbers read, which lines count, what a quoted comma is."""
    pack = str(tmp_path / "pack.csv")
    (_, rows, problems) = both_readers(tmp_path, EDGE_CASES["numbers as CSV_NUMBER writes them"].encode())[1]
    assert [(c, d) for c, d, _ in rows] == [((1e-3, 0.5), 1.0), ((-0.0, 0.0), 200.0)] and not problems
    (_, _, problems) = both_readers(tmp_path, EDGE_CASES["numbers it rejects"].encode())[1]
    assert [(k, v) for k, v, _ in problems] == [
        (f"{pack}:2.x", "0.0_05"), (f"{pack}:2.y", "nan"), (f"{pack}:2.diameter", "inf"),
        (f"{pack}:3.x", "1e309"), (f"{pack}:3.y", "-inf"), (f"{pack}:3.diameter", "0x10"),
        (f"{pack}:4.x", "١٢"), (f"{pack}:4.y", "１２"), (f"{pack}:4.diameter", "1 2"),
    ]  # fmt: skip
    (_, _, problems) = both_readers(tmp_path, EDGE_CASES["a quoted comma"].encode())[1]
    assert problems == [(f"{pack}:2.x", "1,5", f"column 'x' of {pack}, line 2: expected a finite number (m)")]
    labels, _, _ = both_readers(tmp_path, EDGE_CASES["blank lines and blank records"].encode())[1]
    assert labels == [f"{pack}:5", f"{pack}:8"]
    labels, _, problems = both_readers(tmp_path, EDGE_CASES["CR"].encode())[1]
    assert labels == [f"{pack}:2"] and [k for k, _, _ in problems] == [f"{pack}:4.x"]
    (_, _, problems) = both_readers(tmp_path, EDGE_CASES["materials"].encode())[1]
    assert [(k, v) for k, v, _ in problems] == [(f"{pack}:4.material", "stel"), (f"{pack}:5.material", "Rubber")]
    (_, _, problems) = both_readers(tmp_path, EDGE_CASES["materials"].encode(), material=None)[1]
    assert [(k, v) for k, v, _ in problems][0] == (f"{pack}:3.material", MISSING)


@settings(max_examples=int(300 * FUZZ), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=packing_files())
def test_the_array_reader_follows_the_old_rules_on_random_files(tmp_path, data):
    try:
        data.decode("utf-8")
    except UnicodeDecodeError:
        return  # refused when read, before either reader
    old, new = both_readers(tmp_path, data)
    assert new == old


def test_float_reads_exactly_the_csv_numbers_of_their_characters():
    """The reader parses a column with float() at once when no cell holds a character outside
    CSV_NUMBER's (digits, + - . e E): over those, float() must accept exactly what CSV_NUMBER
    matches. Every string of up to 5 of them (the digits as 0 and 1)."""
    numbers = []
    for n in range(6):
        for chars in itertools.product("01+-.eE", repeat=n):
            text = "".join(chars)
            try:
                float(text)
                reads = True
            except ValueError:
                reads = False
            assert reads == bool(CSV_NUMBER.fullmatch(text)), text
            if reads:
                numbers.append(text)
    assert len(numbers) == 834  # of the 19 608 strings
    assert config._csv_numbers(numbers).tolist() == [float(t) for t in numbers]  # at once
    assert np.isnan(config._csv_numbers(numbers + ["1e"])).tolist() == [False] * len(numbers) + [True]  # one by one


# --------------------------------------------------------------------------- large files

def lattice_file(path, n: int, pitch: float = 1.2e-3, material: bool = False) -> float:
    """``n`` disks (diameters 0.9-1 mm) on a square lattice of ``pitch``, none overlapping,
    written as a packing file; returns the side of their square."""
    side = math.ceil(math.sqrt(n))
    rng = np.random.default_rng(0)
    i = np.arange(n)
    x = (i % side + 0.5) * pitch + rng.uniform(-5e-5, 5e-5, n)
    y = (i // side + 0.5) * pitch + rng.uniform(-5e-5, 5e-5, n)
    d = rng.uniform(0.9e-3, 1e-3, n)
    rows = zip(x.tolist(), y.tolist(), d.tolist())
    with open(path, "w") as f:
        f.write("x,y,diameter" + (",material\n" if material else "\n"))
        f.write("".join(f"{a!r},{b!r},{c!r}" + (",grain\n" if material else "\n") for a, b, c in rows))
    return side * pitch


def box_scenario(tmp_path, side: float) -> str:
    raw = {
        "time": {"dt": 1e-6, "end": 2e-6},
        "discretisation": {"cell_size": 4.5e-4},
        "solver": {"max_memory": 1e30},
        "material": [{"name": "grain", "model": "neo_hookean", "lambda": 3e6, "mu": 1.5e6, "density": 990}],
        "packing": {"file": "pack.csv", "material": "grain"},
        "wall": [
            {"name": "bottom", "point": [0.0, 0.0], "normal": [0, 1]},
            {"name": "left", "point": [0.0, 0.0], "normal": [1, 0]},
            {"name": "right", "point": [side, 0.0], "normal": [-1, 0]},
            {"name": "top", "point": [0.0, side], "normal": [0, -1], "velocity": [0, -2.0]},
        ],
    }
    (tmp_path / "s.toml").write_text(tomli_w.dumps(raw))
    return str(tmp_path / "s.toml")


def edit_line(path, line: int, text: str) -> None:
    lines = path.read_text().split("\n")
    lines[line - 1] = text
    path.write_text("\n".join(lines))


def test_the_rows_of_a_valid_file_stay_columns(tmp_path, monkeypatch):
    """Issue 14: a million valid rows took 9 s and 1.1 GB to become one GrainConfig each, and
    tomli_w a minute more to write them into scenario.toml. 2 × 10^4 rows load and write their
    resolved scenario without one GrainConfig (Simulation reads the same columns); the grains are
    the rows."""
    pack = tmp_path / "pack.csv"
    side = lattice_file(pack, 20_000)
    path = box_scenario(tmp_path, side)

    def no_object(*args, **kwargs):
        raise AssertionError("a GrainConfig was made")

    with monkeypatch.context() as m:
        m.setattr(config.GrainConfig, "model_construct", no_object)
        s = load_scenario(path)
        text = s.to_toml()
    rows = np.loadtxt(pack, delimiter=",", skiprows=1)
    assert isinstance(s.grains, config.Grains) and len(s.grains) == 20_000
    assert np.array_equal(s.grains.centers, rows[:, :2]) and np.array_equal(s.grains.diameters, rows[:, 2])
    assert text.count("[[grain]]") == 20_000 and s.grains[7].center == tuple(rows[7, :2])


def test_twenty_thousand_rows_with_one_bad_are_refused_with_its_message(tmp_path):
    """2 × 10^4 rows (more than one chunk of PACKING_CHUNK_CHARS; every check on arrays, the messages
    those of a small file): one grain behind the top wall, then one cell that is not a CSV number,
    then one row of four fields."""
    pack = tmp_path / "pack.csv"
    side = lattice_file(pack, 20_000)
    assert pack.stat().st_size > PACKING_CHUNK_CHARS
    path = box_scenario(tmp_path, side)
    assert len(load_scenario(path).grains) == 20_000
    edit_line(pack, 10_002, f"{side / 2!r},{side + 5e-4!r},0.00095")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    (key, value, allowed), = info.value.problems
    assert key == f"{pack}:10002" and value == (side / 2, side + 5e-4)
    assert allowed == (f"the grain of {pack}:10002 is behind wall 'top': signed distance of the centre from the "
                       "wall -0.0005 m must be >= the radius 0.000475 m")  # fmt: skip
    edit_line(pack, 10_002, "0.0_05,0.01,0.00095")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.problems == [(f"{pack}:10002.x", "0.0_05", f"column 'x' of {pack}, line 10002: expected a "
                                    "finite number (m)")]  # fmt: skip
    edit_line(pack, 19_999, "0.01,0.01,0.00095,grain")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert [k for k, _, _ in info.value.problems] == [f"{pack}:10002.x", f"{pack}:19999"]
    assert info.value.problems[1][2] == "4 fields, the header has 3 (x,y,diameter)"


def test_a_box_too_small_for_its_rows_lists_twenty_and_counts_the_others(tmp_path):
    """A box in the wrong unit: every one of 10^4 rows crosses a wall, and every row of a second
    file has a bad cell; 20 messages each, the last counting the others (made only for those 20)."""
    pack = tmp_path / "pack.csv"
    side = lattice_file(pack, 10_000, material=True)
    path = box_scenario(tmp_path, side / 1000)
    problems = pytest.raises(ScenarioError, load_scenario, path).value.problems
    assert len(problems) == MAX_LISTED and all(k.startswith(f"{pack}:") for k, _, _ in problems)
    assert [k for k, _, _ in problems[:2]] == [f"{pack}:2", f"{pack}:3"]
    # every grain is behind the box's right and top walls (1.2e-4 m), none crosses its left and bottom ones
    assert problems[-1][2].endswith(f"(and {2 * 10_000 - MAX_LISTED} more problems with {pack}:[] not listed)")
    pack.write_text(pack.read_text().replace(",grain\n", ",grit\n"))
    problems = pytest.raises(ScenarioError, load_scenario, box_scenario(tmp_path, side)).value.problems
    assert [k for k, _, _ in problems] == [f"{pack}:{line}.material" for line in range(2, 22)]
    assert problems[0][2] == f"unknown material in {pack}, line 2; did you mean 'grain'? known: 'grain'"
    assert problems[-1][2].endswith(f"(and {10_000 - MAX_LISTED} more problems with {pack}:[].material not listed)")


def test_an_overlap_hidden_from_the_nearest_centres_is_found():
    """The overlap search looks among each grain's 8 nearest centres, then searches 2 r around
    the grains whose 8th nearest is within that: a big grain ringed by tiny ones that touch it,
    and a small grain overlapping it whose own nearest are tiny grains around it, so that neither
    is among the other's 8 nearest."""
    big = {"center": [0.0, 0.0], "diameter": 0.02, "material": "rubber"}
    grains = [big]
    for a in np.linspace(0.5 * np.pi, 1.5 * np.pi, 12):  # touching the big grain, on the side away from x > 0
        grains.append({"center": [0.0101 * np.cos(a), 0.0101 * np.sin(a)], "diameter": 0.0002, "material": "rubber"})
    grains.append({"center": [0.0119, 0.0], "diameter": 0.004, "material": "rubber"})  # reach 0.012 > 0.0119
    for a in np.linspace(-0.4 * np.pi, 0.4 * np.pi, 10):  # around it, outside
        grains.append({"center": [0.0119 + 0.00211 * np.cos(a), 0.00211 * np.sin(a)], "diameter": 0.0002,
                       "material": "rubber"})  # fmt: skip
    raw = {
        "time": {"dt": 1e-7, "end": 1e-3},
        "discretisation": {"cell_size": 1e-4},
        "solver": {"max_memory": 1e30},
        "material": [{"name": "rubber", "model": "neo_hookean", "lambda": 1e8, "mu": 1.5e6, "density": 990}],
        "grain": grains,
    }
    c = np.array([g["center"] for g in grains])
    nearest = lambda i: set(np.argsort(np.hypot(*(c - c[i]).T))[1:9].tolist())  # noqa: E731
    assert 13 not in nearest(0) and 0 not in nearest(13)
    problems = pytest.raises(ScenarioError, load_scenario, raw).value.problems
    assert [(k, a.split(":")[0]) for k, _, a in problems] == [("grain[13].center", "grain[13] overlaps grain[0]")]


def test_the_resolved_scenario_of_a_packing_file_is_unchanged(tmp_path):
    """The grains of the array reader dump to the TOML the row reader's did (values are floats
    as float() reads them, velocity and spin from [packing])."""
    pack = tmp_path / "pack.csv"
    side = lattice_file(pack, 500, material=True)
    path = box_scenario(tmp_path, side)
    s = load_scenario(path)
    rows, _ = old_read_packing(str(pack), PackingConfig(file="pack.csv", material="grain"), ["grain"])
    assert s.grains == [g for _, g in rows] and s.grain_labels == tuple(label for label, _ in rows)
    text = s.to_toml()
    again = tomllib.loads(text)["grain"]
    assert again == [{"center": list(g.center), "diameter": g.diameter, "material": "grain",
                      "velocity": [0.0, 0.0], "angular_velocity": 0.0} for _, g in rows]  # fmt: skip
