"""Absurd but finite values (issue 16): every physical key of a scenario has a range
(docs/scenarios.md), a value past it is a ScenarioError naming the key, and what a
sensor could not report is clipped to its limits."""

from __future__ import annotations

import numpy as np
import pytest

import vlink
from vlink.scenario import bundled_scenarios, loads_scenario
from vlink.scenario.schema import SCHEMA

PLANAR = bundled_scenarios()["planar-visibility"].read_text()
SAMM = bundled_scenarios()["samm-tracking"].read_text()
CIRCLE = PLANAR.replace('trajectory = "linear"\nstart = [2.4, -0.6]        # [m] in the x-y plane\n'
                        'velocity = [0.0, 0.1]      # [m/s]',
                        'trajectory = "circle"\ncenter = [2.0, 0.0]\nradius = 0.5\nangular_velocity = 0.2')
FORCE = PLANAR.replace('type = "visibility"', 'type = "visibility"\nform = "force"')


def _set(base: str, old: str, new: str) -> str:
    assert old in base, old
    return base.replace(old, new, 1)


# (id, scenario text, key the error must name)
CASES = [
    ("depth-range-huge", _set(PLANAR, "depth_range = [0.05, 5.0]", "depth_range = [0.0, 1e300]"),
     "virtual_link.depth_range"),
    ("target-velocity-huge", _set(PLANAR, "velocity = [0.0, 0.1]", "velocity = [0.0, 1e200]"), "target.velocity"),
    ("target-start-huge", _set(PLANAR, "start = [2.4, -0.6]", "start = [2.4, -1e30]"), "target.start"),
    ("angular-velocity-huge", _set(CIRCLE, "angular_velocity = 0.2", "angular_velocity = 1e300"),
     "target.angular_velocity"),
    ("circle-radius-huge", _set(CIRCLE, "radius = 0.5", "radius = 1e300"), "target.radius"),
    ("noise-huge", _set(PLANAR, "noise = [0.0, 0.0]", "noise = [1e10, 1e10]"), "sensor.noise"),
    ("tracking-gain-huge", _set(PLANAR, "gain = 1.0         # [1/s]\n\n[[tasks]]\ntype = \"joint_limits\"",
                                "gain = 1e300\n\n[[tasks]]\ntype = \"joint_limits\""), "tasks[3].gain"),
    ("obstacle-radius-huge", _set(PLANAR, "radius = 0.05", "radius = 1e300"), "obstacles[0].radius"),
    ("obstacle-position-huge", _set(PLANAR, "position = [1.8, 0.0, 0.0]", "position = [1e300, 0.0, 0.0]"),
     "obstacles[0].position"),
    ("obstacle-length-huge", _set(SAMM, "length = 2.0", "length = 1e300"), "obstacles[0].length"),
    ("sigma-tiny", _set(FORCE, "f_max = 3.0", "f_max = 3.0\nsigma = 1e-300"), "tasks[1].sigma"),
    ("damping-huge", _set(PLANAR, "damping = 0.03", "damping = 1e300"), "solver.damping"),
    ("name-300-characters", _set(PLANAR, 'name = "planar-visibility"', f'name = "{"a" * 300}"'), "name"),
    ("influence-huge", _set(PLANAR, "influence = 0.3", "influence = 1e300"), "tasks[1].influence"),
    ("seed-huge", _set(PLANAR, "seed = 0", "seed = 9223372036854775807"), "seed"),
    ("level-huge", _set(PLANAR, "level = 1", "level = 9223372036854775807"), "tasks[2].level"),
    ("q0-huge", _set(SAMM, "q0 = [0.0,", "q0 = [1e300,"), "robot.q0"),
    ("too-many-steps", _set(PLANAR, "dt = 0.01 ", "dt = 1e-6 ").replace("duration = 12.0", "duration = 49.0"),
     "duration"),
]


@pytest.mark.parametrize("case", CASES, ids=[case[0] for case in CASES])
def test_an_absurd_value_is_refused_naming_its_key(case, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _, text, key = case
    with pytest.raises(vlink.ScenarioError) as caught:
        loads_scenario(text, source=str(tmp_path / "absurd.toml"), base_dir=tmp_path)
    message = str(caught.value)
    assert f"'{key}'" in message, message
    assert "\n" not in message


def test_a_long_run_is_allowed_when_max_steps_is_raised(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = PLANAR.replace("duration = 12.0", "duration = 20000.0")
    with pytest.raises(vlink.ScenarioError, match="max_steps"):
        loads_scenario(text)
    scenario = loads_scenario("max_steps = 2000000\n" + text)
    assert scenario.steps == 2_000_000 and scenario.max_steps == 2_000_000


def test_every_number_key_of_the_schema_has_an_upper_bound():
    """A bound per key: 1e300 is refused by every numeric key (or the example passes
    because the key cannot take it at all)."""
    unbounded = []
    for key in SCHEMA:
        if key.type not in ("float", "int"):
            continue
        value = 10**300 if key.type == "int" else 1e300
        try:
            key.parse(value, {"kind": "planar", "depth_range": (0.05, 5.0)})
        except Exception:
            continue
        unbounded.append(key.dotted)
    assert not unbounded


@pytest.mark.parametrize("kind", ["planar", "spatial"])
def test_noise_is_clipped_to_the_field_of_view_and_the_depth_range(kind):
    robot = vlink.load_robot("planar3" if kind == "planar" else "samm")
    fov = 60.0 if kind == "planar" else (60.0, 45.0)
    chain = vlink.attach_virtual_link(robot, "camera", kind=kind, fov=fov, depth_range=(0.3, 4.0))
    link = chain.links[0]
    noise = [1e10] * link.dim
    camera = vlink.SimulatedCamera(chain, 0, noise=noise, seed=1)
    q = robot.neutral() if kind == "spatial" else np.array([0.0, 0.3, -0.3])
    seen = 0
    for k in range(50):
        target = _in_view_target(chain, q)
        m = camera.measure(q, target)
        if m.values is None:
            continue
        seen += 1
        assert np.all(m.values >= link.lower) and np.all(m.values <= link.upper)
    assert seen > 0


def _in_view_target(chain, q):
    """A point 1 m along the camera's optical axis (planar: x) from the camera."""
    import pinocchio as pin

    model = chain.robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    frame = data.oMf[model.getFrameId("camera")]
    axis = frame.rotation[:, 0] if chain.links[0].dim == 2 else frame.rotation[:, 2]
    point = frame.translation + axis * 1.0
    return point[:2] if chain.links[0].dim == 2 else point
