"""Units told by physics: which unit the gyroscope, accelerometer and magnetometer columns are in,
from what the data say rather than from their magnitude alone.

Method
------
**Accelerometer.**  At rest the specific force is gravity: its norm is 9.81 in m/s², 1 in g,
1000 in mg.  Rest is found from the accelerometer alone (windows of 0.5 s whose norm varies by
under 2 %); without rest the median norm over all samples stands in (motion averages out), where there
are samples of at least 0.25 s.  The
unit is clear where that norm is within 20 % of one unit's gravity.

**Gyroscope.**  In the sensor frame the direction of gravity ``u = a/|a|`` turns as
``du/dt = -ω × u`` (the accelerometer low-passed; windows with linear acceleration, where
``|a|`` is off its median by over 15 %, are left out; a moving mean of 0.1 s on both sides).  Over windows of 0.5 s,
``Δu = -k ∫ ω_raw × u dt + [∫ [u]× dt] c``, linear in the unknown scale ``k`` (rad/s per unit of
the file) and ``c = k · bias``; the least-squares ``k`` is compared with the units (rad/s: 1,
deg/s: π/180, mrad/s: 1e-3).  The scale is clear where gravity turned through at least 3°, the
fit explains most of the turning (r² ≥ 0.6), ``k`` lies within a factor 2 of one unit and that
unit explains the data at least 4 times better (residual) than any other.  Rotation about
gravity alone leaves ``u`` still: then the magnetic field direction, where there is one, is used
the same way.  Slow movement (a few °/s) decides as well as fast movement: the method compares
angles, not magnitudes.  Where neither is clear, the gyroscope is undecided, except that rates
over 50 (``MAX_RAD_S``) on several samples (3, and 1 % of them) cannot be rad/s; where the best
fit still explains 30 % of the turning, the unit nearest its scale is named as a hint for the
message (``numbers["leaning"]``), never applied.  Segments that swing (a shank in gait) feel
lever-arm accelerations that turn the specific force away from gravity: without a magnetometer
their unit is often undecided, and the file must declare it.

**Magnetometer.**  The geomagnetic field is 20-70 µT: a median norm of 15-100 says µT,
15 000-100 000 nT, 0.15-0.8 gauss, 0.8-1.25 arbitrary units normalised to the local field.
The magnetometer is never converted, so its finding only labels.

**Too little evidence.**  The accelerometer needs a window of 0.5 s at rest or 0.25 s of
samples; the gyroscope needs movement: gravity (or the field) turning at least 3° over at least
4 windows free of linear acceleration (4 × 0.05 s at the shortest).  A recording shorter than
that, or of a sensor lying still, leaves the unit undecided, and so does data that is not the
motion of one rigid sensor (made-up numbers).  The readers refuse an undecided unit that the
file does not declare (:mod:`coahrs.io.assembly`): the fix is to declare it.

Windows over a gap in the time stamps are left out.  Each finding carries the numbers it rests
on (:attr:`UnitFinding.evidence`; times counted from the first sample), e.g. "gravity
turned 31° in total between t=2.0 s and t=5.0 s; the gyroscope turns it 31° read as deg/s,
1780° as rad/s, 1.8° as mrad/s".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Dict, Optional

import numpy as np

from ..frames import STANDARD_GRAVITY
from .recording import GAP_FACTOR

__all__ = ["GYR_UNITS", "ACC_UNITS", "MAX_RAD_S", "UnitFinding", "acc_finding", "gyr_finding", "mag_finding",
           "assess"]

#: rad/s per unit of the file, m/s² per unit of the file (the candidates the evidence chooses from).
GYR_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0, "mrad/s": 1e-3}
ACC_UNITS = {"m/s2": 1.0, "g": STANDARD_GRAVITY, "mg": STANDARD_GRAVITY * 1e-3}
#: Angular rates (rad/s) over this no IMU gyroscope measures (2000 °/s is 35 rad/s).
MAX_RAD_S = 50.0
# How many samples over MAX_RAD_S rule a unit out: at least 3, and 1 % of the samples.
_MIN_OVER = 3
_MIN_OVER_SHARE = 0.01
_MAG_RANGES = (("uT", 15.0, 100.0), ("nT", 15e3, 100e3), ("G", 0.15, 0.8), ("a.u.", 0.8, 1.25))

_WINDOW_S = 0.5                                     # for rest
#: (window, moving mean) in s: long windows see slow turning above the noise, short ones follow
#: fast turning, where the integration's error grows with the window.
_SCALES_S = ((0.5, 0.1), (0.2, 0.05), (0.05, 0.02))
_MIN_TURN_DEG = 3.0
_MIN_NO_REST_S = 0.25                                # samples enough for the median norm without rest
_MIN_R2 = 0.6
#: Where no unit is clear, a fit explaining this much of the turning names the nearest unit as a
#: hint in the message (the OpenAXES wrist IMU, in rad/s, fits 0.60 at scale 1.5).
_LEAN_R2 = 0.3
_MIN_RATIO = 4.0


@dataclass
class UnitFinding:
    """What the data say about one sensor's unit.

    Attributes
    ----------
    group : {"gyr", "acc", "mag"}
    unit : str or None
        The unit the data show, None where they do not tell (undecided).
    evidence : str
        The numbers behind it, in words ("the accelerometer norm at rest is 9.79 ...").
    ruled_out : tuple of str
        Units the data exclude even where undecided (rad/s for rates over :data:`MAX_RAD_S`).
    numbers : dict
        The same numbers for a program (JSON-ready).
    """

    group: str
    unit: Optional[str]
    evidence: str
    ruled_out: tuple = ()
    numbers: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"unit": self.unit, "evidence": self.evidence, "ruled_out": list(self.ruled_out),
                "numbers": dict(self.numbers)}


def _norms(x):
    with np.errstate(invalid="ignore", over="ignore"):
        return np.linalg.norm(x, axis=1)


def _moving_mean(x, n):
    """Mean over ``n`` consecutive rows (``len(x) - n + 1`` rows)."""
    if n <= 1:
        return x
    c = np.cumsum(np.concatenate([np.zeros((1,) + x.shape[1:]), x]), axis=0)
    return (c[n:] - c[:-n]) / n


def _steps(t_s, rate_hz, n):
    if t_s is not None and len(t_s) == n and n > 1:
        dt = np.diff(np.asarray(t_s, dtype=np.float64))
        return np.append(dt, dt[-1])
    return np.full(n, 1.0 / float(rate_hz))


def acc_finding(acc, rate_hz) -> UnitFinding:
    """The accelerometer's unit from its norm at rest (see the module's Method)."""
    a = np.asarray(acc, dtype=np.float64)
    r = _norms(a)
    ok = np.isfinite(r) & (r > 0)
    if not ok.any():
        return UnitFinding("acc", None, "no finite, nonzero accelerometer sample")
    w = max(2, int(round(_WINDOW_S * rate_hz)))
    rest = []
    for i in range(0, len(r) - w + 1, w):
        seg = r[i:i + w]
        if np.isfinite(seg).all() and seg.mean() > 0 and np.ptp(seg) <= 0.02 * seg.mean():
            rest.append(seg.mean())
    if rest:
        norm, where = float(np.median(rest)), f"at rest ({len(rest)} windows of {w} samples)"
    else:
        norm, where = float(np.median(r[ok])), "over all samples (no rest found)"
        if ok.sum() < _MIN_NO_REST_S * rate_hz:
            return UnitFinding("acc", None, f"the accelerometer norm {where} is {norm:.4g}, but {int(ok.sum())} "
                                            f"samples are too few to tell", numbers={"norm": norm, "rest_windows": 0})
    unit = next((u for u, s in ACC_UNITS.items() if 0.8 <= norm * s / STANDARD_GRAVITY <= 1.25), None)
    text = f"the accelerometer norm {where} is {norm:.4g}"
    text += f", gravity in {_spoken(unit)}" if unit else ", which is gravity in no unit known (m/s2, g, mg)"
    return UnitFinding("acc", unit, text, numbers={"norm": norm, "rest_windows": len(rest)})


def _spoken(unit):
    return {"m/s2": "m/s²", "uT": "µT", "G": "gauss", "a.u.": "arbitrary units"}.get(unit, unit)


def _turn_fit(gyr, vec, dt, w, lp):
    """Windows of the direction of ``vec`` turning, against the gyroscope in the file's unit.

    Returns ``(y, x, S, starts)``: per window the change of the direction ``y`` (m, 3), the
    integral ``x`` of ``ω × u dt`` (m, 3) and ``S`` of ``[u]× dt`` (m, 3, 3), and the first
    samples; None with fewer than 4 usable windows.
    """
    r = _norms(vec)
    ok = np.isfinite(r) & (r > 0) & np.isfinite(gyr).all(axis=1) & np.isfinite(dt)
    if ok.sum() < 2 * w + lp:
        return None
    med = float(np.median(r[ok]))
    with np.errstate(invalid="ignore", divide="ignore"):
        u = vec / r[:, None]
    u[~ok] = 0.0
    g = np.where(ok[:, None], gyr, 0.0)
    dt = np.where(ok, dt, 0.0)
    z = np.cross(g, u) * dt[:, None]
    skew = np.zeros((len(u), 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -u[:, 2], u[:, 1], -u[:, 0]
    skew[:, 1, 0], skew[:, 2, 0], skew[:, 2, 1] = u[:, 2], -u[:, 1], u[:, 0]
    skew *= dt[:, None, None]
    # u at sample m against the integrals over samples < m; the same moving mean on both sides.
    Z = np.concatenate([np.zeros((1, 3)), np.cumsum(z, axis=0)[:-1]])
    S = np.concatenate([np.zeros((1, 3, 3)), np.cumsum(skew, axis=0)[:-1]])
    # Linear acceleration, judged on the low-passed vector: brief shocks average out, a push does not.
    vf = _moving_mean(np.where(ok[:, None], vec, 0.0), lp)
    steady = np.abs(_norms(vf) / med - 1.0) <= 0.15
    missing = np.cumsum(np.concatenate([[0], ~ok]))
    bad = np.cumsum(np.concatenate([[0], ~steady]))
    uf, Zf, Sf = _moving_mean(u, lp), _moving_mean(Z, lp), _moving_mean(S, lp)
    starts = np.arange(0, len(uf) - w, w)
    if starts.size == 0:
        return None
    ends = starts + w
    clean = ((bad[ends + 1] - bad[starts]) == 0) & ((missing[ends + lp] - missing[starts]) == 0)
    starts, ends = starts[clean], ends[clean]
    if starts.size < 4:
        return None
    return uf[ends] - uf[starts], Zf[ends] - Zf[starts], Sf[ends] - Sf[starts], starts


def _rotation_evidence(name, gyr, vec, dt, t, w, lp):
    """``(unit or None, text, numbers)`` from the turning of ``vec``'s direction."""
    fit = _turn_fit(gyr, vec, dt, w, lp)
    if fit is None:
        return None, f"too short or too unsteady to follow {name} (fewer than 4 windows of {w} samples)", \
            {"window": w}
    y, x, S, starts = fit
    turn = float(np.degrees(np.linalg.norm(y, axis=1).sum()))
    t0, t1 = float(t[starts[0]]), float(t[starts[-1] + w])
    where = f"between t={t0:.1f} s and t={t1:.1f} s"
    Y = y.reshape(-1)
    M = np.concatenate([-x.reshape(-1, 1), S.reshape(-1, 3)], axis=1)
    total = float(Y @ Y)
    if turn < _MIN_TURN_DEG or total <= 0:
        return None, f"{name} turned only {turn:.2g}° in total {where}: too little movement to tell", \
            {"turn_deg": turn}
    if not (np.isfinite(M).all() and np.isfinite(Y).all()):
        return None, f"the gyroscope's integral overflows: cannot follow {name}", {"turn_deg": turn}
    sol = np.linalg.lstsq(M, Y, rcond=None)[0]
    k = float(sol[0])
    cost = {}
    for unit, s in GYR_UNITS.items():
        c = np.linalg.lstsq(S.reshape(-1, 3), Y + s * x.reshape(-1), rcond=None)[0]
        res = Y + s * x.reshape(-1) - S.reshape(-1, 3) @ c
        cost[unit] = float(res @ res)
    r2 = 1.0 - float(np.sum((Y - M @ sol) ** 2)) / total
    raw_turn = float(np.linalg.norm(x, axis=1).sum())
    as_unit = {u: float(np.degrees(s * raw_turn)) for u, s in GYR_UNITS.items()}
    reads = ", ".join(f"{as_unit[u]:.3g}° as {u}" for u in sorted(GYR_UNITS, key=lambda u: cost[u]))
    text = (f"{name} turned {turn:.3g}° in total {where}; the gyroscope turns it {reads} "
            f"(best scale {k:.3g} rad/s per unit, r² {r2:.2f})")
    best = min(cost, key=cost.get)
    others = min(v for u, v in cost.items() if u != best)
    numbers = {"window": w, "turn_deg": turn, "t0_s": t0, "t1_s": t1, "scale": k, "r2": r2,
               "turn_as_deg": as_unit, "residual": cost}
    if (r2 >= _MIN_R2 and 0.5 <= k / GYR_UNITS[best] <= 2.0
            and others >= _MIN_RATIO * max(cost[best], 1e-300)):
        return best, text, numbers
    return None, text + ": no unit fits clearly", numbers


def _across_scales(name, gyr, vec, dt, t, rate_hz):
    """:func:`_rotation_evidence` over the window lengths of ``_SCALES_S``: the unit where those
    that decide agree, the evidence of the one that fits best (where none decides, of the one
    that saw the most turning)."""
    tried = []
    for window_s, lowpass_s in _SCALES_S:
        w = max(2, int(round(window_s * rate_hz)))
        lp = max(1, int(round(lowpass_s * rate_hz)))
        tried.append(_rotation_evidence(name, gyr, vec, dt, t, w, lp))
    decided = [r for r in tried if r[0] is not None]
    if decided and len({r[0] for r in decided}) == 1:
        return max(decided, key=lambda r: r[2]["r2"])
    if decided:
        return None, "; ".join(r[1] for r in decided) + ": the windows disagree", {"windows": [r[2] for r in decided]}
    fitted = [r for r in tried if "r2" in r[2]]
    # The fit that explains the most, not the window that saw the most turning: short windows of a
    # noisy or vibrating accelerometer add up turning that is noise (OpenAXES' wrist IMU: 2200°).
    return max(fitted, key=lambda r: r[2]["r2"]) if fitted else tried[-1]


def _leaning(numbers, ruled_out) -> Optional[str]:
    """The unit nearest the best-fit scale where the fit explains at least :data:`_LEAN_R2` of the
    turning without deciding: the hint of a message, never a unit applied."""
    fits = [numbers[k] for k in ("gravity", "field") if k in numbers] or [numbers]
    fits = [f for f in fits if f.get("r2", 0.0) >= _LEAN_R2 and f.get("scale", 0.0) > 0]
    if not fits:
        return None
    k = max(fits, key=lambda f: f["r2"])["scale"]
    rest = [u for u in GYR_UNITS if u not in ruled_out]
    return min(rest, key=lambda u: abs(math.log(k / GYR_UNITS[u]))) if rest else None


def gyr_finding(gyr, acc, rate_hz, t_s=None, mag=None) -> UnitFinding:
    """The gyroscope's unit from the turning of gravity (and of the field) (see the Method)."""
    g = np.asarray(gyr, dtype=np.float64)
    n = len(g)
    dt = _steps(t_s, rate_hz, n)
    dt[dt > GAP_FACTOR / rate_hz] = np.nan          # no integrating across a gap: windows over one are left out
    t = np.asarray(t_s, dtype=np.float64) if t_s is not None and len(t_s) == n else np.arange(n) / rate_hz
    t = t - t[0] if n else t
    unit, text, numbers = _across_scales("gravity", g, np.asarray(acc, dtype=np.float64), dt, t, rate_hz)
    if unit is None and mag is not None:
        munit, mtext, mnumbers = _across_scales("the magnetic field", g, np.asarray(mag, dtype=np.float64), dt, t,
                                                rate_hz)
        text += "; " + mtext
        numbers = {"gravity": numbers, "field": mnumbers}
        unit = munit
    wn = _norms(g)
    wn = wn[np.isfinite(wn)]
    peak = float(wn.max()) if wn.size else 0.0
    # A unit is ruled out by several samples over MAX_RAD_S, not by one: a single glitch (a junk
    # cell, a spike) must not refuse a file whose other samples fit the unit (explore run, issue 12).
    need = max(_MIN_OVER, int(math.ceil(_MIN_OVER_SHARE * wn.size)))
    ruled = tuple(u for u, s in GYR_UNITS.items() if int(np.count_nonzero(wn * s > MAX_RAD_S)) >= need)
    if ruled and unit is None:
        text += f"; it reads up to {peak:.3g}, over {MAX_RAD_S:g} rad/s as {', '.join(ruled)}"
    numbers = dict(numbers, peak=peak)
    if unit is None:
        lean = _leaning(numbers, ruled)
        if lean is not None:
            numbers["leaning"] = lean
            text += f"; the best fit is nearest {lean}"
    return UnitFinding("gyr", unit, text, ruled_out=ruled, numbers=numbers)


def mag_finding(mag) -> UnitFinding:
    """The magnetometer's unit from its median norm against the geomagnetic field (20-70 µT)."""
    r = _norms(np.asarray(mag, dtype=np.float64))
    r = r[np.isfinite(r)]
    if not r.size:
        return UnitFinding("mag", None, "no finite magnetometer sample")
    norm = float(np.median(r))
    unit = next((u for u, lo, hi in _MAG_RANGES if lo <= norm <= hi), None)
    text = f"the magnetometer median norm is {norm:.4g}"
    text += f", the geomagnetic field in {_spoken(unit)}" if unit else ", the geomagnetic field (20-70 µT) in no " \
                                                                       "unit known"
    return UnitFinding("mag", unit, text, numbers={"norm": norm})


def assess(gyr, acc, rate_hz, t_s=None, mag=None) -> Dict[str, UnitFinding]:
    """The findings of all sensors, from arrays in the file's units.

    Parameters
    ----------
    gyr, acc : numpy.ndarray, shape (N, 3)
        As in the file (any unit).
    rate_hz : float
        Nominal sampling rate.
    t_s : numpy.ndarray, shape (N,), optional
        Time stamps in seconds (else ``1 / rate_hz`` steps).
    mag : numpy.ndarray, shape (N, 3), optional

    Returns
    -------
    dict of str to UnitFinding
        ``"gyr"``, ``"acc"`` and, with ``mag``, ``"mag"``.
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):     # extreme values: undecided
        out = {"acc": acc_finding(acc, rate_hz), "gyr": gyr_finding(gyr, acc, rate_hz, t_s, mag)}
        if mag is not None:
            out["mag"] = mag_finding(mag)
    return out
