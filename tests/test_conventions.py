"""Tests of coahrs.frames: Euler angles, earth-frame changes, SciPy, and every peer convention.

The peer tests run the real libraries (vqf, imufusion, ahrs) on a noise-free static sensor at a
known random orientation, convert their output with ``from_convention`` and compare with the
truth: they prove the table in ``coahrs.frames.CONVENTIONS`` and ``docs/conventions.md``.
MATLAB cannot run here; its entries are checked against numbers printed in MathWorks' docs.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from profiles import examples
from scipy.spatial.transform import Rotation

from coahrs.frames import (
    CONVENTIONS,
    FRAMES,
    change_frame,
    enu_to_ned,
    euler_from_quat,
    frame_matrix,
    frame_quaternion,
    from_convention,
    from_convention_inputs,
    from_scipy,
    get_convention,
    ned_to_enu,
    quat_from_euler,
    to_convention,
    to_convention_inputs,
    to_scipy,
)
from coahrs.magnetic import mag_reference
from coahrs.quaternion import (
    quat_angle,
    quat_conj,
    quat_from_matrix,
    quat_from_rotvec,
    quat_mul,
    quat_normalize,
    quat_rotate,
    quat_to_matrix,
)

UP_NED = np.array([0.0, 0.0, -1.0])
DIP = 60.0  # inclination of the simulated field


# ------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------


def rand_quat(seed: int) -> np.ndarray:
    """Uniformly random unit quaternion [w, x, y, z] from a seed."""
    xyzw = Rotation.random(random_state=seed).as_quat()
    return np.r_[xyzw[3], xyzw[:3]]


quats = st.integers(0, 2**32 - 1).map(rand_quat)
vectors = st.lists(st.floats(-10, 10, allow_nan=False), min_size=3, max_size=3).map(np.array)


def angle_deg(a, b) -> np.ndarray:
    """Angle (deg) of the rotation between attitudes a and b (sign-insensitive)."""
    return np.degrees(quat_angle(quat_mul(a, quat_conj(b))))


def wrap(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def static_sensor(q_ned, dip=DIP):
    """Noise-free coahrs inputs of a sensor at rest at attitude q_ned (sensor→NED)."""
    R = quat_to_matrix(q_ned)
    acc = R.T @ UP_NED * 9.81            # specific force, m/s²
    mag = R.T @ mag_reference(dip) * 50.0  # µT-like magnitude, direction is what matters
    gyr = np.zeros(3)
    return acc, gyr, mag


def peer_inputs(name, q):
    """static_sensor(q) converted with to_convention_inputs for the peer `name`."""
    acc, gyr, mag = static_sensor(q)
    return to_convention_inputs(name, acc=acc, gyr=gyr, mag=mag)


def perturb(q, seed, deg=25.0):
    """q rotated by `deg` degrees about a random axis (earth side)."""
    axis = np.random.default_rng(seed).normal(size=3)
    axis /= np.linalg.norm(axis)
    return quat_normalize(quat_mul(quat_from_rotvec(np.radians(deg) * axis), q))


SEEDS = [0, 1, 2]

# Property tests: 50 random cases each keeps the file well under 20 s; no deadline (first calls
# import SciPy internals and would trip Hypothesis' 200 ms default on a slow machine).
prop = examples(50)


# ------------------------------------------------------------------------------------------
# Euler angles
# ------------------------------------------------------------------------------------------


@prop
@given(
    roll=st.floats(-179.9, 179.9),
    pitch=st.floats(-89.0, 89.0),
    yaw=st.floats(-179.9, 179.9),
)
def test_euler_round_trip_away_from_gimbal_lock(roll, pitch, yaw):
    e = np.array([roll, pitch, yaw])
    back = euler_from_quat(quat_from_euler(e))
    assert np.allclose(wrap(back - e), 0.0, atol=1e-7)


@prop
@given(quats)
def test_quat_from_euler_reproduces_any_attitude(q):
    q2 = quat_from_euler(euler_from_quat(q))
    assert angle_deg(q, q2) < 1e-6
    assert q2[0] >= 0.0


@prop
@given(quats)
def test_euler_is_zyx_product_of_elementary_rotations(q):
    roll, pitch, yaw = np.radians(euler_from_quat(q))
    c, s = np.cos, np.sin
    Rx = np.array([[1, 0, 0], [0, c(roll), -s(roll)], [0, s(roll), c(roll)]])
    Ry = np.array([[c(pitch), 0, s(pitch)], [0, 1, 0], [-s(pitch), 0, c(pitch)]])
    Rz = np.array([[c(yaw), -s(yaw), 0], [s(yaw), c(yaw), 0], [0, 0, 1]])
    assert np.allclose(Rz @ Ry @ Rx, quat_to_matrix(q), atol=1e-9)
    assert -90.0 <= np.degrees(pitch) <= 90.0


@prop
@given(quats)
def test_euler_agrees_with_scipy_zyx_reversed(q):
    ours = euler_from_quat(q)
    if abs(ours[1]) > 89.0:  # scipy warns and may split differently very close to the lock
        return
    theirs = to_scipy(q).as_euler("ZYX", degrees=True)[::-1]
    assert np.allclose(wrap(ours - theirs), 0.0, atol=1e-7)


@pytest.mark.parametrize("pitch", [90.0, -90.0, 90.0 - 1e-7, -90.0 + 1e-7])
def test_gimbal_lock_gives_documented_finite_result(pitch):
    roll, yaw = 10.0, 30.0
    q = quat_from_euler([roll, pitch, yaw])
    e = euler_from_quat(q)
    assert np.all(np.isfinite(e))
    assert e[0] == 0.0  # roll is set to zero
    assert abs(e[1] - pitch) < 1e-4
    expected_yaw = yaw - roll if pitch > 0 else yaw + roll
    assert abs(wrap(e[2] - expected_yaw)) < 1e-4
    assert angle_deg(quat_from_euler(e), q) < 1e-4
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy's "Gimbal lock detected"
        sc = to_scipy(q).as_euler("ZYX", degrees=True)[::-1]
    assert np.allclose(wrap(e - sc), 0.0, atol=1e-4)  # same choice as SciPy


def test_euler_shapes():
    q1 = rand_quat(3)
    qn = np.stack([rand_quat(i) for i in range(5)])
    assert euler_from_quat(q1).shape == (3,)
    assert euler_from_quat(qn).shape == (5, 3)
    assert quat_from_euler([1.0, 2.0, 3.0]).shape == (4,)
    assert quat_from_euler(np.zeros((7, 3))).shape == (7, 4)
    assert np.allclose(euler_from_quat(qn, degrees=False), np.radians(euler_from_quat(qn)))
    assert np.allclose(quat_from_euler([0.1, 0.2, 0.3], degrees=False), quat_from_euler(np.degrees([0.1, 0.2, 0.3])))
    # non-unit input is normalised
    assert np.allclose(euler_from_quat(3.0 * q1), euler_from_quat(q1))


@pytest.mark.parametrize(
    "func, bad, argname",
    [
        (euler_from_quat, np.zeros(3), "quat"),
        (euler_from_quat, np.zeros((2, 5)), "quat"),
        (euler_from_quat, np.zeros((2, 2, 4)), "quat"),
        (euler_from_quat, [np.nan, 0, 0, 1], "quat"),
        (euler_from_quat, [0.0, 0, 0, 0], "quat"),
        (euler_from_quat, "abcd", "quat"),
        (quat_from_euler, np.zeros(4), "euler"),
        (quat_from_euler, [np.inf, 0, 0], "euler"),
    ],
)
def test_bad_shapes_and_values_raise_value_error(func, bad, argname):
    with pytest.raises(ValueError, match=argname):
        func(bad)


# Worked examples of docs/conventions.md ("What roll, pitch and yaw mean"): body axes given as
# NED directions; expected [roll, pitch, yaw] in NED, ENU and NWU.
_N, _E, _D = np.eye(3)
_C30, _S30 = np.cos(np.radians(30)), np.sin(np.radians(30))
WORKED_EXAMPLES = [
    # name, (body x, body y, body z) in NED, euler NED, euler ENU, euler NWU
    ("flat z down, x north", (_N, _E, _D), [0, 0, 0], [180, 0, 90], [180, 0, 0]),
    ("flat z up, x north", (_N, -_E, -_D), [180, 0, 0], [0, 0, 90], [0, 0, 0]),
    ("flat z up, x east", (_E, _N, -_D), [180, 0, 90], [0, 0, 0], [0, 0, -90]),
    ("flat z down, x east", (_E, -_N, _D), [0, 0, 90], [180, 0, 0], [180, 0, -90]),
    ("z down, nose 30° up, x north", (_C30 * _N - _S30 * _D, _E, _S30 * _N + _C30 * _D), [0, 30, 0], [180, -30, 90], [180, -30, 0]),
    ("z up, nose 30° up, x east", (_C30 * _E - _S30 * _D, _N, -_S30 * _E - _C30 * _D), [180, 30, 90], [0, -30, 0], [0, -30, -90]),
]


@pytest.mark.parametrize("name, axes, e_ned, e_enu, e_nwu", WORKED_EXAMPLES, ids=[w[0] for w in WORKED_EXAMPLES])
def test_worked_euler_examples(name, axes, e_ned, e_enu, e_nwu):
    R = np.column_stack(axes)  # columns: body axes in NED coordinates = R(q)
    q = quat_from_matrix(R)
    assert np.allclose(quat_to_matrix(q), R, atol=1e-12)
    for frame, expected in (("NED", e_ned), ("ENU", e_enu), ("NWU", e_nwu)):
        got = euler_from_quat(change_frame(q, "NED", frame))
        assert np.allclose(wrap(got - expected), 0.0, atol=1e-9), (frame, got)


def test_yaw_direction_in_ned_and_enu():
    # The same numbers mean different things: earth y is east in NED and north in ENU.
    q = quat_from_euler([0.0, 0.0, 90.0])
    x_earth = quat_rotate(q, [1.0, 0, 0])
    assert np.allclose(x_earth, [0.0, 1.0, 0.0], atol=1e-12)
    # read in NED: body x points east, yaw is clockwise from north seen from above
    assert np.allclose(frame_matrix("NED", "ENU") @ x_earth, [1.0, 0.0, 0.0], atol=1e-12)  # = east in ENU
    # read in ENU: body x points north, yaw is counter-clockwise from east seen from above
    assert np.allclose(frame_matrix("ENU", "NED") @ x_earth, [1.0, 0.0, 0.0], atol=1e-12)  # = north in NED
    # positive pitch raises the nose in NED (body x gets an upward = negative-down component)
    qp = quat_from_euler([0.0, 20.0, 0.0])
    assert quat_rotate(qp, [1.0, 0, 0])[2] < 0
    # positive roll lowers the right wing (body y gets a downward component) in NED
    qr = quat_from_euler([20.0, 0.0, 0.0])
    assert quat_rotate(qr, [0.0, 1.0, 0])[2] > 0


@prop
@given(quats)
def test_pitch_and_roll_signs_follow_the_earth_z_axis(q):
    """NED: pitch > 0 when body x points above the horizon; ENU/NWU (z up): when it points below."""
    x_up = -quat_rotate(q, [1.0, 0, 0])[2]  # upward component of body x (NED z is down)
    y_up = -quat_rotate(q, [0, 1.0, 0])[2]
    if abs(x_up) < 1e-6 or abs(y_up) < 1e-6:
        return
    assert np.sign(euler_from_quat(q)[1]) == np.sign(x_up)
    for frame in ("ENU", "NWU"):
        assert np.sign(euler_from_quat(change_frame(q, "NED", frame))[1]) == -np.sign(x_up)
    e = euler_from_quat(q)
    if abs(e[1]) < 80:  # roll > 0 (|roll| < 90) lowers body y in NED
        assert (0 < e[0] < 90) <= (y_up < 0)


# ------------------------------------------------------------------------------------------
# Earth-frame changes
# ------------------------------------------------------------------------------------------


def test_frame_constants_are_the_documented_ones():
    T = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]])
    assert np.array_equal(frame_matrix("NED", "ENU"), T)
    assert np.array_equal(frame_matrix("ENU", "NED"), T)
    assert np.array_equal(frame_matrix("NED", "NWU"), np.diag([1, -1, -1]))
    assert np.allclose(frame_quaternion("NED", "ENU"), [0, np.sqrt(0.5), np.sqrt(0.5), 0])
    assert np.allclose(frame_quaternion("NED", "NWU"), [0, 1, 0, 0])
    assert np.allclose(frame_quaternion("ENU", "NED"), [0, np.sqrt(0.5), np.sqrt(0.5), 0])
    assert np.array_equal(frame_matrix("ENU", "NWU"), [[0, 1, 0], [-1, 0, 0], [0, 0, 1]])
    assert np.allclose(frame_quaternion("ENU", "NWU"), [np.sqrt(0.5), 0, 0, -np.sqrt(0.5)])
    for a in FRAMES:
        for b in FRAMES:
            M = frame_matrix(a, b)
            assert np.allclose(M @ M.T, np.eye(3)) and np.isclose(np.linalg.det(M), 1.0)
            assert np.allclose(quat_to_matrix(frame_quaternion(a, b)), M, atol=1e-12)


@prop
@given(quats)
def test_ned_enu_change_is_an_involution(q):
    assert angle_deg(ned_to_enu(ned_to_enu(q)), q) < 1e-9  # T is its own inverse
    assert np.allclose(enu_to_ned(ned_to_enu(q)), -q, atol=1e-12)  # q_T ⊗ q_T = -1: same attitude
    assert np.allclose(ned_to_enu(q), quat_mul([0, np.sqrt(0.5), np.sqrt(0.5), 0], q))
    assert np.allclose(enu_to_ned(q), quat_mul([0, np.sqrt(0.5), np.sqrt(0.5), 0], q))


@prop
@given(quats, st.sampled_from(FRAMES), st.sampled_from(FRAMES), vectors)
def test_change_frame_preserves_physical_meaning(q, a, b, v_body):
    qb = change_frame(q, a, b)
    # the same body vector, rotated into earth then re-labelled, both ways round
    assert np.allclose(quat_rotate(qb, v_body), frame_matrix(a, b) @ quat_rotate(q, v_body), atol=1e-9)
    # round trip
    assert angle_deg(change_frame(qb, b, a), q) < 1e-9
    # the body axes are untouched: the accelerometer predicted at rest is the same in any frame
    up = {"NED": [0, 0, -1.0], "ENU": [0, 0, 1.0], "NWU": [0, 0, 1.0]}
    assert np.allclose(quat_to_matrix(q).T @ up[a], quat_to_matrix(qb).T @ up[b], atol=1e-12)


def test_change_frame_shapes_and_errors():
    qn = np.stack([rand_quat(i) for i in range(4)])
    assert change_frame(qn, "ned", "enu").shape == (4, 4)
    assert ned_to_enu(qn[0]).shape == (4,)
    with pytest.raises(ValueError, match="from_frame.*'NEU'"):
        change_frame(qn, "NEU", "ENU")
    with pytest.raises(ValueError, match="to_frame"):
        change_frame(qn, "NED", 3)
    with pytest.raises(ValueError, match="quat"):
        ned_to_enu(np.zeros((3, 3)))


# ------------------------------------------------------------------------------------------
# SciPy
# ------------------------------------------------------------------------------------------


@prop
@given(quats, vectors)
def test_scipy_round_trip(q, v):
    r = to_scipy(q)
    assert np.allclose(r.apply(v), quat_rotate(q, v), atol=1e-9)  # same rotation direction
    back = from_scipy(r)
    assert back.shape == (4,) and back[0] >= 0
    assert angle_deg(back, q) < 1e-9
    qn = np.stack([q, quat_conj(q)])
    rn = to_scipy(qn)
    assert len(rn) == 2
    backn = from_scipy(rn)
    assert backn.shape == (2, 4) and np.all(backn[:, 0] >= 0)
    assert np.all(angle_deg(backn, qn) < 1e-9)


@prop
@given(quats)
def test_scipy_convention_matches_to_scipy(q):
    xyzw = to_convention(q, "scipy")
    assert np.allclose(xyzw, np.r_[q[1:], q[0]])
    assert np.allclose(Rotation.from_quat(xyzw).as_matrix(), quat_to_matrix(q), atol=1e-12)
    # no earth frame of its own: the frame argument is kept
    assert np.allclose(to_convention(q, "scipy", frame="ENU"), xyzw)
    assert np.allclose(from_convention(xyzw, "scipy", frame="ENU"), q)


def test_from_scipy_rejects_other_types():
    with pytest.raises(ValueError, match="rotation"):
        from_scipy(np.array([1.0, 0, 0, 0]))


# ------------------------------------------------------------------------------------------
# The conventions table: pure formulas
# ------------------------------------------------------------------------------------------


def test_conventions_table_is_well_formed():
    required = {"vqf", "imufusion-nwu", "imufusion-enu", "imufusion-ned", "ahrs-ned", "ahrs-enu",
                "matlab-ned", "matlab-enu", "scipy"}
    assert required <= set(CONVENTIONS)
    for name, c in CONVENTIONS.items():
        assert c.name == name
        assert c.earth_frame in FRAMES or c.earth_frame is None
        assert c.order in ("wxyz", "xyzw")
        assert np.isfinite(c.acc_factor) and c.acc_factor != 0 and c.gyr_factor > 0
        assert c.verified_by
    assert get_convention("VQF") is CONVENTIONS["vqf"]
    with pytest.raises(ValueError, match="'madgwik'"):
        get_convention("madgwik")
    with pytest.raises(ValueError, match="name"):
        to_convention([1.0, 0, 0, 0], "nope")
    with pytest.raises(ValueError, match="frame"):
        to_convention([1.0, 0, 0, 0], "vqf", frame="XYZ")


@prop
@given(quats, st.sampled_from(sorted(CONVENTIONS)), st.sampled_from(FRAMES), st.sampled_from(FRAMES))
def test_to_from_convention_round_trip(q, name, a, b):
    p = to_convention(q, name, frame=a)
    assert p.shape == (4,)
    assert np.allclose(from_convention(p, name, frame=a), q, atol=1e-12)  # exact, sign included
    # reading back into another frame is the frame change (SciPy has no frame: it keeps it)
    expected = q if CONVENTIONS[name].earth_frame is None else change_frame(q, a, b)
    assert angle_deg(from_convention(p, name, frame=b), expected) < 1e-9
    # stacks
    qn = np.stack([q, -q, quat_conj(q)])
    assert np.allclose(from_convention(to_convention(qn, name, frame=a), name, frame=a), qn, atol=1e-12)


@prop
@given(quats)
def test_convention_formulas(q):
    """The formulas of docs/conventions.md, written out."""
    qT = np.array([0, np.sqrt(0.5), np.sqrt(0.5), 0])
    assert np.allclose(to_convention(q, "vqf"), quat_mul(qT, q))
    assert np.allclose(to_convention(q, "imufusion-ned"), q)
    assert np.allclose(to_convention(q, "imufusion-nwu"), quat_mul([0, 1, 0, 0], q))
    assert np.allclose(to_convention(q, "imufusion-enu"), quat_mul(qT, q))
    assert np.allclose(to_convention(q, "ahrs-ned"), q)
    assert np.allclose(to_convention(q, "ahrs-enu"), quat_mul(qT, q))
    assert np.allclose(to_convention(q, "ahrs-saam"), quat_conj(quat_mul([0, 1, 0, 0], q)))
    assert np.allclose(to_convention(q, "matlab-ned"), q)
    assert np.allclose(to_convention(q, "matlab-enu"), quat_mul(qT, q))
    assert np.allclose(to_convention(q, "vqf", frame="ENU"), q)


@prop
@given(vectors, vectors, vectors, st.sampled_from(sorted(CONVENTIONS)))
def test_input_conversion_round_trip(acc, gyr, mag, name):
    a2, g2, m2 = to_convention_inputs(name, acc=acc, gyr=gyr, mag=mag)
    c = get_convention(name)
    assert np.allclose(a2, c.acc_factor * acc) and np.allclose(g2, c.gyr_factor * gyr) and np.allclose(m2, mag)
    a3, g3, m3 = from_convention_inputs(name, acc=a2, gyr=g2, mag=m2)
    assert np.allclose(a3, acc) and np.allclose(g3, gyr) and np.allclose(m3, mag)
    assert to_convention_inputs(name) == (None, None, None)


def test_input_conversion_values():
    acc = np.array([0.0, 0.0, 9.80665])
    gyr = np.array([0.0, 0.0, np.pi])
    a, g, _ = to_convention_inputs("imufusion-nwu", acc=acc, gyr=gyr)
    assert np.allclose(a, [0, 0, 1]) and np.allclose(g, [0, 0, 180])
    for name in ("ahrs-ned", "ahrs-enu", "matlab-ned", "matlab-enu"):
        a, g, _ = to_convention_inputs(name, acc=acc, gyr=gyr)
        assert np.allclose(a, -acc) and np.allclose(g, gyr)
    for name in ("vqf", "ahrs-madgwick", "ahrs-mahony", "ahrs-saam"):
        a, g, _ = to_convention_inputs(name, acc=acc, gyr=gyr)
        assert np.allclose(a, acc) and np.allclose(g, gyr)
    a, _, _ = to_convention_inputs("vqf", acc=np.zeros((5, 3)))
    assert a.shape == (5, 3)
    with pytest.raises(ValueError, match="gyr"):
        to_convention_inputs("vqf", gyr=np.zeros((5, 2)))


# ------------------------------------------------------------------------------------------
# BROAD error definitions (docs/conventions.md, "Error metrics")
# ------------------------------------------------------------------------------------------


def broad_errors(q_est, q_ref):
    e = quat_mul(q_est, quat_conj(q_ref))
    w, z = np.abs(e[..., 0]), e[..., 3]
    total = 2 * np.arccos(np.clip(w, 0, 1))
    heading = 2 * np.arctan(np.abs(z / w))
    incl = 2 * np.arccos(np.clip(np.sqrt(e[..., 0] ** 2 + z**2), 0, 1))
    return np.degrees([total, heading, incl])


@prop
@given(quats, quats)
def test_broad_error_split_is_the_same_in_ned_enu_and_nwu(q_est, q_ref):
    ref = broad_errors(q_est, q_ref)
    for frame in ("ENU", "NWU"):
        got = broad_errors(change_frame(q_est, "NED", frame), change_frame(q_ref, "NED", frame))
        assert np.allclose(got, ref, atol=1e-4)  # acos is ill-conditioned near 1


@prop
@given(quats, st.floats(-170, 170), st.floats(-80, 80))
def test_broad_heading_and_inclination_errors_separate(q_ref, dyaw, dtilt):
    q_yaw = quat_mul(quat_from_rotvec([0, 0, np.radians(dyaw)]), q_ref)  # earth-vertical offset
    total, heading, incl = broad_errors(q_yaw, q_ref)
    assert abs(heading - abs(dyaw)) < 1e-4 and incl < 1e-4 and abs(total - abs(dyaw)) < 1e-4
    q_tilt = quat_mul(quat_from_rotvec([np.radians(dtilt), 0, 0]), q_ref)  # earth-horizontal axis
    total, heading, incl = broad_errors(q_tilt, q_ref)
    assert heading < 1e-4 and abs(incl - abs(dtilt)) < 1e-4


# ------------------------------------------------------------------------------------------
# Peers, run for real
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_vqf_static_converges_to_truth(seed):
    vqf = pytest.importorskip("vqf")
    q = rand_quat(seed)
    acc, gyr, mag = peer_inputs("vqf", q)
    n = 1000
    A, G, M = (np.ascontiguousarray(np.tile(x, (n, 1))) for x in (acc, gyr, mag))
    out = vqf.VQF(0.01).updateBatch(G, A, M)
    est = from_convention(out["quat9D"][-1], "vqf", frame="NED")
    assert angle_deg(est, q) < 0.5
    assert angle_deg(from_convention(out["quat9D"][-1], "vqf", frame="ENU"), ned_to_enu(q)) < 0.5
    off = vqf.offlineVQF(G, A, M, 0.01)
    assert angle_deg(from_convention(off["quat9D"][-1], "vqf"), q) < 0.5


@pytest.mark.parametrize("seed", SEEDS)
def test_vqf_6d_gravity_direction(seed):
    vqf = pytest.importorskip("vqf")
    q = rand_quat(seed)
    acc, gyr, _ = static_sensor(q)
    n = 500
    A, G = (np.ascontiguousarray(np.tile(x, (n, 1))) for x in (acc, gyr))
    out = vqf.VQF(0.01).updateBatch(G, A)
    est = from_convention(out["quat6D"][-1], "vqf", frame="NED")
    # only the inclination is defined: the specific force must point up in the earth frame
    assert np.allclose(quat_rotate(est, acc / 9.81), UP_NED, atol=1e-3)


def test_vqf_gyro_units_and_kinematics():
    vqf = pytest.importorskip("vqf")
    w = np.array([0.3, -0.2, 0.5])  # rad/s, body frame
    v = vqf.VQF(0.01)
    for _ in range(200):
        v.updateGyr(w)
    # q̇ = ½ q ⊗ [0, ω] from identity: q(T) = exp(½ ω T)
    assert angle_deg(v.getQuat3D(), quat_from_rotvec(2.0 * w)) < 1e-6


IMUFUSION_CONVENTIONS = ["imufusion-nwu", "imufusion-enu", "imufusion-ned"]


def _imufusion_ahrs(name, gain=0.5):
    imufusion = pytest.importorskip("imufusion")
    code = {"imufusion-nwu": imufusion.CONVENTION_NWU, "imufusion-enu": imufusion.CONVENTION_ENU,
            "imufusion-ned": imufusion.CONVENTION_NED}[name]
    s = imufusion.AhrsSettings()
    s.sample_rate = 100.0
    s.gain = gain
    s.convention = code  # assign after construction: the constructor ignores it (see notes)
    assert s.convention == code
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(s)
    return ahrs


@pytest.mark.parametrize("name", IMUFUSION_CONVENTIONS)
@pytest.mark.parametrize("seed", SEEDS)
def test_imufusion_static_converges_to_truth(name, seed):
    ahrs = _imufusion_ahrs(name)
    q = rand_quat(seed)
    acc, gyr, mag = peer_inputs(name, q)
    for _ in range(1500):
        ahrs.update(gyr, acc, mag)
    assert angle_deg(from_convention(ahrs.get_quaternion(), name, frame="NED"), q) < 0.5
    assert angle_deg(from_convention(ahrs.get_quaternion(), name, frame="ENU"), ned_to_enu(q)) < 0.5
    # accelerometer in g: at rest the linear acceleration it reports (in g) vanishes
    assert np.allclose(ahrs.get_linear_acceleration(), 0.0, atol=1e-3)


@pytest.mark.parametrize("seed", SEEDS)
def test_imufusion_6d_gravity_direction(seed):
    name = "imufusion-ned"
    ahrs = _imufusion_ahrs(name)
    q = rand_quat(seed)
    acc, gyr, _ = peer_inputs(name, q)
    for _ in range(1000):
        ahrs.update_no_magnetometer(gyr, acc)
    est = from_convention(ahrs.get_quaternion(), name)
    assert np.allclose(quat_rotate(est, acc), UP_NED, atol=1e-3)


def test_imufusion_gyro_in_deg_per_s():
    name = "imufusion-ned"
    ahrs = _imufusion_ahrs(name, gain=0.0)
    q0 = rand_quat(7)
    ahrs.skip_startup()
    ahrs.set_quaternion(to_convention(q0, name))
    w = np.array([0.3, -0.2, 0.5])  # rad/s
    _, gyr, _ = to_convention_inputs(name, gyr=w)
    for _ in range(200):
        ahrs.update_no_magnetometer(gyr, np.array([0.0, 0.0, 1.0]))
    # body-frame rate: q(T) = q0 ⊗ exp(½ ω T)
    expected = quat_mul(q0, quat_from_rotvec(2.0 * w))
    assert angle_deg(from_convention(ahrs.get_quaternion(), name), expected) < 1e-3


def test_imufusion_settings_constructor_ignores_convention():
    """Documented pitfall (docs/conventions.md, imufusion): AhrsSettings(convention=...) is ignored."""
    imufusion = pytest.importorskip("imufusion")
    from importlib.metadata import version

    s = imufusion.AhrsSettings(convention=imufusion.CONVENTION_NED)
    if s.convention == imufusion.CONVENTION_NED:
        pytest.skip(f"imufusion {version('imufusion')} honours the constructor argument; update the docs note")
    assert s.convention == imufusion.CONVENTION_NWU


@pytest.mark.parametrize("name, frame", [("ahrs-ned", "NED"), ("ahrs-enu", "ENU")])
@pytest.mark.parametrize("seed", SEEDS[:2])
def test_ahrs_ekf_converges_to_truth(name, frame, seed):
    filters = pytest.importorskip("ahrs.filters")
    q = rand_quat(seed)
    acc, gyr, mag = peer_inputs(name, q)
    n = 500
    q0 = to_convention(perturb(q, seed), name)  # 25° away from the truth
    ekf = filters.EKF(gyr=np.tile(gyr, (n, 1)), acc=np.tile(acc, (n, 1)), mag=np.tile(mag, (n, 1)),
                      frequency=100.0, frame=frame, magnetic_ref=DIP, q0=q0)
    assert angle_deg(from_convention(ekf.Q[-1], name), q) < 0.5


def test_ahrs_ekf_needs_the_gravity_sign():
    """Negative control: with specific force (not negated) the EKF does not find the attitude."""
    filters = pytest.importorskip("ahrs.filters")
    q = rand_quat(0)
    acc, gyr, mag = static_sensor(q)
    n = 500
    ekf = filters.EKF(gyr=np.tile(gyr, (n, 1)), acc=np.tile(acc, (n, 1)), mag=np.tile(mag, (n, 1)),
                      frequency=100.0, frame="NED", magnetic_ref=DIP, q0=to_convention(perturb(q, 0), "ahrs-ned"))
    assert angle_deg(from_convention(ekf.Q[-1], "ahrs-ned"), q) > 5.0


def test_ahrs_ecompass_enu_expects_specific_force():
    """The EKF(frame='ENU') initialiser is inconsistent with the EKF's own accelerometer sign."""
    orientation = pytest.importorskip("ahrs.common.orientation")
    q = rand_quat(1)
    acc, _, mag = static_sensor(q)
    p = orientation.ecompass(acc, mag, frame="ENU", representation="quaternion")
    assert angle_deg(p, ned_to_enu(q)) < 1e-6  # specific force: right
    p = orientation.ecompass(-acc, mag, frame="ENU", representation="quaternion")
    assert angle_deg(p, ned_to_enu(q)) > 5.0  # the EKF's gravity sign: wrong


def _run_marg(f, q0, acc, mag, n):
    gyr = np.array([1e-9, 0.0, 0.0])  # exactly zero would make the filter return q unchanged
    q = np.asarray(q0, dtype=float)
    for _ in range(n):
        q = f.updateMARG(q, gyr, acc, mag)
    return q


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_ahrs_madgwick_converges_to_truth(seed):
    filters = pytest.importorskip("ahrs.filters")
    name = "ahrs-madgwick"
    q = rand_quat(seed)
    acc, _, mag = peer_inputs(name, q)
    est = _run_marg(filters.Madgwick(frequency=100.0, gain=0.1), to_convention(perturb(q, seed), name), acc, mag, 1000)
    assert angle_deg(from_convention(est, name), q) < 0.5
    # and the claim that negating the accelerometer turns it into NED ('ahrs-ned')
    est = _run_marg(filters.Madgwick(frequency=100.0, gain=0.1), perturb(q, seed), -acc, mag, 1000)
    assert angle_deg(from_convention(est, "ahrs-ned"), q) < 0.5


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_ahrs_mahony_converges_to_truth(seed):
    filters = pytest.importorskip("ahrs.filters")
    name = "ahrs-mahony"
    q = rand_quat(seed)
    acc, _, mag = peer_inputs(name, q)
    f = filters.Mahony(frequency=100.0, k_P=4.0, k_I=1e-9)  # k_I must be > 0; ~0 avoids PI ringing
    est = _run_marg(f, to_convention(perturb(q, seed), name), acc, mag, 1000)
    assert angle_deg(from_convention(est, name), q) < 0.5


def test_ahrs_filters_ignore_an_exactly_zero_gyro():
    filters = pytest.importorskip("ahrs.filters")
    q = rand_quat(4)
    acc, gyr, mag = static_sensor(q)
    q0 = perturb(q, 4)
    for f in (filters.Madgwick(frequency=100.0), filters.Mahony(frequency=100.0)):
        assert np.array_equal(f.updateMARG(q0, gyr, acc, mag), q0)
    assert np.array_equal(filters.Fourati(frequency=100.0).update(q0, gyr, acc, mag), q0)


@pytest.mark.parametrize("seed", SEEDS)
def test_ahrs_algebraic_estimators(seed):
    filters = pytest.importorskip("ahrs.filters")
    orientation = pytest.importorskip("ahrs.common.orientation")
    q = rand_quat(seed)
    acc, _, mag = static_sensor(q)
    A, M = np.tile(acc, (3, 1)), np.tile(mag, (3, 1))
    assert angle_deg(from_convention(filters.SAAM(acc=A, mag=M).Q[-1], "ahrs-saam"), q) < 1e-3
    assert angle_deg(from_convention(filters.AQUA(acc=A, mag=M).Q[-1], "ahrs-saam"), q) < 1e-3
    assert angle_deg(from_convention(filters.FAMC(acc=A, mag=M).Q[-1], "ahrs-madgwick"), q) < 1e-3
    p = orientation.ecompass(acc, mag, frame="NED", representation="quaternion")
    assert angle_deg(from_convention(p, "ahrs-madgwick"), q) < 1e-6


# ------------------------------------------------------------------------------------------
# MATLAB: from MathWorks' documentation (MATLAB is not installable here)
# ------------------------------------------------------------------------------------------


@prop
@given(quats)
def test_matlab_formula_round_trip(q):
    assert np.allclose(to_convention(q, "matlab-ned"), q)  # same numbers, see the docs
    assert np.allclose(to_convention(q, "matlab-enu"), ned_to_enu(q))
    assert np.allclose(from_convention(to_convention(q, "matlab-enu"), "matlab-enu"), q)
    # rotateframe(q, v_N) = q* ⊗ v_N ⊗ q is the sensor-frame vector; rotmat(q, 'frame') = R(q)ᵀ
    v_n = np.array([1.0, -2.0, 0.5])
    p = to_convention(q, "matlab-ned")
    v_b = quat_mul(quat_mul(quat_conj(p), np.r_[0.0, v_n]), p)[1:]
    assert np.allclose(v_b, quat_to_matrix(q).T @ v_n)


def test_matlab_documented_examples():
    # Aerospace Toolbox angle2quat(yaw=0.7854, pitch=0.1, roll=0) = [0.9227 -0.0191 0.0462 0.3822]
    assert np.allclose(quat_from_euler([0.0, 0.1, 0.7854], degrees=False), [0.9227, -0.0191, 0.0462, 0.3822], atol=1e-4)
    # eul2quat([0 pi/2 0]) (ZYX) = [0.7071 0 0.7071 0]
    assert np.allclose(quat_from_euler([0.0, 90.0, 0.0]), [0.7071, 0, 0.7071, 0], atol=1e-4)
    # quat2rotm([0.7071 0.7071 0 0]) = [1 0 0; 0 0 -1; 0 1 0] (premultiplies coordinates)
    assert np.allclose(quat_to_matrix([0.7071, 0.7071, 0, 0]), [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-4)
    # rotmat(quaternion([0 45 30],'eulerd','ZYX','point'),'point'): same Hamilton matrix as coahrs
    assert np.allclose(quat_to_matrix([0.8924, 0.23912, 0.36964, 0.099046]),
                       [[0.7071, 0, 0.7071], [0.3536, 0.8660, -0.3536], [-0.6124, 0.5, 0.6124]], atol=1e-3)
    # ecompass example (Boston): device level with x true north, accelerometer [0 0 9.8] in MATLAB's
    # sign (z axis pointing down reads +9.8), field [19.535 -5.109 47.930] µT. MathWorks: the yaw
    # eulerd(q,'ZYX','frame') is the angle from magnetic north to true north (negated = declination).
    acc, _, mag = from_convention_inputs("matlab-ned", acc=[0.0, 0.0, 9.8], mag=[19.535, -5.109, 47.930])
    assert np.allclose(acc, [0, 0, -9.8])  # coahrs specific force: z points down, so reads -9.8
    down = -acc / np.linalg.norm(acc)
    east = np.cross(down, mag)
    east /= np.linalg.norm(east)
    north = np.cross(east, down)
    q = quat_from_matrix(np.stack([north, east, down]))  # rows: earth axes in body = R(q)
    roll, pitch, yaw = euler_from_quat(q)
    assert abs(roll) < 1e-9 and abs(pitch) < 1e-9
    assert abs(yaw - 14.656) < 0.01  # device x is 14.66° east of magnetic north; Boston D ≈ -14.7°
