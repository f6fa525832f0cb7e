"""A constant offset between two sensors' clocks, from their angular rates: :func:`estimate_clock_offset`.

Sensors on one body that do not share a clock (separate loggers, apps started by hand) stamp the
same moment differently. Both feel the body's movement, so the *norms* of their angular rates —
which do not depend on how each sensor is mounted — rise and fall together. The offset is the
lag that best matches them:

1. each gyroscope's norm is interpolated linearly on a uniform grid of its own clock (the finer of
   the two sampling steps) and its mean removed;
2. the normalised cross-correlation (a correlation coefficient per lag, over the samples the two
   share at that lag, computed by FFT) is searched over the lags that leave at least
   ``min_overlap`` of the shorter recording in common (and within ``max_offset_s`` where given);
3. the best lag is refined with all three axes: at offsets a few steps either side, the second
   sensor's rates are interpolated at the first one's stamps, and the two sets of vectors matched
   by the best rotation between them (whatever the mountings: the sum of the singular values of
   their correlation matrix, normalised); the parabola through the best match and its two
   neighbours gives the offset to a fraction of a sample. The norms of two segments' rates
   differ by the joint's own motion, which biases their correlation peak by a sample or two; the
   three axes, matched by a rotation, share more.

It cannot be estimated, and :class:`ClockOffsetError` says why, where a sensor hardly turns (the
norm's variation below ``min_rate_dps``), where the best correlation is weak (below
``min_correlation``: the two do not feel one movement, or the offset is beyond the lags searched),
or where another lag matches almost as well (``ambiguity``: a periodic movement such as steady
walking repeats itself each stride; a few distinct movements, such as shaking the sensors
together at the start, settle it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ClockOffset", "ClockOffsetError", "estimate_clock_offset"]


class ClockOffsetError(ValueError):
    """The clock offset between two sensors cannot be estimated from their angular rates."""


@dataclass(frozen=True)
class ClockOffset:
    """The result of :func:`estimate_clock_offset`.

    Attributes
    ----------
    offset_s : float
        The second sensor's clock minus the first's: a moment stamped ``t`` by the first is
        stamped ``t + offset_s`` by the second, so ``t_second - offset_s`` is on the first clock.
    correlation : float
        Correlation coefficient of the two rate norms at that offset (1: the same shape).
    runner_up_s, runner_up_correlation : float
        The best other offset (outside the peak around ``offset_s``) and its correlation; NaN
        where there is none.
    axes_correlation : float
        How well the three axes match at ``offset_s`` after the best rotation between them (1:
        one rotation maps the first sensor's rates onto the second's).
    step_s : float
        The grid step of the search (the finer sampling step of the two).
    overlap_s : float
        How long the two recordings share at that offset.
    """

    offset_s: float
    correlation: float
    runner_up_s: float
    runner_up_correlation: float
    axes_correlation: float
    step_s: float
    overlap_s: float


def _grid_norm(name, t, gyr, step):
    t = np.asarray(t, dtype=np.float64)
    g = np.asarray(gyr, dtype=np.float64)
    if t.ndim != 1 or g.ndim != 2 or g.shape != (t.shape[0], 3):
        raise ValueError(f"{name}: time stamps (N,) and gyr (N, 3) of one length expected, got shapes "
                         f"{t.shape} and {g.shape}")
    norm = np.linalg.norm(g, axis=1)
    ok = np.isfinite(norm) & np.isfinite(t)
    if ok.sum() < 3:
        raise ClockOffsetError(f"{name} has fewer than 3 valid samples: no clock offset can be estimated")
    t, norm = t[ok], norm[ok]
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"{name}: time stamps must be strictly increasing")
    grid = t[0] + step * np.arange(int(np.floor((t[-1] - t[0]) / step)) + 1)
    return t[0], np.interp(grid, t, norm)


def _median_step(name, t):
    t = np.asarray(t, dtype=np.float64)
    d = np.diff(t[np.isfinite(t)])
    if d.size == 0 or not np.median(d) > 0:
        raise ValueError(f"{name}: at least two increasing time stamps are needed")
    return float(np.median(d))


def _correlations(x, y):
    """``r[m]`` for lags ``m = -(ny-1) .. nx-1``: the correlation coefficient of ``x[j + m]`` and
    ``y[j]`` over the ``j`` where both exist, and the number of such ``j``."""
    nx, ny = len(x), len(y)
    size = 1 << int(np.ceil(np.log2(nx + ny)))
    c = np.fft.irfft(np.fft.rfft(x, size) * np.conj(np.fft.rfft(y, size)), size)
    lags = np.arange(-(ny - 1), nx)
    num = c[lags % size]
    cx = np.concatenate([[0.0], np.cumsum(x * x)])
    cy = np.concatenate([[0.0], np.cumsum(y * y)])
    j0 = np.maximum(0, -lags)
    j1 = np.minimum(ny, nx - lags)
    ex = cx[j1 + lags] - cx[j0 + lags]
    ey = cy[j1] - cy[j0]
    den = np.sqrt(np.maximum(ex * ey, 1e-300))
    return lags, num / den, j1 - j0


def _axes_match(t_first, g_first, t_second, g_second, offsets):
    """For each offset, how well one rotation maps the first sensor's rates onto the second's,
    read at ``t_first + offset`` (nuclear norm of the correlation matrix of the centred rates
    over the product of their norms; 1 = exactly)."""
    ok1 = np.all(np.isfinite(g_first), axis=1)
    ok2 = np.all(np.isfinite(g_second), axis=1)
    t1, g1, t2, g2 = t_first[ok1], g_first[ok1], t_second[ok2], g_second[ok2]
    out = np.full(len(offsets), -np.inf)
    for i, d in enumerate(offsets):
        inside = (t1 + d >= t2[0]) & (t1 + d <= t2[-1])
        if inside.sum() < 3:
            continue
        a = g1[inside] - g1[inside].mean(axis=0)
        b = np.column_stack([np.interp(t1[inside] + d, t2, g2[:, k]) for k in range(3)])
        b -= b.mean(axis=0)
        den = np.sqrt(np.sum(a * a) * np.sum(b * b))
        if den > 0:
            out[i] = np.linalg.svd(a.T @ b, compute_uv=False).sum() / den
    return out


def _parabola_peak(values) -> float:
    """Offset (in steps, within ±0.5) of the vertex of the parabola through the middle of three
    values and its two neighbours; 0 where they do not bend down."""
    a, b, c = values
    den = a - 2.0 * b + c
    if not (np.isfinite(den) and den < 0):
        return 0.0
    return float(np.clip(0.5 * (a - c) / den, -0.5, 0.5))


def estimate_clock_offset(t_first, gyr_first, t_second, gyr_second, *, max_offset_s=None, min_overlap=0.5,
                          min_rate_dps=2.0, min_correlation=0.5, ambiguity=0.9,
                          names=("first sensor", "second sensor")) -> ClockOffset:
    """The constant offset between two sensors' clocks that best matches their angular rates.

    Parameters
    ----------
    t_first, t_second : array_like, shape (N,), (M,)
        Each sensor's time stamps on its own clock (s, increasing).
    gyr_first, gyr_second : array_like, shape (N, 3), (M, 3)
        Their angular rates (rad/s; only the norm is used, so any mounting). NaN rows are left
        out.
    max_offset_s : float, optional
        Search only offsets within this much of the one that lines up the two recordings' starts.
        Default: every offset that leaves ``min_overlap`` in common.
    min_overlap : float
        The least fraction of the shorter recording the two must share at an offset searched.
    min_rate_dps : float
        The least RMS variation of each rate norm about its mean (deg/s) for a movement to go by.
    min_correlation : float
        The least correlation coefficient accepted at the best offset.
    ambiguity : float
        Refuse where another offset (outside the peak) reaches this fraction of the best
        correlation.
    names : (str, str)
        The two sensors' names, for the messages.

    Returns
    -------
    ClockOffset
        ``offset_s`` is the second clock minus the first.

    Raises
    ------
    ClockOffsetError
        Where it cannot be estimated: no movement, a weak best correlation, another offset that
        matches almost as well, too few samples; the message says which and what to do.
    ValueError
        For malformed arguments.
    """
    if not 0.0 < float(min_overlap) <= 1.0:
        raise ValueError(f"min_overlap must be in (0, 1], got min_overlap={min_overlap!r}")
    if max_offset_s is not None and not float(max_offset_s) > 0:
        raise ValueError(f"max_offset_s must be positive, got max_offset_s={max_offset_s!r}")
    step = min(_median_step(names[0], t_first), _median_step(names[1], t_second))
    t0x, x = _grid_norm(names[0], t_first, gyr_first, step)
    t0y, y = _grid_norm(names[1], t_second, gyr_second, step)
    for name, v in zip(names, (x, y)):
        rms = float(np.std(v))
        if np.degrees(rms) < min_rate_dps:
            raise ClockOffsetError(
                f"{name} hardly turns (its angular rate varies by {np.degrees(rms):.2f} deg/s RMS, less than "
                f"min_rate_dps={min_rate_dps:g}): the clock offset cannot be estimated from angular rates; record a "
                f"movement that every sensor feels (shake them together at the start) or give the offset")
    lags, r, count = _correlations(x - x.mean(), y - y.mean())
    offsets = t0y - t0x - lags * step
    allowed = count >= min_overlap * min(len(x), len(y))
    if max_offset_s is not None:
        allowed &= np.abs(offsets - (t0y - t0x)) <= float(max_offset_s)
    if allowed.sum() < 3:
        raise ClockOffsetError(f"{names[0]} and {names[1]} share too little time at any offset searched "
                               f"(min_overlap={min_overlap:g}, max_offset_s={max_offset_s!r})")
    rr = np.where(allowed, r, -np.inf)
    k = int(np.argmax(rr))
    best = float(r[k])
    # The peak around the best lag: as far as the correlation keeps falling, and at least 0.1 s.
    lo, hi = k, k
    while lo > 0 and allowed[lo - 1] and r[lo - 1] <= r[lo]:
        lo -= 1
    while hi < len(r) - 1 and allowed[hi + 1] and r[hi + 1] <= r[hi]:
        hi += 1
    width = int(np.ceil(0.1 / step))
    lo, hi = min(lo, k - width), max(hi, k + width)
    outside = rr.copy()
    outside[max(lo, 0):hi + 1] = -np.inf
    peaks = np.zeros(len(r), dtype=bool)
    peaks[1:-1] = (outside[1:-1] > outside[:-2]) & (outside[1:-1] >= outside[2:])
    if peaks.any():
        k2 = int(np.flatnonzero(peaks)[np.argmax(outside[peaks])])
        runner, runner_s = float(r[k2]), float(offsets[k2])
    else:
        runner, runner_s = float("nan"), float("nan")
    if best < min_correlation:
        raise ClockOffsetError(
            f"the angular rates of {names[0]} and {names[1]} do not match at any offset searched (best correlation "
            f"{best:.2f} at {offsets[k]:+.3f} s, less than min_correlation={min_correlation:g}): they do not feel "
            f"one movement, or their clocks differ by more than the offsets searched; give the offset")
    if np.isfinite(runner) and runner >= ambiguity * best:
        raise ClockOffsetError(
            f"the clock offset of {names[1]} against {names[0]} is ambiguous: {offsets[k]:+.3f} s and "
            f"{runner_s:+.3f} s match alike (correlation {best:.2f} and {runner:.2f}), as a periodic movement "
            f"does; record a few distinct movements (shake the sensors together at the start) or give the offset")
    near = float(offsets[k]) + step * np.arange(-3, 4)
    match = _axes_match(np.asarray(t_first, dtype=np.float64), np.asarray(gyr_first, dtype=np.float64),
                        np.asarray(t_second, dtype=np.float64), np.asarray(gyr_second, dtype=np.float64), near)
    i = int(np.argmax(match))
    offset = float(near[i])
    if 0 < i < len(near) - 1:
        offset += _parabola_peak(match[i - 1:i + 2]) * step
    return ClockOffset(offset_s=offset, correlation=best, runner_up_s=runner_s, runner_up_correlation=runner,
                       axes_correlation=float(match[i]), step_s=step, overlap_s=float(count[k] * step))
