"""A body model's joints as heading constraints: which joints constrain the heading, their axes in
the sensors' axes, and every sensor's orientation in the root's heading.

A hinge or a 2-DoF joint of the model (:attr:`Joint.type`) holds its child sensor's heading to its
parent's (:mod:`coahrs.joint_heading`); a ball joint does not. The axes come from the segments'
alignments where those determine them (a mounting given or from the model, a full static pose, a
functional calibration of the joint): the convention's axes (``Convention.factors``) turned from the
segments' axes into the sensors' (``R(mounting)ᵀ``). Where an alignment leaves a needed axis free
(a static pose seen by the accelerometer only fixes the vertical), the joint's axes are estimated
from the two sensors' rates instead (Seel 2012, Laidig 2022), as
:func:`coahrs.relative_orientation` does.

:func:`constrained_orientations` is :func:`coahrs.body.estimate_joints`' step between the sensors'
own orientations and the segments': causal variants run the C chain (one step for all sensors, as
on a microcontroller, and as :class:`coahrs.body.JointsObserver` streams it), the offline variant
the offsets forwards and backwards over the offline orientations.
"""

from __future__ import annotations

from typing import Dict, Mapping, Optional, Tuple

import numpy as np

from ..joint_heading import JointOffsets, apply_heading, estimate_chain, heading_offsets, joint_params
from ..observer import time_steps
from ..quaternion import quat_conj, quat_rotate
from .alignment import CalibrationError, SegmentAlignment
from .joint_axes import hinge_axes_seel2012
from .model import BodyModel
from .two_dof_axes import two_dof_axes_laidig2022

__all__ = ["CONSTRAINTS", "CONSTRAINED_TYPES", "AXES_WINDOW_S", "axes_advice", "estimate_joint_axes",
           "joint_constraints", "chain_layout", "constrained_orientations"]

#: Values of ``constraint`` for :func:`coahrs.body.estimate_joints`.
CONSTRAINTS = ("auto", None)
#: Joint types whose constraint says something about the heading.
CONSTRAINED_TYPES = ("hinge", "2dof")


def _time_steps(timing, n):
    """The ``(N,)`` time steps of a session's ``{"rate_hz": …}`` or ``{"timestamps_s": …}``."""
    if "rate_hz" in timing:
        return np.full(n, 1.0 / float(timing["rate_hz"]))
    return time_steps(np.asarray(timing["timestamps_s"], dtype=float))


def _determined(alignment: SegmentAlignment, axis_seg) -> bool:
    """Whether ``alignment`` fixes the direction of ``axis_seg`` (segment axes) in sensor axes."""
    free = alignment.free_axis
    if free is None:
        return True
    f = np.asarray(free, dtype=float)
    return abs(float(np.dot(f / np.linalg.norm(f), axis_seg))) > np.cos(np.deg2rad(1.0))


def _from_alignments(joint, alignments):
    axes, signs = joint.angle_convention().factors()
    a0 = np.asarray(axes[0], dtype=float) * signs[0]
    a1 = a0 if joint.type == "hinge" else np.asarray(axes[1], dtype=float) * signs[1]
    p, c = alignments[joint.parent], alignments[joint.child]
    if not (_determined(p, a0) and _determined(c, a1)):
        return None
    angle = float(np.degrees(np.arccos(np.clip(np.dot(a0, a1), -1.0, 1.0))))
    return quat_rotate(quat_conj(p.mounting), a0), quat_rotate(quat_conj(c.mounting), a1), angle


#: A 2-DoF joint's axes are fitted on windows this long (s): the fit takes the heading offset
#: between the two 6D orientations as constant, which holds for tens of seconds (the gyroscopes'
#: unlearned vertical bias turns it by up to a degree per second), not for a whole recording.
AXES_WINDOW_S = 30.0
#: and on at most this many windows spread over the recording, the best fit kept.
AXES_WINDOWS = 8


def axes_advice(joint_type: str) -> str:
    """How the axes of a joint of this type, estimated as the recording goes, come to be determined."""
    if joint_type == "hinge":
        return ("estimated from the two gyroscopes as the recording goes, they need a few seconds of the joint "
                "moving together with turns of the whole limb")
    return ("fitted on the last 30 s as the recording goes, they need the joint moved about both of its axes, "
            "independently and widely, for 10-30 s")


def estimate_joint_axes(joint_type, gyr_parent, gyr_child, quat_parent, quat_child, *, dt_s, heading_offset=True):
    """A hinge's or 2-DoF joint's axes in the two sensors' axes from a recording:
    ``(parent_axis, child_axis, axis_angle_deg)``.

    A hinge by Seel 2012 on the whole recording (the gyroscopes alone: ``quat_parent`` and
    ``quat_child`` unused, may be None); a 2-DoF joint by Laidig 2022 on windows of
    :data:`AXES_WINDOW_S` (the orientations' heading offset constant within one), the fit of the
    smallest axis uncertainty among those without problems kept. ``dt_s``: the time steps (s),
    their median the rate. A CalibrationError when no fit can be had."""
    dt = np.asarray(dt_s, dtype=float)
    rate_hz = 1.0 / float(np.median(dt[dt > 0])) if np.any(dt > 0) else 1.0
    if joint_type == "hinge":
        fit = hinge_axes_seel2012(gyr_parent, gyr_child, rate_hz=rate_hz, strict=False)
        return fit.parent_axis, fit.child_axis, 90.0
    n = len(gyr_parent)
    size = max(int(AXES_WINDOW_S * rate_hz), 10)
    starts = np.unique(np.linspace(0, max(n - size, 0), min(AXES_WINDOWS, max(n // size, 1))).astype(int))
    fits = []
    for a in starts:
        w = slice(int(a), int(a) + size)
        try:
            fit = two_dof_axes_laidig2022(gyr_parent[w], gyr_child[w], quat_parent[w], quat_child[w],
                                          heading_offset=heading_offset, strict=False)
        except CalibrationError:
            continue
        spread = max(fit.quality["axis_std_deg_parent"], fit.quality["axis_std_deg_child"])
        fits.append((len(fit.problems) > 0, spread, fit))
    if not fits:
        raise CalibrationError("no stretch of the recording determines the 2-DoF joint's axes (move the joint "
                               "about both of its axes, independently, for half a minute)")
    fit = min(fits, key=lambda f: (f[0], f[1]))[2]
    return fit.parent_axis, fit.child_axis, float(fit.quality["axes_angle_deg"])


def _from_rates(joint, model, session, sensor_quat, dt, sixd):
    p, c = model.segment(joint.parent).sensor, model.segment(joint.child).sensor
    # a hinge's axes from the gyroscopes alone: its orientations (offline estimates, made when
    # first looked up) are not asked for
    qp, qc = (None, None) if joint.type == "hinge" else (sensor_quat[p], sensor_quat[c])
    try:
        return estimate_joint_axes(joint.type, session.inputs(p)[0], session.inputs(c)[0], qp, qc, dt_s=dt,
                                   heading_offset=sixd)
    except CalibrationError:
        return None


def joint_constraints(model: BodyModel, alignments: Mapping, session=None, sensor_quat: Optional[Mapping] = None, *,
                      timing=None, settings: Optional[Mapping] = None, causal: bool = True) -> Dict[str, Optional[dict]]:
    """Each joint's heading constraint (:func:`coahrs.joint_heading.joint_params`), or None where
    the joint constrains no heading (a ball joint) or its axes cannot be had.

    Axes come from the segments' alignments where those fix them. Otherwise they are estimated
    from nothing but the samples so far when ``causal`` or without ``session`` (a stream;
    ``estimate_axes``): a hinge's in the C chain from the two gyroscopes, a 2-DoF joint's by
    Laidig 2022 on the last 30 s, in the C chain too; and from the whole
    recording when not causal (Seel 2012; Laidig 2022 on windows). ``sensor_quat`` are the
    sensors' own orientations (for a 2-DoF joint), ``timing`` the session's ``{"rate_hz": …}``
    or ``{"timestamps_s": …}``; ``settings`` other ``CoahrsJointParams`` fields for every joint."""
    if session is not None:
        n = len(session)
        dt = _time_steps(timing, n)
        sixd = any(session.inputs(s)[2] is None for s in model.sensors)
    out = {}
    for j in model.joints:
        if j.type not in CONSTRAINED_TYPES:
            out[j.name] = None
            continue
        found = _from_alignments(j, alignments)
        if found is None and (causal or session is None):
            # from the samples so far: a hinge's in the C chain, a 2-DoF joint's from a fit on the last 30 s
            out[j.name] = joint_params(j.type, **dict(settings or {}, estimate_axes=1))
            continue
        if found is None and session is not None:
            found = _from_rates(j, model, session, sensor_quat, dt, sixd)
        out[j.name] = None if found is None else joint_params(j.type, found[0], found[1], axis_angle_deg=found[2],
                                                              **dict(settings or {}))
    return out


def chain_layout(model: BodyModel, constraints: Mapping) -> Tuple[Tuple[str, ...], list, list]:
    """``(sensors, parents, joints)`` of the C chain: the model's sensors in tree order, each one's
    parent index (−1 for the root), each one's joint parameters (None: a ball joint or the root)."""
    order = model.order()
    sensors = tuple(model.segment(s).sensor for s in order)
    parents, joints = [], []
    for s in order:
        j = model.parent_joint(s)
        parents.append(-1 if j is None else order.index(j.parent))
        joints.append(None if j is None else constraints.get(j.name))
    return sensors, parents, joints


def constrained_orientations(model: BodyModel, session, constraints: Mapping, sensor_quat: Mapping, *, timing,
                             variant: str, frame: str, **params):
    """Every sensor's orientation in the root's heading, and each constrained joint's offsets.

    Returns ``(sensor_quat, offsets)``: by sensor name ``(N, 4)``; by joint name a
    :class:`coahrs.joint_heading.JointOffsets` (joints with a constraint only)."""
    sensors, parents, joints = chain_layout(model, constraints)
    order = model.order()
    offsets = {}
    if variant == "offline":
        n = len(session)
        dt = _time_steps(timing, n)
        out, delta = {}, {}
        for i, s in enumerate(sensors):
            if parents[i] < 0:
                out[s], delta[s] = sensor_quat[s], np.zeros(n)
                continue
            par = sensors[parents[i]]
            if joints[i] is None:
                delta[s] = delta[par]   # nothing measures it: the two own headings taken to agree
            else:
                res = heading_offsets(out[par], sensor_quat[s], params=joints[i], dt_s=dt, smooth=True)
                delta[s] = res.delta_rad
                offsets[model.parent_joint(order[i]).name] = res
            out[s] = apply_heading(sensor_quat[s], delta[s])
        return out, offsets
    chain = estimate_chain([session.inputs(s) for s in sensors], parents, joints, variant=variant, frame=frame,
                           **timing, **params)
    out = {s: chain.quat[:, i] for i, s in enumerate(sensors)}
    for i, s in enumerate(sensors):
        if parents[i] >= 0 and joints[i] is not None:
            offsets[model.parent_joint(order[i]).name] = JointOffsets(
                chain.delta_rad[:, i], chain.delta_sigma_deg[:, i], chain.residual_deg[:, i], chain.joint_flags[:, i])
    return out, offsets
