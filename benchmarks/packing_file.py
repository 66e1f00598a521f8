"""Packing-file benchmark (issue 14): what loading a scenario with a large [packing] file costs.

For each size, writes a packing file of N disks (diameters 0.9-1 mm, as `repr` floats like
`softgrain pack` writes them) on a square lattice of pitch 1.2 mm, none overlapping, inside a box
of four walls, and loads it (`load_scenario`) in a fresh process, twice: with one row moved behind
the top wall (refused: every check runs, no grain is built), and valid (every check, then the
Scenario's grains as columns, `Grains`, and labels), and of the valid one also the resolved
scenario's text (`Scenario.to_toml`, the `scenario.toml` and checkpoint text `softgrain run`
writes before its first step). `solver.max_memory = 1e30` keeps the memory estimate from
refusing the large ones. Prints the wall time, rows/s and the process's peak RSS (the
interpreter and its imports, about 100 MB, included; the peak after to_toml is the process's
over both). Prints; asserts nothing.

    .venv/bin/python benchmarks/packing_file.py [--sizes 10000 100000 1000000] [--dir /tmp/packing_bench]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

PITCH = 1.2e-3

CHILD = """
import json, resource, sys, time
from softgrain.config import load_scenario
from softgrain.errors import ScenarioError
t = time.perf_counter()
peak = lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
toml_seconds = toml_peak = None
try:
    scenario = load_scenario(sys.argv[1])
    n, outcome = len(scenario.grains), "loaded"
except ScenarioError as e:
    n, outcome = 0, f"refused ({len(e.problems)} problem{'s' if len(e.problems) != 1 else ''})"
seconds, load_peak = time.perf_counter() - t, peak()
if n:
    t = time.perf_counter()
    scenario.to_toml()
    toml_seconds, toml_peak = time.perf_counter() - t, peak()
print(json.dumps({"seconds": seconds, "outcome": outcome, "grains": n, "peak_mb": load_peak,
                  "toml_seconds": toml_seconds, "toml_peak_mb": toml_peak}))
"""

SCENARIO = """\
[time]
dt = 1e-6
end = 2e-6
[solver]
max_memory = 1e30
[discretisation]
cell_size = 4.5e-4
[[material]]
name = "grain"
model = "neo_hookean"
lambda = 3e6
mu = 1.5e6
density = 990
[packing]
file = "{file}"
material = "grain"
[[wall]]
name = "bottom"
point = [0.0, 0.0]
normal = [0.0, 1.0]
[[wall]]
name = "left"
point = [0.0, 0.0]
normal = [1.0, 0.0]
[[wall]]
name = "right"
point = [{side!r}, 0.0]
normal = [-1.0, 0.0]
[[wall]]
name = "top"
point = [0.0, {side!r}]
normal = [0.0, -1.0]
velocity = [0.0, -2.0]
"""


def write_case(where: str, n: int, bad: bool) -> str:
    """The scenario of n rows (one behind the top wall when ``bad``); returns its path."""
    side_count = math.ceil(math.sqrt(n))
    side = side_count * PITCH
    rng = np.random.default_rng(0)
    i = np.arange(n)
    x = (i % side_count + 0.5) * PITCH + rng.uniform(-5e-5, 5e-5, n)
    y = (i // side_count + 0.5) * PITCH + rng.uniform(-5e-5, 5e-5, n)
    d = rng.uniform(0.9e-3, 1e-3, n)
    if bad:
        x[n // 2], y[n // 2] = side / 2, side + 5e-4  # behind the top wall, clear of the top row
    name = f"{'bad' if bad else 'good'}_{n}"
    with open(os.path.join(where, f"{name}.csv"), "w") as f:
        f.write("x,y,diameter\n")
        f.write("".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in zip(x.tolist(), y.tolist(), d.tolist())))
    path = os.path.join(where, f"{name}.toml")
    with open(path, "w") as f:
        f.write(SCENARIO.format(file=f"{name}.csv", side=side))
    return path


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    p.add_argument("--dir", default="/tmp/packing_bench")
    args = p.parse_args()
    os.makedirs(args.dir, exist_ok=True)
    print(f"{'rows':>9} {'file':>8} {'case':>6} {'outcome':>20} {'s':>7} {'rows/s':>10} {'peak RSS':>9}")
    for n in args.sizes:
        for bad in (True, False):
            path = write_case(args.dir, n, bad)
            size = os.path.getsize(path.replace(".toml", ".csv"))
            t = time.perf_counter()
            out = subprocess.run([sys.executable, "-c", CHILD, path], capture_output=True, text=True, check=True)
            r = json.loads(out.stdout)
            toml = "" if r["toml_seconds"] is None else (
                f"; to_toml {r['toml_seconds']:.2f} s, peak {r['toml_peak_mb']:.0f} MB")  # fmt: skip
            print(f"{n:>9} {size / 1e6:>6.1f}MB {'bad' if bad else 'valid':>6} {r['outcome']:>20} "
                  f"{r['seconds']:>7.2f} {n / r['seconds']:>10,.0f} {r['peak_mb']:>6.0f} MB"
                  f"  (process {time.perf_counter() - t:.1f} s{toml})")


if __name__ == "__main__":
    main()
