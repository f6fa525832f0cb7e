"""Time stamps written as text: ISO-8601 date-times, and a date column with a time-of-day column.

``2016-07-27T16:29:38.0025Z``, ``2016-07-27 16:29:38.0025+02:00`` (ISO 8601; UTC where the text
has no zone), or a date column ``27.07.2016`` (day first, as CATS tags and European loggers write
it) with a time column ``16:29:38.002500``; a time of day alone counts from midnight of its first
day and goes on past the next midnight (:class:`TimeOfDay`).  They become seconds since
1970-01-01 UTC, which the :class:`coahrs.io.clock.Clock` then checks as any time column in
seconds.
"""

from __future__ import annotations

import re

import numpy as np

from .errors import RecordingError

__all__ = ["looks_like_datetime", "to_seconds", "TimeOfDay", "DAY_S"]

#: Seconds of a day.
DAY_S = 86400.0

_ISO = re.compile(r"^\d{4}-\d{2}-\d{2}([T ]\d{1,2}:\d{2}(:\d{2}([.,]\d+)?)?)?\s*(Z|[+-]\d{2}(:?\d{2})?)?$")
_DOTTED = re.compile(r"^(\d{1,2})\.(\d{1,2})\.(\d{4})$")
_CLOCK = re.compile(r"^\d{1,2}:\d{2}(:\d{2}([.,]\d+)?)?$")


def looks_like_datetime(text) -> bool:
    """Whether ``text`` is an ISO-8601 date(-time), a day-first dotted date or a time of day."""
    t = str(text).strip()
    return bool(_ISO.match(t) or _DOTTED.match(t) or _CLOCK.match(t))


def _iso_text(series):
    """The cells as ISO-8601 text: a dotted date day first, a decimal comma as a point."""
    s = series.astype("string").str.strip()
    s = s.str.replace(r"^(\d{1,2})\.(\d{1,2})\.(\d{4})$",
                      lambda m: f"{m.group(3)}-{int(m.group(2)):02d}-{int(m.group(1)):02d}", regex=True)
    return s.str.replace(r"(:\d{2}),(\d)", r"\1.\2", regex=True)


class TimeOfDay:
    """Times of day without a date, in seconds from a midnight, continued across midnights.

    A step between two times of day is taken as the shorter way round the clock: ``23:59:59.990``
    then ``00:00:00.010`` is 20 ms forward into the next day, and a step back of more than 12 h
    is one forward across midnight (an IMU samples far faster than twice a day); the other way
    round, a step forward of more than 12 h is one back across midnight, which the time checks
    then report as any step back.  The state carries over from one chunk to the next.
    """

    def __init__(self):
        self.prev = None     # the last time of day seen (s from its midnight)
        self.days = 0        # midnights crossed until then

    def __call__(self, t, of_day) -> np.ndarray:
        """``t`` (s) with the days crossed added to its entries ``of_day`` (a bool mask: the cells
        that are a time of day); the other entries, and NaN, as they are."""
        out = np.array(t, dtype=np.float64)
        idx = np.flatnonzero(np.asarray(of_day, dtype=bool) & np.isfinite(out))
        if idx.size == 0:
            return out
        v = out[idx]
        full = v if self.prev is None else np.concatenate(([self.prev], v))
        d = np.diff(full)
        days = self.days + np.cumsum((d < -DAY_S / 2).astype(np.int64) - (d > DAY_S / 2).astype(np.int64))
        if self.prev is None:
            days = np.concatenate(([self.days], days))
        out[idx] = v + DAY_S * days
        self.prev, self.days = float(v[-1]), int(days[-1])
        return out


def to_seconds(path, time, date=None, *, lines, column, date_column=None, days=None) -> np.ndarray:
    """Seconds since 1970-01-01 UTC of the text cells ``time`` (pandas Series), joined with the
    dates ``date`` where given; RecordingError naming line, column and value at the first cell that
    is not a date or time.  A missing cell is NaN (which the clock reports as missing).

    ``days``: a :class:`TimeOfDay` that continues the times of day without a date across
    midnight (one per reading of a file, called with its chunks in order); None: each time of
    day counts from 1970-01-01."""
    import pandas as pd

    t = _iso_text(time)
    if date is not None:
        d = _iso_text(date)
        text = d + "T" + t
        bad_d = d.notna().to_numpy() & ~d.fillna("").str.match(r"^\d{4}-\d{2}-\d{2}$").to_numpy()
        if bad_d.any():
            j = int(np.argmax(bad_d))
            raise RecordingError(path, f"not a date: {str(date.iloc[j]).strip()!r}", line=int(lines[j]),
                                 column=date_column)
    else:
        clock_only = t.fillna("").str.match(_CLOCK.pattern).to_numpy()
        text = t.where(~clock_only, "1970-01-01T" + t)
    parsed = pd.to_datetime(text, format="ISO8601", utc=True, errors="coerce")
    bad = parsed.isna().to_numpy() & time.notna().to_numpy()
    if date is not None:
        bad &= date.notna().to_numpy()
    if bad.any():
        j = int(np.argmax(bad))
        raise RecordingError(path, f"not a date or time: {str(time.iloc[j]).strip()!r}", line=int(lines[j]),
                             column=column)
    ns = parsed.to_numpy(dtype="datetime64[ns]", na_value=np.datetime64("NaT")).astype(np.int64)
    out = ns.astype(np.float64) / 1e9
    out[parsed.isna().to_numpy()] = np.nan
    if date is None and days is not None:
        out = days(out, clock_only)
    return out
