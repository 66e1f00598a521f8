"""Checkpoint files (softgrain.checkpoint): the round trip, atomic writes, and one clear
CheckpointError naming the file for every bad input: missing, not HDF5, random bytes,
truncated, a changed byte, another format version, a missing entry, and a checkpoint whose
scenario does not build its model. The command line's --restart checks."""

import re
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest
import tomli_w

from softgrain import checkpoint as ckpt
from softgrain.cli import main
from softgrain.config import load_scenario
from softgrain.errors import CheckpointError, OutputError
from softgrain.io import TMP_MARKER
from softgrain.simulation import Simulation

from ..conftest import DEMO, SMALL

STEPS = 5


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> tuple[Path, Simulation]:
    """A checkpoint of the test-sized §6.1 grain held at nodes (the gap rule) after a few
    steps, and its simulation."""
    path = tmp_path_factory.mktemp("ck") / "checkpoint.h5"
    sim = Simulation(load_scenario(DEMO, [*SMALL, "solver.contact_detection=gap"]))
    assert sim.run(checkpoint=path, stop_after_steps=STEPS) is False
    return path, sim


def rewrite(src: Path, dst: Path, change) -> Path:
    """``dst``: the checkpoint ``src`` with ``change(tree)`` applied, its checksum updated."""
    tree = ckpt.read_tree(src)
    change(tree)
    ckpt.write_tree(dst, tree)
    return dst


def scenario_change(*overrides):
    def change(tree):
        raw = tomllib.loads(tree["scenario"])
        for key, value in overrides:
            *parents, last = key.split(".")
            node = raw
            for p in parents:
                node = node[int(p)] if isinstance(node, list) else node[p]
            node[last] = value
        tree["scenario"] = tomli_w.dumps(raw)

    return change


def error(path) -> str:
    with pytest.raises(CheckpointError) as e:
        Simulation.from_checkpoint(path)
    message = str(e.value)
    assert f"checkpoint {path}" in message, message
    return message


def test_round_trip_restores_the_state_exactly(good):
    path, sim = good
    ck = ckpt.read_checkpoint(path)
    assert ck.step == STEPS and ck.time == sim.model.time and ck.dt == sim.scenario.time.dt
    assert ck.scenario == sim.scenario and ck.last_row_step == STEPS
    restored = Simulation.from_checkpoint(path)
    a, b = sim.model.state(), restored.model.state()
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    assert np.array_equal(restored.initial_positions, sim.initial_positions)
    r, s = restored.row(), sim.row()
    assert r.keys() == s.keys()
    assert all(np.array_equal(r[k], s[k], equal_nan=True) for k in r), "rows differ (NaN counts as equal)"


def test_the_file_documents_itself(good):
    with h5py.File(good[0], "r") as f:
        assert f.attrs["format"] == ckpt.FORMAT and f.attrs["format_version"] == ckpt.FORMAT_VERSION
        assert f.attrs["layout"] == "global" and f.attrs["softgrain_version"]
        assert f["random"].attrs["generator"] == "none" and "no random numbers" in f["random"].attrs["note"]
        assert f["model/contacts"].attrs["fields"].split(",") == list(ckpt.CONTACT_FIELDS)
        assert f["model/F"].shape[1:] == (3, 3)
        assert "[[grain]]" in f["scenario"].asstr()[()]


def test_the_contact_columns_are_those_of_format_version_3():
    """The columns come from the core's contact record (``_native.contact_fields()``); the
    checkpoints of format version 3 hold these, so a change to the record is a new format
    version (and a reader of the older columns)."""
    assert ckpt.FORMAT_VERSION == 3 and ckpt.READS == (1, 2, 3)
    assert ckpt.CONTACT_FIELDS == (
        "alpha", "alpha_node", "beta_kind", "beta", "beta_node", "node_i", "node_j", "normal_x", "normal_y",
        "tangent_x", "tangent_y", "reduced_mass", "friction", "f_n", "f_t", "point", "point_grain",
    )  # fmt: skip


@pytest.fixture(scope="module")
def good_at_points(tmp_path_factory) -> Path:
    """A checkpoint of the test-sized §6.1 grain held at material points by the walls."""
    path = tmp_path_factory.mktemp("ck") / "checkpoint.h5"
    sim = Simulation(load_scenario(DEMO, [*SMALL, "solver.contact_detection=point"]))
    assert sim.run(checkpoint=path, stop_after_steps=STEPS) is False
    return path


def as_version(version: int):
    """The change of a version-3 tree into one of ``version``: fewer contact columns."""
    keep = len(ckpt.CONTACT_FIELDS) - {1: 2, 2: 1}[version]

    def change(tree):
        tree["@format_version"] = version
        tree["model/contacts"] = tree["model/contacts"][:, :keep]
        tree["model/contacts@fields"] = ",".join(ckpt.CONTACT_FIELDS[:keep])

    return change


def test_a_checkpoint_of_format_version_1_continues_as_written(good, tmp_path):
    """Version 1 had no ``point`` column (every contact was at a node): its contacts read
    as node contacts, and the run continues to the state the version-3 checkpoint gives."""
    path, _ = good
    old = rewrite(path, tmp_path / "v1.h5", as_version(1))
    contacts = ckpt.read_checkpoint(old).state["contacts"]
    assert len(contacts) and np.all(contacts[:, -2:] == -1)
    assert np.array_equal(contacts, ckpt.read_checkpoint(path).state["contacts"])
    runs = [Simulation.from_checkpoint(p) for p in (path, old)]
    for sim in runs:
        sim.run(stop_after_steps=3)
    assert [s.model.state()["x"].tobytes() for s in runs] == [runs[0].model.state()["x"].tobytes()] * 2


def test_a_checkpoint_of_format_version_2_continues_as_written(good_at_points, tmp_path):
    """Version 2 had no ``point_grain`` column: its point contacts were the walls', at points
    of α, so they read as α's, and the run continues to the state the version-3 checkpoint
    gives, bit for bit."""
    old = rewrite(good_at_points, tmp_path / "v2.h5", as_version(2))
    contacts = ckpt.read_checkpoint(old).state["contacts"]
    point = contacts[:, ckpt.CONTACT_FIELDS.index("point")]
    assert np.any(point >= 0), "the walls hold the grain at points"
    assert np.array_equal(contacts, ckpt.read_checkpoint(good_at_points).state["contacts"])
    column = contacts[:, ckpt.CONTACT_FIELDS.index("point_grain")]
    assert np.array_equal(column, np.where(point >= 0, contacts[:, ckpt.CONTACT_FIELDS.index("alpha")], -1))
    runs = [Simulation.from_checkpoint(p) for p in (good_at_points, old)]
    for sim in runs:
        sim.run(stop_after_steps=3)
    assert [s.model.state()["x"].tobytes() for s in runs] == [runs[0].model.state()["x"].tobytes()] * 2


def test_a_failed_write_keeps_the_previous_checkpoint(good, tmp_path, monkeypatch):
    path = tmp_path / "checkpoint.h5"
    path.write_bytes(good[0].read_bytes())
    before = path.read_bytes()

    def broken(self, name, **kw):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(h5py.Group, "create_dataset", broken)
    with pytest.raises(OutputError, match="No space left"):
        ckpt.write_checkpoint(path, good[1])
    assert path.read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if TMP_MARKER in p.name]


def test_missing_file_and_directory(tmp_path):
    assert "no such file" in error(tmp_path / "nope.h5")
    assert "is a directory" in error(tmp_path)


RANDOM_BYTES = bytes(np.random.default_rng(1).integers(0, 256, 4096, np.uint8))


@pytest.mark.parametrize("content", [b"", b"\x00" * 10, RANDOM_BYTES], ids=["empty", "zeros", "random"])
def test_not_hdf5(tmp_path, content):
    path = tmp_path / "checkpoint.h5"
    path.write_bytes(content)
    assert "not an HDF5 file" in error(path)


@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.99])
def test_truncated(good, tmp_path, fraction):
    data = good[0].read_bytes()
    path = tmp_path / "checkpoint.h5"
    path.write_bytes(data[: int(len(data) * fraction)])
    message = error(path)
    assert "truncated or corrupt" in message or "not an HDF5 file" in message


def test_a_changed_byte_in_the_data_is_found(good, tmp_path):
    with h5py.File(good[0], "r") as f:
        offset = f["model/x"].id.get_offset()
    data = bytearray(good[0].read_bytes())
    data[offset + 3] ^= 0x10
    path = tmp_path / "checkpoint.h5"
    path.write_bytes(bytes(data))
    assert "checksum mismatch" in error(path)


def test_any_changed_byte_is_an_error_or_harmless(good, tmp_path):
    """A flipped bit anywhere either leaves the content as it was (padding, unused space)
    or gives one CheckpointError; never a wrong state."""
    data = good[0].read_bytes()
    reference = Simulation.from_checkpoint(good[0]).model.state()
    path = tmp_path / "checkpoint.h5"
    for offset in np.linspace(0, len(data) - 1, 97).astype(int):
        changed = bytearray(data)
        changed[offset] ^= 0x04
        path.write_bytes(bytes(changed))
        try:
            state = Simulation.from_checkpoint(path).model.state()
        except CheckpointError as e:
            assert f"checkpoint {path}" in str(e)
        else:
            for k in reference:
                assert np.array_equal(state[k], reference[k]), (offset, k)


def test_an_hdf5_file_that_is_no_checkpoint(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["data"] = np.arange(3)
    assert "not a softgrain checkpoint" in error(path)


def test_another_format_version(good, tmp_path):
    path = rewrite(good[0], tmp_path / "v4.h5", lambda t: t.update({"@format_version": 4}))
    message = error(path)
    assert "format version 4" in message and "reads format versions 1, 2, 3 only" in message


def test_a_missing_entry(good, tmp_path):
    path = rewrite(good[0], tmp_path / "part.h5", lambda t: t.pop("model/v"))
    assert "'model/v' is missing" in error(path)


def test_a_wrong_shape(good, tmp_path):
    path = rewrite(good[0], tmp_path / "shape.h5", lambda t: t.update({"model/x": t["model/x"][:-1]}))
    assert "'model/x' has shape" in error(path)


def test_an_invalid_scenario(good, tmp_path):
    path = rewrite(good[0], tmp_path / "bad.h5", scenario_change(("material.0.mu", -1.0)))
    message = error(path)
    assert "its scenario is not valid" in message and "material[0].mu" in message


def test_dt_not_that_of_the_scenario(good, tmp_path):
    path = rewrite(good[0], tmp_path / "dt.h5", scenario_change(("time.dt", 2e-6)))
    assert "dt = 1e-06 s differs from its scenario's time.dt = 2e-06 s" in error(path)


@pytest.mark.parametrize(
    "change, expected",
    [
        (
            (("discretisation.cell_size", 1e-3),),
            r"grain\[0\] has \d+ material points in the checkpoint, \d+ from the scenario",
        ),
        ((("grain.0.center", [1e-6, 0.01]),), r"the initial positions of grain\[0\]'s points differ, by up to 1e-06 m"),
        ((("material.0.density", 1000.0),), r"the masses of grain\[0\]'s points differ"),
    ],
    ids=["cell_size", "center", "density"],
)
def test_a_scenario_that_builds_another_model(good, tmp_path, change, expected):
    path = rewrite(good[0], tmp_path / "other.h5", scenario_change(*change))
    message = error(path)
    assert "does not match the model its scenario builds" in message
    assert re.search(expected, message), message


def test_another_number_of_grains(good, tmp_path):
    def two_grains(tree):
        raw = tomllib.loads(tree["scenario"])
        raw["grain"][0]["diameter"] = 0.009
        raw["grain"][0]["center"] = [-0.005, 0.005]
        raw["grain"].append({**raw["grain"][0], "center": [0.005, 0.005]})
        tree["scenario"] = tomli_w.dumps(raw)

    path = rewrite(good[0], tmp_path / "two.h5", two_grains)
    assert "the checkpoint holds 1 grain, the scenario builds 2 grains" in error(path)


@pytest.mark.parametrize(
    "edits, expected",
    [
        ({"beta_kind": 2.0}, "corrupt contact record: row 0 has beta_kind = 2"),
        ({"alpha_node": 0.5}, "corrupt contact record: row 0 has alpha_node = 0.5"),
        ({"beta_node": 3.0}, "corrupt contact record: row 0 has beta_node = 3"),  # a wall's contact with a node
        ({"f_n": np.nan}, "corrupt contact record: row 0 has f_n = NaN"),
        ({"beta": 7.0}, "the checkpoint's contacts name grains, walls or points the scenario does not have"),
        ({"point": 1e6, "point_grain": 0.0},
         "the checkpoint's contacts name grains, walls or points the scenario does not have"),
        ({"point": -0.5, "point_grain": 0.0}, "corrupt contact record: row 0 has point = -0.5"),
        ({"point": 3.0}, "corrupt contact record: row 0 has point_grain = -1"),  # a point without its grain
        ({"point": 3.0, "point_grain": 1.0}, "corrupt contact record: row 0 has point_grain = 1"),  # not α's
    ],
    ids=["beta_kind", "alpha_node", "beta_node", "f_n", "wall", "point", "point_not_whole", "point_without_grain",
         "point_of_another_grain"],
)  # fmt: skip
def test_a_corrupt_contact_record(good, tmp_path, edits, expected):
    """The checkpoint's contacts (one, with the bottom wall) edited, its checksum updated."""

    def corrupt(tree):
        for column, value in edits.items():
            tree["model/contacts"][0, ckpt.CONTACT_FIELDS.index(column)] = value

    path = rewrite(good[0], tmp_path / "contacts.h5", corrupt)
    message = error(path)
    assert "does not match the model its scenario builds" in message and expected in message, message


# --------------------------------------------------------------------------- the command line
def test_cli_bad_checkpoint_is_one_line_exit_2(tmp_path, capsys):
    path = tmp_path / "checkpoint.h5"
    path.write_bytes(b"not a checkpoint at all")
    assert main(["run", "--restart", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"softgrain: checkpoint {path}: not an HDF5 file") and err.count("\n") == 1
    assert path.read_bytes() == b"not a checkpoint at all"


@pytest.mark.parametrize(
    "extra, what",
    [(["--set", "time.dt=1e-7"], "--set"), (["--threads", "2"], "--threads"), (["--overwrite"], "--overwrite"),
     ([str(DEMO)], "a scenario file")],  # fmt: skip
)
def test_cli_restart_refuses_changes(good, capsys, extra, what):
    assert main(["run", "--restart", str(good[0]), *extra]) == 2
    err = capsys.readouterr().err
    assert "--restart continues the run of the checkpoint" in err and what in err


def test_cli_needs_a_scenario_or_a_checkpoint(capsys, tmp_path):
    assert main(["run", "-o", str(tmp_path / "out")]) == 2
    assert "--restart CHECKPOINT" in capsys.readouterr().err
    assert main(["run", str(DEMO)]) == 2
    assert "-o OUT" in capsys.readouterr().err


def test_cli_restart_refuses_the_directory_of_another_run(good, tmp_path, capsys):
    other = tmp_path / "other"
    other.mkdir()
    (other / "scenario.toml").write_text(load_scenario(DEMO, [*SMALL, "time.dt=2e-6"]).to_toml())
    (other / "series.csv").write_text("step\n0\n")
    assert main(["run", "--restart", str(good[0]), "-o", str(other)]) == 2
    err = capsys.readouterr().err
    assert "holds the outputs of another run" in err and "time.dt" in err
    assert (other / "series.csv").read_text() == "step\n0\n"
    assert main(["run", "--restart", str(good[0]), "-o", str(tmp_path)]) == 2  # not a run directory
    assert "holds no scenario.toml" in capsys.readouterr().err


def test_cli_restart_in_a_run_whose_scenario_was_edited_says_so(good, tmp_path, capsys):
    """Issue 14: the run's own directory, its scenario.toml edited, was called "the outputs
    of another run", with the advice to continue "in the run's own directory", which it is."""
    run = tmp_path / "run"
    run.mkdir()
    checkpoint = run / "checkpoint.h5"
    checkpoint.write_bytes(good[0].read_bytes())
    (run / "scenario.toml").write_text(load_scenario(DEMO, [*SMALL, "time.dt=2e-6"]).to_toml())
    before = (run / "scenario.toml").read_bytes()
    assert main(["run", "--restart", str(checkpoint)]) == 2
    err = capsys.readouterr().err
    assert f"the scenario.toml of the run of {checkpoint} was changed since the run wrote it (first at time.dt)" in err
    assert "another run" not in err and "put that scenario.toml back" in err
    assert (run / "scenario.toml").read_bytes() == before and sorted(p.name for p in run.iterdir()) == [
        "checkpoint.h5", "scenario.toml"]  # fmt: skip


def test_every_entry_is_documented_in_docs_outputs(good):
    readme = (Path(__file__).resolve().parents[2] / "docs" / "outputs.md").read_text()
    section = readme[readme.index("Content of `checkpoint.h5`") :]
    for key in ckpt.read_tree(good[0]):
        path, _, attr = key.partition("@")
        if path.startswith("observers/"):
            assert "`/observers/<name>`" in section
            assert f"`{path.removeprefix('observers/')}@{attr}`" in section or attr == "observer", key
            continue
        if not attr:
            assert f"`/{path}`" in section, key
        else:
            assert f"`/{key}`" in section or (f"`/{path}" in section and f"`@{attr}`" in section), key
