"""The MuJoCo plant tracks vlink's velocity commands; closed loops through it and the rendered camera."""

from __future__ import annotations

import numpy as np
import pytest

import vlink
from vlink.mujoco import MujocoPlant, MujocoScene, RenderedCamera


class Linear:
    """A target moving at constant velocity [m/s] from ``start`` [m]."""

    def __init__(self, start, velocity):
        self.start, self.speed = np.asarray(start, float), np.asarray(velocity, float)

    def position(self, t):
        return self.start + self.speed * t

    def velocity(self, t):
        return self.speed.copy()


def test_servo_tracks_a_constant_velocity_command(samm_scene, samm_q0):
    plant = MujocoPlant(samm_scene, Linear((2.6, -1.0, 1.0), (0.0, 0.15, 0.0)))
    plant.reset(samm_q0)
    np.testing.assert_allclose(plant.configuration(), samm_q0, atol=1e-12)
    q_dot = np.array([0.05, -0.05, 0.1, 0.1, -0.1, 0.1, 0.2, -0.2, 0.2])
    errors = []
    for k in range(50):  # 0.5 s at 100 Hz
        log = plant.apply(q_dot, k * 0.01, 0.01)
        errors.append(log["servo_error"])
        assert set(log) >= {"servo_error", "physics_time"} and log["physics_time"] >= 0.0
    assert max(errors) < 5e-3  # [rad or m]: the start-up transient
    assert errors[-1] < 1e-3  # steady state: one substep of lag
    np.testing.assert_allclose(plant.configuration(), samm_q0 + 0.5 * q_dot, atol=1e-3)
    np.testing.assert_allclose(samm_scene.target_position, (2.6, -0.925, 1.0), atol=1e-12)  # moved to t + dt
    assert np.all(plant.kp > 0.0) and np.all(plant.kv > 0.0)


def test_plant_works_for_an_arm_on_an_omni_base():
    robot = vlink.load_robot("ur5", mobile_base="omni")
    with pytest.warns(UserWarning):
        scene = MujocoScene(vlink.attach_virtual_link(robot, "tool0"))
    plant = MujocoPlant(scene)
    q0 = np.array([0.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.5, 0.0])
    plant.reset(q0)
    q_dot = np.array([0.2, -0.1, 0.3, 0.1, 0.1, -0.1, 0.1, 0.1, 0.1])
    log = {}
    for k in range(30):
        log = plant.apply(q_dot, k * 0.01, 0.01)
    assert log["servo_error"] < 1e-3
    np.testing.assert_allclose(plant.configuration(), q0 + 0.3 * q_dot, atol=1e-3)


def test_bad_commands_are_typed_errors(samm_scene, samm_q0):
    plant = MujocoPlant(samm_scene)
    plant.reset(samm_q0)
    with pytest.raises(vlink.InvalidInput, match="q_dot"):
        plant.apply(np.zeros(3), 0.0, 0.01)
    with pytest.raises(vlink.InvalidInput, match="q_dot"):
        plant.apply(np.full(9, np.nan), 0.0, 0.01)
    with pytest.raises(vlink.InvalidInput, match="dt"):
        plant.apply(np.zeros(9), 0.0, 0.0)
    with pytest.raises(vlink.InvalidInput, match="omega"):
        MujocoPlant(samm_scene, omega=-1.0)
    with pytest.raises(vlink.InvalidInput, match="target"):
        MujocoPlant(samm_scene, target=(1.0, 2.0, 3.0))


def test_closed_loop_through_the_rendered_camera(samm_camera_chain, pillar_world, samm_q0):
    """vlink's controller on MuJoCo physics and rendered images: in 1 s the range closes on its goal.

    The base's URDF effort limit (500 N for ~220 kg) is MuJoCo's force limit: a fast start
    saturates it, so the gain is moderate and the servo error is bounded, not tiny."""
    chain = samm_camera_chain
    scene = MujocoScene(chain, pillar_world)
    target = Linear((2.6, -1.0, 1.0), (0.0, 0.15, 0.0))
    plant, camera = MujocoPlant(scene, target), RenderedCamera(scene, size=(160, 120))
    stack = vlink.TaskStack([vlink.TargetClosure(chain), vlink.Tracking(chain, range_goal=1.6, gain=1.0)])
    controller = vlink.Controller(chain, stack, method="priority", dt=0.02)
    plant.reset(samm_q0)
    ranges, servo = [], []
    try:
        for k in range(50):
            t = k * 0.02
            q_robot = plant.configuration()
            (measurement,) = camera.measure(q_robot, target.position(t), t)
            assert measurement.status == "ok"
            assert abs(measurement.values[2] - measurement.true_values[2]) < 0.01
            command = controller.step(chain.join(q_robot, measurement.values), t=t,
                                      target_velocities=target.velocity(t))
            servo.append(plant.apply(command.q_dot, t, 0.02)["servo_error"])
            ranges.append(measurement.true_values[2])
    finally:
        camera.close()
    assert ranges[0] == pytest.approx(2.2, abs=0.05)
    assert abs(ranges[-1] - 1.6) < 0.5 * abs(ranges[0] - 1.6)
    assert max(servo) < 0.1 and servo[-1] < max(servo)
