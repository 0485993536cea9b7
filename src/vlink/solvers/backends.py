r"""QP backends by name: ProxSuite (default) and any backend of qpsolvers.

Every backend solves the same dense problem

.. math::

    \min_y \tfrac12 y^T H y + g^T y \quad\text{s.t.}\quad l \le D y \le u

(:class:`QPProblem`; :math:`\pm\infty` in ``l``/``u`` for one-sided rows) and is a
small stateful object: it keeps what it needs to warm-start the next solve of the
same size (ProxSuite keeps its ``proxqp.dense.QP`` object, qpsolvers backends the last
primal solution). :func:`make_backend` builds one by name; an unknown or missing name
raises :class:`~vlink.BackendNotFound` with the installed names and how to install it.
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple, Protocol

import numpy as np

from vlink.exceptions import BackendNotFound, InvalidInput

try:  # the registry is filled by what imports
    import proxsuite as _proxsuite

    _PROXSUITE = hasattr(_proxsuite, "proxqp")
except ImportError:  # pragma: no cover - proxsuite is a dependency
    _proxsuite = None  # type: ignore[assignment]
    _PROXSUITE = False



@functools.cache
def _qpsolvers_module() -> Any:
    """qpsolvers, imported on first use (``None`` if not installed).

    Not at ``import vlink``: qpsolvers imports SciPy (~0.2 s), and the default
    backend is ProxSuite, which needs neither.
    """
    try:
        import qpsolvers
    except ImportError:  # pragma: no cover - qpsolvers is a dependency
        return None
    return qpsolvers

DEFAULT_BACKEND = "proxsuite"

# ProxSuite stops at ||primal|| and ||dual residual|| <= EPS_ABS; the hqp then polishes
# the active set it finds, so this only has to be tight enough to find that set.
PROXSUITE_EPS_ABS = 1e-10
# The cap is low on purpose: where ProxSuite converges it takes a few to a few dozen
# iterations (samm with 4 virtual links: median 2, p95 15), and where it does not (near
# duplicate line-of-sight rows at eps_abs 1e-10) it ran 10,000+ iterations, ~100 ms,
# twice with the cold retry, to hand the same iterate to polishing and, failing that,
# to the exact active-set fallback. Stopping at 1000 hands it over sooner.
PROXSUITE_MAX_ITER = 1_000

# Backends that factor H need it positive definite; a level's H is only semidefinite
# (free directions), so they get this much times max(1, max diag H) added. The
# polishing step removes its (tiny) bias.
QPSOLVERS_REGULARIZATION = 1e-10

# Tolerance options per qpsolvers backend (names as qpsolvers takes them).
_QPSOLVERS_OPTIONS: dict[str, dict[str, Any]] = {
    "proxqp": {"eps_abs": 1e-10, "eps_rel": 0.0},
    "osqp": {"eps_abs": 1e-9, "eps_rel": 0.0, "polish": True, "max_iter": 100_000},
    "clarabel": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
    "piqp": {"eps_abs": 1e-10, "eps_rel": 0.0},
}


class QPProblem(NamedTuple):
    r"""Dense QP :math:`\min \tfrac12 y^T H y + g^T y` s.t. :math:`l \le D y \le u`."""

    H: np.ndarray
    g: np.ndarray
    D: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


class QPResult(NamedTuple):
    """What a backend found.

    Attributes:
        y: The primal solution, or ``None`` when the backend found none.
        status: ``"solved"``, ``"max_iter"`` or ``"failed"``.
        iterations: Iterations the backend reports (0 if it reports none).
        message: The backend's own status or error text.
        z: Multipliers of the rows of ``D`` if the backend gives them (> 0 for a row
            pushing on its upper bound, < 0 on its lower bound), else ``None``.
        backend_time: The backend's own run time of this solve [s], as it measures
            it (ProxSuite with ``compute_timings``: setup + solve, both tries of a
            cold retry), or ``None`` when it does not time itself. What is left of
            the solve once vlink's Python around it is taken away.
    """

    y: np.ndarray | None
    status: str
    iterations: int = 0
    message: str = ""
    z: np.ndarray | None = None
    backend_time: float | None = None


class QPBackend(Protocol):
    """A stateful QP solver of :class:`QPProblem`."""

    name: str

    def solve(self, problem: QPProblem) -> QPResult:  # pragma: no cover - protocol
        ...


def qpsolvers_names() -> tuple[str, ...]:
    """Every backend name qpsolvers knows, installed or not."""
    qpsolvers = _qpsolvers_module()
    if qpsolvers is None:  # pragma: no cover
        return ()
    names = {key[: -len("_solve_problem")] for key in dir(qpsolvers.solvers) if key.endswith("_solve_problem")}
    return tuple(sorted(names))


def available_backends() -> tuple[str, ...]:
    """Names accepted by :func:`make_backend` on this install, sorted (imports qpsolvers)."""
    qpsolvers = _qpsolvers_module()
    names = set() if qpsolvers is None else set(qpsolvers.available_solvers)
    if _PROXSUITE:
        names.add("proxsuite")
    return tuple(sorted(names))


class ProxSuiteBackend:
    """``proxsuite.proxqp.dense`` with one QP object kept for warm starts.

    Args:
        eps_abs: Absolute stopping tolerance (default :data:`PROXSUITE_EPS_ABS`).
        max_iter: Iteration limit (default :data:`PROXSUITE_MAX_ITER`).
        preconditioner: Let ProxSuite equilibrate the problem (default ``False``).
            The hqp hands it problems it has scaled itself (diagonal Hessian, unit
            constraint rows), and ProxSuite's tolerances then hold in the original
            units; with its own Ruiz scaling they hold in the scaled ones and the
            answer is several decades less accurate.
        compute_timings: Let ProxSuite time itself (``settings.compute_timings``)
            and report it as :attr:`QPResult.backend_time` (default ``False``:
            ProxSuite's timers are not free, and only benchmarks read them).
    """

    name = "proxsuite"

    def __init__(
        self,
        eps_abs: float = PROXSUITE_EPS_ABS,
        max_iter: int = PROXSUITE_MAX_ITER,
        preconditioner: bool = False,
        compute_timings: bool = False,
    ) -> None:
        self.eps_abs = eps_abs
        self.max_iter = max_iter
        self.preconditioner = preconditioner
        if not isinstance(compute_timings, (bool, np.bool_)):
            raise InvalidInput("compute_timings", compute_timings, "True or False")
        self.compute_timings = bool(compute_timings)
        self._qp: Any = None
        self._shape: tuple[int, int] | None = None
        self._H: np.ndarray | None = None  # the Hessian the QP object holds (a copy)

    def solve(self, problem: QPProblem) -> QPResult:
        n, n_in = problem.H.shape[0], problem.D.shape[0]
        warm = self._qp is not None and self._shape == (n, n_in)
        result = self._solve(problem, warm)
        if warm and result.status != "solved":
            # A warm start from a different problem can mislead ProxSuite (e.g. into a
            # false infeasibility); it must never cost correctness: retry cold.
            cold = self._solve(problem, False)
            time = None
            if cold.backend_time is not None and result.backend_time is not None:
                time = cold.backend_time + result.backend_time
            result = cold._replace(iterations=cold.iterations + result.iterations, backend_time=time)
        return result

    def _solve(self, problem: QPProblem, warm: bool) -> QPResult:
        dense = _proxsuite.proxqp.dense
        n, n_in = problem.H.shape[0], problem.D.shape[0]
        D = problem.D if n_in else None
        lower = problem.lower if n_in else None
        upper = problem.upper if n_in else None
        try:
            if warm:
                # Same sizes as last call: keep the object, start from its last result.
                self._qp.settings.initial_guess = _proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
                # H=None keeps the Hessian the object holds: not sent again when unchanged
                # (e.g. a level of inequalities only: H = diag(0, ..., 1, ...) every step).
                same = self._H is not None and np.array_equal(self._H, problem.H)
                self._qp.update(
                    H=None if same else problem.H, g=problem.g, C=D, l=lower, u=upper,
                    update_preconditioner=self.preconditioner,
                )
                if not same:
                    self._H = np.array(problem.H, dtype=float)
            else:
                self._qp = dense.QP(n, 0, n_in)
                self._shape = (n, n_in)
                settings = self._qp.settings
                settings.eps_abs = self.eps_abs
                settings.eps_rel = 0.0
                settings.max_iter = self.max_iter
                settings.verbose = False
                # Without the gap test ProxSuite may stop at a point that meets the
                # primal and dual tolerances while ~1e-6 interior of its active rows.
                settings.check_duality_gap = True
                settings.eps_duality_gap_abs = self.eps_abs
                settings.eps_duality_gap_rel = 0.0
                settings.compute_timings = self.compute_timings
                self._qp.init(
                    problem.H, problem.g, None, None, D, lower, upper, compute_preconditioner=self.preconditioner
                )
                self._H = np.array(problem.H, dtype=float)
            self._qp.solve()
        except Exception as error:  # ProxSuite errors must not leak raw
            self._qp, self._shape, self._H = None, None, None
            return QPResult(None, "failed", 0, f"proxsuite: {error}")
        results = self._qp.results
        status = results.info.status
        outputs = _proxsuite.proxqp.QPSolverOutput
        y = np.array(results.x, dtype=float)
        z = np.array(results.z, dtype=float) if n_in else np.zeros(0)
        iterations = int(results.info.iter)
        # ProxSuite's run_time is setup + solve, in microseconds.
        time = 1e-6 * float(results.info.run_time) if self.compute_timings else None
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(z))):
            self._qp, self._shape, self._H = None, None, None
            return QPResult(None, "failed", iterations, f"proxsuite: {status} (non-finite)", backend_time=time)
        if status == outputs.PROXQP_SOLVED:
            return QPResult(y, "solved", iterations, str(status), z, time)
        if status == outputs.PROXQP_MAX_ITER_REACHED:
            return QPResult(y, "max_iter", iterations, str(status), z, time)
        return QPResult(y, "failed", iterations, str(status), z, time)


class QpsolversBackend:
    """Any installed qpsolvers backend, warm-started from its last primal solution.

    Args:
        name: The qpsolvers name (``"quadprog"``, ``"proxqp"``, ``"osqp"``, ...).
        options: Keyword options passed to that solver (default: tight tolerances for
            the solvers vlink knows, see ``_QPSOLVERS_OPTIONS``).
    """

    def __init__(self, name: str, options: dict[str, Any] | None = None) -> None:
        self.name = name
        self.options = dict(_QPSOLVERS_OPTIONS.get(name, {}) if options is None else options)
        self._last: np.ndarray | None = None

    def solve(self, problem: QPProblem) -> QPResult:
        H, g, D = problem.H, problem.g, problem.D
        n = H.shape[0]
        # Two-sided rows become G y <= h rows (qpsolvers' form).
        has_upper = np.isfinite(problem.upper)
        has_lower = np.isfinite(problem.lower)
        G = np.vstack([D[has_upper], -D[has_lower]]) if D.shape[0] else np.zeros((0, n))
        h = np.concatenate([problem.upper[has_upper], -problem.lower[has_lower]]) if D.shape[0] else np.zeros(0)
        P = H + QPSOLVERS_REGULARIZATION * max(1.0, float(np.max(np.diag(H), initial=0.0))) * np.eye(n)
        initvals = self._last if self._last is not None and self._last.shape == (n,) else None
        qpsolvers = _qpsolvers_module()
        try:
            qp = qpsolvers.Problem(P, g, G if G.shape[0] else None, h if G.shape[0] else None)
            solution = qpsolvers.solve_problem(qp, solver=self.name, initvals=initvals, **self.options)
        except Exception as error:  # e.g. quadprog's ValueError on a degenerate problem
            return QPResult(None, "failed", 0, f"{self.name}: {error}")
        y = solution.x
        if y is None or not solution.found or not np.all(np.isfinite(y)):
            return QPResult(None, "failed", 0, f"{self.name}: no solution found")
        self._last = np.array(y, dtype=float)
        z = None
        if solution.z is not None and np.shape(solution.z) == (G.shape[0],) and np.all(np.isfinite(solution.z)):
            # Back from G y <= h rows to the two-sided rows of D.
            z = np.zeros(D.shape[0])
            count = int(has_upper.sum())
            z[has_upper] += solution.z[:count]
            z[has_lower] -= solution.z[count:]
        return QPResult(self._last.copy(), "solved", _iterations(solution.extras), "found", z)


def _iterations(extras: Any) -> int:
    """Best-effort iteration count from a qpsolvers ``Solution.extras``."""
    if not isinstance(extras, dict):
        return 0
    for key in ("iterations", "iter", "num_iter"):
        value = extras.get(key)
        if isinstance(value, (int, np.integer)):
            return int(value)
        if isinstance(value, np.ndarray) and value.size:
            return int(value.flat[0])
    info = extras.get("info")
    for attribute in ("iter", "iterations"):
        value = getattr(info, attribute, None)
        if isinstance(value, (int, np.integer)):
            return int(value)
    return 0


def make_backend(name: str, options: dict[str, Any] | None = None) -> ProxSuiteBackend | QpsolversBackend:
    """Build a fresh backend by name.

    Args:
        name: ``"proxsuite"`` (``proxsuite.proxqp.dense``, the default) or any name in
            ``qpsolvers.available_solvers``.
        options: Backend options: for ``"proxsuite"`` the keywords of
            :class:`ProxSuiteBackend`, for qpsolvers the solver's keyword options.

    Raises:
        BackendNotFound: the name is unknown or its package is not installed; the
            message lists the installed names and the ``pip install`` that adds it.
    """
    if name == "proxsuite" and _PROXSUITE:  # the default: no need to import qpsolvers
        return ProxSuiteBackend(**(options or {}))
    available = available_backends()
    if isinstance(name, str) and name in available and name != "proxsuite":
        return QpsolversBackend(name, options)
    if name == "proxsuite":
        hint = "install it with: pip install proxsuite"
    elif isinstance(name, str) and name in qpsolvers_names():
        hint = f"{name!r} is a qpsolvers backend that is not installed; install it with: pip install qpsolvers[{name}]"
    else:
        hint = (
            "use 'proxsuite' or a qpsolvers backend name; a missing one installs with "
            "pip install qpsolvers[NAME], e.g. pip install qpsolvers[quadprog]"
        )
    raise BackendNotFound("QP backend", str(name), available, hint=hint)
