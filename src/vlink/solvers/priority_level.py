r"""One level of the recursive task-priority law (:mod:`vlink.solvers.priority`), on checked arrays.

:func:`plain_level` takes :math:`(J_k, \dot x_k)` and the recursion's :math:`v_{k-1}`,
:math:`N_{k-1}` to :math:`v_k`, :math:`N_k`, the rank kept and the damping used; the
plain recursion and the single branch of a blended one (:mod:`vlink.solvers.priority_blend`)
both take their levels through it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vlink.solvers.pseudo_inverse import inverted_singular_values
from vlink.solvers.scaling import beyond_the_doubles, exponent, largest, scaled, scaled_number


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


def plain_level(
    J: np.ndarray,
    xdot: np.ndarray,
    v: np.ndarray,
    N: np.ndarray | None,
    n: int,
    L: np.ndarray | None,
    damping: float,
    damping_threshold: float | None,
    rcond: float,
    projector: bool = True,
) -> tuple[np.ndarray, np.ndarray | None, int, float]:
    r"""One level of the plain recursion: the new :math:`v_k`, :math:`N_k`, rank, damping.

    Without ``projector`` (the last level of a stack whose projectors are not kept)
    :math:`N_k` is not formed: ``N`` comes back as it was given.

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
    if L is None:  # W = I: the compiled level (vlink.solvers.priority_kernels), the same formulas
        from vlink.solvers.priority_kernels import compiled_level

        V, N_new, ranks, dampings = compiled_level(J, xdot, None, v[None], None if N is None else N[None], damping,
                                                   damping_threshold, rcond, projector)
        return V[0], N if N_new is None else N_new[0], int(ranks[0]), float(dampings[0])
    power = exponent(largest(J))
    if power:
        target = scaled(xdot, -power)
        if not np.isfinite(target).all():  # xdot / s ~ x beyond the doubles (J near 1e-300, xdot near 1)
            raise beyond_the_doubles("levels", f"a level of largest entry 2^{power} asking xdot/J of 2^{exponent(largest(xdot)) - power}")
        v, N, rank, lam = plain_level(
            scaled(J, -power), target, v, N, n, L, scaled_number(damping, -power),
            None if damping_threshold is None else scaled_number(damping_threshold, -power), rcond, projector,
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
    correction = inverse_from_svd(L, U, Vt, inverse)
    v = v + correction @ (xdot - J @ v)
    if not projector:
        return v, N, rank, lam
    if lam > 0.0:  # the projector always takes the undamped inverse
        inverse[keep] = sigma[keep] / (sigma[keep] ** 2)
        exact = inverse_from_svd(L, U, Vt, inverse)
    else:
        exact = correction
    N = (np.eye(n) if N is None else N) - exact @ JN
    return v, N, rank, lam


def inverse_from_svd(L: np.ndarray | None, U: np.ndarray, Vt: np.ndarray, inverse: np.ndarray) -> np.ndarray:
    r""":math:`L V \Sigma^\# U^T` (as :func:`~vlink.solvers.pseudo_inverse.compute_pseudo_inverse` forms it)."""
    scaled = Vt.T * inverse
    return (scaled if L is None else L @ scaled) @ U.T
