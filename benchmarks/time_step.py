"""Time to solution against Δt, with the curve differences beside each time.

Runs the §6.1 single grain (examples/single_grain/demo.toml: h = D/20, λ = 100 MPa,
2 mm of top-wall travel) and the 30-grain compaction (examples/compaction/small.toml,
to Φ = 0.88) at a reference Δt and at larger ones, each with the adaptive step
(``time.dt`` = ``time.dt_max`` = the Δt of the row, or with ``--dt-max`` a row's Δt grows
from its own up to that after easy steps; failed steps are retried at half).
``--paper`` adds the paper's scheme (coupling "paper", node detection and normals, bilinear
shape functions) at the reference Δt, fixed as in the paper (``time.dt_min`` = Δt: a step that
fails ends the run). A run that stops early reports how far it got (``reached``: its last
time over the reference's) and the wall time it would take at its own pace to the end
(``projected_s``, its wall time over ``reached``); ``vs_paper`` is the paper's scheme's projected time over
each run's. Prints each run as it finishes, then one table per case, and writes
benchmark-results/time_step.json.

The paper's scheme at 0.1 µs takes tens of minutes, so every finished run is kept under
``--cache`` (its series and wall time, keyed by case, scheme, Δt, threads and the commit)
and an interrupted benchmark started again with the same arguments on the same clean
commit picks up where it stopped.

The curve differences are taken on window means (weighted by the window's axis, so that
steps of different sizes count by their length: `window_means`), since contact rows switch
on one at a time and the force steps with them (issue 12): for the grain, the plate force
F = (F_top − F_bottom)/2 averaged over windows of 0.25 mm of top-wall travel centred at 0.5
… 2 mm (``--grain-window`` sets their width, within the same 0.375–2.125 mm), as a largest
relative difference to the reference's windows; for the compaction,
σ/M_p and the rattler-free Z averaged over windows of 0.01 in Φ from 0.80 to 0.87, as the
largest difference relative to the reference's last window (σ/M_p) and the largest absolute
difference (Z); the grain's are also printed window by window, with the kinetic over the
strain energy in its last window (``kinetic_over_strain``: what of the vibration the wall's
impact set off the run's Δt keeps). ``--set KEY=VALUE`` applies
an override to every run (e.g. ``discretisation.shape_functions=quadratic_bspline``).
Asserts nothing.

    .venv/bin/python benchmarks/time_step.py [--grain-dts 1e-6 1e-5 1e-4 3e-4]
        [--compaction-dts 1e-6 1e-5 5e-5 1e-4] [--dt-max 1e-4] [--paper] [--threads 2] [--cases grain compaction]
        [--grain-window 0.25e-3] [--set KEY=VALUE ...] [--results benchmark-results/time_step.json]
        [--cache benchmark-results/time_step]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import time
from pathlib import Path

import numpy as np

from softgrain.config import load_scenario
from softgrain.io import atomic_write_text
from softgrain.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
GRAIN = ROOT / "examples" / "single_grain" / "demo.toml"
COMPACTION = ROOT / "examples" / "compaction" / "small.toml"
# The paper's method: its coupling, contact nodes and normals, on its bilinear grid.
PAPER = ["solver.coupling=paper", "solver.contact_detection=node", "solver.contact_normal=node",
         "discretisation.shape_functions=bilinear"]  # fmt: skip


def commit() -> str:
    """The commit the runs are of: a cached run is reused only by the same, clean commit."""
    git = ["git", "-C", str(ROOT)]
    try:
        dirty = subprocess.run([*git, "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True)
        head = subprocess.run([*git, "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True)
    except OSError:
        return "uncommitted"
    return head.stdout.strip() if head.returncode == 0 and not dirty.stdout.strip() else "uncommitted"


COMMIT = commit()


def cached_run(cache: Path, case: str, scheme: str, path: Path, dt: float, threads: int, sets: list[str]) -> dict:
    """``run``, or the copy of it kept under ``cache`` by an earlier, interrupted benchmark."""
    tag = "-" + hashlib.sha256("\n".join(sets).encode()).hexdigest()[:12] if sets else ""
    file = cache / f"{case}-{scheme}-dt{dt!r}-threads{threads}{tag}-{COMMIT}.npz"
    if COMMIT != "uncommitted" and file.exists():
        with np.load(file, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            return {**meta, "series": {k[len("series/"):]: z[k] for k in z.files if k.startswith("series/")}}
    overrides = [*sets, *PAPER, f"time.dt_min={dt!r}"] if scheme == "paper" else list(sets)
    r = {**run(path, dt, overrides, threads), "scheme": scheme}
    cache.mkdir(parents=True, exist_ok=True)
    meta = json.dumps({k: v for k, v in r.items() if k != "series"})
    tmp = file.with_suffix(".tmp.npz")
    np.savez(tmp, meta=meta, **{f"series/{k}": v for k, v in r["series"].items()})
    tmp.replace(file)
    return r


def run(path: Path, dt: float, overrides: list[str], threads: int) -> dict:
    sets = [f"time.dt={dt!r}", "output.every=1", "output.vtk_every=0", f"solver.threads={threads}", *overrides]
    sim = Simulation(load_scenario(path, sets))
    rows: list[dict] = []
    start = time.perf_counter()
    try:
        sim.run([lambda _s, row: rows.append(row)])
        failed = None
    except Exception as e:  # a failed run is a result too: say where it stopped
        failed = str(e).splitlines()[0]
    wall = time.perf_counter() - start
    series = {c: np.array([r[c] for r in rows]) for c in sim.columns}
    return {"dt": dt, "wall_s": wall, "steps": int(series["step"][-1]), "retries": int(series["retries"][-1]),
            "smallest_dt": float(series["dt"].min()), "failed": failed, "series": series}  # fmt: skip


def window_means(x: np.ndarray, y: np.ndarray, centres: np.ndarray, half: float) -> np.ndarray:
    """Means of y over the windows |x − c| ≤ half, weighted by x: ∫y dx over the part of the
    window the run covers (trapezoids, y interpolated at its ends) over that part's length.
    A plain mean of the samples would weight each stretch by its steps, so a run whose Δt
    grows across a window (``--dt-max``) would count the window's start, where its steps are
    short, far more than its end. NaN where no sample falls."""
    order = np.argsort(x, kind="stable")
    x, y = x[order], y[order]
    means = []
    for c in centres:
        lo, hi = max(c - half, x[0]), min(c + half, x[-1])
        if not np.any(np.abs(x - c) <= half) or hi <= lo:
            means.append(np.nan)
            continue
        xs = np.concatenate([[lo], x[(x > lo) & (x < hi)], [hi]])
        ys = np.interp(xs, x, y)
        means.append(float(np.sum((ys[1:] + ys[:-1]) * np.diff(xs)) / (2 * (hi - lo))))
    return np.array(means)


GRAIN_WINDOWS = np.arange(0.5e-3, 2.01e-3, 0.25e-3)
#: The top-wall travel the grain's windows cover (m).
GRAIN_SPAN = (0.375e-3, 2.125e-3)


def grain_windows(width: float) -> np.ndarray:
    """Centres, every 0.25 mm, of the windows of ``width`` of top-wall travel within GRAIN_SPAN
    (GRAIN_WINDOWS for the default 0.25 mm)."""
    lo, hi = GRAIN_SPAN[0] + width / 2, GRAIN_SPAN[1] - width / 2
    return np.arange(lo, hi + 1e-9, 0.25e-3)


def grain_curve(series: dict, width: float = 0.25e-3) -> np.ndarray:
    force = (series["top_wall_force_y"] - series["bottom_wall_force_y"]) / 2
    return window_means(series["top_wall_displacement"], force, grain_windows(width), width / 2)


def grain_vibration(series: dict) -> float:
    """Kinetic over strain energy in the last window: what of the impact's vibration the run keeps."""
    last = GRAIN_WINDOWS[-1:]
    d = series["top_wall_displacement"]
    kinetic, strain = (window_means(d, series[c], last, 0.125e-3)[0] for c in ("kinetic_energy", "strain_energy"))
    return float(kinetic / strain)


def compaction_curves(series: dict) -> tuple[np.ndarray, np.ndarray]:
    centres = np.arange(0.80, 0.871, 0.01)
    phi = series["phi"]
    return (window_means(phi, series["stress_over_pwave"], centres, 0.005),
            window_means(phi, series["coordination_number_no_rattlers"], centres, 0.005))


def compaction_differences(curves: tuple, reference: tuple) -> tuple[float, float]:
    """The largest difference of σ/M_p relative to the reference's last window, and of Z."""
    (s, z), (s_ref, z_ref) = curves, reference
    return (float(np.nanmax(np.abs(s - s_ref)) / abs(s_ref[~np.isnan(s_ref)][-1])),
            float(np.nanmax(np.abs(z - z_ref))))  # fmt: skip


def table(title: str, runs: list[dict], columns: list[str]) -> None:
    print(f"\n{title}")
    print("  " + "  ".join(f"{c:>14}" for c in columns))
    for r in runs:
        cells = [r.get(c) for c in columns]
        print("  " + "  ".join(f"{c:>14.4g}" if isinstance(c, float) else f"{str(c):>14}" for c in cells))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grain-dts", type=float, nargs="+", default=[1e-6, 1e-5, 1e-4, 3e-4])
    ap.add_argument("--compaction-dts", type=float, nargs="+", default=[1e-6, 1e-5, 5e-5, 1e-4])
    ap.add_argument("--paper", action="store_true", help="also the paper's scheme at the reference Δt")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--cases", nargs="+", choices=["grain", "compaction"], default=["grain", "compaction"])
    ap.add_argument("--results", type=Path, default=ROOT / "benchmark-results" / "time_step.json")
    ap.add_argument("--cache", type=Path, default=ROOT / "benchmark-results" / "time_step")
    ap.add_argument("--dt-max", type=float, default=None,
                    help="let every row but the reference grow its Δt up to this (time.dt_max; default: its own Δt)")
    ap.add_argument("--grain-window", type=float, default=0.25e-3, metavar="M",
                    help="width of the grain's windows of top-wall travel (m; default 0.25 mm); a window as long "
                         "as the grain's rocking between the plates (about 0.5 mm at 0.5 m/s) averages it out")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="a scenario override for every run (repeatable), e.g. discretisation.shape_functions=...")
    args = ap.parse_args()

    results = {}
    for name, path, dts, stats in (("single_grain", GRAIN, args.grain_dts, "grain"),
                                   ("compaction_small", COMPACTION, args.compaction_dts, "compaction")):  # fmt: skip
        if stats not in args.cases:
            continue
        plan = [("default", dt) for dt in dts] + ([("paper", dts[0])] if args.paper else [])
        runs = []
        for k, (scheme, dt) in enumerate(plan):
            grow = [f"time.dt_max={args.dt_max!r}"] if args.dt_max and k > 0 and scheme == "default" else []
            runs.append(cached_run(args.cache, name, scheme, path, dt, args.threads, [*args.sets, *grow]))
            r = runs[-1]
            print(f"{name} {scheme} Δt = {dt:g} s: {r['wall_s']:.1f} s, {r['steps']} steps, {r['retries']} retries"
                  + (f", failed: {r['failed']}" if r["failed"] else ""), flush=True)  # fmt: skip
        ref = runs[0]
        for r in runs:
            r["speedup"] = ref["wall_s"] / r["wall_s"]
            r["reached"] = float(r["series"]["time"][-1] / ref["series"]["time"][-1])
            r["projected_s"] = r["wall_s"] / r["reached"]
        paper = [r for r in runs if r["scheme"] == "paper"]
        for r in runs:
            r["vs_paper"] = paper[0]["projected_s"] / r["wall_s"] if paper else float("nan")
            if stats == "grain":
                f, f_ref = grain_curve(r["series"], args.grain_window), grain_curve(ref["series"], args.grain_window)
                r["force_windows"] = [float(x) for x in f / f_ref - 1]
                r["force_diff"] = float(np.nanmax(np.abs(f / f_ref - 1)))
                r["kinetic_over_strain"] = grain_vibration(r["series"])
            else:
                curves = compaction_curves(r["series"]), compaction_curves(ref["series"])
                r["stress_diff"], r["Z_diff"] = compaction_differences(*curves)
        diffs = ["force_diff", "kinetic_over_strain"] if stats == "grain" else ["stress_diff", "Z_diff"]
        table(f"{name} (reference: Δt = {dts[0]:g} s, the first row)", runs,
              ["scheme", "dt", "wall_s", "speedup", "vs_paper", "steps", "retries", "smallest_dt", "reached",
               "projected_s", *diffs])  # fmt: skip
        if stats == "grain":
            centres = ", ".join(f"{1e3 * c:g}" for c in grain_windows(args.grain_window))
            print(f"  F against the reference per window ({1e3 * args.grain_window:g} mm of top-wall travel "
                  f"centred at {centres} mm), %:")
            for r in runs:
                print(f"  {r['scheme']:>8} Δt = {r['dt']:<8g}" + "".join(f"{100 * x:+7.2f}" for x in r["force_windows"]))
        for r in runs:
            if r["failed"]:
                print(f"  Δt = {r['dt']:g} s ({r['scheme']}) failed: {r['failed']}")
        results[name] = [{k: v for k, v in r.items() if k != "series"} for r in runs]
    args.results.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.results, json.dumps(results, indent=2) + "\n")
    print(f"\nwrote {args.results}")


if __name__ == "__main__":
    main()
