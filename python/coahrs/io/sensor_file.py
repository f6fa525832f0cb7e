"""One file of one sensor (or of gyroscope and accelerometer together): which sensor it holds, in
which unit, on which clock, and its samples in coahrs units.

Apps and loggers that write one file per sensor, and how their files are recognised:

phyphox (CSV export of an experiment, one file per sensor)
    ``"Time (s)","X (rad/s)","Y (rad/s)","Z (rad/s)"`` (older versions) or ``"Time (s)",
    "Gyroscope x (rad/s)",...`` / ``"Acceleration x (m/s^2)"`` / ``"Magnetic Field x (µT)"``
    (newer ones), an ``"Absolute ..."`` column ignored; comma, tab or semicolon with decimal comma
    as the export dialog offers.  Time in seconds from the start of the experiment, the same for
    all the sensors of one experiment.  The sensor comes from the unit of the axes (rad/s,
    m/s², µT).  A file of linear acceleration (name or column with ``Linear``: gravity removed) is
    no accelerometer.
Sensor Logger (Kelvin Choi; zipped CSV export, awesome-sensor-logger UNITS.md)
    ``time,seconds_elapsed,z,y,x`` in every file; ``time`` is Unix time in ns.  The sensor comes
    from the file name: ``Gyroscope.csv`` (rad/s), ``TotalAcceleration.csv`` (m/s², gravity
    included: the specific force, Android's sign), ``Magnetometer.csv`` (µT); the uncalibrated
    ``GyroscopeUncalibrated.csv``/``MagnetometerUncalibrated.csv`` give way to the calibrated
    files.  ``Accelerometer.csv`` is acceleration *without* gravity (user acceleration) and is
    never taken as the accelerometer; ``Gravity.csv``, ``Orientation.csv``, ``Location.csv``...
    hold no sensor coahrs uses.
MbientLab MetaWear (MetaBase CSV, one file per sensor)
    ``epoch (ms),time (-13:00),elapsed (s),x-axis (g),y-axis (g),z-axis (g)``, gyroscope
    ``x-axis (deg/s)``, magnetometer ``x-axis (T)`` (tesla, converted to µT); the file name holds
    ``Accelerometer``/``Gyroscope``/``Magnetometer``.  Time from ``epoch (ms)`` (Unix ms).
x-IMU3 (x-IMU3 GUI data logger)
    ``Inertial.csv``: ``Timestamp (us),Gyroscope X (deg/s),...,Accelerometer X (g),...``
    (gyroscope and accelerometer), ``Magnetometer.csv``: ``Timestamp (us),X (a.u.),...``.
Any other CSV of one sensor
    A time column (``time``, ``timestamp``, ``t_ms``... as for :func:`coahrs.io.read_recording`)
    and three axes named as the roles (``gx, gy, gz``, ``acc_x [g]``...) or ``X (unit)``; the
    sensor from the names or the unit, else from the file name (``gyro``, ``acc``, ``mag``).

A file's ``time`` becomes seconds (each file in its own unit); the values become rad/s, m/s²
and, for the field, µT where the unit is a multiple of the tesla or gauss (else kept).
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Optional, Tuple

import numpy as np

from .clock import Clock
from .columns import ACC_SCALE, GYR_SCALE, GROUP_TITLE, TIME_SCALE, canon_unit, found, role_and_unit
from .errors import RecordingError
from .repeats import Repeats
from .preamble import split_fields
from .text import open_text, sniff_text, text_encoding

__all__ = ["SENSORS", "MAG_TO_UT", "SensorFile", "SensorSeries", "NotASensorFile", "identify", "read_sensor_file"]

#: The sensors a per-sensor file can hold: gyroscope, accelerometer, magnetometer.
SENSORS = ("gyr", "acc", "mag")

#: µT per unit of a magnetometer column, for the units that are multiples of the tesla or gauss.
MAG_TO_UT = {"uT": 1.0, "T": 1e6, "mT": 1e3, "nT": 1e-3, "G": 100.0, "mG": 0.1}

# Sensor Logger: file stem (lower case) -> (sensor, rank, unit); rank 1 gives way to rank 0.
_SENSOR_LOGGER = {"gyroscope": ("gyr", 0, "rad/s"), "gyroscopeuncalibrated": ("gyr", 1, "rad/s"),
                  "totalacceleration": ("acc", 0, "m/s2"),
                  "magnetometer": ("mag", 0, "uT"), "magnetometeruncalibrated": ("mag", 1, "uT")}
_SENSOR_LOGGER_COLUMNS = {"time", "seconds_elapsed", "x", "y", "z"}
# Words of a file name that say which sensor it holds (MetaWear "..._Gyroscope_25.000Hz_...").
_NAME_WORDS = (("gyr", ("gyro",)), ("acc", ("accel", "acc")), ("mag", ("magnet", "mag")))
# An axis column with the unit in brackets: phyphox "X (rad/s)", MetaWear "x-axis (g)".
_AXIS = re.compile(r"^\s*(?P<axis>[xyz])(?:[-_ ]?axis)?\s*[\[\(](?P<unit>[^\]\)]*)[\]\)]\s*$", re.IGNORECASE)
_LINEAR = re.compile(r"linear|user", re.IGNORECASE)
# The unit axes whose names carry none (``gx``, ``acc_x``) are read in until the data tell theirs
# (:func:`coahrs.io.unit_policy.settle_units`; source "assumed"), as for read_recording.
_DEFAULT_UNIT = {"gyr": "rad/s", "acc": "m/s2", "mag": "unknown"}


@dataclass
class SensorFile:
    """What a per-sensor file holds, from its name and columns (no data read yet).

    Attributes
    ----------
    path : str
        The file.
    sensors : dict of str to (tuple of three str, str)
        Sensor (``"gyr"``, ``"acc"``, ``"mag"``) → its x, y, z columns and their unit.
    time : (str, float)
        The time column and seconds per unit.
    rank : int
        0, or 1 for a file that gives way to another of the same sensor (uncalibrated).
    layout : str
        Whose layout the file has ("phyphox", "Sensor Logger", "MetaWear", "x-IMU3", "columns":
        none of these).
    unit_from : dict of str to str
        Sensor → where its unit comes from: "column name", "Sensor Logger" (the unit the
        vendor's documented layout fixes), "option", or "assumed" (nothing declares it: the
        unit of ``sensors`` is a default for the data to confirm or correct).
    """

    path: str
    sensors: Dict[str, Tuple[Tuple[str, str, str], str]]
    time: Tuple[str, float]
    rank: int = 0
    layout: str = "columns"
    unit_from: Dict[str, str] = field(default_factory=dict)


@dataclass
class SensorSeries:
    """The samples of a per-sensor file in coahrs units.

    Attributes
    ----------
    path : str
        The file.
    t_s : numpy.ndarray, shape (N,)
        Time stamps in seconds, strictly increasing (the file's own clock, converted).
    values : dict of str to numpy.ndarray, shape (N, 3)
        Sensor → samples: gyroscope rad/s, accelerometer m/s², magnetometer in ``units["mag"]``.
    units : dict of str to str
        Sensor → unit of ``values``.
    """

    path: str
    t_s: np.ndarray
    values: Dict[str, np.ndarray]
    units: Dict[str, str] = field(default_factory=dict)

    @property
    def span(self) -> str:
        """The time span, for messages: ``"10.000 s to 19.990 s"``."""
        if len(self.t_s) == 0:
            return "no samples"
        return f"{_clock(self.t_s[0])} to {_clock(self.t_s[-1])}"


def _clock(t) -> str:
    return f"{float(t):.3f} s"


class NotASensorFile(Exception):
    """A file of an export that holds no sensor coahrs uses (``why`` says what it holds)."""

    def __init__(self, why):
        super().__init__(why)
        self.why = why


def _read_header(path):
    """The column names of a text file and how to read it: ``(names, sniff, encoding)``."""
    encoding = text_encoding(path)
    sniff = sniff_text(path, encoding)
    sep = sniff.sep
    names = split_fields(sniff.header, sep)
    names = [n.strip().lstrip("#").strip() if sniff.hashed and i == 0 else n.strip() for i, n in enumerate(names)]
    return names, sniff, encoding


def _name_sensor(path) -> Optional[str]:
    """The sensor the file name speaks of (``Gyroscope.csv``, ``..._Accelerometer_12.5Hz...``), or None."""
    stem = Path(path).stem.lower()
    hits = [s for s, words in _NAME_WORDS if any(w in stem for w in words)]
    if stem.startswith("inertial"):
        return None
    return hits[0] if len(hits) == 1 else None


def _time_column(path, names, prefer=()):
    """``(column, seconds per unit)`` of the time column: one of ``prefer`` first, else a column
    whose name is a time (``Time (s)``, ``Timestamp (us)``, ``time_ms``), unit from the name."""
    for want, scale in prefer:
        for n in names:
            if n.strip().lower() == want:
                return n, scale
    times = []
    for n in names:
        parsed = role_and_unit(n)
        if parsed and parsed[0] == "time":
            unit = parsed[1] or "s"
            if unit in TIME_SCALE:
                times.append((n, TIME_SCALE[unit]))
    if not times:
        raise RecordingError(path, f"no time column (looked for time/timestamp/Time (s)/epoch (ms)/...; found: "
                                   f"{found(names)}); per-sensor files are put on one time base by their time stamps")
    return times[0]


def identify(path, unit_options=None) -> SensorFile:
    """Which sensor(s) the per-sensor file ``path`` holds, from its header and name.

    ``unit_options`` (sensor → unit, from ``gyr_unit``/``acc_unit``) replaces the unit the file
    declares or the default, with the source "option".

    Raises
    ------
    NotASensorFile
        For a file of an export that holds no sensor coahrs uses (Sensor Logger's
        ``Gravity.csv``, acceleration without gravity): a folder skips it, a list of files refuses it.
    RecordingError
        For a file that cannot be read, or whose columns hold no sensor.
    """
    path = str(path)
    names, _, _ = _read_header(path)
    lower = {n.lower() for n in names}
    stem = Path(path).stem
    key = re.sub(r"[^a-z]", "", stem.lower())
    if _SENSOR_LOGGER_COLUMNS <= lower:
        if key not in _SENSOR_LOGGER:
            if key == "accelerometer":
                raise NotASensorFile("Sensor Logger's Accelerometer.csv is acceleration without gravity; the "
                                     "accelerometer (specific force, gravity included) is TotalAcceleration.csv")
            raise NotASensorFile(f"a Sensor Logger file of {stem}, no gyroscope, accelerometer or magnetometer")
        sensor, rank, unit = _SENSOR_LOGGER[key]
        cols = tuple(next(n for n in names if n.lower() == a) for a in "xyz")
        return _optioned(SensorFile(path, {sensor: (cols, unit)}, _time_column(path, names, (("time", 1e-9),)),
                                    rank, "Sensor Logger", {sensor: "Sensor Logger"}), unit_options)
    if _LINEAR.search(stem) or any(_LINEAR.search(n) and _names_an_axis(n) for n in names):
        raise NotASensorFile("linear acceleration (gravity removed) is no accelerometer: coahrs needs the "
                             "specific force, gravity included (phyphox: Accelerometer.csv, 'Acceleration with g')")
    sensors: Dict[str, Tuple[Tuple[str, str, str], str]] = {}
    unit_from: Dict[str, str] = {}
    # by the column names: x-IMU3 "Gyroscope X (deg/s)", phyphox "Gyroscope x (rad/s)", "gx"...
    by_role: Dict[str, Dict[str, Tuple[str, Optional[str]]]] = {}
    for n in names:
        parsed = role_and_unit(n)
        if parsed and parsed[0].split("_")[0] in SENSORS:
            group, axis = parsed[0].split("_")
            by_role.setdefault(group, {}).setdefault(axis, (n, parsed[1]))
    for group, axes in by_role.items():
        if sorted(axes) != ["x", "y", "z"]:
            continue
        units = {u for _, u in axes.values()}
        if len(units) > 1:
            raise RecordingError(path, f"the {GROUP_TITLE[group]} columns disagree on the unit ("
                                       + ", ".join(f"{c}: {u}" for c, u in axes.values()) + ")")
        unit = units.pop()
        sensors[group] = (tuple(axes[a][0] for a in "xyz"), unit or _DEFAULT_UNIT[group])
        unit_from[group] = "column name" if unit else "assumed"
    # the vendor by the time column: phyphox "Time (s)", x-IMU3 "Timestamp (us)" (shown, not relied on)
    lower_names = [n.strip().lower() for n in names]
    layout = "phyphox" if "time (s)" in lower_names else "x-IMU3" if "timestamp (us)" in lower_names else "columns"
    if not sensors:
        # three axes with a unit: phyphox "X (rad/s)", MetaWear "x-axis (deg/s)"
        axes = {}
        for n in names:
            m = _AXIS.match(n)
            if m:
                axes.setdefault(m.group("axis").lower(), (n, canon_unit(m.group("unit"))))
        if sorted(axes) == ["x", "y", "z"]:
            units = {u for _, u in axes.values()}
            if len(units) > 1:
                raise RecordingError(path, "the axes disagree on the unit ("
                                           + ", ".join(f"{c}: {u}" for c, u in axes.values()) + ")")
            unit = units.pop()
            group = _sensor_of_unit(unit) or _name_sensor(path)
            if group is None:
                raise RecordingError(path, f"cannot tell which sensor the axes in {unit!r} are, from the unit or "
                                           f"the file name; name the file after its sensor (gyroscope.csv, "
                                           f"accelerometer.csv, magnetometer.csv)")
            sensors[group] = (tuple(axes[a][0] for a in "xyz"), unit)
            unit_from[group] = "column name"
            layout = "MetaWear" if "epoch (ms)" in lower_names else "phyphox"
    if not sensors:
        raise RecordingError(path, f"holds no gyroscope, accelerometer or magnetometer axes (looked for "
                                   f"gyr_x/Gyroscope X (deg/s)/X (rad/s)/x-axis (g)/... and Sensor Logger's "
                                   f"time,seconds_elapsed,z,y,x; found: {found(names)})")
    hinted = _name_sensor(path)
    if hinted is not None and len(sensors) == 1 and hinted not in sensors:
        held = next(iter(sensors))
        raise RecordingError(path, f"the file name says {GROUP_TITLE[hinted]} but the columns hold the "
                                   f"{GROUP_TITLE[held]} ({', '.join(sensors[held][0])} in {sensors[held][1]})")
    for group, (cols, unit) in sensors.items():
        if (unit_options or {}).get(group):
            continue
        if group == "gyr" and unit not in GYR_SCALE or group == "acc" and unit not in ACC_SCALE:
            raise RecordingError(path, f"unknown {GROUP_TITLE[group]} unit {unit!r} (known: "
                                       f"{', '.join(GYR_SCALE if group == 'gyr' else ACC_SCALE)})", column=cols[0])
    time = _time_column(path, names, (("epoch (ms)", 1e-3),))
    return _optioned(SensorFile(path, sensors, time, 0, layout, unit_from), unit_options)


def _optioned(ident: SensorFile, unit_options) -> SensorFile:
    """``ident`` with the units of ``unit_options`` (sensor → unit) for the sensors it holds."""
    for group, unit in (unit_options or {}).items():
        if unit and group in ident.sensors:
            ident.sensors[group] = (ident.sensors[group][0], unit)
            ident.unit_from[group] = "option"
    return ident


def _names_an_axis(name) -> bool:
    return bool(_AXIS.match(name)) or bool(re.search(r"\b[xyz]\b", name, re.IGNORECASE))


def _sensor_of_unit(unit) -> Optional[str]:
    if unit in GYR_SCALE:
        return "gyr"
    if unit in ACC_SCALE:
        return "acc"
    if unit in MAG_TO_UT:
        return "mag"
    return None


def read_sensor_file(ident: SensorFile, repeated_times=None) -> SensorSeries:
    """The samples of an identified per-sensor file, in coahrs units, time in seconds.

    Empty cells are missing values (NaN).  Time stamps that repeat or go back follow
    ``repeated_times`` as for :func:`coahrs.io.read_recording`; text in a column in use is a
    RecordingError naming the line and column.
    """
    import pandas as pd

    path = ident.path
    names, sniff, encoding = _read_header(path)
    first_line = sniff.skip + 2 + len(sniff.unit_rows)
    kw = dict(sep=sniff.sep, decimal=sniff.decimal, header=0, index_col=False, skip_blank_lines=False,
              dtype=str, keep_default_na=False)
    if sniff.unit_rows:
        kw["skiprows"] = list(range(1, 1 + len(sniff.unit_rows)))
    try:
        with open_text(path, encoding) as fh:
            for _ in range(sniff.skip):
                fh.readline()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", pd.errors.ParserWarning)
                df = pd.read_csv(fh, **kw)
    except (pd.errors.ParserError, ValueError, UnicodeDecodeError) as exc:
        raise RecordingError(path, f"cannot parse the file: {str(exc).strip().splitlines()[-1]}") from None
    except pd.errors.EmptyDataError:
        raise RecordingError(path, "empty file") from None
    df.columns = names[:len(df.columns)] + [str(c) for c in df.columns[len(names):]]
    used = [ident.time[0]] + [c for cols, _ in ident.sensors.values() for c in cols]
    blank = np.all([df[c].str.strip().to_numpy() == "" for c in used], axis=0) if len(df) else np.zeros(0, bool)
    lines = first_line + np.flatnonzero(~blank)
    df = df[~blank]
    if len(df) == 0:
        raise RecordingError(path, f"no data rows after the column header (line {sniff.skip + 1})")

    def number(col) -> np.ndarray:
        text = df[col].str.strip()
        if sniff.decimal == ",":
            text = text.str.replace(",", ".", regex=False)
        vals = pd.to_numeric(text.replace("", np.nan), errors="coerce").to_numpy(dtype=np.float64)
        bad = np.isnan(vals) & (text.to_numpy() != "") & ~text.str.lower().isin(["nan"]).to_numpy()
        if bad.any():
            j = int(np.argmax(bad))
            raise RecordingError(path, f"not a number: {df[col].iloc[j].strip()!r}", line=int(lines[j]), column=col)
        return vals

    col, scale = ident.time
    text = df[col].str.strip()
    if text.str.fullmatch(r"[-+]?\d+").all():
        raw_time = text.astype(np.int64).to_numpy()          # Unix ns: exact before the scaling
        time = raw_time.astype(np.float64)
    else:
        raw_time = time = number(col)
    part = {"n": len(df), "start": 0, "lines": lines, "time": raw_time, "extra": {}}
    units = {}
    for group, (cols, unit) in ident.sensors.items():
        v = np.column_stack([number(c) for c in cols])
        if group == "gyr":
            v, unit = v * GYR_SCALE[unit], "rad/s"
        elif group == "acc":
            v, unit = v * ACC_SCALE[unit], "m/s2"
        elif unit in MAG_TO_UT:
            v, unit = v * MAG_TO_UT[unit], "uT"
        part[group] = np.ascontiguousarray(v)
        units[group] = unit
    clock = Clock(path, col, "plain", scale, ordered=False)
    part["t_s"] = clock({"time": time, "lines": lines, "start": 0})
    if isinstance(raw_time, np.ndarray) and raw_time.dtype.kind == "i" and scale != 1.0:
        # integer stamps (Unix ns): whole seconds and the rest apart, for float64's last digits
        per = round(1.0 / scale)
        if math.isclose(per * scale, 1.0):
            part["t_s"] = (raw_time // per).astype(np.float64) + (raw_time % per) * scale
    repeats = Repeats(path, col, repeated_times)
    part = repeats(part)
    repeats.finish()
    return SensorSeries(path=path, t_s=part["t_s"], values={g: part[g] for g in ident.sensors}, units=units)
