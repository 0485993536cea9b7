"""The ``paper`` law's compiled kernels give the numpy path's answers (vlink.solvers.paper_kernels).

The scaling, the rank decision, the damping and the inverted singular values are the same
floating-point operations as numpy's: the same numbers, bit for bit. The products are
summed in another order than numpy's BLAS (and eqs. 12 and 20 associated as matrix-vector
products), so the law's results agree to round-off: ``TOLERANCE`` relative to the data's
size, checked on random closures, rank-deficient ones, damped ones (constant, adaptive,
past the overflow-safe 1e100) and ones scaled by 2^+-300.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vlink.exceptions import InvalidInput
from vlink.solvers import paper_kernels
from vlink.solvers.paper import paper_law_numpy, paper_law_unchecked
from vlink.solvers.pseudo_inverse import inverted_singular_values
from vlink.solvers.scaling import exponent, largest, scaled

TOLERANCE = 1e-12  # relative to the data: round-off of sums of a dozen products, ~1e-15 seen


def closure(rng: np.random.Generator, m: int, n: int, deficient: bool, power: int) -> np.ndarray:
    J = rng.normal(size=(m, n))
    if deficient and m > 1:
        J[-1] = 2.0 * J[0]  # a dependent row: rank m - 1 (the rank decision drops its round-off)
    return np.ldexp(J, power)


CASES = [(seed, damping, threshold, power)
         for seed in range(6)
         for damping, threshold in ((0.0, None), (1e-3, None), (0.2, 0.2), (0.1, 1e-3), (1e120, None), (1e120, 0.5))
         for power in (0, 300, -300)]


@pytest.mark.parametrize(("seed", "damping", "threshold", "power"), CASES)
def test_the_compiled_law_is_the_numpy_law(seed: int, damping: float, threshold: float | None, power: int) -> None:
    rng = np.random.default_rng(seed)
    for m, n, deficient in ((3, 12, False), (3, 12, True), (6, 6, True), (7, 4, False), (1, 1, False)):
        J = closure(rng, m, n, deficient, power)
        xdot = np.ldexp(rng.normal(size=m), power)  # x of order 1 whatever the scale
        xi, xi_2 = rng.normal(size=n), rng.normal(size=n)
        # damping and epsilon are in J's units: scaled with it, so that they act alike.
        args = (np.eye(n), math.ldexp(damping, power), None if threshold is None else math.ldexp(threshold, power),
                1e-9)
        fast = paper_law_unchecked(J, xdot, xi, xi_2, *args, unweighted=True)
        reference = paper_law_numpy(J, xdot, xi, xi_2, *args, unweighted=True)
        assert fast.rank == reference.rank
        size = np.abs(reference.x_eq12).max() + np.abs(xi).max() + np.abs(xi_2).max()
        for field in ("x", "x_eq12", "task1_term"):
            np.testing.assert_allclose(getattr(fast, field), getattr(reference, field), rtol=0.0,
                                       atol=TOLERANCE * size, err_msg=field)
        np.testing.assert_allclose(fast.N, reference.N, rtol=0.0, atol=TOLERANCE)  # entries of order 1
        # J_t^# in J_s's units (2^p J_t^#, exact), where its entries are of order 1 / sigma.
        np.testing.assert_allclose(scaled(fast.J_t_pinv, power), scaled(reference.J_t_pinv, power), rtol=0.0,
                                   atol=TOLERANCE * np.abs(scaled(reference.J_t_pinv, power)).max())


def test_a_zero_closure_keeps_no_rank_and_n_is_the_identity() -> None:
    result = paper_law_unchecked(np.zeros((3, 5)), np.zeros(3), np.ones(5), np.zeros(5), np.eye(5), 0.0, None, 1e-9,
                                 unweighted=True)
    assert result.rank == 0
    assert np.array_equal(result.N, np.eye(5)) and np.array_equal(result.x, np.ones(5))
    assert np.array_equal(result.J_t_pinv, np.zeros((5, 3)))


def test_an_answer_beyond_the_doubles_is_the_numpy_path_s_typed_error() -> None:
    J, xdot = np.full((2, 4), 1e-300), np.array([1e10, 0.0])
    args = (np.zeros(4), np.zeros(4), np.eye(4), 0.0, None, 1e-9)
    with pytest.raises(InvalidInput) as expected:
        paper_law_numpy(J, xdot, *args, unweighted=True)
    with pytest.raises(InvalidInput) as found:
        paper_law_unchecked(J, xdot, *args, unweighted=True)
    assert str(found.value) == str(expected.value)


@pytest.mark.parametrize("power", [0, 1, -1, 300, -300, 1023, -1074])
def test_the_closure_s_scaling_is_the_numpy_one_bit_for_bit(power: int) -> None:
    rng = np.random.default_rng(power % 97)
    with np.errstate(over="ignore", under="ignore"):
        J, xdot = np.ldexp(rng.normal(size=(3, 7)), power), np.ldexp(rng.normal(size=3), power)
    found_J, found_xdot, found_power, finite = paper_kernels.scaled_closure(J, xdot)
    expected = exponent(largest(J))
    assert found_power == expected
    assert np.array_equal(found_J, scaled(J, -expected)) and np.array_equal(found_xdot, scaled(xdot, -expected))
    assert finite == bool(np.isfinite(scaled(xdot, -expected)).all())


SIGMAS = [np.array([1.7, 0.9, 0.3]), np.array([1.5, 1e-12, 1e-17]), np.array([0.0, 0.0]), np.array([1.0]),
          np.array([1.2, 1e-3, 4e-4]), np.array([1.9, 1.0, 1e-200])]


@pytest.mark.parametrize("sigma", SIGMAS, ids=range(len(SIGMAS)))
@pytest.mark.parametrize(("damping", "threshold"), [(0.0, None), (1e-3, None), (0.2, 0.2), (0.1, 1e-3), (1e120, None),
                                                    (1e120, 1e-2), (1e200, None), (0.5, 1e-300)])
@pytest.mark.parametrize("rcond", [1e-9, 0.0])
def test_inverted_values_are_inverted_singular_values_bit_for_bit(sigma: np.ndarray, damping: float,
                                                                   threshold: float | None, rcond: float) -> None:
    reference = float(sigma[0])
    inverse, undamped, rank, lam = paper_kernels.inverted_values(sigma, reference, rcond, damping,
                                                                 threshold is not None, threshold or 1.0)
    with np.errstate(divide="ignore"):  # 1e-200 kept (rcond = 0): sigma^2 underflows, 1 / 0 = inf in both
        expected, _, expected_rank, expected_lam = inverted_singular_values(sigma, reference, rcond, damping, threshold)
        expected_undamped = inverted_singular_values(sigma, reference, rcond, 0.0, None)[0]
    assert (rank, lam) == (expected_rank, expected_lam)
    assert np.array_equal(inverse, expected)
    assert np.array_equal(undamped, expected_undamped)


def test_the_compiled_products_are_numpy_s_to_round_off() -> None:
    rng = np.random.default_rng(7)
    A, B, x = rng.normal(size=(5, 4)), rng.normal(size=(4, 6)), rng.normal(size=4)
    np.testing.assert_allclose(paper_kernels.product(A, B), A @ B, rtol=0.0, atol=1e-14)
    np.testing.assert_allclose(paper_kernels.apply(A, x), A @ x, rtol=0.0, atol=1e-14)
    U, sigma, Vt = np.linalg.svd(A, full_matrices=False)
    inverse = 1.0 / sigma
    np.testing.assert_allclose(paper_kernels.pseudo_inverse_matrix(U, inverse, Vt), (Vt.T * inverse) @ U.T, rtol=0.0,
                               atol=1e-13)
