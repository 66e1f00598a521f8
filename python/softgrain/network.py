"""The contact network: the last step's active contact nodes summed pair by pair.

The native model lists every contact node that carries a normal force
(``Model.contacts()``); a *contact* here is a pair of bodies — two grains
(α, β), or a grain α and a wall — with at least one such node. For each pair
:func:`contact_pairs` gives the number of nodes, the summed normal and
tangential forces, the summed force vector on α (β receives its opposite),
the contact point (the f_n-weighted mean of the node positions) and the branch
vector l from α's centre of mass to β's (to the contact point for a wall).

With these, the contact stress of a sample of area V is
σ = (1/V) Σ_rows force ⊗ branch (tension positive: a compressed packing has
σ_yy < 0), the fabric is Σ n ⊗ n over the unit branch vectors, and the
force chains are the rows with f_n above the mean.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

#: Columns of ``contacts/contacts_<step>.csv``, in order (units in docs/outputs.md).
CONTACT_COLUMNS = [
    "step", "time", "alpha", "beta", "beta_wall", "nodes", "f_n", "f_t", "force_x", "force_y",
    "point_x", "point_y", "branch_x", "branch_y",
]  # fmt: skip


def contact_pairs(contacts: Mapping[str, np.ndarray], centers: np.ndarray) -> dict[str, np.ndarray]:
    """One entry per contact pair, from the nodes of ``Model.contacts()``.

    ``contacts`` holds per node ``alpha``, ``beta_grain`` (−1 for a wall),
    ``beta_wall`` (−1 for a grain), ``node`` (N×2, m), ``f_n``, ``f_t`` (N/m)
    and ``force`` (N×2, N/m, on α); ``centers`` are the grains' centres of
    mass (n×2, m). Returns arrays over the pairs, ordered by α, then the walls
    (in wall order), then the grains β: ``alpha``, ``beta`` (grain index or
    −1), ``beta_wall`` (wall index or −1), ``nodes`` (count), ``f_n``,
    ``f_t``, ``force`` (P×2, summed), ``point`` (P×2, the f_n-weighted mean
    node position) and ``branch`` (P×2: β's centre minus α's, or the contact
    point minus α's centre for a wall).
    """
    alpha = np.asarray(contacts["alpha"], dtype=np.int64)
    beta = np.asarray(contacts["beta_grain"], dtype=np.int64)
    wall = np.asarray(contacts["beta_wall"], dtype=np.int64)
    node = np.asarray(contacts["node"], dtype=float).reshape(-1, 2)
    f_n = np.asarray(contacts["f_n"], dtype=float)
    f_t = np.asarray(contacts["f_t"], dtype=float)
    force = np.asarray(contacts["force"], dtype=float).reshape(-1, 2)
    centers = np.asarray(centers, dtype=float).reshape(-1, 2)
    keys, which = np.unique(np.stack([alpha, beta, wall], axis=1).reshape(-1, 3), axis=0, return_inverse=True)
    which = which.reshape(-1)
    n = len(keys)

    def total(values: np.ndarray) -> np.ndarray:
        return np.bincount(which, weights=values, minlength=n)

    def total2(values: np.ndarray) -> np.ndarray:
        return np.stack([total(values[:, 0]), total(values[:, 1])], axis=1).reshape(n, 2)

    sum_n = total(f_n)
    weights = np.where(sum_n > 0, sum_n, 1.0)
    point = total2(node * f_n[:, None]) / weights[:, None]
    a, b, w = keys[:, 0], keys[:, 1], keys[:, 2]
    ahead = point.copy()  # walls: the contact point
    ahead[b >= 0] = centers[b[b >= 0]]
    branch = ahead - centers[a]
    return {
        "alpha": a,
        "beta": b,
        "beta_wall": w,
        "nodes": np.bincount(which, minlength=n).astype(np.int64),
        "f_n": sum_n,
        "f_t": total(f_t),
        "force": total2(force),
        "point": point,
        "branch": branch,
    }


def contact_rows(pairs: Mapping[str, np.ndarray], step: int, time: float, wall_names: Sequence[str]) -> list[list]:
    """The rows of the contact network file (:data:`CONTACT_COLUMNS`): ``beta_wall`` as the wall's name."""
    rows = []
    for k in range(len(pairs["alpha"])):
        w = int(pairs["beta_wall"][k])
        rows.append(
            [
                int(step), float(time), int(pairs["alpha"][k]), int(pairs["beta"][k]), wall_names[w] if w >= 0 else "",
                int(pairs["nodes"][k]), float(pairs["f_n"][k]), float(pairs["f_t"][k]),
                *map(float, pairs["force"][k]), *map(float, pairs["point"][k]), *map(float, pairs["branch"][k]),
            ]
        )  # fmt: skip
    return rows
