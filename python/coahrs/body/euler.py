"""Angles of a relative orientation: intrinsic Euler/Cardan sequences, the joint coordinate system of
Grood and Suntay, and the twist about one axis.

Everything here works on a *relative* orientation ``q_rel = conj(q_parent) ⊗ q_child`` (Hamilton,
scalar first, ``(N, 4)``): it rotates the child segment's coordinates into the parent segment's, so
``R(q_rel)`` has the child's axes, written in the parent's axes, as its columns.

- :func:`angles_from_quat` / :func:`quat_from_angles`: an intrinsic sequence such as ``"ZXY"``
  means ``R = R_Z(α) R_X(β) R_Y(γ)``: first about the parent's Z, then about the once-rotated X,
  last about the child's own Y. All twelve sequences (six Cardan/Tait–Bryan, ``"ZXY"``; six proper
  Euler, ``"YXY"``) are supported. The angles come from the quaternion directly, by the method of
  Bernardes and Viollet (2022), "Quaternion to Euler angles conversion: a direct, general and
  computationally efficient method", PLoS ONE 17(11): e0276302, which stays accurate next to
  gimbal lock (it computes the half sum and half difference of the first and last angles).
- :func:`grood_suntay`: the joint coordinate system of Grood and Suntay (1983), "A joint
  coordinate system for the clinical description of three-dimensional motions: application to the
  knee", J. Biomech. Eng. 105:136–144, for any two non-parallel axes: ``e1`` fixed in the
  proximal segment, ``e3`` fixed in the distal one, the floating axis ``e2 = e3 × e1 / |e3 × e1|``,
  and the three angles read from the axes by dot products. With ``e1 = Z`` and ``e3 = Y`` it is the
  Cardan sequence ``"ZXY"`` (Cole et al. 1993, J. Biomech. Eng. 115:344–349), which the tests check.
- :func:`twist_angle`: the angle of rotation about one axis (swing–twist decomposition), the angle
  of a hinge.

Angles are in degrees; first and last angles in (−180, 180]. The middle angle is in [−90, 90] for a
Cardan sequence and in [0, 180] for a proper Euler sequence. At gimbal lock (middle angle ±90° for
Cardan, 0° or 180° for proper Euler) only the sum or the difference of the first and last angle is
defined: the last angle is then set to 0 and the first carries the whole rotation, so that
:func:`quat_from_angles` of the result is the input rotation.
"""

from __future__ import annotations

import numpy as np

from ..quaternion import quat_conj, quat_mul, quat_rotate, quat_rows

__all__ = ["SEQUENCES", "check_sequence", "angles_from_quat", "quat_from_angles", "grood_suntay",
           "quat_from_grood_suntay", "twist_angle", "axis_quat"]

_AXES = "XYZ"
#: The twelve intrinsic three-axis sequences: six Cardan (three different axes), six proper Euler.
SEQUENCES = tuple(a + b + c for a in _AXES for b in _AXES for c in _AXES if a != b and b != c)

# Rows whose middle angle lies this close (rad) to the singular value are treated as gimbal lock.
# Treating a row as locked drops the part of the rotation that the middle angle's distance from
# the lock carries (of that size), so the threshold sits just above round-off: 1e-10 rebuilt a
# rotation of 4e-12 rad about Z by XYX as one about Y (explore run; the @example of
# test_any_rotation_rebuilds_from_its_angles); away from it atan2 splits the angles exactly.
_LOCK_RAD = 1e-13


def check_sequence(sequence, *, lengths=(3,)) -> str:
    """``sequence`` upper-cased if it is a sequence of ``lengths`` letters from X, Y, Z with no
    letter repeated next to itself (``"ZXY"``, ``"YXY"``); else a ValueError naming it."""
    seq = sequence.upper() if isinstance(sequence, str) else None
    if (seq is None or len(seq) not in lengths or any(c not in _AXES for c in seq)
            or any(a == b for a, b in zip(seq, seq[1:]))):
        n = " or ".join(str(k) for k in lengths)
        raise ValueError(f"sequence must be {n} of the letters X, Y, Z with no letter twice in a row "
                         f"(e.g. 'ZXY', 'YXY'), got sequence={sequence!r}")
    return seq


def axis_quat(axis, angle_rad) -> np.ndarray:
    """Quaternions ``(N, 4)`` of rotations by ``angle_rad`` (``(N,)``) about the unit ``axis``."""
    half = 0.5 * np.asarray(angle_rad, dtype=float)
    axis = np.asarray(axis, dtype=float)
    return np.concatenate([np.cos(half)[..., None], np.sin(half)[..., None] * axis], axis=-1)


def _wrap(a):
    """Angles (rad) into (−π, π]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def angles_from_quat(q_rel, sequence) -> np.ndarray:
    """Angles (deg) of the intrinsic ``sequence`` that rebuild ``q_rel``.

    Parameters
    ----------
    q_rel : array_like, shape (N, 4)
        Relative orientations, scalar first (need not be normalised; rows are normalised).
    sequence : str
        Three letters, e.g. ``"ZXY"`` (Cardan) or ``"YXY"`` (proper Euler); see the module docstring.

    Returns
    -------
    ndarray, shape (N, 3)
        ``[α, β, γ]`` in degrees with ``R(q_rel) = R_s1(α) R_s2(β) R_s3(γ)``.
    """
    seq = check_sequence(sequence)
    q = quat_rows("q_rel", q_rel)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    # An intrinsic sequence (a, b, c) with angles (α, β, γ) is the extrinsic sequence (c, b, a)
    # with angles (γ, β, α); Bernardes & Viollet (2022) write the extrinsic case.
    i, j, k = (_AXES.index(c) + 1 for c in reversed(seq))
    proper = i == k
    if proper:
        k = 6 - i - j  # the axis the sequence does not use (indices 1..3)
    sign = (i - j) * (j - k) * (k - i) / 2.0  # Levi-Civita symbol of (i, j, k)
    w = q[:, 0]
    if proper:
        a, b, c, d = w, q[:, i], q[:, j], q[:, k] * sign
    else:
        # Their step for Cardan sequences: rotate the quaternion so that it becomes proper Euler.
        a, b, c, d = w - q[:, j], q[:, i] + q[:, k] * sign, q[:, j] + w, q[:, k] * sign - q[:, i]
    middle = 2.0 * np.arctan2(np.hypot(c, d), np.hypot(a, b))
    half_sum = np.arctan2(b, a)
    half_diff = np.arctan2(d, c)
    first = half_sum - half_diff       # extrinsic first = intrinsic last
    last = half_sum + half_diff
    lock_0 = np.abs(middle) <= _LOCK_RAD
    lock_pi = np.abs(middle - np.pi) <= _LOCK_RAD
    # At lock the intrinsic last angle (extrinsic first) is set to 0 and the other carries it all.
    first = np.where(lock_0 | lock_pi, 0.0, first)
    last = np.where(lock_0, 2.0 * half_sum, np.where(lock_pi, 2.0 * half_diff, last))
    if not proper:
        last = last * sign
        middle = middle - 0.5 * np.pi
    out = np.stack([_wrap(last), middle, _wrap(first)], axis=1)
    return np.rad2deg(out)


def quat_from_angles(angles_deg, sequence) -> np.ndarray:
    """Relative orientations ``(N, 4)`` of intrinsic ``sequence`` angles ``(N, 3)`` in degrees:
    ``q = q_s1(α) ⊗ q_s2(β) ⊗ q_s3(γ)``, the inverse of :func:`angles_from_quat`."""
    seq = check_sequence(sequence, lengths=(1, 2, 3))
    ang = np.asarray(angles_deg, dtype=float)
    if ang.ndim != 2 or ang.shape[1] != len(seq):
        raise ValueError(f"angles_deg must be shaped (N, {len(seq)}) for sequence {seq!r}, got shape {ang.shape}")
    rad = np.deg2rad(ang)
    eye = np.eye(3)
    q = axis_quat(eye[_AXES.index(seq[0])], rad[:, 0])
    for col, letter in enumerate(seq[1:], start=1):
        q = quat_mul(q, axis_quat(eye[_AXES.index(letter)], rad[:, col]))
    return q


def _unit(name, v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or np.linalg.norm(v) < 1e-12:
        raise ValueError(f"{name} must be a finite non-zero 3-vector, got {name}={v.tolist()!r}")
    return v / np.linalg.norm(v)


def _floating_reference(e1, e3):
    """The floating axis at zero angles, ``e3 × e1`` normalised, and the angle between e1 and e3."""
    cross = np.cross(e3, e1)
    if np.linalg.norm(cross) < 1e-6:
        raise ValueError(f"the proximal and distal axes must not be parallel, got {e1.tolist()!r} and "
                         f"{e3.tolist()!r}")
    return cross / np.linalg.norm(cross), float(np.arccos(np.clip(e1 @ e3, -1.0, 1.0)))


def _signed_angle(u, v, axis):
    """Angle (rad) from ``u`` to ``v`` about ``axis`` (all ``(N, 3)`` or broadcastable, u, v ⊥ axis)."""
    return np.arctan2(np.einsum("ij,ij->i", np.cross(u, v), np.broadcast_to(axis, u.shape)),
                      np.einsum("ij,ij->i", u, v))


def grood_suntay(q_rel, proximal_axis=(0.0, 0.0, 1.0), distal_axis=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Joint coordinate system angles (deg) of Grood and Suntay (1983), for any two axes.

    ``e1`` is ``proximal_axis`` fixed in the parent (proximal) segment, ``e3`` is ``distal_axis``
    fixed in the child (distal) segment, written in the parent's axes through ``R(q_rel)``, and the
    floating axis is ``e2 = e3 × e1 / |e3 × e1|`` (with ISB axes). The three angles are
    the rotation about ``e1`` (the floating axis measured from its zero-angle direction
    ``e2⁰ = distal × proximal``), the rotation about ``e2`` (the angle between ``e1`` and ``e3``
    taken from its zero-angle value; positive turns ``e3`` towards ``e1``), and the rotation of the
    child about ``e3`` (the floating axis seen in the child's axes). Signs follow the right-hand
    rule about each axis; :mod:`coahrs.body.conventions` turns them into clinical names and signs.

    The defaults (``e1 = Z`` mediolateral of the proximal segment, ``e3 = Y`` long axis of the distal
    one, ISB axes: X anterior, Y superior, Z right) give the knee's JCS, equal to the Cardan sequence
    ``"ZXY"`` of :func:`angles_from_quat`. Where ``e3`` is parallel to ``e1`` (the JCS's own
    singularity) the rotation about ``e3`` is set to 0 and the one about ``e1`` carries the rest.

    Returns
    -------
    ndarray, shape (N, 3)
        ``[about e1, about e2, about e3]`` in degrees; ``quat_from_grood_suntay`` rebuilds ``q_rel``.
    """
    e1 = _unit("proximal_axis", proximal_axis)
    d = _unit("distal_axis", distal_axis)
    e2_0, phi_0 = _floating_reference(e1, d)
    q = quat_rows("q_rel", q_rel)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    n = q.shape[0]
    e3 = quat_rotate(q, np.broadcast_to(d, (n, 3)))
    cross = np.cross(e3, e1)
    norm = np.linalg.norm(cross, axis=1)
    lock = norm < 1e-9
    e2 = np.where(lock[:, None], quat_rotate(q, np.broadcast_to(e2_0, (n, 3))), cross / np.where(lock, 1.0, norm)[:, None])
    about_e1 = _signed_angle(np.broadcast_to(e2_0, (n, 3)), e2, e1)
    about_e2 = phi_0 - np.arctan2(norm, e3 @ e1)
    e2_child = quat_rotate(quat_conj(q), e2)
    about_e3 = _signed_angle(e2_child, np.broadcast_to(e2_0, (n, 3)), d)
    about_e3 = np.where(lock, 0.0, about_e3)
    return np.rad2deg(np.stack([about_e1, about_e2, about_e3], axis=1))


def quat_from_grood_suntay(angles_deg, proximal_axis=(0.0, 0.0, 1.0), distal_axis=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Relative orientations of joint-coordinate-system angles (deg, ``(N, 3)``): the rotation about
    ``proximal_axis``, then about the floating axis, then about ``distal_axis``; the inverse of
    :func:`grood_suntay`."""
    e1 = _unit("proximal_axis", proximal_axis)
    d = _unit("distal_axis", distal_axis)
    e2_0, _ = _floating_reference(e1, d)
    ang = np.asarray(angles_deg, dtype=float)
    if ang.ndim != 2 or ang.shape[1] != 3:
        raise ValueError(f"angles_deg must be shaped (N, 3), got shape {ang.shape}")
    rad = np.deg2rad(ang)
    return quat_mul(quat_mul(axis_quat(e1, rad[:, 0]), axis_quat(e2_0, rad[:, 1])), axis_quat(d, rad[:, 2]))


def twist_angle(q_rel, axis) -> np.ndarray:
    """Angle (deg, in (−180, 180]) of the rotation of ``q_rel`` about ``axis``: the twist of its
    swing–twist decomposition, ``2 atan2(v · a, w)``; for a pure rotation about the axis, its angle.

    ``axis`` is a 3-vector, the same in the parent's and the child's axes (a hinge's axis)."""
    a = _unit("axis", axis)
    q = quat_rows("q_rel", q_rel)
    return np.rad2deg(_wrap(2.0 * np.arctan2(q[:, 1:] @ a, q[:, 0])))
