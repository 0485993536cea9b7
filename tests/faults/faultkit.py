"""Helpers of the fault suite: short runs of the bundled scenarios and the checks every
faulty run must pass (issue 10): it finishes, every command is finite and within the
velocity limits, the visibility metric is the log's."""

from __future__ import annotations

import numpy as np

from vlink.scenario.build import build
from vlink.app.metrics import compute_metrics
from vlink.scenario import bundled_scenario

METHODS = ("paper", "priority", "hqp")
# |q_dot| may exceed the limit by round-off only (the controller clips).
LIMIT_TOL = 1e-12


def run(name: str, method: str, overrides: dict | None = None, duration: float = 2.0):
    """Build and run a bundled scenario with ``overrides``; returns (built, log, metrics)."""
    scenario = bundled_scenario(name).with_overrides(overrides or {}, duration=duration)
    built = build(scenario, method)
    log = built.simulation.run()
    metrics = compute_metrics(log, scenario.name, method)
    return built, log, metrics


def assert_safe(built, log, metrics) -> None:
    """The contract of every run, faulty or not."""
    simulation = built.simulation
    assert not simulation.interrupted
    assert log["t"].shape == (built.scenario.steps,), "the run did not finish"
    assert np.all(np.isfinite(log["command"])), "non-finite command"
    assert np.all(np.isfinite(log["phi_dot"])), "non-finite phi_dot"
    limit = built.controller.velocity_limit
    assert np.all(np.isfinite(limit))
    assert np.all(np.abs(log["command"]) <= limit + LIMIT_TOL), "command outside the velocity limits"
    # Holding steps send zero.
    assert np.all(log["command"][log["holding"]] == 0.0)
    # Visibility is reported honestly: the metric is the log's, a measurement that is
    # not delivered is not visible, and nothing the camera could not see is visible.
    visible, in_view = log["visible"], log["in_view"]
    assert metrics["visible_fraction"] == float(np.mean(np.all(visible, axis=1)))
    assert metrics["in_view_fraction"] == float(np.mean(np.all(in_view, axis=1)))
    assert not np.any(visible & ~in_view)
    assert np.array_equal(visible, log["sensor_status"] == "ok")
    assert not np.any(log["measured"] & ~visible)
    assert np.array_equal(log["measured"], visible & ~log["rejected"])
    assert np.all(log["s_measured"][~visible.any(axis=1)] == 0.0)


def fault_steps(log, kind: str) -> np.ndarray:
    """Boolean (N,): steps whose ``fault`` column names ``kind``."""
    return np.array([kind in str(text).split("+") for text in log["fault"]], dtype=bool)
