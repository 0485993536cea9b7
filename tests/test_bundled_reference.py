"""Whole bundled runs give the metrics they gave before the step was made lean (issue 15).

``tests/data/bundled_metrics_reference.json`` holds the metrics of every bundled scenario
under every method, full runs, computed by the code at commit 2c6c404: before the
priority law's batched branches, the lean hqp and its daqp default, and the compiled
distance engine. The same runs now must give the same metrics: counts (steps,
occluded, collisions, ...) exactly, every other number to :data:`RELATIVE` (the hqp
answers agree to ~1e-10 per step, ProxSuite's and DAQP's tolerance, which a closed loop
carries to ~2e-8 in samm-visibility's least robot clearance).

One input changed on purpose since, and is pinned here to what it was: a run's damping
of paper and priority (now singular-value dependent: here ``solver.damping_threshold = 0``
and the scenario file's own damping, 1e-3 where it gives none). The pseudo-joints' 1 %
margin changed too, but these runs never reach it, so it is not pinned. The step-by-step commands of
a 1 s run are guarded to 1e-10 by tests/test_step_reference.py.
"""

from __future__ import annotations

import json
import tomllib
import warnings
from pathlib import Path

import pytest

from vlink.app.metrics import compute_metrics
from vlink.scenario import bundled_scenario
from vlink.scenario.build import build
from vlink.scenario.parsers import SCENARIO_DIR

REFERENCE = Path(__file__).resolve().parent / "data" / "bundled_metrics_reference.json"
RELATIVE = 1e-7
OLD_DEFAULT_DAMPING = 1e-3  # a run's damping when the reference was made (constant)
RUNS = sorted(json.loads(REFERENCE.read_text())["runs"])


def bundled_path(name: str) -> Path:
    return SCENARIO_DIR / f"{name}.toml"


@pytest.mark.parametrize("run", RUNS)
def test_a_bundled_run_gives_the_metrics_it_gave_before(run: str) -> None:
    name, method = run.split("/")
    expected = json.loads(REFERENCE.read_text())["runs"][run]
    scenario = bundled_scenario(name)
    # The scenario file's own [solver] damping, if it gives one (read from the file, not the
    # loaded value: a file could ask for the new default on purpose).
    given = tomllib.loads(bundled_path(name).read_text()).get("solver", {}).get("damping")
    damping = OLD_DEFAULT_DAMPING if given is None else given
    scenario = scenario.with_overrides({"solver.damping": damping, "solver.damping_threshold": 0.0})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        built = build(scenario, method)
    metrics = compute_metrics(built.simulation.run(), name, method)
    for key, value in expected.items():
        assert key in metrics, f"{run}: metric {key!r} is gone"
        if isinstance(value, bool) or isinstance(value, int):
            assert metrics[key] == value, f"{run}: {key}"
        else:
            assert metrics[key] == pytest.approx(value, rel=RELATIVE, abs=RELATIVE), f"{run}: {key}"
