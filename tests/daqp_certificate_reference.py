"""The numpy form of backend "daqp"'s certificate, as it was before it was compiled: the reference
of tests/test_daqp_certificate.py (vlink.solvers.daqp_certificate's verdicts must be these).

The code of ``vlink.solvers.daqp_hierarchy.certified``, ``_signs_held`` and
``_independent_rows`` before the kernels, unchanged but for the names; ``_signed_balance``
is the module's own (the compiled certificate calls it too).
"""

from __future__ import annotations

import numpy as np

from vlink.solvers.bounds import STRONG_TOL
from vlink.solvers.daqp_hierarchy import (
    ACTIVE_TOL,
    BALANCE_TOL,
    DEPENDENT,
    INDEPENDENT,
    UNCERTAIN,
    SIGN_TOL,
    StackedRows,
    _signed_balance,
)
from vlink.solvers.hqp import PreparedStack

_SIGNED: dict[int, np.ndarray] = {}


def _signed_rows(size: int) -> np.ndarray:
    """``[I; -I]`` of ``size`` (every zero +0.0, as a filled zero matrix has), read-only, built once."""
    signed = _SIGNED.get(size)
    if signed is None:
        signed = np.zeros((2 * size, size))
        signed[np.arange(size), np.arange(size)] = 1.0
        signed[size + np.arange(size), np.arange(size)] = -1.0
        signed.setflags(write=False)
        signed = _SIGNED[size] = signed
    return signed


def certified_numpy(prepared: PreparedStack, y: np.ndarray, stacked: StackedRows | None = None) -> bool:
    r"""Whether ``y`` is the lexicographic optimum of ``prepared`` (identity weights), by its KKT conditions.

    See the module docstring. Rows, in priority order: the active bounds, then per
    level its equalities (free multipliers) and its active or violated inequalities
    (multipliers :math:`\ge 0`, holding at their optimal slack for the lower levels).
    Level :math:`k`'s gradient :math:`g_k` must equal :math:`-J_p^T \lambda` over the
    rows :math:`J_p` of the levels above it; the minimum norm's gradient is :math:`y`.
    Every level at once: one product for the rows' values, one for the gradients,
    one QR for the multipliers (``stacked``: the rows of ``prepared``, if built).
    """
    size, lower, upper = prepared.size, prepared.lower, prepared.upper
    if stacked is None:
        stacked = StackedRows.of(prepared)
    layout = stacked.layout
    finite_low, finite_high = prepared.finite_lower, prepared.finite_upper
    tol_low, tol_high = ACTIVE_TOL * prepared.lower_scale, ACTIVE_TOL * prepared.upper_scale
    if (y < lower - tol_low).any() or (y > upper + tol_high).any():
        return False
    at_lower = finite_low & (y <= lower + tol_low)
    at_upper = finite_high & (y >= upper - tol_high)
    # The active bounds as unit rows: +e_i at the upper bound, -e_i at the lower one
    # (multipliers >= 0); a variable held by equal (or crossed) bounds: +e_i, free.
    # Row i of _signed_rows(size) is +e_i, row size + i is -e_i.
    bound = (at_lower | at_upper).nonzero()[0]
    upper_side = at_upper[bound]
    both = at_lower[bound] & upper_side
    # Each level's rows at y: residuals A y - b (all held, free multipliers) and
    # excesses C y - d (held when active or violated, multipliers >= 0); a level's
    # gradient is A^T (A y - b) + C^T max(0, C y - d): one product for all of them.
    value = stacked.J @ y - stacked.rhs
    is_in = layout.is_in
    if layout.any_in:
        held = ~is_in | (value >= -ACTIVE_TOL * (1.0 + np.abs(stacked.rhs)))
        level_weight = np.where(is_in, np.maximum(value, 0.0), value)
    else:  # only equalities: every row held
        held, level_weight = layout.all_held, value
    weights = np.zeros((value.size, layout.levels + 1))
    weights[layout.rows, layout.owner] = level_weight
    G = stacked.J.T @ weights
    G[:, -1] = y  # the minimum norm, W = I (its level's power-of-two scale changes no balance)
    held_index = held.nonzero()[0]
    if bound.size:
        J = np.concatenate([_signed_rows(size)[np.where(upper_side, bound, bound + size)], stacked.J[held_index]])
        sign = np.concatenate([~both, is_in[held_index]])
    else:
        J, sign = stacked.J[held_index], is_in[held_index]
    # ends[k]: the rows of the levels above level k (the bounds are level "-1"); the minimum norm has all.
    # (The held rows before each level's first row: one search of the sorted held_index.)
    ends = bound.size + held_index.searchsorted(layout.starts)
    norms = np.sqrt((J * J).sum(axis=1))  # np.linalg.norm(J, axis=1), without its wrapper
    nonzero = norms > 0.0
    if not nonzero.all():  # a zero row holds nothing: multiplier 0
        keep_index = np.flatnonzero(nonzero)
        J, sign, norms = J[keep_index], sign[keep_index], norms[keep_index]
        ends = np.searchsorted(keep_index, ends)
    J = J / norms[:, None]
    kept, L, Q = _independent_rows(J, size)
    if kept is None:
        return False
    every_row, every_sign, every_end = J, sign, ends  # with the dependent rows, for another choice of multipliers
    if kept.size < J.shape[0]:  # rows dropped (else kept is every row, in order: nothing to re-index)
        J, sign = J[kept], sign[kept]
        ends = kept.searchsorted(ends)
    # Level k is balanced by the rows of the levels above it, J_p with p = ends[k].
    # Least squares over J_p = L_p Q_p: lambda = -L_p^-T Q_p g, and the leading block of
    # L^-1 is the inverse of L's leading block (L is triangular), so with each level's
    # column of Q g zeroed past its own p, one product gives every level's multipliers
    # (L^-T is upper triangular: row i < p only reads rows i..p-1 of the column).
    rows = J.shape[0]
    if rows:
        prefix = np.arange(rows)[:, None] < ends[None, :]  # (rows, levels + 1)
        multipliers = -(np.linalg.inv(L).T @ np.where(prefix, Q @ G, 0.0))
        balance = G + J.T @ multipliers
        size_of = 1.0 + np.abs(G).max(axis=0) + np.abs(multipliers).max(axis=0)
        balanced = np.abs(balance).max(axis=0) <= BALANCE_TOL * size_of
        if not balanced.all():
            return False
        if not (sign[:, None] & (multipliers < -SIGN_TOL * size_of)).any():  # past p a multiplier is 0
            return True
        return _signs_held(multipliers, sign, size_of, kept, every_row, every_sign, every_end, G)
    balance, size_of = G, 1.0 + np.abs(G).max(axis=0)
    return bool((np.abs(balance).max(axis=0) <= BALANCE_TOL * size_of).all())


def _signs_held(multipliers: np.ndarray, sign: np.ndarray, size_of: np.ndarray, kept: np.ndarray,
                every_row: np.ndarray, every_sign: np.ndarray, every_end: np.ndarray, G: np.ndarray) -> bool:
    r""":func:`certified`'s sign test, level by level, where a multiplier of the kept rows has a wrong sign.

    Two facts make a wrong sign no refusal yet:

    - A row held with a clearly positive multiplier (above :data:`STRONG_TOL` of the
      level's scale, a certified level's) is active on that level's whole optimal set:
      for any :math:`y'` of it, convexity gives :math:`g \cdot (y' - y) \le 0`, i.e.
      :math:`\sum_i \lambda_i a_i \cdot (y' - y) \ge 0`, each term
      :math:`\le 0` (equalities 0, held inequalities and bounds cannot move out), so each
      is 0. The levels below then hold it as an equality: its multiplier is free
      there (the cascade's own rule, the same tolerance).
    - With dependent rows the multipliers are not unique, and those of the kept rows
      (the dependent ones at 0) may have a wrong sign where others have none: such a
      level looks again over every held row above it (:func:`_signed_balance`), its
      freed rows' signs free.
    """
    free = np.zeros(sign.size, dtype=bool)  # kept rows active on the optimal set of a level above
    for k in range(multipliers.shape[1]):
        constrained = sign & ~free
        tolerance = SIGN_TOL * size_of[k]
        if (constrained & (multipliers[:, k] < -tolerance)).any():
            freed = np.zeros(every_sign.size, dtype=bool)
            freed[kept] = free
            end = every_end[k]
            if not _signed_balance(every_row[:end], (every_sign & ~freed)[:end], G[:, k]):
                return False
            continue  # other multipliers balance it: none of this level's frees a row
        free |= constrained & (multipliers[:, k] > STRONG_TOL * size_of[k])
    return True


def _independent_rows(J: np.ndarray, size: int) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
    r"""The rows of unit-row ``J`` independent of the earlier ones, in order: ``(kept, L, Q)`` with ``J[kept] = L Q``.

    ``Q`` orthonormal rows, ``L`` lower triangular: a Householder QR of the rows
    in priority order (of ``J^T``), whose diagonal ``|L_jj|`` is row ``j``'s distance
    to the span of the rows before it. A row closer than :data:`DEPENDENT` is in that
    span: it is dropped and the QR made again without it (a dependent row left in
    would add a direction of round-off to the span the later rows are measured
    against); so is a row between :data:`UNCERTAIN` and :data:`INDEPENDENT` (its
    multipliers could not be judged: the rows left must balance without it); ``kept``
    is ``None`` when a distance is between :data:`DEPENDENT` and :data:`UNCERTAIN` (too
    close to call). At most ``size`` rows can be
    independent: past them every row depends on the kept ones.
    """
    index = np.arange(J.shape[0])
    while index.size:
        Qt, R = np.linalg.qr(J[index].T)  # J[index]^T = Qt R: J[index] = R^T Qt^T
        distance = np.abs(R.diagonal())
        if not distance.size or distance.min() >= INDEPENDENT:
            count = distance.size  # min(rows, size): the rows past `size` depend on these
            return index[:count], R[:, :count].T, Qt.T
        j = int(np.flatnonzero(distance < INDEPENDENT)[0])
        if DEPENDENT <= distance[j] < UNCERTAIN:
            return None, np.zeros((0, 0)), np.zeros((0, size))
        index = np.delete(index, j)
    return index, np.zeros((0, 0)), np.zeros((0, size))
