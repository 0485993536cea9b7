"""The compiled priority level (vlink.solvers.priority_kernels) against the numpy one.

With ``W = I`` a level takes the compiled path; the numpy path stays for a weighted law,
and with ``L = I`` it is the same formulas in numpy's order of sums (``J I`` is ``J``
exactly). So the two must agree to round-off on every kind of level: full rank, rank
deficient, damped (constant or singular-value dependent, up to the overflow-free form
past 1e100), scaled by powers of two far from 1, every branch and row subset of a blend,
and with the last level's projector left out. Ranks agree exactly.
"""

from __future__ import annotations

import numpy as np
import pytest

from factories import random_rows, rng_for
from vlink.exceptions import InvalidInput
from vlink.solvers.priority_blend import _SUBSETS, branched_level
from vlink.solvers.priority_level import plain_level

N_VARS = 7
# (damping, damping_threshold): none, constant, singular-value dependent, past the safe damping.
DAMPINGS = [(0.0, None), (0.3, None), (0.5, 0.8), (1e120, None), (1e120, 1e130)]


def _projector(rng: np.random.Generator, n: int, rank: int) -> np.ndarray:
    """An orthogonal projector onto a random subspace of dimension n - rank (a level's N)."""
    J = rng.standard_normal((rank, n))
    return np.eye(n) - np.linalg.pinv(J) @ J


def _close(a: np.ndarray, b: np.ndarray) -> None:
    scale = 1.0 + max(float(np.abs(a).max(initial=0.0)), float(np.abs(b).max(initial=0.0)))
    assert np.abs(a - b).max(initial=0.0) <= 1e-12 * scale


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("damping, threshold", DAMPINGS)
@pytest.mark.parametrize("power", [0, -3, 5, 400, -400])
def test_plain_level_equals_the_numpy_level(seed, damping, threshold, power):
    rng = rng_for(seed)
    m = int(rng.integers(1, 6))
    J = np.ldexp(random_rows(rng, m, N_VARS, rank=int(rng.integers(1, m + 1))), power)
    xdot = np.ldexp(rng.standard_normal(m), power)
    v = rng.standard_normal(N_VARS)
    N = None if seed % 3 == 0 else _projector(rng, N_VARS, int(rng.integers(1, 4)))
    scale = float(np.ldexp(1.0, power))
    lam, eps = damping * scale, None if threshold is None else threshold * scale
    for projector in (True, False):
        compiled = plain_level(J, xdot, v, N, N_VARS, None, lam, eps, 1e-9, projector)
        reference = plain_level(J, xdot, v, N, N_VARS, np.eye(N_VARS), lam, eps, 1e-9, projector)
        _close(compiled[0], reference[0])
        if projector:
            _close(compiled[1], reference[1])
        else:  # N comes back as it was given
            assert compiled[1] is N
        assert compiled[2] == reference[2]
        assert compiled[3] == pytest.approx(reference[3], rel=1e-12, abs=0.0)


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("damping, threshold", DAMPINGS[:3])
@pytest.mark.parametrize("blending", [0, 1, 2, 3])
def test_branched_level_equals_the_numpy_level(seed, damping, threshold, blending):
    rng = rng_for(100 + seed)
    m = int(rng.integers(max(blending, 1), 6))
    J = random_rows(rng, m, N_VARS, rank=int(rng.integers(1, m + 1)))
    xdot = rng.standard_normal(m)
    branches = int(rng.integers(1, 4))
    V = rng.standard_normal((branches, N_VARS))
    N = None if seed % 4 == 0 else np.stack([_projector(rng, N_VARS, int(rng.integers(0, 4)))
                                             for _ in range(branches)])
    if N is None:
        branches, V = 1, V[:1]
    masks = None
    if blending:
        chosen = _SUBSETS[blending]
        masks = np.ones((chosen.shape[0], m), dtype=bool)
        masks[:, :blending] = chosen  # the first rows blend: every subset of them (the empty one too)
    for projector in (True, False):
        compiled = branched_level(J, xdot, masks, V, N, N_VARS, None, damping, threshold, 1e-9, projector)
        reference = branched_level(J, xdot, masks, V, N, N_VARS, np.eye(N_VARS), damping, threshold, 1e-9, projector)
        _close(compiled[0], reference[0])
        if projector:
            _close(compiled[1], reference[1])
        else:
            assert compiled[1] is None and reference[1] is None
        np.testing.assert_array_equal(compiled[2], reference[2])
        np.testing.assert_allclose(compiled[3], reference[3], rtol=1e-12, atol=0.0)


def test_a_subset_without_real_rows_leaves_its_branch_and_gets_no_damping():
    rng = rng_for(7)
    J, xdot, V = rng.standard_normal((2, N_VARS)), rng.standard_normal(2), rng.standard_normal((1, N_VARS))
    masks = np.array([[False, False], [True, False], [True, True]])
    V_new, N_new, ranks, dampings = branched_level(J, xdot, masks, V, None, N_VARS, None, 0.4, 10.0, 1e-9)
    np.testing.assert_array_equal(V_new[0], V[0])  # no rows: v stays, N stays I
    np.testing.assert_array_equal(N_new[0], np.eye(N_VARS))
    assert ranks.tolist() == [0, 1, 2] and dampings[0] == 0.0 and (dampings[1:] > 0.0).all()


def test_a_level_asking_beyond_the_doubles_is_a_typed_error():
    J = np.full((1, N_VARS), 1e-300)
    with pytest.raises(InvalidInput, match="beyond the doubles|largest entry"):
        plain_level(J, np.array([1e300]), np.zeros(N_VARS), None, N_VARS, None, 0.0, None, 1e-9)


@pytest.mark.parametrize("seed", range(20))
def test_a_subset_keeps_at_most_its_real_rows_even_with_rcond_zero(seed):
    """rcond = 0 (allowed with damping): the left-out rows' round-off singular values are no rank."""
    rng = rng_for(300 + seed)
    m = 4
    J, xdot = rng.standard_normal((m, N_VARS)), rng.standard_normal(m)
    N = _projector(rng, N_VARS, 2)[None]
    masks = np.ones((8, m), dtype=bool)
    masks[:, :3] = _SUBSETS[3]
    V = rng.standard_normal((1, N_VARS))
    compiled = branched_level(J, xdot, masks, V, N, N_VARS, None, 0.2, None, 0.0)
    reference = branched_level(J, xdot, masks, V, N, N_VARS, np.eye(N_VARS), 0.2, None, 0.0)
    assert (compiled[2] <= masks.sum(axis=1)).all()
    np.testing.assert_array_equal(compiled[2], reference[2])
    _close(compiled[0], reference[0])


def _random_stack(rng: np.random.Generator, blending: int) -> tuple[list, list]:
    """A stack of 1-4 levels with activations: some rows off (h = 0), `blending` rows strictly inside (0, 1)."""
    tasks, activations = [], []
    for _ in range(int(rng.integers(1, 5))):
        m = int(rng.integers(0, 5))
        J = random_rows(rng, m, N_VARS, rank=int(rng.integers(1, m + 1))) if m else np.zeros((0, N_VARS))
        tasks.append((J, rng.standard_normal(m)))
        activations.append(None if rng.random() < 0.3 else rng.choice([0.0, 1.0], size=m))
    rows = [(k, i) for k, h in enumerate(activations) if h is not None for i in range(h.size)]
    for index in rng.permutation(len(rows))[:blending]:
        k, i = rows[index]
        activations[k][i] = rng.uniform(0.05, 0.95)
    return tasks, activations


@pytest.mark.parametrize("seed", range(40))
@pytest.mark.parametrize("damping, threshold", DAMPINGS[:3])
def test_the_compiled_recursion_equals_the_numpy_one(seed, damping, threshold):
    """The whole stack in one call (the solver's path) against the numpy levels (W = I as L = I)
    and against the recorded per-level path: blending rows (up to past the cap of 4), rows
    with h = 0, levels without rows."""
    from vlink.solvers.priority import _recursion

    rng = rng_for(500 + seed)
    tasks, activations = _random_stack(rng, blending=seed % 7)
    args = (N_VARS,)
    compiled = _recursion(tasks, *args, None, damping, threshold, 1e-9, record=False, activations=activations).x
    numpy_path = _recursion(tasks, *args, np.eye(N_VARS), damping, threshold, 1e-9, record=False,
                            activations=activations).x
    recorded = _recursion(tasks, *args, None, damping, threshold, 1e-9, record=True, activations=activations).x
    _close(compiled, numpy_path)
    _close(compiled, recorded)


def test_the_compiled_recursion_refuses_a_level_beyond_the_doubles():
    from vlink.solvers.priority import _recursion

    tasks = [(np.eye(2, N_VARS), np.ones(2)), (np.full((1, N_VARS), 1e-300), np.array([1e300]))]
    with pytest.raises(InvalidInput, match="largest entry 2\\^-997"):
        _recursion(tasks, N_VARS, None, 0.0, None, 1e-9, record=False)
