"""A short samm-visibility run gives the commands it gave before the step was made leaner.

Work on the speed of ``Controller.step`` must not change what it computes. The
reference (``tests/data/step_reference_samm_visibility.npz``) was stored from the
code before any such change (commit d0f7cba, the layered package): the robot's
command ``q_dot`` and the solver's ``phi_dot`` of every step of a 1 s run of the
bundled samm-visibility scenario under ``paper``, ``priority`` and ``hqp``. The
same run must give them to 1e-10.

To store it again (only on purpose, when the math is meant to change)::

    python tests/test_step_reference.py --write
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from vlink.scenario import bundled_scenario
from vlink.scenario.build import build

REFERENCE = Path(__file__).resolve().parent / "data" / "step_reference_samm_visibility.npz"
METHODS = ("paper", "priority", "hqp")
DURATION = 1.0  # [s]: 100 steps, the line of sight inside its influence distance from the start
TOLERANCE = 1e-10


# The run's damping as it was when the reference was stored (constant 1e-3): the scenario
# default became singular-value dependent later (issue 17, item 6c), a change of the law's
# inputs, not of how it computes; pinned here, the stored commands keep guarding the latter.
REFERENCE_SOLVER = {"solver.damping": 1e-3, "solver.damping_threshold": 0.0}


def _run(method: str) -> dict[str, np.ndarray]:
    scenario = bundled_scenario("samm-visibility").with_overrides(REFERENCE_SOLVER, duration=DURATION)
    log = build(scenario, method).simulation.run()
    return {"command": np.asarray(log["command"], dtype=float), "phi_dot": np.asarray(log["phi_dot"], dtype=float)}


def write_reference() -> None:
    """Store the reference again from the code as it is (not a test: run this file with --write)."""
    arrays = {f"{method}_{key}": value for method in METHODS for key, value in _run(method).items()}
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **arrays)


@pytest.mark.parametrize("method", METHODS)
def test_commands_match_the_stored_reference(method: str) -> None:
    stored = np.load(REFERENCE)
    run = _run(method)
    for key in ("command", "phi_dot"):
        reference = stored[f"{method}_{key}"]
        assert run[key].shape == reference.shape
        np.testing.assert_allclose(run[key], reference, rtol=0.0, atol=TOLERANCE, err_msg=f"{method} {key}")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit(f"usage: python {sys.argv[0]} --write   (stores {REFERENCE.name} again, on purpose)")
    write_reference()
