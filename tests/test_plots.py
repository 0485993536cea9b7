"""Plots of a run and the paper's Fig. 2 are written as PNG files from a log (no window)."""

from __future__ import annotations

import numpy as np
import pytest

import vlink.app.plots as vp
import vlink.scenario as vs

from synthetic_log import scenario_log

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def samm_runs():
    tracking, visibility = vs.bundled_scenario("samm-tracking"), vs.bundled_scenario("samm-visibility")
    return tracking, scenario_log(tracking, 120), visibility, scenario_log(visibility, 100)


def test_plot_run_writes_every_png(tmp_path, samm_runs):
    scenario, log, _, _ = samm_runs
    paths = vp.plot_run(log, scenario, tmp_path)
    assert [p.name for p in paths] == ["range_angles.png", "clearance.png", "joints.png", "topdown.png"]
    for path in paths:
        assert path.read_bytes()[:8] == PNG and path.stat().st_size > 10_000
    assert not [p for p in tmp_path.iterdir() if p.suffix == ".tmp"]


def test_fig2_two_columns(tmp_path, samm_runs):
    a, log_a, b, log_b = samm_runs
    path = vp.plot_fig2(log_a, log_b, a, b, tmp_path / "fig2.png")
    assert path.read_bytes()[:8] == PNG
    vp.plot_fig2(log_a, log_b, None, None, tmp_path / "fig2_bare.png", titles=("left", "right"))


def test_planar_run(tmp_path):
    scenario = vs.bundled_scenario("planar-visibility")
    paths = vp.plot_run(scenario_log(scenario, 80), scenario, tmp_path)
    assert all(p.exists() for p in paths)


def test_obstacle_outlines():
    sphere = vp.obstacle_outline({"shape": "sphere", "radius": 0.5, "position": (1.0, 2.0, 0.0)})
    assert np.allclose(np.linalg.norm(sphere - [1.0, 2.0], axis=1), 0.5)
    box = vp.obstacle_outline({"shape": "box", "size": (2.0, 1.0, 1.0), "rpy": (0.0, 0.0, np.pi / 2)})
    assert np.allclose(np.sort(np.abs(box[:, 0])), 0.5) and np.allclose(np.abs(box[:, 1]), 1.0)
    lying = vp.obstacle_outline({"shape": "cylinder", "radius": 0.1, "length": 2.0, "rpy": (0.0, np.pi / 2, 0.0)})
    assert lying[:, 0].max() == pytest.approx(1.1) and lying[:, 1].max() == pytest.approx(0.1)
    moving = vp.obstacle_outline({"shape": "sphere", "radius": 0.1, "velocity": (1.0, 0.0, 0.0)}, t=2.0)
    assert np.allclose(moving.mean(axis=0), [2.0, 0.0])
