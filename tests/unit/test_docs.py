"""The docs are current: docs/scenario.md is what the schema generates (softgrain.docs),
each of its tables has one row per key of its section, in the schema's order, every
series and contact-network column has its row in the tables of docs/outputs.md, and
every relative link in README.md and docs/ points at a file (and heading) that exists."""

import json
import re
from pathlib import Path

import pytest

from softgrain import config, docs

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
DEMO = ROOT / "examples" / "single_grain" / "demo.toml"
CELL = re.compile(r"(?<!\\)\|")  # a cell border: | not escaped as \|


def sections(text: str) -> dict[str, str]:
    """The text under each ``## `` heading (up to the next), by heading."""
    parts = re.split(r"^## (.+)$", text, flags=re.M)
    return dict(zip(parts[1::2], parts[2::2]))


def tables(text: str) -> list[list[list[str]]]:
    """The Markdown tables of ``text`` (a header row, a --- row, then rows): each a list of
    rows, the header first and the --- row left out, each row a list of its cells, stripped."""
    out, block = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            block.append([c.strip() for c in CELL.split(line.strip())[1:-1]])
            continue
        if len(block) >= 2 and all(re.fullmatch(r":?-+:?", c) for c in block[1]):
            out.append([block[0], *block[2:]])
        block = []
    return out


def only_table(text: str, where: str) -> list[list[str]]:
    found = tables(text)
    assert len(found) == 1, f"{where}: {len(found)} tables, expected one"
    return found[0]


def test_scenario_md_is_what_the_schema_generates():
    text = (ROOT / docs.SCENARIO_MD).read_text(encoding="utf-8")
    assert text == docs.scenario_reference(), (
        f"{docs.SCENARIO_MD} is stale (the schema in python/softgrain/config/schema.py or the prose in "
        f"python/softgrain/docs.py changed): run {docs.COMMAND} and commit the result"
    )


def test_every_schema_section_has_one_table():
    models = {docs.SECTIONS[0].model, config.PackingConfig, *config._TABLES.values(), *config._ARRAYS.values()}
    assert {s.model for s in docs.SECTIONS} == models
    tables = [k for k, f in config._TopLevel.model_fields.items() if docs._kind(f.annotation) in ("table", "array of tables")]
    assert sorted(s.key for s in docs.SECTIONS[1:]) == sorted(tables), "a table of the top level without its section"


@pytest.mark.parametrize("section", docs.SECTIONS, ids=lambda s: s.name or "top level")
def test_each_table_has_one_row_per_key_in_schema_order(section):
    """Checked on the generated text, table by table: a key missing from one table (or
    given in another section's) fails here."""
    body = sections(docs.scenario_reference())[section.heading]
    header, *rows = only_table(body, section.heading)
    assert tuple(header) == docs.COLUMNS
    fields = section.model.model_fields
    assert [row[0] for row in rows] == [f"`{f.alias or name}`" for name, f in fields.items()], section.heading
    for row, field in zip(rows, fields.values()):
        assert len(row) == len(docs.COLUMNS), row
        assert (row[3] == "**required**") == field.is_required(), row
        assert row[5] and row[5] != "–", f"{section.heading}: {row[0]} has no meaning (doc= of its _field)"


def documented(table: list[list[str]]) -> set[str]:
    """The names in the first column of a table (``"`step`, `time`"`` is two), the header left out."""
    return {name for row in table[1:] for name in re.findall(r"`([^`]+)`", row[0])}


def generic(column: str) -> str:
    return re.sub(r"^(top|bottom)_wall_", "<wall>_wall_", column)


def test_every_series_column_has_a_row():
    from softgrain.measures import series_columns

    table = only_table(sections((DOCS / "outputs.md").read_text())["`series.csv`"], "outputs.md, series.csv")
    columns = {generic(c) for c in series_columns(config.load_scenario(DEMO))}
    assert columns - documented(table) == set(), "series.csv columns without a row in docs/outputs.md"
    assert documented(table) - columns == set(), "rows of docs/outputs.md naming no series.csv column"


def test_every_contact_network_column_has_a_row():
    from softgrain.network import CONTACT_COLUMNS

    table = only_table(sections((DOCS / "outputs.md").read_text())["Contact network"], "outputs.md, contacts")
    assert set(CONTACT_COLUMNS) - documented(table) == set(), "contact columns without a row in docs/outputs.md"
    assert documented(table) - set(CONTACT_COLUMNS) == set(), "rows of docs/outputs.md naming no contact column"


def anchors(path: Path) -> set[str]:
    text = re.sub(r"^```.*?^```", "", path.read_text(), flags=re.M | re.S)
    return {docs.slug(h) for h in re.findall(r"^#+ (.+)$", text, flags=re.M)}


MARKDOWN = [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]


@pytest.mark.parametrize("path", MARKDOWN, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_points_at_what_exists(path):
    text = re.sub(r"^```.*?^```", "", path.read_text(), flags=re.M | re.S)
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    broken = []
    for link in links:
        if re.match(r"[a-z]+:", link):
            continue  # http:, https:, mailto:
        target, _, anchor = link.partition("#")
        file = (path.parent / target).resolve() if target else path
        if not file.exists():
            broken.append(f"{link}: no file {file}")
        elif anchor and file.suffix == ".md" and anchor not in anchors(file):
            broken.append(f"{link}: no heading #{anchor} in {file.name}")
    assert not broken, f"{path.name}: " + "; ".join(broken)


def test_the_docs_are_linked_from_the_readme():
    readme = (ROOT / "README.md").read_text()
    assert readme.startswith("# softgrain\n\n```\nmake demo"), "CI runs the README's commands: keep them at the top"
    for path in sorted(DOCS.glob("*.md")):
        assert f"](docs/{path.name})" in readme, f"docs/{path.name} is not in the README's list"


def _agrees(shown: str, value: float) -> bool:
    """Whether ``shown`` (a number as the docs print it) is ``value`` rounded to its digits."""
    decimals = len(shown.split(".")[1]) if "." in shown else 0
    return abs(float(shown) - value) <= 0.5 * 10.0**-decimals * (1 + 1e-9)


def test_the_readme_shows_the_studys_fits_as_committed():
    """Issue 11 item 6: README's table of the paper's study is the fits that
    examples/compaction/results/lambda_*/analysis.json hold, each to the digits it shows."""
    table = only_table(sections((ROOT / "README.md").read_text())["The paper's study"], "README's study")
    header, *rows = table
    assert header == ["λ", "Φ0", "Z0", "α (eq. 21)", "z0 (eq. 21)", "c1 (eq. 23)", "c2 (eq. 23)"]
    runs = {"0": "lambda_0", "3 MPa": "lambda_3", "100 MPa": "lambda_100"}
    assert [r[0] for r in rows] == list(runs)
    for row in rows:
        fits = json.loads((ROOT / "examples" / "compaction" / "results" / runs[row[0]] / "analysis.json").read_text())
        assert _agrees(row[1], fits["phi0"]) and _agrees(row[2], fits["Z0"]), row
        for cell, key in zip(row[3:], ("alpha", "z0", "c1", "c2")):
            mean, std = cell.split(" ± ")
            assert _agrees(mean, fits[key]) and _agrees(std, fits[f"{key}_std"]), (row[0], key, cell)
