"""Continuous task transitions of the priority law (per-row activations h in [0, 1]).

The scheme (vlink.solvers.priority, after Mansard, Remazeilles & Chaumette 2009): the
command is the activation-weighted sum of the plain recursion over the active sets,
v(h) = sum_P w_P v(P), w_P = prod_{i in P} h_i prod_{i not in P} (1 - h_i). Each
property the module docstring states is a test here, on seeded random stacks of
tests/factories.py (rank-deficient, duplicate and conflicting levels included), and
the closed loop shows what it buys: no jump of the command as obstacle rows come and go.
"""

from __future__ import annotations

import numpy as np
import pytest

import vlink
from vlink.scenario.build import build
from vlink.exceptions import InvalidInput, ScenarioError
from vlink.app.metrics import compute_metrics
from vlink.scenario import bundled_scenario
from vlink.solvers.priority import MAX_BLENDING_ROWS, recursive_priority
from vlink.bench.run import command_roughness
from vlink.tasks import Equality, Task, TaskStack
from vlink.tasks.visibility_task import ProximityTask

from factories import random_equality_stack, rng_for

SEEDS = range(12)
# Round-off of the recursion on these stacks (12-30 variables, norms up to 1e2).
EXACT_TOL = 1e-12
PROPERTY_TOL = 1e-8
# Most blending rows drawn per random stack: 2^4 active sets keeps each solve quick.
BLENDING = 4


def blended(rng: np.random.Generator, levels: list[vlink.Level], count: int = BLENDING) -> list[vlink.Level]:
    """``levels`` with ``count`` random rows given activations in (0, 1)."""
    rows = [(k, i) for k, level in enumerate(levels) for i in range(level.n_eq)]
    chosen = [rows[j] for j in rng.choice(len(rows), size=min(count, len(rows)), replace=False)]
    h = [np.ones(level.n_eq) for level in levels]
    for k, i in chosen:
        h[k][i] = rng.uniform(0.05, 0.95)
    return with_activation(levels, h)


def with_activation(levels: list[vlink.Level], h: list[np.ndarray]) -> list[vlink.Level]:
    return [vlink.Level(A=level.A, b=level.b, name=level.name, activation=a) for level, a in zip(levels, h)]


def solve(levels: list[vlink.Level], **options) -> np.ndarray:
    return vlink.PrioritySolver(**options).solve(levels).x


def sum_over_active_sets(levels: list[vlink.Level], **options) -> np.ndarray:
    """The blended law by its definition: sum_P w_P v(P), every active set P of the blending rows
    solved on its own rows alone by the plain law (no activations)."""
    rows = [(k, i) for k, level in enumerate(levels) for i in np.flatnonzero(level.activation < 1.0)]
    total = np.zeros(levels[0].n)
    for code in range(2 ** len(rows)):
        kept = [level.activation == 1.0 for level in levels]
        weight = 1.0
        for j, (k, i) in enumerate(rows):
            on = bool(code >> j & 1)
            kept[k][i] = on
            weight *= levels[k].activation[i] if on else 1.0 - levels[k].activation[i]
        subset = [vlink.Level(A=level.A[keep], b=level.b[keep], name=level.name) for level, keep in zip(levels, kept)]
        total += weight * solve(subset, **options)
    return total


def record(levels: list[vlink.Level], weights=None):
    return recursive_priority([(level.A, level.b) for level in levels], weights=weights,
                              activations=[level.activation for level in levels])


# -- the Level field ----------------------------------------------------------------------
def test_activation_defaults_to_ones_and_is_read_only():
    level = vlink.Level(A=np.eye(3), b=np.zeros(3))
    assert np.array_equal(level.activation, np.ones(3)) and level.fully_active
    with pytest.raises(ValueError):
        level.activation[0] = 0.5
    assert not vlink.Level(A=np.eye(2), b=np.zeros(2), activation=[1.0, 0.5]).fully_active


@pytest.mark.parametrize("bad", [[0.5], [0.5, 1.5], [-0.1, 1.0], [np.nan, 1.0], [np.inf, 0.0], "ab", [[1.0, 1.0]]])
def test_activation_is_validated(bad):
    with pytest.raises(InvalidInput):
        vlink.Level(A=np.eye(2), b=np.zeros(2), activation=bad)


# -- h = 1 and h = 0 ----------------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_all_ones_is_the_plain_law_bit_for_bit(seed):
    levels = random_equality_stack(rng_for(seed))
    ones = with_activation(levels, [np.ones(level.n_eq) for level in levels])
    for options in ({}, {"damping": 0.05}, {"weights": np.linspace(0.5, 2.0, levels[0].n)}):
        assert np.array_equal(solve(levels, **options), solve(ones, **options))
    plain = recursive_priority([(level.A, level.b) for level in levels])
    assert np.array_equal(record(ones).x, plain.x)
    assert all(np.array_equal(a, b) for a, b in zip(record(ones).projectors, plain.projectors))


@pytest.mark.parametrize("seed", SEEDS[:4])
def test_hqp_equals_priority_with_all_ones(seed):
    levels = random_equality_stack(rng_for(seed))
    ones = with_activation(levels, [np.ones(level.n_eq) for level in levels])
    x_hqp, _ = vlink.solve_levels(ones, method="hqp")
    assert np.allclose(x_hqp, solve(ones), atol=1e-6)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("others", ["binary", "blending"])
def test_rows_with_h_zero_have_no_effect(seed, others):
    rng = rng_for(seed)
    levels = random_equality_stack(rng)
    if others == "blending":
        levels = blended(rng, levels, count=2)
    h = [np.array(level.activation) for level in levels]
    dropped = [rng.random(level.n_eq) < 0.3 for level in levels]
    for a, drop in zip(h, dropped):
        a[drop] = 0.0
    full = with_activation(levels, h)
    without = [vlink.Level(A=level.A[~drop], b=level.b[~drop], name=level.name, activation=a[~drop])
               for level, a, drop in zip(levels, h, dropped)]
    x, y = solve(full), solve(without)
    if others == "binary":
        assert np.array_equal(x, y)
    assert np.allclose(x, y, atol=EXACT_TOL * max(1.0, np.abs(y).max()))


# -- continuity ---------------------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_command_is_continuous_in_h(seed):
    """Finite differences: a change of h by eps changes x by O(eps), with the same
    slope at two step sizes (x is a polynomial in h: the slope exists and is bounded
    by the largest difference between two active sets)."""
    rng = rng_for(seed)
    levels = blended(rng, random_equality_stack(rng))
    direction = [np.where(level.activation < 1.0, rng.normal(size=level.n_eq), 0.0) for level in levels]
    x = solve(levels)
    slopes = []
    for eps in (1e-4, 1e-6):
        moved = [np.clip(level.activation + eps * d, 0.0, 1.0) for level, d in zip(levels, direction)]
        slopes.append(np.linalg.norm(solve(with_activation(levels, moved)) - x) / eps)
    assert np.isfinite(slopes).all()
    assert abs(slopes[0] - slopes[1]) <= 1e-3 * max(1.0, slopes[1])


@pytest.mark.parametrize("seed", SEEDS)
def test_no_jump_at_either_end(seed):
    """h = eps is within O(eps) of the row absent, h = 1 - eps within O(eps) of h = 1."""
    rng = rng_for(seed)
    levels = random_equality_stack(rng)
    k = int(rng.integers(len(levels)))
    i = int(rng.integers(levels[k].n_eq))
    h = [np.ones(level.n_eq) for level in levels]
    gaps = {}
    for end in (0.0, 1.0):
        h[k][i] = end
        at_end = solve(with_activation(levels, h))
        scale = max(1.0, np.abs(at_end).max())
        for eps in (1e-4, 1e-7):
            h[k][i] = abs(end - eps)
            gaps[end, eps] = np.abs(solve(with_activation(levels, h)) - at_end).max() / scale
    for end in (0.0, 1.0):
        assert gaps[end, 1e-7] <= 1e-3 * gaps[end, 1e-4] + 1e-9, gaps


@pytest.mark.parametrize("seed", SEEDS[:6])
def test_command_is_affine_in_each_activation(seed):
    """Multilinear in h: along one row's activation x is affine, x(h) = (1 - h) x(0) + h x(1)."""
    rng = rng_for(seed)
    levels = blended(rng, random_equality_stack(rng), count=2)
    k = next(k for k, level in enumerate(levels) if not level.fully_active)
    i = int(np.flatnonzero(levels[k].activation < 1.0)[0])
    h = [np.array(level.activation) for level in levels]
    ends = []
    for value in (0.0, 1.0, 0.3):
        h[k][i] = value
        ends.append(solve(with_activation(levels, h)))
    x0, x1, x_mid = ends
    assert np.allclose(x_mid, 0.7 * x0 + 0.3 * x1, atol=PROPERTY_TOL * max(1.0, np.abs(x_mid).max()))


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("options", [{}, {"damping": 0.05}, {"damping": 0.2, "damping_threshold": 0.5},
                                     {"weights": "diagonal"}], ids=["exact", "damped", "adaptive", "weighted"])
def test_blend_is_the_weighted_sum_of_the_plain_law_on_every_active_set(seed, options):
    """The definition, term by term (module docstring of vlink.solvers.priority): the
    blended command is sum_P w_P v(P), each v(P) the plain law on the rows of P alone.
    The law solves every branch of a level in one batched SVD, with the rows a branch
    leaves out as zero rows; this compares it with each active set solved on its own."""
    rng = rng_for(seed)
    levels = blended(rng, random_equality_stack(rng))
    options = dict(options)
    if options.get("weights") == "diagonal":
        options["weights"] = rng.uniform(0.5, 2.0, size=levels[0].n)
    expected = sum_over_active_sets(levels, **options)
    x = solve(levels, **options)
    assert np.allclose(x, expected, rtol=0.0, atol=PROPERTY_TOL * max(1.0, np.abs(expected).max()))


@pytest.mark.parametrize("seed", SEEDS[:6])
def test_rows_a_branch_leaves_out_are_no_rank_even_with_rcond_zero(seed):
    """With rcond = 0 (allowed with damping) every positive singular value is kept: the zero
    rows a batched branch stands for the rows it leaves out must not count (their round-off
    would be the smallest kept value, and fix the adaptive damping). Generic levels (no
    dependent rows: with rcond = 0 their own round-off would decide the damping)."""
    rng = rng_for(seed)
    n = int(rng.integers(8, 13))
    levels = [vlink.Level(A=rng.normal(size=(m, n)), b=rng.normal(size=m), name=f"L{k}") for k, m in enumerate((3, 2, 2))]
    levels = blended(rng, levels, count=2)
    options = {"damping": 0.5, "damping_threshold": 0.3, "rcond": 0.0}
    np.testing.assert_allclose(solve(levels, **options), sum_over_active_sets(levels, **options), rtol=0.0, atol=1e-10)


def test_a_blended_level_reports_the_damping_of_its_rows_not_of_a_branch_without_them():
    """A branch that leaves a level's only row out has no rows: no damping (as a level without
    rows), so a well-conditioned level blending in reports no damping at all."""
    J = np.array([[1.0, 0.0, 0.0]])
    for h in (1.0, 0.5):
        result = recursive_priority([(J, np.array([0.3]))], damping=0.3, damping_threshold=1e-3,
                                    activations=[np.array([h])])
        assert result.dampings == (0.0,), f"h = {h}"


# -- priority and projectors --------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_lower_levels_never_change_what_a_higher_level_obtains(seed):
    """A row with h = 1 is on in every active set, where the plain law protects it: its
    value J_r v depends only on the levels down to its own (and their activations), so
    replacing every level below (blending or not) leaves it unchanged. (A blending row
    is off in some sets: there lower levels may move it, with weight 1 - h.)"""
    rng = rng_for(seed)
    levels = blended(rng, random_equality_stack(rng))
    cut = int(rng.integers(1, len(levels)))
    x = solve(levels)
    lower = blended(rng, random_equality_stack(rng, n=levels[0].n, n_levels=2), count=2)
    y = solve(levels[:cut] + lower)
    for level in levels[:cut]:
        rows = level.A[level.activation == 1.0]
        scale = max(1.0, np.abs(level.A).max() * np.abs(x).max())
        assert np.allclose(rows @ x, rows @ y, atol=PROPERTY_TOL * scale)


@pytest.mark.parametrize("seed", SEEDS)
def test_projector_properties_that_hold_while_blending(seed):
    """The recorded N_k = sum_P w_P N_k(P): W-symmetric (N W = W N^T), annihilates every
    row with h = 1 of levels <= k, and with W = I has eigenvalues in [0, 1]."""
    rng = rng_for(seed)
    levels = blended(rng, random_equality_stack(rng))
    n = levels[0].n
    weights = rng.uniform(0.5, 2.0, size=n)
    for W in (None, weights):
        result = record(levels, weights=W)
        Wm = np.eye(n) if W is None else np.diag(W)
        for k, N in enumerate(result.projectors):
            assert np.allclose(N @ Wm, Wm @ N.T, atol=PROPERTY_TOL)
            for level in levels[: k + 1]:
                rows = level.A[level.activation == 1.0]
                scale = max(1.0, np.abs(rows).max(initial=0.0))
                assert np.abs(rows @ N).max(initial=0.0) <= PROPERTY_TOL * scale
            if W is None:
                eigenvalues = np.linalg.eigvalsh(0.5 * (N + N.T))
                assert eigenvalues.min() >= -PROPERTY_TOL and eigenvalues.max() <= 1.0 + PROPERTY_TOL


def test_blended_projector_is_not_idempotent():
    """The price of continuity (documented): between 0 and 1 the combined N is no projector."""
    A = np.array([[1.0, 0.0, 0.0]])
    result = recursive_priority([(A, [1.0])], activations=[[0.5]])
    N = result.projectors[0]
    assert np.allclose(N, np.diag([0.5, 1.0, 1.0]))
    assert not np.allclose(N @ N, N)
    assert np.allclose(result.x, [0.5, 0.0, 0.0])


def test_more_blending_rows_than_the_cap_are_rounded_from_the_lowest_priority():
    rng = rng_for(0)
    m, n = MAX_BLENDING_ROWS + 2, 30
    A, b = rng.normal(size=(m, n)), rng.normal(size=m)
    h = np.linspace(0.02, 0.98, m)
    split = m // 2  # two levels: the rounded rows are the last ones, in the lower level
    levels = [vlink.Level(A=A[:split], b=b[:split], activation=h[:split]),
              vlink.Level(A=A[split:], b=b[split:], activation=h[split:])]
    x = solve(levels)
    rounded = h.copy()
    rounded[MAX_BLENDING_ROWS:] = np.round(rounded[MAX_BLENDING_ROWS:])
    assert np.isfinite(x).all()
    expected = solve([vlink.Level(A=A[:split], b=b[:split], activation=rounded[:split]),
                      vlink.Level(A=A[split:], b=b[split:], activation=rounded[split:])])
    assert np.allclose(x, expected, atol=EXACT_TOL)


# -- the proximity task -------------------------------------------------------------------
def test_smooth_step_of_the_distance_rows(samm_chain):
    task = ProximityTask(samm_chain, "line_of_sight", influence=0.4, safety=0.1, blend=0.2)
    L = np.linspace(0.1, 0.45, 701)
    h = task.activation(L)
    assert h[L >= 0.4].max() == 0.0 and h[L <= 0.2].min() == 1.0
    assert np.all(np.diff(h) <= 0.0)  # rises as the pair closes in
    step = 1e-6  # C2: slope and curvature vanish at both ends
    for end in (0.4, 0.2):
        slope = (task.activation(end + step) - task.activation(end - step)) / (2 * step)
        assert abs(slope) < 1e-4
    assert task.blend == 0.2
    assert ProximityTask(samm_chain, "robot", influence=0.4, safety=0.1).blend == pytest.approx(0.15)
    assert np.array_equal(ProximityTask(samm_chain, "robot", blend=0.0).activation(L), np.ones_like(L))
    with pytest.raises(InvalidInput):
        ProximityTask(samm_chain, "robot", influence=0.4, safety=0.1, blend=0.31)


@pytest.mark.parametrize("blend", [0.0, 0.05, 0.2])
def test_the_rows_activations_are_activation_of_their_distances(samm_chain, blend):
    """The distance form's rows carry activation() of their pairs' distances, to the bit (the rows
    compute it on floats, activation() on an array: the same operations in the same order)."""
    from vlink.geometry.proximity import made_proximity

    task = ProximityTask(samm_chain, "robot", influence=0.4, safety=0.1, blend=blend)
    nv = samm_chain.model.nv
    distances = np.r_[np.linspace(0.11, 0.42, 57), 0.2, 0.4 - blend, 0.4]
    pairs = [made_proximity("robot", "link", "ball", None, float(L), np.zeros(3), np.zeros(3), np.r_[1.0, 0.0, 0.0],
                            np.full(nv, 0.5), 0.0, False, None, None) for L in distances]
    equality = task.distance_form.equality(pairs, nv, task.influence, task.gain)
    assert np.array_equal(equality.activation, task.activation(distances))


def test_stack_carries_activation_into_the_level(samm_chain):
    class Rows(Task):
        def __init__(self, chain, h, name):
            super().__init__(chain, name)
            self.h = h

        def compute_equality(self, state):
            m = 2
            return Equality(np.ones((m, state.nv)), np.zeros(m), self.h)

    state = vlink.State(samm_chain).update(samm_chain.neutral())
    stack = TaskStack([[Rows(samm_chain, np.array([0.25, 1.0]), "a"), Rows(samm_chain, None, "b")]])
    (level,) = stack.build(state, 0.01, inequalities=False)
    assert np.array_equal(level.activation, [0.25, 1.0, 1.0, 1.0])


def test_scenario_blend_key_is_checked():
    base = bundled_scenario("samm-visibility")
    index = next(i for i, t in enumerate(base.tasks) if t.type == "visibility")
    assert base.with_overrides({f"tasks[{index}].blend": 0.1}).tasks[index].params["blend"] == 0.1
    with pytest.raises(ScenarioError):
        base.with_overrides({f"tasks[{index}].blend": 0.31})  # influence 0.4 - safety 0.1


# -- the closed loop ----------------------------------------------------------------------
def test_blending_removes_the_command_jumps_of_the_closed_loop():
    """samm-visibility under priority, 8 s (the first obstacle rows come and go near
    6.8 s): the command roughness (RMS change per step / dt) with the smooth
    activation against the switching law (blend = 0), measured here, as a ratio."""
    base = bundled_scenario("samm-visibility").with_overrides(duration=8.0)
    proximity = [i for i, t in enumerate(base.tasks) if t.type in ("visibility", "obstacle_avoidance")]
    roughness, occluded = {}, {}
    for label, over in (("switching", {f"tasks[{i}].blend": 0.0 for i in proximity}), ("smooth", {})):
        scenario = base.with_overrides(over)
        log = build(scenario, "priority").simulation.run()
        roughness[label] = command_roughness(log["command"], scenario.dt)
        occluded[label] = compute_metrics(log, scenario.name, "priority")["occluded_steps"]
    assert roughness["smooth"] < 0.25 * roughness["switching"], roughness
    assert occluded == {"switching": 0, "smooth": 0}
