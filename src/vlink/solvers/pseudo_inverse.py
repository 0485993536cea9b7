r"""Pseudo-inverses for redundancy control: Moore-Penrose, weighted (eq. 5), damped.

All of them come from one SVD. With a positive definite weight :math:`W = L L^T`,

.. math::

    J^\# = L\,(J L)^+ \quad\text{which for full row rank is}\quad
    J^\# = W J^T (J W J^T)^{-1} \qquad \text{(eq. 5)},

the solution of :math:`J \dot\Phi = \dot X` of least weighted norm
:math:`\dot\Phi^T W^{-1} \dot\Phi` (large :math:`W_{ii}` = joint ``i`` moves more).
Damped least squares replaces :math:`(J W J^T)^{-1}` by
:math:`(J W J^T + \lambda^2 I)^{-1}`, i.e. each singular value :math:`\sigma` of
:math:`J L` is inverted as :math:`\sigma / (\sigma^2 + \lambda^2)`.

Rank is decided by a threshold ``rcond * scale``: singular values below it count as
zero. ``scale`` defaults to the largest singular value of the matrix itself; the
priority law passes the scale of the *unprojected* task Jacobian instead (docs/design.md
section 3), so a task lying wholly in the span of higher ones adds nothing instead of
a huge correction from inverting round-off.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from vlink.exceptions import InvalidInput
from vlink.solvers.scaling import exponent, largest, scaled, scaled_number
from vlink.validation import as_float, as_matrix, as_vector

# Singular values below RCOND times the matrix's scale count as zero. Round-off of a
# projected dependent row is ~1e-15 times the scale times the conditioning of the
# higher levels, so 1e-9 leaves six decades of margin; a genuine singular value this
# small would amplify round-off by 1e9 anyway.
RCOND = 1e-9
# The solvers' rcond must lie in [RCOND_MIN, RCOND_MAX) (or be 0 with damping > 0,
# which bounds every inverted value by 1/(2 lambda)). Below ~1e-14 a threshold keeps
# singular values made of round-off (eps * max(m, n) * sigma_max for n up to ~50) and
# inverts them into huge, meaningless corrections; at 1 or more it drops every
# singular value, and the law silently returns x = 0.
RCOND_MIN = 1e-14
RCOND_MAX = 1.0
# Below this damping lambda^2 is formed as it is (bit for bit the textbook formula);
# above it damped_inverse() avoids the overflow of lambda^2.
SAFE_DAMPING = 1e100


def check_rcond(rcond: Any, damping: float = 0.0, *, name: str = "rcond", primitive: bool = False) -> float:
    r"""``rcond`` as a float in its documented range, or an :class:`~vlink.InvalidInput` that names it.

    For the solvers: :data:`RCOND_MIN` :math:`\le` ``rcond`` :math:`<` :data:`RCOND_MAX`, or 0
    when ``damping`` :math:`> 0` (every inverted value is then at most
    :math:`1 / (2\lambda)`, so no round-off blows up). With ``primitive`` (the plain
    :func:`pseudo_inverse`, which also shows what an undamped ``rcond = 0`` does): any
    ``0 <= rcond < 1``.
    """
    value = as_float(name, rcond, nonnegative=True)
    if primitive:
        if value >= RCOND_MAX:
            raise InvalidInput(name, rcond, f"a relative rank threshold in [0, {RCOND_MAX:g})")
        return value
    if value == 0.0 and damping > 0.0:
        return value
    if not RCOND_MIN <= value < RCOND_MAX:
        raise InvalidInput(
            name, rcond, f"a relative rank threshold in [{RCOND_MIN:g}, {RCOND_MAX:g}), or 0 with damping > 0",
            "below it round-off singular values are inverted; at 1 or more every one is dropped",
        )
    return value


class PseudoInverse(NamedTuple):
    r"""A pseudo-inverse with what was decided to build it.

    Attributes:
        matrix: :math:`J^\#`, shape ``(n, m)``.
        rank: Number of singular values kept (above ``rcond * scale``).
        singular_values: Singular values of :math:`J L` (:math:`L = I` unweighted),
            descending.
        damping: The damping :math:`\lambda` actually used (0 when undamped).
    """

    matrix: np.ndarray
    rank: int
    singular_values: np.ndarray
    damping: float


def weight_factor(weights: Any, n: int, name: str = "weights") -> np.ndarray:
    r"""Return :math:`L` with :math:`W = L L^T` for a weight given as a vector or a matrix.

    Args:
        weights: ``None`` (:math:`W = I`), a vector of ``n`` positive numbers (diagonal
            :math:`W`) or a symmetric positive definite ``(n, n)`` matrix.
        n: Number of variables.
        name: Argument name for error messages.

    Returns:
        :math:`L`, lower triangular ``(n, n)`` (diagonal for a vector).

    Raises:
        InvalidInput: wrong shape, NaN/inf, non-positive entries, not symmetric or not
            positive definite.
    """
    if weights is None:
        return np.eye(n)
    array = np.asarray(weights, dtype=float) if _numeric(weights) else weights
    if isinstance(array, np.ndarray) and array.ndim <= 1:
        vector = as_vector(name, array, n)
        if np.any(vector <= 0.0):
            raise InvalidInput(name, weights, "positive numbers (a diagonal positive definite W)")
        return np.diag(np.sqrt(vector))
    matrix = as_matrix(name, array, cols=n, rows=n)
    if not np.allclose(matrix, matrix.T, rtol=1e-12, atol=1e-12 * np.abs(matrix).max()):
        raise InvalidInput(name, f"({n}, {n}) matrix that is not symmetric", "a symmetric positive definite matrix")
    try:
        return np.linalg.cholesky(0.5 * (matrix + matrix.T))
    except np.linalg.LinAlgError:
        eig = float(np.linalg.eigvalsh(matrix).min())
        raise InvalidInput(
            name, f"({n}, {n}) matrix with smallest eigenvalue {eig:.3g}", "a symmetric positive definite matrix"
        ) from None


def _numeric(value: Any) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


def adaptive_damping(sigma_min: float, damping: float, threshold: float) -> float:
    r"""Singular-value-dependent damping (Nakamura & Hanafusa 1986; Chiaverini 1997).

    .. math::

        \lambda^2 = \begin{cases} 0 & \sigma_{min} \ge \epsilon \\
        \lambda_{max}^2 \left(1 - (\sigma_{min}/\epsilon)^2\right) & \sigma_{min} < \epsilon
        \end{cases}

    so there is no damping (no tracking error) away from singularities and the full
    ``damping`` at one.

    Args:
        sigma_min: Smallest kept singular value :math:`\sigma_{min}` (0 if none).
        damping: :math:`\lambda_{max}`, in the task's units.
        threshold: :math:`\epsilon > 0`, where damping starts, same units as :math:`\sigma`.

    Returns:
        :math:`\lambda`.
    """
    if sigma_min >= threshold:
        return 0.0
    return float(damping * np.sqrt(1.0 - (sigma_min / threshold) ** 2))


def compute_pseudo_inverse(
    J: Any,
    weights: Any = None,
    damping: float = 0.0,
    *,
    damping_threshold: float | None = None,
    rcond: float = RCOND,
    scale: float | None = None,
    factor: np.ndarray | None = None,
) -> PseudoInverse:
    r"""Pseudo-inverse of ``J`` with its rank and singular values; see :func:`pseudo_inverse`.

    Args:
        J: Matrix, shape ``(m, n)``.
        weights: :math:`W` as a positive vector (diagonal) or SPD matrix; ``None`` is
            :math:`I` (Moore-Penrose).
        damping: :math:`\lambda \ge 0` of damped least squares, in the units of the
            rows of ``J``; 0 is no damping.
        damping_threshold: If given, :math:`\epsilon > 0` of singular-value-dependent
            damping (:func:`adaptive_damping`): ``damping`` becomes the maximum
            :math:`\lambda_{max}`, used fully only at a singularity.
        rcond: Relative rank threshold; singular values below ``rcond * scale`` are
            zero (default :data:`RCOND`).
        scale: Reference size for the threshold; default the largest singular value of
            :math:`J L`. Pass the unprojected task's norm when ``J`` is projected.
        factor: Precomputed :math:`L` (from :func:`weight_factor`); overrides ``weights``.

    Returns:
        A :class:`PseudoInverse`.
    """
    J = as_matrix("J", J)
    n = J.shape[1]
    L = factor if factor is not None else weight_factor(weights, n)
    damping = as_float("damping", damping, nonnegative=True)
    rcond = check_rcond(rcond, damping, primitive=True)
    if scale is not None:
        scale = as_float("scale", scale, nonnegative=True)
    if damping_threshold is not None:
        damping_threshold = as_float("damping_threshold", damping_threshold, positive=True)
    return pseudo_inverse_unchecked(J, L, damping, damping_threshold, rcond, scale)


def pseudo_inverse_unchecked(
    J: np.ndarray, L: np.ndarray, damping: float, damping_threshold: float | None, rcond: float, scale: float | None
) -> PseudoInverse:
    """:func:`compute_pseudo_inverse` on arguments the caller has checked (finite
    2-D ``J``, ``L`` from :func:`weight_factor`, numbers in range): the hot path of
    the ``paper`` law, which builds ``J`` itself each step."""
    m, n = J.shape
    if m == 0 or n == 0:
        return PseudoInverse(np.zeros((n, m)), 0, np.zeros(0), 0.0)
    # J / 2^p with its largest entry in [1, 2) (module scaling): every number in
    # units of J (damping, threshold, scale) scales alike, and (J / s)^# = s J^#.
    power = exponent(largest(J))
    if power:
        J = scaled(J, -power)
        damping = scaled_number(damping, -power)
        damping_threshold = None if damping_threshold is None else scaled_number(damping_threshold, -power)
        scale = None if scale is None else scaled_number(scale, -power)
    JL = J @ L
    U, sigma, Vt = np.linalg.svd(JL, full_matrices=False)
    reference = float(sigma[0]) if scale is None else scale
    inverse, _, rank, lam = inverted_singular_values(sigma, reference, rcond, damping, damping_threshold)
    matrix = L @ (Vt.T * inverse) @ U.T
    if power:
        with np.errstate(over="ignore"):
            matrix = scaled(matrix, -power)
        if not np.all(np.isfinite(matrix)):
            raise InvalidInput("J", f"a matrix of largest entry ~2^{power} with singular values down to "
                               f"{scaled_number(float(sigma[keep_last(inverse)]), power):.3g}",
                               "a matrix whose pseudo-inverse is representable (entries below 1.8e308)")
        return PseudoInverse(matrix, rank, scaled(sigma, power), scaled_number(lam, power))
    return PseudoInverse(matrix, rank, sigma, lam)


def keep_last(inverse: np.ndarray) -> int:
    """Index of the last kept (non-zero) inverted singular value (0 if none)."""
    kept = np.flatnonzero(inverse)
    return int(kept[-1]) if kept.size else 0


def inverted_singular_values(
    sigma: np.ndarray, reference: float, rcond: float, damping: float, damping_threshold: float | None
) -> tuple[np.ndarray, np.ndarray, int, float]:
    r"""The rank decision and the (damped) inverse of singular values, shared by every law.

    Singular values above ``rcond * reference`` are kept (none if ``reference`` is 0);
    with ``damping_threshold`` the damping is singular-value dependent
    (:func:`adaptive_damping`). Each kept :math:`\sigma` becomes
    :math:`\sigma / (\sigma^2 + \lambda^2)`: plain :math:`1/\sigma` when undamped
    (eqs. 4, 5).

    Returns:
        ``(inverse, keep, rank, lam)``: the inverted values (0 where dropped), the mask
        of kept values, their count and the damping :math:`\lambda` used.
    """
    keep = sigma > rcond * reference
    if reference == 0.0:
        keep[:] = False
    rank = int(np.count_nonzero(keep))
    lam = damping
    if damping_threshold is not None:
        lam = adaptive_damping(float(sigma[keep][-1]) if rank else 0.0, damping, damping_threshold)
    inverse = np.zeros_like(sigma)
    if lam <= SAFE_DAMPING:
        inverse[keep] = sigma[keep] / (sigma[keep] ** 2 + lam**2)
    else:
        inverse[keep] = damped_inverse(sigma[keep], lam)
    return inverse, keep, rank, lam


def batched_inverted_singular_values(
    sigma: np.ndarray, reference: np.ndarray, rcond: float, damping: float, damping_threshold: float | None,
    rows: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r""":func:`inverted_singular_values` of a stack of matrices at once.

    ``sigma`` is ``(K, k)`` (each row one matrix's singular values, largest first),
    ``reference`` ``(K,)``. Each row gets what :func:`inverted_singular_values` gives
    it, with the same formulas element by element (so the same numbers); the
    ``priority`` law's blended branches invert all their levels' values in one call.
    ``rows`` ``(K,)``: how many of a matrix's rows are real (the others zero, left out
    of a branch): it has at most that many non-zero singular values, so no more are
    kept (the zero rows' round-off values are not a rank, even with ``rcond = 0``),
    and a matrix without rows gets no damping (as a level without rows).

    Returns:
        ``(inverse, keep, rank, lam)``, each with a leading axis ``K``.
    """
    reference = np.asarray(reference, dtype=float)
    keep = sigma > (rcond * reference)[:, None]
    if not reference.all():
        keep &= (reference != 0.0)[:, None]
    if rows is not None:
        rows = np.asarray(rows)
        keep &= np.arange(sigma.shape[1]) < rows[:, None]
    rank = keep.sum(axis=1)
    inverse = np.zeros(sigma.shape)
    if damping_threshold is None and damping == 0.0:  # undamped: sigma / (sigma^2 + 0) is sigma / sigma^2
        np.divide(sigma, sigma**2, out=inverse, where=keep)
        return inverse, keep, rank, np.zeros(sigma.shape[0])
    if damping_threshold is None:
        lam = np.full(sigma.shape[0], float(damping))
    else:
        # The smallest kept value of each row (0 where none is kept; keep is a prefix of the
        # descending values), then adaptive_damping's formula.
        smallest = sigma[:, -1] if keep.all() else sigma[np.arange(sigma.shape[0]), np.maximum(rank - 1, 0)]
        undamped = smallest >= damping_threshold
        # No row is damped (the common case away from singularities: each row's smallest kept
        # value reaches the threshold, or the row has no real row at all): sigma^2 + 0 is sigma^2.
        if undamped.all() if rank.all() else (rows is not None and np.where(rank > 0, undamped, rows == 0).all()):
            np.divide(sigma, sigma**2, out=inverse, where=keep)
            return inverse, keep, rank, np.zeros(sigma.shape[0])
        smallest = np.where(rank > 0, smallest, 0.0)
        ratio = np.minimum(smallest / damping_threshold, 1.0)
        lam = np.where(smallest >= damping_threshold, 0.0, damping * np.sqrt(1.0 - ratio**2))
    if rows is not None:
        lam = np.where(rows > 0, lam, 0.0)
    safe = lam <= SAFE_DAMPING
    if safe.all():
        np.divide(sigma, sigma**2 + (lam**2)[:, None], out=inverse, where=keep)
    else:
        for row in range(sigma.shape[0]):  # damping past 1e100: the overflow-free form, row by row
            kept = keep[row]
            inverse[row, kept] = (sigma[row, kept] / (sigma[row, kept] ** 2 + lam[row] ** 2) if safe[row]
                                  else damped_inverse(sigma[row, kept], float(lam[row])))
    return inverse, keep, rank, lam


def damped_inverse(sigma: np.ndarray, lam: float) -> np.ndarray:
    r""":math:`\sigma / (\sigma^2 + \lambda^2)` without forming :math:`\sigma^2` or :math:`\lambda^2`.

    Both squares overflow past :math:`\approx 1.3 \cdot 10^{154}` (a Python float's
    ``lam**2`` raises ``OverflowError`` there). With :math:`r = \min(\sigma, \lambda) /
    \max(\sigma, \lambda) \le 1`:

    .. math::

        \frac{\sigma}{\sigma^2 + \lambda^2} = \begin{cases}
        \dfrac{1}{\sigma (1 + r^2)} & \sigma \ge \lambda \\[1ex]
        \dfrac{r / \lambda}{1 + r^2} & \sigma < \lambda \end{cases}

    where nothing overflows (:math:`1 + r^2 \in [1, 2]`); :math:`r / \lambda` may
    underflow to 0, which is then the nearest double of the answer.
    """
    big = sigma >= lam
    ratio = np.where(big, lam / np.where(big, sigma, 1.0), sigma / lam)
    denominator = 1.0 + ratio * ratio
    with np.errstate(divide="ignore", over="ignore", under="ignore"):
        return np.where(big, 1.0 / (np.where(big, sigma, 1.0) * denominator), (ratio / lam) / denominator)


def pseudo_inverse(
    J: Any,
    weights: Any = None,
    damping: float = 0.0,
    *,
    damping_threshold: float | None = None,
    rcond: float = RCOND,
    scale: float | None = None,
) -> np.ndarray:
    r"""Weighted, optionally damped, rank-revealing pseudo-inverse :math:`J^\#`.

    .. math::

        J^\# = W J^T (J W J^T + \lambda^2 I)^{-1} \qquad \text{(eq. 5, with damping)}

    computed as :math:`L (J L)^+` from an SVD (:math:`W = L L^T`), which stays defined
    when ``J`` loses rank. With ``weights=None`` and ``damping=0`` it is the
    Moore-Penrose inverse of eq. (4).

    Args:
        J: Matrix, shape ``(m, n)``.
        weights: :math:`W`: ``None`` (identity), ``n`` positive numbers (diagonal) or
            an SPD ``(n, n)`` matrix.
        damping: :math:`\lambda \ge 0`, in the units of the rows of ``J`` (default 0).
        damping_threshold: :math:`\epsilon` of singular-value-dependent damping
            (default ``None``: constant damping).
        rcond: Relative rank threshold (default :data:`RCOND`).
        scale: Reference for the rank threshold (default: :math:`\sigma_{max}(J L)`).

    Returns:
        :math:`J^\#`, shape ``(n, m)``.

    Raises:
        InvalidInput: NaN/inf, bad weights, negative damping.
    """
    return compute_pseudo_inverse(
        J, weights, damping, damping_threshold=damping_threshold, rcond=rcond, scale=scale
    ).matrix


def null_space_projector(
    J: Any,
    weights: Any = None,
    *,
    rcond: float = RCOND,
    scale: float | None = None,
) -> np.ndarray:
    r"""Null-space projector :math:`N = I - J^\# J` (eq. 4), undamped.

    With weights it is the :math:`W^{-1}`-orthogonal projector onto the null space of
    ``J``: idempotent, :math:`J N = 0`, symmetric only for :math:`W = I`.

    Args:
        J: Matrix, shape ``(m, n)``.
        weights: :math:`W` as in :func:`pseudo_inverse`.
        rcond: Relative rank threshold (default :data:`RCOND`).
        scale: Reference for the rank threshold.

    Returns:
        :math:`N`, shape ``(n, n)``.
    """
    J = as_matrix("J", J)
    return np.eye(J.shape[1]) - pseudo_inverse(J, weights, rcond=rcond, scale=scale) @ J


def null_space_basis(A: Any, *, rcond: float = RCOND, scale: float | None = None) -> np.ndarray:
    r"""Orthonormal basis :math:`Z` of the null space of ``A`` (SVD, rank by ``rcond * scale``).

    Args:
        A: Matrix, shape ``(m, n)``.
        rcond: Relative rank threshold (default :data:`RCOND`).
        scale: Reference for the threshold (default :math:`\sigma_{max}(A)`).

    Returns:
        :math:`Z`, shape ``(n, n - rank)``, with :math:`Z^T Z = I` and
        :math:`\|A Z\| \le` ``rcond * scale``.
    """
    A = as_matrix("A", A)
    m, n = A.shape
    if m == 0:
        return np.eye(n)
    # A / 2^p with its largest entry in [1, 2): the same null space, an SVD that
    # cannot underflow (LAPACK fails to converge on entries near 1e-154).
    power = exponent(largest(A))
    A = scaled(A, -power)
    _, sigma, Vt = np.linalg.svd(A, full_matrices=True)
    reference = float(sigma[0]) if scale is None else scaled_number(float(scale), -power)
    rank = int(np.count_nonzero(sigma > rcond * reference)) if reference > 0.0 else 0
    return Vt[rank:].T.copy()
