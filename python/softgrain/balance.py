"""Distribution of whole grains over workers: the paper's largest-first greedy
(§5.2: each grain, largest first, to the currently least-loaded worker), then
moves and swaps of grains between every two workers that even out their
loads — with a few grains per worker (300 grains on 60 processes) the
greedy alone leaves 1–1.7 % imbalance, the swaps take it below 1 %. The
weight tracks the real cost of a grain: its number of material points (the
grain solve costs O(points) per Newton iteration; benchmarks/single_grain.py).

The paper's greedy ignores where grains are: neighbours land on different
workers, and nearly every contact pair crosses between them. ``bisection``
(recursive coordinate bisection at the weighted median) keeps neighbours
together instead, at a coarser balance.

The imbalance reported is max(load)/mean(load) − 1.
"""

from __future__ import annotations

import heapq

import numpy as np


def greedy_largest_first(weights: np.ndarray, workers: int) -> np.ndarray:
    """The worker of each grain. Ties (equal weights, equal loads) go to the
    lowest index, so the assignment is a pure function of its inputs."""
    w = np.asarray(weights, dtype=float)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    owner = np.empty(len(w), dtype=np.int64)
    heap = [(0.0, k) for k in range(workers)]
    for g in sorted(range(len(w)), key=lambda g: (-w[g], g)):
        load, k = heapq.heappop(heap)
        owner[g] = k
        heapq.heappush(heap, (load + w[g], k))
    return owner


def imbalance(weights: np.ndarray, owner: np.ndarray, workers: int) -> float:
    """max(load)/mean(load) − 1 of an assignment."""
    loads = np.bincount(owner, weights=np.asarray(weights, dtype=float), minlength=workers)
    return float(loads.max() / loads.mean() - 1.0)


def _subsets(grains: np.ndarray, w: np.ndarray) -> tuple[list[tuple[int, ...]], np.ndarray]:
    """The subsets of at most two of ``grains`` (the empty one first) and their weights."""
    subsets = [()] + [(g,) for g in grains] + [(g, h) for i, g in enumerate(grains) for h in grains[i + 1 :]]
    return subsets, np.array([sum(w[g] for g in sub) for sub in subsets])


def balance(weights: np.ndarray, workers: int, max_sweeps: int = 100) -> np.ndarray:
    """`greedy_largest_first`, then sweeps over every pair of workers: the
    exchange of at most two grains each way that brings the pair's loads
    closest together (a transfer d from the heavier, 0 < d < the difference;
    pairs of grains make d fine enough where grain weights are few and far
    apart). Each exchange lowers Σ load², so the sweeps end; they go in order
    of workers and grains, so the result is deterministic."""
    w = np.asarray(weights, dtype=float)
    owner = greedy_largest_first(w, workers)
    loads = np.bincount(owner, weights=w, minlength=workers)
    for _ in range(max_sweeps):
        changed = False
        for i in range(workers):
            for j in range(i + 1, workers):
                hi, lo = (i, j) if loads[i] >= loads[j] else (j, i)
                gap = loads[hi] - loads[lo]
                give, give_w = _subsets(np.flatnonzero(owner == hi), w)
                take, take_w = _subsets(np.flatnonzero(owner == lo), w)
                d = give_w[:, None] - take_w[None, :]
                # The pair's difference becomes |gap − 2d|: best at d = gap/2.
                score = np.where((d > 0) & (d < gap), np.abs(gap - 2 * d), np.inf)
                k = int(np.argmin(score))
                if not np.isfinite(score.flat[k]):
                    continue
                a, b = divmod(k, len(take))
                owner[list(give[a])] = lo
                owner[list(take[b])] = hi
                loads[hi] -= d.flat[k]
                loads[lo] += d.flat[k]
                changed = True
        if not changed:
            break
    return owner


def bisection(centres: np.ndarray, weights: np.ndarray, workers: int) -> np.ndarray:
    """The worker of each grain by recursive coordinate bisection: split the
    grains across the longer extent of their centres where the weight on each
    side is closest to its workers' share (workers // 2 on the low side),
    then split each side the same way. Ties in position go by grain index,
    so the assignment is a pure function of its inputs."""
    x = np.asarray(centres, dtype=float).reshape(-1, 2)
    w = np.asarray(weights, dtype=float)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if workers > len(w):
        raise ValueError(f"{workers} workers for {len(w)} grains: each worker needs a grain")
    owner = np.empty(len(w), dtype=np.int64)

    def split(grains: np.ndarray, count: int, first: int) -> None:
        if count == 1:
            owner[grains] = first
            return
        extent = x[grains].max(axis=0) - x[grains].min(axis=0)
        axis = int(np.argmax(extent))
        grains = grains[np.lexsort((grains, x[grains, axis]))]
        low = count // 2
        cumulative = np.cumsum(w[grains])
        # k grains on the low side, leaving at least one grain per worker.
        k = np.arange(low, len(grains) - (count - low) + 1)
        best = k[np.argmin(np.abs(cumulative[k - 1] - cumulative[-1] * low / count))]
        split(grains[:best], low, first)
        split(grains[best:], count - low, first + low)

    split(np.arange(len(w)), workers, 0)
    return owner
