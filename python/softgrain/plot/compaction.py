"""The compaction figures (paper §6.2) of one or more runs, overlaid with a legend by λ
(:func:`plot_compaction`), the fitted numbers from :mod:`softgrain.analysis`. A run is a
compaction when its series has a ``phi`` column with a finite value (:func:`is_compaction`).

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from softgrain import analysis
from softgrain.errors import OutputError
from softgrain.plot._common import log, make_dir, save, with_columns
from softgrain.rundir import RunDir, read_points_frame

FIG10 = "fig10_snapshots.png"
FIG11 = "fig11_strain.png"
FIG12 = "fig12_coordination.png"
FIG13 = "fig13_stress.png"
FIG14 = "fig14_gamma_eq.png"
FIG15 = "fig15_jacobian.png"
COMPACTION_FIGURES = (FIG10, FIG11, FIG12, FIG13, FIG14, FIG15)
FIG11_COLUMNS = ("phi", "vertical_strain", "log_volume_ratio")
FIG14_COLUMNS = ("phi", "gamma_eq_std", "gamma_eq_exkurt")
FIG15_COLUMNS = ("phi", "J_std", "J_exkurt")
#: Point-data fields Fig. 10 can colour by, with their colour-bar labels.
SNAPSHOT_FIELDS = {"gamma_eq": r"$\gamma_{eq}$ (equivalent strain, eq. 24)", "J": r"$J = \det F$"}


def is_compaction(series: dict[str, np.ndarray]) -> bool:
    """A compaction series: a ``phi`` column with at least one finite value."""
    return "phi" in series and bool(np.isfinite(np.asarray(series["phi"], float)).any())


@dataclass
class CompactionRun:
    """One compaction run: its series, its :func:`softgrain.analysis.analyse` result, its frames."""

    path: Path
    series: dict[str, np.ndarray]
    result: dict
    label: str = ""

    @property
    def lam(self) -> float:
        return float(self.result["lambda"])

    def col(self, name: str) -> np.ndarray:
        return np.asarray(self.series[name], float)

    def frames(self) -> dict[int, Path]:
        """``frames/points_<step>.vtu`` by step (:meth:`softgrain.rundir.RunDir.frames`)."""
        return RunDir(self.path).frames()

    def phi_at_step(self, step: int) -> float:
        if "step" not in self.series:
            return float("nan")
        hits = np.flatnonzero(np.asarray(self.series["step"]) == step)
        return float(self.col("phi")[hits[0]]) if hits.size else float("nan")


def load_compaction_run(run_dir: str | Path) -> CompactionRun:
    """Series and analysis of a compaction run (OutputError/ScenarioError as :func:`analysis.analyse`)."""
    return compaction_run(RunDir.open(run_dir, scenario=True))


def compaction_run(run: RunDir) -> CompactionRun:
    """:func:`load_compaction_run` of a run directory already opened."""
    run.require_scenario()
    return CompactionRun(run.path, run.series, analysis.analyse_run(run))


def _label_runs(runs: list[CompactionRun]) -> None:
    """Legend labels by λ; the run directory's name is added where two runs share a λ."""
    texts = [f"λ = {r.lam / 1e6:g} MPa" for r in runs]
    for r, text in zip(runs, texts):
        r.label = f"{text} ({r.path.name})" if texts.count(text) > 1 else text


def _finite(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    m = np.logical_and.reduce([np.isfinite(a) for a in arrays])
    return tuple(a[m] for a in arrays)


def _snapshot_frame(run: CompactionRun, phi: float | None) -> tuple[int, Path] | None:
    frames = run.frames()
    if not frames:
        return None
    if phi is None:
        return next(reversed(frames.items()))
    dist = {s: abs(run.phi_at_step(s) - phi) for s in frames}
    known = {s: d for s, d in dist.items() if math.isfinite(d)}
    if not known:
        return next(reversed(frames.items()))
    step = min(known, key=known.get)
    return step, frames[step]


def _fig10(runs: list[CompactionRun], path: Path, field: str, phi: float | None,
           include_first: bool) -> Path | None:
    if field not in SNAPSHOT_FIELDS:
        raise ValueError(f"snapshot field must be one of {sorted(SNAPSHOT_FIELDS)}, got {field!r}")
    panels = []  # (title, points, values)
    for run in runs:
        chosen = _snapshot_frame(run, phi)
        if chosen is None:
            log.warning("%s: run %s has no frames/points_*.vtu; left out", FIG10, run.path)
            continue
        if include_first and not panels:
            first_step, first_path = next(iter(run.frames().items()))
            if first_step != chosen[0]:
                x, data = read_points_frame(first_path)
                if field in data:
                    panels.append((f"initial, Φ = {run.phi_at_step(first_step):.3f}\n({run.label})",
                                   x, np.asarray(data[field], float).reshape(len(x), -1)[:, 0]))
        step, frame = chosen
        x, data = read_points_frame(frame)
        if field not in data:
            log.warning("%s: frame %s has no point data %r; left out", FIG10, frame, field)
            continue
        panels.append((f"{run.label}\nΦ = {run.phi_at_step(step):.3f} (step {step})", x,
                       np.asarray(data[field], float).reshape(len(x), -1)[:, 0]))
    if not panels:
        log.warning("%s skipped: no run has a readable frame", FIG10)
        return None
    ncols = min(len(panels), 4)
    nrows = math.ceil(len(panels) / ncols)
    fig = Figure(figsize=(3.4 * ncols + 1.2, 3.4 * nrows + 0.6), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    values = np.concatenate([v for _, _, v in panels])
    values = values[np.isfinite(values)]
    vmin, vmax = (float(values.min()), float(values.max())) if values.size else (0.0, 1.0)
    if vmin == vmax:
        vmin, vmax = vmin - 0.5, vmax + 0.5
    sc = None
    for ax, (title, x, v) in zip(axes.flat, panels):
        size = max(0.05, min(4.0, 2e4 / max(len(x), 1)))
        sc = ax.scatter(x[:, 0] * 1e3, x[:, 1] * 1e3, c=v, s=size, linewidths=0, cmap="viridis",
                        vmin=vmin, vmax=vmax, rasterized=True)
        ax.set_aspect("equal")
        ax.set_title(title, fontsize="small")
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    fig.colorbar(sc, ax=list(axes.flat), label=SNAPSHOT_FIELDS[field], shrink=0.8)
    fig.suptitle("Compaction: material points (paper Fig. 10)")
    return save(fig, path)


def _fig11(runs: list[CompactionRun], path: Path) -> Path | None:
    usable = with_columns(runs, FIG11_COLUMNS, FIG11)
    if not usable:
        return None
    fig = Figure(figsize=(11, 4.5))
    ax1, ax2 = fig.subplots(1, 2)
    for k, run in enumerate(usable):
        phi, eps, lv = _finite(run.col("phi"), run.col("vertical_strain"), run.col("log_volume_ratio"))
        if phi.size == 0:
            continue
        ax1.plot(phi, eps, color=f"C{k}", label=run.label)
        ax2.plot(phi, lv, color=f"C{k}", label=run.label)
        ax2.plot(phi, np.log(phi / phi[0]) + eps, "k:", lw=1, zorder=3,
                 label=r"eq. (20): $\ln(\Phi/\Phi_i) + \varepsilon$" if k == 0 else None)
    ax1.set_xlabel("packing fraction Φ")
    ax1.set_ylabel(r"vertical strain $\varepsilon = \ln(h/h_i)$")
    ax2.set_xlabel("packing fraction Φ")
    ax2.set_ylabel(r"grain volume change $\ln(V_S/V_{Si})$")
    for ax in (ax1, ax2):
        ax.legend(fontsize="small")
        ax.grid(alpha=0.3)
    fig.suptitle("Compaction: strain and grain volume (paper Fig. 11)")
    fig.tight_layout()
    return save(fig, path)


def _fig12(runs: list[CompactionRun], path: Path) -> Path | None:
    fitted = []
    for run in runs:
        r = run.result
        if not math.isfinite(r["alpha"]):
            log.warning("%s: run %s has no eq. 21 fit (%s); left out", FIG12, run.path, r["note"])
        else:
            fitted.append(run)
    if not fitted:
        log.warning("%s skipped: no run has an eq. 21 fit", FIG12)
        return None
    fig = Figure(figsize=(6.4, 4.8))
    ax = fig.subplots()
    xs = np.linspace(0.0, 1.0, 200)
    for k, run in enumerate(fitted):
        r = run.result
        i0 = r["jamming_row"]
        phi = run.col("phi")[i0:]
        z = run.col(r["z_column"])[i0:]
        x = (phi - r["phi0"]) / (r["phi1"] - r["phi0"])
        y = (z - r["Z0"]) / (r["Z1"] - r["Z0"])
        ax.plot(x, y, "o", ms=3, color=f"C{k}", alpha=0.7, label=run.label)
        ax.plot(xs, analysis.power_law(xs, r["alpha"]), "-", color=f"C{k}",
                label=f"fit: α = {analysis.format_value(r['alpha'], r['alpha_std'])}")
    ax.set_xlabel(r"$(\Phi - \Phi_0)/(\Phi_1 - \Phi_0)$")
    ax.set_ylabel(r"$(Z - Z_0)/(Z_1 - Z_0)$  (Z without rattlers)")
    ax.set_title(r"Coordination number (paper Fig. 12, eq. 21: $y = x^\alpha$)")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save(fig, path)


def _stress_over_pwave(run: CompactionRun) -> np.ndarray | None:
    if "stress" in run.series:
        return run.col("stress") / run.result["M_p"]
    if "stress_over_pwave" in run.series:
        return run.col("stress_over_pwave")
    return None


def _fig13(runs: list[CompactionRun], path: Path) -> Path | None:
    curves = []
    for run in runs:
        s = _stress_over_pwave(run)
        if s is None or "phi" not in run.series:
            log.warning("%s: run %s lacks phi or stress/stress_over_pwave; left out", FIG13, run.path)
        else:
            curves.append((run, s))
    if not curves:
        log.warning("%s skipped: no run has phi and stress", FIG13)
        return None
    fig = Figure(figsize=(6.4, 4.8))
    ax = fig.subplots()
    for k, (run, s) in enumerate(curves):
        r = run.result
        phi, s = _finite(run.col("phi"), s)
        ax.plot(phi, s, "o", ms=3, color=f"C{k}", alpha=0.7, label=run.label)
        if math.isfinite(r["c1"]):
            i0 = r["jamming_row"]
            rows = slice(i0, None)
            pf, zf = _finite(run.col("phi")[rows], run.col(r["z_column"])[rows])
            ax.plot(pf, analysis.stress_model(pf, zf, r["c1"], r["c2"], r["M_p"], r["K_p"]), "-",
                    color=f"C{k}", label=f"eq. (23): c1 = {analysis.format_value(r['c1'], r['c1_std'])}, "
                    f"c2 = {analysis.format_value(r['c2'], r['c2_std'])}")
        if math.isfinite(r["phi0"]):
            ax.axvline(r["phi0"], color=f"C{k}", ls=":", lw=1)
    ax.set_xlabel("packing fraction Φ  (dotted: jamming point Φ0)")
    ax.set_ylabel(r"$\sigma/M_p$  ($M_p = \lambda + 2\mu$; compression positive)")
    ax.set_title(r"Applied stress (paper Fig. 13, eq. 23: "
                 r"$\frac{\sigma}{M_p} = \frac{Z\Phi(\ln\Phi + c_2)}{Z + M_p/(c_1 K_p)}$)", fontsize="medium")
    ax.legend(fontsize="x-small")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save(fig, path)


def _fig_moments(runs: list[CompactionRun], path: Path, columns: tuple[str, str, str],
                 symbol: str, what: str, number: int) -> Path | None:
    usable = with_columns(runs, columns, path.name)
    if not usable:
        return None
    fig = Figure(figsize=(11, 4.5))
    ax1, ax2 = fig.subplots(1, 2)
    for k, run in enumerate(usable):
        phi, sd, kurt = (run.col(c) for c in columns)
        ax1.plot(*_finite(phi, sd), color=f"C{k}", label=run.label)
        ax2.plot(*_finite(phi, kurt), color=f"C{k}", label=run.label)
    ax1.set_ylabel(f"standard deviation of {symbol}")
    ax2.set_ylabel(f"excess kurtosis of {symbol}")
    for ax in (ax1, ax2):
        ax.set_xlabel("packing fraction Φ")
        ax.legend(fontsize="small")
        ax.grid(alpha=0.3)
    fig.suptitle(f"Distribution of {what} over the material points, volume-weighted (paper Fig. {number})")
    fig.tight_layout()
    return save(fig, path)


def plot_compaction(run_dirs: list[str | Path], out_dir: str | Path, *, snapshot_field: str = "gamma_eq",
                    snapshot_phi: float | None = None, include_initial: bool = True) -> list[Path]:
    """Write the compaction figures (Figs. 10–15, :data:`COMPACTION_FIGURES`) of the
    runs, overlaid, into ``out_dir``; return the paths written.

    ``snapshot_field``: ``"gamma_eq"`` or ``"J"`` colours Fig. 10; ``snapshot_phi``:
    show each run's frame nearest this Φ (default: its last frame);
    ``include_initial``: add the first run's first frame as panel (a). A figure
    no run can feed (missing columns, no fit, no frames) is skipped with a logged
    warning. OutputError/ScenarioError for a run dir without series.csv or a valid
    scenario.toml.
    """
    if not run_dirs:
        raise OutputError("plot_compaction needs at least one run directory")
    runs = [load_compaction_run(d) for d in run_dirs]
    return plot_opened(runs, Path(out_dir), snapshot_field, snapshot_phi, include_initial)


def plot_opened(runs: list[CompactionRun], out: Path, snapshot_field: str = "gamma_eq",
                snapshot_phi: float | None = None, include_initial: bool = True) -> list[Path]:
    """:func:`plot_compaction` of runs already loaded (:func:`compaction_run`)."""
    _label_runs(runs)
    make_dir(out)
    written = [
        _fig10(runs, out / FIG10, snapshot_field, snapshot_phi, include_initial),
        _fig11(runs, out / FIG11),
        _fig12(runs, out / FIG12),
        _fig13(runs, out / FIG13),
        _fig_moments(runs, out / FIG14, FIG14_COLUMNS, r"$\gamma_{eq}$", "the equivalent strain γ_eq", 14),
        _fig_moments(runs, out / FIG15, FIG15_COLUMNS, "J", "the Jacobian J", 15),
    ]
    return [p for p in written if p is not None]
