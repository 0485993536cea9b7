"""Solver core without any robot: levels in, command out (DESIGN.md sections 2, 3, 7)."""

from .backends import QPProblem, QPResult, available_backends, make_backend
from .hqp import HierarchicalQP
from .levels import Level, LevelResult, Solution, Status
from .priority import PriorityResult, PrioritySolver, recursive_priority
from .pseudo_inverse import (
    RCOND,
    PseudoInverse,
    adaptive_damping,
    compute_pseudo_inverse,
    null_space_basis,
    null_space_projector,
    pseudo_inverse,
    weight_factor,
)
from .solve import METHODS, solve_levels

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
