"""The DEM of the packer: the harmonic overlap energy of rigid frictionless disks (spheres in 3D)
in a box, the contacts of a state, and the FIRE relaxation that minimises the energy (the
contract: :mod:`softgrain.pack`). One code for both dimensions: a state is the (n, d) array of
the centres, the box the d lengths of its sides."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..errors import SolverError
from ..measures import rattlers

#: Relative overlap above which a pair or grain–wall overlap counts as a contact.
CONTACT_OVERLAP = 1e-10
#: Gradient tolerance of the relaxation, |∂E/∂x|_∞ in units of 1/d̄.
GRADIENT_TOL = 1e-12
#: Iteration cap of one relaxation.
MAX_ITERATIONS = 1_000_000


def _squared_norms(d: np.ndarray) -> np.ndarray:
    """|d_k|² of the rows of ``d`` (m, dim), summed over the columns in order: ((d_0² + d_1²) + d_2²)."""
    s = d[:, 0] * d[:, 0]
    for k in range(1, d.shape[1]):
        s = s + d[:, k] * d[:, k]
    return s


def sphere_volume(r: np.ndarray, dimension: int) -> float:
    """The total volume (area in 2D) of the grains of radii ``r``: π Σ r² or 4/3 π Σ r³."""
    if dimension == 2:
        return math.pi * float(np.sum(r * r))
    return 4.0 / 3.0 * math.pi * float(np.sum(r * r * r))


def _candidate_pairs(x: np.ndarray, r: np.ndarray, skin: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs i < j with |x_i − x_j| < r_i + r_j + skin, in lexicographic order."""
    if len(r) < 2:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    p = cKDTree(x).query_pairs(2.0 * float(r.max()) + skin, output_type="ndarray")
    i, j = p[:, 0].astype(np.intp), p[:, 1].astype(np.intp)
    d = x[i] - x[j]
    keep = _squared_norms(d) < (r[i] + r[j] + skin) ** 2
    i, j = i[keep], j[keep]
    order = np.lexsort((j, i))  # a fixed order, whatever the tree's
    return i[order], j[order]


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """Σ a·b by numpy's pairwise summation (no BLAS: the same bits for any thread count)."""
    return float(np.add.reduce((a * b).ravel()))


class Energy:
    """E and ∂E/∂x (module docstring) for radii ``r``, on a Verlet list of candidate pairs.

    The list holds the pairs closer than r_i + r_j + ``skin`` and is rebuilt
    when a centre has moved by more than skin/2 since the last build, so it
    always contains every overlapping pair: the energy does not depend on the
    list. Only elementwise numpy operations, ``bincount`` and numpy's pairwise
    sums are used (no BLAS, no threads), so the result is deterministic.
    """

    def __init__(self, r: np.ndarray, skin: float, dimension: int = 2):
        self.r, self.n, self.skin, self.dim = r, len(r), float(skin), int(dimension)
        self.rr = np.repeat(r[:, None], self.dim, axis=1)
        self.inv_rr = 1.0 / self.rr
        self.evaluations = 0
        self._ref: np.ndarray | None = None

    def _rebuild(self, x: np.ndarray) -> None:
        self._ref = x.copy()
        i, j = _candidate_pairs(x, self.r, self.skin)
        self._i, self._j = i, j
        self._inv_sig = 1.0 / (self.r[i] + self.r[j])
        self._sig = self.r[i] + self.r[j]
        axes = np.arange(self.dim)
        self._index = np.concatenate(((self.dim * i[:, None] + axes).ravel(), (self.dim * j[:, None] + axes).ravel()))

    def __call__(self, x: np.ndarray, box: np.ndarray) -> tuple[float, np.ndarray]:
        """(E, ∂E/∂x) at centres ``x`` (n, d) in the box ``[0, box[0]] × ... × [0, box[d − 1]]``."""
        self.evaluations += 1
        # a centre moved by skin/2 moves by at most skin/2/sqrt(d) along some axis
        if self._ref is None or float(np.max(np.abs(x - self._ref))) > 0.5 * self.skin / math.sqrt(self.dim):
            self._rebuild(x)
        d = x[self._i] - x[self._j]
        dist = np.sqrt(_squared_norms(d))
        rel = np.maximum(self._sig - dist, 0.0) * self._inv_sig  # δ/σ, 0 when apart
        e = 0.5 * _dot(rel, rel)
        # ∂E/∂x_i = −(δ/σ²)(x_i − x_j)/|x_i − x_j| = −∂E/∂x_j
        f = (d * (-(rel * self._inv_sig) / np.maximum(dist, 1e-300))[:, None]).ravel()
        g = np.bincount(self._index, np.concatenate((f, -f)), self.dim * self.n).astype(np.float64, copy=False)
        g = g.reshape(-1, self.dim)  # (bincount gives int zeros when there is no pair)
        low = np.maximum(self.rr - x, 0.0) * self.inv_rr  # δ/r against the walls x = 0, y = 0 (, z = 0)
        high = np.maximum(x + self.rr - box, 0.0) * self.inv_rr  # ... and x = width, y = height (, z = depth)
        e += 0.5 * (_dot(low, low) + _dot(high, high))
        g += (high - low) * self.inv_rr
        return e, g


def overlap_energy(centers: np.ndarray, diameters: np.ndarray, width: float, height: float,
                   depth: float | None = None) -> tuple[float, np.ndarray]:
    """The overlap energy E (dimensionless, see the module docstring) and ∂E/∂centers (1/m).

    ``centers`` (n, 2) and ``diameters`` (n,) in m; walls at x = 0, x = width,
    y = 0, y = height; with ``depth``, spheres: ``centers`` (n, 3) and walls at z = 0, z = depth too.
    """
    box = [float(width), float(height)] + ([] if depth is None else [float(depth)])
    x = np.asarray(centers, dtype=np.float64).reshape(-1, len(box))
    r = 0.5 * np.asarray(diameters, dtype=np.float64)
    return Energy(r, 0.0, len(box))(x, np.array(box))


@dataclass(frozen=True)
class Contacts:
    """Contacts (relative overlap > CONTACT_OVERLAP) and every overlap of a state."""

    pairs: np.ndarray  # (m, 2) grain indices of grain–grain contacts
    wall_grains: np.ndarray  # grain index of each grain–wall contact
    pair_overlap: np.ndarray  # relative overlap of every overlapping pair (> 0)
    wall_overlap: np.ndarray  # relative overlap of every grain–wall overlap (> 0)
    contact_overlaps: np.ndarray  # relative overlaps of the contacts
    rattler: np.ndarray  # bool per grain


def find_contacts(x: np.ndarray, r: np.ndarray, box: tuple[float, ...]) -> Contacts:
    """The contacts and overlaps of centres ``x`` (n, d) with radii ``r`` in the box
    [0, box[0]] × ... × [0, box[d − 1]] (width, height and, in 3D, depth)."""
    i, j = _candidate_pairs(x, r, 0.0)
    d = x[i] - x[j]
    pair_rel = 1.0 - np.sqrt(_squared_norms(d)) / (r[i] + r[j])
    over = pair_rel > 0
    i, j, pair_rel = i[over], j[over], pair_rel[over]
    wall_rel, wall_grain = [], []
    for k, length in enumerate(box):
        for gap in (x[:, k], length - x[:, k]):
            rel = 1.0 - gap / r
            m = rel > 0
            wall_rel.append(rel[m])
            wall_grain.append(np.flatnonzero(m))
    wall_rel, wall_grain = np.concatenate(wall_rel), np.concatenate(wall_grain)
    pc, wc = pair_rel > CONTACT_OVERLAP, wall_rel > CONTACT_OVERLAP
    pairs = np.stack([i[pc], j[pc]], axis=1)
    walls = wall_grain[wc]
    rattler = rattlers(pairs, np.bincount(walls, minlength=len(r)), len(box))
    return Contacts(pairs, walls, pair_rel, wall_rel, np.concatenate([pair_rel[pc], wall_rel[wc]]), rattler)



class Relaxer:
    """Relaxation by FIRE in units of the mean diameter d̄ (unit masses).

    FIRE: Bitzek, Koskinen, Gähler, Moseler & Gumbsch, PRL 97, 170201 (2006),
    with the half-step back on P = F·v ≤ 0 of FIRE 2.0 (Guénolé et al.,
    Comput. Mater. Sci. 175, 109584, 2020). It stops when
    |∂E/∂x|_∞ ≤ GRADIENT_TOL or E = 0. When more than MAX_RESETS restarts
    (P ≤ 0) happen within WINDOW steps the largest time step is too close to
    the stability limit of the stiffest contacts, and it is reduced by 0.7.
    """

    SKIN = 0.3  # Verlet skin, d̄
    N_MIN, F_INC, F_DEC, ALPHA0, F_ALPHA = 5, 1.1, 0.5, 0.1, 0.99
    MAX_STEP = 0.1  # largest displacement of a centre per step, d̄
    WINDOW, MAX_RESETS = 1000, 25  # more uphill restarts than this per window: dt_max *= 0.7

    def __init__(self, r: np.ndarray, aspect: float, dimension: int = 2):
        self.n = len(r)
        self.aspect = aspect
        self.dim = int(dimension)
        self.volume = sphere_volume(r, self.dim)
        self.energy = Energy(r, self.SKIN, self.dim)
        # stiffest spring: a wall against the smallest grain, k = 1/r_min²; 1.4 r_min = 0.5 d̄ for d_max = 2 d_min
        self.dt_max = 1.4 * float(r.min())

    def box(self, phi: float) -> tuple[float, ...]:
        """The sides of the box at packing fraction ``phi``: (width, height) with width = aspect ·
        height in 2D; (width, height, depth) with depth = width in 3D."""
        if self.dim == 2:
            height = math.sqrt(self.volume / (phi * self.aspect))
            return self.aspect * height, height
        height = math.cbrt(self.volume / (phi * self.aspect * self.aspect))
        return self.aspect * height, height, self.aspect * height

    def scale(self, phi_from: float, phi_to: float) -> float:
        """The factor of an affine change of the box from ``phi_from`` to ``phi_to``: (φ_from/φ_to)^(1/d)."""
        ratio = phi_from / phi_to
        return math.sqrt(ratio) if self.dim == 2 else math.cbrt(ratio)

    def relax(self, x: np.ndarray, phi: float, tick=None) -> tuple[np.ndarray, float, int]:
        """Minimise E at packing fraction ``phi`` from centres ``x``: (centres, E, iterations).
        ``tick(iteration, E)`` is called at every iteration.

        SolverError if not converged in MAX_ITERATIONS steps.
        """
        box = np.array(self.box(phi))
        dt_max = self.dt_max
        dt, alpha, n_pos, resets = 0.1 * dt_max, self.ALPHA0, 0, 0
        v = np.zeros_like(x)
        e, g = self.energy(x, box)
        for iteration in range(MAX_ITERATIONS):
            if tick is not None:
                tick(iteration, e)
            if e == 0.0 or float(np.max(np.abs(g))) <= GRADIENT_TOL:
                return x, e, iteration
            if iteration % self.WINDOW == self.WINDOW - 1:  # uphill too often: dt_max is past stability
                if resets > self.MAX_RESETS:
                    dt_max *= 0.7
                resets = 0
            f = -g
            if _dot(f, v) > 0.0:
                n_pos += 1
                v = (1.0 - alpha) * v + (alpha * math.sqrt(_dot(v, v) / _dot(f, f))) * f
                if n_pos > self.N_MIN:
                    dt, alpha = min(dt * self.F_INC, dt_max), alpha * self.F_ALPHA
            else:
                n_pos, dt, alpha, resets = 0, dt * self.F_DEC, self.ALPHA0, resets + 1
                x = x - (0.5 * dt) * v
                v = np.zeros_like(x)
            v = v + dt * f
            step = dt * v
            largest = float(np.max(np.abs(step)))
            if largest > self.MAX_STEP:
                step *= self.MAX_STEP / largest
            x = x + step
            e, g = self.energy(x, box)
        raise SolverError(
            f"packing: the relaxation at phi = {phi!r} did not converge in {MAX_ITERATIONS} steps "
            f"(E/N = {e / self.n:.3e}, |dE/dx|_inf = {float(np.max(np.abs(g))):.3e} per mean diameter)"
        )

