"""Quasi-static against dynamic compaction: which one a compaction study should use.

Runs the 30-grain compaction (examples/compaction/small.toml, to Φ = 0.88) with the
quasi-static integrator and with the dynamic one at top-wall speeds of 2, 0.5 and 0.1 m/s,
each with the adaptive step from the listed Δt. For each run it prints the wall time, the
steps and retries, the kinetic over the strain energy at the end, the bottom-wall force
over the top-wall force at the end (1 in static equilibrium; the bottom wall lags the top
in an impact), and the curve differences against the slowest dynamic run (0.1 m/s, the
nearest to equilibrium by both measures): σ/M_p and the rattler-free Z on windows of 0.01
in Φ from 0.80 to 0.87, as in benchmarks/time_step.py.
Asserts nothing; writes benchmark-results/integrators.json.

    .venv/bin/python benchmarks/integrators.py [--threads 2]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from time_step import COMPACTION, ROOT, compaction_curves, compaction_differences, run, table  # noqa: E402

from softgrain.io import atomic_write_text  # noqa: E402

#: (label, top-wall speed m/s, first Δt s, largest Δt s, integrator).
CASES = [
    ("quasi-static", 0.1, 1.25e-4, 1e-3, "quasi_static"),
    ("dynamic 2 m/s", 2.0, 1e-5, 1e-5, "dynamic"),
    ("dynamic 0.5 m/s", 0.5, 1e-5, 4e-5, "dynamic"),
    ("dynamic 0.1 m/s", 0.1, 1e-5, 2e-4, "dynamic"),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--results", type=Path, default=ROOT / "benchmark-results" / "integrators.json")
    args = parser.parse_args()
    runs = []
    for label, speed, dt, dt_max, integrator in CASES:
        sets = [f"wall.top.velocity=[0,{-speed}]", f"time.dt_max={dt_max!r}", f"time.integrator={integrator}"]
        r = run(COMPACTION, dt, sets, args.threads)
        s = r["series"]
        r.update(case=label, kinetic_over_strain=float(s["kinetic_energy"][-1] / s["strain_energy"][-1]),
                 bottom_over_top=float(s["bottom_wall_force_y"][-1] / -s["top_wall_force_y"][-1]),
                 curves=compaction_curves(s))  # fmt: skip
        runs.append(r)
    for r in runs:
        r["stress_difference"], r["z_difference"] = compaction_differences(r["curves"], runs[-1]["curves"])
    columns = ["case", "wall_s", "steps", "retries", "smallest_dt", "kinetic_over_strain", "bottom_over_top",
               "stress_difference", "z_difference", "failed"]  # fmt: skip
    table("30 grains to Φ = 0.88 (differences against the dynamic run at 0.1 m/s)", runs, columns)
    keep = [{k: v for k, v in r.items() if k not in ("series", "curves")} for r in runs]
    args.results.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.results, json.dumps(keep, indent=2) + "\n")


if __name__ == "__main__":
    main()
