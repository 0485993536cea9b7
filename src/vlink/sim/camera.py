r"""The simulated camera: it measures a virtual link's coordinates from the true target.

The camera on a virtual link measures what the paper's stereo head measures: the
bearing angles and the range of the target (Section 3), i.e. the pseudo-joint
values of the link. It reports no measurement when the target is outside the field
of view or the depth range (the pseudo-joints' limits), or when an occlusion test
says the line of sight is blocked. Noise is Gaussian and seeded, and clipped to those
limits (a camera cannot report what it could not see).

The occlusion test is any callable ``occluded(q, link) -> bool`` taking the
extended configuration and the link's index: :func:`vlink.is_occluded` with a
:class:`vlink.World` once obstacles exist, or a stand-in.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from vlink.exceptions import InvalidInput, SingularConfiguration
from vlink.model.virtual_link import Chain
from vlink.validation import as_vector

# Reasons a measurement is missing; "ok" when it is there.
STATUSES = ("ok", "out_of_fov", "out_of_range", "occluded", "at_camera")
# The status of a measurement lost to an injected fault (vlink.sim.faults).
DROPOUT = "dropout"


class OcclusionTest(Protocol):
    """Says whether the line of sight of virtual link ``link`` is blocked at ``q``."""

    def __call__(self, q: np.ndarray, link: int) -> bool: ...


@dataclass(frozen=True)
class Measurement:
    """What the camera saw at one instant.

    Attributes:
        values: The measured pseudo-joints (pan [rad], tilt [rad], range [m]) or
            (theta [rad], r [m]), with noise; ``None`` when nothing was measured.
        status: ``"ok"``, or why nothing was measured: ``"out_of_fov"``,
            ``"out_of_range"``, ``"occluded"``, ``"at_camera"`` (range below
            :data:`vlink.model.virtual_link.MIN_RANGE`).
        true_values: The noise-free pseudo-joints (``None`` only for ``"at_camera"``),
            for logs and metrics; a controller must not read them.
        fault: The injected fault that changed this measurement (``"dropout"``,
            ``"burst"``, ``"outlier"``; see :mod:`vlink.sim.faults`), ``""`` for none. A
            dropped measurement has ``values=None`` and status ``"dropout"``.
    """

    values: np.ndarray | None
    status: str
    true_values: np.ndarray | None
    fault: str = ""

    @property
    def visible(self) -> bool:
        """True when the camera measured the target."""
        return self.values is not None


class SimulatedCamera:
    r"""A camera on one virtual link of a chain.

    Args:
        chain: The extended chain.
        link: Index or name of the virtual link the camera measures.
        noise: Standard deviations of the measurement noise, in the order of docs/design.md
            section 6: (range [m], pan [rad], tilt [rad]) spatial, (range [m],
            theta [rad]) planar; ``None`` for none.
        seed: Seed of the noise generator (runs are reproducible).
        occlusion: Optional occlusion test; ``None`` never occludes.
    """

    def __init__(
        self,
        chain: Chain,
        link: int | str = 0,
        noise: Any = None,
        seed: int | None = 0,
        occlusion: OcclusionTest | None = None,
    ) -> None:
        self.chain = chain
        self.link = chain.link(link)
        self.link_index = chain.links.index(self.link)
        dim = self.link.dim
        if noise is None:
            sigma = np.zeros(dim)
        else:
            sigma = as_vector("noise", noise, dim)
            if np.any(sigma < 0.0):
                raise InvalidInput("noise", list(noise), "standard deviations >= 0")
        # Given as (range, angles...); stored in the pseudo-joints' order (angles..., range).
        self.noise_std = np.concatenate([sigma[1:], sigma[:1]])
        if occlusion is not None and not callable(occlusion):
            raise InvalidInput("occlusion", occlusion, "a callable occluded(q, link) -> bool, or None")
        self.occlusion = occlusion
        self._rng = np.random.default_rng(seed)

    def measure(self, q_robot: Any, target_in_world: Any, q_other: Any = None) -> Measurement:
        """Measure the target from the robot's configuration.

        Args:
            q_robot: The robot's configuration.
            target_in_world: The true target position [m] (x, y, z), or (x, y) planar.
            q_other: Coordinates of the chain's other virtual links, used only to
                build the extended ``q`` passed to the occlusion test (default zeros).

        Returns:
            A :class:`Measurement`.
        """
        q_robot = self.chain.check_q_robot(q_robot)
        try:
            true_values = self.chain.virtual_coordinates(q_robot, target_in_world, self.link_index)
        except SingularConfiguration:
            return Measurement(None, "at_camera", None)
        link = self.link
        angles, depth = true_values[:-1], true_values[-1]
        if np.any(angles < link.lower[:-1]) or np.any(angles > link.upper[:-1]):
            return Measurement(None, "out_of_fov", true_values)
        if depth < link.lower[-1] or depth > link.upper[-1]:
            return Measurement(None, "out_of_range", true_values)
        if self.occlusion is not None:
            q = self._extended(q_robot, true_values, q_other)
            if self.occlusion(q, self.link_index):
                return Measurement(None, "occluded", true_values)
        noisy = true_values + self.noise_std * self._rng.standard_normal(link.dim)
        # A camera reports nothing outside its field of view or depth range, so neither
        # can its noise: a reading past a limit is clipped to it (a range of
        # 2.3e10 m was once reported as a measurement).
        noisy = np.clip(noisy, link.lower, link.upper)
        return Measurement(noisy, "ok", true_values)

    def _extended(self, q_robot: np.ndarray, values: np.ndarray, q_other: Any) -> np.ndarray:
        chain = self.chain
        q = np.zeros(chain.model.nq)
        q[: chain.robot_nq] = q_robot
        if q_other is not None:
            q[chain.robot_nq :] = as_vector("q_other", q_other, chain.model.nq - chain.robot_nq)
        else:
            for other in chain.links:  # a valid range on the other links
                q[other.q_indices[-1]] = other.depth_range[0]
        q[self.link.q_indices] = values
        return q
