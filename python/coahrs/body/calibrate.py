"""Every segment's sensor-to-segment alignment for a session, by one choice per segment:
:func:`calibrate_segments`.

The choices (``CALIBRATIONS``):

- ``"model"``: the model's ``Segment.mounting`` (:func:`coahrs.body.alignment.model_alignments`);
- ``"given"``: a rotation given per segment (``mountings=``; :func:`alignment_given`);
- ``"static"``: a static pose held still (:mod:`coahrs.body.static_pose`): the segments'
  orientations in the pose (``pose=``: an N-pose, a T-pose or given quaternions) with the
  direction the subject faces (``forward=``) give the whole rotation; without ``forward`` only the
  vertical is known and the rotation about it stays free (:func:`vertical_alignment`); the still
  stretch is ``static_window_s=`` or found (:func:`find_still`, common to all the sensors);
- ``"functional"``: a joint's axes from the movement: a hinge by Seel et al. 2012
  (:func:`hinge_axes_seel2012`), a 2-DoF joint by Laidig et al. 2022
  (:func:`two_dof_axes_laidig2022`), on the segment's own joint (the one to its parent) where it is
  a hinge or a 2-DoF joint, else on the first such joint to a child; a ball joint has no axis to
  find;
- ``"auto"`` (the default): ``"model"`` where the model gives the mounting (a mounting measured or
  set on purpose is better than any estimate), else ``"functional"`` where the segment has a hinge
  or 2-DoF joint (needs no pose, only the movement the session records anyway), else ``"static"``
  (a ball joint's segment: its axes are not fixed by the movement).

An impossible choice (``"model"`` without a mounting, ``"functional"`` for a segment of ball joints
only, ``"given"`` without the rotation) is a :class:`CalibrationError` naming the segment and what
to choose instead; a movement that does not excite a joint is the functional calibration's own
:class:`CalibrationError`, naming the joint.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Dict, Mapping, Optional

import numpy as np

from ..quaternion import quat_conj, quat_mul, quat_rotate
from ..errors import InputError
from .alignment import CalibrationError, SegmentAlignment, alignment_given, model_alignments
from .euler import axis_quat
from .joint_axes import hinge_axes_seel2012
from .model import BodyModel, Joint
from .session import Session
from .static_pose import find_still, pose_orientation, static_pose_alignment, vertical_alignment
from .two_dof_axes import two_dof_axes_laidig2022

__all__ = ["CALIBRATIONS", "POSE_NAMES", "CalibrationChoiceError", "calibrate_segments", "functional_joint"]

#: The choices of :func:`calibrate_segments`.
CALIBRATIONS = ("auto", "model", "given", "static", "functional")
#: Named poses of ``pose=``: every segment upright, or the arms (segments named ``*arm*`` or
#: ``*hand*``) held out to the sides.
POSE_NAMES = ("npose", "tpose")

_UP = {"ENU": np.array([0.0, 0.0, 1.0]), "NED": np.array([0.0, 0.0, -1.0])}
_ARM_WORDS = ("arm", "hand")


class CalibrationChoiceError(CalibrationError, InputError):
    """A calibration choice that is impossible for a segment, or that the data cannot support; the
    message names the option to change (``{option}``, spelled as :class:`coahrs.errors.InputError`
    spells it: the Python keyword, or the command-line option)."""


def functional_joint(model: BodyModel, segment: str) -> Optional[Joint]:
    """The hinge or 2-DoF joint a functional calibration of ``segment`` uses: its joint to its
    parent where that is one, else its first such joint to a child; None where it has none."""
    own = model.parent_joint(segment)
    if own is not None and own.type in ("hinge", "2dof"):
        return own
    return next((j for j in model.children(segment) if j.type in ("hinge", "2dof")), None)


def _choices(model: BodyModel, calibration) -> Dict[str, str]:
    names = [s.name for s in model.segments]
    if isinstance(calibration, str):
        given = {n: calibration for n in names}
    elif isinstance(calibration, Mapping):
        unknown = [k for k in calibration if k not in names]
        if unknown:
            raise ValueError(f"calibration names {unknown[0]!r}, not a segment of the model "
                             f"(segments: {', '.join(names)})")
        given = {n: calibration.get(n, "auto") for n in names}
    else:
        raise ValueError(f"calibration must be one of {', '.join(CALIBRATIONS)} or a dict of segment → choice, "
                         f"got calibration={calibration!r}")
    for n, c in given.items():
        if c not in CALIBRATIONS:
            raise ValueError(f"calibration for segment {n!r} must be one of {', '.join(CALIBRATIONS)}, got {c!r}")
    out = {}
    for s in model.segments:
        c = given[s.name]
        if c == "auto":
            c = ("model" if s.mounting is not None else
                 "functional" if functional_joint(model, s.name) is not None else "static")
        out[s.name] = c
    return out


def _joint_axes(joint: Joint):
    """The joint's axes in segment axes (hinge: one; 2-DoF: the parent's, the child's), signed as
    its convention turns about them."""
    axes, signs = joint.angle_convention().factors()
    return [np.asarray(a, dtype=float) * s for a, s in zip(axes, signs)]


def _functional(model, session, sensor_quat, joint: Joint):
    """``{segment: SegmentAlignment}`` of both segments of ``joint`` by functional calibration."""
    p, c = model.segment(joint.parent), model.segment(joint.child)
    gyr_p, gyr_c = session.inputs(p.sensor)[0], session.inputs(c.sensor)[0]
    names = dict(parent=(p.sensor, p.name), child=(c.sensor, c.name))
    axes = _joint_axes(joint)
    try:
        if joint.type == "hinge":
            found = hinge_axes_seel2012(gyr_p, gyr_c, rate_hz=session.rate_hz)
            pair = found.alignments(joint_axis=axes[0], **names)
            pair = (pair[0], _hinge_zero(pair[0], pair[1], joint, axes[0], session, sensor_quat))
        else:
            with_mag = session.inputs(p.sensor)[2] is not None and session.inputs(c.sensor)[2] is not None
            found = two_dof_axes_laidig2022(gyr_p, gyr_c, sensor_quat[p.sensor], sensor_quat[c.sensor],
                                            heading_offset=not with_mag)
            pair = found.alignments(parent_axis=axes[0], child_axis=axes[1], **names)
    except CalibrationError as exc:
        raise CalibrationChoiceError(f"joint {joint.name!r}, functional calibration: {exc}; record a movement that "
                                     f"excites it, or choose another calibration for {p.name!r} and {c.name!r} "
                                     f"({{option}}, given or model)", option=("calibration", "static")) from None
    return {p.name: pair[0], c.name: pair[1]}


def _hinge_zero(parent: SegmentAlignment, child: SegmentAlignment, joint: Joint, axis, session: Session,
                sensor_quat) -> SegmentAlignment:
    """The child's alignment turned about the hinge axis so that the hinge angle is zero in the
    pose held still (the longest stretch of at least 1 s in which both sensors are still: the
    upright stance or the arm hanging that recordings start with), else at the angle's circular
    mean over the recording.

    A functional calibration finds the axis, not the zero (``free_axis``): left at the shortest
    rotation, the zero lands anywhere, and a knee's angle wrapped through ±180° on the simulator.
    The quality figures gain ``zero_offset_deg`` (the turn applied) and ``zero_still_s`` (the
    still stretch's length; 0 where the circular mean was used).
    """
    q_rel = quat_mul(quat_conj(parent.segment_quat(sensor_quat[parent.sensor])),
                     child.segment_quat(sensor_quat[child.sensor]))
    angle = np.deg2rad(joint.angle_convention().angles(q_rel)[:, 0])
    try:
        still = find_still(session.inputs(parent.sensor), session.inputs(child.sensor), rate_hz=session.rate_hz)
        ref, still_s = angle[still], (still.stop - still.start) / session.rate_hz
    except CalibrationError:
        ref, still_s = angle, 0.0
    ref = ref[np.isfinite(ref)]
    if ref.size == 0:
        return child
    zero = float(np.arctan2(np.mean(np.sin(ref)), np.mean(np.cos(ref))))
    # q_segment = q_sensor ⊗ conj(m): m' = R(axis, zero) ⊗ m takes ``zero`` off the angle.
    mounting = quat_mul(axis_quat(np.asarray(axis, dtype=float) / np.linalg.norm(axis), np.array([zero])),
                        np.asarray(child.mounting, dtype=float)[None])[0]
    return replace(child, mounting=mounting,
                   quality={**child.quality, "zero_offset_deg": float(np.rad2deg(zero)), "zero_still_s": still_s})


def _window(session: Session, static_window_s):
    if static_window_s is None:
        return None
    try:
        start_s, stop_s = (float(x) for x in static_window_s)
    except (TypeError, ValueError):
        raise ValueError(f"static_window_s must be (start_s, stop_s), got static_window_s={static_window_s!r}") from None
    t = session.t_s
    sl = slice(int(np.searchsorted(t, start_s, side="left")), int(np.searchsorted(t, stop_s, side="right")))
    if not (start_s < stop_s) or sl.stop - sl.start < 2:
        raise ValueError(f"static_window_s={static_window_s!r} holds fewer than 2 samples of the session "
                         f"({t[0]:.3f} s to {t[-1]:.3f} s)")
    return sl


def _pose_quat(model, segment, pose, forward, frame):
    """The segment's orientation in the pose (segment → earth), or None where only its vertical is
    known (a named pose without ``forward``); with it the segment's up axis."""
    if isinstance(pose, Mapping):
        if segment not in pose:
            raise ValueError(f"pose gives no orientation for segment {segment!r} (it gives: {', '.join(pose)})")
        q = np.asarray(pose[segment], dtype=float)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
            raise ValueError(f"pose[{segment!r}] must be a quaternion [w, x, y, z], got {pose[segment]!r}")
        return q / np.linalg.norm(q)
    if pose not in POSE_NAMES:
        raise ValueError(f"pose must be 'npose', 'tpose' or a dict of segment → [w, x, y, z], got pose={pose!r}")
    joint = model.parent_joint(segment) or next(iter(model.children(segment)), None)
    side = joint.side if joint is not None else "right"
    abducted = pose == "tpose" and any(w in segment.lower() for w in _ARM_WORDS)
    # Without ``forward`` only the pose's vertical is used, which no heading changes: any will do.
    return pose_orientation("abducted" if abducted else "upright", forward if forward is not None else [1.0, 0.0, 0.0],
                            frame=frame, side=side)


def _static(model, session, sensor_quat, segments, *, pose, forward, static_window_s, frame):
    sl = _window(session, static_window_s)
    if sl is None:
        try:
            sl = find_still(*(session.inputs(model.segment(s).sensor) for s in segments), rate_hz=session.rate_hz)
        except CalibrationError as exc:
            raise CalibrationChoiceError(f"static calibration of {', '.join(map(repr, segments))}: {exc}; "
                                         f"{{option}} gives the still stretch", option=("static_window_s", None)) from None
    out = {}
    for name in segments:
        seg = model.segment(name)
        acc = session.inputs(seg.sensor)[1]
        q_pose = _pose_quat(model, name, pose, forward, frame)
        if isinstance(pose, Mapping) or forward is not None:
            a = static_pose_alignment(q_pose, sensor_quat[seg.sensor], still=sl, rate_hz=session.rate_hz,
                                      sensor=seg.sensor, segment=name)
        else:
            up = quat_rotate(quat_conj(q_pose), _UP[frame])
            a = vertical_alignment(acc, segment_up=up, still=sl, rate_hz=session.rate_hz, sensor=seg.sensor,
                                   segment=name)
        out[name] = a
    return out


def calibrate_segments(model: BodyModel, session: Session, sensor_quat: Mapping, *, calibration="auto",
                       mountings=None, pose="npose", forward=None, static_window_s=None,
                       frame: str = "NED") -> Dict[str, SegmentAlignment]:
    """Every segment's alignment, by the choice made for it (see the module).

    Parameters
    ----------
    model : BodyModel
    session : Session
        The sensors' recordings on one time base; every sensor of the model in it.
    sensor_quat : dict of str → ndarray (N, 4)
        Each sensor's orientation estimate (sensor → earth, in ``frame``) at the session's
        stamps: the static pose and the 2-DoF joints need them.
    calibration : str or dict of str → str
        One of :data:`CALIBRATIONS` for every segment, or per segment name (segments not named:
        ``"auto"``).
    mountings : dict, optional
        With ``"given"``: segment (or sensor) name → rotation (quaternion ``[w, x, y, z]``, 3×3
        matrix or scipy Rotation, sensor → segment).
    pose : {"npose", "tpose"} or dict of str → (4,)
        With ``"static"``: the pose held (see :data:`POSE_NAMES`), or each segment's orientation
        in it (segment → earth).
    forward : array_like (3,), optional
        With a named pose: the direction the subject faces in the earth frame; without it only
        the vertical is used and each rotation about it stays free (``free_axis``).
    static_window_s : (float, float), optional
        The still stretch (s, on the session's clock); default: found in the data.
    frame : {"NED", "ENU"}
        The earth frame of ``sensor_quat`` and of the pose.

    Returns
    -------
    dict of str → SegmentAlignment
        Keyed by segment name, in model order.

    Raises
    ------
    CalibrationError
        A choice that is impossible for a segment or that the data cannot support.
    """
    if not isinstance(model, BodyModel):
        raise ValueError(f"model must be a BodyModel, got model={type(model).__name__}")
    if frame not in _UP:
        raise ValueError(f"frame must be 'NED' or 'ENU', got frame={frame!r}")
    model.check_sensors(session.sensors)
    choices = _choices(model, calibration)
    from_model = {a.segment: a for a in model_alignments(model).values()}
    given = dict(mountings or {})
    sensor_of = {s.sensor: s.name for s in model.segments}
    unknown = [k for k in given if k not in sensor_of and k not in choices]
    if unknown:
        raise ValueError(f"mountings names {unknown[0]!r}, neither a segment nor a sensor of the model")
    given = {sensor_of.get(k, k): v for k, v in given.items()}
    out: Dict[str, SegmentAlignment] = {}
    by_joint: Dict[str, dict] = {}
    static = []
    for s in model.segments:
        choice = choices[s.name]
        if choice == "model":
            if s.name not in from_model:
                raise CalibrationChoiceError(f"segment {s.name!r}: the model gives no mounting for it; add "
                                             f"mounting = [w, x, y, z] to the segment, or choose another calibration "
                                             f"({{option}}, static or given)", option=("calibration", "functional"))
            out[s.name] = from_model[s.name]
        elif choice == "given":
            if s.name not in given:
                raise CalibrationChoiceError(f"segment {s.name!r}: calibration 'given' needs its rotation: {{option}}",
                                             option=("mountings", f"{s.name}=W,X,Y,Z"))
            try:
                out[s.name] = alignment_given(given[s.name], sensor=s.sensor, segment=s.name)
            except ValueError as exc:
                raise ValueError(f"mountings[{s.name!r}]: {exc}") from None
        elif choice == "functional":
            joint = functional_joint(model, s.name)
            if joint is None:
                kinds = sorted({j.type for j in model.children(s.name)} |
                               ({model.parent_joint(s.name).type} if model.parent_joint(s.name) else set()))
                raise CalibrationChoiceError(f"segment {s.name!r}: functional calibration needs a hinge or 2-DoF "
                                             f"joint, and its joints are {' and '.join(kinds) or 'none'}"
                                             f"{' (a ball joint has no axis to find)' if 'ball' in kinds else ''}; "
                                             f"choose another calibration for it ({{option}}, given or model)",
                                             option=("calibration", "static"))
            if joint.name not in by_joint:
                by_joint[joint.name] = _functional(model, session, sensor_quat, joint)
            out[s.name] = by_joint[joint.name][s.name]
        else:
            static.append(s.name)
    if static:
        out.update(_static(model, session, sensor_quat, static, pose=pose, forward=forward,
                           static_window_s=static_window_s, frame=frame))
    return {n: out[n] for n in model.order()}
