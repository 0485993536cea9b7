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
from contextlib import nullcontext
from dataclasses import dataclass
from typing import Any

import numpy as np

from vlink.solvers.solution import Solution, Status
from vlink.validation import all_finite, as_float, one_of
from vlink.vocabulary import DEFAULT_HQP_BACKEND, METHODS
from vlink.exceptions import InvalidInput, SolverError, VlinkError
from vlink.timing import PhaseTimer
from vlink.solvers.levels import Level
from vlink.solvers.solver import Solver, make_solver
from vlink.model.state import State
from vlink.tasks import ProximityTask, TargetClosure, TaskStack
from vlink.model.virtual_link import Chain


# What a solver may raise on data it cannot handle (round-off, a backend's own error);
# out of strict mode the step then degrades to holding still.
SOLVE_FAILURES: tuple[type[BaseException], ...] = (VlinkError, ArithmeticError, np.linalg.LinAlgError, ValueError)
# The status of a step whose solve raised: the error's type follows, e.g. "solver_error:LinAlgError".
SOLVER_ERROR = "solver_error"


# A joint's command may pass its one-step position bound by this much (times 1 + |bound|,
# in [rad/s or m/s]) before the saturation holds it: round-off, not a violation.
SATURATION_TOL = 1e-9

# Velocity limits at or below this are read as "not given" (URDFs write 0 for none).
UNSET_VELOCITY_LIMIT = 0.0
# Fraction of each pseudo-joint's range (field of view, depth range) its bounds keep clear of
# the limit (see Controller._bounded_joints_of): 1 % of a 60 deg field of view is 0.6 deg.
VIRTUAL_LIMIT_MARGIN = 0.01


_UNTIMED = nullcontext()  # one reusable no-op phase for a step without a timer


@dataclass(frozen=True)
class Command:
    r"""One control step's result.

    Attributes:
        phi_dot: The solver's extended velocity :math:`\dot\Phi` (before scaling).
        q_dot: The robot's command (its part of :math:`\dot\Phi`, times ``scale``),
            within the velocity limits, always finite.
        scale: The uniform factor in (0, 1] applied to meet the velocity limits.
        status: The solver's status (``"optimal"``, ...), or ``"scaled"`` appended as
            ``"optimal+scaled"`` when the command was scaled; ``"solver_error:<Error>"``
            when the solve raised (the step holds still, the run goes on).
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
        backend: Backend of ``hqp`` (default ``"daqp"``, DAQP's certified hierarchy with the ProxSuite
            cascade as its fallback; ``"proxsuite"``: the cascade itself; see docs/design.md section 3).
        backend_options: ``hqp``: the backend's keyword options
            (:func:`vlink.solvers.backends.make_backend`), e.g.
            ``{"compute_timings": True}`` to have ProxSuite time itself.
        strict: ``hqp``: raise on infeasible bounds or levels instead of degrading.
        bound_virtual_joints: ``hqp``: keep the pseudo-joints inside their limits
            (field of view, depth range) as hard bounds (default ``True``).
        joint_limits: ``paper`` and ``priority``: keep every robot joint inside its
            position limits by saturation in the null space (Flacco, De Luca & Khatib
            2012): a joint whose command would pass its limit over one step is held at
            the limit and the tasks are solved again without it, priorities kept (status
            ``+saturated``). Default ``True``; ``hqp`` always keeps them (hard bounds).
        timer: A :class:`vlink.timing.PhaseTimer` to fill with the time of
            each phase of every step (benchmarks, profiles); ``None`` for none.

    Attributes:
        last_command: The :class:`Command` of the last :meth:`step` (``None``
            before the first), so that whoever drives the loop from outside (a
            simulation, a benchmark) can read its solution and levels.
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
        backend: str = DEFAULT_HQP_BACKEND,
        strict: bool = False,
        bound_virtual_joints: bool = True,
        timer: PhaseTimer | None = None,
        backend_options: dict[str, Any] | None = None,
        joint_limits: bool = True,
    ) -> None:
        if not isinstance(chain, Chain):
            raise InvalidInput("chain", type(chain).__name__, "a vlink.Chain")
        if not isinstance(stack, TaskStack):
            raise InvalidInput("stack", type(stack).__name__, "a vlink.TaskStack")
        if stack.chain is not None and stack.chain.model is not chain.model:
            from vlink.exceptions import ModelMismatch

            raise ModelMismatch("the stack's tasks were built for another chain")
        self.chain = chain
        self.stack = stack
        self.method = one_of("method", method, METHODS)
        self.dt = as_float("dt", dt, positive=True)
        needs_distances = any(isinstance(task, ProximityTask) for task in stack.tasks)
        if needs_distances and distances is None:
            raise InvalidInput("distances", None, "a vlink.DistanceQuery: the stack has visibility/avoidance tasks")
        self.state = State(chain, distances)
        self.timer = timer
        self.weights = weights
        self.damping = as_float("damping", damping, nonnegative=True)
        self.damping_threshold = damping_threshold
        self.backend = backend
        self.backend_options = backend_options
        self.strict = bool(strict)
        self.bound_virtual_joints = bool(bound_virtual_joints)
        if not isinstance(joint_limits, bool):
            raise InvalidInput("joint_limits", joint_limits, "True or False")
        self.joint_limits = joint_limits
        self.saturated_joints: tuple[int, ...] = ()
        self._closures: tuple[Any, list[TargetClosure]] | None = None  # (the stack's levels, its closures)
        model = chain.model
        # (virtual joints included, q indices, v indices, lower and upper limits, their finiteness)
        self._bounded_joints: tuple[bool, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                    np.ndarray] | None = None
        self._all_limited = False  # every bounded joint has both limits finite (with _bounded_joints)
        self._limits = np.zeros((2, 0))  # their lower and upper limits, stacked
        limits = np.array(model.velocityLimit, dtype=float)[: chain.robot_nv]
        self.velocity_limit = np.where(limits > UNSET_VELOCITY_LIMIT, limits, np.inf)
        # The method's solver, from the registry (vlink.solvers.solver): it says which
        # rows it takes and how the stack becomes its levels.
        self.solver: Solver = make_solver(self.method, weights=weights, damping=self.damping,
                                          damping_threshold=damping_threshold, backend=backend, strict=strict,
                                          backend_options=backend_options)
        self.solver.check_stack(stack)  # say it now, not at the first step
        self.last_command: Command | None = None
        saturates = self.joint_limits and not self.solver.uses_bounds  # _saturate's check runs
        # The kernels this controller runs (the command's limits always), compiled or loaded now.
        from vlink.control.joint_box import limited_rates, step_bounds, warm_up

        warm_up(bounds=self.solver.uses_bounds, check=saturates)
        self._limited_rates, self._step_bounds = limited_rates, step_bounds

    @property
    def velocity_limit(self) -> np.ndarray:
        """The robot's joint velocity limits (robot_nv,), read-only; ``inf`` where a joint has none.

        Set it to a new vector to change them (it is checked and copied, read-only)."""
        return self._velocity_limit

    @velocity_limit.setter
    def velocity_limit(self, value: Any) -> None:
        n = self.chain.robot_nv
        try:
            limit = np.array(value, dtype=float)
        except (TypeError, ValueError):
            limit = None
        if limit is None or limit.shape != (n,) or not bool((limit > 0.0).all()):  # NaN fails the test too
            raise InvalidInput("velocity_limit", value, f"{n} numbers > 0, one per robot joint (inf: no limit)")
        limit.setflags(write=False)  # read-only: one array type for the command's kernel (joint_box.limited_rates)
        self._velocity_limit = limit

    @property
    def timer(self) -> PhaseTimer | None:
        """The :class:`vlink.timing.PhaseTimer` the steps fill (``None``: no timing); settable."""
        return self._timer

    @timer.setter
    def timer(self, timer: PhaseTimer | None) -> None:
        if timer is not None and not isinstance(timer, PhaseTimer):
            raise InvalidInput("timer", type(timer).__name__, "a vlink.timing.PhaseTimer or None")
        self._timer = timer
        self.state.timer = timer  # the state times the distance engine's update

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
        timer = self.timer
        with timer.phase("step") if timer is not None else _UNTIMED:
            if target_velocities is not None:
                self._set_target_velocities(target_velocities)
            with timer.phase("state") if timer is not None else _UNTIMED:
                state = self.state.update(q, t)
            with timer.phase("assembly") if timer is not None else _UNTIMED:
                levels = self.solver.assemble(self.stack, state, self.dt)
            bounds = None
            if self.solver.uses_bounds:
                with timer.phase("bounds") if timer is not None else _UNTIMED:
                    bounds = self.bounds(state.q)
            with timer.phase("solve") if timer is not None else _UNTIMED:
                try:
                    solution = self.solver.solve(levels, bounds=bounds, n=state.nv)
                except SOLVE_FAILURES as error:
                    # A solver never aborts a run (README "Faults"): the step holds
                    # still and its status says why; strict mode raises instead.
                    if self.strict:
                        raise
                    solution = Solution(x=np.zeros(state.nv), status=Status.SOLVER_FAILED, method=self.method)
                    return self._command(state, levels, solution, start, f"{SOLVER_ERROR}:{type(error).__name__}")
                self.saturated_joints = ()
                if self.joint_limits and not self.solver.uses_bounds:
                    levels, solution = self._saturate(state, levels, solution)
            status = None
            if self.saturated_joints:
                status = f"{solution.status}+saturated"
            return self._command(state, levels, solution, start, status)

    def _saturate(self, state: State, levels: list[Level], solution: Solution) -> tuple[list[Level], Solution]:
        """Joint-limit saturation in the null space (SNS): while a robot joint's command
        would take it past a position limit over one step, hold the worst one at that limit
        and solve again with it fixed above every task. At most one pass per joint."""
        virtual = self.bound_virtual_joints and self.solver.keeps_field_of_view
        _, q_index, v_index, low, high, finite_low, finite_high = self._bounded_joints_of(virtual)
        x = solution.x
        if type(x) is not np.ndarray or x.dtype != np.float64:
            x = np.asarray(x, dtype=float)
        # Most steps no joint is past its box: one compiled check (vlink.control.joint_box), the loop
        # below only when it says one is (its first pass then finds that joint, the same operations).
        from vlink.control.joint_box import past_the_box

        if not past_the_box(x, state.q, q_index, v_index, low, high, finite_low, finite_high, self.dt,
                            SATURATION_TOL):
            return levels, solution
        lower, upper, v_index = self._position_box(state.q)
        if v_index.size == 0:
            return levels, solution
        fixed: dict[int, float] = {}
        base = levels
        held = np.zeros(v_index.size, dtype=bool)  # the box's entries fixed so far
        for _ in range(v_index.size):
            x = np.asarray(solution.x, dtype=float)[v_index]
            if not np.isfinite(x).all():
                break
            excess = np.maximum(x - upper, lower - x)
            if fixed:
                excess[held] = -np.inf
            worst = int(np.argmax(excess))
            # The tolerance SATURATION_TOL (1 + max(|lower|, |upper|)) of the worst entry (lower <= 0 <= upper).
            if not excess[worst] > SATURATION_TOL * (1.0 + max(-float(lower[worst]), float(upper[worst]))):
                break
            held[worst] = True
            fixed[int(v_index[worst])] = float(np.clip(x[worst], lower[worst], upper[worst]))
            levels = self.solver.saturated(base, list(fixed), list(fixed.values()))
            solution = self.solver.solve(levels, n=state.nv)
        self.saturated_joints = tuple(sorted(fixed))
        return levels, solution

    def _position_box(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The one-coordinate joints with finite limits: velocity bounds that keep them inside
        their position limits over one step, and their velocity indices (ascending). With
        ``bound_virtual_joints`` and a solver that ``keeps_field_of_view`` (``priority``; not
        ``paper``, kept as printed so its erratum shows) the pseudo-joints are in it too, as
        ``hqp``'s bounds have them: a bearing held at the edge of the field of view keeps the target in view, and
        the robot's joints take over the rest of the closure."""
        virtual = self.bound_virtual_joints and self.solver.keeps_field_of_view
        _, q_index, v_index, low, high, finite_low, finite_high = self._bounded_joints_of(virtual)
        lower, upper = self._joint_bounds(q, q_index, low, high, finite_low, finite_high)
        finite = np.isfinite(lower) | np.isfinite(upper)
        if finite.all():
            return lower, upper, v_index
        return lower[finite], upper[finite], v_index[finite]

    def _joint_bounds(self, q: np.ndarray, q_index: np.ndarray, low: np.ndarray, high: np.ndarray,
                      finite_low: np.ndarray, finite_high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The velocity bounds of the joints at ``q_index`` over one step (``-inf``/``+inf`` where unlimited)."""
        values = np.asarray(q, dtype=float)[q_index]
        dt = self.dt
        with np.errstate(invalid="ignore", over="ignore"):
            if self._all_limited:  # both limits finite everywhere (np.where would take every step): no np.where
                steps = (self._limits - values) / dt  # (2, k): from the lower limits, from the upper ones
                return np.minimum(steps[0], 0.0), np.maximum(steps[1], 0.0)
            lower = np.where(finite_low, np.minimum((low - values) / dt, 0.0), -np.inf)
            upper = np.where(finite_high, np.maximum((high - values) / dt, 0.0), np.inf)
        return lower, upper

    def _command(self, state: State, levels: list[Level], solution: Solution, start: float,
                 status: str | None = None) -> Command:
        """The robot's part of the solution, finite and within the velocity limits (``status``: override)."""
        phi_dot = np.asarray(solution.x, dtype=float)
        status = str(solution.status) if status is None else status
        if not all_finite(phi_dot):  # never emit NaN: hold still and say so
            if self.strict:
                raise SolverError(f"method {self.method!r} produced a non-finite command")
            phi_dot = np.zeros(state.nv)
            status = "nonfinite"
        # Scaled into the velocity limits, then clipped (round-off only): one compiled call
        # (vlink.control.joint_box.limited_rates), on one array type (a solver's fresh x is one already).
        rates = phi_dot if phi_dot.flags.c_contiguous and phi_dot.flags.writeable else np.array(phi_dot)
        q_dot = np.empty(self.chain.robot_nv)
        scale = self._limited_rates(rates, self.velocity_limit, q_dot)
        if scale < 1.0:
            status += "+scaled"
        # The instance dict in one update: what the frozen dataclass's __init__ stores, at half the cost.
        command = object.__new__(Command)
        command.__dict__.update(phi_dot=phi_dot, q_dot=q_dot, scale=scale, status=status, solution=solution,
                                levels=tuple(levels), step_time=time.perf_counter() - start)
        self.last_command = command
        return command

    def _bounded_joints_of(self, virtual: bool) -> tuple[bool, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                         np.ndarray, np.ndarray]:
        """The one-coordinate joints (the pseudo-joints too when ``virtual``), in ascending
        velocity index: ``(virtual, q indices, v indices, lower and upper position limits,
        their finiteness)``. Fixed by the model: found once (again only if ``virtual`` changes)."""
        if self._bounded_joints is not None and self._bounded_joints[0] == virtual:
            return self._bounded_joints
        chain, model = self.chain, self.chain.model
        iq: list[int] = []
        iv: list[int] = []
        for joint_id in range(1, model.njoints):
            joint = model.joints[joint_id]
            if joint.nq != 1 or joint.nv != 1:
                continue
            if joint.idx_v >= chain.robot_nv and not virtual:
                continue
            iq.append(joint.idx_q)
            iv.append(joint.idx_v)
        order = np.argsort(np.array(iv, dtype=int), kind="stable")
        q_index, v_index = np.array(iq, dtype=int)[order], np.array(iv, dtype=int)[order]
        # The limits are the model's, fixed: read out of Pinocchio once, not every step.
        low, high = np.asarray(model.lowerPositionLimit)[q_index], np.asarray(model.upperPositionLimit)[q_index]
        # The pseudo-joints' bounds stop VIRTUAL_LIMIT_MARGIN of their range inside the field of
        # view and the depth range: a bound reached exactly is crossed by the next measurement,
        # since the bearing moves with the robot to first order only (a bearing held at a
        # field-of-view edge lost the target on most steps of a UR5 run, issue 17, item 6c).
        virtual_rows = v_index >= chain.robot_nv
        with np.errstate(invalid="ignore"):
            inset = VIRTUAL_LIMIT_MARGIN * np.where(virtual_rows & np.isfinite(high - low), high - low, 0.0)
        low, high = low + inset, high - inset
        self._bounded_joints = (virtual, q_index, v_index, low, high, np.isfinite(low), np.isfinite(high))
        self._all_limited = bool(np.isfinite(low).all() and np.isfinite(high).all())
        self._limits = np.stack((low, high))
        return self._bounded_joints

    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""Hard bounds of ``hqp`` on :math:`\dot\Phi` at ``q``.

        Robot joints: the velocity limits, and the position limits over one step
        :math:`(l - q)/dt \le \dot q \le (u - q)/dt`. Pseudo-joints (with
        ``bound_virtual_joints``): their limits over one step, so the target cannot
        leave the field of view or the depth range while a feasible motion exists. A
        coordinate already outside its limits may not move further out (bound 0),
        rather than be asked to jump back in one step, so the bounds stay feasible.
        """
        # One compiled pass (vlink.control.joint_box.step_bounds, kept at construction; its numpy form is in
        # tests/test_joint_box.py).
        if not (type(q) is np.ndarray and q.dtype == np.float64 and not q.flags.writeable
                and q.shape == (self.chain.model.nq,) and all_finite(q)):
            q = self.chain.check_q(q)  # a copy, made read-only: the kernel takes one type of q (the state's)
            q.setflags(write=False)
        _, q_index, v_index, low, high, finite_low, finite_high = self._bounded_joints_of(self.bound_virtual_joints)
        nv = int(self.chain.model.nv)
        lower, upper = np.empty(nv), np.empty(nv)
        self._step_bounds(q, q_index, v_index, low, high, finite_low, finite_high, self.dt, self.velocity_limit, lower,
                          upper)
        return lower, upper

    # -- helpers ----------------------------------------------------------------------
    def _set_target_velocities(self, target_velocities: Any) -> None:
        levels = self.stack.levels
        if self._closures is None or self._closures[0] is not levels:  # found once per stack layout
            self._closures = (levels, [task for task in self.stack.tasks if isinstance(task, TargetClosure)])
        closures = self._closures[1]
        per_link = isinstance(target_velocities, (list, tuple)) and len(target_velocities) > 0 and np.ndim(target_velocities[0]) == 1
        array = np.zeros(0) if per_link else np.asarray(target_velocities, dtype=float)
        for task in closures:
            if per_link:
                velocity = target_velocities[task.link_index]
            else:
                velocity = array[task.link_index] if array.ndim == 2 else array
            task.set_target_velocity(velocity)
