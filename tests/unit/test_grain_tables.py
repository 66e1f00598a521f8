"""The strict reader of the ``[[grain]]`` tables softgrain writes (softgrain.config.grain_tables), and
the bounds on the size of a scenario file (issue 14: ``analyse`` and ``plot`` of a run above some
370 000 grains refused the run's own scenario.toml, larger than 64 MiB; tomllib takes 54 s on the
163 MiB of 10^6 grains, the strict reader 4.7 s).

The reader must give what tomllib gives: compared through ``repr``, which tells -0.0 from 0.0, nan
from nan's absence, an int from a float, and the keys' order. On the text the writer makes it is
the one that reads the grains; on anything written otherwise tomllib reads the whole text.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from softgrain import config
from softgrain.analysis import analyse
from softgrain.config import Grains, grain_tables, load_scenario
from softgrain.errors import OutputError, ScenarioError
from softgrain.rundir import RunDir

from ..conftest import DEMO, SMALL
from .test_analysis import make_compaction_run

EDGE = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, -1.7976931348623157e308,
        1e-5, 1e16, 1.5e16, 0.1, -0.30000000000000004, 123456789.0, 1e22, math.inf, -math.inf, math.nan]  # fmt: skip


def _same(text: str) -> None:
    """``grain_tables.loads`` gives exactly what tomllib gives (or the same error)."""
    try:
        expected = repr(tomllib.loads(text))
    except tomllib.TOMLDecodeError as e:
        with pytest.raises(tomllib.TOMLDecodeError) as info:
            grain_tables.loads(text)
        assert str(info.value) == str(e)
        return
    assert repr(grain_tables.loads(text)) == expected


def _written(scenario) -> str:
    text = scenario.to_toml()
    assert grain_tables.read_written(text) is not None, "the strict reader reads what the writer writes"
    return text


def _grains(n: int, seed: int) -> Grains:
    """``n`` grains with values drawn from EDGE and at random, three materials (not validated:
    the writer and the reader, not the scenario, are under test)."""
    rng = np.random.default_rng(seed)

    def column(*shape):
        values = rng.standard_normal(shape) * 10.0 ** rng.integers(-300, 300, shape)
        mask = rng.random(shape) < 0.3
        values[mask] = rng.choice(EDGE, int(mask.sum()))
        return values

    return Grains(column(n, 2), column(n), rng.integers(0, 3, n), ["rubber", "steel_2", "Glass"], column(n, 2),
                  column(n))  # fmt: skip


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_grain_tables_the_writer_writes_read_as_tomllib_reads_them(seed):
    grains = _grains(25 if seed else config.scenario.TOML_CHUNK + 3, seed)  # seed 0: across a chunk boundary
    head = 'gravity = [\n    0.0,\n    -9.81,\n]\n\n[time]\ndt = 1e-06\n\n[[material]]\nname = "rubber"\n\n'
    tail = '\n[[wall]]\nname = "bottom"\n'
    tables = "".join(grains.toml_tables())
    for text in (head + tables + tail, tables, head + tables):
        assert grain_tables.read_written(text) is not None
        _same(text)


def test_scenarios_the_writer_writes_read_as_tomllib_reads_them(tmp_path):
    """Whole scenarios as a run writes them: the demo, with velocities and frictions, and one with a
    packing file inlined (the head's comment)."""
    demo = load_scenario(DEMO, SMALL)
    moving = load_scenario(DEMO, [*SMALL, "grain.0.velocity=[-0.0, 1e-300]", "grain.0.angular_velocity=-2.5e+16"])
    (tmp_path / "pack.csv").write_text("x,y,diameter\n0.05,0.01,0.02\n0.1,0.01,0.019999999999999997\n")
    raw = demo.to_dict()
    raw["packing"] = {"file": str(tmp_path / "pack.csv"), "material": "rubber"}
    raw["friction"] = [{"materials": ["rubber", "rubber"], "coefficient": 0.3}]
    packed = load_scenario(raw)
    for scenario in (demo, moving, packed):
        text = _written(scenario)
        _same(text)
        assert load_scenario(grain_tables.loads(text)) == scenario


def _edit(old: str, new: str, count: int = 1):
    return lambda text: text.replace(old, new, count)


HAND_EDITED = {
    "an integer": _edit("diameter = 0.02\n", "diameter = 2\n"),  # tomllib: an int
    "a leading zero": _edit("diameter = 0.02\n", "diameter = 00.02\n"),  # tomllib: an error
    "a plus sign": _edit("diameter = 0.02\n", "diameter = +0.02\n"),
    "a capital exponent": _edit("diameter = 0.02\n", "diameter = 2E-2\n"),
    "an underscore": _edit("diameter = 0.02\n", "diameter = 0.0_2\n"),
    "a comment": _edit("diameter = 0.02\n", "diameter = 0.02  # m\n"),
    "another spacing": _edit("diameter = 0.02\n", "diameter=0.02\n"),
    "an inline array": _edit("center = [\n    0.0,\n    0.01,\n]", "center = [0.0, 0.01]"),
    "CRLF line ends": lambda text: text.replace("\n", "\r\n"),
    "an extra key": _edit("angular_velocity = 0.0\n", "angular_velocity = 0.0\nextra = 1\n"),
    "a key after the last grain": _edit("\n[[wall]]", "\nextra = 1\n\n[[wall]]"),
    "a comment after the last grain": _edit("\n[[wall]]", "\n# walls\n[[wall]]"),
    "a grain table after a wall": lambda text: text + "\n" + text[text.index("[[grain]]") : text.index("\n[[wall]]")],
    "a grain sub-table": lambda text: text + "\n[grain.x]\ny = 1\n",
    "a literal string": _edit('material = "rubber"', "material = 'rubber'"),
    "an escaped name": _edit('material = "rubber"', 'material = "\\u0072ubber"'),  # read strictly, tomllib's name
    "a bad escape": _edit('material = "rubber"', 'material = "\\q"'),
    "a name with a control character": _edit('material = "rubber"', 'material = "r\x01"'),
    "the grains inside a multi-line string": lambda text: text.replace("[[grain]]", 'note = """\n[[grain]]', 1).replace(
        "\n[[wall]]", '"""\n[[wall]]', 1),
    "the grains inside an array, closed after them": lambda text: text.replace("[[grain]]", "x = [\n[[grain]]", 1)
    .replace("\n[[wall]]", "\n[1]]\n[[wall]]", 1),
    "an indented header": _edit("[[grain]]", "  [[grain]]"),
    "no blank line between": lambda text: text + text[text.index("[[grain]]") : text.index("\n[[wall]]")],
}


@pytest.mark.parametrize("name", list(HAND_EDITED))
def test_hand_edited_grain_tables_read_as_tomllib_reads_them(name):
    """Each edit of a written scenario reads as tomllib reads it; all but the escaped name (a string
    tomllib reads, and the strict reader asks it to) fall back to tomllib whole."""
    text = HAND_EDITED[name](_written(load_scenario(DEMO, SMALL)))
    assert (grain_tables.read_written(text) is not None) == (name == "an escaped name"), name
    _same(text)


def test_a_run_of_many_grains_is_analysed_beyond_the_general_bound(tmp_path, monkeypatch):
    """Issue 14: a run's scenario.toml above MAX_SCENARIO_BYTES (lowered here to 4 KiB, which 40
    grains pass, for a quick test; 10^6 grains are 163 MiB) was refused by analyse and plot. Read by
    the strict reader, it is analysed, and read as tomllib reads it; with one grain table edited
    by hand, it is refused, naming the path, its size and what is read; above
    MAX_WRITTEN_SCENARIO_BYTES it is refused before it is read."""
    run = make_compaction_run(tmp_path / "run", 3e6, frames=False)
    path = run / "scenario.toml"
    raw = load_scenario(path).to_dict()
    raw["grain"] = [dict(raw["grain"][0], center=[0.03 * k, 0.01]) for k in range(40)]
    raw["wall"] = [dict(w, point=[0.0, w["point"][1]]) for w in raw["wall"]]
    text = load_scenario(raw).to_toml()
    path.write_text(text, encoding="utf-8")
    monkeypatch.setattr(config.load, "MAX_SCENARIO_BYTES", 4 << 10)
    assert len(text) > 4 << 10 and grain_tables.read_written(text)[1] < 4 << 10
    result = analyse(run)
    assert result["material"] == "rubber" and math.isfinite(result["alpha"]), result
    assert repr(RunDir.open(run).scenario_table()) == repr(tomllib.loads(text))
    path.write_text(text.replace("diameter = 0.02\n", "diameter = 0.02  # by hand\n", 1), encoding="utf-8")
    size = path.stat().st_size
    says = (f"{path} = '{path}': {size / (1 << 20):.3g} MiB: a scenario file larger than 0.00391 MiB is read only "
            f"as softgrain writes one (a run's scenario.toml, its [[grain]] tables as written), at most 1.02e+03 MiB; "
            f"list many grains in a [packing] file")  # fmt: skip
    for read in (lambda: load_scenario(path), lambda: analyse(run)):
        with pytest.raises(ScenarioError) as info:
            read()
        assert says in str(info.value) and size > 4 << 10
    with pytest.raises(OutputError, match="is read only as softgrain writes one"):
        RunDir.open(run).scenario_table()
    path.write_text(text, encoding="utf-8")
    monkeypatch.setattr(config.load, "MAX_WRITTEN_SCENARIO_BYTES", 4 << 10)

    def unread(*args):
        raise AssertionError("read")

    monkeypatch.setattr(config.load, "loads", unread)
    monkeypatch.setattr(config.load, "read_written", unread)
    with pytest.raises(ScenarioError, match=r"is read only as softgrain writes one .*, at most 0.00391 MiB"):
        load_scenario(path)
