"""The compression protocol: random centres relaxed, the box shrunk and bisected to the
jamming point, the jammed state separated for the MPM (:func:`pack` → :class:`Packing`;
the contract: :mod:`softgrain.pack`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import SolverError
from ..measures import rattler_contacts
from .dem import CONTACT_OVERLAP, Relaxer, find_contacts, sphere_volume
from .parameters import sample_diameters, size_law, validate_parameters

#: Minimised energy per grain (dimensionless) above which a state is jammed.
JAMMING_ENERGY = 1e-14
#: Relative precision of φ_J: φ_J − φ_u ≤ PHI_RTOL · φ_J.
PHI_RTOL = 1e-4
#: Relative clearance left by the separating shrink.
SEPARATION_MARGIN = 1e-6
#: Packing fraction of the random start, and the first compression step.
START_PHI = 0.5
START_STEP = 0.02
#: Cap on the number of relaxations.
MAX_RELAXATIONS = 400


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


@dataclass(frozen=True)
class _State:
    phi: float
    x: np.ndarray
    energy: float
    parent: int  # id of the unjammed state it was compressed from (-1: none)
    id: int



@dataclass(frozen=True)
class Packing:
    """A jammed packing, separated for the MPM. Lengths in m.

    ``centers`` (n, d) and ``diameters`` (n,) are the output (diameters
    shrunk by ``shrink_factor``); ``jammed_diameters`` are the sampled ones,
    with which the centres form the jammed state at ``phi_jammed`` in the box
    ``width × height`` (``× depth`` in 3D; ``depth`` is None in 2D).
    ``unjammed_centers`` is the unjammed relaxed state at ``phi_unjammed``
    (same diameters, box scaled by ``(phi_jammed / phi_unjammed)^(1/d)``) that
    was compressed into it. ``history`` lists every relaxation as
    ``(phi, E/N, iterations)``.
    """

    n: int
    d_min: float
    d_max: float
    aspect: float
    seed: int
    dimension: int
    width: float
    height: float
    depth: float | None
    centers: np.ndarray
    diameters: np.ndarray
    jammed_diameters: np.ndarray
    unjammed_centers: np.ndarray
    unjammed_width: float
    unjammed_height: float
    unjammed_depth: float | None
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
        """The packing file: header ``x,y,diameter`` (``x,y,z,diameter`` in 3D), one grain per line,
        floats as exact ``repr``."""
        lines = [",".join([*"xyz"[: self.dimension], "diameter"])]
        for c, d in zip(self.centers.tolist(), self.diameters.tolist()):
            lines.append(",".join(repr(v) for v in (*c, d)))
        return "\n".join(lines) + "\n"

    def metadata(self) -> dict:
        """The sidecar JSON's content (without the CSV's name and hash). A 3D packing's has
        ``dimension`` (3) and ``depth`` besides; a 2D packing's has neither, as before 3D
        existed (its files stay as they were, byte for byte): no ``dimension`` means 2."""
        if self.dimension == 2:
            box = {"units": "SI (m); the box is [0, width] x [0, height] with walls on its four sides",
                   "width": self.width, "height": self.height}  # fmt: skip
        else:
            box = {"units": "SI (m); the box is [0, width] x [0, height] x [0, depth] with walls on its six sides",
                   "dimension": self.dimension, "width": self.width, "height": self.height,
                   "depth": self.depth}  # fmt: skip
        return {
            "generator": "softgrain.pack",
            "softgrain_version": _version(),
            **box,
            "n": self.n,
            "d_min": self.d_min,
            "d_max": self.d_max,
            "aspect": self.aspect,
            "seed": self.seed,
            "size_law": size_law(self.dimension),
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
                f"state; without rattlers: over the grains with >= {rattler_contacts(self.dimension)} contacts (walls "
                "included), found by "
                "repeated removal"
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


def pack(grains: int, d_min: float, d_max: float, aspect: float = 1.0, seed: int = 0, progress=None,
         dimension: int = 2) -> Packing:
    """Pack ``grains`` disks (``dimension`` 2) or spheres (3) with diameters in [d_min, d_max] (m)
    in a box of ``aspect`` = width/height (depth = width in 3D) until jammed (module docstring),
    then separate them. ``progress``: called with a :class:`PackProgress` at every FIRE iteration.

    ScenarioError (before any work) for invalid parameters; SolverError if
    the compression does not converge.
    """
    validate_parameters(grains, d_min, d_max, aspect, seed, dimension)
    n, d_min, d_max, aspect, seed = int(grains), float(d_min), float(d_max), float(aspect), int(seed)
    dim = int(dimension)
    rng = np.random.default_rng(seed)
    diameters = sample_diameters(n, d_min, d_max, rng, dim)
    unit = float(np.mean(diameters))  # length unit of the relaxation
    relaxer = Relaxer(0.5 * diameters / unit, aspect, dim)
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
        return relax(s.x * relaxer.scale(s.phi, phi), phi, s.id)

    start = relax(rng.random((n, dim)) * np.array(relaxer.box(START_PHI)), START_PHI, -1)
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
    box = tuple(side * unit for side in relaxer.box(hi.phi))
    lo_hat = relaxer.box(lo.phi)
    box_lo = tuple(side * unit for side in lo_hat)
    volume_lo = math.prod(v for side in lo_hat for v in (side, unit))  # (w·u)·h·u (·d·u), in this order
    dim = relaxer.dim
    centers = hi.x * unit
    radii = 0.5 * diameters
    c = find_contacts(centers, radii, box)
    overlaps = np.concatenate([c.pair_overlap, c.wall_overlap])
    largest = float(overlaps.max()) if len(overlaps) else 0.0
    if largest >= 0.5:
        raise SolverError(f"packing: the jammed state has a relative overlap of {largest:.3g}; not a DEM packing")
    shrink = (1.0 - SEPARATION_MARGIN) * min(1.0, 1.0 - largest)
    volume = sphere_volume(radii, dim)
    nr = ~c.rattler
    live = nr[c.pairs[:, 0]] & nr[c.pairs[:, 1]] if len(c.pairs) else np.zeros(0, dtype=bool)
    n_nr = int(nr.sum())
    return Packing(
        n=n, d_min=d_min, d_max=d_max, aspect=aspect, seed=seed, dimension=dim,
        width=box[0], height=box[1], depth=box[2] if dim == 3 else None,
        centers=centers, diameters=diameters * shrink, jammed_diameters=diameters,
        unjammed_centers=lo.x * unit, unjammed_width=box_lo[0], unjammed_height=box_lo[1],
        unjammed_depth=box_lo[2] if dim == 3 else None,
        phi_jammed=volume / math.prod(box),
        phi_unjammed=volume / volume_lo,
        phi=math.prod([volume] + [shrink] * dim) / math.prod(box),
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

