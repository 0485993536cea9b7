r"""``vlink.solve_levels``: the solver core without any robot (docs/design.md section 7)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from vlink.solvers.backends import DEFAULT_BACKEND
from vlink.solvers.bounds import FEASIBILITY_TOL
from vlink.solvers.hqp import make_hqp
from vlink.solvers.levels import Level
from vlink.solvers.priority import PrioritySolver
from vlink.solvers.pseudo_inverse import RCOND
from vlink.solvers.solution import Solution
from vlink import vocabulary
from vlink.validation import one_of

# The methods that solve any stack of levels (the paper law takes its own three levels).
METHODS = tuple(method for method in vocabulary.METHODS if method != "paper")


def solve_levels(
    levels: Sequence[Level],
    method: str = "hqp",
    *,
    bounds: Any = None,
    weights: Any = None,
    damping: float = 0.0,
    damping_threshold: float | None = None,
    backend: str = DEFAULT_BACKEND,
    strict: bool = False,
    n: int | None = None,
    rcond: float = RCOND,
    tolerance: float = FEASIBILITY_TOL,
) -> tuple[np.ndarray, Solution]:
    r"""Solve a priority stack of :class:`Level` objects, highest priority first.

    Example::

        levels = [vlink.Level(A=A1, b=b1), vlink.Level(C=C2, d=d2), vlink.Level(A=A3, b=b3)]
        x, info = vlink.solve_levels(levels, method="hqp", bounds=(lower, upper))

    Args:
        levels: The stack. ``"priority"`` takes equality levels only.
        method: ``"hqp"`` (default; lexicographic QPs, inequalities and bounds) or
            ``"priority"`` (closed-form recursive law, docs/design.md section 2).
        bounds: ``(lower, upper)`` hard bounds met at every level (``hqp`` only);
            ``None`` (default) for none.
        weights: :math:`W` of eq. (5): ``None`` (identity), ``n`` positive numbers
            (diagonal) or an SPD matrix. Both methods then return the lexicographic
            optimum of least :math:`x^T W^{-1} x`.
        damping: ``priority`` only: damped least squares :math:`\lambda \ge 0`, in
            the task's units (default 0, Moore-Penrose); ignored by ``hqp``. Any finite
            :math:`\lambda \ge 0` is taken (:math:`\lambda^2` is never formed where it
            would overflow: a :math:`\lambda` far above :math:`\|A_k\|` gives a
            correction :math:`\approx A_k^T b_k / \lambda^2`, possibly 0).
        damping_threshold: ``priority`` only: :math:`\epsilon` of singular-value-
            dependent damping, ``damping`` being then the maximum (default ``None``).
        backend: ``hqp`` only: ``"proxsuite"`` (default: the cascade of QPs on ProxSuite),
            ``"daqp"`` (DAQP's native hierarchy, certified, the cascade as its fallback:
            :mod:`vlink.solvers.daqp_hierarchy`) or another qpsolvers backend name (the
            cascade on that per-level QP backend; the cascade on qpsolvers' DAQP is
            ``HierarchicalQP("daqp")``).
        strict: ``hqp`` only: raise :class:`~vlink.InfeasibleProblem` (or
            :class:`~vlink.SolverError`) instead of returning a degraded status.
        n: Number of variables, needed only for an empty stack, which gives
            ``zeros(n)`` (``priority``) or the least-norm point of the bounds (``hqp``).
        rcond: Relative rank threshold, against each level's own :math:`\|A_k\|`:
            in [1e-14, 1) (:data:`~vlink.solvers.pseudo_inverse.RCOND_MIN`,
            :data:`~vlink.solvers.pseudo_inverse.RCOND_MAX`), or 0 with ``damping > 0``.
        tolerance: ``hqp`` only: inequality violation that makes a level infeasible,
            relative to the level's scale: :math:`\|\max(0, C x - d)\| / (s_k t)` with
            :math:`s_k` the level's largest matrix entry and :math:`t` the size of
            :math:`x` the stack asks (:mod:`vlink.solvers.scaling`).

    Scale: every tolerance is relative to each level's own scale, so the same stack
    with its levels times any :math:`s` gives the same ``x``, and with its right-hand
    sides and bounds times :math:`s` it gives :math:`s x` (tests/test_solver_scale.py:
    to 1e-6 relative, with the same statuses, for :math:`s` = 1e-150 ... 1e150, and for
    the levels alone 1e-300 ... 1e300). Nothing is refused for being small or large;
    only an answer beyond the largest double is an :class:`~vlink.InvalidInput`.

    Returns:
        ``(x, solution)`` with ``solution.x is x``; see :class:`Solution` for the
        per-level residuals, active sets and :class:`Status`.

    Raises:
        InvalidInput: unknown method, malformed levels/bounds/weights, NaN/inf, an
            inequality level or bounds given to ``"priority"``, ``rcond``, ``damping``
            or ``tolerance`` out of range (the error names it and says what is
            allowed), or levels whose answer exceeds the doubles.
        BackendNotFound: unknown or missing backend.
        InfeasibleProblem: strict mode only.
    """
    method = one_of("method", method, METHODS)
    if method == "priority":
        solution = PrioritySolver(
            weights=weights, damping=damping, damping_threshold=damping_threshold, rcond=rcond
        ).solve(levels, n=n, bounds=bounds)
    else:
        solver = make_hqp(backend, weights=weights, strict=strict, rcond=rcond, tolerance=tolerance)
        solution = solver.solve(levels, bounds=bounds, n=n)
    return solution.x, solution
