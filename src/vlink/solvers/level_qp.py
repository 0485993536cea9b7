r"""One level of the ``hqp`` cascade by a QP (docs/design.md section 3), and the test that it needs none.

:class:`vlink.solvers.hqp.HierarchicalQP` solves a level in closed form when the
unconstrained optimum of its equalities meets every hard row (:func:`meets_hard_rows`);
otherwise the level's QP in the null-space coordinates of the higher optima goes to
the backend, and its answer is polished (:mod:`vlink.solvers.polishing`) and its
strongly active rows fixed for the lower levels (:func:`solve_level_qp`).
"""

from __future__ import annotations

import numpy as np

from vlink.solvers.backends import QPBackend, QPProblem
from vlink.solvers.bounds import STRONG_TOL, ZERO_ROW
from vlink.solvers.levels import Level
from vlink.solvers.polishing import active_set_solve, constrained_least_squares, polish
from vlink.solvers.pseudo_inverse import null_space_basis
from vlink.solvers.solution import Status


class LevelOutcome:
    """The result of one level solve of the cascade: the new point, null-space basis, status and QP work."""

    __slots__ = ("x", "Z", "status", "iterations", "qp_solves", "backend_time")

    def __init__(self, x: np.ndarray, Z: np.ndarray | None, status: Status, iterations: int, qp_solves: int = 0,
                 backend_time: float | None = 0.0) -> None:
        # Z: orthonormal basis of what the lower levels may still change (None: all of x-space).
        self.x, self.Z, self.status, self.iterations = x, Z, status, iterations
        # QPs handed to the backend for this level (0 or 1) and its own time of them [s].
        self.qp_solves, self.backend_time = qp_solves, backend_time


def solve_level_qp(
    backend: QPBackend,
    level: Level,
    x0: np.ndarray,
    basis: np.ndarray,
    rank: int,
    sigma: np.ndarray | None,
    U: np.ndarray | None,
    G: np.ndarray,
    h: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    rcond: float,
    eye: np.ndarray,
) -> LevelOutcome:
    """One level of the cascade by a QP, when its unconstrained optimum breaks a hard row.

    In the coordinates ``x = x0 + basis z`` that :meth:`HierarchicalQP._solve_level
    <vlink.solvers.hqp.HierarchicalQP>` built: the first ``rank`` columns of ``basis``
    are the right singular vectors of the level's ``A Z`` (singular values ``sigma``,
    left ones ``U``). ``eye`` is the identity of x-space (the bounds' rows), ``rcond``
    the rank threshold of the strong rows' null space.
    """
    p = basis.shape[1]
    m_in = level.n_in
    R_eq = np.zeros((0, p))
    c_eq = np.zeros(0)
    if level.n_eq:
        R_eq = np.hstack([np.diag(sigma[:rank]), np.zeros((rank, p - rank))])  # type: ignore[index]
        c_eq = U[:, :rank].T @ (level.b - level.A @ x0)  # type: ignore[index]
    # Variables y = (z, w): z in `basis`, w the slacks of this level's inequalities;
    # objective ||R y - c||^2 = ||A x - b||^2 + ||w||^2 up to a constant.
    R = np.zeros((rank + m_in, p + m_in))
    R[:rank, :p] = R_eq
    R[rank:, p:] = np.eye(m_in)
    c = np.concatenate([c_eq, np.zeros(m_in)])

    # Constraint rows, each a row of x-space (kept to fix strongly active ones).
    x_rows: list[np.ndarray] = []
    slack_rows: list[np.ndarray] = []
    row_lower: list[np.ndarray] = []
    row_upper: list[np.ndarray] = []
    if m_in:
        # C (x0 + basis z) - w <= d
        x_rows.append(level.C)
        slack_rows.append(-np.eye(m_in))
        row_lower.append(np.full(m_in, -np.inf))
        row_upper.append(level.d - level.C @ x0)
    if G.shape[0]:
        # Higher inequalities with their optimal slacks, relaxed so that z = 0 is feasible.
        x_rows.append(G)
        slack_rows.append(np.zeros((G.shape[0], m_in)))
        row_lower.append(np.full(G.shape[0], -np.inf))
        row_upper.append(np.maximum(h - G @ x0, 0.0))
    bounded = np.flatnonzero(np.isfinite(lower) | np.isfinite(upper))
    if bounded.size:
        x_rows.append(eye[bounded])
        slack_rows.append(np.zeros((bounded.size, m_in)))
        row_lower.append(np.minimum(lower[bounded] - x0[bounded], 0.0))
        row_upper.append(np.maximum(upper[bounded] - x0[bounded], 0.0))
    if x_rows:
        X = np.vstack(x_rows)
        D = np.hstack([X @ basis, np.vstack(slack_rows)])
        d_lower, d_upper = np.concatenate(row_lower), np.concatenate(row_upper)
        # Rows that z cannot change (and no slack) are constant, met at z = 0: drop.
        # "Cannot change" relative to the row's own size in x (a feasibility row
        # C_i x <= d_i means the same at any scale of C_i): a higher row of tiny
        # entries that z still moves is kept.
        norms = np.linalg.norm(D, axis=1)
        keep = norms > ZERO_ROW * np.linalg.norm(X, axis=1)
        X, D, d_lower, d_upper, norms = X[keep], D[keep], d_lower[keep], d_upper[keep], norms[keep]
    else:
        X = np.zeros((0, x0.size))
        D = np.zeros((0, p + m_in))
        d_lower = d_upper = norms = np.zeros(0)

    if D.shape[0]:
        # Unit rows: the backends' tolerances then mean the same on every row.
        D, d_lower, d_upper = D / norms[:, None], d_lower / norms, d_upper / norms

    status = Status.OPTIMAL
    iterations = qp_solves = 0
    backend_time: float | None = 0.0
    strong = np.zeros(0, dtype=bool)
    if D.shape[0] == 0:
        y = constrained_least_squares(R, c, np.zeros((0, p + m_in)), np.zeros(0))
    else:
        H = R.T @ R
        g = -R.T @ c
        found = backend.solve(QPProblem(H, g, D, d_lower, d_upper))
        iterations, qp_solves, backend_time = found.iterations, 1, found.backend_time
        polished = polish(R, c, D, d_lower, d_upper, found.y, found.z) if found.y is not None else None
        if polished is None and found.status != "solved":
            # The backend gave up (e.g. a false infeasibility on a thin feasible
            # set); z = 0 with the least slacks is feasible by construction, so
            # an active-set method from there cannot fail that way.
            start_point = np.zeros(p + m_in)
            if m_in:
                start_point[p:] = np.maximum(level.C @ x0 - level.d, 0.0)
            polished = active_set_solve(R, c, D, d_lower, d_upper, start_point)
        if polished is not None:
            # A KKT point of a convex QP: the optimum, exact on its active set.
            y = polished.y
            gradient_scale = max(1.0, float(np.linalg.norm(R.T @ c, np.inf)))
            strong = np.abs(polished.multipliers) > STRONG_TOL * gradient_scale
        elif found.y is not None and found.status in ("solved", "max_iter"):
            y = found.y
            if found.status == "max_iter":
                status = Status.MAX_ITER
        else:
            return LevelOutcome(x0, basis, Status.SOLVER_FAILED, iterations, qp_solves, backend_time)
    z = y[:p]
    x = x0 + basis @ z
    Z_next = basis[:, rank:]
    if strong.any() and Z_next.shape[1]:
        # A row with a positive multiplier is active on the whole optimal set
        # (complementarity holds for every primal-dual optimal pair), so it is an
        # equality for the lower levels: remove its direction from Z as well. This
        # keeps their QPs free of degenerate, "implicit equality" inequalities.
        # A strong row of this level's C x - w <= d whose C row is zero holds the
        # slack only (x cannot change it): it fixes no direction of x, and its
        # zero norm must not be divided by.
        F = X[strong]
        row_norms = np.linalg.norm(F, axis=1)
        F = F[row_norms > ZERO_ROW] / row_norms[row_norms > ZERO_ROW, None]
        if F.shape[0]:
            Z_next = Z_next @ null_space_basis(F @ Z_next, rcond=rcond, scale=1.0)
    return LevelOutcome(x, Z_next, status, iterations, qp_solves, backend_time)


def meets_hard_rows(
    x: np.ndarray, x0: np.ndarray, level: Level, G: np.ndarray, h: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> bool:
    r"""Whether ``x`` meets, with zero slack, the rows the level's QP would hold.

    The same rows as :meth:`vlink.solvers.hqp.HierarchicalQP._solve_level` builds, in x-space: this
    level's :math:`C x \le d`; the higher rows relaxed so that ``x0`` is feasible,
    :math:`G x \le \max(h, G x_0)`; the bounds relaxed likewise,
    :math:`\min(l, x_0) \le x \le \max(u, x_0)`. No tolerance: a point on the
    fence goes to the QP.
    """
    # ndarray.all() rather than np.all(): the same test without numpy's dispatch
    # wrapper (this runs for every level of every step). At x = x0 (a level that
    # moves nothing) the relaxed bounds and higher rows hold by construction; else
    # the unrelaxed rows are tried first: meeting them meets the relaxed ones.
    moved = x is not x0
    if moved and not ((x >= lower).all() and (x <= upper).all()):
        if not ((x >= np.minimum(lower, x0)).all() and (x <= np.maximum(upper, x0)).all()):
            return False
    if level.n_in and not (level.C @ x <= level.d).all():
        return False
    if moved and G.shape[0]:
        Gx = G @ x
        if not (Gx <= h).all() and not (Gx <= np.maximum(h, G @ x0)).all():
            return False
    return True
