"""DEM packing preparation: rigid frictionless disks (spheres in 3D) compressed in a box until jammed.

``softgrain pack`` and :func:`pack` prepare the initial packing of the paper's
§6.2: ``n`` rigid, frictionless grains, no gravity, compressed in a box until
jammed (O'Hern, Silbert, Liu & Nagel, PRE 68, 011306, 2003), in ``dimension``
dim = 2 (disks, the default) or 3 (spheres; issue 15), by one code for both.

Dimension, volume, box
    Throughout, the *volume* of a grain is its area in 2D (π d²/4) and its
    volume in 3D (π d³/6), and that of the box is width × height (× depth).
    The box is ``[0, width] × [0, height]`` with four walls, or
    ``[0, width] × [0, height] × [0, depth]`` with six, one on each side, with
    ``width / height = aspect`` and, in 3D, ``depth = width`` (a square section
    across y, the axis the 2D scenarios compress; aspect 1 is a cube).

Size law
    The paper's "uniform distribution of diameters by volume fraction in
    [d_min, d_max]": every size class holds the same total grain volume, so the
    number density goes as d^−dim: pdf(d) ∝ d⁻² (2D) or d⁻³ (3D) on [d_min, d_max],
    with CDF F(d) = (d_min^(1−dim) − d^(1−dim)) / (d_min^(1−dim) − d_max^(1−dim)), in 2D
    (1/d_min − 1/d) / (1/d_min − 1/d_max). :func:`sample_diameters`
    draws by inverse CDF from ``numpy.random.default_rng(seed)``, one uniform per grain.

Energy
    Harmonic overlap energy, dimensionless::

        E = Σ_{pairs i<j} ½ (δ_ij / σ_ij)²  +  Σ_{grains i, walls w} ½ (δ_iw / r_i)²

    over overlapping pairs and the box's 4 (2D) or 6 (3D) walls only: δ_ij = σ_ij − |x_i − x_j| > 0 with
    σ_ij = r_i + r_j, and δ_iw = r_i − (distance from x_i to wall w) > 0. The
    *relative overlap* of a contact is δ/σ_ij (pair) or δ/r_i (wall): the
    overlap over the centre distance at touching. E is minimised over the
    centres with FIRE (Bitzek et al., PRL 97, 170201, 2006) until
    ``|∂E/∂x|_∞ ≤ 1e-12 / d̄`` (d̄ the mean sampled diameter) or E = 0;
    neighbours come from a scipy ``cKDTree`` Verlet list. The minimiser is
    plain numpy without BLAS, so no thread count changes a bit of the result.

Compression protocol
    Random centres (uniform in the box, one ``rng.random((n, dim))`` draw after the
    diameters) at φ = 0.5 are relaxed. The box is then shrunk affinely (centres
    and sides scaled by (φ_old/φ_new)^(1/dim), aspect kept) in steps of Δφ = 0.02
    from the last unjammed state, relaxing after each step; once a step jams,
    φ is bisected between the last unjammed and the lowest jammed φ, always
    compressing the last unjammed state. When the bracket is narrow enough but
    its jammed end came from an older unjammed state, the last unjammed state
    is compressed to that φ; should it stay unjammed, compression goes on
    from it with steps of 1e-4 φ doubling up to 0.02. Should the start already
    be jammed, the box is first expanded (φ halved) until it is not.

Jamming criterion (the contract; :data:`JAMMING_CRITERION` holds the same text)
    A relaxed state at packing fraction φ (the grains' volume over the box's) is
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
    without :func:`softgrain.measures.rattlers`: grains with fewer than dim + 1
    contacts (3 disks, 4 spheres; walls counted), removed repeatedly. At jamming
    the non-rattlers are isostatic with the walls counted, N_gg + N_gw = dim N' + 1
    (+ a few), so the grain–grain Z without rattlers is below 2 dim by the wall
    contacts' share, 2 N_gw / N', which in a box a few grains wide is large. The
    overlaps reported (largest and mean relative overlap) are over contacts.

Separation
    The MPM needs disjoint grains. Every diameter is multiplied by one factor
    ``shrink_factor = (1 − SEPARATION_MARGIN) · min(1, min_k (1 − overlap_k))``
    over all pair and wall relative overlaps k, with
    :data:`SEPARATION_MARGIN` = 1e-6; the centres and the box are kept. After
    shrinking every pair and every wall has a clearance of at least about 1e-6
    of its touching distance, and φ = φ_J · shrink_factor^dim. Diameters can then
    lie up to that factor below d_min.

Output
    :func:`write_packing` writes a CSV ``x,y,diameter`` (``x,y,z,diameter`` in
    3D; m, floats as their exact ``repr``), and a sidecar JSON (same stem,
    ``.json``) with the box, the parameters, φ_J, φ, Z, the overlaps, the shrink
    factor, this criterion, the compression history, the CSV's SHA-256 and the
    softgrain version; a 3D sidecar also holds ``"dimension": 3`` and ``depth``,
    a 2D one neither (no ``dimension`` means 2). A 2D CSV is readable as a
    scenario's ``[packing] file``; a 3D one is refused there, the MPM being 2D
    until issue 15's core is done (``softgrain.config.packing.PACKING_3D``).
    Each file is written atomically (:mod:`softgrain.io`), the JSON first, then
    the CSV; an existing file is not replaced unless ``overwrite``.

Reproducibility
    The same parameters and seed give the same packing bit for bit (and the
    same file bytes) with the same numpy/scipy build on the same platform,
    whatever the number of threads (no BLAS call is involved).

Cost
    About 25 relaxations of a few thousand FIRE steps each; a step costs O(N).
    Measured on 2 cores: 30 disks in 1–2 s, 300 disks in 3–20 s; 100 spheres
    in 4 s, 200 in 5–9 s, 300 in 18–19 s; the step count near jamming grows
    with N, so the total grows faster than N.

API
    :func:`pack` → :class:`Packing`; :func:`write_packing` (and
    :func:`check_output`, :func:`sidecar_path`); :func:`sample_diameters`,
    :func:`size_cdf`; :func:`overlap_energy`; :func:`validate_parameters`,
    :func:`parameter_problems`. The ``softgrain pack`` command (its options, progress
    lines and summary) is in :mod:`softgrain.cli`.

Modules
    :mod:`.parameters` what may be asked (the checks, the size law); :mod:`.dem` the
    energy, the contacts of a state and the FIRE relaxation; :mod:`.protocol` the
    compression to jamming and the separation (:func:`pack`, :class:`Packing`,
    :class:`PackProgress`, the criterion's constants); :mod:`.files` the CSV and its
    sidecar JSON. This package re-exports the API.
"""

from . import dem, files, parameters, protocol  # noqa: F401 (softgrain.pack.protocol, ...)
from .dem import CONTACT_OVERLAP, overlap_energy
from .files import check_output, sidecar_path, write_packing
from .parameters import DIMENSIONS, MAX_GRAINS, parameter_problems, sample_diameters, size_cdf, validate_parameters
from .protocol import JAMMING_CRITERION, JAMMING_ENERGY, PHI_RTOL, SEPARATION_MARGIN, Packing, PackProgress, pack

__all__ = [
    "CONTACT_OVERLAP",
    "DIMENSIONS",
    "JAMMING_CRITERION",
    "JAMMING_ENERGY",
    "MAX_GRAINS",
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
