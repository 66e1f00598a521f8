"""The single-grain figures (paper §6.1) from run directories (each: ``series.csv`` +
``scenario.toml``, read by :class:`softgrain.rundir.RunDir`):

* ``fig7_force_displacement.png`` — paper Fig. 7: the plates' force against the
  displacement of the grain centre, dimensionless (F/(E* D) against d/D) so that
  runs of different moduli overlay, with the paper's line eq. (19) and the
  classical solution (:mod:`softgrain.reference`); d and F from the series by
  :func:`softgrain.measures.force_displacement`.
* ``fig9_stress_strain.png`` — paper Fig. 9: mean S_yy against mean γ_yy.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from softgrain import reference
from softgrain.errors import OutputError
from softgrain.measures import FORCE_DISPLACEMENT_COLUMNS, force_displacement
from softgrain.plot._common import log, save, with_columns
from softgrain.rundir import RunDir

FIG7 = "fig7_force_displacement.png"
FIG9 = "fig9_stress_strain.png"
FIG7_COLUMNS = FORCE_DISPLACEMENT_COLUMNS
FIG9_COLUMNS = ("gamma_yy_mean", "S_yy_mean")


@dataclass
class Run:
    """One run directory's series and the single grain's material and size."""

    path: Path
    series: dict[str, np.ndarray]
    model: str
    lam: float  # Pa
    mu: float  # Pa
    diameter: float  # m

    @property
    def label(self) -> str:
        return f"{self.model}, λ = {self.lam / 1e6:g} MPa"

    @property
    def e_star(self) -> float:
        return reference.e_star(self.lam, self.mu)


def load_run(run_dir: str | Path) -> Run:
    """Read ``series.csv`` and ``scenario.toml`` of a run; OutputError if either is missing
    or the scenario lacks the first grain's diameter or its material's model/λ/μ."""
    return single_grain_run(RunDir.open(run_dir))


def single_grain_run(run: RunDir) -> Run:
    """:func:`load_run` of a run directory already opened."""
    series = run.series
    scenario = run.scenario_table()
    try:
        grain = scenario["grain"][0]
        material = next(m for m in scenario["material"] if m["name"] == grain["material"])
        return Run(run.path, series, str(material["model"]), float(material["lambda"]),
                   float(material["mu"]), float(grain["diameter"]))
    except (KeyError, IndexError, TypeError, StopIteration) as e:
        raise OutputError(
            f"{run.scenario_path}: the figures need [[grain]] diameter and material, and that "
            f"[[material]]'s name, model, lambda and mu (missing: {e!s})"
        ) from e


def fig7(runs: list[Run], path: Path) -> Path | None:
    curves = []
    for run in with_columns(runs, FIG7_COLUMNS, FIG7):
        d, force = force_displacement(run.series)
        if d.size == 0:
            log.warning("%s: run %s never touches the plates (F <= 0); left out", FIG7, run.path)
            continue
        curves.append((run, d / run.diameter, force / (run.e_star * run.diameter)))
    if not curves:
        return None
    fig = Figure(figsize=(6.4, 4.8))
    ax = fig.add_subplot()
    for run, x, y in curves:
        ax.plot(x, y, label=run.label)
    # References for the first run's material (in F/(E* D) against d/D they are
    # in fact the same for every material).
    first = curves[0][0]
    scale = first.e_star * first.diameter
    x_max = max(float(x.max()) for _, x, _ in curves)
    x_ref = np.linspace(0.0, min(max(x_max, 1e-3), 0.25), 200)
    d_ref = x_ref * first.diameter
    ax.plot(x_ref, reference.paper_line_force(d_ref, first.diameter, first.lam, first.mu) / scale,
            "k--", label=r"paper eq. (19): $F = \frac{\pi}{4}E^* d$")
    ax.plot(x_ref, reference.cylinder_plates_force(d_ref, first.diameter, first.lam, first.mu)
            / scale, "k:", label=r"classical (Johnson 1985): $2d = \frac{2F}{\pi E^*}"
            r"\left(2\ln\frac{2D}{b} - 1\right)$, $b = \sqrt{\frac{2FD}{\pi E^*}}$")
    ax.set_xlabel("d / D  (d: displacement of the grain centre)")
    ax.set_ylabel("F / (E* D)\n(F: force per unit length, E* = E/(1−ν²))")
    ax.set_title("Single grain between two plates (paper Fig. 7)")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save(fig, path)


def fig9(runs: list[Run], path: Path) -> Path | None:
    usable = with_columns(runs, FIG9_COLUMNS, FIG9)
    if not usable:
        return None
    fig = Figure(figsize=(6.4, 4.8))
    ax = fig.add_subplot()
    for run in usable:
        ax.plot(-np.asarray(run.series["gamma_yy_mean"], float),
                -np.asarray(run.series["S_yy_mean"], float) / 1e6, label=run.label)
    ax.set_xlabel(r"$-\gamma_{yy}$  (mean Green–Lagrange strain; compression positive)")
    ax.set_ylabel("$-S_{yy}$ (MPa)\n(mean second Piola–Kirchhoff stress; compression positive)")
    ax.set_title("Single grain: stress against strain (paper Fig. 9)")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save(fig, path)
