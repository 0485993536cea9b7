r"""Hard bounds of the hierarchical QP, and the tolerances its levels are solved and checked with."""

from __future__ import annotations

from typing import Any

import numpy as np

from vlink.exceptions import InvalidInput

# A level whose inequality violation ||max(0, C x - d)|| exceeds this is infeasible.
FEASIBILITY_TOL = 1e-8
# Rows within this (times 1 + |bound|) of a bound are taken as active when polishing.
ACTIVE_SET_TOL = 1e-7
# A polished point may violate a row by this (times 1 + |bound|) at most.
POLISH_TOL = 1e-10
# Rows of the reduced constraint matrix smaller than this are constant: dropped.
ZERO_ROW = 1e-14
# KKT multipliers more negative than this (times max(1, ||R^T c||)) are wrong-signed.
DUAL_TOL = 1e-9
# Rows whose multiplier exceeds this (same scale) are active on the whole optimal set
# and become equalities for the lower levels.
STRONG_TOL = 1e-7

_INF, _MINUS_INF = float("inf"), float("-inf")
# Up to this many bounds are tested on their floats (numpy's calls cost more on short vectors).
_FEW = 64


def check_bounds(bounds: Any, n: int) -> tuple[np.ndarray, np.ndarray]:
    r"""Return ``(lower, upper)`` as float vectors of length ``n`` (``None`` -> :math:`\mp\infty`).

    Infinite entries are allowed (no bound), NaN is not. ``lower > upper`` is *not*
    rejected here: the solver reports it as ``"bounds_infeasible"``.

    Raises:
        InvalidInput: not a pair, wrong length, NaN, ``-inf`` upper or ``+inf`` lower.
    """
    if bounds is None:
        return np.full(n, -np.inf), np.full(n, np.inf)
    if not isinstance(bounds, (tuple, list)) or len(bounds) != 2:
        raise InvalidInput("bounds", bounds, "None or a pair (lower, upper) of vectors of length n")
    lower, upper = bounds
    if (type(lower) is np.ndarray and type(upper) is np.ndarray and lower.dtype == np.float64
            and upper.dtype == np.float64 and lower.shape == upper.shape == (n,)):
        # What a controller passes every step (issue 15): float vectors of the right length, tested on
        # their floats in one pass each (no NaN, no +inf lower, no -inf upper: each comparison is False
        # for NaN); any failure goes the long way below, for the error that names what is wrong.
        if (all(map(_INF.__gt__, lower.tolist())) and all(map(_MINUS_INF.__lt__, upper.tolist())) if n <= _FEW
                else bool((lower < np.inf).all() and (upper > -np.inf).all())):
            return lower.copy(), upper.copy()
    vectors = []
    for side, value, default in (("lower", bounds[0], -np.inf), ("upper", bounds[1], np.inf)):
        name = f"bounds.{side}"
        if value is None:
            vectors.append(np.full(n, default))
            continue
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInput(name, value, f"a vector of {n} numbers (+-inf for no bound)") from None
        if array.ndim == 0:
            array = np.full(n, float(array))
        if array.shape != (n,):
            raise InvalidInput(name, f"array of shape {array.shape}", f"a vector of length {n}")
        # One comparison for both tests (NaN and the wrong infinity fail it), every solve; the
        # two tests only when it fails, for the error that names what is wrong.
        if not (array < np.inf if default < 0.0 else array > -np.inf).all():
            if np.isnan(array).any():  # the ndarray methods: np.any's result without its wrapper
                raise InvalidInput(name, value, "numbers or +-inf, no NaN")
            raise InvalidInput(name, value, f"no {-default} in the {side} bound")
        vectors.append(array.copy())
    return vectors[0], vectors[1]


