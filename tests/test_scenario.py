"""Scenario files: the schema, its reference page, bad input, bundled scenarios, trajectories."""

from __future__ import annotations

import ast
import copy
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import vlink
import vlink.scenario as vs

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "scenarios.md"
SAMM_Q0 = [0.0, 0.15005, 0.0, 0.0, 1.22173, -3.368485, 0.0, 0.575959, -1.570796]


# -- helpers --------------------------------------------------------------------------------


def toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise TypeError(value)


def to_toml(data: dict[str, Any]) -> str:
    """A small TOML writer for test data: scalars, tables, sub-tables, arrays of tables."""
    lines: list[str] = []

    def is_table_array(value: Any) -> bool:
        return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)

    def emit(table: dict[str, Any], prefix: str) -> None:
        for key, value in table.items():
            if not isinstance(value, dict) and not is_table_array(value):
                lines.append(f"{key} = {toml_value(value)}")
        for key, value in table.items():
            if isinstance(value, dict):
                lines.append(f"\n[{prefix}{key}]")
                emit(value, f"{prefix}{key}.")
        for key, value in table.items():
            if is_table_array(value):
                for item in value:
                    lines.append(f"\n[[{prefix}{key}]]")
                    emit(item, f"{prefix}{key}.")

    emit(data, "")
    return "\n".join(lines) + "\n"


def samm_data() -> dict[str, Any]:
    return {
        "name": "test-samm",
        "dt": 0.01,
        "duration": 1.0,
        "robot": {"model": "samm", "q0": list(SAMM_Q0)},
        "virtual_link": {"kind": "spatial"},
        "target": {"trajectory": "linear", "start": [2.6, -1.0, 1.0], "velocity": [0.0, 0.15, 0.0]},
        "obstacles": [{"shape": "cylinder", "radius": 0.12, "length": 2.0, "position": [1.7, 0.0, 1.0]}],
        "tasks": [{"type": "closure"}, {"type": "tracking", "range_goal": 1.5}],
    }


def planar_data() -> dict[str, Any]:
    return {
        "name": "test-planar",
        "robot": {"model": "planar3"},
        "virtual_link": {"kind": "planar", "fov": 120.0, "depth_range": [0.05, 5.0]},
        "target": {"trajectory": "static", "start": [2.0, 0.3]},
        "tasks": [{"type": "closure"}, {"type": "tracking", "range_goal": 1.0}],
    }


TARGETS = {
    "static": {"trajectory": "static", "start": [2.6, -1.0, 1.0]},
    "linear": {"trajectory": "linear", "start": [2.6, -1.0, 1.0], "velocity": [0.0, 0.15, 0.0]},
    "circle": {"trajectory": "circle", "center": [2.0, 0.0, 1.0], "radius": 0.5, "angular_velocity": 0.2},
    "waypoints": {"trajectory": "waypoints", "points": [[2.6, -1.0, 1.0], [2.6, 1.0, 1.0]], "speed": 0.1},
}
OBSTACLES = {
    "sphere": {"shape": "sphere", "radius": 0.1},
    "box": {"shape": "box", "size": [0.2, 0.2, 0.2]},
    "capsule": {"shape": "capsule", "radius": 0.1, "length": 0.5},
    "cylinder": {"shape": "cylinder", "radius": 0.1, "length": 0.5},
}


def load(data: dict[str, Any], source: str = "<test>") -> vs.Scenario:
    return vs.loads_scenario(to_toml(data), source=source)


def data_with_key(key: vs.Key) -> tuple[dict[str, Any], Any]:
    """A valid scenario that sets ``key`` to its example value, and a path to read it back."""
    planar = key.when is not None and key.when[0] == "kind" and "planar" in key.when[1]
    data = planar_data() if planar else samm_data()
    value = copy.deepcopy(key.example)
    section = key.section
    if section == "":
        data[key.name] = value
        return data, (key.name,)
    if section in ("robot", "virtual_link", "sensor", "simulator", "solver", "output"):
        data.setdefault(section, {})[key.name] = value
        return data, (section, key.name)
    if section == "target":
        trajectory = key.when[1][0] if key.when else "linear"
        data["target"] = copy.deepcopy(TARGETS[trajectory])
        if key.name == "times":
            del data["target"]["speed"]
        data["target"][key.name] = value
        return data, ("target", key.name)
    if section in ("target.estimator", "sensor.faults"):
        outer, inner = section.split(".")
        data.setdefault(outer, {}).setdefault(inner, {})[key.name] = value
        return data, (outer, inner, key.name)
    if section == "obstacles":
        shape = key.when[1][0] if key.when else "cylinder"
        obstacle = copy.deepcopy(OBSTACLES[shape])
        obstacle[key.name] = value
        data["obstacles"] = [obstacle]
        return data, ("obstacles", 0, key.name)
    if section == "tasks":
        data["tasks"][1][key.name] = value
        return data, ("tasks", 1, key.name)
    type_ = section.split(".", 1)[1]
    if type_ == "closure":
        data["tasks"][0][key.name] = value
        return data, ("tasks", 0, key.name)
    task = {"type": type_, key.name: value}
    if type_ == "visibility" and key.name == "safety":
        task["influence"] = 0.5
    data["tasks"].append(task)
    return data, ("tasks", len(data["tasks"]) - 1, key.name)


def read_back(scenario: vs.Scenario, path: tuple) -> Any:
    if path[0] == "obstacles":
        return scenario.obstacles[path[1]][path[2]]
    if path[0] == "tasks":
        task = scenario.tasks[path[1]]
        return {"type": task.type, "level": task.level}.get(path[2], None) if path[2] in ("type", "level") \
            else task.params[path[2]]
    node: Any = scenario
    for part in path:
        node = getattr(node, part)
    return node


def plain(value: Any) -> Any:
    if isinstance(value, (tuple, list)):
        return [plain(v) for v in value]
    return value


# -- the schema and its page -----------------------------------------------------------------


def test_reference_page_matches_the_schema():
    text = DOCS.read_text()
    assert vs.BEGIN_MARK in text and vs.END_MARK in text
    generated = text[text.index(vs.BEGIN_MARK): text.index(vs.END_MARK) + len(vs.END_MARK)] + "\n"
    assert generated == vs.reference_markdown(), (
        "docs/scenarios.md is out of date: run "
        "python -c \"import vlink.scenario as s; s.update_reference_page('docs/scenarios.md')\""
    )


def test_reference_page_lists_every_key_once_per_table():
    text = DOCS.read_text()
    block = text[text.index(vs.BEGIN_MARK): text.index(vs.END_MARK)]
    documented = []
    title = None
    for line in block.splitlines():
        if line.startswith("### "):
            title = line
        match = re.match(r"^\| `([^`]+)` \|", line)
        if match:
            documented.append((title, match.group(1)))
    assert [key for _, key in documented] == [key.dotted for key in vs.SCHEMA]
    assert len(set(documented)) == len(documented)
    # Every row shows a unit, a default and what is allowed.
    for key in vs.SCHEMA:
        assert key.allowed and key.doc and key.type, key


def test_the_page_example_loads_and_uses_every_section():
    text = DOCS.read_text()
    example = text.split("## A full example", 1)[1].split("```toml\n", 1)[1].split("```", 1)[0]
    scenario = vs.loads_scenario(example, source="docs/scenarios.md")
    assert scenario.name == "samm-visibility-example"
    assert [t.type for t in scenario.tasks][:2] == ["closure", "visibility"]
    assert {o["shape"] for o in scenario.obstacles} == {"cylinder", "box"}
    assert scenario.tasks[1].level == scenario.tasks[2].level == 1


def test_the_page_states_the_defaults_the_code_has():
    scenario = load(samm_data())
    sections = {"solver": scenario.solver, "sensor.faults": scenario.sensor.faults,
                "target.estimator": scenario.target.estimator, "simulator": scenario.simulator}
    for key in vs.keys_of("solver") + vs.keys_of("sensor.faults") + vs.keys_of("target.estimator") \
            + vs.keys_of("simulator"):
        if key.default is None or isinstance(key.default, vs.Derived):
            continue
        section = sections[key.section]
        assert plain(getattr(section, key.name)) == plain(key.default), key.dotted


@pytest.mark.parametrize("key", vs.SCHEMA, ids=lambda k: f"{k.section or 'top'}.{k.name}")
def test_every_documented_key_is_accepted(key):
    data, path = data_with_key(key)
    scenario = load(data)
    value = read_back(scenario, path)
    if key.name == "select":
        assert list(value) == sorted(key.example, key=("pan", "tilt", "range").index)
    elif key.name == "weights":
        assert list(value[: len(key.example)]) == key.example
    elif key.name == "level":
        assert value == 1  # renumbered densely: closure 0, then this task
    elif key.name == "fov" and not isinstance(key.example, list):
        assert value == (key.example, key.example)
    elif key.name == "locked_joints":  # names in, name -> the value it is locked at out (from q0 here)
        assert list(value) == key.example and all(isinstance(v, float) for v in value.values())
    else:
        assert plain(value) == plain(key.example)


SECTIONS_FOR_UNKNOWN = [
    ("top", lambda d: d, "bogus_key"),
    ("robot", lambda d: d["robot"], "robot.bogus_key"),
    ("virtual_link", lambda d: d["virtual_link"], "virtual_link.bogus_key"),
    ("target", lambda d: d["target"], "target.bogus_key"),
    ("target.estimator", lambda d: d["target"].setdefault("estimator", {}), "target.estimator.bogus_key"),
    ("sensor", lambda d: d.setdefault("sensor", {}), "sensor.bogus_key"),
    ("sensor.faults", lambda d: d.setdefault("sensor", {}).setdefault("faults", {}), "sensor.faults.bogus_key"),
    ("obstacles", lambda d: d["obstacles"][0], "obstacles[0].bogus_key"),
    ("simulator", lambda d: d.setdefault("simulator", {}), "simulator.bogus_key"),
    ("solver", lambda d: d.setdefault("solver", {}), "solver.bogus_key"),
    ("output", lambda d: d.setdefault("output", {}), "output.bogus_key"),
] + [
    (f"tasks.{type_}", type_, "tasks[2].bogus_key") for type_ in vs.TASK_TYPES if type_ != "closure"
] + [("tasks.closure", "closure", "tasks[0].bogus_key")]


@pytest.mark.parametrize("section, where, dotted", SECTIONS_FOR_UNKNOWN, ids=[s[0] for s in SECTIONS_FOR_UNKNOWN])
def test_every_undocumented_key_is_refused_with_its_name(section, where, dotted):
    data = samm_data()
    if callable(where):
        where(data)["bogus_key"] = 1.0
    elif where == "closure":
        data["tasks"][0]["bogus_key"] = 1.0
    else:
        data["tasks"].append({"type": where, "bogus_key": 1.0})
    with pytest.raises(vlink.ScenarioError) as caught:
        load(data, source="unknown.toml")
    error = caught.value
    assert error.key == dotted
    assert "bogus_key" in str(error) and "unknown.toml" in str(error)
    assert error.value == 1.0 and error.allowed


def test_a_key_of_another_variant_is_refused():
    data = samm_data()
    data["obstacles"][0]["size"] = [1.0, 1.0, 1.0]  # a cylinder has no size
    with pytest.raises(vlink.ScenarioError, match="applies only when shape is 'box'") as caught:
        load(data)
    assert caught.value.key == "obstacles[0].size"


# -- bad input: one table of cases -----------------------------------------------------------


def _set(path: str, value: Any):
    def mutate(data: dict[str, Any]) -> None:
        parts = re.findall(r"[^.\[\]]+|\[\d+\]", path)
        node: Any = data
        for part in parts[:-1]:
            node = node[int(part[1:-1])] if part.startswith("[") else node.setdefault(part, {})
        node[parts[-1]] = value
    return mutate


def _delete(path: str):
    def mutate(data: dict[str, Any]) -> None:
        section, key = path.split(".")
        del data[section][key]
    return mutate


def _replace(section: str, value: Any):
    def mutate(data: dict[str, Any]) -> None:
        data[section] = value
    return mutate


def _tasks(*tasks: dict[str, Any]):
    def mutate(data: dict[str, Any]) -> None:
        data["tasks"] = list(tasks)
    return mutate


BAD_TOML = [
    ("toml-syntax", "dt = \n", ""),
    ("toml-duplicate-key", "dt = 0.01\ndt = 0.02\n", ""),
    ("toml-unclosed-table", "[robot\nmodel = 'samm'\n", ""),
    ("toml-bad-string", "name = 'a\n", ""),
    ("nan-dt", None, "dt"),
    ("inf-start", None, "target.start"),
]

BAD_CASES = [
    # (id, mutation, dotted key named by the error)
    ("negative-dt", _set("dt", -0.01), "dt"),
    ("zero-dt", _set("dt", 0.0), "dt"),
    ("dt-as-string", _set("dt", "0.01"), "dt"),
    ("dt-as-bool", _set("dt", True), "dt"),
    ("dt-too-large", _set("dt", 5.0), "dt"),
    ("duration-below-dt", _set("duration", 0.001), "duration"),
    ("seed-float", _set("seed", 1.5), "seed"),
    ("seed-negative", _set("seed", -1), "seed"),
    ("name-with-slash", _set("name", "../evil"), "name"),
    ("unknown-top-key", _set("colour", "red"), "colour"),
    ("robot-missing", lambda d: d.pop("robot"), "robot"),
    ("robot-not-a-table", _replace("robot", "samm"), "robot"),
    ("robot-unknown-name", _set("robot.model", "nosuchbot"), "robot.model"),
    ("robot-model-missing-file", _set("robot.model", "missing.urdf"), "robot.model"),
    ("robot-model-escapes-folder", _set("robot.model", "../../../../etc/robot.urdf"), "robot.model"),
    ("robot-model-not-a-string", _set("robot.model", 3), "robot.model"),
    ("mobile-base-enum", _set("robot.mobile_base", "tank"), "robot.mobile_base"),
    ("camera-frame-unknown", _set("robot.camera", "nocamera"), "robot.camera"),
    ("q0-wrong-length", _set("robot.q0", [0.0, 0.0]), "robot.q0"),
    ("q0-out-of-limits", _set("robot.q0", SAMM_Q0[:3] + [3.0] + SAMM_Q0[4:]), "robot.q0"),
    ("q0-not-numbers", _set("robot.q0", ["a"] * 9), "robot.q0"),
    ("kind-enum", _set("virtual_link.kind", "cubic"), "virtual_link.kind"),
    ("fov-zero", _set("virtual_link.fov", [0.0, 45.0]), "virtual_link.fov"),
    ("fov-one-item-list", _set("virtual_link.fov", [60.0]), "virtual_link.fov"),
    ("fov-too-wide", _set("virtual_link.fov", 400.0), "virtual_link.fov"),
    ("depth-range-reversed", _set("virtual_link.depth_range", [4.0, 0.3]), "virtual_link.depth_range"),
    ("depth-range-length", _set("virtual_link.depth_range", [0.3]), "virtual_link.depth_range"),
    ("los-radius-negative", _set("virtual_link.line_of_sight_radius", -0.1), "virtual_link.line_of_sight_radius"),
    ("target-missing", lambda d: d.pop("target"), "target"),
    ("trajectory-enum", _set("target.trajectory", "spiral"), "target.trajectory"),
    ("start-2d-for-spatial", _set("target.start", [1.0, 2.0]), "target.start"),
    ("start-missing", _delete("target.start"), "target.start"),
    ("velocity-on-static", _set("target.trajectory", "static"), "target.velocity"),
    ("circle-radius-zero", _replace("target", {**TARGETS["circle"], "radius": 0.0}), "target.radius"),
    ("circle-axis-zero", _replace("target", {**TARGETS["circle"], "axis": [0.0, 0.0, 0.0]}), "target.axis"),
    ("waypoints-speed-and-times", _replace("target", {**TARGETS["waypoints"], "times": [0.0, 1.0]}), "target.times"),
    ("waypoints-neither", _replace("target", {"trajectory": "waypoints", "points": [[1, 0, 1], [2, 0, 1]]}),
     "target.speed"),
    ("waypoints-times-decrease", _replace("target", {"trajectory": "waypoints", "points": [[1, 0, 1], [2, 0, 1]],
                                                     "times": [1.0, 0.5]}), "target.times"),
    ("waypoints-times-length", _replace("target", {"trajectory": "waypoints", "points": [[1, 0, 1], [2, 0, 1]],
                                                   "times": [0.0, 1.0, 2.0]}), "target.times"),
    ("waypoints-one-point", _replace("target", {"trajectory": "waypoints", "points": [[1, 0, 1]], "speed": 1.0}),
     "target.points"),
    ("velocity-known-string", _set("target.velocity_known", "yes"), "target.velocity_known"),
    ("hold-time-negative", _set("target.estimator.hold_time", -1.0), "target.estimator.hold_time"),
    ("estimator-not-a-table", _set("target.estimator", 3), "target.estimator"),
    ("noise-negative", _set("sensor.noise", [-0.1, 0.0, 0.0]), "sensor.noise"),
    ("noise-wrong-length", _set("sensor.noise", [0.0, 0.0]), "sensor.noise"),
    ("occlusion-not-bool", _set("sensor.occlusion", 1), "sensor.occlusion"),
    ("dropout-probability-above-1", _set("sensor.faults.dropout_probability", 1.5), "sensor.faults.dropout_probability"),
    ("burst-length-zero", _set("sensor.faults.burst_length", 0), "sensor.faults.burst_length"),
    ("obstacles-not-an-array", _replace("obstacles", {"shape": "sphere"}), "obstacles"),
    ("obstacle-shape-enum", _set("obstacles[0].shape", "cone"), "obstacles[0].shape"),
    ("obstacle-radius-missing", _replace("obstacles", [{"shape": "sphere"}]), "obstacles[0].radius"),
    ("obstacle-radius-negative", _set("obstacles[0].radius", -0.1), "obstacles[0].radius"),
    ("obstacle-position-length", _set("obstacles[0].position", [1.0, 2.0]), "obstacles[0].position"),
    ("obstacle-duplicate-name", _replace("obstacles", [{"shape": "sphere", "radius": 0.1, "name": "a"},
                                                       {"shape": "sphere", "radius": 0.2, "name": "a"}]),
     "obstacles[1].name"),
    ("tasks-missing", lambda d: d.pop("tasks"), "tasks"),
    ("tasks-empty", _replace("tasks", []), "tasks"),
    ("closure-not-first", _tasks({"type": "tracking"}, {"type": "closure"}), "tasks[1].type"),
    ("no-closure", _tasks({"type": "tracking"}), "tasks[0].type"),
    ("task-type-enum", _tasks({"type": "closure"}, {"type": "dance"}), "tasks[1].type"),
    ("task-type-missing", _tasks({"type": "closure"}, {"gain": 1.0}), "tasks[1].type"),
    ("task-gain-negative", _set("tasks[1].gain", -1.0), "tasks[1].gain"),
    ("range-goal-outside-depth-range", _set("tasks[1].range_goal", 9.0), "tasks[1].range_goal"),
    ("select-unknown-coordinate", _set("tasks[1].select", ["roll"]), "tasks[1].select"),
    ("select-theta-on-spatial", _set("tasks[1].select", ["theta"]), "tasks[1].select"),
    ("level-decreasing", _tasks({"type": "closure", "level": 3}, {"type": "tracking", "level": 1}), "tasks[1].level"),
    ("level-float", _set("tasks[1].level", 1.5), "tasks[1].level"),
    ("influence-below-safety", _tasks({"type": "closure"}, {"type": "visibility", "influence": 0.1, "safety": 0.2}),
     "tasks[1].influence"),
    ("form-enum", _tasks({"type": "closure"}, {"type": "visibility", "form": "magic"}), "tasks[1].form"),
    ("theta-on-spatial-relative-pose", _tasks({"type": "closure"}, {"type": "relative_pose", "theta": 0.1}),
     "tasks[1].theta"),
    ("posture-q-ref-length", _tasks({"type": "closure"}, {"type": "posture", "q_ref": [0.0]}), "tasks[1].q_ref"),
    ("manipulability-frame-unknown", _tasks({"type": "closure"}, {"type": "manipulability", "frame": "nope"}),
     "tasks[1].frame"),
    ("method-enum", _set("solver.method", "newton"), "solver.method"),
    ("weights-wrong-length", _set("solver.weights", [1.0, 1.0]), "solver.weights"),
    ("weights-zero", _set("solver.weights", [0.0] * 9), "solver.weights"),
    ("strict-not-bool", _set("solver.strict", "no"), "solver.strict"),
    ("output-folder-dotdot", _set("output.folder", "../outside"), "output.folder"),
    ("output-plots-int", _set("output.plots", 1), "output.plots"),
]


@pytest.mark.parametrize("case, mutate, key", BAD_CASES, ids=[c[0] for c in BAD_CASES])
def test_bad_input_names_the_file_key_value_and_what_is_allowed(case, mutate, key):
    data = samm_data()
    mutate(data)
    with pytest.raises(vlink.ScenarioError) as caught:
        load(data, source="bad.toml")
    error = caught.value
    assert error.key == key, str(error)
    assert error.path == "bad.toml"
    assert str(error).startswith("bad.toml: ") and repr(key) in str(error)
    assert error.allowed
    assert isinstance(error, ValueError) and isinstance(error, vlink.VlinkError)


@pytest.mark.parametrize("case, text, key", BAD_TOML, ids=[c[0] for c in BAD_TOML])
def test_malformed_toml_and_non_finite_numbers(case, text, key):
    if text is None:
        good = to_toml(samm_data())
        text = good.replace("dt = 0.01", "dt = nan") if key == "dt" else good.replace("[2.6, -1.0, 1.0]", "[inf, 0.0, 1.0]")
    with pytest.raises(vlink.ScenarioError) as caught:
        vs.loads_scenario(text, source="broken.toml")
    assert caught.value.key == key
    assert "broken.toml" in str(caught.value)


def test_the_bad_case_table_is_large():
    assert len(BAD_CASES) + len(BAD_TOML) >= 40


def test_file_errors(tmp_path):
    with pytest.raises(vlink.ScenarioError) as caught:
        vs.load_scenario(tmp_path / "none.toml")
    assert caught.value.key == "" and "none.toml" in str(caught.value)
    latin = tmp_path / "latin.toml"
    latin.write_bytes("name = 'caf\xe9'\n".encode("latin-1"))
    with pytest.raises(vlink.ScenarioError, match="UTF-8"):
        vs.load_scenario(latin)


# -- paths --------------------------------------------------------------------------------------


def test_urdf_paths_resolve_only_inside_the_scenario_folder(tmp_path):
    urdf = vs.PACKAGE_DIR / "urdf" / "planar3.urdf"
    folder = tmp_path / "scenarios"
    (folder / "robots").mkdir(parents=True)
    shutil.copy(urdf, folder / "robots" / "mine.urdf")
    shutil.copy(urdf, tmp_path / "outside.urdf")
    (folder / "link.urdf").symlink_to(tmp_path / "outside.urdf")

    def write(model: str) -> Path:
        data = planar_data()
        data["robot"]["model"] = model
        path = folder / "s.toml"
        path.write_text(to_toml(data))
        return path

    inside = vs.load_scenario(write("robots/mine.urdf"))
    assert inside.robot.model == str((folder / "robots" / "mine.urdf").resolve())
    for escaping in ("../outside.urdf", "robots/../../outside.urdf", "link.urdf"):
        with pytest.raises(vlink.ScenarioError) as caught:
            vs.load_scenario(write(escaping))
        assert caught.value.key == "robot.model" and caught.value.value == escaping
    absolute = vs.load_scenario(write(str(tmp_path / "outside.urdf")))
    assert absolute.robot.model == str((tmp_path / "outside.urdf").resolve())


def test_a_urdf_that_does_not_parse_is_a_scenario_error(tmp_path):
    (tmp_path / "broken.urdf").write_text("<robot name='x'><link name='a'></robot>")
    data = planar_data()
    data["robot"]["model"] = "broken.urdf"
    (tmp_path / "s.toml").write_text(to_toml(data))
    with pytest.raises(vlink.ScenarioError) as caught:
        vs.load_scenario(tmp_path / "s.toml")
    assert caught.value.key == "robot.model"


def test_the_loader_never_executes_code():
    sources = sorted(Path(vs.__file__).parent.glob("*.py"))  # the vlink.scenario package
    tree = ast.Module(body=[node for path in sources for node in ast.parse(path.read_text()).body], type_ignores=[])
    calls = {node.func.id for node in ast.walk(tree) if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)}
    assert not calls & {"eval", "exec", "compile", "__import__"}
    imported = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, (ast.Import, ast.ImportFrom))
                for alias in node.names} | {node.module.split(".")[0] for node in ast.walk(tree)
                                            if isinstance(node, ast.ImportFrom) and node.module}
    assert not imported & {"pickle", "marshal", "shelve", "yaml", "importlib", "runpy", "subprocess"}
    assert "tomllib" in imported


# -- bundled scenarios ------------------------------------------------------------------------------


def test_bundled_scenarios_all_load_and_convert():
    bundled = vs.bundled_scenarios()
    assert {"planar-tracking", "planar-visibility", "samm-tracking", "samm-visibility"} <= set(bundled)
    assert (ROOT / "scenarios").resolve() == vs.SCENARIO_DIR
    for name, path in bundled.items():
        scenario = vs.load_scenario(path)
        assert scenario.name == name == path.stem
        assert scenario.description
        assert scenario.tasks[0].type == "closure"
        assert any(task.type == "tracking" for task in scenario.tasks)
        assert ("visibility" in name) == any(task.type == "visibility" for task in scenario.tasks)
        assert scenario.obstacles
        world = vs.build_world(scenario)
        assert len(world) == len(scenario.obstacles)
        chain = vs.build_chain(scenario)
        assert chain.links[0].kind == scenario.virtual_link.kind
        # The target starts in view and in range.
        s = chain.virtual_coordinates(np.array(scenario.robot.q0), vs.target_trajectory(scenario.target).position(0.0))
        link = chain.links[0]
        assert np.all(s >= link.lower) and np.all(s <= link.upper), (name, s)


def test_samm_start_has_the_camera_looking_along_x():
    scenario = vs.bundled_scenario("samm-tracking")
    chain = vs.build_chain(scenario)
    pose = chain.camera_pose(np.array(scenario.robot.q0))
    assert np.allclose(pose.translation, [0.599, 0.0, 1.104], atol=2e-3)
    assert np.allclose(pose.rotation[:, 2], [1.0, 0.0, 0.0], atol=1e-5)


def test_unknown_bundled_name_lists_them():
    with pytest.raises(vlink.NameNotFound, match="samm-tracking"):
        vs.bundled_scenario("nope")


# -- round trips and overrides ------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(vs.bundled_scenarios()))
def test_dump_and_load_round_trip(name):
    scenario = vs.bundled_scenario(name)
    again = vs.loads_scenario(vs.dumps_scenario(scenario), source=scenario.source)
    assert again == scenario


def test_with_overrides_validates_again():
    scenario = vs.bundled_scenario("samm-visibility")
    short = scenario.with_overrides(method="priority", duration=0.5, overrides={"tasks[3].gain": 0.5})
    assert short.solver.method == "priority" and short.duration == 0.5 and short.steps == 50
    assert short.tasks[3].type == "tracking" and short.tasks[3]["gain"] == 0.5
    assert scenario.solver.method == "hqp" and scenario.duration == 14.0  # unchanged
    renamed = scenario.with_overrides(name="other")
    assert renamed.output.folder == "runs/other"
    with pytest.raises(vlink.ScenarioError) as caught:
        scenario.with_overrides(method="newton")
    assert caught.value.key == "solver.method"
    with pytest.raises(vlink.ScenarioError) as caught:
        scenario.with_overrides(colour="red")
    assert caught.value.key == "colour"
    with pytest.raises(vlink.ScenarioError) as caught:
        scenario.with_overrides(overrides={"tasks[1].bogus": 1})
    assert caught.value.key == "tasks[1].bogus"


def test_defaults_and_levels():
    scenario = load(planar_data())
    assert scenario.robot.q0 == (0.0, 0.0, 0.0)
    assert scenario.virtual_link.fov == (120.0, 120.0)
    assert scenario.sensor.noise == (0.0, 0.0)
    assert scenario.tasks[1]["select"] == ("theta", "range")
    assert scenario.output.folder == "runs/test-planar" and scenario.solver.weights is None
    data = samm_data()
    data["tasks"] = [{"type": "closure"}, {"type": "visibility", "level": 4}, {"type": "obstacle_avoidance", "level": 4},
                     {"type": "tracking"}, {"type": "posture"}]
    data["solver"] = {"weights": [1.0] * 9}
    scenario = load(data)
    assert [t.level for t in scenario.tasks] == [0, 1, 1, 2, 3]
    assert [[t.type for t in group] for group in scenario.levels()][1] == ["visibility", "obstacle_avoidance"]
    assert scenario.tasks[3]["range_goal"] == pytest.approx(2.15)  # middle of the depth range
    assert scenario.tasks[4]["q_ref"] == scenario.robot.q0
    assert scenario.solver.weights == (1.0,) * 12
    assert scenario.tasks[1].resolved_form("paper") == "force"
    assert scenario.tasks[1].resolved_form("hqp") == "damper"
    assert scenario.tasks[1].resolved_form("priority") == "distance"


# -- target trajectories -----------------------------------------------------------------------------


def trajectory_of(target: dict[str, Any], planar: bool = False) -> vlink.sim.TargetMotion:
    data = planar_data() if planar else samm_data()
    data["target"] = target
    return vs.target_trajectory(load(data).target)


def check_velocity_is_the_derivative(trajectory: vlink.sim.TargetMotion, times: np.ndarray) -> None:
    h = 1e-6
    for t in times:
        numeric = (trajectory.position(t + h) - trajectory.position(t - h)) / (2 * h)
        assert np.allclose(trajectory.velocity(t), numeric, atol=1e-6), t


def test_static_and_linear():
    static = trajectory_of({"trajectory": "static", "start": [1.0, 2.0, 3.0]})
    assert np.array_equal(static.position(5.0), [1.0, 2.0, 3.0]) and not static.velocity(5.0).any()
    linear = trajectory_of(TARGETS["linear"])
    assert np.allclose(linear.position(2.0), [2.6, -0.7, 1.0])
    check_velocity_is_the_derivative(linear, np.array([0.0, 1.3]))


def test_circle():
    circle = trajectory_of({**TARGETS["circle"], "phase": np.pi / 2})
    assert np.allclose(circle.position(0.0), [2.0, 0.5, 1.0])
    period = 2 * np.pi / 0.2
    assert np.allclose(circle.position(period), circle.position(0.0))
    radii = [np.linalg.norm(circle.position(t) - [2.0, 0.0, 1.0]) for t in np.linspace(0, period, 9)]
    assert np.allclose(radii, 0.5)
    check_velocity_is_the_derivative(circle, np.linspace(0.1, 20.0, 7))
    tilted = trajectory_of({**TARGETS["circle"], "axis": [1.0, 0.0, 0.0]})
    assert np.allclose((tilted.position(3.0) - [2.0, 0.0, 1.0])[0], 0.0)  # in the plane normal to x
    planar = trajectory_of({"trajectory": "circle", "center": [1.0, 0.0], "radius": 0.3, "angular_velocity": 1.0},
                           planar=True)
    assert np.allclose(planar.position(np.pi / 2), [1.0, 0.3])


def test_waypoints_by_speed_and_by_times():
    by_speed = trajectory_of({"trajectory": "waypoints", "points": [[2, 0, 1], [2, 1, 1], [3, 1, 1]], "speed": 0.5})
    assert np.allclose(by_speed.position(1.0), [2.0, 0.5, 1.0])
    assert np.allclose(by_speed.position(3.0), [2.5, 1.0, 1.0])
    assert np.allclose(by_speed.position(100.0), [3.0, 1.0, 1.0]) and not by_speed.velocity(100.0).any()
    check_velocity_is_the_derivative(by_speed, np.array([0.5, 1.5, 2.5, 3.5]))
    by_times = trajectory_of({"trajectory": "waypoints", "points": [[2, 0, 1], [2, 1, 1]], "times": [1.0, 3.0]})
    assert np.allclose(by_times.position(0.0), [2, 0, 1]) and not by_times.velocity(0.5).any()
    assert np.allclose(by_times.velocity(2.0), [0.0, 0.5, 0.0])


def test_jump():
    jumping = trajectory_of({**TARGETS["linear"], "jump_time": 1.0, "jump_offset": [0.0, 0.0, 0.5]})
    assert np.allclose(jumping.position(0.999), [2.6, -1.0 + 0.15 * 0.999, 1.0])
    assert np.allclose(jumping.position(1.0), [2.6, -0.85, 1.5])
    assert np.allclose(jumping.velocity(1.0), [0.0, 0.15, 0.0])


def test_positions_are_copies():
    static = trajectory_of({"trajectory": "static", "start": [1.0, 2.0, 3.0]})
    static.position(0.0)[0] = 99.0
    assert static.position(0.0)[0] == 1.0
