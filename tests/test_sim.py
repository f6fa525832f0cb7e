"""Tests of the simulator, :mod:`coahrs.sim`.

Each test checks a property the filter tests rely on: the truth is self-consistent (gyro ↔
quaternion, acceleration ↔ position), the measurement equations follow the project conventions
(specific force, field inclination, NED/ENU), the motions stay within the paper's ranges, and the
noise and bias are the ones the SensorModel states.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, strategies as st
from profiles import examples

from coahrs import sim
from coahrs.quaternion import quat_angle, quat_conj, quat_from_rotvec, quat_mul, quat_rotate, quat_to_matrix

GENERATORS = {
    "robot": sim.robot_path,
    "human": sim.human_segment,
    "random": sim.random_rotation,
}
MOVING = sorted(GENERATORS)

seeds = st.integers(0, 2**32 - 1)
frames = st.sampled_from(sim.FRAMES)
kinds = st.sampled_from(MOVING)
rates = st.floats(20.0, 1000.0, allow_nan=False, allow_infinity=False)

fast = examples(25)
few = examples(10)


def _gen(kind, duration_s, rate_hz, frame, seed, **kw):
    if kind == "random":
        kw.setdefault("translation_m", 0.1)  # exercise the optional translation as well
    return GENERATORS[kind](duration_s, rate_hz, frame=frame, seed=seed, **kw)


def _rel_rot_angle(a, b):
    """Angle (rad) of the rotation between two attitude stacks, blind to the q / −q sign."""
    return quat_angle(quat_mul(quat_conj(a), b))


# ----------------------------------------------------------------------------------------------
# Truth self-consistency
# ----------------------------------------------------------------------------------------------


@fast
@given(kind=kinds, seed=seeds, rate_hz=rates, frame=frames)
def test_gyro_is_exact_zero_order_hold_of_quaternion(kind, seed, rate_hz, frame):
    tr = _gen(kind, 3.0, rate_hz, frame, seed)
    pred = quat_mul(tr.quat[:-1], quat_from_rotvec(tr.gyr[1:] * tr.dt_s))
    assert np.max(np.abs(pred - tr.quat[1:])) < 1e-12
    np.testing.assert_array_equal(tr.gyr[0], tr.gyr[1])
    assert np.allclose(np.linalg.norm(tr.quat, axis=1), 1.0, atol=1e-13)
    # No sign flips between consecutive samples.
    assert np.all(np.einsum("ij,ij->i", tr.quat[1:], tr.quat[:-1]) >= 0.0)


@few
@given(kind=kinds, seed=seeds, frame=frames)
def test_integrating_true_gyro_reproduces_the_attitude(kind, seed, frame):
    """What a filter's prediction step does, over a whole recording: no drift from the truth.

    q_k = q_0 ⊗ δ_1 ⊗ … ⊗ δ_k, δ_i = exp(½ ω_i Δt), as a prefix product (Hillis–Steele: log₂ N
    vectorised steps, normalised after each): the filter's product grouped differently, the same
    to rounding (both ~1e-14 here), and 25 times faster than the sample loop, so that the explore
    run's 20 000 examples take minutes."""
    tr = _gen(kind, 20.0, 100.0, frame, seed)
    prod = quat_from_rotvec(tr.gyr[1:] * tr.dt_s)
    shift = 1
    while shift < len(prod):
        prod[shift:] = quat_mul(prod[:-shift], prod[shift:])  # earlier increments on the left
        prod /= np.linalg.norm(prod, axis=1, keepdims=True)
        shift *= 2
    q = quat_mul(np.broadcast_to(tr.quat[0], prod.shape), prod)
    assert float(np.max(_rel_rot_angle(q, tr.quat[1:]))) < 1e-10


@few
@given(kind=kinds, seed=seeds, frame=frames)
def test_acc_lin_is_second_derivative_of_position(kind, seed, frame):
    tr = _gen(kind, 10.0, 1000.0, frame, seed)
    fd = (tr.pos[2:] - 2.0 * tr.pos[1:-1] + tr.pos[:-2]) * tr.rate_hz**2
    scale = max(1.0, np.abs(tr.acc_lin).max())
    # Central differences are O(dt²) for smooth motion; the robot's cycloidal moves have a jerk
    # step at each start and end, which costs O(jerk · dt) in the samples around it.
    tol = 1e-2 if kind == "robot" else 1e-4
    assert np.max(np.abs(fd - tr.acc_lin[1:-1])) < tol * scale


@few
@given(kind=kinds, seed=seeds, frame=frames)
def test_same_seed_is_the_same_motion_at_every_rate(kind, seed, frame):
    trs = {r: _gen(kind, 3.0, r, frame, seed) for r in (50, 100, 286, 1000)}
    ref = trs[1000]
    for r, tr in trs.items():
        # Common instants of 50, 100, 286 and 1000 Hz: multiples of 0.5 s.
        i_tr = np.arange(0, len(tr), r // 2)
        i_ref = np.arange(0, len(ref), 500)[: len(i_tr)]
        np.testing.assert_array_equal(tr.t_s[i_tr], ref.t_s[i_ref])
        assert np.max(_rel_rot_angle(tr.quat[i_tr], ref.quat[i_ref])) < 1e-12
        np.testing.assert_allclose(tr.pos[i_tr], ref.pos[i_ref], atol=1e-12)
        np.testing.assert_allclose(tr.acc_lin[i_tr], ref.acc_lin[i_ref], atol=1e-10)


def test_different_seeds_give_different_motions():
    a = sim.human_segment(2.0, 100.0, seed=1)
    b = sim.human_segment(2.0, 100.0, seed=2)
    assert np.max(_rel_rot_angle(a.quat, b.quat)) > 0.1


def test_to_frame_round_trip_is_exact():
    tr = sim.robot_path(5.0, 100.0, seed=3)
    back = tr.to_frame("ENU").to_frame("NED")
    np.testing.assert_allclose(back.quat, tr.quat, atol=1e-15)  # the same sign, not −q
    np.testing.assert_array_equal(back.pos, tr.pos)
    np.testing.assert_array_equal(back.gyr, tr.gyr)


# ----------------------------------------------------------------------------------------------
# NED / ENU
# ----------------------------------------------------------------------------------------------


@fast
@given(kind=st.sampled_from(MOVING + ["static"]), seed=seeds)
def test_ned_and_enu_are_the_same_physical_motion(kind, seed):
    gen = sim.stationary if kind == "static" else GENERATORS[kind]
    ned = gen(3.0, 100.0, frame="NED", seed=seed)
    enu = gen(3.0, 100.0, frame="ENU", seed=seed)
    q_t = np.array([0.0, 1.0, 1.0, 0.0]) / np.sqrt(2.0)
    np.testing.assert_allclose(enu.quat, quat_mul(q_t, ned.quat), atol=1e-12)
    t_mat = quat_to_matrix(q_t)  # maps NED coordinates to ENU coordinates
    np.testing.assert_allclose(t_mat @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)  # north
    np.testing.assert_allclose(t_mat @ [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], atol=1e-15)  # down
    np.testing.assert_allclose(enu.pos, ned.pos @ t_mat.T, atol=1e-12)
    np.testing.assert_allclose(enu.acc_lin, ned.acc_lin @ t_mat.T, atol=1e-12)
    np.testing.assert_allclose(enu.gyr, ned.gyr, atol=1e-12)

    m_ned = sim.simulate(ned, seed=seed)
    m_enu = sim.simulate(enu, seed=seed)
    for name in ("gyr", "acc", "mag", "gyr_bias"):
        np.testing.assert_allclose(getattr(m_enu, name), getattr(m_ned, name), atol=1e-12, err_msg=name)
    np.testing.assert_allclose(m_enu.mag_ref, t_mat @ m_ned.mag_ref, atol=1e-15)
    np.testing.assert_allclose(m_enu.gravity_ref, t_mat @ m_ned.gravity_ref, atol=1e-15)


def test_reference_vectors_follow_the_conventions():
    th = np.deg2rad(60.0)
    np.testing.assert_allclose(sim.magnetic_field_vector("NED", 0.5, 60.0), 0.5 * np.array([np.cos(th), 0, np.sin(th)]))
    np.testing.assert_allclose(sim.magnetic_field_vector("ENU", 0.5, 60.0), 0.5 * np.array([0, np.cos(th), -np.sin(th)]))
    np.testing.assert_array_equal(sim.gravity_vector("NED"), [0.0, 0.0, 9.81])
    np.testing.assert_array_equal(sim.gravity_vector("ENU"), [0.0, 0.0, -9.81])


# ----------------------------------------------------------------------------------------------
# Measurement equations (noise-free)
# ----------------------------------------------------------------------------------------------


@fast
@given(kind=kinds, seed=seeds, frame=frames, g=st.floats(9.7, 9.9))
def test_noise_free_accelerometer_is_specific_force(kind, seed, frame, g):
    tr = _gen(kind, 3.0, 100.0, frame, seed)
    m = sim.simulate(tr, sensor=None, gravity_mps2=g, seed=seed)
    g_n = np.array([0.0, 0.0, g if frame == "NED" else -g])
    rt = np.swapaxes(quat_to_matrix(tr.quat), -1, -2)  # R(q)ᵀ: earth → body
    expected = np.einsum("nij,nj->ni", rt, tr.acc_lin - g_n)
    np.testing.assert_allclose(m.acc, expected, atol=1e-12)
    np.testing.assert_array_equal(m.gyr, tr.gyr)
    np.testing.assert_array_equal(m.gyr_bias, 0.0)


@pytest.mark.parametrize("frame", sim.FRAMES)
def test_level_sensor_at_rest_reads_plus_g_up(frame):
    # Identity attitude: body axes = earth axes; earth "up" is −z in NED and +z in ENU.
    tr = sim.stationary(1.0, 100.0, frame=frame, start_quat=[1.0, 0.0, 0.0, 0.0])
    m = sim.simulate(tr, sensor=sim.SensorModel.ideal())
    up = -9.81 if frame == "NED" else 9.81
    np.testing.assert_allclose(m.acc, np.tile([0.0, 0.0, up], (len(tr), 1)), atol=1e-12)


@fast
@given(seed=seeds, frame=frames)
def test_any_sensor_axis_pointing_up_reads_plus_g(seed, frame):
    tr = sim.stationary(0.5, 100.0, frame=frame, seed=seed)
    m = sim.simulate(tr, sensor=None)
    up_n = np.array([0.0, 0.0, -1.0 if frame == "NED" else 1.0])
    up_b = quat_to_matrix(tr.quat[0]).T @ up_n  # the body direction that points up
    np.testing.assert_allclose(m.acc @ up_b, 9.81, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(m.acc, axis=1), 9.81, atol=1e-12)


@fast
@given(seed=seeds, frame=frames, norm=st.floats(0.01, 100.0), inc=st.floats(-89.0, 89.0))
def test_noise_free_magnetometer_has_requested_norm_and_dip(seed, frame, norm, inc):
    tr = sim.stationary(0.5, 50.0, frame=frame, seed=seed)
    m = sim.simulate(tr, sensor=None, field_norm=norm, inclination_deg=inc)
    np.testing.assert_allclose(np.linalg.norm(m.mag, axis=1), norm, rtol=1e-12)
    # Dip from the sensor signals alone: at rest acc points up, and a positive dip points down.
    cos_up = np.einsum("ij,ij->i", m.mag, m.acc) / (np.linalg.norm(m.mag, axis=1) * np.linalg.norm(m.acc, axis=1))
    dip = np.rad2deg(np.arcsin(-cos_up))
    np.testing.assert_allclose(dip, inc, atol=1e-9)


@few
@given(kind=kinds, seed=seeds, frame=frames)
def test_magnetometer_while_moving_keeps_norm_and_dip(kind, seed, frame):
    tr = _gen(kind, 3.0, 100.0, frame, seed)
    m = sim.simulate(tr, sensor=None, field_norm=0.5, inclination_deg=60.0)
    np.testing.assert_allclose(np.linalg.norm(m.mag, axis=1), 0.5, rtol=1e-12)
    down_n = np.array([0.0, 0.0, 1.0 if frame == "NED" else -1.0])
    down_b = np.einsum("nji,j->ni", quat_to_matrix(tr.quat), down_n)
    np.testing.assert_allclose(np.einsum("ij,ij->i", m.mag, down_b), 0.5 * np.sin(np.deg2rad(60.0)), atol=1e-12)


def test_defaults_are_the_papers_field():
    m = sim.make_recording("static", 1.0, 100.0, seed=0, sensor=None)
    assert m.field_norm == 0.5 and m.inclination_deg == 60.0
    np.testing.assert_allclose(np.linalg.norm(m.mag, axis=1), 0.5)


# ----------------------------------------------------------------------------------------------
# Motion ranges
# ----------------------------------------------------------------------------------------------


def _moves(tr):
    """Index ranges of the robot's moves (maximal runs of samples that are not at rest)."""
    # At rest the ZOH rate is round-off (~1e-15 rad/s), not an exact zero.
    still = (np.linalg.norm(np.diff(tr.pos, axis=0), axis=1) < 1e-12) & (np.linalg.norm(tr.gyr[1:], axis=1) < 1e-12)
    moving = np.concatenate([[False], ~still, [False]])
    edges = np.flatnonzero(np.diff(moving.astype(int)))
    return list(zip(edges[::2], edges[1::2]))  # sample i is moving ⇔ interval (i-1, i] moves


@fast
@given(seed=seeds, rate_hz=st.sampled_from([50.0, 100.0, 286.0, 1000.0]), frame=frames,
       vmax=st.floats(0.5, 2.0), wmax=st.floats(1.0, 40.0))
def test_robot_path_respects_speed_and_rate_limits(seed, rate_hz, frame, vmax, wmax):
    tr = sim.robot_path(60.0, rate_hz, frame=frame, seed=seed, max_speed_mps=vmax, max_rate_dps=wmax)
    speed = np.linalg.norm(np.diff(tr.pos, axis=0), axis=1) * rate_hz  # mean speed per interval
    rate = np.rad2deg(np.linalg.norm(tr.gyr, axis=1))  # mean rate per interval
    assert speed.max() <= vmax * (1 + 1e-9)
    assert rate.max() <= wmax * (1 + 1e-9)
    assert np.linalg.norm(tr.acc_lin, axis=1).max() <= 5.0 * (1 + 1e-9)
    # Not vacuous: the robot does move, reasonably fast, and pauses in between (the slowest
    # possible move, 1.7 m at 0.15 m/s, lasts 23 s, so 60 s hold at least two).
    assert speed.max() > 0.25 * vmax
    assert rate.max() > 0.25 * wmax
    assert speed[0] < 1e-12  # starts at rest
    assert len(_moves(tr)) >= 2


@few
@given(seed=seeds, frame=frames)
def test_robot_moves_are_straight_lines_about_fixed_axes(seed, frame):
    tr = sim.robot_path(60.0, 200.0, frame=frame, seed=seed)
    moves = [(a, b) for a, b in _moves(tr) if b < len(tr) - 1]  # complete moves only
    assert len(moves) >= 1
    for a, b in moves:
        p = tr.pos[a : b + 1] - tr.pos[a]  # sample a is the last one at rest before the move
        d = p[-1] / np.linalg.norm(p[-1])
        assert np.max(np.linalg.norm(np.cross(p, d), axis=1)) < 1e-12
        w = tr.gyr[a + 1 : b + 1]
        w = w[np.linalg.norm(w, axis=1) > 1e-3]  # tiny rates near the ends carry round-off
        u = w / np.linalg.norm(w, axis=1, keepdims=True)
        assert np.max(np.linalg.norm(u - u[len(u) // 2], axis=1)) < 1e-9


@fast
@given(seed=seeds, frame=frames, rate_hz=st.sampled_from([100.0, 286.0]))
def test_human_segment_rates_and_accelerations_are_plausible(seed, frame, rate_hz):
    tr = sim.human_segment(20.0, rate_hz, frame=frame, seed=seed)
    rate = np.rad2deg(np.linalg.norm(tr.gyr, axis=1))
    acc = np.linalg.norm(tr.acc_lin, axis=1)
    assert rate.max() <= 300.0  # default bound: the MTi's ±300 °/s full scale
    assert rate.max() > 30.0  # a limb exercise, not a sensor lying still
    assert acc.max() < 3.0 * 9.81
    assert acc.max() > 0.05
    # The sensor rides on the segment at a fixed distance of 0.3–0.4 m from the joint.
    r = np.linalg.norm(tr.pos, axis=1)
    assert np.ptp(r) < 1e-12 and 0.3 <= r[0] <= 0.4
    # Oscillation about the base attitude: the swing stays within a human joint's range.
    swing = np.rad2deg(_rel_rot_angle(tr.quat[:1], tr.quat))
    assert swing.max() < 180.0


@fast
@given(seed=seeds, frame=frames, amp=st.floats(10.0, 90.0), f=st.floats(0.3, 2.0))
@example(seed=0, frame="NED", amp=28.0, f=2.0)   # CI: the finite difference's truncation at 2 Hz
def test_swing_is_a_pendulum_about_a_horizontal_pivot(seed, frame, amp, f):
    rate_hz = 200.0
    tr = sim.swing(10.0, rate_hz, frame=frame, seed=seed, amplitude_deg=amp, frequency_hz=f, sway_deg=0.0)
    # the sensor keeps its distance from the pivot, and hangs below it at the swing's middle
    r = np.linalg.norm(tr.pos, axis=1)
    assert np.ptp(r) < 1e-12 and abs(r[0] - 0.4) < 1e-12
    down = sim.gravity_vector(frame) / 9.81
    assert np.allclose(tr.pos[0], 0.4 * down, atol=1e-12)
    # the body turns about one fixed horizontal axis, at the documented peak rate
    w_e = quat_rotate(tr.quat, tr.gyr)
    big = np.linalg.norm(w_e, axis=1) > 1e-3
    u = w_e[big] / np.linalg.norm(w_e[big], axis=1, keepdims=True)
    assert np.max(np.abs(u @ down)) < 1e-6
    assert abs(np.max(np.linalg.norm(tr.gyr, axis=1)) - 2 * np.pi * f * np.deg2rad(amp)) < 0.02 * 2 * np.pi * f * np.deg2rad(amp) + 1e-3
    # the acceleration is the position's second derivative (tangential and centripetal terms), up
    # to the central difference's truncation, (ω h)²/12 relative for the highest harmonic 2f
    d2 = (tr.pos[2:] - 2 * tr.pos[1:-1] + tr.pos[:-2]) * rate_hz ** 2
    truncation = (4 * np.pi * f / rate_hz) ** 2 / 12 * np.max(np.abs(tr.acc_lin))
    assert np.max(np.abs(d2 - tr.acc_lin[1:-1])) < 2 * truncation + 1e-6


def test_human_segment_main_axis_dominates():
    tr = sim.human_segment(30.0, 100.0, seed=5, main_axis=0, minor_axis_scale=0.0)
    # With the minor axes switched off it is a pure rotation about body x.
    assert np.max(np.abs(tr.gyr[:, 1:])) < 1e-12
    assert np.rad2deg(np.abs(tr.gyr[:, 0]).max()) > 20.0


@few
@given(seed=seeds, frame=frames, max_rate_dps=st.floats(10.0, 400.0))
def test_random_rotation_rate_bound(seed, frame, max_rate_dps):
    tr = sim.random_rotation(30.0, 200.0, frame=frame, seed=seed, max_rate_dps=max_rate_dps)
    rate = np.rad2deg(np.linalg.norm(tr.gyr, axis=1))
    assert rate.max() <= max_rate_dps * (1 + 1e-9)
    assert rate.max() > 0.3 * max_rate_dps
    np.testing.assert_array_equal(tr.pos, 0.0)  # no translation unless asked for


# ----------------------------------------------------------------------------------------------
# Sensor errors
# ----------------------------------------------------------------------------------------------


@few
@given(seed=seeds, rate_hz=st.sampled_from([50.0, 100.0, 286.0, 1000.0]), frame=frames)
def test_noise_std_matches_sensor_model(seed, rate_hz, frame):
    n = 20000
    tr = sim.stationary((n - 1) / rate_hz, rate_hz, frame=frame, seed=seed)
    s = sim.SensorModel()
    m = sim.simulate(tr, sensor=s, field_norm=0.5, seed=seed)
    ideal = sim.simulate(tr, sensor=None, field_norm=0.5)
    # With 3 × 20000 samples the sample std is within ~0.3 % (1σ) of the true one.
    gyr_std = np.std(m.gyr - m.gyr_bias, axis=0)
    np.testing.assert_allclose(gyr_std, s.gyr_noise_rps_per_sqrthz * np.sqrt(rate_hz), rtol=0.03)
    acc_std = np.std(m.acc - ideal.acc, axis=0)
    np.testing.assert_allclose(acc_std, s.acc_noise_mps2_per_sqrthz * np.sqrt(rate_hz), rtol=0.03)
    mag_std = np.std(m.mag - ideal.mag, axis=0)
    np.testing.assert_allclose(mag_std, s.mag_noise_rel * 0.5, rtol=0.03)


def test_default_sensor_model_is_mti_class():
    s = sim.SensorModel()
    assert s.gyr_noise_rps_per_sqrthz == pytest.approx(np.deg2rad(0.05))
    assert s.acc_noise_mps2_per_sqrthz == pytest.approx(0.002)
    assert s.mag_noise_rel == pytest.approx(0.5e-3 / 0.5)
    assert s.gyr_bias_rps == pytest.approx(np.deg2rad(1.0))
    # Per-sample std at the paper's 100 Hz: 0.5 °/s and 0.02 m/s².
    assert np.rad2deg(s.gyr_noise_std_rps(100.0)) == pytest.approx(0.5)
    assert s.acc_noise_std_mps2(100.0) == pytest.approx(0.02)


@few
@given(seed=seeds, frame=frames)
def test_gyro_bias_is_present_at_rest(seed, frame):
    rate_hz, n = 100.0, 20000
    tr = sim.stationary((n - 1) / rate_hz, rate_hz, frame=frame, seed=seed)
    s = sim.SensorModel()
    m = sim.simulate(tr, sensor=s, seed=seed)
    # The turn-on bias has the stated magnitude and the drift starts from it.
    assert np.linalg.norm(m.gyr_bias[0]) == pytest.approx(s.gyr_bias_rps, rel=1e-12)
    # Mean gyro at rest is the (mean) bias, to within the averaged white noise.
    sigma_mean = s.gyr_noise_std_rps(rate_hz) / np.sqrt(n)
    np.testing.assert_allclose(m.gyr.mean(axis=0), m.gyr_bias.mean(axis=0), atol=5 * sigma_mean)
    assert np.linalg.norm(m.gyr.mean(axis=0)) > 0.5 * s.gyr_bias_rps
    # The drift is a random walk of the stated density.
    steps = np.diff(m.gyr_bias, axis=0)
    np.testing.assert_allclose(np.std(steps), s.gyr_bias_rw_rps_per_sqrts / np.sqrt(rate_hz), rtol=0.03)


def test_explicit_bias_vectors_and_no_drift():
    b = (0.01, -0.02, 0.03)
    s = sim.SensorModel(gyr_bias_rps=b, gyr_bias_rw_rps_per_sqrts=0.0, gyr_noise_rps_per_sqrthz=0.0,
                        acc_bias_mps2=(0.1, 0.0, 0.0), acc_noise_mps2_per_sqrthz=0.0)
    tr = sim.stationary(2.0, 100.0, seed=1)
    m = sim.simulate(tr, sensor=s, seed=2)
    np.testing.assert_array_equal(m.gyr_bias, np.tile(b, (len(tr), 1)))
    np.testing.assert_allclose(m.gyr, np.tile(b, (len(tr), 1)), atol=1e-15)
    ideal = sim.simulate(tr, sensor=None)
    np.testing.assert_allclose(m.acc - ideal.acc, np.tile([0.1, 0.0, 0.0], (len(tr), 1)), atol=1e-12)


def test_ideal_and_none_are_noise_free_and_equal():
    tr = sim.human_segment(2.0, 100.0, seed=4)
    a = sim.simulate(tr, sensor=None, seed=1)
    b = sim.simulate(tr, sensor=sim.SensorModel.ideal(), seed=2)
    for name in ("gyr", "acc", "mag"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(a.gyr, tr.gyr)


def test_full_scale_clipping():
    s = sim.SensorModel(gyr_range_rps=np.deg2rad(50.0), acc_range_mps2=5.0)
    m = sim.simulate(sim.human_segment(5.0, 100.0, seed=0), sensor=s, seed=0)
    assert np.abs(m.gyr).max() <= np.deg2rad(50.0)
    assert np.abs(m.acc).max() <= 5.0


def test_noise_seed_is_reproducible_and_independent_of_bias_setting():
    tr = sim.stationary(2.0, 100.0, seed=0)
    a = sim.simulate(tr, seed=7)
    b = sim.simulate(tr, seed=7)
    np.testing.assert_array_equal(a.gyr, b.gyr)
    c = sim.simulate(tr, sensor=sim.SensorModel(gyr_bias_rps=0.0), seed=7)
    np.testing.assert_allclose(a.gyr - a.gyr_bias, c.gyr - c.gyr_bias, atol=1e-15)


# ----------------------------------------------------------------------------------------------
# Convenience wrapper and argument checking
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["robot", "human", "random", "static"])
def test_make_recording(kind):
    m = sim.make_recording(kind, 5.0, 100.0, "ENU", seed=11, inclination_deg=68.0)
    again = sim.make_recording(kind, 5.0, 100.0, "ENU", seed=11, inclination_deg=68.0)
    assert isinstance(m, sim.Marg) and m.frame == "ENU" and len(m) == 501
    assert m.inclination_deg == 68.0
    np.testing.assert_array_equal(m.gyr, again.gyr)
    np.testing.assert_array_equal(m.quat, m.traj.quat)
    for name in ("gyr", "acc", "mag", "gyr_bias"):
        assert getattr(m, name).shape == (501, 3)


def test_make_recording_passes_generator_options():
    m = sim.make_recording("robot", 20.0, 100.0, seed=1, max_speed_mps=0.3)
    assert np.max(np.linalg.norm(np.diff(m.traj.pos, axis=0), axis=1)) * 100.0 <= 0.3 * (1 + 1e-9)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: sim.robot_path(-1.0, 100.0), "duration_s"),
        (lambda: sim.robot_path(1.0, 0.0), "rate_hz"),
        (lambda: sim.robot_path(1.0, float("nan")), "rate_hz"),
        (lambda: sim.robot_path(0.001, 100.0), "duration_s"),
        (lambda: sim.robot_path(1.0, 100.0, frame="XYZ"), "frame"),
        (lambda: sim.robot_path(1.0, 100.0, max_speed_mps=0.0), "max_speed_mps"),
        (lambda: sim.robot_path(1.0, 100.0, max_rate_dps=-5.0), "max_rate_dps"),
        (lambda: sim.robot_path(1.0, 100.0, pause_s=(2.0, 1.0)), "pause_s"),
        (lambda: sim.human_segment(1.0, 100.0, main_axis=3), "main_axis"),
        (lambda: sim.human_segment(1.0, 100.0, freq_hz=(0.0, 1.0)), "freq_hz"),
        (lambda: sim.human_segment(1.0, 100.0, segment_length_m=-0.1), "segment_length_m"),
        (lambda: sim.random_rotation(1.0, 100.0, n_sines=0), "n_sines"),
        (lambda: sim.stationary(1.0, 100.0, start_quat=[0, 0, 0, 0]), "start_quat"),
        (lambda: sim.SensorModel(gyr_noise_rps_per_sqrthz=-1.0), "gyr_noise_rps_per_sqrthz"),
        (lambda: sim.SensorModel(gyr_bias_rps=(1.0, 2.0)), "gyr_bias_rps"),
        (lambda: sim.simulate(sim.stationary(1.0, 10.0), field_norm=0.0), "field_norm"),
        (lambda: sim.simulate(sim.stationary(1.0, 10.0), inclination_deg=95.0), "inclination_deg"),
        (lambda: sim.simulate(sim.stationary(1.0, 10.0), gravity_mps2=-9.81), "gravity_mps2"),
        (lambda: sim.simulate("not a trajectory"), "traj"),
        (lambda: sim.make_recording("boat"), "kind"),
    ],
)
def test_bad_arguments_raise_value_error_naming_them(call, name):
    with pytest.raises(ValueError, match=name):
        call()


# ----------------------------------------------------------------------------------------------
# Scenario building blocks: with_rest, add_linear_acceleration, add_mag_disturbance
# ----------------------------------------------------------------------------------------------


@few
@given(kind=kinds, seed=seeds, frame=frames, before=st.floats(0.0, 3.0), after=st.floats(0.0, 2.0))
def test_with_rest_holds_the_ends_and_keeps_the_motion(kind, seed, frame, before, after):
    tr = _gen(kind, 4.0, 100.0, frame, seed)
    out = sim.with_rest(tr, before_s=before, after_s=after)
    n0, n1 = round(before * 100.0), round(after * 100.0)
    n = len(tr)
    assert len(out) == n + n0 + n1 and out.frame == frame and out.rate_hz == tr.rate_hz
    np.testing.assert_array_equal(out.t_s, np.arange(len(out)) / 100.0)
    motion = slice(n0, n0 + n)
    np.testing.assert_array_equal(out.quat[motion], tr.quat)
    np.testing.assert_array_equal(out.acc_lin[motion], tr.acc_lin)
    np.testing.assert_array_equal(out.pos[motion], tr.pos)
    np.testing.assert_array_equal(out.gyr[n0 + 1 : n0 + n], tr.gyr[1:])
    for rest in (slice(0, n0), slice(n0 + n, len(out))):
        assert np.all(out.gyr[rest] == 0.0) and np.all(out.acc_lin[rest] == 0.0)
    np.testing.assert_array_equal(out.quat[:n0], np.tile(tr.quat[0], (n0, 1)))
    np.testing.assert_array_equal(out.quat[n0 + n :], np.tile(tr.quat[-1], (n1, 1)))
    # The zero-order-hold identity still holds across the joins.
    pred = quat_mul(out.quat[:-1], quat_from_rotvec(out.gyr[1:] * out.dt_s))
    assert np.max(np.abs(pred - out.quat[1:])) < 1e-12


def test_with_rest_of_nothing_is_the_same_motion():
    tr = sim.random_rotation(2.0, 50.0, seed=3)
    out = sim.with_rest(tr)
    for name in ("t_s", "quat", "gyr", "acc_lin", "pos"):
        np.testing.assert_array_equal(getattr(out, name), getattr(tr, name))


@few
@given(seed=seeds, frame=frames)
def test_add_linear_acceleration_is_a_constant_push_in_its_window(seed, frame):
    tr = sim.stationary(10.0, 100.0, frame=frame, seed=seed)
    a = np.random.default_rng(seed).normal(size=3)
    out = sim.add_linear_acceleration(tr, a, 2.0, 3.0)
    inside = (tr.t_s >= 2.0 - 1e-9) & (tr.t_s < 5.0 - 1e-9)
    np.testing.assert_allclose(out.acc_lin[inside], np.tile(a, (inside.sum(), 1)), atol=0)
    assert np.all(out.acc_lin[~inside] == 0.0)
    np.testing.assert_array_equal(out.quat, tr.quat)
    np.testing.assert_array_equal(out.gyr, tr.gyr)
    # pos is the exact double integral: second difference = a inside, and constant velocity a·T after.
    fd = (out.pos[2:] - 2.0 * out.pos[1:-1] + out.pos[:-2]) * 100.0**2
    well_inside = (tr.t_s[1:-1] > 2.05) & (tr.t_s[1:-1] < 4.95)
    np.testing.assert_allclose(fd[well_inside], np.tile(a, (well_inside.sum(), 1)), atol=1e-6)
    late = tr.t_s > 5.05
    np.testing.assert_allclose(np.diff(out.pos[late], axis=0) * 100.0, np.tile(3.0 * a, (late.sum() - 1, 1)),
                               atol=1e-9)
    np.testing.assert_allclose(out.pos[tr.t_s <= 2.0], 0.0, atol=0)


def test_opposite_pushes_make_a_tap_with_no_net_motion():
    tr = sim.stationary(2.0, 100.0, seed=1)
    d = np.array([0.0, 30.0, 0.0])
    out = sim.add_linear_acceleration(sim.add_linear_acceleration(tr, d, 1.0, 0.01), -d, 1.01, 0.01)
    assert np.count_nonzero(np.linalg.norm(out.acc_lin, axis=1)) == 2
    np.testing.assert_allclose(np.diff(out.pos[out.t_s > 1.03], axis=0), 0.0, atol=1e-12)
    rec = sim.simulate(out, sensor=None)
    spike = np.linalg.norm(rec.acc, axis=1)
    assert spike.max() > 30.0 and np.isclose(np.median(spike), 9.81)


@few
@given(seed=seeds, frame=frames, axes=st.sampled_from(["sensor", "earth"]))
def test_add_mag_disturbance_adds_the_field_in_its_axes(seed, frame, axes):
    rec = sim.make_recording("random", 6.0, 100.0, frame, seed=seed)
    f = np.array([0.1, -0.3, 0.2])
    out = sim.add_mag_disturbance(rec, f, 1.5, 2.0, axes=axes)
    inside = (rec.t_s >= 1.5 - 1e-9) & (rec.t_s < 3.5 - 1e-9)
    extra = out.mag - rec.mag
    assert np.all(extra[~inside] == 0.0)
    if axes == "earth":
        extra = quat_rotate(rec.quat, extra)  # back to earth axes with the true attitude
    np.testing.assert_allclose(extra[inside], np.tile(f, (inside.sum(), 1)), atol=1e-12)
    for name in ("gyr", "acc", "quat", "mag_ref"):
        np.testing.assert_array_equal(getattr(out, name), getattr(rec, name))
    assert out.traj is rec.traj


def test_add_mag_disturbance_ramp():
    rec = sim.simulate(sim.stationary(5.0, 100.0, seed=2), sensor=None)
    out = sim.add_mag_disturbance(rec, [0.0, 0.0, 1.0], 1.0, 2.0, ramp_s=0.5)
    w = (out.mag - rec.mag)[:, 2]
    t = rec.t_s
    np.testing.assert_allclose(w[np.isclose(t, 1.25)], 0.5)
    np.testing.assert_allclose(w[(t >= 1.5) & (t <= 2.5)], 1.0)
    np.testing.assert_allclose(w[np.isclose(t, 2.75)], 0.5)
    assert np.all(w[(t < 1.0) | (t >= 3.0)] == 0.0)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: sim.with_rest("x", 1.0), "traj"),
        (lambda: sim.with_rest(sim.stationary(1.0, 10.0), before_s=-1.0), "before_s"),
        (lambda: sim.with_rest(sim.stationary(1.0, 10.0), after_s=float("nan")), "after_s"),
        (lambda: sim.add_linear_acceleration(sim.stationary(1.0, 10.0), [1.0, 2.0], 0.0, 1.0), "acc_mps2"),
        (lambda: sim.add_linear_acceleration(sim.stationary(1.0, 10.0), [1.0, 0, 0], -1.0, 1.0), "start_s"),
        (lambda: sim.add_linear_acceleration(sim.stationary(1.0, 10.0), [1.0, 0, 0], 0.0, 0.0), "duration_s"),
        (lambda: sim.add_mag_disturbance(sim.stationary(1.0, 10.0), [1, 0, 0], 0.0, 1.0), "rec"),
        (lambda: sim.add_mag_disturbance(sim.simulate(sim.stationary(1.0, 10.0)), [1, 0], 0.0, 1.0), "field"),
        (lambda: sim.add_mag_disturbance(sim.simulate(sim.stationary(1.0, 10.0)), [1, 0, 0], 0.0, 1.0,
                                         axes="body"), "axes"),
        (lambda: sim.add_mag_disturbance(sim.simulate(sim.stationary(1.0, 10.0)), [1, 0, 0], 0.0, 1.0,
                                         ramp_s=0.6), "ramp_s"),
    ],
)
def test_scenario_helpers_reject_bad_arguments(call, name):
    with pytest.raises(ValueError, match=name):
        call()
