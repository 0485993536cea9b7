r"""The ``paper`` method: eqs. (4), (5), (12) and (20) exactly as printed.

With the closure :math:`J_t \dot\Phi = \dot X_t` (eq. 3), a joint-space motion
:math:`\xi` (Task 3 as eq. 6, :math:`G J_H^T F_H`) and Task 1's joint-space motion
:math:`\xi_2` (the descent of :math:`\Phi^T S \Phi`, eqs. 13-15):

.. math::

    N &= I - J_t^\# J_t \qquad \text{(eq. 4, with } J^\# = W J^T (J W J^T)^{-1}
        \text{, eq. 5)} \\
    \dot\Phi_{1d} &= J_t^\# \dot X_t + N N^\# (\xi - J_t^\# \dot X_t)
        \qquad \text{(eq. 12)} \\
    \dot\Phi_d &= \dot\Phi_{1d} + J_1 (I - J_1^\# J_1)\, \xi_2,\quad J_1 = N
        \qquad \text{(eq. 20)}

**Erratum.** For any matrix :math:`A` and any generalized inverse with
:math:`A A^\# A = A`, :math:`A (I - A^\# A) = A - A A^\# A = 0`. So the term of
eq. (20) that carries Task 1 is identically zero: as printed, eq. (20) gives
:math:`\dot\Phi_d = \dot\Phi_{1d}` and Task 1 has no effect. (And Task 3 as written
in eq. 6 is a desired motion in the full space, which consumes every free
direction.) The ``priority`` method is the law the paper's text intends. vlink keeps
``paper`` as printed so that this can be seen and measured; the tests show
:math:`J_1 (I - J_1^\# J_1) = 0` to machine precision and eq. (20) = eq. (12).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from .._checks import as_float, as_matrix, as_vector
from .pseudo_inverse import RCOND, _pseudo_inverse, weight_factor


class PaperResult(NamedTuple):
    r"""The intermediate values of the paper's law.

    Attributes:
        x: :math:`\dot\Phi_d` of eq. (20).
        x_eq12: :math:`\dot\Phi_{1d}` of eq. (12).
        J_t_pinv: :math:`J_t^\#` (eq. 5, damped if asked).
        N: :math:`N = I - J_t^\# J_t` (eq. 4, undamped).
        task1_term: :math:`J_1 (I - J_1^\# J_1) \xi_2` of eq. (20): zero up to round-off.
        rank: Rank kept of :math:`J_t`.
    """

    x: np.ndarray
    x_eq12: np.ndarray
    J_t_pinv: np.ndarray
    N: np.ndarray
    task1_term: np.ndarray
    rank: int


def paper_law(
    J_t: Any,
    xdot_t: Any,
    xi: Any = None,
    xi_2: Any = None,
    *,
    weights: Any = None,
    damping: float = 0.0,
    damping_threshold: float | None = None,
    rcond: float = RCOND,
) -> PaperResult:
    r"""Eqs. (4), (5), (12), (20) as printed (see the module docstring).

    Args:
        J_t: Closure Jacobian, shape ``(m, n)`` (eq. 3; several links stacked).
        xdot_t: Target velocity :math:`\dot X_t`, shape ``(m,)``, [m/s].
        xi: Task 3's joint-space motion :math:`\xi` of eq. (12), shape ``(n,)``;
            default zeros.
        xi_2: Task 1's joint-space motion :math:`\xi_2` of eq. (20), shape ``(n,)``;
            default zeros.
        weights: :math:`W` of eq. (5) (default identity).
        damping: :math:`\lambda \ge 0` on :math:`J_t^\#` near singularities (default 0).
        damping_threshold: :math:`\epsilon` of singular-value-dependent damping.
        rcond: Relative rank threshold.

    Returns:
        A :class:`PaperResult`.
    """
    J_t = as_matrix("J_t", J_t)
    m, n = J_t.shape
    xdot_t = as_vector("xdot_t", xdot_t, m)
    xi = np.zeros(n) if xi is None else as_vector("xi", xi, n)
    xi_2 = np.zeros(n) if xi_2 is None else as_vector("xi_2", xi_2, n)
    damping = as_float("damping", damping, nonnegative=True)
    rcond = as_float("rcond", rcond, nonnegative=True)
    if damping_threshold is not None:
        damping_threshold = as_float("damping_threshold", damping_threshold, positive=True)
    return _paper_law(J_t, xdot_t, xi, xi_2, weight_factor(weights, n), damping, damping_threshold, rcond)


def _paper_law(
    J_t: np.ndarray,
    xdot_t: np.ndarray,
    xi: np.ndarray,
    xi_2: np.ndarray,
    L: np.ndarray,
    damping: float,
    damping_threshold: float | None,
    rcond: float,
) -> PaperResult:
    """Internal: :func:`paper_law` on checked arguments (finite arrays of agreeing
    shapes, ``L`` from :func:`weight_factor`): the controller's per-step path, which
    builds them itself and keeps ``L``."""
    n = J_t.shape[1]
    inverse = _pseudo_inverse(J_t, L, damping, damping_threshold, rcond, None)
    J_t_pinv = inverse.matrix
    exact = J_t_pinv if inverse.damping == 0.0 else _pseudo_inverse(J_t, L, 0.0, None, rcond, None).matrix
    N = np.eye(n) - exact @ J_t  # eq. (4)
    N_pinv = _pseudo_inverse(N, L, 0.0, None, rcond, None).matrix
    particular = J_t_pinv @ xdot_t
    x_12 = particular + N @ N_pinv @ (xi - particular)  # eq. (12)
    # Eqs. (16)-(19): J_1 = N, so J_1^# is N^#, already computed (the same SVD of
    # the same matrix: bit for bit what a second call would give).
    J_1, J_1_pinv = N, N_pinv
    task1_term = J_1 @ (np.eye(n) - J_1_pinv @ J_1) @ xi_2  # eq. (20): identically 0 (erratum)
    return PaperResult(x_12 + task1_term, x_12, J_t_pinv, N, task1_term, inverse.rank)
