"""An initial gyroscope bias: given (deg/s), or from the first still stretch ("still")."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import coahrs
from coahrs import sim
from coahrs.gyro_bias import still_gyr_bias
from coahrs.metrics import attitude_errors
from profiles import examples

RATE = 100.0


def _still_then_moving(seed, bias_dps, still_s=3.0):
    traj = sim.with_rest(sim.random_rotation(30.0, RATE, frame="ENU", seed=seed, max_rate_dps=90.0), before_s=still_s)
    return sim.simulate(traj, seed=seed, sensor=sim.SensorModel(gyr_bias_rps=np.deg2rad(bias_dps)))


def _true_bias(m):
    b = np.asarray(m.gyr_bias, dtype=float)
    return b[0] if b.ndim > 1 else b


@examples(10)
@given(seed=st.integers(0, 2 ** 16), bias_dps=st.floats(0.5, 4.5), still_s=st.floats(1.5, 5.0))
def test_a_still_start_gives_the_bias_and_the_first_seconds_right(seed, bias_dps, still_s):
    m = _still_then_moving(seed, bias_dps, still_s)
    b = still_gyr_bias(m.gyr, m.acc, rate_hz=RATE)
    # the mean of the noise over the stretch: MTi white noise 0.5 deg/s per sample, >= 100 samples
    assert np.degrees(np.max(np.abs(b - _true_bias(m)))) < 0.25
    first = slice(int(still_s * RATE), int((still_s + 10.0) * RATE))
    err = {}
    for start in (None, "still"):
        est = coahrs.estimate(m.gyr, m.acc, m.mag, rate_hz=RATE, frame="ENU", initial_gyr_bias_dps=start,
                              full_output=True)
        err[start] = np.degrees(np.sqrt(np.mean(attitude_errors(est.quat, m.quat).total[first] ** 2)))
        if start == "still":
            assert np.degrees(np.max(np.abs(est.gyr_bias[0] - _true_bias(m)))) < 0.3
    # The defaults find the rest 1.5 s in and learn the bias from it too, so where the still start
    # is longer both are right, within the observer's own spread; the still start keeps those
    # first 1.5 s from drifting (the heading's error then taught the defaults up to 0.2 °/s of
    # wrong bias in motion: 2.2° over those 10 s, 0.17° from "still"). Measured over 110 draws
    # and this test's examples: "still" at most 0.58°, at most 0.23° worse than the defaults.
    assert err["still"] < 1.0 and err["still"] < err[None] + 0.3


def test_a_given_bias_is_the_start_and_reset_goes_back_to_it():
    obs = coahrs.Observer(RATE, frame="ENU", initial_gyr_bias_dps=[1.0, -2.0, 0.5])
    np.testing.assert_array_equal(obs.gyr_bias, np.deg2rad([1.0, -2.0, 0.5]))
    m = _still_then_moving(1, 1.0)
    obs.process(m.gyr, m.acc, m.mag)
    assert not np.array_equal(obs.gyr_bias, np.deg2rad([1.0, -2.0, 0.5]))   # it goes on learning
    obs.reset()
    np.testing.assert_array_equal(obs.gyr_bias, np.deg2rad([1.0, -2.0, 0.5]))
    # estimate and the offline variant start from it too
    for variant in ("extended", "offline"):
        est = coahrs.estimate(m.gyr[:1], m.acc[:1], None, rate_hz=RATE, variant=variant,
                              initial_gyr_bias_dps=[1.0, -2.0, 0.5], full_output=True)
        assert np.all(np.isfinite(est.gyr_bias))
    a = coahrs.estimate(m.gyr, m.acc, m.mag, rate_hz=RATE, initial_gyr_bias_dps=np.degrees(_true_bias(m)))
    b = coahrs.Observer(RATE, initial_gyr_bias_dps=np.degrees(_true_bias(m))).process(m.gyr, m.acc, m.mag)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("kwargs, words", [
    ({"initial_gyr_bias_dps": [1.0, 2.0]}, ["initial_gyr_bias_dps must be 3 finite numbers"]),
    ({"initial_gyr_bias_dps": [1.0, np.nan, 0.0]}, ["initial_gyr_bias_dps must be 3 finite numbers"]),
    ({"initial_gyr_bias_dps": "warm"}, ["initial_gyr_bias_dps must be 3 numbers (deg/s), 'still' or None", "'warm'"]),
    ({"initial_gyr_bias_dps": [9.0, 0.0, 0.0]}, ["exceeds bias_max_dps=5", "raise bias_max_dps"]),
    ({"initial_gyr_bias_dps": [1.0, 0.0, 0.0], "variant": "paper"}, ["belongs to the extended", "variant='paper'"]),
    ({"initial_gyr_bias_dps": "still", "variant": "paper"}, ["belongs to the extended"]),
])
def test_a_bad_initial_bias_is_a_value_error_naming_it(kwargs, words):
    m = _still_then_moving(2, 1.0)
    with pytest.raises(ValueError) as exc:
        coahrs.estimate(m.gyr, m.acc, m.mag, rate_hz=RATE, **kwargs)
    for w in words:
        assert w in str(exc.value)


def test_still_needs_a_recording_and_a_still_stretch():
    with pytest.raises(ValueError, match="a streaming Observer cannot look ahead"):
        coahrs.Observer(RATE, initial_gyr_bias_dps="still")
    traj = sim.random_rotation(20.0, RATE, frame="ENU", seed=4, max_rate_dps=90.0)   # moving from the start
    m = sim.simulate(traj, seed=4)
    with pytest.raises(ValueError, match=r"initial_gyr_bias_dps='still': no still stretch of 1 s in the first 10 s "
                                         r"\(the stillest moved .* times as much as allowed"):
        coahrs.estimate(m.gyr, m.acc, m.mag, rate_hz=RATE, initial_gyr_bias_dps="still")


@pytest.mark.parametrize("seed", range(4))
def test_a_given_bias_starts_both_bias_filters(seed):
    # Continuous rotation with a consumer gyro's 3.5 deg/s bias, given exactly: the wide prior's
    # filter (until the first rest, bias.h) starts there too, so the two agree and the given bias
    # is kept; had it started at zero, it would have differed by more than the prior's sigma at
    # once and the filter would have taken its zero over.
    d = np.random.default_rng([seed, 3]).normal(size=3)
    bias_dps = 3.5 * d / np.linalg.norm(d)
    traj = sim.random_rotation(20.0, RATE, frame="ENU", seed=seed, max_rate_dps=90.0)
    m = sim.simulate(traj, seed=seed, sensor=sim.SensorModel(gyr_bias_rps=tuple(np.deg2rad(bias_dps))))
    obs = coahrs.Observer(rate_hz=RATE, frame="ENU", initial_gyr_bias_dps=bias_dps)
    est = obs.process(m.gyr, m.acc, m.mag, full_output=True)
    err = np.degrees(np.linalg.norm(est.gyr_bias - m.gyr_bias, axis=1))
    assert err.max() < 0.5  # measured 0.03-0.06 deg/s (3.46-3.50 with the wide filter started at zero)
    assert obs.state["bias_wide"][0] == 1.0  # never contradicted
