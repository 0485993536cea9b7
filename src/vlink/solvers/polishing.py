r"""Polishing a level: the backend's active set re-solved in closed form (least squares with the active rows as equalities), and the exact active-set fallback."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vlink.solvers.bounds import ACTIVE_SET_TOL, DUAL_TOL, POLISH_TOL, STRONG_TOL
from vlink.solvers.pseudo_inverse import null_space_basis


def relative_to_scale(value: np.ndarray) -> np.ndarray:
    return 1.0 + np.where(np.isfinite(value), np.abs(value), 0.0)


def constrained_least_squares(R: np.ndarray, c: np.ndarray, E: np.ndarray, f: np.ndarray) -> np.ndarray:
    r"""Minimum-norm solution of :math:`\min \|R y - c\|` s.t. :math:`E y = f` (in the least-squares sense)."""
    if E.shape[0] == 0:
        return np.linalg.lstsq(R, c, rcond=None)[0] if R.shape[0] else np.zeros(R.shape[1])
    particular = np.linalg.lstsq(E, f, rcond=None)[0]
    basis = null_space_basis(E, rcond=1e-12)
    if basis.shape[1] == 0 or R.shape[0] == 0:
        return particular
    t = np.linalg.lstsq(R @ basis, c - R @ particular, rcond=None)[0]
    return particular + basis @ t


class FactoredConstraints:
    r"""One SVD of an active set's rows :math:`E`, for everything a polishing round asks of it.

    A round needs the minimum-norm solution of :math:`E y = f`, a basis of
    :math:`\ker E` and the multipliers :math:`\min \|E^T \mu + g\|`: three
    ``lstsq``/SVD calls of the same matrix before, one SVD now. The ranks are the
    ones those calls used: ``lstsq``'s default cut (:math:`\sigma \le
    \epsilon \max(m, n) \sigma_1`) for the solutions, ``1e-12`` for the basis
    (as :func:`null_space_basis` with ``rcond=1e-12``).
    """

    __slots__ = ("U", "sigma", "Vt", "rank", "kernel_rank")

    def __init__(self, E: np.ndarray) -> None:
        self.U, self.sigma, self.Vt = np.linalg.svd(E, full_matrices=True)
        top = float(self.sigma[0]) if self.sigma.size else 0.0
        if top > 0.0:
            self.rank = int(np.count_nonzero(self.sigma > np.finfo(float).eps * max(E.shape) * top))
            self.kernel_rank = int(np.count_nonzero(self.sigma > 1e-12 * top))
        else:
            self.rank = self.kernel_rank = 0

    def solve(self, f: np.ndarray) -> np.ndarray:
        """Minimum-norm least-squares solution of :math:`E y = f`."""
        r = self.rank
        return self.Vt[:r].T @ ((self.U[:, :r].T @ f) / self.sigma[:r])

    def solve_transposed(self, g: np.ndarray) -> np.ndarray:
        r"""Minimum-norm least-squares solution of :math:`E^T \mu = g`."""
        r = self.rank
        return self.U[:, :r] @ ((self.Vt[:r] @ g) / self.sigma[:r])

    def kernel(self) -> np.ndarray:
        r"""Orthonormal basis of :math:`\ker E`."""
        return self.Vt[self.kernel_rank:].T


def constrained_least_squares_factored(R: np.ndarray, c: np.ndarray, factored: FactoredConstraints, f: np.ndarray) -> np.ndarray:
    """:func:`constrained_least_squares` with the SVD of ``E`` given (``E`` with at least one row)."""
    particular = factored.solve(f)
    basis = factored.kernel()
    if basis.shape[1] == 0 or R.shape[0] == 0:
        return particular
    t = np.linalg.lstsq(R @ basis, c - R @ particular, rcond=None)[0]
    return particular + basis @ t


class Polished(NamedTuple):
    """A level's QP re-solved exactly on its active set.

    Attributes:
        y: The solution.
        active: Per constraint row, True if held as an equality.
        multipliers: Per row; > 0 holds the row at its upper bound, < 0 at its
            lower bound, 0 for inactive rows.
    """

    y: np.ndarray
    active: np.ndarray
    multipliers: np.ndarray


def polish(
    R: np.ndarray,
    c: np.ndarray,
    D: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    y: np.ndarray,
    z: np.ndarray | None = None,
    rounds: int = 25,
) -> Polished | None:
    r"""Re-solve :math:`\min \tfrac12\|R y - c\|^2` s.t. :math:`l \le D y \le u` on the active set of ``y``.

    Rows within :data:`ACTIVE_SET_TOL` of a bound at ``y``, or with a multiplier in
    ``z`` (the backend's, if it gives them) above :data:`STRONG_TOL`, are held as equalities and
    the least-squares problem is solved in closed form; then KKT is checked: rows the
    result violates join the active set, and a row whose multiplier has the wrong sign
    leaves it (a few active-set steps from the backend's guess, which is near).

    Returns:
        A :class:`Polished` point that satisfies KKT to tolerance, or ``None``.
    """
    value = D @ y
    at_upper = np.isfinite(upper) & (value >= upper - ACTIVE_SET_TOL * relative_to_scale(upper))
    at_lower = np.isfinite(lower) & (value <= lower + ACTIVE_SET_TOL * relative_to_scale(lower)) & ~at_upper
    dual_tol = DUAL_TOL * max(1.0, float(np.linalg.norm(R.T @ c, np.inf)))
    if z is not None and z.shape == (D.shape[0],):
        pushed = STRONG_TOL * max(1.0, float(np.linalg.norm(R.T @ c, np.inf)))
        at_upper |= np.isfinite(upper) & (z > pushed)
        at_lower |= np.isfinite(lower) & (z < -pushed) & ~at_upper
    for _ in range(rounds):
        index = np.flatnonzero(at_upper | at_lower)
        E = D[index]
        f = np.where(at_upper[index], upper[index], lower[index])
        factored = FactoredConstraints(E) if index.size else None
        candidate = constrained_least_squares_factored(R, c, factored, f) if factored is not None else constrained_least_squares(R, c, E, f)
        value = D @ candidate
        over = np.isfinite(upper) & ((value - upper) / relative_to_scale(upper) > POLISH_TOL)
        under = np.isfinite(lower) & ((lower - value) / relative_to_scale(lower) > POLISH_TOL)
        if over.any() or under.any():
            at_upper |= over
            at_lower |= under & ~at_upper
            continue
        gradient = R.T @ (R @ candidate - c)
        mu = factored.solve_transposed(-gradient) if factored is not None else np.zeros(0)
        signed = np.where(at_upper[index], mu, -mu)  # >= 0 at a KKT point
        if index.size and signed.min() < -dual_tol:
            worst = index[int(np.argmin(signed))]
            at_upper[worst] = at_lower[worst] = False
            continue
        multipliers = np.zeros(D.shape[0])
        multipliers[index] = mu
        return Polished(candidate, at_upper | at_lower, multipliers)
    return None


def active_set_solve(
    R: np.ndarray,
    c: np.ndarray,
    D: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    y: np.ndarray,
    max_iter: int | None = None,
) -> Polished | None:
    r"""Primal active-set method for :math:`\min \tfrac12\|R y - c\|^2` s.t. :math:`l \le D y \le u`.

    The fallback when a backend fails: it starts from a feasible ``y`` (the hqp always
    has one, :math:`z = 0`), keeps every iterate feasible (ratio test), adds the
    blocking row, drops the row of most wrong-signed multiplier, and ends at a KKT
    point. Slower than a backend on big problems, but it cannot report a false
    infeasibility.

    Returns:
        A :class:`Polished` KKT point, or ``None`` after ``max_iter`` steps
        (default ``10 * (rows + columns)``).
    """
    rows = D.shape[0]
    max_iter = 10 * (rows + D.shape[1]) if max_iter is None else max_iter
    value = D @ y
    tight = ACTIVE_SET_TOL * 1e-3
    at_upper = np.isfinite(upper) & (value >= upper - tight * relative_to_scale(upper))
    at_lower = np.isfinite(lower) & (value <= lower + tight * relative_to_scale(lower)) & ~at_upper
    dual_tol = DUAL_TOL * max(1.0, float(np.linalg.norm(R.T @ c, np.inf)))
    for _ in range(max_iter):
        index = np.flatnonzero(at_upper | at_lower)
        E = D[index]
        basis = null_space_basis(E, rcond=1e-12) if index.size else np.eye(D.shape[1])
        if basis.shape[1] and R.shape[0]:
            t = np.linalg.lstsq(R @ basis, c - R @ y, rcond=None)[0]
            step = basis @ t
        else:
            step = np.zeros_like(y)
        if np.linalg.norm(step) > 1e-14 * (1.0 + np.linalg.norm(y)):
            # Ratio test: the longest feasible part of the step.
            change = D @ step
            value = D @ y
            alpha, blocking, to_upper = 1.0, -1, True
            for i in map(int, np.flatnonzero(~(at_upper | at_lower))):
                if change[i] > 0 and np.isfinite(upper[i]):
                    ratio = max(upper[i] - value[i], 0.0) / change[i]
                    if ratio < alpha:
                        alpha, blocking, to_upper = ratio, i, True
                elif change[i] < 0 and np.isfinite(lower[i]):
                    ratio = max(value[i] - lower[i], 0.0) / -change[i]
                    if ratio < alpha:
                        alpha, blocking, to_upper = ratio, i, False
            y = y + alpha * step
            if blocking >= 0:
                if to_upper:
                    at_upper[blocking] = True
                else:
                    at_lower[blocking] = True
                continue
        gradient = R.T @ (R @ y - c)
        mu = np.linalg.lstsq(E.T, -gradient, rcond=None)[0] if index.size else np.zeros(0)
        signed = np.where(at_upper[index], mu, -mu)
        if index.size and signed.min() < -dual_tol:
            worst = index[int(np.argmin(signed))]
            at_upper[worst] = at_lower[worst] = False
            continue
        multipliers = np.zeros(rows)
        multipliers[index] = mu
        return Polished(y, at_upper | at_lower, multipliers)
    return None


