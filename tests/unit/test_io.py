"""softgrain.io: atomic writes, CSV series, VTU/PVD frames, the output directory."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from softgrain import io as sio
from softgrain.errors import OutputError


def _no_temp_files(directory):
    return [p.name for p in directory.iterdir() if sio.TMP_MARKER in p.name] == []


# --------------------------------------------------------------------------- atomic writes
def test_atomic_write_round_trip(tmp_path):
    sio.atomic_write_bytes(tmp_path / "a.bin", b"\x00\x01binary")
    sio.atomic_write_text(tmp_path / "a.txt", "héllo\n")
    assert (tmp_path / "a.bin").read_bytes() == b"\x00\x01binary"
    assert (tmp_path / "a.txt").read_text(encoding="utf-8") == "héllo\n"
    sio.atomic_write_text(tmp_path / "a.txt", "replaced")
    assert (tmp_path / "a.txt").read_text() == "replaced"
    assert _no_temp_files(tmp_path)


def test_atomic_write_respects_umask(tmp_path):
    sio.atomic_write_text(tmp_path / "m.txt", "x")
    assert (tmp_path / "m.txt").stat().st_mode & 0o777 == 0o666 & ~sio._UMASK


def test_failed_replace_keeps_old_file_and_no_temp(tmp_path, monkeypatch):
    target = tmp_path / "series.csv"
    target.write_text("old content")

    def boom(src, dst):
        raise OSError("disk on fire")

    monkeypatch.setattr(sio.os, "replace", boom)
    with pytest.raises(OSError, match="disk on fire"):
        sio.atomic_write_text(target, "new content")
    assert target.read_text() == "old content"
    assert _no_temp_files(tmp_path)


def test_failure_while_writing_keeps_old_file_and_no_temp(tmp_path, monkeypatch):
    target = tmp_path / "f.vtu"
    target.write_text("old frame")

    def half_write(path, mesh, file_format):
        with open(path, "wb") as f:
            f.write(b"<VTKFile trunc")
        raise RuntimeError("killed mid-write")

    import meshio

    monkeypatch.setattr(meshio, "write", half_write)
    with pytest.raises(RuntimeError, match="mid-write"):
        sio.write_points_vtu(target, np.zeros((3, 2)), {})
    assert target.read_text() == "old frame"
    assert _no_temp_files(tmp_path)


# --------------------------------------------------------------------------- series
def test_series_exact_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    floats = np.concatenate([rng.standard_normal(50) * 10.0 ** rng.integers(-300, 300, 50),
                             [0.1, 1.0, -0.0, 1e16, 5e-324, np.inf, 1 / 3]])
    path = tmp_path / "series.csv"
    with sio.SeriesWriter(path, ["step", "time", "flag"]) as w:
        for k, x in enumerate(floats):
            w.append({"step": k, "time": float(x), "flag": np.int64(-k)})
    s = sio.read_series(path)
    assert list(s) == ["step", "time", "flag"]
    assert s["step"].dtype == np.int64 and s["flag"].dtype == np.int64
    assert s["time"].dtype == np.float64
    np.testing.assert_array_equal(s["step"], np.arange(len(floats)))
    np.testing.assert_array_equal(s["flag"], -np.arange(len(floats)))
    assert s["time"].tobytes() == floats.tobytes()  # bit-for-bit, incl. -0.0


def test_integral_float_column_stays_float(tmp_path):
    path = tmp_path / "s.csv"
    with sio.SeriesWriter(path, ["x"]) as w:
        w.append({"x": 1.0})
        w.append({"x": 2.0})
    assert sio.read_series(path)["x"].dtype == np.float64


def test_series_nan_round_trip(tmp_path):
    path = tmp_path / "s.csv"
    with sio.SeriesWriter(path, ["x"]) as w:
        w.append({"x": float("nan")})
    assert np.isnan(sio.read_series(path)["x"][0])


def test_series_row_key_mismatch_names_keys(tmp_path):
    w = sio.SeriesWriter(tmp_path / "s.csv", ["step", "time"])
    with pytest.raises(ValueError, match=r"missing \['time'\].*unexpected \['tme'\]"):
        w.append({"step": 1, "tme": 0.1})
    with pytest.raises(TypeError):
        w.append({"step": 1, "time": "soon"})


def test_series_header_written_at_once_and_autoflush(tmp_path):
    path = tmp_path / "s.csv"
    w = sio.SeriesWriter(path, ["a"], flush_seconds=3600.0)
    assert path.read_text() == "a\n"
    w.append({"a": 1})
    assert path.read_text() == "a\n"  # not yet flushed
    w.flush_seconds = 0.0
    w.append({"a": 2})  # time is up: flushes with this row
    assert path.read_text() == "a\n1\n2\n"


def test_series_open_existing_continues(tmp_path):
    path = tmp_path / "s.csv"
    with sio.SeriesWriter(path, ["step", "t"]) as w:
        for k in range(3):
            w.append({"step": k, "t": 0.1 * k})
    w = sio.SeriesWriter.open_existing(path)
    assert w.columns == ["step", "t"] and len(w) == 3
    w.drop_rows_after("t", 0.15)
    w.append({"step": 2, "t": 0.2})
    w.close()
    s = sio.read_series(path)
    np.testing.assert_array_equal(s["step"], [0, 1, 2])
    np.testing.assert_array_equal(s["t"], [0.0, 0.1, 0.2])


def test_read_series_errors(tmp_path):
    with pytest.raises(OutputError, match="cannot read"):
        sio.read_series(tmp_path / "nope.csv")
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n3\n")
    with pytest.raises(OutputError, match="line 3"):
        sio.read_series(tmp_path / "bad.csv")
    (tmp_path / "empty.csv").write_text("a,b\n")
    assert sio.read_series(tmp_path / "empty.csv")["a"].shape == (0,)


def test_a_torn_or_binary_series_is_refused(tmp_path):
    """Issue 14: a series cut in the middle of a number (1.25 read as 1.2) was analysed and
    drawn without a word, and a binary file was a UnicodeDecodeError traceback. softgrain ends
    every row with a line break, so a last line without one is a torn row."""
    (tmp_path / "torn.csv").write_text("step,x\n1,2.5\n2,1.2")
    with pytest.raises(OutputError, match="line 3: cut short"):
        sio.read_series(tmp_path / "torn.csv")
    (tmp_path / "binary.csv").write_bytes(b"step,x\n\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(OutputError, match="is not UTF-8 text"):
        sio.read_series(tmp_path / "binary.csv")


@pytest.mark.parametrize("row", ["2,x1.25", "step,x"], ids=["a letter", "the header again"])
def test_a_series_with_a_cell_that_is_not_a_number_names_its_line(tmp_path, row):
    """Issue 14 (the hostile reading): a cell that is not a number gave "column 'x': could not convert
    string to float: 'x1.25'", without its line or what a series holds."""
    (tmp_path / "edited.csv").write_text(f"step,x\n1,2.5\n{row}\n3,1.0\n")
    bad = row.split(",")[0 if row.startswith("step") else 1]
    column = "step" if row.startswith("step") else "x"
    with pytest.raises(OutputError) as info:
        sio.read_series(tmp_path / "edited.csv")
    assert str(info.value) == (f"time series {tmp_path / 'edited.csv'}, line 3, column {column!r}: {bad!r} is not a "
                               f"number, as every value of a series is (was the file edited?)")  # fmt: skip


def test_table_csv_round_trip(tmp_path):
    import csv

    path = tmp_path / "t.csv"
    sio.write_table_csv(path, ["step", "name", "f"], [[3, "bottom", 0.1], [3, "", 1.0]])
    assert path.read_text() == "step,name,f\n3,bottom,0.1\n3,,1.0\n"
    assert list(csv.DictReader(path.open()))[1] == {"step": "3", "name": "", "f": "1.0"}
    sio.write_table_csv(path, ["a"], [])
    assert path.read_text() == "a\n" and _no_temp_files(tmp_path)


@pytest.mark.parametrize("row", [[1, "a,b"], [1, 'say "x"'], [1]])
def test_table_csv_rejects_bad_rows(tmp_path, row):
    with pytest.raises(ValueError):
        sio.write_table_csv(tmp_path / "t.csv", ["step", "name"], [row])
    assert not (tmp_path / "t.csv").exists()


# --------------------------------------------------------------------------- VTU / PVD
def _read_vtu_with_vtk(path):
    vtk = pytest.importorskip("vtk")
    from vtk.util.numpy_support import vtk_to_numpy

    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    grid = reader.GetOutput()
    pd = grid.GetPointData()
    arrays = {}
    for i in range(pd.GetNumberOfArrays()):
        a = pd.GetArray(i)
        arrays[a.GetName()] = (a.GetNumberOfComponents(), vtk_to_numpy(a))
    points = vtk_to_numpy(grid.GetPoints().GetData())
    cell_types = {grid.GetCellType(i) for i in range(grid.GetNumberOfCells())}
    return grid.GetNumberOfPoints(), grid.GetNumberOfCells(), cell_types, points, arrays


def test_pvd_and_vtu_read_back_by_vtk(tmp_path):
    vtk = pytest.importorskip("vtk")
    rng = np.random.default_rng(1)
    (tmp_path / "frames").mkdir()
    pvd = sio.PvdSeries(tmp_path / "points.pvd")
    written = {}
    for k, n in enumerate([5, 8]):
        pts = rng.random((n, 2))
        data = {
            "mass": rng.random(n),
            "velocity": rng.random((n, 2)),
            "F": rng.random((n, 2, 2)),
            "sigma3": rng.random((n, 3, 3)),
            "grain": np.arange(n, dtype=np.int32),
        }
        vtu = tmp_path / "frames" / f"frame_{k:06d}.vtu"
        sio.write_points_vtu(vtu, pts, data)
        pvd.add(0.5e-3 * k, vtu)
        written[f"frames/frame_{k:06d}.vtu"] = (0.5e-3 * k, pts, data)
    assert _no_temp_files(tmp_path) and _no_temp_files(tmp_path / "frames")

    root = ET.parse(tmp_path / "points.pvd").getroot()
    assert root.get("type") == "Collection"
    datasets = root.findall("./Collection/DataSet")
    assert [d.get("file") for d in datasets] == list(written)
    for ds in datasets:
        t, pts, data = written[ds.get("file")]
        assert float(ds.get("timestep")) == t
        n, ncells, types, points, arrays = _read_vtu_with_vtk(tmp_path / ds.get("file"))
        assert n == len(pts) and ncells == len(pts) and types == {vtk.VTK_VERTEX}
        np.testing.assert_array_equal(points[:, :2], pts)
        np.testing.assert_array_equal(points[:, 2], 0.0)
        assert set(arrays) == set(data)
        nc, a = arrays["mass"]
        assert nc == 1
        np.testing.assert_array_equal(a, data["mass"])
        nc, a = arrays["velocity"]
        assert nc == 3
        np.testing.assert_array_equal(a[:, :2], data["velocity"])
        np.testing.assert_array_equal(a[:, 2], 0.0)
        nc, a = arrays["F"]
        expected = np.zeros((n, 3, 3))
        expected[:, :2, :2] = data["F"]
        assert nc == 9
        np.testing.assert_array_equal(a, expected.reshape(n, 9))  # row-major
        nc, a = arrays["sigma3"]
        assert nc == 9
        np.testing.assert_array_equal(a, data["sigma3"].reshape(n, 9))
        nc, a = arrays["grain"]
        assert nc == 1
        np.testing.assert_array_equal(a, data["grain"])


def test_pvd_open_existing_and_add(tmp_path):
    pvd = sio.PvdSeries(tmp_path / "p.pvd")
    for k in range(3):
        sio.write_points_vtu(tmp_path / f"f{k}.vtu", np.zeros((1, 2)), {})
        pvd.add(float(k), tmp_path / f"f{k}.vtu")
    again = sio.PvdSeries.open_existing(tmp_path / "p.pvd")
    assert again.entries == [(0.0, "f0.vtu"), (1.0, "f1.vtu"), (2.0, "f2.vtu")]
    again.add(2.5, tmp_path / "f2.vtu")
    assert sio.PvdSeries.open_existing(tmp_path / "p.pvd").entries == [
        (0.0, "f0.vtu"), (1.0, "f1.vtu"), (2.0, "f2.vtu"), (2.5, "f2.vtu")]


def test_vtu_rejects_bad_shapes(tmp_path):
    with pytest.raises(ValueError, match="points"):
        sio.write_points_vtu(tmp_path / "x.vtu", np.zeros((3, 3)), {})
    with pytest.raises(ValueError, match="'m'"):
        sio.write_points_vtu(tmp_path / "x.vtu", np.zeros((3, 2)), {"m": np.zeros(4)})


# --------------------------------------------------------------------------- output dir
def test_prepare_output_dir_new_and_empty(tmp_path):
    assert sio.prepare_output_dir(tmp_path / "a" / "b", overwrite=False).is_dir()
    (tmp_path / "empty").mkdir()
    assert sio.prepare_output_dir(tmp_path / "empty", overwrite=False) == tmp_path / "empty"


def test_prepare_output_dir_refuses_non_empty(tmp_path):
    (tmp_path / "series.csv").write_text("a\n")
    with pytest.raises(OutputError, match=r"already exists.*--overwrite.*another path"):
        sio.prepare_output_dir(tmp_path, overwrite=False)
    assert (tmp_path / "series.csv").exists()


def test_prepare_output_dir_overwrite_removes_only_own_outputs(tmp_path):
    own = ["series.csv", "scenario.toml", "points.pvd", "checkpoint.h5",
           "checkpoint_0003.h5", "fig7_force_displacement.png", f".series.csv{sio.TMP_MARKER}x.tmp"]  # fmt: skip
    for name in own:
        (tmp_path / name).write_text("x")
    (tmp_path / "frames").mkdir()
    (tmp_path / "frames" / "points_00000000.vtu").write_text("x")
    (tmp_path / "frames" / f".points_00000100.vtu{sio.TMP_MARKER}x.tmp").write_text("x")
    (tmp_path / "contacts").mkdir()
    (tmp_path / "contacts" / "contacts_00000000.csv").write_text("x")
    (tmp_path / "contacts" / "contacts_123456789.csv").write_text("x")
    user = ["notes.txt", "data.h5", "series.csv.bak", "mesh.vtu"]
    for name in user:
        (tmp_path / name).write_text("mine")
    (tmp_path / "mydir").mkdir()
    (tmp_path / "mydir" / "x.vtu").write_text("mine")
    assert sio.prepare_output_dir(tmp_path, overwrite=True) == tmp_path
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(user + ["mydir"])
    assert (tmp_path / "mydir" / "x.vtu").exists()


def test_overwrite_keeps_the_users_files_in_frames_and_contacts(tmp_path):
    """Issue 14: --overwrite deleted frames/notes.txt and contacts/my_analysis.py with the
    directories. Only the files softgrain names there go, and a directory only when empty."""
    for d, own, mine in (("frames", "points_00000200.vtu", ["notes.txt", "points_mine.vtu"]),
                         ("contacts", "contacts_00000200.csv", ["my_analysis.py", "contacts_x.csv"])):  # fmt: skip
        (tmp_path / d).mkdir()
        (tmp_path / d / own).write_text("x")
        for name in mine:
            (tmp_path / d / name).write_text("mine")
    sio.prepare_output_dir(tmp_path, overwrite=True)
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == ["notes.txt", "points_mine.vtu"]
    assert sorted(p.name for p in (tmp_path / "contacts").iterdir()) == ["contacts_x.csv", "my_analysis.py"]
    assert (tmp_path / "contacts" / "my_analysis.py").read_text() == "mine"


def _sleeper():
    """A process that runs until killed: a live pid for a lock file."""
    return subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])


def test_a_held_output_dir_is_refused_and_released(tmp_path):
    out = tmp_path / "run"
    lock = sio.hold_output_dir(out)
    pid, host = (tmp_path / "run" / sio.LOCK).read_text().split()
    assert (int(pid), host) == (os.getpid(), socket.gethostname())
    with pytest.raises(OutputError, match=rf"in use by another softgrain run \(process {pid} on {host}.*remove"):
        sio.hold_output_dir(out)
    lock.release()
    assert not out.exists(), "the lock made the directory and leaves nothing behind"
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine")
    sio.hold_output_dir(tmp_path / "mine").release()
    assert [p.name for p in (tmp_path / "mine").iterdir()] == ["notes.txt"]


def test_a_stale_lock_is_taken_over_and_a_live_or_foreign_one_is_not(tmp_path):
    sleeper = _sleeper()
    try:
        (tmp_path / sio.LOCK).write_text(f"{sleeper.pid} {socket.gethostname()}\n")
        with pytest.raises(OutputError, match=f"process {sleeper.pid}"):
            sio.hold_output_dir(tmp_path)
    finally:
        sleeper.kill()
        sleeper.wait()
    # The same pid, now gone: a killed run's lock, taken over.
    lock = sio.hold_output_dir(tmp_path)
    assert (tmp_path / sio.LOCK).read_text().split()[0] == str(os.getpid())
    lock.release()
    # Another host's run cannot be checked from here: refused, and its lock stays.
    (tmp_path / sio.LOCK).write_text("1 another-host\n")
    with pytest.raises(OutputError, match=r"process 1 on another-host.*if no run is using it, remove"):
        sio.hold_output_dir(tmp_path)
    assert (tmp_path / sio.LOCK).read_text() == "1 another-host\n"


def test_prepare_output_dir_parent_is_a_file(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match=r"file/out.*Not a directory"):
        sio.prepare_output_dir(tmp_path / "file" / "out", overwrite=False)
    with pytest.raises(OutputError, match="not a directory"):
        sio.prepare_output_dir(tmp_path / "file", overwrite=True)


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root ignores permissions")
def test_prepare_output_dir_not_writable(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputError, match=r"locked.*Permission denied"):
            sio.prepare_output_dir(locked / "out", overwrite=False)
        with pytest.raises(OutputError, match=r"locked.*Permission denied"):
            sio.prepare_output_dir(locked, overwrite=False)
    finally:
        locked.chmod(0o700)


def test_prepare_output_dir_unwritable_reports_os_reason(tmp_path, monkeypatch):
    """The same check where permissions cannot be tested (root): the probe write fails."""

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(sio.tempfile, "TemporaryFile", denied)
    with pytest.raises(OutputError, match=r"cannot create or write output directory .*out: Permission denied"):
        sio.prepare_output_dir(tmp_path / "out", overwrite=False)


def test_a_collection_entry_whose_timestep_is_not_a_number_is_an_output_error(tmp_path):
    """Issue 14 (the hostile reading): a points.pvd edited to hold timestep="abc" was a ValueError
    traceback on restart."""
    pvd = sio.PvdSeries(tmp_path / "points.pvd")
    pvd.add(0.0, tmp_path / "frames" / "points_00000000.vtu")
    pvd.write()
    text = (tmp_path / "points.pvd").read_text()
    (tmp_path / "points.pvd").write_text(text.replace('timestep="0.0"', 'timestep="abc"'))
    with pytest.raises(OutputError, match="the DataSet of 'frames/points_00000000.vtu' has timestep='abc', not a num"):
        sio.PvdSeries.open_existing(tmp_path / "points.pvd")
