"""Scenario loading, overrides and validation (softgrain.config)."""

from __future__ import annotations

import copy
import math
import re
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from softgrain.config import (
    MAX_LISTED,
    MISSING,
    GrainConfig,
    MaterialConfig,
    Scenario,
    WallConfig,
    load_scenario,
    parse_override,
)
from softgrain.errors import ScenarioError


def base_raw() -> dict:
    """One D = 0.02 m rubber grain squeezed between a fixed bottom wall and a moving top wall."""
    return {
        "time": {"dt": 1e-7},
        "stop": {"wall": "top", "wall_displacement": 2e-3},
        "discretisation": {"cell_size": 1e-3},
        "material": [{"name": "rubber", "model": "neo_hookean", "lambda": 100e6, "mu": 1.5e6, "density": 990}],
        "grain": [{"center": [0.0, 0.01], "diameter": 0.02, "material": "rubber"}],
        "wall": [
            {"name": "bottom", "point": [0.0, 0.0], "normal": [0, 1]},
            {"name": "top", "point": [0.0, 0.02], "normal": [0, -1], "velocity": [0, -0.5]},
        ],
    }


@pytest.fixture
def raw() -> dict:
    return base_raw()


def problems_of(raw: object, overrides=()) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        load_scenario(raw, overrides)
    return info.value


def assert_problem(raw: object, key: str, value: object = None, says: str = "", overrides=()) -> tuple:
    """The scenario is rejected with a problem on ``key`` whose line shows ``value`` and contains ``says``."""
    error = problems_of(raw, overrides)
    found = [p for p in error.problems if p[0] == key]
    assert found, f"no problem on {key!r}; got {error.problems}"
    if value is not None:
        assert f"{key} = {value!r}" in str(error), str(error)
    assert any(says in allowed for _, _, allowed in found), found
    return found[0]


# --------------------------------------------------------------------------- valid scenarios

def test_valid_scenario_loads_with_defaults(raw):
    s = load_scenario(raw)
    assert isinstance(s, Scenario)
    assert s.time.dt == 1e-7 and s.time.end is None
    assert s.stop.wall == "top" and s.stop.wall_displacement == 2e-3
    assert s.solver.coupling == "delassus"
    assert s.solver.newton_tol_displacement == 1e-6
    assert s.solver.newton_tol_energy == 1e-10
    assert s.solver.newton_tol_residual == 1e-8
    assert s.solver.newton_max_iterations == 25
    assert s.solver.newton_reuse_contraction == 0.25
    assert s.solver.contact_tol == 1e-6
    assert s.solver.contact_max_iterations == 500
    assert s.solver.threads == 0
    assert s.discretisation.points_per_cell == 2 and s.discretisation.pic_fraction == 0.0
    assert s.output.every == 100 and s.output.vtk_every == 1000 and s.output.progress_every == 1.0
    assert s.gravity == (0.0, 0.0)
    assert s.grains == [GrainConfig(center=(0.0, 0.01), diameter=0.02, material="rubber", velocity=(0.0, 0.0))]
    assert s.walls[1].velocity == (0.0, -0.5) and s.walls[1].friction == 0.0
    rubber = s.material("rubber")
    assert isinstance(rubber, MaterialConfig)
    assert (rubber.lam, rubber.mu, rubber.density) == (100e6, 1.5e6, 990.0)
    assert isinstance(rubber.density, float)  # ints are accepted for floats and stored as floats
    assert s.wall("top").normal == (0.0, -1.0)


def test_unknown_material_lookup_is_a_scenario_error(raw):
    with pytest.raises(ScenarioError, match="rubber"):
        load_scenario(raw).material("steel")


def test_caller_dict_is_not_modified(raw):
    before = copy.deepcopy(raw)
    load_scenario(raw, ["time.dt=2e-7", "solver.threads=3", "wall.top.velocity=[0, -1]"])
    assert raw == before


def test_round_trip_through_toml(raw, tmp_path):
    raw["gravity"] = [0, -9.81]
    raw["wall"][0]["normal"] = [1, 1]  # crossing-free: the grain is far above this tilted wall
    raw["wall"][0]["point"] = [-1.0, -1.0]
    raw["output"] = {"every": 7}
    s = load_scenario(raw)
    path = tmp_path / "s.toml"
    path.write_text(s.to_toml())
    assert load_scenario(path) == s
    assert load_scenario(str(path)) == s
    assert load_scenario(tomllib.loads(s.to_toml())) == s


def test_to_dict_uses_toml_names(raw):
    d = load_scenario(raw).to_dict()
    assert d["material"][0]["lambda"] == 100e6 and "lam" not in d["material"][0]
    assert d["grain"][0]["center"] == [0.0, 0.01]
    assert [w["name"] for w in d["wall"]] == ["bottom", "top"]
    assert "end" not in d["time"]  # None is left out (TOML has no null)


def test_normal_is_normalised(raw):
    raw["wall"][0]["normal"] = [0, 3]
    raw["wall"][1]["normal"] = [0.0, -1e-300]
    s = load_scenario(raw)
    assert s.walls[0].normal == (0.0, 1.0)
    assert s.walls[1].normal == (0.0, -1.0)


def test_normalisation_is_idempotent(raw):
    raw["wall"][0] = {"name": "slope", "point": [-1, -1], "normal": [1, 2]}
    n = load_scenario(raw).walls[0].normal
    assert math.isclose(math.hypot(*n), 1.0, rel_tol=1e-15)
    assert WallConfig.model_validate({"name": "w", "point": [0, 0], "normal": list(n)}).normal == n


def test_touching_grains_and_walls_are_allowed(raw):
    raw["grain"].append({"center": [0.02, 0.01], "diameter": 0.02, "material": "rubber"})
    assert len(load_scenario(raw).grains) == 2


def test_time_end_alone_is_a_stop_condition(raw):
    del raw["stop"]
    raw["time"]["end"] = 1e-3
    assert load_scenario(raw).stop.wall_displacement is None


# --------------------------------------------------------------------------- invalid scenarios

def test_unknown_top_level_key(raw):
    raw["colour"] = "red"
    assert_problem(raw, "colour", "red", "unknown key")


def test_unknown_key_in_a_table(raw):
    raw["solver"] = {"frobnicate": 1}
    assert_problem(raw, "solver.frobnicate", 1, "unknown key")


def test_misspelt_key_gets_a_suggestion(raw):
    raw["discretisation"] = {"cel_size": 1e-3}
    assert_problem(raw, "discretisation.cel_size", 1e-3, "did you mean 'cell_size'?")
    assert_problem(raw, "discretisation.cell_size", MISSING, "required")


def test_misspelt_array_of_tables_name(raw):
    raw["walls"] = raw.pop("wall")
    assert_problem(raw, "walls", None, "did you mean 'wall'?")


def test_lambda_attribute_name_is_not_a_toml_key(raw):
    raw["material"][0]["lam"] = raw["material"][0].pop("lambda")
    assert_problem(raw, "material[0].lam", 100e6, "did you mean 'lambda'?")


def test_string_for_a_number(raw):
    raw["time"]["dt"] = "abc"
    assert_problem(raw, "time.dt", "abc", "expected a finite number > 0 (s); got a string")


def test_bool_for_a_number(raw):
    raw["time"]["dt"] = True
    assert_problem(raw, "time.dt", True, "got a boolean")


def test_float_for_an_integer(raw):
    raw["discretisation"]["points_per_cell"] = 2.0
    assert_problem(raw, "discretisation.points_per_cell", 2.0, "expected an integer in [1, 8]")


def test_integer_out_of_range(raw):
    raw["discretisation"]["points_per_cell"] = 9
    assert_problem(raw, "discretisation.points_per_cell", 9, "in [1, 8]")


@pytest.mark.parametrize("key", ["mu", "density", "name", "model", "lambda"])
def test_missing_material_key(raw, key):
    del raw["material"][0][key]
    assert_problem(raw, f"material[0].{key}", MISSING, "required")


def test_missing_time_step(raw):
    del raw["time"]["dt"]
    assert_problem(raw, "time.dt", MISSING, "required key missing; expected a finite number > 0 (s)")


@pytest.mark.parametrize("table", ["time", "discretisation", "material", "grain"])
def test_missing_required_table(raw, table):
    del raw[table]
    assert_problem(raw, table, MISSING, "required")


def test_table_of_the_wrong_type(raw):
    raw["time"] = 5
    assert_problem(raw, "time", 5, "expected a table [time]; got an integer")


def test_single_table_instead_of_array_of_tables(raw):
    raw["material"] = raw["material"][0]
    assert_problem(raw, "material", None, "expected an array of tables [[material]]")


def test_empty_grain_array(raw):
    raw["grain"] = []
    assert_problem(raw, "grain", [], "at least one")


def test_array_element_not_a_table(raw):
    raw["grain"].append(3)
    assert_problem(raw, "grain[1]", 3, "expected a table")


def test_non_string_key(raw):
    raw["time"][1] = 2
    assert_problem(raw, "time.1", 1, "keys must be strings")


@pytest.mark.parametrize("mu", [0, -1.5e6])
def test_mu_must_be_positive(raw, mu):
    raw["material"][0]["mu"] = mu
    assert_problem(raw, "material[0].mu", mu, "> 0 (Pa)")


@pytest.mark.parametrize("lam", [-1e6, -2e6])  # bound: -2/3 * 1.5e6 = -1e6 (excluded)
def test_lambda_below_bound(raw, lam):
    raw["material"][0]["lambda"] = lam
    _, _, allowed = assert_problem(raw, "material[0].lambda", lam, "-2/3*mu = -1e+06 Pa")
    assert f"{lam:g}" in allowed


def test_negative_lambda_above_bound_is_fine(raw):
    raw["material"][0]["lambda"] = -0.9e6
    assert load_scenario(raw).materials[0].lam == -0.9e6


@pytest.mark.parametrize("density", [0, -990.0])
def test_density_must_be_positive(raw, density):
    raw["material"][0]["density"] = density
    assert_problem(raw, "material[0].density", density, "> 0 (kg/m^3)")


def test_unknown_constitutive_model(raw):
    raw["material"][0]["model"] = "hookean"
    assert_problem(raw, "material[0].model", "hookean", "one of 'linear_elastic', 'saint_venant_kirchhoff'")


def test_unknown_coupling(raw):
    raw["solver"] = {"coupling": "staggered"}
    assert_problem(raw, "solver.coupling", "staggered", "one of 'delassus', 'paper'")


@pytest.mark.parametrize("dt", [0, -1e-7])
def test_dt_must_be_positive(raw, dt):
    raw["time"]["dt"] = dt
    assert_problem(raw, "time.dt", dt, "> 0 (s)")


@pytest.mark.parametrize("dt", [math.nan, math.inf, -math.inf])
def test_dt_must_be_finite(raw, dt):
    raw["time"]["dt"] = dt
    assert_problem(raw, "time.dt", dt, "finite")


@pytest.mark.parametrize("end", [1e-7, 5e-8])
def test_end_must_exceed_dt(raw, end):
    raw["time"]["end"] = end
    assert_problem(raw, "time.end", end, "must be > time.dt")


def test_cell_larger_than_grain(raw):
    raw["discretisation"]["cell_size"] = 0.03
    _, _, allowed = assert_problem(raw, "discretisation.cell_size", 0.03, "smaller than every grain's diameter")
    assert "grain[0].diameter = 0.02" in allowed


def test_grain_must_span_two_cells(raw):
    raw["discretisation"]["cell_size"] = 0.015
    assert_problem(raw, "discretisation.cell_size", 0.015, "at least 2 cells")


def test_grain_crossing_a_wall(raw):
    raw["grain"][0]["center"] = [0.0, 0.005]
    _, _, allowed = assert_problem(raw, "grain[0].center", (0.0, 0.005), "crosses wall 'bottom'")
    assert "0.005 m" in allowed and "0.01 m" in allowed


def test_grain_behind_a_wall(raw):
    raw["grain"][0]["center"] = [0.0, -0.05]
    assert_problem(raw, "grain[0].center", (0.0, -0.05), "is behind wall 'bottom'")


def test_overlapping_grains(raw):
    raw["grain"].append({"center": [0.015, 0.01], "diameter": 0.02, "material": "rubber"})
    _, _, allowed = assert_problem(raw, "grain[1].center", (0.015, 0.01), "overlaps grain[0]")
    assert "0.015 m < sum of radii 0.02 m" in allowed


def test_unknown_material_name(raw):
    raw["grain"][0]["material"] = "rubbr"
    assert_problem(raw, "grain[0].material", "rubbr", "did you mean 'rubber'? known: 'rubber'")


def test_duplicate_wall_names(raw):
    raw["wall"][1]["name"] = "bottom"
    assert_problem(raw, "wall[1].name", "bottom", "duplicate name; wall[0]")


def test_duplicate_material_names(raw):
    raw["material"].append(dict(raw["material"][0]))
    assert_problem(raw, "material[1].name", "rubber", "duplicate name")


@pytest.mark.parametrize("name", ["top wall", "1top", "", "top-wall"])
def test_bad_wall_name(raw, name):
    raw["wall"][1]["name"] = name
    assert_problem(raw, "wall[1].name", name, "matching ^[A-Za-z][A-Za-z0-9_]*$")


def test_zero_normal(raw):
    raw["wall"][1]["normal"] = [0, 0.0]
    assert_problem(raw, "wall[1].normal", [0, 0.0], "non-zero")


@pytest.mark.parametrize("center", [[0.0], [0, 0.01, 0], "0 0.01", [0, "x"], [0, math.nan], [True, 0.01]])
def test_bad_vector(raw, center):
    raw["grain"][0]["center"] = center
    assert_problem(raw, "grain[0].center", center, "an array [x, y] of 2 finite numbers (m)")


def test_missing_stop_condition(raw):
    del raw["stop"]
    assert_problem(raw, "time.end", MISSING, "give time.end or one of stop.wall_displacement, stop.phi")


def test_phi_stop_needs_a_box(raw):
    raw["stop"] = {"phi": 0.9}
    assert_problem(raw, "stop.phi", 0.9, "needs four [[wall]]s with normals")


@pytest.mark.parametrize("key, value", [("phi", 1.0), ("phi", 0.0), ("vertical_strain", 0.1)])
def test_stop_targets_out_of_range(raw, key, value):
    raw["stop"] = {key: value}
    assert_problem(raw, f"stop.{key}", value, "")


def test_unknown_stop_wall(raw):
    raw["stop"]["wall"] = "tpo"
    assert_problem(raw, "stop.wall", "tpo", "did you mean 'top'?")


def test_stop_displacement_needs_a_wall(raw):
    del raw["stop"]["wall"]
    assert_problem(raw, "stop.wall", MISSING, "required when stop.wall_displacement is given")


def test_toml_syntax_error_names_file_and_line(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[time]\ndt = 1e-7\nend = abc\n")
    error = problems_of(path)
    assert error.source == str(path)
    assert len(error.problems) == 1
    key, value, allowed = error.problems[0]
    assert key == f"{path}:3"
    assert value == "end = abc"
    assert str(path) in allowed and "line 3" in allowed and "TOML syntax error" in allowed


def test_file_not_found(tmp_path):
    path = tmp_path / "nope.toml"
    key, value, allowed = problems_of(path).problems[0]
    assert key == str(path) and "not found" in allowed


def test_source_of_the_wrong_type():
    assert problems_of(42).problems[0][0] == "<source>"


def test_several_problems_are_reported_together(raw):
    raw["time"]["dt"] = -1.0
    raw["material"][0]["mu"] = -1.0
    raw["wall"][0]["normal"] = [0, 0]
    raw["grain"][0]["material"] = "steel"
    raw["bogus"] = True
    keys = {key for key, _, _ in problems_of(raw).problems}
    assert {"time.dt", "material[0].mu", "wall[0].normal", "grain[0].material", "bogus"} <= keys


def test_many_similar_problems_are_capped(raw):
    raw["discretisation"]["cell_size"] = 1e-4
    raw["wall"] = raw["wall"][:1]
    raw["stop"]["wall"] = "bottom"
    raw["wall"][0]["velocity"] = [0.0, 0.5]  # along its normal: the stop is reachable, only the grains are wrong
    raw["grain"] = [{"center": [0.003 * i, -1.0], "diameter": 0.002, "material": "rubber"} for i in range(100)]
    problems = problems_of(raw).problems
    assert len(problems) == MAX_LISTED
    assert f"and {100 - MAX_LISTED} more problems with grain[].center not listed" in problems[-1][2]


# --------------------------------------------------------------------------- overrides

def test_override_number(raw):
    assert load_scenario(raw, ["time.dt=2e-7"]).time.dt == 2e-7


def test_override_array(raw):
    assert load_scenario(raw, ["gravity = [0, -9.81]"]).gravity == (0.0, -9.81)


def test_override_by_name(raw):
    s = load_scenario(raw, ["material.rubber.lambda=3e6", "wall.top.velocity=[0,-1]"])
    assert s.materials[0].lam == 3e6
    assert s.walls[1].velocity == (0.0, -1.0)


def test_override_by_index(raw):
    s = load_scenario(raw, ["grain.0.diameter=0.01", "wall.1.friction=0.3"])
    assert s.grains[0].diameter == 0.01 and s.walls[1].friction == 0.3


def test_override_creates_an_optional_table(raw):
    assert load_scenario(raw, ["solver.threads=4"]).solver.threads == 4


def test_override_bare_word_is_a_string(raw):
    # The bottom wall moved along its normal, so that watching it can stop the run.
    assert load_scenario(raw, ["stop.wall=bottom", "wall.bottom.velocity=[0,0.1]"]).stop.wall == "bottom"


def test_overrides_are_validated(raw):
    assert_problem(raw, "time.dt", -1, "> 0", overrides=["time.dt=-1"])
    assert_problem(raw, "time.dtt", 1, "did you mean 'dt'?", overrides=["time.dtt=1"])


@pytest.mark.parametrize(
    "override, key, says",
    [
        ("foo.bar=1", "foo.bar", "unknown table 'foo'"),
        ("material.steel.mu=1", "material.steel.mu", "'rubber'"),
        ("grain.3.diameter=1", "grain.3.diameter", "an index 0..0"),
        ("wall.left.friction=1", "wall.left.friction", "'bottom', 'top'"),
        ("time.dt.x=1", "time.dt.x", "'time.dt' is not a table"),
        ("time.dt", "time.dt", "KEY=VALUE"),
        ("time..dt=1", "time..dt", "dotted key"),
    ],
)
def test_override_of_unknown_path(raw, override, key, says):
    assert_problem(raw, key, None, says, overrides=[override])


@pytest.mark.parametrize(
    "text, path, value",
    [
        ("time.dt=2e-7", ["time", "dt"], 2e-7),
        (" grain.0.velocity = [0, -1] ", ["grain", "0", "velocity"], [0, -1]),
        ('stop.wall="top"', ["stop", "wall"], "top"),
        ("stop.wall=top", ["stop", "wall"], "top"),
        ("a=hello world", ["a"], "hello world"),
        ("a=x=1", ["a"], "x=1"),
        ("a=true", ["a"], True),
        ("a=1\nb=2", ["a"], "1\nb=2"),
        ("a=", ["a"], ""),
    ],
)
def test_parse_override(text, path, value):
    assert parse_override(text) == (path, value)


@pytest.mark.parametrize("text", ["nothing", "=1", "a..b=1", ".a=1"])
def test_parse_override_rejects(text):
    with pytest.raises(ScenarioError):
        parse_override(text)


# --------------------------------------------------------------------------- many grains

def grid_scenario(nx: int, ny: int, d: float) -> dict:
    grains = [
        {"center": [(i + 0.5) * d, (j + 0.5) * d], "diameter": d, "material": "rubber"}
        for i in range(nx)
        for j in range(ny)
    ]
    return {
        "time": {"dt": 1e-7, "end": 1e-3},
        "discretisation": {"cell_size": d / 4},
        "material": [{"name": "rubber", "model": "neo_hookean", "lambda": 1e8, "mu": 1.5e6, "density": 990}],
        "grain": grains,
        "wall": [
            {"name": "bottom", "point": [0, 0], "normal": [0, 1]},
            {"name": "left", "point": [0, 0], "normal": [1, 0]},
            {"name": "top", "point": [0, ny * d], "normal": [0, -1]},
        ],
    }


def test_thirty_thousand_touching_grains():
    raw = grid_scenario(200, 150, 0.02)
    assert len(load_scenario(raw).grains) == 30_000
    raw["grain"][12_345]["center"][0] += 1e-4  # now overlaps its right-hand neighbour
    problems = problems_of(raw).problems
    assert len(problems) == 1
    key, _, allowed = problems[0]
    assert key == f"grain[{12_345 + 150}].center" and "overlaps grain[12345]" in allowed


def test_a_pile_of_overlapping_grains_is_refused_from_near_neighbours():
    """Issue 14: 2000 grains within 1 µm of one point overlap in 2 million pairs; refusing the
    scenario listed every one of them (minutes and gigabytes for a file of such rows). Now the
    overlaps among each grain's nearest centres are enough to refuse it: 20 are listed, each a
    pair that does overlap (checked here from the listed centres), and the last says how many
    more were found at least."""
    rng = np.random.default_rng(1)
    raw = grid_scenario(1, 1, 0.02)
    raw["discretisation"]["cell_size"] = 1e-3
    raw["grain"] = [{"center": [0.01 + 1e-6 * a, 0.01 + 1e-6 * b], "diameter": 0.003, "material": "rubber"}
                    for a, b in rng.random((2000, 2))]  # fmt: skip
    problems = problems_of(raw).problems
    assert len(problems) == 20
    for key, value, allowed in problems:
        i = int(re.fullmatch(r"grain\[(\d+)\]\.center", key).group(1))
        j = int(re.search(r"overlaps grain\[(\d+)\]", allowed).group(1))
        assert value == tuple(raw["grain"][i]["center"]) and j < i
        assert np.hypot(*np.subtract(raw["grain"][i]["center"], raw["grain"][j]["center"])) < 0.003
    more = int(re.search(r"and at least (\d+) more overlapping pairs", problems[-1][2]).group(1))
    assert more >= 2000 * 8 // 2 - 20


def test_overlap_of_a_big_and_a_small_grain(raw):
    raw["grain"] = [
        {"center": [0.0, 0.01], "diameter": 0.02, "material": "rubber"},
        {"center": [0.0125, 0.01], "diameter": 0.006, "material": "rubber"},
        {"center": [-0.0125, 0.01], "diameter": 0.004, "material": "rubber"},  # touching
    ]
    problems = problems_of(raw).problems
    assert [p[0] for p in problems] == ["grain[1].center"]


# --------------------------------------------------------------------------- property test

_leaf = st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8)
_json = st.recursive(
    _leaf,
    lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=8), kids, max_size=3),
    max_leaves=6,
)
_names = st.sampled_from(
    ["dt", "end", "wall", "name", "mu", "lambda", "normal", "center", "diameter", "time", "grain", "material"]
)


def _paths(node: object, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, prefix + (i,))
    return out


def _at(root: object, path: tuple) -> object:
    for part in path:
        root = root[part]  # type: ignore[index]
    return root


def _mutate(data: st.DataObject, raw: dict) -> None:
    path = data.draw(st.sampled_from(_paths(raw)))
    op = data.draw(st.sampled_from(["drop", "replace", "add"]))
    if op == "add" or not path:
        target = _at(raw, path)
        if isinstance(target, dict):
            target[data.draw(_names | st.text(max_size=8))] = data.draw(_json)
        elif isinstance(target, list):
            target.append(data.draw(_json))
        return
    parent = _at(raw, path[:-1])
    if op == "drop":
        del parent[path[-1]]  # type: ignore[union-attr]
    else:
        parent[path[-1]] = data.draw(_json)  # type: ignore[index]


def _override(data: st.DataObject, raw: dict) -> str:
    if data.draw(st.booleans()):
        return data.draw(st.text(max_size=20))
    path = data.draw(st.sampled_from(_paths(raw)[1:] or [("time",)]))
    key = ".".join(str(p) for p in path)
    value = data.draw(st.sampled_from(["1", "-1", "0.5", "[0, 1]", '"top"', "top", "true", "nan", "{a=1}", ""]))
    return f"{key}={value}"


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_mutated_scenarios_load_or_raise_scenario_error(data):
    raw = base_raw()
    for _ in range(data.draw(st.integers(0, 4))):
        _mutate(data, raw)
    overrides = [_override(data, raw) for _ in range(data.draw(st.integers(0, 2)))]
    try:
        s = load_scenario(raw, overrides)
    except ScenarioError as e:
        assert e.problems
        assert all(isinstance(k, str) and isinstance(a, str) for k, _, a in e.problems)
        return
    assert load_scenario(tomllib.loads(s.to_toml())) == s


# --------------------------------------------------------------------------- pair friction

def two_materials(raw: dict) -> dict:
    raw["material"].append({"name": "steel", "model": "linear_elastic", "lambda": 1e11, "mu": 8e10, "density": 7800})
    return raw


def test_friction_table_by_material_index(raw):
    two_materials(raw)
    raw["friction"] = [
        {"materials": ["steel", "rubber"], "coefficient": 0.3},
        {"materials": ["rubber", "rubber"], "coefficient": 1},
    ]
    s = load_scenario(raw)
    assert s.frictions[0].materials == ("steel", "rubber") and s.frictions[1].coefficient == 1.0
    assert s.friction_table() == [[1.0, 0.3], [0.3, 0.0]]  # steel-steel not given: 0
    assert s.material_index("steel") == 1
    assert load_scenario(tomllib.loads(s.to_toml())) == s


def test_no_friction_table_means_frictionless_grains(raw):
    s = load_scenario(raw)
    assert s.frictions == [] and s.friction_table() == [[0.0]]


def test_friction_with_an_unknown_material(raw):
    raw["friction"] = [{"materials": ["rubber", "stell"], "coefficient": 0.3}]
    assert_problem(raw, "friction[0].materials", ("rubber", "stell"), "unknown material 'stell'; known: 'rubber'")


def test_duplicate_friction_pair_in_either_order(raw):
    two_materials(raw)
    raw["friction"] = [
        {"materials": ["rubber", "steel"], "coefficient": 0.3},
        {"materials": ["steel", "rubber"], "coefficient": 0.4},
    ]
    assert_problem(raw, "friction[1].materials", ("steel", "rubber"), "duplicate pair; friction[0]")


@pytest.mark.parametrize(
    "materials", [["rubber"], "rubber", ["rubber", 1], ["rubber", "rubber", "rubber"], ["", "rubber"]]
)
def test_friction_materials_must_be_two_names(raw, materials):
    raw["friction"] = [{"materials": materials, "coefficient": 0.3}]
    assert_problem(raw, "friction[0].materials", materials, "an array of 2 material names")


@pytest.mark.parametrize("coefficient", [-0.1, math.nan, "0.3"])
def test_friction_coefficient_must_be_a_number_ge_0(raw, coefficient):
    raw["friction"] = [{"materials": ["rubber", "rubber"], "coefficient": coefficient}]
    assert_problem(raw, "friction[0].coefficient", coefficient, "a finite number >= 0")


def test_friction_coefficient_is_required(raw):
    raw["friction"] = [{"materials": ["rubber", "rubber"]}]
    assert_problem(raw, "friction[0].coefficient", MISSING, "required")


def test_override_of_a_friction_coefficient(raw):
    raw["friction"] = [{"materials": ["rubber", "rubber"], "coefficient": 0.3}]
    assert load_scenario(raw, ["friction.0.coefficient=0.7"]).friction_table() == [[0.7]]


# --------------------------------------------------------------------------- packing file

def with_packing(tmp_path, raw: dict, csv_text: str, **packing) -> str:
    """``raw`` with a [packing] table on ``pack.csv`` (text ``csv_text``), written as ``s.toml`` in tmp_path."""
    import tomli_w

    (tmp_path / "pack.csv").write_text(csv_text)
    raw["packing"] = {"file": "pack.csv", **packing}
    (tmp_path / "s.toml").write_text(tomli_w.dumps(raw))
    return str(tmp_path / "s.toml")


def box(raw: dict) -> dict:
    """``raw`` with a wide box (walls at x = ±0.1, y = 0 and 0.1) and no [[grain]]."""
    raw["grain"] = []
    raw["wall"] = [
        {"name": "bottom", "point": [0.0, 0.0], "normal": [0, 1]},
        {"name": "top", "point": [0.0, 0.1], "normal": [0, -1], "velocity": [0, -0.5]},
    ]
    return raw


def test_packing_grains_follow_the_grain_tables(raw, tmp_path):
    two_materials(raw)
    raw["wall"][1]["point"] = [0.0, 0.1]
    path = with_packing(
        tmp_path, raw, "x,y,diameter,material\n0.03,0.01,0.02,steel\n\n 0.06 , 0.01 ,0.02,\n", material="rubber",
        velocity=[0, -1],
    )  # fmt: skip
    s = load_scenario(path)
    assert [g.center for g in s.grains] == [(0.0, 0.01), (0.03, 0.01), (0.06, 0.01)]
    assert [g.material for g in s.grains] == ["rubber", "steel", "rubber"]
    assert [g.velocity for g in s.grains] == [(0.0, 0.0), (0.0, -1.0), (0.0, -1.0)]
    pack = str(tmp_path / "pack.csv")
    assert s.grain_labels == ("grain[0]", f"{pack}:2", f"{pack}:4")  # the blank line 3 is skipped
    assert s.packing.file == pack and s.packed_grains == 2


def test_resolved_scenario_inlines_the_packing(raw, tmp_path):
    raw = box(raw)
    path = with_packing(tmp_path, raw, "x,y,diameter\n0.0,0.01,0.02\n0.02,0.01,0.02\n", material="rubber")
    s = load_scenario(path)
    text = s.to_toml()
    assert "packing" not in tomllib.loads(text) and str(tmp_path / "pack.csv") in text  # named in a comment
    (tmp_path / "pack.csv").unlink()  # the resolved scenario needs no other file
    (tmp_path / "resolved.toml").write_text(text)
    again = load_scenario(tmp_path / "resolved.toml")
    assert again == s and len(again.grains) == 2 and again.packing is None


def test_packing_alone_gives_the_grains(raw, tmp_path):
    del raw["grain"]
    path = with_packing(tmp_path, raw, "x,y,diameter\n0.0,0.01,0.02\n", material="rubber")
    assert len(load_scenario(path).grains) == 1


def test_packing_of_a_dict_scenario_is_read_from_the_working_directory(raw, tmp_path, monkeypatch):
    box(raw)
    with_packing(tmp_path, raw, "x,y,diameter\n0.0,0.01,0.02\n", material="rubber")
    monkeypatch.chdir(tmp_path)
    assert load_scenario(raw).packing.file == str(tmp_path / "pack.csv")


def test_packing_from_an_override(raw, tmp_path):
    box(raw)
    path = with_packing(tmp_path, raw, "x,y,diameter\n0.0,0.01,0.02\n", material="rubber")
    del raw["packing"]
    s = load_scenario(raw, [f"packing.file={path.replace('s.toml', 'pack.csv')}", "packing.material=rubber"])
    assert len(s.grains) == 1


def test_packing_file_not_found(raw, tmp_path):
    raw["packing"] = {"file": "nope.csv", "material": "rubber"}
    path = tmp_path / "s.toml"
    import tomli_w

    path.write_text(tomli_w.dumps(raw))
    _, _, allowed = assert_problem(str(path), "packing.file", "nope.csv", "not found")
    assert str(tmp_path / "nope.csv") in allowed and "scenario file's directory" in allowed


def test_packing_file_is_a_directory(raw, tmp_path):
    raw["packing"] = {"file": str(tmp_path), "material": "rubber"}
    assert_problem(raw, "packing.file", str(tmp_path), "cannot read the packing file")


@pytest.mark.parametrize("text", ["", "\n\n"])
def test_empty_packing_file(raw, tmp_path, text):
    path = with_packing(tmp_path, raw, text, material="rubber")
    assert_problem(path, "packing.file", "pack.csv", "is empty; expected a header line x,y,diameter[,material]")


def test_packing_file_with_a_header_only(raw, tmp_path):
    path = with_packing(tmp_path, raw, "x,y,diameter\n", material="rubber")
    assert_problem(path, "packing.file", "pack.csv", "has a header but no grain")


def test_packing_file_missing_a_column(raw, tmp_path):
    path = with_packing(tmp_path, raw, "x,y\n0.0,0.05\n", material="rubber")
    assert_problem(path, "packing.file", "pack.csv", "missing column 'diameter' in the header of")


def test_packing_file_with_an_unknown_column(raw, tmp_path):
    path = with_packing(tmp_path, raw, "x,y,diamter\n0.0,0.05,0.01\n", material="rubber")
    assert_problem(path, "packing.file", "pack.csv", "unknown column 'diamter' in the header of")
    assert_problem(path, "packing.file", "pack.csv", "did you mean 'diameter'?")


def test_packing_file_with_a_column_twice(raw, tmp_path):
    path = with_packing(tmp_path, raw, "x,y,x,diameter\n0.0,0.05,0.0,0.01\n", material="rubber")
    assert_problem(path, "packing.file", "pack.csv", "column 'x' appears twice")


@pytest.mark.parametrize("cell", ["abc", "nan", "inf", ""])
def test_packing_cell_not_a_number(raw, tmp_path, cell):
    path = with_packing(tmp_path, raw, f"x,y,diameter\n0.05,0.05,0.01\n{cell},0.05,0.01\n", material="rubber")
    key = f"{tmp_path / 'pack.csv'}:3.x"
    _, _, allowed = assert_problem(path, key, cell, "expected a finite number (m)")
    assert str(tmp_path / "pack.csv") in allowed and "line 3" in allowed


@pytest.mark.parametrize("diameter", ["0", "-0.01"])
def test_packing_diameter_must_be_positive(raw, tmp_path, diameter):
    path = with_packing(tmp_path, raw, f"x,y,diameter\n0.05,0.05,{diameter}\n", material="rubber")
    assert_problem(path, f"{tmp_path / 'pack.csv'}:2.diameter", diameter, "expected a finite number > 0 (m)")


def test_packing_row_with_too_many_fields(raw, tmp_path):
    path = with_packing(tmp_path, raw, "x,y,diameter\n0.05,0.05,0.01,1\n", material="rubber")
    assert_problem(path, f"{tmp_path / 'pack.csv'}:2", "0.05,0.05,0.01,1", "4 fields, the header has 3")


def test_packing_row_with_an_unknown_material(raw, tmp_path):
    path = with_packing(tmp_path, raw, "x,y,diameter,material\n0.05,0.05,0.01,rubbr\n")
    assert_problem(path, f"{tmp_path / 'pack.csv'}:2.material", "rubbr", "did you mean 'rubber'?")


def test_packing_row_without_material_needs_the_default(raw, tmp_path):
    path = with_packing(tmp_path, raw, "x,y,diameter,material\n0.05,0.05,0.01,\n")
    assert_problem(path, f"{tmp_path / 'pack.csv'}:2.material", MISSING, "no packing.material")


def test_packing_without_a_material_column_needs_the_default(raw, tmp_path):
    path = with_packing(tmp_path, raw, "x,y,diameter\n0.05,0.05,0.01\n")
    assert_problem(path, "packing.material", MISSING, "has no material column")


def test_packing_default_material_must_exist(raw, tmp_path):
    path = with_packing(tmp_path, raw, "x,y,diameter,material\n0.05,0.05,0.01,rubber\n", material="steel")
    assert_problem(path, "packing.material", "steel", "unknown material")


@pytest.mark.parametrize(
    "table, says",
    [({}, "required"), ({"file": ""}, "a path to a CSV file"), ({"file": "p.csv", "speed": 1}, "unknown key")],
)
def test_bad_packing_table(raw, table, says):
    raw["packing"] = table
    error = problems_of(raw)
    assert any(k.startswith("packing.") and says in a for k, _, a in error.problems), error.problems


def test_packing_must_be_a_table(raw):
    raw["packing"] = "pack.csv"
    assert_problem(raw, "packing", "pack.csv", "expected a table [packing]")


def test_packing_grains_overlapping_each_other(raw, tmp_path):
    path = with_packing(tmp_path, box(raw), "x,y,diameter\n0.0,0.05,0.02\n0.015,0.05,0.02\n", material="rubber")
    pack = tmp_path / "pack.csv"
    says = f"the grain of {pack}:3 overlaps the grain of {pack}:2"
    _, _, allowed = assert_problem(path, f"{pack}:3", (0.015, 0.05), says)
    assert "0.015 m < sum of radii 0.02 m" in allowed


def test_packing_grain_overlapping_a_grain_table(raw, tmp_path):
    path = with_packing(tmp_path, raw, "x,y,diameter\n0.015,0.01,0.02\n", material="rubber")
    assert_problem(path, f"{tmp_path / 'pack.csv'}:2", (0.015, 0.01), "overlaps grain[0]")


def test_packing_grain_crossing_a_wall(raw, tmp_path):
    path = with_packing(tmp_path, box(raw), "x,y,diameter\n0.0,0.005,0.02\n", material="rubber")
    assert_problem(path, f"{tmp_path / 'pack.csv'}:2", (0.0, 0.005), "crosses wall 'bottom'")


def test_packing_grain_too_small_for_the_grid(raw, tmp_path):
    path = with_packing(tmp_path, raw, "x,y,diameter\n0.05,0.01,0.001\n", material="rubber")
    _, _, allowed = assert_problem(path, "discretisation.cell_size", 1e-3, "at least 2 cells")
    assert f"{tmp_path / 'pack.csv'}:2.diameter = 0.001 m" in allowed


def test_many_bad_packing_rows_are_capped(raw, tmp_path):
    rows = "".join(f"{0.03 * i},-1.0,abc\n" for i in range(100))
    path = with_packing(tmp_path, raw, "x,y,diameter\n" + rows, material="rubber")
    problems = problems_of(path).problems
    assert len(problems) == MAX_LISTED
    assert "more problems with" in problems[-1][2] and ":[].diameter" in problems[-1][2]


def test_no_grain_at_all(raw):
    raw["grain"] = []
    _, _, allowed = assert_problem(raw, "grain", [], "at least one grain in total")
    assert "[packing]" in allowed


def test_the_resource_estimate_counts_the_points_the_model_builds():
    """The estimate (a disk's area over a cell's, times points_per_cell²) against the points
    the native model places, for the base grain (D = 20 mm) at three cell sizes and both layouts:
    within 2 % (the rings' and the lattice's points cover the disk to within a cell's edge)."""
    from softgrain.config import estimate_resources
    from softgrain.simulation import Simulation

    for h in (2e-3, 1e-3, 5e-4):
        for layout in ("rings", "lattice"):
            scenario = load_scenario(base_raw(), [f"discretisation.cell_size={h}", f"discretisation.point_layout={layout}"])
            built = len(Simulation(scenario).model.points()["vol0"])
            d = np.array([g.diameter for g in scenario.grains])
            estimated = estimate_resources(h, scenario.discretisation.points_per_cell, d).points
            assert abs(estimated / built - 1) < 0.02, (h, layout, estimated, built)


def test_a_run_that_cannot_fit_in_memory_is_refused_before_anything_is_built(raw):
    """Issue 14: cell_size = 1e-9 m passed validation and then allocated gigabytes with no
    message. The estimate (about 1.3e15 points here) is refused against the machine's memory,
    or against solver.max_memory, which also lets a user who knows better through."""
    assert_problem(raw, "discretisation.cell_size", 1e-9, "more than this machine's memory",
                   overrides=["discretisation.cell_size=1e-9"])  # fmt: skip
    assert_problem(raw, "discretisation.cell_size", raw["discretisation"]["cell_size"],
                   "more than solver.max_memory (1 MB)", overrides=["solver.max_memory=1e6"])  # fmt: skip
    assert load_scenario(raw, ["discretisation.cell_size=1e-6", "solver.max_memory=1e30"]).solver.max_memory == 1e30
