"""Losing and finding the target (issue 17, item 4): after hold_time without a
measurement the robot searches (the Search task turns the camera toward the
prediction, then wider), the log marks it, and tracking resumes once the target is
found; the metrics count the episodes and the time to re-acquire."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import vlink
from vlink.app.metrics import compute_metrics
from vlink.scenario import bundled_scenario
from vlink.scenario.build import build

METHODS = ("paper", "priority", "hqp")
JUMP_TIME = 2.0  # [s]
# The stated bound: found again within this long after the jump [s] (hold_time 0.5 s
# included); the runs here take 1-1.6 s.
REACQUIRE_WITHIN = 3.0
# Jumps that leave the view under each method (the paper law's camera drifts, eq. 20,
# so it looks elsewhere at the jump than the other two).
JUMPS = {
    ("samm-visibility", "paper"): [0.0, -1.5, 0.0],
    ("samm-visibility", "priority"): [0.0, -1.5, 0.0],
    ("samm-visibility", "hqp"): [0.0, -1.5, 0.0],
    ("planar-visibility", "paper"): [-2.0, 1.5],
    ("planar-visibility", "priority"): [-1.2, 1.8],
    ("planar-visibility", "hqp"): [-1.2, 1.8],
}


def _jump_run(name: str, method: str, duration: float = 4.0, **overrides):
    scenario = bundled_scenario(name).with_overrides(
        {"target.jump_time": JUMP_TIME, "target.jump_offset": JUMPS[(name, method)], "target.estimator.search": True,
         **overrides}, duration=duration)
    built = build(scenario, method)
    log = built.simulation.run()
    return built, log, compute_metrics(log, scenario.name, method)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", ["samm-visibility", "planar-visibility"])
def test_a_target_that_jumps_out_of_view_is_found_again(name, method):
    built, log, metrics = _jump_run(name, method)
    dt = built.scenario.dt
    k_jump = int(round(JUMP_TIME / dt))
    measured = log["measured"][:, 0]
    assert measured[:k_jump].all()
    assert not measured[k_jump]  # the jump took it out of view
    assert log["sensor_status"][k_jump, 0] == "out_of_fov"
    back = k_jump + int(np.argmax(measured[k_jump:]))
    assert measured[back], "never found again"
    assert (back - k_jump) * dt <= REACQUIRE_WITHIN
    # It searched (not held) once hold_time had passed, until found; then tracking resumed.
    hold = int(round(built.scenario.target.estimator.hold_time / dt))
    assert log["searching"][k_jump + hold + 1 : back].all()
    assert not log["searching"][:k_jump].any() and not log["searching"][back:].any()
    assert not log["holding"].any()
    assert all(str(s).startswith("search:") for s in log["search_status"][k_jump + hold + 1 : back, 0])
    assert measured[back:].all()
    assert log["closure_error"][back:].max() < 1e-6
    # Safety held: no collision, no joint past its limit.
    assert metrics["collisions"] == 0
    assert metrics["max_joint_limit_violation"] < 1e-9
    assert metrics["lost_episodes"] == 1
    assert metrics["time_to_reacquire"]["per_episode"] == [pytest.approx((back - k_jump) * dt)]
    assert metrics["time_to_reacquire"]["max"] == pytest.approx((back - k_jump) * dt)
    assert metrics["searching_steps"] == int(log["searching"].sum()) > 0
    print(f"{name} {method}: found again {(back - k_jump) * dt:.2f} s after the jump")


def test_search_off_holds_as_before():
    built, log, metrics = _jump_run("samm-visibility", "priority", duration=3.5,
                                    **{"target.estimator.search": False})
    k = int(round((JUMP_TIME + 0.5) / built.scenario.dt)) + 2
    assert log["holding"][k:].all() and np.all(log["command"][k:] == 0.0)
    assert not log["searching"].any()
    assert set(log["search_status"][k:, 0]) == {"hold:search_off"}
    assert metrics["lost_episodes"] == 1 and metrics["time_to_reacquire"]["per_episode"] == [None]
    assert "search" not in built.stack.level_names()


def test_the_search_task_sits_below_the_safety_tasks():
    scenario = bundled_scenario("samm-visibility").with_overrides({"target.estimator.search": True})
    names = build(scenario, "hqp").stack.level_names()
    assert names.index("search") == max(names.index("visibility+obstacle_avoidance"), names.index("joint_limits")) + 1


@pytest.mark.parametrize("robot, kind", [("samm", "spatial"), ("planar3", "planar")])
def test_search_jacobian_matches_finite_differences(robot, kind):
    chain = vlink.attach_virtual_link(vlink.load_robot(robot), "camera", kind=kind,
                                      fov=(60.0, 45.0) if kind == "spatial" else 120.0, depth_range=(0.1, 5.0))
    task = vlink.Search(chain)
    rng = np.random.default_rng(3)
    for _ in range(5):
        pin.seed(int(rng.integers(2**31)))  # Pinocchio's own generator, seeded from the test's
        q = pin.randomConfiguration(chain.model)
        q[chain.virtual_q_indices] = 0.1
        direction = rng.normal(size=3)
        if kind == "planar":
            direction[2] = 0.0
        direction /= np.linalg.norm(direction)
        state = vlink.State(chain).update(q)
        J = task.compute_jacobian(state, direction)
        error = task.compute_error(state, direction)
        assert J.shape == (2 if kind == "spatial" else 1, chain.model.nv)
        assert np.all(J[:, chain.virtual_indices] == 0.0)
        h = 1e-6
        numeric = np.zeros_like(J)
        for i in range(chain.model.nv):
            dv = np.zeros(chain.model.nv)
            dv[i] = h
            plus = task.compute_error(vlink.State(chain).update(pin.integrate(chain.model, q, dv)), direction)
            minus = task.compute_error(vlink.State(chain).update(pin.integrate(chain.model, q, -dv)), direction)
            delta = np.angle(np.exp(1j * (plus - minus)))  # across the +-pi cut
            numeric[:, i] = delta / (2 * h)
        assert np.allclose(J, numeric, atol=1e-5), (J, numeric, error)


def test_search_task_is_off_until_aimed_and_widens():
    chain = vlink.attach_virtual_link(vlink.load_robot("samm"), "camera", fov=(60.0, 45.0))
    task = vlink.Search(chain, speed=1.0)
    state = vlink.State(chain).update(chain.neutral())
    assert task.compute_equality(state).inactive
    center = np.array([1.0, 0.0, 0.0])
    angles = [np.arccos(task.pattern(center, tau)[0] @ center) for tau in np.linspace(0.0, 4.0, 41)]
    assert angles[0] < np.radians(10.0) and np.all(np.diff(angles) > 0.0)  # starts near the prediction, widens
    direction, rate = task.aim(center, 1.0)
    equality = task.compute_equality(state)
    assert equality.J.shape == (2, chain.model.nv) and np.linalg.norm(rate) == pytest.approx(1.0, rel=0.05)
    task.stop()
    assert task.compute_equality(state).inactive
    with pytest.raises(vlink.InvalidInput, match="max_angle"):
        vlink.Search(chain, max_angle=4.0)
