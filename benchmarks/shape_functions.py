"""Bilinear against quadratic B-spline shape functions on the §6.1 grain.

For each shape, Lamé λ and cell size: compresses the demo grain (D = 20 mm, Neo-Hookean,
μ = 1.5 MPa) between frictionless plates to a centre displacement d/D = 0.1, either with
`time.integrator = "quasi_static"` (default: the top plate moves 20 µm per step of 1 ms, at
most) or, with `--dynamic`, as the demo does (0.5 m/s, Δt = 1 µs, inertia), and prints

- F/F_FE at d/D = 0.02, 0.05, 0.08, 0.1: the plate force (mean of the two plates, averaged
  over ±0.004 D) over the finite-strain FE reference of `tests/verification/fe_disk.py`
  (16 × 16 P2 quadrilaterals per quarter, converged to about 0.3 %);
- the rms scatter of F(d) about a local quadratic fit over windows of ±0.005 D, relative
  to F, over 0.01 ≤ d/D ≤ 0.1: the jumps where points cross cells (and, dynamically, what
  of the grain's rocking between the plates, period ≈ 1 ms or 0.025 D, the fit leaves);
- how far the top plate has gone into the material at the end: the largest distance of a
  material point's centre beyond it (mm; its half-size, h/4 here, comes on top);
- the run's wall time.

    .venv/bin/python benchmarks/shape_functions.py [--lambdas 3e6 100e6] [--cells 2e-3 1e-3] [--threads 2] [--dynamic]
        [--shapes bilinear quadratic_bspline] [--set KEY=VALUE ...]
    .venv/bin/python benchmarks/shape_functions.py --cases neo_hookean_lambda0 saint_venant_kirchhoff [...]
    .venv/bin/python benchmarks/shape_functions.py --fe-convergence   # the reference's own mesh study

`--cases` runs examples/single_grain/NAME.toml (each with its own material; the FE is given its
law and λ) instead of the demo grain at each of `--lambdas`;
`--dt` and `--travel-per-step` set the quasi-static step (default 1 ms and 20 µm).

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
from softgrain.measures import force_displacement  # noqa: E402
from softgrain.simulation import Simulation  # noqa: E402
from tests.verification.fe_disk import LAWS, plate_force  # noqa: E402

DEMO = ROOT / "examples" / "single_grain" / "demo.toml"
D, MU = 0.02, 1.5e6
AT = (0.02, 0.05, 0.08, 0.1)


def compress(shape: str, lam: float | None, cell: float, threads: int, dynamic: bool, sets: list[str],
             scenario: Path = DEMO, dt: float = 1e-3, travel: float = 2e-5) -> tuple[np.ndarray, np.ndarray, float, float]:  # fmt: skip
    """The run of `scenario` (λ of its material "rubber" set to `lam` unless None); quasi-static
    steps of `dt` moving the top plate `travel` each."""
    loading = (["time.dt=1e-6"] if dynamic
               else ["time.integrator=quasi_static", f"time.dt={dt!r}", f"wall.top.velocity=[0,{-travel / dt!r}]"])  # fmt: skip
    material = [] if lam is None else [f"material.rubber.lambda={lam}"]
    overrides = [f"discretisation.shape_functions={shape}", *material,
                 f"discretisation.cell_size={cell}", *loading, f"stop.wall_displacement={2.1 * 0.1 * D}",
                 "output.every=1", "output.vtk_every=0", f"solver.threads={threads}", *sets]  # fmt: skip
    start = time.perf_counter()
    rows: list[dict] = []
    sim = Simulation(load_scenario(scenario, overrides))
    sim.run([lambda _s, row: rows.append(row)])
    wall = time.perf_counter() - start
    d, force = force_displacement({c: np.array([r[c] for r in rows]) for c in rows[0]})
    top = sim.wall_points(sim.model.time)[[w.name for w in sim.scenario.walls].index("top")]
    beyond = float(np.max(np.asarray(sim.model.state()["x"]).reshape(-1, 2)[:, 1] - top[1]))
    return d, force, beyond, wall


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
    parser.add_argument("--dynamic", action="store_true", help="the demo's 0.5 m/s at Δt = 1 µs instead")
    parser.add_argument("--shapes", nargs="+", default=["bilinear", "quadratic_bspline"])
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                        help="a scenario override for every run (repeatable), e.g. solver.contact_detection=point")
    parser.add_argument("--cases", nargs="+", metavar="NAME",
                        help="examples/single_grain/NAME.toml instead of the demo grain at each of --lambdas")
    parser.add_argument("--dt", type=float, default=1e-3, help="quasi-static Δt (s)")
    parser.add_argument("--travel-per-step", type=float, default=2e-5, help="quasi-static plate travel a step (m)")
    parser.add_argument("--fe-convergence", action="store_true", help="F_FE at 8, 16, 32 quadrilaterals per quarter")
    args = parser.parse_args()
    if args.fe_convergence:
        for lam in args.lambdas:
            forces = {n: plate_force(np.array(AT) * D, D, lam, MU, n=n) for n in (8, 16, 32)}
            for n in (8, 32):
                change = "  ".join(f"{v:+.3%}" for v in forces[n] / forces[16] - 1)
                print(f"λ = {lam:.0e}: F(n = {n})/F(n = 16) − 1 at d/D = {AT}: {change}", flush=True)
        return
    grid = np.linspace(0.005, 0.1, 20) * D
    print(f"{'shape':<18} {'λ (Pa)':>8} {'h (mm)':>6}  " + "  ".join(f"d/D={x:<5g}" for x in AT)
          + "  scatter  beyond (mm)  wall (s)", flush=True)  # fmt: skip
    runs = [(None, lam, "neo_hookean", DEMO) for lam in args.lambdas]
    if args.cases:
        runs = []
        for case in args.cases:
            path = DEMO.parent / f"{case}.toml"
            material = load_scenario(path).materials[0]
            if material.model not in LAWS:
                parser.error(f"{case}: the FE reference (fe_disk.py) has no {material.model} law")
            runs.append((case, material.lam, material.model, path))
    for case, lam, model, path in runs:
        fe = plate_force(grid, D, lam, MU, n=16, model=model)
        if case:
            print(case, flush=True)
        for cell in args.cells:
            for shape in args.shapes:
                d, force, beyond, wall = compress(shape, None if case else lam, cell, args.threads, args.dynamic,
                                                  args.sets, path, args.dt, args.travel_per_step)  # fmt: skip
                ratios = [force[np.abs(d / D - x) < 0.004].mean() / np.interp(x * D, grid, fe) for x in AT]
                print(f"{shape:<18} {lam:8.0e} {cell * 1e3:6.2f}  " + "  ".join(f"{r:9.3f}" for r in ratios)
                      + f"  {scatter(d, force):7.2%}  {beyond * 1e3:11.3f}  {wall:8.1f}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
