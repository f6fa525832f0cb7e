"""The local magnetic inclination (dip): from a recording, from a geomagnetic model, as a reference vector.

The observer's magnetometer reference is the unit earth-frame field direction
``m = [cos θ, 0, sin θ]`` in NED (``[0, cos θ, −sin θ]`` in ENU), with the inclination θ positive
when the field points below the horizontal (northern hemisphere) and zero declination, so that
"north" is *magnetic* north unless the user corrects for declination.  A wrong θ makes the
magnetometer pull on roll and pitch (paper: θ = 60°; BROAD was recorded where θ ≈ 68°), so this
module offers two ways to obtain it:

* :func:`inclination_from_data`: from the sensor's own quasi-static samples (no location needed);
* :func:`geomagnetic_field`: from a location and a date through the IGRF model
  (optional dependency ``ppigrf``: ``pip install ppigrf``).
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .frames import check_frame, frame_matrix

__all__ = [
    "GeomagneticField",
    "inclination_from_data",
    "geomagnetic_field",
    "mag_reference",
]


def _readings(value, argname: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{argname} must be a numeric array of shape (3,) or (N, 3); got {value!r}") from exc
    if arr.ndim == 1 and arr.shape[0] == 3:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] == 0:
        raise ValueError(f"{argname} must have shape (3,) or (N, 3) with N >= 1; got shape {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{argname} must be finite; found {int(np.sum(~np.isfinite(arr)))} non-finite values in {argname}")
    return arr


def inclination_from_data(acc, mag, *, degrees: bool = True, static_tol: float = 0.05,
                          mag_tol: float | None = None) -> float:
    """Estimate the magnetic inclination (dip) from accelerometer and magnetometer readings.

    For each sample, ``θ = asin(−f̂ · ĥ)`` where ``f̂`` and ``ĥ`` are the unit specific-force and
    magnetic-field vectors in the body frame.  At rest ``f̂`` points up, so ``−f̂ · ĥ`` is the
    sine of the field's angle below the horizontal.  The dot product does not depend on the
    sensor's orientation or on the earth frame, so any recording with quasi-static phases will do.

    Robustness: only samples whose accelerometer norm is within ``static_tol`` (relative) of the
    median norm are used (quasi-static samples, where the accelerometer measures gravity only),
    optionally also requiring the magnetometer norm within ``mag_tol`` of its median (rejects
    magnetic disturbances); the result is the median over the samples kept.

    Parameters
    ----------
    acc : array_like, shape (N, 3) or (3,)
        Accelerometer, specific force (an axis pointing up at rest reads +9.81), any unit.
        Data with the opposite (gravity) sign gives the negated dip.
    mag : array_like, shape (N, 3) or (3,)
        Magnetometer in the same body axes, any unit.
    degrees : bool, default True
        Return degrees (True) or radians.
    static_tol : float, default 0.05
        Relative tolerance on the accelerometer norm (0.05 = within 5 % of the median norm).
    mag_tol : float, optional
        Relative tolerance on the magnetometer norm; ``None`` (default) disables this check.

    Returns
    -------
    float
        The inclination, positive when the field points below the horizontal.

    Raises
    ------
    ValueError
        Malformed shapes, different lengths, non-finite values, non-positive tolerances, or no
        usable sample (all zero-norm or all rejected as non-static).

    Examples
    --------
    >>> round(inclination_from_data([0, 0, 9.81], [0.5, 0.0, -0.866]), 1)   # flat, z up
    60.0
    """
    f = _readings(acc, "acc")
    h = _readings(mag, "mag")
    if f.shape[0] != h.shape[0]:
        raise ValueError(f"acc and mag must have the same number of samples; got {f.shape[0]} and {h.shape[0]}")
    for label, tol in (("static_tol", static_tol), ("mag_tol", mag_tol)):
        if tol is not None and not (np.isfinite(tol) and tol > 0):
            raise ValueError(f"{label} must be a positive finite number; got {tol!r}")
    fn = np.linalg.norm(f, axis=1)
    hn = np.linalg.norm(h, axis=1)
    ok = (fn > 0) & (hn > 0)
    if not np.any(ok):
        raise ValueError("no usable samples: every sample has a zero accelerometer or magnetometer norm")
    f_med = np.median(fn[ok])
    ok &= np.abs(fn - f_med) <= static_tol * f_med
    if mag_tol is not None:
        h_med = np.median(hn[ok]) if np.any(ok) else 0.0
        ok &= np.abs(hn - h_med) <= mag_tol * h_med
    if not np.any(ok):
        raise ValueError("no usable samples: no quasi-static sample within the given tolerances")
    s = -np.sum(f[ok] * h[ok], axis=1) / (fn[ok] * hn[ok])
    dip = float(np.median(np.arcsin(np.clip(s, -1.0, 1.0))))
    return float(np.degrees(dip)) if degrees else dip


@dataclass(frozen=True)
class GeomagneticField:
    """Geomagnetic field at a place and date (IGRF).

    Attributes
    ----------
    inclination_deg : float
        Dip, positive when the field points below the horizontal.
    declination_deg : float
        Angle from true (geographic) north to magnetic north, positive towards east.
    total_nT : float
        Field intensity in nT.
    north_nT, east_nT, down_nT : float
        Geodetic components in nT (NED).
    """

    inclination_deg: float
    declination_deg: float
    total_nT: float
    north_nT: float
    east_nT: float
    down_nT: float


def _to_datetime(date) -> _dt.datetime:
    if isinstance(date, str):
        try:
            d = _dt.datetime.fromisoformat(date.strip())
        except ValueError as exc:
            raise ValueError(f"date must be a datetime, a date or an ISO 8601 string; got {date!r}") from exc
    elif isinstance(date, _dt.datetime):
        d = date
    elif isinstance(date, _dt.date):
        d = _dt.datetime(date.year, date.month, date.day)
    else:
        raise ValueError(f"date must be a datetime, a date or an ISO 8601 string; got {date!r}")
    if d.tzinfo is not None:
        d = d.astimezone(_dt.timezone.utc).replace(tzinfo=None)
    return d


def _number(value, argname: str, lo: float, hi: float) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{argname} must be a number; got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{argname} must be a number; got {value!r}") from exc
    if not (np.isfinite(x) and lo <= x <= hi):
        raise ValueError(f"{argname} must be within [{lo:g}, {hi:g}]; got {value!r}")
    return x


def _import_ppigrf():
    try:
        import ppigrf  # noqa: F401
    except ImportError as exc:  # pragma: no cover - exercised only without ppigrf
        raise ImportError(
            "geomagnetic_field needs the optional package 'ppigrf' (pure-Python IGRF): pip install ppigrf"
        ) from exc
    return ppigrf


@lru_cache(maxsize=1)
def _model_range():
    """First and last epoch of ppigrf's default coefficient file (it extrapolates or returns NaN outside)."""
    _import_ppigrf()
    from ppigrf import ppigrf as _impl

    g, _ = _impl.read_shc()
    return g.index[0].to_pydatetime(), g.index[-1].to_pydatetime()


def geomagnetic_field(latitude_deg, longitude_deg, date, *, altitude_km: float = 0.0) -> GeomagneticField:
    """Inclination, declination and intensity of the geomagnetic field from the IGRF model.

    Uses ``ppigrf`` (optional dependency, MIT licence, the latest IGRF coefficients it ships).

    Parameters
    ----------
    latitude_deg : float
        Geodetic latitude in degrees, [-90, 90].
    longitude_deg : float
        Longitude in degrees east, [-180, 360].
    date : datetime.datetime, datetime.date or str
        Date of the recording; strings in ISO 8601 (``"2019-06-01"``, ``"2019-06-01T12:00"``).
        Must lie within the model's epochs (IGRF-14: 1900-01-01 … 2030-01-01).
    altitude_km : float, default 0.0
        Height above the WGS-84 ellipsoid in km, [-10, 1000].

    Returns
    -------
    GeomagneticField
        ``inclination_deg`` (for :func:`mag_reference` or the observer), ``declination_deg``
        (add it to a magnetic-north heading to get a true-north heading), ``total_nT`` and the
        NED components.

    Raises
    ------
    ImportError
        ``ppigrf`` is not installed (the message gives the pip command).
    ValueError
        Latitude, longitude, altitude or date out of range or malformed.

    Examples
    --------
    >>> f = geomagnetic_field(52.52, 13.40, "2019-01-01")     # Berlin       # doctest: +SKIP
    >>> round(f.inclination_deg, 1), round(f.declination_deg, 1)          # doctest: +SKIP
    (67.9, 4.1)
    """
    lat = _number(latitude_deg, "latitude_deg", -90.0, 90.0)
    lon = _number(longitude_deg, "longitude_deg", -180.0, 360.0)
    alt = _number(altitude_km, "altitude_km", -10.0, 1000.0)
    when = _to_datetime(date)
    ppigrf = _import_ppigrf()
    first, last = _model_range()
    if not (first <= when <= last):
        raise ValueError(f"date must lie within the IGRF model's epochs {first.date()} … {last.date()}; got {date!r}")
    be, bn, bu = (float(np.ravel(c)[0]) for c in ppigrf.igrf(lon, lat, alt, when))
    horizontal = np.hypot(bn, be)
    down = -bu
    return GeomagneticField(
        inclination_deg=float(np.degrees(np.arctan2(down, horizontal))),
        declination_deg=float(np.degrees(np.arctan2(be, bn))),
        total_nT=float(np.hypot(horizontal, down)),
        north_nT=bn,
        east_nT=be,
        down_nT=down,
    )


def mag_reference(inclination_deg, *, frame: str = "NED") -> np.ndarray:
    """Unit earth-frame magnetic reference for a given inclination (zero declination).

    NED: ``[cos θ, 0, sin θ]``; ENU: ``[0, cos θ, −sin θ]``; NWU: ``[cos θ, 0, −sin θ]``.

    Parameters
    ----------
    inclination_deg : float or array_like, shape (N,)
        Dip in degrees, [-90, 90], positive when the field points below the horizontal.
    frame : {"NED", "ENU", "NWU"}, default "NED"
        Earth frame of the result.

    Returns
    -------
    numpy.ndarray
        Shape ``(3,)`` for a scalar inclination, ``(N, 3)`` for an array.

    Examples
    --------
    >>> mag_reference(60.0).round(4)
    array([0.5  , 0.   , 0.866])
    >>> mag_reference(60.0, frame="ENU").round(4)
    array([ 0.   ,  0.5  , -0.866])
    """
    fr = check_frame(frame, "frame")
    try:
        th = np.asarray(inclination_deg, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"inclination_deg must be a number or a 1-D array; got {inclination_deg!r}") from exc
    if th.ndim > 1 or th.size == 0 or isinstance(inclination_deg, bool):
        raise ValueError(f"inclination_deg must be a number or a non-empty 1-D array; got {inclination_deg!r}")
    if not np.all(np.isfinite(th)) or np.any(np.abs(th) > 90.0):
        raise ValueError(f"inclination_deg must be finite and within [-90, 90]; got {inclination_deg!r}")
    r = np.radians(th)
    m_ned = np.stack([np.cos(r), np.zeros_like(r), np.sin(r)], axis=-1)
    return (m_ned @ frame_matrix("NED", fr).T) + 0.0
