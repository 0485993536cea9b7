"""The application layer: runs of scenarios, their metrics, plots and camera views.

``vlink.app.plots`` and ``vlink.app.camera_views`` import matplotlib and are imported
where they are used, not here, so ``import vlink`` does not load matplotlib.
"""

from __future__ import annotations

from .metrics import (
    NO_OBSTACLE,
    LOG_KEYS,
    REQUIRED_KEYS,
    METRIC_FIELDS,
    compute_metrics,
)
from .runner import (
    RunResult,
    free_folder,
    range_goal_of,
    run_scenario,
    metrics_json,
)

__all__ = [
    "compute_metrics",
    "free_folder",
    "LOG_KEYS",
    "METRIC_FIELDS",
    "metrics_json",
    "NO_OBSTACLE",
    "range_goal_of",
    "REQUIRED_KEYS",
    "run_scenario",
    "RunResult",
]
