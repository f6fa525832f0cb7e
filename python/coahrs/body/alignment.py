"""Sensor-to-segment alignment: the rotation from a sensor's axes to its segment's axes, however it
was found, as one type.

A :class:`SegmentAlignment` holds the rotation ``mounting`` (``[w, x, y, z]``, sensor → segment, the
convention of :attr:`coahrs.body.model.Segment.mounting`: ``q_segment = q_sensor ⊗ conj(mounting)``),
the method that found it, the part it leaves undetermined and the method's quality figures. Three
ways make one:

- **given** by the user (:func:`alignment_given`, :func:`model_alignments`: the model's
  ``Segment.mounting``);
- from a **static pose** whose segment orientations are known (:mod:`coahrs.body.static_pose`);
- by **functional calibration** during free movement: of a hinge from the gyroscopes
  (:mod:`coahrs.body.joint_axes`), of a 2-DoF joint from the gyroscopes and the orientations
  (:mod:`coahrs.body.two_dof_axes`); they find a joint axis in the sensor's axes, so the rotation
  about that axis stays free (:attr:`SegmentAlignment.free_axis`).

The rotation is what the single-sensor observer takes as a mounting: ``coahrs.estimate(gyr, acc,
mag, mount_gyr=a.mounting, mount_acc=a.mounting, mount_mag=a.mounting, ...)`` estimates the
segment's orientation instead of the sensor's (its ``mount_*`` map sensor axes to body axes).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Optional

import numpy as np

from ..quaternion import quat_conj, quat_from_matrix, quat_mul, quat_rotate, quat_rows, quat_to_matrix
from .model import BodyModel

__all__ = ["CalibrationError", "SegmentAlignment", "alignment_given", "model_alignments", "quat_between",
           "as_unit3", "as_rows3", "axis_alignment"]


class CalibrationError(ValueError):
    """Data that cannot give an alignment (no still stretch, a movement that does not excite a
    joint): says what was found and what to record or give instead."""


def _mounting_quat(value, name="mounting") -> np.ndarray:
    """A unit quaternion ``[w, x, y, z]`` from a quaternion, a 3×3 rotation matrix or a scipy
    Rotation; else a ValueError naming ``name``."""
    if hasattr(value, "as_matrix"):
        value = value.as_matrix()
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is not None and arr.shape == (4,) and np.all(np.isfinite(arr)) and np.linalg.norm(arr) > 1e-9:
        return arr / np.linalg.norm(arr)
    if arr is not None and arr.shape == (3, 3) and np.all(np.isfinite(arr)):
        if np.allclose(arr @ arr.T, np.eye(3), atol=1e-6) and np.linalg.det(arr) > 0:
            return quat_from_matrix(arr)
        raise ValueError(f"{name} must be a rotation matrix (orthonormal, determinant +1), got {value!r}")
    raise ValueError(f"{name} must be a finite non-zero quaternion [w, x, y, z], a 3x3 rotation matrix "
                     f"or a scipy Rotation, got {value!r}")


def quat_between(a, b) -> np.ndarray:
    """The shortest rotation ``q`` (``[w, x, y, z]``) with ``R(q) a ∥ b`` for 3-vectors ``a``, ``b``
    (any norm); for opposite vectors a half turn about an axis perpendicular to both."""
    a = np.asarray(a, dtype=float) / np.linalg.norm(a)
    b = np.asarray(b, dtype=float) / np.linalg.norm(b)
    c = float(a @ b)
    if c < -1.0 + 1e-12:
        perp = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
        return np.concatenate([[0.0], perp / np.linalg.norm(perp)])
    q = np.concatenate([[1.0 + c], np.cross(a, b)])
    return q / np.linalg.norm(q)


@dataclass(frozen=True)
class SegmentAlignment:
    """The rotation from a sensor's axes to its segment's axes, and how it was found.

    Attributes
    ----------
    mounting : ndarray (4,)
        Sensor → segment rotation ``[w, x, y, z]``: a vector ``v`` in sensor axes is
        ``R(mounting) v`` in segment axes, and ``q_segment = q_sensor ⊗ conj(mounting)``.
    method : str
        ``"given"``, ``"static_pose"``, ``"vertical"`` (static pose, accelerometer only),
        ``"hinge_seel2012"`` or ``"2dof_laidig2022"``.
    sensor, segment : str or None
        Names, where known.
    free_axis : ndarray (3,) or None
        A segment axis about which the rotation is not determined by the method (the vertical
        of a pose seen by the accelerometer only; a hinge's axis, about which functional
        calibration cannot tell the segment's zero): ``mounting`` is then the shortest rotation
        that fits, and ``R_free ⊗ mounting`` for any rotation ``R_free`` about ``free_axis`` fits
        the data equally. None: fully determined.
    quality : mapping of str → float
        The method's quality figures (names with their units, e.g. ``"spread_deg"``); see the
        function that made it.
    reference : str
        Where the method comes from.
    """

    mounting: np.ndarray
    method: str
    sensor: Optional[str] = None
    segment: Optional[str] = None
    free_axis: Optional[np.ndarray] = None
    quality: Mapping[str, float] = field(default_factory=dict)
    reference: str = ""

    @property
    def matrix(self) -> np.ndarray:
        """``R(mounting)``, 3×3: sensor axes → segment axes."""
        return quat_to_matrix(self.mounting)

    def segment_quat(self, sensor_quat) -> np.ndarray:
        """Segment orientations ``q_sensor ⊗ conj(mounting)`` ``(N, 4)`` of sensor orientations
        ``(N, 4)`` (any earth frame; the segment's are in the same)."""
        q = quat_rows("sensor_quat", sensor_quat)
        return quat_mul(q, quat_conj(self.mounting))

    def to_segment(self, v) -> np.ndarray:
        """Vectors ``(N, 3)`` (or ``(3,)``) in sensor axes, in segment axes."""
        return quat_rotate(self.mounting, np.asarray(v, dtype=float))


def alignment_given(mounting, *, sensor=None, segment=None) -> SegmentAlignment:
    """A user-given sensor → segment rotation as a :class:`SegmentAlignment` (method ``"given"``).

    Parameters
    ----------
    mounting : array_like or scipy Rotation
        A quaternion ``[w, x, y, z]`` (normalised here), a 3×3 rotation matrix (sensor axes →
        segment axes, the ``mount_gyr`` of :func:`coahrs.estimate`) or a scipy Rotation.
    sensor, segment : str, optional
    """
    return SegmentAlignment(_mounting_quat(mounting), "given", sensor, segment,
                            reference="given by the user")


def model_alignments(model: BodyModel) -> dict:
    """``{sensor: SegmentAlignment}`` of the segments whose ``mounting`` the model gives."""
    if not isinstance(model, BodyModel):
        raise ValueError(f"model must be a BodyModel, got model={type(model).__name__}")
    return {s.sensor: SegmentAlignment(np.asarray(s.mounting, dtype=float), "given", s.sensor, s.name,
                                       reference="the body model's Segment.mounting")
            for s in model.segments if s.mounting is not None}


def as_unit3(name, value) -> np.ndarray:
    """``value`` as a unit 3-vector, or a ValueError naming ``name``."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        v = None
    if v is None or v.shape != (3,) or not np.all(np.isfinite(v)) or np.linalg.norm(v) < 1e-9:
        raise ValueError(f"{name} must be a finite non-zero 3-vector such as [0, 0, 1], got {name}={value!r}")
    return v / np.linalg.norm(v)


def as_rows3(name, value, n=None, *, what="shaped (N, 3)") -> np.ndarray:
    """``value`` as a float ``(N, 3)`` array (of ``n`` rows when given), or a ValueError naming
    ``name`` and saying ``what`` it must be."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must be {what}, got "
                         f"{'shape ' + str(arr.shape) if arr is not None else repr(value)}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name} has {arr.shape[0]} rows, the other signals {n} (give them on one time base)")
    return arr


def axis_alignment(axis_sensor, axis_segment, *, method, sensor=None, segment=None,
                   quality=None, reference="") -> SegmentAlignment:
    """The alignment that turns the sensor-axes vector ``axis_sensor`` onto the segment-axes vector
    ``axis_segment`` by the shortest rotation, the rotation about ``axis_segment`` left free."""
    a = as_unit3("axis_segment", axis_segment)
    return SegmentAlignment(quat_between(as_unit3("axis_sensor", axis_sensor), a), method, sensor, segment,
                            free_axis=a, quality=dict(quality or {}), reference=reference)
