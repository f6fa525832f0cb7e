"""Time stamps that repeat or go back: the ``repeated_times`` policy of the readers.

A sample whose time stamp is not later than the latest one kept is *repeated* (equal to it) or
*backward* (earlier).  Loggers write a few of them: a sample written twice at a buffer flush, a
clock stepped back by a time sync.  The policy:

``"first"``
    Keep the first sample of each repeated stamp; drop the backward ones.
``"mean"``
    Average the sensor values (and ``extra``) of the samples of a repeated stamp into one sample
    (the reference and mask of its first); drop the backward ones.
``"refuse"``
    A :class:`RecordingError` at the first one.
None (the default)
    ``"first"`` where they are a handful: at most :data:`HANDFUL` (0.1 %) of the rows; beyond, a
    :class:`RecordingError` at the first one that names the file, the first lines and the
    option.  A few per thousand rows is a logger's hiccup and dropping them changes nothing an
    orientation estimate would show; more points at a clock coarser than the sampling (ms stamps
    at 1 kHz) or a merged file, where dropping rows would silently thin the recording.

Where samples are dropped or averaged, a :class:`TimeStampWarning` reports the counts and the
first lines.  The policy applies to time columns of numbers or dates (not to Xsens counters,
whose repeats are refused).  It works chunk by chunk: ``"mean"`` holds back the last stamp of a
chunk until the next one shows whether it repeats, and the default policy decides at the end of
the file, so that :func:`coahrs.io.iter_recording` agrees with :func:`coahrs.io.read_recording`.
"""

from __future__ import annotations

import warnings

import numpy as np

from .clock import format_value
from .errors import RecordingError, TimeStampWarning

__all__ = ["POLICIES", "HANDFUL", "Repeats"]

#: The values of ``repeated_times``.
POLICIES = ("first", "mean", "refuse")
#: The share of the rows that the default policy lets through as repeated or backward stamps.
HANDFUL = 0.001
#: Lines named in a message.
_SHOWN = 5

_ROWS = ("gyr", "acc", "mag", "reference", "mask", "lines", "t_s", "time")


def _take(part, idx) -> dict:
    out = dict(part)
    for k in _ROWS:
        if out.get(k) is not None:
            out[k] = out[k][idx]
    out["extra"] = {k: v[idx] for k, v in part["extra"].items()}
    out["n"] = len(idx)
    return out


def _join(a, b) -> dict:
    out = dict(b)
    for k in _ROWS:
        if b.get(k) is not None:
            out[k] = np.concatenate([a[k], b[k]])
    out["extra"] = {k: np.concatenate([a["extra"][k], v]) for k, v in b["extra"].items()}
    out["n"] = a["n"] + b["n"]
    out["start"] = a["start"]
    return out


def _mean(values, starts):
    """Mean of ``values`` over the runs starting at ``starts`` (NaN cells left out)."""
    v = np.asarray(values, dtype=np.float64)
    ok = np.isfinite(v)
    sums = np.add.reduceat(np.where(ok, v, 0.0), starts, axis=0)
    counts = np.add.reduceat(ok.astype(np.float64), starts, axis=0)
    first = v[starts]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), first)


class Repeats:
    """The ``repeated_times`` policy on a reader's converted chunks (dicts with ``t_s``)."""

    def __init__(self, path, column, policy=None):
        if policy is not None and policy not in POLICIES:
            raise ValueError(f"repeated_times must be one of {', '.join(POLICIES)}; got {policy!r}")
        self.path, self.column, self.policy = path, column, policy
        self.last = -np.inf          # the latest time kept
        self.rows = 0                # rows read
        self.repeated = self.backward = 0
        self.first = None            # (place, problem) of the first repeated or backward stamp
        self.places = []             # the first few of them (line or sample numbers)
        self.held = None             # "mean": the last stamp of the previous chunk
        self.prev_raw = None         # the last raw time value of the previous chunk

    def _place(self, part, j):
        lines = part.get("lines")
        return (int(lines[j]), None) if lines is not None else (None, part["start"] + j + 1)

    def _error(self, extra="", option=("repeated_times", "first")) -> RecordingError:
        (line, sample), problem = self.first
        if sample is not None:
            problem += f" at sample {sample}"
        return RecordingError(self.path, problem + extra, line=line, column=self.column, option=option)

    def __call__(self, part) -> dict:
        """The chunk with the policy applied (``"mean"``: maybe fewer rows, the last stamp held back)."""
        self.rows += part["n"]
        t, raw = part["t_s"], part["time"]
        before = np.maximum.accumulate(np.concatenate(([self.last], t)))[:-1]
        bad = t <= before
        if bad.any():
            js = np.flatnonzero(bad)
            if self.first is None:
                j = int(js[0])
                prev = raw[j - 1] if j else self.prev_raw
                self.first = (self._place(part, j), f"time does not increase ({format_value(raw[j])} after {format_value(prev)})")
            if self.policy == "refuse":
                raise self._error()
            rep = t[js] == before[js]
            self.repeated += int(rep.sum())
            self.backward += int((~rep).sum())
            for j in js[: max(0, _SHOWN - len(self.places))]:
                line, sample = self._place(part, int(j))
                self.places.append(line if line is not None else sample)
        if len(t):
            self.last = max(self.last, float(t.max()))
            self.prev_raw = raw[-1]
        if self.policy != "mean":
            return _take(part, np.flatnonzero(~bad)) if bad.any() else part
        # "mean": drop the backward stamps, average each run of equal stamps; the last run may go
        # on in the next chunk, so it waits for it
        keep = ~bad | (t == before)
        if not keep.all():
            part = _take(part, np.flatnonzero(keep))
        if self.held is not None:
            part, self.held = _join(self.held, part), None
        if part["n"] == 0:
            return part
        ts = part["t_s"]
        starts = np.flatnonzero(np.concatenate(([True], ts[1:] != ts[:-1])))
        cut = int(starts[-1])
        self.held = _take(part, np.arange(cut, part["n"]))
        return self._averaged(_take(part, np.arange(cut)), starts[:-1])

    def _averaged(self, part, starts) -> dict:
        if part["n"] == 0 or len(starts) == part["n"]:
            return part
        out = _take(part, starts)
        for k in ("gyr", "acc", "mag"):
            if part.get(k) is not None:
                out[k] = _mean(part[k], starts)
        out["extra"] = {k: _mean(v, starts) for k, v in part["extra"].items()}
        return out

    def finish(self):
        """The held-back samples (``"mean"``, else None); raises or warns about the whole file."""
        tail = None
        if self.held is not None:
            held, self.held = self.held, None
            tail = self._averaged(held, np.array([0]))
        bad = self.repeated + self.backward
        if not bad:
            return tail
        what = f"{self.repeated} repeated and {self.backward} backward time stamps in {self.rows} rows"
        where = ("lines " if self.first[0][0] is not None else "samples ") + ", ".join(map(str, self.places))
        if bad > 5:
            where += ", ..."
        if self.policy is None and bad > HANDFUL * self.rows:
            raise self._error(f"; {what} ({where}), more than a handful ({HANDFUL:.1%} of the rows)")
        done = {"mean": "averaged the repeats", None: "kept the first of each repeat",
                "first": "kept the first of each repeat"}[self.policy]
        warnings.warn(TimeStampWarning(self.path, f"{what} ({where}): {done}, dropped the backward ones",
                                       option=("repeated_times", "refuse"), repeated=self.repeated,
                                       backward=self.backward), stacklevel=4)
        return tail
