"""softgrain.analysis on synthetic compaction runs with planted constants.

The series are generated from the models the analysis fits: Z = Z0 + z0 (Φ − Φ0)^α
(eq. 21) after a planted jamming point and σ/M_p from eq. (23) with known c1, c2.
Noise-free data must give the planted numbers to 1e-6 (relative); with 1 %
multiplicative noise they must lie within 3 standard uncertainties.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from softgrain import analysis
from softgrain.config import load_scenario
from softgrain.io import SeriesWriter, read_series, write_points_vtu

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "examples" / "single_grain" / "demo.toml"

MU = 1.5e6
ALPHA, Z0_PLANT, SMALL_Z0 = 0.55, 3.9, 6.0  # eq. 21: Z = Z0 + z0 (Φ − Φ0)^α
C1 = 0.8
PHI_START, DPHI, ROWS, JAM_ROW = 0.76, 0.002, 111, 30  # Φ_k = 0.76 + 0.002 k, Φ0 at row 30
WIDTH = 0.1  # m, box width
SERIES_COLUMNS = [
    "step", "time", "phi", "vertical_strain", "log_volume_ratio", "stress", "stress_over_pwave",
    "coordination_number", "coordination_number_no_rattlers", "gamma_eq_std", "gamma_eq_exkurt",
    "J_std", "J_exkurt", "grain_volume", "bottom_wall_force_y", "top_wall_force_y",
]  # fmt: skip


def write_scenario(run: Path, lam: float, mu: float = MU) -> None:
    """A valid resolved scenario.toml (the demo's, with material λ and μ)."""
    s = load_scenario(DEMO, [f"material.rubber.lambda={lam!r}", f"material.rubber.mu={mu!r}"])
    (run / "scenario.toml").write_text(s.to_toml(), encoding="utf-8")


def synthetic_series(lam: float, *, phi0: float | None = None, c2: float | None = None,
                     noise: float = 0.0, seed: int = 0, jams: bool = True,
                     transient: bool = True) -> dict[str, np.ndarray]:
    """Columns of a compaction series with the planted constants.

    ``phi0`` (default: Φ of row JAM_ROW) is the jamming point of the models; ``c2``
    defaults to −ln Φ0 + 0.02 (σ > 0 already at Φ0; eq. 23 with σ > 0 in
    compression). ``noise`` multiplies Z of the rows strictly between the jamming
    row and the last one (Z0 and Z1 anchor eq. 21 and are taken as exact), and
    then σ (computed from that Z) of every jammed row, by 1 + noise·N(0, 1).
    ``transient``: rows 10–12 carry a short-lived contact network with stress
    (the criterion must skip it). ``jams=False``: no stress and no network at the end.
    """
    rng = np.random.default_rng(seed)
    M_p, K_p = lam + 2 * MU, lam + MU
    k = np.arange(ROWS)
    phi = PHI_START + DPHI * k
    phi0 = float(phi[JAM_ROW]) if phi0 is None else phi0
    c2 = -math.log(phi0) + 0.02 if c2 is None else c2
    jammed = phi >= phi0 - 1e-12
    if not jams:
        jammed[:] = False
    z = np.where(jammed, analysis.coordination_model(phi, phi0, Z0_PLANT, SMALL_Z0, ALPHA), 0.0)
    i_jam = int(np.argmax(jammed)) if jammed.any() else ROWS
    if noise:
        inner = (k > i_jam) & (k < ROWS - 1)
        z[inner] *= 1 + noise * rng.standard_normal(inner.sum())
    s = np.where(jammed, analysis.stress_model(phi, np.where(jammed, z, 1.0), C1, c2, M_p, K_p), 0.0)
    if noise:
        s[jammed] *= 1 + noise * rng.standard_normal(jammed.sum())
    if transient:
        z[10:13], s[10:13] = 2.0, 2e-4
    vol_ratio = np.exp(-np.clip(phi - phi0, 0, None) * 1.5 / (1 + lam / 1e6))
    vs = 1e-3 * vol_ratio
    h = vs / (WIDTH * phi)
    x = np.clip(phi - phi0, 0, None)
    return {
        "step": k * 100, "time": k * 1e-5, "phi": phi,
        "vertical_strain": np.log(h / h[0]), "log_volume_ratio": np.log(vol_ratio),
        "stress": s * M_p, "stress_over_pwave": s, "coordination_number": z * 1.05,
        "coordination_number_no_rattlers": z, "gamma_eq_std": 0.5 * x, "gamma_eq_exkurt": 1.0 + 20 * x,
        "J_std": 0.1 * x / (1 + lam / 1e6), "J_exkurt": 3.0 - 10 * x, "grain_volume": vs,
        "bottom_wall_force_y": -s * M_p * WIDTH, "top_wall_force_y": s * M_p * WIDTH,
    }


def _grain_points(steps: int = 2):
    """Material points of three ring-discretised grains, initial and compressed."""
    pts, gid = [], []
    for g, (cx, cy, r) in enumerate([(0.02, 0.02, 0.015), (0.05, 0.02, 0.012), (0.035, 0.045, 0.013)]):
        for rr in np.linspace(0.1, 1.0, 5) * r:
            n = max(6, int(2 * np.pi * rr / 0.002))
            a = np.linspace(0, 2 * np.pi, n, endpoint=False)
            pts.append(np.column_stack([cx + rr * np.cos(a), cy + rr * np.sin(a)]))
            gid.append(np.full(n, g))
    return np.concatenate(pts), np.concatenate(gid)


def write_frame(path: Path, squash: float) -> None:
    x0, gid = _grain_points()
    x = x0 * np.array([1.0 + 0.5 * squash, 1.0 - squash])
    n = len(x)
    r = np.hypot(*(x0 - x0.mean(axis=0)).T)
    write_points_vtu(path, x, {
        "grain_id": gid, "displacement": x - x0, "velocity": np.zeros((n, 2)),
        "cauchy_stress": np.zeros((n, 2, 2)), "J": 1.0 - squash * r / r.max(),
        "gamma_eq": squash * r / r.max(), "contact_force": np.zeros((n, 2)),
    })  # fmt: skip


def make_compaction_run(path: Path, lam: float, frames: bool = True, **kw) -> Path:
    """A fake compaction run directory: scenario.toml, series.csv, frames/ (first and last)."""
    path.mkdir(parents=True)
    write_scenario(path, lam)
    series = synthetic_series(lam, **kw)
    with SeriesWriter(path / "series.csv", SERIES_COLUMNS) as w:
        for i in range(ROWS):
            w.append({c: (int(series[c][i]) if c == "step" else float(series[c][i])) for c in SERIES_COLUMNS})
    if frames:
        (path / "frames").mkdir()
        write_frame(path / "frames" / f"points_{0:08d}.vtu", 0.0)
        write_frame(path / "frames" / f"points_{int(series['step'][-1]):08d}.vtu", 0.2)
    return path


def _planted(lam, phi0=None):
    phi = PHI_START + DPHI * np.arange(ROWS)
    phi0 = phi[JAM_ROW] if phi0 is None else phi0
    phi1 = phi[-1]
    return {"phi0": phi0, "phi1": phi1, "alpha": ALPHA, "Z0": Z0_PLANT,
            "Z1": Z0_PLANT + SMALL_Z0 * (phi1 - phi0) ** ALPHA, "z0": SMALL_Z0,
            "c1": C1, "c2": -math.log(phi0) + 0.02}


# --------------------------------------------------------------------------- fits
@pytest.mark.parametrize("lam", [0.0, 3e6, 100e6])
def test_noise_free_fits_recover_planted_constants(tmp_path, lam):
    run = make_compaction_run(tmp_path / "run", lam)
    r = analysis.analyse(run)
    want = _planted(lam)
    assert r["note"] is None
    assert r["jamming_row"] == JAM_ROW and r["jamming_step"] == 100 * JAM_ROW
    assert r["z_column"] == "coordination_number_no_rattlers"
    assert r["M_p"] == lam + 2 * MU and r["K_p"] == lam + MU
    for key, value in want.items():
        assert r[key] == pytest.approx(value, rel=1e-6), key
    assert r["power_law_rows"] == ROWS - 1 - JAM_ROW and r["stress_rows"] == ROWS - JAM_ROW


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_noisy_fits_within_three_standard_uncertainties(tmp_path, seed):
    lam = 3e6
    r = analysis.analyse(make_compaction_run(tmp_path / "run", lam, noise=0.01, seed=seed))
    want = _planted(lam)
    assert r["jamming_row"] == JAM_ROW
    for key in ("alpha", "z0", "c1", "c2"):
        std = r[f"{key}_std"]
        assert 0 < std < 0.1 * abs(want[key]), key  # a real, informative uncertainty
        assert abs(r[key] - want[key]) <= 3 * std, (key, r[key], want[key], std)


def test_fit_functions_directly():
    x = np.linspace(0.01, 1, 40)
    alpha, std, rms = analysis.fit_power_law(x, x**0.3)
    assert alpha == pytest.approx(0.3, rel=1e-9) and rms < 1e-12
    with pytest.raises(ValueError):
        analysis.fit_power_law(x[:2], x[:2])
    phi = np.linspace(0.85, 0.99, 30)
    z = 4 + 3 * (phi - 0.85) ** 0.5
    s = analysis.stress_model(phi, z, 1.7, 0.17, 5e6, 3e6)
    assert np.all(s > 0)
    got = analysis.fit_stress_model(phi, z, s, 5e6, 3e6)
    assert got["c1"] == pytest.approx(1.7, rel=1e-8) and got["c2"] == pytest.approx(0.17, rel=1e-8)


# --------------------------------------------------------------------------- jamming
@pytest.mark.parametrize("phi0", [0.8205, 0.8213, 0.8219])
def test_jamming_point_between_rows_found_within_one_row(tmp_path, phi0):
    # c2 = −ln Φ0: σ = 0 exactly at the planted Φ0, which lies between rows 30 and 31
    run = make_compaction_run(tmp_path / "run", 3e6, phi0=phi0, c2=-math.log(phi0), frames=False)
    r = analysis.analyse(run)
    assert abs(r["phi0"] - phi0) <= DPHI
    assert r["jamming_row"] == JAM_ROW + 1  # the first row after the planted point
    assert np.isfinite(r["alpha"]) and np.isfinite(r["c1"]) and np.isfinite(r["c2"])


def test_transient_network_before_jamming_is_skipped():
    s = synthetic_series(3e6, transient=True)
    i = analysis.jamming_index(s["phi"], s["stress_over_pwave"], s["coordination_number_no_rattlers"])
    assert i == JAM_ROW
    # a dip of Z to 0 after jamming restarts the stretch
    z = s["coordination_number_no_rattlers"].copy()
    z[50] = 0.0
    assert analysis.jamming_index(s["phi"], s["stress_over_pwave"], z) == 51
    # the threshold is the named constant
    sig = s["stress_over_pwave"].copy()
    sig[JAM_ROW] = analysis.JAMMING_STRESS
    assert analysis.jamming_index(s["phi"], sig, s["coordination_number_no_rattlers"]) == JAM_ROW + 1


def test_never_jammed_run_gives_nan_and_note(tmp_path):
    run = make_compaction_run(tmp_path / "loose", 3e6, jams=False, frames=False)
    r = analysis.analyse(run)
    assert r["jamming_row"] is None and r["jamming_step"] is None
    for key in ("phi0", "Z0", "phi1", "Z1", "alpha", "alpha_std", "z0", "c1", "c2", "c1_std", "c2_std"):
        assert math.isnan(r[key]), key
    assert "never jammed" in r["note"]
    path = analysis.write_analysis(run)
    data = json.loads(path.read_text())  # strict JSON: NaN written as null
    assert data["phi0"] is None and data["alpha"] is None and "never jammed" in data["note"]
    assert "never jammed" in analysis.format_table([r])


def test_too_few_jammed_rows_and_no_phi():
    s = synthetic_series(3e6)
    short = {k: v[: JAM_ROW + 2] for k, v in s.items()}
    r = analysis.analyse_series(short, 3e6, MU)
    assert r["jamming_row"] == JAM_ROW and math.isnan(r["alpha"]) and math.isnan(r["c1"])
    assert "eq. 21 not fitted" in r["note"] and "eq. 23 not fitted" in r["note"]
    nophi = {k: v for k, v in s.items() if k != "phi"}
    r = analysis.analyse_series(nophi, 3e6, MU)
    assert r["jamming_row"] is None and "no finite phi" in r["note"]
    # without the rattler-free column Z falls back to coordination_number, and says so
    fallback = {k: v for k, v in s.items() if k != "coordination_number_no_rattlers"}
    r = analysis.analyse_series(fallback, 3e6, MU)
    assert r["z_column"] == "coordination_number" and "rattlers" in r["note"]
    assert r["alpha"] == pytest.approx(ALPHA, rel=1e-6)


# --------------------------------------------------------------------------- output
def test_write_analysis_and_table(tmp_path):
    a = make_compaction_run(tmp_path / "nh_lambda3", 3e6, frames=False)
    b = make_compaction_run(tmp_path / "nh_lambda100", 100e6, frames=False)
    path = analysis.write_analysis(a)
    assert path == a / "analysis.json"
    data = json.loads(path.read_text())
    assert data["alpha"] == pytest.approx(ALPHA, rel=1e-6) and data["jamming_row"] == JAM_ROW
    assert data["jamming_criterion"] == analysis.JAMMING_CRITERION
    assert not list(a.glob(".*sgtmp*"))  # atomic write leaves no temporary file
    table = analysis.format_table([analysis.analyse(a), analysis.analyse(b)])
    assert "nh_lambda3 (λ = 3 MPa)" in table and "nh_lambda100 (λ = 100 MPa)" in table
    assert "α (eq. 21)" in table and "c2 (eq. 23)" in table
    assert "0.550000 ± <1e-06" in table  # noise-free α: its round-off uncertainty is below 6 digits


def test_format_value():
    """Value and uncertainty to the uncertainty's second significant digit, at most
    six significant digits of the value, whatever the round-off in either."""
    f = analysis.format_value
    assert f(0.51234, 0.0123) == "0.512 ± 0.012"
    assert f(12.3456, 1.5) == "12.3 ± 1.5"
    assert f(-12.3456, 1.5) == "-12.3 ± 1.5"
    assert f(1234.5, 56.0) == "1234 ± 56"
    assert f(0.02, 0.5) == "0.02 ± 0.50"  # uncertainty larger than the value
    # Round-off-size uncertainties: the same text on any machine's last bits.
    assert f(0.549999999999999933, 4.1e-17) == "0.550000 ± <1e-06"
    assert f(0.5500000000000001, 3e-16) == "0.550000 ± <1e-06"
    assert f(0.55, 0.0) == "0.550000 ± <1e-06"
    assert f(3.9e6, 1e-9) == "3900000 ± <1e+01"
    assert f(0.55, 1.2e-6) == "0.550000 ± 0.000001"  # rounded to the value's sixth digit
    assert f(0.0, 0.0) == "0 ± 0"
    assert f(0.0, 0.0123) == "0.000 ± 0.012"
    assert f(float("nan"), 0.1) == "-"
    assert f(None) == "-"
    assert f(2.5, float("nan")) == "2.5"


def test_missing_files(tmp_path):
    from softgrain.errors import OutputError

    (tmp_path / "empty").mkdir()
    with pytest.raises(OutputError, match="series.csv"):
        analysis.analyse(tmp_path / "empty")
    run = make_compaction_run(tmp_path / "run", 3e6, frames=False)
    (run / "scenario.toml").unlink()
    with pytest.raises(OutputError, match="scenario.toml"):
        analysis.analyse(run)


def test_a_run_that_ended_early_says_so(tmp_path):
    """Issue 14: `analyse` fitted a run stopped by a failed step without a word. Its last row
    reaches none of the scenario's stops (the demo's: 2 mm of top-wall travel), so the result
    has ``ended_early`` and a note naming the stop, and the table carries it; the same run
    with its stop reached has neither, and a series without the stop's column cannot tell."""
    run = make_compaction_run(tmp_path / "early", 3e6, frames=False)
    series = read_series(run / "series.csv")
    scenario = load_scenario(run / "scenario.toml")
    def with_travel(travel):
        return dict(series, top_wall_displacement=np.linspace(0.0, travel, len(series["step"])))

    assert "reaches none of its stops (stop.wall_displacement = 0.002 m)" in analysis.ended_early(
        with_travel(1.2e-3), scenario)  # fmt: skip
    assert analysis.ended_early(with_travel(2e-3), scenario) is None
    with SeriesWriter(run / "series.csv", [*SERIES_COLUMNS, "top_wall_displacement"]) as w:
        for i in range(ROWS):
            row = {c: (int(series[c][i]) if c == "step" else float(series[c][i])) for c in SERIES_COLUMNS}
            w.append(row | {"top_wall_displacement": 1.2e-3 * i / (ROWS - 1)})
    r = analysis.analyse(run)
    assert r["ended_early"] and "the run ended early" in r["note"] and "stop.wall_displacement = 0.002 m" in r["note"]
    assert r["alpha"] == pytest.approx(ALPHA, rel=1e-6), "the fits are still made, and flagged by the note"
    assert "the run ended early" in analysis.format_table([r])
    assert analysis.ended_early(series, scenario) is None  # no top_wall_displacement column


def test_undetermined_fits_are_named_in_the_table():
    r = {"run": "r", "lambda": 3e6, "alpha": 8.5, "alpha_std": 6.0, "z0": 5.5e17, "z0_std": 1e18,
         "c1": 0.04, "c1_std": 0.001}  # fmt: skip
    notes = analysis.format_table([r]).split("notes:")[1]
    # α and z0 within ±1σ span more than a factor of 3; c1 does not; c2 is not fitted (NaN).
    assert "r (λ = 3 MPa): α (eq. 21), z0 (eq. 21) not determined by the rows" in notes
    assert "c1" not in notes and "c2" not in notes
