r"""The target's estimate from its measurements: position, velocity, and a prediction when it is unseen."""

from __future__ import annotations

import numpy as np

from vlink.exceptions import SolverError
from vlink.validation import as_float


class TargetEstimator:
    r"""Estimates the target's position and velocity from measured positions.

    Velocity by finite differences of successive measured positions, through a
    first-order low-pass filter of time constant ``tau``; an innovation gate rejects
    outliers: a measurement farther than ``gate`` [m] from the prediction is refused
    (after ``max_rejections`` refusals in a row the estimator accepts the measurement
    and restarts, so a target that really jumped is followed).

    Args:
        tau: Filter time constant [s] (0: raw finite differences).
        gate: Innovation gate [m] (``inf``: no gating).
        max_rejections: Consecutive rejections before a restart.
    """

    def __init__(self, tau: float = 0.1, gate: float = np.inf, max_rejections: int = 5) -> None:
        self.tau = as_float("tau", tau, nonnegative=True)
        self.gate = float(gate) if gate == np.inf else as_float("gate", gate, positive=True)
        self.max_rejections = int(max_rejections)
        self.position: np.ndarray | None = None
        self.velocity: np.ndarray | None = None
        self.t_last = 0.0
        self._rejections = 0

    @property
    def ready(self) -> bool:
        """True once a measurement has been accepted."""
        return self.position is not None

    def predict(self, t: float) -> np.ndarray:
        """Position extrapolated to ``t`` [s].

        Raises:
            SolverError: no measurement has been accepted yet (check :attr:`ready`).
        """
        if self.position is None or self.velocity is None:
            raise SolverError("the target estimator has no measurement yet; check TargetEstimator.ready first")
        return self.position + self.velocity * (t - self.t_last)

    def update(self, t: float, measured: np.ndarray) -> bool:
        """Feed a measured position at ``t``; returns False if the gate rejected it."""
        if self.position is None or self.velocity is None:
            self.position, self.velocity, self.t_last = measured.copy(), np.zeros_like(measured), t
            return True
        elapsed = t - self.t_last
        if elapsed <= 0.0:
            return True
        if np.linalg.norm(measured - self.predict(t)) > self.gate and self._rejections < self.max_rejections:
            self._rejections += 1
            return False
        restart = self._rejections >= self.max_rejections
        self._rejections = 0
        raw = (measured - self.position) / elapsed
        alpha = 1.0 if self.tau == 0.0 else elapsed / (self.tau + elapsed)
        self.velocity = np.zeros_like(measured) if restart else self.velocity + alpha * (raw - self.velocity)
        self.position, self.t_last = measured.copy(), t
        return True
