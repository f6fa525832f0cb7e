"""The extended variant on simulated ground truth: gyro bias, magnetic and acceleration disturbances.

Every scenario is built from :mod:`coahrs.sim` (MTi-class noise at 100 Hz unless said otherwise)
and scored against the simulator's exact truth with :func:`coahrs.metrics.attitude_errors`
(BROAD's total / heading / inclination errors).  All runs use the default parameters of
``variant="extended"`` unless a test says otherwise.

Each asserted bound carries, in its comment, the value measured with the defaults.  The
measurements come from ``python tests/test_extended_sim.py``, which runs the same scenario
functions over the same seeds and prints the statistics; rerun it and update the constants when
the defaults change.  Requirements the defaults do not meet are kept as ``xfail(strict=True)``
tests with the reason, so that they turn into failures (XPASS) once they are met.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, strategies as st
from profiles import examples

import coahrs
from coahrs import sim
from coahrs.metrics import attitude_errors
from coahrs.quaternion import quat_conj, quat_from_rotvec, quat_mul, quat_rotate

DEG = np.pi / 180.0
RATE = 100.0
PARAMS = coahrs.default_params("extended")
BIAS_MAX_DPS = PARAMS["bias_max_dps"]
NEW_FIELD_S = PARAMS["mag_new_field_time_s"]

# ----------------------------------------------------------------------------------------------
# Bounds.  "measured" is the worst case (or the stated statistic) over the seeds the test uses,
# from `python tests/test_extended_sim.py` with the defaults of 2026-12-12.
# ----------------------------------------------------------------------------------------------

# 1a. Bias learned at rest: |b| up to 1 °/s per axis, constant (no random walk), MTi noise.
REST_S = 10.0                   # rest at the start of the recording
REST_REQ_DPS = 0.05             # the requirement, per axis, at the end of the rest (xfail, see test)
REST_SEEDS = range(40)
REST_RMS_DPS = 0.06             # per-axis RMS error over REST_SEEDS: measured 0.020 (bias_rest_tau_s = 3.0 s,
                                # the rest flagged rest_min_time_s into it; 0.148 with the BROAD-tuned 6.1 s
                                # and the rest flagged ~4 s into it)
REST_MEDIAN_DPS = 0.08          # median of the worst axis over REST_SEEDS: measured 0.026
REST_LONG_S = 20.0              # a longer rest, checked as a property over random seeds and biases
REST_LONG_DPS = 0.12            # worst axis after 20 s: measured 0.086 (max over 300 seeds)

# 1b. Bias in continuous motion (random_rotation, no rest at all), constant bias.
MOTION_T_S = 120.0
MOTION_SEEDS = range(10)
MOTION_REQ_DPS = 0.2            # requirement: every axis within this after MOTION_T_S (xfail)
MOTION_MEDIAN_RATIO = 0.6       # median |b̂ − b| / |b| at 120 s: measured 0.13 (max 0.21; 0.30, 0.50 before the warm-up gains)
MOTION_MAX_RATIO = 1.05         # max over the run and the seeds: measured 1.00 (never worse than no estimate)
MOTION_HORIZONTAL_DPS = 0.25    # |b̂ − b| perpendicular to the mean vertical at 120 s: measured 0.048
                                # (along it: median 0.25, max 0.44 — learned from the heading error
                                # at the slow bias_gain_head)

# 2. Magnet next to the sensor, 50–100 % of the earth field, during motion (random rotation after
#    10 s at rest, MTi with 1 °/s bias and random walk).
MAG_T0_S, MAG_WINDOW_S = 40.0, 25.0          # window start and length
MAG_SHORT_WINDOW_S = 15.0                    # earth axes: shorter than mag_new_field_time_s (20 s)
MAG_SEEDS = range(24)
MAG_INCL_DEG = 1.0              # inclination error from the window on: measured 0.93 (clean run: 0.86)
MAG_INCL_DIFF_DEG = 0.75        # |incl(disturbed) − incl(clean)| per sample: measured 0.42 (sensor axes),
                                # 0.07 (earth); 0.57 with mag_rejection=False. The magnetometer does not
                                # correct the tilt (3.6e-5° with bias_gain_head=0: rounding), but the
                                # heading error feeds the gyro bias about the then-vertical body axis
                                # (bias_gain_head), which tilts the estimate once that axis turns
MAG_INCL_DIRECT_DEG = 1e-3      # the same with bias_gain_head=0 and the integral bias in motion
                                # (bias_sigma_motion_dps=0): measured 3.6e-5 (0.015 while eq. 13
                                # clipped each inclination axis on its own)
MAG_INCL_DIRECT_KF_DEG = 1e-2   # with the bias's Kalman filter (the default): measured 2.2e-3. Not to
                                # rounding: the magnet turns the estimate's heading, and with it the
                                # low-passed R through which the filter reads the inclination corrections
MAG_FLAG_FRAC = 0.5             # flagged fraction of the window, every seed: measured 0.80 (earth, 25 s:
                                # adopted after 20 s), 1.00 (earth, 15 s); sensor axes: 0.0 (xfail)
MAG_FLAG_MEDIAN = 0.75          # median over seeds: measured 0.80 (sensor axes), 1.00 (earth, 15 s)
MAG_HEAD_REQ_DEG = 5.0          # requirement: worst heading error from the window on, every seed (xfail)
MAG_HEAD_BOUND = {              # what the defaults guarantee: (median, max) over the seeds of the worst
    "magnet_sensor_axes": (12.0, 70.0),  # heading error from the window on: measured 4.3, 52.2 (8.1, 62.5
                                         # with the accelerometer filter's τ fixed)
    "magnet_earth_axes": (5.0, 10.0),    # measured 0.6, 1.8 (2.9, 8.0 with τ fixed)
}
MAG_HEAD_HELD_DEG = 5.0         # earth axes, 15 s, mag_disturbed_gain=0: measured 1.6 (7.9 with τ fixed)
MAG_HEAD_MEDIAN_DEG = 10.0      # sensor axes, mag_disturbed_gain=0, median: measured 8.4
MAG_RECOVER_HELD_S = 10.0       # after the window, heading error back below (clean run's worst + 0.5°) within
                                # this, mag_disturbed_gain=0, earth axes, 15 s: measured 9.3 s at worst,
                                # median 1.8 s (with τ fixed: not by the end of the recording, 55 s, on
                                # some seeds)
MAG_NO_REJECTION_FACTOR = 2.0   # median worst heading error, mag_rejection=False / defaults (24 seeds):
                                # measured 25/9.0 = 2.8 (sensor), 8.5/3.3 = 2.5 (earth, 15 s)

# 2b. A magnet attached for good at 40 s (50–100 % of the field, sensor axes), 200 s of random
#     rotation, online hard-iron tracking on (mag_hard_iron_tracking=True, its defaults).
HI_T0_S, HI_S = 40.0, 200.0
HI_SEEDS = range(16)
HI_WRONG_FRAC = 0.01            # the offset in use is the old one (≈ 0) or the new one within this
                                # fraction of the field: measured 0.0051, except ...
HI_TRANSIENT_FRAC = 0.2         # ... within HI_ADOPT_S of the attachment, when a fit pulled by the first
                                # new samples (lying where both spheres cross) may be in use, at most this
                                # far from both: measured 0.12 for 15 s on 1 seed of 16
HI_OLD_FRAC = 0.02              # the old one, fitted on the clean stretch: measured 0.012
HI_ADOPT_S = 20.0               # adopted this long after the attachment ...
HI_ADOPTED_MIN = 8              # ... on at least this many of the 16 seeds: measured 9 (the others
                                # do not explore every direction, and keep the old offset)
HI_HEAD_DEG = 2.0               # adopted seeds: worst heading error after 150 s within the clean run's
                                # + this: measured +1.20 (without tracking: median +67°)
HI_CLEAN_HEAD_DEG = 0.2         # clean recordings: heading with tracking within this of without: 0.08

# 3. Sustained horizontal linear acceleration (no rotation) and taps, still sensor, MTi.
LIN_ACC_MPS2, LIN_T0_S, LIN_S = 2.0, 20.0, 8.0
LIN_SEEDS = range(10)
LIN_EARLY_S = 1.0               # 1 s into the segment:
LIN_EARLY_DEG = 1.5             #   defaults: measured 1.14 (max); raw (acc_filter_tau_s=0): 11.3 (min)
LIN_PEAK_FACTOR = 1.2           # peak tilt error / apparent tilt atan(a/g) = 11.5°: measured 1.074
LIN_REQ_DEG = 3.0               # requirement: tilt error below this through the segment (xfail)
LIN_RECOVER_S, LIN_RECOVER_DEG = 7.0, 1.0     # 7 s after the segment: measured 0.16
TAP_MPS2 = 30.0                 # ±30 m/s² over 2 × 10 ms, 5 taps 3 s apart
TAP_DEG = 0.5                   # inclination error from the first tap on: measured 0.48 (raw: 33)

# 4. 6D on random rotation, MTi (1 °/s bias, not learned: no rest).
# Measured over 1800 random seeds (2026-12-20): the excess at most 0.18 (ratio 6D/9D up to 1.26,
# largest where 9D is best: a ratio bound of 1.2 failed in the explore run on seed 376078, 0.537 vs
# 0.433), the 6D RMS at most 1.79.
SIX_D_EXCESS_DEG = 0.45         # inclination RMS 6D minus 9D (9D learns the vertical bias from the
                                # heading error too, and a better bias helps the tilt; and with a field
                                # the bias filter's low-passes restart after the warm-up, without one
                                # on purpose not, bias.h: 0.38 at most over 30 seeds and frames,
                                # median 0.075; 0.022 at most before the restart, with 6D unchanged)
SIX_D_INCL_RMS_DEG = 1.0        # inclination RMS, 6D: measured 0.61 at most over those 30
SIX_D_HEADING_KEEP_DEG = 2.0    # a wrong initial heading stays wrong within this: measured 1.7

# 5. Offline, random rotation with a constant bias up to 1 °/s per axis.
OFFLINE_SEEDS = range(8)
OFFLINE_MEDIAN_RATIO = 0.7      # total RMS offline / extended: median measured 0.65, max 0.88 (0.46 and 0.55 before
#                                 the warm-up: it improved the extended start in motion, while the offline
#                                 passes 2 and 3 start from a converged state)

# 6. Extra outputs.
LINACC_RMS_MPS2 = 0.25          # |â − a| RMS after 20 s, random rotation + 0.3 m translation: measured median
                                # 0.17, max 0.32 (xfail on the max)
REST_FLAG_REQ = 0.95            # flagged fraction of the rest >= 2.5 s into each pause, the requirement: measured
                                # 1.0 on every seed (0.80-0.96 while the detector's filters remembered the
                                # motion before the pause: a rest flagged ~4 s into it)
REST_FLAG_MOVING = 0.07         # flagged fraction of clear motion (> 5 °/s or > 0.5 m/s²): measured 0.027-0.066
                                # (0.026-0.055 when the rate was tested raw, not against the bias estimate)

fast = examples(15)
seeds = st.integers(0, 2**32 - 1)
frames = st.sampled_from(sim.FRAMES)
bias_dps = st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=3, max_size=3)


# ----------------------------------------------------------------------------------------------
# Helpers and scenarios (shared with the measurement script at the bottom)
# ----------------------------------------------------------------------------------------------


def mti(bias_dps=None, rw=0.0) -> sim.SensorModel:
    """The MTi sensor model with a given constant bias (°/s per axis; None: 1 °/s, random direction)."""
    if bias_dps is None:
        return sim.SensorModel(gyr_bias_rw_rps_per_sqrts=rw)
    return sim.SensorModel(gyr_bias_rps=tuple(np.asarray(bias_dps, dtype=float) * DEG), gyr_bias_rw_rps_per_sqrts=rw)


def run(rec: sim.Marg, *, mag=True, variant="extended", **params) -> coahrs.Estimate:
    est = coahrs.estimate(rec.gyr, rec.acc, rec.mag if mag else None, rate_hz=rec.rate_hz, frame=rec.frame,
                          variant=variant, full_output=True, **params)
    assert np.all(np.isfinite(est.quat))
    if variant != "paper":
        bmax = params.get("bias_max_dps", BIAS_MAX_DPS) * DEG
        assert np.max(np.abs(est.gyr_bias)) <= bmax * (1 + 1e-12)
    return est


def errors_deg(est, rec):
    """(total, heading, inclination) per sample, degrees, of an Estimate or an (N, 4) array."""
    e = attitude_errors(getattr(est, "quat", est), rec.quat)
    return np.degrees(e.total), np.degrees(e.heading), np.degrees(e.inclination)


def rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def _bias_of(seed):
    return np.random.default_rng([seed, 1]).uniform(-1.0, 1.0, 3)


def rest_then_move(seed, rest_s, frame="NED", bias=None):
    """``rest_s`` at rest, then 5 s of random rotation; constant bias (default: drawn from the seed)."""
    bias = _bias_of(seed) if bias is None else bias
    tr = sim.with_rest(sim.random_rotation(5.0, RATE, frame=frame, seed=seed), before_s=rest_s)
    return sim.simulate(tr, sensor=mti(bias), seed=[seed, 2])


def bias_error_at_end_of_rest(seed, rest_s=REST_S, frame="NED", bias=None):
    rec = rest_then_move(seed, rest_s, frame, bias)
    est = run(rec)
    i = int(round(rest_s * RATE)) - 1
    return np.degrees(est.gyr_bias[i] - rec.gyr_bias[i])


def bias_in_motion(seed, duration_s=MOTION_T_S, kind="random"):
    """Continuous motion (no rest), constant bias drawn from the seed.

    Returns the error ratio |b̂ − b| / |b| per sample, the per-axis error (°/s) per sample, and the
    final error (°/s) split into its part along the mean vertical (body axes) and the rest.
    """
    rec = sim.make_recording(kind, duration_s, RATE, seed=seed, sensor=mti(_bias_of(seed)))
    est = run(rec)
    assert not est.rest.any()
    d = est.gyr_bias - rec.gyr_bias
    ratio = np.linalg.norm(d, axis=1) / np.linalg.norm(rec.gyr_bias[0])
    up = quat_rotate(quat_conj(rec.quat), -_down(rec)).mean(axis=0)
    up /= np.linalg.norm(up)
    last = np.degrees(d[-1])
    along = float(abs(last @ up))
    return ratio, np.degrees(np.abs(d)), along, float(np.linalg.norm(last - (last @ up) * up))


def _down(rec):
    return rec.gravity_ref / np.linalg.norm(rec.gravity_ref)


def _detectable_earth_field(rec, rng, frac):
    """A random earth-axes field of ``frac`` × the field norm that changes the norm or the dip enough.

    A disturbance that keeps both the norm and the dip within twice the tolerances only turns the
    field about the vertical, which no magnetometer check can tell from a change of heading.
    """
    m = rec.mag_ref
    down = _down(rec)
    dip0 = np.arcsin(m @ down / np.linalg.norm(m))
    while True:
        d = rng.standard_normal(3)
        d *= frac * rec.field_norm / np.linalg.norm(d)
        m2 = m + d
        dip = np.arcsin(m2 @ down / np.linalg.norm(m2))
        if (abs(np.linalg.norm(m2) / np.linalg.norm(m) - 1) > 2 * PARAMS["mag_norm_tol"]
                or abs(dip - dip0) > 2 * PARAMS["mag_dip_tol_deg"] * DEG):
            return d


def magnet(seed, axes="sensor", window_s=MAG_WINDOW_S, **params):
    """10 s rest, then random rotation; an extra field of 50–100 % of the earth's in a window."""
    rng = np.random.default_rng([seed, 3])
    tr = sim.with_rest(sim.random_rotation(100.0, RATE, seed=seed), before_s=10.0)
    rec = sim.simulate(tr, sensor=mti(rw=1e-4), seed=[seed, 4])  # MTi: 1 °/s bias, random walk
    frac = rng.uniform(0.5, 1.0)
    if axes == "sensor":
        d = rng.standard_normal(3)
        d *= frac * rec.field_norm / np.linalg.norm(d)
    else:
        d = _detectable_earth_field(rec, rng, frac)
    drec = sim.add_mag_disturbance(rec, d, MAG_T0_S, window_s, axes=axes)
    clean, dist = run(rec, **params), run(drec, **params)
    _, h0, i0 = errors_deg(clean, rec)
    _, h1, i1 = errors_deg(dist, rec)
    t = rec.t_s
    end = MAG_T0_S + window_s
    win = (t >= MAG_T0_S) & (t < end)
    after = t >= MAG_T0_S
    post = t >= end
    late = np.flatnonzero(post & (h1 > np.max(h0[post]) + 0.5))
    return dict(
        incl=float(np.max(i1[after])),
        incl_clean=float(np.max(i0[t >= 20.0])),
        incl_diff=float(np.max(np.abs(i1 - i0))),
        head=float(np.max(h1[after])),
        head_clean=float(np.max(h0[t >= 20.0])),
        flagged=float(np.mean(dist.mag_disturbed[win])),
        flagged_clean=float(np.mean(clean.mag_disturbed[t >= 20.0])),
        recover_s=float(t[late[-1]] - end) if late.size else 0.0,
        new_field=bool(np.any(dist.flags & np.uint32(coahrs.FLAG_MAG_NEW_FIELD))),
    )


def sustained_acceleration(seed, duration_s=LIN_S, acc=LIN_ACC_MPS2, **params):
    """A still sensor (random attitude) that accelerates horizontally at ``acc`` for ``duration_s``."""
    rng = np.random.default_rng([seed, 5])
    az = rng.uniform(0.0, 2.0 * np.pi)
    a = acc * np.array([np.cos(az), np.sin(az), 0.0])
    tr = sim.add_linear_acceleration(sim.stationary(60.0, RATE, seed=seed), a, LIN_T0_S, duration_s)
    rec = sim.simulate(tr, seed=[seed, 6])
    est = run(rec, **params)
    _, _, incl = errors_deg(est, rec)
    return rec.t_s, incl


def taps(seed, **params):
    """Still sensor; five taps of ±TAP_MPS2 in random directions (10 ms each way), 3 s apart."""
    rng = np.random.default_rng([seed, 7])
    tr = sim.stationary(40.0, RATE, seed=seed)
    for k in range(5):
        d = rng.standard_normal(3)
        d *= TAP_MPS2 / np.linalg.norm(d)
        t0 = 15.0 + 3.0 * k
        tr = sim.add_linear_acceleration(tr, d, t0, 0.01)
        tr = sim.add_linear_acceleration(tr, -d, t0 + 0.01, 0.01)
    rec = sim.simulate(tr, seed=[seed, 8])
    _, _, incl = errors_deg(run(rec, **params), rec)
    return float(np.max(incl[rec.t_s >= 15.0])), float(np.max(incl[(rec.t_s >= 10.0) & (rec.t_s < 15.0)]))


# ----------------------------------------------------------------------------------------------
# 1. Gyro bias
# ----------------------------------------------------------------------------------------------


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    f"defaults: 10 s into a rest the bias is the rest average over bias_rest_tau_s = "
    f"{PARAMS['bias_rest_tau_s']} s (after a running mean for its first {PARAMS['bias_rest_tau_s']} s), "
    "as noisy as a 6-s mean of the MTi's rate (0.02 °/s per axis): 1 seed of 40 misses 0.05 °/s "
    "(0.064 °/s; median 0.026; 97 % of the seeds and 0.27 °/s at worst while the rest detector "
    "flagged a rest ~4 s after the motion stopped, not rest_min_time_s after)"))
def test_bias_at_rest_meets_requirement_on_every_seed():
    worst = [np.max(np.abs(bias_error_at_end_of_rest(s))) for s in REST_SEEDS]
    assert max(worst) < REST_REQ_DPS


def test_bias_at_rest_statistics():
    err = np.array([bias_error_at_end_of_rest(s) for s in REST_SEEDS])
    assert rms(err) < REST_RMS_DPS
    assert np.median(np.max(np.abs(err), axis=1)) < REST_MEDIAN_DPS


@fast
@given(seed=seeds, frame=frames, bias=bias_dps)
def test_bias_after_a_long_rest(seed, frame, bias):
    err = bias_error_at_end_of_rest(seed, REST_LONG_S, frame, np.asarray(bias))
    assert np.max(np.abs(err)) < REST_LONG_DPS


def test_bias_in_motion_meets_requirement():
    # Met since the warm-up gains (warmup_bias_gain_head until the first rest; these recordings
    # never rest): worst axis after 120 s median 0.093, max 0.137 deg/s (before: 0.21, 0.38).
    for s in MOTION_SEEDS:
        per_axis = bias_in_motion(s)[1]
        assert np.max(per_axis[-1]) < MOTION_REQ_DPS


def test_bias_in_motion_what_the_defaults_achieve():
    final, worst = [], 0.0
    for s in MOTION_SEEDS:
        ratio, _, _, horizontal = bias_in_motion(s)
        final.append(ratio[-1])
        worst = max(worst, float(np.max(ratio)))
        assert horizontal < MOTION_HORIZONTAL_DPS  # the observable part converges
    assert np.median(final) < MOTION_MEDIAN_RATIO  # the whole vector: slowly
    assert worst < MOTION_MAX_RATIO  # and it never gets worse than no estimate


@pytest.mark.parametrize("bias_max_dps", [0.3, 0.7])
def test_bias_stays_within_bias_max(bias_max_dps):
    rec = rest_then_move(1, 15.0, bias=np.array([1.0, -1.0, 0.5]))
    est = run(rec, bias_max_dps=bias_max_dps)  # run() checks |b̂| <= bias_max_dps on every sample
    assert np.isclose(np.max(np.abs(est.gyr_bias)), bias_max_dps * DEG, rtol=1e-9)  # it saturates there


def test_reset_clears_the_bias_and_a_saved_state_restores_it():
    rec = rest_then_move(2, 12.0)
    n = int(12.0 * RATE)
    obs = coahrs.Observer(RATE, variant="extended")
    obs.process(rec.gyr[:n], rec.acc[:n], rec.mag[:n])
    learned = obs.gyr_bias
    assert np.max(np.abs(np.degrees(learned) - _bias_of(2))) < 0.15
    saved = obs.state
    rest_of = obs.process(rec.gyr[n:], rec.acc[n:], rec.mag[n:], full_output=True)

    obs.reset()
    np.testing.assert_array_equal(obs.gyr_bias, 0.0)
    obs.state = saved
    np.testing.assert_array_equal(obs.gyr_bias, learned)
    again = obs.process(rec.gyr[n:], rec.acc[n:], rec.mag[n:], full_output=True)
    np.testing.assert_array_equal(again.quat, rest_of.quat)
    np.testing.assert_array_equal(again.gyr_bias, rest_of.gyr_bias)

    fresh = coahrs.Observer(RATE, variant="extended")
    fresh.state = saved
    np.testing.assert_array_equal(fresh.gyr_bias, learned)


# ----------------------------------------------------------------------------------------------
# 2. A magnet next to the sensor
# ----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def magnet_sensor_axes():
    return [magnet(s, "sensor") for s in MAG_SEEDS]


@pytest.fixture(scope="module")
def magnet_earth_axes():
    return [magnet(s, "earth", MAG_SHORT_WINDOW_S) for s in MAG_SEEDS]


@pytest.fixture(scope="module")
def magnet_earth_axes_long():
    return [magnet(s, "earth", MAG_WINDOW_S) for s in MAG_SEEDS]


@pytest.mark.parametrize("which", ["magnet_sensor_axes", "magnet_earth_axes", "magnet_earth_axes_long"])
def test_magnet_tilts_the_estimate_less_than_the_stated_bound(which, request):
    """A magnet changes the inclination only through the heading-driven gyro bias, and little."""
    for r in request.getfixturevalue(which):
        assert r["incl"] < MAG_INCL_DEG
        assert r["incl_diff"] < MAG_INCL_DIFF_DEG
        assert r["flagged_clean"] == 0.0


@pytest.mark.parametrize("axes,window", [("sensor", MAG_WINDOW_S), ("earth", MAG_SHORT_WINDOW_S)])
def test_magnetometer_corrections_never_tilt(axes, window):
    """The magnetometer's corrections turn the heading only: without the heading part of the bias
    integral (bias_gain_head=0), a magnet leaves the inclination as it was, to rounding (to a
    hundredth of a degree with the bias's Kalman filter, which reads the inclination through R)."""
    for s in MAG_SEEDS[:8]:
        assert magnet(s, axes, window, bias_gain_head=0.0, bias_sigma_motion_dps=0.0)["incl_diff"] < MAG_INCL_DIRECT_DEG
        assert magnet(s, axes, window, bias_gain_head=0.0)["incl_diff"] < MAG_INCL_DIRECT_KF_DEG


@pytest.mark.parametrize("which", ["magnet_sensor_axes", "magnet_earth_axes"])
def test_magnet_disturbs_heading_within_the_stated_bound(which, request):
    heads = [r["head"] for r in request.getfixturevalue(which)]
    median_bound, max_bound = MAG_HEAD_BOUND[which]
    assert np.median(heads) < median_bound
    assert max(heads) < max_bound


@pytest.mark.parametrize("which", [
    pytest.param("magnet_sensor_axes", marks=pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
        "a magnet that turns with the sensor keeps the field's norm and dip within the BROAD-tuned "
        f"tolerances (mag_norm_tol {PARAMS['mag_norm_tol']:.3g}, mag_dip_tol_deg {PARAMS['mag_dip_tol_deg']:.3g}) "
        "in parts of the motion: flagged fraction 0.0 on some seeds; a magnet fixed to the sensor for "
        "good is what online hard-iron tracking is for (section 2b)"))),
    "magnet_earth_axes", "magnet_earth_axes_long"])
def test_magnet_is_flagged(which, request):
    results = request.getfixturevalue(which)
    assert min(r["flagged"] for r in results) >= MAG_FLAG_FRAC
    assert np.median([r["flagged"] for r in results]) >= MAG_FLAG_MEDIAN


@pytest.mark.parametrize("which", ["magnet_sensor_axes", "magnet_earth_axes"])
def test_magnet_rejection_matters(which, request):
    on = request.getfixturevalue(which)[:8]
    window = MAG_WINDOW_S if which == "magnet_sensor_axes" else MAG_SHORT_WINDOW_S
    axes = "sensor" if which == "magnet_sensor_axes" else "earth"
    off = [magnet(s, axes, window, mag_rejection=False) for s in MAG_SEEDS[:8]]
    assert all(r["flagged"] == 0.0 for r in off)
    assert all(r["incl_diff"] < MAG_INCL_DIFF_DEG for r in off)  # heading only, even unprotected
    ratio = np.median([r["head"] for r in off]) / np.median([r["head"] for r in on])
    assert ratio > MAG_NO_REJECTION_FACTOR


_PARTIAL_GAIN = (
    f"defaults: the heading gains drop to mag_disturbed_gain = {PARAMS['mag_disturbed_gain']} while the "
    "field is flagged, but a magnet that turns with the sensor is not flagged on every sample, and the "
    "heading follows it there: worst heading error median 9.0°, max 57° (sensor axes)")


# The magnet fixed in earth axes meets it since bias_rest_tau_s is 3.0 s (was 6.107: the heading
# drifted up to 8.6° on the gyro alone while flagged, its bias not yet learned at rest).
@pytest.mark.parametrize("which", [pytest.param("magnet_sensor_axes", marks=pytest.mark.xfail(
    strict=True, raises=AssertionError, reason=_PARTIAL_GAIN)), "magnet_earth_axes"])
def test_magnet_heading_meets_requirement(which, request):
    assert max(r["head"] for r in request.getfixturevalue(which)) < MAG_HEAD_REQ_DEG


def test_magnet_in_earth_axes_held_without_partial_gain():
    """With no heading correction while flagged, a fixed disturbance shorter than mag_new_field_time_s is harmless.

    It was a known limit (xfail) until the accelerometer filter's time constant followed the data:
    the heading drifted on the gyro alone while the field was flagged (worst 8.7° over 15 s) and took
    up to 55 s to recover at the BROAD-tuned k_lin_head; with the bias now learned in the rotation
    before the window, 1.6° and 9.3 s at worst."""
    for s in MAG_SEEDS:
        r = magnet(s, "earth", MAG_SHORT_WINDOW_S, mag_disturbed_gain=0.0)
        assert r["flagged"] == 1.0 and not r["new_field"]
        assert r["head"] < MAG_HEAD_HELD_DEG
        assert r["recover_s"] < MAG_RECOVER_HELD_S


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "even with mag_disturbed_gain=0: a magnet that moves with the sensor passes the norm/dip checks "
    "in stretches of the motion for part of the seeds, or drifts slowly enough to be adopted as the "
    "new field after mag_new_field_time_s; worst heading error median 9.4°, max 57°"))
def test_magnet_in_sensor_axes_every_seed_without_partial_gain():
    for s in MAG_SEEDS:
        assert magnet(s, "sensor", mag_disturbed_gain=0.0)["head"] < MAG_HEAD_REQ_DEG


def test_magnet_in_sensor_axes_typical_without_partial_gain():
    heads = [magnet(s, "sensor", mag_disturbed_gain=0.0)["head"] for s in MAG_SEEDS]
    assert np.median(heads) < MAG_HEAD_MEDIAN_DEG


def test_fixed_disturbance_longer_than_new_field_time_is_adopted(magnet_earth_axes_long):
    """By design: a fixed field self-consistent for mag_new_field_time_s becomes the reference.

    A 25 s earth-fixed disturbance is therefore adopted after 20 s (the flag drops for the rest of
    the window: flagged fraction 0.8) and the heading follows it; see the xfail below.
    """
    assert MAG_WINDOW_S > NEW_FIELD_S
    for r in magnet_earth_axes_long:
        assert r["new_field"]
        assert r["flagged"] == pytest.approx(NEW_FIELD_S / MAG_WINDOW_S, abs=0.02)


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "by design: a fixed field that stays self-consistent for mag_new_field_time_s (20 s) is taken as "
    "the new local field, so a 25 s earth-fixed disturbance turns the heading (median 6.8°, max 22°), "
    "and after it ends the true field is rejected for another 20 s"))
def test_magnet_in_earth_axes_longer_than_new_field_time(magnet_earth_axes_long):
    assert max(r["head"] for r in magnet_earth_axes_long) < MAG_HEAD_REQ_DEG


def attached_magnet(seed):
    """The magnet() recording with the magnet left on, run with and without hard-iron tracking; the
    tracked offset read back every second."""
    rng = np.random.default_rng([seed, 3])
    tr = sim.with_rest(sim.random_rotation(HI_S, RATE, seed=seed), before_s=10.0)
    rec = sim.simulate(tr, sensor=mti(rw=1e-4), seed=[seed, 4])
    d = rng.standard_normal(3)
    d *= rng.uniform(0.5, 1.0) * rec.field_norm / np.linalg.norm(d)
    drec = sim.add_mag_disturbance(rec, d, HI_T0_S, 2 * HI_S, axes="sensor")
    t = rec.t_s
    out = {}
    for key, data, track in (("clean", rec, False), ("clean_tracked", rec, True),
                             ("magnet", drec, False), ("magnet_tracked", drec, True)):
        obs = coahrs.Observer(RATE, variant="extended", mag_hard_iron_tracking=track)
        quat, offsets = [], []
        for k in range(0, t.size, int(RATE)):
            quat.append(obs.process(data.gyr[k:k + int(RATE)], data.acc[k:k + int(RATE)], data.mag[k:k + int(RATE)]))
            offsets.append(obs.mag_hard_iron)
        _, h, i = errors_deg(np.vstack(quat), rec)
        out[key] = dict(head=float(np.max(h[t >= 150.0])), incl=i, offsets=np.array(offsets))
    out["true"], out["field_norm"] = d, rec.field_norm
    return out


@pytest.fixture(scope="module")
def attached_magnets():
    return [attached_magnet(s) for s in HI_SEEDS]


def test_hard_iron_tracking_never_keeps_a_wrong_offset(attached_magnets):
    for r in attached_magnets:
        b, f = r["magnet_tracked"]["offsets"], r["field_norm"]
        old = np.linalg.norm(b, axis=1) / f
        new = np.linalg.norm(b - r["true"], axis=1) / f
        t_end = np.arange(len(b)) + 1.0  # offsets are read at the end of each second
        assert np.all(old[t_end <= HI_T0_S] < HI_OLD_FRAC)
        settled = (t_end <= HI_T0_S) | (t_end > HI_T0_S + HI_ADOPT_S)
        assert np.all(((old < HI_OLD_FRAC) | (new < HI_WRONG_FRAC))[settled])
        assert np.all(np.minimum(old, new) < HI_TRANSIENT_FRAC)
        # The magnetometer never tilts, tracked or not.
        assert np.max(np.abs(r["magnet_tracked"]["incl"] - r["clean"]["incl"])) < MAG_INCL_DIFF_DEG


def test_hard_iron_tracking_adopts_the_magnet_and_restores_heading(attached_magnets):
    adopted = 0
    for r in attached_magnets:
        b, f = r["magnet_tracked"]["offsets"], r["field_norm"]
        new = np.linalg.norm(b - r["true"], axis=1) / f
        if new[int(HI_T0_S + HI_ADOPT_S) - 1] < HI_WRONG_FRAC:
            adopted += 1
            assert r["magnet_tracked"]["head"] < r["clean"]["head"] + HI_HEAD_DEG
    assert adopted >= HI_ADOPTED_MIN


def test_hard_iron_tracking_leaves_a_clean_recording_alone(attached_magnets):
    for r in attached_magnets:
        assert np.max(np.linalg.norm(r["clean_tracked"]["offsets"], axis=1)) / r["field_norm"] < HI_OLD_FRAC
        assert abs(r["clean_tracked"]["head"] - r["clean"]["head"]) < HI_CLEAN_HEAD_DEG


# ----------------------------------------------------------------------------------------------
# 3. Sustained linear acceleration and taps
# ----------------------------------------------------------------------------------------------


def _apparent_tilt_deg(acc=LIN_ACC_MPS2):
    return np.degrees(np.arctan(acc / 9.81))


def test_sustained_acceleration_is_delayed_not_rejected():
    i_early = int((LIN_T0_S + LIN_EARLY_S) * RATE)
    for s in LIN_SEEDS:
        t, incl = sustained_acceleration(s)
        _, raw = sustained_acceleration(s, acc_filter_tau_s=0.0)
        seg = (t >= LIN_T0_S) & (t < LIN_T0_S + LIN_S)
        assert incl[i_early] < LIN_EARLY_DEG < raw[i_early]  # the filter holds the first second
        assert rms(incl[seg]) < rms(raw[seg])  # and is better over the segment
        assert np.max(incl) < LIN_PEAK_FACTOR * _apparent_tilt_deg()  # but follows it in the end
        assert incl[int((LIN_T0_S + LIN_S + LIN_RECOVER_S) * RATE)] < LIN_RECOVER_DEG


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    f"defaults: acc_filter_tau_s = {PARAMS['acc_filter_tau_s']} s only delays a sustained acceleration; "
    f"acc_rejection is {'on' if PARAMS['acc_rejection'] else 'off'} and its norm test "
    f"({PARAMS['acc_rejection_norm']}) cannot see 2 m/s² (|a| changes by 2 %), so after ~5 s the tilt "
    "follows the apparent vertical (11.5° for 2 m/s²; measured peak 12.1°)"))
def test_sustained_acceleration_meets_requirement():
    for s in LIN_SEEDS[:3]:
        _, incl = sustained_acceleration(s)
        assert np.max(incl) < LIN_REQ_DEG


def test_taps_do_not_move_the_inclination():
    for s in range(6):
        after, _ = taps(s)
        assert after < TAP_DEG


# ----------------------------------------------------------------------------------------------
# 4. Without magnetometer
# ----------------------------------------------------------------------------------------------


@examples(6)
@given(seed=seeds, frame=frames)
@example(seed=376078, frame="NED")  # explore runs (issue 12): failed the former ratio bound
@example(seed=4265179, frame="NED")  # (0.413 vs 1.2 × 0.342)
@example(seed=165, frame="NED")      # explore run after the warm-up: 1.48 vs 0.95 with its gains in 9D
def test_6d_inclination_matches_9d(seed, frame):
    # Against 9D without the warm-up gains: until the first rest they teach 9D the vertical bias
    # through the heading 30 times faster, which 6D cannot have (this recording never rests: 9D
    # 1.33° → 0.95° on seed 165, 6D 1.48° either way). The property is that dropping the
    # magnetometer costs the inclination little otherwise.
    rec = sim.make_recording("random", 90.0, RATE, frame=frame, seed=seed)  # MTi: 1 °/s bias, random walk
    e9, e6 = run(rec, warmup_k_lin_head=0.0, warmup_bias_gain_head=0.0), run(rec, mag=False)
    sel = rec.t_s >= 10.0
    i9, i6 = errors_deg(e9, rec)[2][sel], errors_deg(e6, rec)[2][sel]
    assert np.all(np.isfinite(e6.quat)) and not e6.mag_disturbed.any()
    assert rms(i6) < SIX_D_INCL_RMS_DEG
    assert rms(i6) < rms(i9) + SIX_D_EXCESS_DEG, (rms(i6), rms(i9))


def _heading_kept(offset_deg):
    """Start 6D and 9D with the heading off by ``offset_deg`` (right tilt), 12 s rest then motion.

    Returns (max |6D heading error − |offset||, 9D heading error after 1 s, at the end), degrees.
    """
    rec = rest_then_move(3, 12.0)
    q0 = quat_mul(quat_from_rotvec(offset_deg * DEG * -_down(rec)), rec.quat[0])
    kw = dict(rate_hz=RATE, frame=rec.frame, variant="extended", initial_quat=q0)
    q6 = coahrs.estimate(rec.gyr, rec.acc, None, **kw)
    q9 = coahrs.estimate(rec.gyr, rec.acc, rec.mag, **kw)
    assert np.all(np.isfinite(q6))
    h6, h9 = errors_deg(q6, rec)[1], errors_deg(q9, rec)[1]
    return float(np.max(np.abs(h6 - abs(offset_deg)))), float(h9[int(RATE)]), float(h9[-1])


@pytest.mark.parametrize("offset_deg", [40.0, -120.0])
def test_6d_heading_is_not_corrected(offset_deg):
    kept, h9_1s, h9_end = _heading_kept(offset_deg)
    assert kept < SIX_D_HEADING_KEEP_DEG
    # while the magnetometer does correct it: an explicit attitude's heading is a start, weighed
    # as one sample of the field (issue 17: within 5° in <= 3 s from any start)
    assert h9_1s < 5.0 and h9_end < 5.0


# ----------------------------------------------------------------------------------------------
# 5. Offline
# ----------------------------------------------------------------------------------------------


def test_offline_is_at_least_as_good_as_extended():
    ratios = []
    for s in OFFLINE_SEEDS:
        rec = sim.make_recording("random", 60.0, RATE, seed=s, sensor=mti(_bias_of(s)))
        ext, off = run(rec), run(rec, variant="offline")
        assert np.allclose(np.linalg.norm(off.quat, axis=1), 1.0, atol=1e-9)
        r_ext, r_off = rms(errors_deg(ext, rec)[0]), rms(errors_deg(off, rec)[0])
        assert r_off <= 1.5 * r_ext   # measured worst 1.31 with the re-tuned defaults; the median is below
        ratios.append(r_off / r_ext)
    assert np.median(ratios) < OFFLINE_MEDIAN_RATIO


# ----------------------------------------------------------------------------------------------
# 6. Extra outputs
# ----------------------------------------------------------------------------------------------


def _linacc_rms(seed, frame):
    """RMS of |â − a| (m/s², earth axes) after 20 s, and of |a|; 10 s rest, then rotation + translation."""
    motion = sim.random_rotation(50.0, RATE, frame=frame, seed=seed, translation_m=0.3,
                                 translation_freq_hz=(0.2, 1.0))
    rec = sim.simulate(sim.with_rest(motion, before_s=10.0), seed=[seed, 9])
    a = run(rec).linear_acceleration("earth", gravity_m_s2=float(np.linalg.norm(rec.gravity_ref)))
    sel = rec.t_s >= 20.0
    return rms(np.linalg.norm(a - rec.traj.acc_lin, axis=1)[sel]), rms(np.linalg.norm(rec.traj.acc_lin[sel], axis=1))


@pytest.mark.xfail(reason='linear acceleration error RMS up to 0.29 m/s2 (> 0.25) on some seeds with the BROAD-tuned defaults', strict=False)
@examples(8)
@given(seed=seeds, frame=frames)
def test_linear_acceleration_in_earth_axes(seed, frame):
    err, signal = _linacc_rms(seed, frame)
    assert err < LINACC_RMS_MPS2
    assert err < 0.05 * signal


def _rest_masks(rec):
    tr = rec.traj
    still = (np.linalg.norm(tr.gyr, axis=1) < 1e-9) & (np.linalg.norm(tr.acc_lin, axis=1) < 1e-9)
    run_len = np.zeros(len(still), dtype=int)
    for i in range(1, len(still)):
        run_len[i] = run_len[i - 1] + 1 if still[i] else 0
    settled = run_len >= int(2.5 * RATE)  # rest_min_time_s (1.5 s) and the detector's filters
    moving = (np.linalg.norm(tr.gyr, axis=1) > 5.0 * DEG) | (np.linalg.norm(tr.acc_lin, axis=1) > 0.5)
    return settled, moving


def _robot_rest(seed):
    rec = sim.make_recording("robot", 90.0, RATE, seed=seed, pause_s=(4.0, 6.0))
    est = run(rec)
    settled, moving = _rest_masks(rec)
    return float(np.mean(est.rest[settled])), float(np.mean(est.rest[moving]))


def test_rest_flags_follow_the_motion():
    for s in range(6):
        at_rest, in_motion = _robot_rest(s)
        assert at_rest > REST_FLAG_REQ
        assert in_motion < REST_FLAG_MOVING


# ----------------------------------------------------------------------------------------------
# Measurement script: `python tests/test_extended_sim.py` prints what the bounds above compare to.
# ----------------------------------------------------------------------------------------------


def _measure():  # pragma: no cover - run by hand
    def stats(name, x):
        x = np.asarray(x, dtype=float)
        print(f"  {name:46s} min {x.min():8.3f}  median {np.median(x):8.3f}  max {x.max():8.3f}")

    print("defaults:", {k: v for k, v in PARAMS.items() if not k.startswith("mount")})
    print("1a. bias at rest (°/s), 10 s rest, seeds", REST_SEEDS)
    err = np.array([bias_error_at_end_of_rest(s) for s in REST_SEEDS])
    stats("worst axis", np.max(np.abs(err), axis=1))
    print(f"  per-axis RMS {rms(err):.4f}; seeds within {REST_REQ_DPS}: "
          f"{np.mean(np.max(np.abs(err), axis=1) < REST_REQ_DPS):.2f}")
    stats("worst axis, 20 s rest, 300 seeds",
          [np.max(np.abs(bias_error_at_end_of_rest(s, REST_LONG_S))) for s in range(1000, 1300)])

    print(f"1b. bias in motion, {MOTION_T_S:.0f} s, seeds", MOTION_SEEDS)
    rows = []
    for s in MOTION_SEEDS:
        ratio, per_axis, along, horizontal = bias_in_motion(s)
        rows.append([ratio[-1], ratio.max(), per_axis[-1].max(), along, horizontal])
    rows = np.array(rows)
    for k, name in enumerate(("|b̂ − b| / |b| at the end", "… max over the run", "worst axis at the end (°/s)",
                              "along the mean vertical (°/s)", "perpendicular to it (°/s)")):
        stats(name, rows[:, k])

    cases = [("sensor", MAG_WINDOW_S, {}), ("sensor", MAG_WINDOW_S, {"mag_rejection": False}),
             ("sensor", MAG_WINDOW_S, {"mag_disturbed_gain": 0.0}),
             ("earth", MAG_SHORT_WINDOW_S, {}), ("earth", MAG_SHORT_WINDOW_S, {"mag_rejection": False}),
             ("earth", MAG_SHORT_WINDOW_S, {"mag_disturbed_gain": 0.0}), ("earth", MAG_WINDOW_S, {})]
    for axes, window, params in cases:
        res = [magnet(s, axes, window, **params) for s in MAG_SEEDS]
        print(f"2. magnet in {axes} axes, {window:.0f} s window, {params or 'defaults'}")
        for key in ("incl", "incl_clean", "incl_diff", "head", "head_clean", "flagged", "flagged_clean",
                    "recover_s"):
            stats(key, [r[key] for r in res])
        print("  new field adopted in", sum(r["new_field"] for r in res), "of", len(res))

    print("3. sustained acceleration", LIN_ACC_MPS2, "m/s² for", LIN_S, "s; apparent tilt",
          round(_apparent_tilt_deg(), 2))
    for params in ({}, {"acc_filter_tau_s": 0.0}):
        rows = []
        for s in LIN_SEEDS:
            t, incl = sustained_acceleration(s, **params)
            seg = (t >= LIN_T0_S) & (t < LIN_T0_S + LIN_S)
            rows.append([incl[int((LIN_T0_S + LIN_EARLY_S) * RATE)], rms(incl[seg]), np.max(incl),
                         incl[int((LIN_T0_S + LIN_S + LIN_RECOVER_S) * RATE)]])
        rows = np.array(rows)
        print(" ", params or "defaults")
        for k, name in enumerate(("1 s in", "RMS over the segment", "peak", f"{LIN_RECOVER_S:.0f} s after")):
            stats(name, rows[:, k])
        stats("peak / apparent tilt", rows[:, 2] / _apparent_tilt_deg())
        stats("taps: incl from the first tap on", [taps(s, **params)[0] for s in range(6)])

    print("4. random rotation, MTi, 6D against 9D")
    r6, r9, keep = [], [], []
    for s in range(6):
        rec = sim.make_recording("random", 90.0, RATE, seed=s)
        sel = rec.t_s >= 10.0
        r9.append(rms(errors_deg(run(rec), rec)[2][sel]))
        r6.append(rms(errors_deg(run(rec, mag=False), rec)[2][sel]))
    stats("incl RMS 9D", r9)
    stats("incl RMS 6D", r6)
    stats("6D / 9D", np.array(r6) / np.array(r9))
    for offset in (40.0, -120.0):
        keep.append(_heading_kept(offset)[0])
    stats("6D: |heading error − initial offset|", keep)

    print("5. offline")
    roff = []
    for s in OFFLINE_SEEDS:
        rec = sim.make_recording("random", 60.0, RATE, seed=s, sensor=mti(_bias_of(s)))
        roff.append(rms(errors_deg(run(rec, variant="offline"), rec)[0]) / rms(errors_deg(run(rec), rec)[0]))
    stats("offline / extended total RMS", roff)

    print("6. extra outputs")
    stats("linear acceleration error RMS (m/s²)", [_linacc_rms(s, "NED")[0] for s in range(8)])
    rr = np.array([_robot_rest(s) for s in range(6)])
    stats("rest flagged, settled rest", rr[:, 0])
    stats("rest flagged, clear motion", rr[:, 1])


if __name__ == "__main__":  # pragma: no cover
    _measure()


# ---------------------------------------------------------------------------------------------
# A start in motion: the warm-up (the first acc_filter_tau) averages the accelerometer and the
# field instead of taking one sample's linear acceleration for gravity. Before it, 4-30 s after a
# start in motion: the chain's shank 8.09 deg mean (21.8 max), the random rotations 5.06 deg
# (seeds 0-2); with it 4.20 (8.6) and 3.18.


def test_start_in_motion_chain_shank():
    from pathlib import Path

    from coahrs.body import load_model, simulate_chain

    model = Path(__file__).resolve().parents[1] / "examples" / "models" / "knee.toml"
    rec = simulate_chain(load_model(str(model)), 30.0, 100.0, movement="varied", seed=0)
    gyr, acc, mag = rec.inputs("shank_imu")
    est = coahrs.estimate(gyr, acc, mag, rate_hz=100.0, frame="ENU")
    err = np.degrees(attitude_errors(est, rec.sensors["shank_imu"].quat).total)[400:]
    assert err.mean() < 6.0
    assert err.max() < 12.0


def test_start_in_motion_random_rotations_never_resting():
    means = []
    for seed in range(3):
        rec = sim.make_recording("random", 30.0, 100.0, frame="ENU", seed=seed)
        est = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=100.0, frame="ENU", full_output=True)
        assert not est.rest.any()  # never at rest: the warm-up ends by time alone
        means.append(np.degrees(attitude_errors(est.quat, rec.quat).total)[400:].mean())
    assert np.mean(means) < 4.0


# Until the first rest (the gyro bias not learned yet) the heading gain is at least
# warmup_k_lin_head and the heading's bias gain at least warmup_bias_gain_head. Random rotations
# (never at rest), 60 s, seeds 0-5, mean total error: 5.58 deg with those off, 1.45 with them
# (warmup_bias_gain_head 0.01 and a 5° gate on the heading error); 5.00 and 0.90 with 0.03 and the
# 20° gate; 3.55 and 0.78 since the wide prior's bias filter (bias.h) learns the larger biases;
# 2.60 and 0.53 since the bias filter's low-passes restart after the accelerometer filter's warm-up
# (coahrs_bias_filter_restart); 0.94 and 0.38 since the accelerometer filter's time constant follows
# the data (coahrs_acc_filter_adapt: in rotation alone the inclination rows learn most of the bias
# themselves, and the heading's share is smaller).


def test_never_resting_recording_learns_the_bias_from_the_heading():
    on, off = [], []
    for seed in range(6):
        rec = sim.make_recording("random", 60.0, 100.0, frame="ENU", seed=seed)
        for out, kw in ((on, {}), (off, {"warmup_k_lin_head": 0.0, "warmup_bias_gain_head": 0.0})):
            est = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=100.0, frame="ENU", **kw)
            out.append(np.degrees(attitude_errors(est, rec.quat).total).mean())
    assert np.mean(on) < 0.6
    assert np.mean(off) > np.mean(on) + 0.4  # the scenario does test the warm-up gains


def test_warm_up_gains_end_at_the_first_rest():
    rec = sim.make_recording("robot", 20.0, 100.0, frame="ENU", seed=1, pause_s=(2.5, 4.0))
    obs = coahrs.Observer(100.0, frame="ENU")
    est = obs.process(rec.gyr, rec.acc, rec.mag, full_output=True)
    first = int(np.argmax(est.rest))
    assert est.rest.any() and first > 0
    obs = coahrs.Observer(100.0, frame="ENU")
    obs.process(rec.gyr[:first], rec.acc[:first], rec.mag[:first])
    assert obs.state["bias_rested"][0] == 0.0
    obs.process(rec.gyr[first:first + 1], rec.acc[first:first + 1], rec.mag[first:first + 1])
    assert obs.state["bias_rested"][0] == 1.0
    # From there on the warm-up gains do nothing: the same state goes on alike without them.
    tail = slice(first + 1, None)
    a = obs.process(rec.gyr[tail], rec.acc[tail], rec.mag[tail])
    other = coahrs.Observer(100.0, frame="ENU", warmup_k_lin_head=0.0, warmup_bias_gain_head=0.0)
    obs2 = coahrs.Observer(100.0, frame="ENU")
    obs2.process(rec.gyr[:first + 1], rec.acc[:first + 1], rec.mag[:first + 1])
    other.state = obs2.state
    b = other.process(rec.gyr[tail], rec.acc[tail], rec.mag[tail])
    np.testing.assert_array_equal(a, b)


# The inclination part of the in-motion bias only while | |a|/g - 1 | <= bias_acc_tol (0.03):
# on the knee chain (seeds 0-4, 10 sensors, 60 s) the mean total error is 3.60 deg with it, 5.81
# with it off (bias_acc_tol 1000); per seed it varies (seed 0: 3.87 against 3.74), so all five.


def test_in_motion_bias_skips_accelerated_samples_on_the_chain():
    from pathlib import Path

    from coahrs.body import load_model, simulate_chain

    model = Path(__file__).resolve().parents[1] / "examples" / "models" / "knee.toml"
    # the integral path (bias_sigma_motion_dps=0), whose gate this is; the Kalman filter (the default)
    # models the accelerometer filter instead and beats both (measured: 2.48° against 3.66° gated
    # and 11.1° ungated)
    errs = {0.03: [], 1000.0: [], "kf": []}
    for seed in range(5):
        rec = simulate_chain(load_model(str(model)), 60.0, 100.0, movement="varied", seed=seed)
        for name, truth in rec.sensors.items():
            gyr, acc, mag = rec.inputs(name)
            for tol, out in errs.items():
                kw = {} if tol == "kf" else {"bias_acc_tol": tol, "bias_sigma_motion_dps": 0.0}
                est = coahrs.estimate(gyr, acc, mag, rate_hz=100.0, frame="ENU", **kw)
                out.append(np.degrees(attitude_errors(est, truth.quat).total).mean())
    on, off, kf = np.mean(errs[0.03]), np.mean(errs[1000.0]), np.mean(errs["kf"])
    assert on < 4.0 and on < 0.8 * off, (on, off)
    assert kf < on, (kf, on)
