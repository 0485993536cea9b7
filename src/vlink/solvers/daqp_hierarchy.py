r"""``hqp`` on DAQP's native hierarchy: one fast call, a certificate, the cascade as fallback.

Backend ``"daqp"`` of the ``hqp`` method (``make_solver("hqp", backend="daqp")``,
``Controller(method="hqp", backend="daqp")``, scenario key ``solver.backend``). The
answer is always the one of the lexicographic cascade of docs/design.md section 3
(:class:`vlink.solvers.hqp.HierarchicalQP`); it is reached two ways:

- **Fast path.** The same checked, scale-normalized stack as the cascade
  (:meth:`HierarchicalQP.prepare`, here one compiled call: :mod:`vlink.solvers.scaling_kernels`) goes to DAQP's hierarchical least-distance solver
  (Arnström, Bemporad & Axehill 2022), each level in one C call's hierarchy: the hard bounds as the first
  level, every task level soft. Its objective is the least distance :math:`\tfrac12\|y\|^2`, so its
  answer is the smallest :math:`y` on the levels' optimal set: the minimum norm needs no level of its own
  (with a last level :math:`y = 0` the answers were the same to ~1e-17 on samm-visibility's stacks, and
  DAQP had n more rows to solve).
  DAQP relaxes each soft row by :math:`\rho\lambda` (its ``rho_soft``), which pulls the
  answer towards the origin by a little; on the bundled loops' stacks the first answer is
  ~1e-12 (relative) from the one below, and certified on every step. Only an answer the
  certificate refuses gets a second call, with the origin moved to it and a last level
  :math:`y = 0` (the norm is of the answer, not of the step from the first one), which leaves
  :math:`\rho` times that first error (~1e-16 relative), and the certificate again.
- **Certificate.** DAQP's answer is then *checked* to be the lexicographic optimum of
  the cascade's problem, in the cascade's own metric: for every level :math:`k`, the
  gradient of its objective :math:`\|A_k y - b_k\|^2 + \|\max(0, C_k y - d_k)\|^2`
  must be balanced by the rows the higher levels hold at the answer (their
  equalities, free multipliers; their active or violated inequality rows and the
  active bounds, multipliers :math:`\ge 0`), and the last gradient :math:`y` (the
  minimum norm) by all of them. With those rows linearly independent the
  multipliers are unique, so one Householder QR of those rows in priority
  order (:math:`J = L Q`) gives every level's multipliers; a row that depends on
  earlier ones is given multiplier 0 (the rows left span the same space, so a
  balance found without it is a balance), and so is a row nearly dependent on them (a
  distance below :data:`INDEPENDENT`, whose multipliers could not be judged: the rows
  left must balance without it), but for rows too close to dependent to decide
  (:data:`DEPENDENT` to :data:`UNCERTAIN`), which send the stack to the cascade. Where a multiplier of the kept rows has
  a wrong sign: a row held with a clearly positive multiplier
  by a level is active on that level's whole optimal set, so the levels below
  hold it as an equality, multiplier free (the cascade's own rule); and with
  dependent rows the multipliers are not unique, so the level looks for others
  over every held row, its inequality rows of a wrong sign at 0 in turn
  (:func:`_signed_balance`). Any multipliers that balance with the right signs
  are a certificate. A posture level holding every joint under an active line
  of sight was such a stack (16 % of samm-visibility's), a tracking level
  holding the line of sight another (planar-visibility's).
  The certificate but for that search is one compiled call
  (:mod:`vlink.solvers.daqp_certificate`, numba: the rows' values, the gradients, the
  QR, the multipliers by back substitution, the balance and sign tests); the search
  (least squares, rare) runs after it in numpy, for the levels the kernel names.
  This is a sufficient optimality condition (the problem of each level is convex),
  so it covers what DAQP is known to get wrong on its own: it weighs a soft row's
  slack by :math:`1/\|a_i\|^2` (it scales every row to unit norm), so a conflicting
  level of unequal row norms gets another least-squares answer; and a soft row that
  repeats a higher one can end its hierarchy early.
- **Fallback.** When DAQP fails (a negative exit flag: its positive ones are
  successes, the certificate decides), or the certificate does (a gradient not balanced,
  a multiplier of the wrong sign, rows too close to dependent to decide, weights
  :math:`W \ne I`), the stack is solved by the cascade with ProxSuite. The
  :class:`~vlink.Solution` says which path ran: ``backend`` is ``"daqp"`` or
  ``"daqp->proxsuite"``, ``qp_solves`` counts the DAQP calls and the cascade's QPs.

Statuses, residuals, active sets, ``strict`` errors and the handling of crossed
bounds are the cascade's (:meth:`HierarchicalQP.finish`), computed from the answer.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from vlink.compiled import interruptible
from vlink.exceptions import BackendNotFound, InvalidInput
from vlink.solvers.bounds import FEASIBILITY_TOL
from vlink.solvers.hqp import HierarchicalQP, PreparedStack, raise_for_status
from vlink.solvers.levels import Level
from vlink.solvers.pseudo_inverse import RCOND
from vlink.solvers.scaling import stacked_parts
from vlink.solvers.solution import Solution, Status
from vlink.validation import all_finite

NAME = "daqp"
FALLBACK = "proxsuite"
# DAQP's "infinity": a bound beyond it is no bound.
INF = 1e30
# DAQP's primal tolerance on the normalized stack (rows of largest entry in [1, 2),
# y of order one): tight, as the certificate below is.
PRIMAL_TOL = 1e-12
# A bound or an inequality row within this (times 1 + |bound|) of its bound counts
# as active at the answer (it may then hold the lower levels, with a multiplier >= 0).
ACTIVE_TOL = 1e-9
# A gradient balanced to this (relative to 1 + its size and the multipliers') is balanced.
BALANCE_TOL = 1e-9
# A multiplier above -this (same scale) has the right sign.
SIGN_TOL = 1e-9
# A unit row's distance to the span of the earlier held rows decides its part in the certificate:
# - below DEPENDENT it is in that span (round-off): dropped, multiplier 0;
# - between DEPENDENT and UNCERTAIN the rows are too close to dependent to decide: the
#   cascade's rank rule (rcond 1e-9 on unit rows) could take them either way, and its answer
#   with them, so the stack goes to the cascade;
# - between UNCERTAIN and INDEPENDENT the cascade holds the row as independent, but
#   multipliers over it would be of order 1 / distance, which no balance tolerance can judge:
#   it is dropped, multiplier 0, and the balance of the rows left decides (multipliers that
#   balance with the right signs are a certificate whichever rows carry them);
# - from INDEPENDENT on it is independent.
DEPENDENT = 1e-10
UNCERTAIN = 1e-8
INDEPENDENT = 1e-6


class DaqpHierarchicalQP:
    r"""Method ``hqp`` with backend ``"daqp"``: DAQP's hierarchy, certified, with the cascade as fallback.

    The arguments of :class:`~vlink.solvers.hqp.HierarchicalQP` (the fallback cascade
    gets them: ``weights``, ``strict``, ``rcond``, ``tolerance``; ``backend_options``
    are the fallback ProxSuite's). Stateless on the fast path (DAQP starts cold; the
    fallback keeps its warm starts). The certificate's kernels and the stack preparation's are
    compiled (or loaded from numba's cache) when it is made (:mod:`vlink.solvers.daqp_certificate`,
    :mod:`vlink.solvers.scaling_kernels`).

    Raises:
        BackendNotFound: daqp is not installed.
    """

    method = "hqp"
    uses_bounds = True
    keeps_field_of_view = True

    def __init__(self, *, weights: Any = None, strict: bool = False, rcond: float = RCOND,
                 tolerance: float = FEASIBILITY_TOL, backend_options: dict[str, Any] | None = None) -> None:
        self._daqp = _import_daqp()
        self.cascade = HierarchicalQP(FALLBACK, weights=weights, strict=strict, rcond=rcond, tolerance=tolerance,
                                      backend_options=backend_options)
        self.backend = NAME
        self.fallbacks = 0  # stacks the certificate sent to the cascade, over this object's life
        # The certificate's kernels compiled (or loaded from numba's cache) now, not in the first
        # control step (a first compile takes seconds).
        _certificate_kernels().warm_up()
        # prepare's steps compiled likewise (the same prepared stack bit for bit, vlink.solvers.scaling_kernels).
        self.cascade.compile_prepare()

    # The cascade's settings are this solver's (one copy, so they cannot disagree).
    @property
    def weights(self) -> Any:
        return self.cascade.weights

    @weights.setter
    def weights(self, weights: Any) -> None:
        self.cascade.weights = weights

    @property
    def strict(self) -> bool:
        return self.cascade.strict

    @strict.setter
    def strict(self, strict: bool) -> None:
        if not isinstance(strict, bool):
            raise InvalidInput("strict", strict, "True or False")
        self.cascade.strict = strict

    @property
    def rcond(self) -> float:
        return self.cascade.rcond

    @property
    def tolerance(self) -> float:
        return self.cascade.tolerance

    @property
    def backend_options(self) -> dict[str, Any] | None:
        """The fallback ProxSuite's options (:attr:`HierarchicalQP.backend_options`); settable."""
        return self.cascade.backend_options

    @backend_options.setter
    def backend_options(self, options: dict[str, Any] | None) -> None:
        self.cascade.backend_options = options

    def check_stack(self, stack: Any) -> None:
        """Every task form is allowed: equalities, inequalities, both."""

    def assemble(self, stack: Any, state: Any, dt: float) -> list[Level]:
        return self.cascade.assemble(stack, state, dt)

    def saturated(self, levels: Sequence[Level], indices: Sequence[int], values: Sequence[float]) -> list[Level]:
        return self.cascade.saturated(levels, indices, values)

    def reset(self) -> None:
        """Forget the fallback's warm starts (the fast path keeps none)."""
        self.cascade.reset()

    def solve(self, levels: Sequence[Level], *, bounds: Any = None, weights: Any = None, n: int | None = None,
              strict: bool | None = None) -> Solution:
        """Solve a stack, highest priority first: the arguments, return and errors of :meth:`HierarchicalQP.solve`."""
        start = time.perf_counter()
        prepared = self.cascade.prepare(levels, bounds=bounds, weights=weights, n=n)
        identity = (self.weights if weights is None else weights) is None
        y, iterations, calls, backend_time = self._fast(prepared) if identity and prepared.size else (None, 0, 0, 0.0)
        if y is not None:
            solution = self.cascade.finish(prepared, y, [Status.OPTIMAL] * len(prepared.stack), backend=NAME,
                                           start=start, iterations=iterations, qp_solves=calls,
                                           backend_time=backend_time)
        else:
            self.fallbacks += 1
            exact = self.cascade.solve_prepared(prepared, start=start)  # the stack as prepared above
            # The DAQP calls that ran before the cascade count too; the time is known only when
            # the cascade's backend times itself (ProxSuite with compute_timings).
            spent = None if exact.backend_time is None else exact.backend_time + backend_time
            solution = dataclasses.replace(exact, backend=f"{NAME}->{FALLBACK}", qp_solves=exact.qp_solves + calls,
                                           iterations=exact.iterations + iterations, backend_time=spent,
                                           solve_time=time.perf_counter() - start)
        if self.strict if strict is None else strict:
            raise_for_status(solution)
        return solution

    # -- the fast path ---------------------------------------------------------------
    def _fast(self, prepared: PreparedStack) -> tuple[np.ndarray | None, int, int, float]:
        """``(y, iterations, calls, DAQP's own time)``: ``y`` the answer if DAQP's is certified, else
        ``None`` (with the DAQP calls that did run and what they cost).

        One DAQP call, then the certificate. Only an answer it refuses gets the second call, from
        that answer (module docstring: it takes DAQP's relaxation of the soft rows out), and the
        certificate again: the first answer is certified on every step of the bundled loops, and a
        call costs about as much as the certificate."""
        stacked = StackedRows.of(prepared)
        problem = self._problem(prepared, stacked)
        y, iterations, backend_time = self._call(problem, stacked.layout, None)
        calls = 1
        if y is not None and certified(prepared, y, stacked):
            return y, iterations, calls, backend_time
        if y is not None:
            calls += 1
            y, more, spent = self._call(problem, stacked.layout, y)
            iterations, backend_time = iterations + more, backend_time + spent
            if y is not None and certified(prepared, y, stacked):
                return y, iterations, calls, backend_time
        return None, iterations, calls, backend_time

    @staticmethod
    @interruptible
    def _problem(prepared: PreparedStack, stacked: StackedRows) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """DAQP's ``(A, high, low)``: the levels' rows, then the minimum norm y = 0 (W = I; the second call's);
        the bounds are DAQP's simple bounds; fresh arrays (DAQP takes writable buffers only), in one compiled call."""
        return _certificate_kernels().daqp_problem(stacked.J, stacked.rhs, prepared.lower, prepared.upper,
                                                   stacked.layout.is_in)

    @interruptible
    def _call(self, problem: tuple[np.ndarray, np.ndarray, np.ndarray], layout: Layout,
              origin: np.ndarray | None) -> tuple[np.ndarray | None, int, float]:
        """One DAQP call on ``problem``, its origin moved to ``origin`` if given (the second call):
        ``(y, iterations, DAQP's own time)``, ``y`` ``None`` when DAQP failed."""
        A, high, low = problem
        points, sense = layout.break_points, layout.sense
        if origin is not None:  # the origin moved to the first answer, y = 0 the last level (module docstring)
            high, low = _certificate_kernels().shifted(origin, A @ origin, high, low)
        elif layout.rows.size:
            # The first call without the last level: DAQP solves least-distance problems, so its answer is
            # already the smallest y on the levels' optimal set (the same y to ~1e-17 on samm-visibility's
            # stacks, a level of n rows less to solve); the certificate checks that minimum norm too.
            # Views of the first rows and sides, C-contiguous (DAQP reads them and writes none).
            rows, sides = layout.rows.size, layout.rows.size + A.shape[1]
            A, high, low, points, sense = A[:rows], high[:sides], low[:sides], layout.first_points, sense[:sides]
        try:
            step, _, flag, info = self._daqp.solve(None, None, A, high, low, sense.copy(), break_points=points,
                                                   primal_tol=PRIMAL_TOL)
        except Exception:  # noqa: BLE001 - any DAQP error means: the cascade decides
            return None, 0, 0.0
        iterations = int(info.get("iterations", 0))
        spent = float(info.get("solve_time", 0.0)) + float(info.get("setup_time", 0.0))
        # DAQP's exit flags: > 0 a success (1 optimal, 2 optimal with soft rows violated, a
        # conflicting level; daqp 0.11 also gives 3 on some planar-visibility stacks, whose
        # answers the certificate then proves), < 0 a failure. The certificate decides.
        if not flag > 0:
            return None, iterations, spent
        step = np.asarray(step, dtype=float)
        if not all_finite(step):
            return None, iterations, spent
        return (step if origin is None else origin + step), iterations, spent


class Layout(NamedTuple):
    """Where each level's rows sit in :class:`StackedRows` (the same for every stack of one shape: kept).

    Attributes:
        is_in: Per row, True for an inequality row (``C``), False for an equality (``A``).
        owner: Per row, the index of its level.
        levels: Number of levels.
        break_points: DAQP's level ends: the bounds, then each level with rows, then the minimum norm.
        first_points: ``break_points`` but the minimum norm's (DAQP's first call, :meth:`DaqpHierarchicalQP._call`).
        sense: DAQP's per-row state (all zero: nothing active, nothing soft yet); pass a copy (DAQP writes it).
        any_in: Whether any row is an inequality.
        all_held: Per row, True (the rows the certificate holds when there is no inequality).
        rows: ``arange`` of the rows.
        starts: Each level's first row, then the number of rows.
    """

    is_in: np.ndarray
    owner: np.ndarray
    levels: int
    break_points: np.ndarray
    first_points: np.ndarray
    sense: np.ndarray
    any_in: bool
    all_held: np.ndarray
    rows: np.ndarray
    starts: np.ndarray


class StackedRows(NamedTuple):
    """Every normalized level's rows in priority order (each level: ``A``, then ``C``), and their right-hand sides."""

    J: np.ndarray
    rhs: np.ndarray
    layout: Layout

    @classmethod
    def of(cls, prepared: PreparedStack) -> StackedRows:
        plan = prepared.plan
        if plan is not None:  # the compiled prepare's plan knows the shape (its levels are made when read)
            counts = plan.counts
        else:
            counts = tuple([(level.A.shape[0], level.C.shape[0]) for level in prepared.normalized])  # (n_eq, n_in)
        shape = (prepared.size, counts)
        layout = _LAYOUTS.get(shape)
        if layout is None:
            if len(_LAYOUTS) >= MAX_LAYOUTS:  # a long run of ever new shapes: start over, not grow
                _LAYOUTS.clear()
            layout = _LAYOUTS[shape] = _layout(prepared.size, list(counts))
        if prepared.rows is not None and prepared.rhs is not None:  # stacked already (prepare)
            return cls(prepared.rows, prepared.rhs, layout)
        matrices, vectors, _ = stacked_parts(prepared.normalized)
        if matrices:
            J, rhs = np.vstack(matrices), np.concatenate(vectors)
        else:
            J, rhs = np.zeros((0, prepared.size)), np.zeros(0)
        # Read-only, as prepare's stacked rows are: one array type for the certificate's kernels.
        J.setflags(write=False)
        rhs.setflags(write=False)
        return cls(J, rhs, layout)


def _layout(size: int, counts: list[tuple[int, int]]) -> Layout:
    is_in = np.repeat(np.tile([False, True], len(counts)), [n for pair in counts for n in pair])
    owner = np.repeat(np.arange(len(counts)), [n_eq + n_in for n_eq, n_in in counts])
    ends = np.cumsum([n_eq + n_in for n_eq, n_in in counts if n_eq + n_in]) + size
    rows = int(is_in.size)
    break_points = np.array([size, *ends, size + rows + size], dtype=np.intc)
    starts = np.concatenate([[0], np.cumsum([n_eq + n_in for n_eq, n_in in counts])]).astype(np.intp)
    return Layout(is_in, owner, len(counts), break_points, break_points[:-1].copy(),
                  np.zeros(size + rows + size, dtype=np.intc),
                  bool(is_in.any()), np.ones(rows, dtype=bool), np.arange(rows), starts)


# Layouts by (size, (n_eq, n_in) per level): a control loop's stacks have a handful of shapes
# (its close pairs come and go); at most MAX_LAYOUTS are kept.
MAX_LAYOUTS = 256
_LAYOUTS: dict[tuple[Any, ...], Layout] = {}
@interruptible
def certified(prepared: PreparedStack, y: np.ndarray, stacked: StackedRows | None = None) -> bool:
    r"""Whether ``y`` is the lexicographic optimum of ``prepared`` (identity weights), by its KKT conditions.

    See the module docstring. Rows, in priority order: the active bounds, then per
    level its equalities (free multipliers) and its active or violated inequalities
    (multipliers :math:`\ge 0`, holding at their optimal slack for the lower levels).
    Level :math:`k`'s gradient :math:`g_k` must equal :math:`-J_p^T \lambda` over the
    rows :math:`J_p` of the levels above it; the minimum norm's gradient is :math:`y`.
    Every level in one compiled call (:mod:`vlink.solvers.daqp_certificate`: the rows'
    values, the gradients, one QR for the multipliers); the levels whose multipliers of a
    wrong sign leave it to other multipliers over every held row get
    :func:`_signed_balance` after it (``stacked``: the rows of ``prepared``, if built).
    """
    kernels = _certificate_kernels()
    if stacked is None:
        stacked = StackedRows.of(prepared)
    layout = stacked.layout
    # One array type per argument (numba compiles a version per type): y writable, as _fast makes it.
    if not (y.flags.writeable and y.flags.c_contiguous and y.dtype == np.float64):
        y = np.array(y, dtype=float)
    arguments = (stacked.J, stacked.rhs, y, prepared.lower, prepared.upper, layout.is_in, layout.starts)
    verdict = kernels.verdict(*arguments)
    if verdict != kernels.SIGNED:
        return bool(verdict == kernels.CERTIFIED)
    _, G, rows, sign, ends, needs, freed = kernels.detail(*arguments)
    # The levels whose kept rows' multipliers keep a wrong sign (freed rows aside): other multipliers
    # over every held row above them (dependent ones included), the rows a level above
    # holds by its optimum free.
    for k in needs.nonzero()[0]:
        end = ends[k]
        if not _signed_balance(rows[:end], (sign & ~freed[k])[:end], G[:, k]):
            return False
    return True


_KERNELS: Any = None


def _certificate_kernels() -> Any:
    """:mod:`vlink.solvers.daqp_certificate`, imported at the first certificate (it starts numba)."""
    global _KERNELS
    if _KERNELS is None:
        from vlink.solvers import daqp_certificate

        _KERNELS = daqp_certificate
    return _KERNELS


def _signed_balance(J: np.ndarray, sign: np.ndarray, g: np.ndarray) -> bool:
    r"""Whether some multipliers balance ``g`` by the unit rows ``J`` (``g + J^T \lambda = 0``)
    with :math:`\lambda_i \ge 0` where ``sign``: the same test as :func:`certified`'s, for
    one level, on every held row (dependent ones included).

    The least-squares multipliers of the rows left (singular values below
    :data:`INDEPENDENT` of the largest cut, so none is made of round-off), then the
    rows of a wrong sign are given multiplier 0 and the rest solved again, until
    every sign is right (a certificate: balanced, signs right) or the gradient is not
    balanced any more (no certificate found: the cascade decides). Each round drops a
    row, so at most one round per row.
    """
    active = np.ones(J.shape[0], dtype=bool)
    while True:
        rows = J[active]
        multipliers = np.linalg.lstsq(rows.T, -g, rcond=INDEPENDENT)[0]
        size_of = 1.0 + float(np.abs(g).max(initial=0.0)) + float(np.abs(multipliers).max(initial=0.0))
        if np.abs(g + rows.T @ multipliers).max(initial=0.0) > BALANCE_TOL * size_of:
            return False
        negative = sign[active] & (multipliers < -SIGN_TOL * size_of)
        if not negative.any():
            return True
        active[active.nonzero()[0][negative]] = False


def _import_daqp() -> Any:
    """daqp, imported when the first such solver is built (``import vlink`` does not pay for it)."""
    try:
        import daqp
    except ImportError:  # pragma: no cover - daqp is a dependency
        raise BackendNotFound("hierarchical QP backend", NAME, (FALLBACK,), hint="install it with: pip install daqp") from None
    return daqp
