"""Sensor-to-segment alignment (coahrs.body.alignment, static_pose, joint_axes, two_dof_axes): given
rotations, static poses, functional calibration of a hinge and of a 2-DoF joint, on the simulators
(exact mounting and axis truth) and on the OpenAXES robot recordings where they are present."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from profiles import examples

import coahrs
from coahrs import sim
from coahrs.body import (
    BodyModel,
    CalibrationError,
    Joint,
    Segment,
    alignment_given,
    find_still,
    hinge_axes_seel2012,
    model_alignments,
    pose_orientation,
    simulate_chain,
    static_pose_alignment,
    twist_angle,
    two_dof_axes_laidig2022,
    vertical_alignment,
)
from coahrs.body.alignment import quat_between
from coahrs.body.euler import axis_quat
from coahrs.quaternion import quat_angle, quat_conj, quat_from_rotvec, quat_mul, quat_rotate, quat_to_matrix

OPENAXES = Path(__file__).resolve().parents[2] / "shared" / "data" / "openaxes"
TILTED = tuple(np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0]))


def knee(convention="axis", axis=(0.0, 0.0, 1.0)):
    axes = None if convention != "axis" else (axis,)
    return BodyModel((Segment("thigh", "thigh_imu"), Segment("shank", "shank_imu")),
                     (Joint("knee", "thigh", "shank", "hinge", convention, axes),))


def angle_deg(a, b):
    return float(np.rad2deg(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0))))


def true_axes(session, joint="knee"):
    """The hinge axis in the parent's and the child's sensor axes (the simulator's mounting)."""
    j = session.model.joint(joint)
    axes, signs = j.angle_convention().factors()
    a = axes[0] * signs[0]
    p, c = session.model.segment(j.parent).sensor, session.model.segment(j.child).sensor
    return p, c, quat_rotate(quat_conj(session.mounting[p]), a), quat_rotate(quat_conj(session.mounting[c]), a)


# --- (b) functional calibration of a hinge ----------------------------------------------------

HINGE_CASES = [(knee(), "gait", 1), (knee(), "pendulum", 2), (knee("Z"), "gait", 7),
               (knee(axis=TILTED), "pendulum", 4), (knee(axis=TILTED), "gait", 3)]


@pytest.mark.parametrize("model,movement,seed", HINGE_CASES)
def test_hinge_axis_within_2_degrees_in_both_sensors_after_20_s(model, movement, seed):
    """Seel et al. 2012 on 20 s of varied movement with MEMS noise and per-sensor gyro bias: both
    axes within 2° of the truth, with one common sign (a consistent pair)."""
    s = simulate_chain(model, 20.0, 100.0, movement=movement, seed=seed)
    p, c, t1, t2 = true_axes(s)
    h = hinge_axes_seel2012(s.inputs(p)[0], s.inputs(c)[0], rate_hz=s.rate_hz)
    sign = np.sign(h.parent_axis @ t1)
    assert angle_deg(h.parent_axis, sign * t1) < 2.0
    assert angle_deg(h.child_axis, sign * t2) < 2.0
    assert h.problems == ()
    q = h.quality
    assert q["bias_axis_error_deg"] < 3.0 and q["residual_rms_dps"] < 3.0 and q["sign_coherence"] > 0.9
    assert q["sign_coherence"] - q["sign_coherence_other"] > 0.1


def test_hinge_rate_from_the_consistent_pair_is_the_joint_angle_rate():
    """ω2·j2 − ω1·j1 is the hinge's angular rate (that is what the consistent sign means)."""
    s = simulate_chain(knee(axis=TILTED), 20.0, 100.0, movement="gait", seed=11, sensor=None)
    p, c, t1, _ = true_axes(s)
    g1, g2 = s.inputs(p)[0], s.inputs(c)[0]
    h = hinge_axes_seel2012(g1, g2, rate_hz=s.rate_hz)
    rate = g2 @ h.child_axis - g1 @ h.parent_axis
    # The gyroscope holds the mean rate of each sample interval (zero-order hold): compare it with
    # the backward difference of the angle.
    truth = np.diff(np.deg2rad(s.joint_angles_deg["knee"][:, 0])) * s.rate_hz
    sign = np.sign(h.parent_axis @ t1)
    np.testing.assert_allclose(sign * rate[1:], truth, atol=0.01 * np.max(np.abs(truth)))


def test_hinge_hints_fix_the_signs():
    s = simulate_chain(knee(), 20.0, 100.0, movement="gait", seed=1)
    p, c, t1, t2 = true_axes(s)
    for hint in (t1, -t1):
        h = hinge_axes_seel2012(s.inputs(p)[0], s.inputs(c)[0], rate_hz=100.0, parent_hint=hint + 0.3)
        assert h.parent_axis @ hint > 0 and angle_deg(h.child_axis, np.sign(hint @ t1) * t2) < 2.0
    # A child hint against the movement's evidence wins (the user knows best), and says so in the figures.
    h = hinge_axes_seel2012(s.inputs(p)[0], s.inputs(c)[0], rate_hz=100.0, parent_hint=t1, child_hint=-t2)
    assert h.child_axis @ t2 < 0 and h.quality["sign_coherence"] < h.quality["sign_coherence_other"]


def test_hinge_alignments_give_the_hinge_angle_up_to_its_zero():
    """The alignments turn each sensor's axis onto the joint axis (the rotation about it free):
    the twist of the aligned segments is the true hinge angle plus a constant."""
    s = simulate_chain(knee(), 20.0, 100.0, movement="pendulum", seed=2)
    p, c, _, _ = true_axes(s)
    h = hinge_axes_seel2012(s.inputs(p)[0], s.inputs(c)[0], rate_hz=100.0, parent_hint=quat_rotate(
        quat_conj(s.mounting[p]), [0.0, 0.0, 1.0]))
    ap, ac = h.alignments((0.0, 0.0, 1.0), parent=(p, "thigh"), child=(c, "shank"))
    assert (ap.method, ap.sensor, ap.segment) == ("hinge_seel2012", p, "thigh")
    np.testing.assert_allclose(ap.to_segment(h.parent_axis), [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(ac.free_axis, [0, 0, 1])
    assert "excitation_dps" in ac.quality and "axis_std_deg" in ac.quality
    q_rel = quat_mul(quat_conj(ap.segment_quat(s.sensors[p].quat)), ac.segment_quat(s.sensors[c].quat))
    diff = twist_angle(q_rel, [0.0, 0.0, 1.0]) - s.joint_angles_deg["knee"][:, 0]
    diff = (diff - diff[0] + 180.0) % 360.0 - 180.0
    assert np.max(np.abs(diff)) < 2.0


def test_hinge_movement_that_does_not_excite_the_joint_is_refused_with_why():
    rng = np.random.default_rng(0)
    s = simulate_chain(knee(), 20.0, 100.0, movement="gait", seed=1)
    g1 = s.inputs("thigh_imu")[0]
    rigid = g1 @ quat_to_matrix(quat_from_rotvec([0.4, -1.0, 0.3])).T + 0.008 * rng.standard_normal(g1.shape)
    still = 0.008 * rng.standard_normal(g1.shape)
    for g2, first in ((rigid, g1), (still, still[::-1])):
        with pytest.raises(CalibrationError, match="did not excite the joint enough"):
            hinge_axes_seel2012(first, g2, rate_hz=100.0)
        h = hinge_axes_seel2012(first, g2, rate_hz=100.0, strict=False)
        assert h.quality["bias_axis_error_deg"] > 3.0 and any("excite" in m for m in h.problems)


def test_hinge_reaching_with_the_upper_arm_in_one_plane_is_reported_as_not_excited():
    """The simulator's reach moves the elbow with the shoulder flexing in one plane: too little
    for the axes (their error then grows far past 3°); reported, not returned silently."""
    s = simulate_chain(knee(), 20.0, 100.0, movement="reach", seed=2)
    with pytest.raises(CalibrationError, match="did not excite"):
        hinge_axes_seel2012(s.inputs("thigh_imu")[0], s.inputs("shank_imu")[0], rate_hz=100.0)


def test_hinge_joint_of_more_freedom_is_reported_as_not_a_hinge():
    m = BodyModel((Segment("a", "ia"), Segment("b", "ib")), (Joint("j", "a", "b", "ball", "ZXY"),))
    s = simulate_chain(m, 20.0, 100.0, movement="pendulum", seed=1)
    h = hinge_axes_seel2012(s.inputs("ia")[0], s.inputs("ib")[0], rate_hz=100.0, strict=False)
    assert any("do not fit a hinge" in p for p in h.problems)


def test_hinge_bad_input_names_the_argument():
    g = np.zeros((100, 3))
    with pytest.raises(ValueError, match="gyr_child has 50 rows, the other signals 100"):
        hinge_axes_seel2012(g, g[:50], rate_hz=100.0)
    with pytest.raises(ValueError, match=r"gyr_child must be angular rates shaped \(N, 3\)"):
        hinge_axes_seel2012(g, g[:, :2], rate_hz=100.0)
    with pytest.raises(ValueError, match="rate_hz must be a positive number"):
        hinge_axes_seel2012(g, g, rate_hz=0.0)
    with pytest.raises(CalibrationError, match="usable samples"):
        hinge_axes_seel2012(np.full((100, 3), np.nan), g, rate_hz=100.0)


# --- (a) static pose ---------------------------------------------------------------------------

def pose_session(pose, mounting, seed, *, still_s=6.0, side="right"):
    """A sensor mounted at ``mounting`` on a segment held in ``pose`` for ``still_s``, then moved."""
    forward = np.array([np.cos(seed), np.sin(seed), 0.0])
    q_pose = pose_orientation(pose, forward, frame="ENU", side=side)
    motion = sim.random_rotation(4.0, 100.0, frame="ENU", seed=seed, start_quat=quat_mul(q_pose, mounting))
    traj = sim.with_rest(motion, before_s=still_s)
    return q_pose, traj, sim.simulate(traj, seed=seed)


@pytest.mark.parametrize("pose,side,seed", [("upright", "right", 1), ("abducted", "right", 2),
                                            ("abducted", "left", 3), ("upright", "right", 4)])
def test_static_pose_alignment_within_1_degree_from_estimated_orientations(pose, side, seed):
    """Held still 6 s, the sensor's orientation estimated by coahrs (offline, 9D), the still
    stretch found automatically: the mounting within 1°."""
    rng = np.random.default_rng(seed)
    m = rng.standard_normal(4)
    m /= np.linalg.norm(m)
    q_pose, traj, rec = pose_session(pose, m, seed, side=side)
    q_est = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=100.0, frame="ENU", variant="offline")
    a = static_pose_alignment(q_pose, q_est, gyr=rec.gyr, acc=rec.acc, rate_hz=100.0, sensor="imu", segment="arm")
    assert (a.method, a.sensor, a.segment, a.free_axis) == ("static_pose", "imu", "arm", None)
    assert np.rad2deg(quat_angle(quat_mul(quat_conj(a.mounting), m))) < 1.0
    assert a.quality["still_s"] > 5.0 and a.quality["still_start_s"] == 0.0 and a.quality["spread_deg"] < 1.0
    exact = static_pose_alignment(q_pose, traj.quat, still=(0.5, 5.5), rate_hz=100.0)
    assert np.rad2deg(quat_angle(quat_mul(quat_conj(exact.mounting), m))) < 1e-6


def test_pose_orientations_follow_the_isb_axes():
    fwd = [0.0, 1.0, 0.0]                       # facing north, ENU
    up = pose_orientation("upright", fwd)
    np.testing.assert_allclose(quat_rotate(up, np.eye(3)), [[0, 1, 0], [0, 0, 1], [1, 0, 0]], atol=1e-12)
    right_arm = pose_orientation("abducted", fwd, side="right")
    np.testing.assert_allclose(quat_rotate(right_arm, [0.0, 1.0, 0.0]), [-1, 0, 0], atol=1e-12)  # Y to the left
    left_arm = pose_orientation("abducted", fwd, side="left")
    np.testing.assert_allclose(quat_rotate(left_arm, [0.0, 1.0, 0.0]), [1, 0, 0], atol=1e-12)
    ned = pose_orientation("upright", [1.0, 0.0, 0.3], frame="NED")
    np.testing.assert_allclose(quat_rotate(ned, np.eye(3)), [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-12)
    with pytest.raises(ValueError, match="forward must not be vertical"):
        pose_orientation("upright", [0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="pose must be one of 'upright', 'abducted'"):
        pose_orientation("T", fwd)


def test_vertical_alignment_puts_the_measured_vertical_on_the_segment_axis():
    rng = np.random.default_rng(5)
    m = rng.standard_normal(4)
    m /= np.linalg.norm(m)
    _, _, rec = pose_session("upright", m, 5)
    v = vertical_alignment(rec.acc, gyr=rec.gyr, rate_hz=100.0)
    assert v.method == "vertical" and np.allclose(v.free_axis, [0, 1, 0])
    true_up = quat_rotate(quat_conj(m), [0.0, 1.0, 0.0])      # segment Y in sensor axes
    assert angle_deg(quat_rotate(quat_conj(v.mounting), [0.0, 1.0, 0.0]), true_up) < 0.2
    assert abs(v.quality["acc_norm_mps2"] - 9.81) < 0.05
    with pytest.raises(CalibrationError, match="no gravity"):
        vertical_alignment(rec.acc / 9.81, still=slice(0, 500))


@given(st.floats(0.5, 4.0), st.floats(1.2, 3.0), st.integers(0, 2**31 - 1))
@examples(25)
def test_find_still_finds_the_held_stretch(start_s, length_s, seed):
    """A still stretch between two movements is found, to within the window at either end."""
    rate = 100.0
    rng = np.random.default_rng(seed)
    n = int((start_s + length_s + 2.0) * rate)
    t = np.arange(n) / rate
    gyr = np.column_stack([np.sin(2.0 * np.pi * (0.7 + 0.2 * k) * t + k) for k in range(3)]) * 1.5
    acc = np.column_stack([np.cos(2.0 * np.pi * 0.9 * t), np.sin(2.0 * np.pi * 1.3 * t), 9.81 + 0 * t])
    a, b = int(round(start_s * rate)), int(round((start_s + length_s) * rate))
    gyr[a:b] = 0.01
    acc[a:b] = [0.0, 0.3, 9.8]
    other = (gyr + 0.008 * rng.standard_normal(gyr.shape), acc + 0.02 * rng.standard_normal(acc.shape))
    gyr += 0.008 * rng.standard_normal(gyr.shape)
    acc += 0.02 * rng.standard_normal(acc.shape)
    sl = find_still((gyr, acc), other, rate_hz=rate)
    assert abs(sl.start - a) <= 100 and abs(sl.stop - b) <= 100
    assert a - 2 <= sl.start and sl.stop <= b + 2        # never past the stretch by more than a sample or two


def test_find_still_says_what_to_do_when_nothing_is_still():
    t = np.arange(500) / 100.0
    gyr = np.column_stack([np.sin(3 * t), np.cos(2 * t), 0 * t])
    acc = np.column_stack([0 * t, 0 * t, 9.81 + 0 * t])
    with pytest.raises(CalibrationError, match=r"no still stretch of 1 s: the calmest window .* hold the pose still"):
        find_still((gyr, acc), rate_hz=100.0)
    with pytest.raises(CalibrationError, match="no still stretch"):
        static_pose_alignment([1.0, 0, 0, 0], np.tile([1.0, 0, 0, 0], (500, 1)), gyr=gyr, acc=acc, rate_hz=100.0)
    with pytest.raises(ValueError, match="give still="):
        static_pose_alignment([1.0, 0, 0, 0], np.tile([1.0, 0, 0, 0], (500, 1)))


# --- (d) given rotations, and the one type -----------------------------------------------------

def test_given_mounting_in_each_form_is_the_same_alignment():
    from scipy.spatial.transform import Rotation

    q = quat_from_rotvec([0.3, -0.5, 1.1])
    forms = [q * 3.0, quat_to_matrix(q), Rotation.from_matrix(quat_to_matrix(q))]
    for f in forms:
        a = alignment_given(f, sensor="s", segment="g")
        assert a.method == "given" and a.free_axis is None
        assert np.rad2deg(quat_angle(quat_mul(quat_conj(a.mounting), q))) < 1e-6
    with pytest.raises(ValueError, match="mounting must be a rotation matrix"):
        alignment_given(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match=r"mounting must be a finite non-zero quaternion"):
        alignment_given([0.0, 0.0, 0.0, 0.0])


def test_model_alignments_are_the_models_mountings():
    m = BodyModel((Segment("a", "ia", mounting=(0.0, 0.0, 0.0, 2.0)), Segment("b", "ib")),
                  (Joint("j", "a", "b", "hinge", "Z"),))
    out = model_alignments(m)
    assert list(out) == ["ia"] and out["ia"].segment == "a"
    np.testing.assert_allclose(out["ia"].mounting, [0, 0, 0, 1])


def test_alignment_as_the_observers_mounting_estimates_the_segment():
    """``mount_gyr/acc/mag = alignment.mounting`` makes coahrs.estimate return the segment's
    orientation, ``q_sensor ⊗ conj(mounting)``: the same convention on both sides."""
    traj = sim.random_rotation(10.0, 100.0, frame="ENU", seed=4)
    a = alignment_given(quat_from_rotvec([0.3, -1.2, 0.8]))
    rec = sim.simulate(traj, seed=4, sensor=None)
    mount = dict(mount_gyr=a.mounting, mount_acc=a.mounting, mount_mag=a.mounting)
    q_segment = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=100.0, frame="ENU", **mount)
    err = np.rad2deg(quat_angle(quat_mul(quat_conj(a.segment_quat(traj.quat)), q_segment)))
    assert np.max(err) < 1e-3


@given(st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6), st.booleans())
@examples(200)
def test_quat_between_turns_a_onto_b(v, opposite):
    a = np.array(v[:3]) + [1e-3, 0.0, 0.0]
    b = -2.5 * a if opposite else np.array(v[3:]) + [0.0, 1e-3, 0.0]
    q = quat_between(a, b)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12
    np.testing.assert_allclose(quat_rotate(q, a / np.linalg.norm(a)), b / np.linalg.norm(b), atol=1e-9)


# --- real data: OpenAXES --------------------------------------------------------------------------

def read_openaxes(scenario):
    """IMU rates of the forearm (radius) and the first wrist segment (carpus), the hinge angle rate
    from the robot's encoder ground truth, and the two accelerometers (``README.md`` of the folder:
    columns index, acc_x..z, gyr_x..z; ground truth TIME, QUATERNION_0..3)."""
    gyr, acc = {}, {}
    for seg in ("radius", "carpus"):
        data = np.genfromtxt(OPENAXES / "synced_imu" / scenario / f"{seg}_adx.csv", delimiter=",", skip_header=1)
        acc[seg], gyr[seg] = data[:, 1:4], data[:, 4:7]
    q = {seg: np.genfromtxt(OPENAXES / "groundtruth" / f"robot-{scenario}" / f"{seg}.csv", delimiter=",",
                            skip_header=1)[:, 1:5] for seg in ("radius", "carpus")}
    n = min(gyr["radius"].shape[0], q["radius"].shape[0])
    rel = quat_mul(quat_conj(q["carpus"][:n]), q["radius"][:n])
    rel *= np.sign(rel[:, :1] + 1e-300)
    angle = 2.0 * np.arctan2(np.linalg.norm(rel[:, 1:], axis=1), rel[:, 0])
    axis = np.mean(rel[:, 1:][angle > 0.05], axis=0)
    signed = 2.0 * np.arctan2(rel[:, 1:] @ (axis / np.linalg.norm(axis)), rel[:, 0])
    return (gyr["radius"][:n], gyr["carpus"][:n], np.gradient(np.unwrap(signed)) * 125.0, acc["radius"][:n],
            acc["carpus"][:n])


@pytest.mark.skipif(not OPENAXES.is_dir(), reason=f"OpenAXES recordings not present at {OPENAXES}")
def test_openaxes_hinge_axis_gives_the_robot_joint_rate_and_a_broken_sync_is_reported():
    """On the robot arm (synchronised scenario circle-100) the estimated pair's hinge rate
    ω2·j2 − ω1·j1 follows the rate of the encoder's hinge angle. The robot turns the forearm about
    one direction only, so the relative sign is reported as unresolved (nothing else is: the IMUs'
    rates in the still stretch at the end, which find_still finds, bound the bias). The two scenarios whose time synchronisation
    failed (README: circle-200, triangle-100) do not fit a hinge, and say so: their two IMUs' rates
    are not on one time base either."""
    g1, g2, truth, acc1, acc2 = read_openaxes("circle-100")
    still = find_still((g1, acc1), (g2, acc2), rate_hz=125.0)
    assert still.stop - still.start > 250
    bias = float(np.rad2deg(max(np.linalg.norm(g1[still].mean(axis=0)), np.linalg.norm(g2[still].mean(axis=0)))))
    assert bias < 0.2
    h = hinge_axes_seel2012(g1, g2, rate_hz=125.0, gyr_bias_dps=bias, strict=False)
    assert len(h.problems) == 1 and "relative sign" in h.problems[0]
    rate = g2 @ h.child_axis - g1 @ h.parent_axis
    rate *= np.sign(rate @ truth)
    moving = np.abs(truth) > np.deg2rad(2.0)
    assert np.sqrt(np.mean((rate - truth)[moving] ** 2)) < 0.1 * np.sqrt(np.mean(truth[moving] ** 2))
    assert h.quality["residual_rms_dps"] < 1.0
    for broken in ("circle-200", "triangle-100"):
        g1, g2 = read_openaxes(broken)[:2]
        with pytest.raises(CalibrationError, match="do not fit a hinge"):
            hinge_axes_seel2012(g1, g2, rate_hz=125.0, gyr_bias_dps=0.05, child_hint=[0.0, 0.0, 1.0])


# --- (c) the two axes of a 2-DoF joint ----------------------------------------------------------

def elbow_session(seed, duration_s=20.0, j1=(0.0, 0.0, 1.0), j2=(0.0, 1.0, 0.0)):
    """A 2-DoF joint moved about both axes, independently and widely (flexion 60° ± 55°,
    pronation ± 45°), its parent turning freely; each sensor at a random mounting, MEMS noise and
    bias. Returns the two recordings, their true attitudes and the true axes in sensor axes."""
    rng = np.random.default_rng(seed)
    parent = sim.random_rotation(duration_s, 100.0, frame="ENU", seed=seed, max_rate_dps=60.0)
    t = parent.t_s
    f1, f2 = rng.uniform(0.2, 0.5, 2), rng.uniform(0.2, 0.6, 2)
    alpha = np.deg2rad(60 + 40 * np.sin(2 * np.pi * f1[0] * t + 1) + 15 * np.sin(2 * np.pi * f1[1] * t))
    beta = np.deg2rad(30 * np.sin(2 * np.pi * f2[0] * t + 2) + 15 * np.sin(2 * np.pi * f2[1] * t + 0.5))
    m1, m2 = (q / np.linalg.norm(q) for q in rng.standard_normal((2, 4)))
    child = quat_mul(quat_mul(parent.quat, axis_quat(np.array(j1), alpha)), axis_quat(np.array(j2), beta))
    zero = np.zeros((t.shape[0], 3))
    trajs = [sim.trajectory_from_attitude(t, quat_mul(q, m), zero, zero, 100.0, "ENU")
             for q, m in ((parent.quat, m1), (child, m2))]
    recs = [sim.simulate(tr, seed=seed + 1000 * k) for k, tr in enumerate(trajs)]
    return recs, [tr.quat for tr in trajs], quat_rotate(quat_conj(m1), j1), quat_rotate(quat_conj(m2), j2)


@pytest.mark.parametrize("seed,magnetometer", [(1, True), (2, False)])
def test_two_dof_axes_within_3_degrees_from_estimated_orientations(seed, magnetometer):
    """Laidig et al. 2022 on 20 s of elbow-like movement, from the gyroscopes and orientations that
    coahrs estimates for each sensor (offline; 6D: with the heading offset between them found too)."""
    recs, _, t1, t2 = elbow_session(seed)
    q = [coahrs.estimate(r.gyr, r.acc, r.mag if magnetometer else None, rate_hz=100.0, frame="ENU",
                         variant="offline") for r in recs]
    h = two_dof_axes_laidig2022(recs[0].gyr, recs[1].gyr, q[0], q[1])
    assert angle_deg(h.parent_axis, t1 * np.sign(h.parent_axis @ t1)) < 3.0
    assert angle_deg(h.child_axis, t2 * np.sign(h.child_axis @ t2)) < 3.0
    assert abs(h.quality["axes_angle_deg"] - 90.0) < 3.0 and h.problems == ()


def test_two_dof_axes_exact_orientations_hints_and_alignments():
    recs, quats, t1, t2 = elbow_session(3)
    h = two_dof_axes_laidig2022(recs[0].gyr, recs[1].gyr, quats[0], quats[1], heading_offset=False,
                                parent_hint=-t1, child_hint=t2)
    assert angle_deg(h.parent_axis, -t1) < 0.1 and angle_deg(h.child_axis, t2) < 0.1
    assert h.heading_offset_deg == 0.0
    ap, ac = h.alignments(parent=("p_imu", "upper_arm"), child=("c_imu", "forearm"))
    assert ap.method == ac.method == "2dof_laidig2022" and (ac.sensor, ac.segment) == ("c_imu", "forearm")
    np.testing.assert_allclose(ap.to_segment(h.parent_axis), [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(ac.to_segment(h.child_axis), [0, 1, 0], atol=1e-12)
    assert "axis_std_deg" in ap.quality and not any(k.endswith("_parent") for k in ap.quality)


def test_two_dof_axes_poor_movement_or_loose_orientations_are_reported():
    """The chain simulator's reach moves the elbow's two angles in lockstep: not excited, even from
    exact orientations. A movement whose orientation residual is large for its excitation is
    reported too (the axes would be off by 4°)."""
    arm = BodyModel((Segment("upper_arm", "u"), Segment("forearm", "f")),
                    (Joint("elbow", "upper_arm", "forearm", "2dof", "ZY"),))
    s = simulate_chain(arm, 20.0, 100.0, movement="reach", seed=1)
    with pytest.raises(CalibrationError, match="did not excite the joint enough"):
        two_dof_axes_laidig2022(s.inputs("u")[0], s.inputs("f")[0], s.sensors["u"].quat, s.sensors["f"].quat,
                                heading_offset=False)
    # orientations that wander: the forearm's exact one with a heading error swinging ±25° (an
    # estimator that had not converged did this before the warm-up; the check must not depend on one)
    recs, quats, _, _ = elbow_session(8)
    t = np.arange(len(quats[1])) / 100.0
    wobble = np.deg2rad(25.0) * np.sin(2 * np.pi * 0.2 * t)
    loose = quat_mul(np.column_stack([np.cos(wobble / 2), np.zeros((len(t), 2)), np.sin(wobble / 2)]), quats[1])
    h = two_dof_axes_laidig2022(recs[0].gyr, recs[1].gyr, quats[0], loose, strict=False)
    assert h.quality["residual_axis_tilt_deg"] > 15.0 and "too loosely" in h.problems[0]


def test_two_dof_axes_bad_input_names_the_argument():
    q = np.tile([1.0, 0.0, 0.0, 0.0], (50, 1))
    g = np.zeros((50, 3))
    with pytest.raises(ValueError, match="quat_child has 40 rows but quat has 50"):
        two_dof_axes_laidig2022(g, g, q, q[:40])
    with pytest.raises(ValueError, match=r"gyr_child must be angular rates shaped \(N, 3\)"):
        two_dof_axes_laidig2022(g, g[:, :2], q, q)
    with pytest.raises(CalibrationError, match="gyroscopes read zero"):
        two_dof_axes_laidig2022(g, g, q, q)
