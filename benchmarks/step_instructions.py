"""The §6.1 grain (examples/single_grain/demo.toml) stepped on one thread, for counting the
instructions of its steps under callgrind, which unlike a wall time do not move with the load of
the machine:

    valgrind --tool=callgrind --toggle-collect='*step_on*' \\
        .venv/bin/python benchmarks/step_instructions.py 1e-3 3e-4

counts those of `Model::step_on` (callgrind_annotate prints the total and the functions) for
h = 1 mm and 0.3 mm of top-wall travel. Compare builds on the same inputs. Prints the Newton
iterations and the points; asserts nothing.

    .venv/bin/python benchmarks/step_instructions.py CELL_SIZE WALL_DISPLACEMENT
"""

from __future__ import annotations

import argparse
from pathlib import Path

from softgrain.config import load_scenario
from softgrain.simulation import Simulation

DEMO = Path(__file__).resolve().parents[1] / "examples" / "single_grain" / "demo.toml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("cell_size", type=float, help="discretisation.cell_size (m)")
    ap.add_argument("wall_displacement", type=float, help="stop.wall_displacement (m)")
    args = ap.parse_args()
    sets = [f"discretisation.cell_size={args.cell_size!r}", f"stop.wall_displacement={args.wall_displacement!r}",
            "solver.threads=1"]  # fmt: skip
    sim = Simulation(load_scenario(DEMO, sets))
    newton = 0
    while not sim.finished():
        newton += sim.model.step()["newton_iterations"]
    print(f"{newton} Newton iterations, {len(sim.model.points()['J'])} points")


if __name__ == "__main__":
    main()
