"""Joint limits under every method: saturation in the null space (SNS) for paper and
priority, hard bounds for hqp. At seeded states with joints at (or next to) their limits
and a posture task pulling them past, the command never takes a joint past its limit over
one step, and the highest-priority task (the closure, eq. 3) is still met."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import vlink
from vlink.tasks import Posture, TargetClosure, TaskStack, Tracking

LIMIT_TOL = 1e-9  # [rad or m] past a limit after one step: round-off only
CLOSURE_TOL = 1e-8  # residual of the closure level [m/s]
DT = 0.01  # [s]


def chains():
    samm = vlink.load_robot("samm")
    planar = vlink.load_robot("planar3")
    return {
        "samm": vlink.attach_virtual_link(samm, "camera", kind="spatial", fov=(60.0, 45.0), depth_range=(0.3, 4.0)),
        "planar3": vlink.attach_virtual_link(planar, "camera", kind="planar", fov=160.0, depth_range=(0.05, 5.0)),
    }


CHAINS = chains()


def pushed_state(chain, seed):
    """A configuration with some joints at a limit, a posture goal past those limits, a target in view."""
    rng = np.random.default_rng(seed)
    model = chain.robot.model
    low, high = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    q = chain.robot.neutral() if hasattr(chain.robot, "neutral") else pin.neutral(model)
    q = np.array(q, dtype=float)
    finite = np.flatnonzero(np.isfinite(low) & np.isfinite(high) & (high - low < 50.0))
    span = high - low
    q[finite] = low[finite] + rng.uniform(0.2, 0.8, finite.size) * span[finite]
    at_limit = rng.choice(finite, size=max(1, finite.size // 2), replace=False)
    upper_side = rng.random(at_limit.size) < 0.5
    q[at_limit] = np.where(upper_side, high[at_limit], low[at_limit])
    q_ref = q.copy()
    q_ref[at_limit] = np.where(upper_side, high[at_limit] + 1.0, low[at_limit] - 1.0)  # pulls past the limit
    camera = chain.camera_pose(np.concatenate([q, np.zeros(chain.model.nq - chain.robot_nq) + 1.0]), 0)
    forward = camera.rotation[:, 2] if chain.links[0].kind == "spatial" else camera.rotation[:, 0]
    target = camera.translation + 1.2 * forward
    if chain.links[0].kind == "planar":
        target = target[:2]
    return q, q_ref, target, at_limit


def stack_of(chain, method, q_ref):
    # No joint-limits task: a user's stack. (The bundled stacks have one; under priority it
    # keeps the joints inside by itself, and the saturation is then never needed.)
    return TaskStack([TargetClosure(chain), Tracking(chain, range_goal=1.0, gain=1.0), Posture(chain, q_ref=q_ref, gain=5.0)])


def past_limits(model, q, q_dot):
    q_next = pin.integrate(model, q, q_dot * DT)
    low, high = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    return float(np.max(np.maximum(q_next - high, low - q_next)))


@pytest.mark.parametrize("name", sorted(CHAINS))
@pytest.mark.parametrize("method", ["paper", "priority", "hqp"])
def test_no_joint_passes_its_limit_and_the_closure_holds(name, method):
    chain = CHAINS[name]
    model = chain.robot.model
    pushed = 0
    for seed in range(8):
        q, q_ref, target, _ = pushed_state(chain, seed)
        phi = chain.configuration(q, target)
        controller = vlink.Controller(chain, stack_of(chain, method, q_ref), method=method, dt=DT)
        command = controller.step(phi)
        assert past_limits(model, q, command.q_dot) <= LIMIT_TOL, (seed, command.status)
        if method != "hqp":
            free = vlink.Controller(chain, stack_of(chain, method, q_ref), method=method, dt=DT, joint_limits=False)
            if past_limits(model, q, free.step(phi).q_dot) > LIMIT_TOL:  # the stack alone would pass a limit
                pushed += 1
                assert "+saturated" in command.status and controller.saturated_joints, (seed, command.status)
        # the closure (the highest task) is met: the robot's motion and the pseudo-joints' agree with the target
        closure = next(level for level in command.levels if level.name == "closure")
        rows = chain.links[0].dim
        residual = closure.A[:rows] @ command.phi_dot - closure.b[:rows]
        assert np.linalg.norm(residual) <= CLOSURE_TOL * (1.0 + np.linalg.norm(closure.b[:rows])), seed
    if method != "hqp":
        assert pushed >= 2  # the states do push joints past their limits without saturation


def test_joint_limits_can_be_switched_off_and_the_option_is_checked():
    chain = CHAINS["planar3"]
    stack = TaskStack([TargetClosure(chain), Tracking(chain, range_goal=1.0)])
    assert vlink.Controller(chain, stack, method="priority", joint_limits=False).joint_limits is False
    with pytest.raises(vlink.InvalidInput):
        vlink.Controller(chain, stack, method="priority", joint_limits="yes")
