"""Joint-angle conventions (coahrs.body.euler, coahrs.body.conventions): Euler/Cardan sequences, the
Grood–Suntay joint coordinate system, hinges, the ISB recommendations, and gimbal lock."""

import warnings

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from profiles import examples
from scipy.spatial.transform import Rotation

from coahrs.body import conventions as cv
from coahrs.body.euler import (
    SEQUENCES,
    angles_from_quat,
    grood_suntay,
    quat_from_angles,
    quat_from_grood_suntay,
    twist_angle,
)
from coahrs.quaternion import quat_mul, quat_rotate

CARDAN = [s for s in SEQUENCES if s[0] != s[2]]
PROPER = [s for s in SEQUENCES if s[0] == s[2]]

unit_quat = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).map(np.array).filter(
    lambda q: np.linalg.norm(q) > 0.1).map(lambda q: q / np.linalg.norm(q))
unit_vec = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array).filter(
    lambda v: np.linalg.norm(v) > 0.1).map(lambda v: v / np.linalg.norm(v))
angle = st.floats(-179.0, 179.0)


def angle_diff(a, b):
    """a − b in degrees, wrapped into [−180, 180)."""
    return (np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0


def same_rotation(a, b, tol):
    """Rows of a and b are the same rotation (q and −q alike) within tol per component."""
    s = np.sign(np.sum(a * b, axis=1))[:, None]
    return np.max(np.abs(a - s * b)) <= tol


@given(st.sampled_from(SEQUENCES), angle, st.floats(0.0, 1.0), angle)
@examples(300)
def test_angles_round_trip_away_from_gimbal_lock(seq, a, u, c):
    # Middle angle 3° or more from the sequence's singular values.
    b = -87.0 + 174.0 * u if seq in CARDAN else 3.0 + 174.0 * u
    angles = np.array([[a, b, c]])
    back = angles_from_quat(quat_from_angles(angles, seq), seq)
    assert np.allclose(back, angles, atol=1e-9)


@given(st.sampled_from(SEQUENCES), unit_quat)
@example("XYX", np.array([1.0, 0.0, 0.0, 2e-12]))     # explore: 4e-12 rad from lock, taken for locked
@examples(300)
def test_any_rotation_rebuilds_from_its_angles(seq, q):
    angles = angles_from_quat(q[None], seq)
    assert same_rotation(quat_from_angles(angles, seq), q[None], 1e-12)
    mid = angles[0, 1]
    assert (-90.0 <= mid <= 90.0) if seq in CARDAN else (0.0 <= mid <= 180.0)


@given(st.sampled_from(SEQUENCES), angle, angle, st.sampled_from([0.0, 1e-12, -1e-9, 1e-7, -1e-5, 1e-3]),
       st.booleans())
@examples(400)
def test_gimbal_lock_neighbourhood_rebuilds_the_input(seq, a, c, delta, upper):
    # At lock the angles are not unique (only a + c or a − c is); the rotation they rebuild is.
    lock = (90.0 if upper else -90.0) if seq in CARDAN else (180.0 if upper else 0.0)
    mid = lock - abs(delta) if (lock > 0 and seq in CARDAN) or lock == 180.0 else lock + abs(delta)
    q = quat_from_angles(np.array([[a, mid, c]]), seq)
    angles = angles_from_quat(q, seq)
    assert np.all(np.isfinite(angles))
    assert same_rotation(quat_from_angles(angles, seq), q, 1e-9)


def test_exact_gimbal_lock_puts_the_rotation_in_the_first_angle():
    q = quat_from_angles(np.array([[30.0, 90.0, 20.0], [30.0, -90.0, 20.0]]), "ZXY")
    angles = angles_from_quat(q, "ZXY")
    assert np.allclose(angles[:, 2], 0.0, atol=1e-9)
    # At β = +90° only α + γ is defined, at β = −90° only α − γ.
    assert np.allclose(angles[:, 0], [50.0, 10.0], atol=1e-6)


@given(st.sampled_from(SEQUENCES), unit_quat)
@examples(200)
def test_sequences_agree_with_scipy_intrinsic_euler(seq, q):
    angles = angles_from_quat(q[None], seq)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # scipy's gimbal-lock warning
        ref = Rotation.from_quat(q[[1, 2, 3, 0]]).as_euler(seq, degrees=True)
    mid_lock = abs(abs(ref[1]) - 90.0) if seq in CARDAN else min(abs(ref[1]), abs(ref[1] - 180.0))
    if mid_lock > 1.0:  # scipy's own choice at lock differs; both rebuild the rotation (tested above)
        assert np.allclose(angle_diff(angles, ref), 0.0, atol=1e-8)


@given(unit_quat)
@examples(300)
def test_grood_suntay_equals_the_zxy_cardan_sequence(q):
    zxy = angles_from_quat(q[None], "ZXY")
    if abs(zxy[0, 1]) < 89.0:
        assert np.allclose(angle_diff(grood_suntay(q[None]), zxy), 0.0, atol=1e-8)


@given(unit_vec, unit_vec, angle, st.floats(-80.0, 80.0), angle)
@examples(200)
def test_grood_suntay_on_any_axes_round_trips(e1, e3, a, b, c):
    if np.linalg.norm(np.cross(e1, e3)) < 0.2:
        return
    phi0 = np.rad2deg(np.arccos(np.clip(e1 @ e3, -1.0, 1.0)))
    b = b * min(phi0, 180.0 - phi0) / 90.0  # keep e3 off e1 and off −e1
    angles = np.array([[a, b, c]])
    q = quat_from_grood_suntay(angles, e1, e3)
    assert np.allclose(grood_suntay(q, e1, e3), angles, atol=1e-7)
    # The JCS's axes: e3 is the distal axis seen in the parent's axes, at angle phi0 - b from e1.
    e3_seen = quat_rotate(q[0], e3)
    assert np.isclose(np.rad2deg(np.arccos(np.clip(e3_seen @ e1, -1, 1))), phi0 - b, atol=1e-6)


def test_grood_suntay_at_its_singularity_rebuilds_the_input():
    q = quat_from_grood_suntay(np.array([[40.0, 90.0, 25.0], [-70.0, -90.0, 10.0]]))
    angles = grood_suntay(q)
    assert np.allclose(angles[:, 2], 0.0)
    assert same_rotation(quat_from_grood_suntay(angles), q, 1e-9)


@given(unit_vec, st.floats(-179.9, 179.9))
@examples(200)
def test_hinge_angle_of_a_pure_rotation_about_its_axis_is_the_angle(axis, theta):
    q = np.concatenate([[np.cos(np.deg2rad(theta) / 2)], np.sin(np.deg2rad(theta) / 2) * axis])[None]
    assert np.allclose(twist_angle(q, axis), theta, atol=1e-9)
    assert np.allclose(twist_angle(-q, axis), theta, atol=1e-9)  # q and −q are one rotation
    hinge = cv.convention("axis", axes=[axis])
    assert np.allclose(hinge.angles(q), theta, atol=1e-9)
    assert same_rotation(hinge.rotation([[theta]]), q, 1e-12)


def test_hinge_angle_ignores_a_swing_about_a_perpendicular_axis():
    # A swing about X or Y before or after a 50° turn about Z: the twist about Z is 50° each time,
    # while the Z-X-Y Cardan angle about Z is not when the swing comes first.
    for seq, angles in (("ZX", [[50.0, 13.0]]), ("XZ", [[13.0, 50.0]]), ("YZ", [[30.0, 50.0]])):
        q = quat_from_angles(np.array(angles), seq)
        assert np.allclose(cv.joint_angles(q, "Z"), 50.0, atol=1e-9)
    q = quat_from_angles(np.array([[30.0, 50.0]]), "YZ")
    assert abs(angles_from_quat(q, "ZXY")[0, 0] - 50.0) > 3.0


@pytest.mark.parametrize("name", list(cv.ISB) + ["ZXY", "YXZ", "XZY", "ZY", "XY", "Z"])
@pytest.mark.parametrize("side", cv.SIDES)
def test_every_convention_round_trips(name, side):
    c = cv.convention(name, side=side)
    rng = np.random.default_rng(7)
    angles = rng.uniform(-80.0, 80.0, (200, c.dof))
    if name == "shoulder":
        angles[:, 1] = rng.uniform(5.0, 175.0, 200)  # elevation, away from the arm-down lock
    assert c.dof == len(c.angle_names)
    assert np.allclose(c.angles(c.rotation(angles)), angles, atol=1e-9)


def test_two_axis_conventions_report_the_first_and_last_cardan_angle():
    q = quat_from_angles(np.array([[40.0, 5.0, -30.0]]), "ZXY")
    assert np.allclose(cv.joint_angles(q, "ZY"), [[40.0, -30.0]])
    axes = cv.convention("axes", axes=[[0, 0, 2], [0, 1, 0]])
    assert np.allclose(axes.angles(q), [[40.0, -30.0]], atol=1e-9)


def test_isb_clinical_signs_on_the_right_side():
    one = np.zeros((1, 3))
    # Knee flexion: the tibia's long axis tilts forwards (+X of the femur), the ankle goes back.
    knee = cv.convention("knee").rotation(one + [30.0, 0.0, 0.0])
    assert np.allclose(quat_rotate(knee[0], [0, 1, 0]), [np.sin(np.pi / 6), np.cos(np.pi / 6), 0])
    # Hip flexion: the femur's long axis (knee → hip) tilts backwards, the knee goes forwards.
    hip = cv.convention("hip").rotation(one + [30.0, 0.0, 0.0])
    assert quat_rotate(hip[0], [0, 1, 0])[0] < -0.4
    # Hip adduction of a right leg: the knee moves medially (left, −Z), the femur's axis tilts +Z.
    hip = cv.convention("hip").rotation(one + [0.0, 20.0, 0.0])
    assert quat_rotate(hip[0], [0, 1, 0])[2] > 0.3
    # Internal rotation turns the anterior axis medially (−Z for a right limb).
    hip = cv.convention("hip").rotation(one + [0.0, 0.0, 20.0])
    assert quat_rotate(hip[0], [1, 0, 0])[2] < -0.3
    # Ankle dorsiflexion lifts the foot's anterior axis.
    ankle = cv.convention("ankle").rotation(one + [20.0, 0.0, 0.0])
    assert quat_rotate(ankle[0], [1, 0, 0])[1] > 0.3
    # Elbow flexion: the forearm's long axis (wrist → elbow) points backwards at 90°.
    elbow = cv.convention("elbow").rotation(one + [90.0, 0.0, 0.0])
    assert np.allclose(quat_rotate(elbow[0], [0, 1, 0]), [-1, 0, 0], atol=1e-12)
    # Shoulder (Wu et al. 2005): plane 0° elevation 90° is abduction (the arm points right, +Z);
    # plane 90° is forward flexion (the arm points forwards).
    sh = cv.convention("shoulder").rotation(np.array([[0.0, 90.0, 0.0], [90.0, 90.0, 0.0]]))
    arm = -quat_rotate(sh, np.array([[0, 1, 0], [0, 1, 0]]))  # elbow direction from the shoulder
    assert np.allclose(arm, [[0, 0, 1], [1, 0, 0]], atol=1e-12)


@given(unit_quat)
@examples(100)
def test_shoulder_elevation_is_never_negative(q):
    elevation = cv.joint_angles(q[None], "shoulder")[0, 1]
    assert 0.0 <= elevation <= 180.0


@pytest.mark.parametrize("name", list(cv.ISB))
def test_a_left_limb_moving_as_the_mirror_of_a_right_limb_has_the_same_angles(name):
    rng = np.random.default_rng(3)
    q = rng.standard_normal((50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    mirrored = q * [1.0, -1.0, -1.0, 1.0]  # reflection in the sagittal plane
    right = cv.joint_angles(q, name)
    left = cv.joint_angles(mirrored, name, side="left")
    assert np.allclose(left, right, atol=1e-9)


def test_left_zxy_joints_negate_adduction_and_rotation():
    angles = np.array([[20.0, 10.0, -15.0]])
    q = cv.convention("hip").rotation(angles)  # a right hip's rotation, read as a left hip
    assert np.allclose(cv.joint_angles(q, "hip", side="left"), [[20.0, -10.0, 15.0]], atol=1e-9)


@pytest.mark.parametrize("kwargs, match", [
    ({"name": "kne"}, "unknown convention 'kne'.*knee"),
    ({"name": "ZZY"}, "unknown convention 'ZZY'"),
    ({"name": "ZXYX"}, "unknown convention"),
    ({"name": "knee", "axes": [[0, 0, 1]]}, "give axes= only with 'axis' or 'axes'"),
    ({"name": "axis"}, "needs one axis"),
    ({"name": "axes", "axes": [[0, 0, 1]]}, "needs two axes"),
    ({"name": "axes", "axes": [[0, 0, 1], [0, 0, -3]]}, "not parallel"),
    ({"name": "axis", "axes": [[0, 0, 0]]}, "non-zero"),
    ({"name": "knee", "side": "both"}, "side must be 'right' or 'left'"),
    ({"name": 3}, "must be a string"),
])
def test_bad_conventions_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        cv.convention(**kwargs)


def test_bad_shapes_are_named():
    with pytest.raises(ValueError, match=r"q_rel must be shaped \(N, 4\)"):
        angles_from_quat(np.zeros((3, 3)), "ZXY")
    with pytest.raises(ValueError, match=r"angles_deg must be shaped \(N, 3\)"):
        cv.convention("knee").rotation(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="sequence must be"):
        angles_from_quat(np.array([[1.0, 0, 0, 0]]), "ZX")


@given(st.sampled_from(SEQUENCES), unit_quat, unit_vec, st.floats(0.0, 2.0))
@examples(400)
def test_angle_errors_are_bounded_by_the_orientation_error_and_the_distance_from_lock(seq, q, axis, err_deg):
    """The joint angles are as good as the relative orientation they come from: an orientation
    error of ε moves the middle angle by at most ε and the other two by at most 2ε / sin(d), d the
    middle angle's distance from gimbal lock (the Euler angles' conditioning: their rates are the
    angular velocity divided by sin d); near lock only the rotation is defined (above)."""
    eps = np.deg2rad(err_deg)
    wrong = quat_mul(np.concatenate([[np.cos(eps / 2)], np.sin(eps / 2) * axis])[None], q[None])
    a, b = angles_from_quat(q[None], seq)[0], angles_from_quat(wrong, seq)[0]
    mid = np.deg2rad(a[1])
    d = abs(np.cos(mid)) if seq in CARDAN else abs(np.sin(mid))        # sin of the distance from lock
    d_after = abs(np.cos(np.deg2rad(b[1]))) if seq in CARDAN else abs(np.sin(np.deg2rad(b[1])))
    if min(d, d_after) < np.sin(np.deg2rad(10.0)):
        return
    diff = np.abs(angle_diff(b, a))
    assert diff[1] <= err_deg + 1e-9
    bound = 2.0 * err_deg / min(d, d_after) + 1e-9
    assert diff[0] <= bound and diff[2] <= bound, (diff, bound)
