"""Fig. 2 closed through MuJoCo: physics moves Samm, the camera renders, a detector on the
pixels measures the target, and the same estimator, hold, faults, log and metrics run.

These tests render: where no GL context can be made they FAIL (RenderingUnavailable),
they never skip. The runs are shortened to 10 s (the pillar hides the target from
about 6 s to 9 s of the tracking-only run) with the default 160 px wide images.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import vlink
from vlink.mujoco import MujocoPlant, RenderedCamera

LOOP_DURATION = 10.0  # [s]


def mujoco_run(name: str, duration: float = LOOP_DURATION) -> tuple[vlink.Built, dict]:
    scenario = vlink.scenario.bundled_scenario(name).with_overrides(engine="mujoco", duration=duration)
    built = vlink.build(scenario)
    log = built.simulation.run()
    return built, log


@pytest.fixture(scope="module")
def fig2_pair():
    return {name: mujoco_run(name) for name in ("samm-tracking", "samm-visibility")}


def test_the_mujoco_engine_builds_the_plant_and_the_rendered_camera(fig2_pair):
    built, _ = fig2_pair["samm-visibility"]
    assert isinstance(built.simulation.plant, MujocoPlant)
    assert isinstance(built.simulation.sensor, RenderedCamera)
    assert isinstance(built.simulation.plant, vlink.sim.Plant) and isinstance(built.simulation.sensor, vlink.sim.Sensor)


def test_with_the_visibility_task_the_target_is_in_every_rendered_frame(fig2_pair):
    built, log = fig2_pair["samm-visibility"]
    metrics = vlink.compute_metrics(log, "samm-visibility", "hqp", range_goal=1.6)
    assert metrics["image_visible_fraction"] == 1.0
    assert metrics["partial_steps"] == 0
    assert metrics["occluded_steps"] == 0
    assert metrics["min_los_clearance"] > 0.09  # the 0.1 m safety distance, within the damper's tolerance


def test_tracking_only_loses_the_target_behind_the_pillar_for_a_stretch(fig2_pair):
    _, log = fig2_pair["samm-tracking"]
    metrics = vlink.compute_metrics(log, "samm-tracking", "hqp", range_goal=1.6)
    found = np.asarray(log["in_view"])[:, 0].astype(bool)
    assert metrics["image_visible_fraction"] < 0.9
    lost = np.flatnonzero(~found)
    assert lost.size > 100  # a stretch of a second or more, not a flicker
    t_lost = np.asarray(log["t"])[lost]
    assert 4.0 < t_lost.min() < 8.0 and t_lost.max() > 7.0  # while the pillar is between camera and target
    # the geometric truth agrees: the line of sight is blocked on the lost steps, clear on the others
    occluded = np.asarray(log["occluded"])[:, 0].astype(bool)
    status = np.asarray(log["sensor_status"])[:, 0].astype(str)
    assert np.all(occluded[status == "not_found"])
    assert not np.any(occluded[status == "ok"])


def test_the_detector_measures_what_the_geometry_says(fig2_pair):
    _, log = fig2_pair["samm-visibility"]
    metrics = vlink.compute_metrics(log, "samm-visibility", "hqp", range_goal=1.6)
    rms = metrics["detector_rms"]
    assert rms["pan"] < np.deg2rad(0.3) and rms["tilt"] < np.deg2rad(0.3) and rms["range"] < 0.01


def test_the_log_reports_the_servos_and_the_times_of_render_and_physics(fig2_pair):
    _, log = fig2_pair["samm-visibility"]
    metrics = vlink.compute_metrics(log, "samm-visibility", "hqp", range_goal=1.6)
    assert 0.0 <= metrics["servo_error"]["median"] <= metrics["servo_error"]["max"] < 0.1  # [rad or m]
    assert metrics["render_time_ms"] > 0.0 and metrics["physics_time_ms"] > 0.0
    assert np.all(np.isfinite(log["command"]))


@pytest.mark.parametrize("key, value", [
    ("engine", "bullet"),
    ("camera_width", 0),
    ("camera_width", 100_000),
    ("camera_height", 0),
    ("target_color", "red"),
    ("target_color", [2.0, 0.0, 0.0]),
    ("target_color", [1.0, 0.0]),
    ("target_radius", 0.0),
    ("target_radius", -0.05),
    ("servo_frequency", 0.0),
    ("timestep", 0.5),
])
def test_bad_simulator_keys_are_typed_errors_naming_the_key(key, value):
    text = vlink.bundled_scenarios()["samm-visibility"].read_text()
    literal = json.dumps(value)
    with pytest.raises(vlink.ScenarioError) as caught:
        vlink.loads_scenario(text + f"\n[simulator]\nengine = \"mujoco\"\n{key} = {literal}\n"
                             if key != "engine" else text + f"\n[simulator]\nengine = {literal}\n")
    assert caught.value.key == f"simulator.{key}"


def test_vlink_run_takes_the_engine_from_the_command_line(tmp_path):
    out = tmp_path / "run"
    result = subprocess.run(
        [sys.executable, "-m", "vlink.cli", "run", "samm-visibility", "--engine", "mujoco", "--duration", "0.5",
         "--out", str(out), "--json", "--no-plots", "--no-animation"],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["image_visible_fraction"] == 1.0
    assert (out / "camera.gif").stat().st_size > 0
    assert 'engine = "mujoco"' in (out / "scenario.toml").read_text()
