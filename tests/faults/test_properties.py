"""Property tests (issue 10, item 4), with hypothesis: random robots (planar3, samm,
ur5 and panda on an omnidirectional base), random configurations, targets, stacks and
scenes. The solvers' contracts of docs/design.md hold (hqp == priority on equality stacks,
bounds hold, a lower level never changes a higher one), outputs are finite, commands
stay within the velocity limits."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import vlink
from vlink.geometry.distance_query import DistanceQuery

# (robot, mobile base, camera frame, kind)
ROBOTS = (
    ("planar3", None, "camera", "planar"),
    ("samm", None, "camera", "spatial"),
    ("ur5", "omni", "tool0", "spatial"),
    ("panda", "omni", "panda_hand_tcp", "spatial"),
)
METHODS = ("paper", "priority", "hqp")
EQUAL_TOL = 1e-6  # hqp == priority, relative to the size of the answer (docs/design.md section 3)
BOUND_TOL = 1e-6
RESIDUAL_TOL = 1e-6
STATUSES = {"optimal", "level_infeasible", "bounds_infeasible", "max_iter", "solver_failed"}
SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@functools.lru_cache(maxsize=None)
def chain_of(index: int) -> vlink.Chain:
    name, base, camera, kind = ROBOTS[index]
    robot = vlink.load_robot(name, mobile_base=base)
    fov = 120.0 if kind == "planar" else (70.0, 55.0)
    return vlink.attach_virtual_link(robot, camera, kind=kind, fov=fov, depth_range=(0.2, 4.0))


def random_q(chain: vlink.Chain, rng: np.random.Generator) -> np.ndarray:
    """A configuration within the joint limits (base within +-1 m) and a target in view."""
    model = chain.model
    low = np.maximum(model.lowerPositionLimit, -1.0)
    high = np.minimum(model.upperPositionLimit, 1.0)
    q = rng.uniform(low, high)
    link = chain.links[0]
    q[link.q_indices] = rng.uniform(0.9 * link.lower, 0.9 * link.upper)
    q[link.q_indices[-1]] = rng.uniform(max(link.lower[-1], 0.3), link.upper[-1])
    return q


def random_stack(chain: vlink.Chain, rng: np.random.Generator, q: np.ndarray, extra: int) -> vlink.TaskStack:
    link = chain.links[0]
    levels = [[vlink.TargetClosure(chain)]]
    levels.append([vlink.Tracking(chain, range_goal=float(rng.uniform(link.lower[-1], link.upper[-1]) * 0.9 + 0.05),
                                  gain=float(rng.uniform(0.1, 3.0)))])
    if extra >= 1:
        levels.append([vlink.JointLimits(chain, gain=float(rng.uniform(0.5, 2.0)))])
    if extra >= 2:
        levels.append([vlink.Posture(chain, q_ref=random_q(chain, rng)[: chain.robot_nq], gain=float(rng.uniform(0.05, 1.0)))])
    return vlink.TaskStack(levels)


robots = st.integers(0, len(ROBOTS) - 1)
seeds = st.integers(0, 2**32 - 1)


@SETTINGS
@given(robot=robots, seed=seeds, method=st.sampled_from(METHODS), extra=st.integers(0, 2))
def test_commands_are_finite_and_within_limits(robot, seed, method, extra):
    chain = chain_of(robot)
    rng = np.random.default_rng(seed)
    q = random_q(chain, rng)
    stack = random_stack(chain, rng, q, 0 if method == "paper" else extra)  # paper: joint-space tasks only
    controller = vlink.Controller(chain, stack, method=method, dt=0.01, damping=1e-3 if method != "hqp" else 0.0)
    velocity = rng.normal(scale=float(rng.choice([0.01, 0.3, 30.0])), size=chain.links[0].dim)
    command = controller.step(q, 0.0, velocity)
    assert command.status.split("+")[0] in STATUSES, command.status
    assert np.all(np.isfinite(command.phi_dot)) and np.all(np.isfinite(command.q_dot))
    assert np.all(np.abs(command.q_dot) <= controller.velocity_limit)
    if method == "hqp":
        low, high = controller.bounds(q)
        assert np.all(command.phi_dot >= low - BOUND_TOL) and np.all(command.phi_dot <= high + BOUND_TOL)


def _levels(robot: int, seed: int, extra: int):
    chain = chain_of(robot)
    rng = np.random.default_rng(seed)
    q = random_q(chain, rng)
    stack = random_stack(chain, rng, q, extra)
    state = vlink.State(chain).update(q)
    for task in stack.tasks:
        if isinstance(task, vlink.TargetClosure):
            task.set_target_velocity(rng.normal(scale=0.3, size=chain.links[0].dim))
    return chain, q, stack.build(state, 0.01, inequalities=False), rng


@SETTINGS
@given(robot=robots, seed=seeds, extra=st.integers(0, 2))
def test_hqp_equals_priority_on_equality_stacks(robot, seed, extra):
    chain, q, levels, _ = _levels(robot, seed, extra)
    levels = [level for level in levels if level.n_eq]  # joint limits away from the limits: no rows
    x_priority, _ = vlink.solve_levels(levels, method="priority", n=chain.model.nv)
    x_hqp, info = vlink.solve_levels(levels, method="hqp", n=chain.model.nv)
    scale = max(1.0, float(np.linalg.norm(x_priority)))
    assert np.linalg.norm(np.asarray(x_hqp) - np.asarray(x_priority)) <= EQUAL_TOL * scale


@SETTINGS
@given(robot=robots, seed=seeds, extra=st.integers(0, 2), method=st.sampled_from(["priority", "hqp"]))
def test_a_lower_level_never_changes_a_higher_one(robot, seed, extra, method):
    chain, q, levels, _ = _levels(robot, seed, extra)
    levels = [level for level in levels if level.n_eq]
    n = chain.model.nv
    full, _ = vlink.solve_levels(levels, method=method, n=n)
    for k in range(1, len(levels)):
        partial, _ = vlink.solve_levels(levels[:k], method=method, n=n)
        for i in range(k):
            A, b = levels[i].A, levels[i].b
            scale = max(1.0, float(np.linalg.norm(b)), float(np.linalg.norm(A)))
            assert np.linalg.norm(A @ full - b) <= np.linalg.norm(A @ partial - b) + RESIDUAL_TOL * scale
    # The closure (eq. 3) is met exactly: the virtual joints make J_t full rank.
    closure = levels[0]
    assert np.linalg.norm(closure.A @ full - closure.b) <= RESIDUAL_TOL * max(1.0, float(np.linalg.norm(closure.b)))


@SETTINGS
@given(robot=robots, seed=seeds, width=st.floats(0.01, 2.0))
def test_hqp_bounds_hold_on_robot_stacks(robot, seed, width):
    chain, q, levels, rng = _levels(robot, seed, 2)
    n = chain.model.nv
    lower = -rng.uniform(0.0, width, size=n)
    upper = rng.uniform(0.0, width, size=n)
    x, info = vlink.solve_levels(levels, method="hqp", bounds=(lower, upper), n=n)
    assert np.all(np.isfinite(x))
    assert np.all(np.asarray(x) >= lower - BOUND_TOL) and np.all(np.asarray(x) <= upper + BOUND_TOL)
    assert str(info.status) in STATUSES


@SETTINGS
@given(robot=st.sampled_from([0, 1]), seed=seeds, count=st.integers(1, 4), method=st.sampled_from(METHODS))
def test_random_scenes_near_the_line_of_sight(robot, seed, count, method):
    """Spheres scattered around the line of sight (some cutting it): visibility and
    obstacle avoidance under every method still give finite commands within limits."""
    chain = chain_of(robot)
    rng = np.random.default_rng(seed)
    q = random_q(chain, rng)
    state = vlink.State(chain).update(q)
    camera = state.frame_pose(chain.links[0].camera_frame_id).translation
    target = state.target_position(0)
    target3 = np.append(target, 0.0) if target.shape[0] == 2 else target
    obstacles = []
    for i in range(count):
        point = camera + rng.uniform(0.2, 0.9) * (target3 - camera) + rng.normal(scale=0.15, size=3)
        if chain.links[0].kind == "planar":
            point[2] = 0.0
        obstacles.append(vlink.Sphere(float(rng.uniform(0.02, 0.15)), position=point, name=f"s{i}"))
    world = vlink.World(obstacles)
    form = {"paper": "force", "priority": "distance", "hqp": "damper"}[method]
    stack = vlink.TaskStack([
        [vlink.TargetClosure(chain)],
        [vlink.Visibility(chain, influence=0.4, safety=0.05, form=form),
         vlink.ObstacleAvoidance(chain, influence=0.3, safety=0.05, form=form)],
        [vlink.Tracking(chain, range_goal=1.0)],
    ])
    distances = DistanceQuery(chain, world, influence=0.4)
    controller = vlink.Controller(chain, stack, method=method, dt=0.01, distances=distances,
                                  damping=1e-3 if method != "hqp" else 0.0)
    command = controller.step(q, 0.0, rng.normal(scale=0.2, size=chain.links[0].dim))
    assert command.status.split("+")[0] in STATUSES
    assert np.all(np.isfinite(command.phi_dot)) and np.all(np.abs(command.q_dot) <= controller.velocity_limit)
