r"""Lexicographic hierarchical QP (docs/design.md section 3), method ``hqp``.

Level :math:`k` solves

.. math::

    \min_{x, w_k} \|A_k x - b_k\|^2 + \|w_k\|^2 \quad\text{s.t.}\quad
    C_k x \le d_k + w_k,\ \ l \le x \le u,\ \ \text{every higher level kept at its optimum},

and after the user's levels one more level makes the answer unique: the weighted
minimum norm :math:`x^T W^{-1} x` (the QP counterpart of eq. 5).

How the higher optima are kept, and why each QP stays small and well conditioned:

- Equalities: the optimal :math:`A_j x` is unique, so it is kept by the null-space
  parametrization :math:`x = x_{k-1} + Z_{k-1} z`, with :math:`Z` an orthonormal basis
  of the directions that none of the higher equalities sees. :math:`Z` comes from the
  SVD of :math:`A_k Z_{k-1}`, whose rank is decided against the level's own
  :math:`\|A_k\|`: a level in the span of higher ones adds nothing, and duplicate or
  conflicting rows cannot make a level infeasible.
- Inequalities: the optimal slack :math:`w_j^*` is unique too, so higher rows stay as
  constraints :math:`C_j x \le d_j + w_j^*`.
- In the SVD basis the equality part of the Hessian is diagonal, and the hard rows
  are relaxed just enough that :math:`z = 0` is feasible, so every QP is feasible.
- A QP backend (ProxSuite unless another is named; method ``hqp``'s default backend in a
  control loop is DAQP's hierarchy, :mod:`vlink.solvers.daqp_hierarchy`, with this cascade
  as its fallback) finds the active set; the level is then
  *polished*: re-solved in closed form as a least-squares problem with the active
  rows as equalities, which gives near machine precision where the interior-point or
  augmented-Lagrangian iterate would stop at its tolerance. If the polished point is
  not feasible (a wrong guess of the active set) the backend's iterate is kept.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from vlink.exceptions import InfeasibleProblem, InvalidInput, SolverError
from vlink.solvers.backends import DEFAULT_BACKEND, QPBackend, make_backend
from vlink.solvers.bounds import FEASIBILITY_TOL, check_bounds
from vlink.solvers.level_qp import LevelOutcome, meets_hard_rows, solve_level_qp
from vlink.solvers.levels import Level, StackedLevels, check_levels, identity_rows
from vlink.solvers.solution import DeferredLevels, Solution, Status
from vlink.solvers.solver import fixed_variables_level, register_solver
from vlink.solvers.pseudo_inverse import RCOND, check_rcond, weight_factor
from vlink.solvers.scaling import (
    level_exponent,
    normalized_level,
    normalized_stack,
    unscaled_answer,
)
from vlink.validation import as_float
from vlink.vocabulary import DEFAULT_HQP_BACKEND

# vlink.solvers.report_kernels' verdicts (that module imports numba: it is imported with the compiled prepare).
_INFEASIBLE, _UNDECIDED = 1, 2

# The backend name of DAQP's native hierarchical solver (vlink.solvers.daqp_hierarchy),
# not a per-level QP backend: make_solver("hqp", backend="daqp") builds that solver.
# (HierarchicalQP("daqp") would be the cascade on qpsolvers' DAQP, level by level.)
DAQP_HIERARCHY = "daqp"


# _reported's mask of the levels to test when every level was solved, per level count (the kernel only
# reads it; writable, the one array type its compiled version takes).
_ALL_CHECKED: dict[int, np.ndarray] = {}


class PreparedStack(NamedTuple):
    """A stack checked and scale-normalized for ``hqp`` (:meth:`HierarchicalQP.prepare`).

    Attributes:
        size: Number of variables.
        levels: The caller's levels.
        normalized: The levels divided by their scales (:mod:`vlink.solvers.scaling`): a list, or for
            a stack the compiled path prepared, a :class:`~vlink.solvers.scaling.NormalizedViews` that
            makes them when first read.
        stack: ``normalized`` and the minimum-norm level last (likewise).
        lower: Lower bounds of ``y = x / 2^variable`` (crossed bounds at their midpoints).
        upper: Upper bounds of ``y``.
        variable: The exponent of the size of ``x``: ``x = 2^variable y``.
        status: ``"bounds_infeasible"`` when bounds were crossed, else ``"optimal"``.
        bounds: The caller's bounds, as given.
        given_lower: The caller's lower bounds, checked (``-inf`` for none), unscaled.
        given_upper: The caller's upper bounds, checked (``+inf`` for none), unscaled.
        finite_lower: ``isfinite(lower)``.
        finite_upper: ``isfinite(upper)``.
        lower_scale: ``1 + |lower|`` where finite, else 1 (the scale of the tests at the bounds).
        upper_scale: ``1 + |upper|`` where finite, else 1.
        rows: Every normalized level's matrices stacked in priority order (each level: ``A``,
            then ``C``), read-only, the normalized levels' arrays views of it; or ``None``
            (:class:`vlink.solvers.scaling.NormalizedStack`).
        rhs: Their right-hand sides likewise (``b``, then ``d``), or ``None``.
        plan: Where each level's rows sit in ``rows`` (:func:`vlink.solvers.scaling.stack_plan`), when the
            stack was prepared by the compiled path (:mod:`vlink.solvers.scaling_kernels`), else ``None``:
            :meth:`HierarchicalQP.finish` then reports the answer in one compiled call too.
    """

    size: int
    levels: list[Level]
    normalized: Sequence[Level]
    stack: Sequence[Level]
    lower: np.ndarray
    upper: np.ndarray
    variable: int
    status: Status
    bounds: Any
    given_lower: np.ndarray
    given_upper: np.ndarray
    finite_lower: np.ndarray
    finite_upper: np.ndarray
    lower_scale: np.ndarray
    upper_scale: np.ndarray
    rows: np.ndarray | None = None
    rhs: np.ndarray | None = None
    plan: Any = None


class HierarchicalQP:
    r"""Stateful lexicographic QP solver, warm-started across calls.

    Keep one per control loop: it holds one backend object per level (for ProxSuite a
    ``proxqp.dense.QP``) and reuses it, warm-started from its last result, whenever
    that level's QP has the same size as in the previous call.

    Args:
        backend: ``"proxsuite"`` (default, ``proxsuite.proxqp.dense``) or any installed
            qpsolvers backend name, e.g. ``"quadprog"``.
        weights: :math:`W` of the last, minimum-norm level :math:`x^T W^{-1} x`: ``None``
            (identity), ``n`` positive numbers (diagonal) or an SPD matrix.
        strict: Raise instead of returning a degraded answer with a status: an
            :class:`~vlink.InfeasibleProblem` for ``"bounds_infeasible"`` and
            ``"level_infeasible"``, a :class:`~vlink.SolverError` for ``"max_iter"`` and
            ``"solver_failed"``. Default ``False``.
        rcond: Relative rank threshold of each level's equalities against its own
            :math:`\|A_k\|` (default :data:`~vlink.solvers.pseudo_inverse.RCOND`), in
            [1e-14, 1) (:func:`~vlink.solvers.pseudo_inverse.check_rcond`).
        tolerance: Inequality violation above which a level is infeasible, relative
            to the level's scale (default :data:`FEASIBILITY_TOL`): every level is
            solved divided by the power of two of its largest matrix entry, and
            :math:`x` by the size the stack asks of it (:mod:`vlink.solvers.scaling`),
            and this, like every tolerance of the solve, applies there.
        backend_options: Options for the backend (see :func:`~vlink.solvers.backends.make_backend`),
            e.g. ``{"compute_timings": True}`` for ProxSuite's own run time in
            :attr:`vlink.Solution.backend_time`. Settable later (``hqp.backend_options
            = {...}``): the backends are then rebuilt, so the next solve starts cold.

    Raises:
        BackendNotFound: unknown or missing backend.
    """

    method = "hqp"
    uses_bounds = True
    keeps_field_of_view = True  # as hard bounds (Controller.bounds)

    def __init__(
        self,
        backend: str = DEFAULT_BACKEND,
        *,
        weights: Any = None,
        strict: bool = False,
        rcond: float = RCOND,
        tolerance: float = FEASIBILITY_TOL,
        backend_options: dict[str, Any] | None = None,
    ) -> None:
        make_backend(backend, backend_options)  # fail now on a bad name
        self.backend = backend
        self._backend_options = backend_options
        self.weights = weights
        if not isinstance(strict, bool):
            raise InvalidInput("strict", strict, "True or False")
        self.strict = strict
        self.rcond = check_rcond(rcond)
        self.tolerance = as_float("tolerance", tolerance, positive=True)
        self._backends: list[QPBackend] = []
        self._minimum_norm: tuple[Any, Level] | None = None
        # sigma_max of the minimum-norm level's A (a constant of the cached level: its
        # rank test needs it every solve); keyed by the level object.
        self._minimum_norm_scale: tuple[Level, float] | None = None
        # prepare's compiled form (vlink.solvers.scaling_kernels.prepared_stack), after
        # compile_prepare() (backend "daqp" asks for it); the cascade on its own runs no kernel.
        self._compiled_prepare: Any = None
        self._report: Any = None  # vlink.solvers.report_kernels, with the compiled prepare

    @property
    def backend_options(self) -> dict[str, Any] | None:
        """The backend's options (see :func:`~vlink.solvers.backends.make_backend`); settable."""
        return self._backend_options

    @backend_options.setter
    def backend_options(self, options: dict[str, Any] | None) -> None:
        if options is not None and not isinstance(options, dict):
            raise InvalidInput("backend_options", options, "a dict of the backend's keyword options, or None")
        try:
            make_backend(self.backend, options)  # fail now on an option the backend does not take
        except TypeError as error:
            raise InvalidInput("backend_options", options, f"the keyword options of backend {self.backend!r}",
                               str(error)) from error
        self._backend_options = options
        self._backends = []  # built again with the new options (a cold start)

    def check_stack(self, stack: Any) -> None:
        """Every task form is allowed: equalities, inequalities, both."""

    def assemble(self, stack: Any, state: Any, dt: float) -> list[Level]:
        """One level per priority group; tasks with an inequality form give it (the stack's
        :class:`~vlink.solvers.levels.StackedLevels` as it is: :meth:`prepare` reads its rows)."""
        levels = stack.build(state, dt, inequalities=True)
        return levels if type(levels) is StackedLevels else list(levels)

    def saturated(self, levels: Sequence[Level], indices: Sequence[int], values: Sequence[float]) -> list[Level]:
        """The saturated joints as a first level (hqp keeps limits as hard bounds and needs none of this)."""
        n = levels[0].n if levels else len(values)
        return [fixed_variables_level(indices, values, n), *levels]

    def reset(self) -> None:
        """Forget the warm-start state (the next solve starts cold)."""
        self._backends = []

    def _minimum_norm_level(self, weights: Any, size: int) -> Level:
        r"""The last level, :math:`x^T W^{-1} x = \|L^{-1} x\|^2`; kept while ``W`` and ``n`` stay the same."""
        key = (size, None if weights is None else _weights_key(weights))
        cached = self._minimum_norm
        if cached is not None and cached[0] == key:
            return cached[1]
        L = weight_factor(weights, size)
        level = Level(A=np.linalg.solve(L, identity_rows(size)), b=np.zeros(size), name="minimum norm")
        level = normalized_level(level, level_exponent(level), 0)  # W's scale does not change the minimizer
        if key[1] is not False:
            self._minimum_norm = (key, level)
            # Its ||A||_2, as the rank test would compute it every solve (_rank).
            values = np.linalg.svd(level.A, compute_uv=False)
            self._minimum_norm_scale = (level, float(values[0]) if values.size else 0.0)  # 0: no variables
        return level

    def compile_prepare(self) -> None:
        """Have :meth:`prepare` run as one compiled call from now on (:mod:`vlink.solvers.scaling_kernels`:
        the same prepared stack bit for bit), compiled or loaded from numba's cache here."""
        from vlink.solvers import report_kernels, scaling_kernels

        scaling_kernels.warm_up()
        report_kernels.warm_up()
        self._compiled_prepare = scaling_kernels.prepared_stack
        self._report = report_kernels

    def _backend(self, k: int) -> QPBackend:
        while len(self._backends) <= k:
            self._backends.append(make_backend(self.backend, self._backend_options))
        return self._backends[k]

    def solve(
        self,
        levels: Sequence[Level],
        *,
        bounds: Any = None,
        weights: Any = None,
        n: int | None = None,
        strict: bool | None = None,
    ) -> Solution:
        r"""Solve a stack, highest priority first.

        Args:
            levels: :class:`Level` list.
            bounds: Hard bounds ``(lower, upper)`` met at every level, vectors of length
                ``n`` (``+-inf`` or ``None`` for none); ``None`` for no bounds.
            weights: :math:`W`, overriding the constructor's if given.
            n: Number of variables, needed only for an empty stack.
            strict: Overrides the constructor's ``strict`` if given.

        Returns:
            A :class:`Solution` (``solution.x`` is always finite and within feasible
            bounds). An empty stack gives the point of least :math:`x^T W^{-1} x` in
            the bounds (zero without bounds).

        Raises:
            InvalidInput: malformed levels, bounds or weights.
            InfeasibleProblem: in strict mode, for infeasible bounds or levels.
            SolverError: in strict mode, when a backend failed or hit its limit.
        """
        start = time.perf_counter()
        solution = self.solve_prepared(self.prepare(levels, bounds=bounds, weights=weights, n=n), start=start)
        if self.strict if strict is None else strict:
            raise_for_status(solution)
        return solution

    def solve_prepared(self, prepared: PreparedStack, *, start: float) -> Solution:
        """:meth:`solve` of a stack :meth:`prepare` made (not strict: no raise); ``start`` its ``perf_counter``."""
        size, lower, upper = prepared.size, prepared.lower, prepared.upper
        # np.minimum/np.maximum: np.clip's values without its wrapper (every solve).
        x = np.minimum(np.maximum(np.zeros(size), lower), upper)
        Z: np.ndarray | None = None  # None: the identity (nothing fixed yet), never built
        G = np.zeros((0, size))
        h = np.zeros(0)
        level_status: list[Status] = []
        iterations = qp_solves = 0
        backend_time: float | None = 0.0
        stopped = False
        minimum_norm = prepared.stack[-1]
        known = self._minimum_norm_scale
        minimum_norm_scale = known[1] if known is not None and known[0] is minimum_norm else None
        for k, level in enumerate(prepared.stack):
            if stopped:
                level_status.append(Status.SOLVER_FAILED)
                continue
            outcome = self._solve_level(k, level, x, Z, G, h, lower, upper,
                                        minimum_norm_scale if level is minimum_norm else None)
            iterations += outcome.iterations
            qp_solves += outcome.qp_solves
            if backend_time is not None:
                backend_time = None if outcome.backend_time is None else backend_time + outcome.backend_time
            if outcome.status == Status.SOLVER_FAILED:
                stopped = True
                level_status.append(Status.SOLVER_FAILED)
                continue
            x, Z = outcome.x, outcome.Z
            if level.n_in:
                # Keep the optimal slack w* = max(0, C x - d): unique at the optimum.
                G = np.vstack([G, level.C]) if G.shape[0] else level.C
                h = np.concatenate([h, level.d + np.maximum(level.C @ x - level.d, 0.0)])
            level_status.append(outcome.status)
        return self.finish(prepared, x, level_status, backend=self.backend, start=start, iterations=iterations,
                           qp_solves=qp_solves, backend_time=backend_time)

    def prepare(self, levels: Sequence[Level], *, bounds: Any = None, weights: Any = None,
                n: int | None = None) -> PreparedStack:
        """The checked, scale-normalized stack every backend of ``hqp`` solves (see :meth:`solve`).

        Crossed bounds are replaced by their midpoints (status ``"bounds_infeasible"``);
        each level is divided by the power of two of its largest matrix entry and
        :math:`x` by the size the stack asks (:mod:`vlink.solvers.scaling`), and the
        minimum-norm level of ``weights`` (the constructor's if ``None``) is appended.
        Backend ``"daqp"`` runs these steps as one compiled call, the same arrays bit for bit
        (:mod:`vlink.solvers.scaling_kernels`).

        Raises:
            InvalidInput: malformed levels, bounds or weights.
        """
        stacked = levels.stacked() if type(levels) is StackedLevels else None
        if stacked is not None and stacked[2] and (n is None or (type(n) is int and n == stacked[0].shape[1])):
            size = stacked[0].shape[1]  # the levels a stack built, as it built them: checked then (StackedLevels)
        else:
            size = check_levels(levels, n)
        minimum_norm = self._minimum_norm_level(self.weights if weights is None else weights, size)
        given_lower, given_upper = lower, upper = check_bounds(bounds, size)
        if self._compiled_prepare is not None:
            # Backend "daqp": the steps below in one kernel, the same arrays bit for bit
            # (vlink.solvers.scaling_kernels); None where they decide (crossed bounds, overflow).
            prepared = self._compiled_prepare(levels, size, minimum_norm, bounds, given_lower, given_upper)
            if prepared is not None:
                return prepared
        status = Status.OPTIMAL
        crossed = lower > upper
        if crossed.any():
            # Least violation of crossed bounds, in the max and the 2-norm: the midpoint.
            middle = 0.5 * (lower[crossed] + upper[crossed])
            lower, upper = lower.copy(), upper.copy()
            lower[crossed] = upper[crossed] = middle
            status = Status.BOUNDS_INFEASIBLE
        # Scale-free (vlink.solvers.scaling): level k divided by 2^e_k (its largest
        # matrix entry), x = 2^e_x y. Everything below, tolerances and status tests
        # included, is on the normalized stack; x, residuals and violations are given
        # back in the caller's units.
        # One stacked array of every level's rows, normalized by one ldexp (the same values
        # as level by level), the normalized levels views of it.
        _, variable, normalized, rows, rhs = normalized_stack(levels, lower, upper)
        if variable:  # scaled() of each, under one errstate
            with np.errstate(over="ignore", under="ignore"):
                lower, upper = np.ldexp(lower, -variable), np.ldexp(upper, -variable)
        finite_lower, finite_upper = np.isfinite(lower), np.isfinite(upper)
        # relative_to_scale of each, from the masks just made.
        lower_scale = 1.0 + np.where(finite_lower, np.abs(lower), 0.0)
        upper_scale = 1.0 + np.where(finite_upper, np.abs(upper), 0.0)
        return PreparedStack(size, list(levels), normalized, [*normalized, minimum_norm], lower, upper, variable,
                             status, bounds, given_lower, given_upper, finite_lower, finite_upper, lower_scale,
                             upper_scale, rows, rhs)

    def finish(self, prepared: PreparedStack, y: np.ndarray, level_status: Sequence[Status], *, backend: str,
               start: float, iterations: int = 0, qp_solves: int = 0,
               backend_time: float | None = 0.0) -> Solution:
        """The :class:`Solution` of the normalized answer ``y`` of ``prepared`` (not strict: no raise).

        ``level_status`` is each solved level's own status (the user's levels, then the
        minimum norm): ``"optimal"`` unless its backend failed or hit its limit. Every
        status test is made here, on the normalized stack, so that every backend of
        ``hqp`` reports the same statuses for the same answer. Residuals, violations
        and active sets are computed when first read (:meth:`LevelResult.deferred`):
        only a level's status is needed now. A stack the compiled path prepared (backend
        ``"daqp"``, which falls back to this cascade) is reported in one compiled call, the same
        numbers and statuses (:mod:`vlink.solvers.report_kernels`).
        """
        levels, normalized = prepared.levels, prepared.normalized
        lower, upper, variable, status = prepared.lower, prepared.upper, prepared.variable, prepared.status
        original_lower, original_upper = prepared.given_lower, prepared.given_upper
        statuses = list(level_status[: len(levels)])
        reported = self._reported(prepared, y, statuses) if prepared.plan is not None and self._report else None
        if reported is not None:  # one compiled call: the numpy steps below, the same numbers
            y, x, at_bound, verdicts = reported
        else:
            # Round-off may leave y a hair (<= solver tolerance) outside: never return that.
            y = np.minimum(np.maximum(y, lower), upper)
            x = unscaled_answer(y, variable)
            if status != Status.BOUNDS_INFEASIBLE:
                x = np.minimum(np.maximum(x, original_lower), original_upper)  # the unscaled bounds, exactly
            at_bound = (prepared.finite_lower & (y <= lower + 1e-9 * prepared.lower_scale)) | (
                prepared.finite_upper & (y >= upper - 1e-9 * prepared.upper_scale)
            )
            verdicts = None
        bounds_violation = 0.0
        if status == Status.BOUNDS_INFEASIBLE:
            bounds_violation = float(np.max(np.maximum(original_lower - x, x - original_upper).clip(min=0.0)))
        # One read-only copy of each for every level's deferred result (the caller may
        # change solution.x; the results must not change with it).
        seen_x, seen_y = x.copy(), y
        seen_x.setflags(write=False)
        seen_y.setflags(write=False)
        decided = verdicts.tolist() if verdicts is not None else None
        for k in range(len(levels)):
            # Feasibility relative to the level's scale: in normalized units. The
            # violation ||max(0, C y - d)|| is 0 exactly when no row is past its bound,
            # so it is only formed when one is (the compiled report decided all but the
            # levels too close to the tolerance for its round-off to, vlink.solvers.report_kernels;
            # the normalized level is read only then).
            if decided is not None and decided[k] != _UNDECIDED:
                if decided[k] == _INFEASIBLE:
                    statuses[k] = Status.LEVEL_INFEASIBLE
            elif statuses[k] == Status.OPTIMAL and (scaled_level := normalized[k]).n_in:
                excess = scaled_level.C @ y - scaled_level.d
                if excess.max() > 0.0 and float(np.linalg.norm(np.maximum(excess, 0.0))) > self.tolerance:
                    statuses[k] = Status.LEVEL_INFEASIBLE
        # The levels' results are made when first read (a control step reads only the command).
        results = DeferredLevels(levels, seen_x, normalized, seen_y, statuses)
        if status == Status.OPTIMAL:
            present = {*level_status[: len(levels) + 1], *statuses}
            for candidate in (Status.SOLVER_FAILED, Status.MAX_ITER, Status.LEVEL_INFEASIBLE):
                if candidate in present:
                    status = candidate
                    break
        return Solution.of_solver(x, status, self.method, results, time.perf_counter() - start, iterations, backend,
                                  qp_solves, backend_time, bounds_violation,
                                  at_bound.nonzero()[0])  # np.flatnonzero of the 1-D mask, without its wrapper

    def _reported(self, prepared: PreparedStack, y: np.ndarray,
                  statuses: list[Status]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """``(y, x, at_bound, verdicts)`` of :meth:`finish` in one compiled call
        (:func:`vlink.solvers.report_kernels.report`); raises :func:`unscaled_answer`'s error for an ``x``
        past the largest double."""
        if not (type(y) is np.ndarray and y.dtype == np.float64 and y.shape == (prepared.size,)):
            return None
        if not (y.flags.writeable and y.flags.c_contiguous):  # one array type for the kernel
            y = np.array(y, dtype=float)
        size, count = prepared.size, len(statuses)
        if statuses.count(Status.OPTIMAL) == count:  # every level solved (the fast path's): one kept mask
            check = _ALL_CHECKED.get(count)
            if check is None:
                check = _ALL_CHECKED[count] = np.ones(count, dtype=bool)
        else:
            check = np.array([status == Status.OPTIMAL for status in statuses], dtype=bool)
        y_out, x_out, at_bound = np.empty(size), np.empty(size), np.empty(size, dtype=bool)
        verdicts = np.empty(count, dtype=np.int8)
        if not self._report.report(y, prepared.lower, prepared.upper, prepared.variable, prepared.given_lower,
                                   prepared.given_upper, prepared.status != Status.BOUNDS_INFEASIBLE,
                                   prepared.finite_lower, prepared.finite_upper, prepared.lower_scale,
                                   prepared.upper_scale, prepared.rows, prepared.rhs, prepared.plan.level_rows, check,
                                   self.tolerance, y_out, x_out, at_bound, verdicts):
            unscaled_answer(y_out, prepared.variable)  # raises: x past the largest double
        return y_out, x_out, at_bound, verdicts

    def _solve_level(
        self,
        k: int,
        level: Level,
        x0: np.ndarray,
        Z: np.ndarray | None,
        G: np.ndarray,
        h: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        scale: float | None = None,
    ) -> LevelOutcome:
        """One level in the null-space coordinates ``x = x0 + Z z`` of the higher optima.

        ``Z`` is ``None`` for the identity (no direction fixed yet: the first levels),
        which is then never formed; ``scale`` is :math:`\\|A\\|_2` when the caller knows it.
        """
        p = x0.size if Z is None else Z.shape[1]
        if p == 0:  # nothing left to move: the level only gets its residual reported
            return LevelOutcome(x0, Z, Status.OPTIMAL, 0)
        rank = 0
        sigma = U = Vt = basis = None
        if level.n_eq:
            A = level.A
            M = A if Z is None else A @ Z  # A @ I is A, exactly
            U, sigma, Vt = np.linalg.svd(M, full_matrices=True)
            rank = self._rank(sigma, A, scale)
            # Rotate z into M's right singular vectors: the Hessian becomes diagonal.
            # (Z @ V for Z = I is V, exactly; made contiguous like that product.)
            basis = np.ascontiguousarray(Vt.T) if Z is None else Z @ Vt.T
        # The unconstrained optimum of this level over x0 + span(Z): in the SVD basis
        # z = (c_eq / sigma, 0) and no slack (the minimum-norm least-squares solution,
        # what the polishing step returns when no row is active). If it meets every
        # hard row (this level's C x <= d, the higher rows with their kept slacks, the
        # bounds), it is also the constrained optimum: the objective cannot go below
        # its unconstrained minimum, and every multiplier is 0 (no strongly active
        # row). Then no QP is needed.
        if rank:
            c_eq = U[:, :rank].T @ (level.b - level.A @ x0)  # type: ignore[index]
            x_free = x0 + basis[:, :rank] @ (c_eq / sigma[:rank])  # type: ignore[index]
        else:
            x_free = x0
        if meets_hard_rows(x_free, x0, level, G, h, lower, upper):
            return LevelOutcome(x_free, Z if basis is None else basis[:, rank:], Status.OPTIMAL, 0)
        if basis is None:
            basis = identity_rows(x0.size) if Z is None else Z
        return solve_level_qp(self._backend(k), level, x0, basis, rank, sigma, U, G, h, lower, upper,
                              rcond=self.rcond, eye=identity_rows(x0.size))

    def _rank(self, sigma: np.ndarray, A: np.ndarray, scale: float | None) -> int:
        r"""The rank of :math:`M = A Z` by its singular values ``sigma``, against the level's own :math:`\|A\|_2`.

        The rule is ``count(sigma > rcond * ||A||_2)`` (docs/design.md section 3). Its
        :math:`\|A\|_2` is an SVD of ``A``; it is only computed when the answer depends
        on it: :math:`\|A\|_F / \sqrt{\min(m, n)} \le \|A\|_2 \le \|A\|_F`, so a
        singular value above ``rcond`` times the upper bound (or not above it times
        the lower one) is decided by the Frobenius norm alone (margins of 1e-10 for
        the round-off of both norms). The same rank as the SVD of ``A`` every time.
        """
        if scale is None:
            frobenius = float(np.linalg.norm(A))
            if frobenius == 0.0:
                return 0
            high = self.rcond * frobenius * (1.0 + 1e-10)
            if sigma[-1] > high:  # the common case: full rank (sigma is sorted, largest first)
                return int(sigma.size)
            low = self.rcond * frobenius / math.sqrt(min(A.shape)) * (1.0 - 1e-10)
            above = int(np.count_nonzero(sigma > high))
            if above == int(np.count_nonzero(sigma > low)):
                return above
            # sigma_max by the SVD norm(A, 2) runs, without its axis bookkeeping.
            scale = float(np.linalg.svd(A, compute_uv=False)[0])
        return int(np.count_nonzero(sigma > self.rcond * scale)) if scale > 0.0 else 0

def _weights_key(weights: Any) -> Any:
    """A value that compares equal for equal weights (``False``: do not cache)."""
    try:
        array = np.asarray(weights, dtype=float)
    except (TypeError, ValueError):
        return False
    return (array.shape, array.tobytes())


def raise_for_status(solution: Solution) -> None:
    """Strict mode: turn a degraded status into the typed error."""
    if solution.status == Status.BOUNDS_INFEASIBLE:
        raise InfeasibleProblem(None, solution.bounds_violation, solution)
    if solution.status == Status.LEVEL_INFEASIBLE:
        for k, level in enumerate(solution.levels):
            if level.status == Status.LEVEL_INFEASIBLE:
                raise InfeasibleProblem(k, level.inequality_violation, solution)
    if solution.status in (Status.MAX_ITER, Status.SOLVER_FAILED):
        error = SolverError(f"hqp with backend {solution.backend!r} ended with status {solution.status.value!r}")
        error.solution = solution  # type: ignore[attr-defined]
        raise error


def _make_hqp(backend: str = DEFAULT_HQP_BACKEND, weights: Any = None, strict: bool = False, rcond: float = RCOND,
              backend_options: dict[str, Any] | None = None, tolerance: float = FEASIBILITY_TOL,
              **unused: Any) -> Any:
    """The ``hqp`` solver of ``backend``: ``"daqp"`` is DAQP's native hierarchy
    (:mod:`vlink.solvers.daqp_hierarchy`), any other name the cascade with that per-level QP backend."""
    if backend == DAQP_HIERARCHY:
        # Imported here: that module builds on this one.
        from vlink.solvers.daqp_hierarchy import DaqpHierarchicalQP

        return DaqpHierarchicalQP(weights=weights, strict=strict, rcond=rcond, tolerance=tolerance,
                                  backend_options=backend_options)
    return HierarchicalQP(backend, weights=weights, strict=strict, rcond=rcond, tolerance=tolerance,
                          backend_options=backend_options)


def make_hqp(backend: str = DEFAULT_HQP_BACKEND, **options: Any) -> Any:
    """``make_solver("hqp", backend=backend, **options)``: the hqp solver of a backend name."""
    return _make_hqp(backend, **options)


register_solver("hqp", _make_hqp)
