"""The simulated camera: measurements, noise, field of view, depth range, occlusion interface."""

from __future__ import annotations

import numpy as np
import pytest

import vlink

Q_SAMM = np.zeros(9)


def target_at(chain: vlink.Chain, pan: float, tilt: float, r: float) -> np.ndarray:
    q = np.concatenate([Q_SAMM, [pan, tilt, r]])
    return chain.target_position(q)


def test_noise_free_measurement_is_the_virtual_coordinates(samm_chain):
    camera = vlink.SimulatedCamera(samm_chain)
    target = target_at(samm_chain, 0.2, -0.1, 2.0)
    measurement = camera.measure(Q_SAMM, target)
    assert measurement.visible and measurement.status == "ok"
    assert np.allclose(measurement.values, [0.2, -0.1, 2.0], atol=1e-12)


@pytest.mark.parametrize(
    "pan, tilt, r, status",
    [
        (0.6, 0.0, 2.0, "out_of_fov"),  # 34 deg > 30 deg
        (0.0, -0.45, 2.0, "out_of_fov"),  # 25.8 deg > 22.5 deg
        (0.0, 0.0, 5.0, "out_of_range"),
        (0.0, 0.0, 0.2, "out_of_range"),
        (0.5, 0.3, 3.9, "ok"),
    ],
)
def test_field_of_view_and_range(samm_chain, pan, tilt, r, status):
    measurement = vlink.SimulatedCamera(samm_chain).measure(Q_SAMM, target_at(samm_chain, pan, tilt, r))
    assert measurement.status == status
    assert measurement.visible == (status == "ok")
    assert np.allclose(measurement.true_values, [pan, tilt, r])


def test_target_behind_the_camera_is_out_of_view(samm_chain):
    camera_pose = samm_chain.camera_pose(Q_SAMM)
    behind = camera_pose.translation - 1.5 * camera_pose.rotation[:, 2]
    assert vlink.SimulatedCamera(samm_chain).measure(Q_SAMM, behind).status == "out_of_fov"


def test_target_at_the_camera(samm_chain):
    measurement = vlink.SimulatedCamera(samm_chain).measure(Q_SAMM, samm_chain.camera_pose(Q_SAMM).translation)
    assert measurement.status == "at_camera" and measurement.values is None


def test_seeded_noise_statistics(samm_chain):
    sigma = np.array([0.02, 0.01, 0.005])  # range, pan, tilt (docs/design.md section 6 order)
    target = target_at(samm_chain, 0.1, 0.05, 2.0)
    camera = vlink.SimulatedCamera(samm_chain, noise=sigma, seed=1)
    samples = np.array([camera.measure(Q_SAMM, target).values for _ in range(4000)])
    errors = samples - np.array([0.1, 0.05, 2.0])
    std = errors.std(axis=0)
    # 4000 samples: the std estimate is within ~3.4 % (3 sigma of its sampling error).
    assert np.allclose(std, [0.01, 0.005, 0.02], rtol=0.035)
    assert np.all(np.abs(errors.mean(axis=0)) < 3 * np.array([0.01, 0.005, 0.02]) / np.sqrt(4000))
    again = vlink.SimulatedCamera(samm_chain, noise=sigma, seed=1).measure(Q_SAMM, target).values
    assert np.array_equal(again, samples[0])


def test_occlusion_stand_in_is_called_with_extended_q(samm_chain):
    calls = []

    def blocked_when_target_left(q, link):
        calls.append((q.copy(), link))
        return q[samm_chain.links[link].q_indices[0]] > 0.0  # pan > 0: pretend a wall on that side

    camera = vlink.SimulatedCamera(samm_chain, occlusion=blocked_when_target_left)
    assert camera.measure(Q_SAMM, target_at(samm_chain, 0.2, 0.0, 2.0)).status == "occluded"
    assert camera.measure(Q_SAMM, target_at(samm_chain, -0.2, 0.0, 2.0)).status == "ok"
    q, link = calls[0]
    assert link == 0 and q.shape == (samm_chain.model.nq,)
    assert np.allclose(samm_chain.target_position(q), target_at(samm_chain, 0.2, 0.0, 2.0))


def test_planar_camera(planar_chain):
    camera = vlink.SimulatedCamera(planar_chain, noise=[0.0, 0.0])
    q = np.array([0.0, 0.3, 0.2, 0.4, 1.5])
    measurement = camera.measure(q[:3], planar_chain.target_position(q))
    assert measurement.status == "ok" and np.allclose(measurement.values, [0.4, 1.5])


@pytest.mark.parametrize("noise", [[0.1, 0.1], [-0.1, 0.0, 0.0], [np.nan, 0, 0]])
def test_bad_noise(samm_chain, noise):
    with pytest.raises(vlink.InvalidInput, match="noise"):
        vlink.SimulatedCamera(samm_chain, noise=noise)


def test_bad_occlusion(samm_chain):
    with pytest.raises(vlink.InvalidInput, match="occlusion"):
        vlink.SimulatedCamera(samm_chain, occlusion=3)
