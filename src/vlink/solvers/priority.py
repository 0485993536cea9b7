r"""The recursive task-priority law (Nakamura 1987; Siciliano & Slotine 1991).

docs/design.md section 2, method ``priority``. Each level gives :math:`(J_k, \dot x_k)`;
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
:math:`\|J_k L\|` (docs/design.md section 3), so a level that lies in the span of higher
ones adds nothing. Damping (damped least squares, optionally singular-value
dependent) applies to the task correction only; the projector :math:`N_k` always uses
the undamped inverse, so damping never lets a lower level disturb a higher one.
Continuous transitions (rows of activation :math:`0 < h < 1`, Mansard, Remazeilles &
Chaumette 2009) take the activation-weighted sum over active sets of
:mod:`vlink.solvers.priority_blend`; a level is solved by
:func:`vlink.solvers.priority_level.plain_level`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from vlink.exceptions import InvalidInput
from vlink.solvers.levels import Level, check_levels, fully_active
from vlink.solvers.priority_blend import MAX_BLENDING_ROWS, blended_recursion  # noqa: F401 - MAX_BLENDING_ROWS: the law's cap
from vlink.solvers.priority_level import PriorityResult, plain_level
from vlink.solvers.solution import LevelResult, Solution, Status
from vlink.solvers.solver import fixed_variables_level, register_solver
from vlink.solvers.pseudo_inverse import RCOND, check_rcond, weight_factor
from vlink.solvers.scaling import unscaled_answer
from vlink.validation import as_float, as_matrix, as_vector


def recursive_priority(
    tasks: Sequence[tuple[Any, Any]],
    n: int | None = None,
    *,
    weights: Any = None,
    damping: float = 0.0,
    damping_threshold: float | None = None,
    rcond: float = RCOND,
    activations: Sequence[Any] | None = None,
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
        activations: Per level the row activations :math:`h \in [0, 1]^{m_k}` (or
            ``None`` for all ones), for continuous transitions (:mod:`vlink.solvers.priority_blend`);
            default ``None``: every row fully active.

    Returns:
        A :class:`PriorityResult`. An empty stack gives the zero vector (and no steps).

    Raises:
        InvalidInput: shapes that disagree, NaN/inf, bad weights, damping or
            activations.
    """
    if n is None:
        if not tasks:
            raise InvalidInput("n", None, "the number of variables, needed for an empty stack")
        n = _as_rows("tasks[0].J", tasks[0][0]).shape[1]
    L = None if weights is None else weight_factor(weights, n)  # None: W = I
    damping = as_float("damping", damping, nonnegative=True)
    rcond = check_rcond(rcond, damping)
    if damping_threshold is not None:
        damping_threshold = as_float("damping_threshold", damping_threshold, positive=True)
    checked = []
    for k, (J, xdot) in enumerate(tasks):
        J = _as_rows(f"tasks[{k}].J", J, n)
        checked.append((J, as_vector(f"tasks[{k}].xdot", xdot, J.shape[0])))
    if activations is not None:
        if len(activations) != len(checked):
            raise InvalidInput("activations", f"{len(activations)} entries", f"one per task ({len(checked)})")
        activations = [
            Level(A=J, b=xdot, activation=h, name=f"tasks[{k}]").activation
            for k, ((J, xdot), h) in enumerate(zip(checked, activations))
        ]
    return _recursion(checked, n, L, damping, damping_threshold, rcond, record=True, activations=activations)


def _recursion(
    tasks: Sequence[tuple[np.ndarray, np.ndarray]],
    n: int,
    L: np.ndarray | None,
    damping: float,
    damping_threshold: float | None,
    rcond: float,
    record: bool,
    activations: Sequence[np.ndarray | None] | None = None,
) -> PriorityResult:
    r"""The recursion on checked arrays (finite float ``J_k`` of ``n`` columns, ``xdot_k``).

    ``L`` is the weight factor (``None``: :math:`W = I`, where multiplying by
    :math:`L = I` would change nothing). Each level takes one batched SVD of
    :math:`J_k L` (for its own scale, docs/design.md section 3) and :math:`J_k N_{k-1} L`
    (for the inverse), both the same shape: one call instead of two. The damped and
    the exact inverse come from the same SVD. Without ``record`` only the command is
    kept (no copies of every :math:`v_k` and :math:`N_k`, and no :math:`N_K` of the
    last level with rows, which no level reads). ``activations``: per level
    ``None`` or checked :math:`h`: binary activations drop the rows with
    :math:`h = 0` (all ones is the plain step, bit for bit); any :math:`0 < h < 1`
    sends the stack to :func:`blended_recursion`.
    """
    if n == 0:  # no variables: x = [] is the only point, whatever the levels' (zero-column) rows ask
        none = np.zeros(0)
        count = len(tasks) if record else 0
        return PriorityResult(none, (none,) * count, (np.eye(0),) * count, (0,) * count, (0.0,) * count)
    if L is None and not record:  # W = I, the command alone: one compiled call (vlink.solvers.priority_kernels)
        from vlink.solvers.priority_kernels import compiled_recursion

        x = compiled_recursion(list(tasks), n, damping, damping_threshold, rcond,
                               None if activations is None else list(activations))
        return PriorityResult(x, (), (), (), ())
    if activations is not None and not all(h is None or ((h == 0.0) | (h == 1.0)).all() for h in activations):
        return blended_recursion(tasks, n, L, damping, damping_threshold, rcond, record, activations)
    v = np.zeros(n)
    N: np.ndarray | None = None  # N_0 = I, not formed until a level needs J N
    steps: list[np.ndarray] = []
    projectors: list[np.ndarray] = []
    ranks: list[int] = []
    dampings: list[float] = []
    # Without record the last level with rows needs no projector (no level below reads it).
    last = -1 if record else max((k for k, (J, _) in enumerate(tasks) if J.shape[0]), default=-1)
    for index, (J, xdot) in enumerate(tasks):
        h = None if activations is None else activations[index]
        if h is not None and not np.all(h == 1.0):  # binary: the rows with h = 0 are not there
            J, xdot = J[h == 1.0], xdot[h == 1.0]
        v, N, rank, lam = plain_level(J, xdot, v, N, n, L, damping, damping_threshold, rcond, index != last)
        if record:
            steps.append(v.copy())
            projectors.append(np.eye(n) if N is None else N.copy())
            ranks.append(rank)
            dampings.append(lam)
    return PriorityResult(v, tuple(steps), tuple(projectors), tuple(ranks), tuple(dampings))


def _as_rows(name: str, J: Any, cols: int | None = None) -> np.ndarray:
    """``J`` as a finite 2-D array; a 1-D array is one row."""
    try:
        if np.ndim(J) == 1:
            J = np.reshape(np.asarray(J, dtype=float), (1, -1))
    except (TypeError, ValueError):
        pass  # as_matrix reports it
    return as_matrix(name, J, cols=cols)


class PrioritySolver:
    r"""Closed-form ``priority`` method on :class:`Level` stacks (equalities only).

    Args:
        weights: :math:`W` of eq. (5) (default ``None``: identity).
        damping: :math:`\lambda \ge 0` (default 0: Moore-Penrose).
        damping_threshold: :math:`\epsilon` of singular-value-dependent damping
            (default ``None``: constant ``damping``).
        rcond: Relative rank threshold (default :data:`~vlink.solvers.pseudo_inverse.RCOND`),
            in [1e-14, 1), or 0 with ``damping > 0``
            (:func:`~vlink.solvers.pseudo_inverse.check_rcond`).

    Each level is solved divided by the power of two of its largest entry (see
    :func:`vlink.solvers.priority_level.plain_level`), so the law's answer does not
    depend on the levels' scale.

    Raises:
        InvalidInput: ``damping``, ``damping_threshold`` or ``rcond`` out of range.
    """

    method = "priority"
    uses_bounds = False
    keeps_field_of_view = True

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
        self.rcond = check_rcond(rcond, self.damping)
        self._factor: tuple[Any, np.ndarray] | None = None
        from vlink.solvers.priority_kernels import warm_up

        warm_up()  # the compiled recursion, ready before the first step (vlink.compiled)

    def reset(self) -> None:
        """Nothing is kept between calls (the law is closed-form)."""

    def check_stack(self, stack: Any) -> None:
        """A task stack's inequality-only tasks cannot be solved by this law."""
        stack.check_equalities_only(self.method)

    def assemble(self, stack: Any, state: Any, dt: float) -> list[Level]:
        """One equality level per priority group (tasks with both forms give their equality)."""
        return list(stack.build(state, dt, inequalities=False))

    def saturated(self, levels: Sequence[Level], indices: Sequence[int], values: Sequence[float]) -> list[Level]:
        """The saturated joints as a first level: every task below it is solved in its null space."""
        n = levels[0].n if levels else len(values)
        return [fixed_variables_level(indices, values, n), *levels]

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
            InvalidInput: a level with inequalities or bounds given (use ``"hqp"``),
                malformed levels, or levels whose answer exceeds the doubles (the
                closed form is exact up to round-off at any scale, so "optimal" is
                only ever given with a finite answer).
        """
        start = time.perf_counter()
        size = check_levels(levels, n)
        for k, level in enumerate(levels):
            if level.n_in:
                raise InvalidInput(
                    f"levels[{k}]" + (f" ({level.name!r})" if level.name else ""),
                    f"a level with {level.n_in} inequality rows C x <= d",
                    "equality levels only for method 'priority'; use method='hqp' for inequalities",
                )
        if bounds is not None:
            raise InvalidInput("bounds", "given", "None for method 'priority'; use method='hqp' for bounds")
        # A fully active level is given as None (the same law: every row in every active set).
        # (A Level's activations lie in [0, 1]: all ones is a least value of 1, one reduction.)
        given: list[np.ndarray | None] = [None if fully_active(h) else h
                                          for h in (level.activation for level in levels)]
        activations = None if all(h is None for h in given) else given
        # A Level's arrays are checked finite float arrays of `size` columns already.
        result = _recursion(
            [(level.A, level.b) for level in levels],
            size,
            self._weight_factor(self.weights if weights is None else weights, size),
            self.damping,
            self.damping_threshold,
            self.rcond,
            record=False,
            activations=activations,
        )
        x = unscaled_answer(result.x, 0)  # finite, or the typed error of an answer beyond the doubles
        results = LevelResult.deferred_equalities(levels, x)
        return Solution.of_solver(x, Status.OPTIMAL, self.method, results, time.perf_counter() - start)


def _make_priority(weights: Any = None, damping: float = 0.0, damping_threshold: float | None = None,
                   rcond: float = RCOND, **unused: Any) -> PrioritySolver:
    return PrioritySolver(weights=weights, damping=damping, damping_threshold=damping_threshold, rcond=rcond)


register_solver("priority", _make_priority)
