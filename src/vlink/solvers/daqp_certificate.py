r"""The certificate of backend ``"daqp"`` and the arrays of its DAQP calls, compiled (:mod:`vlink.compiled`).

:func:`vlink.solvers.daqp_hierarchy.certified` proves DAQP's answer ``y`` is the
lexicographic optimum of the normalized stack by its KKT conditions (that module's
docstring, docs/design.md section 3). On a 12-variable stack of ~20 rows its numpy form
was dozens of calls of a microsecond each on small arrays; here it is one kernel,
:func:`verdict`, with the same steps, tolerances and decisions:

1. the bounds: ``y`` outside a bound by more than :data:`ACTIVE_TOL` refuses; the active
   ones become unit rows (``+e_i`` at the upper bound, ``-e_i`` at the lower, multipliers
   :math:`\ge 0`; ``+e_i`` free for equal bounds);
2. the rows' values ``J y - rhs``, the held rows (every equality, the active or violated
   inequalities) and every level's gradient (a column of ``G``; the minimum norm's is ``y``);
3. the held rows, bounds first, made unit (a zero row holds nothing: dropped), and the
   rows independent of the earlier ones by a QR in priority order: LAPACK's unblocked
   Householder QR (dgeqr2, what LAPACK's dgeqrf runs on a matrix this small) written out in the
   kernel, column by column (:func:`_distance`, :func:`_reflect`), ``Q`` never formed (``Q^T g``
   is the reflections applied to ``g``). A distance below :data:`DEPENDENT`, or between
   :data:`UNCERTAIN` and :data:`INDEPENDENT`, drops the row, and the factorization goes on
   without it (the rows before it and the reflections already applied to those after are
   what a QR made again without it gives); one between :data:`DEPENDENT` and
   :data:`UNCERTAIN` refuses (too close to call: ``daqp_hierarchy``'s constants say why).
   Calling LAPACK (numba's ``np.linalg.qr``) cost ~25 us more in a control step, in place:
   its calls, copies and code, not its arithmetic;
4. every level's multipliers from the triangular factor: ``L^T \lambda = -(Q g)`` cut at
   the level's own rows, by back substitution (the numpy form multiplied by ``inv(L)^T``:
   the same numbers to round-off, and the substitution is the better conditioned);
5. the balance and sign tests, and where a sign is wrong the level-by-level rule of the
   numpy form's ``_signs_held`` (a row a level holds with a multiplier above
   :data:`~vlink.solvers.bounds.STRONG_TOL` is free below it).

Where a level needs other multipliers over every held row (dependent rows:
``_signed_balance``, a least-squares loop, rare), the kernel says so (verdict
:data:`SIGNED`) and :func:`detail` gives what that search needs; the search stays numpy,
called from Python. Sums run in loop order, not BLAS's: the numbers agree with the numpy
form to round-off, and the verdicts are the same (tests/test_daqp_certificate.py, against
the numpy form kept in tests/daqp_certificate_reference.py).

Around DAQP's calls (one; a second only where the certificate refuses the first answer),
:func:`daqp_problem` builds the arrays (the first call reads their first rows and sides: no
minimum-norm level) and :func:`shifted` the second's sides (numpy's ``A @ y`` passed in: the sides
are the numpy form's bit for bit, as DAQP's answer depends on their round-off).

Argument types, one compiled version each: ``J`` and ``rhs`` read-only (the prepared
stack's, :func:`vlink.solvers.scaling.normalized_stack`), ``y``, ``lower``, ``upper``
writable, ``is_in`` bool and ``starts`` int64 (the stack's :class:`~vlink.solvers.daqp_hierarchy.Layout`).
"""

from __future__ import annotations

import math

import numpy as np

from vlink.compiled import kernel
from vlink.solvers.bounds import STRONG_TOL

# The certificate's tolerances, explained where they are defined (numba takes them as constants).
from vlink.solvers.daqp_hierarchy import ACTIVE_TOL, BALANCE_TOL, DEPENDENT, INDEPENDENT, INF, SIGN_TOL, UNCERTAIN

# verdict's answers: not certified, certified, or certified if _signed_balance finds other
# multipliers for the levels detail() names.
REFUSED, CERTIFIED, SIGNED = 0, 1, 2


@kernel
def _top(a: float, top: float) -> float:
    """``max(top, a)`` keeping a NaN (numpy's max of a column with a NaN is NaN: no test passes)."""
    if a > top or a != a:
        return a
    return top


@kernel
def _distance(M: np.ndarray, c: int) -> float:
    """``||M[c:, c]||``: what ``|R_cc|`` of the QR will be (LAPACK's ``dlapy2(alpha, dnrm2(below))``)."""
    squares = 0.0
    for j in range(c + 1, M.shape[0]):
        squares += M[j, c] * M[j, c]
    return math.hypot(M[c, c], math.sqrt(squares))


@kernel
def _reflect(M: np.ndarray, c: int, size: int, tau: np.ndarray, norm: float) -> None:
    """Column ``c`` of ``M`` (of its first ``size`` columns) reduced by a Householder reflection, as
    LAPACK's dlarfg and dlarf do (``norm``: :func:`_distance`): ``M[c, c]`` becomes
    ``beta = -sign(alpha) norm``, ``M[c+1:, c]`` the reflection's vector (its first entry 1 implied),
    ``tau[c]`` its factor, and the reflection is applied to columns ``c+1 .. size-1``."""
    n = M.shape[0]
    alpha = M[c, c]
    tau[c] = 0.0
    below = False
    for j in range(c + 1, n):
        below = below or M[j, c] != 0.0
    if not below:  # nothing below the diagonal (dlarfg's xnorm = 0): no reflection, R_cc = alpha
        return
    beta = -math.copysign(norm, alpha)
    tau[c] = (beta - alpha) / beta
    scale = 1.0 / (alpha - beta)
    for j in range(c + 1, n):
        M[j, c] *= scale
    M[c, c] = beta
    _apply_reflection(M, c, tau[c], M, c + 1, size)


@kernel
def _apply_reflection(M: np.ndarray, c: int, factor: float, target: np.ndarray, first: int, end: int) -> None:
    """Reflection ``c`` (its vector ``(1, M[c+1:, c])``, its factor ``tau[c]``) applied to columns
    ``first .. end-1`` of ``target`` (dlarf): each column less ``factor (v^T column) v``."""
    n = M.shape[0]
    for k in range(first, end):
        w = target[c, k]
        for j in range(c + 1, n):
            w += M[j, c] * target[j, k]
        w *= factor
        target[c, k] -= w
        for j in range(c + 1, n):
            target[j, k] -= w * M[j, c]


@kernel
def _certificate(J: np.ndarray, rhs: np.ndarray, y: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 is_in: np.ndarray, starts: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray,
                                                                 np.ndarray, np.ndarray, np.ndarray]:
    """``(verdict, G, rows, sign, ends, needs, freed)``: the module docstring's steps.

    For verdict :data:`SIGNED`: ``rows`` every held unit row (dependent ones included),
    ``sign`` whether its multiplier must be :math:`\\ge 0`, ``ends[k]`` the rows above level
    ``k``, ``needs[k]`` whether level ``k`` must find other multipliers and ``freed[k]`` the rows
    whose sign is free for it. Otherwise only ``verdict`` is meant.
    """
    m, n = J.shape
    levels = starts.size - 1
    G = np.zeros((n, levels + 1))
    # What a verdict other than SIGNED hands back besides G: nothing.
    no_rows, no_flags = np.zeros((0, n)), np.zeros(0, dtype=np.bool_)
    no_ends, no_freed = np.zeros(0, dtype=np.int64), np.zeros((0, 0), dtype=np.bool_)
    # 1. The bounds (ACTIVE_TOL times 1 + |bound| where finite, as PreparedStack's scales).
    bound_column = np.empty(n, dtype=np.int64)
    bound_value = np.empty(n)
    bound_sign = np.empty(n, dtype=np.bool_)
    bounds = 0
    for i in range(n):
        finite_low, finite_high = math.isfinite(lower[i]), math.isfinite(upper[i])
        tol_low = ACTIVE_TOL * (1.0 + (abs(lower[i]) if finite_low else 0.0))
        tol_high = ACTIVE_TOL * (1.0 + (abs(upper[i]) if finite_high else 0.0))
        if y[i] < lower[i] - tol_low or y[i] > upper[i] + tol_high:
            return REFUSED, G, no_rows, no_flags, no_ends, no_flags, no_freed
        at_lower = finite_low and y[i] <= lower[i] + tol_low
        at_upper = finite_high and y[i] >= upper[i] - tol_high
        if at_lower or at_upper:
            bound_column[bounds] = i
            bound_value[bounds] = 1.0 if at_upper else -1.0
            bound_sign[bounds] = not (at_lower and at_upper)
            bounds += 1
    # 2. Values, held rows, gradients: A^T (A y - b) + C^T max(0, C y - d) per level.
    held = np.empty(m, dtype=np.bool_)
    count = bounds
    for k in range(levels):
        for r in range(starts[k], starts[k + 1]):
            total = 0.0
            for j in range(n):
                total += J[r, j] * y[j]
            value = total - rhs[r]
            if is_in[r]:
                held[r] = value >= -ACTIVE_TOL * (1.0 + abs(rhs[r]))
                weight = value if (value > 0.0 or value != value) else 0.0
            else:
                held[r] = True
                weight = value
            if held[r]:
                count += 1
            if weight != 0.0:
                for j in range(n):
                    G[j, k] += J[r, j] * weight
    for j in range(n):
        G[j, levels] = y[j]  # the minimum norm, W = I
    # 3. The held rows, unit, in priority order (bounds first); ends[k]: the rows above level k.
    rows = np.zeros((count, n))
    sign = np.empty(count, dtype=np.bool_)
    ends = np.empty(levels + 1, dtype=np.int64)
    kept_rows = 0
    for b in range(bounds):  # a unit row already
        rows[kept_rows, bound_column[b]] = bound_value[b]
        sign[kept_rows] = bound_sign[b]
        kept_rows += 1
    for k in range(levels):
        ends[k] = kept_rows
        for r in range(starts[k], starts[k + 1]):
            if not held[r]:
                continue
            squares = 0.0
            for j in range(n):
                squares += J[r, j] * J[r, j]
            norm = math.sqrt(squares)
            if not norm > 0.0:  # a zero row holds nothing: multiplier 0
                continue
            for j in range(n):
                rows[kept_rows, j] = J[r, j] / norm
            sign[kept_rows] = is_in[r]
            kept_rows += 1
    ends[levels] = kept_rows
    rows = rows[:kept_rows]
    sign = sign[:kept_rows]
    # The rows independent of the earlier ones (the numpy form's _independent_rows): a QR of
    # J[index]^T = Q R by Householder reflections, column by column in priority order, |R_jj| row j's
    # distance to the span of the rows before it (LAPACK's dgeqr2, as numpy's QR, written out: the
    # reflections stay in M and tau, and Q is never formed; Q^T g is the reflections applied to g).
    # A column dropped is taken out and the factorization goes on from it: the columns before it and
    # the reflections already applied to the ones after are what a QR without it would give.
    M = np.empty((n, kept_rows))
    for c in range(kept_rows):
        for j in range(n):
            M[j, c] = rows[c, j]
    index = np.arange(kept_rows)
    tau = np.zeros(min(n, kept_rows))
    size = kept_rows
    c = 0
    while c < min(n, size):
        distance = _distance(M, c)
        if distance >= INDEPENDENT:
            _reflect(M, c, size, tau, distance)
            c += 1
            continue
        if DEPENDENT <= distance < UNCERTAIN:  # too close to dependent to call (NaN is not: dropped below)
            return REFUSED, G, no_rows, no_flags, no_ends, no_flags, no_freed
        # Dependent, or too nearly so for its multiplier to be judged: dropped, multiplier 0 (the
        # columns after it have had the reflections 0..c-1 only, as in a QR without it).
        for k in range(c, size - 1):
            index[k] = index[k + 1]
            for j in range(n):
                M[j, k] = M[j, k + 1]
        size -= 1
    rank = min(n, size)  # every distance decided: the rows past n depend on these
    R = M
    # Q^T G, the reflections 0..rank-1 applied in turn to each gradient.
    Qt_G = G.copy()
    for r in range(rank):
        if tau[r] != 0.0:  # (no reflection: nothing to apply)
            _apply_reflection(M, r, tau[r], Qt_G, 0, levels + 1)
    kept = index[:rank]
    # kept_ends[k]: the kept rows above level k (a search of the sorted kept, as searchsorted).
    kept_ends = np.empty(levels + 1, dtype=np.int64)
    for k in range(levels + 1):
        below = 0
        while below < rank and kept[below] < ends[k]:
            below += 1
        kept_ends[k] = below
    # 4. and 5. Multipliers lambda = -L_p^-T (Q g)_p per level, the balance, the signs.
    multipliers = np.zeros((rank, levels + 1))
    size_of = np.empty(levels + 1)
    product = np.empty(rank)
    wrong = False
    for k in range(levels + 1):
        p = kept_ends[k]
        for i in range(p):
            product[i] = Qt_G[i, k]
        for i in range(p - 1, -1, -1):  # back substitution on L^T = R (upper triangular)
            total = product[i]
            for l in range(i + 1, p):
                total -= R[i, l] * multipliers[l, k]
            multipliers[i, k] = total / R[i, i]
        for i in range(p):
            multipliers[i, k] = -multipliers[i, k]
        top_g = 0.0
        for j in range(n):
            top_g = _top(abs(G[j, k]), top_g)
        top_multiplier = 0.0
        for i in range(rank):
            top_multiplier = _top(abs(multipliers[i, k]), top_multiplier)
        size_of[k] = 1.0 + top_g + top_multiplier
        tolerance = BALANCE_TOL * size_of[k]
        for j in range(n):
            balance = G[j, k]
            for i in range(p):
                balance += rows[kept[i], j] * multipliers[i, k]
            if not abs(balance) <= tolerance:
                return REFUSED, G, no_rows, no_flags, no_ends, no_flags, no_freed
        for i in range(p):
            if sign[kept[i]] and multipliers[i, k] < -SIGN_TOL * size_of[k]:
                wrong = True
    if not wrong:
        return CERTIFIED, G, no_rows, no_flags, no_ends, no_flags, no_freed
    # The numpy form's _signs_held: level by level, the kept rows a level above holds with a clearly positive
    # multiplier are free; a level with a wrong sign left needs other multipliers.
    free = np.zeros(rank, dtype=np.bool_)
    needs = np.zeros(levels + 1, dtype=np.bool_)
    freed = np.zeros((levels + 1, kept_rows), dtype=np.bool_)
    for k in range(levels + 1):
        tolerance = SIGN_TOL * size_of[k]
        for i in range(rank):
            if sign[kept[i]] and not free[i] and multipliers[i, k] < -tolerance:
                needs[k] = True
        if needs[k]:
            for i in range(rank):
                freed[k, kept[i]] = free[i]
            continue  # if other multipliers balance it, none of this level's frees a row
        strong = STRONG_TOL * size_of[k]
        for i in range(rank):
            if sign[kept[i]] and not free[i] and multipliers[i, k] > strong:
                free[i] = True
    if not needs.any():
        return CERTIFIED, G, no_rows, no_flags, no_ends, no_flags, no_freed
    return SIGNED, G, rows, sign, ends, needs, freed


@kernel
def verdict(J: np.ndarray, rhs: np.ndarray, y: np.ndarray, lower: np.ndarray, upper: np.ndarray,
            is_in: np.ndarray, starts: np.ndarray) -> int:
    """The certificate's verdict alone (:data:`REFUSED`, :data:`CERTIFIED` or :data:`SIGNED`):
    no array handed back to Python (module docstring)."""
    return _certificate(J, rhs, y, lower, upper, is_in, starts)[0]


@kernel
def detail(J: np.ndarray, rhs: np.ndarray, y: np.ndarray, lower: np.ndarray, upper: np.ndarray,
           is_in: np.ndarray, starts: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray,
                                                           np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_certificate`'s whole answer, for a verdict :data:`SIGNED` (the same computation again)."""
    return _certificate(J, rhs, y, lower, upper, is_in, starts)


@kernel
def daqp_problem(J: np.ndarray, rhs: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 is_in: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, high, low)`` of DAQP's call (:meth:`~vlink.solvers.daqp_hierarchy.DaqpHierarchicalQP._problem`):
    ``A`` the levels' rows then the minimum norm's ``I``; ``high``, ``low`` the bounds (DAQP's simple
    bounds), the rows' right-hand sides (an inequality's no lower one) and the minimum norm's 0,
    each side past DAQP's infinity :data:`INF` at it. Fresh arrays: DAQP takes writable buffers."""
    m, n = J.shape
    A = np.zeros((m + n, n))
    for r in range(m):
        for j in range(n):
            A[r, j] = J[r, j]
    for i in range(n):
        A[m + i, i] = 1.0
    high = np.zeros(n + m + n)
    low = np.zeros(n + m + n)
    for i in range(n):
        high[i] = INF if upper[i] >= INF else upper[i]
        low[i] = -INF if lower[i] <= -INF else lower[i]
    for r in range(m):
        high[n + r] = INF if rhs[r] >= INF else rhs[r]
        low[n + r] = -INF if (is_in[r] or rhs[r] <= -INF) else rhs[r]
    return A, high, low


@kernel
def shifted(y: np.ndarray, Ay: np.ndarray, high: np.ndarray, low: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """DAQP's second call's ``(high, low)``: the first call's, the origin moved to its answer ``y``
    (each side less ``y`` for the bounds, less ``Ay`` for the rows; a side at :data:`INF` stays
    there). ``Ay`` is numpy's product, not a loop: DAQP's second answer moves with the round-off
    of its sides (by ~1e-11 on samm-visibility, enough to change which borderline stacks the
    certificate takes), so the sides are the numpy form's, bit for bit."""
    n = y.size
    new_high = np.empty(n + Ay.size)
    new_low = np.empty(n + Ay.size)
    for r in range(n + Ay.size):
        shift = y[r] if r < n else Ay[r - n]
        new_high[r] = INF if high[r] >= INF else high[r] - shift
        new_low[r] = -INF if low[r] <= -INF else low[r] - shift
    return new_high, new_low


def warm_up() -> None:
    """Compile (or load from numba's cache) both kernels with a real step's argument types
    (module docstring), on a small stack whose certificate takes every branch's code."""
    J = np.array([[1.0, 0.0], [1.0, 0.0], [-1.0, 0.0]])
    rhs = np.array([1.0, 1.0, -1.0])
    J.setflags(write=False)
    rhs.setflags(write=False)
    is_in, starts = np.array([False, False, True]), np.array([0, 2, 3], dtype=np.int64)
    y, lower, upper = np.array([1.0, 0.0]), np.array([-1.0, -np.inf]), np.array([1.0, np.inf])
    verdict(J, rhs, y, lower, upper, is_in, starts)
    detail(J, rhs, y, lower, upper, is_in, starts)
    A, high, low = daqp_problem(J, rhs, lower, upper, is_in)
    shifted(y, A @ y, high, low)
