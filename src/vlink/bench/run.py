r"""One run of a sweep (what a worker does): a scenario under one method and seed, reduced to a row of metrics."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping
from typing import Any

from vlink.bench.config import METRIC_COLUMNS, RunSpec, load_sweep_scenario


# -- one run (what a worker does) ---------------------------------------------------------
def run_one(spec: RunSpec) -> dict[str, Any]:
    """Build and run one scenario in memory (no files) and return its row.

    A failure becomes a row with ``status = "error"`` and the error's message, so a
    sweep goes on; its metrics are empty.
    """
    from vlink.app.metrics import compute_metrics
    from vlink.app.runner import range_goal_of
    from vlink.scenario.build import build

    start = time.perf_counter()
    row: dict[str, Any] = {"run_id": spec.run_id, "scenario": spec.label, "method": spec.method, "seed": spec.seed,
                           "params": json.dumps(dict(spec.params), sort_keys=True)}
    try:
        scenario = load_sweep_scenario(spec.scenario)
        changes: dict[str, Any] = {"method": spec.method, "seed": spec.seed}
        if spec.duration is not None:
            changes["duration"] = spec.duration
        scenario = scenario.with_overrides({**spec.overrides, **spec.params}, **changes)
        built = build(scenario, spec.method)
        log = built.simulation.run()
        metrics = compute_metrics(log, scenario.name, spec.method, range_goal_of(scenario))
        row.update(flatten_metrics(metrics))
        row["command_roughness"] = command_roughness(log["command"], scenario.dt)
        row.update(status="ok", error="")
    except Exception as error:  # noqa: BLE001 - a failed run is a row, the sweep goes on
        row.update(status="error", error=f"{type(error).__name__}: {error}"[:500])
    row["wall_time_s"] = time.perf_counter() - start
    return row


def flatten_metrics(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The metrics of :func:`vlink.compute_metrics` as flat columns (:data:`METRIC_COLUMNS`)."""
    flat = {key: metrics.get(key) for key in METRIC_COLUMNS if key in metrics}
    timing = metrics.get("step_time_us") or {}
    flat["step_time_us_median"] = timing.get("median")
    flat["step_time_us_p95"] = timing.get("p95")
    return flat


def command_roughness(commands: Any, dt: float) -> float | None:
    r"""RMS over the run of :math:`\|\dot q_{k+1} - \dot q_k\| / dt`: how much the robot's
    command jumps from one step to the next, in [rad/s^2] (or [m/s^2]); 0 for a
    constant command, ``None`` for fewer than two steps."""
    import numpy as np

    commands = np.asarray(commands, dtype=float)
    if commands.ndim != 2 or commands.shape[0] < 2:
        return None
    changes = np.linalg.norm(np.diff(commands, axis=0), axis=1) / dt
    value = float(np.sqrt(np.mean(changes**2)))
    return value if math.isfinite(value) else None


