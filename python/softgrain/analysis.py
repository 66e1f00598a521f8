"""The fitted numbers of the compaction study (paper §6.2, DESIGN.md §1) from a run directory.

:func:`analyse` reads ``series.csv`` and ``scenario.toml`` of a compaction run
(:class:`softgrain.rundir.RunDir`, the reader ``softgrain plot`` shares) and
returns a flat, JSON-ready dict:

* **the jamming point** Φ0 (:data:`JAMMING_CRITERION`): the first row of the
  last uninterrupted stretch of rows, reaching to the last row, in which the
  applied stress is above :data:`JAMMING_STRESS` (σ/M_p) *and* the rattler-free
  coordination number is > 0. Requiring the stretch to last to the end ignores
  transient contacts of the loose, still-moving packing before jamming. Φ0 is
  thus the first *output row* of the jammed state: its resolution is one row
  (``output.every`` steps). ``jamming_row`` is that row's 0-based index among
  the data rows of series.csv, ``jamming_step`` its ``step``.
* Z0 = Z at Φ0, and Φ1, Z1 = Φ and Z at the last row (the densest state; Φ1 ≈ 1
  in the paper). Z is ``coordination_number_no_rattlers`` (pairs of grains in
  contact, rattlers removed iteratively; :mod:`softgrain.measures`); a series
  without that column falls back to ``coordination_number`` and says so in
  ``z_column`` and ``note``.
* **eq. (21)**: the exponent α of (Z − Z0)/(Z1 − Z0) = ((Φ − Φ0)/(Φ1 − Φ0))^α,
  a one-parameter least-squares fit over the jammed rows with Φ0 < Φ ≤ Φ1
  (:func:`fit_power_law`), and z0 := (Z1 − Z0)/(Φ1 − Φ0)^α, so that
  Z = Z0 + z0 (Φ − Φ0)^α. This z0 is softgrain's definition (the paper's value
  is withheld from our copy); its uncertainty is propagated from α's alone.
* **eq. (23)**: c1 and c2 of σ/M_p = −Z Φ (ln Φ + c2) / (Z + M_p/(c1 K_p)),
  with Z the measured rattler-free coordination number of each row, fitted by
  least squares over the jammed rows from Φ0 on (:func:`fit_stress_model`).
  M_p = λ + 2μ (P-wave modulus) and K_p = λ + μ (2D bulk modulus) of the
  scenario's first ``[[material]]``; σ/M_p is the ``stress`` column divided by
  that M_p (the ``stress_over_pwave`` column where ``stress`` is missing).
  **Sign:** eq. (23)'s σ is negative in compression (continuum convention):
  only then does it vanish at Φ = e^(−c2) (c2 ≈ −ln Φ0, the jamming point) and
  grow in magnitude beyond it. softgrain's ``stress`` is positive in compression,
  so the fit and :func:`stress_model` use its negative, i.e. they fit
  stress/M_p = +Z Φ (ln Φ + c2) / (Z + M_p/(c1 K_p)); c1 and c2 are the paper's.

Uncertainties (``*_std``) are standard uncertainties from the covariance of
:func:`scipy.optimize.curve_fit` (``absolute_sigma=False``: scaled by the
residual variance, every row weighted equally). They do not include the
uncertainty of the anchors Z0, Z1, Φ0 and Φ1, which eq. (21) takes as exact.

A run that never jams (or unjams before its end), or is too short to fit,
gives NaN for every number it could not determine, ``None`` for
``jamming_row``/``jamming_step``, and a ``note`` saying why; it raises nothing.
A run whose last row reaches none of its scenario's stop conditions (a failed
step, a signal; the directory of a run still running is refused, :meth:`RunDir.open`)
has ``ended_early`` true and a note that says so (:func:`ended_early`), and :func:`format_table` names every fitted number whose
standard uncertainty exceeds :data:`UNDETERMINED` of it.
:func:`write_analysis` stores the dict as ``analysis.json`` (NaN as ``null``),
:func:`format_table` lays several runs side by side.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
from scipy.optimize import OptimizeWarning, curve_fit

from softgrain.errors import OutputError
from softgrain.io import atomic_write_text, special_kind
from softgrain.rundir import RunDir
from softgrain.stops import stop_conditions

#: σ/M_p above which a row counts as loaded (with Z > 0, see JAMMING_CRITERION).
JAMMING_STRESS = 1e-5
#: Fewest rows either fit accepts (a one- or two-parameter fit needs more rows
#: than parameters for an uncertainty).
MIN_FIT_ROWS = 3
#: The coordination-number column of Z, Z0 and Z1, and its fallback.
Z_COLUMN = "coordination_number_no_rattlers"
Z_FALLBACK = "coordination_number"
#: File written by :func:`write_analysis` in the run directory.
ANALYSIS_FILE = "analysis.json"
#: A fitted number whose standard uncertainty exceeds this fraction of it is not
#: determined by the rows (its ±1σ range spans a factor of three): flagged, not hidden.
UNDETERMINED = 0.5

JAMMING_CRITERION = (
    f"Phi0 = phi at the first row of the last uninterrupted stretch of rows, reaching to the "
    f"last row, with stress/M_p > {JAMMING_STRESS:g} and rattler-free coordination number > 0"
)

#: Keys of the result holding numbers (NaN when undetermined).
NUMBER_KEYS = (
    "lambda", "mu", "M_p", "K_p", "jamming_threshold",
    "phi0", "Z0", "phi1", "Z1", "alpha", "alpha_std", "z0", "z0_std", "power_law_rms",
    "c1", "c1_std", "c2", "c2_std", "c1_c2_correlation", "stress_rms",
)  # fmt: skip

_NAN = float("nan")


# --------------------------------------------------------------------------- models
def power_law(x: np.ndarray, alpha: float) -> np.ndarray:
    """Eq. (21) normalised: (Z − Z0)/(Z1 − Z0) = x^α with x = (Φ − Φ0)/(Φ1 − Φ0)."""
    return np.asarray(x, dtype=float) ** alpha


def coordination_model(phi: np.ndarray, phi0: float, Z0: float, z0: float, alpha: float) -> np.ndarray:
    """Eq. (21) in absolute form: Z = Z0 + z0 (Φ − Φ0)^α (for Φ ≥ Φ0)."""
    return Z0 + z0 * np.clip(np.asarray(phi, dtype=float) - phi0, 0.0, None) ** alpha


def stress_model(phi: np.ndarray, z: np.ndarray, c1: float, c2: float, M_p: float, K_p: float) -> np.ndarray:
    """Eq. (23) with the stress positive in compression (softgrain's ``stress``):
    σ/M_p = Z Φ (ln Φ + c2) / (Z + M_p/(c1 K_p)) (the paper's σ is its negative)."""
    phi = np.asarray(phi, dtype=float)
    z = np.asarray(z, dtype=float)
    return z * phi * (np.log(phi) + c2) / (z + M_p / (c1 * K_p))


# --------------------------------------------------------------------------- pieces
def jamming_index(phi: np.ndarray, stress_over_pwave: np.ndarray, z: np.ndarray,
                  threshold: float = JAMMING_STRESS) -> int | None:
    """Row index of Φ0 by :data:`JAMMING_CRITERION`, or None if the last row is not jammed.

    Only rows with a finite Φ take part (the last row is the last of those).
    """
    phi, s, z = (np.asarray(a, dtype=float) for a in (phi, stress_over_pwave, z))
    rows = np.flatnonzero(np.isfinite(phi))
    if rows.size == 0:
        return None
    with np.errstate(invalid="ignore"):
        jammed = np.isfinite(s) & np.isfinite(z) & (s > threshold) & (z > 0)
    if not jammed[rows[-1]]:
        return None
    k = rows.size - 1
    while k > 0 and jammed[rows[k - 1]]:
        k -= 1
    return int(rows[k])


def _std(pcov: np.ndarray) -> np.ndarray:
    d = np.diag(np.atleast_2d(pcov)).astype(float)
    return np.where(np.isfinite(d) & (d >= 0), np.sqrt(np.abs(d)), np.nan)


def fit_power_law(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """α, its standard uncertainty and the RMS residual of y = x^α (0 < x ≤ 1).

    Start: the least-squares slope through the origin of ln y against ln x (over
    0 < x < 1, y > 0), else 1. ValueError with fewer than :data:`MIN_FIT_ROWS` rows.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.size < MIN_FIT_ROWS:
        raise ValueError(f"{x.size} rows, need {MIN_FIT_ROWS}")
    m = (x > 0) & (x < 1) & (y > 0)
    alpha0 = 1.0
    if m.any():
        lx, ly = np.log(x[m]), np.log(y[m])
        guess = float(np.sum(lx * ly) / np.sum(lx * lx))
        if np.isfinite(guess) and guess > 0:
            alpha0 = guess
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OptimizeWarning)
        popt, pcov = curve_fit(power_law, x, y, p0=[alpha0], xtol=1e-14, ftol=1e-14, maxfev=10000)
    alpha = float(popt[0])
    rms = float(np.sqrt(np.mean((power_law(x, alpha) - y) ** 2)))
    return alpha, float(_std(pcov)[0]), rms


def fit_stress_model(phi: np.ndarray, z: np.ndarray, s: np.ndarray, M_p: float, K_p: float) -> dict:
    """c1, c2 of eq. (23) fitted to σ/M_p = ``s`` at (Φ, Z), with standard uncertainties.

    ``s`` is positive in compression (see :func:`stress_model`). Start: eq. (23)
    times (Z + B), B = M_p/(c1 K_p), is linear in (B, c2): s B − c2 Z Φ =
    Z Φ ln Φ − s Z, solved by linear least squares (c1 = 1 if that B is not
    positive). ValueError with fewer than :data:`MIN_FIT_ROWS` rows.
    Returns c1, c1_std, c2, c2_std, c1_c2_correlation, stress_rms.
    """
    phi, z, s = (np.asarray(a, dtype=float) for a in (phi, z, s))
    if phi.size < MIN_FIT_ROWS:
        raise ValueError(f"{phi.size} rows, need {MIN_FIT_ROWS}")
    zp = z * phi
    a = np.column_stack([s, -zp])
    (b0, c2_0), *_ = np.linalg.lstsq(a, zp * np.log(phi) - s * z, rcond=None)
    c1_0 = M_p / (b0 * K_p) if b0 > 0 and np.isfinite(b0) else 1.0
    if not np.isfinite(c2_0):
        c2_0 = -float(np.log(phi[0]))

    def model(_x, c1, c2):
        return stress_model(phi, z, c1, c2, M_p, K_p)

    with warnings.catch_warnings(), np.errstate(divide="ignore", invalid="ignore"):
        warnings.simplefilter("ignore", OptimizeWarning)
        popt, pcov = curve_fit(model, phi, s, p0=[c1_0, c2_0], xtol=1e-14, ftol=1e-14, maxfev=20000)
    std = _std(pcov)
    corr = float(pcov[0, 1] / (std[0] * std[1])) if np.all(std > 0) else _NAN
    rms = float(np.sqrt(np.mean((model(None, *popt) - s) ** 2)))
    return {"c1": float(popt[0]), "c1_std": float(std[0]), "c2": float(popt[1]), "c2_std": float(std[1]),
            "c1_c2_correlation": corr, "stress_rms": rms}


# --------------------------------------------------------------------------- analysis
def _empty(run_dir: Path) -> dict:
    out: dict = dict.fromkeys(NUMBER_KEYS, _NAN)
    out.update(run=run_dir.name, path=str(run_dir), material=None, model=None, rows=0,
               z_column=None, stress_source=None, jamming_criterion=JAMMING_CRITERION,
               jamming_threshold=JAMMING_STRESS, jamming_row=None, jamming_step=None,
               power_law_rows=0, stress_rows=0, note=None)
    return out


def analyse_series(series: dict[str, np.ndarray], lam: float, mu: float, run_dir: str | Path = ".") -> dict:
    """The analysis (see the module docstring) of a series with material λ, μ (Pa)."""
    run_dir = Path(run_dir)
    out = _empty(run_dir)
    notes: list[str] = []
    M_p, K_p = lam + 2 * mu, lam + mu
    out.update({"lambda": float(lam), "mu": float(mu), "M_p": float(M_p), "K_p": float(K_p)})
    n = len(next(iter(series.values()))) if series else 0
    out["rows"] = n

    def finish() -> dict:
        out["note"] = "; ".join(notes) if notes else None
        return out

    phi = np.asarray(series.get("phi", np.full(n, np.nan)), dtype=float)
    if not np.isfinite(phi).any():
        notes.append("series has no finite phi column: not a compaction run in a box")
        return finish()
    if Z_COLUMN in series:
        out["z_column"] = Z_COLUMN
    elif Z_FALLBACK in series:
        out["z_column"] = Z_FALLBACK
        notes.append(f"series has no {Z_COLUMN} column: Z counts rattlers ({Z_FALLBACK})")
    else:
        notes.append(f"series has neither {Z_COLUMN} nor {Z_FALLBACK}")
        return finish()
    z = np.asarray(series[out["z_column"]], dtype=float)
    if "stress" in series:
        s = np.asarray(series["stress"], dtype=float) / M_p
        out["stress_source"] = "stress / (lambda + 2 mu)"
    elif "stress_over_pwave" in series:
        s = np.asarray(series["stress_over_pwave"], dtype=float)
        out["stress_source"] = "stress_over_pwave"
    else:
        notes.append("series has neither stress nor stress_over_pwave")
        return finish()

    i0 = jamming_index(phi, s, z)
    if i0 is None:
        notes.append(f"never jammed: the last row does not have stress/M_p > {JAMMING_STRESS:g} and Z > 0")
        return finish()
    last = int(np.flatnonzero(np.isfinite(phi))[-1])
    out["jamming_row"] = i0
    if "step" in series:
        out["jamming_step"] = int(series["step"][i0])
    phi0, Z0, phi1, Z1 = float(phi[i0]), float(z[i0]), float(phi[last]), float(z[last])
    out.update(phi0=phi0, Z0=Z0, phi1=phi1, Z1=Z1)
    stretch = np.arange(i0, last + 1)
    stretch = stretch[np.isfinite(phi[stretch]) & np.isfinite(z[stretch]) & np.isfinite(s[stretch])]

    # eq. (21)
    rows = stretch[(phi[stretch] > phi0) & (phi[stretch] <= phi1)]
    out["power_law_rows"] = int(rows.size)
    if not phi1 > phi0:
        notes.append("eq. 21 not fitted: Phi1 <= Phi0 (no compaction after jamming)")
    elif Z1 == Z0:
        notes.append("eq. 21 not fitted: Z1 == Z0")
    elif rows.size < MIN_FIT_ROWS:
        notes.append(f"eq. 21 not fitted: {rows.size} jammed rows with Phi0 < Phi <= Phi1, need {MIN_FIT_ROWS}")
    else:
        x = (phi[rows] - phi0) / (phi1 - phi0)
        y = (z[rows] - Z0) / (Z1 - Z0)
        try:
            alpha, alpha_std, rms = fit_power_law(x, y)
        except (RuntimeError, ValueError) as e:
            notes.append(f"eq. 21 fit failed: {e}")
        else:
            z0 = (Z1 - Z0) / (phi1 - phi0) ** alpha
            out.update(alpha=alpha, alpha_std=alpha_std, power_law_rms=rms, z0=z0,
                       z0_std=abs(z0 * math.log(phi1 - phi0)) * alpha_std)

    # eq. (23)
    out["stress_rows"] = int(stretch.size)
    if stretch.size < MIN_FIT_ROWS:
        notes.append(f"eq. 23 not fitted: {stretch.size} jammed rows, need {MIN_FIT_ROWS}")
    else:
        try:
            out.update(fit_stress_model(phi[stretch], z[stretch], s[stretch], M_p, K_p))
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as e:
            notes.append(f"eq. 23 fit failed: {e}")
    return finish()


def analyse(run_dir: str | Path) -> dict:
    """The analysis of the compaction run in ``run_dir`` (see the module docstring).

    OutputError if ``series.csv`` or ``scenario.toml`` is missing, or ``series.csv`` unreadable;
    ScenarioError if ``scenario.toml`` is invalid.
    """
    return analyse_run(RunDir.open(run_dir, scenario=True))


def analyse_run(run: RunDir) -> dict:
    """:func:`analyse` of a run directory already opened (:class:`softgrain.rundir.RunDir`)."""
    run_dir = run.path
    series = run.series
    scenario = run.scenario()
    material = scenario.materials[0]
    out = analyse_series(series, float(material.lam), float(material.mu), run_dir)
    out["material"], out["model"] = material.name, material.model
    extra = []
    if len(scenario.materials) > 1:
        extra.append(f"M_p, K_p from the first of {len(scenario.materials)} materials ({material.name!r})")
    early = ended_early(series, scenario)
    out["ended_early"] = early is not None
    if early is not None:
        extra.append(early)
    if extra:
        out["note"] = "; ".join([out["note"], *extra] if out["note"] else extra)
    return out


def ended_early(series: dict[str, np.ndarray], scenario) -> str | None:
    """What to say of a series whose last row reaches none of the scenario's stop
    conditions (the run failed or was stopped), by the conditions
    `Simulation.finished` stops at (:mod:`softgrain.stops`); None when it reached one, or
    when a condition's column is missing from the series, so that it cannot tell."""
    if len(series.get("step", ())) == 0:
        return None
    last = {k: float(v[-1]) for k, v in series.items()}
    conditions = stop_conditions(scenario)
    dt = last.get("dt", 0.0)
    if not conditions or any(c.column not in last or c.holds(last[c.column], dt) for c in conditions):
        return None
    where = f"step {int(last['step'])}, t = {last.get('time', _NAN):.6g} s, Phi = {last.get('phi', _NAN):.6g}"
    return (f"the run ended early: its last row ({where}) reaches none of its stops "
            f"({', '.join(c.text for c in conditions)}); the fits describe only the rows it has")


def _json_ready(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    if isinstance(value, np.generic):
        return _json_ready(value.item())
    return value


def check_analysis_path(run_dir: str | Path) -> Path:
    """``run_dir/analysis.json``; OutputError if something other than a file is there (a FIFO,
    a device, a socket, a directory): writing the analysis would replace it (the file is
    written beside and renamed onto the name), and it is not softgrain's. Never opens it."""
    path = Path(run_dir) / ANALYSIS_FILE
    if path.is_symlink() or not path.exists() or path.is_file():
        return path
    what = special_kind(path) or "a directory"
    raise OutputError(f"run directory {Path(run_dir)} holds {path}, which is {what}, not a regular file: softgrain "
                      f"writes its own {ANALYSIS_FILE} there; move it away")  # fmt: skip


def write_analysis(run_dir: str | Path, result: dict | None = None) -> Path:
    """Write ``run_dir/analysis.json`` (the :func:`analyse` dict, or ``result``;
    NaN and infinities as ``null``), atomically. Returns its path. OutputError, before
    anything is read or written, where something other than a file holds the name
    (:func:`check_analysis_path`)."""
    run_dir = Path(run_dir)
    path = check_analysis_path(run_dir)
    result = analyse(run_dir) if result is None else result
    try:
        atomic_write_text(path, json.dumps(_json_ready(result), indent=2, allow_nan=False) + "\n")
    except OSError as e:
        raise OutputError(f"cannot write {path}: {e.strerror or e}") from e
    return path


# --------------------------------------------------------------------------- table
def _num(v) -> float:
    return _NAN if v is None else float(v)


# A value is never shown to more significant digits than this: a noise-free fit's
# uncertainty is round-off, and digits below it would depend on the machine's last bits.
MAX_SIGNIFICANT_DIGITS = 6


def format_value(value, std=None) -> str:
    """``value ± std``, both to the decimal place of ``std``'s second significant
    digit, but never past the value's :data:`MAX_SIGNIFICANT_DIGITS`-th; a ``std``
    below one unit of that last digit is shown as ``± <`` that unit. ``-`` for a
    NaN/None value; the value alone (6 significant digits) when ``std`` is NaN/None."""
    v, u = _num(value), _num(std)
    if not math.isfinite(v):
        return "-"
    if not math.isfinite(u) or u < 0:
        return f"{v:.6g}"
    if v == 0 and u == 0:
        return "0 ± 0"
    places = [math.floor(math.log10(u)) - 1] if u > 0 else []
    if v != 0:
        places.append(math.floor(math.log10(abs(v))) - (MAX_SIGNIFICANT_DIGITS - 1))
    place = max(places)
    digits = max(0, -place)
    if u < 10.0**place:
        return f"{v:.{digits}f} ± <{10.0**place:.0e}"
    return f"{v:.{digits}f} ± {u:.{digits}f}"


def run_label(result: dict) -> str:
    """``<run dir name> (λ = … MPa)``."""
    lam = _num(result.get("lambda"))
    lam_text = f"{lam / 1e6:g} MPa" if math.isfinite(lam) else "?"
    return f"{result.get('run', '?')} (λ = {lam_text})"


_TABLE_ROWS = (
    ("Φ0 (jamming)", "phi0", None),
    ("Z0", "Z0", None),
    ("Φ1 (last row)", "phi1", None),
    ("Z1", "Z1", None),
    ("α (eq. 21)", "alpha", "alpha_std"),
    ("z0 (eq. 21)", "z0", "z0_std"),
    ("c1 (eq. 23)", "c1", "c1_std"),
    ("c2 (eq. 23)", "c2", "c2_std"),
    ("corr(c1, c2)", "c1_c2_correlation", None),
)


def _undetermined(value, std) -> bool:
    v, u = _num(value), _num(std)
    return math.isfinite(v) and (not math.isfinite(u) or u > UNDETERMINED * abs(v))


def format_table(results: list[dict]) -> str:
    """A plain-text table of the fitted numbers: one column per run (labelled by
    :func:`run_label`), one row per quantity, then the runs' notes."""
    header = ["", *(run_label(r) for r in results)]
    body = []
    for name, key, std in _TABLE_ROWS:
        body.append([name, *(format_value(r.get(key), r.get(std) if std else None) for r in results)])
    body.append(["jamming row (step)", *(
        "-" if r.get("jamming_row") is None else f"{r['jamming_row']} ({r.get('jamming_step')})" for r in results)])
    body.append(["rows fitted (21 / 23)", *(f"{r.get('power_law_rows', 0)} / {r.get('stress_rows', 0)}"
                                            for r in results)])
    table = [header, *body]
    widths = [max(len(row[j]) for row in table) for j in range(len(header))]
    lines = ["  ".join(cell.ljust(w) if j == 0 else cell.rjust(w) for j, (cell, w) in enumerate(zip(row, widths)))
             .rstrip() for row in table]
    lines.insert(1, "  ".join("-" * w for w in widths))
    notes = [f"{run_label(r)}: {r['note']}" for r in results if r.get("note")]
    for r in results:
        loose = [name for name, key, std in _TABLE_ROWS if std and _undetermined(r.get(key), r.get(std))]
        if loose:
            notes.append(f"{run_label(r)}: {', '.join(loose)} not determined by the rows "
                         f"(standard uncertainty above {UNDETERMINED:g} of the value)")  # fmt: skip
    if notes:
        lines += ["", "notes:", *(f"  {n}" for n in notes)]
    lines.append(f"jamming: {JAMMING_CRITERION}; Z without rattlers; z0 := (Z1 - Z0)/(Phi1 - Phi0)^alpha")
    return "\n".join(lines) + "\n"
