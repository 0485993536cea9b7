"""vlink: visual servoing by redundancy control (virtual links on Pinocchio)."""

from .exceptions import (
    BackendNotFound,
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

__version__ = "0.1.0"

__all__ = [
    "BackendNotFound",
    "FrameNotFound",
    "InfeasibleProblem",
    "InvalidInput",
    "ModelFileError",
    "ModelMismatch",
    "NameNotFound",
    "OutputExists",
    "RobotNotFound",
    "ScenarioError",
    "SingularConfiguration",
    "SolverError",
    "VlinkError",
    "__version__",
]
