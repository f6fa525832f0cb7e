"""The gyro bias filter's prior, its convergence flag and a consumer-grade gyro (issue 17).

Simulated ground truth (:mod:`coahrs.sim`, MTi-class noise at 100 Hz) with a constant bias, so the
bias error is known on every sample.  Each bound carries the value measured with the defaults
(fixed seeds, 2026-12-21).
"""

from __future__ import annotations

import numpy as np
import pytest

import coahrs
from coahrs import sim
from coahrs.metrics import attitude_errors

DEG = np.pi / 180.0
RATE = 100.0
SEEDS = range(6)
CONSUMER = {"bias_sigma_init_dps": 2.5}  # the documented prior for a consumer MEMS gyro (docs/algorithm.md)


def _constant_bias(bias_dps) -> sim.SensorModel:
    return sim.SensorModel(gyr_bias_rps=tuple(np.asarray(bias_dps, dtype=float) * DEG))


def _direction(seed, norm_dps):
    v = np.random.default_rng([seed, 7]).normal(size=3)
    return v / np.linalg.norm(v) * norm_dps


def _converged(est) -> np.ndarray:
    return (est.flags & coahrs.FLAG_BIAS_CONVERGED) != 0


def _worst_axis_error_dps(est, rec) -> np.ndarray:
    return np.degrees(np.max(np.abs(est.gyr_bias - rec.gyr_bias), axis=1))


def _rest_then_motion(seed, rest_s, motion_s, bias_dps, **params):
    tr = sim.with_rest(sim.random_rotation(motion_s, RATE, frame="NED", seed=seed), before_s=rest_s)
    rec = sim.simulate(tr, sensor=_constant_bias(bias_dps), seed=[seed, 2])
    est = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=RATE, frame="NED", full_output=True, **params)
    return rec, est


# ----------------------------------------------------------------------------------------------
# FLAG_BIAS_CONVERGED: set from a detected rest on (or once the filter's variance is small), cleared
# bias_forgetting_time_s after the last rest; where it is set the bias is good to 0.2 deg/s.
# ----------------------------------------------------------------------------------------------

CONVERGED_ERROR_DPS = 0.2  # worst axis wherever the flag is set: measured 0.14 (seeds 0-7, 8 s rest)


@pytest.mark.parametrize("seed", SEEDS)
def test_bias_converged_is_raised_by_a_rest_and_holds_what_it_says(seed):
    bias = np.random.default_rng([seed, 1]).uniform(-1.0, 1.0, 3)
    rec, est = _rest_then_motion(seed, 8.0, 20.0, bias)
    flag = _converged(est)
    first_rest = int(np.argmax(est.rest))
    assert est.rest.any() and first_rest > 0
    assert not flag[:first_rest].any()     # nothing learned before the first rest
    assert flag[first_rest:].all()         # and from it on, through 20 s of motion (< 100 s forgetting)
    assert _worst_axis_error_dps(est, rec)[flag].max() < CONVERGED_ERROR_DPS


def test_bias_converged_is_cleared_once_the_rest_is_forgotten():
    forget_s = coahrs.default_params("extended")["bias_forgetting_time_s"]
    rec, est = _rest_then_motion(0, 8.0, forget_s + 40.0, [0.6, -0.8, 0.3])
    flag = _converged(est)
    last_rest = len(est.rest) - 1 - int(np.argmax(est.rest[::-1]))
    last_set = len(flag) - 1 - int(np.argmax(flag[::-1]))
    # measured: set until exactly bias_forgetting_time_s after the last rest sample, then cleared
    assert abs((last_set - last_rest) / RATE - forget_s) < 0.05
    assert not flag[-1]
    assert _worst_axis_error_dps(est, rec)[flag].max() < CONVERGED_ERROR_DPS


def test_paper_variant_never_claims_a_converged_bias():
    rec, est = _rest_then_motion(1, 8.0, 5.0, [0.5, 0.5, 0.5], variant="paper")
    assert not _converged(est).any()


# ----------------------------------------------------------------------------------------------
# A consumer gyro: 4 deg/s of bias (eight times the default prior's sigma), in continuous motion and
# from a start at rest. bias_sigma_init_dps = 2.5 is the documented setting for such a sensor.
# ----------------------------------------------------------------------------------------------

CONSUMER_BIAS_DPS = 4.0
CONSUMER_60S_DPS = 0.2    # |b^ - b| 60 s into continuous motion: measured 0.043-0.116 (defaults: 0.22-0.38)
CONSUMER_120S_DPS = 0.15  # after 120 s: measured 0.031-0.089 (defaults: 0.09-0.21)


@pytest.fixture(scope="module")
def consumer_in_motion():
    out = []
    for seed in SEEDS:
        rec = sim.make_recording("random", 120.0, RATE, seed=seed, frame="ENU",
                                 sensor=_constant_bias(_direction(seed, CONSUMER_BIAS_DPS)))
        runs = {}
        for name, kw in (("defaults", {}), ("consumer", CONSUMER)):
            est = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=RATE, frame="ENU", full_output=True, **kw)
            runs[name] = np.degrees(np.linalg.norm(est.gyr_bias - rec.gyr_bias, axis=1))
            assert not est.rest.any()  # the scenario never rests: only the motion paths learn
        out.append(runs)
    return out


def test_consumer_prior_learns_a_large_bias_in_continuous_motion(consumer_in_motion):
    for runs in consumer_in_motion:
        err = runs["consumer"]
        assert err[int(60 * RATE)] < CONSUMER_60S_DPS
        assert err[-1] < CONSUMER_120S_DPS
        assert err.max() <= CONSUMER_BIAS_DPS * 1.05  # never worse than no estimate


def test_consumer_prior_beats_the_default_prior_on_a_consumer_gyro(consumer_in_motion):
    for runs in consumer_in_motion:
        i = int(60 * RATE)
        assert runs["consumer"][i] < 0.6 * runs["defaults"][i]


@pytest.mark.parametrize("seed", range(3))
def test_consumer_gyro_at_rest_is_detected_relative_to_the_bias(seed):
    # 3.9 deg/s of bias is above rest_gyr_th_dps (2 deg/s) on its own; the detector compares the rate
    # with the bias estimate plus its uncertainty, so the rest is found and the bias learned there.
    bias = _direction(seed, 3.9)
    rec, est = _rest_then_motion(seed, 8.0, 5.0, bias, **CONSUMER)
    rest_end = int(8.0 * RATE) - 1
    assert est.rest[:rest_end].mean() > 0.6             # measured 0.81 (defaults: 0.0-0.10)
    assert _worst_axis_error_dps(est, rec)[rest_end] < 0.1  # measured 0.01-0.04 (defaults: up to 1.8)
    tot = np.degrees(attitude_errors(est.quat, rec.quat).total)
    assert tot[rest_end:].mean() < 1.0                  # measured 0.13-0.64
