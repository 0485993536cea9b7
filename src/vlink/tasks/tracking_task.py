r"""Task 1 of the paper: track the target (range to a goal, angles to 0)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vlink.validation import as_float
from vlink.exceptions import InvalidInput
from vlink.model.state import State
from vlink.model.virtual_link import Chain
from vlink.tasks.task import Equality, Task, rows_overridden


class VirtualCoordinateTask(Task):
    r"""Drive some virtual coordinates of one link to goals at a first-order rate.

    Rows: :math:`\dot s_i = -k (s_i - s_i^*)` for each selected coordinate
    :math:`s_i`, i.e. :math:`J = S` (rows of the identity at the selected virtual
    joints, the selection matrix of eq. 15) and :math:`\dot x = -k S (s - s^*)`.
    """

    def __init__(
        self,
        chain: Chain,
        link: int | str,
        goals: dict[str, float],
        gain: float,
        select: Sequence[str] | None,
        name: str,
    ) -> None:
        super().__init__(chain, name)
        self.link = chain.link(link)
        self.link_index = chain.links.index(self.link)
        self.gain = as_float("gain", gain, nonnegative=True)
        coordinates = self.link.coordinate_names
        chosen = list(coordinates) if select is None else list(select)
        if isinstance(select, str):
            chosen = [select]
        for coordinate in chosen:
            if coordinate not in coordinates:
                raise InvalidInput("select", list(chosen), "names among " + ", ".join(repr(c) for c in coordinates))
        if not chosen or len(set(chosen)) != len(chosen):
            raise InvalidInput("select", list(chosen), "one or more distinct names among " + ", ".join(coordinates))
        self.selected = tuple(c for c in coordinates if c in chosen)
        positions = [coordinates.index(c) for c in self.selected]
        self.v_columns = self.link.v_indices[positions]
        self.q_columns = self.link.q_indices[positions]
        self.goal = np.array([goals[c] for c in self.selected], dtype=float)
        self._jacobian: np.ndarray | None = None  # constant: made once (compute_jacobian)

    def selection_matrix(self) -> np.ndarray:
        r"""The diagonal :math:`S` of eq. (15) over the extended velocity (1 on selected joints)."""
        S = np.zeros((self.chain.model.nv, self.chain.model.nv))
        S[self.v_columns, self.v_columns] = 1.0
        return S

    def compute_error(self, state: State) -> np.ndarray:
        """Selected coordinates minus their goals ([rad] for angles, [m] for range)."""
        return state.q[self.q_columns] - self.goal

    def compute_jacobian(self, state: State) -> np.ndarray:
        """Rows of the identity at the selected virtual joints (a fresh copy of one made at the first call)."""
        if self._jacobian is None or self._jacobian.shape[1] != state.nv:
            J = np.zeros((len(self.selected), state.nv))
            J[np.arange(len(self.selected)), self.v_columns] = 1.0
            self._jacobian = J
        return self._jacobian.copy()

    def compute_equality(self, state: State) -> Equality:
        self.check_state(state)
        return Equality(self.compute_jacobian(state), -self.gain * self.compute_error(state))

    def joint_space_motion(self, state: State) -> np.ndarray:
        r""":math:`J^T \dot x` (eq. 20's term): the rows' rates at their virtual joints, zeros elsewhere."""
        if rows_overridden(self, VirtualCoordinateTask):  # e.g. RelativePose's roll row
            return Task.joint_space_motion(self, state)
        self.check_state(state)
        motion = np.zeros(state.nv)
        motion[self.v_columns] = -self.gain * self.compute_error(state)
        return motion


class Tracking(VirtualCoordinateTask):
    r"""Task 1: range to ``range_goal`` and the angles to 0 (target centred).

    Args:
        chain: The chain.
        range_goal: Goal range [m], inside the link's depth range.
        gain: Convergence rate :math:`k` in [1/s] (default 1.0).
        link: Index or name of the virtual link (default 0).
        select: Which coordinates to drive (the selection matrix :math:`S` of
            eq. 15): names among ``("pan", "tilt", "range")`` or ``("theta", "range")``
            (``"range"`` also names planar's ``r``); default all.
        name: Label (default ``"tracking"``).
    """

    def __init__(
        self,
        chain: Chain,
        range_goal: float,
        gain: float = 1.0,
        link: int | str = 0,
        select: Sequence[str] | None = None,
        name: str = "tracking",
    ) -> None:
        virtual_link = chain.link(link)
        range_goal = as_float("range_goal", range_goal, positive=True)
        low, high = virtual_link.depth_range
        if not low <= range_goal <= high:
            raise InvalidInput("range_goal", range_goal, f"a range in the link's depth range [{low}, {high}] m")
        goals = {c: 0.0 for c in virtual_link.coordinate_names}
        goals[virtual_link.coordinate_names[-1]] = range_goal
        super().__init__(chain, link, goals, gain, select, name)
        self.range_goal = range_goal
