"""Soak test: a long run with every output on, watching the process's memory.

The small compaction (examples/compaction/small.toml: 30 grains, h = 0.4 mm, Δt = 1 µs)
with the top wall slowed down (default 0.2 m/s instead of 2 m/s), ``stop.phi`` out of
reach and ``time.end = steps · Δt``, so that it runs exactly ``--steps`` steps; ParaView
frames, contact files and checkpoints every ``--every`` steps, series rows every
``output.every`` (20) steps. It runs through the code path of ``softgrain run``
(``load_scenario``, ``Simulation``, ``prepare_output_dir``, the resolved
``scenario.toml``, ``softgrain.cli.run_in_directory`` with its observers, signal
handlers and checkpoints), with one more observer that prints, every ``--report``
steps: the step, wall-clock seconds, the current resident set size (RSS, from
/proc/self/statm), the peak RSS so far (getrusage ru_maxrss), the open file
descriptors and the size of the output directory.

At the end it prints the growth of the current RSS between 20 % and 100 % of the run
(after the start-up: imports, solver caches, the first contacts) and a least-squares
slope over those samples, and says whether memory stays flat: growth below
``--flat-mb`` (default 5 MB) over that stretch, and no more open files. The first
checkpoint costs about 13 MB once (h5py and the HDF5 library are loaded then), so in a
run shorter than 5 checkpoints 20 % falls before it: the growth after the first
checkpoint is printed too. The peak (ru_maxrss) is the kernel's high-water mark, which
it updates lazily, so it can lag the current RSS by a few pages. Asserts nothing; exit
code that of the run (0).

    .venv/bin/python benchmarks/soak.py [--steps 10000] [--every 500] [--report 500]
        [--speed 0.2] [--threads 0] [--out DIR] [--keep] [--flat-mb 5]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from softgrain.cli import run_in_directory
from softgrain.config import load_scenario
from softgrain.io import atomic_write_text, prepare_output_dir
from softgrain.simulation import Simulation

SMALL = Path(__file__).resolve().parents[1] / "examples" / "compaction" / "small.toml"
PAGE = os.sysconf("SC_PAGE_SIZE")
MB = 1024.0 * 1024.0


def rss_mb() -> float:
    """Current resident set size (MB), from /proc/self/statm (pages)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / MB


def peak_rss_mb() -> float:
    """Peak resident set size so far (MB); ru_maxrss is in kB on Linux."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def dir_mb(path: Path) -> float:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file()) / MB


class MemoryWatch:
    """An observer (called at every series row) that samples memory every ``every`` steps."""

    def __init__(self, every: int, out: Path):
        self.every, self.out = every, out
        self.start = time.perf_counter()
        self.samples: list[tuple[int, float, float, float, int]] = []  # step, seconds, rss, peak, fds
        self.last = -every
        print(f"{'step':>7} {'wall s':>8} {'RSS MB':>8} {'peak MB':>8} {'fds':>4} {'out MB':>7}", flush=True)

    def __call__(self, sim, row: dict) -> None:
        step = int(row["step"])
        if step - self.last < self.every and not sim.finished():
            return
        self.last = step
        sample = (step, time.perf_counter() - self.start, rss_mb(), peak_rss_mb(), open_fds())
        self.samples.append(sample)
        print(f"{step:>7d} {sample[1]:>8.1f} {sample[2]:>8.1f} {sample[3]:>8.1f} {sample[4]:>4d} "
              f"{dir_mb(self.out):>7.1f}", flush=True)  # fmt: skip


def summary(samples: list[tuple[int, float, float, float, int]], steps: int, every: int, flat_mb: float) -> None:
    after = [s for s in samples if s[0] > every]
    if len(after) >= 2:  # the first checkpoint imports h5py and starts the HDF5 library: a one-time cost
        print(f"RSS after the first checkpoint (step {every}), from step {after[0][0]} to {after[-1][0]}: "
              f"{after[0][2]:.1f} -> {after[-1][2]:.1f} MB ({after[-1][2] - after[0][2]:+.1f} MB)")
    late = [s for s in samples if s[0] >= 0.2 * steps]
    if len(late) < 2:
        print("too few samples after 20 % of the run to judge the memory; use a smaller --report")
        return
    (k0, _, rss0, peak0, fd0), (k1, _, rss1, peak1, fd1) = late[0], late[-1]
    k, rss = np.array([s[0] for s in late], float), np.array([s[2] for s in late])
    slope = np.polyfit(k, rss, 1)[0] * 1000.0 if len(late) > 2 else (rss1 - rss0) / (k1 - k0) * 1000.0
    growth = rss1 - rss0
    print(
        f"RSS from step {k0} to step {k1} (20 % to 100 % of the run): {rss0:.1f} -> {rss1:.1f} MB, "
        f"growth {growth:+.1f} MB ({100.0 * growth / rss0:+.1f} %), fitted slope {slope:+.3f} MB per 1000 steps; "
        f"peak RSS {peak0:.1f} -> {peak1:.1f} MB; open files {fd0} -> {fd1}"
    )
    flat = abs(growth) < flat_mb and fd1 <= fd0
    print(f"memory {'stays flat' if flat else 'GROWS'} (criterion: |growth| < {flat_mb:g} MB and no more open files)")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=10_000, help="steps to run (default 10000)")
    p.add_argument("--every", type=int, default=500, help="steps between frames, contact files and checkpoints")
    p.add_argument("--report", type=int, default=500, help="steps between memory lines (a multiple of 20)")
    p.add_argument("--speed", type=float, default=0.2, help="top wall speed, m/s (small.toml: 2)")
    p.add_argument("--threads", type=int, default=0, help="solver threads (0: all cores)")
    p.add_argument("--out", help="output directory (default: a temporary one, removed at the end)")
    p.add_argument("--keep", action="store_true", help="keep the temporary output directory")
    p.add_argument("--flat-mb", type=float, default=5.0, help="largest RSS growth still called flat (MB)")
    args = p.parse_args(argv)

    dt = load_scenario(SMALL).time.dt
    overrides = [
        f"wall.top.velocity=[0,{-args.speed!r}]", "stop.phi=0.99", f"time.end={args.steps * dt!r}",
        f"output.vtk_every={args.every}", f"output.checkpoint_every={args.every}", f"solver.threads={args.threads}",
    ]  # fmt: skip
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="softgrain-soak-"))
    print(f"softgrain run {SMALL} -o {out} --overwrite -q " + " ".join(f"--set {o}" for o in overrides))
    # as softgrain run does it (cli._run), with one more observer
    scenario = load_scenario(SMALL, overrides)
    sim = Simulation(scenario)
    out = prepare_output_dir(out, overwrite=True)
    atomic_write_text(out / "scenario.toml", scenario.to_toml())
    watch = MemoryWatch(args.report, out)
    run = sim.run
    sim.run = lambda observers, **kw: run([*observers, watch], **kw)  # type: ignore[method-assign]
    print(f"{len(scenario.grains)} grains, {len(sim.model.points()['J'])} material points; RSS {rss_mb():.1f} MB "
          f"before the first step", flush=True)  # fmt: skip
    started = time.perf_counter()
    code = run_in_directory(sim, out, quiet=True)
    wall = time.perf_counter() - started
    steps = sim.model.step_count
    print(f"exit code {code}: {steps} steps in {wall:.1f} s ({1e3 * wall / max(steps, 1):.1f} ms per step), "
          f"phi = {sim.phi():.4f}; outputs {dir_mb(out):.1f} MB in {sum(1 for _ in out.rglob('*'))} files")
    summary(watch.samples, args.steps, args.every, args.flat_mb)
    if not args.out and not args.keep:
        shutil.rmtree(out)
    return code


if __name__ == "__main__":
    sys.exit(main())
