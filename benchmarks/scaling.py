"""Scaling benchmark: the paper's 300-grain compaction (examples/compaction/lambda_3.toml,
201 526 material points, Δt = 0.1 µs) on 1 and 2 MPI processes (one thread each) and on
1 and 2 threads (one process), then the communication of a step on 1 to 4 processes,
then a model of the step fed by these measurements, projected to 60 and 600 processes.

Measured, for a fixed number of steps after one untimed step (the first builds the solver
caches): wall time per step, speedup and efficiency against one process with one thread;
per step, the messages and bytes each rank sends and receives (the counters of
softgrain.parallel.MpiComm), rank 0 against the largest of the others; the latency and
bandwidth of this machine's MPI by a ping-pong between two processes, in the same run.

The model of one step on P processes:

    T(P) = G · max_load(P) / total_load + C(P)                      compute
         + L · m(P) + b(P) / B                                      point-to-point exchanges
         + n_ag · L · ceil(log2 P) + g(P) / B                       allgathers

G the grain work of a step (wall time on one process and thread, less its contact time),
shared out by the balance of softgrain.balance on the real weights (material points per
grain); C(P) = c_whole + c_shared / P the contact time of a step, split by the contact
time measured on 2 processes (the slowest rank's, less its time in communication calls,
which the core reports apart: what it does not save is kept whole at every P); L, B the ping-pong latency and bandwidth. The core exchanges contact data only
between ranks whose grains are candidate pairs (overlapping windows), so the busiest rank's
messages are m(P) = fill · (exchange calls per step) · (its peer ranks), the peers counted
from the grains' windows and the partition at each P (all the other ranks at P = 2..4,
a handful at P = 300), fill measured at P = 2..4; its bytes b(P) = a + b/P (the
contact-side data of the grains it owns, fitted at P = 2..4). An allgather (the core's
agreements and exact sums, n_ag per step) costs log2 P latencies and the bytes received,
g(P) = a + c·P (fitted). softgrain puts one whole grain at least on each process, so 300
grains take at most 300: P = 600 is modelled as 300 busy processes and 300 idle ones.
Efficiency E(P) = T(1) / (P · T(P)). Three or four processes oversubscribe a two-core
machine: their counts are exact (they do not depend on speed), their times are not used.

The paper's Fig. 5 (measured speedup, 300 particles, 1 to 60 processes) gives no numbers
in its text, only the trend: the speedup falls away from the ideal line, the efficiency
"decreases quite fast when P increases", which the paper attributes to the traffic of
rank 0. The figure here shows the ideal line, the measured points and the model; the
paper's curve can only be described, not drawn.

Writes benchmark-results/scaling.json and benchmark-results/scaling.png. Prints tables;
asserts nothing. Not part of `make test`.

    .venv/bin/python benchmarks/scaling.py [--steps 10] [--comm-steps 3] [--max-ranks 4]
        [--results benchmark-results/scaling.json] [--reuse earlier.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "examples" / "compaction" / "lambda_3.toml"
MPIEXEC = Path(sys.executable).parent / "mpiexec"
PROJECTED = (60, 600)
MARK = "SCALING-RESULT "


# --------------------------------------------------------------------------- worker (per process)
def _pingpong(comm) -> dict:
    """One-way latency (s) and bandwidth (B/s) between ranks 0 and 1."""
    from mpi4py import MPI

    def round_trip(nbytes: int, reps: int) -> float:
        buf = np.zeros(max(nbytes, 1), dtype=np.uint8)[:nbytes]
        comm.Barrier()
        start = MPI.Wtime()
        for _ in range(reps):
            if comm.rank == 0:
                comm.Send([buf, MPI.BYTE], dest=1, tag=3)
                comm.Recv([buf, MPI.BYTE], source=1, tag=3)
            elif comm.rank == 1:
                comm.Recv([buf, MPI.BYTE], source=0, tag=3)
                comm.Send([buf, MPI.BYTE], dest=0, tag=3)
        return (MPI.Wtime() - start) / reps

    round_trip(1, 50)  # warm-up
    small = round_trip(1, 2000)
    large_bytes = 4 << 20
    large = round_trip(large_bytes, 40)
    latency = small / 2
    return {"latency_s": latency, "bandwidth_Bps": large_bytes / max(large / 2 - latency, 1e-12),
            "pingpong_bytes": large_bytes}  # fmt: skip


def worker(steps: int, threads: int, pingpong: bool, partition: str) -> None:
    from softgrain.config import load_scenario
    from softgrain.parallel.launcher import launched_size
    from softgrain.simulation import Simulation

    comm = None
    if launched_size() > 1:
        from mpi4py import MPI

        comm = MPI.COMM_WORLD
    scenario = load_scenario(SCENARIO, [f"solver.threads={threads}", f"solver.partition={partition}"])
    sim = Simulation(scenario, comm=comm)
    mpi = sim.parallel
    rank, size = (mpi.rank, mpi.size) if mpi else (0, 1)
    points = int(np.sum(sim.initial_points_per_grain))
    sim.model.step()  # untimed: partition, solver caches
    walls, contact, waiting, grain, traffic, newton, iterations = [], [], [], [], [], [], []
    for _ in range(steps):
        if mpi:
            mpi.world.Barrier()
        start = time.perf_counter()
        r = sim.model.step()
        walls.append(time.perf_counter() - start)
        t = r["timings"]
        contact.append(t["contact"])  # the core's contact work, less its communication
        waiting.append(t["communication"])  # moving data and waiting for other ranks
        grain.append(sum(t[k] for k in ("assembly", "factorisation", "solve", "transfers")))
        newton.append(r["newton_iterations"])
        iterations.append(r["contact_iterations"])
        traffic.append(mpi.step.as_dict() if mpi else {})
    mine = {"rank": rank, "wall": walls, "contact": contact, "communication": waiting, "grain": grain,
            "traffic": traffic}
    everyone = mpi.world.gather(mine, root=0) if mpi else [mine]
    extra = _pingpong(mpi.world) if (mpi and pingpong and size >= 2) else {}
    if rank == 0:
        out = {"processes": size, "threads": threads, "steps": steps, "points": points,
               "grains": len(scenario.grains), "newton_per_step": float(np.mean(newton)),
               "contact_iterations_per_step": float(np.mean(iterations)), "ranks": everyone, **extra}  # fmt: skip
        if mpi:
            out["owner"] = sim.model.owner.tolist()
            out["partition"] = sim.model.describe()
        out["points_per_grain"] = sim.initial_points_per_grain.tolist()
        print(MARK + json.dumps(out), flush=True)


# --------------------------------------------------------------------------- driver
def launch(processes: int, threads: int, steps: int, partition: str, pingpong: bool = False) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--steps", str(steps), "--threads", str(threads),
           "--partition", partition]  # fmt: skip
    if pingpong:
        cmd.append("--pingpong")
    if processes > 1:
        cmd = [str(MPIEXEC), "-n", str(processes), *cmd]
    print(f"  running: {' '.join(cmd[:3]) if processes > 1 else 'python'} ... ({processes} process(es), "
          f"{threads} thread(s), {steps} steps)", flush=True)  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr[-4000:]}")
    line = next(line for line in done.stdout.splitlines() if line.startswith(MARK))
    return json.loads(line[len(MARK) :])


def per_step(run: dict) -> float:
    """Wall time per step: rank 0's (every rank ends a step together)."""
    return float(np.mean(run["ranks"][0]["wall"]))


def traffic_summary(run: dict) -> dict:
    """Per step: rank 0's traffic, the largest of the others' (each counter's own largest),
    and the largest over every rank."""
    ranks = sorted(run["ranks"], key=lambda r: r["rank"])
    keys = list(ranks[0]["traffic"][0]) if ranks[0]["traffic"] and ranks[0]["traffic"][0] else []
    each = [{k: float(np.mean([t[k] for t in r["traffic"]])) for k in keys} for r in ranks]
    for e in each:
        e["messages"] = e.get("messages_sent", 0.0) + e.get("messages_received", 0.0)
        e["bytes"] = e.get("bytes_sent", 0.0) + e.get("bytes_received", 0.0)
    keys = list(each[0])

    def largest(group: list[dict]) -> dict:
        return {k: max((e[k] for e in group), default=0.0) for k in keys}

    return {"processes": run["processes"], "rank0": each[0], "others_max": largest(each[1:]), "max": largest(each)}


def windows(grains: list, h: float) -> np.ndarray:
    """Each grain's window on the common grid (lower and upper node, inclusive), from its disk."""
    c = np.array([g.center for g in grains])
    r = np.array([g.diameter / 2 for g in grains])[:, None]
    return np.stack([np.floor((c - r) / h), np.floor((c + r) / h) + 1], axis=1).astype(np.int64)


def candidate_pairs(win: np.ndarray) -> list[tuple[int, int]]:
    """Pairs of grains whose windows overlap (the core's candidate pairs)."""
    lo, hi = win[:, 0], win[:, 1]
    overlap = np.all((lo[:, None, :] <= hi[None, :, :]) & (lo[None, :, :] <= hi[:, None, :]), axis=2)
    a, b = np.nonzero(np.triu(overlap, 1))
    return list(zip(a.tolist(), b.tolist()))


def peer_ranks(pairs: list[tuple[int, int]], owner: np.ndarray, p: int) -> int:
    """The most ranks any rank shares candidate pairs with."""
    peers: list[set] = [set() for _ in range(p)]
    for a, b in pairs:
        if owner[a] != owner[b]:
            peers[owner[a]].add(int(owner[b]))
            peers[owner[b]].add(int(owner[a]))
    return max(len(s) for s in peers)


def model(runs: dict, comms: list[dict], pingpong: dict, grains: list, h: float, ps: list[int], partition: str) -> dict:
    from softgrain.balance import balance, bisection

    centres = np.array([g.center for g in grains])

    def assign(w: np.ndarray, p: int) -> np.ndarray:
        return bisection(centres, w, p) if partition == "bisection" else balance(w, p)

    one = runs["1p1t"]
    t1 = per_step(one)
    contact = float(np.mean(one["ranks"][0]["contact"]))
    grain = t1 - contact
    # The contact time on 2 processes (the slowest rank) splits it into a part shared out
    # between the processes and a part that is not: C(P) = c_whole + c_shared / P.
    contact2 = max(float(np.mean(r["contact"])) for r in runs["2p1t"]["ranks"])
    c_shared = min(contact, max(0.0, 2 * (contact - contact2)))
    c_whole = contact - c_shared
    w = np.asarray(one["points_per_grain"], dtype=float)
    pairs = candidate_pairs(windows(grains, h))
    owners = {p: assign(w, p) for p in ps if 1 < p <= len(grains)}
    measured = [c for c in comms if c["processes"] > 1]
    mp = np.array([c["processes"] for c in measured], dtype=float)
    mx = [c["max"] for c in measured]
    calls = float(np.mean([m["exchange_calls"] for m in mx]))
    gathers = float(np.mean([m["allgather_calls"] for m in mx]))
    # Point-to-point: messages = fill × exchange calls × peer ranks (the peers from the grains'
    # windows and the partition); bytes = a + b/P (the contact-side data of a rank's grains).
    fill = float(np.mean([m["exchange_messages"] / (calls * peer_ranks(pairs, assign(w, int(p)), int(p)))
                          for m, p in zip(mx, mp)]))  # fmt: skip
    fit_b = np.linalg.lstsq(np.stack([np.ones_like(mp), 1 / mp], 1), [m["exchange_bytes"] for m in mx], rcond=None)[0]
    fit_b = np.maximum(fit_b, 0.0)
    # Allgathers: log2(P) latencies each (recursive doubling); bytes received = a + c·P.
    fit_g = np.maximum(np.polyfit(mp, [m["allgather_bytes_received"] for m in mx], 1), 0.0)
    lat, bw = pingpong["latency_s"], pingpong["bandwidth_Bps"]
    rows = []
    for p in ps:
        busy = min(p, len(grains))  # softgrain needs a grain per process: the others would idle
        if busy == 1:
            share, peers, m, b, g = 1.0, 0, 0.0, 0.0, 0.0
        else:
            owner = owners[busy]
            share = float(np.bincount(owner, weights=w, minlength=busy).max() / w.sum())
            peers = peer_ranks(pairs, owner, busy)
            m = fill * calls * peers
            b = float(fit_b[0] + fit_b[1] / busy)
            g = float(np.polyval(fit_g, busy))
        comm = lat * m + b / bw + (gathers * lat * np.ceil(np.log2(busy)) + g / bw if busy > 1 else 0.0)
        c = c_whole + c_shared / busy
        t = grain * share + c + comm
        rows.append({"processes": p, "busy_processes": busy, "seconds_per_step": t, "grain_s": grain * share,
                     "contact_s": c, "comm_s": comm, "peer_ranks": peers, "p2p_messages": m, "p2p_bytes": b,
                     "allgather_bytes": g, "speedup": t1 / t, "efficiency": t1 / (p * t)})  # fmt: skip
    return {"t1": t1, "grain_work_s": grain, "contact_s": contact, "contact_whole_s": c_whole,
            "contact_shared_s": c_shared, "latency_s": lat, "bandwidth_Bps": bw, "exchange_calls": calls,
            "allgather_calls": gathers, "p2p_fill": fill, "p2p_bytes_fit": fit_b.tolist(),
            "allgather_bytes_fit": fit_g.tolist(), "candidate_pairs": len(pairs), "rows": rows}  # fmt: skip


def figure(path: Path, measured: list[tuple[str, int, float]], projection: dict, partition: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = projection["rows"]
    ps = np.array([r["processes"] for r in rows])
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.5))
    a.loglog(ps, ps, "k--", lw=1, label="perfect scaling (the line of the paper's Fig. 5)")
    a.loglog(ps, [r["speedup"] for r in rows], "C0-", label="model (this machine's measurements)")
    for label, p, s in measured:
        a.loglog([p], [s], "s" if "threads" in label else "o", label=f"measured: {label}")
    a.set_xlabel("processes P")
    a.set_ylabel("speedup T(1)/T(P)")
    a.set_title(f"300-grain compaction (lambda = 3 MPa, {partition} partition): speedup")
    a.text(0.03, 0.97, "Paper, Fig. 5 (P = 1 to 60): below the ideal line and\nfalling away from it as P grows; "
           "its numbers\nare not in the text: trend only, not drawn", transform=a.transAxes, va="top",
           fontsize=8)  # fmt: skip
    a.legend(fontsize=7, loc="lower right")
    b.semilogx(ps, [r["efficiency"] for r in rows], "C0-", label="model")
    for label, p, s in measured:
        b.semilogx([p], [s / p], "s" if "threads" in label else "o", label=f"measured: {label}")
    b.set_ylim(0, 1.05)
    b.set_xlabel("processes P")
    b.set_ylabel("efficiency")
    b.set_title("efficiency (the paper: decreases quite fast with P)")
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=10, help="timed steps of the 1/2 process and thread runs")
    p.add_argument("--comm-steps", type=int, default=3, help="steps of the communication counts on 3+ processes")
    p.add_argument("--max-ranks", type=int, default=4, help="largest process count of the communication counts")
    p.add_argument("--results", default="benchmark-results/scaling.json", help="JSON results file (PNG beside it)")
    p.add_argument("--partition", default="greedy", choices=["greedy", "bisection"], help="solver.partition")
    p.add_argument("--reuse", metavar="JSON", help="model and draw the measurements of an earlier results file")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--threads", type=int, default=1, help=argparse.SUPPRESS)
    p.add_argument("--pingpong", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        worker(args.steps, args.threads, args.pingpong, args.partition)
        return

    if args.reuse:
        earlier = json.loads(Path(args.reuse).read_text())
        runs, extra = earlier["raw"]["runs"], earlier["raw"]["comm_runs"]
        args.steps, args.comm_steps, args.partition = earlier["steps"], earlier["comm_steps"], earlier["partition"]
    print(f"scaling of {SCENARIO.relative_to(ROOT)} on {os.cpu_count()} cores, {args.partition} partition")
    if not args.reuse:
        part = args.partition
        runs = {
            "1p1t": launch(1, 1, args.steps, part),
            "1p2t": launch(1, 2, args.steps, part),
            "2p1t": launch(2, 1, args.steps, part, pingpong=True),
        }
        extra = [launch(n, 1, args.comm_steps, part) for n in range(3, args.max_ranks + 1)]
    t1 = per_step(runs["1p1t"])
    print(f"\n{runs['1p1t']['grains']} grains, {runs['1p1t']['points']} material points; "
          f"{runs['2p1t'].get('partition', '')}")  # fmt: skip
    print(f"\n{'configuration':>24} {'s/step':>9} {'speedup':>8} {'efficiency':>10} {'contact s/step':>15} "
          f"{'comm s/step':>12}  (rank 0)")  # fmt: skip
    measured = []
    timing = {}
    for key, label, workers in (("1p1t", "1 process, 1 thread", 1), ("1p2t", "1 process, 2 threads", 2),
                                ("2p1t", "2 processes, 1 thread", 2)):  # fmt: skip
        t = per_step(runs[key])
        c = float(np.mean(runs[key]["ranks"][0]["contact"]))
        w = float(np.mean(runs[key]["ranks"][0]["communication"]))
        timing[key] = {"label": label, "seconds_per_step": t, "speedup": t1 / t, "efficiency": t1 / (workers * t),
                       "contact_seconds_per_step_rank0": c, "comm_seconds_per_step_rank0": w}  # fmt: skip
        print(f"{label:>24} {t:9.3f} {t1 / t:8.2f} {t1 / (workers * t):10.2f} {c:15.3f} {w:12.3f}")
        if workers > 1:
            measured.append((label, workers, t1 / t))

    comms = [traffic_summary(r) for r in (runs["1p1t"], runs["2p1t"], *extra)]
    print(f"\ncommunication per step (sent + received, an allgather counting P - 1 messages each way; "
          f"{args.comm_steps} steps on 3+ processes, oversubscribed)")  # fmt: skip
    print(f"{'P':>3} {'rank 0 msgs':>12} {'rank 0 bytes':>13} {'others max msgs':>16} {'others max bytes':>17} "
          f"{'exchanges':>10} {'allgathers':>11}")  # fmt: skip
    for c in comms:
        r0, o = c["rank0"], c["others_max"]
        print(f"{c['processes']:>3} {r0['messages']:12.1f} {r0['bytes']:13.0f} {o['messages']:16.1f} "
              f"{o['bytes']:17.0f} {r0.get('exchange_calls', 0):10.1f} {r0.get('allgather_calls', 0):11.1f}")

    ping = {k: runs["2p1t"][k] for k in ("latency_s", "bandwidth_Bps")}
    print(f"\nping-pong: latency {ping['latency_s'] * 1e6:.2f} µs, bandwidth {ping['bandwidth_Bps'] / 1e9:.2f} GB/s")
    ps = sorted({1, 2, 3, 4, 8, 16, 30, *PROJECTED, 150, 300})
    from softgrain.config import load_scenario

    scenario = load_scenario(SCENARIO)
    proj = model(runs, comms, ping, scenario.grains, scenario.discretisation.cell_size, ps, args.partition)
    fb, fg = proj["p2p_bytes_fit"], proj["allgather_bytes_fit"]
    print(f"\nmodel: T(P) = G·max_load/total + C(P) + [L·m(P) + b(P)/B] + [n_ag·L·log2(P) + g(P)/B]: "
          f"G = {proj['grain_work_s']:.3f} s, "
          f"C(P) = {proj['contact_whole_s']:.3f} + {proj['contact_shared_s']:.3f}/P s;"
          f"\n  exchanges: m(P) = {proj['p2p_fill']:.2f} × {proj['exchange_calls']:.1f} calls × peer ranks(P), "
          f"b(P) = {fb[0]:.0f} + {fb[1]:.0f}/P bytes;"
          f"\n  allgathers: n_ag = {proj['allgather_calls']:.1f} per step, g(P) = {fg[1]:.0f} + {fg[0]:.0f}·P bytes; "
          f"peer ranks from the {proj['candidate_pairs']} candidate pairs of the grains' windows")  # fmt: skip
    print(f"{'P':>5} {'s/step':>9} {'grain':>8} {'contact':>8} {'comm':>9} {'peers':>6} {'speedup':>8} "
          f"{'efficiency':>10}")  # fmt: skip
    for r in proj["rows"]:
        mark = "  <- projected" if r["processes"] in PROJECTED else ""
        if r["busy_processes"] < r["processes"]:
            mark += f" ({r['processes'] - r['busy_processes']} processes idle: one grain per process at most)"
        print(f"{r['processes']:>5} {r['seconds_per_step']:9.4f} {r['grain_s']:8.4f} {r['contact_s']:8.4f} "
              f"{r['comm_s']:9.2e} {r['peer_ranks']:6d} {r['speedup']:8.2f} {r['efficiency']:10.3f}{mark}")  # fmt: skip
    print("\nthe paper's Fig. 5 gives no numbers in its text (trend only: efficiency falling fast with P, "
          "blamed on rank 0's traffic)")

    path = Path(args.results)
    path.parent.mkdir(parents=True, exist_ok=True)
    png = path.with_suffix(".png")
    figure(png, measured, proj, args.partition)
    result = {
        "scenario": str(SCENARIO.relative_to(ROOT)), "partition": args.partition, "cores": os.cpu_count(),
        "steps": args.steps,
        "comm_steps": args.comm_steps, "grains": runs["1p1t"]["grains"], "points": runs["1p1t"]["points"],
        "partition_2": runs["2p1t"].get("partition"), "timing": timing, "communication": comms, "pingpong": ping,
        "model": proj, "paper_fig5": "qualitative only: no numbers in the text",
        "raw": {"runs": runs, "comm_runs": extra},
    }  # fmt: skip
    from softgrain.io import atomic_write_text

    atomic_write_text(path, json.dumps(result, indent=1) + "\n")
    print(f"wrote {path} and {png}")


if __name__ == "__main__":
    main()
