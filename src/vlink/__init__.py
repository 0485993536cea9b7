"""vlink: visual servoing by redundancy control (virtual links on Pinocchio)."""

from vlink.exceptions import (
    BackendNotFound,
    CollisionError,
    FrameNotFound,
    InfeasibleProblem,
    InvalidInput,
    ModelFileError,
    ModelMismatch,
    NameNotFound,
    OutputExists,
    RobotNotFound,
    ScenarioError,
    SingularConfiguration,
    SolverError,
    VlinkError,
)
from vlink.model.robot import Robot, bundled_robot_names, load_robot
from vlink.sim.camera import Measurement, OcclusionTest, SimulatedCamera
from vlink.model.virtual_link import Chain, VirtualLink, attach_virtual_link
from vlink.geometry.obstacles import Box, Capsule, ConvexMesh, Cylinder, Sphere, World
from vlink.geometry.distance_query import DistanceQuery
from vlink.geometry.proximity import Proximity
from vlink.geometry.line_of_sight import is_occluded, line_of_sight_clearance
from vlink.model.state import State
from vlink.tasks import (
    JointLimits,
    Manipulability,
    ObstacleAvoidance,
    Posture,
    RelativePose,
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

__all__ = [
    "AppearingDistances",
    "attach_virtual_link",
    "BackendNotFound",
    "Box",
    "build",
    "Built",
    "bundled_robot_names",
    "bundled_scenarios",
    "Capsule",
    "Chain",
    "CollisionError",
    "Command",
    "compute_metrics",
    "Controller",
    "ConvexMesh",
    "Cylinder",
    "DistanceQuery",
    "FrameNotFound",
    "HierarchicalQP",
    "InfeasibleProblem",
    "InvalidInput",
    "is_occluded",
    "JointLimits",
    "Level",
    "line_of_sight_clearance",
    "LiveViewer",
    "load_robot",
    "load_scenario",
    "loads_scenario",
    "make_task",
    "Manipulability",
    "Measurement",
    "ModelFileError",
    "ModelMismatch",
    "NameNotFound",
    "ObstacleAvoidance",
    "OcclusionTest",
    "OutputExists",
    "Posture",
    "PrioritySolver",
    "Proximity",
    "RelativePose",
    "Robot",
    "RobotNotFound",
    "run_scenario",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "Scene",
    "SensorFaults",
    "SimulatedCamera",
    "Simulation",
    "SingularConfiguration",
    "Solution",
    "solve_levels",
    "SolverError",
    "Sphere",
    "State",
    "target_trajectory",
    "TargetClosure",
    "TaskStack",
    "Tracking",
    "VirtualLink",
    "Visibility",
    "VlinkError",
    "World",
    "write_animation",
    "__version__",
]


# The viewers (vlink.viz) import MeshCat, which the core never needs: they load on
# first use of one of these names, never on `import vlink`.
_VIZ_NAMES = ("LiveViewer", "Scene", "write_animation")


def __getattr__(name: str):
    if name in _VIZ_NAMES:
        from vlink import viz

        return getattr(viz, name)
    raise AttributeError(f"module 'vlink' has no attribute {name!r}")
