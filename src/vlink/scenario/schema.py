r"""The scenario schema: one table (:data:`SCHEMA`) of every key with its type, unit, default and allowed values; it drives the validator, the reference page and the tests."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from vlink.validation import MAX_IMAGE_SIZE
from vlink.vocabulary import CHAIN_KINDS as KINDS
from vlink.vocabulary import COLLISION_MODES, COORDINATES, DEFAULT_HQP_BACKEND, ENGINES, METHODS, MOBILE_BASES, TASK_TYPES
from vlink.vocabulary import FORCE_PROFILES as PROFILES
from vlink.vocabulary import SCENARIO_SHAPE_KINDS as SHAPES
from vlink.vocabulary import TRAJECTORY_KINDS as TRAJECTORIES
from vlink.scenario.parsers import (
    FORMS,
    REQUIRED,
    Derived,
    dimension_of,
    parse_axis,
    parse_boolean,
    parse_colour,
    parse_choice,
    parse_configuration,
    parse_fov,
    parse_frame,
    parse_interval,
    parse_line_of_sight_exclude,
    parse_locked_joints,
    parse_name,
    parse_number,
    parse_output_folder,
    parse_points,
    parse_position,
    parse_position3,
    parse_robot_model,
    parse_select,
    parse_text,
    parse_times,
    parse_vector,
    parse_weights,
    parse_bounded,
    parse_magnitude,
    parse_noise,
    parse_velocity,
    parse_velocity3,
    ANGLE_LIMIT,
    ANGULAR_SPEED_LIMIT,
    DAMPING_LIMIT,
    DEFAULT_DAMPING,
    DEFAULT_DAMPING_THRESHOLD,
    GAIN_LIMIT,
    MAX_STEPS,
    MAX_STEPS_LIMIT,
    POSITION_LIMIT,
    SIGMA_RANGE,
    SIZE_LIMIT,
    SPEED_LIMIT,
    TIME_LIMIT,
)

# -- the schema: one table for the validator, the docs and the tests -------------------------


@dataclass(frozen=True)
class Key:
    """One key of the scenario schema.

    Attributes:
        section: The table it lives in: ``""`` (top level), ``"robot"``, ...,
            ``"target.estimator"``, ``"obstacles"``, ``"tasks"`` (keys of every task)
            or ``"tasks.<type>"`` (keys of one task type).
        name: The key.
        type: Its TOML type, in words.
        unit: SI unit or ``""``.
        default: A value, :data:`REQUIRED`, ``None`` (omitted: off/absent) or a
            :class:`Derived` default.
        allowed: Allowed values, in words.
        doc: What it means.
        parse: Checks and normalizes a value: ``parse(value, context)``.
        example: A valid value, used in the reference page and the tests.
        when: ``(other_key, values)``: the key applies only when ``other_key`` has one
            of ``values`` (e.g. ``("trajectory", ("circle",))``); elsewhere it is refused.
    """

    section: str
    name: str
    type: str
    unit: str
    default: Any
    allowed: str
    doc: str
    parse: Callable[[Any, dict], Any]
    example: Any
    when: tuple[str, tuple[str, ...]] | None = None

    @property
    def dotted(self) -> str:
        """The key as error messages name it (``tasks[i].gain``, ``robot.q0``)."""
        if self.section == "":
            return self.name
        if self.section == "obstacles":
            return f"obstacles[i].{self.name}"
        if self.section.startswith("tasks"):
            return f"tasks[i].{self.name}"
        return f"{self.section}.{self.name}"


def _k(section: str, name: str, type_: str, unit: str, default: Any, allowed: str, doc: str,
       parse: Callable[[Any, dict], Any], example: Any, when: tuple[str, tuple[str, ...]] | None = None) -> Key:
    return Key(section, name, type_, unit, default, allowed, doc, parse, example, when)


_GAIN = f"number in (0, {GAIN_LIMIT:g}]"
SEARCH_SPEED_LIMIT = 10.0  # [rad/s] the search direction's speed
_SIZE = f"number in (0, {SIZE_LIMIT:g}]"
_DISTANCE = f"number in [0, {SIZE_LIMIT:g}]"
_TIME = f"number in [0, {TIME_LIMIT:g}]"
_ANGLE = f"number in [-{ANGLE_LIMIT:.4g}, {ANGLE_LIMIT:.4g}] (2 pi)"


def _gain() -> Callable[[Any, dict], Any]:
    return parse_bounded(0.0, GAIN_LIMIT, low_open=True)


def _size() -> Callable[[Any, dict], Any]:
    return parse_bounded(0.0, SIZE_LIMIT, low_open=True)


def _distance() -> Callable[[Any, dict], Any]:
    return parse_bounded(0.0, SIZE_LIMIT)


def _time() -> Callable[[Any, dict], Any]:
    return parse_bounded(0.0, TIME_LIMIT)


def _angle() -> Callable[[Any, dict], Any]:
    return parse_magnitude(ANGLE_LIMIT)
_SPATIAL = ("kind", ("spatial",))
_PLANAR = ("kind", ("planar",))


def _image_height(ctx: dict) -> int:
    """The image height whose vertical field of view matches the link's, at ``camera_width``."""
    fov = ctx["fov"]
    if ctx["kind"] == "planar":
        return int(ctx["camera_width"]) * 3 // 4
    ratio = math.tan(math.radians(fov[1]) / 2.0) / math.tan(math.radians(fov[0]) / 2.0)
    return max(8, min(MAX_IMAGE_SIZE[1], int(round(ctx["camera_width"] * ratio))))


def _mid_depth(ctx: dict) -> float:
    near, far = ctx["depth_range"]
    return 0.5 * (near + far)


def _obstacle_keys() -> list[Key]:
    s = "obstacles"
    round_shapes = ("shape", ("sphere", "capsule", "cylinder"))
    long_shapes = ("shape", ("capsule", "cylinder"))
    return [
        _k(s, "shape", "string", "", REQUIRED, "sphere, box, capsule, cylinder",
           "Shape of the obstacle.", parse_choice(SHAPES), "cylinder"),
        _k(s, "radius", "float", "m", REQUIRED, _SIZE, "Radius (sphere, capsule, cylinder).",
           _size(), 0.12, round_shapes),
        _k(s, "length", "float", "m", REQUIRED, _SIZE,
           "Length along the obstacle's local z axis (capsule: of the segment between the caps).",
           _size(), 2.0, long_shapes),
        _k(s, "size", "list of 3 floats", "m", REQUIRED, f"3 numbers in (0, {SIZE_LIMIT:g}]",
           "Box edge lengths [x, y, z].",
           parse_vector(3, positive=True, limit=SIZE_LIMIT), [0.4, 0.4, 1.0], ("shape", ("box",))),
        _k(s, "position", "list of 3 floats", "m", (0.0, 0.0, 0.0), f"3 numbers in [-{POSITION_LIMIT:g}, {POSITION_LIMIT:g}]",
           "Centre in the world frame at t = 0.", parse_position3, [1.6, 0.0, 1.0]),
        _k(s, "rpy", "list of 3 floats", "rad", (0.0, 0.0, 0.0), "3 numbers of magnitude <= 2 pi",
           "Orientation as roll, pitch, yaw (a cylinder's axis is its local z: vertical by default).",
           parse_vector(3, limit=ANGLE_LIMIT), [0.0, 0.0, 0.0]),
        _k(s, "velocity", "list of 3 floats", "m/s", (0.0, 0.0, 0.0), f"3 numbers in [-{SPEED_LIMIT:g}, {SPEED_LIMIT:g}]",
           "Constant linear velocity in the world frame (moving obstacles).", parse_velocity3, [0.0, 0.0, 0.0]),
        _k(s, "appear_time", "float", "s", None, f"{_TIME}; omitted: present from the start",
           "Fault: the obstacle appears at this time; before it, it is absent for the camera and the "
           "controller alike.", _time(), 2.0),
        _k(s, "name", "string", "", Derived('"obstacle_<i>"', lambda ctx: f"obstacle_{ctx['index']}"),
           "a unique name", "Name of the obstacle (in logs and plots).", parse_name, "pillar"),
    ]


def _avoidance_keys(section: str, influence: float, safety: float) -> list[Key]:
    force = ("form", ("auto", "force"))
    return [
        _k(section, "influence", "float", "m", influence, f"number > safety, <= {SIZE_LIMIT:g}",
           "Influence distance L_i: the task acts when the distance is below it.",
           _size(), influence),
        _k(section, "safety", "float", "m", safety, _DISTANCE, "Safety distance L_s (never closer).",
           _distance(), safety),
        _k(section, "gain", "float", "1/s", 1.0, _GAIN, "Gain xi_d of the velocity damper, or G of eq. (6).",
           _gain(), 1.0),
        _k(section, "form", "string", "", "auto", "auto, damper, distance, force",
           "damper: inequality L_dot >= -gain (L - L_s) (hqp); distance: 1-D equality task "
           "along v (priority); force: eqs. (6)-(9) (paper); auto: the form of the method "
           "(paper: force, priority: distance, hqp: damper).", parse_choice(FORMS), "auto"),
        _k(section, "profile", "string", "", "gaussian", "gaussian, hyperbolic",
           "Force profile: eq. (8) gaussian F_max exp(-L^2 / 2 sigma^2), eq. (9) hyperbolic F_max / (1 + L).",
           parse_choice(PROFILES), "gaussian", force),
        _k(section, "blend", "float", "m", None, "number in [0, influence - safety]; omitted: (influence - safety) / 2",
           "Width of the smooth activation of the distance form: each row blends in from h = 0 at L = L_i to "
           "h = 1 at L = L_i - blend (C2 smooth step), so the priority law's command stays continuous as pairs "
           "come and go; 0: rows switch on at L_i.", _distance(), 0.1, ("form", ("auto", "distance"))),
        _k(section, "f_max", "float", "", 1.0, _GAIN, "F_max of eqs. (8), (9).",
           _gain(), 1.0, force),
        _k(section, "sigma", "float", "m", 0.1, f"number in [{SIGMA_RANGE[0]:g}, {SIGMA_RANGE[1]:g}]",
           "sigma of eq. (8) (below 1 mm its exponential underflows to 0 everywhere).",
           parse_bounded(*SIGMA_RANGE), 0.1, force),
    ]


def _schema() -> tuple[Key, ...]:
    keys: list[Key] = [
        _k("", "name", "string", "", Derived("the file's stem", lambda ctx: ctx["stem"]),
           "letters, digits, _ - .", "Name of the scenario (metrics, default output folder).", parse_name,
           "samm-visibility"),
        _k("", "description", "string", "", "", "any string", "One line shown by `vlink scenarios`.",
           parse_text, "Samm follows a target past a pillar."),
        _k("", "dt", "float", "s", 0.01, "number in (0, 1]", "Control period.",
           parse_number(0.0, 1.0, low_open=True), 0.01),
        _k("", "duration", "float", "s", 10.0, f"number >= dt, <= {TIME_LIMIT:g}, at most max_steps steps of dt",
           "Length of the run.", parse_bounded(0.0, TIME_LIMIT, low_open=True), 12.0),
        _k("", "max_steps", "int", "steps", MAX_STEPS, f"integer in [1, {MAX_STEPS_LIMIT}]",
           "Longest run allowed, in steps of dt: a longer duration / dt is refused unless this is raised "
           "(the log is streamed to disk, about 300 MB per million planar steps).",
           parse_bounded(1, MAX_STEPS_LIMIT, integer=True), MAX_STEPS),
        _k("", "seed", "int", "", 0, "integer in [0, 2**32 - 1]", "Seed of every random draw (noise, faults).",
           parse_bounded(0, 2**32 - 1, integer=True), 0),
        # [robot]
        _k("robot", "model", "string", "", REQUIRED, "bundled name, example-robot-data name, URDF path",
           "Robot to load (vlink.load_robot); a URDF path is relative to the scenario's folder and "
           "must stay inside it or vlink's package data, unless absolute.", parse_robot_model, "samm"),
        _k("robot", "mobile_base", "string", "", "none", "none, omni",
           "omni mounts the arm on an omnidirectional base (base_x, base_y, base_yaw).",
           parse_choice(MOBILE_BASES), "none"),
        _k("robot", "locked_joints", "list of strings or table", "rad or m", {},
           "joint names (each locked at its neutral value, moved inside its limits), or a table name = value",
           "Joints held fixed and removed from the model (a gripper's fingers, a torso lift): no task or "
           "solver moves them. q0 may list the whole robot (the joints locked by name keep its values) "
           "or only the joints that move.", parse_locked_joints, ["puma_joint6"]),
        _k("robot", "camera", "string", "", "camera", "a frame of the robot",
           "Frame where the virtual link starts (optical frame: z forward, x right, y down).",
           parse_frame, "camera"),
        _k("robot", "camera_offset", "list of 6 floats", "m, rad", None,
           f"x, y, z of magnitude <= {SIZE_LIMIT:g} m, then roll, pitch, yaw of magnitude <= 2 pi; "
           "omitted: the camera is at the frame",
           "Pose of the camera in robot.camera: the virtual link starts at a fixed frame <link>_camera at this "
           "offset (for the chain, the line of sight, the MuJoCo camera and the viewers).",
           parse_vector(6, limit=(SIZE_LIMIT,) * 3 + (ANGLE_LIMIT,) * 3), [0.0, 0.0, 0.05, 0.0, 0.0, 0.0]),
        _k("robot", "q0", "list of floats", "rad or m", Derived("the robot's neutral configuration",
           lambda ctx: tuple(float(x) for x in ctx["robot"].neutral())),
           "robot.nq numbers within the joint limits", "Initial configuration.", parse_configuration,
           [0.0, 0.15005, 0.0, 0.0, 1.22173, -3.368485, 0.0, 0.575959, -1.570796]),
        _k("robot", "collision", "string", "", "capsules", ", ".join(COLLISION_MODES),
           "The robot's collision geometry for obstacles and lines of sight: capsules (a bounding capsule per "
           "mesh, fast, larger than the link), convex (the meshes' convex hulls) or urdf (the URDF's own "
           "geometry); primitives are kept as they are in every mode.", parse_choice(COLLISION_MODES), "capsules"),
        _k("robot", "line_of_sight_exclude", "list of strings", "", (),
           "names of the robot's links or collision geometries",
           "Links a line of sight never counts as occluders, added to the camera's own body (the links that "
           "carry the camera, and those that contain or touch its origin in every pose: left out "
           "automatically; metrics.json lists them all as line_of_sight_excluded).",
           parse_line_of_sight_exclude, ["puma_link5"]),
        # [virtual_link]
        _k("virtual_link", "kind", "string", "", "spatial", "spatial, planar",
           "spatial: pan, tilt, range; planar: theta, range.", parse_choice(KINDS), "spatial"),
        _k("virtual_link", "fov", "list of 2 floats or float", "deg",
           Derived("[60.0, 45.0] (planar: 60.0)", lambda ctx: (60.0, 45.0) if ctx["kind"] == "spatial"
                   else (60.0, 60.0)),
           "[h, v] in (0, 360) x (0, 180), or one number (planar: one number)",
           "Field of view: the angle pseudo-joints' limits are +- half of it.", parse_fov, [60.0, 45.0]),
        _k("virtual_link", "depth_range", "list of 2 floats", "m", (0.3, 4.0), f"[near, far], 0 <= near < far <= {SIZE_LIMIT:g}",
           "Range in which the camera measures: the range pseudo-joint's limits.", parse_interval, [0.3, 4.0]),
        _k("virtual_link", "line_of_sight_radius", "float", "m", 0.0, _DISTANCE,
           "Radius of the line-of-sight capsule used for occlusion and clearance.", _distance(), 0.0),
        # [target]
        _k("target", "trajectory", "string", "", "static", "static, linear, circle, waypoints",
           "How the true target moves.", parse_choice(TRAJECTORIES), "linear"),
        _k("target", "start", "list of floats", "m", REQUIRED, f"2 (planar) or 3 (spatial) numbers of magnitude <= {POSITION_LIMIT:g}",
           "Position at t = 0.", parse_position, [2.6, -1.0, 1.0], ("trajectory", ("static", "linear"))),
        _k("target", "velocity", "list of floats", "m/s", REQUIRED,
           f"2 (planar) or 3 (spatial) numbers of magnitude <= {SPEED_LIMIT:g}",
           "Constant velocity.", parse_velocity, [0.0, 0.15, 0.0], ("trajectory", ("linear",))),
        _k("target", "center", "list of floats", "m", REQUIRED, f"2 (planar) or 3 (spatial) numbers of magnitude <= {POSITION_LIMIT:g}",
           "Centre of the circle.", parse_position, [2.0, 0.0, 1.0], ("trajectory", ("circle",))),
        _k("target", "radius", "float", "m", REQUIRED, _SIZE, "Radius of the circle.",
           _size(), 0.5, ("trajectory", ("circle",))),
        _k("target", "angular_velocity", "float", "rad/s", REQUIRED,
           f"number in [-{ANGULAR_SPEED_LIMIT:g}, {ANGULAR_SPEED_LIMIT:g}]",
           "Rate along the circle, counter-clockwise about axis.", parse_magnitude(ANGULAR_SPEED_LIMIT), 0.2, ("trajectory", ("circle",))),
        _k("target", "axis", "list of 3 floats", "", (0.0, 0.0, 1.0), "non-zero 3-vector (spatial only)",
           "Normal of the circle's plane (planar: the circle lies in x-y). The angle 0 is along the part "
           "of world x normal to the axis (world y if the axis is along x).", parse_axis, [0.0, 0.0, 1.0],
           ("trajectory", ("circle",))),
        _k("target", "phase", "float", "rad", 0.0, _ANGLE, "Angle on the circle at t = 0.",
           _angle(), 0.0, ("trajectory", ("circle",))),
        _k("target", "points", "list of points", "m", REQUIRED, f"at least 2 points of 2|3 numbers of magnitude <= {POSITION_LIMIT:g}",
           "Waypoints, visited in order; the target stays at the last one.", parse_points,
           [[2.6, -1.0, 1.0], [2.6, 1.0, 1.0]], ("trajectory", ("waypoints",))),
        _k("target", "speed", "float", "m/s", None, f"number in (0, {SPEED_LIMIT:g}]; give speed or times",
           "Constant speed along the waypoints (start at the first at t = 0).",
           parse_bounded(0.0, SPEED_LIMIT, low_open=True), 0.15, ("trajectory", ("waypoints",))),
        _k("target", "times", "list of floats", "s", None, f"increasing numbers in [0, {TIME_LIMIT:g}], one per point",
           "Time of each waypoint (linear in between; before the first, at the first).", parse_times,
           [0.0, 12.0], ("trajectory", ("waypoints",))),
        _k("target", "velocity_known", "bool", "", True, "true, false",
           "true: the target's velocity is fed forward (the paper's ceiling camera); false: estimated "
           "from the measurements.", parse_boolean, True),
        _k("target", "jump_time", "float", "s", None, f"{_TIME}; omitted: no jump",
           "Fault: the true target jumps by jump_offset at this time.", _time(), 5.0),
        _k("target", "jump_offset", "list of floats", "m", Derived("zeros", lambda ctx: (0.0,) * dimension_of(ctx)),
           f"2 (planar) or 3 (spatial) numbers of magnitude <= {POSITION_LIMIT:g}", "Fault: the jump's displacement.", parse_position,
           [0.0, 0.3, 0.0]),
        # [target.estimator]
        _k("target.estimator", "time_constant", "float", "s", 0.1, _TIME,
           "First-order filter on the finite-difference velocity estimate (0: unfiltered).",
           _time(), 0.1),
        _k("target.estimator", "hold_time", "float", "s", 0.5, _TIME,
           "When the target is not seen, keep going on the last estimate this long, then hold.",
           _time(), 0.5),
        _k("target.estimator", "gate", "float", "m", 0.0, f"{_DISTANCE} (0: off)",
           "Outlier gate: a measurement whose target position is farther than this from the prediction "
           "is rejected.", _distance(), 0.0),
        _k("target.estimator", "search", "bool", "", True, "true, false",
           "true: after hold_time without a measurement the robot searches (a search task turns the camera "
           "toward the prediction, then ever wider about it) until the target is seen again; false: it "
           "holds still. Adds a search task below the safety tasks unless [[tasks]] has one.",
           parse_boolean, True),
        _k("target.estimator", "search_gain", "float", "1/s", 2.0, _GAIN,
           "Gain k of the search task: how fast the camera's axis is turned onto the search direction.",
           _gain(), 2.0),
        _k("target.estimator", "search_speed", "float", "rad/s", 1.0, f"number in (0, {SEARCH_SPEED_LIMIT:g}]",
           "Angular speed of the search direction along its widening spiral (planar: sweep) about the predicted "
           "bearing; the turns are the narrower field of view p apart, so the searched cone's half-angle "
           "a widens at p search_speed / (2 pi a).", parse_bounded(0.0, SEARCH_SPEED_LIMIT, low_open=True), 1.0),
        _k("target.estimator", "search_angle", "float", "rad", math.pi / 2.0, "number in (0, pi]",
           "Widest angle of the search about the predicted bearing; the pattern then starts again from it.",
           parse_bounded(0.0, math.pi, low_open=True), 1.5),
        # [sensor]
        _k("sensor", "noise", "list of floats", "m, rad", Derived("zeros", lambda ctx: (0.0,) * dimension_of(ctx)),
           "3 (spatial: range, pan, tilt) or 2 (planar: range, theta) numbers >= 0: range <= 10 m, "
           "angles <= pi rad",
           "Standard deviations of the Gaussian measurement noise, range first. A noisy value the camera "
           "could not report is clipped to the field of view and the depth range.",
           parse_noise, [0.0, 0.0, 0.0]),
        _k("sensor", "occlusion", "bool", "", True, "true, false",
           "true: a blocked line of sight hides the target.", parse_boolean, True),
        # [sensor.faults]
        _k("sensor.faults", "dropout_probability", "float", "", 0.0, "number in [0, 1]",
           "Probability that a step's measurement is lost.", parse_number(0.0, 1.0), 0.0),
        _k("sensor.faults", "burst_probability", "float", "", 0.0, "number in [0, 1]",
           "Probability per step that a burst of burst_length lost measurements starts.",
           parse_number(0.0, 1.0), 0.0),
        _k("sensor.faults", "burst_length", "int", "steps", 10, f"integer in [1, {MAX_STEPS_LIMIT}]",
           "Length of a dropout burst.", parse_bounded(1, MAX_STEPS_LIMIT, integer=True), 10),
        _k("sensor.faults", "outlier_probability", "float", "", 0.0, "number in [0, 1]",
           "Probability that a measurement is an outlier.", parse_number(0.0, 1.0), 0.0),
        _k("sensor.faults", "outlier_magnitude", "list of floats", "m, rad",
           Derived("[0.5, 0.2, 0.2] (planar: [0.5, 0.2])", lambda ctx: (0.5,) + (0.2,) * (dimension_of(ctx) - 1)),
           "same length as noise, numbers >= 0: range <= 10 m, angles <= pi rad",
           "Standard deviations of an outlier's error, range first (clipped like the noise).",
           parse_noise, [0.5, 0.2, 0.2]),
        # [simulator]
        _k("simulator", "engine", "string", "", "kinematic", ", ".join(ENGINES),
           "kinematic: the joints follow the command exactly and the camera measures the true geometry; "
           "mujoco: MuJoCo's physics (position + velocity servos) and a rendered camera with a colour-blob "
           "detector (docs/mujoco.md).", parse_choice(ENGINES), "mujoco"),
        _k("simulator", "camera_width", "int", "px", 160, f"integer in [8, {MAX_IMAGE_SIZE[0]}]",
           "mujoco: width of each rendered camera image.", parse_number(8, MAX_IMAGE_SIZE[0], integer=True), 160),
        _k("simulator", "camera_height", "int", "px", Derived("camera_width times the field of view's aspect",
                                                               _image_height),
           f"integer in [8, {MAX_IMAGE_SIZE[1]}]",
           "mujoco: height of each rendered camera image (MuJoCo's fovy is the vertical field of view).",
           parse_number(8, MAX_IMAGE_SIZE[1], integer=True), 115),
        _k("simulator", "target_radius", "float", "m", 0.05, "number in (0, 1]",
           "mujoco: radius of the target sphere the camera sees.", parse_number(0.0, 1.0, low_open=True), 0.05),
        _k("simulator", "target_color", "list of floats", "", (0.9, 0.08, 0.08), "3 numbers in [0, 1] (RGB)",
           "mujoco: colour of the target sphere; the detector looks for it (a saturated colour no other "
           "object has).", parse_colour, [0.9, 0.08, 0.08]),
        _k("simulator", "servo_frequency", "float", "rad/s", 30.0, "number in [1, 200]",
           "mujoco: natural frequency of each joint's servo (kp = m w^2, kv = 2 zeta m w).",
           parse_number(1.0, 200.0), 30.0),
        _k("simulator", "servo_damping", "float", "", 1.0, "number in (0, 10]",
           "mujoco: damping ratio zeta of each joint's servo (1: critically damped).",
           parse_number(0.0, 10.0, low_open=True), 1.0),
        _k("simulator", "timestep", "float", "s", 0.002, "number in [0.0001, 0.01], at most dt",
           "mujoco: physics time step; each control period runs dt / timestep substeps.",
           parse_number(1e-4, 0.01), 0.002),
        # [[obstacles]]
        *_obstacle_keys(),
        # [[tasks]]: every task
        _k("tasks", "type", "string", "", REQUIRED, ", ".join(TASK_TYPES),
           "What the task does; the tables below list each type's keys.", parse_choice(TASK_TYPES), "tracking"),
        _k("tasks", "level", "int", "", Derived("previous task's level + 1 (0 for the first)",
           lambda ctx: ctx["next_level"]), "integer in [0, 1000], not below the previous task's",
           "Priority level; tasks given the same level share it. Levels are renumbered 0, 1, ...",
           parse_bounded(0, 1000, integer=True), 2),
        # tasks by type
        _k("tasks.closure", "gain", "float", "1/s", 0.0, f"number in [0, {GAIN_LIMIT:g}]",
           "Feedback on the closure error (0: none; the measurement resets the virtual joints).",
           parse_bounded(0.0, GAIN_LIMIT), 0.0),
        _k("tasks.tracking", "range_goal", "float", "m", Derived("middle of virtual_link.depth_range", _mid_depth),
           "number inside virtual_link.depth_range", "Range to hold; the angles go to 0 (target centred).",
           _size(), 1.2),
        _k("tasks.tracking", "gain", "float", "1/s", 1.0, _GAIN, "Gain of the tracking error.",
           _gain(), 1.0),
        _k("tasks.tracking", "select", "list of strings", "",
           Derived("all: [\"pan\", \"tilt\", \"range\"] (planar: [\"theta\", \"range\"])",
                   lambda ctx: COORDINATES[ctx["kind"]]),
           "names from pan, tilt, range (planar: theta, range)", "Which coordinates the task drives.",
           parse_select, ["pan", "tilt", "range"]),
        _k("tasks.relative_pose", "range", "float", "m", Derived("middle of virtual_link.depth_range", _mid_depth),
           _SIZE, "Distance from the camera to the target to keep.", _size(), 1.2),
        _k("tasks.relative_pose", "pan", "float", "rad", 0.0, f"{_ANGLE} (spatial only)",
           "Azimuth of the camera seen from the target to keep.", _angle(), 0.0, _SPATIAL),
        _k("tasks.relative_pose", "tilt", "float", "rad", 0.0, f"{_ANGLE} (spatial only)",
           "Elevation of the camera seen from the target to keep.", _angle(), 0.0, _SPATIAL),
        _k("tasks.relative_pose", "theta", "float", "rad", 0.0, f"{_ANGLE} (planar only)",
           "Angle of the camera seen from the target to keep.", _angle(), 0.0, _PLANAR),
        _k("tasks.relative_pose", "roll", "float", "rad", None, f"{_ANGLE} (spatial only); omitted: free",
           "Roll of the camera about the line of sight.", _angle(), 0.0, _SPATIAL),
        _k("tasks.relative_pose", "gain", "float", "1/s", 1.0, _GAIN, "Gain of the pose error.",
           _gain(), 1.0),
        *_avoidance_keys("tasks.visibility", 0.4, 0.1),
        *_avoidance_keys("tasks.obstacle_avoidance", 0.3, 0.05),
        _k("tasks.joint_limits", "gain", "float", "1/s", 1.0, _GAIN, "Gain of the limit damper.",
           _gain(), 1.0),
        _k("tasks.joint_limits", "margin", "float", "rad or m", 0.05, _DISTANCE,
           "Distance to a joint limit where the task starts acting.", _distance(), 0.05),
        _k("tasks.posture", "gain", "float", "1/s", 0.1, _GAIN, "Gain towards q_ref.",
           _gain(), 0.1),
        _k("tasks.posture", "q_ref", "list of floats", "rad or m", Derived("robot.q0", lambda ctx: ctx["q0"]),
           "robot.nq numbers within the joint limits", "Posture the robot's joints are drawn to.",
           parse_configuration, [0.0, 0.15005, 0.0, 0.0, 1.22173, -3.368485, 0.0, 0.575959, -1.570796]),
        _k("tasks.manipulability", "frame", "string", "", Derived("robot.camera", lambda ctx: ctx["camera"]),
           "a frame of the robot", "Frame whose manipulability is increased.", parse_frame, "camera"),
        _k("tasks.manipulability", "gain", "float", "1/s", 0.1, _GAIN, "Gain of the gradient step.",
           _gain(), 0.1),
        _k("tasks.search", "gain", "float", "1/s", 2.0, _GAIN,
           "Gain k of the search: how fast the camera's axis is turned onto the search direction.",
           _gain(), 2.0),
        _k("tasks.search", "speed", "float", "rad/s", 1.0, f"number in (0, {SEARCH_SPEED_LIMIT:g}]",
           "Angular speed of the search direction along its widening spiral (planar: sweep).",
           parse_bounded(0.0, SEARCH_SPEED_LIMIT, low_open=True), 1.0),
        _k("tasks.search", "max_angle", "float", "rad", math.pi / 2.0, "number in (0, pi]",
           "Widest angle of the search about the predicted bearing.",
           parse_bounded(0.0, math.pi, low_open=True), 1.5),
        # [solver]
        _k("solver", "method", "string", "", "hqp", "paper, priority, hqp",
           "paper: eqs. (4), (5), (12), (20) as printed; priority: recursive task priority; hqp: "
           "lexicographic QPs. The default is hqp, a run's safest choice (hard bounds keep the target in "
           "the field of view); vlink.Controller's own default is priority, the bare closed-form law.",
           parse_choice(METHODS), "hqp"),
        _k("solver", "backend", "string", "", DEFAULT_HQP_BACKEND, "daqp, proxsuite or an installed qpsolvers name",
           "Backend of hqp: daqp (DAQP's native hierarchy, its answer certified by the cascade's optimality "
           "conditions, else the ProxSuite cascade's; the fastest over a whole samm-visibility run), proxsuite "
           "(the lexicographic cascade of per-level QPs) or the cascade on any qpsolvers backend.",
           parse_name, "daqp"),
        _k("solver", "damping", "float", "", DEFAULT_DAMPING, f"number in [0, {DAMPING_LIMIT:g}]",
           "Largest damping lambda of the pseudo-inverses (J W J^T + lambda^2 I) of paper and priority; 0: "
           "none. With damping_threshold (the default) it is singular-value dependent: 0 while every kept "
           "singular value of a level is >= damping_threshold, rising to damping at a singularity, so a "
           "well-conditioned level is solved exactly and an ill-conditioned one (many close pairs pushing "
           "against each other) does not ask for huge joint rates. vlink.Controller's default is 0, the "
           "exact law.",
           parse_bounded(0.0, DAMPING_LIMIT), 0.05),
        _k("solver", "damping_threshold", "float", "", DEFAULT_DAMPING_THRESHOLD,
           f"number in [0, {DAMPING_LIMIT:g}]",
           "Singular value epsilon below which damping starts (Chiaverini 1997; in the level's units, "
           "e.g. m/s per rad/s), lambda^2 = damping^2 (1 - (sigma_min/epsilon)^2); 0: damping is constant.",
           parse_bounded(0.0, DAMPING_LIMIT), 0.1),
        _k("solver", "weights", "list of floats", "", None,
           "robot.nv or robot.nv + 2|3 numbers in [1e-06, 1e+06]; omitted: all 1",
           "Joint weights W of eq. (5) (large: the joint moves more); given for the robot's joints only, "
           "the virtual joints get 1.", parse_weights, [1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0]),
        _k("solver", "strict", "bool", "", False, "true, false",
           "true: an infeasible level raises instead of returning the least-violating command.",
           parse_boolean, False),
        # [output]
        _k("output", "plots", "bool", "", True, "true, false", "Write the PNG plots.", parse_boolean, True),
        _k("output", "animation", "bool", "", False, "true, false",
           "Write the MeshCat HTML animation (when the viewer is installed).", parse_boolean, False),
        _k("output", "folder", "string", "", Derived('"runs/<name>"', lambda ctx: f"runs/{ctx['name']}"),
           "a relative path under the working directory: no '..', no symlink leading out, at most 200 characters",
           "Run folder, relative to the working directory and confined to it (only the command line's "
           "--out may point elsewhere).", parse_output_folder,
           "runs/samm-visibility"),
    ]
    return tuple(keys)


SCHEMA: tuple[Key, ...] = _schema()
"""Every key of a scenario file, in the order of the reference page."""

SECTIONS = ("", "robot", "virtual_link", "target", "target.estimator", "sensor", "sensor.faults", "simulator",
            "obstacles", "tasks", *(f"tasks.{t}" for t in TASK_TYPES), "solver", "output")
SUBTABLES = {"target": ("estimator",), "sensor": ("faults",)}
TOP_TABLES = ("robot", "virtual_link", "target", "sensor", "simulator", "solver", "output")


def keys_of(section: str) -> tuple[Key, ...]:
    """The schema's keys of one section (``""``, ``"robot"``, ..., ``"tasks.tracking"``)."""
    return tuple(key for key in SCHEMA if key.section == section)


