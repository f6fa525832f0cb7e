"""Tests of coahrs.magnetic: inclination from data, the IGRF helper, the reference vector."""

from __future__ import annotations

import datetime as dt
import sys
from dataclasses import astuple

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from profiles import examples
from scipy.spatial.transform import Rotation

from coahrs.frames import change_frame, frame_matrix
from coahrs.magnetic import GeomagneticField, geomagnetic_field, inclination_from_data, mag_reference
from coahrs.quaternion import quat_to_matrix

prop = examples(40)


def random_attitudes(rng, n):
    xyzw = Rotation.random(n, random_state=rng.integers(2**32)).as_quat()
    return np.column_stack([xyzw[:, 3], xyzw[:, :3]])


def simulate(dip_deg, n=300, *, seed=0, acc_noise=0.05, mag_noise=0.01, dynamic_fraction=0.0, frame="NED"):
    """Static samples at random attitudes: specific force and field in the body frame.

    A fraction of samples gets a large linear acceleration (not quasi-static) that biases the
    per-sample dip; inclination_from_data must reject them through the norm test.
    """
    rng = np.random.default_rng(seed)
    q = change_frame(random_attitudes(rng, n), "NED", frame)
    Rt = np.transpose(quat_to_matrix(q), (0, 2, 1))
    up = frame_matrix("NED", frame) @ np.array([0.0, 0.0, -1.0])
    acc = 9.81 * (Rt @ up) + rng.normal(0, acc_noise, (n, 3))
    mag = 48.0 * (Rt @ mag_reference(dip_deg, frame=frame)) + rng.normal(0, 48.0 * mag_noise, (n, 3))
    k = int(dynamic_fraction * n)
    if k:
        lin = rng.normal(0, 1, (k, 3))
        lin *= (4.0 + 4.0 * rng.random((k, 1))) / np.linalg.norm(lin, axis=1, keepdims=True)  # 4–8 m/s²
        acc[:k] += np.einsum("nij,nj->ni", Rt[:k], lin)
    return acc, mag


# ------------------------------------------------------------------------------------------
# inclination_from_data
# ------------------------------------------------------------------------------------------


@prop
@given(st.floats(-85.0, 85.0), st.integers(0, 2**16))
def test_inclination_recovered_from_noisy_static_data(dip, seed):
    acc, mag = simulate(dip, seed=seed)
    assert abs(inclination_from_data(acc, mag) - dip) < 0.5


@prop
@given(st.floats(-80.0, 80.0), st.integers(0, 2**16))
def test_inclination_rejects_non_static_samples(dip, seed):
    acc, mag = simulate(dip, seed=seed, dynamic_fraction=0.3)
    assert abs(inclination_from_data(acc, mag) - dip) < 0.5


def test_without_the_static_filter_dynamic_samples_would_bias_a_mean():
    """Control: the dynamic samples of the test above really are harmful if not rejected."""
    acc, mag = simulate(60.0, seed=3, dynamic_fraction=0.3, acc_noise=0.0, mag_noise=0.0)
    f = acc / np.linalg.norm(acc, axis=1, keepdims=True)
    h = mag / np.linalg.norm(mag, axis=1, keepdims=True)
    naive = np.degrees(np.mean(np.arcsin(-np.sum(f * h, axis=1))))
    assert abs(naive - 60.0) > 1.0
    assert abs(inclination_from_data(acc, mag) - 60.0) < 1e-6


@pytest.mark.parametrize("frame", ["NED", "ENU", "NWU"])
def test_inclination_is_frame_independent(frame):
    acc, mag = simulate(68.0, seed=5, acc_noise=0.0, mag_noise=0.0, frame=frame)
    assert abs(inclination_from_data(acc, mag) - 68.0) < 1e-9
    # a fixed rotation of the sensor axes (any mounting) changes nothing either
    R = Rotation.random(random_state=1).as_matrix()
    assert abs(inclination_from_data(acc @ R.T, mag @ R.T) - 68.0) < 1e-9


def test_inclination_units_sign_and_options():
    acc, mag = simulate(-40.0, seed=2, acc_noise=0.0, mag_noise=0.0)
    assert abs(inclination_from_data(acc, mag) + 40.0) < 1e-9  # southern hemisphere: negative
    assert abs(inclination_from_data(acc, mag, degrees=False) - np.radians(-40.0)) < 1e-12
    assert abs(inclination_from_data(acc / 9.81, mag * 1e3) + 40.0) < 1e-9  # any units
    assert abs(inclination_from_data(-acc, mag) - 40.0) < 1e-9  # gravity-sign data negates it
    assert abs(inclination_from_data(acc[0], mag[0]) + 40.0) < 1e-9  # one (3,) sample
    # a magnetic disturbance on some samples is rejected with mag_tol
    acc, mag = simulate(60.0, seed=4, acc_noise=0.0, mag_noise=0.0)
    mag[:40] *= 1.5
    mag[:40] += 20.0
    assert abs(inclination_from_data(acc, mag, mag_tol=0.1) - 60.0) < 1e-9


@pytest.mark.parametrize(
    "acc, mag, kwargs, match",
    [
        (np.zeros((5, 2)), np.ones((5, 3)), {}, "acc"),
        (np.ones((5, 3)), np.ones((4, 3)), {}, "same number"),
        (np.ones((5, 3)), np.ones((5, 3, 1)), {}, "mag"),
        (np.full((5, 3), np.nan), np.ones((5, 3)), {}, "acc must be finite"),
        (np.ones((5, 3)), np.r_[np.ones((4, 3)), [[np.inf, 0, 0]]], {}, "mag must be finite"),
        (np.zeros((5, 3)), np.ones((5, 3)), {}, "no usable samples"),
        (np.ones((5, 3)), np.ones((5, 3)), {"static_tol": 0.0}, "static_tol"),
        (np.ones((5, 3)), np.ones((5, 3)), {"mag_tol": -1.0}, "mag_tol"),
        (np.empty((0, 3)), np.empty((0, 3)), {}, "acc"),
        ("abc", np.ones(3), {}, "acc"),
    ],
)
def test_inclination_from_data_errors(acc, mag, kwargs, match):
    with pytest.raises(ValueError, match=match):
        inclination_from_data(acc, mag, **kwargs)


def test_inclination_no_static_samples_left():
    acc = np.array([[0, 0, 9.81], [0, 0, 9.81], [0, 0, 20.0], [0, 0, 0.5]])
    mag = np.tile([0.5, 0, -0.8], (4, 1))
    acc[1] = [0, 0, 30.0]  # median norm 15: nobody within 5 %
    with pytest.raises(ValueError, match="no usable samples"):
        inclination_from_data(acc, mag)


# ------------------------------------------------------------------------------------------
# mag_reference
# ------------------------------------------------------------------------------------------


@prop
@given(st.floats(-90.0, 90.0))
def test_mag_reference_formulas(dip):
    c, s = np.cos(np.radians(dip)), np.sin(np.radians(dip))
    assert np.allclose(mag_reference(dip), [c, 0, s])
    assert np.allclose(mag_reference(dip, frame="NED"), [c, 0, s])
    assert np.allclose(mag_reference(dip, frame="ENU"), [0, c, -s])
    assert np.allclose(mag_reference(dip, frame="nwu"), [c, 0, -s])
    assert np.isclose(np.linalg.norm(mag_reference(dip, frame="ENU")), 1.0)
    # positive dip = field below the horizontal
    assert (mag_reference(dip)[2] > 0) == (dip > 0) or abs(dip) < 1e-6  # sin underflows for subnormal dips


def test_mag_reference_shapes_and_errors():
    assert mag_reference(60).shape == (3,)
    assert mag_reference([10.0, 20.0, 30.0]).shape == (3, 3)
    for bad in (91.0, -90.5, np.nan, [[1.0]], [], "x", True):
        with pytest.raises(ValueError, match="inclination_deg"):
            mag_reference(bad)
    with pytest.raises(ValueError, match="frame.*'NDE'"):
        mag_reference(60.0, frame="NDE")


def test_reference_and_estimate_agree_on_the_sign_convention():
    """Data simulated from mag_reference(θ) gives back θ, in NED and in ENU."""
    for frame in ("NED", "ENU"):
        acc, mag = simulate(55.0, seed=9, acc_noise=0.0, mag_noise=0.0, frame=frame)
        assert abs(inclination_from_data(acc, mag) - 55.0) < 1e-9


@prop
@given(st.integers(0, 2**16), st.floats(-30.0, 30.0), st.floats(-75.0, 75.0))
def test_declination_correction(seed, decl, dip):
    """docs/conventions.md §8: q_true = q_z(D) ⊗ q_mag in NED, q_z(-D) ⊗ q_mag in ENU."""
    from coahrs.frames import ned_to_enu
    from coahrs.quaternion import quat_angle, quat_conj, quat_from_matrix, quat_from_rotvec, quat_mul

    rng = np.random.default_rng(seed)
    q_true = random_attitudes(rng, 1)[0]  # sensor -> true-north NED
    d, th = np.radians(decl), np.radians(dip)
    field = np.array([np.cos(th) * np.cos(d), np.cos(th) * np.sin(d), np.sin(th)])  # true NED
    R = quat_to_matrix(q_true)
    f_b, h_b = R.T @ [0.0, 0.0, -1.0], R.T @ field
    # attitude relative to magnetic north (what a magnetometer-aided filter finds), by TRIAD
    down = -f_b
    east = np.cross(down, h_b)
    east /= np.linalg.norm(east)
    q_mag = quat_from_matrix(np.stack([np.cross(east, down), east, down]))
    q_fix = quat_mul(quat_from_rotvec([0.0, 0.0, d]), q_mag)
    assert np.degrees(quat_angle(quat_mul(q_fix, quat_conj(q_true)))) < 1e-6
    q_fix_enu = quat_mul(quat_from_rotvec([0.0, 0.0, -d]), ned_to_enu(q_mag))
    assert np.degrees(quat_angle(quat_mul(q_fix_enu, quat_conj(ned_to_enu(q_true))))) < 1e-6


# ------------------------------------------------------------------------------------------
# geomagnetic_field (IGRF through ppigrf)
# ------------------------------------------------------------------------------------------


def test_geomagnetic_field_berlin_2019():
    pytest.importorskip("ppigrf")
    f = geomagnetic_field(52.52, 13.40, "2019-01-01")
    assert isinstance(f, GeomagneticField)
    assert abs(f.inclination_deg - 68.0) < 1.0
    assert abs(f.declination_deg - 4.0) < 1.0
    assert 48_000 < f.total_nT < 51_000
    assert np.isclose(np.hypot(np.hypot(f.north_nT, f.east_nT), f.down_nT), f.total_nT)
    assert f.down_nT > 0 and f.north_nT > 0 and f.east_nT > 0


def test_geomagnetic_field_southern_hemisphere_and_inputs():
    pytest.importorskip("ppigrf")
    cape_town = geomagnetic_field(-33.92, 18.42, dt.date(2020, 1, 1))
    assert -70 < cape_town.inclination_deg < -60  # field points up: negative dip
    assert -30 < cape_town.declination_deg < -20  # magnetic north west of true north
    a = geomagnetic_field(52.52, 13.40, dt.date(2019, 6, 1))
    b = geomagnetic_field(52.52, 13.40, dt.datetime(2019, 6, 1))
    c = geomagnetic_field(52.52, 13.40, "2019-06-01T00:00:00")
    d = geomagnetic_field(52.52, 13.40, dt.datetime(2019, 6, 1, 2, tzinfo=dt.timezone(dt.timedelta(hours=2))))
    for other in (b, c, d):
        assert np.allclose(astuple(a), astuple(other), rtol=1e-12)
    high = geomagnetic_field(52.52, 13.40, "2019-06-01", altitude_km=400.0)
    assert high.total_nT < a.total_nT
    # longitude in [0, 360) is the same place as in (-180, 180]
    west = geomagnetic_field(40.0, -75.0, "2019-06-01")
    east = geomagnetic_field(40.0, 285.0, "2019-06-01")
    assert np.isclose(west.inclination_deg, east.inclination_deg) and np.isclose(west.declination_deg, east.declination_deg)


@pytest.mark.parametrize(
    "args, kwargs, match",
    [
        ((91.0, 0.0, "2019-01-01"), {}, "latitude_deg"),
        ((-90.5, 0.0, "2019-01-01"), {}, "latitude_deg"),
        ((0.0, 361.0, "2019-01-01"), {}, "longitude_deg"),
        ((0.0, -180.5, "2019-01-01"), {}, "longitude_deg"),
        ((np.nan, 0.0, "2019-01-01"), {}, "latitude_deg"),
        (("north", 0.0, "2019-01-01"), {}, "latitude_deg"),
        ((0.0, 0.0, "2019-13-01"), {}, "date"),
        ((0.0, 0.0, 2019), {}, "date"),
        ((0.0, 0.0, "1850-01-01"), {}, "date"),
        ((0.0, 0.0, "2040-01-01"), {}, "date"),
        ((0.0, 0.0, "2019-01-01"), {"altitude_km": np.inf}, "altitude_km"),
    ],
)
def test_geomagnetic_field_validation(args, kwargs, match):
    pytest.importorskip("ppigrf")
    with pytest.raises(ValueError, match=match):
        geomagnetic_field(*args, **kwargs)


def test_geomagnetic_field_without_ppigrf(monkeypatch):
    monkeypatch.setitem(sys.modules, "ppigrf", None)  # makes `import ppigrf` fail
    with pytest.raises(ImportError, match="pip install ppigrf"):
        geomagnetic_field(52.52, 13.40, "2019-01-01")
