"""The layout of orientation files, shared by their writer and their reader."""

from __future__ import annotations

import numpy as np

from ..frames import euler_from_quat

__all__ = ["ORIENTATION_COLUMNS", "euler_deg"]

#: Columns of an orientation file, in order (error columns follow).
ORIENTATION_COLUMNS = ("time_s", "q_w", "q_x", "q_y", "q_z", "roll_deg", "pitch_deg", "yaw_deg")


def euler_deg(quat: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (degrees, ZYX) of each row; NaN where the quaternion is not finite or zero."""
    out = np.full((quat.shape[0], 3), np.nan)
    with np.errstate(invalid="ignore"):
        ok = np.all(np.isfinite(quat), axis=1) & (np.linalg.norm(quat, axis=1) > 1e-12)
    if ok.any():
        out[ok] = np.atleast_2d(euler_from_quat(quat[ok]))
    return out
