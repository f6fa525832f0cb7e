"""One time base for several streams: the samples of each stream interpolated at the time stamps
of a reference stream, over the span that all of them cover.

:func:`align` is what :func:`coahrs.io.read_session` uses to put accelerometer and magnetometer
files on the gyroscope's time stamps; any reader that combines streams of one clock (several
sensors of one body, several files of one device) reuses it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Sequence

import numpy as np

from .errors import RecordingError

__all__ = ["SpanWarning", "Alignment", "align", "interpolate", "slerp"]


class SpanWarning(UserWarning):
    """Samples of the reference stream outside the span the other streams cover were dropped."""


@dataclass
class Alignment:
    """The result of :func:`align`.

    Attributes
    ----------
    start, stop : int
        The reference samples kept: ``reference_t[start:stop]``, those inside the span that every
        stream covers.
    values : list of numpy.ndarray
        Each stream's values at ``reference_t[start:stop]``, shape ``(stop - start, k)``.
    dropped_before, dropped_after : int
        Reference samples dropped before the common span starts and after it ends.
    """

    start: int
    stop: int
    values: List[np.ndarray]
    dropped_before: int
    dropped_after: int

    @property
    def dropped(self) -> int:
        """Reference samples dropped in all."""
        return self.dropped_before + self.dropped_after


def interpolate(t_at, t, values) -> np.ndarray:
    """``values`` (shape ``(N,)`` or ``(N, k)``, sampled at the increasing ``t``) linearly
    interpolated at ``t_at`` (inside ``[t[0], t[-1]]``), column by column.

    A missing value (NaN) makes the interpolated values on both sides of it missing; a value at
    a time stamp of ``t`` itself is returned as it is.
    """
    t_at = np.asarray(t_at, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    flat = v.ndim == 1
    v2 = v[:, None] if flat else v
    if len(t) != len(v2):
        raise ValueError(f"t and values must have the same length; got {len(t)} and {len(v2)}")
    out = np.empty((len(t_at), v2.shape[1]))
    for k in range(v2.shape[1]):
        out[:, k] = np.interp(t_at, t, v2[:, k])
    return out[:, 0] if flat else out


def slerp(t_at, t, quat) -> np.ndarray:
    """Unit quaternions ``quat`` (``(N, 4)``, ``[w, x, y, z]``, sampled at the increasing ``t``)
    interpolated at ``t_at`` (inside ``[t[0], t[-1]]``) by spherical linear interpolation: at
    constant angular rate along the shorter arc between the two samples around each ``t_at``.

    The result is of unit norm and keeps the sign of the earlier sample; a row with a missing
    value (NaN) makes the interpolated rows on both sides of it missing; a quaternion at a time
    stamp of ``t`` itself comes back as it is (normalised).
    """
    t_at = np.asarray(t_at, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    q = np.asarray(quat, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f"quat must be shaped (N, 4), got shape {q.shape}")
    if len(t) != len(q):
        raise ValueError(f"t and quat must have the same length; got {len(t)} and {len(q)}")
    if len(t) == 1:
        return np.repeat(q / np.linalg.norm(q, axis=1, keepdims=True), len(t_at), axis=0)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    i = np.clip(np.searchsorted(t, t_at, side="right") - 1, 0, len(t) - 2)
    u = ((t_at - t[i]) / (t[i + 1] - t[i]))[:, None]
    a, b = q[i], q[i + 1]
    dot = np.sum(a * b, axis=1, keepdims=True)
    b = np.where(dot < 0.0, -b, b)
    angle = np.arccos(np.clip(np.abs(dot), 0.0, 1.0))
    s = np.sin(angle)
    near = s < 1e-9          # (almost) the same attitude: the chord is the arc
    s_safe = np.where(near, 1.0, s)
    wa = np.where(near, 1.0 - u, np.sin((1.0 - u) * angle) / s_safe)
    wb = np.where(near, u, np.sin(u * angle) / s_safe)
    out = wa * a + wb * b
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    at_left, at_right = t_at == t[i], t_at == t[i + 1]
    out[at_left] = q[i[at_left]]
    out[at_right] = q[i[at_right] + 1]
    return out


def _span(t) -> str:
    return f"{float(t[0]):.3f} s to {float(t[-1]):.3f} s" if len(t) else "no samples"


def align(reference_t, streams: Sequence, names: Optional[Sequence[str]] = None) -> Alignment:
    """Put ``streams`` on the time stamps ``reference_t``, by linear interpolation.

    Parameters
    ----------
    reference_t : array_like, shape (N,)
        Time stamps of the reference stream (seconds, strictly increasing).
    streams : sequence of (t, values)
        Each stream's time stamps (seconds, strictly increasing, on the same clock as
        ``reference_t``) and values, shape ``(M,)`` or ``(M, k)``.
    names : sequence of str, optional
        The name of the reference and of each stream (files), for the error message.

    Returns
    -------
    Alignment
        The reference samples inside the span that the reference and every stream cover (the
        others dropped: no extrapolation), and each stream's values linearly interpolated at
        their time stamps.

    Raises
    ------
    RecordingError
        Where the streams have no common span with a reference sample in it; the message names
        each stream (``names``) and its time span.
    ValueError
        For time stamps that are not strictly increasing, or lengths that do not match.
    """
    t_ref = np.asarray(reference_t, dtype=np.float64)
    ts = [np.asarray(t, dtype=np.float64) for t, _ in streams]
    for i, t in enumerate([t_ref] + ts):
        if t.ndim != 1 or (len(t) > 1 and not np.all(np.diff(t) > 0)):
            raise ValueError(f"time stamps of stream {i} must be one-dimensional and strictly increasing")
    names = list(names) if names is not None else ["reference"] + [f"stream {i + 1}" for i in range(len(ts))]
    if len(names) != len(ts) + 1:
        raise ValueError(f"names must name the reference and each stream ({len(ts) + 1}); got {len(names)}")
    everything = [t_ref] + ts
    if any(len(t) == 0 for t in everything):
        lo, hi = np.inf, -np.inf
    else:
        lo = max(float(t[0]) for t in everything)
        hi = min(float(t[-1]) for t in everything)
    start = int(np.searchsorted(t_ref, lo, side="left"))
    stop = int(np.searchsorted(t_ref, hi, side="right"))
    if not (lo <= hi and stop > start):
        spans = "; ".join(f"{n}: {_span(t)}" for n, t in zip(names, everything))
        raise RecordingError(f"the files do not overlap in time ({spans}); per-sensor files are combined "
                             f"over the time they share, on one clock: give files of one recording")
    at = t_ref[start:stop]
    values = [interpolate(at, t, v) for t, (_, v) in zip(ts, streams)]
    return Alignment(start=start, stop=stop, values=values, dropped_before=start, dropped_after=len(t_ref) - stop)
