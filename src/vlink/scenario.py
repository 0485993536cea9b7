r"""Scenario files: TOML in, a validated tree of frozen dataclasses out.

A scenario file (DESIGN.md section 6) names the robot, the virtual link, the
target's motion, the sensor, the obstacles, the stack of tasks in priority order,
the solver and the outputs of a run. It is read with :mod:`tomllib` only (the
loader never executes anything: no ``eval``, no pickle) and checked against
:data:`SCHEMA`, the one table of every key with its type, unit, default and allowed
values. The same table prints the reference page ``docs/scenarios.md``
(:func:`reference_markdown`), so the page and the validator cannot drift (a test
compares them).

Every problem is a :class:`vlink.ScenarioError` naming the file, the dotted key
(``tasks[2].gain``, ``obstacles[0].radius``; indices count from 0), the value and
what is allowed. Unknown keys are errors too, as is a key that does not apply
(``radius`` on a box, ``velocity`` on a circle trajectory).

Paths in a scenario (a URDF given as ``robot.model``) resolve relative to the
scenario's folder and must stay inside it or inside vlink's package data, unless
they are absolute.

Example:
    >>> import vlink.scenario as vs
    >>> scenario = vs.load_scenario(vs.bundled_scenarios()["samm-visibility"])
    >>> short = scenario.with_overrides(method="priority", duration=0.5)
    >>> trajectory = vs.target_trajectory(short.target)
    >>> trajectory.position(0.0)
"""

from __future__ import annotations

import functools
import math
import re
import sys
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from .exceptions import ScenarioError, VlinkError

PACKAGE_DIR = Path(__file__).resolve().parent
SCENARIO_DIR = PACKAGE_DIR / "scenarios"

METHODS = ("paper", "priority", "hqp")
MOBILE_BASES = ("none", "omni")
KINDS = ("spatial", "planar")
TRAJECTORIES = ("static", "linear", "circle", "waypoints")
SHAPES = ("sphere", "box", "capsule", "cylinder")
TASK_TYPES = (
    "closure",
    "tracking",
    "relative_pose",
    "visibility",
    "obstacle_avoidance",
    "joint_limits",
    "posture",
    "manipulability",
)
# "auto" picks the form each method can use: paper -> force (eqs. 6-9),
# priority -> distance (a 1-D equality task along v), hqp -> damper (inequality).
FORMS = ("auto", "damper", "distance", "force")
FORM_FOR_METHOD = {"paper": "force", "priority": "distance", "hqp": "damper"}
PROFILES = ("gaussian", "hyperbolic")
COORDINATES = {"spatial": ("pan", "tilt", "range"), "planar": ("theta", "range")}

# Longest run a scenario may ask for, in control steps (the soak runs 200,000).
MAX_STEPS = 50_000_000
# q0 may exceed a joint limit by this much (round-off in hand-written values).
LIMIT_TOLERANCE = 1e-6
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


class _Missing:
    def __repr__(self) -> str:
        return "<missing>"


MISSING: Any = _Missing()


class _Required:
    def __repr__(self) -> str:
        return "required"


REQUIRED: Any = _Required()


@dataclass(frozen=True)
class Derived:
    """A default computed from other keys (``text`` is what the reference page shows)."""

    text: str
    compute: Callable[[dict[str, Any]], Any]


class _Bad(Exception):
    """Raised by a parser; turned into a ScenarioError with the file and the key."""

    def __init__(self, allowed: str, value: Any = MISSING) -> None:
        super().__init__(allowed)
        self.allowed = allowed
        self.value = value


# -- parsers: (value, context) -> normalized value, or raise _Bad(allowed) -------------------


def _number(low: float | None = None, high: float | None = None, *, low_open: bool = False,
            high_open: bool = False, integer: bool = False) -> Callable[[Any, dict], Any]:
    words = []
    if low is not None:
        words.append(f"{'>' if low_open else '>='} {low:g}")
    if high is not None:
        words.append(f"{'<' if high_open else '<='} {high:g}")
    kind = "an integer" if integer else "a number"
    allowed = kind + (" " + " and ".join(words) if words else "")

    def parse(value: Any, ctx: dict) -> Any:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _Bad(allowed)
        if integer and not isinstance(value, int):
            raise _Bad(allowed)
        if not math.isfinite(value):
            raise _Bad(allowed + " (finite)")
        if low is not None and (value <= low if low_open else value < low):
            raise _Bad(allowed)
        if high is not None and (value >= high if high_open else value > high):
            raise _Bad(allowed)
        return int(value) if integer else float(value)

    return parse


def _boolean(value: Any, ctx: dict) -> bool:
    if not isinstance(value, bool):
        raise _Bad("true or false")
    return value


def _choice(options: Sequence[str] | Callable[[dict], Sequence[str]]) -> Callable[[Any, dict], str]:
    def parse(value: Any, ctx: dict) -> str:
        allowed = options(ctx) if callable(options) else options
        if not isinstance(value, str) or value not in allowed:
            raise _Bad("one of " + ", ".join(repr(a) for a in allowed))
        return value

    return parse


def _text(value: Any, ctx: dict) -> str:
    if not isinstance(value, str):
        raise _Bad("a string")
    return value


def _name(value: Any, ctx: dict) -> str:
    if not isinstance(value, str) or not NAME_PATTERN.match(value):
        raise _Bad("a name of letters, digits, '_', '-', '.' (it names the output folder)")
    return value


def _vector(length: int | Callable[[dict], int] | None = None, *, nonnegative: bool = False,
            positive: bool = False, what: str = "numbers") -> Callable[[Any, dict], tuple[float, ...]]:
    def parse(value: Any, ctx: dict) -> tuple[float, ...]:
        size = length(ctx) if callable(length) else length
        sign = " > 0" if positive else " >= 0" if nonnegative else ""
        allowed = f"a list of {size if size is not None else ''} {what}{sign}".replace("  ", " ")
        if not isinstance(value, list) or (size is not None and len(value) != size):
            raise _Bad(allowed)
        out = []
        for item in value:
            if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(item):
                raise _Bad(allowed + " (finite)")
            if (positive and item <= 0) or (nonnegative and item < 0):
                raise _Bad(allowed)
            out.append(float(item))
        return tuple(out)

    return parse


def _dim(ctx: dict) -> int:
    return 2 if ctx["kind"] == "planar" else 3


def _position(value: Any, ctx: dict) -> tuple[float, ...]:
    return _vector(_dim, what="coordinates [m] (x, y) planar, (x, y, z) spatial")(value, ctx)


def _position3(value: Any, ctx: dict) -> tuple[float, ...]:
    return _vector(3, what="coordinates (x, y, z)")(value, ctx)


def _points(value: Any, ctx: dict) -> tuple[tuple[float, ...], ...]:
    allowed = f"a list of at least 2 points, each a list of {_dim(ctx)} coordinates [m]"
    if not isinstance(value, list) or len(value) < 2:
        raise _Bad(allowed)
    try:
        return tuple(_position(point, ctx) for point in value)
    except _Bad:
        raise _Bad(allowed) from None


def _times(value: Any, ctx: dict) -> tuple[float, ...]:
    times = _vector(None, nonnegative=True, what="times [s]")(value, ctx)
    if len(times) < 2 or any(b <= a for a, b in zip(times, times[1:])):
        raise _Bad("a list of at least 2 strictly increasing times >= 0 [s], one per point")
    return times


def _fov(value: Any, ctx: dict) -> tuple[float, float]:
    allowed = ("one angle in (0, 360) [deg]" if ctx["kind"] == "planar"
               else "[horizontal, vertical] in (0, 360) x (0, 180) [deg], or one angle for both")
    if isinstance(value, list):
        if ctx["kind"] == "planar" or len(value) != 2:
            raise _Bad(allowed)
        pair = _vector(2)(value, ctx)
    else:
        one = _number()(value, ctx) if not isinstance(value, bool) and isinstance(value, (int, float)) else None
        if one is None:
            raise _Bad(allowed)
        pair = (one, one)
    if not (0.0 < pair[0] < 360.0 and 0.0 < pair[1] < 180.0):
        raise _Bad(allowed)
    return pair


def _interval(value: Any, ctx: dict) -> tuple[float, float]:
    pair = _vector(2, nonnegative=True)(value, ctx)
    if not pair[0] < pair[1]:
        raise _Bad("[near, far] with 0 <= near < far [m]")
    return pair


def _axis(value: Any, ctx: dict) -> tuple[float, ...]:
    axis = _vector(3)(value, ctx)
    if math.hypot(*axis) < 1e-9:
        raise _Bad("a non-zero vector (x, y, z)")
    return axis


def _robot_model(value: Any, ctx: dict) -> str:
    """A bundled or example-robot-data name, or a URDF path (see the module docstring)."""
    from .robot import bundled_robot_names, example_robot_data_names

    if not isinstance(value, str) or not value:
        raise _Bad("a robot name or a URDF path")
    if not (value.lower().endswith((".urdf", ".xml")) or "/" in value or "\\" in value):
        names = bundled_robot_names() + example_robot_data_names()
        if value not in names:
            raise _Bad("a bundled robot (" + ", ".join(bundled_robot_names())
                       + "), an example-robot-data name, or a URDF path")
        return value
    path = Path(value)
    if path.is_absolute():
        resolved = path.resolve()
    else:
        base = Path(ctx["base_dir"]).resolve()
        roots = (base, PACKAGE_DIR)
        candidates = [(root / path).resolve() for root in roots]
        inside = [c for c, root in zip(candidates, roots) if c.is_relative_to(root)]
        escaping = [c for c, root in zip(candidates, roots) if not c.is_relative_to(root) and c.is_file()]
        if not inside or (escaping and not any(c.is_file() for c in inside)):  # "..", or a link leading out
            raise _Bad("a URDF path inside the scenario's folder or vlink's package data, or an absolute path")
        resolved = next((c for c in inside if c.is_file()), inside[0])
    if not resolved.is_file():
        raise _Bad(f"an existing URDF file (no file at {str(resolved)!r})")
    return str(resolved)


def _robot(ctx: dict) -> Any:
    return ctx["robot"]


def _frame(value: Any, ctx: dict) -> str:
    frames = sorted(_robot(ctx).frames)
    if not isinstance(value, str) or value not in frames:
        shown = ", ".join(frames[:40]) + (", ..." if len(frames) > 40 else "")
        raise _Bad(f"a frame of robot {_robot(ctx).name!r}: {shown}")
    return value


def _configuration(value: Any, ctx: dict) -> tuple[float, ...]:
    robot = _robot(ctx)
    q = _vector(robot.nq, what="joint values [rad or m]")(value, ctx)
    lower, upper = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    for i, (low, x, high) in enumerate(zip(lower, q, upper)):
        if x < low - LIMIT_TOLERANCE or x > high + LIMIT_TOLERANCE:
            name = robot.model.names[int(np.searchsorted(robot.model.idx_qs, i, side="right")) - 1]
            raise _Bad(f"values within the joint limits (entry {i} ({name}) must be in [{low:g}, {high:g}])")
    return q


def _weights(value: Any, ctx: dict) -> tuple[float, ...]:
    robot_nv, virtual = _robot(ctx).nv, _dim(ctx)
    allowed = f"{robot_nv} (robot) or {robot_nv + virtual} (robot + virtual joints) numbers > 0"
    if not isinstance(value, list) or len(value) not in (robot_nv, robot_nv + virtual):
        raise _Bad(allowed)
    weights = _vector(None, positive=True)(value, ctx)
    return weights + (1.0,) * (robot_nv + virtual - len(weights))


def _select(value: Any, ctx: dict) -> tuple[str, ...]:
    names = COORDINATES[ctx["kind"]]
    allowed = "a non-empty list of distinct names from " + ", ".join(repr(n) for n in names)
    if not isinstance(value, list) or not value or len(set(map(str, value))) != len(value):
        raise _Bad(allowed)
    if any(not isinstance(item, str) or item not in names for item in value):
        raise _Bad(allowed)
    return tuple(n for n in names if n in value)  # the coordinates' order


def _output_folder(value: Any, ctx: dict) -> str:
    if not isinstance(value, str) or not value or ".." in Path(value).parts:
        raise _Bad("a folder path without '..' (relative paths are taken from the working directory)")
    return value


def _noise_length(ctx: dict) -> int:
    return _dim(ctx)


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


_GAIN = "number > 0"
_SPATIAL = ("kind", ("spatial",))
_PLANAR = ("kind", ("planar",))


def _mid_depth(ctx: dict) -> float:
    near, far = ctx["depth_range"]
    return 0.5 * (near + far)


def _obstacle_keys() -> list[Key]:
    s = "obstacles"
    round_shapes = ("shape", ("sphere", "capsule", "cylinder"))
    long_shapes = ("shape", ("capsule", "cylinder"))
    return [
        _k(s, "shape", "string", "", REQUIRED, "sphere, box, capsule, cylinder",
           "Shape of the obstacle.", _choice(SHAPES), "cylinder"),
        _k(s, "radius", "float", "m", REQUIRED, "number > 0", "Radius (sphere, capsule, cylinder).",
           _number(0.0, low_open=True), 0.12, round_shapes),
        _k(s, "length", "float", "m", REQUIRED, "number > 0",
           "Length along the obstacle's local z axis (capsule: of the segment between the caps).",
           _number(0.0, low_open=True), 2.0, long_shapes),
        _k(s, "size", "list of 3 floats", "m", REQUIRED, "3 numbers > 0", "Box edge lengths [x, y, z].",
           _vector(3, positive=True), [0.4, 0.4, 1.0], ("shape", ("box",))),
        _k(s, "position", "list of 3 floats", "m", (0.0, 0.0, 0.0), "3 numbers",
           "Centre in the world frame at t = 0.", _position3, [1.6, 0.0, 1.0]),
        _k(s, "rpy", "list of 3 floats", "rad", (0.0, 0.0, 0.0), "3 numbers",
           "Orientation as roll, pitch, yaw (a cylinder's axis is its local z: vertical by default).",
           _vector(3), [0.0, 0.0, 0.0]),
        _k(s, "velocity", "list of 3 floats", "m/s", (0.0, 0.0, 0.0), "3 numbers",
           "Constant linear velocity in the world frame (moving obstacles).", _vector(3), [0.0, 0.0, 0.0]),
        _k(s, "appear_time", "float", "s", None, "number >= 0; omitted: present from the start",
           "Fault: the obstacle appears at this time; before it, it is absent for the camera and the "
           "controller alike.", _number(0.0), 2.0),
        _k(s, "name", "string", "", Derived('"obstacle_<i>"', lambda ctx: f"obstacle_{ctx['index']}"),
           "a unique name", "Name of the obstacle (in logs and plots).", _name, "pillar"),
    ]


def _avoidance_keys(section: str, influence: float, safety: float) -> list[Key]:
    force = ("form", ("auto", "force"))
    return [
        _k(section, "influence", "float", "m", influence, "number > safety",
           "Influence distance L_i: the task acts when the distance is below it.",
           _number(0.0, low_open=True), influence),
        _k(section, "safety", "float", "m", safety, "number >= 0", "Safety distance L_s (never closer).",
           _number(0.0), safety),
        _k(section, "gain", "float", "1/s", 1.0, _GAIN, "Gain xi_d of the velocity damper, or G of eq. (6).",
           _number(0.0, low_open=True), 1.0),
        _k(section, "form", "string", "", "auto", "auto, damper, distance, force",
           "damper: inequality L_dot >= -gain (L - L_s) / (L_i - L_s) (hqp); distance: 1-D equality task "
           "along v (priority); force: eqs. (6)-(9) (paper); auto: the form of the method "
           "(paper: force, priority: distance, hqp: damper).", _choice(FORMS), "auto"),
        _k(section, "profile", "string", "", "gaussian", "gaussian, hyperbolic",
           "Force profile: eq. (8) gaussian F_max exp(-L^2 / 2 sigma^2), eq. (9) hyperbolic F_max / (1 + L).",
           _choice(PROFILES), "gaussian", force),
        _k(section, "blend", "float", "m", None, "number in [0, influence - safety]; omitted: (influence - safety) / 2",
           "Width of the smooth activation of the distance form: each row blends in from h = 0 at L = L_i to "
           "h = 1 at L = L_i - blend (C2 smooth step), so the priority law's command stays continuous as pairs "
           "come and go; 0: rows switch on at L_i.", _number(0.0), 0.1, ("form", ("auto", "distance"))),
        _k(section, "f_max", "float", "", 1.0, _GAIN, "F_max of eqs. (8), (9).",
           _number(0.0, low_open=True), 1.0, force),
        _k(section, "sigma", "float", "m", 0.1, _GAIN, "sigma of eq. (8).",
           _number(0.0, low_open=True), 0.1, force),
    ]


def _schema() -> tuple[Key, ...]:
    keys: list[Key] = [
        _k("", "name", "string", "", Derived("the file's stem", lambda ctx: ctx["stem"]),
           "letters, digits, _ - .", "Name of the scenario (metrics, default output folder).", _name,
           "samm-visibility"),
        _k("", "description", "string", "", "", "any string", "One line shown by `vlink scenarios`.",
           _text, "Samm follows a target past a pillar."),
        _k("", "dt", "float", "s", 0.01, "number in (0, 1]", "Control period.",
           _number(0.0, 1.0, low_open=True), 0.01),
        _k("", "duration", "float", "s", 10.0, "number >= dt", "Length of the run.",
           _number(0.0, low_open=True), 12.0),
        _k("", "seed", "int", "", 0, "integer >= 0", "Seed of every random draw (noise, faults).",
           _number(0, integer=True), 0),
        # [robot]
        _k("robot", "model", "string", "", REQUIRED, "bundled name, example-robot-data name, URDF path",
           "Robot to load (vlink.load_robot); a URDF path is relative to the scenario's folder and "
           "must stay inside it or vlink's package data, unless absolute.", _robot_model, "samm"),
        _k("robot", "mobile_base", "string", "", "none", "none, omni",
           "omni mounts the arm on an omnidirectional base (base_x, base_y, base_yaw).",
           _choice(MOBILE_BASES), "none"),
        _k("robot", "camera", "string", "", "camera", "a frame of the robot",
           "Frame where the virtual link starts (optical frame: z forward, x right, y down).",
           _frame, "camera"),
        _k("robot", "q0", "list of floats", "rad or m", Derived("the robot's neutral configuration",
           lambda ctx: tuple(float(x) for x in ctx["robot"].neutral())),
           "robot.nq numbers within the joint limits", "Initial configuration.", _configuration,
           [0.0, 0.15005, 0.0, 0.0, 1.22173, -3.368485, 0.0, 0.575959, -1.570796]),
        # [virtual_link]
        _k("virtual_link", "kind", "string", "", "spatial", "spatial, planar",
           "spatial: pan, tilt, range; planar: theta, r.", _choice(KINDS), "spatial"),
        _k("virtual_link", "fov", "list of 2 floats or float", "deg",
           Derived("[60.0, 45.0] (planar: 60.0)", lambda ctx: (60.0, 45.0) if ctx["kind"] == "spatial"
                   else (60.0, 60.0)),
           "[h, v] in (0, 360) x (0, 180), or one number (planar: one number)",
           "Field of view: the angle pseudo-joints' limits are +- half of it.", _fov, [60.0, 45.0]),
        _k("virtual_link", "depth_range", "list of 2 floats", "m", (0.3, 4.0), "[near, far], 0 <= near < far",
           "Range in which the camera measures: the range pseudo-joint's limits.", _interval, [0.3, 4.0]),
        _k("virtual_link", "line_of_sight_radius", "float", "m", 0.0, "number >= 0",
           "Radius of the line-of-sight capsule used for occlusion and clearance.", _number(0.0), 0.0),
        # [target]
        _k("target", "trajectory", "string", "", "static", "static, linear, circle, waypoints",
           "How the true target moves.", _choice(TRAJECTORIES), "linear"),
        _k("target", "start", "list of floats", "m", REQUIRED, "2 (planar) or 3 (spatial) numbers",
           "Position at t = 0.", _position, [2.6, -1.0, 1.0], ("trajectory", ("static", "linear"))),
        _k("target", "velocity", "list of floats", "m/s", REQUIRED, "2 (planar) or 3 (spatial) numbers",
           "Constant velocity.", _position, [0.0, 0.15, 0.0], ("trajectory", ("linear",))),
        _k("target", "center", "list of floats", "m", REQUIRED, "2 (planar) or 3 (spatial) numbers",
           "Centre of the circle.", _position, [2.0, 0.0, 1.0], ("trajectory", ("circle",))),
        _k("target", "radius", "float", "m", REQUIRED, "number > 0", "Radius of the circle.",
           _number(0.0, low_open=True), 0.5, ("trajectory", ("circle",))),
        _k("target", "angular_velocity", "float", "rad/s", REQUIRED, "number",
           "Rate along the circle, counter-clockwise about axis.", _number(), 0.2, ("trajectory", ("circle",))),
        _k("target", "axis", "list of 3 floats", "", (0.0, 0.0, 1.0), "non-zero 3-vector (spatial only)",
           "Normal of the circle's plane (planar: the circle lies in x-y). The angle 0 is along the part "
           "of world x normal to the axis (world y if the axis is along x).", _axis, [0.0, 0.0, 1.0],
           ("trajectory", ("circle",))),
        _k("target", "phase", "float", "rad", 0.0, "number", "Angle on the circle at t = 0.",
           _number(), 0.0, ("trajectory", ("circle",))),
        _k("target", "points", "list of points", "m", REQUIRED, "at least 2 points of 2|3 numbers",
           "Waypoints, visited in order; the target stays at the last one.", _points,
           [[2.6, -1.0, 1.0], [2.6, 1.0, 1.0]], ("trajectory", ("waypoints",))),
        _k("target", "speed", "float", "m/s", None, "number > 0; give speed or times",
           "Constant speed along the waypoints (start at the first at t = 0).",
           _number(0.0, low_open=True), 0.15, ("trajectory", ("waypoints",))),
        _k("target", "times", "list of floats", "s", None, "increasing numbers >= 0, one per point",
           "Time of each waypoint (linear in between; before the first, at the first).", _times,
           [0.0, 12.0], ("trajectory", ("waypoints",))),
        _k("target", "velocity_known", "bool", "", True, "true, false",
           "true: the target's velocity is fed forward (the paper's ceiling camera); false: estimated "
           "from the measurements.", _boolean, True),
        _k("target", "jump_time", "float", "s", None, "number >= 0; omitted: no jump",
           "Fault: the true target jumps by jump_offset at this time.", _number(0.0), 5.0),
        _k("target", "jump_offset", "list of floats", "m", Derived("zeros", lambda ctx: (0.0,) * _dim(ctx)),
           "2 (planar) or 3 (spatial) numbers", "Fault: the jump's displacement.", _position,
           [0.0, 0.3, 0.0]),
        # [target.estimator]
        _k("target.estimator", "time_constant", "float", "s", 0.1, "number >= 0",
           "First-order filter on the finite-difference velocity estimate (0: unfiltered).",
           _number(0.0), 0.1),
        _k("target.estimator", "hold_time", "float", "s", 0.5, "number >= 0",
           "When the target is not seen, keep going on the last estimate this long, then hold.",
           _number(0.0), 0.5),
        _k("target.estimator", "gate", "float", "m", 0.0, "number >= 0 (0: off)",
           "Outlier gate: a measurement whose target position is farther than this from the prediction "
           "is rejected.", _number(0.0), 0.0),
        # [sensor]
        _k("sensor", "noise", "list of floats", "m, rad", Derived("zeros", lambda ctx: (0.0,) * _dim(ctx)),
           "3 (spatial: range, pan, tilt) or 2 (planar: range, theta) numbers >= 0",
           "Standard deviations of the Gaussian measurement noise, range first.",
           _vector(_noise_length, nonnegative=True), [0.0, 0.0, 0.0]),
        _k("sensor", "occlusion", "bool", "", True, "true, false",
           "true: a blocked line of sight hides the target.", _boolean, True),
        # [sensor.faults]
        _k("sensor.faults", "dropout_probability", "float", "", 0.0, "number in [0, 1]",
           "Probability that a step's measurement is lost.", _number(0.0, 1.0), 0.0),
        _k("sensor.faults", "burst_probability", "float", "", 0.0, "number in [0, 1]",
           "Probability per step that a burst of burst_length lost measurements starts.",
           _number(0.0, 1.0), 0.0),
        _k("sensor.faults", "burst_length", "int", "steps", 10, "integer >= 1", "Length of a dropout burst.",
           _number(1, integer=True), 10),
        _k("sensor.faults", "outlier_probability", "float", "", 0.0, "number in [0, 1]",
           "Probability that a measurement is an outlier.", _number(0.0, 1.0), 0.0),
        _k("sensor.faults", "outlier_magnitude", "list of floats", "m, rad",
           Derived("[0.5, 0.2, 0.2] (planar: [0.5, 0.2])", lambda ctx: (0.5,) + (0.2,) * (_dim(ctx) - 1)),
           "same length as noise, numbers >= 0",
           "Standard deviations of an outlier's error, range first.",
           _vector(_noise_length, nonnegative=True), [0.5, 0.2, 0.2]),
        # [[obstacles]]
        *_obstacle_keys(),
        # [[tasks]]: every task
        _k("tasks", "type", "string", "", REQUIRED, ", ".join(TASK_TYPES),
           "What the task does; the tables below list each type's keys.", _choice(TASK_TYPES), "tracking"),
        _k("tasks", "level", "int", "", Derived("previous task's level + 1 (0 for the first)",
           lambda ctx: ctx["next_level"]), "integer >= 0, not below the previous task's",
           "Priority level; tasks given the same level share it. Levels are renumbered 0, 1, ...",
           _number(0, integer=True), 2),
        # tasks by type
        _k("tasks.closure", "gain", "float", "1/s", 0.0, "number >= 0",
           "Feedback on the closure error (0: none; the measurement resets the virtual joints).",
           _number(0.0), 0.0),
        _k("tasks.tracking", "range_goal", "float", "m", Derived("middle of virtual_link.depth_range", _mid_depth),
           "number inside virtual_link.depth_range", "Range to hold; the angles go to 0 (target centred).",
           _number(0.0, low_open=True), 1.2),
        _k("tasks.tracking", "gain", "float", "1/s", 1.0, _GAIN, "Gain of the tracking error.",
           _number(0.0, low_open=True), 1.0),
        _k("tasks.tracking", "select", "list of strings", "",
           Derived("all: [\"pan\", \"tilt\", \"range\"] (planar: [\"theta\", \"range\"])",
                   lambda ctx: COORDINATES[ctx["kind"]]),
           "names from pan, tilt, range (planar: theta, range)", "Which coordinates the task drives.",
           _select, ["pan", "tilt", "range"]),
        _k("tasks.relative_pose", "range", "float", "m", Derived("middle of virtual_link.depth_range", _mid_depth),
           "number > 0", "Distance from the camera to the target to keep.", _number(0.0, low_open=True), 1.2),
        _k("tasks.relative_pose", "pan", "float", "rad", 0.0, "number (spatial only)",
           "Azimuth of the camera seen from the target to keep.", _number(), 0.0, _SPATIAL),
        _k("tasks.relative_pose", "tilt", "float", "rad", 0.0, "number (spatial only)",
           "Elevation of the camera seen from the target to keep.", _number(), 0.0, _SPATIAL),
        _k("tasks.relative_pose", "theta", "float", "rad", 0.0, "number (planar only)",
           "Angle of the camera seen from the target to keep.", _number(), 0.0, _PLANAR),
        _k("tasks.relative_pose", "roll", "float", "rad", None, "number (spatial only); omitted: free",
           "Roll of the camera about the line of sight.", _number(), 0.0, _SPATIAL),
        _k("tasks.relative_pose", "gain", "float", "1/s", 1.0, _GAIN, "Gain of the pose error.",
           _number(0.0, low_open=True), 1.0),
        *_avoidance_keys("tasks.visibility", 0.4, 0.1),
        *_avoidance_keys("tasks.obstacle_avoidance", 0.3, 0.05),
        _k("tasks.joint_limits", "gain", "float", "1/s", 1.0, _GAIN, "Gain of the limit damper.",
           _number(0.0, low_open=True), 1.0),
        _k("tasks.joint_limits", "margin", "float", "rad or m", 0.05, "number >= 0",
           "Distance to a joint limit where the task starts acting.", _number(0.0), 0.05),
        _k("tasks.posture", "gain", "float", "1/s", 0.1, _GAIN, "Gain towards q_ref.",
           _number(0.0, low_open=True), 0.1),
        _k("tasks.posture", "q_ref", "list of floats", "rad or m", Derived("robot.q0", lambda ctx: ctx["q0"]),
           "robot.nq numbers within the joint limits", "Posture the robot's joints are drawn to.",
           _configuration, [0.0, 0.15005, 0.0, 0.0, 1.22173, -3.368485, 0.0, 0.575959, -1.570796]),
        _k("tasks.manipulability", "frame", "string", "", Derived("robot.camera", lambda ctx: ctx["camera"]),
           "a frame of the robot", "Frame whose manipulability is increased.", _frame, "camera"),
        _k("tasks.manipulability", "gain", "float", "1/s", 0.1, _GAIN, "Gain of the gradient step.",
           _number(0.0, low_open=True), 0.1),
        # [solver]
        _k("solver", "method", "string", "", "hqp", "paper, priority, hqp",
           "paper: eqs. (4), (5), (12), (20) as printed; priority: recursive task priority; hqp: "
           "lexicographic QPs.", _choice(METHODS), "hqp"),
        _k("solver", "backend", "string", "", "proxsuite", "an installed QP backend name",
           "QP backend of hqp (ProxSuite, or any qpsolvers name).", _name, "proxsuite"),
        _k("solver", "damping", "float", "", 1e-3, "number >= 0",
           "Damping lambda of the pseudo-inverses (J W J^T + lambda^2 I); 0: none.", _number(0.0), 1e-3),
        _k("solver", "weights", "list of floats", "", None,
           "robot.nv or robot.nv + 2|3 numbers > 0; omitted: all 1",
           "Joint weights W of eq. (5) (large: the joint moves more); given for the robot's joints only, "
           "the virtual joints get 1.", _weights, [1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0]),
        _k("solver", "strict", "bool", "", False, "true, false",
           "true: an infeasible level raises instead of returning the least-violating command.",
           _boolean, False),
        # [output]
        _k("output", "plots", "bool", "", True, "true, false", "Write the PNG plots.", _boolean, True),
        _k("output", "animation", "bool", "", False, "true, false",
           "Write the MeshCat HTML animation (when the viewer is installed).", _boolean, False),
        _k("output", "folder", "string", "", Derived('"runs/<name>"', lambda ctx: f"runs/{ctx['name']}"),
           "a path without '..'", "Run folder; relative to the working directory.", _output_folder,
           "runs/samm-visibility"),
    ]
    return tuple(keys)


SCHEMA: tuple[Key, ...] = _schema()
"""Every key of a scenario file, in the order of the reference page."""

SECTIONS = ("", "robot", "virtual_link", "target", "target.estimator", "sensor", "sensor.faults",
            "obstacles", "tasks", *(f"tasks.{t}" for t in TASK_TYPES), "solver", "output")
_SUBTABLES = {"target": ("estimator",), "sensor": ("faults",)}
_TOP_TABLES = ("robot", "virtual_link", "target", "sensor", "solver", "output")


def keys_of(section: str) -> tuple[Key, ...]:
    """The schema's keys of one section (``""``, ``"robot"``, ..., ``"tasks.tracking"``)."""
    return tuple(key for key in SCHEMA if key.section == section)


# -- the tree of dataclasses -------------------------------------------------------------


@dataclass(frozen=True)
class RobotConfig:
    """``[robot]``. ``model`` is a robot name, or the absolute path of a URDF."""

    model: str
    mobile_base: str
    camera: str
    q0: tuple[float, ...]


@dataclass(frozen=True)
class VirtualLinkConfig:
    """``[virtual_link]``. ``fov`` [deg] is (horizontal, vertical); planar: (h, h)."""

    kind: str
    fov: tuple[float, float]
    depth_range: tuple[float, float]
    line_of_sight_radius: float

    @property
    def dim(self) -> int:
        """Number of virtual coordinates (and of target coordinates): 2 planar, 3 spatial."""
        return 2 if self.kind == "planar" else 3

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """The virtual coordinates in the chain's order: angles first, range last."""
        return ("theta", "r") if self.kind == "planar" else ("pan", "tilt", "range")


@dataclass(frozen=True)
class EstimatorConfig:
    """``[target.estimator]``: time_constant [s], hold_time [s], gate [m] (0: off)."""

    time_constant: float
    hold_time: float
    gate: float


@dataclass(frozen=True)
class TargetConfig:
    """``[target]``. Keys that do not apply to ``trajectory`` are ``None``.

    Positions and velocities have 2 components (planar) or 3 (spatial).
    ``velocity`` is ``None`` unless ``trajectory == "linear"``; ``speed`` and
    ``times`` are the two ways to time waypoints (one is ``None``).
    """

    trajectory: str
    start: tuple[float, ...] | None
    velocity: tuple[float, ...] | None
    center: tuple[float, ...] | None
    radius: float | None
    angular_velocity: float | None
    axis: tuple[float, ...] | None
    phase: float | None
    points: tuple[tuple[float, ...], ...] | None
    speed: float | None
    times: tuple[float, ...] | None
    velocity_known: bool
    jump_time: float | None
    jump_offset: tuple[float, ...]
    estimator: EstimatorConfig


@dataclass(frozen=True)
class FaultsConfig:
    """``[sensor.faults]`` (issue 10); all off by default."""

    dropout_probability: float
    burst_probability: float
    burst_length: int
    outlier_probability: float
    outlier_magnitude: tuple[float, ...]

    @property
    def active(self) -> bool:
        """True when any fault can happen."""
        return any(p > 0.0 for p in (self.dropout_probability, self.burst_probability, self.outlier_probability))


@dataclass(frozen=True)
class SensorConfig:
    """``[sensor]``: ``noise`` std (range [m], then the angles [rad]), ``occlusion``, ``faults``."""

    noise: tuple[float, ...]
    occlusion: bool
    faults: FaultsConfig


@dataclass(frozen=True)
class TaskConfig:
    """One ``[[tasks]]`` entry.

    Attributes:
        type: One of :data:`TASK_TYPES`.
        level: Priority level, 0 highest, dense (0, 1, 2, ...); equal levels share.
        params: Every key of the type (defaults filled in), read-only; vectors are tuples.
    """

    type: str
    level: int
    params: Mapping[str, Any]

    def __getitem__(self, key: str) -> Any:
        return self.params[key]

    def resolved_form(self, method: str) -> str:
        """The avoidance ``form`` this task takes under ``method`` (resolves ``"auto"``)."""
        form = self.params["form"]
        return FORM_FOR_METHOD[method] if form == "auto" else form


@dataclass(frozen=True)
class SolverConfig:
    """``[solver]``. ``weights`` has ``robot.nv + dim`` entries, or is ``None`` (all 1)."""

    method: str
    backend: str
    damping: float
    weights: tuple[float, ...] | None
    strict: bool


@dataclass(frozen=True)
class OutputConfig:
    """``[output]``: plots, animation (bools), folder (relative to the working directory)."""

    plots: bool
    animation: bool
    folder: str


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see ``docs/scenarios.md`` for every key).

    Attributes:
        name: Name of the scenario.
        dt: Control period [s].
        duration: Length of the run [s].
        seed: Seed of every random draw.
        robot, virtual_link, target, sensor, solver, output: The sections.
        obstacles: One read-only mapping per obstacle with the keys of
            :func:`vlink.World.from_data` that apply to its shape (``shape``,
            ``radius``, ``length``, ``size``, ``position``, ``rpy``, ``velocity``,
            ``name``); :meth:`obstacle_data` gives plain dicts.
        tasks: The tasks, highest priority first.
        source: The file it was read from, or ``"<string>"``.
        description: One line about it.
    """

    name: str
    dt: float
    duration: float
    seed: int
    robot: RobotConfig
    virtual_link: VirtualLinkConfig
    target: TargetConfig
    sensor: SensorConfig
    obstacles: tuple[Mapping[str, Any], ...]
    tasks: tuple[TaskConfig, ...]
    solver: SolverConfig
    output: OutputConfig
    source: str
    description: str = ""

    @property
    def steps(self) -> int:
        """Number of control steps: ``round(duration / dt)``."""
        return int(round(self.duration / self.dt))

    def obstacle_data(self) -> list[dict[str, Any]]:
        """The obstacles as new plain dicts (lists for vectors), for ``vlink.World.from_data``
        (without ``appear_time``: see :meth:`appear_times`)."""
        return [{k: list(v) if isinstance(v, tuple) else v for k, v in o.items() if k != "appear_time"}
                for o in self.obstacles]

    def appear_times(self) -> tuple[float | None, ...]:
        """Each obstacle's ``appear_time`` [s], ``None`` for one present from the start."""
        return tuple(o.get("appear_time") for o in self.obstacles)

    def levels(self) -> list[list[TaskConfig]]:
        """The tasks grouped by level, highest priority first."""
        groups: dict[int, list[TaskConfig]] = {}
        for task in self.tasks:
            groups.setdefault(task.level, []).append(task)
        return [groups[level] for level in sorted(groups)]

    def to_dict(self) -> dict[str, Any]:
        """The scenario as TOML-like data (every default filled in); loads back to an equal one."""
        return _to_dict(self)

    def with_overrides(self, overrides: Mapping[str, Any] | None = None, **changes: Any) -> Scenario:
        """A copy with some keys changed, validated again like a file.

        Args:
            overrides: Dotted keys to set, e.g. ``{"target.velocity_known": False,
                "tasks[2].gain": 0.5}``.
            **changes: Top-level keys (``name``, ``dt``, ``duration``, ``seed``,
                ``description``) and the shortcuts ``method``, ``backend``,
                ``damping``, ``strict`` (solver), ``folder``, ``plots``, ``animation``
                (output), ``noise``, ``occlusion`` (sensor).

        Raises:
            ScenarioError: an unknown key or a bad value.
        """
        data = self.to_dict()
        shortcuts = {"method": "solver", "backend": "solver", "damping": "solver", "strict": "solver",
                     "folder": "output", "plots": "output", "animation": "output",
                     "noise": "sensor", "occlusion": "sensor"}
        dotted = dict(overrides or {})
        for key, value in changes.items():
            if key in shortcuts:
                dotted[f"{shortcuts[key]}.{key}"] = value
            elif key in ("name", "dt", "duration", "seed", "description"):
                dotted[key] = value
            else:
                raise ScenarioError(self.source, key, value, "a top-level key (name, dt, duration, seed, "
                                    "description) or one of " + ", ".join(shortcuts))
        for key, value in dotted.items():
            _set_dotted(data, key, value, self.source)
        if "name" in changes and "output.folder" not in dotted and "folder" not in changes:
            if data["output"]["folder"] == f"runs/{self.name}":
                data["output"]["folder"] = f"runs/{changes['name']}"
        return _validate(data, self.source, _base_dir(self.source), Path(self.source).stem)


# -- loading ------------------------------------------------------------------------------


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Args:
        path: A ``.toml`` file.

    Raises:
        ScenarioError: the file is missing, is not valid TOML (key ``""``), has an
            unknown key or a bad value (the error names the dotted key).
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise ScenarioError(str(path), "", error.strerror or str(error), "an existing, readable scenario file") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ScenarioError(str(path), "", f"bytes not in UTF-8 ({error.reason})", "a UTF-8 TOML file") from None
    return loads_scenario(text, source=str(path), base_dir=path.parent, stem=path.stem)


def loads_scenario(text: str, source: str = "<string>", base_dir: str | Path | None = None,
                   stem: str | None = None) -> Scenario:
    """Validate a scenario given as TOML text.

    Args:
        text: The TOML document.
        source: What to call it in errors and in ``Scenario.source``.
        base_dir: Folder that relative paths resolve in (default: the working directory).
        stem: Default ``name`` (default: the stem of ``source``, or ``"scenario"``).
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(source, "", str(error), "a valid TOML document (https://toml.io)") from None
    if stem is None:
        stem = Path(source).stem if source != "<string>" else "scenario"
    return _validate(data, source, Path.cwd() if base_dir is None else Path(base_dir), stem)


def bundled_scenarios() -> dict[str, Path]:
    """The scenarios shipped with vlink: name (file stem) -> path of the ``.toml`` file."""
    return {path.stem: path for path in sorted(SCENARIO_DIR.glob("*.toml"))}


def bundled_scenario(name: str) -> Scenario:
    """Load a bundled scenario by name.

    Raises:
        NameNotFound: no such bundled scenario (lists them).
    """
    from .exceptions import NameNotFound

    scenarios = bundled_scenarios()
    if name not in scenarios:
        raise NameNotFound("scenario", name, scenarios)
    return load_scenario(scenarios[name])


@functools.lru_cache(maxsize=16)
def _cached_robot(model: str, mobile_base: str) -> Any:
    from .robot import load_robot

    return load_robot(model, mobile_base=mobile_base)


def build_robot(scenario: Scenario) -> Any:
    """A new :class:`vlink.Robot` for the scenario's ``[robot]``."""
    from .robot import load_robot

    return load_robot(scenario.robot.model, mobile_base=scenario.robot.mobile_base)


def build_chain(scenario: Scenario, robot: Any = None) -> Any:
    """The :class:`vlink.Chain` of the scenario (``robot``: reuse a loaded one)."""
    from .virtual_link import attach_virtual_link

    link = scenario.virtual_link
    fov = link.fov[0] if link.kind == "planar" else link.fov
    return attach_virtual_link(robot if robot is not None else build_robot(scenario), scenario.robot.camera,
                               kind=link.kind, fov=fov, depth_range=link.depth_range)


def build_world(scenario: Scenario) -> Any:
    """The scenario's obstacles as a ``vlink.World`` (``World.from_data``)."""
    from .obstacles import World  # written alongside; imported late so scenarios load without it

    return World.from_data(scenario.obstacle_data())


def _base_dir(source: str) -> Path:
    path = Path(source)
    return path.parent if source != "<string>" and path.exists() else Path.cwd()


# -- validation ---------------------------------------------------------------------------


class _Context(dict):
    """What parsers may read: kind, robot, depth_range, ..., and where we are."""


def _fail(ctx: dict, key: str, value: Any, allowed: str) -> ScenarioError:
    return ScenarioError(ctx["source"], key, value, allowed)


def _section(raw: Any, section: str, prefix: str, ctx: dict, subtables: Sequence[str] = (),
             extra_keys: Sequence[Key] = ()) -> dict[str, Any]:
    """Validate one table against the schema's keys of ``section`` (plus ``extra_keys``)."""
    keys = list(extra_keys) + list(keys_of(section))
    if not isinstance(raw, dict):
        raise _fail(ctx, prefix.rstrip("."), raw, "a table")
    known = {key.name for key in keys} | set(subtables)
    for name in raw:
        if name not in known:
            allowed = ", ".join(sorted(known)) or "(no keys)"
            raise _fail(ctx, prefix + name, raw[name], f"a known key; {prefix.rstrip('.') or 'top level'}"
                        f" takes: {allowed}")
    local: dict[str, Any] = {}
    for key in keys:
        where = prefix + key.name
        if key.when is not None:
            other, values = key.when
            current = local.get(other, ctx.get(other))
            if current not in values:
                if key.name in raw:
                    other_name = other if other in local else {"kind": "virtual_link.kind"}.get(other, other)
                    raise _fail(ctx, where, raw[key.name],
                                f"no {key.name!r} here: it applies only when {other_name} is "
                                + " or ".join(repr(v) for v in values) + f" (here {current!r})")
                local[key.name] = None
                continue
        if key.name in raw:
            try:
                local[key.name] = key.parse(raw[key.name], {**ctx, **local})
            except _Bad as bad:
                raise _fail(ctx, where, raw[key.name], bad.allowed) from None
        elif key.default is REQUIRED:
            raise _fail(ctx, where, MISSING, f"required: {key.allowed}")
        elif isinstance(key.default, Derived):
            local[key.name] = key.default.compute({**ctx, **local})
        else:
            local[key.name] = key.default
    return local


def _validate(data: dict[str, Any], source: str, base_dir: Path, stem: str) -> Scenario:
    ctx: dict[str, Any] = _Context(source=source, base_dir=base_dir, stem=stem)
    # Top level: the scalars, the tables, the arrays of tables.
    top_known = {k.name for k in keys_of("")} | set(_TOP_TABLES) | {"obstacles", "tasks"}
    for name in data:
        if name not in top_known:
            raise _fail(ctx, name, data[name], "a known key or table; the top level takes: "
                        + ", ".join(sorted(top_known)))
    top = _section({k: v for k, v in data.items() if k in {key.name for key in keys_of("")}}, "", "", ctx)
    if top["duration"] < top["dt"]:
        raise _fail(ctx, "duration", top["duration"], f"a number >= dt ({top['dt']:g} s)")
    if top["duration"] / top["dt"] > MAX_STEPS:
        raise _fail(ctx, "duration", top["duration"], f"at most {MAX_STEPS} steps of dt")
    ctx.update(name=top["name"])

    # [robot]: load the robot to check the camera frame and q0.
    robot_raw = data.get("robot", MISSING)
    if robot_raw is MISSING:
        raise _fail(ctx, "robot", MISSING, "a [robot] table with at least model = ...")
    robot_keys = keys_of("robot")
    if not isinstance(robot_raw, dict):
        raise _fail(ctx, "robot", robot_raw, "a table")
    for name in robot_raw:
        if name not in {k.name for k in robot_keys}:
            raise _fail(ctx, f"robot.{name}", robot_raw[name],
                        "a known key; robot takes: " + ", ".join(k.name for k in robot_keys))
    head = {}
    for key in robot_keys[:2]:  # model, mobile_base
        if key.name in robot_raw:
            try:
                head[key.name] = key.parse(robot_raw[key.name], ctx)
            except _Bad as bad:
                raise _fail(ctx, f"robot.{key.name}", robot_raw[key.name], bad.allowed) from None
        elif key.default is REQUIRED:
            raise _fail(ctx, f"robot.{key.name}", MISSING, f"required: {key.allowed}")
        else:
            head[key.name] = key.default
    try:
        ctx["robot"] = _cached_robot(head["model"], head["mobile_base"])
    except VlinkError as error:
        raise _fail(ctx, "robot.model", robot_raw.get("model"), f"a loadable robot ({error})") from None
    robot_section = _section(robot_raw, "robot", "robot.", ctx)
    ctx.update(q0=robot_section["q0"], camera=robot_section["camera"])

    link = _section(data.get("virtual_link", {}), "virtual_link", "virtual_link.", ctx)
    ctx.update(kind=link["kind"], depth_range=link["depth_range"])

    target_raw = data.get("target", MISSING)
    if target_raw is MISSING:
        raise _fail(ctx, "target", MISSING, "a [target] table with at least start = [...]")
    target = _section(target_raw, "target", "target.", ctx, subtables=_SUBTABLES["target"])
    estimator = _section(target_raw.get("estimator", {}), "target.estimator", "target.estimator.", ctx)
    _check_waypoints(target, ctx)

    sensor_raw = data.get("sensor", {})
    sensor = _section(sensor_raw, "sensor", "sensor.", ctx, subtables=_SUBTABLES["sensor"])
    faults = _section(sensor_raw.get("faults", {}), "sensor.faults", "sensor.faults.", ctx)

    obstacles = _obstacles(data.get("obstacles", []), ctx)
    tasks = _tasks(data.get("tasks", MISSING), ctx)
    solver = _section(data.get("solver", {}), "solver", "solver.", ctx)
    output = _section(data.get("output", {}), "output", "output.", ctx)

    return Scenario(
        name=top["name"],
        dt=top["dt"],
        duration=top["duration"],
        seed=top["seed"],
        robot=RobotConfig(**robot_section),
        virtual_link=VirtualLinkConfig(**link),
        target=TargetConfig(**target, estimator=EstimatorConfig(**estimator)),
        sensor=SensorConfig(**sensor, faults=FaultsConfig(**faults)),
        obstacles=obstacles,
        tasks=tasks,
        solver=SolverConfig(**solver),
        output=OutputConfig(**output),
        source=source,
        description=top["description"],
    )


def _check_waypoints(target: dict[str, Any], ctx: dict) -> None:
    if target["trajectory"] != "waypoints":
        return
    speed, times, points = target["speed"], target["times"], target["points"]
    if (speed is None) == (times is None):
        raise _fail(ctx, "target.speed" if speed is None else "target.times", speed if times is None else times,
                    "exactly one of target.speed and target.times")
    if times is not None and len(times) != len(points):
        raise _fail(ctx, "target.times", list(times), f"one time per point ({len(points)} times)")
    if speed is not None and any(p == q for p, q in zip(points, points[1:])):
        raise _fail(ctx, "target.points", [list(p) for p in points],
                    "consecutive points that differ (with speed; use times to dwell)")


def _obstacles(raw: Any, ctx: dict) -> tuple[Mapping[str, Any], ...]:
    if not isinstance(raw, list) or any(not isinstance(item, dict) for item in raw):
        raise _fail(ctx, "obstacles", raw, "an array of tables [[obstacles]]")
    out, names = [], set()
    for index, item in enumerate(raw):
        ctx["index"] = index
        values = _section(item, "obstacles", f"obstacles[{index}].", ctx)
        if values["name"] in names:
            raise _fail(ctx, f"obstacles[{index}].name", values["name"], "a name no other obstacle has")
        names.add(values["name"])
        out.append(MappingProxyType({k: v for k, v in values.items() if v is not None}))
    ctx.pop("index", None)
    return tuple(out)


def _tasks(raw: Any, ctx: dict) -> tuple[TaskConfig, ...]:
    if raw is MISSING:
        raise _fail(ctx, "tasks", MISSING, "[[tasks]] tables, the first of type \"closure\"")
    if not isinstance(raw, list) or not raw or any(not isinstance(item, dict) for item in raw):
        raise _fail(ctx, "tasks", raw, "a non-empty array of tables [[tasks]]")
    common = keys_of("tasks")
    given_levels: list[int] = []
    tasks = []
    for index, item in enumerate(raw):
        prefix = f"tasks[{index}]."
        type_ = item.get("type", MISSING)
        if type_ is MISSING:
            raise _fail(ctx, prefix + "type", MISSING, "required: one of " + ", ".join(TASK_TYPES))
        try:
            type_ = _choice(TASK_TYPES)(type_, ctx)
        except _Bad as bad:
            raise _fail(ctx, prefix + "type", type_, bad.allowed) from None
        ctx["next_level"] = given_levels[-1] + 1 if given_levels else 0
        values = _section(item, f"tasks.{type_}", prefix, ctx, extra_keys=common)
        level = values.pop("level")
        values.pop("type")
        if given_levels and level < given_levels[-1]:
            raise _fail(ctx, prefix + "level", level,
                        f"an integer >= {given_levels[-1]} (the previous task's level): tasks are listed "
                        "highest priority first")
        given_levels.append(level)
        _check_task(type_, values, prefix, ctx)
        tasks.append((type_, level, values))
    ctx.pop("next_level", None)
    if tasks[0][0] != "closure" or any(t[0] == "closure" for t in tasks[1:]):
        where = next((i for i, t in enumerate(tasks) if t[0] == "closure" and i > 0), 0)
        raise _fail(ctx, f"tasks[{where}].type", tasks[where][0],
                    "one closure task, listed first (it is the chain's hard constraint)")
    dense = {level: i for i, level in enumerate(sorted(set(given_levels)))}
    return tuple(TaskConfig(type_, dense[level], MappingProxyType(values)) for type_, level, values in tasks)


def _check_task(type_: str, values: dict[str, Any], prefix: str, ctx: dict) -> None:
    near, far = ctx["depth_range"]
    if type_ == "tracking" and not near <= values["range_goal"] <= far:
        raise _fail(ctx, prefix + "range_goal", values["range_goal"],
                    f"a range inside virtual_link.depth_range [{near:g}, {far:g}] m")
    if type_ in ("visibility", "obstacle_avoidance") and not values["influence"] > values["safety"]:
        raise _fail(ctx, prefix + "influence", values["influence"],
                    f"a distance > safety ({values['safety']:g} m)")
    if type_ in ("visibility", "obstacle_avoidance") and values.get("blend") is not None \
            and not values["blend"] <= values["influence"] - values["safety"]:
        raise _fail(ctx, prefix + "blend", values["blend"],
                    f"a width <= influence - safety ({values['influence'] - values['safety']:g} m)")


def _set_dotted(data: dict[str, Any], key: str, value: Any, source: str) -> None:
    parts = re.findall(r"[^.\[\]]+|\[\d+\]", key)
    node: Any = data
    try:
        for part in parts[:-1]:
            node = node[int(part[1:-1])] if part.startswith("[") else node.setdefault(part, {})
        last = parts[-1]
        if last.startswith("["):
            raise KeyError(last)
        node[last] = value
    except (KeyError, IndexError, TypeError, ValueError):
        raise ScenarioError(source, key, value, "a dotted key of the scenario (e.g. solver.method, "
                            "tasks[2].gain)") from None


def _plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def _to_dict(scenario: Scenario) -> dict[str, Any]:
    def table(section: str, values: Mapping[str, Any]) -> dict[str, Any]:
        return {k.name: _plain(values[k.name]) for k in keys_of(section)
                if k.name in values and values[k.name] is not None}

    data: dict[str, Any] = {k.name: getattr(scenario, k.name) for k in keys_of("")}
    data["robot"] = table("robot", vars(scenario.robot))
    link = dict(vars(scenario.virtual_link))
    if link["kind"] == "planar":
        link["fov"] = link["fov"][0]
    data["virtual_link"] = table("virtual_link", link)
    data["target"] = table("target", vars(scenario.target))
    data["target"]["estimator"] = table("target.estimator", vars(scenario.target.estimator))
    data["sensor"] = table("sensor", vars(scenario.sensor))
    data["sensor"]["faults"] = table("sensor.faults", vars(scenario.sensor.faults))
    data["obstacles"] = [table("obstacles", obstacle) for obstacle in scenario.obstacles]
    data["tasks"] = [{"type": t.type, "level": t.level, **table(f"tasks.{t.type}", t.params)}
                     for t in scenario.tasks]
    data["solver"] = table("solver", vars(scenario.solver))
    data["output"] = table("output", vars(scenario.output))
    return data


def dumps_scenario(scenario: Scenario) -> str:
    """The scenario as TOML text (every default written out); :func:`loads_scenario` reads it back."""
    lines: list[str] = []
    data = scenario.to_dict()

    def emit(table: Mapping[str, Any]) -> None:
        for key, value in table.items():
            if not isinstance(value, dict) and not (isinstance(value, list) and value and isinstance(value[0], dict)):
                lines.append(f"{key} = {_toml_value(value)}")

    emit(data)
    for name in _TOP_TABLES:
        lines.append(f"\n[{name}]")
        emit(data[name])
        for sub in _SUBTABLES.get(name, ()):
            lines.append(f"\n[{name}.{sub}]")
            emit(data[name][sub])
    for name in ("obstacles", "tasks"):
        for item in data[name]:
            lines.append(f"\n[[{name}]]")
            emit(item)
    return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")


# -- target trajectories ------------------------------------------------------------------


class TargetTrajectory:
    """The true target's motion: ``position(t)`` [m] and ``velocity(t)`` [m/s].

    Both return new arrays of 2 (planar) or 3 (spatial) components. A jump
    (``jump_time``, ``jump_offset``) shifts the position from ``jump_time`` on; the
    velocity is the derivative elsewhere (the jump is not in it).
    """

    def __init__(self, config: TargetConfig) -> None:
        self.config = config
        self.kind = config.trajectory
        self._jump_time = config.jump_time
        self._jump_offset = np.array(config.jump_offset, dtype=float)
        if self.kind in ("static", "linear"):
            self._start = np.array(config.start, dtype=float)
            self._velocity = np.array(config.velocity if self.kind == "linear" else np.zeros_like(self._start),
                                      dtype=float)
        elif self.kind == "circle":
            self._center = np.array(config.center, dtype=float)
            if self._center.shape[0] == 2:
                self._u, self._v = np.array([1.0, 0.0]), np.array([0.0, 1.0])
            else:
                axis = np.array(config.axis, dtype=float)
                axis /= np.linalg.norm(axis)
                reference = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
                u = reference - axis * (reference @ axis)
                self._u = u / np.linalg.norm(u)
                self._v = np.cross(axis, self._u)
        else:
            self._points = np.array(config.points, dtype=float)
            if config.times is not None:
                self._times = np.array(config.times, dtype=float)
            else:
                lengths = np.linalg.norm(np.diff(self._points, axis=0), axis=1)
                self._times = np.concatenate([[0.0], np.cumsum(lengths) / config.speed])

    @property
    def jump_time(self) -> float | None:
        """Time [s] of the target's jump (``None``: no jump)."""
        return self._jump_time

    def _base_position(self, t: float) -> np.ndarray:
        if self.kind in ("static", "linear"):
            return self._start + self._velocity * t
        if self.kind == "circle":
            angle = self.config.phase + self.config.angular_velocity * t
            return self._center + self.config.radius * (np.cos(angle) * self._u + np.sin(angle) * self._v)
        return np.array([np.interp(t, self._times, self._points[:, i]) for i in range(self._points.shape[1])])

    def position(self, t: float) -> np.ndarray:
        """Target position at time ``t`` [s], world frame [m]."""
        position = self._base_position(float(t))
        if self._jump_time is not None and t >= self._jump_time:
            position = position + self._jump_offset
        return position

    def velocity(self, t: float) -> np.ndarray:
        """Target velocity at time ``t`` [s], world frame [m/s]."""
        t = float(t)
        if self.kind in ("static", "linear"):
            return self._velocity.copy()
        if self.kind == "circle":
            w = self.config.angular_velocity
            angle = self.config.phase + w * t
            return self.config.radius * w * (-np.sin(angle) * self._u + np.cos(angle) * self._v)
        times = self._times
        if t < times[0] or t >= times[-1]:
            return np.zeros(self._points.shape[1])
        k = int(np.searchsorted(times, t, side="right")) - 1
        return (self._points[k + 1] - self._points[k]) / (times[k + 1] - times[k])


def target_trajectory(target: TargetConfig) -> TargetTrajectory:
    """The motion of ``scenario.target``: an object with ``position(t)`` and ``velocity(t)``."""
    return TargetTrajectory(target)


# -- the reference page -------------------------------------------------------------------

BEGIN_MARK = "<!-- BEGIN GENERATED: vlink.scenario.reference_markdown() -->"
END_MARK = "<!-- END GENERATED -->"

_TITLES = {
    "": "Top level",
    "robot": "`[robot]`",
    "virtual_link": "`[virtual_link]`",
    "target": "`[target]`",
    "target.estimator": "`[target.estimator]` (used when `velocity_known = false` and when the target is unseen)",
    "sensor": "`[sensor]`",
    "sensor.faults": "`[sensor.faults]` (fault injection; all off by default)",
    "obstacles": "`[[obstacles]]` (any number)",
    "tasks": "`[[tasks]]`: keys of every task (highest priority first)",
    "solver": "`[solver]`",
    "output": "`[output]`",
}


def _format_default(key: Key) -> str:
    if key.default is REQUIRED:
        return "required"
    if isinstance(key.default, Derived):
        return key.default.text
    if key.default is None:
        return "omitted"
    return f"`{_toml_value(_plain(key.default))}`"


def reference_markdown() -> str:
    """The schema as Markdown tables: the generated part of ``docs/scenarios.md``."""
    out = [BEGIN_MARK, ""]
    for section in SECTIONS:
        keys = keys_of(section)
        if not keys:
            continue
        if section.startswith("tasks."):
            title = f"`[[tasks]]` with `type = \"{section.split('.', 1)[1]}\"`"
        else:
            title = _TITLES[section]
        out += [f"### {title}", "", "| key | type | unit | default | allowed | meaning |",
                "|---|---|---|---|---|---|"]
        for key in keys:
            doc = key.doc
            if key.when is not None:
                doc += f" Only when `{key.when[0]}` is " + " or ".join(f"`{v}`" for v in key.when[1]) + "."
            cells = [f"`{key.dotted}`", key.type, key.unit or "-", _format_default(key), key.allowed, doc]
            out.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
        out.append("")
    out.append(END_MARK)
    return "\n".join(out) + "\n"


def update_reference_page(path: str | Path) -> bool:
    """Rewrite the generated part of the reference page; True if it changed."""
    path = Path(path)
    text = path.read_text()
    head, rest = text.split(BEGIN_MARK, 1)
    _, tail = rest.split(END_MARK, 1)
    new = head + reference_markdown().rstrip("\n") + tail
    if new != text:
        path.write_text(new)
    return new != text

