"""Sensor-to-segment alignment from a static pose whose segment orientations are known.

The subject holds a pose (an N-pose: standing upright, arms hanging; a T-pose: arms straight out to
the sides; or any pose whose segment orientations the user gives) still for a second or more. In
that stretch each segment's orientation ``q_segment`` is known, and its sensor's ``q_sensor`` is
measured, so the sensor → segment rotation is (convention of :mod:`coahrs.body.alignment`)

    ``mounting = conj(q_segment) ⊗ q_sensor``,

averaged over the stretch (:func:`static_pose_alignment`). The sensor orientations come from an
orientation estimate of each sensor (``coahrs.estimate``) in the earth frame the pose is written
in; for the segments' heading to mean anything the sensors must share that frame's heading (a
magnetometer in a homogeneous field), and the direction the subject faces must be given
(``forward`` of :func:`pose_orientation`).

Without orientations the accelerometers still give the vertical (:func:`vertical_alignment`): at
rest a sensor measures the specific force, ``+g`` along the up direction, so the segment's up axis
in the sensor's axes is the mean accelerometer direction; the rotation about the vertical is then
left free (``SegmentAlignment.free_axis``), for a functional calibration or a heading to fix.

:func:`find_still` finds the still stretch, common to all the sensors given, from the spread of
their gyroscopes and accelerometers in a sliding window.
"""

from __future__ import annotations

import numpy as np

from ..arguments import positive
from ..quaternion import quat_angle, quat_conj, quat_from_matrix, quat_mul, quat_rows
from .alignment import CalibrationError, SegmentAlignment, as_rows3, as_unit3, axis_alignment
from .euler import axis_quat

__all__ = ["POSES", "find_still", "pose_orientation", "static_pose_alignment", "vertical_alignment"]

#: Named segment poses of :func:`pose_orientation`.
POSES = ("upright", "abducted")

_UP = {"ENU": np.array([0.0, 0.0, 1.0]), "NED": np.array([0.0, 0.0, -1.0])}


def _window_std(x, size):
    """Per window start ``k``: the largest (over axes) standard deviation of ``x[k:k+size]``."""
    c1 = np.concatenate([np.zeros((1, 3)), np.cumsum(x, axis=0)])
    c2 = np.concatenate([np.zeros((1, 3)), np.cumsum(x * x, axis=0)])
    s1, s2 = c1[size:] - c1[:-size], c2[size:] - c2[:-size]
    var = np.maximum(s2 / size - (s1 / size) ** 2, 0.0)
    return np.sqrt(var.max(axis=1)), np.linalg.norm(s1 / size, axis=1)


def find_still(*inputs, rate_hz, min_duration_s=1.0, gyr_std_dps=1.5, max_rate_dps=5.0,
               acc_std_mps2=0.1) -> slice:
    """The longest stretch in which every sensor given is still, as a ``slice`` of sample indices.

    A window of ``min_duration_s`` is still when, for every sensor, each gyroscope axis varies by
    less than ``gyr_std_dps`` (standard deviation), the mean rate is below ``max_rate_dps`` (a
    gyroscope bias passes, a steady turn does not) and each accelerometer axis varies by less than
    ``acc_std_mps2``; the stretch is the longest run of samples covered by still windows.

    Parameters
    ----------
    *inputs : tuples ``(gyr, acc, ...)``
        One per sensor (e.g. ``session.inputs(name)``): ``(N, 3)`` rad/s and m/s², on one time
        base; further members (a magnetometer) are ignored.
    rate_hz : float
    min_duration_s, gyr_std_dps, max_rate_dps, acc_std_mps2 : float

    Raises
    ------
    CalibrationError
        No stretch of ``min_duration_s`` is still: says the longest calm stretch found and what to
        do.
    """
    rate = positive("rate_hz", rate_hz)
    if not inputs:
        raise ValueError("find_still needs at least one sensor's (gyr, acc)")
    n = None
    ok = None
    size = max(int(round(min_duration_s * rate)), 2)
    worst_gyr = worst_acc = None
    for k, sig in enumerate(inputs):
        if not isinstance(sig, (tuple, list)) or len(sig) < 2:
            raise ValueError(f"input {k + 1} must be a tuple (gyr, acc, ...), got {type(sig).__name__}")
        gyr = as_rows3(f"gyr of input {k + 1}", sig[0], n)
        n = gyr.shape[0]
        acc = as_rows3(f"acc of input {k + 1}", sig[1], n)
        if n < size:
            raise CalibrationError(f"the recording has {n} samples ({n / rate:.2f} s), shorter than the "
                                   f"{min_duration_s:g} s a still stretch needs")
        g_std, g_mean = _window_std(np.rad2deg(gyr), size)
        a_std, _ = _window_std(acc, size)
        calm = (g_std < gyr_std_dps) & (g_mean < max_rate_dps) & (a_std < acc_std_mps2)
        ok = calm if ok is None else ok & calm
        worst_gyr = g_std if worst_gyr is None else np.maximum(worst_gyr, g_std)
        worst_acc = a_std if worst_acc is None else np.maximum(worst_acc, a_std)
    covered = np.zeros(n + 1, dtype=int)
    starts = np.flatnonzero(ok)
    np.add.at(covered, starts, 1)
    np.add.at(covered, starts + size, -1)
    still = np.cumsum(covered[:-1]) > 0
    if not still.any():
        k = int(np.argmin(worst_gyr / gyr_std_dps + worst_acc / acc_std_mps2))
        raise CalibrationError(
            f"no still stretch of {min_duration_s:g} s: the calmest window (at {k / rate:.2f} s) has the "
            f"gyroscope varying by {worst_gyr[k]:.2f} °/s (limit {gyr_std_dps:g}) and the accelerometer by "
            f"{worst_acc[k]:.3f} m/s² (limit {acc_std_mps2:g}); hold the pose still for at least "
            f"{min_duration_s:g} s, or give the stretch (still=(start_s, stop_s))")
    edges = np.flatnonzero(np.diff(np.concatenate([[0], still.astype(int), [0]])))
    runs = edges.reshape(-1, 2)
    start, stop = runs[int(np.argmax(runs[:, 1] - runs[:, 0]))]
    return slice(int(start), int(stop))


def pose_orientation(pose, forward, *, frame="ENU", side="right") -> np.ndarray:
    """The orientation (segment → earth, ``[w, x, y, z]``) of a segment in a named pose.

    Parameters
    ----------
    pose : {"upright", "abducted"}
        ``"upright"``: the segment vertical, its Y (superior) axis up, X (anterior) along
        ``forward``, Z to the right: every segment of an N-pose, and the trunk and legs of a
        T-pose. ``"abducted"``: an arm segment held straight out to its side, horizontal, palm
        down (a T-pose's arms): the upright orientation turned about the anterior axis by 90°, so
        that its Y axis (pointing towards the shoulder) points to the body's left for a right arm.
    forward : array_like (3,)
        The direction the subject faces, in the earth frame (its vertical component is dropped).
    frame : {"ENU", "NED"}
    side : {"right", "left"}
        The limb of an ``"abducted"`` segment.
    """
    if pose not in POSES:
        raise ValueError(f"pose must be one of {', '.join(map(repr, POSES))}, got pose={pose!r}")
    if frame not in _UP:
        raise ValueError(f"frame must be 'ENU' or 'NED', got frame={frame!r}")
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got side={side!r}")
    up = _UP[frame]
    f = as_unit3("forward", forward)
    f = f - (f @ up) * up
    if np.linalg.norm(f) < 1e-6:
        raise ValueError(f"forward must not be vertical (it is the direction the subject faces), "
                         f"got forward={forward!r}")
    f /= np.linalg.norm(f)
    q = quat_from_matrix(np.column_stack([f, up, np.cross(f, up)]))
    if pose == "abducted":
        q = quat_mul(q, axis_quat(np.array([1.0, 0.0, 0.0]), np.deg2rad(-90.0 if side == "right" else 90.0)))
    return q


def _still_slice(still, n, rate_hz, inputs):
    """``still`` (a slice, ``(start_s, stop_s)`` or None → :func:`find_still` of ``inputs``) as a
    slice of a recording of ``n`` samples."""
    if still is None:
        if inputs is None:
            raise ValueError("give still=(start_s, stop_s) or a slice, or gyr and acc to find the still stretch in")
        return find_still(inputs, rate_hz=rate_hz)
    if isinstance(still, slice):
        sl = slice(*still.indices(n))
    else:
        try:
            start_s, stop_s = (float(x) for x in still)
        except (TypeError, ValueError):
            raise ValueError(f"still must be a slice or (start_s, stop_s), got still={still!r}") from None
        if rate_hz is None:
            raise ValueError("still=(start_s, stop_s) needs rate_hz")
        sl = slice(max(int(round(start_s * rate_hz)), 0), min(int(round(stop_s * rate_hz)), n))
    if sl.stop - sl.start < 1:
        raise ValueError(f"still={still!r} holds no sample of the {n} given")
    return sl


def _still_quality(sl, rate_hz):
    """``still_s`` and ``still_start_s`` of the stretch (NaN without a rate)."""
    if not rate_hz:
        return {"still_s": float("nan"), "still_start_s": float("nan")}
    return {"still_s": (sl.stop - sl.start) / rate_hz, "still_start_s": sl.start / rate_hz}


def static_pose_alignment(segment_quat, sensor_quat, *, still=None, gyr=None, acc=None, rate_hz=None,
                          sensor=None, segment=None) -> SegmentAlignment:
    """The sensor → segment rotation from a pose held still whose segment orientation is known.

    ``mounting = conj(q_segment) ⊗ q_sensor`` averaged over the still stretch (the normalised mean
    of the sign-aligned quaternions, which is the chordal L2 mean to second order in the spread).

    Parameters
    ----------
    segment_quat : array_like (4,)
        The segment's orientation in the pose (segment → earth), e.g. from :func:`pose_orientation`.
    sensor_quat : array_like (N, 4)
        The sensor's orientation estimates (sensor → earth, the same earth frame).
    still : slice or (start_s, stop_s), optional
        The stretch the pose is held; default: :func:`find_still` of ``(gyr, acc)``.
    gyr, acc : array_like (N, 3), optional
        The sensor's signals, to find the still stretch in.
    rate_hz : float, optional
        Needed with ``still=(start_s, stop_s)`` or to find the stretch.
    sensor, segment : str, optional

    Returns
    -------
    SegmentAlignment
        Method ``"static_pose"``; quality ``spread_deg`` (RMS angle of the per-sample rotations
        from their mean: how still the pose and the estimate were), ``still_s`` (length of the
        stretch) and ``still_start_s`` (where it begins; with ``rate_hz``).
    """
    q_pose = quat_rows("segment_quat", np.atleast_2d(np.asarray(segment_quat, dtype=float)), 1)[0]
    q_pose = q_pose / np.linalg.norm(q_pose)
    q_s = quat_rows("sensor_quat", sensor_quat)
    n = q_s.shape[0]
    if rate_hz is not None:
        rate_hz = positive("rate_hz", rate_hz)
    inputs = None
    if gyr is not None and acc is not None:
        inputs = (as_rows3("gyr", gyr, n), as_rows3("acc", acc, n))
    sl = _still_slice(still, n, rate_hz, inputs)
    m = quat_mul(quat_conj(q_pose), q_s[sl])
    m = m[np.all(np.isfinite(m), axis=1)]
    if m.shape[0] == 0:
        raise ValueError("sensor_quat has no finite row in the still stretch")
    m = m * np.where(m @ m[0] < 0, -1.0, 1.0)[:, None]
    mean = m.sum(axis=0)
    mean /= np.linalg.norm(mean)
    spread = np.rad2deg(np.sqrt(np.mean(quat_angle(quat_mul(quat_conj(mean), m)) ** 2)))
    quality = {"spread_deg": float(spread), **_still_quality(sl, rate_hz)}
    return SegmentAlignment(mean, "static_pose", sensor, segment, quality=quality,
                            reference="static pose: mounting = conj(q_segment) ⊗ q_sensor, averaged over the "
                                      "still stretch")


def vertical_alignment(acc, *, segment_up=(0.0, 1.0, 0.0), still=None, gyr=None, rate_hz=None,
                       sensor=None, segment=None) -> SegmentAlignment:
    """The sensor → segment rotation that puts the measured vertical on the segment's up axis; the
    rotation about the vertical is left free.

    Parameters
    ----------
    acc : array_like (N, 3)
        Specific force (m/s², the axis pointing up reads +g at rest).
    segment_up : array_like (3,)
        The segment axis that points up in the pose (default Y: the ISB superior axis, upright).
    still, gyr, rate_hz, sensor, segment
        As for :func:`static_pose_alignment` (``gyr`` to find the still stretch in).

    Returns
    -------
    SegmentAlignment
        Method ``"vertical"``, ``free_axis = segment_up``; quality ``spread_deg`` (RMS angle of the
        accelerometer samples from their mean direction), ``acc_norm_mps2`` (should be g),
        ``still_s``, ``still_start_s``.
    """
    a = as_rows3("acc", acc)
    n = a.shape[0]
    if rate_hz is not None:
        rate_hz = positive("rate_hz", rate_hz)
    inputs = None if gyr is None else (as_rows3("gyr", gyr, n), a)
    sl = _still_slice(still, n, rate_hz, inputs)
    part = a[sl]
    part = part[np.all(np.isfinite(part), axis=1)]
    mean = part.mean(axis=0) if part.shape[0] else np.zeros(3)
    if not np.linalg.norm(mean) > 2.0:
        raise CalibrationError(f"the accelerometer reads {np.linalg.norm(mean):.3f} m/s² in the still stretch: "
                               f"no gravity to find the vertical from (is acc in m/s²?)")
    up = mean / np.linalg.norm(mean)
    cos = np.clip(part @ up / np.linalg.norm(part, axis=1), -1.0, 1.0)
    quality = {"spread_deg": float(np.rad2deg(np.sqrt(np.mean(np.arccos(cos) ** 2)))),
               "acc_norm_mps2": float(np.linalg.norm(mean)), **_still_quality(sl, rate_hz)}
    return axis_alignment(up, segment_up, method="vertical", sensor=sensor, segment=segment, quality=quality,
                          reference="static pose, accelerometer only: the specific force at rest points up")
