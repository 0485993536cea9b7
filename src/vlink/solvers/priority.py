r"""The recursive task-priority law (Nakamura 1987; Siciliano & Slotine 1991).

DESIGN.md section 2, method ``priority``. Each level gives :math:`(J_k, \dot x_k)`;
with :math:`v_0 = 0`, :math:`N_0 = I`:

.. math::

    v_k &= v_{k-1} + (J_k N_{k-1})^\# (\dot x_k - J_k v_{k-1}) \\
    N_k &= N_{k-1} - (J_k N_{k-1})^\# (J_k N_{k-1})

and the command is :math:`v_K`. With :math:`J_i N_k = 0` for :math:`i \le k`, a lower
level never changes a higher level's :math:`J_i v` (to first order, and exactly in
velocity). With the weighted pseudo-inverse (eq. 5) :math:`v_K` is the solution of
least :math:`v^T W^{-1} v` among the lexicographic least-squares optima, the same
answer as the ``hqp`` method on equality stacks.

Numerics: the rank of :math:`J_k N_{k-1}` is decided against the level's own scale
:math:`\|J_k L\|` (DESIGN.md section 3), so a level that lies in the span of higher
ones adds nothing. Damping (damped least squares, optionally singular-value
dependent) applies to the task correction only; the projector :math:`N_k` always uses
the undamped inverse, so damping never lets a lower level disturb a higher one.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from .._checks import as_float, as_matrix, as_vector
from ..exceptions import InvalidInput
from .levels import Level, LevelResult, Solution, Status
from .pseudo_inverse import RCOND, adaptive_damping, weight_factor


class PriorityResult(NamedTuple):
    r"""The recursion's intermediate values, for tests and for building other laws.

    Attributes:
        x: The command :math:`v_K`, shape ``(n,)``.
        steps: :math:`v_1, \dots, v_K` (the command after each level).
        projectors: :math:`N_1, \dots, N_K`, each ``(n, n)``.
        ranks: Rank kept of each :math:`J_k N_{k-1}`.
        dampings: Damping :math:`\lambda` used at each level.
    """

    x: np.ndarray
    steps: tuple[np.ndarray, ...]
    projectors: tuple[np.ndarray, ...]
    ranks: tuple[int, ...]
    dampings: tuple[float, ...]


def recursive_priority(
    tasks: Sequence[tuple[Any, Any]],
    n: int | None = None,
    *,
    weights: Any = None,
    damping: float = 0.0,
    damping_threshold: float | None = None,
    rcond: float = RCOND,
) -> PriorityResult:
    r"""Run the recursive task-priority law on ``(J_k, xdot_k)`` pairs, highest first.

    Args:
        tasks: Sequence of ``(J_k, xdot_k)``, ``J_k`` of shape ``(m_k, n)``.
        n: Number of variables; needed only when ``tasks`` is empty.
        weights: :math:`W` of eq. (5): ``None`` (identity), ``n`` positive numbers or an
            SPD matrix.
        damping: :math:`\lambda \ge 0` of damped least squares, task units (default 0).
        damping_threshold: :math:`\epsilon` of singular-value-dependent damping; with it
            ``damping`` is the maximum, reached at a singularity (default ``None``).
        rcond: Relative rank threshold against each level's own :math:`\|J_k L\|`.

    Returns:
        A :class:`PriorityResult`. An empty stack gives the zero vector (and no steps).

    Raises:
        InvalidInput: shapes that disagree, NaN/inf, bad weights or damping.
    """
    if n is None:
        if not tasks:
            raise InvalidInput("n", None, "the number of variables, needed for an empty stack")
        n = _as_rows("tasks[0].J", tasks[0][0]).shape[1]
    L = None if weights is None else weight_factor(weights, n)  # None: W = I
    damping = as_float("damping", damping, nonnegative=True)
    rcond = as_float("rcond", rcond, nonnegative=True)
    if damping_threshold is not None:
        damping_threshold = as_float("damping_threshold", damping_threshold, positive=True)
    checked = []
    for k, (J, xdot) in enumerate(tasks):
        J = _as_rows(f"tasks[{k}].J", J, n)
        checked.append((J, as_vector(f"tasks[{k}].xdot", xdot, J.shape[0])))
    return _recursion(checked, n, L, damping, damping_threshold, rcond, record=True)


def _recursion(
    tasks: Sequence[tuple[np.ndarray, np.ndarray]],
    n: int,
    L: np.ndarray | None,
    damping: float,
    damping_threshold: float | None,
    rcond: float,
    record: bool,
) -> PriorityResult:
    r"""The recursion on checked arrays (finite float ``J_k`` of ``n`` columns, ``xdot_k``).

    ``L`` is the weight factor (``None``: :math:`W = I`, where multiplying by
    :math:`L = I` would change nothing). Each level takes one batched SVD of
    :math:`J_k L` (for its own scale, DESIGN.md section 3) and :math:`J_k N_{k-1} L`
    (for the inverse), both the same shape: one call instead of two. The damped and
    the exact inverse come from the same SVD. Without ``record`` only the command is
    kept (no copies of every :math:`v_k` and :math:`N_k`).
    """
    v = np.zeros(n)
    N: np.ndarray | None = None  # N_0 = I, not formed until a level needs J N
    steps, projectors, ranks, dampings = [], [], [], []
    for J, xdot in tasks:
        if J.shape[0] == 0:  # no rows: v and N stay (what a zero-size inverse gives)
            lam, rank = 0.0, 0
        else:
            JN = J if N is None else J @ N
            JL, JNL = (J, JN) if L is None else (J @ L, JN @ L)
            U, sigma, Vt = np.linalg.svd(np.stack((JL, JNL)), full_matrices=False)
            scale = float(sigma[0, 0])  # ||J L||_2, the level's own scale
            U, sigma, Vt = U[1], sigma[1], Vt[1]
            keep = sigma > rcond * scale
            if scale == 0.0:
                keep[:] = False
            rank = int(np.count_nonzero(keep))
            lam = damping
            if damping_threshold is not None:
                lam = adaptive_damping(float(sigma[keep][-1]) if rank else 0.0, damping, damping_threshold)
            # sigma / (sigma^2 + lambda^2): plain 1/sigma when undamped (eqs. 4, 5).
            inverse = np.zeros_like(sigma)
            inverse[keep] = sigma[keep] / (sigma[keep] ** 2 + lam**2)
            correction = _inverse_from_svd(L, U, Vt, inverse)
            if lam > 0.0:  # the projector always takes the undamped inverse
                inverse[keep] = sigma[keep] / (sigma[keep] ** 2)
                exact = _inverse_from_svd(L, U, Vt, inverse)
            else:
                exact = correction
            v = v + correction @ (xdot - J @ v)
            N = (np.eye(n) if N is None else N) - exact @ JN
        if record:
            steps.append(v.copy())
            projectors.append(np.eye(n) if N is None else N.copy())
            ranks.append(rank)
            dampings.append(lam)
    return PriorityResult(v, tuple(steps), tuple(projectors), tuple(ranks), tuple(dampings))


def _inverse_from_svd(L: np.ndarray | None, U: np.ndarray, Vt: np.ndarray, inverse: np.ndarray) -> np.ndarray:
    r""":math:`L V \Sigma^\# U^T` (as :func:`~vlink.solvers.pseudo_inverse.compute_pseudo_inverse` forms it)."""
    scaled = Vt.T * inverse
    return (scaled if L is None else L @ scaled) @ U.T


def _as_rows(name: str, J: Any, cols: int | None = None) -> np.ndarray:
    """``J`` as a finite 2-D array; a 1-D array is one row."""
    try:
        if np.ndim(J) == 1:
            J = np.reshape(np.asarray(J, dtype=float), (1, -1))
    except (TypeError, ValueError):
        pass  # as_matrix reports it
    return as_matrix(name, J, cols=cols)


def _check_levels(levels: Sequence[Level], n: int | None) -> int:
    """Check that ``levels`` are :class:`Level` objects of one size; return that size."""
    if isinstance(levels, Level) or not isinstance(levels, Sequence):
        raise InvalidInput("levels", type(levels).__name__, "a list of vlink.Level, highest priority first")
    sizes = set()
    for k, level in enumerate(levels):
        if not isinstance(level, Level):
            raise InvalidInput(f"levels[{k}]", type(level).__name__, "a vlink.Level")
        sizes.add(level.n)
    if n is not None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise InvalidInput("n", n, "a non-negative integer")
        sizes.add(int(n))
    if not sizes:
        raise InvalidInput("n", None, "the number of variables (n=...), needed for an empty stack")
    if len(sizes) > 1:
        shown = {k: level.n for k, level in enumerate(levels)}
        raise InvalidInput("levels", f"column counts {shown}" + ("" if n is None else f" and n={n}"), "one size")
    return sizes.pop()


class PrioritySolver:
    r"""Closed-form ``priority`` method on :class:`Level` stacks (equalities only).

    Args:
        weights: :math:`W` of eq. (5) (default ``None``: identity).
        damping: :math:`\lambda \ge 0` (default 0: Moore-Penrose).
        damping_threshold: :math:`\epsilon` of singular-value-dependent damping
            (default ``None``: constant ``damping``).
        rcond: Relative rank threshold (default :data:`~vlink.solvers.pseudo_inverse.RCOND`).
    """

    method = "priority"

    def __init__(
        self,
        weights: Any = None,
        damping: float = 0.0,
        damping_threshold: float | None = None,
        rcond: float = RCOND,
    ) -> None:
        self.weights = weights
        self.damping = as_float("damping", damping, nonnegative=True)
        self.damping_threshold = (
            None if damping_threshold is None else as_float("damping_threshold", damping_threshold, positive=True)
        )
        self.rcond = as_float("rcond", rcond, nonnegative=True)
        self._factor: tuple[Any, np.ndarray] | None = None

    def _weight_factor(self, weights: Any, size: int) -> np.ndarray | None:
        """:math:`L` of :math:`W = L L^T` (``None`` for :math:`W = I`), kept while ``W`` stays the same."""
        if weights is None:
            return None
        try:
            key = (size, np.asarray(weights, dtype=float).tobytes(), np.shape(weights))
        except (TypeError, ValueError):
            key = None
        if key is not None and self._factor is not None and self._factor[0] == key:
            return self._factor[1]
        L = weight_factor(weights, size)
        if key is not None:
            self._factor = (key, L)
        return L

    def solve(
        self,
        levels: Sequence[Level],
        *,
        n: int | None = None,
        bounds: Any = None,
        weights: Any = None,
    ) -> Solution:
        """Solve the stack; ``weights`` here overrides the constructor's.

        Args:
            levels: :class:`Level` list, highest priority first, equalities only.
            n: Number of variables, needed only for an empty stack (which gives zeros).
            bounds: Must be ``None``: the closed form cannot enforce bounds.
            weights: :math:`W`, overriding the constructor's if given.

        Returns:
            A :class:`Solution` with status ``"optimal"``.

        Raises:
            InvalidInput: a level with inequalities or bounds given (use ``"hqp"``), or
                malformed levels.
        """
        start = time.perf_counter()
        size = _check_levels(levels, n)
        for k, level in enumerate(levels):
            if level.n_in:
                raise InvalidInput(
                    f"levels[{k}]" + (f" ({level.name!r})" if level.name else ""),
                    f"a level with {level.n_in} inequality rows C x <= d",
                    "equality levels only for method 'priority'; use method='hqp' for inequalities",
                )
        if bounds is not None:
            raise InvalidInput("bounds", "given", "None for method 'priority'; use method='hqp' for bounds")
        # A Level's arrays are checked finite float arrays of `size` columns already.
        result = _recursion(
            [(level.A, level.b) for level in levels],
            size,
            self._weight_factor(self.weights if weights is None else weights, size),
            self.damping,
            self.damping_threshold,
            self.rcond,
            record=False,
        )
        x = result.x
        results = tuple(
            LevelResult(level.name, level.equality_residual(x), 0.0, np.zeros(0, dtype=int)) for level in levels
        )
        return Solution(
            x=x,
            status=Status.OPTIMAL,
            method=self.method,
            levels=results,
            solve_time=time.perf_counter() - start,
        )
