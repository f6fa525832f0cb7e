"""Vectorised unit-quaternion algebra in NumPy.

Conventions (see ``docs/conventions.md``): Hamilton product, scalar first ``[w, x, y, z]``,
and a quaternion ``q`` rotates vectors from the sensor (body, B) frame into the earth (N) frame,
``v_N = q ⊗ [0, v_B] ⊗ q*``.  Every function accepts a single quaternion of shape ``(4,)`` or a
stack of shape ``(..., 4)`` and broadcasts like NumPy.

These are the building blocks of :mod:`coahrs.reference` (the readable twin of the C core), of
the simulator and of the conversion helpers, so there is exactly one implementation of each
operation on the Python side.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "quat_mul",
    "quat_conj",
    "quat_normalize",
    "quat_rotate",
    "quat_from_rotvec",
    "quat_to_rotvec",
    "quat_to_matrix",
    "quat_from_matrix",
    "quat_angle",
    "skew",
    "valid_rows",
    "quat_rows",
    "normalized_rows",
]


def quat_mul(a, b):
    """Hamilton product ``a ⊗ b`` (paper eq. 3), broadcasting over leading axes."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conj(q):
    """Conjugate ``q* = [w, -x, -y, -z]`` (the paper's ``q̄``); the inverse of a unit quaternion."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q):
    """Scale to unit norm (the paper's forced normalisation, ref. [30])."""
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_rotate(q, v):
    """Rotate vectors ``v`` (``(..., 3)``) by ``q``: ``q ⊗ [0, v] ⊗ q*`` = ``R(q) v``."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    w = q[..., :1]
    u = q[..., 1:]
    # Rodrigues form of q v q*: two cross products instead of two quaternion products.
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_from_rotvec(rotvec):
    """Unit quaternion of the rotation vector ``rotvec`` (axis × angle in rad): ``exp(½ rotvec)``."""
    rotvec = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(x)/x with its Taylor series near zero so that tiny rotations stay exact.
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(angle > 1e-8, np.sin(half) / np.where(angle > 0, angle, 1.0), 0.5 - angle**2 / 48.0)
    return np.concatenate([np.cos(half), k * rotvec], axis=-1)


def quat_to_rotvec(q):
    """Rotation vector (rad) of ``q``, taking the shortest rotation (angle in [0, π])."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0, -q, q)
    n = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(n, q[..., :1])
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(n > 1e-12, angle / np.where(n > 0, n, 1.0), 2.0 / np.where(q[..., :1] > 0, q[..., :1], 1.0))
    return k * q[..., 1:]


def quat_to_matrix(q):
    """Rotation matrix ``R(q)`` (sensor → earth), shape ``(..., 3, 3)``; the paper's eq. 15 is ``R(q)ᵀ``."""
    q = quat_normalize(q)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


def quat_from_matrix(m):
    """Unit quaternion (``w ≥ 0``) of a rotation matrix, shape ``(..., 3, 3)`` → ``(..., 4)``.

    Uses the numerically stable branch (Shepperd's method): the largest of the four
    candidate diagonal combinations is taken as the pivot.
    """
    m = np.asarray(m, dtype=float)
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cand = np.stack([tr, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], axis=-1)
    piv = np.argmax(cand, axis=-1)
    out = np.empty(m.shape[:-2] + (4,))
    # Each pivot gives one closed form; evaluate all and pick per element.
    r = np.sqrt(np.maximum(1.0 + 2.0 * cand - tr[..., None], 1e-300))
    qs = [
        np.stack([r[..., 0] / 2, (m[..., 2, 1] - m[..., 1, 2]) / (2 * r[..., 0]),
                  (m[..., 0, 2] - m[..., 2, 0]) / (2 * r[..., 0]), (m[..., 1, 0] - m[..., 0, 1]) / (2 * r[..., 0])], -1),
        np.stack([(m[..., 2, 1] - m[..., 1, 2]) / (2 * r[..., 1]), r[..., 1] / 2,
                  (m[..., 0, 1] + m[..., 1, 0]) / (2 * r[..., 1]), (m[..., 0, 2] + m[..., 2, 0]) / (2 * r[..., 1])], -1),
        np.stack([(m[..., 0, 2] - m[..., 2, 0]) / (2 * r[..., 2]), (m[..., 0, 1] + m[..., 1, 0]) / (2 * r[..., 2]),
                  r[..., 2] / 2, (m[..., 1, 2] + m[..., 2, 1]) / (2 * r[..., 2])], -1),
        np.stack([(m[..., 1, 0] - m[..., 0, 1]) / (2 * r[..., 3]), (m[..., 0, 2] + m[..., 2, 0]) / (2 * r[..., 3]),
                  (m[..., 1, 2] + m[..., 2, 1]) / (2 * r[..., 3]), r[..., 3] / 2], -1),
    ]
    for i in range(4):
        sel = piv == i
        out[sel] = qs[i][sel]
    out = np.where(out[..., :1] < 0, -out, out)
    return quat_normalize(out)


def quat_angle(q):
    """Rotation angle (rad, in [0, π]) of ``q``: ``2·acos|w|`` computed stably."""
    q = np.asarray(q, dtype=float)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., 1:], axis=-1), np.abs(q[..., 0]))


def skew(v):
    """Skew-symmetric matrix ``[v×]`` (paper eq. 4), so that ``skew(a) @ b == cross(a, b)``."""
    v = np.asarray(v, dtype=float)
    x, y, z = np.moveaxis(v, -1, 0)
    o = np.zeros_like(x)
    return np.stack(
        [np.stack([o, -z, y], -1), np.stack([z, o, -x], -1), np.stack([-y, x, o], -1)], axis=-2
    )


def quat_rows(name, q, n=None):
    """``q`` as a float ``(N, 4)`` array, non-empty, of ``n`` rows when given; else a ValueError
    naming the argument ``name``."""
    arr = np.asarray(q, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"{name} must be shaped (N, 4), got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name} has {arr.shape[0]} rows but quat has {n}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name} is empty")
    return arr


def normalized_rows(q):
    """The valid rows of an ``(N, 4)`` stack (:func:`valid_rows`) scaled to unit norm, the others NaN."""
    out = np.full(q.shape, np.nan)
    ok = valid_rows(q)
    out[ok] = q[ok] / np.linalg.norm(q[ok], axis=1, keepdims=True)
    return out


def valid_rows(q):
    """Rows of an ``(N, 4)`` stack that are finite and of non-zero norm (e.g. not a reference gap)."""
    q = np.asarray(q, dtype=float)
    return np.all(np.isfinite(q), axis=1) & (np.linalg.norm(np.nan_to_num(q), axis=1) > 1e-12)
