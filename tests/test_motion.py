"""Tests of :mod:`coahrs.motion`: linear acceleration, static/dynamic body acceleration, ODBA, VeDBA.

The truth comes from the simulator (noise-free specific force of analytic trajectories) or from
random rotations with an analytic linear acceleration, built with ``quat_to_matrix`` rather than
with the ``quat_rotate`` the module uses, so the two sides do not share code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, strategies as st
from hypothesis.extra import numpy as hnp
from profiles import examples

from coahrs import sim
from coahrs.frames import change_frame, frame_matrix
from coahrs.motion import (
    __all__ as MOTION_ALL,
    dynamic_body_acceleration,
    linear_acceleration,
    odba,
    static_acceleration,
    up_vector,
    vedba,
)
from coahrs.quaternion import quat_conj, quat_rotate, quat_to_matrix

seeds = st.integers(0, 2**32 - 1)
frames = st.sampled_from(sim.FRAMES)
gravities = st.floats(9.7, 9.9)
finite = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)
vec3 = hnp.arrays(float, 3, elements=finite)
quat_elems = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
quats = hnp.arrays(float, 4, elements=quat_elems).filter(lambda q: np.linalg.norm(q) > 1e-3)

fast = examples(30)
few = examples(12)

MOVING = {
    "robot": lambda d, r, f, s: sim.robot_path(d, r, frame=f, seed=s, max_acc_mps2=8.0),
    "human": lambda d, r, f, s: sim.human_segment(d, r, frame=f, seed=s, segment_length_m=0.4),
    "random": lambda d, r, f, s: sim.random_rotation(d, r, frame=f, seed=s, translation_m=0.2,
                                                     translation_freq_hz=(0.5, 3.0)),
}


def _unit(q):
    return np.asarray(q, float) / np.linalg.norm(q, axis=-1, keepdims=True)


def _specific_force(q, a_lin_e, g, frame):
    """``acc = R(q)ᵀ (a_lin + g u)`` with R from quat_to_matrix (independent of quat_rotate)."""
    r = quat_to_matrix(q)
    u = np.array([0.0, 0.0, -1.0]) if frame == "NED" else np.array([0.0, 0.0, 1.0])
    return np.einsum("...ji,...j->...i", r, np.asarray(a_lin_e) + g * u)


def test_exports():
    assert set(MOTION_ALL) == {"up_vector", "linear_acceleration", "static_acceleration",
                               "dynamic_body_acceleration", "odba", "vedba"}
    np.testing.assert_array_equal(up_vector("NED"), [0.0, 0.0, -1.0])
    np.testing.assert_array_equal(up_vector("enu"), [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(up_vector("NWU"), [0.0, 0.0, 1.0])


# ----------------------------------------------------------------------------------------------
# Linear acceleration
# ----------------------------------------------------------------------------------------------


@few
@given(kind=st.sampled_from(sorted(MOVING)), seed=seeds, frame=frames, g=gravities)
def test_recovers_simulated_linear_acceleration(kind, seed, frame, g):
    traj = MOVING[kind](3.0, 50.0, frame, seed)
    assert np.max(np.abs(traj.acc_lin)) > 0.05  # the motion really accelerates
    rec = sim.simulate(traj, sensor=None, gravity_mps2=g, seed=seed)
    a_e = linear_acceleration(rec.quat, rec.acc, frame=frame, gravity_m_s2=g)
    a_s = linear_acceleration(rec.quat, rec.acc, frame=frame, in_frame="sensor", gravity_m_s2=g)
    np.testing.assert_allclose(a_e, traj.acc_lin, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a_s, quat_rotate(quat_conj(traj.quat), traj.acc_lin), rtol=0, atol=1e-12)
    # The orientation method of DBA is the sensor-frame linear acceleration.
    np.testing.assert_array_equal(
        dynamic_body_acceleration(rec.acc, quat=rec.quat, frame=frame, gravity_m_s2=g), a_s)


@fast
@given(q=quats, a_lin=vec3, frame=frames, g=gravities)
def test_recovers_analytic_linear_acceleration_single_sample(q, a_lin, frame, g):
    acc = _specific_force(_unit(q), a_lin, g, frame)
    a_e = linear_acceleration(q, acc, frame=frame, gravity_m_s2=g)  # q need not be unit
    a_s = linear_acceleration(q, acc, frame=frame, in_frame="SENSOR", gravity_m_s2=g)
    assert a_e.shape == a_s.shape == (3,)
    np.testing.assert_allclose(a_e, a_lin, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a_s, quat_to_matrix(q).T @ a_lin, rtol=0, atol=1e-11)
    # q and −q are the same attitude.
    np.testing.assert_allclose(linear_acceleration(-q, acc, frame=frame, gravity_m_s2=g), a_e, atol=1e-12)


@fast
@given(seed=seeds, frame=frames, g=gravities)
def test_zero_at_rest(seed, frame, g):
    rec = sim.simulate(sim.stationary(1.0, 50.0, frame=frame, seed=seed), sensor=None, gravity_mps2=g)
    for in_frame in ("earth", "sensor"):
        out = linear_acceleration(rec.quat, rec.acc, frame=frame, in_frame=in_frame, gravity_m_s2=g)
        np.testing.assert_allclose(out, 0.0, atol=1e-13)
    np.testing.assert_allclose(dynamic_body_acceleration(rec.acc, rate_hz=50.0, window_s=0.5), 0.0, atol=1e-12)
    np.testing.assert_allclose(dynamic_body_acceleration(rec.acc, quat=rec.quat, frame=frame, gravity_m_s2=g),
                               0.0, atol=1e-13)


@fast
@given(q=hnp.arrays(float, (5, 4), elements=quat_elems).filter(lambda q: np.all(np.linalg.norm(q, axis=1) > 1e-3)),
       acc=hnp.arrays(float, (5, 3), elements=finite), frame=st.sampled_from(("NED", "ENU", "NWU")))
def test_earth_and_sensor_results_are_rotations_of_each_other(q, acc, frame):
    a_e = linear_acceleration(q, acc, frame=frame)
    a_s = linear_acceleration(q, acc, frame=frame, in_frame="sensor")
    np.testing.assert_allclose(a_e, np.einsum("nij,nj->ni", quat_to_matrix(q), a_s), atol=1e-11)
    np.testing.assert_allclose(np.linalg.norm(a_e, axis=1), np.linalg.norm(a_s, axis=1), atol=1e-11)
    # A stack gives row by row what single samples give.
    for i in range(5):
        np.testing.assert_allclose(linear_acceleration(q[i], acc[i], frame=frame), a_e[i], atol=1e-12)


@few
@given(kind=st.sampled_from(sorted(MOVING)), seed=seeds)
def test_same_motion_in_ned_enu_nwu(kind, seed):
    ned = sim.simulate(MOVING[kind](2.0, 40.0, "NED", seed), sensor=None)
    enu = sim.simulate(MOVING[kind](2.0, 40.0, "ENU", seed), sensor=None)
    np.testing.assert_allclose(enu.acc, ned.acc, atol=1e-12)  # same sensor signals
    g = 9.81
    s_ned = linear_acceleration(ned.quat, ned.acc, frame="NED", in_frame="sensor", gravity_m_s2=g)
    s_enu = linear_acceleration(enu.quat, enu.acc, frame="ENU", in_frame="sensor", gravity_m_s2=g)
    np.testing.assert_allclose(s_enu, s_ned, atol=1e-12)  # the sensor frame does not depend on it
    e_ned = linear_acceleration(ned.quat, ned.acc, frame="NED", gravity_m_s2=g)
    e_enu = linear_acceleration(enu.quat, enu.acc, frame="ENU", gravity_m_s2=g)
    np.testing.assert_allclose(e_enu, e_ned @ frame_matrix("NED", "ENU").T, atol=1e-12)
    q_nwu = change_frame(ned.quat, "NED", "NWU")
    e_nwu = linear_acceleration(q_nwu, ned.acc, frame="NWU", gravity_m_s2=g)
    np.testing.assert_allclose(e_nwu, e_ned @ frame_matrix("NED", "NWU").T, atol=1e-12)


def test_wrong_frame_or_gravity_sign_is_not_zero_at_rest():
    # Guards the sign convention: a resting NED-aligned sensor reads +g on its up axis (−z).
    acc = [0.0, 0.0, -9.80665]
    np.testing.assert_array_equal(linear_acceleration([1.0, 0, 0, 0], acc), [0.0, 0.0, 0.0])
    np.testing.assert_allclose(linear_acceleration([1.0, 0, 0, 0], acc, frame="ENU"), [0, 0, -2 * 9.80665])
    # Units of g: gravity_m_s2=1.
    np.testing.assert_allclose(linear_acceleration([1.0, 0, 0, 0], [0.5, 0, -1.0], gravity_m_s2=1.0), [0.5, 0, 0])


def test_nan_and_zero_quaternion_rows_propagate():
    rec = sim.simulate(MOVING["random"](1.0, 50.0, "NED", 3), sensor=None, gravity_mps2=9.80665)
    q = rec.quat.copy()
    q[5] = np.nan
    q[7, 2] = np.inf
    q[9] = 0.0
    acc = rec.acc.copy()
    acc[11, 1] = np.nan
    bad = [5, 7, 9, 11]
    good = np.setdiff1d(np.arange(len(q)), bad)
    for in_frame in ("earth", "sensor"):
        out = linear_acceleration(q, acc, in_frame=in_frame)
        assert out.shape == acc.shape
        assert np.all(np.isnan(out[[5, 7, 9]]))
        assert np.isnan(out[11]).any()
        ref = linear_acceleration(rec.quat, rec.acc, in_frame=in_frame)
        np.testing.assert_array_equal(out[good], ref[good])
    # A gap in a single sample gives a NaN sample.
    assert np.all(np.isnan(linear_acceleration([np.nan, 0, 0, 0], [0.0, 0.0, 1.0])))


def test_single_sample_broadcasts_against_a_stack():
    rec = sim.simulate(MOVING["robot"](2.0, 20.0, "ENU", 11), sensor=None, gravity_mps2=9.80665)
    q0 = rec.quat[0]
    np.testing.assert_allclose(linear_acceleration(q0, rec.acc, frame="ENU"),
                               np.stack([linear_acceleration(q0, a, frame="ENU") for a in rec.acc]), atol=1e-13)
    np.testing.assert_allclose(linear_acceleration(rec.quat, rec.acc[0], frame="ENU", in_frame="sensor"),
                               np.stack([linear_acceleration(q, rec.acc[0], frame="ENU", in_frame="sensor")
                                         for q in rec.quat]), atol=1e-13)
    assert linear_acceleration(np.empty((0, 4)), np.empty((0, 3))).shape == (0, 3)


# ----------------------------------------------------------------------------------------------
# Running-mean static and dynamic body acceleration
# ----------------------------------------------------------------------------------------------


@fast
@given(rate_hz=st.floats(50.0, 400.0), window_s=st.floats(1.0, 4.0), f_window=st.floats(5.0, 40.0),
       amp=hnp.arrays(float, 3, elements=st.floats(0.1, 20.0)),
       phase=hnp.arrays(float, 3, elements=st.floats(0.0, 2 * np.pi)),
       static=vec3, slope=hnp.arrays(float, 3, elements=st.floats(-0.5, 0.5)))
def test_running_mean_dba_recovers_a_fast_sinusoid(rate_hz, window_s, f_window, amp, phase, static, slope):
    f = f_window / window_s  # the window holds f_window ≥ 5 periods
    if f > 0.4 * rate_hz:
        f = 0.4 * rate_hz
    n = int(3 * window_s * rate_hz) + 1
    t = np.arange(n) / rate_hz
    wave = amp * np.sin(2 * np.pi * f * t[:, None] + phase)
    acc = static + slope * t[:, None] + wave  # slow (linear) static part + fast dynamic part
    dba = dynamic_body_acceleration(acc, rate_hz=rate_hz, window_s=window_s)
    k = int(np.floor(0.5 * window_s * rate_hz + 0.5))
    m = 2 * k + 1
    # Exact bound of the running mean of a sinusoid over m samples: |sin(π f m Δt) / (m sin(π f Δt))|.
    leak = amp / (m * np.sin(np.pi * f / rate_hz))
    inner = slice(k, n - k)  # full centred windows: the linear trend is removed exactly
    err = np.abs(dba[inner] - wave[inner])
    assert np.all(err <= leak * (1 + 1e-9) + 1e-9)
    recovered_amp = np.max(np.abs(dba[inner]), axis=0)
    assert np.all(np.abs(recovered_amp - amp) <= leak * (1 + 1e-9) + 1e-9 + amp * (1 - np.cos(np.pi * f / rate_hz)))
    assert np.all(leak <= amp * 0.08)  # i.e. the amplitude is recovered within 8 %
    np.testing.assert_allclose(static_acceleration(acc, rate_hz=rate_hz, window_s=window_s) + dba, acc, atol=1e-12)


def test_running_mean_with_whole_periods_is_exact():
    rate_hz, window_s = 100.0, 2.0  # k = 100, 201 samples per window
    f = 7 * rate_hz / 201  # exactly 7 periods per window
    t = np.arange(1000) / rate_hz
    wave = np.column_stack([2.0 * np.sin(2 * np.pi * f * t), 0.5 * np.cos(2 * np.pi * f * t), 0 * t])
    acc = wave + [0.0, -3.0, 9.3]
    dba = dynamic_body_acceleration(acc, rate_hz=rate_hz, window_s=window_s)
    np.testing.assert_allclose(dba[100:-100], wave[100:-100], atol=1e-12)
    amp = np.max(np.abs(dba[100:-100]), axis=0)
    np.testing.assert_allclose(amp[:2], [2.0, 0.5], rtol=2e-3)


def test_static_acceleration_edges_shrink_the_window():
    rng = np.random.default_rng(0)
    acc = rng.normal(size=(50, 3))
    st_ = static_acceleration(acc, rate_hz=10.0, window_s=1.0)  # k = 5
    for i in (0, 3, 25, 46, 49):
        lo, hi = max(0, i - 5), min(49, i + 5) + 1
        np.testing.assert_allclose(st_[i], acc[lo:hi].mean(axis=0), atol=1e-13)
    # A constant is reproduced everywhere, edges included; a window longer than the record is its mean.
    const = np.tile([1.0, -2.0, 9.8], (7, 1))
    np.testing.assert_allclose(static_acceleration(const, rate_hz=10.0), const, rtol=1e-15)
    np.testing.assert_allclose(static_acceleration(acc, rate_hz=10.0, window_s=100.0), np.tile(acc.mean(0), (50, 1)),
                               atol=1e-13)
    assert static_acceleration(np.empty((0, 3)), rate_hz=10.0).shape == (0, 3)


def test_static_acceleration_skips_gaps():
    rng = np.random.default_rng(1)
    acc = rng.normal(size=(40, 3)) + [0.0, 0.0, 9.8]
    gap = acc.copy()
    gap[10, 0] = np.nan
    gap[20:23] = np.nan
    st_ = static_acceleration(gap, rate_hz=10.0, window_s=1.0)
    assert np.all(np.isfinite(st_))
    np.testing.assert_allclose(st_[12, 0], np.nanmean(gap[7:18, 0]), atol=1e-13)
    np.testing.assert_allclose(st_[12, 1], acc[7:18, 1].mean(), atol=1e-13)
    dba = dynamic_body_acceleration(gap, rate_hz=10.0, window_s=1.0)
    assert np.isnan(dba[10, 0]) and np.all(np.isnan(dba[20:23]))
    assert np.isnan(odba(dba)[10]) and np.isnan(vedba(dba)[21]) and np.isfinite(odba(dba)[30])
    # A window with no data at all gives NaN.
    allgap = np.full((20, 3), np.nan)
    allgap[0] = 1.0
    assert np.all(np.isnan(static_acceleration(allgap, rate_hz=10.0, window_s=1.0)[10:]))


def test_methods_differ_on_sustained_acceleration():
    # A 10 s constant forward acceleration at fixed attitude: the running mean calls it static.
    n, rate_hz = 2000, 100.0
    a_lin = np.zeros((n, 3))
    a_lin[500:1500, 0] = 2.0
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    acc = _specific_force(q, a_lin, 9.80665, "NED")
    by_quat = dynamic_body_acceleration(acc, quat=q)
    by_mean = dynamic_body_acceleration(acc, rate_hz=rate_hz, window_s=2.0)
    np.testing.assert_allclose(by_quat, a_lin, atol=1e-12)
    np.testing.assert_allclose(by_mean[700:1300], 0.0, atol=1e-12)


# ----------------------------------------------------------------------------------------------
# ODBA and VeDBA
# ----------------------------------------------------------------------------------------------


@fast
@given(dba=hnp.arrays(float, st.tuples(st.integers(0, 20), st.just(3)),
                      elements=st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)))
def test_odba_vedba_inequalities(dba):
    o, v = odba(dba), vedba(dba)
    assert o.shape == v.shape == (dba.shape[0],)
    assert np.all(v >= 0.0)
    tiny = 1e-300  # subnormal inputs carry only a few significant bits
    assert np.all(v <= o * (1 + 1e-12) + tiny)
    assert np.all(o / np.sqrt(3.0) <= v * (1 + 1e-12) + tiny)
    np.testing.assert_allclose(v, [math.hypot(*row) for row in dba], rtol=1e-12, atol=tiny)  # no underflow either


def test_odba_vedba_values():
    dba = np.array([[1.0, -2.0, 2.0], [0.0, 0.0, 0.0], [-3.0, 0.0, 4.0], [1.0, 1.0, 1.0]])
    np.testing.assert_allclose(odba(dba), [5.0, 0.0, 7.0, 3.0])
    np.testing.assert_allclose(vedba(dba), [3.0, 0.0, 5.0, np.sqrt(3.0)])
    assert odba([1.0, -2.0, 2.0]) == 5.0 and vedba([1.0, -2.0, 2.0]) == 3.0
    assert np.isfinite(vedba([1e300, 1e300, 1e300]))  # no overflow


@fast
@given(q=quats, dba=vec3)
def test_vedba_is_rotation_invariant(q, dba):
    rotated = quat_to_matrix(q) @ dba
    np.testing.assert_allclose(vedba(rotated), vedba(dba), rtol=1e-12, atol=1e-12)


# ----------------------------------------------------------------------------------------------
# Bad input
# ----------------------------------------------------------------------------------------------

Q = np.tile([1.0, 0.0, 0.0, 0.0], (5, 1))
A = np.tile([0.0, 0.0, -9.8], (5, 1))

BAD = [
    ("quat", lambda: linear_acceleration(np.ones((5, 3)), A)),
    ("quat", lambda: linear_acceleration(np.ones((5, 4, 1)), A)),
    ("quat", lambda: linear_acceleration("abcd", A)),
    ("quat", lambda: linear_acceleration(Q.astype(complex), A)),
    ("acc", lambda: linear_acceleration(Q, np.ones((5, 4)))),
    ("acc", lambda: linear_acceleration(Q, [[1.0, 2.0, 3.0], [1.0, 2.0]])),
    ("acc", lambda: linear_acceleration(Q, A > 0)),
    ("acc.shape=(4, 3)", lambda: linear_acceleration(Q, A[:4])),
    ("frame='XYZ'", lambda: linear_acceleration(Q, A, frame="XYZ")),
    ("frame=None", lambda: linear_acceleration(Q, A, frame=None)),
    ("in_frame='body'", lambda: linear_acceleration(Q, A, in_frame="body")),
    ("gravity_m_s2=-9.8", lambda: linear_acceleration(Q, A, gravity_m_s2=-9.8)),
    ("gravity_m_s2=nan", lambda: linear_acceleration(Q, A, gravity_m_s2=float("nan"))),
    ("gravity_m_s2='g'", lambda: linear_acceleration(Q, A, gravity_m_s2="g")),
    ("gravity_m_s2=True", lambda: linear_acceleration(Q, A, gravity_m_s2=True)),
    ("rate_hz=None", lambda: static_acceleration(A, rate_hz=None)),
    ("rate_hz=0", lambda: static_acceleration(A, rate_hz=0)),
    ("rate_hz=inf", lambda: static_acceleration(A, rate_hz=float("inf"))),
    ("window_s=-1", lambda: static_acceleration(A, rate_hz=100.0, window_s=-1)),
    ("window_s=0.005", lambda: static_acceleration(A, rate_hz=100.0, window_s=0.005)),
    ("acc.shape=(3,)", lambda: static_acceleration(A[0], rate_hz=100.0)),
    ("acc", lambda: static_acceleration(np.ones((5, 2)), rate_hz=100.0)),
    ("rate_hz=None", lambda: dynamic_body_acceleration(A)),
    ("window_s=0", lambda: dynamic_body_acceleration(A, rate_hz=100.0, window_s=0)),
    ("quat.shape=(4, 4)", lambda: dynamic_body_acceleration(A, quat=Q[:4])),
    ("quat.shape=(4,)", lambda: dynamic_body_acceleration(A, quat=Q[0])),
    ("acc.shape=(3,)", lambda: dynamic_body_acceleration(A[0], quat=Q)),
    ("frame='ned2'", lambda: dynamic_body_acceleration(A, quat=Q, frame="ned2")),
    ("gravity_m_s2=0", lambda: dynamic_body_acceleration(A, quat=Q, gravity_m_s2=0)),
    ("dba", lambda: odba(np.ones((5, 2)))),
    ("dba", lambda: vedba(np.ones(4))),
    ("dba", lambda: odba(["a", "b", "c"])),
    ("frame=7", lambda: up_vector(7)),
]


@pytest.mark.parametrize("needle, call", BAD, ids=[f"{i}-{b[0]}" for i, b in enumerate(BAD)])
def test_bad_input_raises_value_error_naming_the_argument(needle, call):
    with pytest.raises(ValueError) as info:
        call()
    assert needle in str(info.value)
