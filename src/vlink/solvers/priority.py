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

Continuous transitions (the activation-weighted inverse of Mansard, Remazeilles &
Chaumette 2009, "Continuity of varying-feature-set control laws", IEEE Trans.
Automatic Control 54(11): 2493-2505). A row that appears or disappears changes
:math:`N_k`, so the command of every lower level jumps. Their *H-pseudo-inverse*
replaces the inverse of a varying set of rows with activations
:math:`h_i \in [0, 1]` by the combination of the inverses of every fixed set
:math:`P`, weighted by the probability of :math:`P` when each row is on with
probability :math:`h_i`:

.. math::

    J^{\oplus H} = \sum_{P} w_P\, J_P^{+}, \qquad
    w_P = \prod_{i \in P} h_i \prod_{i \notin P} (1 - h_i), \qquad \sum_P w_P = 1.

vlink applies that construction to the whole hierarchical inverse: with
:math:`P` an active set of every level's rows (:attr:`vlink.Level.activation`) and
:math:`v_K(P)` the recursion above on those rows alone (exact projectors, rank
decisions and damping of its own),

.. math::

    v_K(h) = \sum_P w_P\, v_K(P).

Only rows with :math:`0 < h_i < 1` are enumerated (a row with :math:`h_i = 0` is
not there, one with :math:`h_i = 1` is in every :math:`P`), so binary activations
give exactly the law on the active rows and all ones takes the plain path, bit for
bit. For :math:`0 < h < 1` (each a test in tests/test_smooth_activation.py):

- :math:`v_K` is a multilinear polynomial in :math:`h` (each :math:`v_K(P)` does not
  depend on :math:`h`), so continuous, with
  :math:`|\partial v_K / \partial h_i| \le \max_P |v_K(P \cup i) - v_K(P)|`;
- strict priority stays exact for the rows with :math:`h_r = 1`: such a row is in
  every :math:`P`, where the plain law protects it (:math:`J_r v_K(P)` depends only
  on the levels down to its own), so :math:`J_r v_K` depends only on those levels
  and their activations: lower levels, blending or not, never change it. A row with
  :math:`0 < h_r < 1` is off in the sets without it, where lower levels may move it:
  it is protected with weight :math:`h_r` only;
- the recorded :math:`\bar N_k = \sum_P w_P N_k(P)` is a convex combination of
  projectors: :math:`\bar N_k W = W \bar N_k^T`, :math:`J_i \bar N_k = 0` for every
  row with :math:`h_i = 1` of levels :math:`\le k`, and (with :math:`W = I`) its
  eigenvalues lie in [0, 1]; it is not idempotent, and a row with
  :math:`0 < h_i < 1` is protected from lower levels only in the branches where it
  is on (the price of continuity).

Blending the per-level inverse instead (:math:`J_k N_{k-1}` with an
H-pseudo-inverse at each level) would leave a non-idempotent :math:`N_k` whose small
eigenvalues (:math:`\sim 1 - h`) the next level's pseudo-inverse amplifies: its
correction grows like :math:`1 / (1 - h)` as a row blends in, a jump in disguise.
The sum has :math:`2^t` terms for :math:`t` blending rows; past
:data:`MAX_BLENDING_ROWS` the activations of the lowest-priority blending rows are
rounded (a documented degradation, never a failure; higher levels keep blending).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from vlink.exceptions import InvalidInput
from vlink.solvers.levels import Level, LevelResult, Solution, Status, check_levels
from vlink.solvers.solver import fixed_variables_level, register_solver
from vlink.solvers.pseudo_inverse import (
    RCOND,
    batched_inverted_singular_values,
    check_rcond,
    inverted_singular_values,
    weight_factor,
)
from vlink.solvers.scaling import beyond_the_doubles, exponent, largest, scaled, scaled_number, unscaled_answer
from vlink.validation import as_float, as_matrix, as_vector

# Most rows blended at once over the whole stack (0 < h < 1): the sum has 2^t active
# sets, each one plain recursion (16 here). 10 (1024 recursions) made a 3-link samm
# step's p95 ~90 ms; a control loop needs a bounded step, so past 4 the lowest-priority
# blending rows are rounded, a documented degradation rather than a failure (the
# command is continuous while at most 4 rows blend at once).
MAX_BLENDING_ROWS = 4
# No blending rows (a level whose activations are all ones).
_NONE = np.zeros(0, dtype=int)

# For t <= MAX_BLENDING_ROWS blending rows, (2^t, t): subset s has row i on if bit i of s is set.
_SUBSETS = tuple(((np.arange(2**t)[:, None] >> np.arange(t)) & 1).astype(bool) for t in range(MAX_BLENDING_ROWS + 1))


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
            ``None`` for all ones), for continuous transitions (module docstring);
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
    kept (no copies of every :math:`v_k` and :math:`N_k`). ``activations``: per level
    ``None`` or checked :math:`h`: binary activations drop the rows with
    :math:`h = 0` (all ones is the plain step, bit for bit); any :math:`0 < h < 1`
    sends the stack to :func:`_blended_recursion`.
    """
    if activations is not None and not all(h is None or ((h == 0.0) | (h == 1.0)).all() for h in activations):
        return _blended_recursion(tasks, n, L, damping, damping_threshold, rcond, record, activations)
    v = np.zeros(n)
    N: np.ndarray | None = None  # N_0 = I, not formed until a level needs J N
    steps: list[np.ndarray] = []
    projectors: list[np.ndarray] = []
    ranks: list[int] = []
    dampings: list[float] = []
    for index, (J, xdot) in enumerate(tasks):
        h = None if activations is None else activations[index]
        if h is not None and not np.all(h == 1.0):  # binary: the rows with h = 0 are not there
            J, xdot = J[h == 1.0], xdot[h == 1.0]
        v, N, rank, lam = _plain_level(J, xdot, v, N, n, L, damping, damping_threshold, rcond)
        if record:
            steps.append(v.copy())
            projectors.append(np.eye(n) if N is None else N.copy())
            ranks.append(rank)
            dampings.append(lam)
    return PriorityResult(v, tuple(steps), tuple(projectors), tuple(ranks), tuple(dampings))


def _plain_level(
    J: np.ndarray,
    xdot: np.ndarray,
    v: np.ndarray,
    N: np.ndarray | None,
    n: int,
    L: np.ndarray | None,
    damping: float,
    damping_threshold: float | None,
    rcond: float,
) -> tuple[np.ndarray, np.ndarray | None, int, float]:
    r"""One level of the plain recursion: the new :math:`v_k`, :math:`N_k`, rank, damping.

    The level is first divided by :math:`s = 2^p`, the power of two of its largest
    entry (:mod:`vlink.solvers.scaling`): :math:`(J/s, \dot x/s)` asks the same
    :math:`v` (:math:`(J N / s)^\# = s (J N)^\#`) and the same :math:`N_k`, and every
    number in the task's units scales alike (:math:`\lambda/s`, :math:`\epsilon/s`;
    the damping returned is back in task units). The SVD then sees entries near 1,
    never near the under- or overflow of their squares (a Gaussian-force level around
    1e-200 is solved as one around 1), and ``J`` in [1, 2) is left as it is, bit for bit.
    """
    if J.shape[0] == 0:  # no rows: v and N stay (what a zero-size inverse gives)
        return v, N, 0, 0.0
    power = exponent(largest(J))
    if power:
        target = scaled(xdot, -power)
        if not np.isfinite(target).all():  # xdot / s ~ x beyond the doubles (J near 1e-300, xdot near 1)
            raise beyond_the_doubles("levels", f"a level of largest entry 2^{power} asking xdot/J of 2^{exponent(largest(xdot)) - power}")
        v, N, rank, lam = _plain_level(
            scaled(J, -power), target, v, N, n, L, scaled_number(damping, -power),
            None if damping_threshold is None else scaled_number(damping_threshold, -power), rcond,
        )
        return v, N, rank, scaled_number(lam, power)
    JN = J if N is None else J @ N
    if N is None:  # J N L is J L: its one SVD gives the scale too
        U, sigma, Vt = np.linalg.svd(J if L is None else J @ L, full_matrices=False)
        scale = float(sigma[0])
    else:
        JL, JNL = (J, JN) if L is None else (J @ L, JN @ L)
        U, sigma, Vt = np.linalg.svd(np.stack((JL, JNL)), full_matrices=False)
        scale = float(sigma[0, 0])  # ||J L||_2, the level's own scale
        U, sigma, Vt = U[1], sigma[1], Vt[1]
    inverse, keep, rank, lam = inverted_singular_values(sigma, scale, rcond, damping, damping_threshold)
    correction = _inverse_from_svd(L, U, Vt, inverse)
    if lam > 0.0:  # the projector always takes the undamped inverse
        inverse[keep] = sigma[keep] / (sigma[keep] ** 2)
        exact = _inverse_from_svd(L, U, Vt, inverse)
    else:
        exact = correction
    v = v + correction @ (xdot - J @ v)
    N = (np.eye(n) if N is None else N) - exact @ JN
    return v, N, rank, lam


def _blended_recursion(
    tasks: Sequence[tuple[np.ndarray, np.ndarray]],
    n: int,
    L: np.ndarray | None,
    damping: float,
    damping_threshold: float | None,
    rcond: float,
    record: bool,
    activations: Sequence[np.ndarray | None],
) -> PriorityResult:
    r"""The activation-weighted sum over active sets (module docstring).

    A tree over the levels: each branch is one active set so far, with its weight
    :math:`w_P`, its :math:`v` and its projector (an exact one, the plain law on its
    rows); a level with :math:`t` blending rows splits every branch in :math:`2^t`.
    Levels above the first blending row have one branch, so they are solved once and
    shared. All the branches of a level are solved together (:func:`_branched_level`:
    one batched SVD), so a blend multiplies the arithmetic, not the number of calls.
    The command and the recorded :math:`v_k`, :math:`N_k` are the weighted sums over
    the branches; ranks are those of the branch with every row of :math:`h > 0`
    active, dampings the largest of any branch.
    """
    activations = _capped(activations, [J.shape[0] for J, _ in tasks])
    # Every branch at once: weights (B,), commands (B, n), projectors (B, n, n) (None:
    # every one is I), and the index of the branch with every blending row so far active.
    weights = np.ones(1)
    V = np.zeros((1, n))
    N: np.ndarray | None = None
    full = 0
    steps, projectors, ranks, dampings = [], [], [], []
    for index, (J, xdot) in enumerate(tasks):
        h = activations[index]
        if h is None:
            blending = _NONE
        else:
            on = h > 0.0  # h = 0: the row is not there at all
            if not on.all():
                J, xdot, h = J[on], xdot[on], h[on]
            blending = (h < 1.0).nonzero()[0]
        rank, lam_max = 0, 0.0
        if J.shape[0] and not blending.size and weights.size == 1:
            # Above the first blending row: one branch, the plain level (shared by all below).
            v, N_1, rank, lam_max = _plain_level(J, xdot, V[0], None if N is None else N[0], n, L, damping,
                                                 damping_threshold, rcond)
            V, N = v[None, :], None if N_1 is None else N_1[None]
        elif J.shape[0]:  # a level without rows leaves every branch as it is
            masks = None
            if blending.size and h is not None:
                chosen = _SUBSETS[blending.size]  # capped: at most MAX_BLENDING_ROWS blending rows
                masks = np.empty((chosen.shape[0], h.size), dtype=bool)
                masks[:] = h == 1.0
                masks[:, blending] = chosen
                blend = h[blending]
                subset_weights = np.where(chosen, blend, 1.0 - blend).prod(axis=1)
                weights = (weights[:, None] * subset_weights).ravel()
                full = (full + 1) * chosen.shape[0] - 1  # branch-major; the last subset has every row on
            V, N, branch_ranks, lams = _branched_level(J, xdot, masks, V, N, n, L, damping, damping_threshold, rcond)
            if record:
                rank, lam_max = int(branch_ranks[full]), float(lams.max())
        if record:
            steps.append(weights @ V)
            projectors.append(np.eye(n) if N is None else np.tensordot(weights, N, axes=1))
            ranks.append(rank)
            dampings.append(lam_max)
    return PriorityResult(weights @ V, tuple(steps), tuple(projectors), tuple(ranks), tuple(dampings))


def _branched_level(
    J: np.ndarray,
    xdot: np.ndarray,
    masks: np.ndarray | None,
    V: np.ndarray,
    N: np.ndarray | None,
    n: int,
    L: np.ndarray | None,
    damping: float,
    damping_threshold: float | None,
    rcond: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r""":func:`_plain_level` for every branch (``V``: ``(B, n)``, ``N``: ``(B, n, n)`` or
    ``None`` for all :math:`I`) and every row subset (``masks``: ``(S, m)``; ``None``
    for the one subset of every row) at once.

    Each subset's level is ``J`` with the rows it leaves out set to zero: a zero row
    adds a zero singular value (dropped by the rank decision, whose reference
    :math:`\|J_P L\|` it does not change) and a zero column to the inverse, and its
    right-hand side is zero too, so the answer is that of the subset's own rows, up
    to round-off. The level is scaled once by the power of two of its largest entry
    (exact: the same numbers as scaling each subset by its own). One SVD call takes
    every subset's :math:`J_P L` (its scale) and every branch's :math:`J_P N L`.
    Returns ``(V, N, ranks, dampings)`` of the ``B * S`` new branches, branch-major.
    """
    power = exponent(largest(J))
    if power:
        given = xdot
        J, xdot = scaled(J, -power), scaled(xdot, -power)
        if not np.isfinite(xdot).all():  # xdot / s ~ x beyond the doubles (J near 1e-300, xdot near 1)
            raise beyond_the_doubles("levels", f"a level of largest entry 2^{power} asking xdot/J of "
                                     f"2^{exponent(largest(given)) - power}")
        damping = scaled_number(damping, -power)
        damping_threshold = None if damping_threshold is None else scaled_number(damping_threshold, -power)
    m = J.shape[0]
    if masks is None:
        rows, targets = J[None], xdot[None]  # (1, m, n), (1, m)
    else:
        rows, targets = J[None, :, :] * masks[:, :, None], xdot[None, :] * masks  # (S, m, n), (S, m)
    subsets, branches = rows.shape[0], V.shape[0]
    count = branches * subsets
    # (B * S, m, n), branch-major: branch b's subsets s at b * S + s.
    JN = np.broadcast_to(rows, (count, m, n)) if N is None else np.matmul(rows[None], N[:, None]).reshape(count, m, n)
    JL = rows if L is None else rows @ L
    JNL = JN if L is None else JN @ L
    U, sigma, Vt = np.linalg.svd(np.concatenate((JL, JNL)), full_matrices=False)
    scale = _tiled(sigma[:subsets, 0], branches)  # ||J_P L||, per branch
    U, sigma, Vt = U[subsets:], sigma[subsets:], Vt[subsets:]
    # Each subset's real rows (the others are zero): at most that many singular values are kept.
    # Without masks every subset has all m rows, at least as many as its singular values: no cap.
    real_rows = None if masks is None else _tiled(masks.sum(axis=1), branches)
    inverse, keep, ranks, lams = batched_inverted_singular_values(sigma, scale, rcond, damping, damping_threshold,
                                                                  rows=real_rows)
    VtT, Ut = Vt.transpose(0, 2, 1), U.transpose(0, 2, 1)
    if L is not None:
        VtT = L @ VtT
    # v + L V Sigma^# U^T (xdot_P - J_P v), each branch and subset at once.
    residual = _tiled(targets, branches) - np.einsum("smn,bn->bsm", rows, V).reshape(count, m)
    V_new = (V if subsets == 1 else V.repeat(subsets, axis=0)) + np.einsum(
        "cnr,cr->cn", VtT, inverse * np.einsum("crm,cm->cr", Ut, residual))
    if lams.any():  # the projector always takes the undamped inverse (lams >= 0)
        inverse = np.zeros_like(sigma)
        np.divide(sigma, sigma**2, out=inverse, where=keep)
    N_old = np.eye(n)[None] if N is None else (N if subsets == 1 else N.repeat(subsets, axis=0))
    N_new = N_old - (VtT * inverse[:, None, :]) @ (Ut @ JN)
    if power and lams.any():
        with np.errstate(over="ignore", under="ignore"):
            lams = np.ldexp(lams, power)  # back in task units, as scaled_number does one by one
    return V_new, N_new, ranks, lams


def _tiled(array: np.ndarray, copies: int) -> np.ndarray:
    """``np.tile(array, (copies, 1, ...))`` along the first axis (``array`` itself for one copy)."""
    return array if copies == 1 else np.concatenate((array,) * copies)


def _capped(activations: Sequence[np.ndarray | None], rows: Sequence[int]) -> list[np.ndarray | None]:
    """At most :data:`MAX_BLENDING_ROWS` activations strictly inside (0, 1): past it the
    blending rows of the lowest priority are rounded (the sum has 2^t terms for t
    blending rows). Rounding from the bottom keeps priorities: rows added below can
    never change how a higher level's rows blend."""
    found = [(k, i) for k, h in enumerate(activations) if h is not None
             for i in ((h > 0.0) & (h < 1.0)).nonzero()[0]]
    if len(found) <= MAX_BLENDING_ROWS:
        return list(activations)
    capped = [None if h is None else h.copy() for h in activations]
    for k, i in found[MAX_BLENDING_ROWS:]:  # found is in stack order: highest priority first
        row = capped[k]
        if row is not None:
            row[i] = np.round(row[i])
    return capped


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
    :func:`_plain_level`), so the law's answer does not depend on the levels' scale.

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
        given: list[np.ndarray | None] = [None if (level.activation == 1.0).all() else level.activation
                                          for level in levels]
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
        return Solution(
            x=x,
            status=Status.OPTIMAL,
            method=self.method,
            levels=results,
            solve_time=time.perf_counter() - start,
        )


def _make_priority(weights: Any = None, damping: float = 0.0, damping_threshold: float | None = None,
                   rcond: float = RCOND, **unused: Any) -> PrioritySolver:
    return PrioritySolver(weights=weights, damping=damping, damping_threshold=damping_threshold, rcond=rcond)


register_solver("priority", _make_priority)
