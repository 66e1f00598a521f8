"""The quantities of the compaction study (paper §6.2, DESIGN.md §1), as pure
functions of the current state: packing fraction, strains, applied stress,
coordination numbers with and without rattlers, and the spread of the
material points' strain and volume change; and of the single-grain study
(§6.1), the plates' force against the centre's displacement from a series
(:func:`force_displacement`).

The box is the rectangle bounded by four axis-aligned walls (normals +x, −x,
+y, −y); the quantities that need it are NaN in a scenario without one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Columns of series.csv that this module fills (units in docs/outputs.md).
COLUMNS = (
    "phi", "vertical_strain", "log_volume_ratio", "stress", "stress_over_pwave",
    "coordination_number_no_rattlers", "gamma_eq_std", "gamma_eq_exkurt", "J_std", "J_exkurt",
)  # fmt: skip

#: Columns of series.csv that :func:`force_displacement` reads (a single grain between plates).
FORCE_DISPLACEMENT_COLUMNS = ("top_wall_displacement", "top_wall_force_y", "bottom_wall_force_y")

#: A grain with fewer contacts than this (grains and walls counted) is a rattler: a
#: frictionless disk is held only by d + 1 = 3 contacts or more (O'Hern, Silbert, Liu &
#: Nagel, PRE 68, 011306, 2003), so one with fewer carries no load of the network. The
#: one definition, for the DEM packings (`softgrain.pack`) and the study's Z alike.
RATTLER_CONTACTS = 3


@dataclass(frozen=True)
class Box:
    """Indices of the walls bounding an axis-aligned box."""

    left: int
    right: int
    bottom: int
    top: int


def find_box(normals: np.ndarray) -> Box | None:
    """The walls with inward normals +x, −x, +y, −y (one each), or None."""
    n = np.asarray(normals, dtype=float).reshape(-1, 2)
    found = {}
    for key, target in (("left", (1, 0)), ("right", (-1, 0)), ("bottom", (0, 1)), ("top", (0, -1))):
        hits = [i for i in range(len(n)) if np.allclose(n[i], target, atol=1e-12)]
        if len(hits) != 1:
            return None
        found[key] = hits[0]
    return Box(**found)


def box_size(box: Box, points: np.ndarray) -> tuple[float, float]:
    """Width and height of the box from its walls' current points (m)."""
    p = np.asarray(points, dtype=float)
    return float(p[box.right, 0] - p[box.left, 0]), float(p[box.top, 1] - p[box.bottom, 1])


def weighted_moments(values: np.ndarray, weights: np.ndarray) -> tuple[float, float]:
    """Standard deviation and excess kurtosis m4/m2² − 3 of ``values``
    weighted by ``weights`` (0 and NaN for a constant field)."""
    w = np.asarray(weights, dtype=float) / np.sum(weights)
    x = np.asarray(values, dtype=float)
    d = x - np.sum(w * x)
    scale = float(np.max(np.abs(d))) if d.size else 0.0
    if scale == 0.0:
        return 0.0, float("nan")
    d = d / scale  # m2² of deviations of 1e-80 would underflow to 0
    m2 = float(np.sum(w * d * d))
    m4 = float(np.sum(w * d**4))
    return scale * float(np.sqrt(m2)), m4 / (m2 * m2) - 3.0


def contact_lists(contacts: dict, n_grains: int) -> tuple[list[tuple[int, int]], np.ndarray]:
    """Grain–grain contact pairs (α < β, each once) and each grain's number of
    wall contacts, from the native ``contacts()`` (active nodes only)."""
    alpha = np.asarray(contacts["alpha"], dtype=np.int64)
    beta = np.asarray(contacts["beta_grain"], dtype=np.int64)
    wall = np.asarray(contacts["beta_wall"], dtype=np.int64)
    pairs = sorted({(int(a), int(b)) for a, b in zip(alpha, beta) if b >= 0})
    wall_pairs = {(int(a), int(w)) for a, w in zip(alpha, wall) if w >= 0}
    walls = np.zeros(n_grains, dtype=np.int64)
    for a, _ in wall_pairs:
        walls[a] += 1
    return pairs, walls


def rattlers(pairs: np.ndarray, wall_contacts: np.ndarray) -> np.ndarray:
    """Which grains are rattlers (a boolean per grain): those with fewer than
    :data:`RATTLER_CONTACTS` contacts, grain–grain ``pairs`` (an (m, 2) array of
    grain indices, each pair once) and ``wall_contacts`` (per grain) counted,
    removed repeatedly, since removing one lowers its neighbours' counts."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    n = len(wall_contacts)
    rattler = np.zeros(n, dtype=bool)
    while True:
        live = pairs[~rattler[pairs[:, 0]] & ~rattler[pairs[:, 1]]]
        count = wall_contacts + np.bincount(live.ravel(), minlength=n)
        new = (count < RATTLER_CONTACTS) & ~rattler
        if not new.any():
            return rattler
        rattler |= new


def coordination_without_rattlers(pairs: list[tuple[int, int]], wall_contacts: np.ndarray) -> float:
    """Z = 2 N_c / N over the grains that are not :func:`rattlers`, N_c the
    grain–grain contacts among them. 0 when every grain is a rattler."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    alive = ~rattlers(pairs, wall_contacts)
    remaining = int(alive.sum())
    if remaining == 0:
        return 0.0
    contacts = int(np.sum(alive[pairs[:, 0]] & alive[pairs[:, 1]]))
    return 2.0 * contacts / remaining


def compaction_row(
    *,
    box: Box | None,
    wall_points: np.ndarray,
    initial_height: float,
    bottom_force_y: float,
    grain_volume: float,
    initial_grain_volume: float,
    pwave_modulus: float,
    points: dict,
    contacts: dict,
    n_grains: int,
) -> dict[str, float]:
    """The ``COLUMNS`` values of one state.

    - phi = V_S/V: V_S = Σ J V⁰ over the points, V = width × height of the box;
    - vertical_strain ε = ln(h/h_i) (negative in compression);
    - log_volume_ratio ln(V_S/V_Si); with the width fixed, eq. (20)
      ln(V_S/V_Si) = ln(Φ/Φ_i) + ε holds between these columns;
    - stress σ = −F_y(bottom)/width, the force of the grains on the bottom
      wall per unit width (Pa, > 0 in compression), and σ/M_p;
    - coordination_number_no_rattlers (see `coordination_without_rattlers`);
    - SD and excess kurtosis of γ_eq and of J over the material points,
      each point weighted by its reference volume V⁰ (so the figures do not
      depend on the point layout).
    """
    nan = float("nan")
    row = dict.fromkeys(COLUMNS, nan)
    row["log_volume_ratio"] = float(np.log(grain_volume / initial_grain_volume))
    if box is not None:
        width, height = box_size(box, wall_points)
        row["phi"] = grain_volume / (width * height)
        row["vertical_strain"] = float(np.log(height / initial_height))
        row["stress"] = -bottom_force_y / width
        row["stress_over_pwave"] = row["stress"] / pwave_modulus
    pairs, walls = contact_lists(contacts, n_grains)
    row["coordination_number_no_rattlers"] = coordination_without_rattlers(pairs, walls)
    vol0 = points["vol0"]
    row["gamma_eq_std"], row["gamma_eq_exkurt"] = weighted_moments(points["gamma_eq"], vol0)
    row["J_std"], row["J_exkurt"] = weighted_moments(points["J"], vol0)
    return row


def force_displacement(series: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Centre displacement d (m) and plate force F (N/m) from first contact on.

    F = (top_wall_force_y − bottom_wall_force_y)/2, the mean of the two plates'
    force magnitudes under compression (forces exerted by the grain, positive
    upwards). d = (top_wall_displacement − δ0)/2, half the top plate's travel
    (the bottom plate is fixed) since δ0, its travel at the first row with F > 0:
    node-based contact acts up to one cell before geometric contact, so d is
    counted from the first force. Rows before that are dropped; no contact gives
    empty arrays. ValueError naming any missing column.
    """
    missing = [c for c in FORCE_DISPLACEMENT_COLUMNS if c not in series]
    if missing:
        raise ValueError(f"series lacks columns {missing}")
    force = (np.asarray(series["top_wall_force_y"], float)
             - np.asarray(series["bottom_wall_force_y"], float)) / 2
    disp = np.asarray(series["top_wall_displacement"], float)
    touching = np.flatnonzero(force > 0)
    if touching.size == 0:
        return np.zeros(0), np.zeros(0)
    i0 = touching[0]
    return (disp[i0:] - disp[i0]) / 2, force[i0:]
