"""The application layer: runs, outputs, metrics, plots and the command line."""

from __future__ import annotations

from .metrics import (
    NO_OBSTACLE,
    LOG_KEYS,
    REQUIRED_KEYS,
    METRIC_FIELDS,
    compute_metrics,
)
from .plots import (
    MAX_POINTS,
    LINE_OF_SIGHT_INSTANTS,
    BASE_FRAMES,
    COLORS,
    plot_range_angles,
    plot_clearance,
    plot_joints,
    obstacle_outline,
    plot_topdown,
    plot_fig2,
    plot_run,
)
from .runner import (
    RunResult,
    free_folder,
    range_goal_of,
    run_scenario,
    metrics_json,
)

__all__ = [
    "BASE_FRAMES",
    "COLORS",
    "compute_metrics",
    "free_folder",
    "LINE_OF_SIGHT_INSTANTS",
    "LOG_KEYS",
    "MAX_POINTS",
    "METRIC_FIELDS",
    "metrics_json",
    "NO_OBSTACLE",
    "obstacle_outline",
    "plot_clearance",
    "plot_fig2",
    "plot_joints",
    "plot_range_angles",
    "plot_run",
    "plot_topdown",
    "range_goal_of",
    "REQUIRED_KEYS",
    "run_scenario",
    "RunResult",
]
