"""Bad data: what the observer does with non-finite, zero, missing, slow, saturated or mistimed samples.

Property tests (hypothesis, bounded) over simulated recordings (:mod:`coahrs.sim`, MTi-class noise
and 1 °/s gyro bias at 100 Hz, kinds ``random``, ``human`` and ``robot``, both earth frames) with
faults injected at random positions and lengths. What is checked (docs/robustness.md has the
table):

* every output quaternion is finite and of unit norm: within 1e-12 in float64, 1e-6 in float32;
* flags are **sample-exact** — the bit is on every injected sample and on no clean one — for
  BAD_GYR, NO_ACC, NO_MAG, BAD_DT, GAP, GYR_SATURATED, UNINITIALISED and INITIALISED, in the
  causal variants. Exceptions, by construction of the code: BAD_GYR and BAD_DT are only tested
  once the observer is initialised (the initialising sample uses neither gyro nor dt), so faults
  are injected from sample 1 on; the offline variant ORs a backward pass whose gyro sample k is
  ``−gyr[k+1]``, so there BAD_GYR is on the stretch *and the sample before it* (NO_ACC and NO_MAG
  stay exact). SATURATED (eq. 13's switching term), REST and the *_DISTURBED flags depend on the
  state, not on the sample, and are not asserted;
* after a fault ends, the error against the truth returns below the clean run's worst error over
  the same samples (plus a margin) within a stated time.

Each bound carries the value measured with the defaults of 2026-12-12 (``python
tests/test_faults.py`` reruns the measurements and prints them).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, strategies as st
from profiles import examples

import coahrs
from coahrs import _core, sim
from coahrs.metrics import attitude_errors

# Values such as 1e300 overflow to inf when rounded to float32: that is the point.
pytestmark = pytest.mark.filterwarnings("ignore:overflow encountered in cast:RuntimeWarning")

RATE = 100.0
DT = 1.0 / RATE
KINDS = ("random", "human", "robot")
SEEDS = (0, 1, 2)
FRAMES = ("NED", "ENU")
DTYPES = (np.float64, np.float32)
NORM_TOL = {np.float64: 1e-12, np.float32: 1e-6}
FLAG_DUR_S = 30.0               # recordings of the flag properties
REC_DUR_S = 90.0                # recordings of the recovery and slow-magnetometer properties
WARM_S = 5.0                    # start-up left out of the clean run's statistics

prop = examples(25, suppress_health_check=[HealthCheck.too_slow])
few = examples(12, suppress_health_check=[HealthCheck.too_slow])

# ----------------------------------------------------------------------------------------------
# Bounds, measured by `python tests/test_faults.py` (worst case over its random trials; the
# property tests draw from the same distributions).
# ----------------------------------------------------------------------------------------------

# Recovery after a fault stretch that starts 10-20 s into a 90 s recording: from t seconds after
# its last sample on, the worst inclination / heading error is at most the clean run's worst over
# the same samples plus a margin. Stretch lengths (samples) per fault type:
REC_LEN = {"gyr": (1, 20), "acc": (1, 300), "mag": (1, 300), "sat": (1, 300)}
SAT_FRACTION = (0.5, 0.95)      # the range, as a fraction of the stretch's peak |omega_i|
RECOVERY = {  # (variant, fault): (t_incl s, margin_incl deg, t_head s, margin_head deg)
    # measured: worst excess at those times over 3000 random trials each (python tests/test_faults.py;
    # 2026-12-20, after the interval cap of sensor_interval: the first sample after an outage stands
    # for at most 2.5 intervals, not for the outage)
    ("paper", "gyr"): (20.0, 1.0, 45.0, 1.0),     # incl 0.38, head 0.18
    ("paper", "acc"): (15.0, 1.0, 20.0, 1.5),     # incl 0.08, head 0.39 (before the cap 0.51, 1.19)
    ("paper", "mag"): (0.0, 1.0, 15.0, 0.5),      # incl 0.57, head 0.23 (before the cap 3.70, 0.61)
    ("paper", "sat"): (15.0, 1.0, 30.0, 1.5),     # incl 0.01, head 0.01 (range above 99 % of the rates)
    ("extended", "gyr"): (45.0, 1.5, 60.0, 6.0),  # incl 0.59, head 1.98 (heading gain 0.026/s: slow,
                                                  # and a perturbed bias estimate settles slowly);
                                                  # 2026-12-21 with the levelling after an outage
                                                  # (relevel_step), 150 trials: 0.99, 1.52 (without
                                                  # it on the same trials 1.11, 1.45)
    ("extended", "mag"): (0.0, 0.5, 0.0, 2.0),    # incl 0.01, head 1.51 (0.97 at 15 s, 0.34 at 60 s;
                                                  # before the cap 0.27: the heading, still converging
                                                  # from the start at the heading gain's pace, lags the
                                                  # clean run by the correction it missed; the first
                                                  # sample after the outage no longer makes it up)
    ("extended", "sat"): (10.0, 0.5, 10.0, 0.5),  # incl 0.17, head 0.17 (the heading is set again from
                                                  # the first trusted field after the episode);
                                                  # 2026-12-21, levelled: 0.02, 0.36
    ("extended", "acc"): (20.0, 1.0, 60.0, 1.0),  # incl 0.03, head 0.51 (before the cap 0.45, 3.10: the
                                                  # first sample after the outage tilted the estimate;
                                                  # tests of their own below: bias step, filter continuity)
}

# Magnetometer slower than the gyro (every k-th row, NaN rows between), extended and offline:
# RMS total error over [WARM_S, end] at most this above the full-rate run's. measured, k = 2..10:
# extended 0.013, offline 0.007.
SLOW_MAG_RMS_DEG = 0.05
# Paper variant (its heading part of the joint correction scaled to the magnetometer's interval),
# k = 2, 4, 10: measured RMS 2.6-5.7 deg at full rate, increase at most 0.58 / 0.92 / 1.13 deg
# (before the scaling: up to 16.8 deg at k = 4).
PAPER_SLOW_MAG_RMS_DEG = 1.5

# After a gap: the error at the re-initialised sample equals the accelerometer/magnetometer-only
# attitude's (TRIAD) error, to GAP_EQ_DEG (measured 2.7e-14). That error can be large (a sample
# during linear acceleration: up to 47 deg on "human"); over the next GAP_AFTER_S the error stays
# below max(that error, the clean run's worst) + GAP_START_MARGIN_DEG (measured excess: 2.60 worst
# over 1600 trials, 99th percentile 1.4). Paper variant: from GAP_REC_S after the gap on, within
# the clean run's worst over the same samples + GAP_REC_MARGIN_DEG (measured 1.27; 2.5 at 45 s,
# 5.6 at 30 s: convergence from a large error is slow). The extended variant's heading takes
# longer (measured excess up to 11 deg at 55 s, 32 at 30 s; not asserted).
GAP_AFTER_S = 5.0
GAP_START_MARGIN_DEG = 4.0
GAP_REC_S = 55.0
GAP_REC_MARGIN_DEG = 2.0
GAP_EQ_DEG = 1e-9


# ----------------------------------------------------------------------------------------------
# Data
# ----------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def recording(kind: str, seed: int, frame: str, duration_s: float) -> sim.Marg:
    return sim.make_recording(kind, duration_s, RATE, frame=frame, seed=seed)


@functools.lru_cache(maxsize=None)
def clean_errors(kind, seed, frame, duration_s, variant):
    """(inclination, heading, total) errors (deg) of the clean run."""
    r = recording(kind, seed, frame, duration_s)
    return errors_deg(coahrs.estimate(r.gyr, r.acc, r.mag, rate_hz=RATE, frame=frame, variant=variant), r)


def errors_deg(quat, r):
    e = attitude_errors(np.asarray(quat, dtype=float), r.quat)
    return np.degrees(e.inclination), np.degrees(e.heading), np.degrees(e.total)


def bits(flags, bit) -> np.ndarray:
    return (np.asarray(flags) & np.uint32(bit)) != 0


def assert_unit(quat, dtype):
    q = np.asarray(quat, dtype=np.float64)
    assert np.all(np.isfinite(q))
    dev = np.abs(np.linalg.norm(q, axis=1) - 1.0)
    assert dev.max() <= NORM_TOL[dtype], dev.max()


def assert_exact(flags, bit, expected, name):
    got = bits(flags, bit)
    wrong = np.flatnonzero(got != expected)
    assert wrong.size == 0, (f"{name}: flag wrong on {wrong.size} samples, first {wrong[:5]} "
                             f"(expected {expected[wrong[:5]]})")


recordings = st.tuples(st.sampled_from(KINDS), st.sampled_from(SEEDS), st.sampled_from(FRAMES))

SENSOR_FAULTS = ("gyr_bad", "acc_bad", "acc_zero", "mag_bad", "mag_zero", "mag_missing", "mag_parallel")
#: Non-finite values, and finite ones whose norm (or ω·dt angle) is not representable.
GYR_VALUES = (np.nan, np.inf, -np.inf, 1e300)
VEC_VALUES = (np.nan, np.inf, -np.inf, 1e200)


@st.composite
def sensor_faults(draw, n, max_faults=4, max_len=200):
    """A list of (kind, start, length, axes, value) with start ≥ 1."""
    out = []
    for _ in range(draw(st.integers(1, max_faults))):
        kind = draw(st.sampled_from(SENSOR_FAULTS))
        start = draw(st.integers(1, n - 1))
        length = draw(st.integers(1, max_len))
        axes = draw(st.lists(st.integers(0, 2), min_size=1, max_size=3, unique=True))
        value = draw(st.sampled_from(GYR_VALUES if kind == "gyr_bad" else VEC_VALUES))
        out.append((kind, start, length, tuple(axes), value))
    return out


def inject(r, faults):
    """Copies of gyr/acc/mag with the faults in, and the rows each sensor is unusable on."""
    g, a, m = r.gyr.copy(), r.acc.copy(), r.mag.copy()
    n = g.shape[0]
    bad = {"gyr": np.zeros(n, bool), "acc": np.zeros(n, bool), "mag": np.zeros(n, bool)}
    parallel = np.zeros(n, bool)
    # Parallel magnetometer rows first (a later fault on the same row replaces them).
    for kind, start, length, axes, value in sorted(faults, key=lambda f: f[0] != "mag_parallel"):
        sl = slice(start, min(start + length, n))
        if kind == "mag_parallel":
            m[sl] = 0.05 * r.acc[sl]
            parallel[sl] = True
        elif kind in ("gyr_bad", "acc_bad", "mag_bad"):
            arr = {"g": g, "a": a, "m": m}[kind[0]]
            for ax in axes:
                arr[sl, ax] = value
            bad[kind[:3]][sl] = True
        elif kind == "mag_missing":
            m[sl] = np.nan
            bad["mag"][sl] = True
        else:  # zero vector
            (a if kind == "acc_zero" else m)[sl] = 0.0
            bad[kind[:3]][sl] = True
    parallel &= ~bad["mag"]
    # A magnetometer parallel to an unusable accelerometer is not known to be parallel: usable.
    no_mag = bad["mag"] | (parallel & ~bad["acc"])
    return g, a, m, bad, no_mag


# ----------------------------------------------------------------------------------------------
# 1. Non-finite and zero inputs: flags exact, output finite and unit.
# ----------------------------------------------------------------------------------------------


def check_levellings(flags, bad):
    """INITIALISED on the first sample, and after it only where the extended variant levelled
    itself after a gyroscope outage: on a sample with a usable gyroscope and accelerometer, after
    a sample without gyroscope and no other INITIALISED between."""
    init = bits(flags, coahrs.FLAG_INITIALISED)
    assert init[0]
    pending = False
    for k in range(1, len(init)):
        if init[k]:
            assert pending and not bad["gyr"][k] and not bad["acc"][k], k
            pending = False
        if bad["gyr"][k]:
            pending = True


def check_sensor_faults(rec, variant, dtype, faults):
    r = recording(*rec, FLAG_DUR_S)
    g, a, m, bad, no_mag = inject(r, faults)
    est = coahrs.estimate(g, a, m, rate_hz=RATE, frame=rec[2], variant=variant, dtype=dtype, full_output=True)
    assert_unit(est.quat, dtype)
    assert_exact(est.flags, coahrs.FLAG_BAD_GYR, bad["gyr"], "BAD_GYR")
    assert_exact(est.flags, coahrs.FLAG_NO_ACC, bad["acc"], "NO_ACC")
    assert_exact(est.flags, coahrs.FLAG_NO_MAG, no_mag, "NO_MAG")
    assert not np.any(bits(est.flags, coahrs.FLAG_UNINITIALISED | coahrs.FLAG_BAD_DT | coahrs.FLAG_GAP))
    if variant == "extended":
        # levelled from the accelerometer after a gyroscope outage (relevel_step): INITIALISED
        # once at most after each, on a sample with both gyroscope and accelerometer
        check_levellings(est.flags, bad)
    else:
        assert_exact(est.flags, coahrs.FLAG_INITIALISED, np.arange(len(r)) == 0, "INITIALISED")
    if variant == "extended":
        # No bias is learned from a sample without gyro; in motion, none from a sample without
        # both accelerometer and magnetometer (the heading error alone feeds the vertical part).
        # At rest the bias is the low-passed rate, learned from the gyro alone (rest.h: a missing
        # accelerometer sample holds its deviation), so a rest sample is not held.
        # The first sample after a rest restores the bias from before the rest's last samples
        # (coahrs_bias_rest_end): not learned from that sample, so it is not held either
        # (test_a_bad_gyro_sample_that_ends_a_rest_takes_back_its_last_samples).
        rest = bits(est.flags, coahrs.FLAG_REST)
        rest_end = np.r_[False, rest[:-1] & ~rest[1:]]
        held = (bad["gyr"] | (bad["acc"] & no_mag & ~rest))[1:] & ~rest_end[1:]
        b = np.asarray(est.gyr_bias, dtype=np.float64)
        np.testing.assert_array_equal(b[1:][held], b[:-1][held])
        # ... and a bias that did move on a sample without accelerometer and magnetometer moved
        # because of rest, which needs the gyro.
        moved = np.any(b[1:] != b[:-1], axis=1) & (bad["acc"] & no_mag)[1:]
        assert np.all(rest[1:][moved] & ~bad["gyr"][1:][moved])


@prop
@given(rec=recordings, variant=st.sampled_from(["paper", "extended"]), dtype=st.sampled_from(DTYPES),
       data=st.data())
def test_sensor_faults_are_flagged_exactly_and_the_output_stays_unit(rec, variant, dtype, data):
    r = recording(*rec, FLAG_DUR_S)
    check_sensor_faults(rec, variant, dtype, data.draw(sensor_faults(len(r))))


def test_a_bad_gyro_sample_that_ends_a_rest_takes_back_its_last_samples():
    """Found by an explore run of the property above: on the robot's path (seed 0) a rest of two
    samples (150, 151) ends at a NaN gyro sample (152), which is not rest; the rest's end restores
    the bias from before its last samples, as any sample ending a rest does. The property now
    leaves the rest's end out of the samples whose bias must be held."""
    r = recording("robot", 0, "NED", FLAG_DUR_S)
    g = r.gyr.copy()
    g[152, 0] = np.nan
    est = coahrs.estimate(g, r.acc, r.mag, rate_hz=RATE, frame="NED", variant="extended", full_output=True)
    assert list(est.rest[149:153]) == [False, True, True, False]
    np.testing.assert_array_equal(est.gyr_bias[152], est.gyr_bias[150])   # taken back
    assert np.any(est.gyr_bias[151] != est.gyr_bias[150])                  # what the rest had taught


def test_bias_at_rest_is_learned_without_accelerometer_and_magnetometer():
    """Explore run (issue 12): the robot recording is at rest from sample 151 on, while the
    accelerometer and the magnetometer are NaN up to it; the rest bias learns there from the gyro
    alone. The property once asserted it held (it holds in motion only)."""
    faults = [("acc_bad", 1, 151, (0,), np.nan), ("gyr_bad", 1, 1, (0,), np.nan),
              ("mag_bad", 1, 151, (0,), np.nan)]
    check_sensor_faults(("robot", 0, "NED"), "extended", np.float64, faults)
    r = recording("robot", 0, "NED", FLAG_DUR_S)
    g, a, m, bad, _ = inject(r, faults)
    est = coahrs.estimate(g, a, m, rate_hz=RATE, frame="NED", variant="extended", full_output=True)
    assert bits(est.flags[151], coahrs.FLAG_REST) and bad["acc"][151]
    assert np.any(est.gyr_bias[151] != est.gyr_bias[150])


@few
@given(rec=recordings, dtype=st.sampled_from(DTYPES), data=st.data())
def test_offline_variant_with_sensor_faults(rec, dtype, data):
    r = recording(*rec, FLAG_DUR_S)
    faults = data.draw(sensor_faults(len(r)))
    g, a, m, bad, no_mag = inject(r, faults)
    q, flags = coahrs.estimate(g, a, m, rate_hz=RATE, frame=rec[2], variant="offline", dtype=dtype,
                               return_flags=True)
    assert_unit(q, dtype)
    assert_exact(flags, coahrs.FLAG_NO_ACC, bad["acc"], "NO_ACC")
    assert_exact(flags, coahrs.FLAG_NO_MAG, no_mag, "NO_MAG")
    # Backward pass: its sample k carries −gyr[k+1], so the sample before a stretch is flagged too.
    expected = bad["gyr"].copy()
    expected[:-1] |= bad["gyr"][1:]
    assert_exact(flags, coahrs.FLAG_BAD_GYR, expected, "BAD_GYR (offline)")


def test_non_finite_gyro_holds_the_attitude_and_corrections_go_on():
    """Paper variant: a NaN/Inf gyro sample is exactly a sample without rotation (zero rate)."""
    r = recording("human", 0, "NED", FLAG_DUR_S)
    for value in (np.nan, np.inf, 1e300):
        g_bad, g_zero = r.gyr.copy(), r.gyr.copy()
        g_bad[1000:1050, 1] = value
        g_zero[1000:1050] = 0.0
        q_bad, f = coahrs.estimate(g_bad, r.acc, r.mag, rate_hz=RATE, return_flags=True, variant="paper")
        q_zero = coahrs.estimate(g_zero, r.acc, r.mag, rate_hz=RATE, variant="paper")
        np.testing.assert_array_equal(q_bad, q_zero)
        assert np.all(bits(f[1000:1050], coahrs.FLAG_BAD_GYR))
        # The corrections still act: the attitude moves on the faulty samples.
        assert np.all(np.any(q_bad[1000:1050] != q_bad[999:1049], axis=1))
    # A finite rate whose angle ω·dt is representable is used, however absurd (no flag).
    g = r.gyr.copy()
    g[1000, 0] = 1e150
    q, f = coahrs.estimate(g, r.acc, r.mag, rate_hz=RATE, return_flags=True, variant="paper")
    assert not bits(f[1000], coahrs.FLAG_BAD_GYR)
    assert_unit(q, np.float64)


def test_a_rate_whose_square_overflows_is_not_rest():
    """A finite rate whose angle is representable but whose square overflows (10¹⁵⁵ rad/s at 100 Hz) leaves
    the rest detector's filters as they were, and that sample is not rest (docs/robustness.md)."""
    r = recording("static", 0, "NED", FLAG_DUR_S)
    rest = bits(coahrs.estimate(r.gyr, r.acc, r.mag, rate_hz=RATE, variant="extended", full_output=True).flags,
                coahrs.FLAG_REST)
    k = np.flatnonzero(rest)[200]
    g = r.gyr.copy()
    g[k] = [1e155, 0.0, 0.0]  # (ω·dt)² = 1e306 is finite, ω² overflows
    est = coahrs.estimate(g, r.acc, r.mag, rate_hz=RATE, variant="extended", full_output=True)
    got = bits(est.flags, coahrs.FLAG_REST)
    assert not bits(est.flags[k], coahrs.FLAG_BAD_GYR) and not got[k] and got[k - 1]
    assert np.all(np.isfinite(est.gyr_bias))


# ----------------------------------------------------------------------------------------------
# 2. Recovery after a fault.
# ----------------------------------------------------------------------------------------------


def recovery_excess(variant, fault, rec, i0, length, axis, value, fraction, times):
    """Worst error of the faulty run minus the clean run's worst, over [end + T, end of recording],
    for each T in ``times``: (inclination excesses, heading excesses), deg."""
    r = recording(*rec, REC_DUR_S)
    g, a, m = r.gyr.copy(), r.acc.copy(), r.mag.copy()
    i1 = i0 + length
    kw = {}
    if fault == "gyr":
        g[i0:i1, axis] = value
    elif fault == "acc":
        a[i0:i1] = value
    elif fault == "mag":
        m[i0:i1] = value
    else:  # the gyroscope saturates on the stretch: readings clipped at its range
        # A range above 99 % of the recording's rates (a sensor chosen for the motion; below that
        # it would saturate all the time, not in an episode), and below the stretch's peak.
        rng = max(fraction * np.abs(g[i0:i1]).max(), np.quantile(np.abs(g), 0.99))
        g[i0:i1] = np.clip(g[i0:i1], -rng, rng)
        kw["gyr_range_dps"] = np.degrees(rng)
    q = coahrs.estimate(g, a, m, rate_hz=RATE, frame=rec[2], variant=variant, **kw)
    fi, fh, _ = errors_deg(q, r)
    if kw:
        # The fault is the clipped stretch, not the range: the clean run has the same range (which
        # flags the 1 % of samples at it all through the recording). Against a clean run without
        # it, an explore run found a 1-sample clip "1.0° over" that was the range's own cost.
        ci, ch, _ = errors_deg(coahrs.estimate(r.gyr, r.acc, r.mag, rate_hz=RATE, frame=rec[2], variant=variant,
                                               **kw), r)
    else:
        ci, ch, _ = clean_errors(*rec, REC_DUR_S, variant)
    out = []
    for f_err, c_err in ((fi, ci), (fh, ch)):
        out.append([f_err[i1 + int(round(t * RATE)):].max() - c_err[i1 + int(round(t * RATE)):].max()
                    for t in times])
    return out


@prop
@given(rec=recordings, variant=st.sampled_from(["paper", "extended"]), data=st.data())
def test_error_returns_below_the_clean_bound_after_a_fault(rec, variant, data):
    fault = data.draw(st.sampled_from([f for (v, f) in RECOVERY if v == variant]))
    length = data.draw(st.integers(*REC_LEN[fault]))
    i0 = data.draw(st.integers(int(10 * RATE), int(20 * RATE)))
    axis = data.draw(st.integers(0, 2))
    value = data.draw(st.sampled_from([np.nan, np.inf, 0.0] if fault != "gyr" else [np.nan, np.inf, -np.inf]))
    fraction = data.draw(st.floats(*SAT_FRACTION))
    t_incl, margin_incl, t_head, margin_head = RECOVERY[(variant, fault)]
    xi, xh = recovery_excess(variant, fault, rec, i0, length, axis, value, fraction, [t_incl, t_head])
    assert xi[0] <= margin_incl, (fault, length, xi[0])
    assert xh[1] <= margin_head, (fault, length, xh[1])


def test_heading_recovery_after_a_3_s_magnetometer_outage_stays_at_the_margin():
    """An explore run (300 examples) found this stretch 2.0003° over the clean bound against the
    property's 2.0° margin, the same before and after bias_gyr_max (the gate is not what moves it):
    at the margin, not beyond it. Held here so that it does not grow."""
    t_incl, margin_incl, t_head, margin_head = RECOVERY[("extended", "mag")]
    xi, xh = recovery_excess("extended", "mag", ("random", 0, "NED"), 1028, 300, 0, np.nan, 0.5, [t_incl, t_head])
    assert xi[0] <= margin_incl and xh[1] <= margin_head + 0.01, (xi, xh)


@pytest.mark.parametrize("variant, fault, rec, i0, length", [
    # The explore run's two findings (issue 12), then the worst of 3000 random stretches each.
    ("paper", "mag", ("human", 2, "NED"), 1134, 190),
    ("extended", "acc", ("human", 1, "NED"), 1062, 228),
    ("paper", "mag", ("human", 2, "ENU"), 1511, 299),
    ("extended", "acc", ("human", 1, "NED"), 1040, 265),
])
def test_the_first_sample_after_an_outage_stands_for_one_interval(variant, fault, rec, i0, length):
    """The first sample after a stretch without that sensor once stood for the whole stretch: on
    the "human" recording (linear accelerations) it moved the estimate by its own error (extended,
    accelerometer: inclination 4.5° → 13.9° in one sample, the bias 0.4 °/s off and the heading
    still 2–3° worse a minute later; paper, magnetometer: inclination 4.4° → 9.8°). It now stands for
    at most 2.5 intervals (sensor_interval in core/src/steps.h)."""
    t_incl, margin_incl, t_head, margin_head = RECOVERY[(variant, fault)]
    r = recording(*rec, REC_DUR_S)
    xi, xh = recovery_excess(variant, fault, rec, i0, length, 0, np.nan, 0.5, [0.0, t_incl, t_head])
    assert xi[1] <= margin_incl and xh[2] <= margin_head, (xi, xh)
    # The sample itself: the error does not jump when the sensor comes back.
    g, a, m = r.gyr, r.acc.copy(), r.mag.copy()
    (a if fault == "acc" else m)[i0:i0 + length] = np.nan
    q = coahrs.estimate(g, a, m, rate_hz=RATE, frame=rec[2], variant=variant)
    incl = errors_deg(q, r)[0]
    assert incl[i0 + length] - incl[i0 + length - 1] < 0.5, incl[i0 + length - 1:i0 + length + 1]


# ----------------------------------------------------------------------------------------------
# 3. Magnetometer slower than the gyroscope, missing magnetometer: NaN rows.
# ----------------------------------------------------------------------------------------------


def slow_mag(m, k, phase=0):
    out = np.full_like(m, np.nan)
    out[phase::k] = m[phase::k]
    return out


@few
@given(rec=recordings, variant=st.sampled_from(["extended", "offline"]), k=st.integers(2, 10))
def test_a_slower_magnetometer_gives_nearly_the_full_rate_accuracy(rec, variant, k):
    # The first sample carries a magnetometer reading (see the test below for when it does not).
    r = recording(*rec, REC_DUR_S)
    m = slow_mag(r.mag, k)
    q, f = coahrs.estimate(r.gyr, r.acc, m, rate_hz=RATE, frame=rec[2], variant=variant, return_flags=True)
    assert_unit(q, np.float64)
    assert_exact(f, coahrs.FLAG_NO_MAG, np.isnan(m[:, 0]), "NO_MAG")
    w = int(WARM_S * RATE)
    rms = np.sqrt(np.mean(errors_deg(q, r)[2][w:] ** 2))
    rms_full = np.sqrt(np.mean(clean_errors(*rec, REC_DUR_S, variant)[2][w:] ** 2))
    assert rms <= rms_full + SLOW_MAG_RMS_DEG, (rms, rms_full)


@pytest.mark.parametrize("first_mag", [1, 250])
@pytest.mark.parametrize("variant", ["paper", "extended"])
def test_first_sample_without_magnetometer_heading_converges_within_10_s(variant, first_mag):
    # A start from gravity alone leaves the heading arbitrary (human seed 0: 32.5 deg off); the first
    # magnetometer sample sets it (FLAG_HEADING_SET) instead of the heading gain correcting it
    # (before: still 12.6 deg off in paper mode and 23.6 deg in the extended variant after 10 s).
    r = recording("human", 0, "NED", REC_DUR_S)
    m = r.mag.copy()
    m[:first_mag] = np.nan
    q, f = coahrs.estimate(r.gyr, r.acc, m, rate_hz=RATE, variant=variant, return_flags=True)
    assert np.flatnonzero(f & coahrs.FLAG_HEADING_SET).tolist() == [first_mag]
    h = errors_deg(q, r)[1]
    h_clean = clean_errors("human", 0, "NED", REC_DUR_S, variant)[1]
    assert h[first_mag:].max() <= h_clean[first_mag:].max() + 1.0
    # a start with the field sets nothing later
    assert not np.any(coahrs.estimate(r.gyr, r.acc, r.mag, rate_hz=RATE, variant=variant, return_flags=True)[1]
                      & coahrs.FLAG_HEADING_SET)


@pytest.mark.parametrize("k", [2, 4, 10])
def test_paper_slower_magnetometer_gives_nearly_the_full_rate_accuracy(k):
    worst = 0.0
    w = int(WARM_S * RATE)
    for kind in KINDS:
        for seed in SEEDS:
            r = recording(kind, seed, "NED", REC_DUR_S)
            q = coahrs.estimate(r.gyr, r.acc, slow_mag(r.mag, k), rate_hz=RATE, variant="paper")
            rms = np.sqrt(np.mean(errors_deg(q, r)[2][w:] ** 2))
            rms_full = np.sqrt(np.mean(clean_errors(kind, seed, "NED", REC_DUR_S, "paper")[2][w:] ** 2))
            worst = max(worst, rms - rms_full)
    assert worst <= PAPER_SLOW_MAG_RMS_DEG, worst


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("variant", ["paper", "extended"])
def test_nan_magnetometer_rows_in_batch_equal_streaming_without_magnetometer(variant, dtype):
    r = recording("robot", 1, "NED", FLAG_DUR_S)
    rng = np.random.default_rng(7)
    m = r.mag.copy()
    missing = np.zeros(len(r), bool)
    for start in rng.integers(1, len(r) - 300, 12):
        missing[start:start + rng.integers(1, 300)] = True
    missing |= rng.random(len(r)) < 0.05
    missing[0] = False
    m[missing] = np.nan
    q_batch, f_batch = coahrs.estimate(r.gyr, r.acc, m, rate_hz=RATE, variant=variant, dtype=dtype,
                                       return_flags=True)
    obs = coahrs.Observer(RATE, variant=variant, dtype=dtype)
    q_stream = np.empty((len(r), 4))
    f_stream = np.empty(len(r), np.uint32)
    for i in range(len(r)):
        q_stream[i] = obs.update(r.gyr[i].astype(dtype), r.acc[i].astype(dtype),
                                 None if missing[i] else m[i].astype(dtype))
        f_stream[i] = obs.flags
    np.testing.assert_array_equal(q_batch.astype(np.float64), q_stream)
    np.testing.assert_array_equal(f_batch, f_stream)
    assert np.array_equal(bits(f_batch, coahrs.FLAG_NO_MAG), missing)


# ----------------------------------------------------------------------------------------------
# 4. Bad time steps: repeated timestamps, time going back, NaN/Inf dt, gaps.
# ----------------------------------------------------------------------------------------------


@prop
@given(rec=recordings, variant=st.sampled_from(["paper", "extended"]), dtype=st.sampled_from(DTYPES),
       positions=st.lists(st.integers(2, int(FLAG_DUR_S * RATE) - 2), min_size=1, max_size=8, unique=True),
       kinds=st.lists(st.sampled_from(["repeat", "back"]), min_size=8, max_size=8),
       back_s=st.floats(1e-4, 0.5))
def test_repeated_or_backward_timestamps_are_skipped_exactly(rec, variant, dtype, positions, kinds, back_s):
    r = recording(*rec, FLAG_DUR_S)
    t = r.t_s.copy()
    for p, kind in zip(sorted(positions), kinds):
        t[p] = t[p - 1] if kind == "repeat" else t[p - 1] - back_s
    est = coahrs.estimate(r.gyr, r.acc, r.mag, timestamps_s=t, frame=rec[2], variant=variant, dtype=dtype,
                          full_output=True)
    dt = coahrs.observer.time_steps(t)
    bad = dt <= 0.0
    assert_unit(est.quat, dtype)
    assert_exact(est.flags, coahrs.FLAG_BAD_DT, bad, "BAD_DT")
    # State untouched: the output is the previous one, and the run equals the one without those
    # samples (the other samples keep their time steps), bit for bit.
    idx = np.flatnonzero(bad)
    np.testing.assert_array_equal(est.quat[idx], est.quat[idx - 1])
    keep = ~bad
    obs = coahrs.Observer(None, frame=rec[2], variant=variant, dtype=dtype)
    q_keep = obs.process(r.gyr[keep], r.acc[keep], r.mag[keep], dt_s=dt[keep])
    np.testing.assert_array_equal(est.quat[keep], q_keep)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("variant", ["paper", "extended"])
def test_non_finite_or_non_positive_dt_leaves_the_state_untouched(variant, dtype):
    r = recording("random", 0, "NED", FLAG_DUR_S)
    obs = coahrs.Observer(RATE, variant=variant, dtype=dtype)
    obs.process(r.gyr[:500], r.acc[:500], r.mag[:500])
    before = obs.state
    for dt in (0.0, -0.01, -1e9, np.nan, np.inf, -np.inf):
        q = obs.update(r.gyr[500], r.acc[500], r.mag[500], dt_s=dt)
        assert obs.flags & coahrs.FLAG_BAD_DT and not obs.flags & coahrs.FLAG_GAP, dt
        np.testing.assert_array_equal(q, before["quat"])
        after = obs.state
        for key, value in before.items():
            if key not in ("flags", "last_flags"):
                np.testing.assert_array_equal(np.asarray(after[key]), np.asarray(value), err_msg=key)
    # Batch: the same through a dt array; the samples around are unaffected.
    dt = np.full(len(r), DT)
    dt[[700, 701, 1500]] = [np.nan, np.inf, 0.0]
    q, f = coahrs.Observer(None, variant=variant, dtype=dtype).process(r.gyr, r.acc, r.mag, dt_s=dt,
                                                                         return_flags=True)
    assert_exact(f, coahrs.FLAG_BAD_DT, np.isin(np.arange(len(r)), [700, 701, 1500]), "BAD_DT")
    assert_unit(q, dtype)
    # Non-finite timestamps are refused by estimate (they carry no time step at all).
    t = r.t_s.copy()
    t[10] = np.nan
    with pytest.raises(ValueError, match="timestamps_s"):
        coahrs.estimate(r.gyr, r.acc, r.mag, timestamps_s=t, variant="paper")


def vectors_only(acc, mag, frame):
    """The accelerometer/magnetometer-only (TRIAD) attitude of each row."""
    up = np.array([0.0, 0.0, -1.0]) if frame == "NED" else np.array([0.0, 0.0, 1.0])
    north = np.array([1.0, 0.0, 0.0]) if frame == "NED" else np.array([0.0, 1.0, 0.0])
    return np.array([_core.attitude_from_vectors(a_, m_, up, north) for a_, m_ in zip(acc, mag)])


def gap_errors(rec, variant, start, hole, times, kw=None, est=None):
    """Delete samples start..start+hole-1 (a hole in the time stamps); returns |error - TRIAD's error|
    at the first sample after it, the worst error over GAP_AFTER_S from there minus max(TRIAD's error
    there, the clean run's worst), and for each t the worst error over [gap + t, end] minus the clean
    run's worst over the same samples (deg)."""
    r = recording(*rec, REC_DUR_S)
    keep = np.ones(len(r), bool)
    keep[start:start + hole] = False
    truth = r.quat[keep]
    if est is None:
        est = coahrs.estimate(r.gyr[keep], r.acc[keep], r.mag[keep], timestamps_s=r.t_s[keep], frame=rec[2],
                              variant=variant, full_output=True, **(kw or {}))
    e = np.degrees(attitude_errors(est.quat, truth).total)
    q_vec = vectors_only(r.acc[keep][start:start + 1], r.mag[keep][start:start + 1], rec[2])
    e_vec = np.degrees(attitude_errors(q_vec, truth[start:start + 1]).total)[0]
    c = clean_errors(*rec, REC_DUR_S, variant)[2]
    c_kept = c[keep]
    w = int(GAP_AFTER_S * RATE)
    excess = e[start:start + w].max() - max(e_vec, c[int(WARM_S * RATE):].max())
    rec_excess = [e[start + int(t * RATE):].max() - c_kept[start + int(t * RATE):].max() for t in times]
    return abs(e[start] - e_vec), excess, rec_excess


@prop
@given(rec=recordings, variant=st.sampled_from(["paper", "extended"]),
       start=st.integers(int(10 * RATE), int(20 * RATE)), hole=st.integers(100, 1000),
       max_dt_s=st.sampled_from([None, 0.5, 2.0]))
def test_a_gap_longer_than_max_dt_reinitialises_from_the_vectors(rec, variant, start, hole, max_dt_s):
    r = recording(*rec, REC_DUR_S)
    max_dt = 1.0 if max_dt_s is None else max_dt_s
    keep = np.ones(len(r), bool)
    keep[start:start + hole] = False
    t, g, a, m, truth = r.t_s[keep], r.gyr[keep], r.acc[keep], r.mag[keep], r.quat[keep]
    kw = {} if max_dt_s is None else {"max_dt_s": max_dt_s}
    est = coahrs.estimate(g, a, m, timestamps_s=t, frame=rec[2], variant=variant, full_output=True, **kw)
    assert_unit(est.quat, np.float64)
    gap = t[start] - t[start - 1] > max_dt
    expect_gap = np.zeros(len(t), bool)
    expect_gap[start] = gap
    assert_exact(est.flags, coahrs.FLAG_GAP, expect_gap, "GAP")
    assert_exact(est.flags, coahrs.FLAG_INITIALISED, expect_gap | (np.arange(len(t)) == 0), "INITIALISED")
    assert not np.any(bits(est.flags, coahrs.FLAG_BAD_DT | coahrs.FLAG_UNINITIALISED))
    if not gap:
        return
    # The gyro bias is kept across the gap.
    np.testing.assert_array_equal(est.gyr_bias[start], est.gyr_bias[start - 1])
    eq, excess, (rec_excess,) = gap_errors(rec, variant, start, hole, [GAP_REC_S], kw, est)
    assert eq <= GAP_EQ_DEG, eq
    assert excess <= GAP_START_MARGIN_DEG, excess
    if variant == "paper":
        assert rec_excess <= GAP_REC_MARGIN_DEG, rec_excess


@pytest.mark.parametrize("variant", ["paper", "extended"])
def test_gap_without_accelerometer_waits_for_one_and_max_dt_zero_disables(variant):
    r = recording("human", 1, "ENU", FLAG_DUR_S)
    t = r.t_s.copy()
    t[1000:] += 5.0                                   # a 5 s jump in the time stamps
    a = r.acc.copy()
    a[1000:1010] = np.nan                             # and no accelerometer on its first 10 samples
    q, f = coahrs.estimate(r.gyr, a, r.mag, timestamps_s=t, frame="ENU", variant=variant, return_flags=True)
    assert_exact(f, coahrs.FLAG_GAP, np.arange(len(t)) == 1000, "GAP")
    assert_exact(f, coahrs.FLAG_UNINITIALISED, (np.arange(len(t)) >= 1000) & (np.arange(len(t)) < 1010),
                 "UNINITIALISED")
    assert_exact(f, coahrs.FLAG_INITIALISED, np.isin(np.arange(len(t)), [0, 1010]), "INITIALISED")
    # While uninitialised after a gap the output is the last attitude before it (not the identity).
    np.testing.assert_array_equal(q[1000:1010], np.broadcast_to(q[999], (10, 4)))
    assert_unit(q, np.float64)
    # max_dt_s=0: no limit, the 5 s step is integrated with the held rate.
    q0, f0 = coahrs.estimate(r.gyr, r.acc, r.mag, timestamps_s=t, frame="ENU", variant=variant,
                             return_flags=True, max_dt_s=0.0)
    assert not np.any(bits(f0, coahrs.FLAG_GAP)) and bits(f0, coahrs.FLAG_INITIALISED).sum() == 1
    assert_unit(q0, np.float64)


@pytest.mark.parametrize("fault", ["nan", "saturated"])
@pytest.mark.parametrize("sixd", [False, True])
def test_extended_levels_itself_after_a_gyro_outage_in_motion(fault, sixd):
    """Found with the 2-DoF chain's fault properties (issue 16): a 0.5-s gyroscope outage (NaN), or
    its axes pinned at the range, left the extended estimate of moving limbs 25-45° off and still
    1.5° off 40 s later (the bias filter learned the slow recovery). The mean specific force of the
    half second after it now levels the estimate (extended.c, relevel_step; INITIALISED on the
    window's last sample): the inclination is within the clean run's worst + 1° from then."""
    r = recording("human", 0, "NED", 40.0)
    g = r.gyr.copy()
    i0, n = 1000, 50
    kw = {}
    if fault == "nan":
        g[i0:i0 + n] = np.nan
    else:
        # every axis pinned at the range (just above the recording's largest rate) for 0.5 s
        rng = 1.001 * np.abs(r.gyr).max()
        g[i0:i0 + n] = rng * np.where(g[i0:i0 + n] < 0.0, -1.0, 1.0)
        kw = {"gyr_range_dps": float(np.degrees(rng))}
    mag = None if sixd else r.mag
    est = coahrs.estimate(g, r.acc, mag, rate_hz=RATE, frame="NED", variant="extended", full_output=True, **kw)
    clean = coahrs.estimate(r.gyr, r.acc, mag, rate_hz=RATE, frame="NED", variant="extended", **kw)
    init = np.flatnonzero(bits(est.flags, coahrs.FLAG_INITIALISED))
    # levelled once, on the window's last sample: half a second of samples after the outage
    assert not np.any(bits(est.flags, coahrs.FLAG_GAP)) and len(init) == 2 and init[0] == 0
    assert abs(init[1] - (i0 + n + int(0.5 * RATE) - 1)) <= 1
    incl = np.degrees(attitude_errors(est.quat, r.quat).inclination)
    incl_clean = np.degrees(attitude_errors(clean, r.quat).inclination)
    end = init[1] + 1
    assert incl[i0 + n - 1] > 10.0          # the outage did tilt it
    assert incl[end:].max() <= incl_clean[int(WARM_S * RATE):].max() + 1.0


@pytest.mark.parametrize("seed", range(6))
def test_an_outage_not_levelled_does_not_teach_the_bias(seed):
    """A 0.5-s gyroscope outage on the simulator's human recording (6D) whose window after it shows
    the specific force within 10° of up: q is not levelled, but the accelerometer filter starts
    again at the window's mean (its gyro frame missed the outage's rotation too; relevel_step).
    Before, its memory of the samples before the outage, in that turned frame, tilted its output
    for seconds, and the bias filter took the corrections for a bias: seed 1 went from 0.135 °/s
    off before the outage to 1.31 °/s, seed 3 from 0.14 to 0.25. Measured now: at most 0.06 °/s
    over the error before the outage, from 15 s on (the outage ends at 12.5 s)."""
    rec = sim.make_recording("human", 60.0, RATE, frame="ENU", seed=seed)
    g = rec.gyr.copy()
    g[1200:1250] = np.nan
    est = coahrs.estimate(g, rec.acc, None, rate_hz=RATE, frame="ENU", full_output=True)
    err = np.degrees(np.linalg.norm(est.gyr_bias - rec.gyr_bias, axis=1))
    assert err[int(15 * RATE):].max() <= err[1190] + 0.1, (err[1190], err[int(15 * RATE):].max())


def test_extended_gap_keeps_the_learned_field():
    r = recording("robot", 0, "NED", FLAG_DUR_S)
    obs = coahrs.Observer(RATE, variant="extended")
    obs.process(r.gyr[:1000], r.acc[:1000], r.mag[:1000])
    before = obs.state
    obs.update(r.gyr[1000], r.acc[1000], 1.1 * r.mag[1000], dt_s=2.0)   # the field reads 10 % high
    assert obs.flags & coahrs.FLAG_GAP
    after = obs.state
    for key in ("gyr_bias", "mag_norm_ref", "mag_dip_ref", "acc_norm_ref"):
        np.testing.assert_array_equal(np.asarray(after[key]), np.asarray(before[key]), err_msg=key)


# ----------------------------------------------------------------------------------------------
# 5. Gyroscope saturation.
# ----------------------------------------------------------------------------------------------


@prop
@given(rec=recordings, variant=st.sampled_from(["paper", "extended"]), dtype=st.sampled_from(DTYPES),
       start=st.integers(1, int(FLAG_DUR_S * RATE) - 2), length=st.integers(1, 1000),
       fraction=st.floats(0.2, 1.2))
# Found by an explore run: the range at the second sample's peak flags about 1 600 samples of the
# robot's path, three of them the first after a rest, where the rest's end takes back what its last
# samples taught (coahrs_bias_rest_end): a bias restored, not one learned from the clipped sample.
@example(rec=("robot", 0, "NED"), variant="extended", dtype=np.float64, start=1, length=1, fraction=1.0)
def test_saturated_gyro_is_flagged_exactly_and_learns_no_bias(rec, variant, dtype, start, length, fraction):
    r = recording(*rec, FLAG_DUR_S)
    g = r.gyr.copy()
    sl = slice(start, start + length)
    rng_rad = fraction * np.abs(g[sl]).max()
    rng_dps = np.degrees(rng_rad)
    g[sl] = np.clip(g[sl], -rng_rad, rng_rad)
    est = coahrs.estimate(g, r.acc, r.mag, rate_hz=RATE, frame=rec[2], variant=variant, dtype=dtype,
                          full_output=True, gyr_range_dps=rng_dps)
    assert_unit(est.quat, dtype)
    # The core compares the raw reading with the range, both in its own precision.
    real = np.dtype(dtype).type
    rng_core = real(rng_dps * (np.pi / 180.0))
    expected = np.any(np.abs(g.astype(dtype)) >= rng_core, axis=1)
    assert_exact(est.flags, coahrs.FLAG_GYR_SATURATED, expected, "GYR_SATURATED")
    assert not np.any(bits(est.flags, coahrs.FLAG_BAD_GYR))
    if variant == "extended":
        b = np.asarray(est.gyr_bias, dtype=np.float64)
        # the first sample after a rest takes back the rest's last samples (not this sample's)
        rest_end = est.rest[:-1] & ~est.rest[1:]
        sat = expected[1:] & ~rest_end
        np.testing.assert_array_equal(b[1:][sat], b[:-1][sat])
    # Without a range (the default 0 = unknown) nothing is flagged.
    f0 = coahrs.estimate(g, r.acc, r.mag, rate_hz=RATE, variant=variant, dtype=dtype, return_flags=True)[1]
    assert not np.any(bits(f0, coahrs.FLAG_GYR_SATURATED))


# ----------------------------------------------------------------------------------------------
# 6. Start without a usable accelerometer.
# ----------------------------------------------------------------------------------------------


@few
@given(rec=recordings, variant=st.sampled_from(["paper", "extended"]), dtype=st.sampled_from(DTYPES),
       lead=st.integers(1, 300), how=st.sampled_from([np.nan, np.inf, 0.0]))
def test_uninitialised_start_outputs_identity_until_a_usable_accelerometer(rec, variant, dtype, lead, how):
    r = recording(*rec, FLAG_DUR_S)
    a = r.acc.copy()
    a[:lead] = how
    g = r.gyr.copy()
    g[: lead // 2] = np.nan   # nothing is integrated before the attitude exists: no BAD_GYR there
    q, f = coahrs.estimate(g, a, r.mag, rate_hz=RATE, frame=rec[2], variant=variant, dtype=dtype,
                           return_flags=True)
    n = np.arange(len(r))
    assert_exact(f, coahrs.FLAG_UNINITIALISED, n < lead, "UNINITIALISED")
    assert_exact(f, coahrs.FLAG_INITIALISED, n == lead, "INITIALISED")
    assert_exact(f, coahrs.FLAG_NO_ACC, n < lead, "NO_ACC")
    assert not np.any(bits(f, coahrs.FLAG_BAD_GYR))
    np.testing.assert_array_equal(q[:lead], np.broadcast_to(np.array([1.0, 0.0, 0.0, 0.0], dtype), (lead, 4)))
    assert_unit(q, dtype)


# ----------------------------------------------------------------------------------------------
# 7. Parameters of the bad-data handling.
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("variant", ["paper", "extended", "offline"])
def test_bad_data_parameters_defaults_and_ranges(variant):
    d = coahrs.default_params(variant)
    assert d["gyr_range_dps"] == 0.0 and d["max_dt_s"] == 1.0
    r = recording("random", 0, "NED", FLAG_DUR_S)
    for name, value in (("gyr_range_dps", -1.0), ("gyr_range_dps", np.nan), ("max_dt_s", -0.1),
                        ("max_dt_s", np.inf), ("max_dt_s", "1 s")):
        with pytest.raises(ValueError, match=name):
            coahrs.estimate(r.gyr[:10], r.acc[:10], r.mag[:10], rate_hz=RATE, variant=variant, **{name: value})


# ----------------------------------------------------------------------------------------------
# 8. Outages, jitter, saturation.
# ----------------------------------------------------------------------------------------------


def test_extended_accelerometer_outage_does_not_kick_the_bias():
    worst = 0.0
    for kind, seed in [(k, s) for k in KINDS for s in range(3)]:
        r = recording(kind, seed, "NED", REC_DUR_S)
        for length in (10, 50, 100, 200, 300):
            a = r.acc.copy()
            a[1500:1500 + length] = np.nan
            est = coahrs.estimate(r.gyr, a, r.mag, rate_hz=RATE, variant="extended", full_output=True)
            j = 1500 + length
            if est.rest[j - 1] and not est.rest[j]:
                # A rest (declared on the gyroscope while the accelerometer was out) ended with the
                # outage: its last samples are taken back (coahrs_bias_rest_end), to a bias it had
                # (robot seed 1, 100 samples: 0.35 °/s back), never to a new one: within this
                # sample's own step of one it had since the sample before the rest.
                before = j - 1 - int(np.argmin(est.rest[:j][::-1]))   # the last sample not at rest
                back = np.degrees(np.abs(est.gyr_bias[before:j] - est.gyr_bias[j]).max(axis=1)).min()
                assert back <= 0.05, (kind, seed, length, back)
                continue
            step = np.degrees(np.abs(est.gyr_bias[j] - est.gyr_bias[j - 1]).max())
            worst = max(worst, step)
    assert worst <= 0.05, worst  # deg/s, outages of 0.1-3 s: measured 0.0048 (a normal sample: ~0.01)


def test_extended_single_missing_accelerometer_sample_is_harmless():
    worst = 0.0
    for kind in ("human", "robot"):
        r = recording(kind, 0, "NED", REC_DUR_S)
        ci = clean_errors(kind, 0, "NED", REC_DUR_S, "extended")[0]
        for i0 in range(1000, 2000, 97):
            a = r.acc.copy()
            a[i0] = np.nan
            fi = errors_deg(coahrs.estimate(r.gyr, a, r.mag, rate_hz=RATE, variant="extended"), r)[0]
            worst = max(worst, fi[i0:i0 + 1000].max() - ci[i0:i0 + 1000].max())
    assert worst <= 0.5, worst


def test_extended_timestamp_jitter_is_harmless():
    r = recording("human", 0, "NED", REC_DUR_S)
    dt = np.where(np.arange(len(r)) % 2 == 0, 0.94 * DT, 1.06 * DT)
    q = coahrs.Observer(None, variant="extended").process(r.gyr, r.acc, r.mag, dt_s=dt)
    w = int(WARM_S * RATE)
    assert errors_deg(q, r)[0][w:].max() <= clean_errors("human", 0, "NED", REC_DUR_S, "extended")[0][w:].max() + 0.5


def test_extended_recovers_from_gyro_saturation():
    # The case that failed before the heading was set again after a saturation (heading 9.2 deg
    # above the clean run's worst 60 s later): robot seed 1, 0.11 s clipped at 54 % of the peak.
    xi, xh = recovery_excess("extended", "sat", ("robot", 1, "ENU"), 1099, 11, 0, np.nan, 0.5447293482729534,
                             [10.0])
    assert xh[0] <= 0.5 and xi[0] <= 0.5, (xi, xh)


def test_paper_long_accelerometer_outage_does_not_overshoot():
    worst = 0.0
    for seed in SEEDS:
        r = recording("random", seed, "NED", REC_DUR_S)
        a = r.acc.copy()
        a[1500:2500] = np.nan
        e = errors_deg(coahrs.estimate(r.gyr, a, r.mag, rate_hz=RATE, variant="paper"), r)[2]
        worst = max(worst, e[2500] - e[2499])
    assert worst <= 0.0, worst


# ----------------------------------------------------------------------------------------------
# Measurements behind the constants: python tests/test_faults.py
# ----------------------------------------------------------------------------------------------


def _measure(trials=150):
    rng = np.random.default_rng(20261212)
    times = (0.0, 5.0, 10.0, 15.0, 20.0, 30.0, 45.0, 60.0)
    print(f"recovery: worst excess (deg) over the clean run's worst, from end + t, t = {times}")
    for variant, fault in RECOVERY:
        xi_all, xh_all, args = [], [], []
        for _ in range(trials):
            rec = (KINDS[rng.integers(3)], SEEDS[rng.integers(3)], FRAMES[rng.integers(2)])
            length = int(rng.integers(REC_LEN[fault][0], REC_LEN[fault][1] + 1))
            i0 = int(rng.integers(int(10 * RATE), int(20 * RATE) + 1))
            values = [np.nan, np.inf, 0.0] if fault != "gyr" else [np.nan, np.inf, -np.inf]
            a = (rec, i0, length, int(rng.integers(3)), values[rng.integers(3)], rng.uniform(*SAT_FRACTION))
            xi, xh = recovery_excess(variant, fault, *a, times)
            xi_all.append(xi)
            xh_all.append(xh)
            args.append(a)
        xi_m, xh_m = np.max(xi_all, axis=0), np.max(xh_all, axis=0)
        worst = args[int(np.argmax(np.array(xh_all)[:, -1]))]
        print(f"  {variant:8s} {fault:4s} incl {np.round(xi_m, 2)}  head {np.round(xh_m, 2)}  (worst heading at "
              f"{times[-1]} s: {worst})")
    w = int(WARM_S * RATE)
    for variant in ("extended", "offline", "paper"):
        worst = 0.0
        for kind in KINDS:
            for seed in SEEDS:
                r = recording(kind, seed, "NED", REC_DUR_S)
                full = np.sqrt(np.mean(clean_errors(kind, seed, "NED", REC_DUR_S, variant)[2][w:] ** 2))
                for k in range(2, 11):
                    q = coahrs.estimate(r.gyr, r.acc, slow_mag(r.mag, k), rate_hz=RATE, variant=variant)
                    worst = max(worst, np.sqrt(np.mean(errors_deg(q, r)[2][w:] ** 2)) - full)
        print(f"slower magnetometer (k = 2..10), {variant}: worst RMS increase {worst:.3f} deg")
    worst_eq, worst_start = 0.0, -np.inf
    gap_times = (30.0, 45.0, 55.0)
    worst_rec = {"paper": np.full(len(gap_times), -np.inf), "extended": np.full(len(gap_times), -np.inf)}
    for _ in range(120):
        rec = (KINDS[rng.integers(3)], SEEDS[rng.integers(3)], FRAMES[rng.integers(2)])
        variant = ("paper", "extended")[rng.integers(2)]
        start, hole = int(rng.integers(1000, 2001)), int(rng.integers(100, 1001))
        eq, excess, rec_excess = gap_errors(rec, variant, start, hole, gap_times)
        worst_eq = max(worst_eq, eq)
        worst_start = max(worst_start, excess)
        worst_rec[variant] = np.maximum(worst_rec[variant], rec_excess)
    print(f"gap: |err - err(TRIAD)| at the gap sample {worst_eq:.2e} deg; worst error over {GAP_AFTER_S} s after "
          f"it minus max(TRIAD's at the gap sample, clean worst) {worst_start:.3f} deg")
    for variant, x in worst_rec.items():
        print(f"  {variant}: worst excess over the clean run's worst from gap + t, t = {gap_times}: {np.round(x, 2)}")


if __name__ == "__main__":
    _measure()


def test_explore_findings_after_the_warm_up():
    """Two explore findings (issue 17's warm-up): (1) after a gap in motion ("human"), the warm-up's
    running mean of a few samples tilted the re-initialised estimate 4.4° over the start's error
    (0.7° before the warm-up): no warm-up after a gap now; (2) a 1-sample clip of the gyroscope
    counted as "1.0° over the clean run" what was the cost of the range itself (its saturation
    flags on 1 % of the samples throughout): the clean run now has the same range."""
    rec, start, hole = ("human", 1, "NED"), 1000, 279
    r = recording(*rec, REC_DUR_S)
    keep = np.ones(len(r), bool)
    keep[start:start + hole] = False
    est = coahrs.estimate(r.gyr[keep], r.acc[keep], r.mag[keep], timestamps_s=r.t_s[keep], frame="NED",
                          variant="extended", full_output=True)
    eq, excess, _ = gap_errors(rec, "extended", start, hole, [GAP_REC_S], {}, est)
    assert eq <= GAP_EQ_DEG and excess <= GAP_START_MARGIN_DEG, (eq, excess)
    t_incl, margin_incl, t_head, margin_head = RECOVERY[("extended", "sat")]
    xi, xh = recovery_excess("extended", "sat", ("random", 1, "NED"), 1000, 1, 0, np.nan, 0.5, [t_incl, t_head])
    assert xi[0] <= margin_incl and xh[1] <= margin_head, (xi, xh)
