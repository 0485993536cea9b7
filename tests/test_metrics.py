"""Metrics are computed from the log alone, JSON-safe, and match values computed by hand."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import vlink
import vlink.app.metrics as vm
from vlink.outputs import read_log, write_npz

from synthetic_log import tiny_log

TOLERANCE = 1e-12


def test_metrics_of_the_tiny_log_match_hand_computed_values():
    m = vm.compute_metrics(tiny_log(), "tiny", "hqp", range_goal=1.0)
    assert list(m)[: len(vm.METRIC_FIELDS)] == list(vm.METRIC_FIELDS)
    assert m["scenario"] == "tiny" and m["method"] == "hqp"
    assert m["steps"] == 5
    assert m["dt"] == pytest.approx(0.02, abs=TOLERANCE)
    assert m["visible_fraction"] == pytest.approx(3 / 5)        # steps 0, 1, 4
    assert m["measured_fraction"] == pytest.approx(2 / 5)       # steps 0, 4
    assert m["occluded_steps"] == 2
    assert m["min_los_clearance"] == pytest.approx(-0.05)
    assert m["min_robot_clearance"] == pytest.approx(-0.02)
    assert m["collisions"] == 2                                 # clearance 0.0 and -0.02
    assert m["final_range"] == pytest.approx(1.1)
    assert m["final_bearing"] == pytest.approx(0.0)
    # range errors 1.0, 0.5, 0.0, 0.2, 0.1 -> mean square 1.3 / 5
    assert m["range_rms_error"] == pytest.approx(math.sqrt(1.3 / 5), abs=TOLERANCE)
    # bearings 0.5, 0, 0.6, 1.0, 0 -> mean square 1.61 / 5
    assert m["bearing_rms"] == pytest.approx(math.sqrt(1.61 / 5), abs=TOLERANCE)
    assert m["max_closure_error"] == pytest.approx(3e-9)        # the NaN step is skipped
    assert m["max_joint_limit_violation"] == pytest.approx(0.01)
    assert m["step_time_us"]["median"] == pytest.approx(300.0)
    assert m["step_time_us"]["p95"] == pytest.approx(480.0)     # numpy's linear interpolation
    assert m["holding_steps"] == 3
    assert m["status_counts"] == {"dropout": 1, "occluded": 2, "ok": 2}
    assert m["duration"] == pytest.approx(0.1)
    json.dumps(m, allow_nan=False)


def test_no_goal_and_no_obstacles_give_null():
    log = tiny_log()
    log["robot_clearance"] = np.full(5, vm.NO_OBSTACLE)
    log["los_clearance"] = np.full((5, 1), vm.NO_OBSTACLE)
    m = vm.compute_metrics(log, "tiny", "paper")
    assert m["range_rms_error"] is None
    assert m["min_robot_clearance"] is None and m["min_los_clearance"] is None
    assert m["collisions"] == 0


def test_nan_everywhere_is_json_safe():
    log = tiny_log()
    for key in ("s_true", "los_clearance", "robot_clearance", "closure_error", "joint_limit_violation", "step_time"):
        log[key] = np.full_like(np.asarray(log[key], dtype=float), np.nan)
    m = vm.compute_metrics(log, "nan", "priority", range_goal=1.0)
    text = json.dumps(m, allow_nan=False)
    assert "NaN" not in text and "Infinity" not in text
    assert m["final_range"] is None and m["bearing_rms"] is None and m["max_closure_error"] is None


def test_zero_steps():
    log = {key: np.asarray(value)[:0] for key, value in tiny_log().items()}
    log["link_sizes"] = np.array([3])
    m = vm.compute_metrics(log, "empty", "hqp", range_goal=1.0)
    assert m["steps"] == 0 and m["visible_fraction"] is None and m["collisions"] == 0
    assert set(vm.METRIC_FIELDS) <= set(m)
    json.dumps(m, allow_nan=False)


def test_planar_link_and_second_link_are_read_by_link_sizes():
    log = tiny_log()
    # Two links: a planar one (theta, r) first, then the spatial one.
    planar = np.array([[0.1, 1.0], [-0.2, 1.2], [0.0, 1.4], [0.3, 1.3], [0.0, 1.2]])
    log["s_true"] = np.hstack([planar, log["s_true"]])
    log["link_sizes"] = np.array([2, 3])
    for key in ("visible", "measured", "occluded", "los_clearance"):
        log[key] = np.hstack([log[key], log[key]])
    m = vm.compute_metrics(log, "two", "hqp", range_goal=1.2)
    assert m["final_range"] == pytest.approx(1.2)
    assert m["bearing_rms"] == pytest.approx(math.sqrt((0.01 + 0.04 + 0.0 + 0.09 + 0.0) / 5))
    assert m["range_rms_error"] == pytest.approx(math.sqrt((0.04 + 0.0 + 0.04 + 0.01 + 0.0) / 5))


def test_metrics_recomputed_from_a_written_log(tmp_path):
    log = tiny_log()
    write_npz(tmp_path / "log.npz", log)
    again = read_log(tmp_path)
    assert vm.compute_metrics(again, "tiny", "hqp", 1.0) == vm.compute_metrics(log, "tiny", "hqp", 1.0)
    assert again["status"].dtype.kind == "U"


@pytest.mark.parametrize("key", ["t", "s_true", "visible", "link_sizes"])
def test_a_missing_key_is_named(key):
    log = tiny_log()
    del log[key]
    with pytest.raises(vlink.InvalidInput, match=key):
        vm.compute_metrics(log, "tiny", "hqp")


def test_a_wrong_row_count_is_named():
    log = tiny_log()
    log["robot_clearance"] = log["robot_clearance"][:3]
    with pytest.raises(vlink.InvalidInput, match="robot_clearance"):
        vm.compute_metrics(log, "tiny", "hqp")


def test_metrics_fields_are_those_of_the_design():
    assert vm.METRIC_FIELDS == (
        "scenario", "method", "steps", "dt", "visible_fraction", "occluded_steps", "min_los_clearance",
        "min_robot_clearance", "collisions", "final_range", "final_bearing", "range_rms_error", "bearing_rms",
        "max_closure_error", "max_joint_limit_violation", "step_time_us",
    )
