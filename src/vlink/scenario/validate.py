r"""Validation of a parsed TOML document against :data:`vlink.scenario.schema.SCHEMA`: every problem a :class:`vlink.ScenarioError` naming the file and the dotted key."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

from vlink.exceptions import InvalidInput, ScenarioError, VlinkError
from vlink.scenario.config import EstimatorConfig, FaultsConfig, OutputConfig, RobotConfig, Scenario, SensorConfig, SimulatorConfig, SolverConfig, TargetConfig, TaskConfig, VirtualLinkConfig
from vlink.scenario.parsers import (
    MAX_STEPS_LIMIT,
    MISSING,
    REQUIRED,
    BadValue,
    Derived,
    cached_robot,
    parse_choice,
)
from vlink.vocabulary import TASK_TYPES
from vlink.scenario.schema import SUBTABLES, TOP_TABLES, Key, keys_of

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
            except BadValue as bad:
                raise _fail(ctx, where, raw[key.name], bad.allowed) from None
        elif key.default is REQUIRED:
            raise _fail(ctx, where, MISSING, f"required: {key.allowed}")
        elif isinstance(key.default, Derived):
            local[key.name] = key.default.compute({**ctx, **local})
        else:
            local[key.name] = key.default
    return local


def validate_document(data: dict[str, Any], source: str, base_dir: Path, stem: str) -> Scenario:
    ctx: dict[str, Any] = _Context(source=source, base_dir=base_dir, stem=stem)
    # Top level: the scalars, the tables, the arrays of tables.
    top_known = {k.name for k in keys_of("")} | set(TOP_TABLES) | {"obstacles", "tasks"}
    for name in data:
        if name not in top_known:
            raise _fail(ctx, name, data[name], "a known key or table; the top level takes: "
                        + ", ".join(sorted(top_known)))
    top = _section({k: v for k, v in data.items() if k in {key.name for key in keys_of("")}}, "", "", ctx)
    if top["duration"] < top["dt"]:
        raise _fail(ctx, "duration", top["duration"], f"a number >= dt ({top['dt']:g} s)")
    if round(top["duration"] / top["dt"]) > top["max_steps"]:
        raise _fail(ctx, "duration", top["duration"],
                    f"at most max_steps = {top['max_steps']} steps of dt = {top['dt']:g} s "
                    f"({top['max_steps'] * top['dt']:g} s); raise max_steps (up to {MAX_STEPS_LIMIT}) for a longer run")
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
    for key in robot_keys[:3]:  # model, mobile_base, locked_joints: the robot the other keys are checked on
        if key.name in robot_raw:
            try:
                head[key.name] = key.parse(robot_raw[key.name], ctx)
            except BadValue as bad:
                raise _fail(ctx, f"robot.{key.name}", robot_raw[key.name], bad.allowed) from None
        elif key.default is REQUIRED:
            raise _fail(ctx, f"robot.{key.name}", MISSING, f"required: {key.allowed}")
        else:
            head[key.name] = key.default
    try:
        ctx["robot"] = cached_robot(head["model"], head["mobile_base"])
    except InvalidInput as error:
        if error.name != "mobile_base":
            raise _fail(ctx, "robot.model", robot_raw.get("model"), f"a loadable robot ({error})") from None
        raise _fail(ctx, "robot.mobile_base", head["mobile_base"], f"{error.allowed} ({error})") from None
    except VlinkError as error:
        raise _fail(ctx, "robot.model", robot_raw.get("model"), f"a loadable robot ({error})") from None
    if head["locked_joints"]:
        robot_raw = _with_locked_joints(robot_raw, head, ctx)
    robot_section = _section(robot_raw, "robot", "robot.", ctx)
    # The values the robot was locked at (neutral ones resolved), so a dumped scenario says them.
    robot_section["locked_joints"] = dict(ctx["robot"].locked_joints) if head["locked_joints"] else {}
    ctx.update(q0=robot_section["q0"], camera=robot_section["camera"])

    link = _section(data.get("virtual_link", {}), "virtual_link", "virtual_link.", ctx)
    ctx.update(kind=link["kind"], depth_range=link["depth_range"])

    target_raw = data.get("target", MISSING)
    if target_raw is MISSING:
        raise _fail(ctx, "target", MISSING, "a [target] table with at least start = [...]")
    target = _section(target_raw, "target", "target.", ctx, subtables=SUBTABLES["target"])
    estimator = _section(target_raw.get("estimator", {}), "target.estimator", "target.estimator.", ctx)
    _check_waypoints(target, ctx)

    sensor_raw = data.get("sensor", {})
    sensor = _section(sensor_raw, "sensor", "sensor.", ctx, subtables=SUBTABLES["sensor"])
    faults = _section(sensor_raw.get("faults", {}), "sensor.faults", "sensor.faults.", ctx)

    ctx.update(fov=link["fov"])
    simulator = _section(data.get("simulator", {}), "simulator", "simulator.", ctx)
    if simulator["engine"] == "mujoco" and simulator["timestep"] > top["dt"]:
        raise _fail(ctx, "simulator.timestep", simulator["timestep"], f"at most dt ({top['dt']} s)")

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
        simulator=SimulatorConfig(**simulator),
        obstacles=obstacles,
        tasks=tasks,
        solver=SolverConfig(**solver),
        output=OutputConfig(**output),
        source=source,
        description=top["description"],
        max_steps=top["max_steps"],
    )


def _with_locked_joints(robot_raw: dict[str, Any], head: dict[str, Any], ctx: dict) -> dict[str, Any]:
    """Lock ``robot.locked_joints`` (ctx["robot"] becomes the reduced robot) and return the
    ``[robot]`` table to validate against it. A ``q0`` of the whole robot (every joint, the
    locked ones too) is taken as it is meant: the joints locked by name keep its values, and
    the rest of it is the reduced robot's ``q0``."""
    full = ctx["robot"]
    locked = dict(head["locked_joints"])
    given = robot_raw.get("q0")
    raw_q0: list[Any] = given if isinstance(given, list) else []
    whole_q0 = bool(raw_q0) and len(raw_q0) == full.model.nq
    names = [str(full.model.names[i]) for i in range(1, full.model.njoints)]
    if whole_q0:
        for name, value in locked.items():
            if value is None and name in names:
                index = full.model.joints[full.model.getJointId(name)].idx_q
                number = raw_q0[index]
                if not isinstance(number, bool) and isinstance(number, (int, float)):
                    locked[name] = float(number)
    try:
        robot = cached_robot(head["model"], head["mobile_base"], tuple(locked.items()))
    except VlinkError as error:
        raise _fail(ctx, "robot.locked_joints", robot_raw.get("locked_joints"), str(error)) from None
    ctx["robot"] = robot
    if not whole_q0:
        return robot_raw
    kept = []
    for joint_id in range(1, robot.model.njoints):
        joint = full.model.joints[full.model.getJointId(robot.model.names[joint_id])]
        kept += list(range(joint.idx_q, joint.idx_q + joint.nq))
    return {**robot_raw, "q0": [raw_q0[i] for i in kept]}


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
            type_ = parse_choice(TASK_TYPES)(type_, ctx)
        except BadValue as bad:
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


def set_dotted(data: dict[str, Any], key: str, value: Any, source: str) -> None:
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


def base_dir_of(source: str) -> Path:
    path = Path(source)
    return path.parent if source != "<string>" and path.exists() else Path.cwd()
