r"""Value parsers of the scenario schema: ``(value, context) -> normalized value``, or raise :class:`BadValue` naming what is allowed."""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vlink.vocabulary import COORDINATES, PROXIMITY_FORMS

PACKAGE_DIR = Path(__file__).resolve().parents[1]  # the vlink package: scenarios/ and urdf/ ship there
SCENARIO_DIR = PACKAGE_DIR / "scenarios"

# "auto" picks the form each method can use (vlink.vocabulary.FORM_FOR_METHOD): paper ->
# force (eqs. 6-9), priority -> distance (a 1-D equality task along v), hqp -> damper.
FORMS = ("auto", *PROXIMITY_FORMS)

# Longest run a scenario may ask for, in control steps, unless its max_steps key raises
# the limit (the soak runs 200,000; the log is streamed, so memory does not grow).
MAX_STEPS = 1_000_000
# The highest max_steps a scenario may set (about 300 MB of streamed log on disk per
# million planar steps: a run past this is a mistake, not an experiment).
MAX_STEPS_LIMIT = 100_000_000

# Ranges of the physical keys: a value past them is not a scene a camera on
# a robot could be in, and finite absurd values (1e300) overflow the geometry or make
# every QP ill-conditioned. docs/scenarios.md lists each key's range.
POSITION_LIMIT = 1_000.0      # [m] |coordinate| of a position, offset, centre
SIZE_LIMIT = 100.0            # [m] obstacle sizes, circle radius, depth range, distances
SPEED_LIMIT = 50.0            # [m/s] target and obstacle speeds
ANGULAR_SPEED_LIMIT = 100.0   # [rad/s] the circle's rate
ANGLE_LIMIT = 2.0 * math.pi   # [rad] |angle| of an orientation, phase or relative pose
GAIN_LIMIT = 1_000.0          # [1/s] task gains; F_max
TIME_LIMIT = 1_000_000.0      # [s] durations and event times
RANGE_NOISE_LIMIT = 10.0      # [m] std of the range noise and outliers
ANGLE_NOISE_LIMIT = math.pi   # [rad] std of the angle noise and outliers
SIGMA_RANGE = (1e-3, SIZE_LIMIT)  # [m] sigma of eq. (8): below 1 mm exp(-L^2/2 sigma^2) underflows
DAMPING_LIMIT = 1_000.0       # lambda of damped least squares
# A run's damping of the closed forms (paper, priority): singular-value dependent, 0 while a
# level's smallest kept singular value is >= the threshold, up to the damping at a singularity.
# Measured (issue 17, item 6c): a UR5 between two pillars, priority, 9 close pairs with singular
# values down to 1e-3 asked ~40 rad/s undamped (commands scaled to ~4 %); with 0.2 / 0.2 it asks
# ~0.3 rad/s, unscaled, the target in view throughout; in the bundled scenarios the counts and
# visible fractions are unchanged, the other metrics move by less than 0.2 %.
DEFAULT_DAMPING = 0.2
DEFAULT_DAMPING_THRESHOLD = 0.2
WEIGHT_RANGE = (1e-6, 1e6)    # joint weights W
NAME_LENGTH = 64              # characters of a name (it names a folder and files)
FOLDER_LENGTH = 200           # characters of output.folder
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


class BadValue(Exception):
    """Raised by a parser; turned into a ScenarioError with the file and the key."""

    def __init__(self, allowed: str, value: Any = MISSING) -> None:
        super().__init__(allowed)
        self.allowed = allowed
        self.value = value


# -- parsers: (value, context) -> normalized value, or raise BadValue(allowed) -------------------


def parse_number(low: float | None = None, high: float | None = None, *, low_open: bool = False,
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
            raise BadValue(allowed)
        if integer and not isinstance(value, int):
            raise BadValue(allowed)
        if not math.isfinite(value):
            raise BadValue(allowed + " (finite)")
        if low is not None and (value <= low if low_open else value < low):
            raise BadValue(allowed)
        if high is not None and (value >= high if high_open else value > high):
            raise BadValue(allowed)
        return int(value) if integer else float(value)

    return parse


def parse_colour(value: Any, ctx: dict) -> tuple[float, float, float]:
    allowed = "an RGB colour: 3 numbers in [0, 1], e.g. [0.9, 0.08, 0.08]"
    if not isinstance(value, list) or len(value) != 3:
        raise BadValue(allowed)
    if any(isinstance(c, bool) or not isinstance(c, (int, float)) or not 0.0 <= c <= 1.0 for c in value):
        raise BadValue(allowed)
    return float(value[0]), float(value[1]), float(value[2])


def parse_locked_joints(value: Any, ctx: dict) -> dict[str, float | None]:
    """Names (locked at their neutral value: ``None`` here) or a table name -> value [rad or m]."""
    allowed = 'a list of joint names, or a table {name = value [rad or m]}'
    if isinstance(value, list):
        if not all(isinstance(name, str) and name for name in value) or len(set(value)) != len(value):
            raise BadValue(allowed + " (distinct, non-empty names)")
        return {name: None for name in value}
    if isinstance(value, dict):
        if not all(not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) for v in value.values()):
            raise BadValue(allowed + " (finite numbers)")
        return {str(name): float(v) for name, v in value.items()}
    raise BadValue(allowed)


def parse_boolean(value: Any, ctx: dict) -> bool:
    if not isinstance(value, bool):
        raise BadValue("true or false")
    return value


def parse_choice(options: Sequence[str] | Callable[[dict], Sequence[str]]) -> Callable[[Any, dict], str]:
    def parse(value: Any, ctx: dict) -> str:
        allowed = options(ctx) if callable(options) else options
        if not isinstance(value, str) or value not in allowed:
            raise BadValue("one of " + ", ".join(repr(a) for a in allowed))
        return value

    return parse


def parse_text(value: Any, ctx: dict) -> str:
    if not isinstance(value, str):
        raise BadValue("a string")
    return value


def parse_name(value: Any, ctx: dict) -> str:
    if not isinstance(value, str) or not NAME_PATTERN.match(value) or len(value) > NAME_LENGTH:
        raise BadValue(f"a name of at most {NAME_LENGTH} letters, digits, '_', '-', '.' (it names the output folder)")
    return value


def parse_vector(length: int | Callable[[dict], int] | None = None, *, nonnegative: bool = False,
            positive: bool = False, what: str = "numbers",
            limit: float | Sequence[float] | None = None) -> Callable[[Any, dict], tuple[float, ...]]:
    """A list of finite numbers; ``limit``: the largest magnitude allowed (one, or one per entry)."""
    def parse(value: Any, ctx: dict) -> tuple[float, ...]:
        size = length(ctx) if callable(length) else length
        sign = " > 0" if positive else " >= 0" if nonnegative else ""
        allowed = f"a list of {size if size is not None else ''} {what}{sign}".replace("  ", " ")
        if limit is not None:
            allowed += f" of magnitude <= {_limits_text(limit)}"
        if not isinstance(value, list) or (size is not None and len(value) != size):
            raise BadValue(allowed)
        out = []
        for i, item in enumerate(value):
            if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(item):
                raise BadValue(allowed + " (finite)")
            if (positive and item <= 0) or (nonnegative and item < 0):
                raise BadValue(allowed)
            if limit is not None and abs(item) > _limit_at(limit, i):
                raise BadValue(allowed)
            out.append(float(item))
        return tuple(out)

    return parse


def _limit_at(limit: float | Sequence[float], i: int) -> float:
    if isinstance(limit, (int, float)):
        return float(limit)
    return float(limit[min(i, len(limit) - 1)])


def _limits_text(limit: float | Sequence[float]) -> str:
    if isinstance(limit, (int, float)):
        return f"{limit:g}"
    return "[" + ", ".join(f"{x:g}" for x in limit) + "]"


def parse_bounded(low: float, high: float, *, low_open: bool = False, integer: bool = False) -> Callable[[Any, dict], Any]:
    """A number in ``[low, high]`` (``(low, high]`` with ``low_open``): :func:`parse_number` with both ends."""
    return parse_number(low, high, low_open=low_open, integer=integer)


def parse_magnitude(limit: float) -> Callable[[Any, dict], Any]:
    """A number in ``[-limit, limit]``."""
    return parse_number(-limit, limit)


def dimension_of(ctx: dict) -> int:
    return 2 if ctx["kind"] == "planar" else 3


def parse_position(value: Any, ctx: dict) -> tuple[float, ...]:
    return parse_vector(dimension_of, what="coordinates [m] (x, y) planar, (x, y, z) spatial",
                        limit=POSITION_LIMIT)(value, ctx)


def parse_position3(value: Any, ctx: dict) -> tuple[float, ...]:
    return parse_vector(3, what="coordinates (x, y, z) [m]", limit=POSITION_LIMIT)(value, ctx)


def parse_velocity(value: Any, ctx: dict) -> tuple[float, ...]:
    return parse_vector(dimension_of, what="components [m/s] (x, y) planar, (x, y, z) spatial",
                        limit=SPEED_LIMIT)(value, ctx)


def parse_velocity3(value: Any, ctx: dict) -> tuple[float, ...]:
    return parse_vector(3, what="components (x, y, z) [m/s]", limit=SPEED_LIMIT)(value, ctx)


def parse_noise(value: Any, ctx: dict) -> tuple[float, ...]:
    """Standard deviations, range [m] first, then the angles [rad]: each within its limit."""
    return parse_vector(noise_length, nonnegative=True, limit=(RANGE_NOISE_LIMIT, ANGLE_NOISE_LIMIT))(value, ctx)


def parse_points(value: Any, ctx: dict) -> tuple[tuple[float, ...], ...]:
    allowed = f"a list of at least 2 points, each a list of {dimension_of(ctx)} coordinates [m]"
    if not isinstance(value, list) or len(value) < 2:
        raise BadValue(allowed)
    try:
        return tuple(parse_position(point, ctx) for point in value)
    except BadValue:
        raise BadValue(allowed) from None


def parse_times(value: Any, ctx: dict) -> tuple[float, ...]:
    times = parse_vector(None, nonnegative=True, what="times [s]", limit=TIME_LIMIT)(value, ctx)
    if len(times) < 2 or any(b <= a for a, b in zip(times, times[1:])):
        raise BadValue("a list of at least 2 strictly increasing times >= 0 [s], one per point")
    return times


def parse_fov(value: Any, ctx: dict) -> tuple[float, float]:
    allowed = ("one angle in (0, 360) [deg]" if ctx["kind"] == "planar"
               else "[horizontal, vertical] in (0, 360) x (0, 180) [deg], or one angle for both")
    if isinstance(value, list):
        if ctx["kind"] == "planar" or len(value) != 2:
            raise BadValue(allowed)
        pair = parse_vector(2)(value, ctx)
    else:
        one = parse_number()(value, ctx) if not isinstance(value, bool) and isinstance(value, (int, float)) else None
        if one is None:
            raise BadValue(allowed)
        pair = (one, one)
    if not (0.0 < pair[0] < 360.0 and 0.0 < pair[1] < 180.0):
        raise BadValue(allowed)
    return float(pair[0]), float(pair[1])


def parse_interval(value: Any, ctx: dict) -> tuple[float, float]:
    allowed = f"[near, far] with 0 <= near < far <= {SIZE_LIMIT:g} [m]"
    try:
        pair = parse_vector(2, nonnegative=True)(value, ctx)
    except BadValue:
        raise BadValue(allowed) from None
    if not pair[0] < pair[1] <= SIZE_LIMIT:
        raise BadValue(allowed)
    return float(pair[0]), float(pair[1])


def parse_axis(value: Any, ctx: dict) -> tuple[float, ...]:
    axis = parse_vector(3, limit=POSITION_LIMIT)(value, ctx)
    if math.hypot(*axis) < 1e-9:
        raise BadValue(f"a non-zero vector (x, y, z) of entries of magnitude <= {POSITION_LIMIT:g}")
    return axis


def parse_robot_model(value: Any, ctx: dict) -> str:
    """A bundled or example-robot-data name, or a URDF path (see the module docstring)."""
    from vlink.model.robot import bundled_robot_names, example_robot_data_names

    if not isinstance(value, str) or not value:
        raise BadValue("a robot name or a URDF path")
    if not (value.lower().endswith((".urdf", ".xml")) or "/" in value or "\\" in value):
        names = bundled_robot_names() + example_robot_data_names()
        if value not in names:
            raise BadValue("a bundled robot (" + ", ".join(bundled_robot_names())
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
            raise BadValue("a URDF path inside the scenario's folder or vlink's package data, or an absolute path")
        resolved = next((c for c in inside if c.is_file()), inside[0])
    if not resolved.is_file():
        raise BadValue(f"an existing URDF file (no file at {str(resolved)!r})")
    return str(resolved)


def robot_of(ctx: dict) -> Any:
    return ctx["robot"]


def parse_frame(value: Any, ctx: dict) -> str:
    frames = sorted(robot_of(ctx).frames)
    if not isinstance(value, str) or value not in frames:
        shown = ", ".join(frames[:40]) + (", ..." if len(frames) > 40 else "")
        raise BadValue(f"a frame of robot {robot_of(ctx).name!r}: {shown}")
    return value


def collision_names(robot: Any) -> list[str]:
    """The names a line of sight can leave out: the robot's links that have collision
    geometry, then the geometries themselves (what :class:`vlink.DistanceQuery`'s
    ``exclude`` takes)."""
    model, objects = robot.model, robot.collision_model.geometryObjects
    links = [str(model.frames[o.parentFrame].name) if o.parentFrame < len(model.frames)
             else str(model.names[o.parentJoint]) for o in objects]
    return list(dict.fromkeys(links)) + [str(o.name) for o in objects if str(o.name) not in links]


def parse_line_of_sight_exclude(value: Any, ctx: dict) -> tuple[str, ...]:
    """Distinct names of links or collision geometries of the robot."""
    names = collision_names(robot_of(ctx))
    shown = ", ".join(names[:60]) + (", ..." if len(names) > 60 else "")
    allowed = f"a list of distinct link or collision geometry names of robot {robot_of(ctx).name!r}: {shown}"
    if not isinstance(value, list) or not all(isinstance(name, str) for name in value) \
            or len(set(value)) != len(value):
        raise BadValue(allowed)
    unknown = [name for name in value if name not in names]
    if unknown:
        raise BadValue(f"{allowed} (not among them: {', '.join(unknown)})")
    return tuple(value)


def parse_configuration(value: Any, ctx: dict) -> tuple[float, ...]:
    robot = robot_of(ctx)
    try:
        q = parse_vector(robot.nq, what="joint values [rad or m]", limit=POSITION_LIMIT)(value, ctx)
    except BadValue as bad:  # say which joints, in order, so a q0 can be written against them
        raise BadValue(f"{bad.allowed}, in the order of {robot.name!r}'s coordinates: "
                       + ", ".join(robot.coordinate_names)) from None
    lower, upper = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    for i, (low, x, high) in enumerate(zip(lower, q, upper)):
        if x < low - LIMIT_TOLERANCE or x > high + LIMIT_TOLERANCE:
            name = robot.model.names[int(np.searchsorted(robot.model.idx_qs, i, side="right")) - 1]
            raise BadValue(f"values within the joint limits (entry {i} ({name}) must be in [{low:g}, {high:g}])")
    return q


def parse_weights(value: Any, ctx: dict) -> tuple[float, ...]:
    robot_nv, virtual = robot_of(ctx).nv, dimension_of(ctx)
    allowed = f"{robot_nv} (robot) or {robot_nv + virtual} (robot + virtual joints) numbers > 0"
    if not isinstance(value, list) or len(value) not in (robot_nv, robot_nv + virtual):
        raise BadValue(allowed)
    low, high = WEIGHT_RANGE
    weights = parse_vector(None, positive=True)(value, ctx)
    if any(not low <= w <= high for w in weights):
        raise BadValue(f"{allowed}, each in [{low:g}, {high:g}]")
    return weights + (1.0,) * (robot_nv + virtual - len(weights))


def parse_select(value: Any, ctx: dict) -> tuple[str, ...]:
    names = COORDINATES[ctx["kind"]]
    allowed = "a non-empty list of distinct names from " + ", ".join(repr(n) for n in names)
    if not isinstance(value, list) or not value or len(set(map(str, value))) != len(value):
        raise BadValue(allowed)
    if any(not isinstance(item, str) or item not in names for item in value):
        raise BadValue(allowed)
    return tuple(n for n in names if n in value)  # the coordinates' order


def parse_output_folder(value: Any, ctx: dict) -> str:
    """A run folder confined to the working directory (a scenario file must not write elsewhere)."""
    from vlink.exceptions import InvalidInput
    from vlink.outputs import confined_folder

    try:
        confined_folder(value, length=FOLDER_LENGTH)
    except InvalidInput as error:
        raise BadValue(error.allowed) from None
    return value


def noise_length(ctx: dict) -> int:
    return dimension_of(ctx)


@functools.lru_cache(maxsize=16)
def cached_robot(model: str, mobile_base: str, locked_joints: tuple[tuple[str, float | None], ...] = ()) -> Any:
    """The robot of a scenario's ``[robot]``, loaded once per (model, base, locked joints)."""
    from vlink.model.robot import load_robot, lock_joints

    if locked_joints:
        return lock_joints(cached_robot(model, mobile_base), dict(locked_joints))
    return load_robot(model, mobile_base=mobile_base)

