r"""What a solve gives: the :class:`Solution`, one :class:`LevelResult` per level, and its :class:`Status`.

Every solver returns a :class:`Solution` (the command, its levels' results, a status and timing);
the levels it solved are :class:`vlink.Level` objects (:mod:`vlink.solvers.levels`, which re-exports
these types). A :class:`LevelResult` of a solver is *deferred*: its residual, violation and active
set are computed from its level and the command when first read.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any, cast

import numpy as np

if TYPE_CHECKING:  # levels imports this module (it re-exports these types)
    from vlink.solvers.levels import Level


def _shared(array: np.ndarray) -> np.ndarray:
    """A view of ``array`` once it is read-only: numpy refuses to make a view of a read-only base writable
    again, so no holder can change what the others see (as :mod:`vlink.solvers.levels`' shared arrays)."""
    array.setflags(write=False)
    return array[...]


# The (empty) active set of a level without inequalities, shared by every such result.
_NO_ROWS = _shared(np.zeros(0, dtype=int))


class Status(StrEnum):
    r"""How a solve ended. Members are strings, so ``status == "optimal"`` works.

    Attributes:
        OPTIMAL: Every level was solved to tolerance. Equality rows that conflict
            with higher levels are not a failure: they show in the residuals.
        LEVEL_INFEASIBLE: The inequalities :math:`C x \le d` of some level could
            not all be met under the hard bounds and the higher levels' optima. The
            answer minimizes that level's violation (its slack :math:`\|w\|^2`) and
            lower levels are still served in what freedom is left. Raised as
            :class:`~vlink.InfeasibleProblem` in strict mode.
        BOUNDS_INFEASIBLE: The hard bounds have ``lower > upper`` somewhere. Those
            variables are set to the midpoint of their bounds (the least violation in
            both the max and the 2-norm) and the stack is solved for the rest. Raised
            as :class:`~vlink.InfeasibleProblem` (``level=None``) in strict mode.
        MAX_ITER: A QP backend stopped at its iteration limit and its iterate could
            not be polished to an optimum; the best iterate found is kept.
        SOLVER_FAILED: A QP backend returned no solution at some level; the answer
            is the optimum of the levels above it (lower levels are left unsolved).
            Raised as :class:`~vlink.SolverError` in strict mode.
    """

    OPTIMAL = "optimal"
    LEVEL_INFEASIBLE = "level_infeasible"
    BOUNDS_INFEASIBLE = "bounds_infeasible"
    MAX_ITER = "max_iter"
    SOLVER_FAILED = "solver_failed"


class LevelResult:
    r"""How one level ended up at the returned command.

    Attributes:
        name: The level's name ("" if it has none).
        equality_residual: :math:`\|A x - b\|_2`.
        inequality_violation: :math:`\|\max(0, C x - d)\|_2`.
        active_set: Indices of the inequality rows at or past their bound.
        status: This level's own :class:`Status`.
        iterations: Backend iterations spent on it (0 in closed form).

    The solvers give :meth:`deferred` results: the residual, violation and active set
    are computed from the level and the command the first time they are read, so a
    control step whose caller reads only the command does not pay for them (issue 15:
    no per-step diagnostics the caller did not ask for). Read-only.
    """

    __slots__ = ("name", "_equality_residual", "_inequality_violation", "_active_set", "status", "iterations",
                 "_deferred")
    name: str
    status: Status
    iterations: int
    _equality_residual: float
    _inequality_violation: float
    _active_set: np.ndarray
    # (level, x, normalized levels, k, y): x in the caller's units (residual, violation), the
    # active set from the normalized level (normalized levels[k], looked up when first read: a
    # solver's may be made only then) at y (hqp tests activity there).
    _deferred: tuple[Level, np.ndarray, Sequence[Level] | None, int, np.ndarray | None] | None

    def __init__(self, name: str, equality_residual: float, inequality_violation: float, active_set: np.ndarray,
                 status: Status = Status.OPTIMAL, iterations: int = 0) -> None:
        for key, value in (("name", name), ("_equality_residual", equality_residual),
                           ("_inequality_violation", inequality_violation), ("_active_set", active_set),
                           ("status", status), ("iterations", iterations), ("_deferred", None)):
            object.__setattr__(self, key, value)

    @classmethod
    def deferred(cls, level: Level, x: np.ndarray, *, normalized: Level | None = None, y: np.ndarray | None = None,
                 status: Status = Status.OPTIMAL, copy: bool = True) -> LevelResult:
        """The result of ``level`` at ``x``, computed when first read.

        Without ``normalized``: an equality level's result (no inequality: violation 0,
        no active row), as the closed forms give. With ``normalized`` (the level in the
        solver's units) and ``y`` (``x`` in those units): also the violation at ``x``
        and the active set of ``normalized`` at ``y``. ``copy=False`` when ``x`` and
        ``y`` are read-only already (one shared copy for every level of a solution).
        """
        if copy:
            x = np.array(x, dtype=float)  # a copy: x may change later
            y = None if y is None else np.array(y, dtype=float)
        return _deferred_result(cls, level, x, None if normalized is None else (normalized,), 0, y, status)

    @classmethod
    def deferred_levels(cls, levels: Sequence[Level], x: np.ndarray, normalized: Sequence[Level], y: np.ndarray,
                        statuses: Sequence[Status]) -> tuple[LevelResult, ...]:
        """:meth:`deferred` results (``copy=False``: ``x`` and ``y`` read-only already) of each level with its
        normalized level and status, in one call (a solver's every level, every solve). ``normalized[k]``
        is read when result ``k`` is first read, not now (hqp's normalized levels are made then)."""
        return tuple(_deferred_result(cls, level, x, normalized, k, y, status)
                     for k, (level, status) in enumerate(zip(levels, statuses)))

    @classmethod
    def deferred_equalities(cls, levels: Sequence[Level], x: np.ndarray) -> tuple[LevelResult, ...]:
        """:meth:`deferred` results of equality ``levels`` at ``x``, all reading one read-only copy of it."""
        kept = np.array(x, dtype=float)
        kept.setflags(write=False)
        return tuple(_deferred_result(cls, level, kept, None, 0, None, Status.OPTIMAL) for level in levels)

    def _evaluate(self) -> None:
        deferred = self._deferred
        if deferred is None:
            return
        # Imported here: vlink.solvers.scaling imports this module.
        from vlink.solvers.scaling import equality_residual, inequality_violation

        level, x, source, k, y = deferred
        normalized = None if source is None else source[k]
        # Every computed slot is set here (a deferred result is made without them: _deferred_result).
        object.__setattr__(self, "_equality_residual", equality_residual(level, x))
        if normalized is not None and level.n_in:
            object.__setattr__(self, "_inequality_violation", inequality_violation(level, x))
            object.__setattr__(self, "_active_set", normalized.active_set(cast(np.ndarray, y)))  # given with it
        else:  # an equality level, or one without inequality rows: no violation, no active row
            object.__setattr__(self, "_inequality_violation", 0.0)
            object.__setattr__(self, "_active_set", _NO_ROWS)
        object.__setattr__(self, "_deferred", None)

    @property
    def equality_residual(self) -> float:
        r""":math:`\|A x - b\|_2` (computed on first read for a :meth:`deferred` result)."""
        self._evaluate()
        return float(self._equality_residual)

    @property
    def inequality_violation(self) -> float:
        r""":math:`\|\max(0, C x - d)\|_2` (computed on first read for a :meth:`deferred` result)."""
        self._evaluate()
        return float(self._inequality_violation)

    @property
    def active_set(self) -> np.ndarray:
        """Indices of the inequality rows at or past their bound (computed on first read for a :meth:`deferred` result)."""
        self._evaluate()
        return self._active_set

    def __setattr__(self, key: str, value: Any) -> None:
        raise AttributeError(f"LevelResult is read-only (cannot set {key!r})")

    def __repr__(self) -> str:
        return (f"LevelResult(name={self.name!r}, equality_residual={self.equality_residual!r}, "
                f"inequality_violation={self.inequality_violation!r}, active_set={self.active_set!r}, "
                f"status={self.status!r}, iterations={self.iterations!r})")

    @property
    def residual(self) -> float:
        r"""The level's objective at the command, as a norm:
        :math:`\sqrt{\|A x - b\|^2 + \|\max(0, C x - d)\|^2}`."""
        return float(np.hypot(self.equality_residual, self.inequality_violation))



# The slots' own setters (LevelResult refuses setattr): a deferred result is made by a
# solver for every level of every step, so it is filled slot by slot, not through __init__.
_SET_NAME, _SET_STATUS, _SET_ITERATIONS, _SET_DEFERRED = (
    getattr(LevelResult, slot).__set__ for slot in ("name", "status", "iterations", "_deferred"))


def _deferred_result(cls: type[LevelResult], level: Level, x: np.ndarray, normalized: Sequence[Level] | None,
                     k: int, y: np.ndarray | None, status: Status) -> LevelResult:
    """A result of ``level`` whose residual, violation and active set :meth:`LevelResult._evaluate` sets
    when first read (those slots are left unset until then), without ``__init__``."""
    result = object.__new__(cls)
    _SET_NAME(result, level.name)
    _SET_STATUS(result, status)
    _SET_ITERATIONS(result, 0)
    _SET_DEFERRED(result, (level, x, normalized, k, y))
    return result


class DeferredLevels:
    """What :meth:`LevelResult.deferred_levels` is given, to be made when :attr:`Solution.levels` is first
    read (issue 15: a control step whose caller reads only the command makes no result object)."""

    __slots__ = ("_arguments",)

    def __init__(self, levels: Sequence[Level], x: np.ndarray, normalized: Sequence[Level], y: np.ndarray,
                 statuses: Sequence[Status]) -> None:
        self._arguments = (levels, x, normalized, y, statuses)

    def results(self) -> tuple[LevelResult, ...]:
        return LevelResult.deferred_levels(*self._arguments)


class _LevelResults:
    """:attr:`Solution.levels`' field: the results as given, or made from a :class:`DeferredLevels` at the
    first read (then kept). A data descriptor, so the frozen dataclass's ``__init__`` and ``replace`` go
    through it, and assigning to the field still raises ``FrozenInstanceError``."""

    def __get__(self, solution: Solution | None, owner: type | None = None) -> Any:
        if solution is None:
            return ()  # the field's default
        levels = solution.__dict__["_levels"]
        if type(levels) is DeferredLevels:
            levels = solution.__dict__["_levels"] = levels.results()
        return levels

    def __set__(self, solution: Solution, levels: Any) -> None:
        solution.__dict__["_levels"] = levels


@dataclass(frozen=True)
class Solution:
    r"""What a solver returns; :func:`vlink.solve_levels` gives ``(solution.x, solution)``.

    Attributes:
        x: The command, shape ``(n,)``; always finite.
        status: How the solve ended (:class:`Status`; compare with strings).
        method: ``"priority"`` or ``"hqp"``.
        levels: One :class:`LevelResult` per input level, highest priority first.
        solve_time: Wall-clock time of the solve in [s].
        iterations: Backend iterations over all levels (0 for closed forms).
        backend: QP backend name (``None`` for ``priority``).
        qp_solves: QPs handed to the backend (``hqp``; a level solved in closed
            form needs none).
        backend_time: The backend's own run time over those QPs [s] (ProxSuite with
            ``compute_timings``; 0.0 when no QP ran), or ``None`` when the backend
            does not time itself, or for a method without one. Benchmarks read it as
            the compiled part of the solve.
        bounds_violation: :math:`\max(0, \max(l - x, x - u))`, non-zero only when the
            hard bounds are infeasible.
        active_bounds: Indices of variables at their lower or upper bound.
    """

    x: np.ndarray
    status: Status
    method: str
    levels: tuple[LevelResult, ...] = _LevelResults()  # type: ignore[assignment]  # made when first read
    solve_time: float = 0.0
    iterations: int = 0
    backend: str | None = None
    qp_solves: int = 0
    backend_time: float | None = None
    bounds_violation: float = 0.0
    active_bounds: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @classmethod
    def of_solver(cls, x: np.ndarray, status: Status, method: str, levels: tuple[LevelResult, ...] | DeferredLevels,
                  solve_time: float, iterations: int = 0, backend: str | None = None, qp_solves: int = 0,
                  backend_time: float | None = None, bounds_violation: float = 0.0,
                  active_bounds: np.ndarray | None = None) -> Solution:
        """``Solution(...)`` for a solver's every solve, at a third of its cost (the frozen dataclass's
        ``__init__`` sets each field through ``object.__setattr__``): the fields as given, unchecked, as
        the constructor takes them (``active_bounds=None``: none, a fresh empty index array; ``levels`` may be
        a :class:`DeferredLevels`, made into the results when first read)."""
        solution = object.__new__(cls)
        solution.__dict__.update(x=x, status=status, method=method, _levels=levels, solve_time=solve_time,
                                 iterations=iterations, backend=backend, qp_solves=qp_solves,
                                 backend_time=backend_time, bounds_violation=bounds_violation,
                                 active_bounds=np.zeros(0, dtype=int) if active_bounds is None else active_bounds)
        return solution

    @property
    def success(self) -> bool:
        """True when ``status == "optimal"``."""
        return self.status == Status.OPTIMAL

    @property
    def equality_residuals(self) -> np.ndarray:
        r"""Per level :math:`\|A x - b\|_2`."""
        return np.array([level.equality_residual for level in self.levels])

    @property
    def inequality_violations(self) -> np.ndarray:
        r"""Per level :math:`\|\max(0, C x - d)\|_2`."""
        return np.array([level.inequality_violation for level in self.levels])

    @property
    def residuals(self) -> np.ndarray:
        """Per level objective norm (see :attr:`LevelResult.residual`)."""
        return np.array([level.residual for level in self.levels])

    @property
    def active_sets(self) -> tuple[np.ndarray, ...]:
        """Per level indices of the inequality rows at or past their bound."""
        return tuple(level.active_set for level in self.levels)
