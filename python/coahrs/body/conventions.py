"""Joint-angle conventions: how a joint's angles (deg) are read from the relative orientation of its
two segments, and how a rotation is rebuilt from them.

A :class:`Convention` is made by :func:`convention` from one of these names:

- an **intrinsic Euler/Cardan sequence** of three letters (``"ZXY"``, ``"YXZ"``, ``"YXY"``…): the
  three angles of :func:`coahrs.body.euler.angles_from_quat`, signs by the right-hand rule;
- a **sequence of two letters** (``"ZY"``: about the parent's Z, then about the child's Y), a 2-DoF
  joint (elbow flexion + pronation, a universal joint): the first and last angle of the Cardan
  sequence whose middle axis is the missing letter (``"ZXY"``), whose middle angle the joint does
  not allow;
- a **single letter** (``"Z"``): a hinge about that segment axis, the twist angle about it;
- ``"axis"``: a hinge about the joint's own ``axes=[a]`` (3-vector, the same in both segments'
  axes), the twist angle of :func:`coahrs.body.euler.twist_angle`;
- ``"axes"``: a 2-DoF joint about ``axes=[j1, j2]``, ``j1`` fixed in the parent, ``j2`` fixed in the
  child, not parallel: the first and last angle of the joint coordinate system of Grood and Suntay
  (1983) on these axes (:func:`coahrs.body.euler.grood_suntay`);
- an **ISB recommendation** by joint name, in clinical names and signs (table :data:`ISB`):

  ======== ========== ================================================== ===========================
  name     sequence   angles (positive first)                            source
  ======== ========== ================================================== ===========================
  hip      Z-X-Y      flexion, adduction, internal rotation              Wu et al. 2002 (hip JCS)
  knee     Z-X-Y      flexion, adduction (varus), internal rotation      Grood & Suntay 1983
  ankle    Z-X-Y      dorsiflexion, inversion, internal rotation         Wu et al. 2002 (ankle JCS)
  shoulder Y-X-Y      plane of elevation, elevation, internal rotation   Wu et al. 2005 (humerus–thorax)
  elbow    Z-X-Y      flexion, carrying angle, pronation                 Wu et al. 2005 (elbow)
  wrist    Z-X-Y      flexion, ulnar deviation, pronation                Wu et al. 2005 (wrist)
  ======== ========== ================================================== ===========================

  Wu G. et al. (2002), "ISB recommendation on definitions of joint coordinate system of various
  joints for the reporting of human joint motion — part I: ankle, hip, and spine", J. Biomech.
  35:543–548; Wu G. et al. (2005), "… part II: shoulder, elbow, wrist and hand", J. Biomech.
  38:981–992; Grood E.S., Suntay W.J. (1983), J. Biomech. Eng. 105:136–144 (the knee JCS, which
  the ISB hip and ankle JCS follow). Each JCS (first axis fixed in the proximal segment's Z, last
  in the distal segment's Y, the floating axis between) is the Cardan sequence Z-X-Y of the distal
  segment relative to the proximal one; the shoulder is the Euler sequence Y-X-Y of the humerus
  relative to the thorax.

**Segment axes assumed** (ISB): X anterior, Y superior (along the segment, pointing proximally),
Z to the right, for both sides. The right-hand-rule rotations are turned into clinical signs as
follows: knee flexion is the negative rotation about Z (the tibia's Y tilts forwards); shoulder
elevation is the negative rotation about the floating X, so the Y-X-Y solution with a non-positive
middle angle is taken and elevation lies in [0°, 180°]; the rest keep the right-hand sign. For a
**left** limb (``side="left"``) the relative orientation is mirrored in the sagittal plane
(``[w, x, y, z] → [w, −x, −y, z]``) before the right-limb definitions are applied, so that flexion,
adduction and internal rotation mean the same on both sides (for Z-X-Y: the second and third angle
change sign). The carrying angle of the elbow has the right-hand sign about the floating axis
(positive: the forearm's long axis tilts towards the right, i.e. medially for a right arm).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from ..quaternion import quat_mul, quat_rows
from .euler import angles_from_quat, axis_quat, check_sequence, grood_suntay, twist_angle

__all__ = ["ISB", "SIDES", "Convention", "convention", "convention_names", "joint_angles"]

SIDES = ("right", "left")


@dataclass(frozen=True)
class _IsbJoint:
    sequence: str
    angle_names: Tuple[str, str, str]
    signs: Tuple[float, float, float]
    negative_middle: bool
    reference: str


#: The ISB recommendations by joint name (see the module docstring).
ISB = {
    "hip": _IsbJoint("ZXY", ("flexion", "adduction", "internal_rotation"), (1.0, 1.0, 1.0), False,
                     "Wu et al. 2002, J. Biomech. 35:543, hip JCS (pelvis Z, floating, femur Y)"),
    "knee": _IsbJoint("ZXY", ("flexion", "adduction", "internal_rotation"), (-1.0, 1.0, 1.0), False,
                      "Grood & Suntay 1983, J. Biomech. Eng. 105:136, knee JCS (femur Z, floating, tibia Y)"),
    "ankle": _IsbJoint("ZXY", ("dorsiflexion", "inversion", "internal_rotation"), (1.0, 1.0, 1.0), False,
                       "Wu et al. 2002, J. Biomech. 35:543, ankle JCS (tibia Z, floating, calcaneus Y)"),
    "shoulder": _IsbJoint("YXY", ("plane_of_elevation", "elevation", "axial_rotation"), (1.0, -1.0, 1.0), True,
                          "Wu et al. 2005, J. Biomech. 38:981, humerus relative to thorax, Y-X-Y"),
    "elbow": _IsbJoint("ZXY", ("flexion", "carrying_angle", "pronation"), (1.0, 1.0, 1.0), False,
                       "Wu et al. 2005, J. Biomech. 38:981, elbow JCS (humerus Z, floating, forearm Y)"),
    "wrist": _IsbJoint("ZXY", ("flexion", "ulnar_deviation", "pronation"), (1.0, 1.0, 1.0), False,
                       "Wu et al. 2005, J. Biomech. 38:981, wrist JCS (radius Z, floating, hand Y)"),
}

_EYE = {c: v for c, v in zip("XYZ", np.eye(3))}
_MIRROR = np.array([1.0, -1.0, -1.0, 1.0])  # reflection in the sagittal (X-Y) plane, Z → −Z


def convention_names() -> tuple:
    """Every name :func:`convention` accepts, apart from the sequences of one to three letters."""
    return tuple(ISB) + ("axis", "axes")


@dataclass(frozen=True)
class Convention:
    """A joint-angle convention: :meth:`angles` reads the angles, :meth:`rotation` rebuilds one.

    Attributes
    ----------
    name : str
        As given to :func:`convention` (an ISB joint name, a sequence, ``"axis"`` or ``"axes"``).
    angle_names : tuple of str
        One per angle; ``len(angle_names)`` is the joint's degrees of freedom.
    reference : str
        Where the definition comes from.
    side : {"right", "left"}
        Only ISB conventions depend on it (a left limb is mirrored).
    axes : tuple of 3-tuples
        The unit axes the angles are about: one (hinge), two (2 DoF: parent's, child's) or three.
    """

    name: str
    angle_names: Tuple[str, ...]
    reference: str
    side: str
    axes: Tuple[Tuple[float, float, float], ...]
    _kind: str          # "euler" (sequence of 2 or 3 letters), "twist" or "jcs"
    _sequence: Optional[str] = None
    _signs: Tuple[float, ...] = (1.0, 1.0, 1.0)
    _negative_middle: bool = False
    _mirrored: bool = False

    @property
    def dof(self) -> int:
        """Number of angles: 1 (hinge), 2 or 3."""
        return len(self.angle_names)

    def _prepare(self, q_rel):
        q = quat_rows("q_rel", q_rel)
        return q * _MIRROR if self._mirrored else q

    def angles(self, q_rel) -> np.ndarray:
        """Angles (deg) ``(N, dof)`` of relative orientations ``q_rel = conj(q_parent) ⊗ q_child``
        ``(N, 4)`` of the parent and child *segments*."""
        q = self._prepare(q_rel)
        if self._kind == "twist":
            return twist_angle(q, self.axes[0])[:, None]
        if self._kind == "jcs":
            return grood_suntay(q, self.axes[0], self.axes[1])[:, [0, 2]]
        if len(self._sequence) == 2:
            full = angles_from_quat(q, _cardan_of(self._sequence))
            return full[:, [0, 2]]
        full = angles_from_quat(q, self._sequence)
        if self._negative_middle:
            # The other solution of a proper Euler sequence: (α + 180°, −β, γ + 180°).
            full = np.stack([_wrap_deg(full[:, 0] + 180.0), -full[:, 1], _wrap_deg(full[:, 2] + 180.0)], axis=1)
        return full * np.asarray(self._signs)

    def factors(self):
        """``(axes, signs)``: :meth:`rotation` of angles ``θ`` is the product of the rotations by
        ``signs[i] · θ_i`` about ``axes[i]`` (``(dof, 3)``), each axis written in the frame the
        rotations before it leave (intrinsic); what a simulator needs to differentiate it."""
        if self._kind == "euler":
            axes, signs = np.array([_EYE[c] for c in self._sequence]), np.asarray(self._signs[: self.dof])
        else:  # twist: the one axis; jcs: the parent's and the child's axis, the floating angle 0
            axes, signs = np.array(self.axes), np.ones(self.dof)
        # A mirrored limb: the reflection Z → −Z of a rotation is the rotation conjugated by a half
        # turn about Z, so each factor's axis turns by that half turn.
        return (axes * [-1.0, -1.0, 1.0] if self._mirrored else axes), signs

    def rotation(self, angles_deg) -> np.ndarray:
        """Relative orientations ``(N, 4)`` of angles ``(N, dof)`` in degrees; the inverse of
        :meth:`angles` (a 2-DoF joint's angle about the floating axis taken as 0)."""
        ang = np.asarray(angles_deg, dtype=float)
        if ang.ndim == 1 and self.dof == 1:
            ang = ang[:, None]
        if ang.ndim != 2 or ang.shape[1] != self.dof:
            raise ValueError(f"angles_deg must be shaped (N, {self.dof}) for convention {self.name!r}, "
                             f"got shape {ang.shape}")
        axes, signs = self.factors()
        rad = np.deg2rad(ang) * signs
        q = axis_quat(axes[0], rad[:, 0])
        for k in range(1, self.dof):
            q = quat_mul(q, axis_quat(axes[k], rad[:, k]))
        return q


def _wrap_deg(a):
    return 180.0 - np.mod(180.0 - a, 360.0)


def _cardan_of(two: str) -> str:
    """``"ZY"`` → ``"ZXY"``: the middle axis is the letter the pair does not use."""
    return two[0] + next(c for c in "XYZ" if c not in two) + two[1]


def _axes_arg(name, axes, count):
    """``axes`` as ``count`` unit 3-tuples, or a ValueError."""
    try:
        arr = np.asarray(axes, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.shape != (count, 3) or not np.all(np.isfinite(arr)) or np.any(np.linalg.norm(arr, axis=1) < 1e-12):
        what = "one axis, e.g. axes=[[0, 0, 1]]" if count == 1 else "two axes, e.g. axes=[[0, 0, 1], [0, 1, 0]]"
        raise ValueError(f"convention {name!r} needs {what} (finite, non-zero), got axes={axes!r}")
    arr = arr / np.linalg.norm(arr, axis=1, keepdims=True)
    if count == 2 and np.linalg.norm(np.cross(arr[0], arr[1])) < 1e-6:
        raise ValueError(f"convention {name!r} needs two axes that are not parallel, got axes={axes!r}")
    return tuple(tuple(float(x) for x in row) for row in arr)


def convention(name, *, axes=None, side="right") -> Convention:
    """The :class:`Convention` called ``name`` (see the module docstring for the names).

    Parameters
    ----------
    name : str
        An ISB joint name (``"knee"``, ``"shoulder"``…), an intrinsic sequence of one to three
        letters (``"ZXY"``, ``"ZY"``, ``"Z"``), ``"axis"`` or ``"axes"``.
    axes : array_like, optional
        For ``"axis"``: ``[a]``; for ``"axes"``: ``[j1, j2]`` (parent's, child's); else not given.
    side : {"right", "left"}
        The limb, for ISB conventions (a left limb is mirrored in the sagittal plane).
    """
    if side not in SIDES:
        raise ValueError(f"side must be 'right' or 'left', got side={side!r}")
    if not isinstance(name, str):
        raise ValueError(f"convention must be a string, got convention={name!r}")
    if name in ("axis", "axes"):
        count = 1 if name == "axis" else 2
        ax = _axes_arg(name, axes, count)
        if count == 1:
            return Convention(name, ("angle",), "twist about the joint axis (swing-twist decomposition)", side, ax, "twist")
        return Convention(name, ("about_parent_axis", "about_child_axis"),
                          "Grood & Suntay 1983 joint coordinate system on the joint's two axes", side, ax, "jcs")
    if axes is not None:
        raise ValueError(f"convention {name!r} takes its axes from its definition; give axes= only with "
                         f"'axis' or 'axes', got axes={axes!r}")
    if name in ISB:
        d = ISB[name]
        ax = tuple(tuple(_EYE[c]) for c in d.sequence)
        return Convention(name, d.angle_names, d.reference, side, ax, "euler", d.sequence, d.signs,
                          d.negative_middle, side == "left")
    try:
        seq = check_sequence(name, lengths=(1, 2, 3))
    except ValueError:
        raise ValueError(f"unknown convention {name!r}: give an ISB joint name ({', '.join(ISB)}), an "
                         f"intrinsic sequence of 1 to 3 of the letters X, Y, Z (e.g. 'ZXY', 'ZY', 'Z'), "
                         f"'axis' or 'axes'") from None
    ax = tuple(tuple(_EYE[c]) for c in seq)
    names = tuple(f"about_{c.lower()}{i + 1}" for i, c in enumerate(seq))
    if len(seq) == 1:
        return Convention(seq, ("angle",), f"twist about the segments' {seq} axis", side, ax, "twist")
    ref = f"intrinsic {'-'.join(seq)} sequence" + (f" (the first and last angle of {_cardan_of(seq)})" if len(seq) == 2 else "")
    return Convention(seq, names, ref, side, ax, "euler", seq)


def joint_angles(q_rel, name, *, axes=None, side="right") -> np.ndarray:
    """Angles (deg, ``(N, dof)``) of relative orientations ``q_rel`` in convention ``name``;
    shorthand for ``convention(name, axes=axes, side=side).angles(q_rel)``."""
    return convention(name, axes=axes, side=side).angles(q_rel)
