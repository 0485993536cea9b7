r"""Reading scenario files (TOML only: the loader never executes anything) and the bundled scenarios."""

from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path
from typing import Any

from vlink.exceptions import ScenarioError
from vlink.scenario.config import Scenario
from vlink.scenario.parsers import SCENARIO_DIR
from vlink.scenario.validate import validate_document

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
    raw = read_regular_file(path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ScenarioError(str(path), "", f"bytes not in UTF-8 ({error.reason})", "a UTF-8 TOML file") from None
    return loads_scenario(text, source=str(path), base_dir=path.parent, stem=path.stem)


# A scenario file is a page of TOML; anything larger is not one (or is /dev/zero).
MAX_SCENARIO_BYTES = 1 * 2**20


def read_regular_file(path: Path, limit: int = MAX_SCENARIO_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes.

    Opened without blocking and checked before reading, so a FIFO, a device
    (``/dev/zero``, ``/dev/urandom``) or a huge file is refused at once instead of
    blocking or reading until memory runs out.

    Raises:
        ScenarioError: not a readable regular file, or too large.
    """
    allowed = f"an existing, readable regular scenario file of at most {limit} bytes"
    try:
        descriptor = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as error:
        raise ScenarioError(str(path), "", error.strerror or str(error), allowed) from None
    status = os.fstat(descriptor)
    if not stat.S_ISREG(status.st_mode):
        os.close(descriptor)
        raise ScenarioError(str(path), "", "not a regular file (a device, FIFO or folder)", allowed)
    with os.fdopen(descriptor, "rb") as handle:
        if status.st_size > limit:
            raise ScenarioError(str(path), "", f"{status.st_size} bytes", allowed)
        try:
            raw = handle.read(limit + 1)
        except OSError as error:
            raise ScenarioError(str(path), "", error.strerror or str(error), allowed) from None
    if len(raw) > limit:
        raise ScenarioError(str(path), "", f"more than {limit} bytes", allowed)
    return raw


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
    return validate_document(data, source, Path.cwd() if base_dir is None else Path(base_dir), stem)


def bundled_scenarios() -> dict[str, Path]:
    """The scenarios shipped with vlink: name (file stem) -> path of the ``.toml`` file."""
    return {path.stem: path for path in sorted(SCENARIO_DIR.glob("*.toml"))}


def bundled_scenario(name: str) -> Scenario:
    """Load a bundled scenario by name.

    Raises:
        NameNotFound: no such bundled scenario (lists them).
    """
    from vlink.exceptions import NameNotFound

    scenarios = bundled_scenarios()
    if name not in scenarios:
        raise NameNotFound("scenario", name, scenarios)
    return load_scenario(scenarios[name])


def build_robot(scenario: Scenario) -> Any:
    """A new :class:`vlink.Robot` for the scenario's ``[robot]``."""
    from vlink.model.robot import load_robot

    return load_robot(scenario.robot.model, mobile_base=scenario.robot.mobile_base,
                      locked_joints=dict(scenario.robot.locked_joints) or None)


def build_chain(scenario: Scenario, robot: Any = None) -> Any:
    """The :class:`vlink.Chain` of the scenario (``robot``: reuse a loaded one)."""
    from vlink.model.virtual_link import attach_virtual_link

    link = scenario.virtual_link
    fov = link.fov[0] if link.kind == "planar" else link.fov
    return attach_virtual_link(robot if robot is not None else build_robot(scenario), scenario.robot.camera,
                               kind=link.kind, fov=fov, depth_range=link.depth_range,
                               camera_offset=scenario.robot.camera_offset)


def build_world(scenario: Scenario) -> Any:
    """The scenario's obstacles as a ``vlink.World`` (``World.from_data``)."""
    from vlink.geometry.obstacles import (
        World,  # written alongside; imported late so scenarios load without it
    )

    return World.from_data(scenario.obstacle_data())
