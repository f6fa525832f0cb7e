"""Earth frames, Euler angles and conversions to and from other attitude libraries.

coahrs convention (see ``docs/conventions.md``, the user-facing page):

* quaternions are Hamilton, scalar first ``[w, x, y, z]``;
* a quaternion ``q`` rotates **sensor (body, B) coordinates into earth (N) coordinates**,
  ``v_N = q ⊗ [0, v_B] ⊗ q* = R(q) v_B``; the paper's ``M_N^B`` (eq. 15) is ``R(q)ᵀ``;
* the earth frame is ``"NED"`` (the paper's), ``"ENU"`` (BROAD's ground truth) or ``"NWU"``
  (imufusion's default).  The body frame is always the sensor's own axes: changing the earth
  frame never re-labels the sensor axes.

This module only re-expresses attitudes; all quaternion algebra comes from
:mod:`coahrs.quaternion`.

Every function accepts one quaternion of shape ``(4,)`` or a stack ``(N, 4)`` (one Euler triple
``(3,)`` or a stack ``(N, 3)``) and returns the matching shape.  Input quaternions are normalised.
The sign of a quaternion is not canonicalised by the frame and convention changes (so a continuous
time series stays continuous); ``q`` and ``-q`` are the same attitude, so compare attitudes with
:func:`coahrs.quaternion.quat_angle` of ``q_a ⊗ q_b*``, never component by component.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping, Optional, Tuple

import numpy as np

from .quaternion import (
    quat_conj,
    quat_from_rotvec,
    quat_mul,
    quat_normalize,
    quat_to_matrix,
    valid_rows,
)

__all__ = [
    "FRAMES",
    "check_frame",
    "GIMBAL_LOCK_TOL",
    "STANDARD_GRAVITY",
    "PeerConvention",
    "CONVENTIONS",
    "get_convention",
    "frame_quaternion",
    "frame_matrix",
    "change_frame",
    "ned_to_enu",
    "enu_to_ned",
    "euler_from_quat",
    "quat_from_euler",
    "to_scipy",
    "from_scipy",
    "to_convention",
    "from_convention",
    "to_convention_inputs",
    "from_convention_inputs",
]

#: Standard gravity (m/s²) used to convert between m/s² and g.
STANDARD_GRAVITY = 9.80665

#: Below this value of ``cos(pitch)`` the attitude is treated as gimbal-locked by
#: :func:`euler_from_quat`: roll is set to 0 and yaw carries the whole rotation about the vertical.
GIMBAL_LOCK_TOL = 1e-7

_S = np.sqrt(0.5)

# Coordinate map from NED to each earth frame: v_F = M_F v_NED, and the unit quaternion of M_F.
_FRAME_MATRIX_FROM_NED = {
    "NED": np.eye(3),
    "ENU": np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
    "NWU": np.diag([1.0, -1.0, -1.0]),
}
_FRAME_QUAT_FROM_NED = {
    "NED": np.array([1.0, 0.0, 0.0, 0.0]),
    "ENU": np.array([0.0, _S, _S, 0.0]),
    "NWU": np.array([0.0, 1.0, 0.0, 0.0]),
}

#: Earth frames understood by :func:`change_frame` and friends.
FRAMES = tuple(_FRAME_QUAT_FROM_NED)


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------


def check_frame(frame, argname: str) -> str:
    """``frame`` upper-cased if it is one of :data:`FRAMES` (any case), else a ValueError naming ``argname``."""
    if not isinstance(frame, str) or frame.upper() not in _FRAME_QUAT_FROM_NED:
        raise ValueError(f"{argname} must be one of {', '.join(FRAMES)} (case-insensitive); got {frame!r}")
    return frame.upper()


def _as_stack(value, width: int, argname: str) -> Tuple[np.ndarray, bool]:
    """``(width,)`` or ``(N, width)`` finite float array -> ``((N, width) array, was_single)``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{argname} must be a numeric array of shape ({width},) or (N, {width}); got {value!r}") from exc
    if arr.ndim == 1 and arr.shape[0] == width:
        single = True
        arr = arr[None, :]
    elif arr.ndim == 2 and arr.shape[1] == width:
        single = False
    else:
        raise ValueError(f"{argname} must have shape ({width},) or (N, {width}); got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{argname} must be finite; got non-finite values in {argname}")
    return arr, single


def _as_quat(quat, argname: str = "quat") -> Tuple[np.ndarray, bool]:
    q, single = _as_stack(quat, 4, argname)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n < 1e-12):
        raise ValueError(f"{argname} must have non-zero norm; got a zero quaternion in {argname}")
    return q / n, single  # quat_normalize(q), its norm computed once


def _ret(arr: np.ndarray, single: bool) -> np.ndarray:
    return arr[0] if single else arr


# --------------------------------------------------------------------------------------------
# Earth-frame changes
# --------------------------------------------------------------------------------------------


def frame_matrix(from_frame: str, to_frame: str) -> np.ndarray:
    """Coordinate map between two earth frames: ``v_to = frame_matrix(from, to) @ v_from``.

    Parameters
    ----------
    from_frame, to_frame : {"NED", "ENU", "NWU"}
        Earth frames (case-insensitive).

    Returns
    -------
    numpy.ndarray
        ``(3, 3)`` proper rotation matrix.  ``frame_matrix("NED", "ENU")`` is
        ``[[0, 1, 0], [1, 0, 0], [0, 0, -1]]``.

    Examples
    --------
    >>> frame_matrix("NED", "ENU") @ [1.0, 0.0, 0.0]   # north in ENU coordinates
    array([0., 1., 0.])
    """
    a = check_frame(from_frame, "from_frame")
    b = check_frame(to_frame, "to_frame")
    return _FRAME_MATRIX_FROM_NED[b] @ _FRAME_MATRIX_FROM_NED[a].T


def frame_quaternion(from_frame: str, to_frame: str) -> np.ndarray:
    """Unit quaternion ``q_{from→to}`` of :func:`frame_matrix` (sign: first non-zero component positive).

    An attitude changes frame by a *left* product: ``q_to = q_{from→to} ⊗ q_from``.
    ``frame_quaternion("NED", "ENU")`` is ``[0, 1/√2, 1/√2, 0]``; ``("NED", "NWU")`` is ``[0, 1, 0, 0]``.

    Parameters
    ----------
    from_frame, to_frame : {"NED", "ENU", "NWU"}
        Earth frames (case-insensitive).

    Returns
    -------
    numpy.ndarray
        ``(4,)`` quaternion ``[w, x, y, z]``.
    """
    a = check_frame(from_frame, "from_frame")
    b = check_frame(to_frame, "to_frame")
    q = quat_mul(_FRAME_QUAT_FROM_NED[b], quat_conj(_FRAME_QUAT_FROM_NED[a]))
    # Sign convention: first non-zero component positive, so that ENU→NED is the same
    # [0, 1/√2, 1/√2, 0] as NED→ENU (the documented "same formula back").
    lead = q[np.argmax(np.abs(q) > 1e-12)]
    return (q if lead > 0 else -q) + 0.0


def change_frame(quat, from_frame: str, to_frame: str, *, keep_invalid: bool = False) -> np.ndarray:
    """Re-express a sensor→earth attitude in another earth frame.

    ``q_to = q_{from→to} ⊗ q_from`` so that ``R(q_to) v_B = frame_matrix(from, to) @ R(q_from) v_B``:
    the same physical attitude, the same sensor axes, other earth coordinates.

    Parameters
    ----------
    quat : array_like, shape (4,) or (N, 4)
        coahrs quaternion(s) ``[w, x, y, z]``, sensor→earth, expressed in ``from_frame``.
    from_frame, to_frame : {"NED", "ENU", "NWU"}
        Earth frames (case-insensitive).
    keep_invalid : bool
        For an ``(N, 4)`` stack with gaps (a reference with NaN rows): non-finite or zero rows come
        back as NaN instead of raising.

    Returns
    -------
    numpy.ndarray
        Same shape as ``quat``.

    Raises
    ------
    ValueError
        Unknown frame name, wrong shape, non-finite or zero quaternion (unless ``keep_invalid``).

    Examples
    --------
    >>> change_frame([1.0, 0, 0, 0], "NED", "ENU")   # sensor aligned with NED, seen from ENU
    array([0.        , 0.70710678, 0.70710678, 0.        ])
    """
    if keep_invalid:
        q = np.asarray(quat, dtype=float)
        if q.ndim != 2 or q.shape[1] != 4:
            raise ValueError(f"quat must be shaped (N, 4) with keep_invalid, got shape {q.shape}")
        out = np.full(q.shape, np.nan)
        ok = valid_rows(q)
        if np.any(ok):
            out[ok] = change_frame(q[ok], from_frame, to_frame)
        else:
            frame_quaternion(from_frame, to_frame)          # still reject unknown frame names
        return out
    q, single = _as_quat(quat)
    out = quat_mul(frame_quaternion(from_frame, to_frame), q)
    return _ret(out, single)


def ned_to_enu(quat) -> np.ndarray:
    """``change_frame(quat, "NED", "ENU")``: ``q_ENU = q_T ⊗ q_NED`` with ``q_T = [0, 1/√2, 1/√2, 0]``.

    ``T`` is its own inverse, so :func:`enu_to_ned` is the same formula.  Because
    ``q_T ⊗ q_T = −1``, applying the change twice returns ``−q``: the same attitude.
    """
    return change_frame(quat, "NED", "ENU")


def enu_to_ned(quat) -> np.ndarray:
    """``change_frame(quat, "ENU", "NED")``: ``q_NED = q_T ⊗ q_ENU`` (same formula as :func:`ned_to_enu`)."""
    return change_frame(quat, "ENU", "NED")


# --------------------------------------------------------------------------------------------
# Euler angles (aerospace ZYX sequence)
# --------------------------------------------------------------------------------------------


def euler_from_quat(quat, *, degrees: bool = True) -> np.ndarray:
    """Roll, pitch, yaw of the aerospace ZYX sequence.

    ``R(q) = Rz(yaw) · Ry(pitch) · Rx(roll)``: yaw about the earth z axis, then pitch about the
    new y axis, then roll about the body x axis (Phillips et al. 2001, the paper's ref. [42]).
    The angles are those of the earth frame the quaternion is expressed in:

    * NED: yaw is clockwise from north seen from above (body x towards east is +90°), a sensor
      lying flat with its z axis **down** has roll = pitch = 0, with its z axis **up** roll = 180°;
    * ENU: yaw is counter-clockwise from east seen from above (body x towards north is +90°),
      a sensor lying flat with its z axis **up** has roll = pitch = 0.

    Parameters
    ----------
    quat : array_like, shape (4,) or (N, 4)
        coahrs quaternion(s) ``[w, x, y, z]`` (sensor→earth).
    degrees : bool, default True
        Return degrees (True) or radians.

    Returns
    -------
    numpy.ndarray, shape (3,) or (N, 3)
        ``[roll, pitch, yaw]``; roll and yaw in [-180°, 180°], pitch in [-90°, 90°].

    Notes
    -----
    Pitch is computed as ``atan2(-R20, hypot(R00, R10))``, accurate up to ±90°.  Where
    ``cos(pitch) < GIMBAL_LOCK_TOL`` (1e-7, i.e. within ~6e-6° of ±90°) roll and yaw are not
    separable: roll is returned as 0 and yaw as ``atan2(-R01, R11)``, which is ``yaw − roll`` at
    pitch = +90° and ``yaw + roll`` at pitch = −90°.  The result is always finite and
    ``quat_from_euler`` of it reproduces the attitude.  SciPy's ``as_euler("ZYX")`` makes the
    same choice (third angle, roll, set to zero).
    """
    q, single = _as_quat(quat)
    w, x, y, z = (np.ascontiguousarray(q[:, i]) for i in range(4))
    # Only the entries of R(q) (quat_to_matrix's expressions) that the angles need: for long
    # recordings building all nine is most of the cost.
    r00 = 1 - 2 * (y * y + z * z)
    r10 = 2 * (x * y + w * z)
    r20 = 2 * (x * z - w * y)
    cp = np.hypot(r00, r10)
    pitch = np.arctan2(-r20, cp)
    roll = np.arctan2(2 * (y * z + w * x), 1 - 2 * (x * x + y * y))
    yaw = np.arctan2(r10, r00)
    lock = cp < GIMBAL_LOCK_TOL
    if lock.any():
        wl, xl, yl, zl = w[lock], x[lock], y[lock], z[lock]
        roll[lock] = 0.0
        yaw[lock] = np.arctan2(-2 * (xl * yl - wl * zl), 1 - 2 * (xl * xl + zl * zl))
    out = np.stack([roll, pitch, yaw], axis=-1)
    if degrees:
        out = np.degrees(out)
    return _ret(out + 0.0, single)  # + 0.0 turns -0.0 into 0.0


def quat_from_euler(euler, *, degrees: bool = True) -> np.ndarray:
    """Quaternion of ZYX roll, pitch, yaw: ``q = q_z(yaw) ⊗ q_y(pitch) ⊗ q_x(roll)``.

    The inverse of :func:`euler_from_quat`; the result is expressed in whatever earth frame the
    angles refer to and has ``w ≥ 0``.

    Parameters
    ----------
    euler : array_like, shape (3,) or (N, 3)
        ``[roll, pitch, yaw]``.
    degrees : bool, default True
        Angles in degrees (True) or radians.

    Returns
    -------
    numpy.ndarray, shape (4,) or (N, 4)
        Unit quaternion(s) ``[w, x, y, z]``.

    Examples
    --------
    >>> quat_from_euler([180.0, 0.0, 0.0]).round(6)   # flat, z axis up, x north, in NED
    array([0., 1., 0., 0.])
    """
    e, single = _as_stack(euler, 3, "euler")
    if degrees:
        e = np.radians(e)
    zero = np.zeros(len(e))
    qx = quat_from_rotvec(np.stack([e[:, 0], zero, zero], -1))
    qy = quat_from_rotvec(np.stack([zero, e[:, 1], zero], -1))
    qz = quat_from_rotvec(np.stack([zero, zero, e[:, 2]], -1))
    q = quat_normalize(quat_mul(quat_mul(qz, qy), qx))
    q = np.where(q[:, :1] < 0, -q, q)
    return _ret(q, single)


# --------------------------------------------------------------------------------------------
# SciPy
# --------------------------------------------------------------------------------------------


def to_scipy(quat):
    """:class:`scipy.spatial.transform.Rotation` of coahrs quaternion(s).

    SciPy's rotations act on vectors the same way (``Rotation.apply(v_B) = R(q) v_B``); only the
    component order differs (SciPy is scalar-last ``[x, y, z, w]``).  A ``(4,)`` input gives a
    single rotation, ``(N, 4)`` a stack.
    """
    from scipy.spatial.transform import Rotation

    q, single = _as_quat(quat)
    xyzw = q[:, [1, 2, 3, 0]]
    return Rotation.from_quat(xyzw[0] if single else xyzw)


def from_scipy(rotation) -> np.ndarray:
    """coahrs quaternion(s) ``[w, x, y, z]`` with ``w ≥ 0`` of a SciPy ``Rotation``.

    Returns shape ``(N, 4)`` for a stacked rotation and ``(4,)`` for a single one.
    """
    from scipy.spatial.transform import Rotation

    if not isinstance(rotation, Rotation):
        raise ValueError(f"rotation must be a scipy.spatial.transform.Rotation; got {type(rotation).__name__}")
    xyzw = np.asarray(rotation.as_quat(), dtype=float)
    single = xyzw.ndim == 1
    q = np.atleast_2d(xyzw)[:, [3, 0, 1, 2]]
    q = np.where(q[:, :1] < 0, -q, q)
    return _ret(q, single)


# --------------------------------------------------------------------------------------------
# Peer conventions
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PeerConvention:
    """How another library writes attitudes and wants its inputs.

    Attributes
    ----------
    name : str
        Key in :data:`CONVENTIONS`.
    applies_to : str
        The API and settings this entry describes.
    earth_frame : str or None
        Earth frame of the peer's quaternion; ``None`` means "the same frame as the coahrs
        quaternion" (SciPy has no earth frame of its own).
    sensor_to_earth : bool
        True if the peer's numbers ``p`` satisfy ``v_E = p ⊗ v_B ⊗ p*`` like coahrs; False if
        they are the inverse (``v_B = p ⊗ v_E ⊗ p*``).
    order : {"wxyz", "xyzw"}
        Component order of the peer's arrays.
    acc_factor : float
        ``acc_peer = acc_factor * acc_coahrs`` where ``acc_coahrs`` is specific force in m/s²
        (an axis pointing up at rest reads +9.81).  Negative: the peer wants the gravity sign
        (an axis pointing *down* reads +9.81); 1/9.80665: the peer wants g.
    gyr_factor : float
        ``gyr_peer = gyr_factor * gyr_coahrs`` (coahrs: rad/s).
    mag_note : str
        What the peer expects of the magnetometer (axes are always the sensor's; only units differ).
    verified_by : str
        The test that proves this entry, or the documentation it comes from.
    notes : str
        Pitfalls.
    """

    name: str
    applies_to: str
    earth_frame: Optional[str]
    sensor_to_earth: bool
    order: str
    acc_factor: float
    gyr_factor: float
    mag_note: str
    verified_by: str
    notes: str = ""


_DEG = 180.0 / np.pi
_T = "tests/test_conventions.py::"

_CONVENTION_LIST = [
    PeerConvention(
        name="vqf",
        applies_to="vqf.VQF / vqf.offlineVQF / vqf.PyVQF, quat9D (quat6D: same frame, heading arbitrary)",
        earth_frame="ENU",
        sensor_to_earth=True,
        order="wxyz",
        acc_factor=1.0,
        gyr_factor=1.0,
        mag_note="any unit (direction used; norm only for disturbance detection)",
        verified_by=_T + "test_vqf_static_converges_to_truth, test_vqf_6d_gravity_direction, test_vqf_gyro_units_and_kinematics",
        notes="acc in m/s² as specific force, gyr in rad/s; arrays must be C-contiguous float64 for updateBatch.",
    ),
    PeerConvention(
        name="imufusion-nwu",
        applies_to="imufusion.Ahrs with settings.convention = imufusion.CONVENTION_NWU (the default)",
        earth_frame="NWU",
        sensor_to_earth=True,
        order="wxyz",
        acc_factor=1.0 / STANDARD_GRAVITY,
        gyr_factor=_DEG,
        mag_note="any unit (direction used; arbitrary units, e.g. µT, for the rejection thresholds)",
        verified_by=_T + "test_imufusion_static_converges_to_truth, test_imufusion_gyro_in_deg_per_s",
        notes="acc in g (specific force), gyr in deg/s.",
    ),
    PeerConvention(
        name="imufusion-enu",
        applies_to="imufusion.Ahrs with settings.convention = imufusion.CONVENTION_ENU",
        earth_frame="ENU",
        sensor_to_earth=True,
        order="wxyz",
        acc_factor=1.0 / STANDARD_GRAVITY,
        gyr_factor=_DEG,
        mag_note="any unit",
        verified_by=_T + "test_imufusion_static_converges_to_truth",
        notes=(
            "imufusion 1.3.3 silently ignores the `convention` argument of the AhrsSettings(...) "
            "constructor (it stays NWU): assign settings.convention after construction."
        ),
    ),
    PeerConvention(
        name="imufusion-ned",
        applies_to="imufusion.Ahrs with settings.convention = imufusion.CONVENTION_NED",
        earth_frame="NED",
        sensor_to_earth=True,
        order="wxyz",
        acc_factor=1.0 / STANDARD_GRAVITY,
        gyr_factor=_DEG,
        mag_note="any unit",
        verified_by=_T + "test_imufusion_static_converges_to_truth",
        notes="Same constructor pitfall as imufusion-enu. The accelerometer stays specific force in NED.",
    ),
    PeerConvention(
        name="ahrs-ned",
        applies_to="ahrs.filters.EKF(frame='NED') (also Madgwick fed with the negated accelerometer)",
        earth_frame="NED",
        sensor_to_earth=True,
        order="wxyz",
        acc_factor=-1.0,
        gyr_factor=1.0,
        mag_note="any unit (normalised); pass magnetic_ref=<inclination in degrees>, the default is Munich's field",
        verified_by=_T + "test_ahrs_ekf_converges_to_truth, test_ahrs_ekf_needs_the_gravity_sign",
        notes=(
            "The EKF's measurement model predicts the accelerometer as the earth 'down' axis in the "
            "body frame (gravity sign): feed -acc. With specific force it does not find the "
            "attitude (20° to 180° off in the tests)."
        ),
    ),
    PeerConvention(
        name="ahrs-enu",
        applies_to="ahrs.filters.EKF(frame='ENU')",
        earth_frame="ENU",
        sensor_to_earth=True,
        order="wxyz",
        acc_factor=-1.0,
        gyr_factor=1.0,
        mag_note="any unit (normalised); pass magnetic_ref=<inclination in degrees>",
        verified_by=_T + "test_ahrs_ekf_converges_to_truth",
        notes=(
            "Feed -acc (gravity sign) as for 'ahrs-ned'. Its default initialisation, "
            "ecompass(frame='ENU'), assumes specific force instead, so with the correct input the "
            "first estimate is wrong: pass q0. With specific force and the default start it sits on "
            "an unstable equilibrium that looks right on noise-free data only."
        ),
    ),
    PeerConvention(
        name="ahrs-madgwick",
        applies_to="ahrs.filters.Madgwick (MARG), also ahrs.filters.FAMC and ecompass(frame='NED'), fed specific force",
        earth_frame="NWU",
        sensor_to_earth=True,
        order="wxyz",
        acc_factor=1.0,
        gyr_factor=1.0,
        mag_note="any unit (normalised)",
        verified_by=_T + "test_ahrs_madgwick_converges_to_truth, test_ahrs_algebraic_estimators",
        notes=(
            "Documented by ahrs as NED, but with specific-force input the result is NWU (its "
            "references are z = along the accelerometer, x = horizontal field). Negating the "
            "accelerometer gives 'ahrs-ned' instead. With mag it ignores q0. Madgwick, Mahony and "
            "Fourati return q unchanged when the gyro sample is exactly zero."
        ),
    ),
    PeerConvention(
        name="ahrs-mahony",
        applies_to="ahrs.filters.Mahony (MARG, updateMARG)",
        earth_frame="ENU",
        sensor_to_earth=True,
        order="wxyz",
        acc_factor=1.0,
        gyr_factor=1.0,
        mag_note="any unit (normalised)",
        verified_by=_T + "test_ahrs_mahony_converges_to_truth, test_ahrs_filters_ignore_an_exactly_zero_gyro",
        notes="Returns q unchanged when the gyro sample is exactly zero.",
    ),
    PeerConvention(
        name="ahrs-saam",
        applies_to="ahrs.filters.SAAM and ahrs.filters.AQUA (accelerometer + magnetometer mode), fed specific force",
        earth_frame="NWU",
        sensor_to_earth=False,
        order="wxyz",
        acc_factor=1.0,
        gyr_factor=1.0,
        mag_note="any unit (normalised)",
        verified_by=_T + "test_ahrs_algebraic_estimators",
        notes="The inverse (earth→sensor) of 'ahrs-madgwick'.",
    ),
    PeerConvention(
        name="matlab-ned",
        applies_to="MATLAB ahrsfilter / imufilter / ecompass / complementaryFilter, ReferenceFrame 'NED' (default)",
        earth_frame="NED",
        sensor_to_earth=True,
        order="wxyz",
        acc_factor=-1.0,
        gyr_factor=1.0,
        mag_note="µT (ahrsfilter compares the norm with ExpectedMagneticFieldStrength)",
        verified_by="MathWorks documentation (not runnable here); " + _T + "test_matlab_documented_examples",
        notes=(
            "MATLAB calls the orientation a *frame rotation* from the navigation (parent) frame to "
            "the sensor (child) frame: rotateframe(q, v_N) = q* ⊗ v_N ⊗ q = v_B. That is exactly "
            "coahrs' v_N = q ⊗ v_B ⊗ q*, so compact(q) has the same numbers as the coahrs "
            "quaternion. Rotation-matrix outputs (rotmat(q,'frame'), OrientationFormat 'Rotation "
            "matrix') are R(q)ᵀ. The accelerometer reads gravity minus acceleration: negate it."
        ),
    ),
    PeerConvention(
        name="matlab-enu",
        applies_to="MATLAB ahrsfilter / imufilter / ecompass with 'ReferenceFrame','ENU'",
        earth_frame="ENU",
        sensor_to_earth=True,
        order="wxyz",
        acc_factor=-1.0,
        gyr_factor=1.0,
        mag_note="µT",
        verified_by="MathWorks documentation (not runnable here); " + _T + "test_matlab_formula_round_trip",
        notes="As 'matlab-ned' with ENU as the navigation frame; the sensor readings are the same.",
    ),
    PeerConvention(
        name="scipy",
        applies_to="scipy.spatial.transform.Rotation.from_quat / as_quat (scalar last)",
        earth_frame=None,
        sensor_to_earth=True,
        order="xyzw",
        acc_factor=1.0,
        gyr_factor=1.0,
        mag_note="not applicable",
        verified_by=_T + "test_scipy_round_trip, test_scipy_convention_matches_to_scipy",
        notes="No earth frame of its own: to_convention(q, 'scipy', frame=F) keeps frame F.",
    ),
]

#: The conventions table, keyed by name (read-only).
CONVENTIONS: Mapping[str, PeerConvention] = MappingProxyType({c.name: c for c in _CONVENTION_LIST})


def get_convention(name: str) -> PeerConvention:
    """The :class:`PeerConvention` called ``name`` (case-insensitive).

    Raises
    ------
    ValueError
        Unknown name; the message lists the known ones.
    """
    if isinstance(name, str) and name.lower() in CONVENTIONS:
        return CONVENTIONS[name.lower()]
    raise ValueError(f"name must be one of {', '.join(CONVENTIONS)}; got {name!r}")


def to_convention(quat, name: str, *, frame: str = "NED") -> np.ndarray:
    """Convert a coahrs quaternion into a peer library's convention.

    ``frame change → (conjugate if the peer is earth→sensor) → reorder components``.

    Parameters
    ----------
    quat : array_like, shape (4,) or (N, 4)
        coahrs quaternion(s) ``[w, x, y, z]``, sensor→earth, expressed in ``frame``.
    name : str
        A key of :data:`CONVENTIONS` (``"vqf"``, ``"imufusion-nwu"``, ``"ahrs-ned"``,
        ``"matlab-enu"``, ``"scipy"``, ...).
    frame : {"NED", "ENU", "NWU"}, default "NED"
        Earth frame of ``quat``.

    Returns
    -------
    numpy.ndarray
        The peer's array(s), same shape as ``quat``.

    Raises
    ------
    ValueError
        Unknown convention or frame name, wrong shape, non-finite or zero quaternion.

    Examples
    --------
    >>> to_convention([1.0, 0, 0, 0], "vqf")           # NED-aligned sensor, as VQF writes it (ENU)
    array([0.        , 0.70710678, 0.70710678, 0.        ])
    """
    conv = get_convention(name)
    src = check_frame(frame, "frame")
    q, single = _as_quat(quat)
    dst = src if conv.earth_frame is None else conv.earth_frame
    q = quat_mul(frame_quaternion(src, dst), q)
    if not conv.sensor_to_earth:
        q = quat_conj(q)
    if conv.order == "xyzw":
        q = q[:, [1, 2, 3, 0]]
    return _ret(q, single)


def from_convention(quat, name: str, *, frame: str = "NED") -> np.ndarray:
    """Convert a peer library's quaternion into a coahrs quaternion expressed in ``frame``.

    The exact inverse of :func:`to_convention`.

    Parameters
    ----------
    quat : array_like, shape (4,) or (N, 4)
        The peer's quaternion(s), in the peer's component order.
    name : str
        A key of :data:`CONVENTIONS`.
    frame : {"NED", "ENU", "NWU"}, default "NED"
        Earth frame wanted for the coahrs quaternion.

    Returns
    -------
    numpy.ndarray
        coahrs quaternion(s) ``[w, x, y, z]``, sensor→earth, in ``frame``; same shape as ``quat``.

    Examples
    --------
    >>> import vqf                                                     # doctest: +SKIP
    >>> out = vqf.offlineVQF(gyr, acc, mag, Ts)                        # doctest: +SKIP
    >>> q_ned = from_convention(out["quat9D"], "vqf", frame="NED")     # doctest: +SKIP
    """
    conv = get_convention(name)
    dst = check_frame(frame, "frame")
    p, single = _as_stack(quat, 4, "quat")
    if conv.order == "xyzw":
        p = p[:, [3, 0, 1, 2]]
    p, _ = _as_quat(p)
    if not conv.sensor_to_earth:
        p = quat_conj(p)
    src = dst if conv.earth_frame is None else conv.earth_frame
    # conj(q_{dst→src}) rather than q_{src→dst}: the same rotation, but the exact inverse of
    # to_convention including the sign (q_T ⊗ q_T = −1 would otherwise flip it for NED↔ENU).
    q = quat_mul(quat_conj(frame_quaternion(dst, src)), p)
    return _ret(q, single)


def _scale_inputs(name, acc, gyr, mag, inverse: bool):
    conv = get_convention(name)
    out = []
    for label, value, factor in (("acc", acc, conv.acc_factor), ("gyr", gyr, conv.gyr_factor), ("mag", mag, 1.0)):
        if value is None:
            out.append(None)
            continue
        arr, single = _as_stack(value, 3, label)
        arr = arr / factor if inverse else arr * factor
        out.append(_ret(arr, single))
    return tuple(out)


def to_convention_inputs(name: str, *, acc=None, gyr=None, mag=None):
    """Convert coahrs sensor inputs into what a peer library wants.

    coahrs inputs: ``acc`` specific force in m/s² (axis pointing up at rest reads +9.81),
    ``gyr`` in rad/s, ``mag`` in any unit.  The sensor axes are never changed (every peer takes
    readings in the sensor's own axes); only sign and units are.

    Parameters
    ----------
    name : str
        A key of :data:`CONVENTIONS`.
    acc, gyr, mag : array_like, shape (3,) or (N, 3), optional
        Readings to convert; ``None`` passes through.

    Returns
    -------
    tuple
        ``(acc, gyr, mag)`` for the peer; ``mag`` is returned unchanged (the peers normalise it;
        MATLAB wants µT: scale it yourself if your magnetometer is in another unit).

    Examples
    --------
    >>> acc, gyr, _ = to_convention_inputs("imufusion-ned", acc=[0, 0, 9.80665], gyr=[0, 0, np.pi])
    >>> acc, gyr   # g and deg/s
    (array([0., 0., 1.]), array([  0.,   0., 180.]))
    """
    return _scale_inputs(name, acc, gyr, mag, inverse=False)


def from_convention_inputs(name: str, *, acc=None, gyr=None, mag=None):
    """Convert a peer library's sensor inputs into coahrs inputs (the inverse of :func:`to_convention_inputs`)."""
    return _scale_inputs(name, acc, gyr, mag, inverse=True)
