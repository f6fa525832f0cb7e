"""The relative orientation of two sensors: :func:`relative_orientation`.

``conj(q_parent) ⊗ q_child`` of the two *sensors*' attitudes (Hamilton, scalar first): the child
sensor's axes seen in the parent sensor's axes. It does not depend on the earth frame (NED or ENU
change both attitudes by the same rotation), and the angles of a joint come from it once the
sensors' mountings on their segments are known (:mod:`coahrs.body`).

Each sensor is estimated by the single-sensor observer (:func:`coahrs.estimate`, the same variant
and parameters for both). With ``joint=None`` that is all: no kinematic assumption, and the
heading of two 6D estimates drifts apart with the gyroscopes' bias (with magnetometers it is as
good as the field is the same at both sensors). With ``joint="hinge"`` or ``"2dof"`` the joint's
constraint holds the child's heading to the parent's (:mod:`coahrs.joint_heading`).
"""

from __future__ import annotations

import warnings

import numpy as np

from dataclasses import dataclass

from ..arguments import describe
from ..joint_heading import JointOffsets, apply_heading, estimate_chain, heading_offsets, joint_params
from ..observer import estimate, time_steps
from ..quaternion import quat_conj, quat_mul
from .alignment import CalibrationError
from .joint_constraints import axes_advice, estimate_joint_axes

__all__ = ["JOINTS", "RelativeOrientation", "relative_orientation", "sensor_inputs"]

#: Values of ``joint`` that :func:`relative_orientation` knows.
JOINTS = (None, "hinge", "2dof")


@dataclass
class RelativeOrientation:
    """:func:`relative_orientation` with ``full_output=True``.

    Attributes
    ----------
    quat : ndarray (N, 4)
        ``conj(q_parent) ⊗ q_child``, the child in the parent's heading.
    joint : None, "hinge" or "2dof"
    parent_axis, child_axis : ndarray (3,) or None
        The axes the constraint used (given, or estimated from the recording).
    offsets : JointOffsets or None
        The heading offset ``δ`` per sample, its uncertainty, the constraint's residual and flags
        (:attr:`JointOffsets.mismatch`: the joint does not move as its type says).
    """

    quat: np.ndarray
    joint: object = None
    parent_axis: np.ndarray = None
    child_axis: np.ndarray = None
    offsets: JointOffsets = None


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


def _axes(joint, gp, gc, qp, qc, dt, sixd):
    """A joint's axes in the two sensors' axes from the recording (functional calibration)."""
    try:
        return estimate_joint_axes(joint, gp, gc, qp, qc, dt_s=dt, heading_offset=sixd)
    except CalibrationError as exc:
        raise ValueError(f"joint={joint!r} without axes: the axes could not be estimated from the recording "
                         f"({exc}); give axes=(parent_axis, child_axis)") from None


def relative_orientation(parent, child, *, rate_hz=None, timestamps_s=None, joint=None, variant="extended",
                         axes=None, axis_angle_deg=None, full_output=False, joint_settings=None,
                         **params):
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
        None (the default): no kinematic assumption, each sensor estimated alone. ``"hinge"`` or
        ``"2dof"``: the child's heading follows the parent's through the joint's constraint
        (:mod:`coahrs.joint_heading`: Laidig 2017 for a hinge, Laidig 2022 for a 2-DoF joint),
        so the relative heading does not drift without magnetometers; with magnetometers the
        two fields pull only where both are undisturbed and the constraint wins where excited.
    axes : (parent_axis, child_axis), optional
        The joint's axis (hinge) or its first and second axes (2-DoF) in the parent and child
        sensor's axes; default: estimated from the data (Seel 2012 for a hinge, Laidig 2022 for
        a 2-DoF joint): for the causal variants on the fly, from the samples so far (a hinge's in
        the C chain, a 2-DoF joint's fitted on the last 30 s in the chain too, the first fit
        after 2 s of data); for ``"offline"`` from the whole recording.
    axis_angle_deg : float, optional
        The constant angle between a 2-DoF joint's axes (default: 90, or the estimate's).
    full_output : bool
        Return a :class:`RelativeOrientation` (the axes, the offsets, the constraint's residual
        per sample and where it says the joint is of another type).
    joint_settings : dict, optional
        Other fields of the joint's ``CoahrsJointParams`` (SI units).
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
    if joint is not None and not (isinstance(joint, str) and joint in JOINTS[1:]):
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
    timing = timings[0][1]
    kw = {"timestamps_s": timing} if np.ndim(timing) else {"rate_hz": timing}
    if joint is None:
        if axes is not None or axis_angle_deg is not None:
            raise ValueError("axes and axis_angle_deg belong to joint='hinge' or '2dof', not to joint=None")
        q_parent = estimate(gp, ap, mp, variant=variant, **kw, **params)
        q_child = estimate(gc, ac, mc, variant=variant, **kw, **params)
        rel = quat_mul(quat_conj(q_parent), q_child)
        return RelativeOrientation(rel) if full_output else rel
    n = gp.shape[0]
    dt = np.full(n, 1.0 / float(timing)) if np.ndim(timing) == 0 else time_steps(np.asarray(timing, dtype=float))
    # Each sensor alone, offline: what the offline variant smooths, and what a 2-DoF joint's axes
    # rest on (the more accurate orientations; a hinge's come from the gyroscopes alone). The
    # causal variants run the two sensors in the C chain below and need neither.
    q_parent = q_child = None
    if variant == "offline":
        q_parent = estimate(gp, ap, mp, variant="offline", **kw, **params)
        q_child = estimate(gc, ac, mc, variant="offline", **kw, **params)
    settings = dict(joint_settings or {})
    if axes is None and variant != "offline":
        # causal: the axes on the fly from the samples so far only (a hinge's in the C chain, a
        # 2-DoF joint's fitted on the last 30 s in the chain too, core/src/two_dof_axes.c)
        pa, ca, angle = (0.0, 0.0, 1.0), (0.0, 0.0, 1.0), 90.0
        settings["estimate_axes"] = 1
    elif axes is None:
        pa, ca, angle = _axes(joint, gp, gc, q_parent, q_child, dt, mp is None)
    else:
        if not isinstance(axes, (tuple, list)) or len(axes) != 2:
            raise ValueError(f"axes must be (parent_axis, child_axis), got {describe(axes)}")
        pa, ca, angle = axes[0], axes[1], 90.0
    if axis_angle_deg is not None:
        angle = axis_angle_deg
    jp = joint_params(joint, pa, ca, axis_angle_deg=angle, **settings)
    if variant == "offline":
        # whole recording: the offsets forwards and backwards on the offline attitudes, fused
        offsets = heading_offsets(q_parent, q_child, params=jp, dt_s=dt, smooth=True)
        q_child = apply_heading(q_child, offsets.delta_rad)
    else:
        # causal: the C chain of the two sensors, as a microcontroller runs it
        chain = estimate_chain([(gp, ap, mp), (gc, ac, mc)], [-1, 0], [None, jp], variant=variant, **kw, **params)
        q_parent, q_child = chain.quat[:, 0], chain.quat[:, 1]
        # the axes in use at the end (estimated ones: the last trusted; NaN where none ever was)
        pa, ca = chain.axes[1] if chain.axes[1] is not None else (np.full(3, np.nan), np.full(3, np.nan))
        if chain.axes[1] is None:
            what = "hinge" if joint == "hinge" else "2-DoF joint"
            warnings.warn(f"joint={joint!r}: the movement did not determine the {what}'s axes ({axes_advice(joint)}), "
                          f"so its heading was not constrained; give axes=(parent_axis, child_axis)", stacklevel=2)
        offsets = JointOffsets(chain.delta_rad[:, 1], chain.delta_sigma_deg[:, 1], chain.residual_deg[:, 1],
                               chain.joint_flags[:, 1])
    rel = quat_mul(quat_conj(q_parent), q_child)
    if not full_output:
        return rel
    if variant == "offline":
        pa, ca = jp["parent_axis"], jp["child_axis"]
    return RelativeOrientation(rel, joint, np.asarray(pa), np.asarray(ca), offsets)
