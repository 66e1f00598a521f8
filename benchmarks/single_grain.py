"""Single-grain benchmark (paper §6.1 set-up): cost of the implicit step.

For 2–3 grid resolutions, runs the demo scenario (Neo-Hookean, λ = 100 MPa,
top wall 0.5 m/s, Δt = 1 µs) for a fixed top-wall travel and prints material
points, steps per second, Newton and contact iterations per step, the time per
material point per Newton iteration split into assembly (stress, tangent,
residual, K), factorisation, triangular solves, transfers (P2G + G2P) and
contact (detection + compliance + update), and — measured in the same run —
the time of one plain explicit update (stress + P2G + G2P, same kernels) per
material point, with the ratio of the two. Prints; asserts nothing.

Each resolution runs ``--repeats`` times (default 3) and the fastest run is shown, its
yardstick the fastest of all runs' trials: on this shared 2-core machine one run's total
and its yardstick each move by up to 30 % from run to run, and the fastest is the one
least slowed by anything else. Since the two fastest need not come from the same moment,
the last column also times the explicit update every ``WINDOW`` steps, right after them,
and gives the median and quartiles over all runs of those windows' ratios of a step's own
time per Newton iteration to it (the windows differ in their mix of set-up and
iterations, so their ratios spread even on a quiet machine).

    .venv/bin/python benchmarks/single_grain.py [--travel 5e-4] [--cells 2e-3 1e-3 5e-4] [--threads 1]
        [--repeats 3] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from softgrain.config import load_scenario
from softgrain.simulation import Simulation

DEMO = Path(__file__).resolve().parents[1] / "examples" / "single_grain" / "demo.toml"
PHASES = ("assembly", "factorisation", "solve", "transfers", "contact")
#: Steps between two timings of the explicit update, and its repeats each time: the ratio
#: of a window's Newton iterations to the explicit update timed right after them compares
#: the two under the same load of the machine, which moves either by up to a half.
WINDOW, BURST = 10, 20


def measure(cell: float, travel: float, threads: int, sets: list[str]) -> dict:
    scenario = load_scenario(DEMO, [f"discretisation.cell_size={cell}", f"stop.wall_displacement={travel}",
                                    f"solver.threads={threads}", *sets])  # fmt: skip
    sim = Simulation(scenario)
    n_points = len(sim.model.points()["J"])
    totals = dict.fromkeys(PHASES, 0.0)
    steps = newton = contact = 0
    ratios, window = [], [0.0, 0]  # the window's step time and Newton iterations
    aside = 0.0  # the interleaved yardsticks' time, not the run's
    start = time.perf_counter()
    while not sim.finished():
        before = time.perf_counter()
        report = sim.model.step()
        window[0] += time.perf_counter() - before
        window[1] += report["newton_iterations"]
        steps += 1
        newton += report["newton_iterations"]
        contact += report["contact_iterations"]
        for k in PHASES:
            totals[k] += report["timings"][k]
        if steps % WINDOW == 0 and window[1]:
            timed = time.perf_counter()
            ratios.append(window[0] / window[1] / yardstick(sim, BURST))
            window, aside = [0.0, 0], aside + time.perf_counter() - timed
    wall = time.perf_counter() - start - aside
    # The explicit yardstick runs on a copy of the final state; its cost does not
    # depend on Δt, so a Δt far below its stability limit keeps the copy intact.
    # The fastest of five trials: a 20 ms measurement is easily slowed by anything else running.
    explicit = yardstick(sim, 200)
    per = 1e6 / (n_points * newton)  # µs per point per Newton iteration
    return {
        "cell": cell, "points": n_points, "steps": steps, "steps_per_s": steps / wall,
        "newton_per_step": newton / steps, "contact_per_step": contact / steps,
        "us_total": wall * per, **{f"us_{k}": totals[k] * per for k in PHASES},
        "us_explicit": explicit * 1e6 / n_points, "ratios": ratios,
    }  # fmt: skip


def yardstick(sim: Simulation, repeats: int) -> float:
    """Wall time (s) of one explicit update of the grain, the fastest of five trials of
    ``repeats`` each."""
    return min(sim.model.time_explicit_update(0, 1e-12, repeats) for _ in range(5)) / repeats


def fastest(runs: list[dict]) -> dict:
    """The run of least total time per point and iteration, with the fastest yardstick of all
    and the windows' ratios of all runs."""
    best = min(runs, key=lambda r: r["us_total"])
    return {**best, "us_explicit": min(r["us_explicit"] for r in runs),
            "ratios": [x for r in runs for x in r["ratios"]]}  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--travel", type=float, default=5e-4, help="top-wall travel per resolution (m)")
    p.add_argument("--cells", type=float, nargs="+", default=[2e-3, 1e-3, 5e-4], help="cell sizes (m)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--repeats", type=int, default=3, help="runs per resolution; the fastest is shown")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a scenario override")
    args = p.parse_args()
    rows = [fastest([measure(c, args.travel, args.threads, args.set) for _ in range(args.repeats)]) for c in args.cells]
    head = ["h (mm)", "points", "steps/s", "newton/step", "contact/step", "µs/pt/it", *[f"{k}" for k in PHASES],
            "explicit µs/pt", "implicit it / explicit", "interleaved: median (quartiles)"]  # fmt: skip
    print(" | ".join(head))
    print(" | ".join("---" for _ in head))
    for r in rows:
        cells = [f"{r['cell'] * 1e3:g}", f"{r['points']}", f"{r['steps_per_s']:.1f}", f"{r['newton_per_step']:.2f}",
                 f"{r['contact_per_step']:.2f}", f"{r['us_total']:.3f}", *[f"{r[f'us_{k}']:.3f}" for k in PHASES],
                 f"{r['us_explicit']:.3f}", f"{r['us_total'] / r['us_explicit']:.1f}", interleaved(r["ratios"])]  # fmt: skip
        print(" | ".join(cells))
    print("\nµs/pt/it: wall time of the run per material point per Newton iteration (all included);"
          " the phase columns split it (their sum is below the total by the Python loop and bookkeeping)."
          f" interleaved: a step's own time per Newton iteration over the explicit update timed right after"
          f" it, every {WINDOW} steps, over the windows of all runs.")


def interleaved(ratios: list[float]) -> str:
    q1, median, q3 = statistics.quantiles(ratios, n=4) if len(ratios) > 1 else ratios * 3
    return f"{median:.2f} ({q1:.2f}–{q3:.2f})"


if __name__ == "__main__":
    main()
