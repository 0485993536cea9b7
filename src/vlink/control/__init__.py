"""The controller: one step of a task stack under a solver, with velocity limits."""

from __future__ import annotations

from .controller import (
    UNSET_VELOCITY_LIMIT,
    Command,
    Controller,
)

__all__ = [
    "Command",
    "Controller",
    "UNSET_VELOCITY_LIMIT",
]
