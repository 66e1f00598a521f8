"""The paper's figures from run directories (each: ``series.csv`` + ``scenario.toml``, read by
:class:`softgrain.rundir.RunDir`, the reader :mod:`softgrain.analysis` shares).

Single-grain runs (§6.1), :mod:`softgrain.plot.single_grain`:

* ``fig7_force_displacement.png`` — paper Fig. 7: the plates' force against the
  displacement of the grain centre, dimensionless (F/(E* D) against d/D) so that
  runs of different moduli overlay, with the paper's line eq. (19) and the
  classical solution (:mod:`softgrain.reference`); d and F from the series by
  :func:`softgrain.measures.force_displacement`.
* ``fig9_stress_strain.png`` — paper Fig. 9: mean S_yy against mean γ_yy.

Compaction runs (§6.2; a run is one when its series has a ``phi`` column with a
finite value), overlaid with a legend by λ (:func:`plot_compaction`), the fitted
numbers from :mod:`softgrain.analysis`, :mod:`softgrain.plot.compaction`:

* ``fig10_snapshots.png`` — Fig. 10: the material points of the first run's
  first frame and of each run's last frame (or the frame nearest a chosen Φ),
  coloured by γ_eq (or J);
* ``fig11_strain.png`` — Fig. 11: ε = ln(h/h_i) and ln(V_S/V_Si) against Φ
  (with eq. 20, ln(Φ/Φ_i) + ε, dotted);
* ``fig12_coordination.png`` — Fig. 12: (Z − Z0)/(Z1 − Z0) against
  (Φ − Φ0)/(Φ1 − Φ0) with the fitted power law eq. (21);
* ``fig13_stress.png`` — Fig. 13: σ/M_p against Φ with the fitted eq. (23);
* ``fig14_gamma_eq.png``, ``fig15_jacobian.png`` — Figs. 14–15: standard
  deviation and excess kurtosis of γ_eq and of J against Φ.

:func:`plot_runs` (the ``softgrain plot`` command) picks the figures by the kind
of each run and, for compaction runs, also writes each run's ``analysis.json``.

This package keeps every public name of the two (and
:func:`softgrain.measures.force_displacement`, :func:`softgrain.rundir.read_points_frame`).
Matplotlib is used through :class:`matplotlib.figure.Figure` and the Agg canvas
only (no pyplot, nothing is shown); PNGs are written atomically.
"""

from __future__ import annotations

from pathlib import Path

from softgrain import analysis
from softgrain.errors import OutputError
from softgrain.measures import force_displacement
from softgrain.plot._common import log, make_dir
from softgrain.plot.compaction import (
    COMPACTION_FIGURES,
    FIG10,
    FIG11,
    FIG11_COLUMNS,
    FIG12,
    FIG13,
    FIG14,
    FIG14_COLUMNS,
    FIG15,
    FIG15_COLUMNS,
    SNAPSHOT_FIELDS,
    CompactionRun,
    compaction_run,
    is_compaction,
    load_compaction_run,
    plot_compaction,
    plot_opened,
)
from softgrain.plot.single_grain import (
    FIG7,
    FIG7_COLUMNS,
    FIG9,
    FIG9_COLUMNS,
    Run,
    fig7,
    fig9,
    load_run,
    single_grain_run,
)
from softgrain.rundir import RunDir, read_points_frame

__all__ = [
    "COMPACTION_FIGURES", "FIG7", "FIG7_COLUMNS", "FIG9", "FIG9_COLUMNS", "FIG10", "FIG11", "FIG11_COLUMNS",
    "FIG12", "FIG13", "FIG14", "FIG14_COLUMNS", "FIG15", "FIG15_COLUMNS", "SNAPSHOT_FIELDS", "CompactionRun",
    "Run", "force_displacement", "is_compaction", "load_compaction_run", "load_run", "plot_compaction",
    "plot_runs", "read_points_frame",
]  # fmt: skip


def plot_runs(run_dirs: list[Path], out: Path | None = None) -> list[Path]:
    """Write the paper's figures for the runs into ``out`` (default: the first run dir).

    Each run is classified by its series (:func:`is_compaction`): single-grain
    runs get Fig. 7 and Fig. 9, compaction runs Figs. 10–15
    (:func:`plot_compaction`) and each its ``analysis.json``
    (:func:`softgrain.analysis.write_analysis`, in its own directory; a failure
    to write it is logged, not raised). Returns the files written. A figure
    whose columns no run has is skipped with a logged warning; a run dir
    without series.csv or with an incomplete scenario.toml raises OutputError
    (ScenarioError for an invalid compaction scenario).
    """
    if not run_dirs:
        raise OutputError("plot_runs needs at least one run directory")
    single, compaction = [], []
    for d in run_dirs:
        run = RunDir.open(d)
        (compaction if is_compaction(run.series) else single).append(run)
    runs = [single_grain_run(r) for r in single]
    out = Path(out) if out is not None else Path(run_dirs[0])
    make_dir(out)
    written = []
    if runs:
        written += [fig7(runs, out / FIG7), fig9(runs, out / FIG9)]
    if compaction:
        compaction_runs = [compaction_run(r) for r in compaction]
        written += plot_opened(compaction_runs, out)
        for run in compaction_runs:
            try:
                written.append(analysis.write_analysis(run.path, run.result))
            except OutputError as e:
                log.warning("analysis of %s not written: %s", run.path, e)
    return [p for p in written if p is not None]
