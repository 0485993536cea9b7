"""Pseudo-inverses: Moore-Penrose (eq. 4), weighted (eq. 5), damped, adaptive damping."""

from __future__ import annotations

import numpy as np
import pytest

import vlink
from vlink.solvers import (
    RCOND,
    adaptive_damping,
    compute_pseudo_inverse,
    null_space_basis,
    null_space_projector,
    pseudo_inverse,
    weight_factor,
)

# Closed forms agree with the SVD route to this, relative to the matrices' size.
FORMULA_TOL = 1e-10
# J N = 0, N N = N and friends hold to this.
PROJECTOR_TOL = 1e-11
SEEDS = range(20)


def random_weights(rng: np.random.Generator, n: int, kind: str):
    if kind == "vector":
        return rng.uniform(0.2, 5.0, size=n)
    B = rng.normal(size=(n, n))
    return B @ B.T + n * np.eye(n)


def as_matrix(weights, n):
    return np.diag(weights) if np.ndim(weights) == 1 else weights


@pytest.mark.parametrize("seed", SEEDS)
def test_moore_penrose_matches_numpy_full_and_rank_deficient(seed):
    rng = np.random.default_rng(seed)
    m, n = int(rng.integers(1, 8)), int(rng.integers(8, 15))
    J = rng.normal(size=(m, n))
    assert np.allclose(pseudo_inverse(J), np.linalg.pinv(J), atol=FORMULA_TOL)
    low = rng.normal(size=(m + 2, 2)) @ rng.normal(size=(2, n))  # rank 2
    result = compute_pseudo_inverse(low)
    assert result.rank == 2
    assert np.allclose(result.matrix, np.linalg.pinv(low, rcond=1e-9), atol=FORMULA_TOL)
    # The four Penrose conditions.
    P = result.matrix
    assert np.allclose(low @ P @ low, low, atol=FORMULA_TOL * 10)
    assert np.allclose(P @ low @ P, P, atol=FORMULA_TOL * 10)
    assert np.allclose((low @ P).T, low @ P, atol=FORMULA_TOL * 10)
    assert np.allclose((P @ low).T, P @ low, atol=FORMULA_TOL * 10)


@pytest.mark.parametrize("kind", ["vector", "matrix"])
@pytest.mark.parametrize("seed", SEEDS)
def test_weighted_pseudo_inverse_is_eq5(seed, kind):
    rng = np.random.default_rng(seed)
    m, n = int(rng.integers(1, 6)), int(rng.integers(6, 12))
    J = rng.normal(size=(m, n))
    weights = random_weights(rng, n, kind)
    W = as_matrix(weights, n)
    expected = W @ J.T @ np.linalg.inv(J @ W @ J.T)  # eq. (5)
    assert np.allclose(pseudo_inverse(J, weights), expected, atol=FORMULA_TOL)
    # It picks, among all solutions of J x = b, the least x^T W^-1 x.
    b = rng.normal(size=m)
    x = pseudo_inverse(J, weights) @ b
    other = x + null_space_projector(J) @ rng.normal(size=n)
    assert np.allclose(J @ other, b)
    Winv = np.linalg.inv(W)
    assert x @ Winv @ x <= other @ Winv @ other + 1e-12


@pytest.mark.parametrize("kind", [None, "vector", "matrix"])
@pytest.mark.parametrize("seed", SEEDS)
def test_damped_pseudo_inverse_is_damped_least_squares(seed, kind):
    rng = np.random.default_rng(seed)
    m, n = int(rng.integers(1, 6)), int(rng.integers(6, 12))
    J = rng.normal(size=(m, n))
    weights = None if kind is None else random_weights(rng, n, kind)
    W = np.eye(n) if weights is None else as_matrix(weights, n)
    lam = float(rng.uniform(0.01, 1.0))
    expected = W @ J.T @ np.linalg.inv(J @ W @ J.T + lam**2 * np.eye(m))
    assert np.allclose(pseudo_inverse(J, weights, lam), expected, atol=FORMULA_TOL)


def test_damping_keeps_a_singular_jacobian_finite():
    J = np.array([[1.0, 0.0, 0.0], [1.0, 1e-12, 0.0]])  # nearly singular rows
    damped = pseudo_inverse(J, damping=0.1, rcond=0.0)
    assert np.all(np.isfinite(damped)) and np.abs(damped).max() < 20.0
    assert np.abs(pseudo_inverse(J, rcond=0.0)).max() > 1e10  # the undamped blow-up


def test_adaptive_damping_profile():
    lam, eps = 0.2, 0.1
    assert adaptive_damping(0.5, lam, eps) == 0.0
    assert adaptive_damping(eps, lam, eps) == 0.0
    assert adaptive_damping(0.0, lam, eps) == pytest.approx(lam)
    assert adaptive_damping(0.05, lam, eps) == pytest.approx(lam * np.sqrt(1 - 0.25))
    values = [adaptive_damping(s, lam, eps) for s in np.linspace(0, eps, 11)]
    assert all(a >= b for a, b in zip(values, values[1:]))


def test_adaptive_damping_is_undamped_away_from_singularities():
    rng = np.random.default_rng(3)
    J = rng.normal(size=(3, 7))
    sigma_min = np.linalg.svd(J, compute_uv=False).min()
    far = compute_pseudo_inverse(J, damping=0.5, damping_threshold=0.5 * sigma_min)
    assert far.damping == 0.0
    assert np.allclose(far.matrix, np.linalg.pinv(J), atol=FORMULA_TOL)
    near = compute_pseudo_inverse(J, damping=0.5, damping_threshold=2.0 * sigma_min)
    assert 0.0 < near.damping < 0.5


def test_rank_threshold_uses_the_given_scale():
    # A row of norm 1e-12 is "nothing" against a task of norm 1, though it is the
    # whole of the matrix itself.
    tiny = np.array([[1e-12, 0.0, 0.0]])
    assert compute_pseudo_inverse(tiny).rank == 1
    result = compute_pseudo_inverse(tiny, scale=1.0)
    assert result.rank == 0 and np.all(result.matrix == 0.0)
    assert RCOND * 1.0 > 1e-12


@pytest.mark.parametrize("kind", [None, "vector", "matrix"])
@pytest.mark.parametrize("seed", SEEDS)
def test_null_space_projector_idempotent_and_annihilated(seed, kind):
    rng = np.random.default_rng(seed)
    m, n = int(rng.integers(1, 6)), int(rng.integers(6, 12))
    J = rng.normal(size=(m, 2)) @ rng.normal(size=(2, n)) if seed % 2 else rng.normal(size=(m, n))
    weights = None if kind is None else random_weights(rng, n, kind)
    N = null_space_projector(J, weights)
    assert np.allclose(N @ N, N, atol=PROJECTOR_TOL)
    assert np.allclose(J @ N, 0.0, atol=PROJECTOR_TOL)
    if kind is None:
        assert np.allclose(N, N.T, atol=PROJECTOR_TOL)
    Z = null_space_basis(J)
    assert np.allclose(Z.T @ Z, np.eye(Z.shape[1]), atol=PROJECTOR_TOL)
    assert np.allclose(J @ Z, 0.0, atol=PROJECTOR_TOL)
    assert Z.shape[1] == n - np.linalg.matrix_rank(J)


def test_empty_matrix():
    assert pseudo_inverse(np.zeros((0, 4))).shape == (4, 0)
    assert np.allclose(null_space_basis(np.zeros((0, 3))), np.eye(3))


@pytest.mark.parametrize(
    "weights, match",
    [
        ([1.0, -1.0, 1.0], "positive"),
        ([1.0, 1.0], "length 3"),
        ([1.0, np.nan, 1.0], "finite"),
        (np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), "symmetric"),
        (-np.eye(3), "positive definite"),
    ],
)
def test_bad_weights_are_typed_errors(weights, match):
    with pytest.raises(vlink.InvalidInput, match=match):
        weight_factor(weights, 3)
    with pytest.raises(vlink.InvalidInput):
        pseudo_inverse(np.ones((1, 3)), weights)


def test_bad_matrix_and_damping_are_typed_errors():
    with pytest.raises(vlink.InvalidInput, match="NaN"):
        pseudo_inverse(np.array([[1.0, np.nan]]))
    with pytest.raises(vlink.InvalidInput, match="damping"):
        pseudo_inverse(np.ones((1, 2)), damping=-0.1)
    with pytest.raises(vlink.InvalidInput, match="damping_threshold"):
        pseudo_inverse(np.ones((1, 2)), damping=0.1, damping_threshold=0.0)


# -- the batched rank decision and inversion (the priority law's blended branches) ----------
@pytest.mark.parametrize("damping, threshold", [(0.0, None), (0.1, None), (0.3, 0.5), (1e120, None), (2e101, 1e102)])
def test_batched_inversion_equals_the_scalar_one_row_by_row(damping, threshold):
    from vlink.solvers.pseudo_inverse import batched_inverted_singular_values, inverted_singular_values

    rng = np.random.default_rng(7)
    sigma = -np.sort(-rng.uniform(0.0, 2.0, size=(9, 5)), axis=1)
    sigma[2, 3:] = 0.0  # rank deficient
    sigma[4] = 0.0  # a zero matrix: reference 0, nothing kept
    sigma[5, 1:] = 1e-12  # below the rank threshold
    reference = sigma[:, 0].copy()
    reference[6] = 3.0  # a reference other than the largest value (a level's own scale)
    inverse, keep, rank, lam = batched_inverted_singular_values(sigma, reference, 1e-9, damping, threshold)
    for row in range(sigma.shape[0]):
        expected = inverted_singular_values(sigma[row].copy(), float(reference[row]), 1e-9, damping, threshold)
        assert np.array_equal(inverse[row], expected[0])
        assert np.array_equal(keep[row], expected[1])
        assert rank[row] == expected[2] and lam[row] == expected[3]


def test_a_deferred_level_result_computes_its_residual_once_and_keeps_its_x():
    from vlink.solvers.levels import LevelResult

    level = vlink.Level(A=np.array([[1.0, 2.0], [0.0, 1.0]]), b=np.array([1.0, 1.0]))
    x = np.array([0.5, 0.25])
    result = LevelResult.deferred(level, x)
    x[:] = 100.0  # the caller's array changes afterwards: the result is of the x it was given
    assert result.equality_residual == pytest.approx(np.linalg.norm(level.A @ [0.5, 0.25] - level.b), rel=1e-15)
    assert result.residual == result.equality_residual and result.inequality_violation == 0.0
    assert result.status == "optimal" and result.active_set.size == 0
    with pytest.raises(AttributeError, match="read-only"):
        result.status = "max_iter"  # type: ignore[misc]
