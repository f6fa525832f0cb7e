"""The chain simulator (coahrs.body.sim_chain): its truth is consistent (segments, joints, sensors,
gyroscope, lever-arm accelerations), its sensors differ as real ones do, and a seed fixes it."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from coahrs.body import movements
from coahrs.body.euler import grood_suntay
from coahrs.body.model import BodyModel, Joint, Segment
from coahrs.body.model_file import load_model
from coahrs.body.sim_chain import MagDisturbance, simulate_chain
from coahrs.quaternion import quat_conj, quat_from_rotvec, quat_mul, quat_rotate
from coahrs.sim import SensorModel, gravity_vector

HAVE_TOML = any(importlib.util.find_spec(m) is not None for m in ("tomllib", "tomli"))
# The sessions are of the example model files.
pytestmark = pytest.mark.skipif(not HAVE_TOML, reason="reading TOML needs Python 3.11 (tomllib) or tomli")

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "models"
TILTED = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])


def chain(*joints):
    """A serial chain s0 → s1 → … with the given (type, convention, axes, side) joints."""
    segs = tuple(Segment(f"s{i}", f"imu{i}") for i in range(len(joints) + 1))
    return BodyModel(segs, tuple(Joint(f"j{i}", f"s{i}", f"s{i + 1}", *spec) for i, spec in enumerate(joints)))


FIVE = chain(("hinge", "axis", (tuple(TILTED),)), ("2dof", "axes", ((0, 0, 1), (0.1, 1, 0))), ("ball", "YXY"),
             ("ball", "shoulder", None, "left"))

CASES = [
    ("knee", "gait"), ("arm", "reach"), ("leg", "gait"), ("leg", "pendulum"), ("arm", "pendulum"), ("leg", "varied"),
]


def model_of(name):
    return FIVE if name == "five" else load_model(EXAMPLES / f"{name}.toml")


@pytest.fixture(scope="module")
def sessions():
    cases = CASES + [("five", "pendulum"), ("five", "reach"), ("five", "gait"), ("five", "varied")]
    return {(m, mv): simulate_chain(model_of(m), 12.0, 100.0, movement=mv, seed=5, sensor=None) for m, mv in cases}


def test_joint_angle_truth_equals_the_angles_of_the_segment_truth(sessions):
    for (name, mv), rec in sessions.items():
        for j in rec.model.joints:
            q_rel = quat_mul(quat_conj(rec.segments[j.parent].quat), rec.segments[j.child].quat)
            angles = j.angle_convention().angles(q_rel)
            assert np.allclose(angles, rec.joint_angles_deg[j.name], atol=1e-9), (name, mv, j.name)
            dot = np.abs(np.sum(q_rel * rec.joint_quat[j.name], axis=1))
            assert np.allclose(dot, 1.0, atol=1e-12)
            assert np.ptp(angles[:, 0]) > 5.0  # the joint moves


def test_a_hinge_turns_about_its_axis_only(sessions):
    for key, axis in ((("knee", "gait"), np.array([0.0, 0.0, 1.0])), (("five", "pendulum"), TILTED)):
        rec = sessions[key]
        j = rec.model.joints[0]
        v = rec.joint_quat[j.name][:, 1:]
        assert np.max(np.linalg.norm(np.cross(v, axis), axis=1)) < 1e-12
        assert np.ptp(np.linalg.norm(v, axis=1)) > 0.1


def test_a_two_dof_joint_never_turns_about_its_floating_axis():
    rec = simulate_chain(FIVE, 12.0, 100.0, movement="pendulum", seed=2, sensor=None)
    j = FIVE.joint("j1")
    gs = grood_suntay(rec.joint_quat["j1"], *j.axes)
    assert np.max(np.abs(gs[:, 1])) < 1e-9
    assert np.ptp(gs[:, 0]) > 20.0 and np.ptp(gs[:, 2]) > 5.0


def test_noise_free_gyroscopes_integrate_to_the_true_sensor_attitudes(sessions):
    for rec in sessions.values():
        for name, m in rec.sensors.items():
            q = m.quat[0]
            worst = 0.0
            for i in range(1, len(m)):
                q = quat_mul(q, quat_from_rotvec(m.gyr[i] / rec.rate_hz))
                worst = max(worst, 1.0 - abs(float(q @ m.quat[i])))
            assert worst < 1e-12, name


def test_sensors_sit_on_their_segments_at_their_mounting(sessions):
    rec = sessions[("leg", "gait")]
    for seg in rec.model.segments:
        m = rec.sensors[seg.sensor]
        expected = quat_mul(rec.segments[seg.name].quat, rec.mounting[seg.sensor])
        assert np.allclose(np.abs(np.sum(expected * m.quat, axis=1)), 1.0, atol=1e-12)
        assert abs(rec.mounting[seg.sensor][0]) < 0.999  # an arbitrary rotation, not the identity
        lever = quat_rotate(rec.segments[seg.name].quat, rec.sensor_offset_m[seg.sensor])
        assert np.allclose(m.traj.pos, rec.segments[seg.name].pos + lever, atol=1e-12)
    # A child segment's origin is its joint, at the distal end of its parent (along −Y, 0.4 m).
    thigh, shank = rec.segments["thigh"], rec.segments["shank"]
    assert np.allclose(np.linalg.norm(shank.pos - thigh.pos, axis=1), 0.4)
    assert np.allclose(quat_rotate(thigh.quat, [0.0, -0.4, 0.0]), shank.pos - thigh.pos, atol=1e-12)


@pytest.mark.parametrize("name, mv", [("leg", "gait"), ("five", "pendulum"), ("arm", "reach")])
def test_accelerometers_feel_the_lever_arm_not_gravity_only(name, mv):
    # The analytic linear acceleration of each sensor is the second derivative of its position: at
    # 100 and 400 Hz the central difference approaches it as 1/rate² (tangential + centripetal).
    errs = []
    for rate in (100.0, 400.0):
        rec = simulate_chain(model_of(name), 6.0, rate, movement=mv, seed=9, sensor=None)
        e = []
        for m in rec.sensors.values():
            p, a = m.traj.pos, m.traj.acc_lin
            fd = (p[2:] - 2 * p[1:-1] + p[:-2]) * rate**2
            e.append(np.max(np.abs(fd - a[1:-1])) / max(1.0, np.max(np.abs(a))))
        errs.append(max(e))
    assert errs[1] < errs[0] / 10.0 and errs[1] < 1e-3
    # The accelerometer is R(q)ᵀ (a_lin − g): specific force with the lever arm's acceleration in it.
    m = rec.sensors[rec.model.segments[-1].sensor]
    g = gravity_vector(rec.frame)
    assert np.allclose(m.acc, quat_rotate(quat_conj(m.quat), m.traj.acc_lin - g), atol=1e-12)
    assert np.max(np.linalg.norm(m.traj.acc_lin, axis=1)) > 0.3


def test_the_same_seed_gives_the_same_session_and_another_seed_another():
    model = model_of("leg")
    a = simulate_chain(model, 5.0, 100.0, movement="gait", seed=11)
    b = simulate_chain(model, 5.0, 100.0, movement="gait", seed=11)
    c = simulate_chain(model, 5.0, 100.0, movement="gait", seed=12)
    for s in model.sensors:
        for f in ("gyr", "acc", "mag", "quat"):
            assert np.array_equal(getattr(a.sensors[s], f), getattr(b.sensors[s], f))
        assert not np.allclose(a.sensors[s].gyr, c.sensors[s].gyr)
    for j in a.joint_angles_deg:
        assert np.array_equal(a.joint_angles_deg[j], b.joint_angles_deg[j])


def test_each_sensor_has_its_own_gyro_bias_and_noise():
    model = model_of("leg")
    rec = simulate_chain(model, 5.0, 100.0, movement="gait", seed=3,
                         sensor=SensorModel(gyr_bias_rps=np.deg2rad(0.5), gyr_bias_rw_rps_per_sqrts=0.0))
    biases = [rec.sensors[s].gyr_bias[0] for s in model.sensors]
    for b in biases:
        assert np.isclose(np.linalg.norm(b), np.deg2rad(0.5))
    assert not np.allclose(biases[0], biases[1]) and not np.allclose(biases[1], biases[2])
    clean = simulate_chain(model, 5.0, 100.0, movement="gait", seed=3, sensor=None)
    for s in model.sensors:
        err = rec.sensors[s].gyr - rec.sensors[s].gyr_bias - clean.sensors[s].gyr
        assert 0.2 < np.std(err) / SensorModel().gyr_noise_std_rps(100.0) < 5.0


def test_a_magnetic_disturbance_reaches_one_sensor_only():
    model = model_of("knee")
    clean = simulate_chain(model, 10.0, 100.0, movement="gait", seed=4)
    dist = simulate_chain(model, 10.0, 100.0, movement="gait", seed=4,
                          mag_disturbance=MagDisturbance("shank_imu", (0.3, 0.0, 0.1), 2.0, 3.0))
    assert np.array_equal(dist.sensors["thigh_imu"].mag, clean.sensors["thigh_imu"].mag)
    delta = np.linalg.norm(dist.sensors["shank_imu"].mag - clean.sensors["shank_imu"].mag, axis=1)
    inside = (clean.t_s >= 2.0) & (clean.t_s < 5.0 - 1e-9)
    assert np.allclose(delta[inside], np.linalg.norm([0.3, 0.0, 0.1])) and np.all(delta[~inside] == 0.0)
    for s in model.sensors:  # the truth and the other signals are untouched
        assert np.array_equal(dist.sensors[s].gyr, clean.sensors[s].gyr)
        assert np.array_equal(dist.sensors[s].quat, clean.sensors[s].quat)


def test_the_earth_frame_changes_the_truth_not_the_signals():
    model = model_of("arm")
    enu = simulate_chain(model, 4.0, 100.0, movement="reach", seed=6, frame="ENU")
    ned = simulate_chain(model, 4.0, 100.0, movement="reach", seed=6, frame="NED")
    for s in model.sensors:
        for f in ("gyr", "acc", "mag"):
            assert np.allclose(getattr(enu.sensors[s], f), getattr(ned.sensors[s], f), atol=1e-12)
    for j in enu.joint_quat:
        assert np.array_equal(enu.joint_quat[j], ned.joint_quat[j])
    # ENU: the body is upright, so at zero angles the root's Y (superior) axis points up (+z).
    up = quat_rotate(enu.segments[model.root].quat, [0.0, 1.0, 0.0])
    assert np.all(up[:, 2] > 0.5)


def test_movements_look_like_their_names():
    gait = simulate_chain(model_of("knee"), 10.0, 100.0, movement="gait", seed=1, sensor=None)
    knee = gait.joint_angles_deg["knee"][:, 0]  # 'axis' about +Z: knee flexion is negative
    assert -65.0 < knee.min() < -50.0 and -8.0 < knee.max() < 0.0
    hip = gait.segments["thigh"]
    speed = np.linalg.norm(hip.pos[-1, :2] - hip.pos[0, :2]) / 10.0
    assert 1.0 <= speed <= 1.4
    reach = simulate_chain(model_of("arm"), 10.0, 100.0, movement="reach", seed=1, sensor=None)
    elbow = reach.joint_angles_deg["elbow"][:, 0]  # 'ZY' about +Z: elbow flexion is positive
    assert 25.0 < elbow.min() < 35.0 and 95.0 < elbow.max() < 105.0
    pend = simulate_chain(model_of("knee"), 10.0, 100.0, movement="pendulum", seed=1, sensor=None)
    assert np.allclose(pend.segments["thigh"].pos, pend.segments["thigh"].pos[0])  # a fixed pivot
    # The clinical ISB knee of a ball-joint knee reads the gait as flexion, positive.
    isb = chain(("ball", "knee"))
    knee = simulate_chain(isb, 10.0, 100.0, movement="gait", seed=1, sensor=None).joint_angles_deg["j0"][:, 0]
    assert knee.min() > 0.0 and knee.max() > 50.0


def test_inputs_give_the_relative_orientation_api_tuple():
    rec = simulate_chain(model_of("knee"), 2.0, 50.0, seed=1)
    gyr, acc, mag = rec.inputs("shank_imu")
    assert gyr.shape == acc.shape == mag.shape == (len(rec), 3)
    with pytest.raises(ValueError, match="no sensor 'shin'.*thigh_imu, shank_imu"):
        rec.inputs("shin")


@pytest.mark.parametrize("kwargs, match", [
    ({"movement": "dance"}, "movement must be one of 'gait', 'reach', 'pendulum'"),
    ({"frame": "XYZ"}, "frame must be 'NED' or 'ENU'"),
    ({"duration_s": 0.0}, "duration_s must be a positive"),
    ({"mag_disturbance": MagDisturbance("foot_imu", (1, 0, 0), 0, 1)}, "one of the model's sensors \\(thigh_imu, shank_imu\\)"),
    ({"mounting": {"foot_imu": (1, 0, 0, 0)}}, "mounting names 'foot_imu', not in the model"),
    ({"mounting": "sideways"}, "mounting must be 'random', 'model' or a dict"),
    ({"segment_length_m": -1.0}, "segment_length_m must be positive"),
    ({"sensor_offset_m": {"thigh_imu": (0, 1)}}, "sensor_offset_m for 'thigh_imu' must be finite, shape \\(3,\\)"),
    ({"seed": np.random.default_rng(1)}, "seed must be an int"),
])
def test_bad_arguments_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate_chain(model_of("knee"), **{"duration_s": 1.0, **kwargs})


def test_given_mountings_and_offsets_are_used():
    q = np.array([0.0, 1.0, 0.0, 0.0])
    rec = simulate_chain(model_of("knee"), 1.0, 100.0, seed=1, mounting={"shank_imu": q},
                         sensor_offset_m={"thigh_imu": (0.1, -0.2, 0.0)})
    assert np.array_equal(rec.mounting["shank_imu"], q)
    assert np.array_equal(rec.sensor_offset_m["thigh_imu"], [0.1, -0.2, 0.0])
    model = simulate_chain(model_of("arm"), 1.0, 100.0, seed=1, mounting="model")
    assert np.allclose(model.mounting["upper_arm_imu"], model_of("arm").segment("upper_arm").mounting)
    assert np.array_equal(model.mounting["forearm_imu"], [1.0, 0.0, 0.0, 0.0])


def test_profiles_have_exact_derivatives():
    p = movements.Profile(3.0, ((10.0, 0.7, 0.3),), ((-20.0, 0.9, 0.4, 5.0),))
    t = np.linspace(0.0, 3.0, 30001)
    th, d1, d2 = p.evaluate(t)
    h = t[1] - t[0]
    assert np.allclose(np.gradient(th, h)[1:-1], d1[1:-1], atol=1e-5)
    assert np.allclose(np.gradient(d1, h)[1:-1], d2[1:-1], atol=1e-4)
