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

SIZE_LAW = "pdf(d) ~ d^-2 on [d_min, d_max]: equal total grain area per size class (uniform by volume fraction)"

#: Parameter names in problems: the Python keywords (the command line names its options, `softgrain.cli`).
PARAMETER_KEYS = {"grains": "grains", "d_min": "d_min", "d_max": "d_max", "aspect": "aspect", "seed": "seed"}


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
    """Raise a ParameterError (a ScenarioError) listing every invalid parameter (keys: ``grains``, ``d_min``, ...).

    Allowed: ``grains`` an integer in [1, MAX_GRAINS]; diameters in ``DIAMETER_RANGE`` (m)
    with ``d_min < d_max <= MAX_SIZE_RATIO d_min``; ``aspect`` = width/height in
    ``ASPECT_RANGE``; ``seed`` an integer >= 0.
    """
    problems = parameter_problems(grains, d_min, d_max, aspect, seed, PARAMETER_KEYS)
    if problems:
        raise ParameterError(problems, source="softgrain.pack.pack", what="parameters")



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

