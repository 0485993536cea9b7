"""One line that says how a run went, for the end of ``vlink run``.

The step count alone hides a run that never saw its target or went through an
obstacle; the verdict names the first thing that went wrong, in the order a user
would want to know it (never seen, collisions, joint limits, lost, degraded solves),
and why when the log can tell (what blocked the line of sight at the start).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

# Solver statuses that are not a degraded answer.
GOOD_STATUSES = ("optimal", "optimal+scaled")


def run_verdict(metrics: Mapping[str, Any], log: Mapping[str, Any], blockers: Sequence[str] = ()) -> str:
    """A one-line verdict of a run from its metrics and log.

    Args:
        metrics: The run's metrics (:func:`vlink.compute_metrics`).
        log: The run's log arrays.
        blockers: What blocked the first link's line of sight at the first step (names of
            obstacles and robot geometries), to say why a target was never seen.
    """
    steps = int(metrics.get("steps") or 0)
    if steps == 0:
        return "no step was run"
    problems = []
    visible = metrics.get("in_view_fraction")
    if visible is None:
        visible = metrics.get("visible_fraction")
    if visible == 0.0:
        reason = _main_reason(log)
        if blockers:
            reason = f"the line of sight starts blocked by {', '.join(blockers)}"
        problems.append("target never seen" + (f": {reason}" if reason else ""))
    collisions = int(metrics.get("collisions") or 0)
    if collisions:
        problems.append(f"the robot touched an obstacle on {collisions} of {steps} steps")
    violation = metrics.get("max_joint_limit_violation") or 0.0
    if violation > 1e-6:
        problems.append(f"a joint went {violation:.3g} past its limit")
    if visible is not None and 0.0 < visible < 1.0:
        lost = int(round((1.0 - visible) * steps))
        reason = _main_reason(log)
        problems.append(f"target lost on {lost} of {steps} steps" + (f" (mostly {reason})" if reason else ""))
    degraded = {status: count for status, count in (metrics.get("status_counts") or {}).items()
                if status not in GOOD_STATUSES}
    if degraded:
        shown = ", ".join(f"{status} {count}" for status, count in sorted(degraded.items(), key=lambda item: -item[1]))
        problems.append(f"degraded solves: {shown}")
    if not problems:
        return f"ok: target seen on all {steps} steps, no collision, joint limits kept"
    return "; ".join(problems)


def _main_reason(log: Mapping[str, Any]) -> str:
    """The most frequent reason the first link's target was not in view (the camera's status)."""
    if "sensor_status" not in log:
        return ""
    status = np.asarray(log["sensor_status"]).astype(str).reshape(len(np.asarray(log["t"])), -1)[:, 0]
    missing = status[status != "ok"]
    if missing.size == 0:
        return ""
    names, counts = np.unique(missing, return_counts=True)
    words = {"occluded": "occluded", "out_of_fov": "out of the field of view", "out_of_range": "out of the depth range",
             "not_found": "not found in the image", "partial": "partly hidden", "dropout": "dropped",
             "at_camera": "at the camera"}
    main = str(names[int(np.argmax(counts))])
    return words.get(main, main)
