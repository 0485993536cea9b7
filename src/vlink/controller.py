r"""The controller: a task stack solved by ``paper``, ``priority`` or ``hqp`` each step.

One call of :meth:`Controller.step` takes the extended configuration (the robot's
``q`` and the virtual coordinates reset from the last measurement), runs the
kinematics and distances once (:class:`vlink.State`), builds the stack's levels and
solves them. Virtual joints are not actuated: the solver returns the whole
:math:`\dot\Phi`; the robot gets its part :math:`\dot q`, which never exceeds the
velocity limits: if it would, the whole command is scaled down uniformly (so its
direction, and with it the task priorities, is kept) and the scale is reported.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._checks import as_float, one_of
from .exceptions import InvalidInput, SolverError
from .solvers.hqp import HierarchicalQP
from .solvers.levels import Level, LevelResult, Solution, Status
from .solvers.paper import _paper_law, paper_law
from .solvers.pseudo_inverse import RCOND, weight_factor
from .solvers.priority import PrioritySolver
from .state import State
from .tasks import ProximityTask, TargetClosure, TaskStack, VirtualCoordinateTask
from .virtual_link import Chain

METHODS = ("paper", "priority", "hqp")

# Velocity limits at or below this are read as "not given" (URDFs write 0 for none).
UNSET_VELOCITY_LIMIT = 0.0


@dataclass(frozen=True)
class Command:
    r"""One control step's result.

    Attributes:
        phi_dot: The solver's extended velocity :math:`\dot\Phi` (before scaling).
        q_dot: The robot's command (its part of :math:`\dot\Phi`, times ``scale``),
            within the velocity limits, always finite.
        scale: The uniform factor in (0, 1] applied to meet the velocity limits.
        status: The solver's status (``"optimal"``, ...), or ``"scaled"`` appended as
            ``"optimal+scaled"`` when the command was scaled.
        solution: The solver's :class:`vlink.Solution`.
        levels: The levels that were solved (for inspection).
        step_time: Wall-clock time of the whole step [s] (kinematics, distances,
            assembly, solve).
    """

    phi_dot: np.ndarray
    q_dot: np.ndarray
    scale: float
    status: str
    solution: Solution
    levels: tuple[Level, ...]
    step_time: float


class Controller:
    r"""A task stack and a method, for one chain.

    Args:
        chain: The extended chain.
        stack: The :class:`vlink.TaskStack`.
        method: ``"paper"``, ``"priority"`` or ``"hqp"``.
        dt: Control period in [s] (joint limits over a step, inequality forms).
        distances: Distance engine (:class:`vlink.DistanceQuery`) when the stack has
            visibility or obstacle-avoidance tasks; ``None`` otherwise.
        weights: :math:`W` of eq. (5) over the extended velocity (vector or matrix;
            default identity).
        damping: :math:`\lambda` of damped least squares (``paper``, ``priority``).
        damping_threshold: :math:`\epsilon` of singular-value-dependent damping.
        backend: QP backend of ``hqp`` (default ``"proxsuite"``).
        strict: ``hqp``: raise on infeasible bounds or levels instead of degrading.
        bound_virtual_joints: ``hqp``: keep the pseudo-joints inside their limits
            (field of view, depth range) as hard bounds (default ``True``).
    """

    def __init__(
        self,
        chain: Chain,
        stack: TaskStack,
        method: str = "priority",
        dt: float = 0.01,
        distances: Any = None,
        weights: Any = None,
        damping: float = 0.0,
        damping_threshold: float | None = None,
        backend: str = "proxsuite",
        strict: bool = False,
        bound_virtual_joints: bool = True,
    ) -> None:
        if not isinstance(chain, Chain):
            raise InvalidInput("chain", type(chain).__name__, "a vlink.Chain")
        if not isinstance(stack, TaskStack):
            raise InvalidInput("stack", type(stack).__name__, "a vlink.TaskStack")
        if stack.chain is not None and stack.chain.model is not chain.model:
            from .exceptions import ModelMismatch

            raise ModelMismatch("the stack's tasks were built for another chain")
        self.chain = chain
        self.stack = stack
        self.method = one_of("method", method, METHODS)
        self.dt = as_float("dt", dt, positive=True)
        needs_distances = any(isinstance(task, ProximityTask) for task in stack.tasks)
        if needs_distances and distances is None:
            raise InvalidInput("distances", None, "a vlink.DistanceQuery: the stack has visibility/avoidance tasks")
        if self.method != "hqp":  # say it now, not at the first step
            for task in stack.tasks:
                if task.gives_inequality and not task.gives_equality:
                    raise InvalidInput(
                        f"task {task.name!r}", "an inequality-only task (e.g. form='damper')",
                        f"equality tasks for method {self.method!r}; use method='hqp' for inequalities",
                    )
        self.state = State(chain, distances)
        self.weights = weights
        self.damping = as_float("damping", damping, nonnegative=True)
        self.damping_threshold = damping_threshold
        self.backend = backend
        self.strict = bool(strict)
        self.bound_virtual_joints = bool(bound_virtual_joints)
        model = chain.model
        self._bounded_joints: tuple[bool, np.ndarray, np.ndarray] | None = None
        limits = np.array(model.velocityLimit, dtype=float)[: chain.robot_nv]
        self.velocity_limit = np.where(limits > UNSET_VELOCITY_LIMIT, limits, np.inf)
        if self.method == "hqp":
            self._qp = HierarchicalQP(backend, weights=weights, strict=strict)
        elif self.method == "priority":
            self._priority = PrioritySolver(weights=weights, damping=self.damping, damping_threshold=damping_threshold)
        else:
            self._check_paper_stack()
        self._paper_factor: tuple[Any, np.ndarray, float | None] | None = None

    # -- the step -------------------------------------------------------------------
    def step(self, q: Any, t: float = 0.0, target_velocities: Any = None) -> Command:
        r"""Solve the stack at the extended configuration ``q`` and time ``t`` [s].

        Args:
            q: Extended configuration (robot's q, then every link's coordinates).
            t: Time [s] (moving obstacles).
            target_velocities: :math:`\dot X_t` [m/s] for the closure tasks: one vector
                for all links, or one per link; ``None`` keeps the tasks' current ones.

        Returns:
            A :class:`Command`.
        """
        start = time.perf_counter()
        if target_velocities is not None:
            self._set_target_velocities(target_velocities)
        state = self.state.update(q, t)
        if self.method == "paper":
            levels, solution = self._solve_paper(state)
        elif self.method == "priority":
            levels = self.stack.build(state, self.dt, inequalities=False)
            solution = self._priority.solve(levels, n=state.nv)
        else:
            levels = self.stack.build(state, self.dt, inequalities=True)
            solution = self._qp.solve(levels, bounds=self.bounds(state.q), n=state.nv)
        phi_dot = np.asarray(solution.x, dtype=float)
        status = str(solution.status)
        if not np.all(np.isfinite(phi_dot)):  # never emit NaN: hold still and say so
            if self.strict:
                raise SolverError(f"method {self.method!r} produced a non-finite command")
            phi_dot = np.zeros(state.nv)
            status = "nonfinite"
        q_dot = phi_dot[: self.chain.robot_nv].copy()
        scale = self._scale(q_dot)
        if scale < 1.0:
            q_dot *= scale
            status += "+scaled"
        q_dot = np.clip(q_dot, -self.velocity_limit, self.velocity_limit)  # round-off only
        return Command(phi_dot, q_dot, scale, status, solution, tuple(levels), time.perf_counter() - start)

    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""Hard bounds of ``hqp`` on :math:`\dot\Phi` at ``q``.

        Robot joints: the velocity limits, and the position limits over one step
        :math:`(l - q)/dt \le \dot q \le (u - q)/dt`. Pseudo-joints (with
        ``bound_virtual_joints``): their limits over one step, so the target cannot
        leave the field of view or the depth range while a feasible motion exists. A
        coordinate already outside its limits may not move further out (bound 0),
        rather than be asked to jump back in one step, so the bounds stay feasible.
        """
        chain, model, dt = self.chain, self.chain.model, self.dt
        nv = int(model.nv)
        lower, upper = np.full(nv, -np.inf), np.full(nv, np.inf)
        # The one-coordinate joints' indices are fixed by the model: found once.
        if self._bounded_joints is None or self._bounded_joints[0] != self.bound_virtual_joints:
            iq, iv = [], []
            for joint_id in range(1, model.njoints):
                joint = model.joints[joint_id]
                if joint.nq != 1 or joint.nv != 1:
                    continue
                if joint.idx_v >= chain.robot_nv and not self.bound_virtual_joints:
                    continue
                iq.append(joint.idx_q)
                iv.append(joint.idx_v)
            self._bounded_joints = (self.bound_virtual_joints, np.array(iq, dtype=int), np.array(iv, dtype=int))
        _, iq, iv = self._bounded_joints
        if iq.size:
            low, high = np.asarray(model.lowerPositionLimit)[iq], np.asarray(model.upperPositionLimit)[iq]
            values = np.asarray(q, dtype=float)[iq]
            with np.errstate(invalid="ignore", over="ignore"):
                lower[iv] = np.where(np.isfinite(low), np.minimum((low - values) / dt, 0.0), -np.inf)
                upper[iv] = np.where(np.isfinite(high), np.maximum((high - values) / dt, 0.0), np.inf)
        robot = slice(0, chain.robot_nv)
        lower[robot] = np.maximum(lower[robot], -self.velocity_limit)
        upper[robot] = np.minimum(upper[robot], self.velocity_limit)
        lower[robot] = np.minimum(lower[robot], 0.0)
        upper[robot] = np.maximum(upper[robot], 0.0)
        return lower, upper

    # -- helpers ----------------------------------------------------------------------
    def _scale(self, q_dot: np.ndarray) -> float:
        finite = np.isfinite(self.velocity_limit)
        if not np.any(finite):
            return 1.0
        ratios = np.abs(q_dot[finite]) / self.velocity_limit[finite]
        peak = float(ratios.max(initial=0.0))
        return 1.0 if peak <= 1.0 else 1.0 / peak

    def _set_target_velocities(self, target_velocities: Any) -> None:
        closures = [task for task in self.stack.tasks if isinstance(task, TargetClosure)]
        per_link = isinstance(target_velocities, (list, tuple)) and len(target_velocities) > 0 and np.ndim(target_velocities[0]) == 1
        array = None if per_link else np.asarray(target_velocities, dtype=float)
        for task in closures:
            if per_link:
                velocity = target_velocities[task.link_index]
            else:
                velocity = array[task.link_index] if array.ndim == 2 else array
            task.set_target_velocity(velocity)

    def _check_paper_stack(self) -> None:
        tasks = self.stack.tasks
        if not tasks or not isinstance(self.stack.levels[0][0], TargetClosure):
            raise InvalidInput(
                "stack", self.stack.level_names(), "for method 'paper': the target closure (eq. 3) first"
            )
        for task in tasks:
            if isinstance(task, ProximityTask) and task.form != "force":
                raise InvalidInput(
                    f"task {task.name!r} form",
                    task.form,
                    "'force' (eq. 6) for method 'paper'; use 'priority' for 'distance', 'hqp' for 'damper'",
                )

    def _solve_paper(self, state: State) -> tuple[list[Level], Solution]:
        r"""Eqs. (4), (5), (12), (20): closures stacked as :math:`J_t`; Task 1 / Task 2
        (virtual-coordinate tasks) give :math:`\xi_2` of eq. (20); every other task
        gives its joint-space motion, summed into :math:`\xi` of eq. (12)."""
        start = time.perf_counter()
        J_rows, x_rows = [], []
        xi = np.zeros(state.nv)
        xi_2 = np.zeros(state.nv)
        for task in self.stack.tasks:
            equality = task.compute_equality(state)
            if equality is None or equality.inactive:
                continue
            if isinstance(task, TargetClosure):
                J_rows.append(equality.J)
                x_rows.append(equality.xdot)
                continue
            motion = _joint_space_motion(task.name, equality.J, equality.xdot)
            if isinstance(task, VirtualCoordinateTask):
                xi_2 += motion  # Task 1 / Task 2 through eq. (20)
            else:
                xi += motion  # Task 3 (eq. 6) and other joint-space motions, eq. (12)
        J_t, xdot_t = np.vstack(J_rows), np.concatenate(x_rows)
        if not np.isfinite(float(J_t.sum()) + float(xdot_t.sum()) + float(xi.sum()) + float(xi_2.sum())):
            # Only the checked law says which input is not finite.
            paper_law(J_t, xdot_t, xi, xi_2, weights=self.weights, damping=self.damping,
                      damping_threshold=self.damping_threshold)
        cached = self._paper_factor
        if cached is None or not (
            cached[0][0] == state.nv and cached[0][1] is self.weights and cached[0][2] is self.damping_threshold
        ):
            # W's factor and the threshold, checked (the first step raises what
            # paper_law would) and kept while the attributes stay the same objects.
            threshold = self.damping_threshold
            if threshold is not None:
                threshold = as_float("damping_threshold", threshold, positive=True)
            cached = ((state.nv, self.weights, self.damping_threshold), weight_factor(self.weights, state.nv), threshold)
            self._paper_factor = cached
        _, L, threshold = cached
        result = _paper_law(J_t, xdot_t, xi, xi_2, L, self.damping, threshold, RCOND)
        x = result.x
        levels = [Level._trusted(J_t, xdot_t, name="closure"), Level._trusted(np.eye(state.nv), xi, name="eq12_xi")]
        results = tuple(
            LevelResult(level.name, level.equality_residual(x), 0.0, np.zeros(0, dtype=int)) for level in levels
        )
        solution = Solution(x=x, status=Status.OPTIMAL, method="paper", levels=results, solve_time=time.perf_counter() - start)
        return levels, solution


def _joint_space_motion(name: str, J: np.ndarray, xdot: np.ndarray) -> np.ndarray:
    r""":math:`J^T \dot x` for a task whose rows are rows of the identity (a joint-space
    motion, as the paper's eqs. 12 and 20 take); other tasks are refused."""
    is_selection = np.all((J == 0.0) | (J == 1.0)) and np.all(J.sum(axis=1) == 1.0)
    if not is_selection:
        raise InvalidInput(
            f"task {name!r}", "a task with a general Jacobian", "joint-space motions for method 'paper' (eqs. 12, 20)"
        )
    return J.T @ xdot
