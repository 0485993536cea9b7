r"""Metrics of a run, computed from its log alone (docs/design.md section 6).

:func:`compute_metrics` reads only the log written by the simulation loop (the
arrays of ``log.npz``, see :data:`LOG_KEYS`) and returns the content of
``metrics.json``. Units are SI and radians. The result is JSON-safe: a value that
cannot be computed (no steps, no obstacles, only NaN) is ``None`` (``null`` in
JSON), never NaN or inf.

Definitions (link 0 is the first virtual link; its coordinates in ``s_true`` are
contiguous, angles first and range last):

- ``range`` = link 0's range coordinate of ``s_true``; ``bearing`` = the norm of its
  angle coordinates (planar: ``|theta|``; spatial: ``sqrt(pan^2 + tilt^2)``);
- ``visible_fraction`` = fraction of steps on which the camera delivered a
  measurement on every link (``visible``: a measurement lost to a dropout is not
  visible), ``measured_fraction`` the same for ``measured`` (visible and accepted by
  the estimator's gate), ``in_view_fraction`` the same for ``in_view`` (the target
  in the field of view and the depth range, not occluded: what a faultless camera
  would have seen; ``None`` for logs without it);
- ``fault_counts`` = steps with each injected fault (``dropout``, ``burst``,
  ``outlier``, ``jump``, ``appear``; the log's ``fault`` column), ``rejected_steps``
  = steps on which the gate refused a measurement on any link;
- ``occluded_steps`` = steps on which any link's line of sight was blocked, by a world
  obstacle or by the robot itself; ``self_occluded_steps`` = those on which the robot
  itself blocked it (the camera's own body and ``robot.line_of_sight_exclude``
  excepted; ``None`` for logs without the ``self_occluded`` column);
- ``min_los_clearance`` [m]: least clearance of the lines of sight from the world's
  obstacles (the robot left out, so a self-occluded run can show a positive clearance:
  read it with ``self_occluded_steps``); ``min_robot_clearance`` [m]: least clearance of
  the robot's links from the obstacles; ``None`` when there is nothing to clear (every
  value >= :data:`NO_OBSTACLE`);
- ``collisions`` = steps with ``robot_clearance <= 0``;
- ``final_range`` [m], ``final_bearing`` [rad] at the last step;
- ``range_rms_error`` [m] = RMS of ``range - range_goal`` over all steps (``None``
  without a goal); ``bearing_rms`` [rad] = RMS of the bearing;
- ``max_closure_error`` [m], ``max_joint_limit_violation`` [rad or m];
- ``step_time_us`` = ``{"median", "p95"}`` of the controller's time per step [us];
- ``lost_episodes`` = stretches of steps without a measurement (on some link) longer
  than ``hold_time``, i.e. those in which the loop went past ``hold_time`` (it searched
  or held: the ``searching`` / ``holding`` columns); ``searching_steps`` = steps on
  which the robot searched (``None`` for logs without the column);
  ``time_to_reacquire`` [s] = ``{"per_episode", "median", "max"}``: per episode the
  time from its first step without a measurement to the first step measured again
  (``None`` for an episode the run ended in), median and max over the re-acquired ones.

A scenario run (:func:`vlink.run_scenario`) adds what the log does not hold:
``line_of_sight_excluded`` = per virtual link (by name), the robot links (or single
geometries) its line of sight leaves out: the camera's own body, found by the rule of
:mod:`vlink.geometry.camera_body` (the links that carry the camera and those that contain
or touch its origin in every pose), and ``robot.line_of_sight_exclude``.

Runs closed through MuJoCo's physics and rendered camera add what only images can
tell (:func:`image_metrics`): ``image_visible_fraction``, ``partial_steps``,
``detector_rms``, ``servo_error``, ``render_time_ms``, ``physics_time_ms``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from vlink.exceptions import InvalidInput

# Clearances at or above this [m] mean "no obstacle" (the loop logs 1e9 then).
NO_OBSTACLE = 1e9

# What the simulation loop writes to log.npz (N steps, L virtual links).
LOG_KEYS = (
    "t", "q", "q_robot", "s_true", "s_measured", "measured", "visible", "occluded", "los_clearance",
    "robot_clearance", "target", "command", "phi_dot", "closure_error", "joint_limit_violation",
    "status", "holding", "step_time", "link_sizes", "in_view", "rejected", "sensor_status", "fault",
    "self_occluded", "searching", "search_status",
)
# The keys compute_metrics reads.
REQUIRED_KEYS = (
    "t", "s_true", "measured", "visible", "occluded", "los_clearance", "robot_clearance",
    "closure_error", "joint_limit_violation", "step_time", "link_sizes",
)

METRIC_FIELDS = (
    "scenario", "method", "steps", "dt", "visible_fraction", "occluded_steps", "min_los_clearance",
    "min_robot_clearance", "collisions", "final_range", "final_bearing", "range_rms_error", "bearing_rms",
    "max_closure_error", "max_joint_limit_violation", "step_time_us",
)
"""The fields docs/design.md section 6 requires, in order (``compute_metrics`` adds a few more)."""


def _finite(value: float | None) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _nan_reduce(values: np.ndarray, reduce: Any) -> float | None:
    values = np.asarray(values, dtype=float).ravel()
    values = values[np.isfinite(values)]
    return _finite(reduce(values)) if values.size else None


def _clearance(values: np.ndarray) -> float | None:
    least = _nan_reduce(values, np.min)
    return None if least is None or least >= NO_OBSTACLE else least


def _rms(values: np.ndarray) -> float | None:
    return _nan_reduce(values, lambda v: math.sqrt(float(np.mean(np.square(v)))))


def _per_step(array: np.ndarray, steps: int, name: str) -> np.ndarray:
    array = np.asarray(array)
    if array.shape[:1] != (steps,):
        raise InvalidInput(f"log[{name!r}]", f"shape {array.shape}", f"an array of {steps} rows (one per step)")
    return array.reshape(steps, -1) if array.ndim != 1 else array


def compute_metrics(log: Mapping[str, Any], scenario_name: str, method: str,
                    range_goal: float | None = None) -> dict[str, Any]:
    """The metrics of a run, from its log (see the module docstring for each field).

    Args:
        log: The log's arrays (``vlink.outputs.read_log`` gives them).
        scenario_name: Name of the scenario, copied to ``"scenario"``.
        method: Solver method, copied to ``"method"``.
        range_goal: Goal range [m] of the tracking task, for ``range_rms_error``.

    Returns:
        A dict holding every field of :data:`METRIC_FIELDS`, plus ``duration`` [s],
        ``measured_fraction``, ``holding_steps``, ``status_counts``, ``in_view_fraction``,
        ``fault_counts``, ``rejected_steps``, ``lost_episodes``, ``searching_steps`` and
        ``time_to_reacquire``. ``None``
        stands for "cannot be computed" (no steps, no obstacles, only NaN).

    Raises:
        InvalidInput: a key the metrics need is missing, or has the wrong number of rows.
    """
    missing = [key for key in REQUIRED_KEYS if key not in log]
    if missing:
        raise InvalidInput("log", f"missing {', '.join(missing)}", "a log with the keys " + ", ".join(REQUIRED_KEYS))
    t = np.asarray(log["t"], dtype=float).ravel()
    steps = int(t.shape[0])
    sizes = np.asarray(log["link_sizes"], dtype=int).ravel()
    if sizes.size == 0 or np.any(sizes < 2):
        raise InvalidInput("log['link_sizes']", sizes.tolist(), "one size >= 2 per virtual link")
    size = int(sizes[0])

    if "dt" in log and np.size(log["dt"]) == 1:
        dt = _finite(np.asarray(log["dt"], dtype=float).item())
    else:
        dt = _nan_reduce(np.diff(t), np.median) if steps >= 2 else None

    metrics: dict[str, Any] = {
        "scenario": str(scenario_name),
        "method": str(method),
        "steps": steps,
        "dt": dt,
    }
    if steps == 0:
        metrics.update({field: None for field in METRIC_FIELDS[4:]})
        metrics.update(occluded_steps=0, collisions=0, step_time_us={"median": None, "p95": None},
                       duration=0.0, measured_fraction=None, holding_steps=0, status_counts={},
                       in_view_fraction=None, fault_counts={}, rejected_steps=0, self_occluded_steps=0,
                       lost_episodes=0, searching_steps=0,
                       time_to_reacquire={"per_episode": [], "median": None, "max": None})
        return metrics

    s_true = _per_step(log["s_true"], steps, "s_true").astype(float)
    if s_true.shape[1] < size:
        raise InvalidInput("log['s_true']", f"shape {s_true.shape}", f"at least {size} columns (link_sizes[0])")
    ranges = s_true[:, size - 1]
    bearings = np.linalg.norm(s_true[:, : size - 1], axis=1)
    visible = _per_step(log["visible"], steps, "visible").astype(bool).reshape(steps, -1)
    measured = _per_step(log["measured"], steps, "measured").astype(bool).reshape(steps, -1)
    occluded = _per_step(log["occluded"], steps, "occluded").astype(bool).reshape(steps, -1)
    robot_clearance = _per_step(log["robot_clearance"], steps, "robot_clearance").astype(float)
    step_time = _per_step(log["step_time"], steps, "step_time").astype(float)

    metrics.update(
        visible_fraction=float(np.mean(np.all(visible, axis=1))),
        occluded_steps=int(np.count_nonzero(np.any(occluded, axis=1))),
        min_los_clearance=_clearance(_per_step(log["los_clearance"], steps, "los_clearance")),
        min_robot_clearance=_clearance(robot_clearance),
        collisions=int(np.count_nonzero(robot_clearance <= 0.0)),
        final_range=_finite(ranges[-1]),
        final_bearing=_finite(bearings[-1]),
        range_rms_error=None if range_goal is None else _rms(ranges - float(range_goal)),
        bearing_rms=_rms(bearings),
        max_closure_error=_nan_reduce(_per_step(log["closure_error"], steps, "closure_error"), np.max),
        max_joint_limit_violation=_nan_reduce(
            _per_step(log["joint_limit_violation"], steps, "joint_limit_violation"), np.max),
        step_time_us={
            "median": _nan_reduce(step_time * 1e6, np.median),
            "p95": _nan_reduce(step_time * 1e6, lambda v: np.percentile(v, 95)),
        },
        duration=_finite(t[-1] - t[0] + (dt or 0.0)),
        measured_fraction=float(np.mean(np.all(measured, axis=1))),
        holding_steps=int(np.count_nonzero(np.asarray(log["holding"], dtype=bool))) if "holding" in log else None,
        status_counts=_status_counts(log.get("status")),
        in_view_fraction=(float(np.mean(np.all(_per_step(log["in_view"], steps, "in_view").astype(bool)
                                                .reshape(steps, -1), axis=1))) if "in_view" in log else None),
        fault_counts=_fault_counts(_per_step(log["fault"], steps, "fault")) if "fault" in log else {},
        rejected_steps=(int(np.count_nonzero(np.any(_per_step(log["rejected"], steps, "rejected").astype(bool)
                                                     .reshape(steps, -1), axis=1))) if "rejected" in log else None),
    )
    metrics.update(_lost_episodes(log, t, measured, steps))
    metrics["self_occluded_steps"] = (
        int(np.count_nonzero(np.any(_per_step(log["self_occluded"], steps, "self_occluded").astype(bool)
                                    .reshape(steps, -1), axis=1))) if "self_occluded" in log else None)
    if "render_time" in log:  # a rendered camera closed the loop (vlink.mujoco)
        metrics.update(image_metrics(log, steps, size))
    return metrics


def image_metrics(log: Mapping[str, Any], steps: int, size: int) -> dict[str, Any]:
    """What only images can tell (a run through ``[simulator] engine = "mujoco"``).

    - ``image_visible_fraction``: steps on which the detector found the target in every
      link's rendered image (before injected faults);
    - ``partial_steps``: steps with a detection touching the image edge or an occluder;
    - ``detector_rms``: RMS error of the detected coordinates against the true ones
      (``pan``, ``tilt`` [rad], ``range`` [m]; planar ``theta``, ``range``), over the
      steps where the first link's target was found;
    - ``servo_error``: the plant's largest and median tracking error of its position
      reference [rad or m];
    - ``render_time_ms``, ``physics_time_ms``: median per step [ms].
    """
    in_view = _per_step(log["in_view"], steps, "in_view").astype(bool).reshape(steps, -1)
    status = np.asarray(log["sensor_status"]).astype(str).reshape(steps, -1) if "sensor_status" in log else None
    s_true = _per_step(log["s_true"], steps, "s_true").astype(float)[:, :size]
    s_meas = _per_step(log["s_measured"], steps, "s_measured").astype(float)[:, :size]
    found = in_view[:, 0]
    names = ("pan", "tilt", "range") if size == 3 else ("theta", "range")
    errors = s_meas[found] - s_true[found]
    out: dict[str, Any] = {
        "image_visible_fraction": float(np.mean(np.all(in_view, axis=1))),
        "partial_steps": int(np.count_nonzero(np.any(status == "partial", axis=1))) if status is not None else None,
        "detector_rms": {name: _rms(errors[:, i]) for i, name in enumerate(names)},
        "render_time_ms": _nan_reduce(np.asarray(log["render_time"], dtype=float) * 1e3, np.median),
    }
    if "servo_error" in log:
        servo = np.asarray(log["servo_error"], dtype=float)
        out["servo_error"] = {"max": _nan_reduce(servo, np.max), "median": _nan_reduce(servo, np.median)}
    if "physics_time" in log:
        out["physics_time_ms"] = _nan_reduce(np.asarray(log["physics_time"], dtype=float) * 1e3, np.median)
    return out


def _lost_episodes(log: Mapping[str, Any], t: np.ndarray, measured: np.ndarray, steps: int) -> dict[str, Any]:
    """``lost_episodes``, ``searching_steps`` and ``time_to_reacquire`` (module docstring)."""
    past_hold = np.zeros(steps, dtype=bool)
    for key in ("holding", "searching"):
        if key in log:
            past_hold |= _per_step(log[key], steps, key).astype(bool).reshape(steps)
    unmeasured = ~np.all(measured, axis=1)
    times: list[float | None] = []
    k = 0
    while k < steps:
        if not unmeasured[k]:
            k += 1
            continue
        end = k
        while end < steps and unmeasured[end]:
            end += 1
        if past_hold[k:end].any():
            times.append(_finite(t[end] - t[k]) if end < steps else None)
        k = end
    found = [value for value in times if value is not None]
    searching = (int(np.count_nonzero(_per_step(log["searching"], steps, "searching").astype(bool)))
                 if "searching" in log else None)
    return {
        "lost_episodes": len(times),
        "searching_steps": searching,
        "time_to_reacquire": {
            "per_episode": times,
            "median": _finite(float(np.median(found))) if found else None,
            "max": _finite(max(found)) if found else None,
        },
    }


def _fault_counts(fault: np.ndarray) -> dict[str, int]:
    """Steps with each fault kind; ``fault`` holds one ``"+"``-joined string per step."""
    counts: dict[str, int] = {}
    for text, count in zip(*np.unique(np.asarray(fault).astype(str), return_counts=True)):
        for kind in filter(None, str(text).split("+")):
            counts[kind] = counts.get(kind, 0) + int(count)
    return dict(sorted(counts.items()))


def _status_counts(status: Any) -> dict[str, int]:
    if status is None:
        return {}
    names, counts = np.unique(np.asarray(status).astype(str), return_counts=True)
    return {str(name): int(count) for name, count in zip(names, counts)}
