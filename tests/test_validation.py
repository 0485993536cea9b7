"""vlink.validation: the input checks every module shares (a clear, typed error naming the value)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import vlink
from vlink.validation import as_float


@pytest.mark.parametrize("value", [0.0, -2.5, 1e300, np.float64(0.25), 3, np.int64(-4), "1.5"])
def test_as_float_gives_the_number_as_a_python_float(value):
    number = as_float("t", value)
    assert type(number) is float and number == float(value)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, np.float64("nan"), True, None, "one", [1.0],
                                   10 ** 400])
def test_as_float_refuses_what_is_not_one_finite_number_naming_it(value):
    with pytest.raises(vlink.InvalidInput, match="speed"):
        as_float("speed", value)


def test_as_float_s_sign_options_hold_for_plain_floats_too():
    with pytest.raises(vlink.InvalidInput, match="> 0"):
        as_float("dt", 0.0, positive=True)
    with pytest.raises(vlink.InvalidInput, match=">= 0"):
        as_float("margin", -1.0, nonnegative=True)
    assert as_float("margin", 0.0, nonnegative=True) == 0.0
    with pytest.raises(vlink.InvalidInput, match=r"\[s\]"):
        as_float("dt", math.nan, unit="s")


@pytest.mark.parametrize("length", [3, 40])  # each side of the length where the test of finiteness changes hands
def test_as_vector_gives_a_copy_and_refuses_a_non_finite_entry_naming_it(length):
    from vlink.validation import as_vector

    value = np.linspace(0.0, 1.0, length)
    vector = as_vector("velocity", value, length)
    np.testing.assert_array_equal(vector, value)
    assert vector is not value and not np.shares_memory(vector, value)
    for bad in (math.nan, math.inf):
        broken = value.copy()
        broken[-1] = bad
        with pytest.raises(vlink.InvalidInput, match=r"(?s)velocity.*finite"):
            as_vector("velocity", broken, length)
    with pytest.raises(vlink.InvalidInput, match=f"length {length + 1}"):
        as_vector("velocity", value, length + 1)


@pytest.mark.parametrize("shape", [(3,), (40,), (2, 3), (7, 7)])
def test_all_finite_finds_one_nan_or_inf_anywhere(shape):
    from vlink.validation import all_finite

    array = np.ones(shape)
    assert all_finite(array)
    for bad in (math.nan, math.inf, -math.inf):
        for index in (0, array.size - 1):
            broken = array.copy()
            broken.flat[index] = bad
            assert not all_finite(broken)
    assert all_finite(np.zeros(0))
    # Finite entries whose sum overflows (a short array is tested by its sum first), and +inf with -inf.
    assert all_finite(np.full(shape, 1.7e308))
    opposite = np.ones(shape)
    opposite.flat[0], opposite.flat[-1] = math.inf, -math.inf
    assert not all_finite(opposite)
