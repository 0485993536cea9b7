r"""Fault injection for the simulator: a camera that drops, bursts and lies, and
obstacles that appear in the middle of a run.

:class:`SensorFaults` is the ``faults`` hook of :class:`vlink.Simulation`: called
on every measurement as ``faults(k, t, link_index, measurement) -> measurement``, it

- drops a measurement with ``dropout_probability`` (status ``"dropout"``);
- starts a burst of ``burst_length`` dropped measurements with
  ``burst_probability`` per step (status ``"dropout"``, fault ``"burst"``);
- turns a measurement into an outlier with ``outlier_probability``: Gaussian errors
  of standard deviations ``outlier_magnitude`` (range [m] first, then the angles
  [rad], like the sensor's noise) are added, and the result is clipped to the field
  of view and the depth range, because a real camera reports nothing outside its
  image and its range.

Each changed measurement carries its fault in :attr:`vlink.Measurement.fault`; the
loop logs it (``fault``, ``sensor_status``). The draws are seeded and their number
per call is fixed, so the sequence of faults does not depend on what the camera saw:
two runs with the same seed meet the same faults.

:class:`AppearingDistances` holds one :class:`vlink.DistanceQuery` per set of
present obstacles and answers with the one of the current time: an obstacle with an
``appear_time`` is absent, for the camera and the controller alike, before it.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from vlink.exceptions import InvalidInput
from vlink.model.virtual_link import Chain
from vlink.sim.camera import DROPOUT, Measurement
from vlink.validation import as_float, as_vector

# Kinds of injected faults, as the log's ``fault`` column names them (with the
# world's events "jump" and "appear" that the loop adds).
SENSOR_FAULTS = ("dropout", "burst", "outlier")
WORLD_EVENTS = ("jump", "appear")
FAULT_KINDS = SENSOR_FAULTS + WORLD_EVENTS


def _probability(name: str, value: Any) -> float:
    number = as_float(name, value)
    if not 0.0 <= number <= 1.0:
        raise InvalidInput(name, value, "a probability in [0, 1]")
    return number


class SensorFaults:
    r"""Seeded dropouts, bursts and outliers of a chain's cameras.

    Args:
        chain: The extended chain (the links' limits clip outliers).
        dropout_probability: Probability that one measurement is lost.
        burst_probability: Probability per step and link that a burst starts.
        burst_length: Measurements lost in a burst (>= 1).
        outlier_probability: Probability that a measurement is an outlier.
        outlier_magnitude: Standard deviations of an outlier's error, range [m]
            first, then the angles [rad]; default ``0.5`` m and ``0.2`` rad.
        seed: Seed of the fault draws.

    Raises:
        InvalidInput: a probability outside [0, 1], a burst length below 1, a
            magnitude of the wrong length or negative, NaN anywhere.
    """

    def __init__(
        self,
        chain: Chain,
        dropout_probability: float = 0.0,
        burst_probability: float = 0.0,
        burst_length: int = 10,
        outlier_probability: float = 0.0,
        outlier_magnitude: Any = None,
        seed: int = 0,
    ) -> None:
        if not isinstance(chain, Chain):
            raise InvalidInput("chain", type(chain).__name__, "a vlink.Chain")
        self.chain = chain
        self.dropout_probability = _probability("dropout_probability", dropout_probability)
        self.burst_probability = _probability("burst_probability", burst_probability)
        self.outlier_probability = _probability("outlier_probability", outlier_probability)
        if isinstance(burst_length, bool) or not isinstance(burst_length, (int, np.integer)) or burst_length < 1:
            raise InvalidInput("burst_length", burst_length, "an integer >= 1 [steps]")
        self.burst_length = int(burst_length)
        self._magnitudes = []
        for link in chain.links:
            if outlier_magnitude is None:
                sigma = np.array([0.5] + [0.2] * (link.dim - 1))
            else:
                sigma = as_vector("outlier_magnitude", outlier_magnitude, link.dim)
                if np.any(sigma < 0.0):
                    raise InvalidInput("outlier_magnitude", list(outlier_magnitude), "standard deviations >= 0")
            # Given as (range, angles...); stored in the pseudo-joints' order (angles..., range).
            self._magnitudes.append(np.concatenate([sigma[1:], sigma[:1]]))
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise InvalidInput("seed", seed, "an integer")
        self._rng = np.random.default_rng(int(seed))
        self._burst_left = [0] * len(chain.links)
        self.counts = {kind: 0 for kind in SENSOR_FAULTS}

    @classmethod
    def from_config(cls, chain: Chain, config: Any, seed: int = 0) -> SensorFaults:
        """From a scenario's ``[sensor.faults]`` (:class:`vlink.scenario.config.FaultsConfig`)."""
        return cls(
            chain,
            dropout_probability=config.dropout_probability,
            burst_probability=config.burst_probability,
            burst_length=config.burst_length,
            outlier_probability=config.outlier_probability,
            outlier_magnitude=config.outlier_magnitude,
            seed=seed,
        )

    @property
    def active(self) -> bool:
        """True when any fault can happen."""
        return max(self.dropout_probability, self.burst_probability, self.outlier_probability) > 0.0

    def __call__(self, k: int, t: float, link_index: int, measurement: Measurement) -> Measurement:
        """The measurement as the faulty camera delivers it (the ``faults`` hook)."""
        link = self.chain.links[link_index]
        # Always the same draws per call: the faults do not depend on what was seen.
        u_burst, u_drop, u_outlier = self._rng.random(3)
        error = self._magnitudes[link_index] * self._rng.standard_normal(link.dim)
        if self._burst_left[link_index] > 0:
            self._burst_left[link_index] -= 1
            return self._dropped(measurement, "burst")
        if u_burst < self.burst_probability:
            self._burst_left[link_index] = self.burst_length - 1
            return self._dropped(measurement, "burst")
        if u_drop < self.dropout_probability:
            return self._dropped(measurement, "dropout")
        if u_outlier < self.outlier_probability and measurement.values is not None:
            self.counts["outlier"] += 1
            values = np.clip(measurement.values + error, link.lower, link.upper)
            return replace(measurement, values=values, fault="outlier")
        return measurement

    def _dropped(self, measurement: Measurement, kind: str) -> Measurement:
        self.counts[kind] += 1
        if measurement.values is None:  # nothing to lose: keep why it was missing
            return replace(measurement, fault=kind)
        return replace(measurement, values=None, status=DROPOUT, fault=kind)
