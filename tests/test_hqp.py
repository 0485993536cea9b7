"""Lexicographic HQP (docs/design.md section 3, method "hqp")."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
from factories import random_bounds, random_equality_stack, random_mixed_stack, rng_for

import vlink
from vlink.solvers import available_backends

# hqp equals priority (Moore-Penrose, undamped) on equality stacks to this (docs/design.md 3).
EQUIVALENCE_TOL = 1e-6
# Each level's optimal residual equals the dense quadprog reference to this.
REFERENCE_TOL = 1e-6
# No hard bound is violated by more than this.
BOUND_TOL = 1e-9
# Warm-started and cold solves agree to this.
WARM_TOL = 1e-8
# A lower level changes a higher level's optimal residual by at most this (relative).
MONOTONE_TOL = 1e-8
# Per backend: level residuals agree with the reference to this.
BACKEND_TOL = {"proxsuite": 1e-6, "quadprog": 1e-6, "proxqp": 1e-6}

EQUIVALENCE_SEEDS = 500
CHUNKS = 5


def _relative_error(x, reference):
    return float(np.abs(x - reference).max() / (1.0 + np.abs(reference).max()))


# ---------------------------------------------------------------------------
# An independent reference: the same lexicographic problem, in the full space of x,
# solved level by level with quadprog (an exact active-set method) through qpsolvers.
# Nothing of the hqp's null-space bases, SVD rotation or polishing is used.
# quadprog needs a positive definite Hessian, so each level is solved by a few
# proximal-point steps  y+ = argmin f(y) + mu/2 |y - y_i|^2,  which converge to a
# minimizer of f itself. Higher optima are kept as thin slabs (+-relax) rather than
# planes so that round-off never leaves quadprog an empty intersection.
# ---------------------------------------------------------------------------
def lexicographic_reference(levels, bounds, relax=1e-10, mu_rel=1e-5, max_prox=200):
    n = levels[0].n
    lower, upper = bounds
    I = np.eye(n)
    kept_G, kept_h = [], []
    x = np.clip(np.zeros(n), lower, upper)
    residuals = []
    for k, level in enumerate(levels):
        m = level.n_in
        P = np.zeros((n + m, n + m))
        q = np.zeros(n + m)
        P[:n, :n] = level.A.T @ level.A
        q[:n] = -level.A.T @ level.b
        P[n:, n:] = np.eye(m)
        rows, rhs = [], []
        if m:
            rows.append(np.hstack([level.C, -np.eye(m)]))
            rhs.append(level.d)
        slab = relax if k else 0.0
        finite_upper, finite_lower = np.isfinite(upper), np.isfinite(lower)
        rows += [I[finite_upper], -I[finite_lower]]
        rhs += [upper[finite_upper] + slab, -lower[finite_lower] + slab]
        if kept_G:
            rows.append(np.vstack(kept_G))
            rhs.append(np.concatenate(kept_h))
        G = np.vstack([np.hstack([r, np.zeros((r.shape[0], n + m - r.shape[1]))]) for r in rows])
        h = np.concatenate(rhs)
        mu = mu_rel * (1.0 + np.linalg.norm(P, 2))
        y = np.concatenate([x, np.maximum(level.C @ x - level.d, 0.0)])
        for _ in range(max_prox):
            step = qpsolvers.solve_qp(P + mu * np.eye(n + m), q - mu * y, G, h, solver="quadprog")
            if step is None:
                raise RuntimeError("quadprog failed")
            before, after = 0.5 * y @ P @ y + q @ y, 0.5 * step @ P @ step + q @ step
            y = step
            if before - after <= 1e-15 * (1.0 + abs(after)):
                break
        x = y[:n]
        residuals.append(float(np.hypot(np.linalg.norm(level.A @ x - level.b), np.linalg.norm(y[n:]))))
        if level.n_eq:
            kept_G += [level.A, -level.A]
            kept_h += [level.A @ x + relax, -(level.A @ x) + relax]
        if m:
            kept_G.append(level.C)
            kept_h.append(np.maximum(level.C @ x, level.d) + relax)
    return np.array(residuals)


# ---------------------------------------------------------------------------
# Equivalence with the closed form
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("chunk", range(CHUNKS))
def test_hqp_equals_priority_on_equality_stacks(chunk):
    """500 seeded stacks (3-4 levels, 12-30 variables, degenerate kinds included)."""
    size = EQUIVALENCE_SEEDS // CHUNKS
    for seed in range(chunk * size, (chunk + 1) * size):
        levels = random_equality_stack(rng_for(seed))
        n = levels[0].n
        x_priority, _ = vlink.solve_levels(levels, method="priority")
        x_free, info_free = vlink.solve_levels(levels, method="hqp")
        # Wide bounds: inactive, but every level then goes through the QP backend.
        wide = (np.full(n, -1e4), np.full(n, 1e4))
        x_qp, info_qp = vlink.solve_levels(levels, method="hqp", bounds=wide)
        assert info_free.status == "optimal" and info_qp.status == "optimal", seed
        assert _relative_error(x_free, x_priority) <= EQUIVALENCE_TOL, seed
        assert _relative_error(x_qp, x_priority) <= EQUIVALENCE_TOL, seed


@pytest.mark.parametrize("kind", ["vector", "matrix"])
def test_weighted_hqp_equals_weighted_priority(kind):
    for seed in range(40):
        rng = rng_for(10_000 + seed)
        levels = random_equality_stack(rng)
        n = levels[0].n
        if kind == "vector":
            weights = rng.uniform(0.2, 5.0, size=n)
        else:
            B = rng.normal(size=(n, n))
            weights = B @ B.T + n * np.eye(n)
        x_priority, _ = vlink.solve_levels(levels, method="priority", weights=weights)
        x_hqp, _ = vlink.solve_levels(levels, method="hqp", weights=weights)
        assert _relative_error(x_hqp, x_priority) <= EQUIVALENCE_TOL, seed


def test_a_level_in_the_span_of_higher_ones_adds_nothing():
    rng = rng_for(11)
    A1, b1 = rng.normal(size=(3, 10)), rng.normal(size=3)
    A2, b2 = rng.normal(size=(2, 3)) @ A1, rng.normal(size=2)
    bounds = (np.full(10, -5.0), np.full(10, 5.0))
    alone, _ = vlink.solve_levels([vlink.Level(A=A1, b=b1)], bounds=bounds)
    both, info = vlink.solve_levels([vlink.Level(A=A1, b=b1), vlink.Level(A=A2, b=b2)], bounds=bounds)
    assert np.allclose(both, alone, atol=1e-10)
    assert info.status == "optimal"


# ---------------------------------------------------------------------------
# Inequalities and bounds
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("chunk", range(4))
def test_level_residuals_match_an_independent_reference(chunk):
    """Mixed stacks with bounds: each level's optimum equals the quadprog reference."""
    compared = 0
    for seed in range(chunk * 50, (chunk + 1) * 50):
        rng = rng_for(20_000 + seed)
        levels = random_mixed_stack(rng, independent=True)
        bounds = random_bounds(rng, levels[0].n)
        reference = lexicographic_reference(levels, bounds)
        _, info = vlink.solve_levels(levels, method="hqp", bounds=bounds)
        assert info.status in ("optimal", "level_infeasible"), seed
        error = np.abs(info.residuals - reference) / (1.0 + reference)
        assert error.max() <= REFERENCE_TOL, (seed, info.residuals, reference)
        compared += 1
    assert compared == 50


def test_bounds_hold_on_random_stacks():
    for seed in range(150):
        rng = rng_for(30_000 + seed)
        levels = random_mixed_stack(rng)
        n = levels[0].n
        lower, upper = random_bounds(rng, n, width=float(rng.uniform(0.01, 2.0)))
        x, info = vlink.solve_levels(levels, method="hqp", bounds=(lower, upper))
        assert np.all(np.isfinite(x))
        assert np.all(x >= lower - BOUND_TOL) and np.all(x <= upper + BOUND_TOL), seed
        assert info.status in ("optimal", "level_infeasible"), (seed, info.status)
        at = info.active_bounds
        assert np.all(np.isclose(x[at], lower[at]) | np.isclose(x[at], upper[at]))


def test_a_lower_level_never_worsens_a_higher_optimum():
    for seed in range(80):
        rng = rng_for(40_000 + seed)
        levels = random_mixed_stack(rng)
        bounds = random_bounds(rng, levels[0].n)
        _, full = vlink.solve_levels(levels, method="hqp", bounds=bounds)
        for j in range(len(levels) - 1):
            _, truncated = vlink.solve_levels(levels[: j + 1], method="hqp", bounds=bounds)
            optimum = truncated.residuals[j]
            assert full.residuals[j] <= optimum + MONOTONE_TOL * (1.0 + optimum), (seed, j)


def test_active_sets_and_level_infeasibility():
    # x1 <= -1 and x1 >= 1 cannot both hold: the least violation is x1 = 0.
    C = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    levels = [vlink.Level(C=C, d=[-1.0, -1.0], name="crossed"), vlink.Level(A=np.eye(3), b=[5.0, 2.0, -1.0])]
    x, info = vlink.solve_levels(levels, bounds=(np.full(3, -3.0), np.full(3, 3.0)))
    assert info.status == "level_infeasible"
    assert info.levels[0].status == "level_infeasible"
    assert info.levels[0].inequality_violation == pytest.approx(np.sqrt(2.0), abs=1e-9)
    assert np.allclose(x, [0.0, 2.0, -1.0], atol=1e-9)
    assert list(info.active_sets[0]) == [0, 1]
    with pytest.raises(vlink.InfeasibleProblem) as error:
        vlink.solve_levels(levels, strict=True)
    assert error.value.level == 0 and error.value.solution is not None


def test_inequality_only_stack_and_met_constraints():
    # x >= 1 on every coordinate (as -x <= -1), then as close to 0 as possible.
    n = 4
    levels = [vlink.Level(C=-np.eye(n), d=-np.ones(n))]
    x, info = vlink.solve_levels(levels)
    assert np.allclose(x, np.ones(n), atol=1e-9) and info.status == "optimal"
    assert list(info.active_sets[0]) == list(range(n))


def test_empty_stack_is_the_least_norm_point_of_the_bounds():
    x, info = vlink.solve_levels([], n=3, bounds=([1.0, -2.0, -1.0], [2.0, -1.0, 1.0]))
    assert np.allclose(x, [1.0, -1.0, 0.0]) and info.status == "optimal" and info.levels == ()
    x, _ = vlink.solve_levels([], n=2)
    assert np.array_equal(x, np.zeros(2))


# ---------------------------------------------------------------------------
# Warm start, backends
# ---------------------------------------------------------------------------
def _perturbed(levels, step):
    out = []
    for level in levels:
        kwargs = {"name": level.name}
        if level.n_eq:
            kwargs.update(A=level.A, b=level.b + 0.02 * np.sin(step + np.arange(level.n_eq)))
        if level.n_in:
            kwargs.update(C=level.C, d=level.d + 0.02 * np.cos(step + np.arange(level.n_in)))
        out.append(vlink.Level(**kwargs))
    return out


@pytest.mark.parametrize("backend", ["proxsuite", "quadprog"])
def test_warm_started_and_cold_solves_agree(backend):
    if backend not in available_backends():
        pytest.skip(f"{backend} not installed")
    for seed in range(5):
        rng = rng_for(50_000 + seed)
        levels = random_mixed_stack(rng)
        bounds = random_bounds(rng, levels[0].n)
        solver = vlink.HierarchicalQP(backend)
        for step in range(20):
            stack = _perturbed(levels, step)
            warm = solver.solve(stack, bounds=bounds)
            cold = vlink.HierarchicalQP(backend).solve(stack, bounds=bounds)
            assert warm.status == cold.status
            assert _relative_error(warm.x, cold.x) <= WARM_TOL, (seed, step)


@pytest.mark.parametrize("backend", ["proxsuite", "quadprog"])
def test_each_installed_backend_matches_the_reference(backend):
    if backend not in available_backends():
        pytest.skip(f"{backend} not installed")
    tolerance = BACKEND_TOL[backend]
    for seed in range(40):
        rng = rng_for(60_000 + seed)
        levels = random_mixed_stack(rng, independent=True)
        bounds = random_bounds(rng, levels[0].n)
        reference = lexicographic_reference(levels, bounds)
        x, info = vlink.solve_levels(levels, method="hqp", bounds=bounds, backend=backend)
        assert info.backend == backend
        assert np.abs(info.residuals - reference).max() <= tolerance * (1.0 + reference.max()), seed
        assert np.all(x >= bounds[0] - BOUND_TOL) and np.all(x <= bounds[1] + BOUND_TOL)


def test_backends_agree_on_degenerate_stacks():
    """Duplicate, dependent and conflicting rows with inequalities: proxsuite == quadprog."""
    if "quadprog" not in available_backends():
        pytest.skip("quadprog not installed")
    for seed in range(60):
        rng = rng_for(70_000 + seed)
        levels = random_mixed_stack(rng)
        bounds = random_bounds(rng, levels[0].n)
        _, a = vlink.solve_levels(levels, bounds=bounds, backend="proxsuite")
        _, b = vlink.solve_levels(levels, bounds=bounds, backend="quadprog")
        assert np.abs(a.residuals - b.residuals).max() <= 1e-6 * (1.0 + a.residuals.max()), seed


# ---------------------------------------------------------------------------
# Bad input and infeasible bounds
# ---------------------------------------------------------------------------
def test_infeasible_bounds_give_least_violation_and_status():
    rng = rng_for(1)
    levels = random_equality_stack(rng, n=6, n_levels=3)
    lower, upper = -np.ones(6), np.ones(6)
    lower[2], upper[2] = 2.0, 1.0  # crossed
    x, info = vlink.solve_levels(levels, bounds=(lower, upper))
    assert info.status == "bounds_infeasible" and not info.success
    assert np.all(np.isfinite(x))
    assert x[2] == pytest.approx(1.5)  # the midpoint: least violation
    assert info.bounds_violation == pytest.approx(0.5)
    others = np.arange(6) != 2
    assert np.all(x[others] >= -1.0 - BOUND_TOL) and np.all(x[others] <= 1.0 + BOUND_TOL)
    with pytest.raises(vlink.InfeasibleProblem) as error:
        vlink.solve_levels(levels, bounds=(lower, upper), strict=True)
    assert error.value.level is None and error.value.violation == pytest.approx(0.5)


def test_unknown_backend_lists_installed_and_how_to_install():
    level = vlink.Level(A=np.ones((1, 2)), b=[1.0])
    with pytest.raises(vlink.BackendNotFound) as error:
        vlink.solve_levels([level], backend="no-such-solver")
    message = str(error.value)
    assert "no-such-solver" in message and "proxsuite" in message and "pip install qpsolvers[" in message
    assert "quadprog" in error.value.available
    missing = [name for name in ("osqp", "clarabel", "daqp") if name not in qpsolvers.available_solvers]
    if missing:
        with pytest.raises(vlink.BackendNotFound, match=rf"pip install qpsolvers\[{missing[0]}\]"):
            vlink.HierarchicalQP(missing[0])


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: vlink.Level(A=[[1.0, np.nan]], b=[0.0]), "NaN"),
        (lambda: vlink.Level(C=[[1.0, 0.0]], d=[np.inf]), "finite"),
        (lambda: vlink.Level(A=np.ones((2, 3)), b=[1.0]), "length 2"),
        (lambda: vlink.Level(A=np.ones((2, 3)), b=[1.0, 2.0], C=np.ones((1, 4)), d=[0.0]), "3 columns"),
        (lambda: vlink.Level(A=np.ones((2, 3))), "b"),
        (lambda: vlink.Level(), "at least one"),
        (lambda: vlink.Level(A=[["a", "b"]], b=[0.0]), "numbers"),
    ],
)
def test_malformed_levels_are_typed_errors(make, match):
    with pytest.raises(vlink.InvalidInput, match=match):
        make()


def test_bad_solve_arguments_are_typed_errors():
    level = vlink.Level(A=np.ones((1, 3)), b=[1.0])
    with pytest.raises(vlink.InvalidInput, match="bounds.lower"):
        vlink.solve_levels([level], bounds=([0.0, np.nan, 0.0], np.ones(3)))
    with pytest.raises(vlink.InvalidInput, match="length 3"):
        vlink.solve_levels([level], bounds=(np.zeros(2), np.ones(2)))
    with pytest.raises(vlink.InvalidInput, match="pair"):
        vlink.solve_levels([level], bounds=np.ones(3))
    with pytest.raises(vlink.InvalidInput, match="weights"):
        vlink.solve_levels([level], weights=[1.0, 0.0, 1.0])
    with pytest.raises(vlink.InvalidInput, match="one size"):
        vlink.solve_levels([level, vlink.Level(A=np.ones((1, 4)), b=[0.0])])
    with pytest.raises(vlink.InvalidInput, match="strict"):
        vlink.HierarchicalQP(strict="yes")


@pytest.mark.parametrize("n", [3, 100])  # bounds tested on their floats, and by numpy (more than bounds._FEW)
def test_float_vector_bounds_are_checked_and_copied(n):
    """A controller's bounds (float vectors of length n) take check_bounds' short path: the same
    errors as any other input, and copies (the caller may change its arrays after the solve)."""
    from vlink.solvers.bounds import check_bounds

    lower, upper = -np.ones(n), np.ones(n)
    for side, bad, match in ((0, np.nan, "(?s)bounds.lower.*NaN"), (1, np.nan, "(?s)bounds.upper.*NaN"),
                             (0, np.inf, "(?s)bounds.lower.*no inf"), (1, -np.inf, "(?s)bounds.upper.*no -inf")):
        vectors = [lower.copy(), upper.copy()]
        vectors[side][n // 2] = bad
        with pytest.raises(vlink.InvalidInput, match=match):
            check_bounds(tuple(vectors), n)
    lower[0], upper[-1] = -np.inf, np.inf  # no bound: allowed
    got_lower, got_upper = check_bounds((lower, upper), n)
    assert got_lower is not lower and got_upper is not upper
    np.testing.assert_array_equal(got_lower, lower)
    np.testing.assert_array_equal(got_upper, upper)
    lower[1] = 5.0
    assert got_lower[1] == -1.0


def test_solution_fields():
    rng = rng_for(9)
    levels = random_mixed_stack(rng, n=14, n_levels=3)
    bounds = random_bounds(rng, 14)
    x, info = vlink.solve_levels(levels, bounds=bounds)
    assert info.x is x and info.method == "hqp" and info.backend == "proxsuite"
    assert len(info.levels) == 3 and info.solve_time > 0.0 and info.iterations >= 0
    for level, result in zip(levels, info.levels):
        assert result.equality_residual == pytest.approx(level.equality_residual(x))
        assert result.inequality_violation == pytest.approx(level.inequality_violation(x))
        assert np.array_equal(result.active_set, level.active_set(x))
    assert isinstance(info.status, str)


def test_level_results_are_those_of_the_answer_even_after_it_is_changed():
    """The results are computed when read (issue 15), from the answer as it was returned."""
    from vlink.solvers.scaling import equality_residual, inequality_violation

    rng = rng_for(19)
    levels = random_mixed_stack(rng, n=10, n_levels=3)
    x, info = vlink.solve_levels(levels, bounds=random_bounds(rng, 10))
    answer = x.copy()
    x[:] = 1e3  # the caller's array: the results must not follow it
    for level, result in zip(levels, info.levels):
        assert result.equality_residual == equality_residual(level, answer)
        assert result.inequality_violation == inequality_violation(level, answer)
        assert np.array_equal(result.active_set, level.active_set(answer))


@pytest.mark.parametrize("seed", range(6))
def test_the_rank_test_is_the_svd_rule_near_its_threshold(seed):
    """HierarchicalQP._rank decides by ||A||_F where that suffices: the same rank as count(sigma > rcond ||A||_2)."""
    rng = rng_for(100 + seed)
    solver = vlink.HierarchicalQP()
    for _ in range(200):
        m, n = int(rng.integers(1, 8)), int(rng.integers(2, 10))
        k = min(m, n)
        # Singular values around the threshold: rcond times 1e-2 .. 1e2 and exactly at a factor sqrt(k).
        sigma = np.sort(np.concatenate([[1.0], solver.rcond * 10.0 ** rng.uniform(-2, 2, k - 1)]))[::-1]
        if rng.random() < 0.3:
            sigma[-1] = solver.rcond * np.linalg.norm(sigma) / np.sqrt(k)
        U, _ = np.linalg.qr(rng.standard_normal((m, m)))
        V, _ = np.linalg.qr(rng.standard_normal((n, n)))
        A = U[:, :k] @ np.diag(sigma) @ V[:, :k].T
        Z, _ = np.linalg.qr(rng.standard_normal((n, int(rng.integers(1, n + 1)))))
        s = np.linalg.svd(A @ Z, compute_uv=False)
        expected = int(np.count_nonzero(s > solver.rcond * np.linalg.svd(A, compute_uv=False)[0]))
        assert solver._rank(s, A, None) == expected


def test_a_failing_backend_falls_back_to_the_active_set_method(monkeypatch):
    """If ProxSuite gives up (e.g. a false infeasibility), the level is still solved."""
    from vlink.solvers import backends

    def give_up(self, problem):
        return backends.QPResult(None, "failed", 0, "forced failure")

    for seed in range(30):
        rng = rng_for(80_000 + seed)
        levels = random_mixed_stack(rng)
        bounds = random_bounds(rng, levels[0].n)
        _, expected = vlink.solve_levels(levels, bounds=bounds)
        with monkeypatch.context() as patch:
            patch.setattr(backends.ProxSuiteBackend, "solve", give_up)
            x, info = vlink.solve_levels(levels, bounds=bounds)
        assert info.status == expected.status, seed
        assert np.abs(info.residuals - expected.residuals).max() <= 1e-6 * (1.0 + expected.residuals.max()), seed
        assert np.all(x >= bounds[0] - BOUND_TOL) and np.all(x <= bounds[1] + BOUND_TOL)


def test_badly_scaled_degenerate_stack_is_solved():
    """Seed found by a sweep: ProxSuite reports a false infeasibility at level 2."""
    rng = rng_for(1040)
    levels = random_mixed_stack(rng)
    bounds = random_bounds(rng, levels[0].n)
    _, info = vlink.solve_levels(levels, bounds=bounds)
    _, reference = vlink.solve_levels(levels, bounds=bounds, backend="quadprog")
    assert info.status in ("optimal", "level_infeasible")
    assert np.abs(info.residuals - reference.residuals).max() <= 1e-6 * (1.0 + reference.residuals.max())


# The polishing round's one SVD against the three lstsq/SVD calls it replaces:
# different LAPACK routines for the same quantities, equal to round-off.
FACTORED_TOLERANCE = 1e-10


@pytest.mark.parametrize("rank_deficient", [False, True])
def test_one_svd_per_polishing_round_gives_what_lstsq_gives(rank_deficient):
    from vlink.solvers.polishing import FactoredConstraints, constrained_least_squares, constrained_least_squares_factored
    from vlink.solvers.pseudo_inverse import null_space_basis

    rng = np.random.default_rng(20261214 + rank_deficient)
    for _ in range(50):
        n = int(rng.integers(3, 9))
        m = int(rng.integers(1, n + 2))
        E = rng.normal(size=(m, n))
        if rank_deficient and m > 1:
            E[-1] = E[0] * rng.normal()  # a repeated row
        R = rng.normal(size=(int(rng.integers(0, n + 1)), n))
        c, f, g = rng.normal(size=R.shape[0]), rng.normal(size=m), rng.normal(size=n)
        factored = FactoredConstraints(E)
        np.testing.assert_allclose(factored.solve(f), np.linalg.lstsq(E, f, rcond=None)[0], atol=FACTORED_TOLERANCE)
        np.testing.assert_allclose(
            factored.solve_transposed(g), np.linalg.lstsq(E.T, g, rcond=None)[0], atol=FACTORED_TOLERANCE
        )
        kernel, expected = factored.kernel(), null_space_basis(E, rcond=1e-12)
        assert kernel.shape == expected.shape
        np.testing.assert_allclose(kernel @ kernel.T, expected @ expected.T, atol=FACTORED_TOLERANCE)
        np.testing.assert_allclose(
            constrained_least_squares_factored(R, c, factored, f), constrained_least_squares(R, c, E, f), atol=FACTORED_TOLERANCE
        )
    assert FactoredConstraints(np.zeros((2, 4))).rank == 0
    np.testing.assert_array_equal(FactoredConstraints(np.zeros((2, 4))).solve(np.ones(2)), np.zeros(4))


def test_proxsuite_keeps_an_unchanged_hessian_and_solves_as_if_sent():
    """A warm ProxSuite solve does not send H again when it is unchanged (issue 15), with the same answer."""
    from vlink.solvers.backends import ProxSuiteBackend, QPProblem

    rng = rng_for(23)
    kept, sent = ProxSuiteBackend(), ProxSuiteBackend()
    held = []
    H = np.diag([0.0, 0.0, 1.0, 1.0])  # a level of inequalities only: the same H every step
    for step in range(20):
        problem = QPProblem(H if step < 10 else H + step * np.eye(4), rng.standard_normal(4),
                            rng.standard_normal((3, 4)), -np.ones(3), np.ones(3))
        found = kept.solve(problem)
        held.append(kept._H)  # the copy of the H last sent
        sent._H = None  # always sends H
        assert found.status == "solved" and np.array_equal(found.y, sent.solve(problem).y)
    assert all(h is held[0] for h in held[:10])  # kept while unchanged
    assert all(a is not b for a, b in zip(held[9:], held[10:]))  # sent again whenever it changes


@pytest.mark.parametrize("backend", ["daqp", "proxsuite"])
def test_a_stack_without_variables_has_its_statuses(backend):
    """n = 0: x = [] is the only point. An equality level then keeps its residual |b| (a soft level,
    optimal), an inequality 0 <= d holds when d >= 0 and is infeasible otherwise; an empty stack is fine."""
    from vlink.solvers.solver import make_solver

    solver = make_solver("hqp", backend=backend)
    assert solver.solve([], n=0).x.shape == (0,)
    levels = [vlink.Level(A=np.zeros((1, 0)), b=[1.0]), vlink.Level(C=np.zeros((1, 0)), d=[1.0]),
              vlink.Level(C=np.zeros((1, 0)), d=[-1.0])]
    solution = solver.solve(levels)
    assert solution.x.shape == (0,)
    assert [str(level.status) for level in solution.levels] == ["optimal", "optimal", "level_infeasible"]
    assert solution.levels[0].residual == pytest.approx(1.0)
