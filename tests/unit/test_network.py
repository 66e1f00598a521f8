"""softgrain.network: contact nodes summed pair by pair (the contact network file)."""

from __future__ import annotations

import numpy as np
import pytest

from softgrain.network import CONTACT_COLUMNS, contact_pairs, contact_rows


def hand_made() -> dict:
    """Three grains: 0–1 through two nodes, 0 on wall 0 through one, 1 on wall 1 through two,
    listed out of order (the native list is ordered, the aggregation must not depend on it)."""
    nodes = [
        # alpha, beta_grain, beta_wall, node x, y, normal x, y, f_n, f_t
        (1, -1, 1, 2.0, 0.0, 0.0, 1.0, 2.0, 0.5),
        (0, 1, -1, 1.0, 1.0, -1.0, 0.0, 1.0, 0.0),
        (0, -1, 0, 0.0, -1.0, 0.0, 1.0, 4.0, -1.0),
        (0, 1, -1, 1.0, 3.0, -1.0, 0.0, 3.0, 2.0),
        (1, -1, 1, 4.0, 0.0, 0.0, 1.0, 6.0, 0.0),
    ]
    a = np.array(nodes)
    normal = a[:, 5:7]
    tangent = np.stack([-normal[:, 1], normal[:, 0]], axis=1)
    force = a[:, 7:8] * normal + a[:, 8:9] * tangent
    return {
        "alpha": a[:, 0].astype(np.int64),
        "beta_grain": a[:, 1].astype(np.int64),
        "beta_wall": a[:, 2].astype(np.int64),
        "node": a[:, 3:5],
        "normal": normal,
        "f_n": a[:, 7],
        "f_t": a[:, 8],
        "force": force,
    }


CENTERS = np.array([[0.0, 0.0], [2.0, 1.0], [9.0, 9.0]])


def test_one_entry_per_pair_in_order():
    p = contact_pairs(hand_made(), CENTERS)
    assert p["alpha"].tolist() == [0, 0, 1]
    assert p["beta"].tolist() == [-1, 1, -1]  # walls before grains for each alpha
    assert p["beta_wall"].tolist() == [0, -1, 1]
    assert p["nodes"].tolist() == [1, 2, 2] and p["nodes"].sum() == 5


def test_sums_of_the_nodal_forces():
    c, p = hand_made(), contact_pairs(hand_made(), CENTERS)
    np.testing.assert_allclose(p["f_n"], [4.0, 4.0, 8.0])
    np.testing.assert_allclose(p["f_t"], [-1.0, 2.0, 0.5])
    np.testing.assert_allclose(p["force"][1], c["force"][1] + c["force"][3])
    np.testing.assert_allclose(p["force"][1], [-4.0, -2.0])  # f_n n + f_t t, t = n rotated by +90°
    # nothing is lost: the pairs carry the total force of the nodes
    np.testing.assert_allclose(p["force"].sum(axis=0), c["force"].sum(axis=0))


def test_action_reaction_leaves_only_the_wall_forces():
    """Net contact force on every grain: +force on alpha, -force on a grain beta. Its sum over
    the grains is the sum over the wall rows (the grains' pair forces cancel)."""
    p = contact_pairs(hand_made(), CENTERS)
    net = np.zeros((3, 2))
    for a, b, f in zip(p["alpha"], p["beta"], p["force"]):
        net[a] += f
        if b >= 0:
            net[b] -= f
    walls = p["beta_wall"] >= 0
    np.testing.assert_allclose(net.sum(axis=0), p["force"][walls].sum(axis=0))
    np.testing.assert_allclose(net[2], 0.0)


def test_contact_point_is_the_f_n_weighted_node_position():
    p = contact_pairs(hand_made(), CENTERS)
    np.testing.assert_allclose(p["point"], [[0.0, -1.0], [1.0, (1 * 1.0 + 3 * 3.0) / 4], [(2 * 2 + 6 * 4) / 8, 0.0]])


def test_branch_vectors():
    p = contact_pairs(hand_made(), CENTERS)
    np.testing.assert_allclose(p["branch"][1], CENTERS[1] - CENTERS[0])  # grain pair: centre to centre
    np.testing.assert_allclose(p["branch"][0], p["point"][0] - CENTERS[0])  # wall: centre to contact point
    np.testing.assert_allclose(p["branch"][2], p["point"][2] - CENTERS[1])


def test_no_contact():
    empty = {k: np.zeros((0, 2) if k in ("node", "normal", "force") else 0) for k in hand_made()}
    empty.update({k: np.zeros(0, dtype=np.int64) for k in ("alpha", "beta_grain", "beta_wall")})
    p = contact_pairs(empty, CENTERS)
    assert all(len(v) == 0 for v in p.values())
    assert p["force"].shape == (0, 2) and p["branch"].shape == (0, 2)
    assert contact_rows(p, 0, 0.0, ["w"]) == []


def test_rows_follow_the_columns():
    p = contact_pairs(hand_made(), CENTERS)
    rows = contact_rows(p, 7, 0.5, ["bottom", "top"])
    assert len(rows) == 3 and all(len(r) == len(CONTACT_COLUMNS) for r in rows)
    first = dict(zip(CONTACT_COLUMNS, rows[0]))
    assert first["step"] == 7 and first["time"] == 0.5 and first["beta_wall"] == "bottom" and first["beta"] == -1
    assert dict(zip(CONTACT_COLUMNS, rows[1]))["beta_wall"] == ""
    assert dict(zip(CONTACT_COLUMNS, rows[2]))["beta_wall"] == "top"
    assert first["f_n"] == pytest.approx(4.0) and isinstance(first["nodes"], int)
