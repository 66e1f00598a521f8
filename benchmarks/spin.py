"""How fast grains spin in a frictionless run, where nothing should drive them.

A grain's spin is the angular velocity of the best rigid rotation of its points' velocities
about its centre of mass, ω = Σ m (r × u) / Σ m |r|², and ω R (R its largest |r|) the speed
that spin gives its rim. With frictionless contacts a round grain has no torque to spin it;
what a deformed grain's contacts give it is small. This prints the largest ω R of any grain:

    .venv/bin/python benchmarks/spin.py examples/compaction/small.toml [--set KEY=VALUE ...]
        over the run (sampled every 50 steps), with its retried steps;
    .venv/bin/python benchmarks/spin.py --checkpoint out/checkpoint.h5
        in a checkpoint's state, the five fastest grains;
    .venv/bin/python benchmarks/spin.py --pair [--set KEY=VALUE ...]
        two disks (D = 3 mm, h = D/10, λ = 3 MPa) between a fixed wall and one moving in
        at 0.2 m/s, frictionless, the first spinning at 1000 rad/s: each one's ω after 1, 2
        and 3 ms (a compressed grain's flattened patches hold its shape, so its spin swings
        and passes to its partner; near 2 ms the pair buckles out sideways).
    .venv/bin/python benchmarks/spin.py --floor [--set KEY=VALUE ...]
        a disk (D = 3 mm, h = D/10, λ = 100 MPa) spun at 1000 rad/s dropped at 0.5 m/s onto a
        frictionless floor under gravity: its ω after 1, 2 and 4 ms (a floor that is
        frictionless can only take spin away, through the moment of its patch's forces).

Prints; asserts nothing.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import tomli_w

from softgrain.config import load_scenario
from softgrain.simulation import Simulation


def spins(points: dict) -> list[tuple[int, float, float]]:
    """(grain, ω, ω R) of every grain of ``points`` (the model's point fields)."""
    out = []
    for g in np.unique(points["grain_id"]):
        m = points["grain_id"] == g
        mass, x, v = points["mass"][m], points["x"][m], points["v"][m]
        r = x - mass @ x / mass.sum()
        u = v - mass @ v / mass.sum()
        omega = (mass * (r[:, 0] * u[:, 1] - r[:, 1] * u[:, 0])).sum() / (mass * (r**2).sum(1)).sum()
        out.append((int(g), float(omega), float(abs(omega) * np.sqrt((r**2).sum(1).max()))))
    return out


def over_the_run(path: str, sets: list[str]) -> None:
    sim = Simulation(load_scenario(path, ["output.every=50", "output.vtk_every=0", *sets]))
    largest = []
    sim.run([lambda s, _row: largest.append(max(w for _, _, w in spins(s.model.points())))])
    print(f"{path} {' '.join(sets)}: largest ω R {max(largest):.3f} m/s, at the end {largest[-1]:.3f} m/s, "
          f"{sim.time_step.retries} retried steps")  # fmt: skip


def in_checkpoint(path: str) -> None:
    sim = Simulation.from_checkpoint(path)
    print(f"{path} (t = {sim.model.time:.4g} s):")
    for g, omega, rim in sorted(spins(sim.model.points()), key=lambda s: -s[2])[:5]:
        print(f"  grain {g}: ω R = {rim:.3f} m/s (ω = {omega:.0f} rad/s)")


def pair(sets: list[str]) -> None:
    d, x0, y0 = 3e-3, 0.0113, 0.0107  # the grains' centres off the grid's lines
    raw = {
        "time": {"dt": 1e-6, "end": 3e-3},
        "discretisation": {"cell_size": d / 10},
        "material": [{"name": "r", "model": "neo_hookean", "lambda": 3e6, "mu": 1.5e6, "density": 990}],
        "grain": [
            {"center": [x0 + d / 2, y0], "diameter": d, "material": "r", "angular_velocity": 1000.0},
            {"center": [x0 + 1.5 * d + 1e-9, y0], "diameter": d, "material": "r"},
        ],
        "wall": [
            {"name": "left", "point": [x0, 0.0], "normal": [1.0, 0.0]},
            {"name": "right", "point": [x0 + 2 * d + 2e-9, 0.0], "normal": [-1.0, 0.0], "velocity": [-0.2, 0.0]},
        ],
        "output": {"every": 1, "vtk_every": 0},
    }
    t, w0, w1 = run_rows(raw, sets).T
    at = ", ".join(f"{ms} ms: {np.interp(ms * 1e-3, t, w0):.0f} and {np.interp(ms * 1e-3, t, w1):.0f}" for ms in (1, 2, 3))
    print(f"pair {' '.join(sets)}: ω (rad/s) of the spun grain and its partner at {at}")


def floor(sets: list[str]) -> None:
    d = 3e-3
    raw = {
        "gravity": [0.0, -9.81],
        "time": {"dt": 1e-6, "end": 4e-3},
        "discretisation": {"cell_size": d / 10},
        "material": [{"name": "r", "model": "neo_hookean", "lambda": 100e6, "mu": 1.5e6, "density": 990}],
        "grain": [{"center": [0.0173, d / 2 + 1e-9], "diameter": d, "material": "r", "angular_velocity": 1000.0,
                   "velocity": [0.0, -0.5]}],
        "wall": [{"name": "floor", "point": [0.0, 0.0], "normal": [0.0, 1.0]}],
        "output": {"every": 1, "vtk_every": 0},
    }  # fmt: skip
    rows = run_rows(raw, sets)
    t, w = rows[:, 0], rows[:, 1]
    print(f"floor {' '.join(sets)}: ω (rad/s) at " + ", ".join(f"{ms} ms: {np.interp(ms * 1e-3, t, w):.0f}" for ms in (1, 2, 4)))


def run_rows(raw: dict, sets: list[str]) -> np.ndarray:
    """Runs the scenario ``raw`` with ``sets``: per output row, its time and each grain's ω."""
    with tempfile.TemporaryDirectory() as tmp:
        scenario = Path(tmp) / "case.toml"
        scenario.write_text(tomli_w.dumps(raw))
        sim = Simulation(load_scenario(scenario, sets))
        rows = []
        sim.run([lambda s, row: rows.append((row["time"], *(w for _, w, _ in spins(s.model.points()))))])
    return np.array(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?")
    parser.add_argument("--checkpoint")
    parser.add_argument("--pair", action="store_true")
    parser.add_argument("--floor", action="store_true")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    if args.checkpoint:
        in_checkpoint(args.checkpoint)
    elif args.pair:
        pair(args.set)
    elif args.floor:
        floor(args.set)
    elif args.scenario:
        over_the_run(args.scenario, args.set)
    else:
        parser.error("give a scenario, --checkpoint, --pair or --floor")


if __name__ == "__main__":
    main()
