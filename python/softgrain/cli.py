"""The ``softgrain`` command line: run, plot."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import SoftgrainError


def _run(args: argparse.Namespace) -> int:
    from .config import load_scenario
    from .io import atomic_write_text, prepare_output_dir
    from .observers import ContactNetwork, ParaviewFrames, Progress, SeriesFile
    from .simulation import Simulation

    overrides = list(args.set or [])
    if args.threads is not None:
        overrides.append(f"solver.threads={args.threads}")
    scenario = load_scenario(args.scenario, overrides)  # validated before anything is written
    sim = Simulation(scenario)
    out = prepare_output_dir(args.output, overwrite=args.overwrite)
    atomic_write_text(out / "scenario.toml", scenario.to_toml())
    series = SeriesFile(out / "series.csv", sim.columns)
    observers = [series, ParaviewFrames(out, scenario.output.vtk_every), ContactNetwork(out, scenario.output.vtk_every)]
    if not args.quiet:
        observers.append(Progress(scenario.output.progress_every))
    try:
        sim.run(observers)
    finally:
        series.close()
    print(f"wrote {out / 'series.csv'}, {out / 'points.pvd'} and {out / 'contacts'}/", file=sys.stderr)
    return 0


def _plot(args: argparse.Namespace) -> int:
    from .plot import plot_runs

    for path in plot_runs([Path(p) for p in args.runs], Path(args.output) if args.output else None):
        print(f"wrote {path}", file=sys.stderr)
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="softgrain", description="Soft-grain packings: implicit MPM + contact dynamics")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scenario")
    r.add_argument("scenario", help="scenario TOML file")
    r.add_argument("-o", "--output", required=True, help="output directory")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario key (repeatable)")
    r.add_argument("--overwrite", action="store_true", help="replace softgrain's outputs in an existing directory")
    r.add_argument("--threads", type=int, help="worker threads (default: solver.threads, 0 = all cores)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    r.set_defaults(func=_run)
    pl = sub.add_parser("plot", help="draw the paper's figures (Fig. 7, Fig. 9) from one or more runs")
    pl.add_argument("runs", nargs="+", help="run output directories")
    pl.add_argument("-o", "--output", help="directory for the figures (default: the first run)")
    pl.set_defaults(func=_plot)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except SoftgrainError as e:
        print(f"softgrain: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("softgrain: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
