"""Scenario files: schema, parsing, loading, dumping, building the objects, the reference page.

The names here are a scenario's user's: the validated tree, loading and dumping, the
schema that drives the validator and the reference page. The parsers, the validation
and the builder stay in their modules (``vlink.scenario.build`` builds the objects).
"""

from __future__ import annotations

from vlink.sim.target import target_trajectory  # the motion a scenario's [target] describes
from vlink.vocabulary import TASK_TYPES

from .config import (
    EstimatorConfig,
    FaultsConfig,
    OutputConfig,
    RobotConfig,
    Scenario,
    SensorConfig,
    SimulatorConfig,
    SolverConfig,
    TargetConfig,
    TaskConfig,
    VirtualLinkConfig,
)
from .dump import dumps_scenario
from .load import (
    build_chain,
    build_robot,
    build_world,
    bundled_scenario,
    bundled_scenarios,
    load_scenario,
    loads_scenario,
)
from .parsers import PACKAGE_DIR, REQUIRED, SCENARIO_DIR, Derived, cached_robot
from .reference import BEGIN_MARK, END_MARK, reference_markdown, update_reference_page
from .schema import SCHEMA, SECTIONS, Key, keys_of

__all__ = [
    "BEGIN_MARK",
    "build_chain",
    "build_robot",
    "build_world",
    "bundled_scenario",
    "bundled_scenarios",
    "cached_robot",
    "Derived",
    "dumps_scenario",
    "END_MARK",
    "EstimatorConfig",
    "FaultsConfig",
    "Key",
    "keys_of",
    "load_scenario",
    "loads_scenario",
    "OutputConfig",
    "PACKAGE_DIR",
    "reference_markdown",
    "REQUIRED",
    "RobotConfig",
    "Scenario",
    "SCENARIO_DIR",
    "SCHEMA",
    "SECTIONS",
    "SensorConfig",
    "SimulatorConfig",
    "SolverConfig",
    "target_trajectory",
    "TargetConfig",
    "TASK_TYPES",
    "TaskConfig",
    "update_reference_page",
    "VirtualLinkConfig",
]
