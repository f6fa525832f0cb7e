"""A recording made of per-sensor files: :func:`read_session`.

Apps and loggers that write one file per sensor (phyphox, Sensor Logger, MetaWear, x-IMU3; the
layouts in :mod:`coahrs.io.sensor_file`) give a recording as a folder, a zip archive of the
export or a list of files.  Which file holds which sensor comes from its columns and name; the
accelerometer and magnetometer are put on the gyroscope's time stamps by
:func:`coahrs.io.timebase.align`, and then the units of the files are checked against the data
as those of a single file are (:func:`coahrs.io.unit_policy.settle_units`): the gyroscope's
against the turning of gravity (the accelerometer's file) and of the field (the magnetometer's).
"""

from __future__ import annotations

import os
import tempfile
import warnings
import zipfile
from pathlib import Path
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np

from .assembly import RATE_STEPS
from .columns import ACC_SCALE, GROUP_TITLE, GYR_SCALE
from .errors import RATE_OPTION, RecordingError, TimeStampWarning, UnitWarning
from .reading import reading_options
from .recording import Recording
from .sensor_file import MAG_TO_UT, SENSORS, NotASensorFile, SensorFile, identify, read_sensor_file
from .timebase import SpanWarning, align
from .unit_policy import settle_units

__all__ = ["read_session", "SessionReading", "is_session", "read_session_into"]

_SUFFIXES = (".csv", ".tsv", ".txt")
_FIX = "give the files one by one: read_session([GYRO, ACC, MAG]) (coahrs run GYRO ACC MAG -o OUT)"


def _paths(files) -> tuple:
    """``(where, paths, folder)``: a name for messages, the files to look at, and whether they
    come from a folder (where files of other sensors are skipped)."""
    if isinstance(files, (str, os.PathLike)):
        where = os.fspath(files)
        if os.path.isdir(where):
            found = sorted(str(p) for p in Path(where).iterdir()
                           if p.is_file() and p.suffix.lower() in _SUFFIXES and not p.name.startswith("."))
            if not found:
                raise RecordingError(where, "folder without CSV files (looked for *.csv, *.tsv, *.txt)")
            return where, found, True
        files = [where]
    if isinstance(files, (bytes, str)) or not hasattr(files, "__iter__"):
        raise TypeError(f"files must be a folder, a zip file or a sequence of paths; got {type(files).__name__}")
    paths = []
    for f in files:
        if not isinstance(f, (str, os.PathLike)):
            raise TypeError(f"files must be paths (str or os.PathLike); got {type(f).__name__}")
        p = os.fspath(f)
        if os.path.isdir(p):
            raise RecordingError(p, "is a folder: give either one folder or a list of files")
        if not os.path.exists(p):
            raise RecordingError(p, "no such file")
        paths.append(p)
    if not paths:
        raise ValueError("files must name at least one file")
    if len(set(map(os.path.realpath, paths))) < len(paths):
        raise RecordingError(", ".join(paths), "the same file is given twice")
    return ", ".join(paths), paths, False


def _choose(idents: List[SensorFile], where: str, skipped=()) -> Dict[str, SensorFile]:
    """The file of each sensor: the best-ranked one; two of one rank are ambiguous."""
    chosen = {}
    for sensor in SENSORS:
        cands = [i for i in idents if sensor in i.sensors]
        if not cands:
            continue
        best = min(i.rank for i in cands)
        top = [i for i in cands if i.rank == best]
        if len(top) > 1:
            raise RecordingError(where, f"several files hold the {GROUP_TITLE[sensor]} ("
                                        f"{', '.join(i.path for i in top)}); {_FIX}")
        chosen[sensor] = top[0]
    for sensor in ("gyr", "acc"):
        if sensor not in chosen:
            looked = ", ".join([i.path + " (" + "+".join(GROUP_TITLE[s] for s in i.sensors) + ")" for i in idents]
                               + [f"{p} (skipped: {why})" for p, why in skipped])
            raise RecordingError(where, f"no {GROUP_TITLE[sensor]} file among {looked or 'the files'}; coahrs needs "
                                        f"a gyroscope and an accelerometer (the specific force, gravity included), "
                                        f"optionally a magnetometer")
    return chosen


def _unzipped(path, into) -> List[str]:
    """The CSV members of the zip archive ``path``, extracted into the folder ``into`` (flat)."""
    try:
        with zipfile.ZipFile(path) as zf:
            out = []
            for info in zf.infolist():
                name = Path(info.filename).name
                if info.is_dir() or Path(name).suffix.lower() not in _SUFFIXES or name.startswith("."):
                    continue
                target = os.path.join(into, name)
                if os.path.exists(target):
                    raise RecordingError(path, f"holds two files named {name!r}; unpack it and {_FIX}")
                with zf.open(info) as src, open(target, "wb") as dst:
                    dst.write(src.read())
                out.append(target)
    except (zipfile.BadZipFile, OSError) as exc:
        raise RecordingError(path, f"cannot read the zip archive ({exc})") from None
    if not out:
        raise RecordingError(path, "zip archive without CSV files")
    return sorted(out)


def read_session(files, *, rate_hz=None, gyr_unit=None, acc_unit=None, repeated_times=None) -> Recording:
    """Read a recording made of one file per sensor, on the gyroscope's time base.

    Parameters
    ----------
    files : str, os.PathLike or sequence of them
        A folder of the export (files of sensors coahrs does not use are skipped), a zip archive
        of it (phyphox, Sensor Logger), or the files themselves, in any order: a gyroscope and
        an accelerometer file (or one file of both: x-IMU3 ``Inertial.csv``) and optionally a
        magnetometer file.  The layouts read are listed in :mod:`coahrs.io.sensor_file`
        (phyphox, Sensor Logger, MbientLab MetaWear, x-IMU3, and any CSV of one sensor with a
        time column).
    rate_hz : float, optional
        Nominal sampling rate; default 1 / median of the gyroscope's first time steps.  The time
        stamps are kept as they are.
    gyr_unit : {"rad/s", "deg/s", "mrad/s"}, optional
        The unit of the gyroscope's file, trusted over what the file says (a contradiction of
        the data only warns), as for :func:`read_recording`.
    acc_unit : {"m/s2", "g", "mg"}, optional
        The unit of the accelerometer's file, likewise.
    repeated_times : {"first", "mean", "refuse"}, optional
        Time stamps that repeat or go back, in each file, as for :func:`read_recording`.

    Returns
    -------
    Recording
        ``t_s``: the gyroscope's time stamps in seconds (each file's clock converted to seconds
        first: Unix ns, ms, µs or s).  ``gyr`` (rad/s); ``acc`` (m/s²) and ``mag`` (µT where the
        file's unit is one of the tesla or gauss, else kept) **linearly interpolated at the
        gyroscope's time stamps** (:func:`coahrs.io.timebase.align`); a missing value makes its
        interpolated neighbours missing.  Only the gyroscope samples inside the span that all
        the files cover are kept (no extrapolation).  ``source``: the folder, archive or
        gyroscope file; ``name``: the folder's or archive's name, else the gyroscope file's;
        ``format``: "phyphox session", "Sensor Logger session", ... ("CSV" for files of no
        vendor's layout); ``unit_evidence``: per sensor its file's unit, where it came from and
        the evidence of the data, as for :func:`read_recording`.

    Raises
    ------
    RecordingError
        A file that cannot be read or holds no sensor; no gyroscope or no accelerometer file; two
        files of one sensor (a folder with two gyroscope files: the message lists them and says to
        give the files one by one); files that do not overlap in time (the message names each
        file and its time span); an accelerometer file of acceleration without gravity (Sensor
        Logger ``Accelerometer.csv``, phyphox linear acceleration) given as a file.  A unit,
        after the files are on one time base, as for a single file: one the file declares (its
        column names; Sensor Logger's documented units) and the data contradict, with the
        evidence and the option (``gyr_unit``, ``acc_unit``) that fixes it; one nothing declares
        and the data do not tell (too short, lying still), naming the option.  Each names the
        file of that sensor.
    ValueError, TypeError
        For a bad option value or ``files`` of the wrong type.

    Warns
    -----
    SpanWarning
        Where gyroscope samples outside the span of the other files were dropped: how many before
        and after.
    TimeStampWarning
        Where repeated or backward time stamps of a file were dropped (``repeated_times``).
    UnitWarning
        Where the data contradict a unit option (which is used).
    """
    opts = reading_options(rate_hz, gyr_unit, acc_unit, None, None, repeated_times)
    reading = SessionReading(where="")
    read_session_into(reading, files, opts, stacklevel=2)
    return reading.recording


@dataclass
class SessionReading:
    """What reading per-sensor files found, as far as it got (for :func:`coahrs.io.inspect_session`).

    Attributes
    ----------
    where : str
        The folder, archive or list of files, for messages.
    files : list of dict
        Each file of a sensor in use: ``path``, ``layout``, ``sensors`` (those it gives),
        ``columns`` (role → column), ``time`` (column, seconds per unit), ``samples``,
        ``rate_hz`` (1 / median step), ``start_s``, ``stop_s``.
    skipped : list of (str, str)
        Files of a folder that hold no sensor coahrs uses, and why, and files that give way to
        another of their sensor (Sensor Logger's uncalibrated ones).
    timebase : dict or None
        ``reference`` (the gyroscope's file), ``start_s``, ``stop_s``, ``samples`` kept,
        ``dropped_before``, ``dropped_after`` (gyroscope samples outside the common span).
    recording : Recording or None
    """

    where: str
    files: List[dict] = field(default_factory=list)
    skipped: list = field(default_factory=list)
    timebase: Optional[dict] = None
    recording: Optional[Recording] = None

    def renamed(self, rename) -> "SessionReading":
        """Itself with the paths passed through ``rename`` (an archive's members)."""
        for f in self.files:
            f["path"] = rename(f["path"])
        self.skipped = [(rename(p), rename(w)) for p, w in self.skipped]
        if self.timebase:
            self.timebase["reference"] = rename(self.timebase["reference"])
        return self


def is_session(inputs) -> bool:
    """Whether the inputs of ``coahrs run``/``coahrs inspect`` are the files of one recording:
    a folder, a zip archive, or several files of which one holds one sensor only (a gyroscope,
    accelerometer or magnetometer file, which is no recording by itself).  Otherwise several
    inputs are recordings each."""
    inputs = [os.fspath(p) for p in inputs]
    if len(inputs) == 1:
        return os.path.isdir(inputs[0]) or _is_archive(inputs[0])
    for p in inputs:
        if os.path.isdir(p):
            return True
        if not os.path.isfile(p) or Path(p).suffix.lower() not in _SUFFIXES:
            continue
        try:
            if len(identify(p).sensors) == 1:
                return True
        except (NotASensorFile, RecordingError):
            continue
    return False


def _is_archive(files) -> bool:
    return isinstance(files, (str, os.PathLike)) and not os.path.isdir(files) and zipfile.is_zipfile(files)


def read_session_into(reading: SessionReading, files, opts, problems=None, stacklevel=1) -> None:
    """Read the per-sensor ``files`` (a folder, a zip archive or a list of files) into
    ``reading``, as :func:`read_session` does with the checked options ``opts``
    (:func:`coahrs.io.reading.reading_options`).

    ``problems``, a list, collects the unit errors instead of raising the first
    (:func:`coahrs.io.inspect_session`); the files of an archive are named ``archive/member`` in
    what it records, raises and warns; ``stacklevel`` of those warnings is as for a
    ``warnings.warn`` in the caller.
    """
    if not _is_archive(files):
        where, paths, folder = _paths(files)
        reading.where = where
        _read(reading, where, paths, folder, opts, Path(where).name if folder else None, problems)
        return
    archive = reading.where = os.fspath(files)
    with tempfile.TemporaryDirectory(prefix="coahrs-session-") as tmp:
        def rename(text):
            return None if text is None else text.replace(tmp + os.sep, archive + "/").replace(tmp, archive)

        try:
            members = _unzipped(archive, tmp)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                _read(reading, archive, members, True, opts, Path(archive).stem, problems)
        except RecordingError as exc:
            raise _renamed(exc, rename) from None
        finally:
            reading.renamed(rename)
            if problems:
                problems[:] = [_renamed(e, rename) for e in problems]
    reading.recording.source = archive
    for w in caught:
        warnings.warn(_renamed(w.message, rename), stacklevel=stacklevel + 1)


def _renamed(obj, rename):
    """The error or warning ``obj`` with its text passed through ``rename`` (the files extracted
    from an archive named as its members)."""
    if isinstance(obj, (RecordingError, UnitWarning, TimeStampWarning)):
        fn, (cls, path, problem, keywords) = obj.__reduce__()
        return fn(cls, rename(path), rename(problem), keywords)
    if isinstance(obj, Warning):
        return type(obj)(rename(str(obj)))
    return obj


def _identified(paths, folder, where, unit_options):
    """``(idents, skipped)``: the per-sensor files among ``paths`` (a folder skips the others)."""
    idents, skipped = [], []
    for p in paths:
        try:
            idents.append(identify(p, unit_options))
        except NotASensorFile as why:
            if not folder:
                raise RecordingError(p, f"{why.why}; give the files of the gyroscope, the accelerometer and "
                                        f"optionally the magnetometer") from None
            skipped.append((p, why.why))
        except RecordingError as exc:
            if not folder:
                raise
            skipped.append((p, exc.problem))
    if folder and not idents:
        raise RecordingError(where, "no gyroscope, accelerometer or magnetometer file in it (looked at "
                                    + ", ".join(Path(p).name for p in paths) + ")")
    if folder:
        # a folder's Accelerometer.csv without gravity says more than "no accelerometer file"
        if not any("acc" in i.sensors for i in idents):
            why = next((w for p, w in skipped if "without gravity" in w or "linear" in w), None)
            if why is not None:
                raise RecordingError(where, f"no accelerometer file with gravity: {why}")
    return idents, skipped


def _file_entry(ident: SensorFile, series, used) -> dict:
    t = series.t_s
    steps = np.diff(t[:RATE_STEPS + 1])
    return {"path": ident.path, "layout": _layout_name(ident.layout), "sensors": [s for s in SENSORS if s in used],
            "columns": {f"{s}_{a}": c for s in SENSORS if s in used for a, c in zip("xyz", ident.sensors[s][0])},
            "time": {"column": ident.time[0], "seconds_per_unit": float(ident.time[1])},
            "samples": int(len(t)), "rate_hz": float(1.0 / np.median(steps)) if len(steps) else None,
            "start_s": float(t[0]) if len(t) else None, "stop_s": float(t[-1]) if len(t) else None}


def _read(reading, where, paths, folder, opts, name, problems) -> None:
    unit_options = {"gyr": opts["gyr_unit"], "acc": opts["acc_unit"]}
    idents, skipped = _identified(paths, folder, where, unit_options)
    chosen = _choose(idents, where, skipped)
    used = {id(i) for i in chosen.values()}
    reading.skipped = skipped + [(i.path, "gives way to " + ", ".join(sorted({chosen[s].path for s in i.sensors})))
                                 for i in idents if id(i) not in used]
    series = {}
    for ident in {id(i): i for i in chosen.values()}.values():
        series[ident.path] = read_sensor_file(ident, opts["repeated_times"])
        reading.files.append(_file_entry(ident, series[ident.path],
                                         [s for s in SENSORS if chosen.get(s) is ident]))
    gyro = series[chosen["gyr"].path]
    al, values, units = _on_time_base(series, chosen)
    t = gyro.t_s[al.start:al.stop]
    reading.timebase = {"reference": gyro.path, "start_s": float(t[0]), "stop_s": float(t[-1]), "samples": len(t),
                        "dropped_before": al.dropped_before, "dropped_after": al.dropped_after}
    if al.dropped:
        warnings.warn(SpanWarning(f"{gyro.path}: dropped {al.dropped} of {len(gyro.t_s)} gyroscope samples outside "
                                  f"the time span of the other files ({al.dropped_before} before "
                                  f"{gyro.t_s[al.start]:.3f} s, {al.dropped_after} after "
                                  f"{gyro.t_s[al.stop - 1]:.3f} s)"), stacklevel=4)
    rate_hz, rate_from = opts["rate_hz"], "option"
    if rate_hz is None:
        steps = np.diff(t[:RATE_STEPS + 1])
        if len(steps) == 0:
            raise RecordingError(gyro.path, "one gyroscope sample in the common time span: no sampling rate",
                                 option=RATE_OPTION)
        rate_hz, rate_from = float(1.0 / np.median(steps)), "time stamps"
    evidence, rescale = _settle_units(values, t, rate_hz, chosen, problems)
    if rescale:
        # the files' samples in the unit the data tell, then on the time base again: the same
        # numbers as with that unit given as an option
        for s, factor in rescale.items():
            series[chosen[s].path].values[s] = series[chosen[s].path].values[s] * factor
        al, values, units = _on_time_base(series, chosen)
    layouts = sorted({chosen[s].layout for s in chosen})
    reading.recording = Recording(
        gyr=values["gyr"], acc=values["acc"], mag=values.get("mag"), rate_hz=rate_hz, t_s=t,
        units={k: units[k] for k in ("gyr", "acc", "mag") if k in values},
        name=name or Path(gyro.path).stem, source=where if folder else gyro.path, unit_evidence=evidence,
        format=" + ".join(map(_layout_name, layouts)) + " session", rate_from=rate_from)


def _on_time_base(series, chosen):
    """``(alignment, values, units)``: the sensors of the chosen files on the gyroscope's time
    stamps (:func:`coahrs.io.timebase.align`), sensor → samples and their unit."""
    gyro = series[chosen["gyr"].path]
    others = [p for p in series if p != gyro.path]
    al = align(gyro.t_s, [(series[p].t_s, np.column_stack([series[p].values[s] for s in SENSORS
                                                           if s in series[p].values])) for p in others],
               names=[gyro.path] + others)
    values = {s: v[al.start:al.stop] for s, v in gyro.values.items()}
    units = dict(gyro.units)
    for p, v in zip(others, al.values):
        k = 0
        for s in SENSORS:
            if s in series[p].values:
                if chosen.get(s) is not None and chosen[s].path == p:
                    values[s] = np.ascontiguousarray(v[:, k:k + 3])
                    units[s] = series[p].units[s]
                k += 3
    return al, values, units


def _layout_name(layout) -> str:
    """The name of a file's layout in what is shown: the vendor's, else "CSV"."""
    return "CSV" if layout == "columns" else layout


def _settle_units(values, t, rate_hz, chosen, problems):
    """The units of the sensors' files settled by the data on one time base (the policy of
    :func:`coahrs.io.unit_policy.settle_units`): ``(unit_evidence, rescale)``, ``rescale`` the
    factor (sensor → float) of each sensor whose unit that changes."""
    cut = RATE_STEPS
    declared = {s: (chosen[s].sensors[s][1], chosen[s].unit_from.get(s, "assumed")) for s in values}
    file_units = {"gyr": values["gyr"][:cut] / GYR_SCALE[declared["gyr"][0]],
                  "acc": values["acc"][:cut] / ACC_SCALE[declared["acc"][0]]}
    mag = values["mag"][:cut] if "mag" in values else None
    file_mag = declared.get("mag", (None,))[0]
    if file_mag in MAG_TO_UT:
        # checked as read, in µT: the field's norm tells µT, nT and gauss apart, not tesla
        declared["mag"] = ("uT", declared["mag"][1])
    # a warning for the caller of read_session: from _settle_units, _read, read_session_into, read_session
    settled, evidence = settle_units(file_units["gyr"], file_units["acc"], rate_hz, t[:cut], mag, declared,
                                     {s: chosen[s].path for s in values}, problems=problems, stacklevel=5)
    if file_mag in MAG_TO_UT:
        evidence["mag"]["file_unit"] = file_mag
    rescale = {s: scale[settled[s][0]] / scale[declared[s][0]] for s, scale in (("gyr", GYR_SCALE), ("acc", ACC_SCALE))
               if settled[s][0] != declared[s][0]}
    return evidence, rescale
