"""The closed loop: target motion, plant, sensor, estimator, faults, log."""

from __future__ import annotations

from .camera import DROPOUT, STATUSES, Measurement, OcclusionTest, SimulatedCamera
from .estimator import TargetEstimator
from .faults import FAULT_KINDS, SensorFaults
from .loop import Simulation, SimulationLog
from .plant import KinematicPlant, Plant
from .sensor import GeometricSensor, Sensor
from .target import TargetMotion, TargetTrajectory, target_trajectory

__all__ = [
    "DROPOUT",
    "FAULT_KINDS",
    "GeometricSensor",
    "KinematicPlant",
    "Measurement",
    "OcclusionTest",
    "Plant",
    "Sensor",
    "SensorFaults",
    "SimulatedCamera",
    "Simulation",
    "SimulationLog",
    "STATUSES",
    "target_trajectory",
    "TargetEstimator",
    "TargetMotion",
    "TargetTrajectory",
]
