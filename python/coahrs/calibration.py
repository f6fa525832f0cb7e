"""Magnetometer hard- and soft-iron calibration: an ellipsoid fit to the raw field.

Model
-----
A magnetometer rotated in a homogeneous field of norm ``B`` would read points of a sphere of
radius ``B``.  Iron and magnets that move with the sensor distort that sphere into an ellipsoid:

``raw = D h + o``

with ``h`` the true field in sensor axes (``|h| = B``), ``o`` the *hard-iron* offset (permanent
magnets, magnetised parts: a constant field added in sensor axes) and ``D`` the *soft-iron*
matrix (induced magnetisation, axis gains and cross-axis coupling).  The calibration undoes it:

``calibrated = matrix @ (raw - offset)``,  ``|calibrated| = radius``

where ``offset`` is the ellipsoid's centre and ``matrix`` the symmetric positive definite square
root of the ellipsoid's shape matrix, scaled so that the calibrated field lies on a sphere of
radius ``radius``.  Only the symmetric part of ``D`` can be found from the readings alone (a
rotation of the sensor axes leaves every norm unchanged), so for a symmetric ``D`` the result is
``matrix = (radius / B) · D⁻¹`` exactly, and for a general ``D`` the calibrated axes are the
sensor axes turned by the rotation part of ``D``, which a mounting rotation absorbs.

Fit
---
:func:`fit_mag_calibration` fits the quadric ``xᵀAx + bᵀx + c = 0`` to the samples by linear
least squares of the algebraic distance, with the normalisation ``trace(A) = 3``, which does not
change under rotations and translations of the data (so the fit does not depend on the sensor
axes or on how large the offset is).  When the result is not an ellipsoid (poor coverage and
noise can give a hyperboloid), the ellipsoid-specific fit of Li & Griffiths (2004) is used
instead: the same algebraic distance under the constraint ``4J − I² = 1``, which always gives an
ellipsoid.  Either way the result is checked to be a real ellipsoid.

Quality figures (attributes of :class:`MagCalibration`)
------------------------------------------------------
* norm deviation ``|calibrated| / radius − 1`` (RMS and largest, percent) after calibration, and
  ``|raw| / mean|raw| − 1`` before (the raw readings have no radius: their mean norm, the best
  constant, stands in);
* orientation coverage: the fraction of 48 equal-area direction bins of the calibrated field
  (6 bands of equal height in z, i.e. equal area on the sphere, times 8 sectors of azimuth)
  that hold at least one sample.  The fit is reliable only where the readings cover the
  ellipsoid; under 50 % a :class:`CalibrationWarning` says so;
* the condition number of ``matrix`` (largest over smallest semi-axis of the ellipsoid).

A :class:`CalibrationWarning` is also given for a condition number over 3 and for an RMS norm
deviation after calibration over 5 %: either means that the fit should not be trusted, whatever
the coverage figure says (a fit that went wrong can spread the calibrated directions over the
whole sphere).

Reference: Q. Li, J. G. Griffiths, "Least squares ellipsoid specific fitting", Geometric
Modeling and Processing 2004, pp. 335-340, doi:10.1109/GMAP.2004.1290055.
"""

from __future__ import annotations

import json
import math
import os
import re
import warnings
from dataclasses import dataclass
from typing import Mapping, Optional

import numpy as np

from .files import AtomicPath, json_safe

__all__ = [
    "MagCalibration",
    "CalibrationError",
    "CalibrationWarning",
    "fit_mag_calibration",
    "load_mag_calibration",
    "as_calibration",
    "FORMAT",
    "VERSION",
    "MIN_SAMPLES",
    "COVERAGE_BINS",
    "COVERAGE_WARN",
    "CONDITION_WARN",
    "RESIDUAL_WARN_PCT",
]

#: Value of the ``format`` key of a calibration file.
FORMAT = "coahrs-mag-calibration"
#: Version of the file layout written by :meth:`MagCalibration.save` (files up to it are read).
VERSION = 1
#: Fewest finite samples :func:`fit_mag_calibration` accepts: the quadric has 9 unknowns, and
#: far fewer samples than this cannot show whether they cover the ellipsoid.
MIN_SAMPLES = 50
#: Direction bins of the coverage figure: (bands of equal height in z, sectors of azimuth).
#: Equal heights in z cut the sphere into equal areas (Archimedes), so every bin is 4π/48 sr.
COVERAGE_BINS = (6, 8)
#: Coverage (fraction of bins) under which the fit is flagged as unreliable.
COVERAGE_WARN = 0.5
#: Condition number of the soft-iron matrix above which the fit is flagged: a magnetometer's
#: soft iron rarely stretches one axis by more than a few tens of percent against another, so a
#: strongly elongated ellipsoid usually means the fit follows poor coverage or a disturbance.
CONDITION_WARN = 3.0
#: RMS norm deviation after calibration (percent) above which the fit is flagged.  A calibrated
#: magnetometer in a steady field keeps its norm within its noise (1-2 % RMS for MEMS sensors);
#: more means the field changed during the recording (iron nearby, a magnet that moved), or the
#: samples do not determine the ellipsoid (a sensor at rest: the fit then follows the noise).
RESIDUAL_WARN_PCT = 5.0

# Relative size of the smallest singular value of the (normalised) design matrix under which
# the samples do not determine a quadric: they lie on a plane, a line, or a few points.
_RANK_TOL = 1e-9
# Relative tolerance of the symmetry check of a loaded matrix (written matrices are symmetric
# to the last bit; a hand-made one may be rounded).
_SYM_TOL = 1e-9


class CalibrationError(ValueError):
    """A calibration file (or dict) that cannot be used.

    The message is ``"{path}: {problem}"``, e.g. ``cal.json: matrix is not positive definite``.

    Parameters
    ----------
    path : str or os.PathLike
        The file, or a name for the value (``"mag_calibration"`` for a dict).
    problem : str
        What is wrong.
    """

    def __init__(self, path, problem):
        self.path, self.problem = str(path), str(problem)
        super().__init__(f"{self.path}: {self.problem}")

    def __reduce__(self):
        return (type(self), (self.path, self.problem))


class CalibrationWarning(UserWarning):
    """A calibration that was computed but should not be trusted (poor coverage, odd shape)."""


# ---------------------------------------------------------------------------------------------
# The calibration
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class MagCalibration:
    """Hard- and soft-iron calibration of a magnetometer: ``calibrated = matrix @ (raw - offset)``.

    Attributes
    ----------
    offset : numpy.ndarray, shape (3,)
        Hard-iron offset, in the unit of the raw readings (the fitted ellipsoid's centre).
    matrix : numpy.ndarray, shape (3, 3)
        Soft-iron matrix, symmetric positive definite; maps the raw unit to the calibrated unit
        (the same unit when ``radius`` is the default geometric-mean radius).
    radius : float
        Norm of the calibrated field (the ``field_norm`` of the fit, or the geometric mean of
        the ellipsoid's semi-axes, in the raw unit).
    unit : str
        Unit of the raw readings, for information ("" where unknown).
    samples : int or None
        Samples the fit used (finite rows).  The quality figures below are None for a
        calibration that was built by hand rather than fitted.
    rms_before_pct, max_before_pct : float or None
        RMS and largest ``|raw| / mean|raw| − 1`` over the samples, percent.
    rms_after_pct, max_after_pct : float or None
        RMS and largest ``|calibrated| / radius − 1`` over the samples, percent.
    coverage : float or None
        Fraction (0 to 1) of the :data:`COVERAGE_BINS` equal-area direction bins of the
        calibrated field that hold samples.
    coverage_bins : int or None
        Number of direction bins (48).
    method : str or None
        "least-squares" (general quadric, trace(A) = 3) or "li-griffiths" (ellipsoid-specific).
    """

    offset: np.ndarray
    matrix: np.ndarray
    radius: float
    unit: str = ""
    samples: Optional[int] = None
    rms_before_pct: Optional[float] = None
    max_before_pct: Optional[float] = None
    rms_after_pct: Optional[float] = None
    max_after_pct: Optional[float] = None
    coverage: Optional[float] = None
    coverage_bins: Optional[int] = None
    method: Optional[str] = None

    def __post_init__(self):
        offset, matrix, radius = _check_parts(self.offset, self.matrix, self.radius, _raise_value)
        # Read-only copies: a calibration is a value, shared between chunks and observers.
        offset.setflags(write=False)
        matrix.setflags(write=False)
        object.__setattr__(self, "offset", offset)
        object.__setattr__(self, "matrix", matrix)
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "unit", str(self.unit or ""))

    @property
    def condition(self) -> float:
        """Condition number of :attr:`matrix` (largest / smallest eigenvalue, ≥ 1)."""
        ev = np.linalg.eigvalsh(self.matrix)
        return float(ev[-1] / ev[0])

    def apply(self, mag) -> np.ndarray:
        """Calibrate magnetometer readings.

        Parameters
        ----------
        mag : array_like, shape (N, 3) or (3,)
            Raw readings in the unit of the fit; NaN rows stay NaN.

        Returns
        -------
        numpy.ndarray, shape (N, 3) or (3,)
            ``matrix @ (mag - offset)`` per row, float64, in the calibrated unit.
        """
        try:
            m = np.asarray(mag, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"mag must be a numeric array of shape (N, 3) or (3,); "
                             f"got {type(mag).__name__}") from None
        if m.shape[-1:] != (3,) or m.ndim not in (1, 2):
            raise ValueError(f"mag must have shape (N, 3) or (3,); got shape {m.shape}")
        return (m - self.offset) @ self.matrix.T

    def as_dict(self) -> dict:
        """The calibration as plain JSON types (the content of the file :meth:`save` writes).

        Returns
        -------
        dict
            ``format``, ``version``, ``offset`` (3 numbers), ``matrix`` (3 rows of 3), ``radius``,
            ``unit``, and ``quality``: ``samples``, ``rms_before_pct``, ``max_before_pct``,
            ``rms_after_pct``, ``max_after_pct``, ``coverage``, ``coverage_bins``,
            ``condition``, ``method`` (None where unknown).
        """
        return {
            "format": FORMAT,
            "version": VERSION,
            "offset": [float(v) for v in self.offset],
            "matrix": [[float(v) for v in row] for row in self.matrix],
            "radius": float(self.radius),
            "unit": self.unit,
            "quality": {
                "samples": self.samples,
                "rms_before_pct": self.rms_before_pct,
                "max_before_pct": self.max_before_pct,
                "rms_after_pct": self.rms_after_pct,
                "max_after_pct": self.max_after_pct,
                "coverage": self.coverage,
                "coverage_bins": self.coverage_bins,
                "condition": self.condition,
                "method": self.method,
            },
        }

    def save(self, path) -> None:
        """Write the calibration as JSON (:meth:`as_dict`), atomically.

        The text goes to a temporary file in the target's folder, renamed into place, so the
        target is either the complete new file or untouched.  Floats are written with Python's
        shortest round-trip representation: :func:`load_mag_calibration` gives back the same
        bits.

        Parameters
        ----------
        path : str or os.PathLike
            Target file (conventionally ``.json``).
        """
        data = json_safe(self.as_dict())
        plain = json.dumps(data, indent=2, allow_nan=False)
        # One line per vector and per matrix row, for a file a person can read (kept only where
        # it reads back the same: a unit string holding "[1,2]" must not be touched).
        text = _NUMBER_LIST.sub(lambda m: "[" + ", ".join(v.strip() for v in m.group(1).split(",")) + "]", plain)
        if json.loads(text) != data:
            text = plain
        text += "\n"
        with AtomicPath(path) as tmp:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())

    def report(self) -> str:
        """The calibration and its quality figures as a few lines of text."""
        unit = f" {self.unit}" if self.unit else ""
        head = "magnetometer calibration"
        if self.samples is not None:
            head += f" (ellipsoid fit, {self.method or 'least squares'}, {self.samples} samples)"
        rows = [head + ":"]
        rows.append("  hard-iron offset  [" + ", ".join(f"{v:.6g}" for v in self.offset) + f"]{unit}")
        for i, row in enumerate(self.matrix):
            label = "  soft-iron matrix  " if i == 0 else " " * 20
            rows.append(label + "[" + ", ".join(f"{v:9.6f}" for v in row) + "]")
        rows.append(f"  condition number  {self.condition:.4g}")
        rows.append(f"  sphere radius     {self.radius:.6g}{unit}")
        if self.rms_after_pct is not None:
            rows.append(f"  norm deviation    before: RMS {self.rms_before_pct:.3g} %, max {self.max_before_pct:.3g} %;"
                        f"  after: RMS {self.rms_after_pct:.3g} %, max {self.max_after_pct:.3g} %")
        if self.coverage is not None:
            hit = int(round(self.coverage * self.coverage_bins))
            rows.append(f"  coverage          {hit} of {self.coverage_bins} direction bins "
                        f"({100.0 * self.coverage:.0f} %)")
        rows.extend(f"  unreliable: {p}" for p in _problems(self))
        return "\n".join(rows)

    def __repr__(self) -> str:
        return (f"MagCalibration(offset={self.offset.tolist()}, radius={self.radius!r}, "
                f"condition={self.condition:.4g}, samples={self.samples})")


_NUMBER_LIST = re.compile(r"\[\s*([-+0-9.eE,\s]+?)\s*\]")


def _raise_value(problem):
    raise ValueError(problem)


def _check_parts(offset, matrix, radius, fail):
    """``(offset, matrix, radius)`` as float64 copies, or ``fail(problem)`` for a bad one."""
    try:
        o = np.array(offset, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        return fail("offset must be 3 numbers")
    if o.shape != (3,):
        return fail(f"offset must be 3 numbers; got shape {o.shape}")
    if not np.all(np.isfinite(o)):
        return fail("offset must be finite")
    try:
        m = np.array(matrix, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        return fail("matrix must be 3 rows of 3 numbers")
    if m.shape != (3, 3):
        return fail(f"matrix must be 3 rows of 3 numbers; got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        return fail("matrix must be finite")
    scale = float(np.max(np.abs(m)))
    if scale == 0.0 or np.max(np.abs(m - m.T)) > _SYM_TOL * scale:
        return fail("matrix is not symmetric" if scale else "matrix is zero")
    with np.errstate(over="ignore", invalid="ignore"):
        m = 0.5 * (m + m.T)          # exactly symmetric, so that eigvalsh sees the matrix as given
    if not np.all(np.isfinite(m)):
        return fail("matrix entries are too large (they overflow)")
    try:
        ev = np.linalg.eigvalsh(m)
    except np.linalg.LinAlgError:
        return fail("matrix has no eigenvalues that can be computed (too large?)")
    if not ev[0] > 0.0:
        return fail(f"matrix is not positive definite (eigenvalues {', '.join(f'{v:.6g}' for v in ev)})")
    try:
        r = float(radius)
    except (TypeError, ValueError, OverflowError):
        return fail(f"radius must be a positive number; got {str(radius)[:40]}")
    if not (math.isfinite(r) and r > 0.0):
        return fail(f"radius must be a positive number; got {radius!r}")
    return o, m, r


# ---------------------------------------------------------------------------------------------
# The fit
# ---------------------------------------------------------------------------------------------


def _ellipsoid_of_quadric(A, b, c):
    """Centre and shape ``(o, M)`` of ``xᵀAx + bᵀx + c = 0`` as ``(x−o)ᵀM(x−o) = 1``, or None
    when the quadric is not a real ellipsoid."""
    A = 0.5 * (A + A.T)
    try:
        o = -0.5 * np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        return None
    k = float(o @ A @ o - c)
    if not (math.isfinite(k) and k != 0.0):
        return None
    M = A / k                          # the sign of the quadric's coefficients is arbitrary
    ev = np.linalg.eigvalsh(M)
    if not (np.all(np.isfinite(ev)) and ev[0] > 0.0):
        return None                    # hyperboloid, cone, cylinder or imaginary ellipsoid
    return o, M


def _fit_trace(u):
    """General quadric with trace(A) = 3: ``|u|² + a1(x²−z²) + a2(y²−z²) + 2a3xy + 2a4xz + 2a5yz
    + bᵀu + c = 0`` by linear least squares.  Returns ``((A, b, c), rank_ok)``."""
    x, y, z = u.T
    D = np.column_stack([x * x - z * z, y * y - z * z, 2 * x * y, 2 * x * z, 2 * y * z,
                         x, y, z, np.ones_like(x)])
    rhs = -(x * x + y * y + z * z)
    sol, _, _, sv = np.linalg.lstsq(D, rhs, rcond=None)
    rank_ok = sv.size == 9 and sv[-1] > _RANK_TOL * sv[0]
    a1, a2, a3, a4, a5 = sol[:5]
    A = np.array([[1 + a1, a3, a4], [a3, 1 + a2, a5], [a4, a5, 1 - a1 - a2]])
    return (A, sol[5:8], float(sol[8])), rank_ok


def _fit_li_griffiths(u):
    """Ellipsoid-specific algebraic fit (Li & Griffiths 2004, k = 4), or None."""
    x, y, z = u.T
    D = np.column_stack([x * x, y * y, z * z, 2 * y * z, 2 * x * z, 2 * x * y,
                         2 * x, 2 * y, 2 * z, np.ones_like(x)])
    S = D.T @ D
    S11, S12, S22 = S[:6, :6], S[:6, 6:], S[6:, 6:]
    C = np.zeros((6, 6))
    C[:3, :3] = [[-1, 1, 1], [1, -1, 1], [1, 1, -1]]        # k/2 − 1 = 1 off the diagonal
    C[3:, 3:] = -4.0 * np.eye(3)                              # −k
    try:
        T = -np.linalg.solve(S22, S12.T)
        ev, vec = np.linalg.eig(np.linalg.solve(C, S11 + S12 @ T))
    except np.linalg.LinAlgError:
        return None
    # Li & Griffiths show that exactly one eigenvalue is positive; its eigenvector is the fit.
    real = np.isfinite(ev) & (np.abs(ev.imag) <= 1e-9 * max(1.0, float(np.max(np.abs(ev)))))
    if not np.any(real & (ev.real > 0)):
        return None
    i = int(np.argmax(np.where(real, ev.real, -np.inf)))
    v1 = vec[:, i].real
    v2 = T @ v1
    a, b_, c_, f, g, h = v1
    A = np.array([[a, h, g], [h, b_, f], [g, f, c_]])
    return A, 2.0 * v2[:3], float(v2[3])


def _coverage(directions):
    """Fraction of the :data:`COVERAGE_BINS` equal-area bins hit by the unit ``directions``."""
    nb, ns = COVERAGE_BINS
    band = np.clip(np.floor((directions[:, 2] + 1.0) * 0.5 * nb), 0, nb - 1).astype(int)
    phi = np.arctan2(directions[:, 1], directions[:, 0])
    sector = np.clip(np.floor((phi + np.pi) / (2.0 * np.pi) * ns), 0, ns - 1).astype(int)
    return np.unique(band * ns + sector).size / float(nb * ns)


def _problems(cal: MagCalibration) -> list:
    """Why the fit ``cal`` should not be trusted (empty for a good fit, or without figures)."""
    out = []
    if cal.coverage is not None and cal.coverage < COVERAGE_WARN:
        out.append(f"the samples cover only {100.0 * cal.coverage:.0f} % of the field directions "
                   f"({int(round(cal.coverage * cal.coverage_bins))} of {cal.coverage_bins} bins); the fit "
                   f"is unreliable: rotate the sensor through all orientations")
    cond = cal.condition
    if cond > CONDITION_WARN:
        out.append(f"the soft-iron matrix is strongly anisotropic (condition number {cond:.3g} > "
                   f"{CONDITION_WARN:g}); check the coverage and that the field was steady")
    if cal.rms_after_pct is not None and cal.rms_after_pct > RESIDUAL_WARN_PCT:
        before = "" if cal.rms_before_pct is None else f"; {cal.rms_before_pct:.3g} % before"
        out.append(f"the calibrated field norm still varies by {cal.rms_after_pct:.3g} % RMS "
                   f"(> {RESIDUAL_WARN_PCT:g} %{before}): the field was not steady during the recording, "
                   f"or the samples do not determine the ellipsoid")
    return out


def fit_mag_calibration(mag, *, field_norm=None, unit="") -> MagCalibration:
    """Fit a hard- and soft-iron calibration to magnetometer readings (ellipsoid fit).

    Parameters
    ----------
    mag : array_like, shape (N, 3)
        Raw readings (any unit) taken over as many orientations as possible, in a field that
        does not change (away from iron that does not move with the sensor).  Rows with a NaN
        or infinity are left out.
    field_norm : float, optional
        Norm of the calibrated field, e.g. the local field in µT from a geomagnetic model, or 1
        for unit vectors.  Default: the geometric mean of the fitted ellipsoid's semi-axes, in
        the unit of ``mag`` (the soft-iron matrix then has determinant 1: it changes the shape,
        not the size).
    unit : str, optional
        Unit of ``mag``, kept in the result for information.

    Returns
    -------
    MagCalibration
        ``offset`` (3,), ``matrix`` (3, 3) SPD and the quality figures; see the module notes.

    Raises
    ------
    ValueError
        Naming ``mag`` or ``field_norm``: a shape other than (N, 3), fewer than
        :data:`MIN_SAMPLES` finite rows (or none), samples that do not determine an ellipsoid
        (all on a plane or a line: a degenerate fit), or a fit that is not a real ellipsoid.

    Warns
    -----
    CalibrationWarning
        Coverage under :data:`COVERAGE_WARN` (50 %) of the direction bins, a condition number
        of the matrix over :data:`CONDITION_WARN` (3), or an RMS norm deviation after
        calibration over :data:`RESIDUAL_WARN_PCT` (5 %): the fit is then unreliable.

    Examples
    --------
    >>> cal = fit_mag_calibration(rec.mag, unit=rec.units["mag"])     # doctest: +SKIP
    >>> print(cal.report()); cal.save("cal.json")                      # doctest: +SKIP
    >>> quat = coahrs.estimate(rec.gyr, rec.acc, cal.apply(rec.mag), rate_hz=rec.rate_hz)  # doctest: +SKIP
    """
    try:
        m = np.asarray(mag, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"mag must be a numeric array of shape (N, 3); got {type(mag).__name__}") from None
    if m.ndim != 2 or m.shape[1] != 3:
        raise ValueError(f"mag must have shape (N, 3); got shape {m.shape}")
    if field_norm is not None:
        try:
            fn = float(field_norm)
        except (TypeError, ValueError):
            raise ValueError(f"field_norm must be a positive number or None; got {field_norm!r}") from None
        if not (math.isfinite(fn) and fn > 0.0):
            raise ValueError(f"field_norm must be a positive number or None; got {field_norm!r}")
    finite = np.all(np.isfinite(m), axis=1)
    n = int(np.count_nonzero(finite))
    if n == 0:
        raise ValueError(f"mag has no finite rows (all {m.shape[0]} rows hold NaN or infinity)")
    if n < MIN_SAMPLES:
        raise ValueError(f"mag has {n} finite rows; the fit needs at least {MIN_SAMPLES}")
    x = m[finite]

    # Centre and scale the data before forming the design matrix: the monomials then are of
    # order 1, which keeps the least-squares problem well conditioned whatever the unit and the
    # offset (a field of 50 µT with a 200 µT offset would otherwise span ten orders of magnitude).
    mu = x.mean(axis=0)
    s = float(np.sqrt(np.mean(np.sum((x - mu) ** 2, axis=1))))
    if not (math.isfinite(s) and s > 0.0):
        raise ValueError("mag: all finite rows are the same reading (degenerate fit)")
    u = (x - mu) / s

    quadric, rank_ok = _fit_trace(u)
    if not rank_ok:
        raise ValueError("mag: the samples do not determine an ellipsoid (they lie on a plane, a "
                         "line or a few points: degenerate fit); rotate the sensor in all directions")
    method = "least-squares"
    ell = _ellipsoid_of_quadric(*quadric)
    if ell is None:
        q2 = _fit_li_griffiths(u)
        ell = None if q2 is None else _ellipsoid_of_quadric(*q2)
        method = "li-griffiths"
    if ell is None:
        raise ValueError("mag: the fit is not a real ellipsoid (degenerate fit); the samples must "
                         "cover many orientations in a steady field")
    o_u, M_u = ell
    offset = mu + s * o_u
    ev, V = np.linalg.eigh(M_u / (s * s))                  # back to the raw unit
    semi_axes = 1.0 / np.sqrt(ev)
    radius = float(np.exp(np.mean(np.log(semi_axes))))    # geometric mean: the volume's radius
    if field_norm is not None:
        radius = fn
    matrix = (V * (radius * np.sqrt(ev))) @ V.T            # radius · M^½: the ellipsoid → the sphere
    matrix = 0.5 * (matrix + matrix.T)
    if not (np.all(np.isfinite(offset)) and np.all(np.isfinite(matrix)) and math.isfinite(radius)):
        raise ValueError("mag: the fit is not finite (degenerate fit)")

    cal = (x - offset) @ matrix.T
    cal_norm = np.linalg.norm(cal, axis=1)
    after = cal_norm / radius - 1.0
    raw_norm = np.linalg.norm(x, axis=1)
    before = raw_norm / raw_norm.mean() - 1.0
    with np.errstate(invalid="ignore", divide="ignore"):
        directions = cal / cal_norm[:, None]
    coverage = _coverage(directions[np.all(np.isfinite(directions), axis=1)])
    result = MagCalibration(
        offset=offset, matrix=matrix, radius=radius, unit=unit, samples=n,
        rms_before_pct=float(100.0 * np.sqrt(np.mean(before ** 2))),
        max_before_pct=float(100.0 * np.max(np.abs(before))),
        rms_after_pct=float(100.0 * np.sqrt(np.mean(after ** 2))),
        max_after_pct=float(100.0 * np.max(np.abs(after))),
        coverage=float(coverage), coverage_bins=int(COVERAGE_BINS[0] * COVERAGE_BINS[1]), method=method)
    for problem in _problems(result):
        warnings.warn(f"magnetometer calibration: {problem}", CalibrationWarning, stacklevel=2)
    return result


# ---------------------------------------------------------------------------------------------
# Files and other forms
# ---------------------------------------------------------------------------------------------

_QUALITY_INT = ("samples", "coverage_bins")
_QUALITY_FLOAT = ("rms_before_pct", "max_before_pct", "rms_after_pct", "max_after_pct", "coverage")


def _from_mapping(data, where, *, strict: bool) -> MagCalibration:
    """A MagCalibration from the JSON object ``data``; problems raise ``CalibrationError(where, ...)``.

    ``strict`` (files) requires the ``format`` and ``version`` keys; a dict given in Python may
    leave them out.
    """
    def fail(problem):
        raise CalibrationError(where, problem)

    if not isinstance(data, Mapping):
        fail(f"a calibration is a JSON object {{\"format\": ..., \"offset\": ..., \"matrix\": ...}}; "
             f"got a {type(data).__name__}")
    if strict or "format" in data:
        if "format" not in data:
            fail(f"missing key 'format' (expected \"{FORMAT}\")")
        if data["format"] != FORMAT:
            fail(f"format is {data['format']!r}, not {FORMAT!r}: not a magnetometer calibration")
    if strict or "version" in data:
        if "version" not in data:
            fail("missing key 'version'")
        v = data["version"]
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            fail(f"version must be a positive integer; got {v!r}")
        if v > VERSION:
            fail(f"version {v} is newer than this coahrs reads (up to {VERSION}); upgrade coahrs")
    for key in ("offset", "matrix", "radius"):
        if key not in data:
            fail(f"missing key {key!r}")
    # JSON numbers only: NumPy would also turn strings and booleans into floats.
    offset, matrix, radius = data["offset"], data["matrix"], data["radius"]
    if not (_is_sequence(offset) and len(offset) == 3 and all(_is_number(v) for v in offset)):
        fail(f"offset must be 3 numbers; got {_short(offset)}")
    if not (_is_sequence(matrix) and len(matrix) == 3
            and all(_is_sequence(r) and len(r) == 3 and all(_is_number(v) for v in r) for r in matrix)):
        fail(f"matrix must be 3 rows of 3 numbers; got {_short(matrix)}")
    if not _is_number(radius):
        fail(f"radius must be a positive number; got {_short(radius)}")
    offset, matrix, radius = _check_parts(offset, matrix, radius, fail)
    unit = data.get("unit", "")
    if unit is None:
        unit = ""
    if not isinstance(unit, str):
        fail(f"unit must be a string; got {unit!r}")
    quality = data.get("quality")
    if quality is None:
        quality = {}
    if not isinstance(quality, Mapping):
        fail(f"quality must be a JSON object; got {quality!r}")
    kw = {}
    for key in _QUALITY_INT:
        v = quality.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 0):
            fail(f"quality.{key} must be a non-negative integer or null; got {v!r}")
        kw[key] = v
    for key in _QUALITY_FLOAT:
        v = quality.get(key)
        if v is not None and not (_is_number(v) and math.isfinite(v)):
            fail(f"quality.{key} must be a finite number or null; got {v!r}")
        kw[key] = None if v is None else float(v)
    method = quality.get("method")
    if method is not None and not isinstance(method, str):
        fail(f"quality.method must be a string or null; got {method!r}")
    return MagCalibration(offset=offset, matrix=matrix, radius=radius, unit=unit, method=method, **kw)


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _is_sequence(v) -> bool:
    return isinstance(v, (list, tuple, np.ndarray))


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 80 else text[:77] + "..."


def load_mag_calibration(path) -> MagCalibration:
    """Read a calibration file written by :meth:`MagCalibration.save`.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    MagCalibration
        The same offset, matrix, radius (bit for bit) and quality figures as were saved.

    Raises
    ------
    CalibrationError
        A ValueError whose message is ``"{path}: {problem}"``: no such file, not JSON, not an
        object, wrong ``format``, missing or newer ``version``, missing key, wrong shape,
        non-finite number, a matrix that is not symmetric positive definite.
    """
    p = os.fspath(path)
    try:
        with open(p, "rb") as fh:
            raw = fh.read()
    except FileNotFoundError:
        raise CalibrationError(p, "no such file") from None
    except IsADirectoryError:
        raise CalibrationError(p, "is a folder, not a calibration file") from None
    except OSError as exc:
        raise CalibrationError(p, f"cannot read the file: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise CalibrationError(p, "not a text file (not UTF-8): not a calibration file") from None
    if not text.strip():
        raise CalibrationError(p, "empty file")

    def no_constant(name):
        raise CalibrationError(p, f"non-finite number {name} in the file")

    try:
        data = json.loads(text, parse_constant=no_constant)
    except json.JSONDecodeError as exc:
        raise CalibrationError(p, f"not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})") from None
    except RecursionError:
        raise CalibrationError(p, "JSON nested too deeply: not a calibration file") from None
    except ValueError as exc:  # e.g. an integer literal beyond Python's digit limit
        raise CalibrationError(p, f"not valid JSON: {exc}") from None
    return _from_mapping(data, p, strict=True)


def as_calibration(value) -> MagCalibration:
    """A :class:`MagCalibration` from what a user may pass as ``mag_calibration=``.

    Parameters
    ----------
    value : MagCalibration, str, os.PathLike or mapping
        A calibration (returned as it is), the path of a file written by
        :meth:`MagCalibration.save`, or a dict like :meth:`MagCalibration.as_dict` (``offset``,
        ``matrix`` and ``radius`` required; ``format``, ``version``, ``unit`` and ``quality``
        optional).

    Returns
    -------
    MagCalibration

    Raises
    ------
    CalibrationError
        For a bad file or dict (a ValueError naming the file, or ``mag_calibration``).
    TypeError
        For any other kind of value.
    """
    if isinstance(value, MagCalibration):
        return value
    if isinstance(value, (str, os.PathLike)):
        return load_mag_calibration(value)
    if isinstance(value, Mapping):
        return _from_mapping(value, "mag_calibration", strict=False)
    raise TypeError(f"mag_calibration must be a MagCalibration, the path of a calibration file or a dict; "
                    f"got {type(value).__name__}")
