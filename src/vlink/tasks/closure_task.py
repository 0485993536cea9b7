r"""The target closure (eq. 3): the chain's end follows the target."""

from __future__ import annotations

from typing import Any

import numpy as np

from vlink.validation import as_float, as_vector
from vlink.model.state import State
from vlink.model.virtual_link import Chain
from vlink.tasks.task import Equality, Task


class TargetClosure(Task):
    r"""Eq. (3): :math:`J_t \dot\Phi = \dot X_t`, one per virtual link.

    The target velocity :math:`\dot X_t` is known (the paper's ceiling camera) or
    estimated by the caller; set it each step with :meth:`set_target_velocity` (or at
    construction for a constant one). The rows are exactly satisfiable while the
    chain is not singular: the virtual joints alone can follow any target motion.

    With ``gain > 0`` and a target position given by :meth:`set_target_position`,
    the rows become :math:`J_t \dot\Phi = \dot X_t - k (X_t(\Phi) - X_t^{est})`,
    which pulls the chain's end back onto an estimated target (useful when the
    virtual coordinates are not reset from a fresh measurement). With the virtual
    coordinates reset each step the error is zero and the gain does nothing.

    Args:
        chain: The chain.
        link: Index or name of the virtual link (default 0).
        target_velocity: :math:`\dot X_t` in [m/s], (x, y) planar or (x, y, z)
            spatial (default zeros: a static target).
        gain: Correction gain :math:`k` in [1/s] (default 0: pure feed-forward, eq. 3).
        name: Label (default ``"closure"``, ``"closure[<link>]"`` for links after the first).
    """

    def __init__(
        self,
        chain: Chain,
        link: int | str = 0,
        target_velocity: Any = None,
        gain: float = 0.0,
        name: str | None = None,
    ) -> None:
        virtual_link = chain.link(link)
        self.link_index = chain.links.index(virtual_link)
        super().__init__(chain, name or ("closure" if self.link_index == 0 else f"closure[{virtual_link.name}]"))
        self.dim = virtual_link.dim
        self.gain = as_float("gain", gain, nonnegative=True)
        self.target_velocity = np.zeros(self.dim)
        self.target_position: np.ndarray | None = None
        if target_velocity is not None:
            self.set_target_velocity(target_velocity)

    def set_target_position(self, target_in_world: Any) -> None:
        """Set the estimated target position [m] used by the correction gain (None: no correction)."""
        if target_in_world is None:
            self.target_position = None
            return
        position = as_vector("target_in_world", target_in_world)
        self.target_position = as_vector("target_in_world", position[: self.dim], self.dim)

    def set_target_velocity(self, target_velocity: Any) -> None:
        r"""Set :math:`\dot X_t` [m/s] for the next steps."""
        velocity = as_vector("target_velocity", target_velocity)  # a fresh finite vector
        if velocity.shape[0] == 3 and self.dim == 2:
            velocity = velocity[:2].copy()
        elif velocity.shape[0] != self.dim:
            as_vector("target_velocity", velocity, self.dim)  # raises: the wrong length, named
        self.target_velocity = velocity

    def compute_error(self, state: State) -> np.ndarray:
        """Closure error [m]: the chain's end minus the target position set by
        :meth:`set_target_position` (zeros when none is set: the measurement resets the
        virtual coordinates, so the chain's end is the target)."""
        if self.target_position is None:
            return np.zeros(self.dim)
        return state.target_position(self.link_index) - self.target_position

    def compute_jacobian(self, state: State) -> np.ndarray:
        """:math:`J_t` (eq. 3)."""
        return state.target_jacobian(self.link_index)

    def compute_equality(self, state: State) -> Equality:
        self.check_state(state)
        xdot = self.target_velocity.copy()
        if self.gain > 0.0 and self.target_position is not None:
            xdot -= self.gain * self.compute_error(state)
        return Equality(self.compute_jacobian(state), xdot)
