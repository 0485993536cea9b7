"""Bad input anywhere (issue 10, item 3): one table of cases. Each raises a typed
error (a vlink.VlinkError subclass) whose message names the file, key or value at
fault and what is allowed."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import vlink
from vlink.geometry.appearing import AppearingDistances
from vlink.sim.faults import SensorFaults
from vlink.scenario import bundled_scenarios, loads_scenario

NAN, INF = math.nan, math.inf
GOOD = bundled_scenarios()["planar-tracking"].read_text()
SAMM = bundled_scenarios()["samm-tracking"].read_text()


def _scenario(text: str, tmp: Path | None = None):
    return lambda tmp_path: loads_scenario(text, source=str(tmp_path / "bad.toml"), base_dir=tmp_path)


def _edit(old: str, new: str, base: str = GOOD):
    assert old in base, old
    return _scenario(base.replace(old, new, 1))


def _file(content: bytes | str, name: str = "bad.toml"):
    def call(tmp_path):
        path = tmp_path / name
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        return vlink.load_scenario(path)

    return call


URDF_BROKEN = "<robot name='x'><link name='a'></robot"
URDF_MESH = """<robot name="m"><link name="base"><visual><geometry>
<mesh filename="missing_mesh.stl"/></geometry></visual></link></robot>"""


def _urdf(text: str):
    def call(tmp_path):
        path = tmp_path / "robot.urdf"
        path.write_text(text)
        return vlink.load_robot(str(path))

    return call


def _planar():
    robot = vlink.load_robot("planar3")
    return robot, vlink.attach_virtual_link(robot, "camera", kind="planar", fov=120.0, depth_range=(0.05, 5.0))


def _controller():
    robot, chain = _planar()
    stack = vlink.TaskStack([[vlink.TargetClosure(chain)], [vlink.Tracking(chain, range_goal=1.0)]])
    q = chain.configuration([0.0, 0.3, -0.3], [2.0, 0.0])
    return chain, vlink.Controller(chain, stack, method="priority"), q


def _with(make):
    """Build what the case needs at call time (the table stays cheap to collect)."""
    return lambda tmp_path: make()


def _simulation(**changes):
    def call(tmp_path):
        chain, controller, _ = _controller()
        trajectory = vlink.target_trajectory(vlink.loads_scenario(GOOD).target)
        options = dict(q0=[0.0, 0.3, -0.3], dt=0.01, duration=1.0)
        options.update(changes)
        return vlink.Simulation(chain, controller, trajectory, **options)

    return call


# (id, call(tmp_path), error type, words the message must hold)
CASES = [
    # -- scenario files -------------------------------------------------------------------
    ("toml-malformed", _scenario("dt = = 0.01\n"), vlink.ScenarioError, ["bad.toml", "valid TOML"]),
    ("toml-unclosed-table", _scenario("[robot\nmodel = 'planar3'\n"), vlink.ScenarioError, ["valid TOML"]),
    ("toml-not-utf8", _file(b"name = '\xff\xfe'\n"), vlink.ScenarioError, ["bad.toml", "UTF-8"]),
    ("toml-missing-file", lambda tmp_path: vlink.load_scenario(tmp_path / "nowhere.toml"), vlink.ScenarioError,
     ["nowhere.toml", "existing"]),
    ("dt-wrong-type", _edit("dt = 0.01", 'dt = "fast"'), vlink.ScenarioError, ["'dt'", "fast", "number"]),
    ("dt-out-of-range", _edit("dt = 0.01", "dt = 2.0"), vlink.ScenarioError, ["'dt'", "2.0", "<= 1"]),
    ("dt-nan", _edit("dt = 0.01", "dt = nan"), vlink.ScenarioError, ["'dt'", "nan", "finite"]),
    ("duration-inf", _edit("duration = 12.0", "duration = inf"), vlink.ScenarioError, ["'duration'", "inf"]),
    ("seed-negative", _edit("seed = 0", "seed = -1"), vlink.ScenarioError, ["'seed'", "-1", ">= 0"]),
    ("seed-float", _edit("seed = 0", "seed = 1.5"), vlink.ScenarioError, ["'seed'", "integer"]),
    ("unknown-top-key", _edit("seed = 0", "seed = 0\ncolour = 'red'"), vlink.ScenarioError,
     ["'colour'", "known key"]),
    ("unknown-robot-key", _edit('camera = "camera"', 'camera = "camera"\nwheels = 4'), vlink.ScenarioError,
     ["robot.wheels", "robot takes"]),
    ("unknown-fault-key", _edit("[sensor]", "[sensor.faults]\nflicker = 0.1\n[sensor]"), vlink.ScenarioError,
     ["sensor.faults.flicker", "dropout_probability"]),
    ("robot-unknown-name", _edit('model = "planar3"', 'model = "r2d2"'), vlink.ScenarioError,
     ["robot.model", "r2d2", "bundled robot"]),
    ("robot-missing-urdf", _edit('model = "planar3"', 'model = "missing.urdf"'), vlink.ScenarioError,
     ["robot.model", "missing.urdf", "existing URDF"]),
    ("robot-urdf-outside", _edit('model = "planar3"', 'model = "../../etc/robot.urdf"'), vlink.ScenarioError,
     ["robot.model", "inside the scenario's folder"]),
    ("camera-frame-missing", _edit('camera = "camera"', 'camera = "eye"'), vlink.ScenarioError,
     ["robot.camera", "eye", "camera"]),
    ("q0-wrong-length", _edit("q0 = [0.0, 0.3, -0.3]", "q0 = [0.0, 0.3]"), vlink.ScenarioError,
     ["robot.q0", "3"]),
    ("q0-outside-limits", _edit("q0 = [0.0, 0.3, -0.3]", "q0 = [0.0, 9.0, -0.3]"), vlink.ScenarioError,
     ["robot.q0", "joint limits"]),
    ("q0-string", _edit("q0 = [0.0, 0.3, -0.3]", 'q0 = [0.0, "a", -0.3]'), vlink.ScenarioError, ["robot.q0"]),
    ("fov-too-wide", _edit("fov = [60.0, 45.0]", "fov = [60.0, 200.0]", SAMM), vlink.ScenarioError,
     ["virtual_link.fov", "200", "(0, 180)"]),
    ("depth-reversed", _edit("depth_range = [0.05, 5.0]", "depth_range = [5.0, 0.05]"), vlink.ScenarioError,
     ["virtual_link.depth_range", "near < far"]),
    ("target-start-inf", _edit("start = [2.4, -0.6]", "start = [2.4, inf]"), vlink.ScenarioError,
     ["target.start", "finite"]),
    ("target-start-3d-on-planar", _edit("start = [2.4, -0.6]", "start = [2.4, -0.6, 1.0]"), vlink.ScenarioError,
     ["target.start", "(x, y) planar"]),
    ("method-unknown", _edit('method = "hqp"', 'method = "magic"'), vlink.ScenarioError,
     ["solver.method", "magic", "'priority'"]),
    ("task-unknown", _edit('type = "joint_limits"', 'type = "dance"'), vlink.ScenarioError,
     ["tasks[2].type", "dance", "closure"]),
    ("task-gain-negative", _edit("gain = 1.0         # [1/s]", "gain = -1.0"), vlink.ScenarioError,
     ["tasks[1].gain", "-1.0", "> 0"]),
    ("range-goal-outside", _edit("range_goal = 1.2", "range_goal = 9.0"), vlink.ScenarioError,
     ["tasks[1].range_goal", "9.0", "depth_range"]),
    ("dropout-over-one", _edit("[sensor]", "[sensor.faults]\ndropout_probability = 1.5\n[sensor]"),
     vlink.ScenarioError, ["sensor.faults.dropout_probability", "1.5", "<= 1"]),
    ("burst-length-zero", _edit("[sensor]", "[sensor.faults]\nburst_length = 0\n[sensor]"), vlink.ScenarioError,
     ["sensor.faults.burst_length", ">= 1"]),
    ("appear-time-negative", _edit("radius = 0.05", "radius = 0.05\nappear_time = -1.0"), vlink.ScenarioError,
     ["obstacles[0].appear_time", "-1.0", ">= 0"]),
    ("obstacle-radius-negative", _edit("radius = 0.05", "radius = -0.05"), vlink.ScenarioError,
     ["obstacles[0].radius", "> 0"]),
    ("obstacle-shape-unknown", _edit('shape = "sphere"', 'shape = "torus"'), vlink.ScenarioError,
     ["obstacles[0].shape", "torus", "cylinder"]),
    ("gate-negative", _edit("search = false", "search = false\ngate = -0.1"),  # in [target.estimator]
     vlink.ScenarioError, ["target.estimator.gate", ">= 0"]),
    # -- robots and URDFs -------------------------------------------------------------------
    ("robot-not-found", lambda tmp_path: vlink.load_robot("r2d2"), vlink.RobotNotFound, ["r2d2", "planar3"]),
    ("urdf-does-not-parse", _urdf(URDF_BROKEN), vlink.ModelFileError, ["robot.urdf"]),
    ("urdf-mesh-missing", _urdf(URDF_MESH), vlink.ModelFileError, ["missing_mesh.stl"]),
    ("urdf-no-such-file", lambda tmp_path: vlink.load_robot(str(tmp_path / "none.urdf")), vlink.ModelFileError,
     ["none.urdf", "no such file"]),
    ("mobile-base-unknown", lambda tmp_path: vlink.load_robot("planar3", mobile_base="tank"), vlink.InvalidInput,
     ["mobile_base", "tank", "omni"]),
    # -- the virtual link ------------------------------------------------------------------------
    ("frame-missing", _with(lambda: vlink.attach_virtual_link(vlink.load_robot("planar3"), "eye", kind="planar")),
     vlink.FrameNotFound, ["eye", "camera"]),
    ("kind-unknown", _with(lambda: vlink.attach_virtual_link(vlink.load_robot("planar3"), "camera", kind="cubic")),
     vlink.InvalidInput, ["cubic", "planar"]),
    ("fov-nan", _with(lambda: vlink.attach_virtual_link(vlink.load_robot("samm"), "camera", fov=(NAN, 45.0))),
     vlink.InvalidInput, ["fov", "nan"]),
    ("depth-range-inf", _with(lambda: vlink.attach_virtual_link(vlink.load_robot("samm"), "camera",
                                                                depth_range=(0.3, INF))),
     vlink.InvalidInput, ["depth_range", "inf"]),
    ("configuration-q-nan", _with(lambda: _planar()[1].configuration([0.0, NAN, 0.0], [2.0, 0.0])),
     vlink.InvalidInput, ["nan", "finite"]),
    ("configuration-target-inf", _with(lambda: _planar()[1].configuration([0.0, 0.3, -0.3], [INF, 0.0])),
     vlink.InvalidInput, ["inf", "finite"]),
    ("configuration-q-short", _with(lambda: _planar()[1].configuration([0.0, 0.3], [2.0, 0.0])),
     vlink.InvalidInput, ["length 3"]),
    ("target-position-nan", _with(lambda: _planar()[1].target_position(np.full(5, NAN))),
     vlink.InvalidInput, ["finite"]),
    # -- the camera ----------------------------------------------------------------------------
    ("camera-noise-nan", _with(lambda: vlink.SimulatedCamera(_planar()[1], noise=[NAN, 0.0])),
     vlink.InvalidInput, ["noise", "finite"]),
    ("camera-noise-negative", _with(lambda: vlink.SimulatedCamera(_planar()[1], noise=[-0.1, 0.0])),
     vlink.InvalidInput, ["noise", "-0.1", ">= 0"]),
    ("camera-target-nan", _with(lambda: vlink.SimulatedCamera(_planar()[1]).measure([0.0, 0.3, -0.3], [NAN, 0.0])),
     vlink.InvalidInput, ["finite"]),
    ("camera-link-unknown", _with(lambda: vlink.SimulatedCamera(_planar()[1], link="left")), vlink.NameNotFound,
     ["left"]),
    # -- obstacles -------------------------------------------------------------------------------
    ("sphere-radius-nan", lambda tmp_path: vlink.Sphere(NAN), vlink.InvalidInput, ["radius", "nan"]),
    ("box-size-inf", lambda tmp_path: vlink.Box((1.0, INF, 1.0)), vlink.InvalidInput, ["inf"]),
    ("cylinder-position-nan", lambda tmp_path: vlink.Cylinder(0.1, 1.0, position=(0.0, NAN, 0.0)),
     vlink.InvalidInput, ["position", "finite"]),
    ("capsule-velocity-inf", lambda tmp_path: vlink.Capsule(0.1, 1.0, velocity=(INF, 0.0, 0.0)),
     vlink.InvalidInput, ["velocity", "finite"]),
    ("world-not-obstacles", lambda tmp_path: vlink.World(["pillar"]), vlink.InvalidInput, ["pillar"]),
    ("world-data-unknown-key", lambda tmp_path: vlink.World.from_data([{"shape": "sphere", "radius": 0.1,
                                                                       "colour": "red"}]),
     vlink.InvalidInput, ["colour", "radius"]),
    ("distance-influence-nan", _with(lambda: vlink.DistanceQuery(_planar()[1], None, influence=NAN)),
     vlink.InvalidInput, ["influence", "nan"]),
    ("appearing-times-wrong-length", _with(lambda: AppearingDistances(_planar()[1], [vlink.Sphere(0.1)], [1.0, 2.0])),
     vlink.InvalidInput, ["appear_times", "one time"]),
    ("appearing-time-nan", _with(lambda: AppearingDistances(_planar()[1], [vlink.Sphere(0.1)], [NAN])),
     vlink.InvalidInput, ["appear_times[0]", "nan"]),
    # -- tasks ------------------------------------------------------------------------------------
    ("tracking-gain-nan", _with(lambda: vlink.Tracking(_planar()[1], range_goal=1.0, gain=NAN)),
     vlink.InvalidInput, ["gain", "nan"]),
    ("tracking-goal-inf", _with(lambda: vlink.Tracking(_planar()[1], range_goal=INF)),
     vlink.InvalidInput, ["range_goal", "inf"]),
    ("closure-velocity-nan", _with(lambda: vlink.TargetClosure(_planar()[1]).set_target_velocity([NAN, 0.0])),
     vlink.InvalidInput, ["finite"]),
    ("posture-q-ref-inf", _with(lambda: vlink.Posture(_planar()[1], q_ref=[0.0, INF, 0.0])),
     vlink.InvalidInput, ["finite"]),
    # -- the solver core --------------------------------------------------------------------------
    ("level-nan", lambda tmp_path: vlink.Level(A=[[1.0, NAN]], b=[0.0]), vlink.InvalidInput, ["Level.A", "NaN"]),
    ("level-b-inf", lambda tmp_path: vlink.Level(A=[[1.0, 0.0]], b=[INF]), vlink.InvalidInput, ["Level.b", "inf"]),
    ("solve-bounds-nan", lambda tmp_path: vlink.solve_levels([vlink.Level(A=np.eye(2), b=np.ones(2))],
                                                             bounds=(np.array([NAN, 0.0]), np.ones(2))),
     vlink.InvalidInput, ["bounds", "nan"]),
    ("solve-method-unknown", lambda tmp_path: vlink.solve_levels([vlink.Level(A=np.eye(2), b=np.ones(2))],
                                                                 method="magic"),
     vlink.InvalidInput, ["magic", "'hqp'"]),
    ("priority-with-inequality", lambda tmp_path: vlink.solve_levels([vlink.Level(C=np.eye(2), d=np.ones(2))],
                                                                     method="priority"),
     vlink.InvalidInput, ["hqp"]),
    ("solve-backend-unknown", lambda tmp_path: vlink.solve_levels([vlink.Level(A=np.eye(2), b=np.ones(2))],
                                                                  backend="gurobi-9"),
     vlink.BackendNotFound, ["gurobi-9", "proxsuite"]),
    # -- the controller ---------------------------------------------------------------------------
    ("controller-q-nan", _with(lambda: (lambda c: c[1].step(np.full(5, NAN)))(_controller())),
     vlink.InvalidInput, ["finite"]),
    ("controller-velocity-nan", _with(lambda: (lambda c: c[1].step(c[2], 0.0, [NAN, 0.0]))(_controller())),
     vlink.InvalidInput, ["finite"]),
    ("controller-t-inf", _with(lambda: (lambda c: c[1].step(c[2], INF))(_controller())),
     vlink.InvalidInput, ["t", "inf"]),
    ("controller-dt-zero", _with(lambda: (lambda c: vlink.Controller(c[0], c[1].stack, dt=0.0))(_controller())),
     vlink.InvalidInput, ["dt", "> 0"]),
    ("controller-method-unknown", _with(lambda: (lambda c: vlink.Controller(c[0], c[1].stack, method="magic"))(
        _controller())),
     vlink.InvalidInput, ["method", "magic"]),
    # -- the simulation -----------------------------------------------------------------------------
    ("simulation-dt-nan", _simulation(dt=NAN), vlink.InvalidInput, ["dt", "nan"]),
    ("simulation-duration-inf", _simulation(duration=INF), vlink.InvalidInput, ["duration", "inf"]),
    ("simulation-q0-nan", _simulation(q0=[0.0, NAN, 0.0]), vlink.InvalidInput, ["finite"]),
    ("simulation-hold-negative", _simulation(hold_time=-1.0), vlink.InvalidInput, ["hold_time", ">= 0"]),
    ("simulation-gate-nan", _simulation(gate=NAN), vlink.InvalidInput, ["gate", "nan"]),
    ("simulation-faults-not-callable", _simulation(faults="often"), vlink.InvalidInput, ["faults", "callable"]),
    ("simulation-appear-times-no-world", _simulation(appear_times=[1.0]), vlink.InvalidInput,
     ["appear_times", "per obstacle"]),
    ("faults-probability", _with(lambda: SensorFaults(_planar()[1], dropout_probability=2.0)), vlink.InvalidInput,
     ["dropout_probability", "[0, 1]"]),
    ("faults-burst-length", _with(lambda: SensorFaults(_planar()[1], burst_length=0)), vlink.InvalidInput,
     ["burst_length", ">= 1"]),
    ("faults-magnitude-nan", _with(lambda: SensorFaults(_planar()[1], outlier_magnitude=[NAN, 0.1])),
     vlink.InvalidInput, ["outlier_magnitude", "finite"]),
]


def test_the_table_is_large_enough():
    assert len(CASES) >= 40
    assert len({case[0] for case in CASES}) == len(CASES)


@pytest.mark.parametrize("call, error, words", [case[1:] for case in CASES], ids=[case[0] for case in CASES])
def test_bad_input_is_a_typed_error_that_says_what_is_allowed(tmp_path, call, error, words):
    with pytest.raises(vlink.VlinkError) as caught:
        call(tmp_path)
    assert isinstance(caught.value, error), f"{type(caught.value).__name__}: {caught.value}"
    message = str(caught.value)
    for word in words:
        assert word in message, f"{word!r} not in {message!r}"
