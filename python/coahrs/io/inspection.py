"""What a reader would make of a file, before anything runs: :func:`inspect_recording`, and of
the per-sensor files of one recording: :func:`inspect_session`.

The format, each column's role (for a session: each file, the sensor it holds, its rate and span,
and the common time base), the units with where they come from and the evidence of the data
(:mod:`coahrs.io.units`), the rate and the time base, gaps and repeated stamps, and the problems
that would stop :func:`coahrs.io.read_recording`, as text (:meth:`Inspection.text`), as a dict
for JSON (:meth:`Inspection.to_dict`) and as the one line ``coahrs run`` prints
(:meth:`Inspection.line`, :func:`units_line`).
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from typing import List, Optional

from .assembly import Assembler
from .errors import RecordingError, one_line, python_spelling
from .reading import reading_options
from .recording import DEFAULT_CHUNK
from .registry import open_source
from .session import SessionReading, read_session_into

__all__ = ["Inspection", "inspect_recording", "inspect_session", "units_line", "reading_line", "line_of"]

_SENSORS = (("gyr", "gyroscope"), ("acc", "accelerometer"), ("mag", "magnetometer"))


def units_line(unit_evidence: dict) -> str:
    """``"gyr deg/s (inferred), acc g (column name), mag uT (file)"`` from a Recording's
    ``unit_evidence``."""
    parts = []
    for group, _ in _SENSORS:
        e = unit_evidence.get(group)
        if e:
            parts.append(f"{group} {e['file_unit']} ({e['source']})")
    return ", ".join(parts)


def reading_line(path, format, rate_hz, rate_from, unit_evidence) -> str:
    """``"{path}: csv, 100 Hz (time stamps), gyr deg/s (inferred), acc g (column name)"``: the one
    line of what was read, as ``coahrs inspect`` and ``coahrs run`` print it."""
    rate = f"{rate_hz:.6g} Hz ({rate_from})" if rate_hz else "no rate"
    units = units_line(unit_evidence)
    return f"{path}: {format}, {rate}" + (f", {units}" if units else "")


def line_of(rec) -> str:
    """:func:`reading_line` of a Recording read from a file."""
    return reading_line(rec.source or rec.name, rec.format or "?", rec.rate_hz, rec.rate_from or "?",
                        rec.unit_evidence)


@dataclass
class Inspection:
    """What reading a file would give (see :func:`inspect_recording`).

    Attributes
    ----------
    path, format : str
    samples : int
        Samples read (after the ``repeated_times`` policy); 0 where a problem stopped the reading.
    rate_hz : float or None
        Nominal rate; ``rate_from`` says where it came from ("option", "file", "time stamps").
    time : dict or None
        The time column, its kind ("plain", "datetime", counters...), seconds per unit and where
        the unit came from; None without a time column (the rate is then the time base).
    columns : dict of str to str
        Role → column of the file (empty for formats of named arrays: BROAD, npz).
    extra : list of str
        Other numeric columns, kept in ``Recording.extra``.
    units : dict of str to dict
        ``Recording.unit_evidence``: per sensor the file's unit, its source and the evidence.
    duration_s : float or None
    gaps : int
        Time steps over 1.5 nominal steps; ``largest_gap_s`` the longest of them.
    repeated, backward : int
        Time stamps that repeat the latest one or go back (dropped or averaged).
    problems : list of RecordingError
        What would stop :func:`coahrs.io.read_recording` (a unit contradicted by the data
        included).
    warnings : list of Warning
        What reading would warn about (UnitWarning, TimeStampWarning, SpanWarning).
    files : list of dict
        For a session (:func:`inspect_session`): each file of a sensor in use, with its
        ``layout``, ``sensors``, ``columns``, ``time``, ``samples``, ``rate_hz``, ``start_s``,
        ``stop_s`` (:class:`coahrs.io.session.SessionReading`); empty for one file.
    timebase : dict or None
        For a session: the common time base (the gyroscope file's stamps, ``start_s`` to
        ``stop_s``, and the gyroscope samples dropped before and after it).
    skipped : list of (str, str)
        For a session's folder: files not used (no sensor coahrs uses, or giving way to another
        file of their sensor), and why.
    """

    path: str
    format: str
    samples: int = 0
    rate_hz: Optional[float] = None
    rate_from: str = ""
    time: Optional[dict] = None
    columns: dict = field(default_factory=dict)
    extra: list = field(default_factory=list)
    units: dict = field(default_factory=dict)
    duration_s: Optional[float] = None
    gaps: int = 0
    largest_gap_s: Optional[float] = None
    repeated: int = 0
    backward: int = 0
    problems: List[RecordingError] = field(default_factory=list)
    warnings: List[Warning] = field(default_factory=list)
    files: List[dict] = field(default_factory=list)
    timebase: Optional[dict] = None
    skipped: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """The inspection as a JSON-ready dict (the attributes by name; problems and warnings as
        ``{"message", "option"}``, the option ``[keyword, example]`` or None)."""
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        for key in ("problems", "warnings"):
            out[key] = [{"message": one_line(e), "option": list(e.option) if getattr(e, "option", None) else None}
                        for e in out[key]]
        return out

    def line(self) -> str:
        """One line: format, rate, units and where each came from (:func:`reading_line`)."""
        return reading_line(self.path, self.format, self.rate_hz, self.rate_from, self.units)

    def text(self, spell=python_spelling) -> str:
        """The inspection in words, several lines; ``spell`` renders the fixes of problems and
        warnings (as for :meth:`RecordingError.message`)."""
        out = [f"{self.path}: format {self.format}, {self.samples} samples"
               + (f", {self.duration_s:.6g} s" if self.duration_s is not None else "")]
        if self.rate_hz:
            out.append(f"  rate: {self.rate_hz:.6g} Hz ({self.rate_from})")
        if self.time:
            tm = self.time
            out.append(f"  time: column {tm['column']!r} ({tm['kind']}, {tm['seconds_per_unit']:g} s per unit, "
                       f"{tm['unit_from']})")
        elif self.rate_hz and not self.files:
            out.append("  time: none in the file; samples are 1/rate apart")
        out += [_file_line(f) for f in self.files]
        if self.timebase:
            tb = self.timebase
            out.append(f"  time base: the gyroscope's stamps ({tb['reference']}), {tb['start_s']:.3f} s to "
                       f"{tb['stop_s']:.3f} s, {tb['samples']} samples; dropped {tb['dropped_before']} before and "
                       f"{tb['dropped_after']} after, outside the span of the other files")
        out += [f"  skipped: {p} ({why})" for p, why in self.skipped]
        if self.columns:
            out.append("  columns: " + ", ".join(f"{c!r} → {r}" for r, c in self.columns.items()))
        if self.extra:
            out.append("  extra: " + ", ".join(map(repr, self.extra)))
        for group, title in _SENSORS:
            e = self.units.get(group)
            if e:
                out.append(f"  {title}: {e['file_unit']} ({e['source']}); {e['evidence']}")
        if self.samples:
            out.append(f"  gaps: {self.gaps}" + (f", longest {self.largest_gap_s:.6g} s" if self.gaps else ""))
        if self.repeated or self.backward:
            out.append(f"  repeated time stamps: {self.repeated}, going back: {self.backward}")
        out += [f"  warning: {_spelled(w, spell)}" for w in self.warnings]
        out += [f"  problem: {_spelled(p, spell)}" for p in self.problems]
        return "\n".join(out)


def _file_line(f) -> str:
    """One file of a session, for :meth:`Inspection.text`."""
    sensors = ", ".join(dict(_SENSORS)[s] for s in f["sensors"])
    rate = f", {f['rate_hz']:.6g} Hz" if f.get("rate_hz") else ""
    span = f", {f['start_s']:.3f} s to {f['stop_s']:.3f} s" if f.get("start_s") is not None else ""
    return (f"  file: {f['path']} ({f['layout']}): {sensors}, {f['samples']} samples{rate}{span}; time column "
            f"{f['time']['column']!r}, columns " + ", ".join(f"{c!r} → {r}" for r, c in f["columns"].items()))


def _spelled(exc, spell) -> str:
    return " ".join(exc.message(spell).split()) if hasattr(exc, "message") else one_line(exc)


def inspect_recording(path, *, format="auto", rate_hz=None, gyr_unit=None, acc_unit=None, columns=None,
                      time_unit=None, repeated_times=None, sensor=None, chunk_samples=DEFAULT_CHUNK) -> Inspection:
    """What :func:`coahrs.io.read_recording` would read from ``path`` with these options.

    The file is read in chunks (as :func:`coahrs.io.iter_recording` does) and nothing is kept but
    counts; the units are settled on the first :data:`coahrs.io.assembly.RATE_STEPS` samples.

    Parameters
    ----------
    path : str or os.PathLike
    format, rate_hz, gyr_unit, acc_unit, columns, time_unit, repeated_times, sensor
        As for :func:`coahrs.io.read_recording`.
    chunk_samples : int
        Samples per chunk read.

    Returns
    -------
    Inspection
        A unit the data contradict, and any other RecordingError that reading would raise, is in
        ``problems`` rather than raised.

    Raises
    ------
    ValueError
        For a bad option value.
    """
    opts = reading_options(rate_hz, gyr_unit, acc_unit, columns, time_unit, repeated_times, sensor)
    try:
        src = open_source(path, format, opts)
    except RecordingError as exc:
        return Inspection(path=str(path), format=format, problems=[exc])
    ins = Inspection(path=str(path), format=src.format)
    L = src.layout
    ins.columns = dict(L.roles)
    ins.extra = list(getattr(L, "extra", {}) or {})
    if L.time is not None:
        col, kind, scale = L.time
        ins.time = {"column": col, "kind": kind, "seconds_per_unit": float(scale), "unit_from": L.time_from}
    try:
        asm = Assembler(src, opts, strict=False)
    except RecordingError as exc:
        ins.problems.append(exc)
        return ins
    ins.rate_from = asm.rate_from
    t_first = t_last = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            for rec in asm.iterate(int(chunk_samples), warn_prefix=True):
                ins.samples += len(rec)
                ins.gaps += len(rec.gaps)
                if rec.gaps:
                    ins.largest_gap_s = max([ins.largest_gap_s or 0.0] + [dt for _, dt in rec.gaps])
                if rec.t_s is not None and len(rec):
                    t_first = rec.t_s[0] if t_first is None else t_first
                    t_last = rec.t_s[-1]
                ins.units = rec.unit_evidence
        except RecordingError as exc:
            ins.problems.append(exc)
    ins.warnings = [w.message for w in caught]
    ins.problems = list(asm.problems) + ins.problems
    ins.rate_hz = float(asm.rate) if asm.rate else None
    if ins.samples and ins.rate_hz:
        ins.duration_s = (float(t_last - t_first) + 1.0 / ins.rate_hz) if t_first is not None \
            else ins.samples / ins.rate_hz
    if asm.repeats is not None:
        ins.repeated, ins.backward = int(asm.repeats.repeated), int(asm.repeats.backward)
    return ins


def inspect_session(files, *, rate_hz=None, gyr_unit=None, acc_unit=None, repeated_times=None) -> Inspection:
    """What :func:`coahrs.io.read_session` would read from the per-sensor ``files`` with these
    options.

    Parameters
    ----------
    files
        A folder, a zip archive or the files of the sensors, as for :func:`coahrs.io.read_session`.
    rate_hz, gyr_unit, acc_unit, repeated_times
        As for :func:`coahrs.io.read_session`.

    Returns
    -------
    Inspection
        ``format`` ("phyphox session", ...), ``files`` (each file: its layout, the sensors it
        gives, columns, samples, rate, time span), ``timebase`` (the common span, what was cut),
        ``units`` with their evidence, ``rate_hz``, ``samples`` and ``duration_s`` on the common
        time base; the RecordingErrors that reading would raise (a unit the data contradict, or
        one nothing declares and the data do not tell, included) in ``problems``.

    Raises
    ------
    ValueError, TypeError
        For a bad option value or ``files`` of the wrong type.
    """
    opts = reading_options(rate_hz, gyr_unit, acc_unit, None, None, repeated_times)
    where = os.fspath(files) if isinstance(files, (str, os.PathLike)) else ", ".join(map(str, files))
    reading, problems = SessionReading(where=where), []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            read_session_into(reading, files, opts, problems)
        except RecordingError as exc:
            problems.append(exc)
    rec = reading.recording
    ins = Inspection(path=reading.where or where, format=rec.format if rec is not None else "session",
                     files=reading.files, timebase=reading.timebase, skipped=list(reading.skipped),
                     problems=problems, warnings=[w.message for w in caught])
    if rec is not None:
        ins.samples, ins.rate_hz, ins.rate_from = len(rec), rec.rate_hz, rec.rate_from
        ins.units, ins.duration_s, ins.gaps = rec.unit_evidence, rec.duration_s, len(rec.gaps)
        ins.largest_gap_s = max((dt for _, dt in rec.gaps), default=None)
    return ins
