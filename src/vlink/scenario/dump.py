r"""Writing a scenario back to TOML (the ``scenario.toml`` of every run), so a run can be repeated from its folder."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from vlink.scenario.config import Scenario
from vlink.scenario.schema import SUBTABLES, TOP_TABLES, keys_of


def plain_value(value: Any) -> Any:
    if isinstance(value, tuple):
        return [plain_value(v) for v in value]
    return value


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    def table(section: str, values: Mapping[str, Any]) -> dict[str, Any]:
        return {k.name: plain_value(values[k.name]) for k in keys_of(section)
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
    data["simulator"] = table("simulator", vars(scenario.simulator))
    data["solver"] = table("solver", vars(scenario.solver))
    data["output"] = table("output", vars(scenario.output))
    return data


def dumps_scenario(scenario: Scenario) -> str:
    """The scenario as TOML text (every default written out); :func:`loads_scenario` reads it back."""
    lines: list[str] = []
    data = scenario.to_dict()

    def emit(table: Mapping[str, Any], subtables: tuple[str, ...] = ()) -> None:
        # Sub-tables and arrays of tables get sections of their own; other mappings
        # (robot.locked_joints) are inline tables.
        for key, value in table.items():
            if key in subtables or (isinstance(value, list) and value and isinstance(value[0], dict)):
                continue
            if isinstance(value, dict) and not value:
                continue
            lines.append(f"{key} = {toml_value(value)}")

    emit(data, tuple(TOP_TABLES) + ("obstacles", "tasks"))
    for name in TOP_TABLES:
        lines.append(f"\n[{name}]")
        emit(data[name], SUBTABLES.get(name, ()))
        for sub in SUBTABLES.get(name, ()):
            lines.append(f"\n[{name}.{sub}]")
            emit(data[name][sub])
    for name in ("obstacles", "tasks"):
        for item in data[name]:
            lines.append(f"\n[[{name}]]")
            emit(item)
    return "\n".join(lines) + "\n"


def toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{toml_value(str(k))} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {value!r} as TOML")


