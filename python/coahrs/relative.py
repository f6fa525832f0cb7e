"""The relative orientation of two sensors: :func:`relative_orientation`.

``conj(q_parent) ⊗ q_child`` of the two *sensors*' attitudes (Hamilton, scalar first): the child
sensor's axes seen in the parent sensor's axes. It does not depend on the earth frame (NED or ENU
change both attitudes by the same rotation), and the angles of a joint come from it once the
sensors' mountings on their segments are known (:mod:`coahrs.body`).

In this version each sensor is estimated alone by the single-sensor observer
(:func:`coahrs.estimate`, the same variant and parameters for both): no kinematic assumption.
The heading of two 6D estimates drifts apart with the gyroscopes' bias; with magnetometers the
relative heading is as good as the field is the same at both sensors.
"""

from __future__ import annotations

import numpy as np

from .arguments import describe
from .observer import estimate
from .quaternion import quat_conj, quat_mul

__all__ = ["JOINTS", "relative_orientation", "sensor_inputs"]

#: Values of ``joint`` that :func:`relative_orientation` knows; only None runs in this version.
JOINTS = (None, "hinge", "2dof")

_CONSTRAINED = ("the heading constraint of a {joint} joint (its axes the same line seen from both sensors) "
                "is not built yet: joint=None estimates each sensor alone, with no kinematic assumption; "
                "the joint's axes for calibration come from coahrs.body")


def sensor_inputs(name: str, value):
    """``(gyr, acc, mag_or_None, timing_or_None)`` of a sensor given as ``(gyr, acc)``,
    ``(gyr, acc, mag)`` or ``(gyr, acc, mag, rate_hz or timestamps_s)``; gyr, acc and mag as
    float ``(N, 3)`` arrays of one length. A ValueError naming ``name`` (and the item) otherwise."""
    if not isinstance(value, (tuple, list)) or not 2 <= len(value) <= 4:
        raise ValueError(f"{name} must be a tuple (gyr, acc, mag_or_None) of (N, 3) arrays, got {describe(value)}")
    items = list(value) + [None] * (4 - len(value))
    arrays = []
    for k, (label, v) in enumerate(zip(("gyr", "acc", "mag"), items[:3])):
        if v is None and label == "mag":
            arrays.append(None)
            continue
        try:
            arr = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{name}[{k}] ({label}) must be an (N, 3) array of numbers, got {describe(v)}") from None
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise ValueError(f"{name}[{k}] ({label}) must be shaped (N, 3), got shape {arr.shape}")
        if arrays and arr.shape[0] != arrays[0].shape[0]:
            raise ValueError(f"{name}[{k}] ({label}) has {arr.shape[0]} samples but {name}[0] (gyr) has "
                             f"{arrays[0].shape[0]}")
        arrays.append(arr)
    return arrays[0], arrays[1], arrays[2], items[3]


def _same_timing(a, b) -> bool:
    if np.ndim(a) == 0 or np.ndim(b) == 0:
        return np.ndim(a) == np.ndim(b) and float(a) == float(b)
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.all(a == b))


def _timing_text(timing) -> str:
    return f"{float(timing):g} Hz" if np.ndim(timing) == 0 else "its own time stamps"


def relative_orientation(parent, child, *, rate_hz=None, timestamps_s=None, joint=None, variant="extended",
                         **params) -> np.ndarray:
    """The child sensor's attitude relative to the parent sensor's, ``conj(q_parent) ⊗ q_child``.

    Parameters
    ----------
    parent, child : tuple
        Each sensor's ``(gyr, acc, mag_or_None)``: ``(N, 3)`` arrays of one length on one time
        base (gyr rad/s, acc specific force m/s², mag any unit or None), as
        :meth:`coahrs.body.ChainRecording.inputs` and :meth:`coahrs.body.Session.inputs` give
        them. A fourth item, the sensor's own ``rate_hz`` or ``timestamps_s``, is allowed where
        it is the same for both (and as the shared one): sensors of different rates or time
        stamps are put on one time base first (:class:`coahrs.body.Session`).
    rate_hz : float, optional
        Sampling rate (Hz) of both; or ``timestamps_s``, shape ``(N,)``. Exactly one of the two
        (here or in the tuples).
    joint : None, "hinge" or "2dof"
        None (the default): no kinematic assumption, each sensor estimated alone. ``"hinge"`` and
        ``"2dof"`` (the heading constraint through the joint, "Body segments II") are refused
        with a ValueError in this version rather than accepted and ignored; a joint's axes for
        sensor-to-segment calibration come from :mod:`coahrs.body`.
    variant : {"extended", "paper", "offline"}
        The single-sensor observer that estimates each sensor (:func:`coahrs.estimate`).
    **params
        Passed to :func:`coahrs.estimate` for both sensors (``frame``, gains, ...).

    Returns
    -------
    ndarray, shape (N, 4)
        ``[w, x, y, z]``, the child sensor's axes in the parent sensor's axes.

    Raises
    ------
    ValueError
        A sensor not a tuple of ``(N, 3)`` arrays, sensors of different lengths, rates or time
        stamps, a magnetometer at one sensor only, an unknown ``joint``, or what
        :func:`coahrs.estimate` refuses; each message names the argument.

    Examples
    --------
    >>> knee = coahrs.relative_orientation(rec.inputs("thigh_imu"), rec.inputs("shank_imu"), rate_hz=100.0)
    """
    if joint is not None and not (isinstance(joint, str) and joint in JOINTS):
        raise ValueError(f"joint must be None, 'hinge' or '2dof', got joint={joint!r}")
    gp, ap, mp, tp = sensor_inputs("parent", parent)
    gc, ac, mc, tc = sensor_inputs("child", child)
    if gp.shape[0] != gc.shape[0]:
        raise ValueError(f"child has {gc.shape[0]} samples but parent has {gp.shape[0]}: the two sensors must be "
                         f"on one time base (coahrs.body.Session puts recordings there)")
    if (mp is None) != (mc is None):
        has, lacks = ("parent", "child") if mc is None else ("child", "parent")
        raise ValueError(f"{has} has a magnetometer and {lacks} none (mag=None): a heading from the field and one "
                         f"from the gyroscope alone make no relative heading; give mag for both or for neither")
    shared = [("rate_hz", rate_hz), ("timestamps_s", timestamps_s)]
    shared = [(k, v) for k, v in shared if v is not None]
    if len(shared) > 1:
        raise ValueError("give exactly one of rate_hz and timestamps_s")
    own = [(n, t) for n, t in (("parent", tp), ("child", tc)) if t is not None]
    timings = own + shared
    for (n1, t1), (n2, t2) in zip(timings, timings[1:]):
        if not _same_timing(t1, t2):
            raise ValueError(f"{n1} is sampled at {_timing_text(t1)} but {n2} at {_timing_text(t2)}: the two sensors "
                             f"must be on one time base (coahrs.body.Session puts recordings there)")
    if not timings:
        raise ValueError("give exactly one of rate_hz and timestamps_s")
    if joint is not None:
        raise ValueError(f"joint={joint!r}: " + _CONSTRAINED.format(joint=joint))
    timing = timings[0][1]
    kw = {"timestamps_s": timing} if np.ndim(timing) else {"rate_hz": timing}
    q_parent = estimate(gp, ap, mp, variant=variant, **kw, **params)
    q_child = estimate(gc, ac, mc, variant=variant, **kw, **params)
    return quat_mul(quat_conj(q_parent), q_child)
