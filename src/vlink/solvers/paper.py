r"""The ``paper`` method: eqs. (4), (5), (12) and (20) exactly as printed.

With the closure :math:`J_t \dot\Phi = \dot X_t` (eq. 3), a joint-space motion
:math:`\xi` (Task 3 as eq. 6, :math:`G J_H^T F_H`) and Task 1's joint-space motion
:math:`\xi_2` (the descent of :math:`\Phi^T S \Phi`, eqs. 13-15):

.. math::

    N &= I - J_t^\# J_t \qquad \text{(eq. 4, with } J^\# = W J^T (J W J^T)^{-1}
        \text{, eq. 5)} \\
    \dot\Phi_{1d} &= J_t^\# \dot X_t + N N^\# (\xi - J_t^\# \dot X_t)
        \qquad \text{(eq. 12)} \\
    \dot\Phi_d &= \dot\Phi_{1d} + J_1 (I - J_1^\# J_1)\, \xi_2,\quad J_1 = N
        \qquad \text{(eq. 20)}

**Erratum.** For any matrix :math:`A` and any generalized inverse with
:math:`A A^\# A = A`, :math:`A (I - A^\# A) = A - A A^\# A = 0`. So the term of
eq. (20) that carries Task 1 is identically zero: as printed, eq. (20) gives
:math:`\dot\Phi_d = \dot\Phi_{1d}` and Task 1 has no effect. (And Task 3 as written
in eq. 6 is a desired motion in the full space, which consumes every free
direction.) The ``priority`` method is the law the paper's text intends. vlink keeps
``paper`` as printed so that this can be seen and measured; the tests show
:math:`J_1 (I - J_1^\# J_1) = 0` to machine precision and eq. (20) = eq. (12).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from vlink.compiled import interruptible
from vlink.exceptions import InvalidInput
from vlink.solvers.levels import Level, identity_rows
from vlink.solvers.solution import LevelResult, Solution, Status
from vlink.solvers.solver import fixed_variables_level, register_solver
from vlink.solvers.pseudo_inverse import RCOND, check_rcond, pseudo_inverse_unchecked, weight_factor
from vlink.solvers.scaling import beyond_the_doubles, exponent, largest, scaled, scaled_number, unscaled_answer
from vlink.validation import as_float, as_matrix, as_vector


class PaperResult(NamedTuple):
    r"""The intermediate values of the paper's law.

    Attributes:
        x: :math:`\dot\Phi_d` of eq. (20).
        x_eq12: :math:`\dot\Phi_{1d}` of eq. (12).
        J_t_pinv: :math:`J_t^\#` (eq. 5, damped if asked).
        N: :math:`N = I - J_t^\# J_t` (eq. 4, undamped).
        task1_term: :math:`J_1 (I - J_1^\# J_1) \xi_2` of eq. (20): zero up to round-off.
        rank: Rank kept of :math:`J_t`.
    """

    x: np.ndarray
    x_eq12: np.ndarray
    J_t_pinv: np.ndarray
    N: np.ndarray
    task1_term: np.ndarray
    rank: int


def paper_law(
    J_t: Any,
    xdot_t: Any,
    xi: Any = None,
    xi_2: Any = None,
    *,
    weights: Any = None,
    damping: float = 0.0,
    damping_threshold: float | None = None,
    rcond: float = RCOND,
) -> PaperResult:
    r"""Eqs. (4), (5), (12), (20) as printed (see the module docstring).

    Args:
        J_t: Closure Jacobian, shape ``(m, n)`` (eq. 3; several links stacked).
        xdot_t: Target velocity :math:`\dot X_t`, shape ``(m,)``, [m/s].
        xi: Task 3's joint-space motion :math:`\xi` of eq. (12), shape ``(n,)``;
            default zeros.
        xi_2: Task 1's joint-space motion :math:`\xi_2` of eq. (20), shape ``(n,)``;
            default zeros.
        weights: :math:`W` of eq. (5) (default identity).
        damping: :math:`\lambda \ge 0` on :math:`J_t^\#` near singularities (default 0).
        damping_threshold: :math:`\epsilon` of singular-value-dependent damping.
        rcond: Relative rank threshold.

    Returns:
        A :class:`PaperResult`.
    """
    J_t = as_matrix("J_t", J_t)
    m, n = J_t.shape
    xdot_t = as_vector("xdot_t", xdot_t, m)
    xi = np.zeros(n) if xi is None else as_vector("xi", xi, n)
    xi_2 = np.zeros(n) if xi_2 is None else as_vector("xi_2", xi_2, n)
    damping = as_float("damping", damping, nonnegative=True)
    rcond = check_rcond(rcond, damping)
    if damping_threshold is not None:
        damping_threshold = as_float("damping_threshold", damping_threshold, positive=True)
    return paper_law_unchecked(J_t, xdot_t, xi, xi_2, weight_factor(weights, n), damping, damping_threshold, rcond,
                               unweighted=weights is None)


@interruptible
def paper_law_unchecked(
    J_t: np.ndarray,
    xdot_t: np.ndarray,
    xi: np.ndarray,
    xi_2: np.ndarray,
    L: np.ndarray,
    damping: float,
    damping_threshold: float | None,
    rcond: float,
    unweighted: bool = False,
) -> PaperResult:
    """:func:`paper_law` on arguments the caller has checked (finite arrays of agreeing
    shapes, ``L`` from :func:`weight_factor`): the per-step path of
    :class:`PaperSolver`, which builds them itself and keeps ``L``. ``unweighted``:
    ``L`` is the identity (``W = I``, no weights given).

    Unweighted (the common case) it is one compiled kernel, SVD included
    (:mod:`vlink.solvers.paper_kernels`, imported at the first such step); weighted, or
    with an empty closure, the numpy formulas of :func:`paper_law_numpy`."""
    m, n = J_t.shape
    if not unweighted or not m or not n:
        return paper_law_numpy(J_t, xdot_t, xi, xi_2, L, damping, damping_threshold, rcond, unweighted)
    # Imported here, not with the module: it imports numba (vlink.compiled), which `import
    # vlink` must not pay for; after the first step this is a dictionary look-up.
    from vlink.solvers import paper_kernels

    # No threshold: constant damping (the kernel takes a flag and a number, not an Optional).
    adaptive, threshold = (False, 1.0) if damping_threshold is None else (True, damping_threshold)
    x, x_12, J_t_pinv, N, task1_term, rank, power, finite = paper_kernels.paper_solve(
        J_t, xdot_t, xi, xi_2, damping, adaptive, threshold, rcond)
    if not finite:  # xdot_t / s ~ x beyond the doubles (the numpy path's error, its words)
        raise beyond_the_doubles("levels", f"a closure of largest entry 2^{power} asking xdot_t/J_t of "
                                 f"2^{exponent(largest(xdot_t)) - power}")
    return PaperResult(x, x_12, J_t_pinv, N, task1_term, rank)


def paper_law_numpy(
    J_t: np.ndarray,
    xdot_t: np.ndarray,
    xi: np.ndarray,
    xi_2: np.ndarray,
    L: np.ndarray,
    damping: float,
    damping_threshold: float | None,
    rcond: float,
    unweighted: bool = False,
) -> PaperResult:
    """:func:`paper_law_unchecked` in numpy: the weighted law's path, and the reference the
    compiled unweighted path is tested against (the same formulas; products to round-off)."""
    n = J_t.shape[1]
    # The closure divided by s = 2^p, its largest entry's power of two (module
    # vlink.solvers.scaling): (J_t/s)^# (xdot_t/s) = J_t^# xdot_t and (J_t/s)^# (J_t/s)
    # = J_t^# J_t, so eqs. (4), (12) are unchanged, while the SVD sees entries near 1
    # and J_t^# xdot_t is formed without J_t^# itself (which may exceed the doubles
    # when J_t is near 1e-300 even where the answer does not). lambda and epsilon are
    # in J_t's units: divided by s too. J_t in [1, 2) is left as it is, bit for bit.
    power = exponent(largest(J_t))
    J_s, xdot_s = scaled(J_t, -power), scaled(xdot_t, -power)
    if not np.isfinite(xdot_s).all():  # xdot_t / s ~ x beyond the doubles
        raise beyond_the_doubles("levels", f"a closure of largest entry 2^{power} asking xdot_t/J_t of "
                                 f"2^{exponent(largest(xdot_t)) - power}")
    damping = scaled_number(damping, -power)
    damping_threshold = None if damping_threshold is None else scaled_number(damping_threshold, -power)
    inverse = pseudo_inverse_unchecked(J_s, L, damping, damping_threshold, rcond, None)
    exact = inverse.matrix if inverse.damping == 0.0 else pseudo_inverse_unchecked(J_s, L, 0.0, None, rcond, None).matrix
    N = identity_rows(n) - exact @ J_s  # eq. (4)
    if unweighted:
        # W = I: N = I - J^+ J is the orthogonal projector onto J's null space, so
        # N^+ = N (symmetric, idempotent), without an SVD. The weighted N is an oblique
        # projector, whose W-inverse is not N.
        N_pinv = N
    else:
        # The rank of N L is decided against ||L||, the scale N L has whenever N is not 0,
        # not against N L's own largest singular value: when J_t has full column rank N is
        # round-off alone, and inverting it against its own size would amplify that noise.
        N_pinv = pseudo_inverse_unchecked(N, L, 0.0, None, rcond, float(np.linalg.norm(L, 2))).matrix
    particular = inverse.matrix @ xdot_s
    with np.errstate(over="ignore"):
        # Reported only (an entry beyond the doubles shows as inf; x never needs it).
        J_t_pinv = scaled(inverse.matrix, -power)
    x_12 = particular + N @ N_pinv @ (xi - particular)  # eq. (12)
    # Eqs. (16)-(19): J_1 = N, so J_1^# is N^#, already computed (the same SVD of
    # the same matrix: bit for bit what a second call would give).
    J_1, J_1_pinv = N, N_pinv
    task1_term = J_1 @ (identity_rows(n) - J_1_pinv @ J_1) @ xi_2  # eq. (20): identically 0 (erratum)
    return PaperResult(x_12 + task1_term, x_12, J_t_pinv, N, task1_term, inverse.rank)


class PaperSolver:
    r"""The ``paper`` method as a :class:`~vlink.solvers.solver.Solver`.

    It solves three levels, as a task stack's :meth:`~vlink.TaskStack.paper_levels`
    gives them: the closure :math:`J_t \dot\Phi = \dot X_t`, then
    :math:`I \dot\Phi = \xi` (eq. 12) and :math:`I \dot\Phi = \xi_2` (eq. 20).
    :math:`W`'s factor is computed once and kept while the size stays the same.

    Args:
        weights: :math:`W` of eq. (5) (default identity).
        damping: :math:`\lambda \ge 0` on :math:`J_t^\#` (default 0).
        damping_threshold: :math:`\epsilon` of singular-value-dependent damping.
        rcond: Relative rank threshold.
    """

    method = "paper"
    uses_bounds = False
    # As printed: the paper's law lets the bearing drift (the erratum of eq. 20), and vlink
    # shows it; only the robot's joint limits are saturated.
    keeps_field_of_view = False

    def __init__(self, weights: Any = None, damping: float = 0.0, damping_threshold: float | None = None,
                 rcond: float = RCOND) -> None:
        self.weights = weights
        self.damping = as_float("damping", damping, nonnegative=True)
        self.damping_threshold = (
            None if damping_threshold is None else as_float("damping_threshold", damping_threshold, positive=True)
        )
        self.rcond = check_rcond(rcond, self.damping)
        self._factor: tuple[int, np.ndarray] | None = None
        self.last: PaperResult | None = None
        if weights is None:
            self._warm_up()

    def _warm_up(self) -> None:
        """Compile (or load from numba's cache) the unweighted law's kernels now, not in the first
        control step (a first compile takes seconds): a small stack made as the task stack makes
        its levels (read-only arrays, the kernels' types in a run)."""
        size = 3
        levels = [Level(A=np.eye(2, size), b=np.ones(2)), Level(A=identity_rows(size), b=np.zeros(size)),
                  Level(A=identity_rows(size), b=np.zeros(size))]
        self.solve(levels)
        self.last = None

    def reset(self) -> None:
        self._factor = None
        self.last = None

    def check_stack(self, stack: Any) -> None:
        stack.check_equalities_only(self.method)
        stack.check_paper()

    def assemble(self, stack: Any, state: Any, dt: float) -> list[Level]:
        return list(stack.paper_levels(state))

    def saturated(self, levels: Sequence[Level], indices: Sequence[int], values: Sequence[float]) -> list[Level]:
        r"""The saturated joints join the closure rows of eq. (3): eq. (12) then takes the
        stacked primary task, so :math:`\xi` and :math:`\xi_2` act in the null space of both."""
        closure = levels[0]
        fixed = fixed_variables_level(indices, values, closure.n)
        primary = Level.from_trusted(np.vstack([closure.A, fixed.A]), np.concatenate([closure.b, fixed.b]),
                                     name=closure.name)
        return [primary, *levels[1:]]

    def solve(self, levels: Sequence[Level], *, bounds: Any = None, n: int | None = None) -> Solution:
        start = time.perf_counter()
        if bounds is not None:
            raise InvalidInput("bounds", "hard bounds", "none for method 'paper' (use method='hqp')")
        if len(levels) not in (2, 3) or any(not isinstance(level, Level) for level in levels):
            raise InvalidInput("levels", len(levels), "the paper law's levels: closure, xi (eq. 12)[, xi_2 (eq. 20)]")
        closure, motion = levels[0], levels[1]
        size = closure.n
        identity = identity_rows(size)
        for level in levels[1:]:
            # The task stack's levels share the one read-only identity: no comparison needed.
            if level.A is not identity and (level.A.shape != (size, size) or not np.array_equal(level.A, identity)) \
                    or level.n_in:
                raise InvalidInput(f"level {level.name!r}", "a general level",
                                   "I x = xi: a joint-space motion (eqs. 12, 20)")
        xi_2 = levels[2].b if len(levels) == 3 else np.zeros(size)
        if self._factor is None or self._factor[0] != size:
            self._factor = (size, weight_factor(self.weights, size))
        result = paper_law_unchecked(closure.A, closure.b, motion.b, xi_2, self._factor[1], self.damping,
                                     self.damping_threshold, self.rcond, unweighted=self.weights is None)
        self.last = result
        x = unscaled_answer(result.x, 0)  # finite, or the typed error of an answer beyond the doubles
        results = LevelResult.deferred_equalities(levels, x)
        return Solution.of_solver(x, Status.OPTIMAL, self.method, results, time.perf_counter() - start)


def _make_paper(weights: Any = None, damping: float = 0.0, damping_threshold: float | None = None,
                rcond: float = RCOND, **unused: Any) -> PaperSolver:
    return PaperSolver(weights=weights, damping=damping, damping_threshold=damping_threshold, rcond=rcond)


register_solver("paper", _make_paper)
