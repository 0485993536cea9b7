r"""Task 3 of the paper: keep the target visible and avoid obstacles.

The line of sight (a virtual link) and the robot's links are links like any other:
for each close pair of the distance engine (:class:`vlink.DistanceQuery`) with
distance :math:`L`, direction :math:`v = (H - P)/L` and point Jacobian :math:`J_H`
(eq. 7), three forms are offered:

- ``"force"``: the paper's joint-space form, eq. (6),
  :math:`\Delta\Phi = G \sum J_H^T F_H` with eq. (8)
  :math:`F_H = F_{max} e^{-L^2 / 2\sigma^2} v` (``profile="gaussian"``) or eq. (9)
  :math:`F_H = F_{max} / (1 + L)\, v` (``profile="hyperbolic"``). One equality whose
  Jacobian is the identity: as the paper writes it, it consumes every free direction.
- ``"distance"``: one 1-D task per close pair along :math:`v`,
  :math:`\dot L = v^T J_H \dot\Phi + \dot L_{obs} = k (L_i - L)`: it uses one free
  direction per pair and leaves the rest to lower levels (the ``priority`` law).
- ``"damper"``: the velocity damper (Faverjon & Tournassoud 1987) as an inequality,
  :math:`\dot L \ge -\xi (L - L_s) / (L_i - L_s)` with :math:`\xi = k (L_i - L_s)`,
  i.e. :math:`-v^T J_H \dot\Phi \le k (L - L_s) + \dot L_{obs}` (for ``hqp``).

:math:`\dot L_{obs} = -v^T \dot P_{obs}` is the part of :math:`\dot L` due to the
obstacle's own motion. Pairs are active while :math:`L < L_i`.

In the ``"distance"`` form a row that appears at :math:`L = L_i` would change the
priority law's projector at once (a jump of the command). Each row therefore carries
an activation (:attr:`vlink.Level.activation`, the continuous transitions of
:mod:`vlink.solvers.priority` after Mansard, Remazeilles & Chaumette 2009) that
rises smoothly from 0 at :math:`L = L_i` to 1 at :math:`L = L_i - \beta`
(:math:`\beta` = ``blend``), by the C2 smooth step (Perlin's "smootherstep")

.. math::

    h(L) = 6u^5 - 15u^4 + 10u^3, \qquad u = \mathrm{clip}((L_i - L)/\beta, 0, 1),

whose first and second derivatives vanish at both ends, so the activation and its
rate join the constant 0 and 1 without a kink. ``blend = 0`` is the switching law.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vlink.validation import as_float, one_of
from vlink.exceptions import InvalidInput
from vlink.model.state import State
from vlink.model.virtual_link import Chain
from vlink.tasks.proximity_forms import DamperForm, DistanceForm, ForceForm, ProximityForm, blend_width
from vlink.vocabulary import PROXIMITY_FORMS
from vlink.tasks.task import Equality, Inequality, Task, rows_overridden


# A line-of-sight pair whose nearest point H lies at the camera end of the segment
# (fraction of the way to the target below this) measures how close something is to
# the camera, not whether it cuts the line of sight: e.g. the wrist right behind the
# camera, whose distance the virtual link cannot change (its row is ~0, and asking
# for a rate along it would demand an unbounded velocity). Such pairs are left to the
# robot's obstacle avoidance.
CAMERA_END_FRACTION = 1e-3


class ProximityTask(Task):
    r"""Keep close pairs of one kind apart, in one of three forms (module docstring;
    :mod:`vlink.tasks.proximity_forms` has one class per form).

    Args:
        chain: The chain.
        pair_kind: ``"line_of_sight"`` (visibility), ``"robot"`` (obstacle avoidance) or
            ``"all"``.
        influence: :math:`L_i` [m]: pairs closer than this are active.
        safety: :math:`L_s` [m], :math:`0 \le L_s < L_i`: the damper never lets
            :math:`L` below it.
        gain: :math:`k` in [1/s] (default 1.0) for ``"distance"`` and ``"damper"``.
        form: ``"force"``, ``"distance"`` or ``"damper"`` (default ``"distance"``).
        profile: Force profile for ``"force"``: ``"gaussian"`` (eq. 8, default) or
            ``"hyperbolic"`` (eq. 9).
        f_max: :math:`F_{max}` of eqs. (8)-(9) [m/s per unit of :math:`G`] (default 1.0).
        sigma: :math:`\sigma` of eq. (8) [m] (default ``influence / 2``).
        G: The gain :math:`G` of eq. (6) (default 1.0).
        name: Label.
        blend: :math:`\beta` [m], :math:`0 \le \beta \le L_i - L_s`: width of the smooth
            activation of the ``"distance"`` rows below :math:`L_i` (module docstring);
            0 gives every active row :math:`h = 1` (the switching law). Default
            ``None``: :math:`(L_i - L_s) / 2`, fully active half-way to the safety
            distance.

    Attributes:
        form: The form's name; ``form_model`` the :class:`~vlink.tasks.proximity_forms.ProximityForm`.
    """

    def __init__(
        self,
        chain: Chain,
        pair_kind: str,
        influence: float = 0.4,
        safety: float = 0.05,
        gain: float = 1.0,
        form: str = "distance",
        profile: str = "gaussian",
        f_max: float = 1.0,
        sigma: float | None = None,
        G: float = 1.0,
        name: str = "proximity",
        blend: float | None = None,
    ) -> None:
        super().__init__(chain, name)
        self.pair_kind = one_of("pair_kind", pair_kind, ("line_of_sight", "robot", "all"))
        self.influence = as_float("influence", influence, positive=True)
        self.safety = as_float("safety", safety, nonnegative=True)
        if not self.safety < self.influence:
            raise InvalidInput("safety", safety, f"a distance below the influence distance {self.influence} m")
        self.gain = as_float("gain", gain, nonnegative=True)
        form = one_of("form", form, PROXIMITY_FORMS)
        # Every form's arguments are checked whatever the form, so a bad value is refused
        # where it is written; the forms not chosen keep theirs (a task rebuilt with another
        # form, a benchmark, a method switch).
        self.force_form = ForceForm(G, profile, f_max, self.influence / 2.0 if sigma is None else sigma)
        self.distance_form = DistanceForm(self.influence, blend_width(self.influence, self.safety, blend))
        self.blend = self.distance_form.blend
        self.form_model: ProximityForm = {"force": self.force_form, "distance": self.distance_form,
                                          "damper": DamperForm()}[form]
        self.form = form

    @property
    def profile(self) -> str:
        """Force profile of eqs. (8)-(9) (``"gaussian"``, ``"hyperbolic"``)."""
        return self.force_form.profile

    @property
    def f_max(self) -> float:
        r""":math:`F_{max}` of eqs. (8)-(9)."""
        return self.force_form.f_max

    @property
    def sigma(self) -> float:
        r""":math:`\sigma` of eq. (8) [m]."""
        return self.force_form.sigma

    @property
    def G(self) -> float:
        """The gain :math:`G` of eq. (6)."""
        return self.force_form.G

    @property
    def gives_equality(self) -> bool:  # type: ignore[override]
        return self.form_model.gives_equality

    @property
    def gives_inequality(self) -> bool:  # type: ignore[override]
        return self.form_model.gives_inequality

    def active_pairs(self, state: State) -> list:
        """Close pairs of this task's kind with :math:`L < L_i` (line-of-sight pairs
        whose nearest point is at the camera end are skipped, see
        :data:`CAMERA_END_FRACTION`)."""
        return [
            pair
            for pair in state.proximities
            if (self.pair_kind == "all" or pair.kind == self.pair_kind)
            and pair.distance < self.influence
            and not (pair.kind == "line_of_sight" and (pair.fraction or 0.0) <= CAMERA_END_FRACTION)
        ]

    def activation(self, distance: Any) -> np.ndarray:
        r"""Activation :math:`h(L) \in [0, 1]` of ``"distance"`` rows at ``distance`` [m]
        (:meth:`~vlink.tasks.proximity_forms.DistanceForm.activation`)."""
        return self.distance_form.activation(distance)

    def compute_equality(self, state: State) -> Equality | None:
        self.check_state(state)
        return self.form_model.equality(self.active_pairs(state), state.nv, self.influence, self.gain)

    def compute_inequality(self, state: State, dt: float) -> Inequality | None:
        self.check_state(state)
        return self.form_model.inequality(self.active_pairs(state), state.nv, self.safety, self.gain)

    def joint_space_motion(self, state: State) -> np.ndarray:
        r"""Eq. (6)'s :math:`\sum J_H^T F_H` for the ``"force"`` form (the ``paper`` law's term of eq. 12),
        without the identity rows its equality carries; other forms as :meth:`Task.joint_space_motion`."""
        if self.form != "force" or rows_overridden(self, ProximityTask):
            return super().joint_space_motion(state)
        self.check_state(state)
        return self.force_form.joint_motion(self.active_pairs(state), state.nv)


class Visibility(ProximityTask):
    """Task 3 for the lines of sight: keep every virtual link clear of obstacles
    (and of the robot's own links). Arguments as :class:`ProximityTask`."""

    def __init__(self, chain: Chain, name: str = "visibility", **options) -> None:
        super().__init__(chain, "line_of_sight", name=name, **options)


class ObstacleAvoidance(ProximityTask):
    """Task 3 for the robot's links: keep them clear of obstacles.
    Arguments as :class:`ProximityTask`."""

    def __init__(self, chain: Chain, name: str = "obstacle_avoidance", **options) -> None:
        super().__init__(chain, "robot", name=name, **options)
