"""coahrs.evaluation: the numbers `coahrs eval` reports."""

import numpy as np
import pytest

import coahrs
from coahrs.evaluation import evaluate
from coahrs.io import example_recording
from coahrs.metrics import error_summary
from coahrs.quaternion import quat_from_rotvec, quat_mul, quat_normalize


def test_broad_numbers_are_the_metrics_numbers():
    rec = example_recording()
    q = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=rec.rate_hz, frame="ENU", variant="paper")
    ev = evaluate(q, rec.reference, mask=rec.mask, rate_hz=rec.rate_hz)
    s = error_summary(q, rec.reference, rec.mask)
    assert (ev.total_rmse_deg, ev.heading_rmse_deg, ev.inclination_rmse_deg) == (s.total, s.heading, s.inclination)
    assert ev.n_samples == np.count_nonzero(rec.mask & np.all(np.isfinite(rec.reference), axis=1))
    assert "total RMSE" in ev.format_table()


def test_known_errors_are_recovered():
    rng = np.random.default_rng(3)
    n = 1000
    ref = quat_normalize(rng.normal(size=(n, 4)))
    # Constant 4° earth-frame yaw error, estimate's sign flipped on half the samples.
    est = quat_mul(quat_from_rotvec([0.0, 0.0, np.radians(4.0)]), ref)
    est[::2] *= -1
    ev = evaluate(est, ref, rate_hz=100.0)
    assert ev.total_rmse_deg == pytest.approx(4.0)
    assert ev.heading_rmse_deg == pytest.approx(4.0)
    assert ev.inclination_rmse_deg == pytest.approx(0.0, abs=1e-9)
    # Component errors are sign-aligned: small, not ~2.
    assert max(ev.quat_component_max_abs) < 0.05
    assert ev.convergence_time_s == 0.0


def test_convergence_time_and_never():
    n = 500
    ref = np.tile([1.0, 0, 0, 0], (n, 1))
    angle = np.radians(np.linspace(20.0, 0.0, n))            # 20° falling to 0 over 5 s at 100 Hz
    est = quat_from_rotvec(np.column_stack([angle, 0 * angle, 0 * angle]))
    ev = evaluate(est, ref, rate_hz=100.0, convergence_deg=5.0)
    first_below = np.argmax(np.degrees(angle) < 5.0)
    assert ev.convergence_time_s == pytest.approx(first_below / 100.0)
    # Later excursions above the threshold do not undo the initial convergence.
    spiky = est.copy()
    spiky[-10:] = quat_from_rotvec([np.radians(30.0), 0, 0])
    assert evaluate(spiky, ref, rate_hz=100.0).convergence_time_s == pytest.approx(first_below / 100.0)
    never = quat_from_rotvec(np.tile([np.radians(10.0), 0, 0], (n, 1)))
    assert evaluate(never, ref, rate_hz=100.0).convergence_time_s is None
    assert evaluate(est, ref).convergence_time_s is None      # no time base


def test_nan_reference_and_mask_and_bad_input():
    ref = np.tile([1.0, 0, 0, 0], (10, 1))
    est = ref.copy()
    ref[3] = np.nan
    ev = evaluate(est, ref, mask=np.arange(10) < 8)
    assert ev.n_samples == 7
    with pytest.raises(ValueError, match="nothing to evaluate"):
        evaluate(est, ref, mask=np.zeros(10, bool))
    with pytest.raises(ValueError, match=r"mask must be shaped \(10,\)"):
        evaluate(est, ref, mask=np.zeros(3, bool))
