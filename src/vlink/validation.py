"""Input checks shared by every module: arrays of the right shape, finite, positive."""

from __future__ import annotations

import math

from collections.abc import Sequence
from typing import Any

import numpy as np

from vlink.exceptions import InvalidInput

_FLOAT = np.dtype(float)
_FEW = 32  # up to this length, a vector's finiteness is tested on its floats (numpy's call costs more)


def as_vector(name: str, value: Any, size: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite float vector, of length ``size`` if given.

    Raises:
        InvalidInput: not convertible, wrong length, or holding NaN/inf.
    """
    if (type(value) is np.ndarray and value.dtype == _FLOAT and value.ndim == 1
            and (size is None or value.shape[0] == size)
            and all_finite(value)):
        return value.copy()  # a float vector as asked, the common case (a few floats test faster in Python)
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidInput(name, value, "a sequence of numbers", str(error)) from None
    if array.ndim == 0:
        array = array.reshape(1)
    if array.ndim != 1:
        raise InvalidInput(name, value, f"a 1-D vector{'' if size is None else f' of length {size}'}")
    if size is not None and array.shape[0] != size:
        raise InvalidInput(name, value, f"a vector of length {size}", f"got length {array.shape[0]}")
    if not np.isfinite(array).all():  # the method: np.all's dispatch costs more than the test
        raise InvalidInput(name, value, "finite numbers (no NaN or inf)")
    return array.copy()


def all_finite(array: np.ndarray) -> bool:
    """Whether every entry of the float ``array`` is finite (a short one tested on its floats: numpy's call costs more).

    A short one's sum first: a NaN or an infinity makes it NaN or infinite (``total - total`` not 0);
    finite entries make it finite unless it overflows, and then each entry is tested."""
    if array.size > _FEW:
        return bool(np.isfinite(array).all())
    values = array.tolist() if array.ndim == 1 else array.ravel().tolist()
    total = sum(values)
    return total - total == 0.0 or all(map(math.isfinite, values))


def as_matrix(name: str, value: Any, cols: int | None = None, rows: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array with the given column/row count."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidInput(name, value, "a 2-D array of numbers", str(error)) from None
    if array.ndim == 1 and cols is not None and array.shape[0] == cols:
        array = array.reshape(1, cols)
    if array.ndim != 2:
        raise InvalidInput(name, f"array of shape {array.shape}", "a 2-D array")
    if cols is not None and array.shape[1] != cols:
        raise InvalidInput(name, f"array of shape {array.shape}", f"{cols} columns")
    if rows is not None and array.shape[0] != rows:
        raise InvalidInput(name, f"array of shape {array.shape}", f"{rows} rows")
    if not np.all(np.isfinite(array)):
        raise InvalidInput(name, f"array of shape {array.shape} with NaN/inf", "finite numbers")
    return array.copy()


def as_float(name: str, value: Any, *, positive: bool = False, nonnegative: bool = False, unit: str = "") -> float:
    """Return ``value`` as a finite float, optionally > 0 or >= 0 (``unit`` shown in the error)."""
    if type(value) is float and math.isfinite(value) and (value > 0.0 or not positive) \
            and (value >= 0.0 or not nonnegative):
        return value  # the common case of every step's time and period, first (no suffix, no conversion)
    suffix = f" [{unit}]" if unit else ""
    if isinstance(value, bool):
        raise InvalidInput(name, value, "a number" + suffix)
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):  # OverflowError: an int beyond any float
        raise InvalidInput(name, value, "a number" + suffix) from None
    if not math.isfinite(number):
        raise InvalidInput(name, value, "a finite number" + suffix)
    if positive and number <= 0.0:
        raise InvalidInput(name, value, "a number > 0" + suffix)
    if nonnegative and number < 0.0:
        raise InvalidInput(name, value, "a number >= 0" + suffix)
    return number


def as_interval(name: str, value: Sequence[float], *, positive: bool = False) -> tuple[float, float]:
    """Return a finite ``(low, high)`` pair with ``low < high`` (and ``low >= 0`` if positive)."""
    pair = as_vector(name, value, 2)
    low, high = float(pair[0]), float(pair[1])
    if not low < high:
        raise InvalidInput(name, tuple(value), "an interval (low, high) with low < high")
    if positive and low < 0.0:
        raise InvalidInput(name, tuple(value), "an interval with low >= 0")
    return low, high


def one_of(name: str, value: Any, allowed: Sequence[str]) -> str:
    """Return ``value`` if it is one of ``allowed`` (strings), else raise."""
    if not isinstance(value, str) or value not in allowed:
        raise InvalidInput(name, value, "one of " + ", ".join(repr(a) for a in allowed))
    return value


# Largest image a rendered camera renders [px]: (width, height). Bigger costs seconds a
# frame on a software renderer and is never needed for a blob detector.
MAX_IMAGE_SIZE = (1920, 1080)


def as_count(name: str, value: Any, minimum: int = 1) -> int:
    """``value`` as an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InvalidInput(name, value, f"an integer >= {minimum}")
    return int(value)


def as_colour(name: str, value: Any) -> np.ndarray:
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


def as_image_size(name: str, value: Any) -> tuple[int, int]:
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
