"""Orientation errors against a reference, with the BROAD benchmark's definitions.

Laidig et al., "BROAD — A Benchmark for Robust Inertial Orientation Estimation", Data 6(7):72,
2021: the error quaternion is taken in the earth frame, ``e = q_est ⊗ q_ref*``; then

- total error       ``2·acos|e_w|``
- heading error     ``2·atan(|e_z| / |e_w|)``   (rotation about the vertical earth axis)
- inclination error ``2·acos √(e_w² + e_z²)``  (what is left once the heading is removed)

and a trial's score is the RMSE over the samples that count (``movement`` mask, NaN references
skipped).  The vertical axis is earth ``z`` in both NED and ENU, so the formulas hold in either
frame as long as estimate and reference share it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .quaternion import quat_conj, quat_mul, valid_rows

__all__ = ["AttitudeErrors", "attitude_errors", "rmse_deg", "ErrorSummary", "error_summary",
           "quat_component_errors", "euler_deg", "euler_errors_deg"]


@dataclass
class AttitudeErrors:
    """Per-sample errors (rad), NaN where the reference is missing."""

    total: np.ndarray
    heading: np.ndarray
    inclination: np.ndarray
    error_quat: np.ndarray


def _as_quats(name, q):
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f"{name} must be shaped (N, 4), got shape {q.shape}")
    return q


def attitude_errors(estimate, reference) -> AttitudeErrors:
    """Per-sample total, heading and inclination errors (rad) of ``estimate`` against ``reference``."""
    est = _as_quats("estimate", estimate)
    ref = _as_quats("reference", reference)
    if est.shape != ref.shape:
        raise ValueError(f"estimate has shape {est.shape} but reference has {ref.shape}")
    e = quat_mul(est, quat_conj(ref))
    w = np.abs(e[:, 0])
    z = np.abs(e[:, 3])
    # The atan2 forms equal BROAD's 2·acos|e_w| and 2·acos √(e_w² + e_z²) for unit quaternions but
    # keep their precision for tiny errors, where acos near 1 loses half the digits.
    total = 2.0 * np.arctan2(np.linalg.norm(e[:, 1:], axis=1), w)
    heading = 2.0 * np.arctan2(z, w)
    inclination = 2.0 * np.arctan2(np.hypot(e[:, 1], e[:, 2]), np.hypot(w, z))
    return AttitudeErrors(total, heading, inclination, e)


def rmse_deg(err_rad, mask=None) -> float:
    """RMSE (deg) over the samples in ``mask`` (all when None), skipping NaN."""
    x = np.asarray(err_rad, dtype=float)
    sel = np.isfinite(x)
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        if m.shape != x.shape:
            raise ValueError(f"mask must be shaped {x.shape} like the errors, got shape {m.shape}")
        sel &= m
    if not np.any(sel):
        return float("nan")
    return float(np.degrees(np.sqrt(np.mean(x[sel] ** 2))))


@dataclass
class ErrorSummary:
    """BROAD-style RMSE (deg) of one trial."""

    total: float
    heading: float
    inclination: float

    def as_dict(self) -> dict:
        return {"total": self.total, "heading": self.heading, "inclination": self.inclination}


def error_summary(estimate, reference, mask=None) -> ErrorSummary:
    """Total / heading / inclination RMSE (deg) over ``mask`` (e.g. BROAD's ``movement``)."""
    e = attitude_errors(estimate, reference)
    return ErrorSummary(rmse_deg(e.total, mask), rmse_deg(e.heading, mask), rmse_deg(e.inclination, mask))


def quat_component_errors(estimate, reference) -> np.ndarray:
    """Component errors ``s·q̂ − q_ref`` per sample with ``s = sign(q̂ · q_ref)`` (the paper's Fig. 9b).

    ``q`` and ``−q`` are one attitude, hence the sign. Both inputs are normalised first; rows where
    either is missing (NaN, zero) give NaN.
    """
    est = _as_quats("estimate", estimate)
    ref = _as_quats("reference", reference)
    if est.shape != ref.shape:
        raise ValueError(f"estimate has shape {est.shape} but reference has {ref.shape}")
    ok = valid_rows(est) & valid_rows(ref)
    out = np.full(est.shape, np.nan)
    q = est[ok] / np.linalg.norm(est[ok], axis=1, keepdims=True)
    r = ref[ok] / np.linalg.norm(ref[ok], axis=1, keepdims=True)
    s = np.where(np.sum(q * r, axis=1, keepdims=True) < 0.0, -1.0, 1.0)
    out[ok] = s * q - r
    return out


def euler_deg(quat) -> np.ndarray:
    """Roll, pitch, yaw (deg, ZYX) per row; missing rows (NaN, zero) stay NaN."""
    from .frames import euler_from_quat

    q = _as_quats("quat", quat)
    out = np.full((q.shape[0], 3), np.nan)
    ok = valid_rows(q)
    if np.any(ok):
        out[ok] = euler_from_quat(q[ok])
    return out


def euler_errors_deg(estimate, reference) -> np.ndarray:
    """Roll, pitch, yaw of the estimate minus the reference's (deg), wrapped to [−180°, 180°)."""
    d = euler_deg(estimate) - euler_deg(reference)
    return (d + 180.0) % 360.0 - 180.0
