"""hqp's compiled report of an answer (vlink.solvers.report_kernels) against finish's numpy form.

``HierarchicalQP.finish`` on a stack the compiled path prepared reports the answer in one kernel
call: the clipped and unscaled answer, the variables at a bound and each level's infeasibility.
It must give the numpy form's Solution bit for bit (x, status, every level's status, the active
bounds, the bounds' violation, the deferred residuals), on random stacks and answers inside, at
and outside the bounds, crossed bounds and answers past the largest double (the same typed error);
and a level whose violation lies within the kernel's round-off margin of the tolerance is left
to numpy's own ``C @ y`` (UNDECIDED), so its status is numpy's even there.
"""

from __future__ import annotations

import numpy as np
import pytest

import vlink
from vlink.solvers import hqp, report_kernels
from vlink.solvers.levels import Level
from vlink.solvers.solution import Status
from test_scaling_kernels import _random_bounds, _random_stack, _same, _solver


def _finished(cascade, prepared, y, statuses=None):
    statuses = [Status.OPTIMAL] * len(prepared.stack) if statuses is None else statuses
    return cascade.finish(prepared, y.copy(), statuses, backend="test", start=0.0)


def _assert_same_solution(got, want):
    _same(got.x, want.x, "x")
    assert got.status == want.status
    assert [level.status for level in got.levels] == [level.status for level in want.levels]
    _same(got.active_bounds, want.active_bounds, "active_bounds")
    assert got.bounds_violation == want.bounds_violation
    for a, b in zip(got.levels, want.levels):
        assert a.equality_residual == b.equality_residual
        assert a.inequality_violation == b.inequality_violation
        _same(a.active_set, b.active_set, "active_set")


def _both(cascade, prepared, y, statuses=None):
    """finish with the compiled report and with numpy's (the same cascade, its report switched off).

    Over the random stacks' whole range a violation's norm may overflow to inf in numpy (which warns; the
    level is infeasible either way, and the kernel leaves such a level to numpy): not a warning here."""
    with np.errstate(over="ignore"):
        got = _finished(cascade, prepared, y, statuses)
        report, cascade._report = cascade._report, None
        try:
            want = _finished(cascade, prepared, y, statuses)
        finally:
            cascade._report = report
    return got, want


def test_the_verdict_codes_are_finish_s():
    assert (hqp._INFEASIBLE, hqp._UNDECIDED) == (report_kernels.INFEASIBLE, report_kernels.UNDECIDED)


@pytest.mark.parametrize("seed", range(30))
def test_the_compiled_report_is_the_numpy_form_bit_for_bit(seed):
    rng = np.random.default_rng(2600 + seed)
    cascade = _solver().cascade
    compared = 0
    for _ in range(20):
        n = int(rng.integers(1, 7))
        levels = _random_stack(rng, n, spread=[0, 3, 30][seed % 3])
        bounds = _random_bounds(rng, n, int(rng.integers(0, 5)))
        try:
            prepared = cascade.prepare(levels, bounds=bounds, n=n)
        except vlink.InvalidInput:  # a stack past the doubles: test_scaling_kernels' case
            continue
        if prepared.plan is None:  # the numpy form prepared it (crossed bounds, ...): nothing compiled to test
            continue
        for scale in (0.0, 1e-3, 1.0, 1e3):
            y = rng.standard_normal(n) * scale
            statuses = None
            if rng.random() < 0.3:  # a level whose backend failed is not tested for feasibility
                statuses = [Status.OPTIMAL] * len(prepared.stack)
                statuses[int(rng.integers(0, len(levels)))] = Status.SOLVER_FAILED
            got, want = _both(cascade, prepared, y, statuses)
            _assert_same_solution(got, want)
            compared += 1
    assert compared > 40


def test_answers_at_the_bounds_and_crossed_bounds():
    cascade = _solver().cascade
    levels = [Level(A=[[1.0, 0.0, 0.0]], b=[2.0]), Level(C=[[1.0, 1.0, 0.0], [0.0, -1.0, 1.0]], d=[0.5, 0.25])]
    for bounds in (([-1.0, -2.0, -np.inf], [1.0, 2.0, np.inf]), ([-1.0, 0.0, 0.0], [1.0, 0.0, 0.0])):
        prepared = cascade.prepare(levels, bounds=bounds, n=3)
        assert prepared.plan is not None
        pinned = bool((prepared.lower == 0.0).any())  # the second bounds fix two variables at 0
        for y, at_a_bound in ((prepared.lower, True), (prepared.upper, True), (np.array([5.0, -5.0, 0.1]), True),
                              (np.zeros(3), pinned)):
            y = np.where(np.isfinite(y), y, 0.1)
            got, want = _both(cascade, prepared, y)
            _assert_same_solution(got, want)
            assert (got.active_bounds.size > 0) == at_a_bound
    crossed = cascade.prepare(levels, bounds=([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]), n=3)  # the numpy form's path
    assert crossed.status == Status.BOUNDS_INFEASIBLE


def test_an_answer_past_the_largest_double_is_the_numpy_form_s_error():
    cascade = _solver().cascade
    prepared = cascade.prepare([Level(A=[[1e-300, 0.0]], b=[1e10])], n=2)
    assert prepared.plan is not None and prepared.variable > 900
    y = np.array([2.0 ** (1023 - prepared.variable + 2), 0.0])  # 2^variable y is past the largest double
    with pytest.raises(vlink.InvalidInput) as compiled:
        _finished(cascade, prepared, y)
    report, cascade._report = cascade._report, None
    try:
        with pytest.raises(vlink.InvalidInput) as numpy_form:
            _finished(cascade, prepared, y)
    finally:
        cascade._report = report
    assert str(compiled.value) == str(numpy_form.value)


def _borderline(cascade, offset):
    """A stack and a (normalized) answer at which its one inequality row is violated by the tolerance
    plus ``offset`` (the tolerance applies to the normalized stack, where y lives)."""
    levels = [Level(C=[[1.0, 0.0]], d=[1.0]), Level(A=[[0.0, 1.0]], b=[0.0])]
    prepared = cascade.prepare(levels, n=2)
    assert prepared.plan is not None
    C, d = prepared.normalized[0].C, prepared.normalized[0].d
    assert C.tolist() == [[1.0, 0.0]]
    return prepared, np.array([d[0] + cascade.tolerance + offset, 0.0])


def test_a_violation_at_the_tolerance_is_left_to_numpy():
    cascade = _solver().cascade
    for offset, expected in ((1e-6, report_kernels.INFEASIBLE), (-1e-6, report_kernels.FEASIBLE),
                             (0.0, report_kernels.UNDECIDED), (1e-17, report_kernels.UNDECIDED)):
        prepared, y = _borderline(cascade, offset)
        _, _, _, verdicts = cascade._reported(prepared, y, [Status.OPTIMAL] * len(prepared.levels))
        assert verdicts[0] == expected, offset
        got, want = _both(cascade, prepared, y)  # undecided or not, numpy's status
        _assert_same_solution(got, want)
        if expected != report_kernels.UNDECIDED:
            assert (got.levels[0].status == Status.LEVEL_INFEASIBLE) == (expected == report_kernels.INFEASIBLE)


def test_the_recorded_loops_answers_are_decided_in_the_kernel():
    """On a bundled hqp run every level's feasibility is decided by the kernel (none left to numpy), and
    every call is of one compiled version (no compile in a control step)."""
    from vlink.scenario import bundled_scenario
    from vlink.scenario.build import build

    built = build(bundled_scenario("samm-visibility").with_overrides(duration=0.5), "hqp")
    cascade = built.controller.solver.cascade
    undecided = []
    reported = cascade._reported

    def counting(prepared, y, statuses):
        answer = reported(prepared, y, statuses)
        if answer is not None:
            undecided.append(int((answer[3] == report_kernels.UNDECIDED).sum()))
        return answer

    cascade._reported = counting
    for k in range(built.simulation.steps):
        built.simulation.step(k)
    assert len(undecided) == built.simulation.steps and sum(undecided) == 0
    assert len(report_kernels.report.signatures) == 1  # one compiled version: every call the same types
