"""What a packing may be asked for, and the size law it draws diameters from (the
contract: :mod:`softgrain.pack`)."""

from __future__ import annotations

import math
import numbers

import numpy as np

from ..errors import ParameterError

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
#: The dimensions packed: disks in a rectangle (2) and spheres in a box (3).
DIMENSIONS = (2, 3)


def size_law(dimension: int = 2) -> str:
    """The size law in words, as the sidecar JSON records it."""
    if dimension == 2:
        return "pdf(d) ~ d^-2 on [d_min, d_max]: equal total grain area per size class (uniform by volume fraction)"
    return (f"pdf(d) ~ d^-{dimension} on [d_min, d_max]: equal total grain volume per size class (uniform by "
            "volume fraction)")  # fmt: skip


#: :func:`size_law` in 2D.
SIZE_LAW = size_law(2)

#: Parameter names in problems: the Python keywords (the command line names its options, `softgrain.cli`).
PARAMETER_KEYS = {"grains": "grains", "d_min": "d_min", "d_max": "d_max", "aspect": "aspect", "seed": "seed",
                  "dimension": "dimension"}  # fmt: skip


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
                       dimension: object = 2, keys: dict = PARAMETER_KEYS) -> list:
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
    if not _is_integer(dimension) or int(dimension) not in DIMENSIONS:
        problems.append((keys["dimension"], dimension, "the dimension must be 2 (disks in a rectangle) or 3 (spheres "
                         "in a box)"))  # fmt: skip
    return problems


def validate_parameters(grains: object, d_min: object, d_max: object, aspect: object = 1.0, seed: object = 0,
                        dimension: object = 2) -> None:
    """Raise a ParameterError (a ScenarioError) listing every invalid parameter (keys: ``grains``, ``d_min``, ...).

    Allowed: ``grains`` an integer in [1, MAX_GRAINS]; diameters in ``DIAMETER_RANGE`` (m)
    with ``d_min < d_max <= MAX_SIZE_RATIO d_min``; ``aspect`` = width/height in
    ``ASPECT_RANGE``; ``seed`` an integer >= 0; ``dimension`` 2 or 3 (``DIMENSIONS``).
    """
    problems = parameter_problems(grains, d_min, d_max, aspect, seed, dimension, PARAMETER_KEYS)
    if problems:
        raise ParameterError(problems, source="softgrain.pack.pack", what="parameters")



def size_cdf(d: np.ndarray | float, d_min: float, d_max: float, dimension: int = 2) -> np.ndarray:
    """F(d) of pdf ∝ d^−dim on [d_min, d_max], clipped to [0, 1] outside it:
    F(d) = (d_min^(1−dim) − d^(1−dim)) / (d_min^(1−dim) − d_max^(1−dim)), in 2D
    (1/d_min − 1/d) / (1/d_min − 1/d_max)."""
    d = np.asarray(d, dtype=np.float64)
    k = 1 - int(dimension)
    with np.errstate(divide="ignore"):
        if k == -1:
            f = (1.0 / d_min - 1.0 / d) / (1.0 / d_min - 1.0 / d_max)
        else:
            f = (d_min**k - d**k) / (d_min**k - d_max**k)
    return np.clip(f, 0.0, 1.0)


def sample_diameters(n: int, d_min: float, d_max: float, rng: np.random.Generator | int,
                     dimension: int = 2) -> np.ndarray:
    """``n`` diameters (m) with pdf ∝ d^−dim on [d_min, d_max], by inverse CDF.

    ``rng`` is a numpy Generator or a seed for ``numpy.random.default_rng``; ``n`` uniform
    draws u in [0, 1) are made, one per diameter, and
    d = (d_min^(1−dim) − u (d_min^(1−dim) − d_max^(1−dim)))^(1/(1−dim)):
    in 2D d = 1 / (1/d_min − u (1/d_min − 1/d_max)), in 3D
    d = (1/d_min² − u (1/d_min² − 1/d_max²))^(−1/2).
    """
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    u = rng.random(int(n))
    k = 1 - int(dimension)
    if k == -1:
        d = 1.0 / (1.0 / d_min - u * (1.0 / d_min - 1.0 / d_max))
    else:
        d = (d_min**k - u * (d_min**k - d_max**k)) ** (1.0 / k)
    return np.clip(d, d_min, d_max)
