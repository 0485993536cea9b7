"""vlink.Solution: the solvers' fast constructor gives what the dataclass constructor gives."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vlink.solvers.levels import Solution, Status


def test_of_solver_fills_every_field_as_the_constructor_does():
    x, active = np.arange(3.0), np.array([1])
    values = dict(x=x, status=Status.LEVEL_INFEASIBLE, method="hqp", levels=(), solve_time=0.5, iterations=7,
                  backend="daqp", qp_solves=2, backend_time=0.25, bounds_violation=0.0, active_bounds=active)
    made, built = Solution.of_solver(*values.values()), Solution(**values)
    for field in dataclasses.fields(Solution):
        assert getattr(made, field.name) is getattr(built, field.name) is values[field.name], field.name
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.status = Status.OPTIMAL  # type: ignore[misc]
    assert dataclasses.replace(made, backend="other").backend == "other"


def test_of_solver_s_defaults_are_the_constructor_s():
    made = Solution.of_solver(np.zeros(2), Status.OPTIMAL, "paper", (), 0.1)
    built = Solution(x=made.x, status=Status.OPTIMAL, method="paper", solve_time=0.1)
    for field in dataclasses.fields(Solution):
        if field.name == "active_bounds":
            assert made.active_bounds.shape == built.active_bounds.shape == (0,)
            assert made.active_bounds.dtype == built.active_bounds.dtype
        elif field.name == "x":
            assert made.x is built.x
        else:
            assert getattr(made, field.name) == getattr(built, field.name), field.name
    assert made.success


def test_hqp_s_level_results_are_made_when_first_read():
    """backend daqp's Solution holds its levels' results as a recipe until `levels` is read: then the
    same results as made at once (every field), kept; replace, repr, equality and pickling read them."""
    import pickle

    import vlink
    from vlink.solvers.solution import DeferredLevels, LevelResult
    from vlink.solvers.solver import make_solver

    levels = [vlink.Level(A=np.eye(3)[:2], b=[1.0, 2.0], name="first"),
              vlink.Level(C=np.ones((1, 3)), d=[0.5], name="second"),
              vlink.Level(A=np.ones((1, 3)), b=[9.0], name="third")]
    solver = make_solver("hqp", backend="daqp")
    solution = solver.solve(levels, bounds=(-np.ones(3), np.ones(3)))
    assert type(solution.__dict__["_levels"]) is DeferredLevels  # nothing made yet
    twin = pickle.loads(pickle.dumps(solution))  # the recipe pickles
    first = solution.levels
    assert isinstance(first, tuple) and all(type(level) is LevelResult for level in first)
    assert solution.levels is first and [level.name for level in first] == ["first", "second", "third"]
    eager = solver.solve(levels, bounds=(-np.ones(3), np.ones(3)))
    eager_levels = eager.__dict__["_levels"].results()
    for got, want in zip([*first, *twin.levels], [*eager_levels, *eager_levels]):
        assert (got.name, got.status, got.iterations) == (want.name, want.status, want.iterations)
        assert got.equality_residual == want.equality_residual
        assert got.inequality_violation == want.inequality_violation
        np.testing.assert_array_equal(got.active_set, want.active_set)
    assert "LevelResult(name='first'" in repr(solution)
    assert dataclasses.replace(solution, backend="other").levels == first
    with pytest.raises(dataclasses.FrozenInstanceError):
        solution.levels = ()  # type: ignore[misc]
