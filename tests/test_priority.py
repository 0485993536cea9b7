"""The recursive task-priority law (docs/design.md section 2, method "priority")."""

from __future__ import annotations

import numpy as np
import pytest
from factories import random_equality_stack, rng_for

import vlink
from vlink.solvers import PrioritySolver, pseudo_inverse, recursive_priority

# A lower level changes a higher level's J_i v by at most this, relative to the
# stack's size: only the rank-threshold truncation (rcond ~1e-9) may leak.
INVARIANCE_TOL = 1e-7
# N_k N_k = N_k and J_i N_k = 0 (i <= k) to this.
PROJECTOR_TOL = 1e-9
# Closed forms (pinv, eq. 5) agree to this.
FORMULA_TOL = 1e-10
SEEDS = range(60)


def tasks_of(levels):
    return [(level.A, level.b) for level in levels]


def weights_for(rng, n, kind):
    if kind is None:
        return None
    if kind == "vector":
        return rng.uniform(0.2, 5.0, size=n)
    B = rng.normal(size=(n, n))
    return B @ B.T + n * np.eye(n)


@pytest.mark.parametrize("kind", [None, "vector", "matrix"])
@pytest.mark.parametrize("damping", [0.0, 0.05])
@pytest.mark.parametrize("seed", SEEDS)
def test_lower_levels_do_not_change_higher_task_velocities(seed, damping, kind):
    rng = rng_for(seed)
    levels = random_equality_stack(rng)
    weights = weights_for(rng, levels[0].n, kind)
    full = recursive_priority(tasks_of(levels), weights=weights, damping=damping)
    for k in range(1, len(levels)):
        truncated = recursive_priority(tasks_of(levels[:k]), weights=weights, damping=damping)
        for level in levels[:k]:
            scale = 1.0 + np.abs(level.A).max() * (1.0 + np.abs(full.x).max())
            assert np.abs(level.A @ full.x - level.A @ truncated.x).max() <= INVARIANCE_TOL * scale


@pytest.mark.parametrize("kind", [None, "vector", "matrix"])
@pytest.mark.parametrize("seed", SEEDS)
def test_projectors_idempotent_and_annihilate_higher_tasks(seed, kind):
    rng = rng_for(seed)
    levels = random_equality_stack(rng)
    weights = weights_for(rng, levels[0].n, kind)
    result = recursive_priority(tasks_of(levels), weights=weights)
    for k, N in enumerate(result.projectors):
        assert np.abs(N @ N - N).max() <= PROJECTOR_TOL
        for level in levels[: k + 1]:
            assert np.abs(level.A @ N).max() <= PROJECTOR_TOL * (1.0 + np.abs(level.A).max())


@pytest.mark.parametrize("kind", [None, "vector", "matrix"])
@pytest.mark.parametrize("seed", range(20))
def test_one_level_is_the_plain_weighted_pseudo_inverse(seed, kind):
    rng = rng_for(seed)
    n = int(rng.integers(6, 20))
    m = int(rng.integers(1, n))
    A, b = rng.normal(size=(m, n)), rng.normal(size=m)
    weights = weights_for(rng, n, kind)
    W = np.eye(n) if weights is None else (np.diag(weights) if np.ndim(weights) == 1 else weights)
    x, info = vlink.solve_levels([vlink.Level(A=A, b=b)], method="priority", weights=weights)
    assert np.allclose(x, W @ A.T @ np.linalg.solve(A @ W @ A.T, b), atol=FORMULA_TOL)  # eq. (5)
    assert info.x is x and info.status == "optimal" and info.method == "priority"
    assert info.levels[0].equality_residual == pytest.approx(0.0, abs=1e-9)


def test_damped_single_level_is_damped_least_squares():
    rng = rng_for(7)
    A, b = rng.normal(size=(4, 9)), rng.normal(size=4)
    lam = 0.3
    x, _ = vlink.solve_levels([vlink.Level(A=A, b=b)], method="priority", damping=lam)
    assert np.allclose(x, A.T @ np.linalg.solve(A @ A.T + lam**2 * np.eye(4), b), atol=FORMULA_TOL)
    adaptive, _ = vlink.solve_levels([vlink.Level(A=A, b=b)], method="priority", damping=lam, damping_threshold=1e-6)
    assert np.allclose(adaptive, np.linalg.pinv(A) @ b, atol=FORMULA_TOL)  # far from singular: undamped


def test_singular_task_with_damping_stays_finite_and_small():
    A = np.array([[1.0, 0.0, 0.0], [1.0, 1e-10, 0.0]])
    b = np.array([0.0, 1.0])
    x, _ = vlink.solve_levels([vlink.Level(A=A, b=b)], method="priority", damping=0.1, rcond=0.0)
    assert np.all(np.isfinite(x)) and np.abs(x).max() < 10.0
    adaptive, _ = vlink.solve_levels(
        [vlink.Level(A=A, b=b)], method="priority", damping=0.1, damping_threshold=0.05, rcond=0.0
    )
    assert np.all(np.isfinite(adaptive)) and np.abs(adaptive).max() < 10.0


def test_a_level_in_the_span_of_higher_ones_adds_nothing():
    rng = rng_for(11)
    A1, b1 = rng.normal(size=(3, 10)), rng.normal(size=3)
    # Rows in the span of A1 (with another target): through round-off, A2 N1 ~ 1e-16,
    # which a threshold relative to ||A2 N1|| itself would invert into a huge step.
    A2 = rng.normal(size=(2, 3)) @ A1
    b2 = rng.normal(size=2)
    alone, _ = vlink.solve_levels([vlink.Level(A=A1, b=b1)], method="priority")
    both, info = vlink.solve_levels([vlink.Level(A=A1, b=b1), vlink.Level(A=A2, b=b2)], method="priority")
    assert np.allclose(both, alone, atol=1e-12)
    assert recursive_priority([(A1, b1), (A2, b2)]).ranks == (3, 0)
    assert info.levels[1].equality_residual == pytest.approx(np.linalg.norm(A2 @ alone - b2))


def test_solution_reports_residuals_per_level():
    rng = rng_for(5)
    levels = random_equality_stack(rng, n=14, n_levels=3)
    x, info = vlink.solve_levels(levels, method="priority")
    assert len(info.levels) == 3 and info.iterations == 0 and info.backend is None
    for level, result in zip(levels, info.levels):
        assert result.equality_residual == pytest.approx(np.linalg.norm(level.A @ x - level.b))
        assert result.name == level.name
    assert np.allclose(info.residuals, info.equality_residuals)
    assert info.solve_time >= 0.0


def test_empty_stack_gives_zeros_and_needs_n():
    x, info = vlink.solve_levels([], method="priority", n=5)
    assert np.array_equal(x, np.zeros(5)) and info.levels == () and info.success
    with pytest.raises(vlink.InvalidInput, match="n"):
        vlink.solve_levels([], method="priority")
    assert np.array_equal(recursive_priority([], 3).x, np.zeros(3))


def test_inequalities_and_bounds_point_to_hqp():
    A = np.ones((1, 3))
    with pytest.raises(vlink.InvalidInput, match="hqp") as error:
        vlink.solve_levels([vlink.Level(A=A, b=[1.0]), vlink.Level(C=A, d=[0.0], name="limits")], method="priority")
    assert "levels[1]" in str(error.value) and "limits" in str(error.value)
    with pytest.raises(vlink.InvalidInput, match="hqp"):
        vlink.solve_levels([vlink.Level(A=A, b=[1.0])], method="priority", bounds=(-np.ones(3), np.ones(3)))


def test_bad_input_is_typed():
    with pytest.raises(vlink.InvalidInput, match="method"):
        vlink.solve_levels([vlink.Level(A=np.ones((1, 2)), b=[0.0])], method="paper-ish")
    with pytest.raises(vlink.InvalidInput, match="one size"):
        vlink.solve_levels(
            [vlink.Level(A=np.ones((1, 2)), b=[0.0]), vlink.Level(A=np.ones((1, 3)), b=[0.0])], method="priority"
        )
    with pytest.raises(vlink.InvalidInput, match="vlink.Level"):
        vlink.solve_levels([(np.ones((1, 2)), [0.0])], method="priority")
    with pytest.raises(vlink.InvalidInput, match="damping"):
        PrioritySolver(damping=-1.0)
    with pytest.raises(vlink.InvalidInput, match="xdot"):
        recursive_priority([(np.ones((2, 3)), [1.0])])


def test_priority_solver_object_matches_function():
    rng = rng_for(2)
    levels = random_equality_stack(rng)
    weights = rng.uniform(0.5, 2.0, size=levels[0].n)
    solver = PrioritySolver(weights=weights)
    x, _ = vlink.solve_levels(levels, method="priority", weights=weights)
    assert np.allclose(solver.solve(levels).x, x)
    J = levels[0].A
    assert np.allclose(pseudo_inverse(J, weights) @ levels[0].b, recursive_priority([(J, levels[0].b)], weights=weights).x)


def test_a_stack_without_variables_gives_the_empty_command():
    """n = 0 (levels of zero columns): x = [] is the only point, for the solver and the recorded law."""
    levels = [vlink.Level(A=np.zeros((2, 0)), b=[1.0, -2.0]), vlink.Level(A=np.zeros((1, 0)), b=[0.5])]
    solution = PrioritySolver().solve(levels)
    assert solution.status == "optimal" and solution.x.shape == (0,)
    result = recursive_priority([(level.A, level.b) for level in levels])
    assert result.x.shape == (0,) and result.ranks == (0, 0) and all(N.shape == (0, 0) for N in result.projectors)
