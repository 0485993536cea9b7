"""hqp backend "daqp" (DAQP's native hierarchy, certified, the cascade as fallback) equals the cascade.

The cascade of docs/design.md section 3 (``HierarchicalQP`` on ProxSuite) is the
reference: on the stacks of tests/test_hqp.py, the scale range of
tests/test_solver_scale.py and the recorded samm-visibility loop, backend "daqp"
gives the same answer (to the tolerances tests/test_hqp.py holds ProxSuite to), the
same statuses and the same strict errors. Which path ran is in ``Solution.backend``:
``"daqp"`` (DAQP's answer, certified) or ``"daqp->proxsuite"`` (the cascade's).
"""

from __future__ import annotations

import numpy as np
import pytest
from factories import (
    expected_factor,
    random_bounds,
    random_equality_stack,
    random_mixed_stack,
    rng_for,
    scaled_bounds,
    scaled_levels,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import vlink
from vlink.solvers.daqp_hierarchy import DaqpHierarchicalQP
from vlink.solvers.solver import make_solver

# The tolerances of tests/test_hqp.py: hqp against its references, the bounds.
EQUIVALENCE_TOL = 1e-6
BOUND_TOL = 1e-9
# Closed-loop commands of the two backends on samm-visibility agree to this.
LOOP_TOL = 1e-8
FAST, FALLBACK = "daqp", "daqp->proxsuite"


def _relative_error(x, reference):
    return float(np.abs(x - reference).max() / (1.0 + np.abs(reference).max()))


def _both(levels, bounds=None, **options):
    _, cascade = vlink.solve_levels(levels, bounds=bounds, backend="proxsuite", **options)
    _, daqp = vlink.solve_levels(levels, bounds=bounds, backend="daqp", **options)
    return cascade, daqp


def assert_same(cascade, daqp, context, bounds=None):
    assert daqp.backend in (FAST, FALLBACK), context
    assert np.all(np.isfinite(daqp.x)), context
    assert daqp.status == cascade.status, (context, daqp.status, cascade.status, daqp.backend)
    assert [r.status for r in daqp.levels] == [r.status for r in cascade.levels], (context, daqp.backend)
    assert _relative_error(daqp.x, cascade.x) <= EQUIVALENCE_TOL, (context, daqp.backend)
    scale = 1.0 + cascade.residuals.max(initial=0.0)
    assert np.abs(daqp.residuals - cascade.residuals).max(initial=0.0) <= EQUIVALENCE_TOL * scale, context
    if bounds is not None and daqp.status != "bounds_infeasible":
        assert np.all(daqp.x >= bounds[0] - BOUND_TOL) and np.all(daqp.x <= bounds[1] + BOUND_TOL), context


@pytest.mark.parametrize("chunk", range(2))
def test_equality_stacks(chunk):
    """The equality stacks of test_hqp (degenerate kinds included), free and with wide bounds."""
    paths = {FAST: 0, FALLBACK: 0}
    for seed in range(chunk * 60, (chunk + 1) * 60):
        levels = random_equality_stack(rng_for(seed))
        n = levels[0].n
        for bounds in (None, (np.full(n, -1e4), np.full(n, 1e4))):
            cascade, daqp = _both(levels, bounds)
            assert_same(cascade, daqp, seed)
            paths[daqp.backend] += 1
    assert paths[FAST] > 0  # the fast path is certified on some of them, not always refused


@pytest.mark.parametrize("independent", [True, False])
def test_mixed_stacks_with_bounds(independent):
    """The mixed stacks of test_hqp: inequalities, bounds, conflicting and dependent rows."""
    paths = {FAST: 0, FALLBACK: 0}
    for seed in range(120):
        rng = rng_for(20_000 + seed)
        levels = random_mixed_stack(rng, independent=independent)
        bounds = random_bounds(rng, levels[0].n, width=float(rng.uniform(0.01, 2.0)))
        cascade, daqp = _both(levels, bounds)
        assert_same(cascade, daqp, seed, bounds)
        paths[daqp.backend] += 1
    assert paths[FAST] > 0


def test_duplicate_and_rank_deficient_rows():
    rng = rng_for(5)
    n = 8
    A1, b1 = rng.normal(size=(3, n)), rng.normal(size=3)
    cases = {
        "duplicate, same target": [vlink.Level(A=A1, b=b1), vlink.Level(A=A1, b=b1), vlink.Level(A=rng.normal(size=(2, n)), b=rng.normal(size=2))],
        "duplicate, other target": [vlink.Level(A=A1, b=b1), vlink.Level(A=A1[:2], b=rng.normal(size=2))],
        "rank deficient": [vlink.Level(A=rng.normal(size=(4, 2)) @ rng.normal(size=(2, n)), b=rng.normal(size=4))],
        "in the span": [vlink.Level(A=A1, b=b1), vlink.Level(A=rng.normal(size=(2, 3)) @ A1, b=rng.normal(size=2))],
        "repeated row in a level": [vlink.Level(A=np.vstack([A1, A1[:1]]), b=np.concatenate([b1, [b1[0] + 1.0]]))],
    }
    bounds = (np.full(n, -0.5), np.full(n, 0.5))
    for name, levels in cases.items():
        for b in (None, bounds):
            cascade, daqp = _both(levels, b)
            assert_same(cascade, daqp, name, b)


def test_infeasible_bounds_status_and_strict():
    rng = rng_for(1)
    levels = random_equality_stack(rng, n=6, n_levels=3)
    lower, upper = -np.ones(6), np.ones(6)
    lower[2], upper[2] = 2.0, 1.0  # crossed
    cascade, daqp = _both(levels, (lower, upper))
    assert daqp.status == "bounds_infeasible" and daqp.x[2] == pytest.approx(1.5)
    assert daqp.bounds_violation == pytest.approx(cascade.bounds_violation)
    assert_same(cascade, daqp, "crossed")
    with pytest.raises(vlink.InfeasibleProblem) as error:
        vlink.solve_levels(levels, bounds=(lower, upper), backend="daqp", strict=True)
    assert error.value.level is None and error.value.violation == pytest.approx(0.5)


def test_infeasible_level_status_and_strict():
    # x1 <= -1 and x1 >= 1 cannot both hold: the least violation is x1 = 0 (unit rows: the fast path).
    C = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    levels = [vlink.Level(C=C, d=[-1.0, -1.0], name="crossed"), vlink.Level(A=np.eye(3), b=[5.0, 2.0, -1.0])]
    bounds = (np.full(3, -3.0), np.full(3, 3.0))
    cascade, daqp = _both(levels, bounds)
    assert daqp.backend == FAST
    assert daqp.status == "level_infeasible" and daqp.levels[0].status == "level_infeasible"
    assert np.allclose(daqp.x, [0.0, 2.0, -1.0], atol=1e-9)
    assert list(daqp.active_sets[0]) == [0, 1]
    assert_same(cascade, daqp, "crossed level")
    with pytest.raises(vlink.InfeasibleProblem) as error:
        vlink.solve_levels(levels, backend="daqp", strict=True)
    assert error.value.level == 0 and error.value.solution is not None
    solver = make_solver("hqp", backend="daqp", strict=True)
    with pytest.raises(vlink.InfeasibleProblem):
        solver.solve(levels, bounds=bounds)
    assert solver.solve(levels, bounds=bounds, strict=False).status == "level_infeasible"


def test_one_call_gives_the_minimum_norm_answer():
    """DAQP's first call has no minimum-norm level (its least-distance objective is that norm): on
    under-determined levels, free and bounded, with a conflicting level and an inequality held, the
    fast path's answer is certified after that one call and is the smallest x of the levels' optimal
    set (the cascade's, and Moore-Penrose's where no bound or inequality is held)."""
    # x0 + x1 = 2 in three variables: the smallest x is (1, 1, 0).
    levels = [vlink.Level(A=np.array([[1.0, 1.0, 0.0]]), b=[2.0])]
    solution = make_solver("hqp", backend="daqp").solve(levels, n=3)
    assert solution.backend == FAST and solution.qp_solves == 1
    np.testing.assert_allclose(solution.x, [1.0, 1.0, 0.0], atol=1e-12)
    # Then x0 - x1 = 4 and x1 - x0 = -2 below it, conflicting rows of equal norms (least squares:
    # x0 - x1 = 3), and x2 >= 1 held by a bound.
    levels.append(vlink.Level(A=np.array([[1.0, -1.0, 0.0], [-1.0, 1.0, 0.0]]), b=[4.0, -2.0]))
    bounds = (np.array([-10.0, -10.0, 1.0]), np.full(3, 10.0))
    cascade, daqp = _both(levels, bounds)
    assert daqp.backend == FAST and daqp.qp_solves == 1
    assert_same(cascade, daqp, "under-determined", bounds)
    np.testing.assert_allclose(daqp.x, [2.5, -0.5, 1.0], atol=1e-9)


def test_a_conflicting_level_of_unequal_row_norms_falls_back():
    """DAQP weighs a soft row by 1/|row|^2: a conflicting level of unequal norms is not
    its least-squares answer; the certificate sees it and the cascade answers. With
    equal norms the metric is the same and DAQP's answer is certified."""
    A = np.array([[1.0, 0.0], [10.0, 0.0]])
    unequal = [vlink.Level(A=A, b=[1.0, 0.0])]
    cascade, daqp = _both(unequal)
    assert daqp.backend == FALLBACK
    assert_same(cascade, daqp, "unequal")
    assert cascade.x[0] == pytest.approx(1.0 / 101.0)  # the unweighted least squares
    equal = [vlink.Level(A=np.array([[1.0, 0.0], [1.0, 0.0]]), b=[1.0, 0.0])]
    cascade, daqp = _both(equal)
    assert daqp.backend == FAST and daqp.x[0] == pytest.approx(0.5, abs=1e-12)
    assert_same(cascade, daqp, "equal")


def test_weights_and_empty_stacks_go_to_the_cascade_or_match_it():
    rng = rng_for(3)
    levels = random_equality_stack(rng, n=10)
    weights = rng.uniform(0.2, 5.0, size=10)
    cascade, daqp = _both(levels, weights=weights)
    assert daqp.backend == FALLBACK  # the fast path is for W = I
    assert_same(cascade, daqp, "weights")
    bounds = ([1.0, -2.0, -1.0], [2.0, -1.0, 1.0])
    x, info = vlink.solve_levels([], n=3, bounds=bounds, backend="daqp")
    assert np.allclose(x, [1.0, -1.0, 0.0]) and info.status == "optimal" and info.backend == FAST


@pytest.mark.parametrize("mode", ["levels", "answer"])
def test_the_scale_range_of_the_solver_scale_tests(mode):
    """Levels (or right-hand sides and bounds) times 10^-150 ... 10^150: the same answer as the cascade."""
    rng = rng_for(600)
    levels = random_mixed_stack(rng, n=10, independent=True)
    bounds = random_bounds(rng, 10, width=20.0)
    for decade in range(-150, 151, 30):
        s = 10.0**decade
        cascade, daqp = _both(scaled_levels(levels, s, mode), scaled_bounds(bounds, s, mode))
        factor = expected_factor(s, mode)
        assert daqp.status == cascade.status, decade
        assert np.linalg.norm(daqp.x / factor - cascade.x / factor) <= EQUIVALENCE_TOL * (1.0 + np.linalg.norm(cascade.x / factor)), decade


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 14), levels=st.integers(1, 4),
       width=st.floats(0.01, 5.0), bounded=st.booleans())
def test_property_daqp_equals_the_cascade(seed, n, levels, width, bounded):
    rng = rng_for(seed)
    stack = random_mixed_stack(rng, n=n, n_levels=levels)
    bounds = random_bounds(rng, n, width=width) if bounded else None
    cascade, daqp = _both(stack, bounds)
    assert_same(cascade, daqp, seed, bounds)


def test_samm_visibility_loop_matches_the_cascade_on_the_fast_path():
    """60 closed-loop steps of samm-visibility: the two backends' commands agree, and
    DAQP's own answer is the one used (the certificate does not send every step to the cascade)."""
    from vlink.scenario import bundled_scenario
    from vlink.scenario.build import build

    steps = 60
    scenario = bundled_scenario("samm-visibility").with_overrides(duration=0.01 * (steps + 2))
    runs = {}
    for backend in ("proxsuite", "daqp"):
        built = build(scenario.with_overrides(backend=backend), "hqp")
        commands, paths = [], []
        for k in range(steps):
            built.simulation.step(k)
            command = built.controller.last_command
            commands.append(command.phi_dot.copy())
            paths.append(command.solution.backend)
        runs[backend] = (np.array(commands), paths)
    assert set(runs["proxsuite"][1]) == {"proxsuite"}
    np.testing.assert_allclose(runs["daqp"][0], runs["proxsuite"][0], rtol=0.0, atol=LOOP_TOL)
    fast = sum(path == FAST for path in runs["daqp"][1])
    assert fast == steps, runs["daqp"][1]


def test_selection_by_name():
    solver = make_solver("hqp", backend="daqp")
    assert isinstance(solver, DaqpHierarchicalQP) and solver.backend == "daqp"
    assert isinstance(make_solver("hqp", backend="proxsuite"), vlink.HierarchicalQP)


def test_the_daqp_solver_takes_the_settings_of_the_cascade() -> None:
    """The default hqp solver of a control loop is set like HierarchicalQP: strict, backend
    options (its fallback's), rcond, weights; a bad value is the same typed error."""
    solver = make_solver("hqp")
    assert solver.backend == "daqp"
    solver.strict = True
    assert solver.strict is True and solver.cascade.strict is True
    with pytest.raises(vlink.InvalidInput):
        solver.strict = "yes"  # type: ignore[assignment]
    solver.backend_options = {"compute_timings": True}
    assert solver.cascade.backend_options == {"compute_timings": True}
    with pytest.raises(vlink.InvalidInput):
        solver.backend_options = {"no_such_option": 1}
    assert solver.rcond == solver.cascade.rcond


def test_a_fallback_counts_the_daqp_calls_that_ran() -> None:
    """A conflicting level of unequal row norms fails the certificate after DAQP's two calls:
    the cascade's QPs and those two are counted, the path named."""
    levels = [vlink.Level(A=np.array([[1.0, 0.0], [10.0, 0.0]]), b=np.array([1.0, 0.0]))]
    solver = make_solver("hqp", backend="daqp", backend_options={"compute_timings": True})
    solution = solver.solve(levels, n=2)
    cascade = vlink.HierarchicalQP("proxsuite").solve(levels, n=2)
    assert solution.backend == "daqp->proxsuite"
    assert solution.qp_solves == cascade.qp_solves + 2
    assert solution.backend_time is not None and solution.backend_time > 0.0
    np.testing.assert_allclose(solution.x, cascade.x, atol=1e-9)


@pytest.mark.parametrize(("name", "steps"), [("samm-visibility", 620), ("planar-visibility", 1200)])
def test_the_visibility_loops_stay_on_the_fast_path(name: str, steps: int) -> None:
    """The closed loops whose stacks fell back most (samm-visibility: 228 of its 1400 steps, all
    within its first 620; planar-visibility: 511 of 1200) are certified on DAQP's answer: the
    kept rows' multipliers of a wrong sign where others balance (dependent rows), a line of
    sight held by a lower level's optimum (a free multiplier below it), and DAQP's exit flag 3
    (a success) no longer refuse them. No step falls back: 18 of planar's did while the
    certificate saw DAQP's second answer only (1e-9 apart from the cascade's, past its tolerance);
    it now sees the first, and the second only if it refuses the first."""
    from vlink.scenario import bundled_scenario
    from vlink.scenario.build import build

    built = build(bundled_scenario(name).with_overrides(duration=0.01 * (steps + 2)), "hqp")
    assert built.controller.solver.backend == "daqp"
    paths = []
    for k in range(steps):
        built.simulation.step(k)
        paths.append(built.controller.last_command.solution.backend)
    assert sum(path == FALLBACK for path in paths) == 0


def test_the_certificate_refuses_an_answer_moved_off_the_optimum() -> None:
    """The certificate is a proof: the cascade's answer moved by 1e-3 (in the normalized
    units, relative) is no lexicographic optimum (the minimum norm makes the optimum unique),
    and is never certified, whichever way the multipliers are looked for."""
    from vlink.solvers.daqp_hierarchy import certified

    cascade = vlink.HierarchicalQP("proxsuite")
    checked = certified_optima = 0
    for seed in range(80):
        rng = rng_for(40_000 + seed)
        levels = random_mixed_stack(rng, independent=bool(seed % 2))
        n = levels[0].n
        bounds = random_bounds(rng, n, width=float(rng.uniform(0.05, 2.0))) if seed % 3 else None
        prepared = cascade.prepare(levels, bounds=bounds)
        solution = cascade.solve_prepared(prepared, start=0.0)
        if solution.status != "optimal":
            continue
        y = np.ldexp(solution.x, -prepared.variable)
        certified_optima += certified(prepared, y)
        for _ in range(3):
            step = rng.normal(size=n)
            moved = y + 1e-3 * (1.0 + np.abs(y).max()) * step / np.linalg.norm(step)
            assert not certified(prepared, moved), seed
            checked += 1
    assert checked > 100 and certified_optima > 0


def test_the_certificate_refuses_the_optimum_of_a_row_held_that_should_not_be() -> None:
    """Balanced but not optimal: an inequality row inactive at the optimum, forced to hold
    (made an equality of its level), gives an answer whose gradients the rows above
    balance, with a multiplier of the wrong sign on that row. Neither another choice of
    multipliers (dependent rows) nor a row freed by a level above (held by that level's
    optimum) may certify it: the answer is not the optimum, which is unique."""
    from vlink.solvers.daqp_hierarchy import certified

    cascade = vlink.HierarchicalQP("proxsuite")
    refused = 0
    for seed in range(120):
        rng = rng_for(40_000 + seed)
        levels = random_mixed_stack(rng, independent=bool(seed % 2))
        bounds = random_bounds(rng, levels[0].n, width=float(rng.uniform(0.05, 2.0))) if seed % 3 else None
        prepared = cascade.prepare(levels, bounds=bounds)
        optimum = cascade.solve_prepared(prepared, start=0.0)
        if optimum.status != "optimal":
            continue
        for k, level in enumerate(levels):
            slack = level.C @ optimum.x - level.d if level.n_in else np.zeros(0)
            inactive = np.flatnonzero(slack < -1e-3 * (1.0 + np.abs(level.d)))
            if not inactive.size:
                continue
            i, rest = inactive[0], np.arange(level.n_in) != inactive[0]
            forced = vlink.Level(A=np.vstack([level.A, level.C[i:i + 1]]), b=np.append(level.b, level.d[i]),
                                 C=level.C[rest] if rest.any() else None, d=level.d[rest] if rest.any() else None)
            other = cascade.solve([*levels[:k], forced, *levels[k + 1:]], bounds=bounds)
            if other.status != "optimal" or _relative_error(other.x, optimum.x) < 1e-6:
                continue
            assert not certified(prepared, np.ldexp(other.x, -prepared.variable)), (seed, k)
            refused += 1
            break
    assert refused > 50
