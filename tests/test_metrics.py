"""BROAD error definitions (Laidig et al. 2021) as implemented by coahrs.metrics."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from profiles import examples

from coahrs.metrics import attitude_errors, error_summary, rmse_deg
from coahrs.quaternion import quat_from_rotvec, quat_mul, quat_normalize


@examples(50)
@given(seed=st.integers(0, 2**32 - 1))
def test_errors_equal_the_broad_acos_definitions(seed):
    rng = np.random.default_rng(seed)
    ref = quat_normalize(rng.normal(size=(200, 4)))
    est = quat_normalize(rng.normal(size=(200, 4)))
    e = attitude_errors(est, ref)
    q = e.error_quat
    np.testing.assert_allclose(e.total, 2 * np.arccos(np.clip(np.abs(q[:, 0]), 0, 1)), atol=1e-7)
    np.testing.assert_allclose(e.heading, 2 * np.arctan(np.abs(q[:, 3] / q[:, 0])), atol=1e-9)
    np.testing.assert_allclose(e.inclination, 2 * np.arccos(np.clip(np.hypot(q[:, 0], q[:, 3]), 0, 1)), atol=1e-7)


def test_pure_heading_and_pure_tilt_errors_separate():
    rng = np.random.default_rng(1)
    ref = quat_normalize(rng.normal(size=(100, 4)))
    yaw = quat_mul(quat_from_rotvec([0.0, 0.0, np.radians(7.0)]), ref)      # earth-frame rotation about z
    e = attitude_errors(yaw, ref)
    np.testing.assert_allclose(np.degrees(e.heading), 7.0, atol=1e-9)
    np.testing.assert_allclose(np.degrees(e.inclination), 0.0, atol=1e-9)
    tilt = quat_mul(quat_from_rotvec([np.radians(3.0), 0.0, 0.0]), ref)
    e = attitude_errors(tilt, ref)
    np.testing.assert_allclose(np.degrees(e.inclination), 3.0, atol=1e-9)
    np.testing.assert_allclose(np.degrees(e.heading), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.degrees(e.total), 3.0, atol=1e-9)


def test_rmse_skips_nan_references_and_respects_the_mask():
    ref = np.tile([1.0, 0, 0, 0], (4, 1))
    est = quat_from_rotvec(np.radians([[0, 0, 1.0], [0, 0, 2.0], [0, 0, 3.0], [0, 0, 4.0]]))
    ref[1] = np.nan
    s = error_summary(est, ref, mask=[True, True, True, False])
    assert s.total == pytest.approx(np.sqrt((1 + 9) / 2))
    assert np.isnan(rmse_deg(np.array([np.nan, np.nan])))


def test_shape_errors_are_named():
    with pytest.raises(ValueError, match=r"estimate must be shaped \(N, 4\)"):
        attitude_errors(np.zeros((3, 3)), np.zeros((3, 4)))
    with pytest.raises(ValueError, match="estimate has shape"):
        attitude_errors(np.zeros((3, 4)), np.zeros((4, 4)))


def test_component_and_euler_errors_align_signs_and_keep_gaps():
    from coahrs.frames import change_frame
    from coahrs.metrics import euler_errors_deg, quat_component_errors

    rng = np.random.default_rng(2)
    ref = quat_normalize(rng.normal(size=(50, 4)))
    est = -ref.copy()                                   # the same attitudes, opposite signs
    ref[7] = np.nan
    comp = quat_component_errors(est, ref)
    assert np.all(np.isnan(comp[7]))
    np.testing.assert_allclose(np.delete(comp, 7, axis=0), 0.0, atol=1e-12)
    eul = euler_errors_deg(est, ref)
    assert np.all(np.isnan(eul[7]))
    np.testing.assert_allclose(np.delete(eul, 7, axis=0), 0.0, atol=1e-9)
    # Frame changes keep the gap where it is and convert the rest.
    moved = change_frame(ref, "ENU", "NED", keep_invalid=True)
    assert np.all(np.isnan(moved[7]))
    np.testing.assert_allclose(np.delete(moved, 7, axis=0), change_frame(np.delete(ref, 7, axis=0), "ENU", "NED"))
    with pytest.raises(ValueError):
        change_frame(ref, "ENU", "NED")
    with pytest.raises(ValueError, match="NDE"):
        change_frame(ref, "ENU", "NDE", keep_invalid=True)
