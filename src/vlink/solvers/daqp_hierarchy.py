r"""``hqp`` on DAQP's native hierarchy: one fast call, a certificate, the cascade as fallback.

Backend ``"daqp"`` of the ``hqp`` method (``make_solver("hqp", backend="daqp")``,
``Controller(method="hqp", backend="daqp")``, scenario key ``solver.backend``). The
answer is always the one of the lexicographic cascade of docs/design.md section 3
(:class:`vlink.solvers.hqp.HierarchicalQP`); it is reached two ways:

- **Fast path.** The same checked, scale-normalized stack as the cascade
  (:meth:`HierarchicalQP.prepare`) goes to DAQP's hierarchical least-distance solver
  (Arnström, Bemporad & Axehill 2022) in one C call: the hard bounds as the first
  level, every task level soft, and a last level :math:`y = 0` for the minimum norm.
  DAQP relaxes each soft row by :math:`\rho\lambda` with :math:`\rho = 10^{-8}`, which
  pulls the answer towards the origin by about :math:`\rho` relative; a second call
  with the origin moved to the first answer leaves :math:`\rho` times that first
  error (~1e-16 relative).
- **Certificate.** DAQP's answer is then *checked* to be the lexicographic optimum of
  the cascade's problem, in the cascade's own metric: for every level :math:`k`, the
  gradient of its objective :math:`\|A_k y - b_k\|^2 + \|\max(0, C_k y - d_k)\|^2`
  must be balanced by the rows the higher levels hold at the answer (their
  equalities, free multipliers; their active or violated inequality rows and the
  active bounds, multipliers :math:`\ge 0`), and the last gradient :math:`y` (the
  minimum norm) by all of them. With those rows linearly independent the
  multipliers are unique, so one Gram-Schmidt pass over those rows in priority
  order (:math:`J = L Q`) gives every level's multipliers; a row that depends on
  earlier ones is given multiplier 0 (the rows left span the same space, so a
  balance found without it is a balance).
  This is a sufficient optimality condition (the problem of each level is convex),
  so it covers what DAQP is known to get wrong on its own: it weighs a soft row's
  slack by :math:`1/\|a_i\|^2` (it scales every row to unit norm), so a conflicting
  level of unequal row norms gets another least-squares answer; and a soft row that
  repeats a higher one can end its hierarchy early.
- **Fallback.** When DAQP fails, or the certificate does (a gradient not balanced,
  a multiplier of the wrong sign, rows too close to dependent to decide, weights
  :math:`W \ne I`), the stack is solved by the cascade with ProxSuite. The
  :class:`~vlink.Solution` says which path ran: ``backend`` is ``"daqp"`` or
  ``"daqp->proxsuite"``, ``qp_solves`` counts the DAQP calls and the cascade's QPs.

Statuses, residuals, active sets, ``strict`` errors and the handling of crossed
bounds are the cascade's (:meth:`HierarchicalQP.finish`), computed from the answer.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from vlink.exceptions import BackendNotFound
from vlink.solvers.bounds import FEASIBILITY_TOL
from vlink.solvers.hqp import HierarchicalQP, PreparedStack, raise_for_status
from vlink.solvers.levels import Level, Solution, Status
from vlink.solvers.pseudo_inverse import RCOND

NAME = "daqp"
FALLBACK = "proxsuite"
# DAQP's "infinity": a bound beyond it is no bound.
INF = 1e30
# DAQP's primal tolerance on the normalized stack (rows of largest entry in [1, 2),
# y of order one): tight, as the certificate below is.
PRIMAL_TOL = 1e-12
# DAQP's exit flags: 1 optimal, 2 optimal with soft rows violated (a conflicting level).
_SOLVED = (1, 2)
# A bound or an inequality row within this (times 1 + |bound|) of its bound counts
# as active at the answer (it may then hold the lower levels, with a multiplier >= 0).
ACTIVE_TOL = 1e-9
# A gradient balanced to this (relative to 1 + its size and the multipliers') is balanced.
BALANCE_TOL = 1e-9
# A multiplier above -this (same scale) has the right sign.
SIGN_TOL = 1e-9
# A unit row closer than DEPENDENT to the span of the earlier rows is in that span
# (round-off); between DEPENDENT and INDEPENDENT the rows are too close to dependent
# for the certificate to decide (the cascade's rank rule, against rcond, is the one
# that must), so the stack goes to the cascade.
DEPENDENT = 1e-10
INDEPENDENT = 1e-6


class DaqpHierarchicalQP:
    r"""Method ``hqp`` with backend ``"daqp"``: DAQP's hierarchy, certified, with the cascade as fallback.

    The arguments of :class:`~vlink.solvers.hqp.HierarchicalQP` (the fallback cascade
    gets them: ``weights``, ``strict``, ``rcond``, ``tolerance``; ``backend_options``
    are the fallback ProxSuite's). Stateless on the fast path (DAQP starts cold; the
    fallback keeps its warm starts).

    Raises:
        BackendNotFound: daqp is not installed.
    """

    method = "hqp"
    uses_bounds = True
    keeps_field_of_view = True

    def __init__(self, *, weights: Any = None, strict: bool = False, rcond: float = RCOND,
                 tolerance: float = FEASIBILITY_TOL, backend_options: dict[str, Any] | None = None) -> None:
        self._daqp = _import_daqp()
        self.cascade = HierarchicalQP(FALLBACK, weights=weights, strict=strict, rcond=rcond, tolerance=tolerance,
                                      backend_options=backend_options)
        self.backend = NAME
        self.fallbacks = 0  # stacks the certificate sent to the cascade, over this object's life
        self._sense: dict[int, np.ndarray] = {}

    # The cascade's settings are this solver's (one copy, so they cannot disagree).
    @property
    def weights(self) -> Any:
        return self.cascade.weights

    @weights.setter
    def weights(self, weights: Any) -> None:
        self.cascade.weights = weights

    @property
    def strict(self) -> bool:
        return self.cascade.strict

    @property
    def tolerance(self) -> float:
        return self.cascade.tolerance

    def check_stack(self, stack: Any) -> None:
        """Every task form is allowed: equalities, inequalities, both."""

    def assemble(self, stack: Any, state: Any, dt: float) -> list[Level]:
        return self.cascade.assemble(stack, state, dt)

    def saturated(self, levels: Sequence[Level], indices: Sequence[int], values: Sequence[float]) -> list[Level]:
        return self.cascade.saturated(levels, indices, values)

    def reset(self) -> None:
        """Forget the fallback's warm starts (the fast path keeps none)."""
        self.cascade.reset()

    def solve(self, levels: Sequence[Level], *, bounds: Any = None, weights: Any = None, n: int | None = None,
              strict: bool | None = None) -> Solution:
        """Solve a stack, highest priority first: the arguments, return and errors of :meth:`HierarchicalQP.solve`."""
        start = time.perf_counter()
        prepared = self.cascade.prepare(levels, bounds=bounds, weights=weights, n=n)
        identity = (self.weights if weights is None else weights) is None
        found = self._fast(prepared) if identity and prepared.size else None
        if found is not None:
            y, iterations, calls, backend_time = found
            solution = self.cascade.finish(prepared, y, [Status.OPTIMAL] * len(prepared.stack), backend=NAME,
                                           start=start, iterations=iterations, qp_solves=calls,
                                           backend_time=backend_time)
        else:
            self.fallbacks += 1
            calls = 0 if not (identity and prepared.size) else 2
            exact = self.cascade.solve(levels, bounds=bounds, weights=weights, n=n, strict=False)
            solution = dataclasses.replace(exact, backend=f"{NAME}->{FALLBACK}", qp_solves=exact.qp_solves + calls,
                                           backend_time=None, solve_time=time.perf_counter() - start)
        if self.strict if strict is None else strict:
            raise_for_status(solution)
        return solution

    # -- the fast path ---------------------------------------------------------------
    def _fast(self, prepared: PreparedStack) -> tuple[np.ndarray, int, int, float] | None:
        """``(y, iterations, calls, DAQP's own time)`` if DAQP's answer is certified, else ``None``."""
        size, lower, upper = prepared.size, prepared.lower, prepared.upper
        rows: list[np.ndarray] = []
        row_lower: list[np.ndarray] = []
        row_upper: list[np.ndarray] = []
        ends: list[int] = []
        count = size
        for level in prepared.normalized:
            if level.n_eq:
                rows.append(level.A)
                row_lower.append(level.b)
                row_upper.append(level.b)
                count += level.n_eq
            if level.n_in:
                rows.append(level.C)
                row_lower.append(np.full(level.n_in, -INF))
                row_upper.append(level.d)
                count += level.n_in
            if count > (ends[-1] if ends else size):
                ends.append(count)
        rows.append(np.eye(size))  # the minimum norm, y = 0 (W = I)
        row_lower.append(np.zeros(size))
        row_upper.append(np.zeros(size))
        ends.append(count + size)
        A = np.vstack(rows)
        b_lower = np.concatenate([np.maximum(lower, -INF), *row_lower])
        b_upper = np.concatenate([np.minimum(upper, INF), *row_upper])
        unbounded_lower, unbounded_upper = b_lower <= -INF, b_upper >= INF
        break_points = np.array([size, *ends], dtype=np.intc)
        y = np.zeros(size)
        iterations = calls = 0
        backend_time = 0.0
        for _ in range(2):  # the second call from the first answer: see the module docstring
            shift = np.concatenate([y, A @ y])
            high = np.where(unbounded_upper, INF, b_upper - shift)
            low = np.where(unbounded_lower, -INF, b_lower - shift)
            try:
                step, _, flag, info = self._daqp.solve(None, None, A, high, low, self._sense_for(b_upper.size),
                                                       break_points=break_points, primal_tol=PRIMAL_TOL)
            except Exception:  # noqa: BLE001 - any DAQP error means: the cascade decides
                return None
            calls += 1
            iterations += int(info.get("iterations", 0))
            backend_time += float(info.get("solve_time", 0.0)) + float(info.get("setup_time", 0.0))
            if flag not in _SOLVED:
                return None
            step = np.asarray(step, dtype=float)
            if not np.isfinite(step).all():
                return None
            y = y + step
        if not certified(prepared, y):
            return None
        return y, iterations, calls, backend_time

    def _sense_for(self, rows: int) -> np.ndarray:
        """DAQP's per-row state array (all zero: nothing active, nothing soft yet), a fresh copy (DAQP writes it)."""
        sense = self._sense.get(rows)
        if sense is None:
            sense = self._sense[rows] = np.zeros(rows, dtype=np.intc)
        return sense.copy()


def certified(prepared: PreparedStack, y: np.ndarray) -> bool:
    r"""Whether ``y`` is the lexicographic optimum of ``prepared`` (identity weights), by its KKT conditions.

    See the module docstring. Rows, in priority order: the active bounds, then per
    level its equalities (free multipliers) and its active or violated inequalities
    (multipliers :math:`\ge 0`, holding at their optimal slack for the lower levels).
    Level :math:`k`'s gradient :math:`g_k` must equal :math:`-J_p^T \lambda` over the
    rows :math:`J_p` of the levels above it; the minimum norm's gradient is :math:`y`.
    """
    size, lower, upper = prepared.size, prepared.lower, prepared.upper
    scale_low = 1.0 + np.abs(np.where(np.isfinite(lower), lower, 0.0))
    scale_high = 1.0 + np.abs(np.where(np.isfinite(upper), upper, 0.0))
    if (y < lower - ACTIVE_TOL * scale_low).any() or (y > upper + ACTIVE_TOL * scale_high).any():
        return False
    at_lower = np.isfinite(lower) & (y <= lower + ACTIVE_TOL * scale_low)
    at_upper = np.isfinite(upper) & (y >= upper - ACTIVE_TOL * scale_high)
    both = at_lower & at_upper  # a variable held by equal (or crossed) bounds: a free multiplier
    eye = np.eye(size)
    blocks = [eye[at_upper & ~both], -eye[at_lower & ~both], eye[both]]
    signed = [np.ones(int((at_upper & ~both).sum()), bool), np.ones(int((at_lower & ~both).sum()), bool),
              np.zeros(int(both.sum()), bool)]
    total = sum(block.shape[0] for block in blocks)
    ends = [total]
    gradients = []
    for level in prepared.normalized:
        gradient = np.zeros(size)
        if level.n_eq:
            gradient += level.A.T @ (level.A @ y - level.b)
            blocks.append(level.A)
            signed.append(np.zeros(level.n_eq, bool))
            total += level.n_eq
        if level.n_in:
            excess = level.C @ y - level.d
            gradient += level.C.T @ np.maximum(excess, 0.0)
            active = excess >= -ACTIVE_TOL * (1.0 + np.abs(level.d))
            blocks.append(level.C[active])
            signed.append(np.ones(int(active.sum()), bool))
            total += int(active.sum())
        gradients.append(gradient)
        ends.append(total)
    gradients.append(y)  # the minimum norm, W = I (its level's power-of-two scale changes no balance)
    J = np.vstack(blocks)
    sign = np.concatenate(signed)
    norms = np.linalg.norm(J, axis=1)
    nonzero = norms > 0.0
    if not nonzero.all():  # a zero row holds nothing: multiplier 0
        keep_index = np.flatnonzero(nonzero)
        J, sign, norms = J[keep_index], sign[keep_index], norms[keep_index]
        ends = [int(np.searchsorted(keep_index, end)) for end in ends]
    J = J / norms[:, None]
    kept, L, Q = _independent_rows(J, size)
    if kept is None:
        return False
    J, sign = J[kept], sign[kept]
    ends = [int(np.searchsorted(kept, end)) for end in ends]
    L_inverse = np.linalg.inv(L) if L.size else L
    # Level k is balanced by the rows of the levels above it: ends[k] (the bounds are level "-1").
    # Least squares over J_p = L_p Q_p: lambda = -L_p^-T Q_p g (the leading block of
    # L^-1 is the inverse of L's leading block: L is triangular).
    G = np.column_stack(gradients)
    projected = Q @ G  # (rows, levels + 1)
    for k in range(G.shape[1]):
        g = G[:, k]
        p = ends[k] if k < len(ends) else J.shape[0]
        if p:
            Li = L_inverse[:p, :p]
            multipliers = -(Li.T @ projected[:p, k])
            balance = g + J[:p].T @ multipliers
            size_of = 1.0 + float(np.abs(g).max()) + float(np.abs(multipliers).max())
            if (sign[:p] & (multipliers < -SIGN_TOL * size_of)).any():
                return False
        else:
            balance, size_of = g, 1.0 + float(np.abs(g).max())
        if float(np.abs(balance).max()) > BALANCE_TOL * size_of:
            return False
    return True


def _independent_rows(J: np.ndarray, size: int) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
    r"""The rows of unit-row ``J`` independent of the earlier ones, in order: ``(kept, L, Q)`` with ``J[kept] = L Q``.

    Modified Gram-Schmidt in row order (``Q`` orthonormal rows, ``L`` lower
    triangular), skipping a row whose distance to the span of the kept rows is below
    :data:`DEPENDENT`; ``kept`` is ``None`` when a distance is between
    :data:`DEPENDENT` and :data:`INDEPENDENT` (too close to call). At most ``size``
    rows can be independent.
    """
    W = J.copy()
    kept: list[int] = []
    directions: list[np.ndarray] = []
    columns: list[np.ndarray] = []
    for j in range(W.shape[0]):
        if len(kept) == size:
            break  # the kept rows span everything: every later row depends on them
        distance = float(np.sqrt(W[j] @ W[j]))
        if distance < DEPENDENT:
            continue
        if distance < INDEPENDENT:
            return None, np.zeros((0, 0)), np.zeros((0, size))
        q = W[j] / distance
        coefficients = W @ q
        coefficients[:j] = 0.0  # rows before j are done (kept or dependent)
        W = W - np.outer(coefficients, q)
        kept.append(j)
        directions.append(q)
        columns.append(coefficients)
    if not kept:
        return np.zeros(0, dtype=int), np.zeros((0, 0)), np.zeros((0, size))
    index = np.array(kept, dtype=int)
    return index, np.column_stack(columns)[index], np.vstack(directions)


def _import_daqp() -> Any:
    """daqp, imported when the first such solver is built (``import vlink`` does not pay for it)."""
    try:
        import daqp
    except ImportError:  # pragma: no cover - daqp is a dependency
        raise BackendNotFound("hierarchical QP backend", NAME, (FALLBACK,), hint="install it with: pip install daqp") from None
    return daqp
