"""Does the answer depend on Δt? The 30-grain compaction against Δt, and against the seed.

Runs examples/compaction/small.toml (λ = 3 MPa, top wall at 2 m/s, to Φ = 0.88) with the
adaptive step at Δt, Δt/2 and Δt/4 (``time.dt`` = ``time.dt_max``), then at Δt/4 on packings
of other seeds (``softgrain pack -n 30 --seed k``, the box from each packing's JSON). Prints
the largest differences of σ/M_p and of the rattler-free Z, on windows of 0.01 in Φ from 0.80
to 0.87 as in benchmarks/time_step.py, of each Δt against Δt/4 and of each seed against seed 1
(the bundled packing): the seed spread is what "the same curve" can mean for an impact of 30
grains. Asserts nothing; writes benchmark-results/dt_study.json.

    .venv/bin/python benchmarks/dt_study.py [--dt 2e-5] [--seeds 2 3 4] [--threads 2]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from time_step import COMPACTION, ROOT, compaction_curves, compaction_differences, run, table  # noqa: E402

from softgrain.io import atomic_write_text  # noqa: E402


def packing(seed: int, directory: Path) -> list[str]:
    """The overrides that run small.toml on the packing of `seed`, made in `directory`."""
    csv = directory / f"packing_{seed}.csv"
    softgrain = Path(sys.executable).with_name("softgrain")
    subprocess.run([str(softgrain), "pack", "-n", "30", "--seed", str(seed), "-o", str(csv)], check=True,
                   capture_output=True)  # fmt: skip
    box = json.loads(csv.with_suffix(".json").read_text())
    return [f"packing.file={csv}", f"wall.right.point=[{box['width']!r},0.0]", f"wall.top.point=[0.0,{box['height']!r}]"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dt", type=float, default=2e-5)
    parser.add_argument("--seeds", type=int, nargs="*", default=[2, 3, 4])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--results", type=Path, default=ROOT / "benchmark-results" / "dt_study.json")
    args = parser.parse_args()
    steps = []
    for dt in (args.dt, args.dt / 2, args.dt / 4):
        r = run(COMPACTION, dt, [f"time.dt_max={dt!r}"], args.threads)
        r.update(case=f"dt {dt:.3g}", curves=compaction_curves(r["series"]))
        steps.append(r)
    for r in steps:
        r["stress_difference"], r["z_difference"] = compaction_differences(r["curves"], steps[-1]["curves"])
    seeds = [dict(steps[-1], case="seed 1")]
    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            dt = args.dt / 4
            r = run(COMPACTION, dt, [f"time.dt_max={dt!r}", *packing(seed, Path(tmp))], args.threads)
            r.update(case=f"seed {seed}", curves=compaction_curves(r["series"]))
            seeds.append(r)
    for r in seeds:
        r["stress_difference"], r["z_difference"] = compaction_differences(r["curves"], seeds[0]["curves"])
    columns = ["case", "wall_s", "steps", "retries", "stress_difference", "z_difference", "failed"]
    table("30 grains to Φ = 0.88: each Δt against Δt/4", steps, columns)
    table(f"the same at Δt = {args.dt / 4:.3g} s: each seed against seed 1", seeds, columns)
    keep = [{k: v for k, v in r.items() if k not in ("series", "curves")} for r in steps + seeds[1:]]
    args.results.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.results, json.dumps(keep, indent=2) + "\n")


if __name__ == "__main__":
    main()
