r"""What a control method is to the controller: a :class:`Solver`, chosen by name.

Every method solves the same thing, a stack of :class:`~vlink.Level` objects
(highest priority first) under optional hard bounds, and returns a
:class:`~vlink.Solution`. What differs is which rows it takes (equalities only, or
inequalities too), whether it honours hard bounds, and how a task stack is turned
into its levels: the ``paper`` law of eq. (20) takes the closure rows and two
joint-space motions rather than one level per priority. So a solver also says how
to assemble its levels from a stack (:meth:`Solver.assemble`), through the small
:class:`LevelSource` interface the task stack offers; the solver core still knows
nothing of robots or tasks.

A new method is a new module with a class that meets :class:`Solver` and one call
of :func:`register_solver`; :func:`make_solver` builds one by name and an unknown
name lists the registered ones.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

from vlink.exceptions import NameNotFound
from vlink.solvers.levels import Level
from vlink.solvers.solution import Solution


class LevelSource(Protocol):
    """What a solver needs of a task stack to assemble its levels (:class:`vlink.TaskStack` meets it)."""

    def build(self, state: Any, dt: float, *, inequalities: bool = True) -> list[Level]:
        """One level per priority group; inequality forms included when ``inequalities``."""
        ...

    def paper_levels(self, state: Any) -> list[Level]:
        r"""The ``paper`` law's inputs as levels: closure rows, :math:`\xi` (eq. 12), :math:`\xi_2` (eq. 20)."""
        ...

    def check_equalities_only(self, method: str) -> None:
        """Raise :class:`~vlink.InvalidInput` if a task has only an inequality form."""
        ...

    def check_paper(self) -> None:
        """Raise :class:`~vlink.InvalidInput` if the ``paper`` law cannot take the stack."""
        ...


@runtime_checkable
class Solver(Protocol):
    """A control method: levels (and hard bounds) in, a :class:`~vlink.Solution` out.

    Attributes:
        method: The name it is registered under (``"priority"``, ...).
        uses_bounds: Whether :meth:`solve` honours hard bounds (the controller
            computes them only then).
        keeps_field_of_view: Whether the controller's joint-limit saturation also holds
            the pseudo-joints inside their limits (field of view, depth range).
    """

    method: str
    uses_bounds: bool
    keeps_field_of_view: bool

    def check_stack(self, stack: LevelSource) -> None:
        """Raise :class:`~vlink.InvalidInput` at construction if this method cannot solve ``stack``."""
        ...

    def assemble(self, stack: LevelSource, state: Any, dt: float) -> list[Level]:
        """The levels this method solves, from a task stack at a state (control period ``dt`` [s])."""
        ...

    def solve(self, levels: Sequence[Level], *, bounds: Any = None, n: int | None = None) -> Solution:
        """Solve ``levels`` (``n`` variables, needed only for an empty stack)."""
        ...

    def reset(self) -> None:
        """Forget what was kept from earlier calls (warm starts)."""
        ...

    def saturated(self, levels: Sequence[Level], indices: Sequence[int], values: Sequence[float]) -> list[Level]:
        """``levels`` with the variables ``indices`` held at ``values`` above every task.

        Joint-limit saturation in the null space (Flacco, De Luca & Khatib 2012): a joint
        that would pass its limit over a step is fixed at the limit, and the tasks are
        solved again with what the other joints can do, priorities kept.
        """
        ...


def fixed_variables_level(indices: Sequence[int], values: Sequence[float], n: int) -> Level:
    """The level ``x[indices] = values`` (rows of the identity): saturated joints."""
    rows = np.zeros((len(indices), n))
    rows[np.arange(len(indices)), np.asarray(indices, dtype=int)] = 1.0
    return Level(A=rows, b=np.asarray(values, dtype=float), name="saturated_joints")


SolverFactory = Callable[..., Solver]
_REGISTRY: dict[str, SolverFactory] = {}


def register_solver(name: str, factory: SolverFactory) -> None:
    """Make ``make_solver(name, **options)`` call ``factory(**options)``."""
    _REGISTRY[name] = factory


def solver_names() -> tuple[str, ...]:
    """The registered methods, in registration order."""
    _load_builtin_solvers()
    return tuple(_REGISTRY)


def make_solver(name: str, **options: Any) -> Solver:
    """A new solver of method ``name`` with the factory's keyword ``options``.

    Options a method does not use are dropped, so one call can pass the controller's
    settings to any method (``damping`` means nothing to ``hqp``, ``backend`` nothing
    to ``priority``).

    Raises:
        NameNotFound: no method of that name (the error lists the registered ones).
    """
    _load_builtin_solvers()
    if name not in _REGISTRY:
        raise NameNotFound("method", name, tuple(_REGISTRY))
    return _REGISTRY[name](**options)


def _load_builtin_solvers() -> None:
    # The built-in methods register themselves when their modules import.
    from vlink.solvers import hqp, paper, priority  # noqa: F401
