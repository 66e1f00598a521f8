"""Scenario loading, overrides and validation (softgrain.config)."""

from __future__ import annotations

import copy
import math
import re
import tomllib

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from softgrain.config import (
    MAX_LISTED,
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
# Each bad input, once, with the problems and message it must give: SCENARIO_CASES in
# test_bad_input.py. Here: what a scenario file cannot hold, and problems found together.

def test_non_string_key(raw):
    """A dict, unlike a TOML file, can hold a key that is not a string."""
    raw["time"][1] = 2
    error = problems_of(raw)
    assert [(key, value) for key, value, _ in error.problems] == [("time.1", 1)], error
    assert "keys must be strings" in error.problems[0][2]


def test_negative_lambda_above_bound_is_fine(raw):
    raw["material"][0]["lambda"] = -0.9e6
    assert load_scenario(raw).materials[0].lam == -0.9e6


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


NO_EQUALS = "expected an override KEY=VALUE, e.g. time.dt=2e-7"
EMPTY_PART = "expected a dotted key such as material.rubber.lambda"


@pytest.mark.parametrize(
    "text, key, allowed",
    [("nothing", "nothing", NO_EQUALS), ("=1", "=1", EMPTY_PART), ("a..b=1", "a..b", EMPTY_PART), (".a=1", ".a", EMPTY_PART)],
)
def test_parse_override_rejects(text, key, allowed):
    """One problem: the key (the text where it has none), the whole text as its value, what is allowed."""
    with pytest.raises(ScenarioError) as info:
        parse_override(text)
    assert info.value.problems == [(key, text, allowed)]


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


def test_the_grains_are_written_as_tomli_w_writes_them(raw, tmp_path):
    """Issue 14: the resolved scenario's [[grain]] tables are written by Grains.toml_tables (a
    million in seconds, not a minute of tomli_w): the same text, to the byte, for grains of the
    tables and of a packing file, of two materials, at round-off and extreme numbers."""
    two_materials(raw)
    raw["wall"][1]["point"] = [0.0, 1e3]
    raw["grain"].append({"center": [-0.5, 0.1 + 0.2 + 1e-300], "diameter": 0.1 + 0.2, "material": "steel",
                         "velocity": [-0.0, 5e-324], "angular_velocity": -1e22})  # fmt: skip
    path = with_packing(tmp_path, raw, "x,y,diameter,material\n0.3,0.01,0.02,steel\n0.6,12.5,0.02,\n",
                        material="rubber", velocity=[0, -1], angular_velocity=2.5)  # fmt: skip
    s = load_scenario(path)
    assert "".join(s._toml_pieces()) == tomli_w.dumps(s.to_dict())
    assert load_scenario(tomllib.loads(s.to_toml())) == s
    assert s.grains[-1] == GrainConfig(center=(0.6, 12.5), diameter=0.02, material="rubber", velocity=(0.0, -1.0),
                                       angular_velocity=2.5)  # fmt: skip
    assert s.grains[1:3] == list(s.grains)[1:3] and len(s.grains) == 4 and s.grains != s.grains[:3]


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


def test_many_bad_packing_rows_are_capped(raw, tmp_path):
    rows = "".join(f"{0.03 * i},-1.0,abc\n" for i in range(100))
    path = with_packing(tmp_path, raw, "x,y,diameter\n" + rows, material="rubber")
    problems = problems_of(path).problems
    assert len(problems) == MAX_LISTED
    assert "more problems with" in problems[-1][2] and ":[].diameter" in problems[-1][2]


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
            estimated = estimate_resources(scenario.discretisation, d).points
            assert abs(estimated / built - 1) < 0.02, (h, layout, estimated, built)


def test_the_memory_estimate_counts_the_shape_functions(raw):
    """Issue 14: quadratic B-splines hold about twice the memory a point of bilinear shape
    functions does (their nine-node stencils; `config.MEMORY_PER_POINT` has the measurements), so a
    solver.max_memory between the two estimates lets the bilinear run through and refuses the
    B-spline one, naming the cell size."""
    from softgrain.config import estimate_resources

    fine = "discretisation.cell_size=5e-4"
    bilinear = load_scenario(raw, [fine, "discretisation.shape_functions=bilinear"])
    bspline = load_scenario(raw, [fine, "discretisation.shape_functions=quadratic_bspline"])
    d = np.array([g.diameter for g in bilinear.grains])
    memory = [estimate_resources(s.discretisation, d).memory for s in (bilinear, bspline)]
    assert memory[1] > memory[0]
    between = f"solver.max_memory={sum(memory) / 2!r}"
    load_scenario(raw, [fine, "discretisation.shape_functions=bilinear", between])
    with pytest.raises(ScenarioError, match="discretisation.cell_size"):
        load_scenario(raw, [fine, "discretisation.shape_functions=quadratic_bspline", between])


def test_solver_max_memory_lets_a_run_through(raw):
    """Issue 14: a run that would not fit in this machine's memory, or in solver.max_memory,
    is refused (the resource cases of test_bad_input.SCENARIO_CASES); solver.max_memory
    above the estimate lets a user who knows better through."""
    assert load_scenario(raw, ["discretisation.cell_size=1e-6", "solver.max_memory=1e30"]).solver.max_memory == 1e30
