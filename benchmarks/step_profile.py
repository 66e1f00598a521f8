"""Where the time of a run's steps goes: the native step's own timings of every step attempt.

Runs a scenario as `softgrain run` does (outputs in OUT) and records, for every step attempt,
its wall time and the report's timings: the contact part (detection and contact updates,
compliance included; serial but for the grains' compliance and the Gauss–Seidel colours) and
the grain solver's phases summed over grains (CPU seconds over the threads). Prints them
summed over ranges of steps; writes OUT/steps.jsonl (one attempt a line; a failed attempt has
only its wall time). Asserts nothing. The study's λ = 100 MPa run, as `run.sh` makes it:

    .venv/bin/python benchmarks/step_profile.py examples/compaction/lambda_100.toml /tmp/profile \\
        --set time.dt=2e-5 --set output.every=1 --set output.vtk_every=50 \\
        --set solver.newton_max_iterations=60 --set solver.threads=2
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from softgrain.cli import run_in_directory
from softgrain.config import load_scenario
from softgrain.io import atomic_write_text, prepare_output_dir
from softgrain.simulation import Simulation

PHASES = ("transfers", "assembly", "factorisation", "solve")


class Recorded:
    """The native model, its `step` timed and logged to `log`."""

    def __init__(self, native, log):
        self._native, self._log = native, log

    def __getattr__(self, name):
        return getattr(self._native, name)

    def step(self, *args):
        start = time.perf_counter()
        try:
            report = self._native.step(*args)
        except Exception:
            self._write({"ok": False, "wall": time.perf_counter() - start})
            raise
        timings = report["timings"]
        self._write({"ok": True, "wall": time.perf_counter() - start, "step": self._native.step_count,
                     "newton_iterations": report["newton_iterations"],
                     "contact_iterations": report["contact_iterations"], **timings})  # fmt: skip
        return report

    def _write(self, record: dict) -> None:
        self._log.write(json.dumps(record) + "\n")
        self._log.flush()


def summary(records: list[dict], every: int) -> None:
    print(f"{'steps':>11} {'taken':>8} {'failed':>6} {'wall s':>8} {'contact s':>9} {'grain CPU s':>11}")
    done = [r for r in records if r["ok"]]
    last = max((r["step"] for r in done), default=0)
    for lo in range(0, last, every):
        inside = [r for r in done if lo < r["step"] <= lo + every]
        wall = sum(r["wall"] for r in inside)
        contact = sum(r["contact"] for r in inside)
        grain = sum(sum(r[p] for p in PHASES) for r in inside)
        print(f"{lo + 1:>5}–{lo + every:<5} {len(inside):>8} {'':>6} {wall:>8.1f} {contact:>9.1f} {grain:>11.1f}")
    failed = [r for r in records if not r["ok"]]
    print(f"{'all':>11} {len(records):>8} {len(failed):>6} {sum(r['wall'] for r in records):>8.1f} "
          f"{sum(r['contact'] for r in done):>9.1f} {sum(sum(r[p] for p in PHASES) for r in done):>11.1f}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("out", type=Path)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override")
    ap.add_argument("--every", type=int, default=100, help="steps per row of the summary")
    args = ap.parse_args()
    scenario = load_scenario(args.scenario, args.set)
    out = prepare_output_dir(args.out, overwrite=True)
    atomic_write_text(out / "scenario.toml", scenario.to_toml())
    sim = Simulation(scenario)
    start = time.perf_counter()
    with open(out / "steps.jsonl", "w") as log:
        sim.model = Recorded(sim.model, log)
        run_in_directory(sim, out, quiet=True)
    print(f"{args.scenario}: {time.perf_counter() - start:.1f} s in all")
    summary([json.loads(line) for line in (out / "steps.jsonl").read_text().splitlines()], args.every)


if __name__ == "__main__":
    main()
