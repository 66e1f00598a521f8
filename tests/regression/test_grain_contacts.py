"""`softgrain run` on three grains in contact, end to end: two disks on a
bottom wall between two side walls, touching each other and the side walls,
and a third in the groove between them, pushed down by a top wall under
gravity, with a pair-friction table and the grains read from a packing file.
The contract: the new series columns, one contact network file per ParaView
frame with the documented columns, and its forces agreeing with the wall
forces of series.csv."""

import csv
import math

import numpy as np
import pytest
import tomli_w

from softgrain.cli import main
from softgrain.config import load_scenario
from softgrain.io import read_series
from softgrain.network import CONTACT_COLUMNS
from softgrain.measures import series_columns

R = 0.01  # m
STEPS, FRAMES_EVERY = 60, 20
SPACING = 2e-3 / 2  # m: the cell size over the default 2 points per cell
NORMALS = {  # of the walls, inward
    "bottom": np.array([0.0, 1.0]), "left": np.array([1.0, 0.0]),
    "right": np.array([-1.0, 0.0]), "top": np.array([0.0, -1.0]),
}  # fmt: skip


def scenario(tmp_path) -> str:
    top = math.sqrt(3.0) * R + R + 1e-9  # resting on both, a hair above touching
    (tmp_path / "pack.csv").write_text(
        f"x,y,diameter,material\n{R!r},{R!r},{2 * R!r},\n{3 * R!r},{R!r},{2 * R!r},hard\n{2 * R!r},{top!r},{2 * R!r},\n"
    )
    raw = {
        "gravity": [0.0, -9.81],
        "time": {"dt": 1e-5, "end": STEPS * 1e-5},
        "discretisation": {"cell_size": 2e-3},
        "material": [
            {"name": "rubber", "model": "neo_hookean", "lambda": 3e6, "mu": 1.5e6, "density": 990},
            {"name": "hard", "model": "neo_hookean", "lambda": 3e7, "mu": 1.5e7, "density": 990},
        ],
        "friction": [
            {"materials": ["rubber", "rubber"], "coefficient": 0.5},
            {"materials": ["hard", "rubber"], "coefficient": 0.3},
        ],
        "packing": {"file": "pack.csv", "material": "rubber"},
        "wall": [
            {"name": "bottom", "point": [0.0, 0.0], "normal": [0.0, 1.0], "friction": 0.3},
            {"name": "left", "point": [0.0, 0.0], "normal": [1.0, 0.0]},
            {"name": "right", "point": [4 * R, 0.0], "normal": [-1.0, 0.0]},
            {"name": "top", "point": [0.0, top + R], "normal": [0.0, -1.0], "velocity": [0.0, -0.5]},
        ],
        "output": {"every": 10, "vtk_every": FRAMES_EVERY},
    }  # fmt: skip
    (tmp_path / "three.toml").write_text(tomli_w.dumps(raw))
    return str(tmp_path / "three.toml")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("three")
    source = scenario(tmp)
    out = tmp / "out"
    assert main(["run", source, "-o", str(out), "-q"]) == 0
    return source, out


def read_contacts(path) -> tuple[list[str], list[dict]]:
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        return reader.fieldnames, list(reader)


def test_series_has_contact_columns(run):
    _, out = run
    s = read_series(out / "series.csv")
    columns = list(s)
    i = columns.index("active_contact_nodes")
    expected = ["contact_iterations", "active_contact_nodes", "active_contacts", "coordination_number"]
    assert columns[i - 1 : i + 3] == expected
    assert columns == series_columns(load_scenario(out / "scenario.toml"))
    assert s["step"][-1] == STEPS
    # the top wall pushes the top grain into the two below: at least these two grain pairs (Z >= 4/3)
    assert s["coordination_number"][-1] >= 4 / 3 and s["active_contacts"][-1] >= 5
    assert s["bottom_wall_force_y"][-1] < 0 and s["top_wall_force_y"][-1] > 0
    for step in range(0, STEPS + 1, FRAMES_EVERY):  # both counts agree with the network file
        _, rows = read_contacts(out / "contacts" / f"contacts_{step:08d}.csv")
        k = int(np.flatnonzero(s["step"] == step)[0])
        assert s["active_contacts"][k] == len(rows)
        assert s["coordination_number"][k] == 2 * sum(int(r["beta"]) >= 0 for r in rows) / 3


def test_one_contact_file_per_frame(run):
    _, out = run
    frames = sorted(p.name.removeprefix("points_").removesuffix(".vtu") for p in (out / "frames").glob("*.vtu"))
    contacts = sorted(p.name.removeprefix("contacts_").removesuffix(".csv") for p in (out / "contacts").glob("*.csv"))
    assert contacts == frames == [f"{k:08d}" for k in range(0, STEPS + 1, FRAMES_EVERY)]
    header, rows = read_contacts(out / "contacts" / "contacts_00000000.csv")
    assert header == CONTACT_COLUMNS and rows == []  # nothing has stepped yet


def test_contact_network_rows(run):
    _, out = run
    header, rows = read_contacts(out / "contacts" / f"contacts_{STEPS:08d}.csv")
    assert header == CONTACT_COLUMNS
    pairs = [(int(r["alpha"]), int(r["beta"]), r["beta_wall"]) for r in rows]
    assert len(set(pairs)) == len(pairs)  # one row per pair
    grain_pairs = {tuple(sorted((a, b))) for a, b, w in pairs if b >= 0}
    assert {(0, 2), (1, 2)} <= grain_pairs <= {(0, 1), (0, 2), (1, 2)}
    assert {(0, "bottom"), (1, "bottom"), (2, "top")} <= {(a, w) for a, b, w in pairs if b < 0}
    for r in rows:
        assert int(r["step"]) == STEPS and float(r["time"]) == pytest.approx(STEPS * 1e-5)
        assert int(r["nodes"]) >= 1 and float(r["f_n"]) > 0
        assert (r["beta_wall"] == "") == (int(r["beta"]) >= 0)
        f = np.array([float(r["force_x"]), float(r["force_y"])])
        if r["beta_wall"]:  # every node of a wall contact has the wall's normal: force . n = f_n
            assert f @ NORMALS[r["beta_wall"]] == pytest.approx(float(r["f_n"]), rel=1e-12)
        branch = math.hypot(float(r["branch_x"]), float(r["branch_y"]))
        # centre to centre of two touching grains (2R), or centre to the contact point on the wall (R)
        assert branch == pytest.approx(2 * R if int(r["beta"]) >= 0 else R, rel=0.1)
        if r["beta_wall"] == "bottom":  # the mean of material points held with their rims on the floor:
            # each centre is its half-extent ½√V⁰ |Fᵀn| above it, at most half the point spacing
            assert 0.0 < float(r["point_y"]) <= 0.5 * SPACING


def test_wall_rows_balance_the_series_wall_forces(run):
    """The force the grains exert on a wall (series.csv) is minus the sum of the forces
    on the grains in that wall's rows, at every frame step."""
    _, out = run
    s = read_series(out / "series.csv")
    for step in range(FRAMES_EVERY, STEPS + 1, FRAMES_EVERY):
        _, rows = read_contacts(out / "contacts" / f"contacts_{step:08d}.csv")
        k = int(np.flatnonzero(s["step"] == step)[0])
        for wall in NORMALS:
            on_grains = [np.array([float(r["force_x"]), float(r["force_y"])]) for r in rows if r["beta_wall"] == wall]
            total = np.sum(on_grains, axis=0) if on_grains else np.zeros(2)
            scale = abs(s["top_wall_force_y"][k])
            assert s[f"{wall}_wall_force_x"][k] == pytest.approx(-total[0], abs=1e-9 * scale)
            assert s[f"{wall}_wall_force_y"][k] == pytest.approx(-total[1], abs=1e-9 * scale)
        # the rows of each grain pair, counted +force for alpha and -force for beta, cancel: what
        # is left on the three grains together is what the walls push with
        net = np.zeros((3, 2))
        for r in rows:
            f = np.array([float(r["force_x"]), float(r["force_y"])])
            net[int(r["alpha"])] += f
            if int(r["beta"]) >= 0:
                net[int(r["beta"])] -= f
        walls = sum(np.array([s[f"{w}_wall_force_x"][k], s[f"{w}_wall_force_y"][k]]) for w in NORMALS)
        np.testing.assert_allclose(net.sum(axis=0), -walls, atol=1e-9 * scale)


def test_resolved_scenario_needs_no_packing_file(run):
    source, out = run
    resolved = load_scenario(out / "scenario.toml")
    assert resolved == load_scenario(source) and len(resolved.grains) == 3
    assert resolved.packing is None and [g.material for g in resolved.grains] == ["rubber", "hard", "rubber"]
    assert resolved.friction_table() == [[0.5, 0.3], [0.3, 0.0]]
