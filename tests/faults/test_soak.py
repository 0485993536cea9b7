"""The soak, shortened: scripts/soak.py's runs at a few thousand steps instead of
200,000 and 20,000. The full soak is `python scripts/soak.py`.

Only what does not depend on the machine's load is checked here (memory, drift,
finite commands within limits); the growth of the time per step is a figure of
speed, which the script reports and the tests never assert."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "soak.py"


def _soak_module():
    spec = importlib.util.spec_from_file_location("vlink_soak", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("index, steps", [(0, 2000), (1, 600)], ids=["planar3", "samm"])
def test_short_soak(index, steps):
    soak = _soak_module()
    result = soak.run_soak(soak.SOAKS[index], steps, trace=False)
    assert result["steps"] == steps
    assert result["faulty_steps"] > 0 and result["measured_fraction"] < 1.0  # the faults did happen
    checks = {key: value for key, value in result["checks"].items() if key not in soak.TIMING_CHECKS}
    assert checks and checks == {key: True for key in checks}, result
    assert result["closure_max"] < 0.05  # noise of a few mm, never a runaway


def test_the_soak_scenarios_are_what_the_issue_asks():
    soak = _soak_module()
    planar, samm = soak.SOAKS
    assert (planar.scenario, planar.steps) == ("planar-tracking", 200_000)
    assert (samm.scenario, samm.steps) == ("samm-tracking", 20_000)
    for entry in soak.SOAKS:
        scenario = soak.loads_scenario(soak.scenario_text(entry, 100))
        assert scenario.steps == 100 and scenario.sensor.faults.dropout_probability > 0.0
        assert any(scenario.sensor.noise) and scenario.target.trajectory == "circle"
