"""The measures (softgrain.measures) on hand-made states: the compaction study's, and
the single grain's plate force against displacement.

References: scipy.stats for the moments (equal weights must agree to
round-off), hand-counted contact networks for the rattler removal, and the
identity of eq. (20) between the reported columns.
"""

import numpy as np
import pytest
from scipy import stats

from softgrain.measures import (
    Box,
    compaction_row,
    contact_lists,
    coordination_without_rattlers,
    rattler_contacts,
    rattlers,
    find_box,
    force_displacement,
    weighted_moments,
)


def test_equal_weights_reproduce_scipy_moments():
    x = np.random.default_rng(3).gamma(2.0, size=1000)
    sd, exkurt = weighted_moments(x, np.ones_like(x))
    assert sd == pytest.approx(np.std(x), rel=1e-12)
    assert exkurt == pytest.approx(stats.kurtosis(x, fisher=True), rel=1e-10)


def test_weights_count_like_repeated_samples():
    x = np.array([1.0, 2.0, 5.0])
    sd, exkurt = weighted_moments(x, np.array([1.0, 2.0, 3.0]))
    repeated = np.array([1.0, 2.0, 2.0, 5.0, 5.0, 5.0])
    assert sd == pytest.approx(np.std(repeated), rel=1e-12)
    assert exkurt == pytest.approx(stats.kurtosis(repeated), rel=1e-12)


def test_constant_field_has_no_spread():
    assert weighted_moments(np.full(4, 0.7), np.ones(4))[0] == 0.0


def test_tiny_spreads_keep_their_moments():
    """The moments are scale-invariant (kurtosis) and scale-equivariant (SD): deviations
    of 1e-139 (a field of round-off, as a fuzzed grain at rest has) must give the moments of
    the same field times 1e139, where m2² would underflow without rescaling."""
    x = np.array([4.30607503e-155, 0.0, 4.30607503e-155, 1.88048684e-139])
    sd, exkurt = weighted_moments(x, np.ones(4))
    sd_big, exkurt_big = weighted_moments(x * 1e139, np.ones(4))
    assert sd == pytest.approx(sd_big * 1e-139, rel=1e-12)
    assert exkurt == pytest.approx(exkurt_big, rel=1e-12) and exkurt == pytest.approx(stats.kurtosis(x * 1e139))


def test_find_box_needs_one_wall_per_side():
    normals = np.array([[0, 1], [1, 0], [-1, 0], [0, -1]])
    assert find_box(normals) == Box(left=1, right=2, bottom=0, top=3)
    assert find_box(normals[:3]) is None
    assert find_box(np.array([[0, 1], [0, 1], [1, 0], [-1, 0], [0, -1]])) is None


def contacts(grain_pairs, wall_pairs):
    alpha = [a for a, _ in grain_pairs] + [a for a, _ in wall_pairs]
    beta = [b for _, b in grain_pairs] + [-1] * len(wall_pairs)
    wall = [-1] * len(grain_pairs) + [w for _, w in wall_pairs]
    return {"alpha": np.array(alpha), "beta_grain": np.array(beta), "beta_wall": np.array(wall)}


def test_rattlers_are_removed_iteratively():
    # Grains 0-3 all touch each other (3 contacts each); grain 4 touches 2, 3 and 5,
    # grain 5 touches 4 only: 5 is a rattler (1 contact < 3), and then so is 4 (2 left).
    # Node pairs repeat (several contact nodes per pair): counted once.
    c = contacts([(0, 1), (0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3), (2, 4), (3, 4), (4, 5)], [])
    pairs, walls = contact_lists(c, 6)
    assert pairs == [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3), (2, 4), (3, 4), (4, 5)]
    assert rattlers(np.array(pairs), walls).tolist() == [False] * 4 + [True, True]
    assert coordination_without_rattlers(pairs, walls) == pytest.approx(2 * 6 / 4)


def test_wall_contacts_keep_a_grain():
    # Grains 0 and 1 touch each other and two walls each: 3 contacts, not rattlers;
    # with one wall each (2 contacts), both are.
    c = contacts([(0, 1)], [(1, 0), (1, 2), (0, 0), (0, 0), (0, 3)])
    pairs, walls = contact_lists(c, 2)
    assert walls.tolist() == [2, 2]
    assert coordination_without_rattlers(pairs, walls) == pytest.approx(1.0)
    pairs, walls = contact_lists(contacts([(0, 1)], [(1, 0), (0, 0)]), 2)
    assert coordination_without_rattlers(pairs, walls) == 0.0
    assert coordination_without_rattlers([], np.zeros(3, dtype=np.int64)) == 0.0


def test_the_rattler_rule_is_d_plus_one_contacts():
    """A frictionless grain is held by d + 1 contacts: 3 disks, 4 spheres (O'Hern et al. 2003).
    Hand-counted: grains 0-4 all touch each other (4 contacts each, K5); grain 5 touches 0, 1, 2
    (3 contacts); grain 6 touches 5 and two walls (3). In 2D nothing is a rattler; in 3D 5 and
    6 are, and then 0-4 keep their 4 contacts among themselves: Z_nr = 2 x 10 / 5 = 4."""
    assert (rattler_contacts(2), rattler_contacts(3)) == (3, 4)
    k5 = [(a, b) for a in range(5) for b in range(a + 1, 5)]
    pairs = np.array(k5 + [(0, 5), (1, 5), (2, 5), (5, 6)])
    walls = np.array([0, 0, 0, 0, 0, 0, 2])
    assert not rattlers(pairs, walls).any()
    assert rattlers(pairs, walls, 2).tolist() == rattlers(pairs, walls).tolist()
    assert rattlers(pairs, walls, 3).tolist() == [False] * 5 + [True, True]
    assert coordination_without_rattlers(pairs, walls) == pytest.approx(2 * 14 / 7)
    assert coordination_without_rattlers(pairs, walls, 3) == pytest.approx(2 * 10 / 5)
    # A tetrahedron of 4 spheres (3 contacts each) holds in 2D's rule, not in 3D's: all rattlers
    tetra = np.array([(a, b) for a in range(4) for b in range(a + 1, 4)])
    assert not rattlers(tetra, np.zeros(4, dtype=np.int64), 2).any()
    assert rattlers(tetra, np.zeros(4, dtype=np.int64), 3).all()


def test_eq_20_holds_between_the_columns():
    """ln(V_S/V_Si) = ln(Φ/Φ_i) + ε with the box width fixed."""
    normals = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]])
    box = find_box(normals)
    points = {"vol0": np.ones(3), "gamma_eq": np.array([0.0, 0.1, 0.2]), "J": np.array([1.0, 0.9, 0.95])}
    empty = contacts([], [])

    def row(height, volume):
        walls = np.array([[0.0, 0.0], [0.03, 0.0], [0.0, 0.0], [0.0, height]])
        return compaction_row(box=box, wall_points=walls, initial_height=0.05, bottom_force_y=-30.0,
                              grain_volume=volume, initial_grain_volume=1.2e-3, pwave_modulus=6e6,
                              points=points, contacts=empty, n_grains=3)  # fmt: skip

    first, later = row(0.05, 1.2e-3), row(0.041, 1.13e-3)
    assert first["vertical_strain"] == 0.0 and first["log_volume_ratio"] == 0.0
    lhs = later["log_volume_ratio"]
    rhs = np.log(later["phi"] / first["phi"]) + later["vertical_strain"]
    assert lhs == pytest.approx(rhs, abs=1e-14)
    assert later["stress"] == pytest.approx(1000.0) and later["stress_over_pwave"] == pytest.approx(1000.0 / 6e6)


def test_no_box_gives_nan_for_box_quantities():
    points = {"vol0": np.ones(2), "gamma_eq": np.zeros(2), "J": np.ones(2)}
    r = compaction_row(box=None, wall_points=np.zeros((0, 2)), initial_height=1.0, bottom_force_y=0.0,
                       grain_volume=1.0, initial_grain_volume=1.0, pwave_modulus=1.0, points=points,
                       contacts=contacts([], []), n_grains=2)  # fmt: skip
    assert np.isnan(r["phi"]) and np.isnan(r["stress"]) and r["log_volume_ratio"] == 0.0


def test_force_displacement_from_first_contact():
    top = np.array([0.0, 1.0, 2.0, 3.0, 5.0])
    force = np.array([0.0, 0.0, 4.0, 6.0, 10.0])
    series = {"top_wall_displacement": top, "top_wall_force_y": force,
              "bottom_wall_force_y": -force}
    d, F = force_displacement(series)
    np.testing.assert_array_equal(d, [0.0, 0.5, 1.5])  # (travel − travel at first F > 0)/2
    np.testing.assert_array_equal(F, [4.0, 6.0, 10.0])
    # F is the mean of the two plates' magnitudes
    d, F = force_displacement({**series, "bottom_wall_force_y": -force / 2})
    np.testing.assert_array_equal(F, [3.0, 4.5, 7.5])


def test_force_displacement_no_contact_and_missing_columns():
    zero = np.zeros(3)
    d, F = force_displacement({"top_wall_displacement": zero, "top_wall_force_y": zero,
                               "bottom_wall_force_y": zero})
    assert d.size == 0 and F.size == 0
    with pytest.raises(ValueError, match="bottom_wall_force_y"):
        force_displacement({"top_wall_displacement": zero, "top_wall_force_y": zero})
