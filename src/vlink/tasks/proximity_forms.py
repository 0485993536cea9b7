r"""The three forms of a proximity task (visibility, obstacle avoidance), one small class each.

Each turns the active close pairs (distance :math:`L`, direction :math:`v`, point
Jacobian :math:`J_H`, the distance-rate row :math:`v^T J_H` and the obstacle's own rate
:math:`\dot L_{obs}`) into rows; :class:`vlink.tasks.ProximityTask` chooses one by its
``form`` (names in :data:`vlink.vocabulary.PROXIMITY_FORMS`) and keeps what is common
(which pairs, :math:`L_i`, :math:`L_s`, the gain :math:`k`):

- :class:`ForceForm` (``"force"``, the ``paper`` method): eq. (6)
  :math:`\Delta\Phi = G \sum J_H^T F_H` with eq. (8) or eq. (9);
- :class:`DistanceForm` (``"distance"``, ``priority``): one 1-D equality per pair,
  :math:`\dot L = k (L_i - L)`, blended in by a smooth activation;
- :class:`DamperForm` (``"damper"``, ``hqp``): the velocity damper inequality
  :math:`\dot L \ge -k (L - L_s)`.
"""

from __future__ import annotations

import math

from collections.abc import Sequence
from typing import Any

import numpy as np

from vlink.exceptions import InvalidInput
from vlink.geometry.proximity import Proximity
from vlink.tasks.task import Equality, Inequality
from vlink.validation import as_float, one_of
from vlink.vocabulary import FORCE_PROFILES


class ProximityForm:
    """How the active pairs of a proximity task become rows (one subclass per form).

    Attributes:
        name: The form's name (``"force"``, ``"distance"``, ``"damper"``).
        gives_equality, gives_inequality: Which kind of rows it gives.
    """

    name = ""
    gives_equality = True
    gives_inequality = False

    def equality(self, pairs: Sequence[Proximity], nv: int, influence: float, gain: float) -> Equality | None:
        """Equality rows of the active ``pairs`` (``None`` for an inequality form)."""
        return None

    def inequality(self, pairs: Sequence[Proximity], nv: int, safety: float, gain: float) -> Inequality | None:
        """Inequality rows of the active ``pairs`` (``None`` for an equality form)."""
        return None


class ForceForm(ProximityForm):
    r"""Eq. (6): :math:`\Delta\Phi = G \sum_{pairs} J_H^T F_H`, a joint-space motion
    (one equality whose Jacobian is the identity).

    Args:
        G: The gain :math:`G` of eq. (6).
        profile: ``"gaussian"``: eq. (8) :math:`F_H = F_{max} e^{-L^2/2\sigma^2} v`;
            ``"hyperbolic"``: eq. (9) :math:`F_H = F_{max} / (1 + L)\, v`.
        f_max: :math:`F_{max}` [m/s per unit of :math:`G`].
        sigma: :math:`\sigma` of eq. (8) [m].
    """

    name = "force"

    def __init__(self, G: float, profile: str, f_max: float, sigma: float) -> None:
        self.G = as_float("G", G, nonnegative=True)
        self.profile = one_of("profile", profile, FORCE_PROFILES)
        self.f_max = as_float("f_max", f_max, nonnegative=True)
        self.sigma = as_float("sigma", sigma, positive=True)

    def force(self, distance: float) -> float:
        r"""Magnitude of :math:`F_H` at distance :math:`L` (eq. 8 or eq. 9)."""
        if self.profile == "gaussian":
            return self.f_max * math.exp(-(distance**2) / (2.0 * self.sigma**2))  # eq. (8)
        return self.f_max / (1.0 + max(distance, 0.0))  # eq. (9)

    def joint_motion(self, pairs: Sequence[Proximity], nv: int) -> np.ndarray:
        r"""Eq. (6), shape (nv,).

        :math:`J_H^T F_H = f(L)\, J_H^T v`, and against a world obstacle (:math:`J_P = 0`)
        :math:`v^T J_H` is the pair's distance-rate row, which the engine has formed: the
        point Jacobian is built only for a pair whose obstacle is a robot link.
        """
        motion = np.zeros(nv)
        for pair in pairs:
            force = self.force(pair.distance)
            if pair.obstacle_on_robot:
                motion += pair.jacobian.T @ (force * pair.normal)
            else:
                motion += force * pair.distance_rate_row
        return self.G * motion

    def equality(self, pairs: Sequence[Proximity], nv: int, influence: float, gain: float) -> Equality:
        return Equality(np.eye(nv), self.joint_motion(pairs, nv))


class DistanceForm(ProximityForm):
    r""":math:`\dot L = v^T J_H \dot\Phi + \dot L_{obs} = k (L_i - L)`, one row per pair, each
    with the activation :math:`h(L)` of :meth:`activation` (continuous task transitions).

    Args:
        influence: :math:`L_i` [m].
        blend: :math:`\beta` [m]: the rows rise from :math:`h = 0` at :math:`L_i` to 1 at
            :math:`L_i - \beta` (0: every active row at 1, the switching law).
    """

    name = "distance"

    def __init__(self, influence: float, blend: float) -> None:
        self.influence = float(influence)
        self.blend = float(blend)

    def activation(self, distance: Any) -> np.ndarray:
        r""":math:`h(L) = 6u^5 - 15u^4 + 10u^3`, :math:`u = \mathrm{clip}((L_i - L)/\beta, 0, 1)`
        (C2 at both ends: the command and its rate join 0 and 1 without a kink)."""
        distance = np.asarray(distance, dtype=float)
        if self.blend == 0.0:
            return np.ones_like(distance)
        # np.clip's value (for numbers; a NaN stays NaN) without its Python wrapper's cost.
        u = np.minimum(np.maximum((self.influence - distance) / self.blend, 0.0), 1.0)
        return u * u * u * (u * (6.0 * u - 15.0) + 10.0)  # _smooth's operations, in its order

    def equality(self, pairs: Sequence[Proximity], nv: int, influence: float, gain: float) -> Equality:
        J = np.array([pair.distance_rate_row for pair in pairs]).reshape(len(pairs), nv)
        xdot = np.array([gain * (influence - pair.distance) - pair.obstacle_rate for pair in pairs])
        # A step has a few close pairs: their activations on floats (activation()'s operations, in
        # its order, so the same numbers) cost less than its seven numpy calls.
        blend, reach = self.blend, self.influence
        activation = np.ones(len(pairs)) if blend == 0.0 else \
            np.array([_smooth(min(max((reach - pair.distance) / blend, 0.0), 1.0)) for pair in pairs])
        return Equality(J, xdot, activation)


def _smooth(u: float) -> float:
    """The activation's polynomial 6u^5 - 15u^4 + 10u^3 on one clipped u, as DistanceForm.activation
    computes it (u first in max and min, so a NaN distance stays NaN, as numpy's do)."""
    return u * u * u * (u * (6.0 * u - 15.0) + 10.0)


class DamperForm(ProximityForm):
    r"""The velocity damper (Faverjon & Tournassoud 1987):
    :math:`-v^T J_H \dot\Phi \le k (L - L_s) + \dot L_{obs}`, i.e. :math:`\dot L \ge -k (L - L_s)`
    (Faverjon's :math:`\xi_d = k (L_i - L_s)`)."""

    name = "damper"
    gives_equality = False
    gives_inequality = True

    def inequality(self, pairs: Sequence[Proximity], nv: int, safety: float, gain: float) -> Inequality:
        C = -np.array([pair.distance_rate_row for pair in pairs]).reshape(len(pairs), nv)
        d = np.array([gain * (pair.distance - safety) + pair.obstacle_rate for pair in pairs])
        return Inequality(C, d)


def blend_width(influence: float, safety: float, blend: float | None) -> float:
    r"""The checked :math:`\beta` [m] of :class:`DistanceForm`: in :math:`[0, L_i - L_s]`,
    default half of it (rows fully active half-way to the safety distance)."""
    room = influence - safety
    width = room / 2.0 if blend is None else as_float("blend", blend, nonnegative=True)
    if width > room:
        raise InvalidInput("blend", blend, f"a width in [0, {room:g}] m (influence - safety)")
    return width
