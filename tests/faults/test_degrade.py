"""A solver never aborts a run (issue 16, run-time failures): the NaN of hqp's strong
slack-only rows is gone at its source, and as a last resort a step whose solve raises
holds still with a status that names the error, and the run goes on."""

from __future__ import annotations

import numpy as np
import pytest

from faultkit import assert_safe, run
from vlink.scenario.build import build
from vlink.scenario import bundled_scenario


def test_planar_visibility_with_unit_noise_runs_to_the_end():
    """The red team's case: noise = [1, 1] stopped hqp at step 6 with NaN in A."""
    built, log, metrics = run("planar-visibility", "hqp", {"sensor.noise": [1.0, 1.0]}, duration=0.3)
    assert_safe(built, log, metrics)
    assert not any(str(s).startswith("solver_error") for s in log["status"])


def test_a_step_whose_solve_raises_holds_still_and_the_run_goes_on():
    scenario = bundled_scenario("planar-tracking").with_overrides({}, duration=0.1)
    built = build(scenario, "hqp")
    solver = built.controller.solver
    original = solver.solve
    calls = {"n": 0}

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise np.linalg.LinAlgError("SVD did not converge")
        return original(*args, **kwargs)

    solver.solve = flaky
    log = built.simulation.run()
    assert log["t"].shape == (scenario.steps,)
    assert log["status"][2] == "solver_error:LinAlgError"
    assert np.all(log["command"][2] == 0.0)
    assert np.any(log["command"][3] != 0.0)
    assert all(not str(s).startswith("solver_error") for k, s in enumerate(log["status"]) if k != 2)


def test_strict_mode_raises_the_solver_error():
    scenario = bundled_scenario("planar-tracking").with_overrides({"solver.strict": True}, duration=0.1)
    built = build(scenario, "hqp")

    def broken(*args, **kwargs):
        raise np.linalg.LinAlgError("SVD did not converge")

    built.controller.solver.solve = broken
    with pytest.raises(np.linalg.LinAlgError):
        built.simulation.run()
