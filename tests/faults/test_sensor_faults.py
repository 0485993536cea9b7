"""Sensor and world faults in the closed loop (issue 10, item 1): dropouts, bursts,
noise, outliers, a jumping target, a target leaving the field of view or the range,
an obstacle appearing on the line of sight. Under every method each run finishes,
every command is finite and within the velocity limits, the log marks the faulty
steps and the visibility metric is the honest one."""

from __future__ import annotations

import numpy as np
import pytest
from faultkit import METHODS, assert_safe, fault_steps, run

import vlink
from vlink.sim.faults import SensorFaults
from vlink.app.metrics import compute_metrics
from vlink.outputs import read_log
from vlink.app.runner import run_scenario
from vlink.scenario import bundled_scenario
from vlink.sim.camera import Measurement

DT = 0.01
JUMP_TIME = 1.0  # [s]
APPEAR_TIME = 1.0  # [s]
# On the line of sight of samm-visibility (hqp) at t = 1 s: camera (0.872, -0.240, 1.086),
# target (2.6, -0.85, 1.0).
CRATE = {"name": "crate", "shape": "sphere", "radius": 0.08, "position": [1.736, -0.545, 1.043],
         "appear_time": APPEAR_TIME}


def _runs_of(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True as (start, length)."""
    runs, start = [], None
    for k, flag in enumerate(list(mask) + [False]):
        if flag and start is None:
            start = k
        elif not flag and start is not None:
            runs.append((start, k - start))
            start = None
    return runs


# -- the injector alone ---------------------------------------------------------------------


def test_injector_is_seeded_and_independent_of_what_was_seen(samm_chain):
    def sequence(seed, visible):
        faults = SensorFaults(samm_chain, dropout_probability=0.2, burst_probability=0.05, burst_length=4,
                              outlier_probability=0.2, seed=seed)
        values = np.array([0.0, 0.0, 1.0]) if visible else None
        return [faults(k, k * DT, 0, Measurement(values, "ok" if visible else "out_of_fov", np.zeros(3))).fault
                for k in range(300)]

    a, b, c = sequence(1, True), sequence(1, True), sequence(2, True)
    assert a == b and a != c
    # The same draws whether or not the target was seen (only outliers need a measurement).
    unseen = sequence(1, False)
    assert [f if f != "outlier" else "" for f in a] == unseen
    assert {"dropout", "burst", "outlier", ""} == set(a)
    for start, length in _runs_of(np.array(a) == "burst"):
        assert length >= 4 or start + length == 300


def test_dropped_and_outlier_measurements(samm_chain):
    link = samm_chain.links[0]
    truth = np.array([0.1, -0.05, 1.5])
    drop = SensorFaults(samm_chain, dropout_probability=1.0)
    dropped = drop(0, 0.0, 0, Measurement(truth.copy(), "ok", truth))
    assert dropped.values is None and dropped.status == "dropout" and dropped.fault == "dropout"
    assert not dropped.visible and np.array_equal(dropped.true_values, truth)
    # Nothing to drop: the reason it was missing is kept.
    missing = drop(1, DT, 0, Measurement(None, "occluded", truth))
    assert missing.status == "occluded" and missing.fault == "dropout"
    # Outliers are wrong but stay inside the image and the depth range.
    liar = SensorFaults(samm_chain, outlier_probability=1.0, outlier_magnitude=[5.0, 3.0, 3.0], seed=3)
    for k in range(50):
        out = liar(k, k * DT, 0, Measurement(truth.copy(), "ok", truth))
        assert out.fault == "outlier" and out.status == "ok"
        assert np.all(out.values >= link.lower) and np.all(out.values <= link.upper)
        assert not np.allclose(out.values, truth)
    assert liar.counts["outlier"] == 50


# -- faults in the loop, under every method -----------------------------------------------

CASES = {
    "dropout": ("samm-tracking", {"sensor.faults.dropout_probability": 0.2}),
    "burst": ("samm-tracking", {"sensor.faults.burst_probability": 0.03, "sensor.faults.burst_length": 25,
                                "target.estimator.hold_time": 0.1}),
    "noise": ("samm-tracking", {"sensor.noise": [0.01, 0.005, 0.005], "target.velocity_known": False}),
    "outlier": ("samm-tracking", {"sensor.faults.outlier_probability": 0.1, "target.estimator.gate": 0.1}),
    "jump": ("samm-tracking", {"target.jump_time": JUMP_TIME, "target.jump_offset": [0.0, 0.3, 0.0],
                               "target.estimator.gate": 0.1}),
    # The robot turns faster than a moving target leaves the 60 x 45 deg view; a target
    # that jumps 1.5 m up at 2.6 m leaves it at once (tilt ~ 40 deg).
    "leave_fov": ("samm-tracking", {"target.jump_time": JUMP_TIME, "target.jump_offset": [0.0, 0.0, 1.5],
                                    "target.estimator.hold_time": 0.2}),
    "leave_range": ("samm-tracking", {"target.velocity": [3.0, 0.0, 0.0], "target.estimator.hold_time": 0.2}),
    "appear": ("samm-visibility", {"obstacles": None}),
    "planar_dropout": ("planar-tracking", {"sensor.faults.dropout_probability": 0.3,
                                           "sensor.faults.burst_probability": 0.02}),
}


def _overrides(kind: str) -> tuple[str, dict]:
    name, overrides = CASES[kind]
    overrides = dict(overrides)
    if kind == "appear":
        pillar = bundled_scenario(name).obstacle_data()
        overrides["obstacles"] = pillar + [CRATE]
    return name, overrides


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("kind", sorted(CASES))
def test_faulty_run_is_safe_and_marked(kind, method):
    name, overrides = _overrides(kind)
    built, log, metrics = run(name, method, overrides)
    assert_safe(built, log, metrics)
    steps = log["t"].shape[0]
    visible, in_view, status = log["visible"][:, 0], log["in_view"][:, 0], log["sensor_status"][:, 0]
    injected = built.simulation.faults.counts if built.simulation.faults is not None else {}
    if kind in ("dropout", "planar_dropout", "burst"):
        dropped = fault_steps(log, "dropout") | fault_steps(log, "burst")
        assert 0 < dropped.sum() < steps
        assert dropped.sum() == injected["dropout"] + injected["burst"]
        assert metrics["fault_counts"].get("dropout", 0) == injected["dropout"]
        # A dropped measurement is not visible (nor measured), though the target was in view.
        assert not visible[dropped].any() and not log["measured"][dropped, 0].any()
        assert np.all(status[dropped & in_view] == "dropout")
        assert metrics["visible_fraction"] <= 1.0 - dropped[in_view].sum() / steps + 1e-12
        assert metrics["visible_fraction"] < metrics["in_view_fraction"]
    if kind == "burst":
        bursts = _runs_of(fault_steps(log, "burst"))
        assert bursts and all(length >= 25 or start + length == steps for start, length in bursts)
        # hold_time (10 steps) is shorter than a burst: the robot holds in every burst.
        for start, length in bursts:
            if length >= 25:
                assert log["holding"][start + 12 : start + length].all()
    if kind == "noise":
        assert set(log["fault"]) == {""}
        error = (log["s_measured"] - log["s_true"])[visible]
        assert 0.002 < np.std(error[:, 2]) < 0.02  # range noise, std 0.01 m
        assert metrics["max_closure_error"] < 0.1
    if kind == "outlier":
        outliers = fault_steps(log, "outlier")
        assert outliers.sum() == injected["outlier"] == metrics["fault_counts"]["outlier"] > 5
        # Outliers are delivered (visible) and the gate refuses them...
        assert visible[outliers].all()
        assert log["rejected"][outliers, 0].mean() >= 0.9
        # ...so the measurements the controller used are the true ones (noise-free run).
        assert metrics["max_closure_error"] < 1e-6
    if kind == "jump":
        marked = np.nonzero(fault_steps(log, "jump"))[0]
        k_jump = int(round(JUMP_TIME / DT))
        assert marked.tolist() == [k_jump]
        jump = np.linalg.norm(log["target"][k_jump, 0] - log["target"][k_jump - 1, 0])
        assert jump > 0.29
        # The gate refuses the jump max_rejections times, then restarts on it and follows.
        rejections = built.simulation.estimators[0].max_rejections
        assert log["rejected"][k_jump : k_jump + rejections, 0].all()
        assert log["measured"][k_jump + rejections :, 0].all()
        assert log["closure_error"][k_jump + rejections :].max() < 1e-6
        assert metrics["rejected_steps"] == rejections
    if kind in ("leave_fov", "leave_range"):
        expected = "out_of_fov" if kind == "leave_fov" else "out_of_range"
        lost = status == expected
        assert lost.any() and not lost[0]
        assert not in_view[lost].any() and not visible[lost].any()
        assert log["holding"][-1] and np.all(log["command"][-1] == 0.0)
        assert metrics["visible_fraction"] == metrics["in_view_fraction"] < 1.0
    if kind == "appear":
        k_appear = int(round(APPEAR_TIME / DT))
        assert np.nonzero(fault_steps(log, "appear"))[0].tolist() == [k_appear]
        # Before it appears the crate is absent for the controller and the camera alike:
        # the run is the one without it, to the bit.
        plain_built, plain, _ = run(name, method, duration=APPEAR_TIME)
        np.testing.assert_array_equal(log["command"][:k_appear], plain["command"])
        np.testing.assert_array_equal(log["los_clearance"][:k_appear], plain["los_clearance"])
        # It appears on the line of sight: the camera loses the target at once.
        assert log["los_clearance"][k_appear, 0] <= 0.0 < log["los_clearance"][k_appear - 1, 0]
        assert status[k_appear] == "occluded" and not in_view[k_appear]
        assert metrics["occluded_steps"] > 0


def test_outliers_without_the_gate_reach_the_controller():
    """The control experiment of the outlier case: without the gate the wrong
    measurements are used (so the gate above is what keeps the closure)."""
    built, log, metrics = run("samm-tracking", "hqp", {"sensor.faults.outlier_probability": 0.1})
    assert_safe(built, log, metrics)
    outliers = fault_steps(log, "outlier")
    assert not log["rejected"].any()
    assert log["measured"][outliers, 0].all()
    assert metrics["max_closure_error"] > 0.1


def test_faults_from_a_scenario_file_reach_metrics_json(tmp_path):
    text = (vlink.scenario.bundled_scenarios()["planar-tracking"]).read_text()
    text = text.replace("[sensor]\n", "[sensor]\nfaults.dropout_probability = 0.25\n"
                        "faults.outlier_probability = 0.05\n")
    path = tmp_path / "faulty.toml"
    path.write_text(text.replace('duration = 12.0', 'duration = 2.0'))
    scenario = vlink.load_scenario(path)
    assert scenario.sensor.faults.active
    result = run_scenario(scenario, method="priority", out=tmp_path / "run", plots=False, animation=False)
    log = read_log(tmp_path / "run" / "log.npz")
    counts = result.metrics["fault_counts"]
    assert counts["dropout"] == int(np.count_nonzero(log["fault"] == "dropout")) > 0
    assert counts == compute_metrics(log, scenario.name, "priority")["fault_counts"]
    assert log["sensor_status"].dtype.kind == "U" and log["fault"].shape == (200,)
    assert result.metrics["visible_fraction"] < result.metrics["in_view_fraction"]


def test_a_fault_hook_that_returns_nonsense_is_a_typed_error():
    scenario = bundled_scenario("planar-tracking").with_overrides(duration=0.1)
    built = vlink.build(scenario, "priority")
    simulation = built.simulation
    simulation.faults = lambda k, t, i, m: Measurement(np.array([np.nan, 1.0]), "ok", m.true_values)
    with pytest.raises(vlink.InvalidInput, match="faults"):
        simulation.step(0)
    simulation.faults = lambda k, t, i, m: None
    with pytest.raises(vlink.InvalidInput, match="Measurement"):
        simulation.step(0)
