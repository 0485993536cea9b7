"""A short samm-visibility run gives the commands it gave before the step was made leaner.

Work on the speed of ``Controller.step`` must not change what it computes. The
reference (``tests/data/step_reference_samm_visibility.npz``) was stored from the
code before any such change (commit d0f7cba, the layered package): the robot's
command ``q_dot`` and the solver's ``phi_dot`` of every step of a 1 s run of the
bundled samm-visibility scenario under ``paper``, ``priority`` and ``hqp``. The
same run must give them to 1e-10.

To store it again (only on purpose, when the math is meant to change)::

    VLINK_WRITE_STEP_REFERENCE=1 python -m pytest tests/test_step_reference.py
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from vlink.scenario import bundled_scenario
from vlink.scenario.build import build

REFERENCE = Path(__file__).resolve().parent / "data" / "step_reference_samm_visibility.npz"
METHODS = ("paper", "priority", "hqp")
DURATION = 1.0  # [s]: 100 steps, the line of sight inside its influence distance from the start
TOLERANCE = 1e-10


def _run(method: str) -> dict[str, np.ndarray]:
    scenario = bundled_scenario("samm-visibility").with_overrides(duration=DURATION)
    log = build(scenario, method).simulation.run()
    return {"command": np.asarray(log["command"], dtype=float), "phi_dot": np.asarray(log["phi_dot"], dtype=float)}


def test_write_reference_when_asked() -> None:
    if not os.environ.get("VLINK_WRITE_STEP_REFERENCE"):
        pytest.skip("set VLINK_WRITE_STEP_REFERENCE=1 to store the reference again")
    arrays = {f"{method}_{key}": value for method in METHODS for key, value in _run(method).items()}
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **arrays)


@pytest.mark.parametrize("method", METHODS)
def test_commands_match_the_stored_reference(method: str) -> None:
    if os.environ.get("VLINK_WRITE_STEP_REFERENCE"):
        pytest.skip("writing the reference")
    stored = np.load(REFERENCE)
    run = _run(method)
    for key in ("command", "phi_dot"):
        reference = stored[f"{method}_{key}"]
        assert run[key].shape == reference.shape
        np.testing.assert_allclose(run[key], reference, rtol=0.0, atol=TOLERANCE, err_msg=f"{method} {key}")
