"""vlink: visual servoing by redundancy control (virtual links on Pinocchio)."""

import importlib
from typing import TYPE_CHECKING, Any

from vlink.exceptions import (
    BackendNotFound,
    CollisionError,
    FrameNotFound,
    InfeasibleProblem,
    InvalidInput,
    ModelFileError,
    ModelMismatch,
    NameNotFound,
    OutputError,
    OutputExists,
    RobotNotFound,
    ScenarioError,
    SingularConfiguration,
    SolverError,
    VlinkError,
)
# Everything but the exceptions loads on first use (PEP 562), so `vlink` the command
# starts without Pinocchio, Coal and ProxSuite and can handle Ctrl-C from its first
# moment; `import vlink` then `vlink.load_robot(...)` works as before.
_LAZY: dict[str, str] = {
    "Robot": "vlink.model.robot",
    "bundled_robot_names": "vlink.model.robot",
    "load_robot": "vlink.model.robot",
    "Measurement": "vlink.sim.camera",
    "OcclusionTest": "vlink.sim.camera",
    "SimulatedCamera": "vlink.sim.camera",
    "Chain": "vlink.model.virtual_link",
    "VirtualLink": "vlink.model.virtual_link",
    "attach_virtual_link": "vlink.model.virtual_link",
    "Box": "vlink.geometry.obstacles",
    "Capsule": "vlink.geometry.obstacles",
    "ConvexMesh": "vlink.geometry.obstacles",
    "Cylinder": "vlink.geometry.obstacles",
    "Sphere": "vlink.geometry.obstacles",
    "World": "vlink.geometry.obstacles",
    "DistanceQuery": "vlink.geometry.distance_query",
    "GeometryModelQuery": "vlink.geometry.geometry_model_engine",
    "Proximity": "vlink.geometry.proximity",
    "is_occluded": "vlink.geometry.line_of_sight",
    "line_of_sight_clearance": "vlink.geometry.line_of_sight",
    "State": "vlink.model.state",
    "JointLimits": "vlink.tasks",
    "Manipulability": "vlink.tasks",
    "ObstacleAvoidance": "vlink.tasks",
    "Posture": "vlink.tasks",
    "RelativePose": "vlink.tasks",
    "TargetClosure": "vlink.tasks",
    "TaskStack": "vlink.tasks",
    "Tracking": "vlink.tasks",
    "Search": "vlink.tasks",
    "Visibility": "vlink.tasks",
    "make_task": "vlink.tasks",
    "Command": "vlink.control.controller",
    "Controller": "vlink.control.controller",
    "HierarchicalQP": "vlink.solvers",
    "Level": "vlink.solvers",
    "PrioritySolver": "vlink.solvers",
    "Solution": "vlink.solvers",
    "solve_levels": "vlink.solvers",
    "Scenario": "vlink.scenario.config",
    "bundled_scenarios": "vlink.scenario.load",
    "load_scenario": "vlink.scenario.load",
    "loads_scenario": "vlink.scenario.load",
    "target_trajectory": "vlink.sim.target",
    "compute_metrics": "vlink.app.metrics",
    "Simulation": "vlink.sim.loop",
    "AppearingDistances": "vlink.geometry.appearing",
    "SensorFaults": "vlink.sim.faults",
    "Built": "vlink.scenario.build",
    "build": "vlink.scenario.build",
    "RunResult": "vlink.app.runner",
    "run_scenario": "vlink.app.runner",
}
# Subpackages reachable as attributes (`vlink.solvers.priority`) without an import.
_SUBPACKAGES = ("app", "bench", "control", "geometry", "model", "outputs", "scenario", "sim", "solvers",
                "tasks", "timing", "validation", "viz", "vocabulary")

if TYPE_CHECKING:
    from vlink.model.robot import Robot, bundled_robot_names, load_robot
    from vlink.sim.camera import Measurement, OcclusionTest, SimulatedCamera
    from vlink.model.virtual_link import Chain, VirtualLink, attach_virtual_link
    from vlink.geometry.obstacles import Box, Capsule, ConvexMesh, Cylinder, Sphere, World
    from vlink.geometry.distance_query import DistanceQuery
    from vlink.geometry.geometry_model_engine import GeometryModelQuery
    from vlink.geometry.proximity import Proximity
    from vlink.geometry.line_of_sight import is_occluded, line_of_sight_clearance
    from vlink.model.state import State
    from vlink.tasks import (
        JointLimits,
        Manipulability,
        ObstacleAvoidance,
        Posture,
        RelativePose,
        Search,
        TargetClosure,
        TaskStack,
        Tracking,
        Visibility,
        make_task,
    )
    from vlink.control.controller import Command, Controller
    from vlink.solvers import HierarchicalQP, Level, PrioritySolver, Solution, solve_levels
    from vlink.scenario.config import Scenario
    from vlink.scenario.load import bundled_scenarios, load_scenario, loads_scenario
    from vlink.sim.target import target_trajectory
    from vlink.app.metrics import compute_metrics
    from vlink.sim.loop import Simulation
    from vlink.geometry.appearing import AppearingDistances
    from vlink.sim.faults import SensorFaults
    from vlink.scenario.build import Built, build
    from vlink.app.runner import RunResult, run_scenario


from vlink.version import __version__



# The viewers (vlink.viz) import MeshCat, which the core never needs: they load on
# first use of one of these names, never on `import vlink`.
_VIZ_NAMES = ("LiveViewer", "Scene", "write_animation")

# The public names: the exceptions imported above, every lazy name and the viewers' (one list
# each, so a name added to _LAZY is public, and documented by the docs test, at once).
__all__ = sorted(
    [name for name, value in dict(globals()).items() if isinstance(value, type) and issubclass(value, VlinkError)]
    + [*_LAZY, *_VIZ_NAMES, "__version__"],
    key=str.lower,
)


def __getattr__(name: str) -> Any:
    if name in _VIZ_NAMES:
        from vlink import viz

        return getattr(viz, name)
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    if name in _SUBPACKAGES:
        return importlib.import_module(f"vlink.{name}")
    raise AttributeError(f"module 'vlink' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
