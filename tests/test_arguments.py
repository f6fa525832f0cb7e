"""coahrs.arguments: the one check of numeric keyword arguments that every layer uses."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from profiles import examples

import coahrs
import coahrs.sim
from coahrs.arguments import non_negative, positive
from coahrs.io import read_recording


@given(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6)))
@examples(300)
def test_positive_takes_exactly_the_finite_numbers_above_zero(v):
    if math.isfinite(v) and v > 0:
        assert positive("rate_hz", v) == float(v)
    else:
        with pytest.raises(ValueError, match=r"^rate_hz must be a positive number, got rate_hz="):
            positive("rate_hz", v)
    if math.isfinite(v) and v >= 0:
        assert non_negative("ramp_s", v) == float(v)
    else:
        with pytest.raises(ValueError, match=r"^ramp_s must be a finite number >= 0, got ramp_s="):
            non_negative("ramp_s", v)


@pytest.mark.parametrize("value", [True, np.bool_(True), "100", None, [100.0], "fast"])
def test_not_a_number_is_named_with_its_value(value):
    with pytest.raises(ValueError, match=r"rate_hz must be a positive number, got rate_hz="):
        positive("rate_hz", value)


@pytest.mark.parametrize("call", [
    lambda: coahrs.estimate(np.zeros((5, 3)), np.tile([0, 0, 9.81], (5, 1)), rate_hz=-5.0),
    lambda: coahrs.Observer(rate_hz=0.0),
    lambda: coahrs.sim.time_axis(1.0, float("nan")),
    lambda: read_recording("unused.csv", rate_hz="x"),
])
def test_the_layers_say_it_alike(call):
    with pytest.raises(ValueError, match=r"^rate_hz must be a positive number, got rate_hz="):
        call()
