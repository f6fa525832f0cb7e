"""coahrs.relative_orientation (the API contract of "Body segments I") and slerp on a time base."""

from pathlib import Path

import numpy as np
import pytest

import coahrs
from coahrs.body import load_model, simulate_chain
from coahrs.io.timebase import slerp
from coahrs.quaternion import quat_angle, quat_conj, quat_from_rotvec, quat_mul

MODELS = Path(__file__).resolve().parents[1] / "examples" / "models"


@pytest.fixture(scope="module")
def knee():
    return simulate_chain(load_model(MODELS / "knee.toml"), 20.0, 100.0, movement="pendulum", seed=3)


def _err_deg(q, truth):
    return np.rad2deg(quat_angle(quat_mul(quat_conj(truth), q)))


def test_is_the_conjugate_product_of_the_two_sensors_alone(knee):
    p, c = knee.inputs("thigh_imu"), knee.inputs("shank_imu")
    for variant in ("extended", "offline"):
        q = coahrs.relative_orientation(p, c, rate_hz=100.0, variant=variant, frame="ENU")
        qp = coahrs.estimate(*p, rate_hz=100.0, variant=variant, frame="ENU")
        qc = coahrs.estimate(*c, rate_hz=100.0, variant=variant, frame="ENU")
        assert q.shape == (len(knee), 4)
        np.testing.assert_array_equal(q, quat_mul(quat_conj(qp), qc))


def test_as_accurate_as_the_two_sensors_with_magnetometers(knee):
    """With the same field at both sensors: the relative orientation's error is bounded by the two
    sensors' own errors, and it is the child in the parent's axes (the other order is far off)."""
    p, c = knee.inputs("thigh_imu"), knee.inputs("shank_imu")
    truth = quat_mul(quat_conj(knee.sensors["thigh_imu"].quat), knee.sensors["shank_imu"].quat)
    q = coahrs.relative_orientation(p, c, rate_hz=100.0, frame="ENU")
    e_p = _err_deg(coahrs.estimate(*p, rate_hz=100.0, frame="ENU"), knee.sensors["thigh_imu"].quat)
    e_c = _err_deg(coahrs.estimate(*c, rate_hz=100.0, frame="ENU"), knee.sensors["shank_imu"].quat)
    e = _err_deg(q, truth)
    late = slice(500, None)
    assert np.all(e <= e_p + e_c + 1e-9)
    assert np.mean(e[late]) <= np.mean(e_p[late] + e_c[late])
    assert np.mean(e[late]) < 10.0
    wrong = _err_deg(coahrs.relative_orientation(c, p, rate_hz=100.0, frame="ENU"), truth)
    assert np.mean(wrong[late]) > 3 * np.mean(e[late])
    # the earth frame does not matter: NED and ENU estimates give one relative orientation
    q_ned = coahrs.relative_orientation(p, c, rate_hz=100.0, frame="NED")
    assert np.max(_err_deg(q_ned, q)) < 1e-6


def test_timestamps_and_a_timing_in_the_tuples(knee):
    p, c = knee.inputs("thigh_imu"), knee.inputs("shank_imu")
    q = coahrs.relative_orientation(p, c, rate_hz=100.0)
    t = knee.t_s
    np.testing.assert_allclose(coahrs.relative_orientation(p, c, timestamps_s=t), q, atol=1e-9)
    np.testing.assert_array_equal(coahrs.relative_orientation(p + (100.0,), c + (100.0,)), q)
    np.testing.assert_array_equal(coahrs.relative_orientation(p[:2], c[:2], rate_hz=100.0),
                                  coahrs.relative_orientation((p[0], p[1], None), (c[0], c[1], None), rate_hz=100.0))


@pytest.mark.parametrize("parent, child, kwargs, words", [
    ("bad", None, {"rate_hz": 100.0}, ["parent must be a tuple"]),
    (((np.zeros((5, 2)), np.zeros((5, 3)), None)), None, {"rate_hz": 100.0}, ["parent[0]", "(N, 3)", "(5, 2)"]),
    ((np.zeros((5, 3)), np.zeros((4, 3)), None), None, {"rate_hz": 100.0}, ["parent[1]", "4 samples", "5"]),
    (None, (np.zeros((6, 3)), np.zeros((6, 3)), None), {"rate_hz": 100.0}, ["child has 6 samples", "parent has 5"]),
    (None, (np.zeros((5, 3)), np.ones((5, 3)), np.ones((5, 3))), {"rate_hz": 100.0}, ["child has a magnetometer",
                                                                                     "parent none"]),
    (None, None, {}, ["exactly one of rate_hz and timestamps_s"]),
    (None, None, {"rate_hz": 100.0, "timestamps_s": np.arange(5.0)}, ["exactly one"]),
    ((np.zeros((5, 3)), np.ones((5, 3)), None, 100.0), (np.zeros((5, 3)), np.ones((5, 3)), None, 125.0), {},
     ["parent is sampled at 100 Hz", "child at 125 Hz", "one time base"]),
    ((np.zeros((5, 3)), np.ones((5, 3)), None, 100.0), None, {"rate_hz": 50.0},
     ["parent is sampled at 100 Hz", "rate_hz at 50 Hz"]),
    (None, None, {"rate_hz": 100.0, "joint": "ball"}, ["joint must be None, 'hinge' or '2dof'", "'ball'"]),
    (None, None, {"rate_hz": 100.0, "joint": "hinge", "variant": "offline"}, ["joint='hinge' without axes",
                                                                             "give axes="]),
    (None, None, {"rate_hz": 100.0, "joint": "2dof", "variant": "offline"}, ["joint='2dof' without axes", "give axes="]),
    (None, None, {"rate_hz": 100.0, "joint": "hinge", "axes": (1.0, 2.0)}, ["parent_axis must be 3"]),
    (None, None, {"rate_hz": 100.0, "joint": "hinge", "axes": "z"}, ["axes must be (parent_axis, child_axis)"]),
    (None, None, {"rate_hz": 100.0, "joint": None, "axes": ((0, 0, 1), (0, 0, 1))}, ["not to joint=None"]),
    (None, None, {"rate_hz": 100.0, "joint": "2dof", "axes": ((0, 0, 1), (0, 1, 0)), "axis_angle_deg": 200},
     ["axis_angle_deg must be in [0, 180]"]),
    (None, None, {"rate_hz": -1.0}, ["rate_hz"]),
    (None, None, {"rate_hz": 100.0, "k_nonsense": 1.0}, ["k_nonsense"]),
])
def test_bad_input_is_a_value_error_naming_the_argument(parent, child, kwargs, words):
    ok = (np.zeros((5, 3)), np.tile([0.0, 0.0, 9.81], (5, 1)), None)
    with pytest.raises(ValueError) as exc:
        coahrs.relative_orientation(ok if parent is None else parent, ok if child is None else child, **kwargs)
    for w in words:
        assert w in str(exc.value)


def test_slerp_is_constant_rate_along_the_shorter_arc():
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    t = np.array([0.0, 0.5, 1.5, 2.0])
    angles = np.array([0.0, 0.4, 1.9, 2.2])
    q = quat_from_rotvec(angles[:, None] * axis)
    q[2] *= -1.0                                     # the same attitude, the other sign
    at = np.array([0.0, 0.25, 0.5, 1.0, 1.75, 2.0])
    want = quat_from_rotvec(np.interp(at, t, angles)[:, None] * axis)
    got = slerp(at, t, q)
    assert np.max(np.rad2deg(quat_angle(quat_mul(quat_conj(want), got)))) < 1e-9
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(got[[0, 2, 5]], q[[0, 1, 3]], rtol=0, atol=1e-15)   # at a sample: the sample
    # a linear blend of the components would not be of unit norm and not at constant rate
    lin = 0.5 * (q[1] + (-q[2]))
    assert abs(np.linalg.norm(lin) - 1.0) > 1e-3
    # a missing quaternion makes its neighbours' interpolations missing, not the others
    q[1] = np.nan
    got = slerp(at, t, q)
    assert np.isnan(got[1:4]).all() and np.isfinite(got[[0, 4, 5]]).all()
    with pytest.raises(ValueError, match=r"quat must be shaped \(N, 4\)"):
        slerp(at, t, q[:, :3])
