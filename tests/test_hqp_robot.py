"""The hqp solver on the robot's own stacks (issue 5): it equals the priority law on the
samm scenario's real equality stack, and its hard bounds keep the target in the image."""

from __future__ import annotations

import numpy as np
import pytest

import vlink
from vlink.scenario.build import build
from vlink.control.controller import Controller
from vlink.scenario import bundled_scenario
from vlink.tasks import Posture, TargetClosure, TaskStack

EQUIVALENCE_TOL = 1e-6
BOUND_TOL = 1e-7  # the QP backend's feasibility tolerance, in [rad/s] or [m/s]


def samm_visibility_states(count: int):
    """Seeded configurations along the samm-visibility run, where the stack's visibility and
    avoidance pairs are active: the real stack, not a toy one."""
    scenario = bundled_scenario("samm-visibility").with_overrides(duration=8.0)
    built = build(scenario, "priority")
    log = built.simulation.run()
    rng = np.random.default_rng(0)
    steps = rng.choice(len(log["t"]), size=count, replace=False)
    return built, [(log["q"][k], log["t"][k]) for k in sorted(steps)]


def test_hqp_equals_priority_on_the_samm_scenario_stack():
    built, states = samm_visibility_states(25)
    controller = built.controller
    active_pairs = 0
    for q, t in states:
        state = controller.state.update(q, t)
        active_pairs += len(state.proximities)
        levels = controller.stack.build(state, built.scenario.dt, inequalities=False)
        # hqp does not read Level.activation (the distance rows' smooth activation):
        # the contract is on the rows fully active, h = 1 (the switching law).
        levels = [vlink.Level(A=level.A, b=level.b, name=level.name) for level in levels]
        x_priority, _ = vlink.solve_levels(levels, method="priority")
        x_hqp, info = vlink.solve_levels(levels, method="hqp")
        assert info.status == "optimal"
        assert np.allclose(x_hqp, x_priority, atol=EQUIVALENCE_TOL, rtol=0)
    assert active_pairs > 0  # the distance tasks were in the stacks compared


@pytest.mark.parametrize("edge", ["lower", "upper"])
def test_fov_bound_keeps_the_target_in_the_image(samm_chain, edge):
    """Target at the edge of the field of view and moving out of it; a posture task wants
    the robot still. The bare priority law lets the virtual joint leave its limit within a
    step; hqp's hard bound makes the robot turn instead, and so does the controller's
    saturation of the pseudo-joints under priority (its default, joint_limits=True)."""
    link = samm_chain.links[0]
    q_robot = np.array([0.0, 0.15005, 0.0, 0.0, 1.221730, -3.368485, 0.0, 0.575959, -1.570796])
    pan = link.lower[0] + 1e-3 if edge == "lower" else link.upper[0] - 1e-3
    s = np.array([pan, 0.0, 2.0])
    q = np.concatenate([q_robot, s])
    dt = 0.01
    # the target's velocity that increases |pan| at 0.5 rad/s with the robot still
    J_t = samm_chain.target_jacobian(q)
    velocity = J_t[:, link.v_indices[0]] * (-0.5 if edge == "lower" else 0.5)
    stack = TaskStack([TargetClosure(samm_chain, target_velocity=velocity), Posture(samm_chain, q_ref=q_robot, gain=1.0)])
    priority = Controller(samm_chain, stack, method="priority", dt=dt, joint_limits=False).step(q)
    saturated = Controller(samm_chain, stack, method="priority", dt=dt).step(q)
    hqp_controller = Controller(samm_chain, stack, method="hqp", dt=dt)
    hqp = hqp_controller.step(q)

    def next_pan(command):
        return pan + dt * command.phi_dot[link.v_indices[0]]

    if edge == "lower":
        assert next_pan(priority) < link.lower[0] - 1e-3
        assert next_pan(hqp) >= link.lower[0] - BOUND_TOL
        assert next_pan(saturated) >= link.lower[0] - BOUND_TOL
    else:
        assert next_pan(priority) > link.upper[0] + 1e-3
        assert next_pan(hqp) <= link.upper[0] + BOUND_TOL
        assert next_pan(saturated) <= link.upper[0] + BOUND_TOL
    assert "+saturated" in saturated.status
    assert np.allclose(J_t @ saturated.phi_dot, velocity, atol=1e-6)  # the closure holds under saturation too
    lower, upper = hqp_controller.bounds(q)
    assert np.all(hqp.phi_dot >= lower - BOUND_TOL) and np.all(hqp.phi_dot <= upper + BOUND_TOL)
    # the closure still holds: the robot moved to keep the target where it is
    assert np.allclose(J_t @ hqp.phi_dot, velocity, atol=1e-6)
    assert np.linalg.norm(hqp.q_dot) > 0.1
