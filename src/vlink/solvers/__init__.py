"""Solver core without any robot: levels in, command out (docs/design.md sections 2, 3, 7)."""

from vlink.solvers.backends import QPProblem, QPResult, available_backends, make_backend
from vlink.solvers.hqp import HierarchicalQP
from vlink.solvers.levels import Level
from vlink.solvers.priority import PriorityResult, PrioritySolver, recursive_priority
from vlink.solvers.pseudo_inverse import (
    RCOND,
    PseudoInverse,
    adaptive_damping,
    compute_pseudo_inverse,
    null_space_basis,
    null_space_projector,
    pseudo_inverse,
    weight_factor,
)
from vlink.solvers.solution import LevelResult, Solution, Status
from vlink.solvers.solve import METHODS, solve_levels

__all__ = [
    "HierarchicalQP",
    "Level",
    "LevelResult",
    "METHODS",
    "PriorityResult",
    "PrioritySolver",
    "PseudoInverse",
    "QPProblem",
    "QPResult",
    "RCOND",
    "Solution",
    "Status",
    "adaptive_damping",
    "available_backends",
    "compute_pseudo_inverse",
    "make_backend",
    "null_space_basis",
    "null_space_projector",
    "pseudo_inverse",
    "recursive_priority",
    "solve_levels",
    "weight_factor",
]
