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
least slowed by anything else.

    .venv/bin/python benchmarks/single_grain.py [--travel 5e-4] [--cells 2e-3 1e-3 5e-4] [--threads 1]
        [--repeats 3] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from softgrain.config import load_scenario
from softgrain.simulation import Simulation

DEMO = Path(__file__).resolve().parents[1] / "examples" / "single_grain" / "demo.toml"
PHASES = ("assembly", "factorisation", "solve", "transfers", "contact")


def measure(cell: float, travel: float, threads: int, sets: list[str]) -> dict:
    scenario = load_scenario(DEMO, [f"discretisation.cell_size={cell}", f"stop.wall_displacement={travel}",
                                    f"solver.threads={threads}", *sets])  # fmt: skip
    sim = Simulation(scenario)
    n_points = len(sim.model.points()["J"])
    totals = dict.fromkeys(PHASES, 0.0)
    steps = newton = contact = 0
    start = time.perf_counter()
    while not sim.finished():
        report = sim.model.step()
        steps += 1
        newton += report["newton_iterations"]
        contact += report["contact_iterations"]
        for k in PHASES:
            totals[k] += report["timings"][k]
    wall = time.perf_counter() - start
    # The explicit yardstick runs on a copy of the final state; its cost does not
    # depend on Δt, so a Δt far below its stability limit keeps the copy intact.
    # The fastest of five trials: a 20 ms measurement is easily slowed by anything else running.
    repeats = 200
    explicit = min(sim.model.time_explicit_update(0, 1e-12, repeats) for _ in range(5)) / repeats
    per = 1e6 / (n_points * newton)  # µs per point per Newton iteration
    return {
        "cell": cell, "points": n_points, "steps": steps, "steps_per_s": steps / wall,
        "newton_per_step": newton / steps, "contact_per_step": contact / steps,
        "us_total": wall * per, **{f"us_{k}": totals[k] * per for k in PHASES},
        "us_explicit": explicit * 1e6 / n_points,
    }  # fmt: skip


def fastest(runs: list[dict]) -> dict:
    """The run of least total time per point and iteration, with the fastest yardstick of all."""
    best = min(runs, key=lambda r: r["us_total"])
    return {**best, "us_explicit": min(r["us_explicit"] for r in runs)}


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
            "explicit µs/pt", "implicit it / explicit"]  # fmt: skip
    print(" | ".join(head))
    print(" | ".join("---" for _ in head))
    for r in rows:
        cells = [f"{r['cell'] * 1e3:g}", f"{r['points']}", f"{r['steps_per_s']:.1f}", f"{r['newton_per_step']:.2f}",
                 f"{r['contact_per_step']:.2f}", f"{r['us_total']:.3f}", *[f"{r[f'us_{k}']:.3f}" for k in PHASES],
                 f"{r['us_explicit']:.3f}", f"{r['us_total'] / r['us_explicit']:.1f}"]  # fmt: skip
        print(" | ".join(cells))
    print("\nµs/pt/it: wall time of the run per material point per Newton iteration (all included);"
          " the phase columns split it (their sum is below the total by the Python loop and bookkeeping).")


if __name__ == "__main__":
    main()
