"""Balancing whole grains over workers on the paper's example (§5.2).

Reference: the paper distributes 300 grains with radii in [0.7, 1.2] mm over
60 processes; with the weight taken as the grain's number of material points
(∝ area, here the points of the rings layout at h = 0.1 mm) the imbalance
max/mean − 1 must be below 1 %, as the issue asks, for several draws of the
radii. The paper's greedy alone (printed) is bounded by mean + largest
weight (Graham's bound, checked exactly) but not below 1 % with five grains
per process; the swaps that follow it are what get there.
"""

import pytest

import numpy as np

from softgrain import _native
from softgrain.balance import balance, greedy_largest_first, imbalance


def points_per_grain(radii: np.ndarray, h: float) -> np.ndarray:
    model = _native.Model(h, threads=1)
    for r in radii:
        model.add_disk((0.0, 0.0), 2 * r, "rings", 2, 990.0, (0.0, 0.0), "neo_hookean", 3e6, 1.5e6)
    ids = model.points()["grain_id"]
    return np.bincount(ids, minlength=len(radii)).astype(float)


@pytest.mark.parametrize("seed", range(4))
def test_paper_example_is_balanced_within_one_percent(seed):
    radii = np.random.default_rng(seed).uniform(0.7e-3, 1.2e-3, 300)
    weights = points_per_grain(radii, 1e-4)
    greedy = greedy_largest_first(weights, 60)
    loads = np.bincount(greedy, weights=weights, minlength=60)
    assert loads.max() <= loads.mean() + weights.max()
    owner = balance(weights, 60)
    assert set(owner) == set(range(60)) and len(owner) == 300
    print(f"imbalance: greedy {imbalance(weights, greedy, 60):.3%}, with swaps {imbalance(weights, owner, 60):.3%}")
    assert imbalance(weights, owner, 60) <= imbalance(weights, greedy, 60)
    assert imbalance(weights, owner, 60) < 0.01


def test_assignment_is_deterministic_and_total():
    w = np.array([5.0, 5.0, 3.0, 3.0, 1.0])
    a = greedy_largest_first(w, 2)
    assert a.tolist() == greedy_largest_first(w, 2).tolist() == [0, 1, 0, 1, 0]
    assert greedy_largest_first(w, 1).tolist() == [0] * 5
