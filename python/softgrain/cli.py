"""The ``softgrain`` command line: pack (a DEM packing, :mod:`softgrain.pack`; its options, progress
lines and summary are here), run (from a scenario, or ``--restart`` from a checkpoint), plot, analyse.

Exit codes: 0 the run got to its end (or a restarted one had nothing left to do); 2 an
invalid scenario, command line, output directory or checkpoint, a failed step, or a run that
makes no progress towards its stop conditions (:class:`~softgrain.errors.NoProgress`); 128 +
the signal's number when SIGINT (130) or SIGTERM (143) stopped the run.

Started by an MPI launcher with more than one process (``mpiexec -n N softgrain run ...``),
``run`` is distributed over the processes (:mod:`softgrain.parallel`): rank 0 alone checks
the scenario or checkpoint and prepares the output directory, then tells the others to go
or to stop (an error is printed once, by rank 0); every rank then runs the same loop, rank
0 writing the files, and every rank exits with the same code. The other commands run on
rank 0 alone.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import OutputError, ParameterError, ScenarioError, SoftgrainError

if TYPE_CHECKING:
    from . import pack

#: The checkpoint file of a run, in its output directory.
CHECKPOINT = "checkpoint.h5"
#: Wall time (s) between the progress lines of ``softgrain pack``.
PACK_PROGRESS_SECONDS = 1.0
#: The ``softgrain pack`` options that problems with the packing's parameters name.
PACK_OPTIONS = {"grains": "--grains", "d_min": "--d-min", "d_max": "--d-max", "aspect": "--aspect", "seed": "--seed",
                "dimension": "--dimension"}  # fmt: skip


class UsageError(SoftgrainError):
    """Command-line arguments that do not go together."""


def _run(args: argparse.Namespace) -> int:
    prepared = _prepare_run(args)
    if isinstance(prepared, int):
        return prepared
    sim, out, resume, lock = prepared
    try:
        return run_in_directory(sim, out, quiet=args.quiet, resume=resume)
    finally:
        lock.release()


@contextlib.contextmanager
def _holding(path):
    """The output directory ``path`` held for this run (`io.hold_output_dir`), released
    again if preparing the run there fails."""
    from .io import hold_output_dir

    lock = hold_output_dir(path)
    try:
        yield lock
    except BaseException:
        lock.release()
        raise


def _prepare_run(args: argparse.Namespace, comm=None):
    """Everything ``softgrain run`` checks and prepares before the first step: the simulation
    (``comm``: distributed over its ranks), its output directory, whether it resumes a run,
    and the lock that holds the directory until the caller releases it after the run; or
    the exit code when there is nothing to run. No communication: in a distributed run,
    rank 0 calls it alone."""
    if args.restart is not None:
        return _prepare_restart(args, comm)
    from .config import load_scenario
    from .io import atomic_write_text, prepare_output_dir
    from .simulation import Simulation

    if args.scenario is None:
        raise UsageError("give a scenario file (softgrain run SCENARIO -o OUT) or a checkpoint (--restart CHECKPOINT)")
    if args.output is None:
        raise UsageError("give the output directory: -o OUT")
    overrides = list(args.set or [])
    if args.threads is not None:
        overrides.append(f"solver.threads={args.threads}")
    scenario = load_scenario(args.scenario, overrides)  # validated before anything is written
    sim = Simulation(scenario, comm=comm)
    with _holding(args.output) as lock:
        out = prepare_output_dir(args.output, overwrite=args.overwrite)
        atomic_write_text(out / "scenario.toml", sim.scenario_toml)  # the resolved scenario, dumped once
    return sim, out, False, lock


def _prepare_restart(args: argparse.Namespace, comm=None):
    from .simulation import Simulation

    given = [what for what, on in (("a scenario file", args.scenario is not None), ("--set", bool(args.set)),
             ("--threads", args.threads is not None), ("--overwrite", args.overwrite)) if on]  # fmt: skip
    if given:
        raise UsageError(
            f"--restart continues the run of the checkpoint with the scenario stored in it, in place: "
            f"{' and '.join(given)} cannot go with it"
        )
    # Everything is read and checked before anything is written.
    sim = Simulation.from_checkpoint(args.restart, comm=comm)
    ck = sim.restored_from
    if sim.finished():
        print(
            f"softgrain: the run of {ck.path} got to its end at step {ck.step} (t = {ck.time:.6g} s): "
            "nothing to continue",
            file=sys.stderr,
        )
        return 0
    out = Path(args.output) if args.output is not None else ck.path.parent
    with _holding(out) as lock:
        note = _prepare_restart_dir(out, ck)
    if note is not None:
        print(note, file=sys.stderr, flush=True)
    return sim, out, True, lock


def _run_distributed(args: argparse.Namespace, comm) -> int:
    """``softgrain run`` over the ranks of ``comm`` (an MpiComm of more than one rank)."""
    from .simulation import Simulation

    if comm.rank == 0:
        try:
            prepared = _prepare_run(args, comm)
        except SoftgrainError as e:
            print(f"softgrain: {e}", file=sys.stderr)
            prepared = 2
        if isinstance(prepared, int):
            comm.world.bcast(("exit", prepared), root=0)
            return prepared
        sim, out, resume, lock = prepared
        comm.world.bcast(("run", None if resume else sim.scenario, str(out), resume), root=0)
    else:
        lock = None
        what = comm.world.bcast(None, root=0)
        if what[0] == "exit":
            return what[1]
        _, scenario, out, resume = what
    # The others build the same simulation (rank 0 checked that it can be built); each says
    # whether it could (a checkpoint rank 0 can read but another cannot), before any step.
    error = None
    if comm.rank != 0:
        try:
            sim = Simulation.from_checkpoint(args.restart, comm=comm) if resume else Simulation(scenario, comm=comm)
        except SoftgrainError as e:
            error = f"rank {comm.rank}: {e}"
    try:
        errors = [e for e in comm.world.allgather(error) if e is not None]
        if errors:
            if comm.rank == 0:
                print(f"softgrain: {errors[0]}", file=sys.stderr)
            return 2
        return run_in_directory(sim, Path(out), quiet=args.quiet, resume=resume)
    finally:
        if lock is not None:
            lock.release()


def _first_difference(a: object, b: object, key: str = "") -> str | None:
    """The dotted key of the first difference between two plain TOML-like trees."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in list(a) + [k for k in b if k not in a]:
            d = _first_difference(a.get(k), b.get(k), f"{key}.{k}" if key else k)
            if d is not None:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b)):
            d = _first_difference(x, y, f"{key}[{i}]")
            if d is not None:
                return d
        return None
    return None if a == b else (key or "<top level>")


def _prepare_restart_dir(out: Path, ck) -> str | None:
    """Check that ``out`` can take the continued outputs of checkpoint ``ck``: the directory
    of the same run (its ``scenario.toml`` is the checkpoint's scenario), or one holding
    nothing but checkpoints (then the outputs start afresh at the checkpoint's step).
    Returns the line to print about outputs the run wrote that are gone, if any."""
    from .io import LOCK, atomic_write_text, check_own_names, remove_temporaries, special_kind

    if out.exists() and not out.is_dir():
        raise OutputError(f"output path {out} exists and is not a directory; choose another path")
    entries = [e for e in out.iterdir() if e.name != LOCK] if out.is_dir() else []
    if all(e.is_file() and e.name.startswith("checkpoint") and e.suffix == ".h5" for e in entries):
        try:
            out.mkdir(parents=True, exist_ok=True)
            atomic_write_text(out / "scenario.toml", ck.scenario_toml)
        except OSError as e:
            raise OutputError(f"cannot create or write output directory {out}: {e.strerror or e}") from e
        return None
    theirs = out / "scenario.toml"
    own = out.resolve() == ck.path.parent.resolve()
    for name in ("scenario.toml", "series.csv", "points.pvd"):  # the files a restart reads there
        kind = special_kind(out / name)
        if kind is not None:
            raise OutputError(f"{out / name} is {kind}, not a regular file; expected the {name} of the run of "
                              f"{ck.path}; put that back, or continue in an empty directory (-o)")  # fmt: skip
    check_own_names(out)
    if not theirs.is_file() and own:
        raise OutputError(
            f"{theirs} is missing from the directory of the run of {ck.path}: without it the outputs there "
            f"cannot be told to be this run's; put it back, or continue in an empty directory (-o)"
        )
    if not theirs.is_file():
        raise OutputError(
            f"output directory {out} is not empty and holds no scenario.toml of a softgrain run; "
            f"continue the run of {ck.path} in its own directory, or in an empty one (-o)"
        )
    if not _holds_text(theirs, ck.scenario_toml):
        _check_same_scenario(out, theirs, ck, own)
    note = _check_continued_outputs(out, ck)
    try:
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as e:
        raise OutputError(f"cannot write in output directory {out}: {e.strerror or e}") from e
    remove_temporaries(out)
    return note


def _holds_text(path: Path, text: str) -> bool:
    """Whether ``path`` holds ``text`` byte for byte: the scenario.toml a run wrote is then the
    checkpoint's scenario without being parsed and validated again (11 s for 10^6 grains)."""
    data = text.encode("utf-8")
    try:
        return path.stat().st_size == len(data) and path.read_bytes() == data
    except OSError:
        return False


def _check_same_scenario(out: Path, theirs: Path, ck, own: bool) -> None:
    """Refuse ``out`` unless its scenario.toml ``theirs``, read and validated, is the scenario of
    checkpoint ``ck`` (``own``: ``out`` is the checkpoint's directory)."""
    from .config import load_scenario

    try:
        scenario = load_scenario(theirs)
    except ScenarioError as e:
        raise OutputError(f"output directory {out}: its scenario.toml cannot be read back: {e.one_line()}") from None
    if scenario != ck.scenario:
        key = _first_difference(scenario.to_dict(), ck.scenario.to_dict())
        if own:
            raise OutputError(
                f"the scenario.toml of the run of {ck.path} was changed since the run wrote it (first at {key}): "
                f"the checkpoint continues the scenario stored in it; put that scenario.toml back, or continue "
                f"in an empty directory (-o)"
            )
        raise OutputError(
            f"output directory {out} holds the outputs of another run: its scenario.toml differs from the "
            f"scenario of checkpoint {ck.path} (first at {key}); continue in the run's own directory or an empty one"
        )


def _check_continued_outputs(out: Path, ck) -> str | None:
    """Refuse to continue a series or a ParaView collection that was deleted after the run wrote
    some of it: the continued file would start in the middle of the run. Contact files deleted
    from ``contacts/`` are, like frames deleted from ``frames/``, no index's entries: the network
    continues without them, and the line returned says how many are gone."""
    from .io import PvdSeries
    from .observers import ContactNetwork, ParaviewFrames, SeriesFile, contact_files

    written = (("series.csv", SeriesFile.checkpoint_name, "rows", "row"),
               ("points.pvd", ParaviewFrames.checkpoint_name, "frames", "frame"))  # fmt: skip
    for name, observer, count, what in written:
        n = int(ck.observers.get(observer, {}).get(count, 0))
        if n > 0 and not (out / name).is_file():
            wrote = f"{n} {what}{'s' * (n != 1)}"
            raise OutputError(
                f"{out / name} is missing, though the run wrote {wrote} of it before its checkpoint at step "
                f"{ck.step}: continued, it would start in the middle of the run; put it back, or continue in an "
                f"empty directory (-o), where every output starts afresh at step {ck.step}"
            )
    if (out / "points.pvd").is_file():
        PvdSeries.open_existing(out / "points.pvd")  # refused here, not after series.csv was rewritten
    wrote = int(ck.observers.get(ContactNetwork.checkpoint_name, {}).get("files", 0))
    missing = wrote - len(contact_files(out / "contacts", ck.step))
    if missing <= 0:
        return None
    return (f"softgrain: {missing} of the {wrote} contact file(s) that the run wrote to {out / 'contacts'} before "
            f"its checkpoint at step {ck.step} are missing: the contact network continues without them")


def run_in_directory(
    sim, out: Path, *, quiet: bool = False, resume: bool = False, stop_after_steps: int | None = None
) -> int:
    """Run ``sim`` as ``softgrain run`` does: series, ParaView frames, contact network and
    ``checkpoint.h5`` in ``out`` (``resume``: continuing a restored run's outputs there),
    SIGINT and SIGTERM stopping it cleanly. Returns the exit code. ``stop_after_steps``
    stops it like a signal after that many steps, with exit code 0 (tests)."""
    from .observers import ContactNetwork, ParaviewFrames, Progress, SeriesFile
    from .simulation import stop_on_signals

    out = Path(out)
    output = sim.scenario.output
    again = sim if resume else None
    root = sim.is_root  # distributed: rank 0 writes the files and prints, every rank runs the loop
    series = None
    observers: list = []
    if root and not quiet:
        print(_resources(sim), file=sys.stderr, flush=True)
        if sim.parallel is not None:
            print(sim.model.describe(), file=sys.stderr, flush=True)

    def writers() -> None:
        nonlocal series
        series = SeriesFile(out / "series.csv", sim.columns, resume=again)
        observers.extend([series, ParaviewFrames(out, output.vtk_every, resume=again),
                          ContactNetwork(out, output.vtk_every, resume=again)])  # fmt: skip
        if not quiet:
            observers.append(Progress(output.progress_every))

    sim.collectively(writers if root else lambda: None)
    frames = next((o for o in observers if isinstance(o, ParaviewFrames)), None)
    if frames is not None and frames.missing:
        print(f"softgrain: {len(frames.missing)} frame(s) that {out / 'points.pvd'} named are missing "
              f"(first {frames.missing[0]}): dropped from the collection", file=sys.stderr, flush=True)  # fmt: skip
    checkpoint = out / CHECKPOINT
    with stop_on_signals() as stop:
        try:
            finished = sim.run(
                observers, checkpoint=checkpoint, stop=stop, stop_after_steps=stop_after_steps, resume=resume
            )
        except KeyboardInterrupt:
            signum = stop.again or signal.SIGINT
            where = "" if sim.parallel is None else f" (rank {sim.parallel.rank})"
            print(
                f"softgrain: {signal.Signals(signum).name} again{where}: stopped at once, in step "
                f"{sim.model.step_count + 1}; the outputs written so far are valid and {checkpoint} holds the "
                "last checkpoint",
                file=sys.stderr,
                flush=True,
            )
            if sim.parallel is not None:
                if series is not None:
                    series.close()
                sim.parallel.abort(128 + signum)  # the other ranks may be waiting in a step
            return 128 + signum
        finally:
            if series is not None:
                series.close()
    if not root:
        return 128 + sim.stop_signal if sim.stop_signal else 0
    if not finished:
        k, t = sim.model.step_count, sim.model.time
        how = f"stopped by {signal.Signals(sim.stop_signal).name}" if sim.stop_signal else "stopped"
        print(
            f"softgrain: {how} after step {k} (t = {t:.6g} s); the outputs so far and the checkpoint {checkpoint} "
            f"are written; continue with: {_continue_command(sim)} --restart {checkpoint}",
            file=sys.stderr,
        )
        return 128 + sim.stop_signal if sim.stop_signal else 0
    print(f"wrote {out / 'series.csv'}, {out / 'points.pvd'}, {out / 'contacts'}/ and {checkpoint}", file=sys.stderr)
    return 0


def _resources(sim) -> str:
    """The run's size, first of what a run prints: its grains, material points and the
    memory they take by validation's estimate (`config.memory_estimate`)."""
    from .config import format_bytes, memory_estimate

    points, grains = int(sim.initial_points_per_grain.sum()), len(sim.scenario.grains)
    return (f"softgrain: {grains:,} grain{'s' if grains != 1 else ''}, {points:,} material points, "
            f"about {format_bytes(memory_estimate(points, sim.scenario.discretisation.shape_functions))} of memory")  # fmt: skip


def _continue_command(sim) -> str:
    """The command that continues a stopped run (on as many processes as it ran on)."""
    return "softgrain run" if sim.parallel is None else f"mpiexec -n {sim.parallel.size} softgrain run"


def _plot(args: argparse.Namespace) -> int:
    from .plot import plot_runs

    for path in plot_runs([Path(p) for p in args.runs], Path(args.output) if args.output else None):
        print(f"wrote {path}", file=sys.stderr)
    return 0


def _analyse(args: argparse.Namespace) -> int:
    from .analysis import analyse, check_analysis_path, format_table, write_analysis

    for run in args.runs:  # nothing is read where an analysis.json could not be written
        check_analysis_path(Path(run))
    results = [analyse(Path(run)) for run in args.runs]  # every run is read before anything is written
    for run, result in zip(args.runs, results):
        print(f"wrote {write_analysis(Path(run), result)}", file=sys.stderr)
    print(format_table(results))
    return 0


def add_pack_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``softgrain pack`` options to ``parser`` (a subcommand's parser)."""
    parser.add_argument("-n", "--n", "--grains", dest="grains", default="300", metavar="N",
                        help="number of grains (default: 300)")  # fmt: skip
    parser.add_argument("--d-min", default="2e-3", metavar="M", help="smallest diameter, m (default: 2e-3)")
    parser.add_argument("--d-max", default="4e-3", metavar="M", help="largest diameter, m (default: 4e-3)")
    parser.add_argument("--d", nargs=2, metavar=("D_MIN", "D_MAX"),
                        help="both diameters at once, m (the form of DESIGN.md: --d 2e-3 4e-3)")  # fmt: skip
    parser.add_argument("--aspect", default="1.0", metavar="W/H",
                        help="box width/height (default: 1); in 3D the depth equals the width")  # fmt: skip
    parser.add_argument("--seed", default="0", metavar="S", help="random seed, integer >= 0 (default: 0)")
    parser.add_argument("--dimension", default="2", metavar="D",
                        help="2: disks in a rectangle, 3: spheres in a box (default: 2)")  # fmt: skip
    parser.add_argument("-o", "--output", required=True, metavar="CSV",
                        help="packing file (x,y,diameter; x,y,z,diameter in 3D); the sidecar .json is written "
                             "beside it")  # fmt: skip
    parser.add_argument("--overwrite", action="store_true", help="replace existing output files")


class _PackProgressLines:
    """A line on stderr every PACK_PROGRESS_SECONDS: the relaxation, where φ_J is bracketed, and once it is,
    the bisections left and an ETA at the pace of the relaxations so far."""

    def __init__(self, start: float):
        self.start, self.last = start, start

    def __call__(self, p: pack.PackProgress) -> None:
        now = time.perf_counter()
        if now - self.last < PACK_PROGRESS_SECONDS:
            return
        self.last = now
        line = (f"pack: relaxation {p.relaxations + 1} at phi = {p.phi:.6f}, FIRE iteration {p.iteration}, "
                f"E/N = {p.energy_per_grain:.2e}")  # fmt: skip
        left = p.relaxations_left()
        if left is None:
            line += f"; unjammed up to phi = {p.unjammed:.5f}" if p.unjammed > 0 else ""
            line += "; phi_J not bracketed yet"
        else:
            line += f"; phi_J in ({p.unjammed:.6f}, {p.jammed:.6f}], about {left} relaxations left"
            if p.relaxations > 0:
                line += f", ETA {left * (now - self.start) / p.relaxations:.0f} s"
        print(line, file=sys.stderr, flush=True)


def _parse_number(text: object, kind: type) -> object:
    """``text`` as an int or float when it reads as one, else unchanged (validation then names it)."""
    if not isinstance(text, str):
        return text
    try:
        return kind(text.strip())
    except ValueError:
        return text


def run_pack(args: argparse.Namespace) -> int:
    """``softgrain pack``: validate, pack (:func:`softgrain.pack.pack`), write; a summary on stderr.
    Returns the exit status 0."""
    from . import pack  # scipy's optimisers and trees: only this command needs them at once
    kinds = {"grains": int, "d_min": float, "d_max": float, "aspect": float, "seed": int, "dimension": int}
    if getattr(args, "d", None):
        args.d_min, args.d_max = args.d
    given = {name: getattr(args, name) for name in kinds}
    values = {name: _parse_number(text, kinds[name]) for name, text in given.items()}
    problems = pack.parameter_problems(**values, keys=PACK_OPTIONS)
    if problems:  # show each value as typed
        typed = {PACK_OPTIONS[name]: text for name, text in given.items()}
        raise ParameterError([(key, typed[key], allowed) for key, _, allowed in problems], source="softgrain pack",
                             what="command-line options")  # fmt: skip
    pack.check_output(args.output, args.overwrite)
    t0 = time.perf_counter()
    packing = pack.pack(**values, progress=_PackProgressLines(t0))
    elapsed = time.perf_counter() - t0
    csv_path, json_path = pack.write_packing(packing, args.output, overwrite=args.overwrite)
    sides = [packing.width, packing.height] + ([] if packing.depth is None else [packing.depth])
    print(
        f"packed {packing.n} grains in {elapsed:.1f} s: phi_J = {packing.phi_jammed:.5f}, "
        f"Z = {packing.mean_contact_number:.3f} ({packing.mean_contact_number_without_rattlers:.3f} without "
        f"{packing.rattlers} rattler{'' if packing.rattlers == 1 else 's'}), largest overlap {packing.max_overlap:.2e}, "
        f"shrink factor {packing.shrink_factor!r} -> phi = {packing.phi:.5f}; box {' x '.join(map(repr, sides))} "
        f"m\nwrote {csv_path} and {json_path}",
        file=sys.stderr,
    )
    if packing.rattlers > packing.n / 2:
        dims = {2: "two", 3: "three"}[packing.dimension]
        print(
            f"warning: {packing.rattlers} of {packing.n} grains are rattlers: the box "
            f"({min(sides):.3g} m across) is too narrow for a {dims}-dimensional packing "
            "of these grains; use more grains or an aspect closer to 1",
            file=sys.stderr,
        )
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="softgrain", description="Soft-grain packings: implicit MPM + contact dynamics")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser(
        "run", help="run a scenario, or continue one from its checkpoint",
        usage="softgrain run SCENARIO -o OUT [--set KEY=VALUE ...] [--overwrite] [--threads N] [-q]\n"
              "       softgrain run --restart CHECKPOINT [-o OUT] [-q]",
    )  # fmt: skip
    r.add_argument("scenario", nargs="?", help="scenario TOML file")
    r.add_argument("-o", "--output", help="output directory (with --restart: default, the checkpoint's directory)")
    r.add_argument(
        "--restart", metavar="CHECKPOINT",
        help="continue the run of this checkpoint (its scenario), appending to its outputs",
    )  # fmt: skip
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario key (repeatable)")
    r.add_argument("--overwrite", action="store_true", help="replace softgrain's outputs in an existing directory")
    r.add_argument("--threads", type=int, help="worker threads (default: solver.threads, 0 = all cores)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    r.set_defaults(func=_run)
    pl = sub.add_parser(
        "plot", help="draw the paper's figures from one or more runs: Figs. 7 and 9 for single grains, "
                     "Figs. 10-15 for compactions (runs with a box), overlaid",
    )  # fmt: skip
    pl.add_argument("runs", nargs="+", help="run output directories")
    pl.add_argument("-o", "--output", help="directory for the figures (default: the first run)")
    pl.set_defaults(func=_plot)
    an = sub.add_parser(
        "analyse", help="fit the compaction study's numbers (jamming point, eqs. 21 and 23): a table, and "
                        "analysis.json in each run",
    )  # fmt: skip
    an.add_argument("runs", nargs="+", help="run output directories")
    an.set_defaults(func=_analyse)
    pk = sub.add_parser(
        "pack", help="prepare a jammed packing of rigid frictionless disks, or spheres with --dimension 3 (DEM): a "
                     "CSV of x, y (, z), diameter and a JSON of the box and the packing's figures",
    )  # fmt: skip
    add_pack_arguments(pk)
    pk.set_defaults(func=run_pack)
    return p


def main(argv: list[str] | None = None) -> int:
    from .parallel.launcher import launched_size

    if launched_size() > 1:  # from the launcher's environment: a serial run never imports mpi4py
        return _main_distributed(argv)
    return _serial(parser().parse_args(argv))


def _serial(args: argparse.Namespace) -> int:
    try:
        return args.func(args)
    except SoftgrainError as e:
        print(f"softgrain: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("softgrain: interrupted", file=sys.stderr)
        return 130


def _main_distributed(argv: list[str] | None) -> int:
    """``main`` in a process of an MPI launch of more than one: every rank returns the same
    exit code, and an error is printed once. A rank that cannot go on with the others (an
    unexpected exception, Ctrl-C outside the loop) ends them all (MPI_Abort) rather than
    leaving them waiting."""
    from .parallel.comm import MpiComm
    from .parallel.launcher import launched_rank, launched_size

    try:
        comm = MpiComm()
    except ImportError as e:
        if launched_rank() == 0:
            print(
                f"softgrain: started by an MPI launcher with {launched_size()} processes, but mpi4py cannot "
                f"be imported ({e}); install mpi4py and an MPI library (pip install mpi4py mpich), or run without "
                "mpiexec",
                file=sys.stderr,
            )
        return 2
    root = comm.rank == 0
    silent = contextlib.ExitStack()
    if not root:  # a command-line error (or --help) is printed once, by rank 0
        silent.enter_context(contextlib.redirect_stderr(io.StringIO()))
        silent.enter_context(contextlib.redirect_stdout(io.StringIO()))
    try:
        with silent:
            args = parser().parse_args(argv)
    except SystemExit as e:  # the same on every rank
        return e.code if isinstance(e.code, int) else 0 if e.code is None else 2
    try:
        if comm.size == 1:
            return _serial(args)
        if args.func is _run:
            return _run_distributed(args, comm)
        code = _serial(args) if root else None  # plot, analyse, pack: rank 0 alone
        return comm.world.bcast(code, root=0)
    except SoftgrainError as e:  # raised on every rank alike: a failed step, an error every rank agreed on
        if root:
            print(f"softgrain: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"softgrain: interrupted (rank {comm.rank})", file=sys.stderr, flush=True)
        comm.abort(130)
        return 130
    except BaseException:
        print(f"softgrain: rank {comm.rank} failed unexpectedly; ending every rank", file=sys.stderr)
        traceback.print_exc()
        sys.stderr.flush()
        comm.abort(1)
        return 1


if __name__ == "__main__":
    sys.exit(main())
