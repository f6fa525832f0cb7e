"""Time stamps: the time column of a file, checked and converted to seconds chunk by chunk."""

from __future__ import annotations

import math

import numpy as np

from .errors import RATE_OPTION, RecordingError, short

__all__ = ["file_rate", "format_value", "Clock"]


def file_rate(path, value, what) -> float:
    """A sampling rate stored in a file: one positive, finite number, else RecordingError naming ``what``."""
    v = None if isinstance(value, (str, bytes)) else np.asarray(value)
    ok = v is not None and v.shape == () and v.dtype.kind in "iuf"
    rate = float(v) if ok else math.nan
    if not (math.isfinite(rate) and rate > 0):
        raise RecordingError(path, f"{what} is not a positive number: {short(value)}")
    return rate


def format_value(v) -> str:
    """A time-stamp value as the file would write it: an integer without a point, else 15 digits."""
    v = float(v)
    if v.is_integer() and abs(v) < 1e16:
        return str(int(v))
    return f"{v:.15g}"


class Clock:
    """Validates and converts a time column chunk by chunk (strictly increasing, no NaN).

    ``plain``: seconds = value × scale.  ``stf``: Xsens SampleTimeFine, 32-bit counter of 100 µs
    ticks.  ``packet``: Xsens PacketCounter, 16-bit counter of samples at the update rate.  The
    counters are unwrapped; a step of zero or of more than half the counter range backwards is
    "does not increase".
    """

    _MODULUS = {"stf": 2 ** 32, "packet": 2 ** 16}

    def __init__(self, path, column, kind, scale, rate_hz=None, ordered=True):
        self.path, self.column, self.kind, self.scale = path, column, kind, scale
        #: False: a time column of numbers or dates may repeat or go back (the ``repeated_times``
        #: policy of :mod:`coahrs.io.repeats` deals with it); the counters must increase.
        self.ordered = ordered or kind not in ("plain", "datetime")
        self.rate = None
        if kind == "packet":
            if not rate_hz:
                raise RecordingError(path, "time from PacketCounter needs the update rate: no 'Update Rate' "
                                           "in the header", option=RATE_OPTION)
            self.rate = float(rate_hz)
        self.prev_raw = None   # last raw value (float or int)
        self.prev_s = None     # last time in seconds (plain)
        self.prev_u = None     # last unwrapped counter value

    def _fail(self, problem, j, raw):
        lines = raw.get("lines")
        if lines is not None:
            raise RecordingError(self.path, problem, line=int(lines[j]), column=self.column)
        raise RecordingError(self.path, f"{problem} at sample {raw['start'] + j + 1}", column=self.column)

    def __call__(self, raw) -> np.ndarray:
        v = np.asarray(raw["time"], dtype=np.float64)
        bad = ~np.isfinite(v)
        if bad.any():
            j = int(np.argmax(bad))
            self._fail("time is missing or not finite", j, raw)
        if self.kind in ("plain", "datetime"):     # datetime: seconds since 1970 already
            # Checked in seconds: a step that overflows, or vanishes in the unit conversion, is bad too.
            t = v * self.scale if self.scale != 1.0 else v.copy()
            full = v if self.prev_raw is None else np.concatenate(([self.prev_raw], v))
            full_s = t if self.prev_s is None else np.concatenate(([self.prev_s], t))
            with np.errstate(over="ignore", invalid="ignore"):
                step = np.diff(full_s)
            back = np.flatnonzero(~((step > 0) & np.isfinite(step)))
            if back.size and not self.ordered:
                back = back[full[back + 1] > full[back]]     # not a repeat or a step back
            if back.size:
                k = int(back[0])
                j = k + (0 if self.prev_raw is None else -1) + 1
                a, b = format_value(full[k + 1]), format_value(full[k])
                if step[k] > 0:
                    self._fail(f"time step too long to be a number ({a} after {b})", j, raw)
                if full[k + 1] > full[k]:
                    self._fail(f"time step too short to be told in seconds ({a} after {b})", j, raw)
                self._fail(f"time does not increase ({a} after {b})", j, raw)
            self.prev_raw, self.prev_s = float(v[-1]), float(t[-1])
            return t
        bad = (v != np.floor(v)) | (v < 0) | (v >= 2.0 ** 53)
        if np.any(bad):
            j = int(np.argmax(bad))
            self._fail(f"{self.column} is not a counter: {format_value(v[j])}", j, raw)
        mod = self._MODULUS[self.kind]
        r = v.astype(np.int64)
        full = r if self.prev_raw is None else np.concatenate(([self.prev_raw], r))
        d = np.diff(full) % mod
        back = np.flatnonzero((d == 0) | (d >= mod // 2))
        if back.size:
            k = int(back[0])
            j = k + (0 if self.prev_raw is None else -1) + 1
            self._fail(f"time does not increase ({format_value(full[k + 1])} after {format_value(full[k])})", j, raw)
        start = int(r[0]) if self.prev_u is None else self.prev_u
        if self.prev_u is None:
            u = np.concatenate(([start], start + np.cumsum(d)))
        else:
            u = start + np.cumsum(d)
        self.prev_raw, self.prev_u = int(r[-1]), int(u[-1])
        return u * self.scale if self.kind == "stf" else u / self.rate
