"""Kinematic faults (issue 10, item 2): the Puma 560's wrist (q5 = 0) and elbow (arm
stretched) singularities, the target at the camera (range near 0), tilt near +-90 deg,
configurations at the joint limits, an infeasible stack: under every method the
controller answers with a status, a finite command within the velocity limits, and
(hqp) the least-violating command."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from faultkit import METHODS, assert_safe, run
from scipy.optimize import lsq_linear

import vlink
from vlink.scenario.build import build
from vlink.scenario import bundled_scenario

# Samm's q: base x, y, yaw, then Puma joints 1..6 (indices 3..8).
Q5, Q3 = 7, 5
# Corke's Puma 560: the arm is stretched (elbow singularity) at q3 = -pi/2 + atan(a3/d4).
ELBOW = -np.pi / 2 + np.arctan2(0.0203, 0.4318)
SINGULAR_TOL = 1e-4  # smallest singular value of the 6x6 arm Jacobian at a singularity
STATUSES = {"optimal", "level_infeasible", "bounds_infeasible", "max_iter", "solver_failed", "nonfinite"}
# Target velocities [m/s]: none, the scenario's, and far beyond what the robot can follow.
VELOCITIES = {"still": (0.0, 0.0, 0.0), "slow": (0.0, 0.15, 0.0), "fast": (0.0, 50.0, 0.0)}
TILT_EDGE = np.pi / 2 - 1e-4


def _setup(method: str):
    # A vertical field of view of 179.8 deg lets tilt come within 0.1 deg of +-90.
    scenario = bundled_scenario("samm-tracking").with_overrides({"virtual_link.fov": [60.0, 179.8]})
    built = build(scenario, method)
    return built, np.array(scenario.robot.q0), np.array(scenario.target.start)


def _configurations(built, q0, target) -> dict[str, np.ndarray]:
    chain, model = built.chain, built.robot.model
    q_wrist = q0.copy()
    q_wrist[Q5] = 0.0
    q_elbow = q0.copy()
    q_elbow[Q3] = ELBOW
    cases = {"wrist": chain.configuration(q_wrist, target), "elbow": chain.configuration(q_elbow, target)}
    q = chain.configuration(q0, target)
    q[-1] = 1e-9  # the target at the camera
    cases["at_camera"] = q
    for sign, name in ((1.0, "tilt+90"), (-1.0, "tilt-90")):
        q = chain.configuration(q0, target)
        q[-2] = sign * TILT_EDGE
        cases[name] = q
    virtual = chain.configuration(q0, target)[chain.robot_nq :]
    lower = np.maximum(model.lowerPositionLimit, -1.0)  # the base's +-20 m is not a limit that matters
    upper = np.minimum(model.upperPositionLimit, 1.0)
    cases["lower_limits"] = np.concatenate([lower, virtual])
    cases["upper_limits"] = np.concatenate([upper, virtual])
    return cases


def test_the_configurations_are_singular():
    """The cases below are what they claim: the arm Jacobian loses rank, tilt is at 90 deg."""
    built, q0, target = _setup("priority")
    model = built.robot.model
    data = model.createData()
    flange = model.getFrameId("flange")
    cases = _configurations(built, q0, target)

    def smallest(q):
        J = pin.computeFrameJacobian(model, data, q[: built.chain.robot_nq], flange, pin.LOCAL_WORLD_ALIGNED)
        return np.linalg.svd(J[:, 3:], compute_uv=False)[-1]

    assert smallest(cases["wrist"]) < SINGULAR_TOL and smallest(cases["elbow"]) < SINGULAR_TOL
    assert smallest(np.array(q0)) > 0.1
    # At tilt = +-90 deg pan does not move the target: J_t's pan column vanishes.
    for name in ("tilt+90", "tilt-90"):
        J = built.chain.target_jacobian(cases[name])
        pan = built.chain.links[0].v_indices[0]
        assert np.linalg.norm(J[:, pan]) < 1e-3 * np.linalg.norm(J[:, pan + 2])
    with pytest.raises(vlink.SingularConfiguration):
        built.chain.configuration(q0, _camera(built, q0))


def _camera(built, q0):
    chain = built.chain
    data = chain.robot.model.createData()
    pin.framesForwardKinematics(chain.robot.model, data, q0)
    return data.oMf[chain.robot.model.getFrameId("camera")].translation.copy()


@pytest.mark.parametrize("velocity", sorted(VELOCITIES))
@pytest.mark.parametrize("method", METHODS)
def test_singular_and_limit_configurations_give_finite_bounded_commands(method, velocity):
    built, q0, target = _setup(method)
    controller = built.controller
    limit = controller.velocity_limit
    for name, q in _configurations(built, q0, target).items():
        command = controller.step(q, 0.0, np.array(VELOCITIES[velocity]))
        assert command.status.split("+")[0] in STATUSES, (name, command.status)
        assert command.status != "nonfinite", name
        assert np.all(np.isfinite(command.phi_dot)) and np.all(np.isfinite(command.q_dot)), name
        assert np.all(np.abs(command.q_dot) <= limit), name
        assert 0.0 < command.scale <= 1.0
        if method == "hqp":  # hard bounds: a joint at a limit does not move further out
            low, high = controller.bounds(q)
            robot = slice(0, built.chain.robot_nv)
            assert np.all(command.phi_dot[robot] >= low[robot] - 1e-6), name
            assert np.all(command.phi_dot[robot] <= high[robot] + 1e-6), name
        else:  # damped: the answer near a singularity stays of the order of the limits
            assert np.linalg.norm(command.phi_dot) < 1e3, (name, np.linalg.norm(command.phi_dot))


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("start", ["wrist", "elbow"])
def test_runs_started_at_a_singularity(method, start):
    q0 = list(bundled_scenario("samm-tracking").robot.q0)
    if start == "wrist":
        q0[Q5] = 0.0
    else:
        q0[Q3] = ELBOW
    built, log, metrics = run("samm-tracking", method, {"robot.q0": q0}, duration=1.0)
    assert_safe(built, log, metrics)
    assert metrics["max_closure_error"] < 1e-6


@pytest.mark.parametrize("method", METHODS)
def test_target_at_the_camera_in_the_loop(method):
    """The target sits on the camera: the camera says "at_camera", the loop holds."""
    scenario = bundled_scenario("samm-tracking")
    built0 = build(scenario, method)
    camera = _camera(built0, np.array(scenario.robot.q0))
    built, log, metrics = run("samm-tracking", method, {"target.start": camera.tolist(),
                                                         "target.velocity": [0.0, 0.0, 0.0]}, duration=0.5)
    assert_safe(built, log, metrics)
    assert log["sensor_status"][0, 0] == "at_camera"
    assert log["holding"].all() and np.all(log["command"] == 0.0)
    assert metrics["visible_fraction"] == 0.0


def _infeasible(strict: bool = False):
    """The target at the edge of the field of view, moving out of it at 50 m/s: the
    robot cannot turn the camera that fast, and hqp's bounds keep pan inside."""
    scenario = bundled_scenario("samm-tracking").with_overrides(strict=strict)
    built = build(scenario, "hqp")
    chain = built.chain
    q0 = np.array(scenario.robot.q0)
    q = chain.configuration(q0, scenario.target.start)
    pan = chain.links[0].q_indices[0]
    q[pan] = chain.links[0].upper[0] - 1e-3
    # Outward along the camera's pan direction: d(target)/d(pan).
    direction = chain.target_jacobian(q)[:, chain.links[0].v_indices[0]]
    return built, q, 50.0 * direction / np.linalg.norm(direction)


def test_an_infeasible_stack_gets_the_least_violating_command():
    built, q, velocity = _infeasible()
    controller = built.controller
    command = controller.step(q, 0.0, velocity)
    assert np.all(np.isfinite(command.phi_dot))
    closure = command.levels[0]
    low, high = controller.bounds(q)
    residual = np.linalg.norm(closure.A @ command.phi_dot - closure.b)
    assert residual > 1.0  # it is infeasible: the closure cannot be met
    # The least violation under the hard bounds, by an independent bounded least squares.
    reference = lsq_linear(closure.A, closure.b, bounds=(low, high), method="bvls", tol=1e-12)
    assert residual == pytest.approx(np.linalg.norm(reference.fun), rel=1e-6)
    assert np.all(command.phi_dot >= low - 1e-7) and np.all(command.phi_dot <= high + 1e-7)
    assert np.all(np.abs(command.q_dot) <= controller.velocity_limit)


@pytest.mark.parametrize("method", ["paper", "priority"])
def test_an_infeasible_stack_under_the_closed_form_laws(method):
    built, q, velocity = _infeasible()
    scenario = built.scenario.with_overrides(method=method)
    controller = build(scenario, method).controller
    command = controller.step(q, 0.0, velocity)
    assert np.all(np.isfinite(command.q_dot)) and np.all(np.abs(command.q_dot) <= controller.velocity_limit)
    assert command.status.endswith("+scaled") and command.scale < 1.0


def test_strict_mode_raises_a_typed_error_on_infeasible_levels():
    """The closure's overshoot drives joints into their limits: the joint-limit level
    is infeasible. Non-strict: the least-violating command and the status say so;
    strict: InfeasibleProblem names the level and the same least violation."""
    built, q, velocity = _infeasible()
    command = built.controller.step(q, 0.0, velocity)
    assert command.status.split("+")[0] == "level_infeasible"
    names = [level.name for level in command.solution.levels]
    index = names.index("joint_limits")
    violation = command.solution.levels[index].inequality_violation
    assert violation > 0.0
    strict, q, velocity = _infeasible(strict=True)
    with pytest.raises(vlink.InfeasibleProblem, match=f"level {index}") as caught:
        strict.controller.step(q, 0.0, velocity)
    assert caught.value.level == index
    assert caught.value.violation == pytest.approx(violation, rel=1e-6)
