"""hqp's compiled stack preparation (backend "daqp", vlink.solvers.scaling_kernels) against its numpy form.

The prepared stack must be the numpy form's bit for bit (the ProxSuite cascade's own ``prepare``,
which runs no kernel: the numpy code the kernel replaced for backend "daqp"): every array's dtype, shape, bytes and writability, every normalized level,
the exponent and the status; and where the numpy form raises (a right-hand side past the
largest double in the units of x), the same typed error. Random stacks over the whole range of
the doubles, zero levels and right-hand sides, crossed, mixed and unbounded bounds; then the
stacks of a bundled scenario's run, with one compiled version of the kernel.
"""

from __future__ import annotations

import numpy as np
import pytest
import vlink
from vlink.solvers.hqp import HierarchicalQP
from vlink.solvers.levels import Level


def _solver():
    from vlink.solvers.daqp_hierarchy import DaqpHierarchicalQP

    return DaqpHierarchicalQP()


def _numpy_form(solver):
    """A cascade with ``solver``'s settings that prepares in numpy (no compiled prepare)."""
    cascade = HierarchicalQP(weights=solver.cascade.weights)
    assert cascade._compiled_prepare is None
    return cascade


def _same(got, want, path):
    if isinstance(want, np.ndarray):
        assert isinstance(got, np.ndarray), path
        assert (got.dtype, got.shape) == (want.dtype, want.shape), path
        assert got.tobytes() == want.tobytes(), path  # bit for bit (a -0.0 or a NaN's bits too)
        assert got.flags.writeable == want.flags.writeable, path
    elif isinstance(want, Level):
        for key in ("A", "b", "C", "d", "activation"):
            _same(getattr(got, key), getattr(want, key), f"{path}.{key}")
        assert got.name == want.name, path
    elif isinstance(want, (list, tuple)):
        assert len(got) == len(want), path
        for k, (u, v) in enumerate(zip(got, want)):
            _same(u, v, f"{path}[{k}]")
    else:
        assert got == want or got is want, (path, got, want)


def assert_same_prepared(solver, levels, **options):
    """``solver.cascade.prepare`` (compiled) against the numpy form, or the same error from both."""
    try:
        with np.errstate(invalid="ignore"):  # Level.rescaled's overflow test may sum +inf and -inf
            want = _numpy_form(solver).prepare(levels, **options)
    except vlink.InvalidInput as error:
        with pytest.raises(type(error)) as raised, np.errstate(invalid="ignore"):
            solver.cascade.prepare(levels, **options)
        assert str(raised.value) == str(error)
        return None
    got = solver.cascade.prepare(levels, **options)
    for field in want._fields:
        if field != "plan":  # the compiled path's alone (where each level's rows sit, for its report)
            _same(getattr(got, field), getattr(want, field), field)
    assert want.plan is None
    if got.plan is not None:  # each level's rows (first, first inequality, end) in the stacked rows
        row = 0
        for level, (first, middle, end) in zip(got.normalized, got.plan.level_rows.tolist()):
            assert (first, middle, end) == (row, row + level.n_eq, row + level.n_eq + level.n_in)
            row = end
        assert row == got.rows.shape[0]
        # The shape the plan is of (the fast path's DAQP layout is found by it, its levels unread).
        assert got.plan.counts == tuple((level.n_eq, level.n_in) for level in got.normalized)
    return got


def _random_stack(rng, n, spread):
    levels = []
    for k in range(int(rng.integers(1, 6))):
        parts = {}
        if rng.random() < 0.7:
            A = rng.standard_normal((int(rng.integers(1, 4)), n)) * 10.0 ** rng.uniform(-spread, spread)
            parts.update(A=A * (rng.random() < 0.9), b=rng.standard_normal(A.shape[0]) * 10.0 ** rng.uniform(-spread, spread)
                         * (rng.random() < 0.8))
        if rng.random() < 0.5 or not parts:
            C = rng.standard_normal((int(rng.integers(1, 4)), n)) * 10.0 ** rng.uniform(-spread, spread)
            parts.update(C=C * (rng.random() < 0.95), d=rng.standard_normal(C.shape[0]) * 10.0 ** rng.uniform(-spread, spread)
                         * (rng.random() < 0.8))
        if rng.random() < 0.2:  # Fortran-ordered arrays: the kernel gets them C-ordered, the same numbers
            parts = {key: np.asfortranarray(value) for key, value in parts.items()}
        levels.append(Level(**parts, name=f"level {k}"))
    return levels


def _random_bounds(rng, n, kind):
    if kind == 0:
        return None
    lower, upper = -10.0 ** rng.uniform(-3, 3, n), 10.0 ** rng.uniform(-3, 3, n)
    if kind == 2:  # some sides unbounded
        lower[rng.random(n) < 0.5] = -np.inf
        upper[rng.random(n) < 0.5] = np.inf
    if kind == 3:  # bounds that keep x away from 0 (the bounds' rule when nothing is asked)
        lower = np.abs(lower) * 10.0 ** rng.uniform(-300, 300)
        upper = lower * 2.0
    if kind == 4:  # crossed somewhere: the numpy form's midpoints
        lower[0], upper[0] = 1.0, -1.0
    return lower, upper


@pytest.mark.parametrize("seed", range(40))
def test_the_compiled_prepare_is_the_numpy_form_bit_for_bit(seed):
    rng = np.random.default_rng(1500 + seed)
    solver = _solver()
    for _ in range(20):
        n = int(rng.integers(1, 7))
        levels = _random_stack(rng, n, spread=[0, 5, 300][seed % 3])
        if rng.random() < 0.1:  # nothing asked: every right-hand side zero
            levels = [Level(A=level.A, b=np.zeros(level.n_eq), C=level.C, d=np.zeros(level.n_in)) if level.n_eq
                      else Level(C=level.C, d=np.zeros(level.n_in)) for level in levels]
        assert_same_prepared(solver, levels, bounds=_random_bounds(rng, n, int(rng.integers(0, 5))))


def test_the_edges_of_the_doubles_and_of_the_stack():
    solver = _solver()
    tiny, huge = 5e-324, 1.7e308
    stacks = [
        [Level(A=[[tiny, 0.0]], b=[1e300])],  # an answer past the largest double: the typed error
        [Level(A=[[huge, 0.0]], b=[tiny])],
        [Level(A=[[tiny, -tiny]], b=[tiny]), Level(C=[[huge, 1.0]], d=[-huge])],
        [Level(A=np.zeros((2, 2)), b=np.zeros(2))],  # no matrix entry: powers 0, nothing asked
        [Level(A=[[1.0, -0.0]], b=[-0.0]), Level(C=[[-0.0, 0.0]], d=[0.0])],  # signed zeros kept
        [Level(A=[[1.5, 1.0]], b=[1.0])],  # in [1, 2) already: the caller's own level
    ]
    for levels in stacks:
        for bounds in (None, ([-1.0, -np.inf], [1.0, np.inf]), ([0.5, 1e-300], [1.0, 2e-300]), ([1.0, 0.0], [0.0, 0.0])):
            assert_same_prepared(solver, levels, bounds=bounds)
    assert_same_prepared(solver, [], n=3)  # an empty stack: the numpy form's


def test_the_cascade_on_its_own_runs_no_kernel():
    """The reference above: the cascade alone prepares with numpy; backend "daqp" turns the kernel on."""
    assert HierarchicalQP()._compiled_prepare is None
    assert _solver().cascade._compiled_prepare is not None


def test_a_bundled_run_s_stacks_and_one_compiled_version():
    from vlink.scenario import bundled_scenario
    from vlink.scenario.build import build
    from vlink.solvers import scaling_kernels

    built = build(bundled_scenario("samm-visibility").with_overrides(duration=0.3), "hqp")
    solver = built.controller.solver
    seen = []
    prepare = solver.cascade.prepare

    def spy(levels, **options):
        seen.append((list(levels), options))
        return prepare(levels, **options)

    solver.cascade.prepare = spy
    built.simulation.run()
    del solver.cascade.prepare  # the method again (the checks below prepare too)
    assert seen
    for levels, options in seen:
        assert_same_prepared(solver, levels, **options)
    assert len(scaling_kernels._normalize.signatures) == 1


def _stacked(rng, n):
    """A StackedLevels as a task stack builds it: every equality row, then every inequality row, read-only."""
    from vlink.solvers.levels import stacked_levels

    sizes = [(int(rng.integers(0, 4)), int(rng.integers(0, 4)), False) for _ in range(int(rng.integers(1, 6)))]
    equalities, inequalities = sum(m for m, _, _ in sizes), sum(p for _, p, _ in sizes)
    rows = rng.standard_normal((equalities + inequalities, n)) * 10.0 ** rng.uniform(-5, 5)
    rhs = rng.standard_normal(equalities + inequalities)
    rows.setflags(write=False)
    rhs.setflags(write=False)
    return stacked_levels(rows, rhs, equalities, [f"level {k}" for k in range(len(sizes))], sizes)


@pytest.mark.parametrize("seed", range(8))
def test_a_stack_s_own_levels_are_prepared_from_its_rows_the_same(seed):
    """The levels a task stack built (StackedLevels) are prepared from its one stacked array (a gather into
    level order, the levels' checks skipped), the same arrays bit for bit as the same levels in a plain list
    and as the numpy form; a list changed since it was made, or an n it does not have, takes the checked
    path (the same error)."""
    from vlink.solvers.levels import StackedLevels

    rng = np.random.default_rng(2600 + seed)
    solver = _solver()
    for _ in range(20):
        n = int(rng.integers(1, 7))
        levels = _stacked(rng, n)
        assert type(levels) is StackedLevels and levels.stacked() is not None
        bounds = _random_bounds(rng, n, int(rng.integers(0, 5)))
        got = assert_same_prepared(solver, levels, bounds=bounds, n=n)
        plain = solver.cascade.prepare(list(levels), bounds=bounds, n=n)
        if got is not None:
            for field in plain._fields:
                if field not in ("plan", "levels", "stack", "normalized"):
                    _same(getattr(got, field), getattr(plain, field), field)
            _same(list(got.normalized), list(plain.normalized), "normalized")
        # Changed: another level in its place, or one more; then it is prepared as any list.
        changed = StackedLevels(list(levels), levels.rows, levels.rhs, levels.counts)
        changed[0] = Level(A=np.ones((1, n)), b=[1.0])
        assert changed.stacked() is None
        assert_same_prepared(solver, changed, bounds=bounds)
        longer = StackedLevels(list(levels), levels.rows, levels.rhs, levels.counts)
        longer.append(Level(C=np.ones((1, n)), d=[2.0]))
        assert longer.stacked() is None
        assert_same_prepared(solver, longer, bounds=bounds)
        assert_same_prepared(solver, levels, bounds=None, n=n + 1)  # the checked path's error
