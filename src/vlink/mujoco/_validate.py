"""Input checks of :mod:`vlink.mujoco`: each raises :class:`vlink.InvalidInput` naming the
argument, the value and what is allowed (vlink's own helpers are private to it)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from vlink import InvalidInput

# Largest image a RenderedCamera renders [px]: (width, height). Bigger costs seconds a
# frame on a software renderer and is never needed for a blob detector.
MAX_IMAGE_SIZE = (1920, 1080)


def positive(name: str, value: Any, unit: str) -> float:
    """``value`` as a finite float > 0."""
    if isinstance(value, bool):
        raise InvalidInput(name, value, f"a number > 0 [{unit}]")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(name, value, f"a number > 0 [{unit}]") from None
    if not math.isfinite(number) or number <= 0.0:
        raise InvalidInput(name, value, f"a finite number > 0 [{unit}]")
    return number


def nonnegative(name: str, value: Any, unit: str) -> float:
    """``value`` as a finite float >= 0."""
    if isinstance(value, bool):
        raise InvalidInput(name, value, f"a number >= 0 [{unit}]")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(name, value, f"a number >= 0 [{unit}]") from None
    if not math.isfinite(number) or number < 0.0:
        raise InvalidInput(name, value, f"a finite number >= 0 [{unit}]")
    return number


def count(name: str, value: Any, minimum: int = 1) -> int:
    """``value`` as an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InvalidInput(name, value, f"an integer >= {minimum}")
    return int(value)


def colour(name: str, value: Any) -> np.ndarray:
    """``value`` as an RGB colour: 3 floats in [0, 1]."""
    allowed = "an RGB colour: 3 numbers in [0, 1]"
    if isinstance(value, (str, bytes)):
        raise InvalidInput(name, value, allowed)
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(name, value, allowed) from None
    if array.shape != (3,) or not np.all(np.isfinite(array)) or np.any(array < 0.0) or np.any(array > 1.0):
        raise InvalidInput(name, value, allowed)
    return array.copy()


def vector(name: str, value: Any, size: int, unit: str) -> np.ndarray:
    """``value`` as a finite float vector of length ``size``."""
    allowed = f"{size} finite numbers [{unit}]"
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(name, value, allowed) from None
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise InvalidInput(name, value if array.size < 50 else f"array of shape {array.shape}", allowed)
    return array.copy()


def image_size(name: str, value: Any) -> tuple[int, int]:
    """``value`` as an image size (width, height) [px], each > 0 and at most :data:`MAX_IMAGE_SIZE`."""
    allowed = f"(width, height) [px], integers in [1, {MAX_IMAGE_SIZE[0]}] x [1, {MAX_IMAGE_SIZE[1]}]"
    try:
        width, height = value
    except (TypeError, ValueError):
        raise InvalidInput(name, value, allowed) from None
    for number in (width, height):
        if isinstance(number, bool) or not isinstance(number, (int, np.integer)):
            raise InvalidInput(name, value, allowed)
    if not (1 <= width <= MAX_IMAGE_SIZE[0] and 1 <= height <= MAX_IMAGE_SIZE[1]):
        raise InvalidInput(name, value, allowed)
    return int(width), int(height)
