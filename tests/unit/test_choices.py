"""The keys that select a core variant (a material model, the coupling, the shape
functions, ...) are written once, in the binding's conversion tables
(crates/py/src/convert.rs): the schema allows exactly their names, every name reaches
the core, and the binding refuses any other name with the key and the names it allows.
The numeric solver defaults are the core's, read through the binding (``step_defaults``).
"""

import typing
from pathlib import Path

import pytest

from softgrain import _native
from softgrain.config import (
    CHOICES, DiscretisationConfig, MaterialConfig, SolverConfig, TimeConfig, load_scenario,
)  # fmt: skip
from softgrain.simulation import Simulation

SECTIONS = {"time": TimeConfig, "solver": SolverConfig, "discretisation": DiscretisationConfig,
            "material": MaterialConfig}  # fmt: skip
DEMO = Path(__file__).resolve().parents[2] / "examples" / "single_grain" / "demo.toml"


def test_each_table_is_the_literal_of_its_schema_field():
    assert CHOICES == _native.choices()
    for key, names in CHOICES.items():
        section, name = key.split(".")
        field = SECTIONS[section].model_fields[name]
        assert typing.get_origin(field.annotation) is typing.Literal, key
        assert list(typing.get_args(field.annotation)) == names, key


def override(key: str, name: str) -> str:
    """The --set text that gives ``key`` the value ``name`` in the demo scenario."""
    return f"material.rubber.model={name}" if key == "material.model" else f"{key}={name}"


@pytest.mark.parametrize("key,name", [(k, n) for k, names in CHOICES.items() for n in names])
def test_every_name_reaches_the_core(key, name):
    scenario = load_scenario(DEMO, [override(key, name), "discretisation.cell_size=4e-3"])
    sim = Simulation(scenario)  # configures the model and adds the grain through the tables
    assert sim.model.n_grains == 1


def test_the_binding_refuses_an_unknown_name_with_the_key_and_the_allowed_names():
    model = _native.Model(1e-3, threads=1)
    with pytest.raises(ValueError) as e:
        model.add_disk((0.0, 0.0), 0.01, "rings", 2, 990.0, (0.0, 0.0), "mooney_rivlin", 1e6, 1e6,
                       material_id=0, angular_velocity=0.0)  # fmt: skip
    assert str(e.value) == 'material.model = "mooney_rivlin" is not one of linear_elastic, saint_venant_kirchhoff, neo_hookean'


def test_the_solver_defaults_are_the_cores():
    """The defaults of the keys the core's step parameters and grid carry, numbers and
    choices, are read from the core (``StepParams::with_dt``, ``Grid::new``) and are the
    schema's: written once. Each choice's default is one of its names."""
    defaults = _native.step_defaults()
    assert len(defaults) == 17
    for key, value in defaults.items():
        if isinstance(value, str):
            assert value in CHOICES[key], key
    for key, value in defaults.items():
        section, name = key.split(".")
        assert SECTIONS[section].model_fields[name].default == value, key
