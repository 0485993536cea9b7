r"""The ``priority`` law's level, compiled: everything around its one SVD (:mod:`vlink.compiled`).

A level of the recursion (:func:`~vlink.solvers.priority_level.plain_level`, and every
branch and row subset of a blended one, :func:`~vlink.solvers.priority_blend.branched_level`)
is, with :math:`W = I`:

1. :func:`projected_rows`: the level divided by :math:`s = 2^p`, the power of two of its
   largest entry (:mod:`vlink.solvers.scaling`), each subset's rows (the rows it leaves
   out zero), and each branch's :math:`J_P N_b`: the matrices of the SVD;
2. numpy's batched SVD of those (LAPACK; kept out of the kernels, whose ``np.linalg``
   would import SciPy);
3. :func:`level_update`: the rank decision and the (damped) inverse of the singular values
   (:func:`~vlink.solvers.pseudo_inverse.batched_inverted_singular_values`' formulas, row by
   row), :math:`v + V \Sigma^\# U^T (\dot x_P - J_P v)` and
   :math:`N - V \Sigma^+ U^T J_P N` with the undamped inverse.

The formulas are those of the numpy path, which the weighted law (:math:`W \ne I`) keeps;
the sums run in another order than BLAS's, so the numbers agree to round-off
(tests/test_priority_kernels.py). A kept singular value is one above ``rcond`` times the
subset's :math:`\|J_P\|_2` (and, in a subset, among its real rows' count): the kept ones
are a prefix of the descending values, so the loops stop at the rank.
"""

from __future__ import annotations

import math

import numpy as np

from vlink.compiled import interruptible, kernel
from vlink.solvers.pseudo_inverse import SAFE_DAMPING  # past it lambda^2 would overflow (a compile-time constant here)
from vlink.solvers.scaling import beyond_the_doubles, exponent, largest, scaled_number


@kernel
def projected_rows(J: np.ndarray, xdot: np.ndarray, masks: np.ndarray, N: np.ndarray,
                   branches: int) -> tuple[np.ndarray, np.ndarray, int, bool]:
    r"""``(matrices, targets, p, finite)`` of one level (module docstring, step 1).

    ``masks`` ``(S, m)``: the rows each subset keeps; ``N`` ``(B, n, n)``, or ``(0, n, n)``
    when every branch's projector is the identity. ``matrices`` holds the subsets' scaled
    rows ``J_P / s``, then (when ``N`` is given) each branch's ``J_P N_b / s``, branch-major
    (branch ``b``'s subset ``s`` at ``S + b S + s``); ``targets`` the subsets' ``xdot_P / s``;
    ``finite`` whether those are (``xdot / s`` may pass the largest double when ``J`` is tiny).
    """
    m, n = J.shape
    subsets = masks.shape[0]
    top = 0.0
    for i in range(m):
        for j in range(n):
            a = abs(J[i, j])
            if a > top:
                top = a
    power = 0
    if top != 0.0 and math.isfinite(top):  # scaling.exponent: 2^p <= top < 2^(p+1)
        power = math.frexp(top)[1] - 1
    projected = N.shape[0] > 0
    count = branches * subsets
    matrices = np.empty((subsets + (count if projected else 0), m, n))
    targets = np.empty((subsets, m))
    finite = True
    for s in range(subsets):
        for i in range(m):
            on = 1.0 if masks[s, i] else 0.0  # a left-out row is J's times 0, as J * mask gives it
            target = math.ldexp(xdot[i], -power) * on if power else xdot[i] * on
            targets[s, i] = target
            if not math.isfinite(target):
                finite = False
            for j in range(n):
                matrices[s, i, j] = (math.ldexp(J[i, j], -power) if power else J[i, j]) * on
    if projected:
        for b in range(branches):
            for s in range(subsets):
                out = subsets + b * subsets + s
                for i in range(m):
                    for j in range(n):
                        total = 0.0
                        for k in range(n):
                            total += matrices[s, i, k] * N[b, k, j]
                        matrices[out, i, j] = total
    return matrices, targets, power, finite


@kernel
def level_update(matrices: np.ndarray, targets: np.ndarray, real: np.ndarray, U: np.ndarray, sigma: np.ndarray,
                 Vt: np.ndarray, V: np.ndarray, N: np.ndarray, damping: float, threshold: float, rcond: float,
                 projector: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""``(V, N, ranks, dampings)`` of the level's ``B * S`` new branches (module docstring, step 3).

    ``matrices``, ``targets``: :func:`projected_rows`'; ``real`` ``(S,)``: each subset's
    count of real rows; ``U, sigma, Vt``: the SVD of ``matrices``; ``V`` ``(B, n)`` and ``N``
    (``(B, n, n)``, or ``(0, n, n)`` for identities) the branches so far. ``damping`` and
    ``threshold`` (NaN: none, a constant damping) are in the scaled level's units, and so are
    the dampings returned. Without ``projector`` the new ``N`` is ``(0, n, n)``.
    """
    subsets, m = targets.shape
    branches, n = V.shape
    rank_max = sigma.shape[1]
    projected = N.shape[0] > 0
    count = branches * subsets
    V_new = np.empty((count, n))
    N_new = np.empty((count if projector else 0, n, n))
    ranks = np.zeros(count, dtype=np.int64)
    dampings = np.zeros(count)
    inverse = np.zeros(rank_max)
    exact = np.zeros(rank_max)
    coefficients = np.zeros(rank_max)
    residual = np.zeros(m)
    spans = np.zeros((rank_max, n))
    for b in range(branches):
        for s in range(subsets):
            c = b * subsets + s
            k = subsets + c if projected else s  # the SVD of this branch's J_P N (J_P itself for N = I)
            reference = sigma[s, 0]  # ||J_P||_2, the subset's own scale
            rank = 0
            if reference != 0.0:
                while rank < rank_max and rank < real[s] and sigma[k, rank] > rcond * reference:
                    rank += 1
            # The damping: constant, or singular-value dependent (pseudo_inverse.adaptive_damping);
            # a subset without real rows gets none (as a level without rows).
            lam = damping
            if not math.isnan(threshold):
                smallest = sigma[k, rank - 1] if rank > 0 else 0.0
                if smallest >= threshold:
                    lam = 0.0
                else:
                    ratio = min(smallest / threshold, 1.0)
                    lam = damping * math.sqrt(1.0 - ratio * ratio)
            if real[s] == 0:
                lam = 0.0
            ranks[c], dampings[c] = rank, lam
            for i in range(rank):
                value = sigma[k, i]
                exact[i] = value / (value * value)
                if lam <= SAFE_DAMPING:
                    inverse[i] = value / (value * value + lam * lam)
                elif value >= lam:  # pseudo_inverse.damped_inverse: no square formed
                    ratio = lam / value
                    inverse[i] = 1.0 / (value * (1.0 + ratio * ratio))
                else:
                    ratio = value / lam
                    inverse[i] = (ratio / lam) / (1.0 + ratio * ratio)
            # v + V Sigma^# U^T (xdot_P - J_P v): the residual against the subset's own rows.
            for i in range(m):
                total = 0.0
                for j in range(n):
                    total += matrices[s, i, j] * V[b, j]
                residual[i] = targets[s, i] - total
            for l in range(rank):
                total = 0.0
                for i in range(m):
                    total += U[k, i, l] * residual[i]
                coefficients[l] = inverse[l] * total
            for j in range(n):
                total = V[b, j]
                for l in range(rank):
                    total += Vt[k, l, j] * coefficients[l]
                V_new[c, j] = total
            if not projector:
                continue
            # N - V Sigma^+ U^T (J_P N), the undamped inverse: U^T (J_P N) first (rank x n).
            for l in range(rank):
                for j in range(n):
                    total = 0.0
                    for i in range(m):
                        total += U[k, i, l] * matrices[k, i, j]
                    spans[l, j] = exact[l] * total
            for p in range(n):
                for q in range(n):
                    total = 0.0
                    for l in range(rank):
                        total += Vt[k, l, p] * spans[l, q]
                    before = N[b, p, q] if projected else (1.0 if p == q else 0.0)
                    N_new[c, p, q] = before - total
    return V_new, N_new, ranks, dampings


# Per row count m: every row kept, (1, m) (the plain level's one subset); per n: the
# (0, n, n) that stands for every branch's N = I.
_EVERY_ROW: dict[int, tuple[np.ndarray, np.ndarray]] = {}
_IDENTITIES: dict[int, np.ndarray] = {}


@interruptible
def compiled_level(J: np.ndarray, xdot: np.ndarray, masks: np.ndarray | None, V: np.ndarray, N: np.ndarray | None,
                   damping: float, damping_threshold: float | None, rcond: float,
                   projector: bool) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
    r"""One level with :math:`W = I` for every branch (``V`` ``(B, n)``, ``N`` ``(B, n, n)`` or
    ``None``: all :math:`I`) and row subset (``masks`` ``(S, m)``, ``None``: every row): the
    ``(V, N, ranks, dampings)`` of the ``B * S`` new branches, branch-major, the dampings in
    task units (:func:`~vlink.solvers.priority_blend.branched_level`'s return; ``N`` is
    ``None`` without ``projector``).

    Raises:
        InvalidInput: ``xdot / s`` beyond the doubles (a level of tiny ``J`` asking a huge ``x``).
    """
    m, n = J.shape
    # One array type for the kernels (numba compiles a version per type): C-ordered and writable.
    if not (J.flags.c_contiguous and J.flags.writeable):
        J = np.array(J, order="C")
    if not (xdot.flags.c_contiguous and xdot.flags.writeable):
        xdot = np.array(xdot, order="C")
    if masks is None:
        every = _EVERY_ROW.get(m)
        if every is None:
            every = _EVERY_ROW[m] = (np.ones((1, m), dtype=bool), np.array([m]))
        masks, real = every
    else:
        real = masks.sum(axis=1)
    identities = _IDENTITIES.get(n)
    if identities is None:
        identities = _IDENTITIES[n] = np.zeros((0, n, n))
    projectors = identities if N is None else N
    matrices, targets, power, finite = projected_rows(J, xdot, masks, projectors, V.shape[0])
    if not finite:  # xdot / s ~ x beyond the doubles (J near 1e-300, xdot near 1)
        raise beyond_the_doubles("levels", f"a level of largest entry 2^{power} asking xdot/J of "
                                 f"2^{exponent(largest(xdot)) - power}")
    U, sigma, Vt = np.linalg.svd(matrices, full_matrices=False)
    threshold = math.nan if damping_threshold is None else scaled_number(damping_threshold, -power)
    V_new, N_new, ranks, dampings = level_update(matrices, targets, real, U, sigma, Vt, V, projectors,
                                                 scaled_number(damping, -power), threshold, rcond, projector)
    if power and dampings.any():
        with np.errstate(over="ignore", under="ignore"):
            dampings = np.ldexp(dampings, power)  # back in task units, as scaled_number does one by one
    return V_new, N_new if projector else None, ranks, dampings


@kernel
def svd_each(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """numpy's batched ``svd(matrices, full_matrices=False)``, matrix by matrix (the same LAPACK routine)."""
    count, m, n = matrices.shape
    r = min(m, n)
    U, sigma, Vt = np.empty((count, m, r)), np.empty((count, r)), np.empty((count, r, n))
    for c in range(count):
        u, values, vt = np.linalg.svd(matrices[c], full_matrices=False)
        U[c], sigma[c], Vt[c] = u, values, vt
    return U, sigma, Vt


@kernel
def recursion(J: np.ndarray, xdot: np.ndarray, starts: np.ndarray, h: np.ndarray, damping: float, threshold: float,
              rcond: float, last: int) -> tuple[np.ndarray, int, int]:
    r"""The whole recursion with :math:`W = I`, blended or not: ``(x, level, p)``.

    ``J`` ``(M, n)``, ``xdot`` ``(M,)``: every level's rows, level ``k`` at ``starts[k]:starts[k + 1]``;
    ``h`` ``(M,)`` their activations (1 where none; at most
    :data:`~vlink.solvers.priority_blend.MAX_BLENDING_ROWS` strictly inside (0, 1), capped by the
    caller); ``last``: the last level with rows, which forms no projector. The steps of
    :func:`~vlink.solvers.priority_blend.blended_recursion` without its record: a row of
    :math:`h = 0` is not there, each level's :math:`t` blending rows split every branch in
    :math:`2^t` subsets of weight :math:`\prod h \prod (1 - h)`, and each level is
    :func:`projected_rows`, one SVD per matrix, :func:`level_update`. ``level`` is -1, or the
    level whose ``xdot / s`` passes the largest double (then ``p`` is its power and ``x`` void).
    """
    n = J.shape[1]
    weights = np.ones(1)
    V = np.zeros((1, n))
    N = np.zeros((0, n, n))  # every branch's N is I
    for k in range(starts.size - 1):
        begin, end = starts[k], starts[k + 1]
        m = 0
        for i in range(begin, end):
            if h[i] > 0.0:
                m += 1
        if m == 0:  # a level without rows leaves every branch as it is
            continue
        rows, targets, active = np.empty((m, n)), np.empty(m), np.empty(m)
        blending = 0
        row = 0
        for i in range(begin, end):
            if h[i] > 0.0:
                rows[row], targets[row], active[row] = J[i], xdot[i], h[i]
                if h[i] < 1.0:
                    blending += 1
                row += 1
        subsets = 1 << blending
        masks = np.ones((subsets, m), dtype=np.bool_)
        if blending:
            chosen = np.ones(subsets)
            for s in range(subsets):
                bit = 0
                for i in range(m):
                    if active[i] < 1.0:
                        on = (s >> bit) & 1 == 1  # subset s has blending row `bit` on if bit `bit` of s is set
                        masks[s, i] = on
                        chosen[s] *= active[i] if on else 1.0 - active[i]
                        bit += 1
            grown = np.empty(weights.size * subsets)
            for b in range(weights.size):
                for s in range(subsets):
                    grown[b * subsets + s] = weights[b] * chosen[s]
            weights = grown
        matrices, scaled_targets, power, finite = projected_rows(rows, targets, masks, N, V.shape[0])
        if not finite:
            return np.zeros(n), k, power
        real = np.zeros(subsets, dtype=np.int64)
        for s in range(subsets):
            for i in range(m):
                if masks[s, i]:
                    real[s] += 1
        U, sigma, Vt = svd_each(matrices)
        lam = math.ldexp(damping, -power) if power and damping != 0.0 else damping
        epsilon = math.ldexp(threshold, -power) if power and not math.isnan(threshold) else threshold
        V, N_new, _, _ = level_update(matrices, scaled_targets, real, U, sigma, Vt, V, N, lam, epsilon, rcond,
                                      k != last)
        if k != last:
            N = N_new
    x = np.zeros(n)
    for b in range(weights.size):
        for j in range(n):
            x[j] += weights[b] * V[b, j]
    return x, -1, 0


@interruptible
def compiled_recursion(tasks: list[tuple[np.ndarray, np.ndarray]], n: int, damping: float,
                       damping_threshold: float | None, rcond: float,
                       activations: list[np.ndarray | None] | None) -> np.ndarray:
    """The command of the recursion with :math:`W = I` (:func:`recursion`, one compiled call).

    ``tasks``: checked ``(J_k, xdot_k)``; ``activations``: per level ``None`` or its checked
    :math:`h` (None: every level fully active). The blending rows past
    :data:`~vlink.solvers.priority_blend.MAX_BLENDING_ROWS` are rounded from the lowest
    priority up, as :func:`~vlink.solvers.priority_blend.capped` does.

    Raises:
        InvalidInput: a level's ``xdot / s`` beyond the doubles.
    """
    from vlink.solvers.priority_blend import MAX_BLENDING_ROWS

    counts = [J.shape[0] for J, _ in tasks]
    if not sum(counts):
        return np.zeros(n)
    # Fresh C-ordered, writable arrays whatever the levels are (read-only views of the task
    # stack's rows, say): numba compiles one version per array type, so the kernel sees one.
    J = np.concatenate([J for J, _ in tasks])
    xdot = np.concatenate([xdot for _, xdot in tasks])
    if activations is None:
        h = np.ones(J.shape[0])
    else:
        h = np.concatenate([np.ones(count) if a is None else a for a, count in zip(activations, counts)])
        blending = np.flatnonzero((h > 0.0) & (h < 1.0))  # in stack order: highest priority first
        if blending.size > MAX_BLENDING_ROWS:
            h = h.copy()
            h[blending[MAX_BLENDING_ROWS:]] = np.round(h[blending[MAX_BLENDING_ROWS:]])
    starts = np.concatenate(([0], np.cumsum(counts)))
    last = max(k for k, count in enumerate(counts) if count)
    x, level, power = recursion(J, xdot, starts, h, damping, math.nan if damping_threshold is None else
                                damping_threshold, rcond, last)
    if level >= 0:
        given = xdot[starts[level]:starts[level + 1]][h[starts[level]:starts[level + 1]] > 0.0]
        raise beyond_the_doubles("levels", f"a level of largest entry 2^{power} asking xdot/J of "
                                 f"2^{exponent(largest(given)) - power}")
    return x



def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels the solver runs, on a small blended stack:
    at a solver's construction, not in its first control step (a first compile takes seconds)."""
    J = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    compiled_recursion([(J, np.ones(2)), (J[:1], np.ones(1))], 3, 0.1, 0.5, 1e-9, [None, np.array([0.5])])
