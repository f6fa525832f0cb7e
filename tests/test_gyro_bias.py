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
    drops = np.nonzero(flag[:-1] & ~flag[1:])[0]
    # measured: set until exactly bias_forgetting_time_s after the last rest sample, then cleared
    # (108 s); set again at 122 s, where the Kalman filter's own variance in motion has come under
    # (0.2 °/s)² on every axis, its error then 0.03 °/s (with the accelerometer filter's time
    # constant fixed, coahrs_acc_filter_adapt off, the filter learned too little for that and the
    # flag stayed clear)
    assert len(drops) >= 1 and abs((drops[0] - last_rest) / RATE - forget_s) < 0.05
    assert not flag[drops[0] + 1]
    assert _worst_axis_error_dps(est, rec)[flag].max() < CONVERGED_ERROR_DPS


def test_paper_variant_never_claims_a_converged_bias():
    rec, est = _rest_then_motion(1, 8.0, 5.0, [0.5, 0.5, 0.5], variant="paper")
    assert not _converged(est).any()


# ----------------------------------------------------------------------------------------------
# A consumer gyro: 4 deg/s of bias (eight times the default prior's sigma), in continuous motion and
# from a start at rest. bias_sigma_init_dps = 2.5 is the prior for such a sensor; the defaults run
# a second filter from that wide prior until the first rest and take it over where the two differ
# by more than the narrow prior's sigma (coahrs_bias_filter_step).
# ----------------------------------------------------------------------------------------------

CONSUMER_BIAS_DPS = 4.0
CONSUMER_60S_DPS = 0.2    # |b^ - b| 60 s into continuous motion: measured 0.043-0.116 (defaults: 0.045-0.118;
                          # 0.22-0.38 before the wide prior's filter)
CONSUMER_120S_DPS = 0.15  # after 120 s: measured 0.031-0.079 (defaults: 0.031-0.083; 0.09-0.21 before)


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


@pytest.mark.parametrize("prior", ["defaults", "consumer"])
def test_a_large_bias_is_learned_in_continuous_motion(consumer_in_motion, prior):
    for runs in consumer_in_motion:
        err = runs[prior]
        assert err[int(60 * RATE)] < CONSUMER_60S_DPS
        assert err[-1] < CONSUMER_120S_DPS
        assert err.max() <= CONSUMER_BIAS_DPS * 1.05  # never worse than no estimate


def test_default_prior_takes_the_wide_prior_over_on_a_consumer_gyro(consumer_in_motion):
    # The defaults do as well as the consumer prior given by hand (within 10 % at 60 s; the
    # narrow prior alone left 2-8 times as much).
    for runs in consumer_in_motion:
        i = int(60 * RATE)
        assert runs["defaults"][i] < 1.1 * runs["consumer"][i] + 0.005


@pytest.mark.parametrize("seed", range(4))
def test_default_prior_is_kept_for_a_calibrated_gyro(seed):
    # 0.3 deg/s of bias, a minute of rotation without rest: the two filters stay within the narrow
    # prior's sigma of each other, so the narrow one (what a calibrated gyro is given) is kept, and
    # the estimate is the narrow filter's (the wide one's bias is never used).
    rec = sim.make_recording("random", 60.0, RATE, seed=seed, frame="ENU",
                             sensor=_constant_bias(_direction(seed, 0.3)))
    obs = coahrs.Observer(rate_hz=RATE, frame="ENU")
    obs.process(rec.gyr, rec.acc, rec.mag)
    state = obs.state
    assert state["bias_wide"][0] == 1.0
    assert np.linalg.norm(state["bias_wide_gyr"] - state["gyr_bias"]) <= 0.5 * DEG  # measured 0.02-0.06 deg/s
    assert np.degrees(np.linalg.norm(obs.gyr_bias - rec.gyr_bias[-1])) < 0.1  # measured 0.017-0.045


@pytest.mark.parametrize("prior", ["defaults", "consumer"])
@pytest.mark.parametrize("seed", range(3))
def test_consumer_gyro_at_rest_is_detected_relative_to_the_bias(seed, prior):
    # 3.9 deg/s of bias is above rest_gyr_th_dps (2 deg/s) on its own; the detector compares the rate
    # with the bias estimate plus its uncertainty (until the first rest the wide prior's too), so
    # the rest is found and the bias learned there.
    bias = _direction(seed, 3.9)
    rec, est = _rest_then_motion(seed, 8.0, 5.0, bias, **(CONSUMER if prior == "consumer" else {}))
    rest_end = int(8.0 * RATE) - 1
    assert est.rest[:rest_end].mean() > 0.6             # measured 0.81 either way (the narrow margin alone: 0.0-0.10)
    assert _worst_axis_error_dps(est, rec)[rest_end] < 0.1  # measured 0.01-0.04 (the narrow margin alone: up to 1.8)
    tot = np.degrees(attitude_errors(est.quat, rec.quat).total)
    assert tot[rest_end:].mean() < 1.0                  # measured 0.13-0.64


def test_a_rest_that_ends_in_a_slow_start_keeps_the_bias_from_before_it():
    # The simulator's robot: a 3-s pause, then a move that starts smoothly (cycloidal profile), whose
    # first samples pass the rest detector's tests until its low-passes see the deviation; the
    # rest's end takes back what they taught (coahrs_bias_rest_end). Measured over these 12 seeds:
    # the bias 0.5 s after the rest's end at most 0.091 °/s further from the truth than 0.6 s before
    # the end (median 0.00); without the take-back up to 0.265 (seed 9) and 0.092 (seed 5).
    worse = []
    for seed in range(12):
        traj = sim.robot_path(12.0, RATE, frame="ENU", seed=seed, pause_s=(3.0, 3.0))
        m = sim.simulate(traj, seed=seed)
        est = coahrs.estimate(m.gyr, m.acc, None, rate_hz=RATE, frame="ENU", full_output=True)
        rest = np.asarray(est.rest, dtype=bool)
        ends = np.nonzero(rest[:-1] & ~rest[1:])[0]
        assert len(ends), f"seed {seed}: the 3-s pause was not found at rest"
        k = int(ends[0]) + 1
        err = np.degrees(np.linalg.norm(est.gyr_bias - m.gyr_bias, axis=1))
        worse.append(err[k + 50] - err[k - 60])
    assert max(worse) < 0.12, np.round(worse, 3)


@pytest.mark.parametrize("variant_kw", [{}, {"bias_sigma_init_dps": 2.5}])
def test_the_first_rest_sample_does_not_overshoot_the_rate(variant_kw):
    # The rest timer completes rest_min_time to half a step, so with irregular steps the rest's
    # first sample can come dt/2 early; the running mean's gain dt / (t − rest_min_time + dt) was
    # then above 1 (4/3 for these steps: the bias 1.33 times the rate) and the bias overshot the
    # rate it averages.
    b = np.deg2rad([0.8, -0.5, 0.3])
    dt = np.full(200, 0.01)
    dt[150] = 0.008   # the sample that completes 1.5 s to half a step
    n = len(dt)
    gyr = np.tile(b, (n, 1))
    acc = np.tile([0.0, 0.0, 9.81], (n, 1))
    est = coahrs.Observer(None, frame="ENU", **variant_kw).process(gyr, acc, None, dt_s=dt, full_output=True)
    first = int(np.argmax(est.rest))
    assert est.rest[first] and first == 150
    np.testing.assert_allclose(est.gyr_bias[first], b, rtol=1e-9, atol=1e-12)
    assert np.all(np.abs(est.gyr_bias) <= np.abs(b) * (1 + 1e-9))


def test_a_consumer_gyro_learns_its_bias_at_short_pauses():
    # The robot tool path (pauses of 0.5-2 s) with a consumer gyro's bias of 3-5 °/s: the first
    # sample of a rest takes the low-passed rate in full, and a rest's end takes back only what came
    # after it. Taken back to the bias from before the rest, such a bias was never learned where
    # the rests are short (9D 6.2° in the median of 16 seeds, up to 52°). Measured over these 8
    # seeds: median 9D total after 5 s 1.26°, worst 4.2°; the bias off by 0.095 °/s in the median.
    total, bias_err = [], []
    for seed in range(8):
        rng = np.random.default_rng([seed, 99])
        d = rng.normal(size=3)
        bias = np.radians(rng.uniform(3.0, 5.0)) * d / np.linalg.norm(d)
        m = sim.simulate(sim.robot_path(60.0, RATE, frame="ENU", seed=seed), seed=seed,
                         sensor=sim.SensorModel(gyr_bias_rps=tuple(bias)))
        est = coahrs.estimate(m.gyr, m.acc, m.mag, rate_hz=RATE, frame="ENU", full_output=True)
        total.append(np.degrees(np.sqrt(np.mean(attitude_errors(est.quat, m.quat).total[500:] ** 2))))
        bias_err.append(np.median(np.degrees(np.linalg.norm(est.gyr_bias - m.gyr_bias, axis=1))[1000:]))
    assert np.median(total) < 2.0 and max(total) < 8.0, np.round(total, 2)
    assert np.median(bias_err) < 0.2, np.round(bias_err, 3)
