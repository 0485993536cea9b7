r"""The ``paper`` law's unweighted step as two compiled kernels around one SVD.

:func:`vlink.solvers.paper.paper_law_unchecked` with :math:`W = I` is, in numpy, some
thirty calls on arrays of a dozen entries: the power-of-two scaling of the closure, the
rank decision and the (damped) inversion of the singular values, :math:`J_t^\#`, eq. (4)'s
:math:`N`, eqs. (12) and (20). Each call costs a microsecond or more of numpy's own
overhead, several times the arithmetic. Here the same operations are one kernel
(:mod:`vlink.compiled`), :func:`paper_solve`: :func:`scaled_closure`, the SVD (numba's
``np.linalg.svd``: LAPACK's ``gesdd``, numpy's driver too, through SciPy's LAPACK, which numba
imports anyway) and :func:`paper_step`. numpy's ``svd`` wrapper alone cost more than the
decomposition of a closure of a few rows.

The arithmetic is that of the numpy path, operation by operation, with two differences: the
SVD is LAPACK's in another build (its singular vectors agree to round-off, and the law's results
do not depend on their signs), and
the matrix products are loops summed in index order, where numpy's BLAS blocks them (and
may fuse multiply-adds), and eqs. (12) and (20)'s products of :math:`N` with a vector are
taken one matrix-vector product at a time (:math:`N (N w)`, not :math:`(N N) w`), so
results agree to round-off (~1e-16 relative to the data), not bit for bit. The scaling (``ldexp`` by powers of two), the rank decision, the damping and the
inverted values are the same floating-point operations, so the same numbers.

This module imports numba: it is imported by the code that first runs it (the ``paper``
law's first unweighted step), never by ``import vlink``.
"""

from __future__ import annotations

import math

import numpy as np

from vlink.compiled import kernel
from vlink.solvers.pseudo_inverse import SAFE_DAMPING  # past it lambda^2 would overflow (a compile-time constant here)


@kernel
def scaled_closure(J: np.ndarray, xdot: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, bool]:
    r"""``(J / 2^p, xdot / 2^p, p, finite)``: :math:`2^p` the power of two of ``J``'s largest entry.

    The operations of ``scaling.exponent(scaling.largest(J))`` and ``scaling.scaled``
    (``ldexp``, exact but at the ends of the range); ``finite`` is False when ``xdot / 2^p``
    is beyond the doubles (the caller raises the typed error). ``J`` must be finite.
    """
    m, n = J.shape
    top = 0.0
    for i in range(m):
        for j in range(n):
            top = max(top, abs(J[i, j]))
    power = 0
    if top != 0.0 and top < math.inf:
        power = math.frexp(top)[1] - 1
    J_s = np.empty((m, n))
    xdot_s = np.empty(m)
    finite = True
    for i in range(m):
        for j in range(n):
            J_s[i, j] = math.ldexp(J[i, j], -power)
        xdot_s[i] = math.ldexp(xdot[i], -power)
        if not math.isfinite(xdot_s[i]):
            finite = False
    return J_s, xdot_s, power, finite


@kernel
def inverted_values(sigma: np.ndarray, reference: float, rcond: float, damping: float, adaptive: bool,
                    threshold: float) -> tuple[np.ndarray, np.ndarray, int, float]:
    r"""``pseudo_inverse.inverted_singular_values`` (with ``damping_threshold`` given iff
    ``adaptive``): ``(inverse, undamped, rank, lam)``, ``undamped`` the inverse with
    :math:`\lambda = 0` (the same rank), as the law's eq. (4) needs it.

    The same operations: keep :math:`\sigma > rcond \cdot reference` (none when the
    reference is 0), :math:`\lambda` from ``adaptive_damping``'s formula on the smallest
    kept value, :math:`\sigma / (\sigma^2 + \lambda^2)`, and ``damped_inverse``'s
    overflow-free form past :data:`SAFE_DAMPING`.
    """
    k = sigma.shape[0]
    limit = rcond * reference
    rank = 0
    smallest = 0.0
    for i in range(k):
        if reference != 0.0 and sigma[i] > limit:
            rank += 1
            smallest = sigma[i]  # the last kept value: the smallest (sigma descends)
    lam = damping
    if adaptive:
        if smallest >= threshold:
            lam = 0.0
        else:
            ratio = smallest / threshold
            lam = damping * math.sqrt(1.0 - ratio * ratio)
    inverse = np.zeros(k)
    undamped = np.zeros(k)
    for i in range(k):
        s = sigma[i]
        if reference != 0.0 and s > limit:
            undamped[i] = s / (s * s + 0.0)
            if lam <= SAFE_DAMPING:
                inverse[i] = s / (s * s + lam * lam)
            elif s >= lam:  # damped_inverse: r = min / max <= 1, nothing squared overflows
                ratio = lam / s
                inverse[i] = 1.0 / (s * (1.0 + ratio * ratio))
            else:
                ratio = s / lam
                inverse[i] = (ratio / lam) / (1.0 + ratio * ratio)
    return inverse, undamped, rank, lam


@kernel
def pseudo_inverse_matrix(U: np.ndarray, inverse: np.ndarray, Vt: np.ndarray) -> np.ndarray:
    r""":math:`(V \operatorname{diag}(inverse)) U^T` of an SVD :math:`U \Sigma V^T`: shape ``(n, m)``.

    numpy's ``(Vt.T * inverse) @ U.T``: each :math:`V_{ai}\,inverse_i` formed first, then
    the product (summed over ``i`` in order).
    """
    m, k = U.shape
    n = Vt.shape[1]
    matrix = np.zeros((n, m))
    for a in range(n):
        for i in range(k):
            weight = Vt[i, a] * inverse[i]
            if weight != 0.0 or not math.isfinite(weight):
                for b in range(m):
                    matrix[a, b] += weight * U[b, i]
    return matrix


@kernel
def product(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A @ B`` of two matrices, summed over the inner index in order."""
    m, k = A.shape
    n = B.shape[1]
    out = np.zeros((m, n))
    for i in range(m):
        for p in range(k):
            a = A[i, p]
            for j in range(n):
                out[i, j] += a * B[p, j]
    return out


@kernel
def apply(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``A @ x`` of a matrix and a vector, summed in order."""
    m, k = A.shape
    out = np.zeros(m)
    for i in range(m):
        total = 0.0
        for p in range(k):
            total += A[i, p] * x[p]
        out[i] = total
    return out


@kernel
def paper_step(J_s: np.ndarray, xdot_s: np.ndarray, xi: np.ndarray, xi_2: np.ndarray, U: np.ndarray,
               sigma: np.ndarray, Vt: np.ndarray, power: int, damping: float, adaptive: bool, threshold: float,
               rcond: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    r"""The unweighted law after the SVD ``U, sigma, Vt`` of the scaled closure ``J_s`` (:func:`scaled_closure`).

    ``damping`` and ``threshold`` are in ``J_t``'s units (divided here by :math:`2^p`, as
    ``scaling.scaled_number``). Returns ``(x, x_eq12, J_t_pinv, N, task1_term, rank)``,
    :class:`~vlink.solvers.paper.PaperResult`'s fields, by the numpy path's formulas:
    :math:`J^\#` and the undamped :math:`J^+` from the one SVD (the numpy path's second,
    undamped pseudo-inverse is of the same matrix: the same SVD), :math:`N = I - J^+ J`,
    :math:`N^+ = N` (:math:`W = I`: an orthogonal projector),
    :math:`x_{12} = p + N (N (\xi - p))` and :math:`N (\xi_2 - N (N \xi_2))`.
    """
    n = J_s.shape[1]
    if damping != 0.0:
        damping = math.ldexp(damping, -power)
    if adaptive:
        threshold = math.ldexp(threshold, -power)
    inverse, undamped, rank, lam = inverted_values(sigma, sigma[0], rcond, damping, adaptive, threshold)
    damped = pseudo_inverse_matrix(U, inverse, Vt)
    exact = damped if lam == 0.0 else pseudo_inverse_matrix(U, undamped, Vt)
    N = -product(exact, J_s)  # eq. (4): I - J^+ J
    for a in range(n):
        N[a, a] += 1.0
    particular = apply(damped, xdot_s)
    J_t_pinv = damped.copy()
    if power:
        for a in range(damped.shape[0]):
            for b in range(damped.shape[1]):
                J_t_pinv[a, b] = math.ldexp(damped[a, b], -power)
    # N N^# w as N (N w) (N^# = N), and J_1 (I - J_1^# J_1) xi_2 as N (xi_2 - N (N xi_2)): the
    # printed products, associated to matrix-vector ones (n^2 operations each, not n^3;
    # the same numbers to round-off).
    x_12 = particular + apply(N, apply(N, xi - particular))  # eq. (12)
    task1 = apply(N, xi_2 - apply(N, apply(N, xi_2)))  # eq. (20): identically 0 (erratum)
    return x_12 + task1, x_12, J_t_pinv, N, task1, rank


@kernel
def paper_solve(J: np.ndarray, xdot: np.ndarray, xi: np.ndarray, xi_2: np.ndarray, damping: float, adaptive: bool,
                threshold: float, rcond: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                         int, int, bool]:
    """The unweighted law of a closure ``J`` (m >= 1 rows), in one call: :func:`scaled_closure`, the SVD
    of the scaled closure and :func:`paper_step`. Returns ``paper_step``'s six results, then the power
    ``p`` and ``finite``; when ``finite`` is False (``xdot / 2^p`` beyond the doubles, the caller raises
    the typed error) the six are empty."""
    J_s, xdot_s, power, finite = scaled_closure(J, xdot)
    if not finite:
        return np.zeros(0), np.zeros(0), np.zeros((0, 0)), np.zeros((0, 0)), np.zeros(0), 0, power, False
    U, sigma, Vt = np.linalg.svd(J_s, full_matrices=False)
    x, x_12, J_t_pinv, N, task1, rank = paper_step(J_s, xdot_s, xi, xi_2, U, sigma, Vt, power, damping, adaptive,
                                                   threshold, rcond)
    return x, x_12, J_t_pinv, N, task1, rank, power, True
