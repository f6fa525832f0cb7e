"""Linear acceleration and dynamic body acceleration (DBA, ODBA, VeDBA).

The outputs biologging and biomechanics users ask for besides the attitude itself
(see ``docs/motion.md`` for the formulas, the references and when to use which):

* :func:`linear_acceleration`: the acceleration of the sensor with gravity removed, using an
  attitude estimate, in earth or sensor coordinates;
* :func:`static_acceleration`: the centred running mean of the accelerometer, the classic
  biologging estimate of the gravitational ("static") component (Wilson et al. 2006);
* :func:`dynamic_body_acceleration`: the dynamic component per sensor axis, by the running-mean
  method or from the attitude estimate;
* :func:`odba` and :func:`vedba`: overall dynamic body acceleration (sum of absolute values,
  Wilson et al. 2006) and its vectorial form (Euclidean norm, Qasem et al. 2012).

Conventions (project-wide, ``docs/conventions.md``): quaternions ``[w, x, y, z]`` rotate sensor
coordinates into earth coordinates, ``v_E = R(q) v_S``; the accelerometer reads *specific force*
in m/s², so at rest the axis pointing up reads ``+g``.  With ``u`` the earth "up" unit vector
(NED ``[0, 0, −1]``, ENU and NWU ``[0, 0, 1]``) a resting accelerometer reads ``R(q)ᵀ g u``.

Everything here is pure NumPy.  Bad arguments raise :class:`ValueError` naming the argument and
its value; missing data (NaN) propagates instead of raising.
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np

from .arguments import positive
from .frames import FRAMES, STANDARD_GRAVITY, frame_matrix
from .quaternion import quat_conj, quat_normalize, quat_rotate, valid_rows

__all__ = [
    "up_vector",
    "linear_acceleration",
    "static_acceleration",
    "dynamic_body_acceleration",
    "odba",
    "vedba",
]

_IN_FRAMES = ("earth", "sensor")
_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


# --------------------------------------------------------------------------------------------
# Argument checking: ValueError naming the argument and its value, never assert.
# --------------------------------------------------------------------------------------------


def _check_frame(frame, argname: str = "frame") -> str:
    if not isinstance(frame, str) or frame.upper() not in FRAMES:
        raise ValueError(f"{argname} must be one of {', '.join(FRAMES)} (case-insensitive), got {argname}={frame!r}")
    return frame.upper()


def _check_in_frame(in_frame) -> str:
    if not isinstance(in_frame, str) or in_frame.lower() not in _IN_FRAMES:
        raise ValueError(f"in_frame must be 'earth' or 'sensor', got in_frame={in_frame!r}")
    return in_frame.lower()


def _as_rows(value, width: int, argname: str) -> Tuple[np.ndarray, bool]:
    """``(width,)`` or ``(N, width)`` real array -> ``((N, width) float array, was_single)``.

    Non-finite values are allowed (they are missing data and propagate); non-numeric input,
    booleans, complex numbers and wrong shapes are not.
    """
    try:
        raw = np.asarray(value)
    except Exception as exc:  # ragged nested lists and the like
        raise ValueError(f"{argname} must be a numeric array of shape ({width},) or (N, {width}), got {argname}={value!r}") from exc
    if raw.dtype.kind not in "iuf":
        raise ValueError(
            f"{argname} must be a real numeric array of shape ({width},) or (N, {width}), "
            f"got {argname} of dtype {raw.dtype}"
        )
    arr = raw.astype(float, copy=False)
    if arr.ndim == 1 and arr.shape[0] == width:
        return arr[None, :], True
    if arr.ndim == 2 and arr.shape[1] == width:
        return arr, False
    raise ValueError(f"{argname} must have shape ({width},) or (N, {width}), got {argname}.shape={arr.shape}")


def _broadcast_rows(q: np.ndarray, a: np.ndarray, q_single: bool, a_single: bool):
    """Pair quaternion and acceleration rows: equal lengths, or one single sample against a stack."""
    if q.shape[0] == a.shape[0]:
        return q, a
    if q_single:
        return np.broadcast_to(q, (a.shape[0], 4)), a
    if a_single:
        return q, np.broadcast_to(a, (q.shape[0], 3))
    raise ValueError(
        f"quat and acc must have the same number of samples (or one of them be a single sample), "
        f"got quat.shape={q.shape} and acc.shape={a.shape}"
    )


def up_vector(frame: str = "NED") -> np.ndarray:
    """Unit vector pointing up (against gravity) in an earth frame.

    Parameters
    ----------
    frame : {"NED", "ENU", "NWU"}, default "NED"
        Earth frame (case-insensitive).

    Returns
    -------
    numpy.ndarray, shape (3,)
        NED ``[0, 0, −1]``; ENU and NWU ``[0, 0, 1]``.  An accelerometer at rest reads
        ``R(q)ᵀ g u`` (specific force, m/s²).
    """
    frame = _check_frame(frame)
    return frame_matrix("NED", frame) @ np.array([0.0, 0.0, -1.0]) + 0.0


# --------------------------------------------------------------------------------------------
# Linear acceleration from an attitude estimate
# --------------------------------------------------------------------------------------------


def linear_acceleration(quat, acc, *, frame: str = "NED", in_frame: str = "earth",
                        gravity_m_s2: float = STANDARD_GRAVITY) -> np.ndarray:
    """Linear (dynamic) acceleration of the sensor: the accelerometer with gravity removed.

    With ``R = R(q)`` (sensor → earth), ``g = gravity_m_s2`` and ``u`` the earth up unit vector
    (:func:`up_vector`), the accelerometer reads specific force ``acc = Rᵀ (a_E + g u)``, so

    * ``in_frame="earth"``:  ``a_E = R acc − g u``  (earth coordinates of ``frame``);
    * ``in_frame="sensor"``: ``a_S = acc − Rᵀ g u``  (the sensor's own axes),

    and ``a_E = R a_S``.  Both are exact for an exact attitude and a noise-free accelerometer;
    an attitude error of δ (rad) adds an error of about ``g·δ`` (0.17 m/s² per degree) in the
    horizontal directions.

    Parameters
    ----------
    quat : array_like, shape (4,) or (N, 4)
        Attitude ``[w, x, y, z]``, sensor → earth, expressed in ``frame`` (e.g. the output of
        :func:`coahrs.estimate`).  Rows are normalised; rows that are not finite or have (near) zero
        norm (below 1e-12, a gap) give NaN output rows.
    acc : array_like, shape (3,) or (N, 3)
        Accelerometer, specific force in m/s² (at rest the up axis reads ``+g``), sensor axes.
        Non-finite values propagate to the rows they are in.
    frame : {"NED", "ENU", "NWU"}, default "NED"
        Earth frame of ``quat`` (and of the earth-frame result).
    in_frame : {"earth", "sensor"}, default "earth"
        Coordinates of the result.
    gravity_m_s2 : float, default 9.80665
        Magnitude of gravity, m/s².  Use the local value if known (9.78 at the equator to 9.83 at
        the poles); a wrong value leaves ``±Δg`` along the vertical.  Pass ``1.0`` if ``acc`` is
        in units of g (the result is then in g too).

    Returns
    -------
    numpy.ndarray, shape (3,) or (N, 3)
        Linear acceleration in m/s² (the unit of ``acc``).  ``(3,)`` when both inputs are single
        samples; a single sample of either broadcasts against a stack of the other.

    Raises
    ------
    ValueError
        Wrong shapes or lengths, non-numeric input, unknown ``frame`` or ``in_frame``,
        ``gravity_m_s2`` not positive and finite.

    Examples
    --------
    >>> linear_acceleration([1.0, 0, 0, 0], [0.0, 0.0, -9.80665])   # NED-aligned, at rest
    array([0., 0., 0.])
    """
    frame = _check_frame(frame)
    in_frame = _check_in_frame(in_frame)
    g = positive("gravity_m_s2", gravity_m_s2)
    q, q_single = _as_rows(quat, 4, "quat")
    a, a_single = _as_rows(acc, 3, "acc")
    q, a = _broadcast_rows(q, a, q_single, a_single)

    with np.errstate(over="ignore"):  # an infinite component is a gap, not a warning
        ok = valid_rows(q)
    q = np.where(ok[:, None], q, _IDENTITY)
    q = quat_normalize(q / np.max(np.abs(q), axis=1, keepdims=True))  # no overflow for huge q
    g_up = g * up_vector(frame)
    if in_frame == "earth":
        out = quat_rotate(q, a) - g_up
    else:
        out = a - quat_rotate(quat_conj(q), np.broadcast_to(g_up, a.shape))
    out[~ok] = np.nan
    return out[0] if (q_single and a_single) else out


# --------------------------------------------------------------------------------------------
# Dynamic body acceleration (biologging)
# --------------------------------------------------------------------------------------------


def _half_window(rate_hz: float, window_s: float) -> int:
    k = int(np.floor(0.5 * window_s * rate_hz + 0.5))
    if k < 1:
        raise ValueError(
            f"window_s must span at least 2 sample periods (window_s * rate_hz >= 1), "
            f"got window_s={window_s!r} at rate_hz={rate_hz!r}"
        )
    return k


def static_acceleration(acc, *, rate_hz: float, window_s: float = 2.0) -> np.ndarray:
    """Static (gravitational) acceleration: centred running mean of each accelerometer axis.

    The classic biologging estimate of the gravity component (Wilson et al. 2006): at sample
    ``i`` the mean of the samples ``i−k … i+k`` with ``k = round(window_s · rate_hz / 2)``, i.e.
    of the ``2k + 1`` samples within ``±window_s / 2`` of it.  The filter is centred (zero phase)
    and reproduces a constant or a straight line exactly; a sinusoid of period ``P`` much shorter
    than the window is attenuated to at most about ``P / (π · window_s)`` of its amplitude.

    **Edges**: within ``window_s / 2`` of either end the window is shrunk to the samples that
    exist, ``max(0, i−k) … min(N−1, i+k)``, so it is no longer centred there (a trend in the
    data biases the first and last ``window_s / 2``).  **Gaps**: non-finite samples are left out
    of the means (per axis); a sample whose whole window is missing gives NaN.

    Parameters
    ----------
    acc : array_like, shape (N, 3)
        Accelerometer, any unit (m/s² or g); the result has the same unit.
    rate_hz : float
        Sampling rate, Hz.
    window_s : float, default 2.0
        Length of the running mean, s.  It should span several periods of the slowest
        movement of interest (stroke, stride, wing beat) and stay shorter than posture
        changes; 2 s is a common choice in the biologging literature.

    Returns
    -------
    numpy.ndarray, shape (N, 3)
        Static acceleration per axis.

    Raises
    ------
    ValueError
        Wrong shape, non-numeric ``acc``; ``rate_hz`` or ``window_s`` not positive and finite;
        a window shorter than two sample periods.
    """
    rate_hz = positive("rate_hz", rate_hz)
    window_s = positive("window_s", window_s)
    a, single = _as_rows(acc, 3, "acc")
    if single:
        raise ValueError(f"acc must have shape (N, 3) for a running mean, got acc.shape={np.shape(acc)}")
    k = _half_window(rate_hz, window_s)
    n = a.shape[0]
    if n == 0:
        return np.empty((0, 3))

    finite = np.isfinite(a)
    # Remove each axis' mean first so that the cumulative sums stay small (round-off).
    with np.errstate(invalid="ignore"):
        counts_axis = finite.sum(axis=0)
        offset = np.where(counts_axis > 0, np.where(finite, a, 0.0).sum(axis=0) / np.maximum(counts_axis, 1), 0.0)
    x = np.where(finite, a - offset, 0.0)
    csum = np.concatenate([np.zeros((1, 3)), np.cumsum(x, axis=0)])
    ccnt = np.concatenate([np.zeros((1, 3)), np.cumsum(finite, axis=0, dtype=float)])
    idx = np.arange(n)
    lo = np.maximum(idx - k, 0)
    hi = np.minimum(idx + k, n - 1) + 1
    total = csum[hi] - csum[lo]
    count = ccnt[hi] - ccnt[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(count > 0, total / np.where(count > 0, count, 1.0), np.nan) + offset
    return out


def dynamic_body_acceleration(acc, *, rate_hz: Optional[float] = None, window_s: float = 2.0,
                              quat=None, frame: str = "NED",
                              gravity_m_s2: float = STANDARD_GRAVITY) -> np.ndarray:
    """Dynamic body acceleration (DBA) per sensor axis.

    Two methods, both giving the acceleration with the gravitational part removed, in the
    sensor's own axes (so :func:`odba` and :func:`vedba` of either are comparable):

    * ``quat=None`` — **running mean** (Wilson et al. 2006): ``DBA = acc − static_acceleration(acc)``.
      Needs no attitude, works in any unit, and is what most of the biologging literature
      reports.  It assumes that the gravitational part changes slowly compared with
      ``window_s`` and that the dynamic part averages to zero over it: posture changes faster
      than the window leak into DBA, and sustained accelerations (a long speed change, a
      centripetal acceleration in a steady turn) are counted as static and removed.
    * ``quat`` given — **from the attitude estimate**: ``DBA = acc − R(q)ᵀ g u``, the sensor-frame
      :func:`linear_acceleration`.  Separates gravity at every sample, so it keeps sustained
      accelerations and fast posture changes do not leak, and it has no edge effects; but it is
      only as good as the attitude: an error of δ rad leaks ``g·δ`` (0.17 m/s² per degree) into
      DBA, and an estimator that trusts the accelerometer during long accelerations tilts
      towards them.  ``acc`` must be specific force in m/s² (or set ``gravity_m_s2`` to match
      its unit).  ``rate_hz`` and ``window_s`` are not used.

    Parameters
    ----------
    acc : array_like, shape (N, 3)
        Accelerometer, specific force, sensor axes (m/s², or any unit for the running mean).
    rate_hz : float, optional
        Sampling rate, Hz; required for the running mean.
    window_s : float, default 2.0
        Running-mean length, s (see :func:`static_acceleration`, including the edge handling).
    quat : array_like, shape (N, 4), optional
        Attitude ``[w, x, y, z]``, sensor → earth in ``frame``; NaN rows give NaN rows.
    frame : {"NED", "ENU", "NWU"}, default "NED"
        Earth frame of ``quat``; not used by the running mean.
    gravity_m_s2 : float, default 9.80665
        Gravity for the attitude method, in the unit of ``acc``.

    Returns
    -------
    numpy.ndarray, shape (N, 3)
        DBA in the unit of ``acc``, sensor axes.

    Raises
    ------
    ValueError
        Bad shapes, lengths or values (named in the message); ``rate_hz`` missing for the
        running mean.

    References
    ----------
    Wilson, R. P. et al. (2006). Moving towards acceleration for estimates of activity-specific
    metabolic rate in free-living animals: the case of the cormorant. *J. Anim. Ecol.* 75,
    1081–1090.  Qasem, L. et al. (2012). Tri-axial dynamic acceleration as a proxy for animal
    energy expenditure; should we be summing values or calculating the vector? *PLoS ONE* 7,
    e31187.
    """
    if quat is None:
        if rate_hz is None:
            raise ValueError("rate_hz is required for the running-mean DBA (quat=None), got rate_hz=None")
        a, single = _as_rows(acc, 3, "acc")
        if single:
            raise ValueError(f"acc must have shape (N, 3), got acc.shape={np.shape(acc)}")
        return a - static_acceleration(a, rate_hz=rate_hz, window_s=window_s)
    frame = _check_frame(frame)
    a, a_single = _as_rows(acc, 3, "acc")
    q, q_single = _as_rows(quat, 4, "quat")
    if a_single:
        raise ValueError(f"acc must have shape (N, 3), got acc.shape={np.shape(acc)}")
    if q_single or q.shape[0] != a.shape[0]:
        raise ValueError(
            f"quat must have shape (N, 4) with N = len(acc) = {a.shape[0]}, got quat.shape={np.shape(quat)}"
        )
    return linear_acceleration(q, a, frame=frame, in_frame="sensor", gravity_m_s2=gravity_m_s2)


def _dba_rows(dba) -> Tuple[np.ndarray, bool]:
    return _as_rows(dba, 3, "dba")


def odba(dba) -> np.ndarray:
    """Overall dynamic body acceleration: ``|DBA_x| + |DBA_y| + |DBA_z|`` (Wilson et al. 2006).

    Parameters
    ----------
    dba : array_like, shape (N, 3) or (3,)
        Dynamic body acceleration per axis (:func:`dynamic_body_acceleration`), any unit.

    Returns
    -------
    numpy.ndarray, shape (N,), or a float for a ``(3,)`` input
        ODBA in the unit of ``dba``; NaN where a row has a NaN.  Not rotation invariant: the
        same movement gives up to √3 times more ODBA along a diagonal of the sensor than along
        an axis, so compare ODBA only between recordings with the same tag placement.

    Raises
    ------
    ValueError
        Wrong shape or non-numeric ``dba``.
    """
    d, single = _dba_rows(dba)
    out = np.abs(d).sum(axis=1)
    return out[0] if single else out


def vedba(dba) -> np.ndarray:
    """Vectorial dynamic body acceleration: ``√(DBA_x² + DBA_y² + DBA_z²)`` (Qasem et al. 2012).

    Parameters
    ----------
    dba : array_like, shape (N, 3) or (3,)
        Dynamic body acceleration per axis, any unit.

    Returns
    -------
    numpy.ndarray, shape (N,), or a float for a ``(3,)`` input
        VeDBA in the unit of ``dba``; NaN where a row has a NaN.  Rotation invariant, and always
        ``odba / √3 <= vedba <= odba``.

    Raises
    ------
    ValueError
        Wrong shape or non-numeric ``dba``.
    """
    d, single = _dba_rows(dba)
    out = np.hypot(np.hypot(d[:, 0], d[:, 1]), d[:, 2])  # no overflow for huge values
    return out[0] if single else out
