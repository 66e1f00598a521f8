"""Contact benchmark: the cost of Contact Dynamics in a 30-grain packing.

Thirty Neo-Hookean disks (D = 3 mm, λ = 3 MPa, μ = 1.5 MPa, ρ = 990 kg/m³,
h = D/10, 2×2 points per cell) in a hexagonal stack of 6 rows of 5, each
touching its neighbours to within 1 µm, in a box whose top wall moves down at
2 m/s (the paper's); Δt = 1 µs. After `--warmup` steps (the contacts form),
for a fixed number of steps, prints the material points,
the potential and active contact nodes per step, contact iterations per step,
the time per potential contact node per contact iteration, and the share of
the step spent in contact (detection, compliance, update) against grain
solves (assembly, factorisation, solves, transfers), for each coupling.
Prints; asserts nothing.

    .venv/bin/python benchmarks/contact.py [--warmup 100] [--steps 100] [--threads 1] [--couplings delassus paper]
"""

from __future__ import annotations

import argparse
import math
import time

from softgrain.config import load_scenario
from softgrain.errors import SolverError
from softgrain.simulation import Simulation

D = 3e-3
ROWS, PER_ROW = 6, 5
GAP = 1e-6
GRAIN_PHASES = ("assembly", "factorisation", "solve", "transfers")


def packing() -> tuple[list[dict], float, float]:
    """Hexagonal stack of disks (centres, as [[grain]] tables), box width and height."""
    pitch = D + GAP
    rise = pitch * math.sqrt(3) / 2
    grains = []
    for row in range(ROWS):
        shift = 0.5 * pitch * (row % 2)
        for k in range(PER_ROW):
            grains.append({"center": [0.5 * D + shift + k * pitch, 0.5 * D + row * rise], "diameter": D,
                           "material": "soft"})  # fmt: skip
    width = (PER_ROW - 1) * pitch + 0.5 * pitch + D + GAP
    height = (ROWS - 1) * rise + D + GAP
    return grains, width, height


def scenario(coupling: str, steps: int, threads: int) -> dict:
    grains, width, height = packing()
    dt = 1e-6
    return {
        "time": {"dt": dt, "end": steps * dt},
        "solver": {"coupling": coupling, "threads": threads},
        "discretisation": {"cell_size": D / 10},
        "material": [{"name": "soft", "model": "neo_hookean", "lambda": 3e6, "mu": 1.5e6, "density": 990.0}],
        "grain": grains,
        "wall": [
            {"name": "bottom", "point": [0, 0], "normal": [0, 1]},
            {"name": "left", "point": [0, 0], "normal": [1, 0]},
            {"name": "right", "point": [width, 0], "normal": [-1, 0]},
            {"name": "top", "point": [0, height], "normal": [0, -1], "velocity": [0, -2.0]},
        ],
    }


def measure(coupling: str, warmup: int, steps: int, threads: int) -> dict:
    """The figures of one coupling, or {"failed": message} if a step fails."""
    sim = Simulation(load_scenario(scenario(coupling, warmup + steps, threads)))
    try:
        return run(sim, warmup, steps) | {"coupling": coupling}
    except SolverError as e:
        return {"coupling": coupling, "failed": f"step {sim.model.step_count + 1}: {str(e).splitlines()[0]}"}


def run(sim: Simulation, warmup: int, steps: int) -> dict:
    for _ in range(warmup):
        sim.model.step()
    points = len(sim.model.points()["J"])
    grain_s = contact_s = 0.0
    nodes = active = iterations = node_iterations = 0
    start = time.perf_counter()
    for _ in range(steps):
        r = sim.model.step()
        grain_s += sum(r["timings"][k] for k in GRAIN_PHASES)
        contact_s += r["timings"]["contact"]
        nodes += r["contact_nodes"]
        active += r["active_contact_nodes"]
        iterations += r["contact_iterations"]
        node_iterations += r["contact_nodes"] * r["contact_iterations"]
    wall = time.perf_counter() - start
    return {
        "points": points, "ms_per_step": 1e3 * wall / steps,
        "nodes": nodes / steps, "active": active / steps, "iterations": iterations / steps,
        "us_per_node_it": 1e6 * contact_s / max(node_iterations, 1),
        "contact_share": contact_s / wall, "grain_share": grain_s / wall,
    }  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--warmup", type=int, default=100, help="steps before measuring")
    p.add_argument("--steps", type=int, default=100, help="steps measured")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--couplings", nargs="+", default=["delassus", "paper"], choices=["delassus", "paper"])
    args = p.parse_args()
    head = ["coupling", "points", "ms/step", "contact nodes/step", "active/step", "contact it/step",
            "µs/node/it", "contact share", "grain-solve share"]  # fmt: skip
    print(f"{ROWS * PER_ROW} grains, {args.steps} steps after {args.warmup}, {args.threads} thread(s)")
    print(" | ".join(head))
    print(" | ".join("---" for _ in head))
    for c in args.couplings:
        r = measure(c, args.warmup, args.steps, args.threads)
        if "failed" in r:
            print(f"{c} | failed: {r['failed']}")
            continue
        print(" | ".join([r["coupling"], f"{r['points']}", f"{r['ms_per_step']:.1f}", f"{r['nodes']:.1f}",
                          f"{r['active']:.1f}", f"{r['iterations']:.2f}", f"{r['us_per_node_it']:.2f}",
                          f"{100 * r['contact_share']:.1f} %", f"{100 * r['grain_share']:.1f} %"]))  # fmt: skip
    print("\nshares: of the wall time of the step loop; the rest is the Python loop and bookkeeping.")


if __name__ == "__main__":
    main()
