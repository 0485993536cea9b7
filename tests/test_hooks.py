"""The public hooks benchmarks use instead of wrapping vlink's functions.

A benchmark needs, besides the phase times of :class:`vlink.timing.PhaseTimer`, the
compiled calls of a step to find its floor: the narrow-phase pairs a distance query
evaluated (``DistanceQuery(record_pairs=True)``, ``recorded_pairs``) and ProxSuite's
own run time (``ProxSuiteBackend(compute_timings=True)``, ``Solution.backend_time``).
These tests check that the hooks record what they say, that they change no result,
and that they are off by default. No test here asserts how long anything takes.
"""

from __future__ import annotations

import coal
import numpy as np
import pytest

import vlink
from vlink.geometry import NarrowPair
from vlink.solvers.backends import ProxSuiteBackend, QPProblem, available_backends, make_backend
from vlink.timing import PHASES, PhaseTimer


def _planar_scene(chain: vlink.Chain) -> tuple[vlink.World, np.ndarray]:
    world = vlink.World([vlink.Sphere(0.05, position=(1.8, 0.0, 0.0)), vlink.Box((0.2, 0.2, 0.2), position=(0.6, 0.9, 0.0))])
    return world, chain.configuration([0.0, 0.3, -0.3], [2.4, -0.1])


def _replayed(pair: NarrowPair) -> float:
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    return float(coal.distance(pair.geometry_a, pair.pose_a, pair.geometry_b, pair.pose_b, request,
                               coal.DistanceResult()))


# -- narrow-phase pairs ----------------------------------------------------------------------
def test_distance_query_records_nothing_by_default(planar_chain: vlink.Chain) -> None:
    world, q = _planar_scene(planar_chain)
    query = vlink.DistanceQuery(planar_chain, world, influence=2.0)
    assert query.update(q)
    assert query.record_pairs is False and query.recorded_pairs == []


def test_recorded_pairs_replay_to_the_reported_distances(planar_chain: vlink.Chain) -> None:
    world, q = _planar_scene(planar_chain)
    plain = vlink.DistanceQuery(planar_chain, world, influence=2.0)
    query = vlink.DistanceQuery(planar_chain, world, influence=2.0, record_pairs=True)
    found, reference = query.update(q), plain.update(q)
    # Recording changes nothing of what the query reports.
    assert [(p.body, p.obstacle, p.distance) for p in found] == [(p.body, p.obstacle, p.distance) for p in reference]
    assert found and len(query.recorded_pairs) >= len(found)
    replay = {(pair.name_a, pair.name_b): _replayed(pair) for pair in query.recorded_pairs}
    for proximity in found:
        # Every reported pair was evaluated, and bare Coal on the record gives its distance
        # (the line of sight's Python refinement agrees with Coal to its tolerance).
        assert replay[(proximity.body, proximity.obstacle)] == pytest.approx(proximity.distance, abs=1e-6)
    for pair in query.recorded_pairs:
        assert isinstance(pair.pose_a, coal.Transform3s) and isinstance(pair.geometry_b, coal.CollisionGeometry)


def test_recording_covers_every_narrow_phase_call_until_cleared(planar_chain: vlink.Chain) -> None:
    world, q = _planar_scene(planar_chain)
    query = vlink.DistanceQuery(planar_chain, world, influence=2.0)
    query.update(q)
    query.record_pairs = True  # switched on later
    query.update(q)
    after_update = len(query.recorded_pairs)
    assert after_update > 0
    query.line_of_sight_clearance(0)
    query.robot_clearance()
    assert len(query.recorded_pairs) > after_update  # the clearances evaluate pairs too, appended
    query.recorded_pairs.clear()
    query.record_pairs = False
    query.update(q)
    assert query.recorded_pairs == []


# -- ProxSuite's own time ------------------------------------------------------------------------
def _qp() -> QPProblem:
    H = np.diag([2.0, 1.0, 3.0])
    g = np.array([-1.0, 2.0, -3.0])
    D = np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 1.0]])
    return QPProblem(H, g, D, np.array([-np.inf, 0.5]), np.array([0.2, np.inf]))


def test_proxsuite_times_itself_only_when_asked() -> None:
    plain = ProxSuiteBackend().solve(_qp())
    timed_backend = ProxSuiteBackend(compute_timings=True)
    timed = timed_backend.solve(_qp())
    assert plain.backend_time is None
    assert isinstance(timed.backend_time, float) and timed.backend_time >= 0.0
    np.testing.assert_array_equal(plain.y, timed.y)
    warm = timed_backend.solve(_qp())  # the kept QP object keeps timing itself
    assert isinstance(warm.backend_time, float)
    assert make_backend("proxsuite", {"compute_timings": True}).compute_timings is True
    with pytest.raises(vlink.InvalidInput, match="compute_timings"):
        ProxSuiteBackend(compute_timings="yes")  # type: ignore[arg-type]


def _stack_with_a_qp() -> tuple[list[vlink.Level], tuple[np.ndarray, np.ndarray]]:
    # The first level's free optimum (x = 1, 1, 0) breaks the bound on x_1: a QP is needed.
    levels = [vlink.Level(A=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], b=[1.0, 1.0]), vlink.Level(A=[[0.0, 0.0, 1.0]], b=[2.0])]
    return levels, (np.full(3, -0.5), np.full(3, 0.5))


def test_hqp_solution_reports_qps_and_proxsuite_time() -> None:
    levels, bounds = _stack_with_a_qp()
    plain = vlink.HierarchicalQP().solve(levels, bounds=bounds)
    timed = vlink.HierarchicalQP(backend_options={"compute_timings": True}).solve(levels, bounds=bounds)
    assert plain.qp_solves >= 1 and plain.qp_solves == timed.qp_solves
    assert plain.backend_time is None
    assert isinstance(timed.backend_time, float) and timed.backend_time >= 0.0
    np.testing.assert_array_equal(plain.x, timed.x)
    # Closed form only (no bound, no inequality): no QP, so no backend time spent.
    free = vlink.HierarchicalQP(backend_options={"compute_timings": True}).solve(levels)
    assert free.qp_solves == 0 and free.backend_time == 0.0
    # priority has no backend at all.
    assert vlink.PrioritySolver().solve(levels).backend_time is None


def test_hqp_backend_options_settable_and_checked() -> None:
    levels, bounds = _stack_with_a_qp()
    solver = vlink.HierarchicalQP()
    assert solver.solve(levels, bounds=bounds).backend_time is None
    solver.backend_options = {"compute_timings": True}
    assert isinstance(solver.solve(levels, bounds=bounds).backend_time, float)
    with pytest.raises(vlink.InvalidInput, match="backend_options"):
        solver.backend_options = {"compute_timing": True}  # a typo: ProxSuiteBackend takes no such option
    with pytest.raises(vlink.InvalidInput, match="backend_options"):
        solver.backend_options = ["compute_timings"]  # type: ignore[assignment]


@pytest.mark.skipif("quadprog" not in available_backends(), reason="quadprog not installed")
def test_a_backend_without_timers_reports_none() -> None:
    levels, bounds = _stack_with_a_qp()
    solution = vlink.HierarchicalQP("quadprog").solve(levels, bounds=bounds)
    assert solution.qp_solves >= 1 and solution.backend_time is None


# -- the controller ---------------------------------------------------------------------------------
def _controller(chain: vlink.Chain, **options: object) -> tuple[vlink.Controller, np.ndarray]:
    world, q = _planar_scene(chain)
    stack = vlink.TaskStack([
        vlink.TargetClosure(chain),
        vlink.Visibility(chain, influence=0.3, safety=0.08, form="damper"),
        vlink.Tracking(chain, range_goal=1.2, gain=1.0),
    ])
    distances = vlink.DistanceQuery(chain, world, influence=0.3)
    return vlink.Controller(chain, stack, method="hqp", dt=0.01, distances=distances, **options), q  # type: ignore[arg-type]


def test_controller_passes_backend_options_and_keeps_its_last_command(planar_chain: vlink.Chain) -> None:
    # ProxSuite times itself only when asked (compute_timings); the default backend, daqp,
    # reports DAQP's own time on its fast path whatever the option, so this is the ProxSuite
    # cascade's option, named.
    controller, q = _controller(planar_chain, backend="proxsuite", backend_options={"compute_timings": True})
    assert controller.last_command is None
    command = controller.step(q)
    assert controller.last_command is command
    assert command.solution.backend_time is not None
    plain, _ = _controller(planar_chain, backend="proxsuite")
    assert plain.step(q).solution.backend_time is None
    np.testing.assert_array_equal(plain.last_command.q_dot, command.q_dot)  # type: ignore[union-attr]


def test_phase_timer_times_only_the_phases_asked_for(planar_chain: vlink.Chain) -> None:
    everything, only_step = PhaseTimer(), PhaseTimer(phases=["step"])
    assert everything.phases == frozenset(PHASES)
    controller, q = _controller(planar_chain, timer=only_step)
    controller.step(q)
    assert set(only_step.last_wall) == {"step"} == set(only_step.last_cpu)
    controller.timer = everything
    controller.step(q)
    assert set(everything.last_wall) == set(PHASES)
    assert PhaseTimer("solve").phases == {"solve"}
    with pytest.raises(vlink.InvalidInput, match="'sense'"):
        PhaseTimer(phases=["step", "sense"])
