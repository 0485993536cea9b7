r"""The task stack: priority levels of tasks, highest first.

Several tasks may share a level: their rows are stacked. The stack turns tasks into
plain :class:`vlink.Level` objects at a state (:meth:`TaskStack.build`), which any
solver consumes, so a test or benchmark can look at exactly what is solved.
"""

from __future__ import annotations

import math

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from vlink.exceptions import InvalidInput, ModelMismatch, NameNotFound
from vlink.solvers.levels import Level, empty_part, identity_rows, shared_ones, stacked_levels
from vlink.model.state import State
from vlink.tasks.closure_task import TargetClosure
from vlink.tasks.compiled_assembly import Plan, compiled_levels, plan_of
from vlink.tasks.joint_limits_task import JointLimits
from vlink.tasks.search_task import Search
from vlink.tasks.task import Task
from vlink.tasks.tracking_task import VirtualCoordinateTask
from vlink.tasks.visibility_task import ProximityTask


class TaskStack:
    """Tasks in priority levels.

    Args:
        levels: Highest priority first; each entry a :class:`Task` or a sequence of
            tasks sharing that level.

    Raises:
        InvalidInput: an entry that is not a task, an empty level, duplicate names.
        ModelMismatch: tasks built for different chains.
    """

    def __init__(self, levels: Iterable[Task | Sequence[Task]]) -> None:
        grouped: list[tuple[Task, ...]] = []
        for index, entry in enumerate(levels):
            tasks = (entry,) if isinstance(entry, Task) else tuple(entry) if isinstance(entry, Sequence) else None
            if not tasks or not all(isinstance(task, Task) for task in tasks):
                raise InvalidInput(f"levels[{index}]", entry, "a vlink task or a non-empty list of tasks")
            grouped.append(tasks)
        self.levels: tuple[tuple[Task, ...], ...] = tuple(grouped)
        self._plan: tuple[Any, list[tuple[Task, object]]] | None = None  # _paper_plan's, for these levels
        self._named: tuple[Any, list[str], tuple[str, ...]] | None = None  # _labels', for these levels and names
        self._compiled: tuple[Any, Plan | None] | None = None  # _compiled_plan's, for these levels
        names = [task.name for task in self.tasks]
        duplicates = sorted({name for name in names if names.count(name) > 1})
        if duplicates:
            raise InvalidInput("task names", duplicates, "distinct names (pass name=... to tell tasks apart)")
        chains = {id(task.chain.model) for task in self.tasks}
        if len(chains) > 1:
            raise ModelMismatch("the tasks of a stack must be built for one chain")

    @property
    def tasks(self) -> tuple[Task, ...]:
        """Every task, in priority order."""
        return tuple(task for level in self.levels for task in level)

    @property
    def chain(self):
        """The chain of the stack's tasks (None for an empty stack)."""
        return self.tasks[0].chain if self.tasks else None

    def task(self, name: str) -> Task:
        """The task called ``name``."""
        for task in self.tasks:
            if task.name == name:
                return task
        raise NameNotFound("task", name, [task.name for task in self.tasks])

    def level_names(self) -> list[str]:
        """One label per level: its tasks' names joined by '+'."""
        return list(self._labels())

    def _labels(self) -> tuple[str, ...]:
        """:meth:`level_names`, joined again only when the levels or a task's name change (every step builds them)."""
        names = [task.name for level in self.levels for task in level]
        cached = self._named
        if cached is None or cached[0] is not self.levels or cached[1] != names:
            cached = self._named = (self.levels, names, tuple("+".join(task.name for task in level)
                                                              for level in self.levels))
        return cached[2]

    def build(self, state: State, dt: float, inequalities: bool = True) -> list[Level]:
        """The stack at ``state`` as :class:`vlink.Level` objects, highest first.

        Args:
            state: The updated state.
            dt: Control period [s] (inequality forms use it).
            inequalities: Whether the solver takes inequalities (``hqp``). A task that
                has both forms (joint limits) gives its inequality when allowed, its
                equality otherwise; a task with only an inequality (the damper) is an
                error without them.

        Levels whose tasks give no row at this state (e.g. no close pair) become
        levels with zero rows, so level indices stay those of the stack. Each
        equality row's activation (:attr:`vlink.tasks.Equality.activation`, 1 when
        the task gives none) goes into :attr:`vlink.Level.activation`.

        With inequalities, a stack of built-in tasks (:mod:`vlink.tasks.compiled_assembly`: closure,
        tracking, posture, joint limits, damper-form proximity) is written by one compiled call, the
        same levels bit for bit; any other stack by its tasks' ``compute_*``.
        """
        if inequalities:  # a stack of built-in tasks: one compiled call (vlink.tasks.compiled_assembly)
            compiled = self._compiled_plan()
            if compiled is not None:
                built = compiled_levels(compiled, self._labels(), state, dt)
                if built is not None:
                    return built
        rows = self._rows(state, dt, inequalities)
        levels = rows.levels() if rows is not None else None
        if levels is None:  # a task's rows are malformed or not finite: the checked path says which
            levels = self._checked_levels(state, dt, inequalities)
        return levels

    def _compiled_plan(self) -> Plan | None:
        """:func:`~vlink.tasks.compiled_assembly.plan_of` these levels (made once per layout; ``None``: a
        task the compiled assembly does not write)."""
        cached = self._compiled
        if cached is None or cached[0] is not self.levels:
            cached = self._compiled = (self.levels, plan_of(self.levels))
        return cached[1]

    def _rows(self, state: State, dt: float, inequalities: bool) -> _StackRows | None:
        """Every task's rows at ``state``, gathered for :meth:`_StackRows.levels`; ``None`` when a
        task gives something other than float arrays of its own row count over ``state.nv`` columns."""
        nv = state.nv
        gathered = _StackRows(nv, self._labels())
        for level in self.levels:
            m = p = 0
            weighted = False  # whether a task of the level gives activations
            for task in level:
                use_inequality = _uses_inequality(task, inequalities)
                if use_inequality:
                    inequality = task.compute_inequality(state, dt)
                    if inequality is None:
                        continue
                    C, d = inequality.C, inequality.d
                    if not (type(C) is np.ndarray and type(d) is np.ndarray and C.dtype == _FLOAT
                            and d.dtype == _FLOAT and C.ndim == 2 and C.shape[1] == nv and d.shape == (C.shape[0],)):
                        return None
                    gathered.C.append(C)
                    gathered.d.append(d)
                    p += C.shape[0]
                else:
                    equality = task.compute_equality(state)
                    if equality is None:
                        continue
                    J, xdot, activation = equality.J, equality.xdot, equality.activation
                    if not (type(J) is np.ndarray and type(xdot) is np.ndarray and J.dtype == _FLOAT
                            and xdot.dtype == _FLOAT and J.ndim == 2 and J.shape[1] == nv
                            and xdot.shape == (J.shape[0],)):
                        return None
                    if activation is not None and not (type(activation) is np.ndarray and activation.dtype == _FLOAT
                                                       and activation.shape == xdot.shape):
                        return None
                    gathered.A.append(J)
                    gathered.b.append(xdot)
                    gathered.h.append(activation)
                    weighted = weighted or activation is not None
                    m += J.shape[0]
            gathered.sizes.append((m, p, weighted))
        return gathered

    def _checked_levels(self, state: State, dt: float, inequalities: bool) -> list[Level]:
        """:meth:`build` level by level through :meth:`vlink.Level.from_trusted`, which sends anything
        malformed or non-finite to the checked constructor and its typed error naming the level."""
        built = []
        for label, level in zip(self.level_names(), self.levels):
            A_rows, b_rows, C_rows, d_rows, h_rows = [], [], [], [], []
            for task in level:
                use_inequality = _uses_inequality(task, inequalities)
                equality = None if use_inequality else task.compute_equality(state)
                inequality = task.compute_inequality(state, dt) if use_inequality else None
                if equality is not None:
                    A_rows.append(equality.J)
                    b_rows.append(equality.xdot)
                    h_rows.append(equality.activation)  # None: every row at 1
                if inequality is not None:
                    C_rows.append(inequality.C)
                    d_rows.append(inequality.d)
            A = np.vstack(A_rows) if A_rows else np.zeros((0, state.nv))
            b = np.concatenate(b_rows) if b_rows else np.zeros(0)
            h = None  # all ones, the common case: Level shares one read-only vector of ones
            if any(given is not None for given in h_rows):
                h = np.concatenate([np.ones(J.shape[0]) if given is None else given for J, given in zip(A_rows, h_rows)])
            # Fresh arrays built here: the trusted path skips the copies (it still
            # sends anything malformed or non-finite to the checked constructor).
            if C_rows:
                built.append(Level.from_trusted(A, b, np.vstack(C_rows), np.concatenate(d_rows), name=label, activation=h))
            else:
                built.append(Level.from_trusted(A, b, name=label, activation=h))
        return built

    # -- what a method can take --------------------------------------------------------
    def check_equalities_only(self, method: str) -> None:
        """Refuse inequality-only tasks (e.g. ``form='damper'``) for a method without inequalities.

        Raises:
            InvalidInput: naming the first such task.
        """
        for task in self.tasks:
            if task.gives_inequality and not task.gives_equality:
                raise InvalidInput(
                    f"task {task.name!r}", "an inequality-only task (e.g. form='damper')",
                    f"equality tasks for method {method!r}; use method='hqp' for inequalities",
                )

    def check_paper(self) -> None:
        """Refuse a stack the ``paper`` law cannot take: the closure (eq. 3) first, proximity tasks as eq. (6) forces.

        Raises:
            InvalidInput: naming what is wrong and the method that takes it.
        """
        tasks = self.tasks
        if not tasks or not isinstance(self.levels[0][0], TargetClosure):
            raise InvalidInput("stack", self.level_names(), "for method 'paper': the target closure (eq. 3) first")
        for task in tasks:
            if isinstance(task, ProximityTask) and task.form != "force":
                raise InvalidInput(
                    f"task {task.name!r} form",
                    task.form,
                    "'force' (eq. 6) for method 'paper'; use 'priority' for 'distance', 'hqp' for 'damper'",
                )

    def paper_levels(self, state: State) -> list[Level]:
        r"""The inputs of the ``paper`` law (eqs. 4, 5, 12, 20) as three levels.

        Closures stacked as :math:`J_t \dot\Phi = \dot X_t` (eq. 3); every
        virtual-coordinate task (Task 1 / Task 2) gives its joint-space motion, summed
        into :math:`\xi_2` of eq. (20); every other task gives its joint-space motion,
        summed into :math:`\xi` of eq. (12). The last two are levels
        :math:`I \dot\Phi = \xi` and :math:`I \dot\Phi = \xi_2`.

        A :class:`~vlink.tasks.Search` (active only while the target is searched
        for) gives its damped least-squares joint-space motion
        (:meth:`~vlink.tasks.Search.joint_space_motion`) to :math:`\xi` of eq. (12),
        not to :math:`\xi_2` (whose term is zero, docs/design.md section 2). The law
        sums :math:`\xi` without priorities, so the search is made to yield to safety
        there: it is projected onto the orthogonal complement of the active safety
        motions (proximity tasks, joint limits) before it joins the sum, so it can
        neither cancel nor strengthen any of them.

        Raises:
            InvalidInput: a task with a general Jacobian (the paper's eqs. 12 and 20
                take joint-space motions only).
        """
        nv = state.nv
        J_rows, x_rows = [], []
        xi = np.zeros(nv)
        xi_2 = np.zeros(nv)
        search: np.ndarray | None = None
        safety: list[np.ndarray] = []
        for task, kind in self._paper_plan():
            if kind is _SEARCH:
                motion = task.joint_space_motion(state)
                search = motion if search is None else search + motion
            elif kind is _CLOSURE:
                equality = task.compute_equality(state)
                if equality is not None and not equality.inactive:
                    J_rows.append(equality.J)
                    x_rows.append(equality.xdot)
            elif kind is _VIRTUAL:
                xi_2 += task.joint_space_motion(state)  # Task 1 / Task 2 through eq. (20); a general Jacobian is refused
            else:
                motion = task.joint_space_motion(state)  # J^T xdot: Task 3 (eq. 6) and others, eq. (12)
                xi += motion
                if kind is _SAFETY:
                    safety.append(motion)
        if search is not None:
            xi += _yielding(search, safety)
        # Fresh arrays of this step (a copy of a single closure's rows: they may be the task's own).
        J_t = (J_rows[0].copy() if len(J_rows) == 1 else np.vstack(J_rows)) if J_rows else np.zeros((0, nv))
        xdot_t = (x_rows[0].copy() if len(x_rows) == 1 else np.concatenate(x_rows)) if x_rows else np.zeros(0)
        identity = identity_rows(nv)  # one shared read-only identity: the levels cannot change it
        # One finiteness test for the three levels (a NaN or inf makes the sum non-finite; an
        # overflow of finite entries only sends them to the checked path, which accepts them).
        if (type(J_t) is np.ndarray and J_t.dtype == _FLOAT and J_t.ndim == 2 and J_t.shape[1] == nv
                and xdot_t.dtype == _FLOAT and xdot_t.shape == (J_t.shape[0],)
                and math.isfinite(float(J_t.sum()) + float(xdot_t.sum()) + float(xi.sum()) + float(xi_2.sum()))):
            for array in (J_t, xdot_t, xi, xi_2):
                array.setflags(write=False)
            C, d = empty_part(nv)
            return [
                Level.from_verified(J_t, xdot_t, C, d, "closure", None),
                Level.from_verified(identity, xi, C, d, "eq12_xi", None),
                Level.from_verified(identity, xi_2, C, d, "eq20_xi2", None),
            ]
        return [  # the checked constructors, which name what is wrong
            Level.from_trusted(J_t, xdot_t, name="closure"),
            Level.from_trusted(identity, xi, name="eq12_xi"),
            Level.from_trusted(identity, xi_2, name="eq20_xi2"),
        ]

    def _paper_plan(self) -> list[tuple[Task, object]]:
        """Each task with its part in the ``paper`` law (found once per layout of the levels)."""
        plan = self._plan
        if plan is None or plan[0] is not self.levels:
            kinds = []
            for task in self.tasks:
                if isinstance(task, Search):
                    kind = _SEARCH
                elif isinstance(task, TargetClosure):
                    kind = _CLOSURE
                elif isinstance(task, VirtualCoordinateTask):
                    kind = _VIRTUAL
                elif isinstance(task, ProximityTask | JointLimits):
                    kind = _SAFETY
                else:
                    kind = _OTHER
                kinds.append((task, kind))
            plan = self._plan = (self.levels, kinds)
        return plan[1]

    def __len__(self) -> int:
        return len(self.levels)

    def __repr__(self) -> str:
        return f"TaskStack({self.level_names()})"


_FLOAT = np.dtype(float)
# A task's part in the ``paper`` law (TaskStack._paper_plan).
_SEARCH, _CLOSURE, _VIRTUAL, _SAFETY, _OTHER = (object() for _ in range(5))


def _uses_inequality(task: Task, inequalities: bool) -> bool:
    """Whether ``task`` gives its inequality to a solver that takes them (``inequalities``) or not: a
    task with both forms gives its inequality when allowed; an inequality-only task without them is refused."""
    use_inequality = task.gives_inequality and (inequalities or not task.gives_equality)
    if use_inequality and not inequalities:
        raise InvalidInput(
            f"task {task.name!r}", "an inequality task", "equality tasks for this method; use method='hqp'"
        )
    return use_inequality


class _StackRows:
    """One step's rows of every task, in stack order, and each level's row counts: stacked into
    one array per kind (one copy, one finiteness test), each level a read-only view of its part."""

    __slots__ = ("nv", "names", "A", "b", "h", "C", "d", "sizes")

    def __init__(self, nv: int, names: Sequence[str]) -> None:
        self.nv, self.names = nv, names
        self.A: list[np.ndarray] = []
        self.b: list[np.ndarray] = []
        self.h: list[np.ndarray | None] = []
        self.C: list[np.ndarray] = []
        self.d: list[np.ndarray] = []
        # Per level: (equality rows, inequality rows, whether a task gave activations).
        self.sizes: list[tuple[int, int, bool]] = []

    def levels(self) -> list[Level] | None:
        """The levels, or ``None`` when a row is not finite or an activation is outside [0, 1]."""
        nv = self.nv
        # Every equality row, then every inequality row, in one array (and their right-hand sides in
        # another): two copies and one finiteness test per array, A and C views of them.
        parts, sides = self.A + self.C, self.b + self.d
        # np.concatenate: np.vstack's result without its per-array atleast_2d (_rows checked every part 2-D).
        rows = np.concatenate(parts) if parts else np.zeros((0, nv))
        rhs = np.concatenate(sides) if sides else np.zeros(0)
        # One sum per array: a NaN or inf anywhere makes it non-finite (Level.from_trusted's test).
        if not math.isfinite(float(rows.sum()) + float(rhs.sum())):
            return None
        h = None
        if any(given is not None for given in self.h):
            h = np.concatenate([shared_ones(J.shape[0]) if given is None else given for J, given in zip(self.A, self.h)])
            if h.size and not (h.min() >= 0.0 and h.max() <= 1.0):  # NaN fails both
                return None
            h.setflags(write=False)
        # Read-only first: every view made of them below (A, C, each level's parts) is read-only too.
        rows.setflags(write=False)
        rhs.setflags(write=False)
        return stacked_levels(rows, rhs, sum(m for m, _, _ in self.sizes), self.names, self.sizes, h)


def _yielding(motion: np.ndarray, safety: list[np.ndarray]) -> np.ndarray:
    """``motion`` projected onto the orthogonal complement of the active ``safety``
    motions (an orthonormal basis of their span by SVD), so that adding it to them
    changes none of them: ``result @ m == 0`` for every ``m`` of ``safety``."""
    active = [m for m in safety if m.any()]
    if not motion.any() or not active:
        return motion
    U, singular, _ = np.linalg.svd(np.column_stack(active), full_matrices=False)
    basis = U[:, singular > 1e-12 * singular[0]]
    return motion - basis @ (basis.T @ motion)
