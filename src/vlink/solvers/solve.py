r"""``vlink.solve_levels``: the solver core without any robot (docs/design.md section 7)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from vlink.solvers.backends import DEFAULT_BACKEND
from vlink.solvers.bounds import FEASIBILITY_TOL
from vlink.solvers.hqp import HierarchicalQP
from vlink.solvers.levels import Level, Solution
from vlink.solvers.priority import PrioritySolver
from vlink.solvers.pseudo_inverse import RCOND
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
        damping: ``priority`` only: damped least squares :math:`\lambda \ge 0`
            (default 0, Moore-Penrose); ignored by ``hqp``.
        damping_threshold: ``priority`` only: :math:`\epsilon` of singular-value-
            dependent damping, ``damping`` being then the maximum (default ``None``).
        backend: ``hqp`` only: ``"proxsuite"`` (default) or a qpsolvers backend name.
        strict: ``hqp`` only: raise :class:`~vlink.InfeasibleProblem` (or
            :class:`~vlink.SolverError`) instead of returning a degraded status.
        n: Number of variables, needed only for an empty stack, which gives
            ``zeros(n)`` (``priority``) or the least-norm point of the bounds (``hqp``).
        rcond: Relative rank threshold, against each level's own :math:`\|A_k\|`.
        tolerance: ``hqp`` only: inequality violation that makes a level infeasible.

    Returns:
        ``(x, solution)`` with ``solution.x is x``; see :class:`Solution` for the
        per-level residuals, active sets and :class:`Status`.

    Raises:
        InvalidInput: unknown method, malformed levels/bounds/weights, NaN/inf, an
            inequality level or bounds given to ``"priority"``.
        BackendNotFound: unknown or missing backend.
        InfeasibleProblem: strict mode only.
    """
    method = one_of("method", method, METHODS)
    if method == "priority":
        solution = PrioritySolver(
            weights=weights, damping=damping, damping_threshold=damping_threshold, rcond=rcond
        ).solve(levels, n=n, bounds=bounds)
    else:
        solver = HierarchicalQP(backend, weights=weights, strict=strict, rcond=rcond, tolerance=tolerance)
        solution = solver.solve(levels, bounds=bounds, n=n)
    return solution.x, solution
