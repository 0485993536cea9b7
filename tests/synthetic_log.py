"""Synthetic run logs in the format of log.npz (the LOG CONTRACT of vlink.app.metrics.LOG_KEYS).

``tiny_log()`` has hand-picked values for checking metrics by hand;
``scenario_log(scenario, steps)`` moves the robot along a made-up path in a
scenario's world with true geometry (for plots), without any controller.
"""

from __future__ import annotations

import numpy as np

import vlink.scenario as vs


def tiny_log() -> dict[str, np.ndarray]:
    """Five steps, one spatial link; values chosen to make metrics easy by hand."""
    n = 5
    s_true = np.array([
        [0.3, 0.4, 2.0],     # bearing 0.5
        [0.0, 0.0, 1.5],     # bearing 0
        [0.0, -0.6, 1.0],    # bearing 0.6
        [0.8, 0.6, 1.2],     # bearing 1.0
        [0.0, 0.0, 1.1],     # bearing 0
    ])
    visible = np.array([[True], [True], [False], [False], [True]])
    measured = np.array([[True], [False], [False], [False], [True]])
    return {
        "t": np.arange(n) * 0.02,
        "q": np.zeros((n, 12)),
        "q_robot": np.zeros((n, 9)),
        "s_true": s_true,
        "s_measured": np.where(measured, s_true, 0.0),
        "measured": measured,
        "visible": visible,
        "occluded": np.array([[False], [False], [True], [True], [False]]),
        "los_clearance": np.array([[0.5], [0.2], [-0.05], [-0.01], [0.3]]),
        "robot_clearance": np.array([0.4, 0.1, 0.0, -0.02, 0.2]),
        "target": np.zeros((n, 1, 3)),
        "command": np.zeros((n, 9)),
        "phi_dot": np.zeros((n, 12)),
        "closure_error": np.array([1e-9, 3e-9, 2e-9, np.nan, 0.0]),
        "joint_limit_violation": np.array([0.0, 0.0, 0.01, 0.0, 0.0]),
        "status": np.array(["ok", "dropout", "occluded", "occluded", "ok"]),
        "holding": np.array([False, True, True, True, False]),
        "step_time": np.array([100e-6, 200e-6, 300e-6, 400e-6, 500e-6]),
        "link_sizes": np.array([3]),
    }


def _segment_distance_2d(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> float:
    ab = b - a
    u = np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-12), 0.0, 1.0)
    return float(np.linalg.norm(a + u * ab - p))


def scenario_log(scenario: vs.Scenario, steps: int = 300) -> dict[str, np.ndarray]:
    """A log of ``steps`` steps where the robot's base drifts along +x and y follows the target."""
    robot = vs.cached_robot(scenario.robot.model, scenario.robot.mobile_base)
    chain = vs.build_chain(scenario, robot)
    trajectory = vs.target_trajectory(scenario.target)
    dt = scenario.duration / steps
    t = np.arange(steps) * dt
    q0 = np.array(scenario.robot.q0)
    size = scenario.virtual_link.dim
    q_robot = np.tile(q0, (steps, 1))
    q_robot[:, 0] += 0.04 * t
    if robot.nq > 3:
        q_robot[:, 1] += 0.02 * t
    rows = {key: [] for key in ("s", "target", "clear", "visible", "occluded")}
    for k in range(steps):
        target = trajectory.position(t[k])
        s = chain.virtual_coordinates(q_robot[k], target)
        camera = chain.camera_pose(q_robot[k]).translation
        target3 = np.append(target, camera[2]) if target.size == 2 else target
        clearance = 1e9
        for obstacle in scenario.obstacles:
            center = np.array(obstacle["position"])[:2]
            clearance = min(clearance, _segment_distance_2d(camera[:2], target3[:2], center) - obstacle["radius"])
        occluded = clearance <= 0.0
        rows["s"].append(s)
        rows["target"].append(target3)
        rows["clear"].append(clearance)
        rows["occluded"].append(occluded)
        rows["visible"].append(not occluded and abs(s[0]) < np.deg2rad(scenario.virtual_link.fov[0]) / 2)
    s_true = np.array(rows["s"])
    visible = np.array(rows["visible"])[:, None]
    rng = np.random.default_rng(0)
    noise = 0.01 * rng.standard_normal(s_true.shape)
    command = np.gradient(q_robot, dt, axis=0)
    return {
        "t": t,
        "q": np.hstack([q_robot, s_true]),
        "q_robot": q_robot,
        "s_true": s_true,
        "s_measured": np.where(visible, s_true + noise, 0.0),
        "measured": visible.copy(),
        "visible": visible,
        "occluded": np.array(rows["occluded"])[:, None],
        "los_clearance": np.array(rows["clear"])[:, None],
        "robot_clearance": np.full(steps, 0.5),
        "target": np.array(rows["target"])[:, None, :],
        "command": command,
        "phi_dot": np.hstack([command, np.gradient(s_true, dt, axis=0)]),
        "closure_error": np.full(steps, 1e-12),
        "joint_limit_violation": np.zeros(steps),
        "status": np.where(visible[:, 0], "ok", "occluded"),
        "holding": ~visible[:, 0],
        "step_time": np.full(steps, 250e-6),
        "link_sizes": np.array([size]),
    }
