"""Solver scale (issue 16): the same stack at any scale gives the scaled answer, or a typed error.

Two scalings, each with the answer the math gives:

- *levels*: every level's ``A, b, C, d`` times ``s`` (bounds unchanged). A level is a
  set of equations, ``(s A) x = s b`` asks what ``A x = b`` asks, and the least-squares
  objective with its slacks is only multiplied by ``s^2``: ``x`` is unchanged.
- *answer*: the right-hand sides ``b, d`` and the bounds times ``s`` (matrices
  unchanged): with ``x = s y`` every level and bound becomes the unscaled one in ``y``,
  and the weighted minimum norm has the same minimizer: ``x`` is ``s`` times the
  unscaled answer.

Scales are powers of ten, so the scaled data is rounded (one ulp per entry): the
answers then agree to :data:`SCALE_TOL` relative (the design's 1e-6 of section 3),
not bit for bit. Statuses agree exactly: a scaled stack is never ``optimal`` where
the unscaled one is not, and never returns NaN.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import vlink
from vlink.solvers.paper import PaperSolver
from factories import (
    expected_factor,
    random_bounds,
    random_equality_stack,
    random_mixed_stack,
    rng_for,
    scaled_bounds,
    scaled_levels,
)

SCALE_TOL = 1e-6
# Every 10 decades over the range the issue asks for, and the extremes.
DECADES = tuple(range(-150, 151, 10))
WIDE_DECADES = (-300, -250, -200, -154, 154, 200, 250, 300)
SETTINGS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def assert_scaled(reference: vlink.Solution, solution: vlink.Solution, s: float, mode: str, context,
                  levels) -> None:
    """``solution`` is ``reference`` (the solution of ``levels``) scaled as the math says: x, statuses, residuals."""
    factor = expected_factor(s, mode)
    x, expected = solution.x, reference.x * factor
    assert np.all(np.isfinite(x)), context
    error = np.linalg.norm(x / factor - reference.x)  # compared at unit scale: no over/underflow
    assert error <= SCALE_TOL * max(np.linalg.norm(reference.x), 1e-12), (context, x, expected)
    assert solution.status == reference.status, (context, solution.status, reference.status)
    assert [r.status for r in solution.levels] == [r.status for r in reference.levels], context
    # Residuals are in the rows' units: times s in both modes (A x - b scales by s).
    residuals = solution.residuals / s
    assert np.all(np.isfinite(residuals)), context
    # A level's residual moves with x by at most ||[A; C]||_2 ||x' - x|| (both norms are 1-Lipschitz in
    # their rows' values): the x just found within SCALE_TOL may move it that much. An ill-conditioned
    # random stack asks for |x| ~ 1e5 (seed 303, the example below), and then that is above SCALE_TOL.
    moved = error * np.array([np.linalg.norm(np.vstack([level.A, level.C]), 2) for level in levels])
    tolerance = SCALE_TOL * (np.abs(reference.residuals) + 1.0 + reference.residuals.max(initial=0.0)) + moved
    assert np.all(np.abs(residuals - reference.residuals) <= tolerance), (context, residuals, reference.residuals)


def solve(levels, method, bounds=None, **options):
    return vlink.solve_levels(levels, method=method, bounds=bounds, **options)[1]


# --- equality stacks: priority and hqp --------------------------------------------


@pytest.mark.parametrize("method", ["priority", "hqp"])
@pytest.mark.parametrize("mode", ["levels", "answer"])
@pytest.mark.parametrize("seed", range(3))
def test_equality_stacks_scale(method, mode, seed):
    levels = random_equality_stack(rng_for(seed), n=int(rng_for(seed).integers(6, 14)))
    reference = solve(levels, method)
    for decade in DECADES:
        s = 10.0**decade
        assert_scaled(reference, solve(scaled_levels(levels, s, mode), method), s, mode, (seed, decade), levels)


@pytest.mark.parametrize("method", ["priority", "hqp"])
@pytest.mark.parametrize("seed", range(2))
def test_levels_scale_over_the_whole_double_range(method, seed):
    """A level is divided by its own size, so a whole stack near 1e-300 or 1e300 (a
    Gaussian-force level far from obstacles is near 1e-200) is solved like one near 1."""
    levels = random_equality_stack(rng_for(100 + seed), n=10)
    reference = solve(levels, method)
    for decade in WIDE_DECADES:
        s = 10.0**decade
        assert_scaled(reference, solve(scaled_levels(levels, s, "levels"), method), s, "levels", (seed, decade), levels)


@pytest.mark.parametrize("method", ["priority", "hqp"])
@pytest.mark.parametrize("seed", range(2))
def test_answers_scale_over_the_whole_double_range(method, seed):
    """x itself near 1e-300 or 1e300 (right-hand sides and bounds scaled): hqp solves
    for x / t with t the size the stack asks, so its tolerances still hold; residuals
    are formed without the squares that overflow past 1e154."""
    rng = rng_for(600 + seed)
    if method == "hqp":
        levels = random_mixed_stack(rng, n=10, independent=True)
        bounds = random_bounds(rng, 10, width=20.0)
    else:
        levels, bounds = random_equality_stack(rng, n=10), None
    reference = solve(levels, method, bounds)
    for decade in WIDE_DECADES:
        s = 10.0**decade
        solution = solve(scaled_levels(levels, s, "answer"), method, scaled_bounds(bounds, s, "answer"))
        assert_scaled(reference, solution, s, "answer", (seed, decade), levels)


@pytest.mark.parametrize("mode", ["levels", "answer"])
def test_damped_priority_scales_with_damping_in_task_units(mode):
    """lambda and epsilon are in the task's units: with the levels scaled by s they
    scale by s too (x unchanged); with the right-hand sides scaled the law is linear."""
    levels = random_equality_stack(rng_for(7), n=9)
    reference = solve(levels, "priority", damping=0.05, damping_threshold=0.2)
    for decade in DECADES:
        s = 10.0**decade
        unit = s if mode == "levels" else 1.0
        solution = solve(scaled_levels(levels, s, mode), "priority", damping=0.05 * unit, damping_threshold=0.2 * unit)
        assert_scaled(reference, solution, s, mode, decade, levels)


# --- inequality levels with bounds: hqp ---------------------------------------------


@pytest.mark.parametrize("mode", ["levels", "answer"])
@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("wide", [False, True])
def test_inequality_stacks_with_bounds_scale(mode, seed, wide):
    """Tight bounds: infeasible levels (their least violation scales too); wide bounds
    and independent rows: optimal stacks with active inequalities and bounds."""
    rng = rng_for(200 + seed)
    n = int(rng.integers(8, 16))
    levels = random_mixed_stack(rng, n=n, independent=wide)
    bounds = random_bounds(rng, n, width=20.0 if wide else 1.0)
    reference = solve(levels, "hqp", bounds)
    if wide and seed in (0, 1):  # what the seeds give: the test covers both kinds of answer
        assert reference.status == "optimal" and any(len(a) for a in reference.active_sets)
    if not wide:
        assert reference.status == "level_infeasible"
    for decade in DECADES:
        s = 10.0**decade
        solution = solve(scaled_levels(levels, s, mode), "hqp", scaled_bounds(bounds, s, mode))
        assert_scaled(reference, solution, s, mode, (seed, decade), levels)
        lower, upper = scaled_bounds(bounds, s, mode)
        assert np.all(solution.x >= lower) and np.all(solution.x <= upper), (seed, decade)


@pytest.mark.parametrize("seed", range(2))
def test_inequality_levels_scale_over_the_whole_double_range(seed):
    rng = rng_for(300 + seed)
    levels = random_mixed_stack(rng, n=10)
    bounds = random_bounds(rng, 10)
    reference = solve(levels, "hqp", bounds)
    for decade in WIDE_DECADES:
        s = 10.0**decade
        assert_scaled(reference, solve(scaled_levels(levels, s, "levels"), "hqp", bounds), s, "levels", (seed, decade),
                      levels)


def test_a_violated_inequality_is_never_optimal_at_small_scale():
    """The issue's case: data near 1e-154 used to give x = 0, "optimal", with C x > d
    (an absolute feasibility tolerance of 1e-8 that every violation passed)."""
    C = np.array([[1.0, 0.0], [0.0, 1.0]])
    d = np.array([-1.0, -2.0])  # x <= (-1, -2): excludes 0
    for decade in (-300, -200, -154, -100, 0, 100, 154, 200, 300):
        s = 10.0**decade
        x, info = vlink.solve_levels([vlink.Level(C=C * s, d=d * s)], method="hqp")
        assert info.status == "optimal" and np.allclose(x, [-1.0, -2.0]), (decade, x, info.status)
        # Infeasible against bounds: the status says so at every scale.
        x, info = vlink.solve_levels([vlink.Level(C=C * s, d=d * s)], method="hqp", bounds=([0.0, 0.0], [1.0, 1.0]))
        assert info.status == "level_infeasible" and np.allclose(x, 0.0), (decade, x, info.status)


# --- the paper law --------------------------------------------------------------------


def paper_levels(rng: np.random.Generator, n: int, m: int) -> list[vlink.Level]:
    return [
        vlink.Level(A=rng.normal(size=(m, n)), b=rng.normal(size=m), name="closure"),
        vlink.Level(A=np.eye(n), b=rng.normal(size=n), name="xi"),
        vlink.Level(A=np.eye(n), b=rng.normal(size=n), name="xi_2"),
    ]


def scaled_paper(levels: list[vlink.Level], s: float, mode: str) -> list[vlink.Level]:
    """The closure scaled as the mode says; xi and xi_2 are motions in x: times s
    only with the answer (mode "answer"); their matrix stays I (the law's form)."""
    closure, *motions = levels
    A = closure.A * (s if mode == "levels" else 1.0)
    out = [vlink.Level(A=A, b=closure.b * s, name=closure.name)]
    factor = expected_factor(s, mode)
    return out + [vlink.Level(A=level.A, b=level.b * factor, name=level.name) for level in motions]


@pytest.mark.parametrize("mode", ["levels", "answer"])
@pytest.mark.parametrize("damping", [0.0, 0.05])
def test_paper_law_scales(mode, damping):
    levels = paper_levels(rng_for(400), 7, 3)
    reference = PaperSolver(damping=damping).solve(levels)
    for decade in DECADES:
        s = 10.0**decade
        unit = s if mode == "levels" else 1.0
        solution = PaperSolver(damping=damping * unit).solve(scaled_paper(levels, s, mode))
        factor = expected_factor(s, mode)
        assert np.all(np.isfinite(solution.x)), decade
        error = np.linalg.norm(solution.x / factor - reference.x)
        assert error <= SCALE_TOL * np.linalg.norm(reference.x), (decade, solution.x)
        assert solution.status == reference.status == "optimal"


# --- hypothesis: any stack, any scale ------------------------------------------------


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), decade=st.integers(-150, 150), mode=st.sampled_from(["levels", "answer"]),
       method=st.sampled_from(["priority", "hqp"]), bounded=st.booleans())
# Found by hypothesis: x ~ 1e5, its 1e-6 relative moving the residuals by ~1e-6 (assert_scaled).
@example(seed=303, decade=-1, mode="levels", method="priority", bounded=False)
def test_any_stack_at_any_scale(seed, decade, mode, method, bounded):
    rng = rng_for(seed)
    n = int(rng.integers(5, 13))
    if method == "hqp":
        levels = random_mixed_stack(rng, n=n)
        bounds = random_bounds(rng, n) if bounded else None
    else:
        levels, bounds = random_equality_stack(rng, n=n), None
    s = 10.0 ** decade
    reference = solve(levels, method, bounds)
    solution = solve(scaled_levels(levels, s, mode), method, scaled_bounds(bounds, s, mode))
    assert_scaled(reference, solution, s, mode, (seed, decade), levels)


# --- what cannot be represented, and the options' ranges ------------------------------


@pytest.mark.parametrize("method", ["priority", "hqp"])
def test_an_answer_beyond_the_doubles_is_a_typed_error(method):
    """A ~ 1e-300, b ~ 1e10: x ~ 1e310 is no double. A typed error, never inf or NaN."""
    level = vlink.Level(A=np.array([[1e-300, 0.0], [0.0, 2e-300]]), b=np.array([1e10, 1e10]))
    with pytest.raises(vlink.InvalidInput, match="levels"):
        vlink.solve_levels([level], method=method)


def test_paper_law_answer_beyond_the_doubles_is_a_typed_error():
    n = 3
    levels = [vlink.Level(A=np.eye(n)[:2] * 1e-300, b=[1e10, 1e10]), vlink.Level(A=np.eye(n), b=np.zeros(n))]
    with pytest.raises(vlink.InvalidInput, match="levels"):
        PaperSolver().solve(levels)


def test_the_issue_cases_are_answered_or_refused_by_type():
    rng = rng_for(16)
    A, b = rng.normal(size=(1, 2)), rng.normal(size=1)
    x1, _ = vlink.solve_levels([vlink.Level(A=A, b=b)], method="priority")
    for s in (1e-300, 1e-154, 1e300):
        for method in ("priority", "hqp"):
            x, info = vlink.solve_levels([vlink.Level(A=A * s, b=b * s)], method=method)
            assert np.allclose(x, x1, rtol=SCALE_TOL) and info.status == "optimal", (s, method, x)


@pytest.mark.parametrize("damping", [1e155, 1e200, 1e300, 1.7e308])
def test_huge_damping_is_answered_not_an_overflow(damping):
    """lambda^2 is never formed past 1e100: x -> J^T xdot / lambda^2, about 0."""
    level = vlink.Level(A=[[1.0, 2.0]], b=[3.0])
    x, info = vlink.solve_levels([level], method="priority", damping=damping)
    assert np.all(np.isfinite(x)) and np.abs(x).max() <= 1e-250
    x, info = vlink.solve_levels([level], method="priority", damping=damping, damping_threshold=1.0)
    assert np.all(np.isfinite(x))
    assert np.all(np.isfinite(PaperSolver(damping=damping).solve(
        [level, vlink.Level(A=np.eye(2), b=np.zeros(2))]).x))


def test_damped_inverse_matches_the_formula_where_it_can_be_formed():
    from vlink.solvers.pseudo_inverse import damped_inverse

    sigma = np.array([1e-8, 1e-3, 0.5, 1.0, 3.0, 1e4])
    for lam in (1e-6, 0.1, 1.0, 7.0, 1e3):
        assert np.allclose(damped_inverse(sigma, lam), sigma / (sigma**2 + lam**2), rtol=1e-14, atol=0.0)
    assert np.all(damped_inverse(sigma, 1e300) >= 0.0)


@pytest.mark.parametrize("rcond", [0.0, 1e-20, 1e-15, 1.0, 10.0, -1e-9, float("nan"), float("inf")])
@pytest.mark.parametrize("method", ["priority", "hqp"])
def test_rcond_out_of_range_is_refused_by_name(rcond, method):
    with pytest.raises(vlink.InvalidInput, match="rcond") as raised:
        vlink.solve_levels([vlink.Level(A=[[1.0, 0.0]], b=[1.0])], method=method, rcond=rcond)
    assert raised.value.name == "rcond"


@pytest.mark.parametrize("rcond", [1e-14, 1e-9, 1e-3, 0.5])
def test_rcond_in_range_is_taken(rcond):
    for method in ("priority", "hqp"):
        x, info = vlink.solve_levels([vlink.Level(A=[[1.0, 0.0]], b=[1.0])], method=method, rcond=rcond)
        assert np.allclose(x, [1.0, 0.0]) and info.status == "optimal"


def test_rcond_zero_is_taken_with_damping():
    """Damping bounds every inverted value by 1/(2 lambda): rcond = 0 is then safe."""
    x, _ = vlink.solve_levels([vlink.Level(A=[[1.0, 0.0]], b=[1.0])], method="priority", rcond=0.0, damping=0.1)
    assert np.all(np.isfinite(x))
    with pytest.raises(vlink.InvalidInput, match="rcond"):
        PaperSolver(rcond=0.0)
    PaperSolver(rcond=0.0, damping=0.1)


@pytest.mark.parametrize("damping", [-1.0, float("nan"), float("inf")])
def test_damping_out_of_range_is_refused_by_name(damping):
    with pytest.raises(vlink.InvalidInput, match="damping"):
        vlink.solve_levels([vlink.Level(A=[[1.0, 0.0]], b=[1.0])], method="priority", damping=damping)


def test_a_gaussian_force_level_far_from_obstacles_still_acts():
    """A level near 1e-200 (both its row and its target) is not refused, and not lost:
    it is served in the freedom the higher levels leave, as at scale 1."""
    rng = rng_for(11)
    top = vlink.Level(A=rng.normal(size=(2, 5)), b=rng.normal(size=2), name="closure")
    force = vlink.Level(A=rng.normal(size=(2, 5)), b=rng.normal(size=2), name="force")
    for method in ("priority", "hqp"):
        x1, info1 = vlink.solve_levels([top, force], method=method)
        tiny = vlink.Level(A=force.A * 1e-200, b=force.b * 1e-200, name="force")
        x, info = vlink.solve_levels([top, tiny], method=method)
        assert np.allclose(x, x1, rtol=SCALE_TOL, atol=0.0) and info.status == info1.status, method
        assert info.levels[1].equality_residual == pytest.approx(1e-200 * info1.levels[1].equality_residual, rel=1e-6)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), method=st.sampled_from(["priority", "hqp"]), data=st.data())
def test_each_level_at_its_own_scale(seed, method, data):
    """Levels of one stack at unrelated scales (a Gaussian-force level near 1e-200 under
    a closure near 1): each is its own set of equations, so x is unchanged, and so are
    the statuses, with every level anywhere in 1e-300 ... 1e300."""
    rng = rng_for(seed)
    n = int(rng.integers(5, 13))
    if method == "hqp":
        levels = random_mixed_stack(rng, n=n)
        bounds = random_bounds(rng, n)
    else:
        levels, bounds = random_equality_stack(rng, n=n), None
    decades = data.draw(st.lists(st.integers(-300, 300), min_size=len(levels), max_size=len(levels)))
    reference = solve(levels, method, bounds)
    rescaled = [scaled_levels([level], 10.0**decade, "levels")[0] for level, decade in zip(levels, decades)]
    solution = solve(rescaled, method, bounds)
    assert np.all(np.isfinite(solution.x))
    error = np.linalg.norm(solution.x - reference.x)
    assert error <= SCALE_TOL * max(np.linalg.norm(reference.x), 1e-12), (seed, decades)
    assert solution.status == reference.status, (seed, decades)
    assert [r.status for r in solution.levels] == [r.status for r in reference.levels], (seed, decades)


@pytest.mark.parametrize("seed", range(4))
def test_stack_exponents_are_each_levels_largest_entry_and_the_size_asked_of_x(seed):
    """One reduction over the whole stack (issue 15) gives what the per-array definition gives."""
    from vlink.solvers.scaling import exponent, stack_exponents

    rng = np.random.default_rng(700 + seed)
    n = int(rng.integers(1, 6))
    levels = []
    for _ in range(int(rng.integers(1, 5))):
        parts = {}
        if rng.random() < 0.7:
            parts.update(A=rng.standard_normal((int(rng.integers(1, 4)), n)) * 10.0 ** rng.uniform(-200, 200),
                         b=None)
            parts["b"] = rng.standard_normal(parts["A"].shape[0]) * 10.0 ** rng.uniform(-200, 200) * (rng.random() < 0.8)
        if rng.random() < 0.5 or not parts:
            parts.update(C=rng.standard_normal((int(rng.integers(1, 4)), n)) * (rng.random() < 0.8), d=None)
            parts["d"] = rng.standard_normal(parts["C"].shape[0]) * 10.0 ** rng.uniform(-5, 5)
        levels.append(vlink.Level(**parts))
    lower, upper = -10.0 ** rng.uniform(-3, 3, n), 10.0 ** rng.uniform(-3, 3, n)
    powers, variable = stack_exponents(levels, lower, upper)
    top = lambda a: float(np.max(np.abs(a))) if a.size else 0.0  # noqa: E731
    assert powers == [exponent(max(top(level.A), top(level.C))) for level in levels]
    asked = [exponent(top(v)) - exponent(top(m)) for level in levels for m, v in ((level.A, level.b), (level.C, level.d))
             if top(m) > 0.0 and top(v) > 0.0]
    if asked:
        assert variable == min(max(asked), exponent(max(top(lower), top(upper))))
    else:
        assert variable == 0  # nothing asked and the bounds hold 0


@pytest.mark.parametrize("seed", range(16))
def test_normalized_stack_is_the_level_by_level_normalization_bit_for_bit(seed):
    """One stacked ldexp (issue 15) gives the exponents and normalized levels of the level-by-level path, exactly."""
    from vlink.solvers.scaling import normalized_levels, normalized_stack, stack_exponents

    rng = np.random.default_rng(900 + seed)
    n = int(rng.integers(1, 6))
    levels = []
    for _ in range(int(rng.integers(1, 6))):
        parts = {}
        if rng.random() < 0.7:
            parts.update(A=rng.standard_normal((int(rng.integers(1, 4)), n)) * 10.0 ** rng.uniform(-300, 300) * (rng.random() < 0.9),
                         b=None)
            parts["b"] = rng.standard_normal(parts["A"].shape[0]) * 10.0 ** rng.uniform(-300, 300) * (rng.random() < 0.8)
        if rng.random() < 0.5 or not parts:
            parts.update(C=rng.standard_normal((int(rng.integers(1, 4)), n)) * 10.0 ** rng.uniform(-300, 300), d=None)
            parts["d"] = rng.standard_normal(parts["C"].shape[0]) * 10.0 ** rng.uniform(-300, 300)
        levels.append(vlink.Level(**parts))
    if seed % 2:
        lower, upper = -10.0 ** rng.uniform(-3, 3, n), 10.0 ** rng.uniform(-3, 3, n)
    else:
        lower, upper = np.full(n, -np.inf), np.full(n, np.inf)
    powers, variable = stack_exponents(levels, lower, upper)
    try:
        # (Level.rescaled's overflow test sums an array holding +inf and -inf: numpy's "invalid" warning.)
        with np.errstate(invalid="ignore"):
            expected = normalized_levels(levels, powers, variable)
    except vlink.InvalidInput:  # a right-hand side past the largest double in the units of x
        with pytest.raises(vlink.InvalidInput), np.errstate(invalid="ignore"):
            normalized_stack(levels, lower, upper)
        return
    stacked = normalized_stack(levels, lower, upper)
    assert (stacked.powers, stacked.variable) == (powers, variable)
    for got, want in zip(stacked.levels, expected, strict=True):
        for key in "AbCd":
            assert getattr(got, key).shape == getattr(want, key).shape
            assert np.array_equal(getattr(got, key), getattr(want, key)), (seed, key)
            assert not getattr(got, key).flags.writeable
        assert got.name == want.name and got.activation is want.activation
    if stacked.rows is not None:
        rows = [a for level in stacked.levels for a in (level.A, level.C) if a.shape[0]]
        assert np.array_equal(stacked.rows, np.vstack(rows))
