r"""Continuous transitions of the ``priority`` law (:mod:`vlink.solvers.priority`).

The activation-weighted inverse of Mansard, Remazeilles & Chaumette 2009,
"Continuity of varying-feature-set control laws", IEEE Trans. Automatic Control
54(11): 2493-2505. A row that appears or disappears changes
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
:math:`v_K(P)` the plain recursion on those rows alone (exact projectors, rank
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

from collections.abc import Sequence

import numpy as np

from vlink.solvers.priority_level import PriorityResult, plain_level
from vlink.solvers.pseudo_inverse import batched_inverted_singular_values
from vlink.solvers.scaling import beyond_the_doubles, exponent, largest, scaled, scaled_number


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


def blended_recursion(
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
    shared. All the branches of a level are solved together (:func:`branched_level`:
    one batched SVD), so a blend multiplies the arithmetic, not the number of calls.
    The command and the recorded :math:`v_k`, :math:`N_k` are the weighted sums over
    the branches; ranks are those of the branch with every row of :math:`h > 0`
    active, dampings the largest of any branch.
    """
    activations = capped(activations, [J.shape[0] for J, _ in tasks])
    # Every branch at once: weights (B,), commands (B, n), projectors (B, n, n) (None:
    # every one is I), and the index of the branch with every blending row so far active.
    weights = np.ones(1)
    V = np.zeros((1, n))
    N: np.ndarray | None = None
    full = 0
    steps, projectors, ranks, dampings = [], [], [], []
    # Without record the last level with rows needs no projector (no level below reads it).
    last = -1 if record else max((k for k, (J, _) in enumerate(tasks) if J.shape[0]), default=-1)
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
            v, N_1, rank, lam_max = plain_level(J, xdot, V[0], None if N is None else N[0], n, L, damping,
                                                 damping_threshold, rcond, index != last)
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
            V, N, branch_ranks, lams = branched_level(J, xdot, masks, V, N, n, L, damping, damping_threshold, rcond,
                                                      index != last)
            if record:
                rank, lam_max = int(branch_ranks[full]), float(lams.max())
        if record:
            steps.append(weights @ V)
            projectors.append(np.eye(n) if N is None else np.tensordot(weights, N, axes=1))
            ranks.append(rank)
            dampings.append(lam_max)
    return PriorityResult(weights @ V, tuple(steps), tuple(projectors), tuple(ranks), tuple(dampings))


def branched_level(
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
    projector: bool = True,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
    r""":func:`plain_level` for every branch (``V``: ``(B, n)``, ``N``: ``(B, n, n)`` or
    ``None`` for all :math:`I`) and every row subset (``masks``: ``(S, m)``; ``None``
    for the one subset of every row) at once.

    Each subset's level is ``J`` with the rows it leaves out set to zero: a zero row
    adds a zero singular value (dropped by the rank decision, whose reference
    :math:`\|J_P L\|` it does not change) and a zero column to the inverse, and its
    right-hand side is zero too, so the answer is that of the subset's own rows, up
    to round-off. The level is scaled once by the power of two of its largest entry
    (exact: the same numbers as scaling each subset by its own). One SVD call takes
    every subset's :math:`J_P L` (its scale) and every branch's :math:`J_P N L`.
    Returns ``(V, N, ranks, dampings)`` of the ``B * S`` new branches, branch-major;
    without ``projector`` (the last level of a stack whose projectors are not kept)
    the new ``N`` is not formed (``None``).
    """
    if L is None:  # W = I: the compiled level (vlink.solvers.priority_kernels), the same formulas
        from vlink.solvers.priority_kernels import compiled_level

        return compiled_level(J, xdot, masks, V, N, damping, damping_threshold, rcond, projector)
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
    scale = tiled(sigma[:subsets, 0], branches)  # ||J_P L||, per branch
    U, sigma, Vt = U[subsets:], sigma[subsets:], Vt[subsets:]
    # Each subset's real rows (the others are zero): at most that many singular values are kept.
    # Without masks every subset has all m rows, at least as many as its singular values: no cap.
    real_rows = None if masks is None else tiled(masks.sum(axis=1), branches)
    inverse, keep, ranks, lams = batched_inverted_singular_values(sigma, scale, rcond, damping, damping_threshold,
                                                                  rows=real_rows)
    VtT, Ut = Vt.transpose(0, 2, 1), U.transpose(0, 2, 1)
    if L is not None:
        VtT = L @ VtT
    # v + L V Sigma^# U^T (xdot_P - J_P v), each branch and subset at once.
    residual = tiled(targets, branches) - np.einsum("smn,bn->bsm", rows, V).reshape(count, m)
    V_new = (V if subsets == 1 else V.repeat(subsets, axis=0)) + np.einsum(
        "cnr,cr->cn", VtT, inverse * np.einsum("crm,cm->cr", Ut, residual))
    N_new = None
    if projector:
        if lams.any():  # the projector always takes the undamped inverse (lams >= 0)
            inverse = np.zeros_like(sigma)
            np.divide(sigma, sigma**2, out=inverse, where=keep)
        N_old = np.eye(n)[None] if N is None else (N if subsets == 1 else N.repeat(subsets, axis=0))
        N_new = N_old - (VtT * inverse[:, None, :]) @ (Ut @ JN)
    if power and lams.any():
        with np.errstate(over="ignore", under="ignore"):
            lams = np.ldexp(lams, power)  # back in task units, as scaled_number does one by one
    return V_new, N_new, ranks, lams


def tiled(array: np.ndarray, copies: int) -> np.ndarray:
    """``np.tile(array, (copies, 1, ...))`` along the first axis (``array`` itself for one copy)."""
    return array if copies == 1 else np.concatenate((array,) * copies)


def capped(activations: Sequence[np.ndarray | None], rows: Sequence[int]) -> list[np.ndarray | None]:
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
