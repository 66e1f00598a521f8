"""Compaction benchmark: the paper's 300-grain study (examples/compaction/lambda_<λ>.toml,
Δt = 0.1 µs, h = 0.2 mm) for a fixed number of steps.

Prints and writes to a JSON results file: material points, wall time per step,
Newton and contact iterations per step, the time in grain solves (summed over
the threads that run them) and in contact (wall time) per step, and the
projected wall time to reach Φ = 0.97. The projection: the
top wall moves at constant speed v, the width W is fixed, so Φ = V_S/(W h)
reaches the target when h = V_S/(W Φ); with the grain volume V_S taken at the
end of the measured steps (it only shrinks, so the projection is an upper
bound on the steps, exact for λ = 100 MPa where V_S barely changes), the
steps left are (h − h_target)/(v Δt), each at the measured cost per step
(which grows with the number of contacts, so the projection is a lower bound
on the time per step). Asserts nothing.

    .venv/bin/python benchmarks/compaction.py [--lam 3] [--steps 20] [--threads 0] [--cell 2e-4]
        [--results benchmark-results/compaction.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from softgrain.config import load_scenario
from softgrain.io import atomic_write_text
from softgrain.measures import box_size
from softgrain.simulation import Simulation

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "compaction"
GRAIN_PHASES = ("assembly", "factorisation", "solve", "transfers")


def measure(lam: str, steps: int, threads: int, cell: float | None) -> dict:
    overrides = [f"solver.threads={threads}"] + ([f"discretisation.cell_size={cell}"] if cell else [])
    scenario = load_scenario(EXAMPLES / f"lambda_{lam}.toml", overrides)
    sim = Simulation(scenario)
    points = len(sim.model.points()["J"])
    newton = contact = 0
    grain_s = contact_s = 0.0
    start = time.perf_counter()
    for _ in range(steps):
        r = sim.model.step()
        newton += r["newton_iterations"]
        contact += r["contact_iterations"]
        grain_s += sum(r["timings"][k] for k in GRAIN_PHASES)
        contact_s += r["timings"]["contact"]
    wall = time.perf_counter() - start
    per_step = wall / steps
    width, height = box_size(sim.box, sim.wall_points(sim.model.time))
    top = next(w for w in scenario.walls if w.name == "top")
    speed = -top.velocity[1]
    target = scenario.stop.phi
    h_target = sim.model.grain_volume() / (width * target)
    steps_left = max(0.0, (height - h_target) / (speed * scenario.time.dt))
    return {
        "lambda_MPa": float(lam), "cell_size": scenario.discretisation.cell_size, "dt": scenario.time.dt,
        "grains": len(scenario.grains), "points": points, "threads": threads or os.cpu_count(), "steps": steps,
        "seconds_per_step": per_step, "newton_per_step": newton / steps, "contact_per_step": contact / steps,
        "grain_solve_seconds_per_step": grain_s / steps, "contact_seconds_per_step": contact_s / steps,
        "phi_now": sim.phi(),
        "phi_target": target, "steps_to_target": steps_left,
        "projected_hours_to_target": steps_left * per_step / 3600,
    }  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--lam", default="3", choices=["0", "3", "100"], help="λ in MPa (which example)")
    p.add_argument("--steps", type=int, default=20, help="steps measured")
    p.add_argument("--threads", type=int, default=0, help="0 = all cores")
    p.add_argument("--cell", type=float, help="override the cell size (m)")
    p.add_argument("--results", default="benchmark-results/compaction.json", help="JSON results file")
    args = p.parse_args()
    r = measure(args.lam, args.steps, args.threads, args.cell)
    for k, v in r.items():
        print(f"{k:>28}: {v:.4g}" if isinstance(v, float) else f"{k:>28}: {v}")
    path = Path(args.results)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(r, indent=2) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
