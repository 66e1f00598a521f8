"""The series row of a run (:class:`Measures`, :func:`series_columns`) and the
quantities it holds: of the compaction study (paper §6.2, DESIGN.md §1), as pure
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
from typing import TYPE_CHECKING

import numpy as np

from .model import REPORT_COUNTS, ModelInterface

if TYPE_CHECKING:
    from .config import Scenario
    from .timestep import TimeStep

#: The step report's counts that the series records as they are: ``grain_contacts``
#: goes in as the coordination number, and ``contact_nodes`` (the size of the contact
#: problem) only into the benchmarks.
REPORT_COLUMNS = tuple(k for k in REPORT_COUNTS if k not in ("contact_nodes", "grain_contacts"))

#: Columns of series.csv that this module fills (units in docs/outputs.md).
COLUMNS = (
    "phi", "vertical_strain", "log_volume_ratio", "stress", "stress_over_pwave",
    "coordination_number_no_rattlers", "gamma_eq_std", "gamma_eq_exkurt", "J_std", "J_exkurt",
)  # fmt: skip

#: Columns of series.csv that :func:`force_displacement` reads (a single grain between plates).
FORCE_DISPLACEMENT_COLUMNS = ("top_wall_displacement", "top_wall_force_y", "bottom_wall_force_y")

def rattler_contacts(dimension: int = 2) -> int:
    """The fewest contacts (grains and walls counted) that hold a frictionless grain in
    ``dimension`` dimensions: d + 1 (3 for a disk, 4 for a sphere; O'Hern, Silbert, Liu &
    Nagel, PRE 68, 011306, 2003). A grain with fewer is a rattler: d contact normals or
    fewer through its centre balance no load but in degenerate positions, so it carries none
    of the network's. The one definition, for the DEM packings (`softgrain.pack`) and the
    study's Z alike."""
    return int(dimension) + 1


#: :func:`rattler_contacts` of the 2D study: 3.
RATTLER_CONTACTS = rattler_contacts(2)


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


def rattlers(pairs: np.ndarray, wall_contacts: np.ndarray, dimension: int = 2) -> np.ndarray:
    """Which grains are rattlers (a boolean per grain): those with fewer than
    :func:`rattler_contacts` (``dimension``) contacts, grain–grain ``pairs`` (an (m, 2)
    array of grain indices, each pair once) and ``wall_contacts`` (per grain) counted,
    removed repeatedly, since removing one lowers its neighbours' counts."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    n = len(wall_contacts)
    least = rattler_contacts(dimension)
    rattler = np.zeros(n, dtype=bool)
    while True:
        live = pairs[~rattler[pairs[:, 0]] & ~rattler[pairs[:, 1]]]
        count = wall_contacts + np.bincount(live.ravel(), minlength=n)
        new = (count < least) & ~rattler
        if not new.any():
            return rattler
        rattler |= new


def coordination_without_rattlers(pairs: list[tuple[int, int]], wall_contacts: np.ndarray,
                                  dimension: int = 2) -> float:
    """Z = 2 N_c / N over the grains that are not :func:`rattlers` (in ``dimension``
    dimensions), N_c the grain–grain contacts among them. 0 when every grain is a rattler."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    alive = ~rattlers(pairs, wall_contacts, dimension)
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


def series_columns(scenario: Scenario) -> list[str]:
    """Columns of series.csv, in order (units in docs/outputs.md)."""
    walls = [f"{w.name}_wall_{q}" for w in scenario.walls for q in ("displacement", "force_x", "force_y")]
    return [
        "step", "time", "dt", "retries", *REPORT_COLUMNS, "coordination_number",
        *walls,
        "kinetic_energy", "angular_momentum", "strain_energy", "grain_volume", "S_yy_mean", "gamma_yy_mean",
        *COLUMNS,
    ]  # fmt: skip


def pwave_modulus(scenario: Scenario) -> float:
    """The P-wave modulus M_p = λ + 2μ of the grains, weighted by their areas (Pa)."""
    grains = scenario.grains
    volumes = np.pi * grains.diameters**2 / 4
    moduli = np.array([scenario.material(m).lam + 2 * scenario.material(m).mu for m in grains.material_names])
    moduli = moduli[grains.materials]
    return float(np.sum(volumes * moduli) / np.sum(volumes))


class Measures:
    """What a run measures of its model: the series row of the current state and the box's
    Φ and ε, against the run's start (the model at t = 0, whose grains are undeformed)."""

    def __init__(self, scenario: Scenario, model: ModelInterface, initial_points: dict):
        self.scenario = scenario
        self.model = model
        #: Columns of the series, in order.
        self.columns = series_columns(scenario)
        #: The box of the compaction measures (None without four axis-aligned walls), its
        #: initial height, the initial grain volume V_Si = Σ V⁰ (grains start undeformed)
        #: and the volume-weighted P-wave modulus M_p = λ + 2μ of the grains.
        self.box = find_box(np.array([w.normal for w in scenario.walls]).reshape(-1, 2))
        self.initial_height = box_size(self.box, model.wall_points(0.0))[1] if self.box else float("nan")
        self.initial_grain_volume = float(np.sum(initial_points["vol0"]))
        self.pwave_modulus = pwave_modulus(scenario)

    def box_size(self, t: float) -> tuple[float, float]:
        """Width and height of the box at time t (m), its walls moved as the core moves them."""
        return box_size(self.box, self.model.wall_points(t))

    def phi(self) -> float:
        """Packing fraction Φ = V_S/V of the box now (NaN without a box)."""
        if self.box is None:
            return float("nan")
        width, height = self.box_size(self.model.time)
        return self.model.grain_volume() / (width * height)

    def vertical_strain(self) -> float:
        """ε = ln(h/h_i) of the box now (NaN without a box)."""
        if self.box is None:
            return float("nan")
        return float(np.log(self.box_size(self.model.time)[1] / self.initial_height))

    def row(self, report: dict, time_step: TimeStep) -> dict:
        """The series row of the current state, after the step of ``report`` taken at
        ``time_step.last`` (distributed: gathers the points and contacts)."""
        model, n_grains = self.model, len(self.scenario.grains)
        pts = model.points()
        vol0 = pts["vol0"]
        row = {"step": model.step_count, "time": model.time, "dt": time_step.last, "retries": time_step.retries,
               **{k: report[k] for k in REPORT_COLUMNS},
               "coordination_number": 2.0 * report["grain_contacts"] / n_grains}  # fmt: skip
        for w, disp, force in zip(self.scenario.walls, model.wall_displacements(), report["wall_forces"]):
            row[f"{w.name}_wall_displacement"] = disp
            row[f"{w.name}_wall_force_x"] = float(force[0])
            row[f"{w.name}_wall_force_y"] = float(force[1])
        with np.errstate(over="ignore"):  # absurd velocities: an inf energy, recorded, not a warning
            row["kinetic_energy"] = float(0.5 * np.sum(pts["mass"] * np.sum(pts["v"] ** 2, axis=1)))
        x, v, b = pts["x"], pts["v"], pts["B"]
        spin = x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0] + b[:, 1, 0] - b[:, 0, 1]
        row["angular_momentum"] = float(np.sum(pts["mass"] * spin))  # Grain::angular_momentum about the origin
        row["strain_energy"] = float(np.sum(vol0 * pts["energy_density"]))
        row["grain_volume"] = float(np.sum(vol0 * pts["J"]))
        row["S_yy_mean"] = float(np.sum(vol0 * pts["second_piola"][:, 1, 1]) / np.sum(vol0))
        row["gamma_yy_mean"] = float(np.sum(vol0 * pts["green_lagrange"][:, 1, 1]) / np.sum(vol0))
        bottom = report["wall_forces"][self.box.bottom][1] if self.box else 0.0
        row.update(compaction_row(box=self.box, wall_points=model.wall_points(model.time),
                                  initial_height=self.initial_height, bottom_force_y=float(bottom),
                                  grain_volume=row["grain_volume"], initial_grain_volume=self.initial_grain_volume,
                                  pwave_modulus=self.pwave_modulus, points=pts, contacts=model.contacts(),
                                  n_grains=n_grains))  # fmt: skip
        return row
