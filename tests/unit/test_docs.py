"""The README documents every scenario key and every series column: a key
added to the schema or a column added to the series without its line in the
README fails here."""

from pathlib import Path

from softgrain.config import (
    DiscretisationConfig, FrictionConfig, GrainConfig, MaterialConfig, OutputConfig, PackingConfig, SolverConfig,
    StopConfig, TimeConfig, WallConfig,
)  # fmt: skip

DOCS = Path(__file__).resolve().parents[2] / "docs"
README = (DOCS / "scenario.md").read_text() + (DOCS / "outputs.md").read_text()
SECTIONS = [
    TimeConfig, StopConfig, SolverConfig, DiscretisationConfig, MaterialConfig, FrictionConfig, GrainConfig,
    PackingConfig, WallConfig, OutputConfig,
]  # fmt: skip


def test_every_scenario_key_has_a_row():
    for section in SECTIONS:
        for name, field in section.model_fields.items():
            key = field.alias or name
            assert f"| `{key}` |" in README, f"{section.__name__}.{key} is not documented in README.md"


def test_every_series_column_is_documented():
    from softgrain.simulation import series_columns
    from softgrain.config import load_scenario

    scenario = load_scenario(Path(__file__).resolve().parents[2] / "examples" / "single_grain" / "demo.toml")
    for column in series_columns(scenario):
        generic = column.replace("top_wall", "<wall>_wall").replace("bottom_wall", "<wall>_wall")
        assert f"`{generic}`" in README, column


def test_every_contact_network_column_is_documented():
    from softgrain.network import CONTACT_COLUMNS

    section = README[README.index("Columns of `contacts/contacts_NNNNNNNN.csv`") :]
    for column in CONTACT_COLUMNS:
        assert f"`{column}`" in section, column
