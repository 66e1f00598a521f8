"""DEM packing preparation: rigid frictionless disks compressed in a box until jammed.

``softgrain pack`` and :func:`pack` prepare the initial packing of the paper's
§6.2: ``n`` rigid, frictionless disks, no gravity, in a rectangular box of
four walls ``[0, width] × [0, height]`` with ``width / height = aspect``,
compressed until jammed (O'Hern, Silbert, Liu & Nagel, PRE 68, 011306, 2003).

Size law
    The paper's "uniform distribution of diameters by volume fraction in
    [d_min, d_max]": every size class holds the same total grain area, so the
    number density goes as 1/d²: pdf(d) ∝ d⁻² on [d_min, d_max], with CDF
    F(d) = (1/d_min − 1/d) / (1/d_min − 1/d_max). :func:`sample_diameters`
    draws by inverse CDF from ``numpy.random.default_rng(seed)``.

Energy
    Harmonic overlap energy, dimensionless::

        E = Σ_{pairs i<j} ½ (δ_ij / σ_ij)²  +  Σ_{grains i, walls w} ½ (δ_iw / r_i)²

    over overlapping pairs only: δ_ij = σ_ij − |x_i − x_j| > 0 with
    σ_ij = r_i + r_j, and δ_iw = r_i − (distance from x_i to wall w) > 0. The
    *relative overlap* of a contact is δ/σ_ij (pair) or δ/r_i (wall): the
    overlap over the centre distance at touching. E is minimised over the
    centres with FIRE (Bitzek et al., PRL 97, 170201, 2006) until
    ``|∂E/∂x|_∞ ≤ 1e-12 / d̄`` (d̄ the mean sampled diameter) or E = 0;
    neighbours come from a scipy ``cKDTree`` Verlet list. The minimiser is
    plain numpy without BLAS, so no thread count changes a bit of the result.

Compression protocol
    Random centres (uniform in the box) at φ = 0.5 are relaxed. The box is then
    shrunk affinely (centres scaled with it, aspect kept) in steps of Δφ = 0.02
    from the last unjammed state, relaxing after each step; once a step jams,
    φ is bisected between the last unjammed and the lowest jammed φ, always
    compressing the last unjammed state. When the bracket is narrow enough but
    its jammed end came from an older unjammed state, the last unjammed state
    is compressed to that φ; should it stay unjammed, compression goes on
    from it with steps of 1e-4 φ doubling up to 0.02. Should the start already
    be jammed, the box is first expanded (φ halved) until it is not.

Jamming criterion (the contract; :data:`JAMMING_CRITERION` holds the same text)
    A relaxed state at packing fraction φ (the grain area over the box area) is
    *jammed* when its minimised energy per grain E/N exceeds
    :data:`JAMMING_ENERGY` = 1e-14, and *unjammed* otherwise. The packing
    returned is a jammed state at φ_J obtained by affinely compressing an
    unjammed relaxed state at φ_u and relaxing, with
    φ_J − φ_u ≤ :data:`PHI_RTOL` · φ_J (1e-4). φ_J is the reported jammed
    packing fraction. (Unjammed relaxations end at E/N ≲ 1e-20, jammed ones
    near φ_J at E/N ~ 1e-12…1e-9, so the threshold sits in a wide gap; a
    jammed state with E/N below it would count as unjammed, a bias of φ_J by
    ≲ 1e-7.)

Contacts
    A contact of the jammed state is a pair or grain–wall overlap with relative
    overlap > :data:`CONTACT_OVERLAP` = 1e-10. The mean contact number is
    Z = 2 N_gg / N (grain–grain contacts, as DESIGN §1 counts Z), and also
    without :func:`softgrain.measures.rattlers`. The
    overlaps reported (largest and mean relative overlap) are over contacts.

Separation
    The MPM needs disjoint grains. Every diameter is multiplied by one factor
    ``shrink_factor = (1 − SEPARATION_MARGIN) · min(1, min_k (1 − overlap_k))``
    over all pair and wall relative overlaps k, with
    :data:`SEPARATION_MARGIN` = 1e-6; the centres and the box are kept. After
    shrinking every pair and every wall has a clearance of at least about 1e-6
    of its touching distance, and φ = φ_J · shrink_factor². Diameters can then
    lie up to that factor below d_min.

Output
    :func:`write_packing` writes a CSV ``x,y,diameter`` (m, floats as their
    exact ``repr``) readable as a scenario's ``[packing] file``, and a sidecar
    JSON (same stem, ``.json``) with the box, the parameters, φ_J, φ, Z, the
    overlaps, the shrink factor, this criterion, the compression history, the
    CSV's SHA-256 and the softgrain version. Each file is written atomically
    (:mod:`softgrain.io`), the JSON first, then the CSV; an existing file is
    not replaced unless ``overwrite``.

Reproducibility
    The same parameters and seed give the same packing bit for bit (and the
    same file bytes) with the same numpy/scipy build on the same platform,
    whatever the number of threads (no BLAS call is involved).

Cost
    About 25 relaxations of a few thousand FIRE steps each; a step costs O(N).
    Measured on 2 cores: 30 grains in 1–2 s, 300 grains in 10–20 s; the step
    count near jamming grows with N, so the total grows faster than N.

API
    :func:`pack` → :class:`Packing`; :func:`write_packing` (and
    :func:`check_output`, :func:`sidecar_path`); :func:`sample_diameters`,
    :func:`size_cdf`; :func:`overlap_energy`; :func:`validate_parameters`,
    :func:`parameter_problems`. The ``softgrain pack`` command (its options, progress
    lines and summary) is in :mod:`softgrain.cli`.
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from .errors import OutputError, ScenarioError, SolverError
from .io import atomic_write_text
from .measures import rattlers

__all__ = [
    "CONTACT_OVERLAP",
    "JAMMING_CRITERION",
    "JAMMING_ENERGY",
    "PHI_RTOL",
    "PackProgress",
    "SEPARATION_MARGIN",
    "Packing",
    "check_output",
    "overlap_energy",
    "pack",
    "parameter_problems",
    "sample_diameters",
    "sidecar_path",
    "size_cdf",
    "validate_parameters",
    "write_packing",
]

#: Minimised energy per grain (dimensionless) above which a state is jammed.
JAMMING_ENERGY = 1e-14
#: Relative precision of φ_J: φ_J − φ_u ≤ PHI_RTOL · φ_J.
PHI_RTOL = 1e-4
#: Relative overlap above which a pair or grain–wall overlap counts as a contact.
CONTACT_OVERLAP = 1e-10
#: Relative clearance left by the separating shrink.
SEPARATION_MARGIN = 1e-6
#: Gradient tolerance of the relaxation, |∂E/∂x|_∞ in units of 1/d̄.
GRADIENT_TOL = 1e-12
#: Packing fraction of the random start, and the first compression step.
START_PHI = 0.5
START_STEP = 0.02
#: Iteration cap of one relaxation, and cap on the number of relaxations.
MAX_ITERATIONS = 1_000_000
MAX_RELAXATIONS = 400
#: Largest number of grains accepted.
MAX_GRAINS = 1_000_000
#: Diameters accepted (m), and the widest size range d_max/d_min: far beyond any packing of
#: soft grains, and within what the DEM's areas and its cell list can represent (1e-200 m
#: was a ZeroDivisionError: its area underflows to 0).
DIAMETER_RANGE = (1e-9, 1e3)
MAX_SIZE_RATIO = 100.0
#: Box aspect ratios W/H accepted: beyond 1/MAX_GRAINS and MAX_GRAINS the box is narrower than
#: one grain for any packing this accepts, and by 1e±200 the cell list's distances overflow.
ASPECT_RANGE = (1.0 / MAX_GRAINS, float(MAX_GRAINS))


@dataclass(frozen=True)
class PackProgress:
    """Where a packing stands, handed to ``pack``'s ``progress`` at every FIRE iteration."""

    #: Relaxations finished, and the packing fraction and FIRE iteration of the current one.
    relaxations: int
    phi: float
    iteration: int
    #: E/N of the current iterate (dimensionless).
    energy_per_grain: float
    #: φ of the densest unjammed and the loosest jammed state so far (None before the first jammed one).
    unjammed: float
    jammed: float | None

    def relaxations_left(self) -> int | None:
        """Bisections left to bring φ_J − φ_u within PHI_RTOL φ_J (None while φ_J is not bracketed)."""
        if self.jammed is None:
            return None
        width = self.jammed - self.unjammed
        return max(0, math.ceil(math.log2(width / (PHI_RTOL * self.jammed)))) + 1


JAMMING_CRITERION = (
    "E = sum over overlapping pairs of 1/2 (overlap/(r_i+r_j))^2 + sum over grain-wall overlaps of "
    "1/2 (overlap/r_i)^2 (dimensionless), minimised by FIRE to |dE/dx|_inf <= 1e-12/d_mean or E = 0. "
    f"A relaxed state is jammed when E/N > {JAMMING_ENERGY:g}, unjammed otherwise. The packing is a "
    "jammed state at phi_J obtained by affinely compressing an unjammed relaxed state at phi_u and relaxing, "
    f"with phi_J - phi_u <= {PHI_RTOL:g} phi_J."
)

SIZE_LAW = "pdf(d) ~ d^-2 on [d_min, d_max]: equal total grain area per size class (uniform by volume fraction)"

#: Parameter names in problems: the Python keywords (the command line names its options, `softgrain.cli`).
PARAMETER_KEYS = {"grains": "grains", "d_min": "d_min", "d_max": "d_max", "aspect": "aspect", "seed": "seed"}


# --------------------------------------------------------------------------- parameters

def _is_real(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _is_integer(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def _finite(value: object) -> bool:
    try:
        return math.isfinite(float(value))
    except (OverflowError, TypeError, ValueError):
        return False


def parameter_problems(grains: object, d_min: object, d_max: object, aspect: object, seed: object,
                       keys: dict = PARAMETER_KEYS) -> list:
    """Every problem with the parameters, as ``(key, value, allowed)``, each key named by ``keys``
    (by parameter: the Python keyword, or the command-line option)."""
    problems = []
    if not _is_integer(grains) or not 1 <= int(grains) <= MAX_GRAINS:
        problems.append((keys["grains"], grains, f"the number of grains must be an integer in [1, {MAX_GRAINS}]"))
    good = {}
    low, high = DIAMETER_RANGE
    for name, value in (("d_min", d_min), ("d_max", d_max)):
        if not _is_real(value) or not _finite(value) or not low <= float(value) <= high:
            problems.append((keys[name], value, f"a diameter must be a number in [{low:g}, {high:g}] (m)"))
        else:
            good[name] = float(value)
    if len(good) == 2 and not good["d_min"] < good["d_max"]:
        problems.append(
            (keys["d_max"], d_max, f"must be > {keys['d_min']} = {good['d_min']!r} m (the size range [d_min, d_max] "
             "must not be empty; the size law is not defined for a single size)")
        )  # fmt: skip
    elif len(good) == 2 and good["d_max"] > MAX_SIZE_RATIO * good["d_min"]:
        problems.append((keys["d_max"], d_max, f"must be at most {MAX_SIZE_RATIO:g} x {keys['d_min']} = "
                         f"{MAX_SIZE_RATIO * good['d_min']!r} m (the widest size range)"))  # fmt: skip
    low, high = ASPECT_RANGE
    if not _is_real(aspect) or not _finite(aspect) or not low <= float(aspect) <= high:
        problems.append((keys["aspect"], aspect, f"the box aspect ratio width/height must be a number in "
                         f"[{low:g}, {high:g}]"))  # fmt: skip
    if not _is_integer(seed) or int(seed) < 0:
        problems.append((keys["seed"], seed, "the random seed must be an integer >= 0"))
    return problems


def validate_parameters(grains: object, d_min: object, d_max: object, aspect: object = 1.0, seed: object = 0) -> None:
    """Raise a ScenarioError listing every invalid parameter (keys: ``grains``, ``d_min``, ...).

    Allowed: ``grains`` an integer in [1, MAX_GRAINS]; diameters in ``DIAMETER_RANGE`` (m)
    with ``d_min < d_max <= MAX_SIZE_RATIO d_min``; ``aspect`` = width/height in
    ``ASPECT_RANGE``; ``seed`` an integer >= 0.
    """
    problems = parameter_problems(grains, d_min, d_max, aspect, seed, PARAMETER_KEYS)
    if problems:
        raise ScenarioError(problems, source="pack parameters")


# --------------------------------------------------------------------------- size law

def size_cdf(d: np.ndarray | float, d_min: float, d_max: float) -> np.ndarray:
    """F(d) = (1/d_min − 1/d) / (1/d_min − 1/d_max), clipped to [0, 1] outside [d_min, d_max]."""
    d = np.asarray(d, dtype=np.float64)
    with np.errstate(divide="ignore"):
        f = (1.0 / d_min - 1.0 / d) / (1.0 / d_min - 1.0 / d_max)
    return np.clip(f, 0.0, 1.0)


def sample_diameters(n: int, d_min: float, d_max: float, rng: np.random.Generator | int) -> np.ndarray:
    """``n`` diameters (m) with pdf ∝ d⁻² on [d_min, d_max], by inverse CDF.

    ``rng`` is a numpy Generator or a seed for ``numpy.random.default_rng``.
    d = 1 / (1/d_min − u (1/d_min − 1/d_max)) with u uniform in [0, 1).
    """
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    u = rng.random(int(n))
    d = 1.0 / (1.0 / d_min - u * (1.0 / d_min - 1.0 / d_max))
    return np.clip(d, d_min, d_max)


# --------------------------------------------------------------------------- energy

def _candidate_pairs(x: np.ndarray, r: np.ndarray, skin: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs i < j with |x_i − x_j| < r_i + r_j + skin, in lexicographic order."""
    if len(r) < 2:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    p = cKDTree(x).query_pairs(2.0 * float(r.max()) + skin, output_type="ndarray")
    i, j = p[:, 0].astype(np.intp), p[:, 1].astype(np.intp)
    d = x[i] - x[j]
    keep = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] < (r[i] + r[j] + skin) ** 2
    i, j = i[keep], j[keep]
    order = np.lexsort((j, i))  # a fixed order, whatever the tree's
    return i[order], j[order]


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """Σ a·b by numpy's pairwise summation (no BLAS: the same bits for any thread count)."""
    return float(np.add.reduce((a * b).ravel()))


class _Energy:
    """E and ∂E/∂x (module docstring) for radii ``r``, on a Verlet list of candidate pairs.

    The list holds the pairs closer than r_i + r_j + ``skin`` and is rebuilt
    when a centre has moved by more than skin/2 since the last build, so it
    always contains every overlapping pair: the energy does not depend on the
    list. Only elementwise numpy operations, ``bincount`` and numpy's pairwise
    sums are used (no BLAS, no threads), so the result is deterministic.
    """

    def __init__(self, r: np.ndarray, skin: float):
        self.r, self.n, self.skin = r, len(r), float(skin)
        self.rr = np.repeat(r[:, None], 2, axis=1)
        self.inv_rr = 1.0 / self.rr
        self.evaluations = 0
        self._ref: np.ndarray | None = None

    def _rebuild(self, x: np.ndarray) -> None:
        self._ref = x.copy()
        i, j = _candidate_pairs(x, self.r, self.skin)
        self._i, self._j = i, j
        self._inv_sig = 1.0 / (self.r[i] + self.r[j])
        self._sig = self.r[i] + self.r[j]
        self._index = np.concatenate(((2 * i[:, None] + [0, 1]).ravel(), (2 * j[:, None] + [0, 1]).ravel()))

    def __call__(self, x: np.ndarray, box: np.ndarray) -> tuple[float, np.ndarray]:
        """(E, ∂E/∂x) at centres ``x`` (n, 2) in the box ``[0, box[0]] × [0, box[1]]``."""
        self.evaluations += 1
        if self._ref is None or float(np.max(np.abs(x - self._ref))) > 0.5 * self.skin / math.sqrt(2.0):
            self._rebuild(x)
        d = x[self._i] - x[self._j]
        dist = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])
        rel = np.maximum(self._sig - dist, 0.0) * self._inv_sig  # δ/σ, 0 when apart
        e = 0.5 * _dot(rel, rel)
        # ∂E/∂x_i = −(δ/σ²)(x_i − x_j)/|x_i − x_j| = −∂E/∂x_j
        f = (d * (-(rel * self._inv_sig) / np.maximum(dist, 1e-300))[:, None]).ravel()
        g = np.bincount(self._index, np.concatenate((f, -f)), 2 * self.n).astype(np.float64, copy=False)
        g = g.reshape(-1, 2)  # (bincount gives int zeros when there is no pair)
        low = np.maximum(self.rr - x, 0.0) * self.inv_rr  # δ/r against the walls x = 0, y = 0
        high = np.maximum(x + self.rr - box, 0.0) * self.inv_rr  # ... and x = width, y = height
        e += 0.5 * (_dot(low, low) + _dot(high, high))
        g += (high - low) * self.inv_rr
        return e, g


def overlap_energy(centers: np.ndarray, diameters: np.ndarray, width: float, height: float) -> tuple[float, np.ndarray]:
    """The overlap energy E (dimensionless, see the module docstring) and ∂E/∂centers (1/m).

    ``centers`` (n, 2) and ``diameters`` (n,) in m; walls at x = 0, x = width,
    y = 0, y = height.
    """
    x = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
    r = 0.5 * np.asarray(diameters, dtype=np.float64)
    return _Energy(r, 0.0)(x, np.array([float(width), float(height)]))


@dataclass(frozen=True)
class _Contacts:
    """Contacts (relative overlap > CONTACT_OVERLAP) and every overlap of a state."""

    pairs: np.ndarray  # (m, 2) grain indices of grain–grain contacts
    wall_grains: np.ndarray  # grain index of each grain–wall contact
    pair_overlap: np.ndarray  # relative overlap of every overlapping pair (> 0)
    wall_overlap: np.ndarray  # relative overlap of every grain–wall overlap (> 0)
    contact_overlaps: np.ndarray  # relative overlaps of the contacts
    rattler: np.ndarray  # bool per grain


def _contacts(x: np.ndarray, r: np.ndarray, width: float, height: float) -> _Contacts:
    i, j = _candidate_pairs(x, r, 0.0)
    d = x[i] - x[j]
    pair_rel = 1.0 - np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) / (r[i] + r[j])
    over = pair_rel > 0
    i, j, pair_rel = i[over], j[over], pair_rel[over]
    wall_rel, wall_grain = [], []
    for k, length in ((0, width), (1, height)):
        for gap in (x[:, k], length - x[:, k]):
            rel = 1.0 - gap / r
            m = rel > 0
            wall_rel.append(rel[m])
            wall_grain.append(np.flatnonzero(m))
    wall_rel, wall_grain = np.concatenate(wall_rel), np.concatenate(wall_grain)
    pc, wc = pair_rel > CONTACT_OVERLAP, wall_rel > CONTACT_OVERLAP
    pairs = np.stack([i[pc], j[pc]], axis=1)
    walls = wall_grain[wc]
    rattler = rattlers(pairs, np.bincount(walls, minlength=len(r)))
    return _Contacts(pairs, walls, pair_rel, wall_rel, np.concatenate([pair_rel[pc], wall_rel[wc]]), rattler)


# --------------------------------------------------------------------------- relaxation

class _Relaxer:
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

    def __init__(self, r: np.ndarray, aspect: float):
        self.n = len(r)
        self.aspect = aspect
        self.area = math.pi * float(np.sum(r * r))
        self.energy = _Energy(r, self.SKIN)
        # stiffest spring: a wall against the smallest grain, k = 1/r_min²; 1.4 r_min = 0.5 d̄ for d_max = 2 d_min
        self.dt_max = 1.4 * float(r.min())

    def box(self, phi: float) -> tuple[float, float]:
        height = math.sqrt(self.area / (phi * self.aspect))
        return self.aspect * height, height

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


@dataclass(frozen=True)
class _State:
    phi: float
    x: np.ndarray
    energy: float
    parent: int  # id of the unjammed state it was compressed from (-1: none)
    id: int


# --------------------------------------------------------------------------- the packing

@dataclass(frozen=True)
class Packing:
    """A jammed packing, separated for the MPM. Lengths in m.

    ``centers`` (n, 2) and ``diameters`` (n,) are the output (diameters
    shrunk by ``shrink_factor``); ``jammed_diameters`` are the sampled ones,
    with which the centres form the jammed state at ``phi_jammed`` in the box
    ``width × height``. ``unjammed_centers`` is the unjammed relaxed state at
    ``phi_unjammed`` (same diameters, box scaled by
    ``sqrt(phi_jammed / phi_unjammed)``) that was compressed into it.
    ``history`` lists every relaxation as ``(phi, E/N, iterations)``.
    """

    n: int
    d_min: float
    d_max: float
    aspect: float
    seed: int
    width: float
    height: float
    centers: np.ndarray
    diameters: np.ndarray
    jammed_diameters: np.ndarray
    unjammed_centers: np.ndarray
    unjammed_width: float
    unjammed_height: float
    phi_jammed: float
    phi_unjammed: float
    phi: float
    energy_per_grain_jammed: float
    energy_per_grain_unjammed: float
    shrink_factor: float
    max_overlap: float
    mean_overlap: float
    max_wall_overlap: float
    contacts_grain_grain: int
    contacts_grain_wall: int
    rattlers: int
    mean_contact_number: float
    mean_contact_number_without_rattlers: float
    history: tuple = field(default=(), repr=False)

    def csv_text(self) -> str:
        """The packing file: header ``x,y,diameter``, one grain per line, floats as exact ``repr``."""
        lines = ["x,y,diameter"]
        for (x, y), d in zip(self.centers.tolist(), self.diameters.tolist()):
            lines.append(f"{x!r},{y!r},{d!r}")
        return "\n".join(lines) + "\n"

    def metadata(self) -> dict:
        """The sidecar JSON's content (without the CSV's name and hash)."""
        return {
            "generator": "softgrain.pack",
            "softgrain_version": _version(),
            "units": "SI (m); the box is [0, width] x [0, height] with walls on its four sides",
            "width": self.width,
            "height": self.height,
            "n": self.n,
            "d_min": self.d_min,
            "d_max": self.d_max,
            "aspect": self.aspect,
            "seed": self.seed,
            "size_law": SIZE_LAW,
            "phi_jammed": self.phi_jammed,
            "phi": self.phi,
            "phi_unjammed": self.phi_unjammed,
            "phi_rtol": PHI_RTOL,
            "energy_per_grain_jammed": self.energy_per_grain_jammed,
            "energy_per_grain_unjammed": self.energy_per_grain_unjammed,
            "jamming_criterion": JAMMING_CRITERION,
            "mean_contact_number": self.mean_contact_number,
            "mean_contact_number_without_rattlers": self.mean_contact_number_without_rattlers,
            "contact_number_definition": (
                f"Z = 2 N_gg / N over grain-grain contacts (relative overlap > {CONTACT_OVERLAP:g}) of the jammed "
                "state; without rattlers: over the grains with >= 3 contacts (walls included), found by repeated removal"
            ),
            "contacts_grain_grain": self.contacts_grain_grain,
            "contacts_grain_wall": self.contacts_grain_wall,
            "rattlers": self.rattlers,
            "max_relative_overlap": self.max_overlap,
            "mean_relative_overlap": self.mean_overlap,
            "max_relative_wall_overlap": self.max_wall_overlap,
            "shrink_factor": self.shrink_factor,
            "separation_margin": SEPARATION_MARGIN,
            "separation": (
                "every diameter of the jammed state multiplied by shrink_factor = (1 - separation_margin) * "
                "min(1, min over pair and wall contacts of (1 - relative overlap)); centres and box unchanged"
            ),
            "history": [{"phi": p, "energy_per_grain": e, "iterations": k} for p, e, k in self.history],
        }


def _version() -> str | None:
    try:
        from importlib.metadata import version

        return version("softgrain")
    except Exception:  # not installed (a source checkout on sys.path)
        return None


def pack(grains: int, d_min: float, d_max: float, aspect: float = 1.0, seed: int = 0, progress=None) -> Packing:
    """Pack ``grains`` disks with diameters in [d_min, d_max] (m) in a box of
    ``aspect`` = width/height until jammed (module docstring), then separate them.
    ``progress``: called with a :class:`PackProgress` at every FIRE iteration.

    ScenarioError (before any work) for invalid parameters; SolverError if
    the compression does not converge.
    """
    validate_parameters(grains, d_min, d_max, aspect, seed)
    n, d_min, d_max, aspect, seed = int(grains), float(d_min), float(d_max), float(aspect), int(seed)
    rng = np.random.default_rng(seed)
    diameters = sample_diameters(n, d_min, d_max, rng)
    unit = float(np.mean(diameters))  # length unit of the relaxation
    relaxer = _Relaxer(0.5 * diameters / unit, aspect)
    history: list[tuple[float, float, int]] = []

    def relax(x: np.ndarray, phi: float, parent: int) -> _State:
        if len(history) >= MAX_RELAXATIONS:
            raise SolverError(
                f"packing: not jammed to the precision {PHI_RTOL:g} after {MAX_RELAXATIONS} relaxations; "
                "history (phi, E/N, iterations): " + ", ".join(f"({p:.6f}, {e:.2e}, {k})" for p, e, k in history[-10:])
            )
        tick = None
        if progress is not None:
            unjammed = max((p for p, e, _ in history if e <= JAMMING_ENERGY), default=0.0)
            jammed = min((p for p, e, _ in history if e > JAMMING_ENERGY and p > unjammed), default=None)
            tick = lambda k, e: progress(PackProgress(len(history), phi, k, e / n, unjammed, jammed))  # noqa: E731
        x, e, iterations = relaxer.relax(x, phi, tick)
        history.append((phi, e / n, iterations))
        return _State(phi, x, e, parent, len(history))

    def jammed(s: _State) -> bool:
        return s.energy / n > JAMMING_ENERGY

    def compress(s: _State, phi: float) -> _State:
        return relax(s.x * math.sqrt(s.phi / phi), phi, s.id)

    width, height = relaxer.box(START_PHI)
    start = relax(rng.random((n, 2)) * np.array([width, height]), START_PHI, -1)
    hi: _State | None = None
    while jammed(start):  # already jammed (few grains in a flat box): expand first
        hi = start
        start = compress(start, 0.5 * start.phi)
    lo, step = start, START_STEP * start.phi / START_PHI
    while True:
        if hi is None:
            trial = lo.phi + step
        elif hi.phi - lo.phi <= PHI_RTOL * hi.phi:
            if hi.parent == lo.id:
                break
            trial = hi.phi  # compress the last unjammed state itself to the jammed phi
        else:
            trial = 0.5 * (lo.phi + hi.phi)
        s = compress(lo, trial)
        if jammed(s):
            hi = s
        else:
            if hi is not None and s.phi >= hi.phi:  # unjammed where an older path jammed: step on from here,
                hi, step = None, PHI_RTOL * s.phi  # doubling the step while it stays unjammed
            elif hi is None:
                step = min(2.0 * step, START_STEP)
            lo = s
    return _finish(n, d_min, d_max, aspect, seed, diameters, unit, relaxer, lo, hi, history)


def _finish(n, d_min, d_max, aspect, seed, diameters, unit, relaxer, lo, hi, history) -> Packing:
    """Physical units, contacts, overlaps and the separating shrink of the jammed state ``hi``."""
    w_hat, h_hat = relaxer.box(hi.phi)
    width, height = w_hat * unit, h_hat * unit
    centers = hi.x * unit
    radii = 0.5 * diameters
    c = _contacts(centers, radii, width, height)
    overlaps = np.concatenate([c.pair_overlap, c.wall_overlap])
    largest = float(overlaps.max()) if len(overlaps) else 0.0
    if largest >= 0.5:
        raise SolverError(f"packing: the jammed state has a relative overlap of {largest:.3g}; not a DEM packing")
    shrink = (1.0 - SEPARATION_MARGIN) * min(1.0, 1.0 - largest)
    area = math.pi * float(np.sum(radii * radii))
    nr = ~c.rattler
    live = nr[c.pairs[:, 0]] & nr[c.pairs[:, 1]] if len(c.pairs) else np.zeros(0, dtype=bool)
    n_nr = int(nr.sum())
    w_lo, h_lo = relaxer.box(lo.phi)
    return Packing(
        n=n, d_min=d_min, d_max=d_max, aspect=aspect, seed=seed,
        width=width, height=height,
        centers=centers, diameters=diameters * shrink, jammed_diameters=diameters,
        unjammed_centers=lo.x * unit, unjammed_width=w_lo * unit, unjammed_height=h_lo * unit,
        phi_jammed=area / (width * height),
        phi_unjammed=area / (w_lo * unit * h_lo * unit),
        phi=area * shrink * shrink / (width * height),
        energy_per_grain_jammed=hi.energy / n,
        energy_per_grain_unjammed=lo.energy / n,
        shrink_factor=shrink,
        max_overlap=float(c.contact_overlaps.max()) if len(c.contact_overlaps) else 0.0,
        mean_overlap=float(c.contact_overlaps.mean()) if len(c.contact_overlaps) else 0.0,
        max_wall_overlap=float(c.wall_overlap.max()) if len(c.wall_overlap) else 0.0,
        contacts_grain_grain=len(c.pairs),
        contacts_grain_wall=len(c.wall_grains),
        rattlers=int(c.rattler.sum()),
        mean_contact_number=2.0 * len(c.pairs) / n,
        mean_contact_number_without_rattlers=2.0 * int(live.sum()) / n_nr if n_nr else 0.0,
        history=tuple(history),
    )  # fmt: skip


# --------------------------------------------------------------------------- output

def sidecar_path(path: str | os.PathLike) -> Path:
    """The sidecar JSON of the packing file ``path``: same stem, ``.json``."""
    return Path(path).with_suffix(".json")


def check_output(path: str | os.PathLike, overwrite: bool) -> tuple[Path, Path]:
    """The CSV and sidecar paths, checked before any work.

    OutputError if the CSV would be its own sidecar, the directory is
    missing, a target is a directory, or a target exists and not ``overwrite``.
    """
    csv_path = Path(path)
    json_path = sidecar_path(csv_path)
    if csv_path.suffix.lower() == ".json" or json_path == csv_path:
        raise OutputError(f"packing file {csv_path} would be its own sidecar {json_path}; give a .csv path")
    parent = csv_path.parent
    if not parent.is_dir():
        raise OutputError(f"cannot write {csv_path}: the directory {parent} does not exist")
    for p in (csv_path, json_path):
        if p.is_dir():
            raise OutputError(f"output path {p} is a directory; give a file path")
        if p.exists() and not overwrite:
            raise OutputError(f"output file {p} already exists; pass --overwrite (overwrite=True) to replace it, "
                              "or choose another path")  # fmt: skip
    return csv_path, json_path


def write_packing(packing: Packing, path: str | os.PathLike, overwrite: bool = False) -> tuple[Path, Path]:
    """Write the packing CSV at ``path`` and its sidecar JSON, each atomically; return both paths.

    The JSON is written first and names the CSV and its SHA-256, so a pair
    left mixed by a crash between the two writes is detectable. OutputError
    if a file exists and not ``overwrite``, or cannot be written.
    """
    csv_path, json_path = check_output(path, overwrite)
    text = packing.csv_text()
    meta = packing.metadata()
    meta["csv"] = csv_path.name
    meta["csv_sha256"] = hashlib.sha256(text.encode("utf-8")).hexdigest()
    try:
        atomic_write_text(json_path, json.dumps(meta, indent=2, allow_nan=False) + "\n")
        atomic_write_text(csv_path, text)
    except OSError as e:
        raise OutputError(f"cannot write the packing {csv_path}: {e.strerror or e}") from e
    return csv_path, json_path
