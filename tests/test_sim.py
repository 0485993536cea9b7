"""The simulator on the bundled scenarios (issue 6): every method runs, the closure holds,
the paper's claim (Fig. 2) holds on the full runs, metrics come from the log."""

from __future__ import annotations

import numpy as np
import pytest

import vlink
from vlink.scenario.build import build
from vlink.app.metrics import compute_metrics
from vlink.outputs import read_log
from vlink.app.runner import run_scenario
from vlink.scenario import bundled_scenario, bundled_scenarios

METHODS = ("paper", "priority", "hqp")
CLOSURE_TOL = 1e-6  # [m] on noise-free runs (docs/design.md: the virtual joints are reset each step)
LOG_KEYS = {
    "t", "q", "q_robot", "s_true", "s_measured", "measured", "visible", "occluded", "los_clearance",
    "robot_clearance", "target", "command", "phi_dot", "closure_error", "joint_limit_violation", "status",
    "holding", "step_time", "link_sizes", "dt",
}
PAIRS = (("planar-tracking", "planar-visibility"), ("samm-tracking", "samm-visibility"))


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", sorted(bundled_scenarios()))
def test_every_scenario_runs_under_every_method(name, method):
    scenario = bundled_scenario(name).with_overrides(duration=1.0)
    built = build(scenario, method)
    log = built.simulation.run()
    assert LOG_KEYS <= set(log)
    steps = scenario.steps
    assert log["t"].shape == (steps,) and log["q"].shape == (steps, built.chain.model.nq)
    assert np.all(np.isfinite(log["command"])) and np.all(np.isfinite(log["phi_dot"]))
    limit = built.controller.velocity_limit
    assert np.all(np.abs(log["command"]) <= limit + 1e-9)
    assert log["closure_error"].max() < CLOSURE_TOL
    assert str(log["status"][0]).split("+")[0] in {"optimal", "level_infeasible"}


def claim_metrics(name: str, method: str) -> dict:
    scenario = bundled_scenario(name)
    log = build(scenario, method).simulation.run()
    return compute_metrics(log, scenario.name, method)


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("tracking, visibility", PAIRS)
def test_fig2_claim_on_the_full_runs(tracking, visibility, method):
    """Tracking only: the line of sight is blocked on >= 10 % of the steps; with
    visibility: on none; and the robot never collides (issue 6, item 3)."""
    alone = claim_metrics(tracking, method)
    kept = claim_metrics(visibility, method)
    assert alone["occluded_steps"] >= 0.10 * alone["steps"], alone
    assert kept["occluded_steps"] == 0, kept
    assert alone["collisions"] == 0 and kept["collisions"] == 0
    assert kept["max_closure_error"] < CLOSURE_TOL and alone["max_closure_error"] < CLOSURE_TOL


def test_metrics_are_computed_from_the_written_log(tmp_path):
    scenario = bundled_scenario("planar-tracking").with_overrides(duration=6.0)
    result = run_scenario(scenario, method="priority", out=tmp_path / "run", plots=False, animation=False)
    log = read_log(tmp_path / "run" / "log.npz")
    visible = log["visible"].all(axis=1)
    assert result.metrics["visible_fraction"] == pytest.approx(visible.mean())
    assert result.metrics["occluded_steps"] == int(log["occluded"].any(axis=1).sum())
    assert result.metrics["max_closure_error"] == pytest.approx(float(log["closure_error"].max()))
    assert result.metrics["steps"] == log["t"].shape[0] == 600
    assert result.metrics["occluded_steps"] > 0  # the point obstacle cuts the line of sight


def test_noisy_run_with_estimated_velocity_tracks():
    scenario = bundled_scenario("samm-tracking").with_overrides(
        {"target.velocity_known": False, "sensor.noise": [0.005, 0.002, 0.002]}, duration=4.0
    )
    log = build(scenario, "priority").simulation.run()
    assert np.all(np.isfinite(log["command"]))
    # without feed-forward the closure is met on the estimate; the true error is the noise's order
    assert log["closure_error"].max() < 0.05


def test_unseen_target_goes_on_then_holds():
    """The target leaves the depth range: the controller goes on with the estimate for
    hold_time, then holds still; the log marks those steps."""
    scenario = bundled_scenario("samm-tracking").with_overrides(
        {"target.velocity": [3.0, 0.0, 0.0], "target.estimator.hold_time": 0.2},
        duration=1.5,
    )
    log = build(scenario, "priority").simulation.run()
    unseen = ~log["measured"][:, 0]
    assert unseen.any() and not unseen[0]
    first = int(np.argmax(unseen))
    holding = log["holding"]
    dt = scenario.dt
    # within hold_time after losing the target: still moving on the estimate
    assert not holding[first : first + int(0.2 / dt) - 1].any()
    assert holding[first + int(0.2 / dt) + 2 :].all()
    assert np.all(log["command"][first + int(0.2 / dt) + 2 :] == 0.0)


def test_moving_obstacle_is_seen_by_the_loop():
    scenario = bundled_scenario("samm-tracking").with_overrides({"obstacles[0].velocity": [0.0, 0.3, 0.0]}, duration=2.0)
    log = build(scenario, "hqp").simulation.run()
    first, last = log["los_clearance"][0, 0], log["los_clearance"][-1, 0]
    assert first != last and np.isfinite(first)
