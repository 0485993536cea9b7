r"""One object that holds :math:`\Phi` and runs the kinematics once per control step.

:meth:`State.update` runs forward kinematics, the joint Jacobians and (with a
distance query) the Coal distances for one extended configuration; tasks only read
from it. Its ``q`` is a read-only copy, so a task cannot change the step's input.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from vlink.model.virtual_link import Chain
from vlink.timing import PhaseTimer
from vlink.validation import as_float

if TYPE_CHECKING:  # for the annotation only: the distance engines live a layer up (vlink.geometry)
    from vlink.geometry.engine import DistanceEngine

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class State:
    """Kinematics of an extended chain at one configuration.

    Args:
        chain: The extended chain.
        distances: Optional distance engine (:class:`vlink.geometry.DistanceEngine`:
            :class:`vlink.DistanceQuery`, :class:`vlink.AppearingDistances`); ``None``
            if the stack needs no distances.
        timer: Optional :class:`vlink.timing.PhaseTimer`: the distance engine's update
            is timed as phase ``"distances"``.

    Attributes:
        chain: The chain.
        data: Pinocchio data, valid for the last ``update``.
        t: Time of the last update [s].
        proximities: Close pairs of the last update (empty without a distance engine); an engine
            with a ``refresh`` (:class:`vlink.GeometryModelQuery`) makes their records when this is
            first read.
        close_pairs: The last update's close pairs as the engine's ``refresh`` gave them (their rate
            rows and values as arrays: :class:`vlink.geometry.close_pairs.ClosePairs`), or ``None``
            (no engine, or one without ``refresh``).
    """

    def __init__(self, chain: Chain, distances: DistanceEngine | None = None, timer: PhaseTimer | None = None) -> None:
        self.timer = timer
        self.chain = chain
        self.model = chain.model
        self._nv = int(chain.model.nv)  # the chain's model is fixed: read once (every task asks, every step)
        self.data = chain.model.createData()
        self.distances = distances
        self.t = 0.0
        self._proximities: tuple[Any, ...] | None = ()
        self.close_pairs: Any = None
        self._q = chain.neutral()
        self._q.setflags(write=False)
        self._target_positions: list[np.ndarray] = []
        self._target_jacobians: list[np.ndarray] = []
        self._updated = False

    @property
    def q(self) -> np.ndarray:
        """The extended configuration of the last update (read-only)."""
        return self._q

    @property
    def nv(self) -> int:
        """Size of the extended velocity."""
        return self._nv

    def update(self, q: Any, t: float = 0.0) -> State:
        """Run the kinematics (and distances) for ``q`` at time ``t`` [s]; returns self."""
        q = self.chain.check_q(q)
        q.setflags(write=False)
        self._q = q
        self.t = as_float("t", t)
        pin.computeJointJacobians(self.model, self.data, q)  # also runs forward kinematics
        pin.updateFramePlacements(self.model, self.data)
        self._target_positions = []
        self._target_jacobians = []
        for link in self.chain.links:
            position = self.data.oMf[link.target_frame_id].translation.copy()
            jacobian = pin.getFrameJacobian(self.model, self.data, link.target_frame_id, LWA)[:3].copy()
            if link.kind == "planar":
                position, jacobian = position[:2], jacobian[:2]
            self._target_positions.append(position)
            self._target_jacobians.append(jacobian)
        if self.distances is not None:
            if self.timer is None:
                self._update_distances(q)
            else:
                with self.timer.phase("distances"):
                    self._update_distances(q)
        self._updated = True
        return self

    def _update_distances(self, q: np.ndarray) -> None:
        engine = self.distances
        if engine is None:
            return
        refresh = getattr(engine, "refresh", None)  # an engine that can defer its records (issue 15)
        if refresh is not None:
            self.close_pairs = refresh(q, self.t, data=self.data)
            self._proximities = None  # the records of these pairs, made when first read
        else:
            engine.update(q, self.t, data=self.data)
            self.close_pairs = None
            self._proximities = tuple(engine.proximities)

    @property
    def proximities(self) -> tuple[Any, ...]:
        """Close pairs of the last update (see the class's attributes)."""
        if self._proximities is None:
            self._proximities = tuple(self.close_pairs.records())
        return self._proximities

    def target_position(self, link: int = 0) -> np.ndarray:
        """Eq. (2): target position of virtual link ``link`` in the world [m]."""
        return self._target_positions[link].copy()

    def target_jacobian(self, link: int = 0) -> np.ndarray:
        """Eq. (3): :math:`J_t` of virtual link ``link``, shape (2|3, nv)."""
        return self._target_jacobians[link].copy()

    def frame_pose(self, frame_id: int) -> pin.SE3:
        """World pose of a frame."""
        return self.data.oMf[frame_id].copy()

    def frame_jacobian(self, frame_id: int, reference: pin.ReferenceFrame = LWA) -> np.ndarray:
        """6 x nv Jacobian of a frame (linear rows first) in ``reference``."""
        return pin.getFrameJacobian(self.model, self.data, frame_id, reference).copy()

    def virtual_coordinates(self, link: int = 0) -> np.ndarray:
        """The pseudo-joints of one link at the last update."""
        return self._q[self.chain.links[link].q_indices].copy()
