"""Bilinear against quadratic B-spline shape functions on the §6.1 grain, quasi-statically.

For each shape, Lamé λ and cell size: compresses the demo grain (D = 20 mm, Neo-Hookean,
μ = 1.5 MPa) between frictionless plates with `time.integrator = "quasi_static"` (the top
plate moves 20 µm per step of 1 ms, at most) to a centre displacement d/D = 0.1, and prints

- F/F_FE at d/D = 0.02, 0.05, 0.08, 0.1: the plate force (mean of the two plates, averaged
  over ±0.004 D) over the finite-strain FE reference of `tests/verification/fe_disk.py`
  (16 × 16 P2 quadrilaterals per quarter, converged to about 0.3 %);
- the rms scatter of F(d) about a local quadratic fit over windows of ±0.005 D, relative
  to F, over 0.01 ≤ d/D ≤ 0.1: the jumps where points cross cells;
- the run's wall time.

    .venv/bin/python benchmarks/shape_functions.py [--lambdas 3e6 100e6] [--cells 2e-3 1e-3] [--threads 2]

Prints; asserts nothing.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from softgrain.config import load_scenario  # noqa: E402
from softgrain.plot import force_displacement  # noqa: E402
from softgrain.simulation import run  # noqa: E402
from tests.verification.fe_disk import plate_force  # noqa: E402

DEMO = ROOT / "examples" / "single_grain" / "demo.toml"
D, MU = 0.02, 1.5e6
AT = (0.02, 0.05, 0.08, 0.1)


def compress(shape: str, lam: float, cell: float, threads: int) -> tuple[np.ndarray, np.ndarray, float]:
    overrides = [f"discretisation.shape_functions={shape}", f"material.rubber.lambda={lam}",
                 f"discretisation.cell_size={cell}", "time.integrator=quasi_static", "time.dt=1e-3",
                 "wall.top.velocity=[0,-0.02]", f"stop.wall_displacement={2.1 * 0.1 * D}", "output.every=1",
                 "output.vtk_every=0", f"solver.threads={threads}"]  # fmt: skip
    start = time.perf_counter()
    series = run(load_scenario(DEMO, overrides))
    d, force = force_displacement(series)
    return d, force, time.perf_counter() - start


def scatter(d: np.ndarray, force: np.ndarray) -> float:
    """rms of F about a quadratic fit over ±0.005 D around each row, relative to F."""
    rel = []
    for x, f in zip(d, force):
        if 0.01 * D <= x <= 0.1 * D:
            m = np.abs(d - x) < 0.005 * D
            fit = np.polyval(np.polyfit(d[m] - x, force[m], 2), 0.0)
            rel.append((f - fit) / fit)
    return float(np.sqrt(np.mean(np.square(rel))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lambdas", type=float, nargs="+", default=[3e6, 100e6])
    parser.add_argument("--cells", type=float, nargs="+", default=[2e-3, 1e-3])
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    grid = np.linspace(0.005, 0.1, 20) * D
    print(f"{'shape':<18} {'λ (Pa)':>8} {'h (mm)':>6}  " + "  ".join(f"d/D={x:<5g}" for x in AT)
          + "  scatter  wall (s)", flush=True)  # fmt: skip
    for lam in args.lambdas:
        fe = plate_force(grid, D, lam, MU, n=16)
        for cell in args.cells:
            for shape in ("bilinear", "quadratic_bspline"):
                d, force, wall = compress(shape, lam, cell, args.threads)
                ratios = [force[np.abs(d / D - x) < 0.004].mean() / np.interp(x * D, grid, fe) for x in AT]
                print(f"{shape:<18} {lam:8.0e} {cell * 1e3:6.2f}  " + "  ".join(f"{r:9.3f}" for r in ratios)
                      + f"  {scatter(d, force):7.2%}  {wall:8.1f}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
