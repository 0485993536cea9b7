"""The closed loop: target motion, plant, sensor, estimator, faults, log."""

from __future__ import annotations

from .camera import (
    STATUSES,
    DROPOUT,
    OcclusionTest,
    Measurement,
    SimulatedCamera,
)
from .faults import (
    SENSOR_FAULTS,
    WORLD_EVENTS,
    FAULT_KINDS,
    SensorFaults,
)
from .estimator import TargetEstimator
from .loop import (
    NO_OBSTACLE_CLEARANCE,
    MISSING_VALUES,
    SimulationLog,
    Simulation,
)
from .plant import (
    Plant,
    KinematicPlant,
)
from .sensor import (
    Sensor,
    GeometricSensor,
)
from .target import (
    TargetTrajectory,
    TargetMotion,
    target_trajectory,
)

__all__ = [
    "DROPOUT",
    "FAULT_KINDS",
    "GeometricSensor",
    "KinematicPlant",
    "Measurement",
    "MISSING_VALUES",
    "NO_OBSTACLE_CLEARANCE",
    "OcclusionTest",
    "Plant",
    "Sensor",
    "SENSOR_FAULTS",
    "SensorFaults",
    "SimulatedCamera",
    "Simulation",
    "SimulationLog",
    "STATUSES",
    "target_trajectory",
    "TargetEstimator",
    "TargetMotion",
    "TargetTrajectory",
    "WORLD_EVENTS",
]
