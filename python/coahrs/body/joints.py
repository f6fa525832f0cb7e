"""Joint angles of a session in one call: :func:`estimate_joints` and its :class:`JointsResult`.

Each sensor's orientation is estimated by the single-sensor observer (:meth:`Session.estimate`:
the same variant, frame and parameters for all), every segment is aligned by the calibration chosen
for it (:func:`coahrs.body.calibrate.calibrate_segments`), a segment's orientation is its sensor's
turned by the alignment (``q_segment = q_sensor ⊗ conj(mounting)``,
:meth:`SegmentAlignment.segment_quat`) and each joint's angles are read from
``conj(q_parent) ⊗ q_child`` of its segments in its convention (:func:`model_joint_angles`).
Streamed one step at a time, :class:`coahrs.body.joints_observer.JointsObserver` gives the same
numbers bit for bit.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Dict, Mapping, Optional, Tuple

import numpy as np

from ..joint_heading import FLAG_AXES_ESTIMATED
from ..observer import estimate
from ..quaternion import quat_conj, quat_mul
from .alignment import SegmentAlignment
from .calibrate import calibrate_segments
from .joint_constraints import CONSTRAINTS, axes_advice, constrained_orientations, joint_constraints
from .model import BodyModel
from .session import Session

#: Share of the samples above which a joint's constraint residual makes a warning (the joint moves
#: unlike its declared type): a simulated hinge is flagged on none of its samples, a ball joint
#: declared a hinge on 66-100 % (bench/joint_accuracy.py, mismatch table).
MISMATCH_WARN = 0.3

__all__ = ["MISMATCH_WARN", "JointsResult", "estimate_joints", "model_joint_angles", "angle_columns", "check_alignments", "ranges_of_motion"]


def model_joint_angles(model: BodyModel, segment_quat: Mapping) -> Dict[str, np.ndarray]:
    """Each joint's angles (deg, ``(N, dof)``) in its convention, from the segments' orientations
    ``(N, 4)`` (segment → earth, one earth frame): of ``conj(q_parent) ⊗ q_child``."""
    return {j.name: j.angle_convention().angles(quat_mul(quat_conj(segment_quat[j.parent]), segment_quat[j.child]))
            for j in model.joints}


def angle_columns(model: BodyModel) -> Tuple[Tuple[str, str, str], ...]:
    """``(column, joint, angle)`` of every angle of the model: columns ``<joint>_<angle>_deg``."""
    return tuple((f"{j.name}_{a}_deg", j.name, a) for j in model.joints for a in j.angle_convention().angle_names)


def ranges_of_motion(angles_deg: Mapping, angle_names: Mapping) -> Dict[str, Dict[str, Dict[str, float]]]:
    """Each angle's range of motion over its finite samples.

    Parameters
    ----------
    angles_deg : dict of str → array (N, dof)
        Each joint's angles (deg).
    angle_names : dict of str → tuple of str
        The names of each joint's angles, in column order.

    Returns
    -------
    dict
        ``{joint: {angle: {"min_deg", "max_deg", "range_deg"}}}``, NaN where an angle is never finite.
    """
    out = {}
    for joint, names in angle_names.items():
        arr = np.asarray(angles_deg[joint], dtype=float).reshape(len(angles_deg[joint]), -1)
        out[joint] = {}
        for k, name in enumerate(names):
            a = arr[:, k][np.isfinite(arr[:, k])]
            lo, hi = (float(a.min()), float(a.max())) if a.size else (float("nan"), float("nan"))
            out[joint][name] = {"min_deg": lo, "max_deg": hi, "range_deg": hi - lo}
    return out


@dataclass(frozen=True)
class JointsResult:
    """Segment orientations and joint angles of a session (:func:`estimate_joints`).

    Attributes
    ----------
    model : BodyModel
    t_s : ndarray (N,)
        The session's time stamps (s).
    frame : str
        Earth frame of the orientations.
    sensor_quat : dict of str → ndarray (N, 4)
        Each sensor's orientation (sensor → earth), by sensor name.
    segment_quat : dict of str → ndarray (N, 4)
        Each segment's orientation (segment → earth), by segment name.
    angles_deg : dict of str → ndarray (N, dof)
        Each joint's angles (deg) in its convention, by joint name.
    angle_names : dict of str → tuple of str
        The names of each joint's angles, in column order.
    alignments : dict of str → SegmentAlignment
        The alignment used for each segment, with its method and quality figures.
    constraints : dict of str → dict or None
        Each joint's heading constraint (:func:`coahrs.joint_heading.joint_params`: its type and
        axes in the sensors' axes), None where the joint constrains no heading (a ball joint, or
        ``constraint=None``).
    joint_offsets : dict of str → JointOffsets
        Each constrained joint's heading offset and residual per sample
        (:attr:`coahrs.joint_heading.JointOffsets.mismatch`: where the joint does not move as its
        type says).
    """

    model: BodyModel
    t_s: np.ndarray
    frame: str
    sensor_quat: Dict[str, np.ndarray]
    segment_quat: Dict[str, np.ndarray]
    angles_deg: Dict[str, np.ndarray]
    angle_names: Dict[str, Tuple[str, ...]]
    alignments: Dict[str, SegmentAlignment]
    constraints: Dict[str, Optional[dict]] = field(default_factory=dict)
    joint_offsets: Dict[str, object] = field(default_factory=dict)

    def mismatch_fraction(self) -> Dict[str, float]:
        """Each constrained joint's fraction of samples whose residual says it is not of its type."""
        return {k: float(np.mean(v.mismatch)) for k, v in self.joint_offsets.items()}

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def range_of_motion(self) -> Dict[str, Dict[str, Dict[str, float]]]:
        """:func:`ranges_of_motion` of the angles."""
        return ranges_of_motion(self.angles_deg, self.angle_names)

    def columns(self, *, segments: bool = False) -> Dict[str, np.ndarray]:
        """The table of a joints file: ``time_s``, ``<joint>_<angle>_deg`` of every angle and, with
        ``segments``, ``<segment>_qw``, ``_qx``, ``_qy``, ``_qz`` of every segment."""
        out = {"time_s": self.t_s}
        for column, joint, angle in angle_columns(self.model):
            out[column] = self.angles_deg[joint][:, self.angle_names[joint].index(angle)]
        if segments:
            for name, q in self.segment_quat.items():
                for k, c in enumerate("wxyz"):
                    out[f"{name}_q{c}"] = q[:, k]
        return out


class _OnDemand(Mapping):
    """``key → make(key)`` for the keys given, each made when first looked up and kept."""

    def __init__(self, make, keys):
        self._make, self._keys, self._made = make, tuple(keys), {}

    def __getitem__(self, key):
        if key not in self._keys:
            raise KeyError(key)
        if key not in self._made:
            self._made[key] = self._make(key)
        return self._made[key]

    def __iter__(self):
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)


def estimate_joints(model: BodyModel, session: Session, *, calibration="auto", mountings=None, pose="npose",
                    forward=None, static_window_s=None, alignments=None, constraint="auto", rate_hz=None,
                    variant: str = "extended", frame: str = "NED", **params) -> JointsResult:
    """Segment orientations and joint angles of a session.

    Parameters
    ----------
    model : BodyModel
        Segments, their sensors and joints; every sensor must be in ``session``.
    session : Session
        The sensors' recordings on one time base (:func:`coahrs.body.read_sensors`).
    calibration, mountings, pose, forward, static_window_s
        How each segment's alignment is found, see
        :func:`coahrs.body.calibrate.calibrate_segments`: by default the model's mounting where
        it gives one, else functional calibration of the segment's hinge or 2-DoF joint, else a
        static pose (the vertical only, unless ``forward`` is given).
    alignments : dict of str → SegmentAlignment, optional
        Alignments found before (a :attr:`JointsResult.alignments`), by segment name: used as they
        are instead of calibrating.
    constraint : {"auto", None}
        ``"auto"`` (the default): every hinge and 2-DoF joint of the model holds its child
        sensor's heading to its parent's (:mod:`coahrs.body.joint_constraints`; axes from the
        alignments where they fix them, else from the two sensors' rates), so the joint angles do
        not drift without magnetometers and do not take the field's differences between sensors;
        None: every sensor alone.
    rate_hz : float, optional
        Estimate at this fixed rate instead of the session's time stamps.
    variant, frame, **params
        As for :func:`coahrs.estimate`, the same for every sensor.

    Returns
    -------
    JointsResult

    Raises
    ------
    CalibrationError
        A calibration choice that is impossible for a segment, or that the data cannot support
        (no still stretch, a joint the movement did not excite).
    ModelError
        The model names a sensor the session does not have.
    """
    if not isinstance(model, BodyModel):
        raise ValueError(f"model must be a BodyModel, got model={type(model).__name__}")
    if not isinstance(session, Session):
        raise ValueError(f"session must be a coahrs.body.Session, got session={type(session).__name__}")
    model.check_sensors(session.sensors)
    if constraint not in CONSTRAINTS:
        raise ValueError(f"constraint must be 'auto' or None, got constraint={constraint!r}")
    timing = {"timestamps_s": session.t_s} if rate_hz is None else {"rate_hz": rate_hz}
    # Each sensor alone, made when first looked up: with a heading constraint the causal variants
    # estimate every sensor again in the C chain, and need these only for a calibration.
    alone = _OnDemand(lambda s: estimate(*session.inputs(s), frame=frame, variant=variant, **timing, **params),
                      model.sensors)
    if alignments is None:
        # The calibration rests on the sensors' orientations (a static pose, a 2-DoF joint's axes):
        # it takes the offline variant's, the more accurate, whatever the variant of the angles.
        # Estimated when a calibration asks for them: the model's or given mountings need none, and
        # the offline variant is three passes.
        offline = alone if variant == "offline" else _OnDemand(
            lambda s: estimate(*session.inputs(s), frame=frame, variant="offline", **timing, **params), model.sensors)
        alignments = calibrate_segments(model, session, offline, calibration=calibration, mountings=mountings,
                                        pose=pose, forward=forward, static_window_s=static_window_s, frame=frame)
    else:
        offline = alone
        alignments = check_alignments(model, alignments)
    constraints, offsets = {}, {}
    sensor_quat = None
    if constraint == "auto":
        constraints = joint_constraints(model, alignments, session, offline, timing=timing,
                                        causal=variant != "offline")
        if any(v is not None for v in constraints.values()):
            sensor_quat, offsets = constrained_orientations(model, session, constraints, alone, timing=timing,
                                                            variant=variant, frame=frame, **params)
            for name, off in offsets.items():
                if constraints[name].get("estimate_axes") and not np.any(off.flags & FLAG_AXES_ESTIMATED):
                    jt = model.joint(name).type
                    warnings.warn(f"joint {name!r}: the movement did not determine its {jt} axes (the segments' "
                                  f"alignments leave them open; {axes_advice(jt)}), so its heading was not "
                                  f"constrained: move it so, or calibrate the segments so that their alignments "
                                  f"fix the axes", stacklevel=2)
                share = float(np.mean(off.mismatch))
                if share > MISMATCH_WARN:
                    j = model.joint(name)
                    warnings.warn(f"joint {name!r} is declared {j.type} in the model, but its constraint's residual "
                                  f"is above the limit on {100 * share:.0f}% of the samples: the joint moves more "
                                  f"freely than a {j.type}, or its axes in the sensors (the segments' alignments) "
                                  f"are wrong, or the sensors' clocks disagree; check its type in the model (a ball "
                                  f"joint constrains no heading) and the calibration", stacklevel=2)
    if sensor_quat is None:
        sensor_quat = {s: alone[s] for s in model.sensors}
    segment_quat = {s.name: alignments[s.name].segment_quat(sensor_quat[s.sensor]) for s in model.segments}
    return JointsResult(model=model, t_s=np.asarray(session.t_s, dtype=float).copy(), frame=frame,
                        sensor_quat=sensor_quat, segment_quat=segment_quat,
                        angles_deg=model_joint_angles(model, segment_quat),
                        angle_names={j.name: j.angle_convention().angle_names for j in model.joints},
                        alignments=dict(alignments), constraints=constraints, joint_offsets=offsets)


def check_alignments(model: BodyModel, alignments) -> Dict[str, SegmentAlignment]:
    """``alignments`` (segment name → SegmentAlignment, one for every segment of ``model``) in
    model order, or a ValueError naming what is missing."""
    if not isinstance(alignments, Mapping):
        raise ValueError(f"alignments must be a dict of segment → SegmentAlignment, got {type(alignments).__name__}")
    names = [s.name for s in model.segments]
    unknown = [k for k in alignments if k not in names]
    if unknown:
        raise ValueError(f"alignments names {unknown[0]!r}, not a segment of the model (segments: {', '.join(names)})")
    lacking = [n for n in names if n not in alignments]
    if lacking:
        raise ValueError(f"alignments lacks segment{'s' if len(lacking) > 1 else ''} {', '.join(map(repr, lacking))}: "
                         f"give one for every segment (e.g. a JointsResult's alignments)")
    bad = [k for k, v in alignments.items() if not isinstance(v, SegmentAlignment)]
    if bad:
        raise ValueError(f"alignments[{bad[0]!r}] must be a SegmentAlignment, got {type(alignments[bad[0]]).__name__}")
    return {n: alignments[n] for n in model.order()}
