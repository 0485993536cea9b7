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
