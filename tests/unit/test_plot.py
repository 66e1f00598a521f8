"""softgrain.plot: Fig. 7 / Fig. 9 and the compaction Figs. 10–15 from synthetic run directories."""

from __future__ import annotations

import logging

import matplotlib.image
import numpy as np
import pytest

from softgrain import plot, reference
from softgrain.errors import OutputError
from softgrain.io import SeriesWriter

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
COLUMNS = ["step", "time", "top_wall_displacement", "top_wall_force_y",
           "bottom_wall_force_y", "gamma_yy_mean", "S_yy_mean"]


def _scenario(model, lam, mu=1.5e6, diameter=0.02):
    return f"""
[[material]]
name = "rubber"
model = "{model}"
lambda = {lam}
mu = {mu}
density = 990

[[grain]]
center = [0.0, 0.0]
diameter = {diameter}
material = "rubber"
"""


def _make_run(path, model, lam, columns=COLUMNS, gap=1e-4, mu=1.5e6, diameter=0.02):
    """A run whose plates approach at 0.5 m/s and touch after ``gap`` (m) of top-wall travel,
    with the paper's line eq. (19) as the force once touching."""
    path.mkdir()
    (path / "scenario.toml").write_text(_scenario(model, lam, mu, diameter))
    es = reference.e_star(lam, mu)
    with SeriesWriter(path / "series.csv", columns) as w:
        for k in range(50):
            travel = 5e-5 * k
            d = max(travel - gap, 0.0) / 2
            force = np.pi / 4 * es * d + (1.0 if travel >= gap else 0.0)
            row = {"step": k, "time": 1e-4 * k, "top_wall_displacement": travel,
                   "top_wall_force_y": force, "bottom_wall_force_y": -force,
                   "gamma_yy_mean": -travel / diameter, "S_yy_mean": -es * travel / diameter}
            w.append({c: row[c] for c in columns})
    return path


def _assert_png(path):
    assert path.read_bytes()[:8] == PNG_MAGIC
    img = matplotlib.image.imread(path)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100 and img.shape[2] in (3, 4)


def test_plot_runs_writes_both_figures(tmp_path):
    a = _make_run(tmp_path / "svk", "saint_venant_kirchhoff", 100e6)
    b = _make_run(tmp_path / "nh", "neo_hookean", 3e6, gap=2e-4)
    written = plot.plot_runs([a, b])
    assert written == [a / plot.FIG7, a / plot.FIG9]
    for p in written:
        _assert_png(p)
    assert not (b / plot.FIG7).exists()


def test_plot_runs_to_other_dir(tmp_path):
    a = _make_run(tmp_path / "run", "linear_elastic", 100e6)
    written = plot.plot_runs([a], out=tmp_path / "figs" / "new")
    assert [p.name for p in written] == [plot.FIG7, plot.FIG9]
    for p in written:
        _assert_png(p)


def test_plot_runs_skips_figure_without_columns(tmp_path, caplog):
    cols = ["step", "time", "top_wall_displacement", "top_wall_force_y", "bottom_wall_force_y"]
    a = _make_run(tmp_path / "a", "neo_hookean", 0.0, columns=cols)
    with caplog.at_level(logging.WARNING, logger="softgrain.plot"):
        written = plot.plot_runs([a])
    assert written == [a / plot.FIG7]
    assert "fig9_stress_strain.png skipped" in caplog.text and "S_yy_mean" in caplog.text


def test_plot_runs_missing_series_or_scenario(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(OutputError, match=r"empty has no series\.csv"):
        plot.plot_runs([tmp_path / "empty"])
    a = _make_run(tmp_path / "a", "neo_hookean", 3e6)
    (a / "scenario.toml").unlink()
    with pytest.raises(OutputError, match="scenario.toml"):
        plot.plot_runs([a])
    (a / "scenario.toml").write_text('[[material]]\nname = "x"\n')
    with pytest.raises(OutputError, match="diameter"):
        plot.plot_runs([a])
    with pytest.raises(OutputError):
        plot.plot_runs([])


# --------------------------------------------------------------------------- compaction (Figs. 10–15)
def test_compaction_figures_for_two_overlaid_runs(tmp_path):
    from tests.unit.test_analysis import make_compaction_run

    a = make_compaction_run(tmp_path / "nh_lambda3", 3e6)
    b = make_compaction_run(tmp_path / "nh_lambda100", 100e6)
    written = plot.plot_compaction([a, b], tmp_path / "figs")
    assert [p.name for p in written] == list(plot.COMPACTION_FIGURES) == [
        "fig10_snapshots.png", "fig11_strain.png", "fig12_coordination.png",
        "fig13_stress.png", "fig14_gamma_eq.png", "fig15_jacobian.png",
    ]  # fmt: skip
    for p in written:
        assert p.parent == tmp_path / "figs" and p.stat().st_size > 0
        _assert_png(p)
    assert not list((tmp_path / "figs").glob(".*sgtmp*"))
    # J colouring and the frame nearest a packing fraction
    again = plot.plot_compaction([a], tmp_path / "j", snapshot_field="J", snapshot_phi=0.77,
                                 include_initial=False)
    assert (tmp_path / "j" / plot.FIG10) in again
    with pytest.raises(ValueError, match="snapshot field"):
        plot.plot_compaction([a], tmp_path / "bad", snapshot_field="velocity")


def test_plot_runs_picks_compaction_figures_and_writes_analysis(tmp_path):
    from tests.unit.test_analysis import make_compaction_run

    a = make_compaction_run(tmp_path / "a", 0.0)
    b = make_compaction_run(tmp_path / "b", 3e6, frames=False)
    written = plot.plot_runs([a, b])
    names = [p.name for p in written]
    assert names[:6] == list(plot.COMPACTION_FIGURES)
    assert plot.FIG7 not in names and plot.FIG9 not in names
    assert a / "analysis.json" in written and b / "analysis.json" in written
    for p in written:
        if p.suffix == ".png":
            assert p.parent == a
            _assert_png(p)


def test_compaction_figures_skip_what_a_run_cannot_feed(tmp_path, caplog):
    from tests.unit.test_analysis import make_compaction_run

    loose = make_compaction_run(tmp_path / "loose", 3e6, jams=False, frames=False)
    with caplog.at_level(logging.WARNING, logger="softgrain.plot"):
        written = plot.plot_compaction([loose], tmp_path / "figs")
    names = {p.name for p in written}
    # no frames: no Fig. 10; never jammed: no eq. 21 fit, so no Fig. 12; the rest is drawn
    assert names == {plot.FIG11, plot.FIG13, plot.FIG14, plot.FIG15}
    assert "fig10_snapshots.png skipped" in caplog.text and "fig12_coordination.png skipped" in caplog.text


def test_mixed_single_grain_and_compaction_runs(tmp_path):
    from tests.unit.test_analysis import make_compaction_run

    single = _make_run(tmp_path / "single", "neo_hookean", 3e6)
    comp = make_compaction_run(tmp_path / "comp", 3e6, frames=False)
    written = plot.plot_runs([single, comp], out=tmp_path / "figs")
    names = [p.name for p in written]
    assert names[:2] == [plot.FIG7, plot.FIG9] and plot.FIG13 in names
    assert comp / "analysis.json" in written


def test_read_points_frame_roundtrip(tmp_path):
    from tests.unit.test_analysis import write_frame

    write_frame(tmp_path / "f.vtu", 0.1)
    x, data = plot.read_points_frame(tmp_path / "f.vtu")
    assert x.shape[1] == 2 and {"grain_id", "J", "gamma_eq"} <= set(data)
    assert len(data["J"]) == len(x)
    with pytest.raises(OutputError):
        plot.read_points_frame(tmp_path / "missing.vtu")


def test_a_figure_path_held_by_a_directory_is_one_line_exit_2(tmp_path, capsys):
    """Issue 14 (the hostile reading): a directory named fig7_force_displacement.png in the run
    directory was an IsADirectoryError traceback, exit 1. Now one line naming the figure; the
    directory and what it holds stay."""
    from softgrain.cli import main

    a = _make_run(tmp_path / "run", "neo_hookean", 3e6)
    (a / plot.FIG7).mkdir()
    (a / plot.FIG7 / "mine.txt").write_text("mine")
    assert main(["plot", str(a)]) == 2
    err = capsys.readouterr().err
    assert err == f"softgrain: cannot write figure {a / plot.FIG7}: Is a directory\n", err
    assert (a / plot.FIG7 / "mine.txt").read_text() == "mine"
    assert not list(a.glob(".*sgtmp*"))
