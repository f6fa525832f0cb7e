"""Recordings in, orientations out: the data structure, the readers and the writers.

A :class:`Recording` holds gyroscope, accelerometer and magnetometer arrays in coahrs units
(rad/s, m/s² of specific force, any unit for the field), the nominal sampling rate, the time
stamps when the file has them, and optionally a reference attitude with the earth frame it is
expressed in and a mask of the samples that count for errors.

Reading
-------
:func:`read_recording` reads a whole file, :func:`iter_recording` the same data in consecutive
chunks without loading the file (concatenating the chunks gives exactly what
:func:`read_recording` returns).  Formats:

``csv``
    Generic CSV/TSV/whitespace text with one header line, columns found by their names
    (``gyr_x``/``Gyr_X``/``gyro_x``/``gx``/``wx``..., ``acc_x``/``ax``..., ``mag_x``/``mx``...,
    ``time``/``timestamp``/``t``..., ``quat_w..quat_z``/``q0..q3``/``qw..qz``); a unit suffix in
    the name (``gyr_x_deg_s``, ``acc_x_g``, ``gyr_x [deg/s]``, ``time_ms``) sets the unit.
``xsens``
    MT Manager text/CSV exports: a block of ``//`` header lines (``// Update Rate: 100.0Hz``,
    ``// Coordinate system: ENU``...), then ``PacketCounter  SampleTimeFine  Acc_X ... Quat_q3``.
``broad``
    One trial of the BROAD benchmark (HDF5).
``parquet``, ``npz``
    Written by :func:`write_recording` (lossless); Parquet files from elsewhere are read with the
    same column detection as CSV.

Every problem with a file raises :class:`RecordingError`, whose message starts with the place:
``"{path}:{line}:{column}: {problem}"`` (line 1-based as in a text editor, header lines counted;
line and column only where known).  Data that contradict the declared or assumed unit give a
:class:`UnitWarning`.

An empty or ``NaN`` cell of a sensor column is a missing value: NaN in the arrays, a sample the
observer skips (flags ``NO_ACC``, ``NO_MAG``, ``BAD_GYR``); in a quaternion column, a NaN row of
``reference``.  ``inf`` (and a number past the float64 range) reads as infinite, which the observer
treats alike.  Anything else is a :class:`RecordingError`: text in a number column, a time stamp
that is missing, not finite or not increasing, a row with fewer fields than the columns in use or
with more than the header (beyond empty ones: a trailing delimiter), a rate in the file that is
not a positive number, arrays of the wrong shape or dtype in a binary file, a damaged file.

Writing
-------
:func:`write_recording` (``.npz``, ``.parquet``), :func:`write_orientation` and the chunked
:class:`OrientationWriter` (``.csv``, ``.parquet``, ``.h5``/``.hdf5``; columns ``time_s, q_w,
q_x, q_y, q_z, roll_deg, pitch_deg, yaw_deg`` and optional error columns), read back with
:func:`read_orientation`.  Every writer writes a temporary file in the target's folder and renames
it into place, so a crash never leaves a half-written file.
"""

from __future__ import annotations

import json
import lzma
import math
import os
import re
import warnings
import zipfile
import zlib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Dict, Iterator, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from .files import AtomicPath, temp_path
from .frames import FRAMES, STANDARD_GRAVITY, euler_from_quat, quat_from_euler

__all__ = [
    "Recording",
    "RecordingError",
    "UnitWarning",
    "read_recording",
    "iter_recording",
    "write_recording",
    "write_orientation",
    "OrientationWriter",
    "read_orientation",
    "ORIENTATION_COLUMNS",
    "ROLES",
    "read_broad",
    "read_npz",
    "write_npz",
    "example_recording",
]

#: A time step longer than this many nominal steps is reported in :attr:`Recording.gaps`.
GAP_FACTOR = 1.5

#: Without a rate from an option or from the file, the nominal rate is 1 / median of the first
#: this many time steps, so that :func:`iter_recording` finds the same rate as
#: :func:`read_recording` without reading the whole file first.
RATE_STEPS = 100_000

#: Columns of an orientation file, in order (error columns follow).
ORIENTATION_COLUMNS = ("time_s", "q_w", "q_x", "q_y", "q_z", "roll_deg", "pitch_deg", "yaw_deg")

#: Roles a file column can play (keys of the ``columns`` option of :func:`read_recording`).
ROLES = ("time",
         "gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z", "mag_x", "mag_y", "mag_z",
         "quat_w", "quat_x", "quat_y", "quat_z", "mask")

_FORMATS = ("auto", "csv", "xsens", "broad", "parquet", "npz")
_TIME_SCALE = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_GYR_SCALE = {"rad/s": 1.0, "deg/s": math.pi / 180.0}
_ACC_SCALE = {"m/s2": 1.0, "g": STANDARD_GRAVITY, "mg": STANDARD_GRAVITY * 1e-3}
_TEXT_SUFFIXES = (".csv", ".tsv", ".txt", ".dat")
_DEFAULT_CHUNK = 1_000_000


# ---------------------------------------------------------------------------------------------
# The data structure and the errors
# ---------------------------------------------------------------------------------------------


def _find_gaps(t_s, rate_hz, t_before=None) -> List[Tuple[int, float]]:
    """``(index, dt)`` for every step ``t[index] - t[index-1]`` over ``GAP_FACTOR / rate_hz``.

    With ``t_before`` (the time of the sample before ``t_s[0]``) index 0 can be a gap too.
    """
    t = np.asarray(t_s, dtype=np.float64)
    if t.size == 0 or not rate_hz or not np.isfinite(rate_hz):
        return []
    if t_before is None:
        d, first = np.diff(t), 1
    else:
        d, first = np.diff(t, prepend=t_before), 0
    idx = np.flatnonzero(d > GAP_FACTOR / float(rate_hz))
    return [(int(i) + first, float(d[i])) for i in idx]


@dataclass
class Recording:
    """One IMU recording in coahrs units.

    Attributes
    ----------
    gyr : numpy.ndarray, shape (N, 3)
        Angular rate, rad/s, sensor axes.
    acc : numpy.ndarray, shape (N, 3)
        Specific force, m/s² (at rest the axis pointing up reads +9.81).
    mag : numpy.ndarray, shape (N, 3), or None
        Magnetic field in any unit (see ``units["mag"]``).
    rate_hz : float
        Nominal sampling rate: from the ``rate_hz`` option, from the file, or
        1 / median of the time steps (the first :data:`RATE_STEPS` of them).
    reference : numpy.ndarray, shape (N, 4), or None
        Reference attitude ``[w, x, y, z]``, sensor → earth, NaN rows where missing.
    reference_frame : str
        Earth frame of ``reference`` ("ENU", "NED" or "NWU").
    mask : numpy.ndarray of bool, shape (N,), or None
        Samples that count for errors.
    name : str
        Short name (by default the file name without its suffix).
    extra : dict of str to numpy.ndarray
        Any other numeric per-sample columns of the file, by their column name.
    t_s : numpy.ndarray, shape (N,), or None
        Time stamps in seconds, strictly increasing, where the file has them.
    units : dict of str to str
        Units of the arrays: ``{"gyr": "rad/s", "acc": "m/s2", "mag": ...}`` (the magnetometer
        keeps the unit of the file: "uT", "a.u." for Xsens, "unknown" where the file does not say).
    source : str
        Path the recording was read from ("" if it was not read from a file).
    gaps : list of (int, float)
        ``(index, dt_s)`` for every time step ``t_s[index] - t_s[index - 1]`` longer than
        ``GAP_FACTOR`` (1.5) nominal steps.  Gaps are reported, never smoothed over: pass
        :meth:`dt_s` to the filter.  Left at None, it is computed from ``t_s`` and ``rate_hz``.
    """

    gyr: np.ndarray
    acc: np.ndarray
    mag: Optional[np.ndarray]
    rate_hz: float
    reference: Optional[np.ndarray] = None
    reference_frame: str = "ENU"
    mask: Optional[np.ndarray] = None
    name: str = ""
    extra: dict = field(default_factory=dict)
    t_s: Optional[np.ndarray] = None
    units: dict = field(default_factory=lambda: {"gyr": "rad/s", "acc": "m/s2"})
    source: str = ""
    gaps: Optional[list] = None

    def __post_init__(self):
        self.units = dict(self.units)
        if self.mag is not None:
            self.units.setdefault("mag", "unknown")
        if self.gaps is None:
            self.gaps = _find_gaps(self.t_s, self.rate_hz) if self.t_s is not None else []

    def __len__(self) -> int:
        return int(self.gyr.shape[0])

    @property
    def duration_s(self) -> float:
        """Duration in seconds: last minus first time stamp plus one nominal step, or N / rate."""
        if self.t_s is not None and len(self) > 0:
            return float(self.t_s[-1] - self.t_s[0]) + 1.0 / self.rate_hz
        return len(self) / self.rate_hz

    def dt_s(self) -> Optional[np.ndarray]:
        """Per-sample time steps from :attr:`t_s`.

        Returns
        -------
        numpy.ndarray, shape (N,), or None
            ``dt[i] = t_s[i] - t_s[i - 1]`` and ``dt[0] = dt[1]`` (``1 / rate_hz`` for a single
            sample); None when the recording has no time stamps (use ``1 / rate_hz``).
        """
        if self.t_s is None:
            return None
        t = np.asarray(self.t_s, dtype=np.float64)
        if t.size == 0:
            return np.empty(0)
        if t.size == 1:
            return np.array([1.0 / self.rate_hz])
        from .observer import time_steps

        return time_steps(t)

    def slice(self, start=None, stop=None) -> "Recording":
        """The samples ``start:stop`` (Python slice rules) as a new Recording.

        All per-sample arrays (``extra`` included) are sliced, ``t_s`` is kept (not shifted to
        zero), and ``gaps`` keeps the gaps inside the slice, re-indexed.
        """
        n = len(self)
        i0, i1, _ = slice(start, stop).indices(n)
        i1 = max(i1, i0)

        def cut(a):
            return None if a is None else a[i0:i1]

        extra = {k: (v[i0:i1] if np.ndim(v) >= 1 and len(v) == n else v) for k, v in self.extra.items()}
        gaps = [(i - i0, dt) for i, dt in self.gaps if i0 < i < i1]
        return replace(self, gyr=cut(self.gyr), acc=cut(self.acc), mag=cut(self.mag),
                       reference=cut(self.reference), mask=cut(self.mask), t_s=cut(self.t_s),
                       extra=extra, units=dict(self.units), gaps=gaps)


class RecordingError(ValueError):
    """A file that cannot be read as a recording (or orientation file).

    The message starts with the place of the problem: ``"{path}:{line}:{column}: {problem}"``,
    where ``line`` (1-based, as in a text editor, header lines counted) and ``column`` (the
    column's name) appear only where known, e.g. ``data.csv:17:gyr_y: not a number: 'abc'``.

    Parameters
    ----------
    path : str or os.PathLike
        The file (or, with ``problem`` left out, the whole message).
    problem : str, optional
        What is wrong.
    line : int, optional
        1-based line number.
    column : str, optional
        Column name.
    """

    def __init__(self, path, problem=None, *, line=None, column=None):
        if problem is None:
            self.path, self.problem = None, str(path)
            super().__init__(str(path))
        else:
            self.path, self.problem = str(path), problem
            loc = self.path
            if line is not None:
                loc += f":{line}"
            if column is not None:
                loc += f":{column}"
            super().__init__(f"{loc}: {problem}")
        self.line, self.column = line, column

    def __reduce__(self):
        if self.path is None:
            return (type(self), (self.problem,))
        return (_rebuild_error, (type(self), self.path, self.problem, self.line, self.column))


def _rebuild_error(cls, path, problem, line, column):
    return cls(path, problem, line=line, column=column)


class UnitWarning(UserWarning):
    """The data look like another unit than the declared or assumed one."""


# ---------------------------------------------------------------------------------------------
# Column names: roles and units
# ---------------------------------------------------------------------------------------------

_GROUP_WORDS = {
    "gyr": ("gyr", "gyro", "gyros", "gyroscope", "g", "w", "omega", "angvel", "angularvelocity",
            "angularrate"),
    "acc": ("acc", "accel", "accl", "accelerometer", "acceleration", "a"),
    "mag": ("mag", "magn", "magnetometer", "magnetic", "magneticfield", "m"),
}
_QUAT_WORDS = ("quat", "q", "quaternion", "quatq", "refquat", "optquat", "orientation")
_QUAT_PARTS = {"w": "w", "x": "x", "y": "y", "z": "z", "0": "w", "1": "x", "2": "y", "3": "z"}
_TIME_WORDS = ("time", "timestamp", "timestamps", "t", "times", "sampletime")
_MASK_WORDS = ("mask", "movement")

_LOOKED_FOR = {
    "gyr": "gyr_x/Gyr_X/gyro_x/gx/GyrX/wx/omega_x/gyr_x_deg_s/...",
    "acc": "acc_x/Acc_X/accel_x/ax/AccX/acc_x_g/...",
    "mag": "mag_x/Mag_X/magn_x/mx/...",
    "time": "time/timestamp/t/time_s/time_ms/timestamp_us/...",
}
_GROUP_TITLE = {"gyr": "gyroscope", "acc": "accelerometer", "mag": "magnetometer", "quat": "reference quaternion"}

_NAME_TO_ROLE: Dict[str, str] = {}
for _group, _words in _GROUP_WORDS.items():
    for _w in _words:
        for _axis in "xyz":
            _NAME_TO_ROLE[_w + _axis] = f"{_group}_{_axis}"
for _w in _QUAT_WORDS:
    for _part, _comp in _QUAT_PARTS.items():
        _NAME_TO_ROLE.setdefault(_w + _part, f"quat_{_comp}")
for _w in _TIME_WORDS:
    _NAME_TO_ROLE[_w] = "time"
for _w in _MASK_WORDS:
    _NAME_TO_ROLE[_w] = "mask"

# Unit suffixes written as name tokens (gyr_x_deg_s, acc_x_g, time_ms), longest first.
_SUFFIX_UNITS = [
    (("deg", "per", "s"), "deg/s"), (("rad", "per", "s"), "rad/s"), (("m", "s", "2"), "m/s2"),
    (("deg", "s"), "deg/s"), (("deg", "sec"), "deg/s"), (("rad", "s"), "rad/s"), (("rad", "sec"), "rad/s"),
    (("m", "s2"), "m/s2"), (("m", "ss"), "m/s2"),
    (("degs",), "deg/s"), (("dps",), "deg/s"), (("degps",), "deg/s"), (("rads",), "rad/s"), (("radps",), "rad/s"),
    (("ms2",), "m/s2"), (("mps2",), "m/s2"), (("g",), "g"), (("mg",), "mg"),
    (("ut",), "uT"), (("nt",), "nT"), (("gauss",), "G"), (("mgauss",), "mG"), (("au",), "a.u."),
    (("s",), "s"), (("sec",), "s"), (("ms",), "ms"), (("us",), "us"), (("ns",), "ns"),
]
_UNIT_ALIASES = {
    "deg/s": "deg/s", "deg/sec": "deg/s", "dps": "deg/s", "degs": "deg/s", "degps": "deg/s", "degs-1": "deg/s",
    "rad/s": "rad/s", "rad/sec": "rad/s", "rads": "rad/s", "radps": "rad/s", "rads-1": "rad/s",
    "m/s2": "m/s2", "m/s/s": "m/s2", "ms-2": "m/s2", "m/sec2": "m/s2", "mps2": "m/s2", "ms2": "m/s2",
    "g": "g", "mg": "mg", "ut": "uT", "microtesla": "uT", "nt": "nT", "mt": "mT", "gauss": "G", "mgauss": "mG",
    "a.u.": "a.u.", "au": "a.u.", "arb": "a.u.", "arb.u.": "a.u.",
    "s": "s", "sec": "s", "secs": "s", "second": "s", "seconds": "s", "ms": "ms", "msec": "ms",
    "us": "us", "usec": "us", "ns": "ns", "nsec": "ns",
}
_GROUP_UNITS = {"gyr": ("rad/s", "deg/s"), "acc": ("m/s2", "g", "mg"), "time": tuple(_TIME_SCALE),
                "quat": (), "mask": ()}
_MAG_FROM_ACC_UNIT = {"g": "G", "mg": "mG"}   # mag_x_g is gauss, not g


def _canon_unit(text: str) -> str:
    t = (text.strip().lower().replace(" ", "").replace("°", "deg").replace("µ", "u").replace("μ", "u")
         .replace("²", "2").replace("^", "").replace("**", ""))
    return _UNIT_ALIASES.get(t, text.strip())


def _key(text: str) -> str:
    key = re.sub(r"[^0-9a-z]", "", text.lower())
    if key.startswith("imu") and key[3:] in _NAME_TO_ROLE:
        key = key[3:]
    return key


def _group_of(role: str) -> str:
    return role.split("_")[0] if role not in ("time", "mask") else role


def _parse_name(name: str) -> Optional[Tuple[str, Optional[str]]]:
    """``(role, unit)`` of a column name, or None; unit None where the name has none."""
    text = str(name).strip()
    m = re.match(r"^(?P<base>.*?)\s*[\[\(\{](?P<unit>[^\]\)\}]*)[\]\)\}]\s*$", text)
    if m and m.group("base"):
        role = _NAME_TO_ROLE.get(_key(m.group("base")))
        if role is not None:
            unit = _canon_unit(m.group("unit"))
            if role.startswith("mag"):
                unit = _MAG_FROM_ACC_UNIT.get(unit, unit)
            return role, unit
    tokens = [t for t in re.split(r"[_\s\-.]+", text.lower()) if t]
    for suffix, unit in _SUFFIX_UNITS:
        k = len(suffix)
        if len(tokens) > k and tuple(tokens[-k:]) == suffix:
            role = _NAME_TO_ROLE.get(_key("".join(tokens[:-k])))
            if role is None:
                continue
            group = _group_of(role)
            if group == "mag":
                return role, _MAG_FROM_ACC_UNIT.get(unit, unit)
            if unit in _GROUP_UNITS.get(group, ()):
                return role, unit
    role = _NAME_TO_ROLE.get(_key(text))
    return (role, None) if role is not None else None


def _found(names) -> str:
    names = [str(n) for n in names]
    if not names:
        return "no columns"
    shown = ", ".join(names[:40])
    return shown + (f", ... ({len(names)} in all)" if len(names) > 40 else "")


def _norm_option(value, name, allowed):
    if value is None:
        return None
    canon = _canon_unit(str(value))
    if canon not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(allowed)}; got {value!r}")
    return canon


# ---------------------------------------------------------------------------------------------
# Layout: which column plays which role, in which unit
# ---------------------------------------------------------------------------------------------


@dataclass
class _Layout:
    roles: Dict[str, str]                          # role -> column name
    units: Dict[str, Tuple[Optional[str], str]]    # group -> (unit in the file, where it comes from)
    time: Optional[Tuple[str, str, float]] = None  # (column, kind "plain"/"stf"/"packet", scale)
    euler: Optional[Tuple[str, str, str]] = None   # Xsens Roll, Pitch, Yaw (degrees)
    time_from: str = "file"                        # where the time unit comes from ("assumed": no unit given)
    extra: Dict[str, str] = field(default_factory=dict)   # extra key -> column name


def _detect(path, names: Sequence[str], opts: dict, *, xsens: bool = False,
            numeric: Optional[set] = None, empty: Optional[set] = None,
            defaults: Optional[dict] = None) -> _Layout:
    """Roles of the columns ``names`` (explicit ``columns`` option first, then by name)."""
    names = [str(n) for n in names]
    explicit = dict(opts.get("columns") or {})
    roles: Dict[str, str] = {}
    name_units: Dict[str, Optional[str]] = {}
    for role, col in explicit.items():
        if col not in names:
            raise RecordingError(path, f"column {col!r} (given for {role}) is not in the file; found: {_found(names)}")
        roles[role] = col
        parsed = _parse_name(col)
        name_units[role] = parsed[1] if parsed else None
    taken = set(roles.values())
    special = {}
    for col in names:
        if col in taken:
            continue
        key = _key(col)
        if xsens and key in ("packetcounter", "sampletimefine", "roll", "pitch", "yaw"):
            special[key] = col
            continue
        parsed = _parse_name(col)
        if parsed is None:
            continue
        role, unit = parsed
        if role in explicit:
            continue
        if role in roles:
            raise RecordingError(path, f"columns {roles[role]!r} and {col!r} both look like {role}; "
                                       f"pass columns={{{role!r}: ...}} to choose one")
        roles[role] = col
        name_units[role] = unit

    units: Dict[str, Tuple[Optional[str], str]] = {}
    for group in ("gyr", "acc", "mag", "quat"):
        parts = ("w", "x", "y", "z") if group == "quat" else ("x", "y", "z")
        have = [f"{group}_{p}" for p in parts if f"{group}_{p}" in roles]
        if not have:
            if group in ("gyr", "acc"):
                raise RecordingError(path, f"no {_GROUP_TITLE[group]} columns found (looked for "
                                           f"{_LOOKED_FOR[group]}, any case; found: {_found(names)}); "
                                           f"name them with columns={{'{group}_x': ..., ...}}")
            continue
        if len(have) < len(parts):
            missing = [f"{group}_{p}" for p in parts if f"{group}_{p}" not in roles]
            raise RecordingError(path, f"incomplete {_GROUP_TITLE[group]}: found "
                                       f"{', '.join(roles[r] for r in have)} but nothing for {', '.join(missing)}; "
                                       f"name the columns with columns={{{missing[0]!r}: ...}}")
        if group == "quat":
            continue
        option = opts.get(f"{group}_unit") if group in ("gyr", "acc") else None
        if option is not None:
            units[group] = (option, "option")
            continue
        found = {roles[r]: name_units.get(r) for r in have if name_units.get(r) is not None}
        distinct = sorted(set(found.values()))
        if len(distinct) > 1:
            raise RecordingError(path, f"the {_GROUP_TITLE[group]} columns disagree on the unit ("
                                       + ", ".join(f"{c}: {u}" for c, u in found.items())
                                       + f"); pass {group}_unit=")
        if distinct:
            unit = distinct[0]
            if group in ("gyr", "acc") and unit not in _GROUP_UNITS[group]:
                col = next(c for c, u in found.items() if u == unit)
                raise RecordingError(path, f"unknown {_GROUP_TITLE[group]} unit {unit!r}", column=col) from None
            units[group] = (unit, "column name")
        elif defaults and group in defaults:
            units[group] = defaults[group]
        else:
            units[group] = ({"gyr": "rad/s", "acc": "m/s2"}.get(group), "assumed")

    def usable(col):   # an Xsens counter column that has numbers (MT Manager leaves some empty)
        return (numeric is None or col in numeric) and (empty is None or col not in empty)

    time = None
    if "time" in explicit:
        time = ("plain", roles["time"])
    elif xsens and "sampletimefine" in special and usable(special["sampletimefine"]):
        time = ("stf", special["sampletimefine"])
    elif xsens and "packetcounter" in special and usable(special["packetcounter"]):
        time = ("packet", special["packetcounter"])
    elif "time" in roles:
        time = ("plain", roles["time"])
    layout_time, time_from = None, "file"
    if time is not None:
        kind, col = time
        roles.pop("time", None)
        if kind == "plain":
            unit, time_from = opts.get("time_unit"), "option"
            if unit is None:
                parsed = _parse_name(col)
                unit = parsed[1] if parsed and parsed[0] == "time" else None
                time_from = "column name" if unit else "assumed"
                unit = unit or "s"
                if unit not in _TIME_SCALE:
                    raise RecordingError(path, f"unknown time unit {unit!r}; pass time_unit= (s, ms, us, ns)",
                                         column=col)
            layout_time = (col, "plain", _TIME_SCALE[unit])
        else:
            layout_time = (col, kind, 1e-4 if kind == "stf" else 1.0)
    else:
        roles.pop("time", None)

    euler = None
    if xsens and "quat_w" not in roles and all(k in special for k in ("roll", "pitch", "yaw")):
        euler = (special["roll"], special["pitch"], special["yaw"])
    used = set(roles.values()) | ({layout_time[0]} if layout_time else set()) | set(euler or ())
    extra = {}
    for col in names:
        if col in used or col.startswith("Unnamed: "):
            continue
        if numeric is not None and col not in numeric:
            continue
        extra[col] = col
    return _Layout(roles=roles, units=units, time=layout_time, euler=euler, extra=extra, time_from=time_from)


# ---------------------------------------------------------------------------------------------
# Time stamps
# ---------------------------------------------------------------------------------------------


def _short(value) -> str:
    text = repr(value.tolist() if isinstance(value, (np.ndarray, np.generic)) else value)
    return text if len(text) <= 60 else text[:57] + "..."


def _file_rate(path, value, what) -> float:
    """A sampling rate stored in a file: one positive, finite number, else RecordingError naming ``what``."""
    v = None if isinstance(value, (str, bytes)) else np.asarray(value)
    ok = v is not None and v.shape == () and v.dtype.kind in "iuf"
    rate = float(v) if ok else math.nan
    if not (math.isfinite(rate) and rate > 0):
        raise RecordingError(path, f"{what} is not a positive number: {_short(value)}")
    return rate


def _fmt(v) -> str:
    v = float(v)
    if v.is_integer() and abs(v) < 1e16:
        return str(int(v))
    return f"{v:.15g}"


class _Clock:
    """Validates and converts a time column chunk by chunk (strictly increasing, no NaN).

    ``plain``: seconds = value × scale.  ``stf``: Xsens SampleTimeFine, 32-bit counter of 100 µs
    ticks.  ``packet``: Xsens PacketCounter, 16-bit counter of samples at the update rate.  The
    counters are unwrapped; a step of zero or of more than half the counter range backwards is
    "does not increase".
    """

    _MODULUS = {"stf": 2 ** 32, "packet": 2 ** 16}

    def __init__(self, path, column, kind, scale, rate_hz=None):
        self.path, self.column, self.kind, self.scale = path, column, kind, scale
        self.rate = None
        if kind == "packet":
            if not rate_hz:
                raise RecordingError(path, "time from PacketCounter needs the update rate: no 'Update Rate' "
                                           "in the header; pass rate_hz (--rate-hz)")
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
        if self.kind == "plain":
            # Checked in seconds: a step that overflows, or vanishes in the unit conversion, is bad too.
            t = v * self.scale if self.scale != 1.0 else v.copy()
            full = v if self.prev_raw is None else np.concatenate(([self.prev_raw], v))
            full_s = t if self.prev_s is None else np.concatenate(([self.prev_s], t))
            with np.errstate(over="ignore", invalid="ignore"):
                step = np.diff(full_s)
            back = np.flatnonzero(~((step > 0) & np.isfinite(step)))
            if back.size:
                k = int(back[0])
                j = k + (0 if self.prev_raw is None else -1) + 1
                a, b = _fmt(full[k + 1]), _fmt(full[k])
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
            self._fail(f"{self.column} is not a counter: {_fmt(v[j])}", j, raw)
        mod = self._MODULUS[self.kind]
        r = v.astype(np.int64)
        full = r if self.prev_raw is None else np.concatenate(([self.prev_raw], r))
        d = np.diff(full) % mod
        back = np.flatnonzero((d == 0) | (d >= mod // 2))
        if back.size:
            k = int(back[0])
            j = k + (0 if self.prev_raw is None else -1) + 1
            self._fail(f"time does not increase ({_fmt(full[k + 1])} after {_fmt(full[k])})", j, raw)
        start = int(r[0]) if self.prev_u is None else self.prev_u
        if self.prev_u is None:
            u = np.concatenate(([start], start + np.cumsum(d)))
        else:
            u = start + np.cumsum(d)
        self.prev_raw, self.prev_u = int(r[-1]), int(u[-1])
        return u * self.scale if self.kind == "stf" else u / self.rate


# ---------------------------------------------------------------------------------------------
# Sources: one class per format, each yields raw chunks (dicts of arrays in the file's units)
# ---------------------------------------------------------------------------------------------


@dataclass
class _Sniff:
    skip: int                  # lines before the column header
    comments: List[str]        # the comment lines among them
    comment_lines: List[int]   # their 1-based line numbers
    header: str                # the column header line
    sep: str                   # delimiter for pandas
    decimal: str
    xsens: bool
    data_lines: List[str]      # a few data lines after the header


def _open_text(path, encoding="utf-8-sig"):
    return open(path, "r", encoding=encoding, errors="replace", newline=None)


def _encoding(path) -> str:
    """UTF-8 (with or without BOM) where the start of the file decodes as such, else Latin-1."""
    with open(path, "rb") as fh:
        head = fh.read(1 << 18)
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:          # not just a character cut at the end of the block
            return "latin-1"
    return "utf-8-sig"


def _sniff_text(path, encoding) -> _Sniff:
    try:
        size = os.path.getsize(path)
        with _open_text(path, encoding) as fh:
            head = fh.read(1 << 18)
    except OSError as exc:
        raise RecordingError(path, f"cannot read the file ({exc.strerror or exc})") from None
    if size == 0 or not head.strip():
        raise RecordingError(path, "empty file")
    lines = head.split("\n")          # as readline() and pandas split (newlines are translated)
    comments, comment_lines, skip, header = [], [], 0, None
    for i, line in enumerate(lines):
        s = line.strip()
        if not s or s.startswith("//") or s.startswith("#"):
            if s:
                comments.append(s)
                comment_lines.append(i + 1)
            continue
        skip, header = i, line
        break
    if header is None:
        if len(head) < (1 << 18):
            raise RecordingError(path, "empty file (no column header, only comment lines)")
        raise RecordingError(path, "no column header in the first 256 KiB")
    data = [ln for ln in lines[skip + 1: skip + 6] if ln.strip()]
    if "\t" in header:
        sep = "\t"
    elif ";" in header:
        sep = ";"
    elif "," in header:
        sep = ","
    else:
        sep = r"\s+"
    decimal = "."
    if sep != "," and data and "," in data[0] and "." not in data[0]:
        decimal = ","
    keys = {_key(n) for n in re.split(r"[\t;,\s]+", header)}
    xsens = any(c.startswith("//") for c in comments) or bool(keys & {"packetcounter", "sampletimefine"})
    return _Sniff(skip=skip, comments=comments, comment_lines=comment_lines, header=header, sep=sep,
                  decimal=decimal, xsens=xsens, data_lines=data)


def _count_fields(line: str, sep: str) -> int:
    return len(line.split()) if sep == r"\s+" else line.count(sep) + 1


def _last_line(path) -> Tuple[bytes, int]:
    """The last non-blank line of a file (bytes) and the byte offset where it starts."""
    with open(path, "rb") as fh:
        fh.seek(0, os.SEEK_END)
        pos = fh.tell()
        block = b""
        while pos > 0:
            step = min(1 << 16, pos)
            pos -= step
            fh.seek(pos)
            block = fh.read(step) + block
            if b"\n" in block.rstrip():
                break
    stripped = block.rstrip()
    cut = stripped.rfind(b"\n")
    return stripped[cut + 1:], pos + cut + 1


def _line_number(path, offset) -> int:
    """1-based number of the line starting at byte ``offset``."""
    newlines, read = 0, 0
    with open(path, "rb") as fh:
        while read < offset:
            buf = fh.read(min(1 << 22, offset - read))
            if not buf:
                break
            newlines += buf.count(b"\n")
            read += len(buf)
    return newlines + 1


class _LineCursor:
    """The lines of a text file by their 1-based number, read forward (numbers must not decrease)."""

    def __init__(self, path, encoding):
        self.path, self.encoding = path, encoding
        self.fh, self.number, self.text = None, 0, ""

    def line(self, number) -> str:
        if self.fh is None:
            self.fh = _open_text(self.path, self.encoding)
        while self.number < number:
            self.text = self.fh.readline()
            self.number += 1
            if not self.text:
                break
        return self.text

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.fh is not None:
            self.fh.close()
        return False


class _TextSource:
    """Generic CSV/TSV and Xsens MT Manager exports, read with pandas."""

    def __init__(self, path, opts, flavour):
        import pandas as pd

        self.path = path
        self.opts = opts
        try:
            self.encoding = _encoding(path)
        except OSError as exc:
            raise RecordingError(path, f"cannot read the file ({exc.strerror or exc})") from None
        sn = _sniff_text(path, self.encoding)
        self.sniff = sn
        self.xsens = flavour == "xsens" or (flavour == "auto" and sn.xsens)
        self.format = "xsens" if self.xsens else "csv"
        self.header_line = sn.skip + 1
        self.read_kw = dict(sep=sn.sep, decimal=sn.decimal, header=0, index_col=False,
                            skip_blank_lines=False)
        try:
            with _open_text(path, self.encoding) as fh:
                for _ in range(sn.skip):
                    fh.readline()
                with warnings.catch_warnings():       # rows longer than the header: see chunks()
                    warnings.simplefilter("ignore", pd.errors.ParserWarning)
                    sample = pd.read_csv(fh, nrows=1000, **self.read_kw)
        except (pd.errors.ParserError, ValueError) as exc:
            raise self._parser_error(exc) from None
        except pd.errors.EmptyDataError:
            raise RecordingError(path, "empty file") from None
        names = [str(c) for c in sample.columns]
        self.names = names
        numeric = {str(c) for c in sample.columns if sample[c].dtype.kind in "fiub"}
        empty = {str(c) for c in sample.columns if len(sample) and sample[c].isna().all()}
        self.meta = self._header_meta(sn.comments, sn.comment_lines) if self.xsens else {}
        defaults = {"gyr": ("rad/s", "Xsens export"), "acc": ("m/s2", "Xsens export"),
                    "mag": ("a.u.", "Xsens export")} if self.xsens else None
        self.layout = _detect(path, names, opts, xsens=self.xsens, numeric=numeric, empty=empty,
                              defaults=defaults)
        self.rate_hz = self.meta.get("rate_hz")
        self.reference_frame = self.meta.get("frame", "ENU")
        self.name = Path(path).stem
        L = self.layout
        used = set(L.roles.values()) | set(L.extra.values()) | set(L.euler or ()) | ({L.time[0]} if L.time else set())
        # Fields a row needs: pandas fills the fields missing from a short row with NaN, as if empty.
        self.need = max((i + 1 for i, n in enumerate(names) if n in used), default=0)
        self._check_last_line()

    # -- header and errors ------------------------------------------------------------------
    def _header_meta(self, comments, lines) -> dict:
        meta = {}
        for c, line in zip(comments, lines):
            text = c.lstrip("/#").strip()
            m = re.match(r"update\s*rate\s*:\s*([0-9]*\.?[0-9]+(?:[eE][-+]?\d+)?)\s*(hz)?", text, re.I)
            if m:
                rate = float(m.group(1))
                if not (math.isfinite(rate) and rate > 0):
                    raise RecordingError(self.path, f"the update rate in the header is not a positive number: "
                                                    f"{m.group(1)!r}", line=line)
                meta["rate_hz"] = rate
            m = re.match(r"coordinate\s*system\s*:\s*(\w+)", text, re.I)
            if m:
                frame = m.group(1).upper()
                if frame not in FRAMES:
                    raise RecordingError(self.path, f"unknown coordinate system {m.group(1)!r} in the header "
                                                    f"(known: {', '.join(FRAMES)})", line=line)
                meta["frame"] = frame
        return meta

    def _parser_error(self, exc) -> RecordingError:
        msg = str(exc).strip()
        m = re.search(r"Expected (\d+) fields in line (\d+), saw (\d+)", msg)
        if m:
            return RecordingError(self.path, f"too many fields ({m.group(3)}; the header has {m.group(1)})",
                                  line=self.sniff.skip + int(m.group(2)))
        m = re.search(r"line (\d+)", msg)
        line = self.sniff.skip + int(m.group(1)) if m else None
        m = re.search(r"starting at row (\d+)", msg)           # an unclosed quote: rows count from 0
        if m and line is None:
            line = self.sniff.skip + int(m.group(1)) + 1
        return RecordingError(self.path, f"cannot parse the file: {msg.splitlines()[-1] if msg else exc!r}",
                              line=line)

    def _check_short_rows(self, df, lines, cursor):
        """RecordingError for a row with fewer fields than the columns in use (pandas fills them with
        NaN): only the rows whose last column in use is empty are looked at again in the file."""
        cand = df[self.names[self.need - 1]].isna().to_numpy()
        for line_no in lines[cand]:
            self._check_fields(cursor.line(int(line_no)), int(line_no), long=False)

    def _check_fields(self, text, line_no, long=True):
        """RecordingError for a line with fewer fields than the columns in use or (``long``) with more
        fields than the header, beyond empty ones (a trailing delimiter)."""
        sep = self.sniff.sep
        text = text.rstrip("\r\n")
        got = _count_fields(text, sep)
        want = _count_fields(self.sniff.header, sep)
        if got < self.need and text:
            raise RecordingError(self.path, f"too few fields ({got}; the header has {want})", line=line_no)
        if long and got > want and (sep == r"\s+" or _count_fields(text.rstrip(sep + " "), sep) > want):
            if sep != r"\s+":                      # count again, minding quotes
                import csv

                try:
                    fields = next(csv.reader([text], delimiter=sep))
                except csv.Error:                    # a NUL byte before Python 3.11
                    fields = text.split(sep)
                got = len(fields)
                if not any(f.strip() for f in fields[want:]):
                    return
            raise RecordingError(self.path, f"too many fields ({got}; the header has {want})", line=line_no)

    def _lost_fields(self, reader) -> Iterator[tuple]:
        """``(chunk, lost)`` for the chunks of a pandas reader; ``lost``: pandas warned that it dropped
        fields beyond the header's, which ``index_col=False`` does, silently but for a ParserWarning,
        in every row once a row is longer than the header (made for a trailing delimiter)."""
        import pandas as pd

        it = iter(reader)
        while True:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                df = next(it, None)
            lost = False
            for w in caught:
                if issubclass(w.category, pd.errors.ParserWarning) and "index_col=False" in str(w.message):
                    lost = True
                else:
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
            if df is None:
                return
            yield df, lost

    def _check_last_line(self):
        last, offset = _last_line(self.path)
        want = _count_fields(self.sniff.header, self.sniff.sep)
        got = _count_fields(last.decode(self.encoding, errors="replace").strip("\r\ufeff"), self.sniff.sep)
        if got < want:
            line_no = _line_number(self.path, offset)
            if line_no > self.header_line:
                raise RecordingError(self.path, f"truncated last line ({got} of {want} fields)", line=line_no)

    # -- data -------------------------------------------------------------------------------
    def _num(self, series, col, lines) -> np.ndarray:
        import pandas as pd

        if series.dtype.kind in "fiub":
            return series.to_numpy(dtype=np.float64)
        vals = pd.to_numeric(series, errors="coerce")
        bad = vals.isna().to_numpy() & series.notna().to_numpy()
        if bad.any():
            j = int(np.argmax(bad))
            raise RecordingError(self.path, f"not a number: {str(series.iloc[j]).strip()!r}",
                                 line=int(lines[j]), column=col)
        return vals.to_numpy(dtype=np.float64)

    def chunks(self, chunk_samples) -> Iterator[dict]:
        import pandas as pd

        L = self.layout
        cursor = _LineCursor(self.path, self.encoding)
        with _open_text(self.path, self.encoding) as fh, cursor:
            for _ in range(self.sniff.skip):
                fh.readline()
            try:
                reader = pd.read_csv(fh, chunksize=chunk_samples or _DEFAULT_CHUNK, **self.read_kw)
                start = 0
                for df, lost in self._lost_fields(reader):
                    if lost and len(df):              # every line again: too long, or too short
                        for line_no in range(self.header_line + 1 + int(df.index[0]),
                                             self.header_line + 2 + int(df.index[-1])):
                            self._check_fields(cursor.line(line_no), line_no)
                    blank = df.isna().all(axis=1).to_numpy()
                    if blank.any():
                        df = df[~blank]
                    if len(df) == 0:
                        continue
                    lines = self.header_line + 1 + df.index.to_numpy()
                    if self.need and not lost:
                        self._check_short_rows(df, lines, cursor)
                    raw = {"n": len(df), "lines": lines, "start": start}
                    start += len(df)

                    def get(col, df=df, lines=lines):
                        return self._num(df[col], col, lines)

                    def group(cols):
                        return np.column_stack([get(L.roles[c]) for c in cols])

                    raw["gyr"] = group(("gyr_x", "gyr_y", "gyr_z"))
                    raw["acc"] = group(("acc_x", "acc_y", "acc_z"))
                    raw["mag"] = group(("mag_x", "mag_y", "mag_z")) if "mag_x" in L.roles else None
                    if "quat_w" in L.roles:
                        raw["reference"] = group(("quat_w", "quat_x", "quat_y", "quat_z"))
                    elif L.euler is not None:
                        raw["reference"] = _quat_from_euler_deg(np.column_stack([get(c) for c in L.euler]))
                    else:
                        raw["reference"] = None
                    if "mask" in L.roles:
                        m = get(L.roles["mask"])
                        raw["mask"] = np.nan_to_num(m, nan=0.0) != 0
                    else:
                        raw["mask"] = None
                    raw["time"] = get(L.time[0]) if L.time else None
                    raw["extra"] = {k: get(c) for k, c in L.extra.items()}
                    yield raw
            except (pd.errors.ParserError, UnicodeDecodeError) as exc:
                raise self._parser_error(exc) from None
            except ValueError as exc:
                if isinstance(exc, RecordingError):
                    raise
                raise self._parser_error(exc) from None

    def no_data(self) -> RecordingError:
        return RecordingError(self.path, f"no data rows after the column header (line {self.header_line})")


def _quat_from_euler_deg(rpy: np.ndarray) -> np.ndarray:
    q = np.full((rpy.shape[0], 4), np.nan)
    ok = np.all(np.isfinite(rpy), axis=1)
    if ok.any():
        q[ok] = np.atleast_2d(quat_from_euler(rpy[ok], degrees=True))
    return q


def _arrow_np(col, dtype=np.float64) -> np.ndarray:
    import pyarrow as pa
    import pyarrow.compute as pc

    if col.null_count:
        if pa.types.is_boolean(col.type):
            col = pc.fill_null(col, False)
        else:
            col = pc.fill_null(col.cast(pa.float64()), float("nan"))
    out = col.to_numpy(zero_copy_only=False)
    return out if dtype is None else out.astype(dtype, copy=False)


class _ParquetSource:
    format = "parquet"

    def __init__(self, path, opts):
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.path = path
        try:
            self.pf = pq.ParquetFile(str(path))
        except (OSError, pa.ArrowException) as exc:
            raise RecordingError(path, f"not a readable Parquet file ({_one_line(exc)})") from None
        schema = self.pf.schema_arrow
        names = list(schema.names)
        self.names = names
        meta = _coahrs_meta(schema.metadata)
        _check_parquet_meta(path, meta)
        self.meta = meta
        numeric = {f.name for f in schema if pa.types.is_integer(f.type) or pa.types.is_floating(f.type)
                   or pa.types.is_boolean(f.type)}
        if meta.get("kind") == "recording" and not opts.get("columns"):
            cols = dict(meta.get("columns", {}))
            t = cols.pop("time", None)
            units = {g: (u, "file") for g, u in meta.get("units", {}).items() if g in ("gyr", "acc")}
            for g in ("gyr", "acc"):
                if opts.get(f"{g}_unit"):
                    units[g] = (opts[f"{g}_unit"], "option")
            self.layout = _Layout(roles=cols, units=units,
                                  time=(t, "plain", _TIME_SCALE[opts.get("time_unit") or "s"]) if t else None,
                                  extra=dict(meta.get("extra", {})))
            missing = [c for c in list(cols.values()) + list(self.layout.extra.values()) + ([t] if t else [])
                       if c not in names]
            if missing:
                raise RecordingError(path, f"columns named in the coahrs metadata are missing: {', '.join(missing)}")
        else:
            self.layout = _detect(path, names, opts, numeric=numeric)
        for role, col in self.layout.roles.items():
            if col not in numeric:
                raise RecordingError(path, f"not a number column ({schema.field(col).type})", column=col)
        if self.layout.time and self.layout.time[0] not in numeric:
            col = self.layout.time[0]
            raise RecordingError(path, f"not a number column ({schema.field(col).type})", column=col)
        for col in self.layout.extra.values():
            if col not in numeric:
                raise RecordingError(path, f"not a number column ({schema.field(col).type})", column=col)
        rate = meta.get("rate_hz")
        self.rate_hz = None if rate is None else _file_rate(path, rate, "rate_hz in the coahrs metadata")
        self.reference_frame = meta.get("reference_frame", "ENU")
        self.name = meta.get("name", Path(path).stem)
        self.mag_unit = meta.get("units", {}).get("mag")

    def _batches(self, size, columns):
        """The record batches, one reader per row group: one reader over the whole file keeps the
        data of every row group it has read (pyarrow 26), so the memory grew with the file."""
        import pyarrow as pa

        try:
            for group in range(self.pf.num_row_groups):
                yield from self.pf.iter_batches(batch_size=size, columns=columns, row_groups=[group])
        except (OSError, pa.ArrowException) as exc:    # data pages that do not decode
            raise RecordingError(self.path, f"not a readable Parquet file ({_one_line(exc)})") from None

    def chunks(self, chunk_samples) -> Iterator[dict]:
        L = self.layout
        wanted = list(dict.fromkeys(list(L.roles.values()) + list(L.extra.values())
                                    + ([L.time[0]] if L.time else [])))
        start = 0
        for batch in self._batches(chunk_samples or _DEFAULT_CHUNK, wanted):
            if batch.num_rows == 0:
                continue
            names = batch.schema.names

            def get(col, dtype=np.float64, batch=batch, names=names):
                return _arrow_np(batch.column(names.index(col)), dtype)

            def group(roles):
                return np.column_stack([get(L.roles[r]) for r in roles])

            raw = {"n": batch.num_rows, "lines": None, "start": start}
            start += batch.num_rows
            raw["gyr"] = group(("gyr_x", "gyr_y", "gyr_z"))
            raw["acc"] = group(("acc_x", "acc_y", "acc_z"))
            raw["mag"] = group(("mag_x", "mag_y", "mag_z")) if "mag_x" in L.roles else None
            raw["reference"] = group(("quat_w", "quat_x", "quat_y", "quat_z")) if "quat_w" in L.roles else None
            raw["mask"] = (get(L.roles["mask"], None).astype(bool) if "mask" in L.roles else None)
            raw["time"] = get(L.time[0]) if L.time else None
            raw["extra"] = {k: get(c, None) for k, c in L.extra.items()}
            yield raw

    def no_data(self) -> RecordingError:
        return RecordingError(self.path, "no samples")


def _one_line(exc) -> str:
    text = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)   # no repr quotes
    return " ".join(text.split()) or type(exc).__name__


def _coahrs_meta(schema_metadata) -> dict:
    """The ``coahrs`` JSON object of a Parquet schema's metadata, ``{}`` when there is none or it is
    not a JSON object. A field whose value is null counts as absent (the reader's default applies):
    ``"reference_frame": null`` must not become a frame of ``None``."""
    meta = {}
    if schema_metadata and b"coahrs" in schema_metadata:
        try:
            meta = json.loads(schema_metadata[b"coahrs"].decode())
        except ValueError:
            meta = {}
    if not isinstance(meta, dict):
        return {}
    return {k: v for k, v in meta.items() if v is not None}


def _check_parquet_meta(path, meta) -> None:
    """RecordingError for coahrs metadata that :func:`write_recording` cannot have written.

    The fields the reader takes whatever the ``kind`` (frame, name, units) are checked for every
    file; the column maps only for ``kind: recording``, the one kind whose columns are read from it."""
    def fail(what):
        raise RecordingError(path, f"the coahrs metadata is malformed: {what}")

    def str_map(key):
        v = meta.get(key, {})
        if not (isinstance(v, dict) and all(isinstance(a, str) and isinstance(b, str) for a, b in v.items())):
            fail(f"{key!r} must map names to names; got {_short(v)}")
        return v

    units = str_map("units")
    if meta.get("reference_frame", "ENU") not in FRAMES:
        fail(f"'reference_frame' must be one of {', '.join(FRAMES)}; got {_short(meta['reference_frame'])}")
    if not isinstance(meta.get("name", ""), str):
        fail(f"'name' must be a string; got {_short(meta['name'])}")
    if meta.get("kind") != "recording":
        return
    cols = str_map("columns")
    str_map("extra")
    bad = [r for r in cols if r not in ROLES]
    if bad:
        fail(f"unknown role {bad[0]!r} in 'columns'")
    for group, parts in (("gyr", "xyz"), ("acc", "xyz"), ("mag", "xyz"), ("quat", "wxyz")):
        have = [f"{group}_{p}" in cols for p in parts]
        if (group in ("gyr", "acc") or any(have)) and not all(have):
            fail(f"'columns' lacks the {_GROUP_TITLE[group]} ({', '.join(f'{group}_{p}' for p in parts)})")
    for group, known in (("gyr", _GYR_SCALE), ("acc", _ACC_SCALE)):
        if units.get(group, next(iter(known))) not in known:
            fail(f"unknown {_GROUP_TITLE[group]} unit {units[group]!r}")


_BROAD_DATASETS = ("imu_gyr", "imu_acc", "imu_mag", "opt_quat", "movement")
# What h5py raises for a damaged file once it is open (KeyError: an object header that does not
# decode; OSError: a chunk that does not decompress; RuntimeError, ValueError: other damage).
_HDF5_ERRORS = (KeyError, OSError, RuntimeError, ValueError, TypeError)
# What reading a damaged .npz (a zip of .npy files) raises.
_NPZ_ERRORS = (OSError, ValueError, EOFError, KeyError, RuntimeError, zipfile.BadZipFile, zlib.error, lzma.LZMAError)


class _BroadSource:
    format = "broad"

    def __init__(self, path, opts):
        import h5py

        self.path = path
        if opts.get("columns"):
            raise ValueError("columns= applies to CSV, Xsens and Parquet files only")
        try:
            f = h5py.File(path, "r")
        except OSError as exc:
            raise RecordingError(path, f"not a readable HDF5 file ({exc})") from None
        try:
            with f:
                self._check(f, h5py)
        except RecordingError:
            raise
        except _HDF5_ERRORS as exc:     # a damaged object header, B-tree or heap
            raise RecordingError(path, f"not a readable HDF5 file ({_one_line(exc)})") from None
        g, a = opts.get("gyr_unit"), opts.get("acc_unit")
        self.layout = _Layout(roles={}, units={"gyr": (g, "option") if g else ("rad/s", "file"),
                                               "acc": (a, "option") if a else ("m/s2", "file")})
        self.reference_frame = "ENU"
        self.name = Path(path).stem
        self.mag_unit = "uT"

    def _check(self, f, h5py):
        path = self.path
        missing = [k for k in _BROAD_DATASETS if k not in f]
        if missing or "sampling_rate" not in f.attrs:
            what = ", ".join(missing + ([] if "sampling_rate" in f.attrs else ["attribute sampling_rate"]))
            raise RecordingError(path, f"not a BROAD trial, missing {what}")
        shapes = {"imu_gyr": 3, "imu_acc": 3, "imu_mag": 3, "opt_quat": 4}
        for key in _BROAD_DATASETS:
            ds = f[key]
            if not isinstance(ds, h5py.Dataset):
                raise RecordingError(path, f"{key} is a {type(ds).__name__.lower()}, not a dataset")
            if ds.dtype.kind not in ("biuf" if key == "movement" else "iuf"):
                raise RecordingError(path, f"dataset {key} does not hold numbers (dtype {ds.dtype})")
            if key == "imu_gyr":
                self.n = int(ds.shape[0]) if ds.ndim else -1
            want = (self.n, shapes[key]) if key in shapes else (self.n,)
            if ds.shape != want:
                raise RecordingError(path, f"dataset {key} has shape {ds.shape}, expected "
                                           f"{want if self.n >= 0 else '(N, 3)'}")
        self.rate_hz = _file_rate(path, f.attrs["sampling_rate"], "attribute sampling_rate")
        self.extra_keys = [k for k in f if k not in _BROAD_DATASETS and isinstance(f[k], h5py.Dataset)
                           and f[k].shape[:1] == (self.n,) and f[k].ndim <= 2 and f[k].dtype.kind in "fiub"]
        self.extra_width = {k: (f[k].shape[1] if f[k].ndim == 2 else 0) for k in self.extra_keys}

    def chunks(self, chunk_samples) -> Iterator[dict]:
        try:
            yield from self._chunks(chunk_samples)
        except RecordingError:
            raise
        except _HDF5_ERRORS as exc:     # data chunks that do not decompress
            raise RecordingError(self.path, f"not a readable HDF5 file ({_one_line(exc)})") from None

    def _chunks(self, chunk_samples) -> Iterator[dict]:
        import h5py

        step = chunk_samples or max(self.n, 1)
        keys = ["imu_gyr", "imu_acc", "imu_mag", "opt_quat", "movement", *self.extra_keys]
        with h5py.File(self.path, "r") as f:
            # A compressed dataset is decompressed one HDF5 chunk at a time, whatever slice is asked
            # for (BROAD stores each dataset as a single gzip chunk), so read whole HDF5 chunks
            # into a block — a multiple of `step` — and serve the caller's chunks from it.
            rows = max((f[k].chunks[0] for k in keys if f[k].chunks), default=1)
            block = -(-max(rows, step) // step) * step
            for b0 in range(0, self.n, block):
                b1 = min(b0 + block, self.n)
                data = {k: f[k][b0:b1] for k in keys}
                for i in range(b0, b1, step):
                    j = min(i + step, b1)
                    lo, hi = i - b0, j - b0
                    extra = {}
                    for k in self.extra_keys:
                        v = data[k][lo:hi]
                        w = self.extra_width[k]
                        if w == 0:
                            extra[k] = v
                        else:
                            axes = "xyz" if w == 3 else [str(c) for c in range(w)]
                            for c, ax in enumerate(axes):
                                extra[f"{k}_{ax}"] = np.ascontiguousarray(v[:, c])
                    yield {"n": j - i, "lines": None, "start": i, "time": None,
                           "gyr": np.ascontiguousarray(data["imu_gyr"][lo:hi], dtype=np.float64),
                           "acc": np.ascontiguousarray(data["imu_acc"][lo:hi], dtype=np.float64),
                           "mag": np.ascontiguousarray(data["imu_mag"][lo:hi], dtype=np.float64),
                           "reference": np.asarray(data["opt_quat"][lo:hi], dtype=np.float64),
                           "mask": np.asarray(data["movement"][lo:hi], dtype=bool), "extra": extra}

    def no_data(self) -> RecordingError:
        return RecordingError(self.path, "no samples")


class _NpzSource:
    format = "npz"

    def __init__(self, path, opts):
        self.path = path
        if opts.get("columns"):
            raise ValueError("columns= applies to CSV, Xsens and Parquet files only")
        try:
            d = np.load(path, allow_pickle=False)
        except _NPZ_ERRORS as exc:
            raise RecordingError(path, f"not a readable .npz file ({_one_line(exc)})") from None
        if not hasattr(d, "files"):
            raise RecordingError(path, "not a readable .npz file (a single .npy array)")
        with d:
            missing = [k for k in ("gyr", "acc", "rate_hz") if k not in d.files]
            if missing:
                raise RecordingError(path, f"not a coahrs recording, missing {', '.join(missing)}")
            try:
                arrays = {k: d[k] for k in d.files}
            except _NPZ_ERRORS as exc:
                raise RecordingError(path, f"not a readable .npz file ({_one_line(exc)})") from None
        self.arrays = arrays
        self.n = int(arrays["gyr"].shape[0]) if arrays["gyr"].ndim == 2 else -1
        for key, width in (("gyr", 3), ("acc", 3), ("mag", 3), ("reference", 4), ("mask", 0), ("t_s", 0)):
            if key in arrays:
                if arrays[key].dtype.kind not in ("biuf" if key == "mask" else "iuf"):
                    raise RecordingError(path, f"array {key} does not hold numbers (dtype {arrays[key].dtype})")
                want = (self.n, width) if width else (self.n,)
                if arrays[key].shape != want:
                    raise RecordingError(path, f"array {key} has shape {arrays[key].shape}, expected "
                                               f"{want if self.n >= 0 else '(N, 3)'}")
        for key, v in arrays.items():
            if key.startswith("extra.") and (v.dtype.kind not in "biuf" or v.shape[:1] != (self.n,)):
                raise RecordingError(path, f"array {key} must be numbers, one row per sample ({self.n}); got "
                                           f"dtype {v.dtype}, shape {v.shape}")
        try:
            units = dict(json.loads(str(arrays["units"]))) if "units" in arrays else {}
        except (ValueError, TypeError):
            raise RecordingError(path, "the units entry is not a JSON object") from None
        for group, known in (("gyr", _GYR_SCALE), ("acc", _ACC_SCALE), ("mag", None)):
            u = units.get(group)
            if u is not None and (not isinstance(u, str) or (known is not None and u not in known)):
                raise RecordingError(path, f"the units entry gives an unknown {_GROUP_TITLE[group]} unit {u!r}")
        g, a = opts.get("gyr_unit"), opts.get("acc_unit")
        self.layout = _Layout(roles={}, units={"gyr": (g, "option") if g else (units.get("gyr", "rad/s"), "file"),
                                               "acc": (a, "option") if a else (units.get("acc", "m/s2"), "file")},
                              time=("t_s", "plain", 1.0) if "t_s" in arrays else None)
        self.rate_hz = _file_rate(path, arrays["rate_hz"], "rate_hz")
        self.reference_frame = str(arrays["reference_frame"]) if "reference_frame" in arrays else "ENU"
        if self.reference_frame not in FRAMES:
            raise RecordingError(path, f"reference_frame must be one of {', '.join(FRAMES)}; got "
                                       f"{_short(self.reference_frame)}")
        self.name = str(arrays["name"]) if "name" in arrays else Path(path).stem
        self.mag_unit = units.get("mag")
        self.extra = {k[len("extra."):]: v for k, v in arrays.items() if k.startswith("extra.")}

    def chunks(self, chunk_samples) -> Iterator[dict]:
        a = self.arrays
        step = chunk_samples or max(self.n, 1)
        for i in range(0, self.n, step):
            j = min(i + step, self.n)

            def cut(key):
                return a[key][i:j] if key in a else None

            mask = cut("mask")
            if mask is not None and mask.dtype != bool:    # numbers: nonzero counts, as in a CSV
                mask = np.nan_to_num(mask.astype(np.float64), nan=0.0) != 0
            yield {"n": j - i, "lines": None, "start": i, "time": cut("t_s"),
                   "gyr": cut("gyr"), "acc": cut("acc"), "mag": cut("mag"), "reference": cut("reference"),
                   "mask": mask, "extra": {k: v[i:j] for k, v in self.extra.items()}}

    def no_data(self) -> RecordingError:
        return RecordingError(self.path, "no samples")


def _resolve_format(path, format) -> str:
    if format not in _FORMATS:
        raise ValueError(f"format must be one of {', '.join(_FORMATS)}; got {format!r}")
    if format != "auto":
        return format
    suffix = Path(path).suffix.lower()
    if suffix in _TEXT_SUFFIXES:
        return "text"
    if suffix in (".h5", ".hdf5"):
        return "broad"
    if suffix in (".parquet", ".pq"):
        return "parquet"
    if suffix == ".npz":
        return "npz"
    raise RecordingError(path, f"unknown file type {suffix or '(no suffix)'!r}; pass format= "
                               f"(one of {', '.join(_FORMATS[1:])})")


def _options(rate_hz, gyr_unit, acc_unit, columns, time_unit) -> dict:
    if rate_hz is not None:
        try:
            rate_hz = float(rate_hz)
        except (TypeError, ValueError):
            raise ValueError(f"rate_hz must be a positive number; got {rate_hz!r}") from None
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be a positive number; got {rate_hz!r}")
    if columns is not None:
        if not isinstance(columns, Mapping):
            raise ValueError(f"columns must be a mapping from role to column name; got {columns!r}")
        unknown = [r for r in columns if r not in ROLES]
        if unknown:
            raise ValueError(f"unknown role(s) in columns: {', '.join(map(repr, unknown))} "
                             f"(known: {', '.join(ROLES)})")
        dup = {c for c in columns.values() if list(columns.values()).count(c) > 1}
        if dup:
            raise ValueError(f"columns names the same column for several roles: {', '.join(map(repr, dup))}")
        columns = {r: str(c) for r, c in columns.items()}
    if time_unit is not None and time_unit not in _TIME_SCALE:
        raise ValueError(f"time_unit must be one of {', '.join(_TIME_SCALE)}; got {time_unit!r}")
    return {"rate_hz": rate_hz,
            "gyr_unit": _norm_option(gyr_unit, "gyr_unit", ("rad/s", "deg/s")),
            "acc_unit": _norm_option(acc_unit, "acc_unit", ("m/s2", "g")),
            "columns": columns, "time_unit": time_unit}


def _open_source(path, format, opts):
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike; got {type(path).__name__}")
    path = os.fspath(path)
    fmt = _resolve_format(path, format)
    if not os.path.exists(path):
        raise RecordingError(path, "no such file")
    if os.path.isdir(path):
        raise RecordingError(path, "is a folder, not a file")
    if fmt in ("text", "csv", "xsens"):
        return _TextSource(path, opts, "auto" if fmt == "text" else fmt)
    if fmt == "parquet":
        return _ParquetSource(path, opts)
    if fmt == "broad":
        return _BroadSource(path, opts)
    return _NpzSource(path, opts)


# ---------------------------------------------------------------------------------------------
# Assembly: raw chunks -> Recording chunks (units, time, rate, gaps)
# ---------------------------------------------------------------------------------------------


class _Reader:
    """Turns a source's raw chunks into Recordings: units, time stamps, nominal rate, gaps."""

    def __init__(self, src, opts):
        self.src, self.opts = src, opts
        L = src.layout
        self.gyr_unit, self.gyr_from = L.units.get("gyr", ("rad/s", "assumed"))
        self.acc_unit, self.acc_from = L.units.get("acc", ("m/s2", "assumed"))
        self.gyr_unit = self.gyr_unit or "rad/s"
        self.acc_unit = self.acc_unit or "m/s2"
        mag_unit = L.units.get("mag", (None, ""))[0] or getattr(src, "mag_unit", None) or "unknown"
        self.units = {"gyr": "rad/s", "acc": "m/s2", "mag": mag_unit}
        self.rate = opts.get("rate_hz") or src.rate_hz
        self.clock = None
        if L.time is not None:
            col, kind, scale = L.time
            self.clock = _Clock(src.path, col, kind, scale, rate_hz=self.rate)
        elif not self.rate:
            found = _found(src.names) if hasattr(src, "names") else None
            raise RecordingError(src.path, "no time column (looked for " + _LOOKED_FOR["time"] + ") and no "
                                           "sampling rate in the file: pass rate_hz (--rate-hz)"
                                 + (f"; found: {found}" if found else ""))

    def _convert(self, raw) -> dict:
        g = np.asarray(raw["gyr"], dtype=np.float64)
        a = np.asarray(raw["acc"], dtype=np.float64)
        if self.gyr_unit != "rad/s":
            g = g * _GYR_SCALE[self.gyr_unit]
        if self.acc_unit != "m/s2":
            a = a * _ACC_SCALE[self.acc_unit]
        part = dict(raw)
        part["gyr"] = np.ascontiguousarray(g)
        part["acc"] = np.ascontiguousarray(a)
        if raw.get("mag") is not None:
            part["mag"] = np.ascontiguousarray(raw["mag"], dtype=np.float64)
        part["t_s"] = self.clock(raw) if self.clock is not None else None
        return part

    def _record(self, part, t_before) -> Recording:
        t = part["t_s"]
        gaps = _find_gaps(t, self.rate, t_before) if t is not None else []
        return Recording(gyr=part["gyr"], acc=part["acc"], mag=part["mag"], rate_hz=float(self.rate),
                         reference=part["reference"], reference_frame=self.src.reference_frame,
                         mask=part["mask"], name=self.src.name, extra=part["extra"], t_s=t,
                         units={k: v for k, v in self.units.items() if k != "mag" or part["mag"] is not None},
                         source=str(self.src.path), gaps=gaps)

    def iterate(self, chunk_samples, warn_prefix) -> Iterator[Recording]:
        buffer, nbuf = [], 0
        streaming = False
        t_before = None
        seen = 0
        for raw in self.src.chunks(chunk_samples):
            if raw["n"] == 0:
                continue
            part = self._convert(raw)
            seen += raw["n"]
            if not streaming:
                buffer.append(part)
                nbuf += raw["n"]
                if nbuf <= RATE_STEPS:
                    continue
                streaming = True
                for rec in self._flush(buffer, warn_prefix, whole=False):
                    yield rec
                    t_before = rec.t_s[-1] if rec.t_s is not None else None
                buffer = []
                continue
            rec = self._record(part, t_before)
            t_before = rec.t_s[-1] if rec.t_s is not None else None
            yield rec
        if not streaming:
            if not seen:
                raise self.src.no_data()
            for rec in self._flush(buffer, warn_prefix, whole=True):
                yield rec

    def _flush(self, buffer, warn_prefix, whole) -> List[Recording]:
        if not self.rate:
            t = np.concatenate([p["t_s"] for p in buffer])[: RATE_STEPS + 1]
            if t.size < 2:
                raise RecordingError(self.src.path, "a single sample: cannot infer the sampling rate from the time "
                                                    "stamps; pass rate_hz (--rate-hz)")
            step = float(np.median(np.diff(t)))
            with np.errstate(over="ignore", divide="ignore"):
                self.rate = float(1.0 / step)
            if not (math.isfinite(self.rate) and self.rate > 0):
                raise RecordingError(self.src.path, f"cannot infer the sampling rate from the time stamps (median "
                                                    f"step {step:.3g} s); pass rate_hz (--rate-hz)")
        out, t_before = [], None
        nbuf = sum(p["n"] for p in buffer)
        for part in buffer:
            rec = self._record(part, t_before)
            t_before = rec.t_s[-1] if rec.t_s is not None else None
            out.append(rec)
        if warn_prefix:
            self.check_units(np.concatenate([r.gyr for r in out]), np.concatenate([r.acc for r in out]),
                             np.concatenate([r.t_s for r in out]) if out[0].t_s is not None else None,
                             stacklevel=4, over="the recording" if whole else f"the first {nbuf} samples")
        return out

    def check_units(self, gyr, acc, t_s=None, stacklevel=3, over="the recording"):
        """UnitWarning where the data contradict the unit in effect."""
        path = self.src.path
        with np.errstate(invalid="ignore"):
            a = np.linalg.norm(acc, axis=1)
            a = a[np.isfinite(a)]
            if a.size:
                med = float(np.median(a)) / _ACC_SCALE[self.acc_unit]
                if self.acc_unit == "m/s2" and 0.5 <= med <= 2.0:
                    warnings.warn(f"{path}: the accelerometer norm is about {med:.3g} (median over {over}), "
                                  f"which looks like g, not m/s² ({self.acc_from}); if the file is in g, pass "
                                  f"--acc-unit g (acc_unit='g')", UnitWarning, stacklevel=stacklevel)
                elif self.acc_unit == "g" and 0.5 * STANDARD_GRAVITY <= med <= 2.0 * STANDARD_GRAVITY:
                    warnings.warn(f"{path}: the accelerometer norm is about {med:.3g} g (median over {over}), "
                                  f"which looks like m/s², not g ({self.acc_from}); if the file is in m/s², pass "
                                  f"--acc-unit m/s2 (acc_unit='m/s2')", UnitWarning, stacklevel=stacklevel)
            w = np.linalg.norm(gyr, axis=1)
            w = w[np.isfinite(w)]
            if w.size and self.gyr_unit == "rad/s" and float(w.max()) > 50.0:
                warnings.warn(f"{path}: the gyroscope reads up to {float(w.max()):.3g} rad/s ({self.gyr_from}), "
                              f"which looks like deg/s; if the file is in deg/s, pass --gyr-unit deg/s "
                              f"(gyr_unit='deg/s')", UnitWarning, stacklevel=stacklevel)
        if t_s is not None and t_s.size > 1 and self.src.layout.time_from == "assumed":
            step = float(np.median(np.diff(t_s[: RATE_STEPS + 1])))
            if step >= 1.0:
                warnings.warn(f"{path}: the median time step is {step:.3g} s, too long for an IMU; if the time "
                              f"column {self.clock.column!r} is not in seconds, pass --time-unit ms/us/ns "
                              f"(time_unit=...)", UnitWarning, stacklevel=stacklevel)


def _concat(parts: List[Recording]) -> Recording:
    if len(parts) == 1:
        return parts[0]
    first = parts[0]

    def cat(key):
        vals = [getattr(p, key) for p in parts]
        return None if vals[0] is None else np.concatenate(vals)

    gaps, offset = [], 0
    for p in parts:
        gaps.extend((i + offset, dt) for i, dt in p.gaps)
        offset += len(p)
    extra = {k: np.concatenate([p.extra[k] for p in parts]) for k in first.extra}
    return replace(first, gyr=cat("gyr"), acc=cat("acc"), mag=cat("mag"), reference=cat("reference"),
                   mask=cat("mask"), t_s=cat("t_s"), extra=extra, gaps=gaps, units=dict(first.units))


# ---------------------------------------------------------------------------------------------
# Public readers
# ---------------------------------------------------------------------------------------------


def read_recording(path, *, format="auto", rate_hz=None, gyr_unit=None, acc_unit=None, columns=None,
                   time_unit=None) -> Recording:
    """Read a recording from a file.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    format : {"auto", "csv", "xsens", "broad", "parquet", "npz"}, default "auto"
        "auto" goes by the suffix: ``.csv``/``.tsv``/``.txt``/``.dat`` → an Xsens MT Manager
        export if the text starts with ``//`` header lines or has ``PacketCounter`` /
        ``SampleTimeFine`` columns, else generic CSV; ``.h5``/``.hdf5`` → BROAD;
        ``.parquet`` → Parquet; ``.npz`` → npz.
    rate_hz : float, optional
        Nominal sampling rate.  Overrides the file's rate (Xsens ``Update Rate``, the metadata of
        Parquet and npz files, BROAD's ``sampling_rate``) and the rate inferred from the time
        stamps (1 / median of the first :data:`RATE_STEPS` steps).  Required when the file has
        neither a rate nor time stamps.  Time stamps, where present, are kept as they are.
    gyr_unit : {"rad/s", "deg/s"}, optional
        Unit of the gyroscope columns in the file; converted to rad/s.  Overrides a unit in the
        column names (``gyr_x_deg_s``, ``gyr_x [deg/s]``).  Default: from the names, else rad/s.
    acc_unit : {"m/s2", "g"}, optional
        Unit of the accelerometer columns; converted to m/s² (1 g = 9.80665 m/s²).  Default: from
        the names (``acc_x_g``), else m/s².
    columns : mapping of str to str, optional
        Role → column name, overriding the detection for these roles.  Roles: ``time``,
        ``gyr_x``, ``gyr_y``, ``gyr_z``, ``acc_x``..``acc_z``, ``mag_x``..``mag_z``,
        ``quat_w``..``quat_z`` (scalar first) and ``mask``.  CSV, Xsens and Parquet only.
    time_unit : {"s", "ms", "us", "ns"}, optional
        Unit of the time column.  Default: from the name (``time_ms``, ``timestamp_us``,
        ``time [s]``), else seconds.  (Xsens ``SampleTimeFine`` is always 100 µs ticks.)

    Returns
    -------
    Recording
        ``gyr`` in rad/s, ``acc`` in m/s², ``t_s`` in seconds (or None), ``gaps`` listing the time
        steps over 1.5 nominal steps.

    Raises
    ------
    RecordingError
        For every problem with the file; the message starts with ``path:line:column:``.
    ValueError
        For a bad option value.

    Warns
    -----
    UnitWarning
        Where the data contradict the unit in effect: accelerometer median norm between 0.5 and 2
        with m/s² ("looks like g"), between 0.5 g and 2 g times 9.81 with g ("looks like m/s²"),
        gyroscope above 50 rad/s with rad/s ("looks like deg/s"), time step of a second or more
        ("not in seconds?").

    Notes
    -----
    **Xsens MT Manager exports.**  ``Acc_*`` is specific force in m/s², ``Gyr_*`` rad/s, ``Mag_*``
    arbitrary units normalised to the field at the factory (``units["mag"] = "a.u."``).  The rate
    comes from ``// Update Rate: 100.0Hz``; time from ``SampleTimeFine`` (100 µs ticks, 32-bit,
    unwrapped at 2³²) or else ``PacketCounter`` (16-bit, unwrapped at 65536) divided by the
    rate.  ``Quat_q0..q3`` (or ``Quat_w..z``; or ``Roll, Pitch, Yaw`` in degrees, ZYX) is the
    device's own estimate ``q_LS`` (sensor → local earth frame L, scalar first) and becomes
    ``reference``.  Its earth frame is the one named by a ``// Coordinate system:`` header line
    where the export has one, else **ENU**, the MTi's default local frame (MTi Family Reference
    Manual MT1600P, section 4.2.3: "By default, the local earth-fixed reference coordinate system
    L is defined as ... X positive to the East, Y positive to the North, Z positive when pointing
    up"; NED and NWU are alignment options of the device).

    **Generic CSV.**  One header line (it may follow ``#`` comment lines); delimiter comma,
    semicolon (with decimal comma where the data have one), tab or whitespace, taken from the
    header line.  Names are matched case-insensitively, ignoring ``_``, spaces and dots, with an
    optional ``imu`` prefix; a quaternion ``q0..q3`` is scalar first.  Other numeric columns go
    to ``extra`` as float64 (text in one of them later in the file is an error, as in any column
    read).  Blank lines are skipped; every other row has the header's fields (a trailing
    delimiter is fine), an empty cell being a missing value (NaN).
    """
    opts = _options(rate_hz, gyr_unit, acc_unit, columns, time_unit)
    src = _open_source(path, format, opts)
    reader = _Reader(src, opts)
    rec = _concat(list(reader.iterate(None, warn_prefix=False)))
    reader.check_units(rec.gyr, rec.acc, rec.t_s)
    return rec


def iter_recording(path, *, chunk_samples=_DEFAULT_CHUNK, format="auto", rate_hz=None, gyr_unit=None,
                   acc_unit=None, columns=None, time_unit=None) -> Iterator[Recording]:
    """Read a recording in consecutive chunks without loading the whole file.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    chunk_samples : int, default 1_000_000
        Largest number of samples per chunk (CSV chunks can be a little shorter where the file
        has blank lines, Parquet chunks where a row group ends).
    format, rate_hz, gyr_unit, acc_unit, columns, time_unit
        As for :func:`read_recording`.

    Returns
    -------
    iterator of Recording
        Consecutive chunks: concatenating their arrays (and their ``gaps``, shifted by the
        chunk offsets) gives exactly :func:`read_recording`'s result.  Each chunk has its own
        slice of ``t_s``; ``rate_hz`` is the same for all chunks (inferred, if needed, from the
        first :data:`RATE_STEPS` time steps, read ahead).  A chunk's ``gaps`` may have index 0:
        the step from the previous chunk's last sample.

    Notes
    -----
    The file is checked when this is called (format, header, columns, truncated last line); the
    data rows when the chunks are read.  Unit warnings look at the first :data:`RATE_STEPS`
    samples.  CSV is read with pandas ``chunksize``, Parquet by pyarrow batches, HDF5 by
    slicing; npz is loaded whole and sliced.
    """
    if isinstance(chunk_samples, bool) or not isinstance(chunk_samples, (int, np.integer)) or chunk_samples < 1:
        raise ValueError(f"chunk_samples must be a positive integer; got {chunk_samples!r}")
    opts = _options(rate_hz, gyr_unit, acc_unit, columns, time_unit)
    src = _open_source(path, format, opts)
    reader = _Reader(src, opts)
    return reader.iterate(int(chunk_samples), warn_prefix=True)


def read_broad(path) -> Recording:
    """Read one trial of the BROAD benchmark (Laidig et al. 2021, CC-BY-4.0) from its HDF5 file.

    ``imu_gyr`` (rad/s), ``imu_acc`` (m/s²), ``imu_mag`` (µT), ``opt_quat`` (ENU) as
    ``reference``, ``movement`` as ``mask``, the ``sampling_rate`` attribute as ``rate_hz``;
    other per-sample datasets (``opt_pos``) go to ``extra`` (``opt_pos_x``, ...).  Errors are
    :class:`RecordingError`.
    """
    return read_recording(path, format="broad")


def read_npz(path) -> Recording:
    """Read a recording written by :func:`write_npz` / :func:`write_recording`."""
    return read_recording(path, format="npz")


def example_recording() -> Recording:
    """The excerpt of BROAD trial 07 shipped with coahrs (see the README for its attribution)."""
    with resources.as_file(resources.files("coahrs") / "data" / "broad_07_excerpt.npz") as p:
        rec = read_npz(p)
    rec.units["mag"] = "uT"
    return rec


# ---------------------------------------------------------------------------------------------
# Atomic files
# ---------------------------------------------------------------------------------------------


# ---------------------------------------------------------------------------------------------
# Writing recordings
# ---------------------------------------------------------------------------------------------


def _check_recording(rec: Recording) -> int:
    n = len(rec)

    def shape(name, value, width):
        if value is None:
            return
        want = (n, width) if width else (n,)
        if np.shape(value) != want:
            raise ValueError(f"rec.{name} must have shape {want}; got {np.shape(value)}")

    shape("gyr", rec.gyr, 3)
    shape("acc", rec.acc, 3)
    shape("mag", rec.mag, 3)
    shape("reference", rec.reference, 4)
    shape("mask", rec.mask, 0)
    shape("t_s", rec.t_s, 0)
    if rec.gyr.ndim != 2:
        raise ValueError(f"rec.gyr must have shape (N, 3); got {np.shape(rec.gyr)}")
    if not (np.isfinite(rec.rate_hz) and rec.rate_hz > 0):
        raise ValueError(f"rec.rate_hz must be a positive number; got {rec.rate_hz!r}")
    if rec.t_s is not None and n > 1 and not np.all(np.diff(np.asarray(rec.t_s, dtype=float)) > 0):
        raise ValueError("rec.t_s must increase strictly (and be finite)")
    if rec.reference_frame not in FRAMES:
        raise ValueError(f"rec.reference_frame must be one of {', '.join(FRAMES)}; got {rec.reference_frame!r}")
    for k, v in rec.extra.items():
        if not isinstance(k, str):
            raise ValueError(f"rec.extra keys must be strings; got {k!r}")
        if np.ndim(v) < 1 or len(v) != n or np.asarray(v).dtype.kind not in "fiub":
            raise ValueError(f"rec.extra[{k!r}] must be a numeric per-sample array of length {n}")
    return n


def _write_npz(path, rec: Recording) -> None:
    _check_recording(rec)
    arrays = {"gyr": np.asarray(rec.gyr), "acc": np.asarray(rec.acc), "rate_hz": np.float64(rec.rate_hz),
              "reference_frame": np.str_(rec.reference_frame), "name": np.str_(rec.name),
              "units": np.str_(json.dumps(rec.units))}
    for key in ("mag", "reference", "mask", "t_s"):
        value = getattr(rec, key)
        if value is not None:
            arrays[key] = np.asarray(value)
    for k, v in rec.extra.items():
        arrays["extra." + k] = np.asarray(v)
    with AtomicPath(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)


def _write_parquet(path, rec: Recording) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    n = _check_recording(rec)
    cols: Dict[str, np.ndarray] = {}
    roles: Dict[str, str] = {}

    def put(role, name, values):
        cols[name] = np.ascontiguousarray(values)
        roles[role] = name

    if rec.t_s is not None:
        put("time", "time_s", np.asarray(rec.t_s, dtype=np.float64))
    for group, arr, parts in (("gyr", rec.gyr, "xyz"), ("acc", rec.acc, "xyz"), ("mag", rec.mag, "xyz"),
                              ("quat", rec.reference, "wxyz")):
        if arr is None:
            continue
        arr = np.asarray(arr, dtype=np.float64)
        for c, p in enumerate(parts):
            put(f"{group}_{p}", f"{group}_{p}", arr[:, c])
    if rec.mask is not None:
        put("mask", "mask", np.asarray(rec.mask, dtype=bool))
    extra = {}
    for k, v in rec.extra.items():
        name = k if k not in cols else f"extra.{k}"
        i = 1
        while name in cols:
            name, i = f"extra{i}.{k}", i + 1
        cols[name] = np.ascontiguousarray(v)
        extra[k] = name
    meta = {"kind": "recording", "version": 1, "rate_hz": float(rec.rate_hz),
            "reference_frame": rec.reference_frame, "name": rec.name, "units": rec.units,
            "columns": roles, "extra": extra, "samples": n}
    table = pa.table({k: pa.array(v) for k, v in cols.items()}) if cols else pa.table({})
    table = table.replace_schema_metadata({b"coahrs": json.dumps(meta).encode()})
    with AtomicPath(path) as tmp:
        pq.write_table(table, tmp)


def write_recording(path, rec: Recording) -> None:
    """Write a recording losslessly, by suffix: ``.npz`` (compressed) or ``.parquet``.

    Everything :func:`read_recording` returns comes back identical (arrays, dtypes of ``extra``,
    NaN rows of ``reference``, ``t_s``, ``rate_hz``, frame, name, units); ``source`` becomes the
    path read and ``gaps`` is recomputed from ``t_s`` and ``rate_hz``.  Parquet columns:
    ``time_s``, ``gyr_x``..``acc_z``, ``mag_*``, ``quat_w``..``quat_z``, ``mask``, then the
    extras by name, with the rest in the schema metadata ``coahrs`` (JSON).  Written to a
    temporary file in the same folder and renamed.

    Parameters
    ----------
    path : str or os.PathLike
        Target file; its suffix picks the format.
    rec : Recording
        The recording (``extra`` values must be numeric arrays of length N; 1-D for Parquet).

    Raises
    ------
    ValueError
        For an unknown suffix or an inconsistent recording.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".npz":
        _write_npz(path, rec)
    elif suffix in (".parquet", ".pq"):
        for k, v in rec.extra.items():
            if np.ndim(v) != 1:
                raise ValueError(f"rec.extra[{k!r}] must be 1-D to be written to Parquet; got shape {np.shape(v)}")
        _write_parquet(path, rec)
    else:
        raise ValueError(f"write_recording writes .npz or .parquet files; got {Path(path).name!r}")


def write_npz(path, rec: Recording) -> None:
    """Write a recording as a compressed ``.npz`` (lossless; see :func:`write_recording`)."""
    _write_npz(path, rec)


# ---------------------------------------------------------------------------------------------
# Orientation files
# ---------------------------------------------------------------------------------------------


def _euler_deg(quat: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (degrees, ZYX) of each row; NaN where the quaternion is not finite or zero."""
    out = np.full((quat.shape[0], 3), np.nan)
    with np.errstate(invalid="ignore"):
        ok = np.all(np.isfinite(quat), axis=1) & (np.linalg.norm(quat, axis=1) > 1e-12)
    if ok.any():
        out[ok] = np.atleast_2d(euler_from_quat(quat[ok]))
    return out


def _orientation_format(path, format) -> str:
    allowed = ("auto", "csv", "parquet", "hdf5")
    if format not in allowed:
        raise ValueError(f"format must be one of {', '.join(allowed)}; got {format!r}")
    if format != "auto":
        return format
    suffix = Path(path).suffix.lower()
    fmt = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet", ".h5": "hdf5", ".hdf5": "hdf5"}.get(suffix)
    if fmt is None:
        raise ValueError(f"cannot tell the format of {Path(path).name!r}: use a .csv, .parquet, .h5 or .hdf5 "
                         f"suffix or pass format=")
    return fmt


class _CsvOut:
    """CSV through pyarrow's writer: shortest round-trip float text, ``nan`` for missing values."""

    def __init__(self, tmp, columns, frame, rate_hz):
        import pyarrow as pa
        import pyarrow.csv as pcsv

        self.pa = pa
        self.fh = open(tmp, "wb")
        rate = "" if rate_hz is None else f"; rate_hz={rate_hz!r}"
        self.fh.write(f"# coahrs orientation; frame={frame}{rate}\n".encode())
        self.fh.write((",".join(columns) + "\n").encode())
        self.schema = pa.schema([(c, pa.float64()) for c in columns])
        self.writer = pcsv.CSVWriter(self.fh, self.schema,
                                     write_options=pcsv.WriteOptions(include_header=False, quoting_style="none"))

    def append(self, cols):
        self.writer.write_table(self.pa.table(cols, schema=self.schema))

    def close(self):
        try:
            self.writer.close()
        finally:
            self.fh.close()


class _ParquetOut:
    def __init__(self, tmp, columns, frame, rate_hz):
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.pa = pa
        meta = {"kind": "orientation", "frame": frame, "rate_hz": rate_hz}
        self.schema = pa.schema([(c, pa.float64()) for c in columns],
                                metadata={b"coahrs": json.dumps(meta).encode()})
        # All columns are float64 time series: a dictionary never pays, and trying one first costs
        # more than writing the column (8x for a short file, 2x for a long one).
        self.writer = pq.ParquetWriter(str(tmp), self.schema, use_dictionary=False)

    def append(self, cols):
        self.writer.write_table(self.pa.table(cols, schema=self.schema))

    def close(self):
        self.writer.close()


class _Hdf5Out:
    def __init__(self, tmp, columns, frame, rate_hz):
        import h5py

        self.f = h5py.File(tmp, "w")
        self.f.attrs["frame"] = frame
        if rate_hz is not None:
            self.f.attrs["rate_hz"] = float(rate_hz)
        self.f.attrs["columns"] = json.dumps(list(columns))
        self.f.attrs["kind"] = "coahrs orientation"
        for c in columns:
            self.f.create_dataset(c, shape=(0,), maxshape=(None,), dtype="f8", chunks=(16384,))

    def append(self, cols):
        for c, v in cols.items():
            ds = self.f[c]
            n = ds.shape[0]
            ds.resize((n + len(v),))
            ds[n:] = v

    def close(self):
        self.f.close()


_OUT = {"csv": _CsvOut, "parquet": _ParquetOut, "hdf5": _Hdf5Out}


class OrientationWriter:
    """Write an orientation file chunk by chunk, atomically.

    Columns ``time_s, q_w, q_x, q_y, q_z, roll_deg, pitch_deg, yaw_deg`` (Euler angles from
    :func:`coahrs.frames.euler_from_quat`: ZYX, degrees, in ``frame``; NaN where the quaternion
    is not finite), then ``error_columns``.  The data go to a temporary file in the target's
    folder, renamed into place when the ``with`` block ends normally and deleted when it ends by
    an exception, so the target is either the complete new file or untouched (a crash that kills
    the process can leave a hidden ``.NAME.XXXXXXXX.tmp`` file, never a half-written target).

    Parameters
    ----------
    path : str or os.PathLike
        Target file.
    frame : {"NED", "ENU", "NWU"}
        Earth frame of the quaternions (stored in the file).
    rate_hz : float, optional
        Sampling rate; stored, and used for ``time_s`` where :meth:`write` gets no ``t_s``
        (sample k is at ``k / rate_hz``, counted across writes).
    format : {"auto", "csv", "parquet", "hdf5"}, default "auto"
        "auto" goes by the suffix (``.csv``, ``.parquet``, ``.h5``/``.hdf5``).  CSV: a first line
        ``# coahrs orientation; frame=ENU; rate_hz=100.0``, then the header and the rows (full
        precision, ``nan`` for missing).  Parquet: float64 columns, frame and rate in the schema
        metadata ``coahrs``.  HDF5: one 1-D dataset per column, attributes ``frame``,
        ``rate_hz`` (when given) and ``columns`` (JSON list, the column order).
    error_columns : sequence of str, default ()
        Names of the error columns (e.g. ``err_total_deg``, ``err_heading_deg``,
        ``err_inclination_deg``); every :meth:`write` must then pass ``errors`` with exactly
        these keys.

    Examples
    --------
    >>> with OrientationWriter("out.parquet", frame="ENU", rate_hz=100.0) as w:   # doctest: +SKIP
    ...     for rec in iter_recording("big.csv"):
    ...         w.write(obs.process(rec.gyr, rec.acc, rec.mag), t_s=rec.t_s)
    """

    def __init__(self, path, *, frame, rate_hz=None, format="auto", error_columns=()):
        self.path = Path(path)
        self.format = _orientation_format(path, format)
        if not isinstance(frame, str) or frame.upper() not in FRAMES:
            raise ValueError(f"frame must be one of {', '.join(FRAMES)}; got {frame!r}")
        self.frame = frame.upper()
        if rate_hz is not None:
            rate_hz = float(rate_hz)
            if not (np.isfinite(rate_hz) and rate_hz > 0):
                raise ValueError(f"rate_hz must be a positive number; got {rate_hz!r}")
        self.rate_hz = rate_hz
        if isinstance(error_columns, str):
            error_columns = (error_columns,)
        self.error_columns = tuple(str(c) for c in error_columns)
        bad = [c for c in self.error_columns if c in ORIENTATION_COLUMNS or self.error_columns.count(c) > 1 or not c]
        if bad:
            raise ValueError(f"error_columns must be distinct names other than {', '.join(ORIENTATION_COLUMNS)}; "
                             f"got {list(self.error_columns)}")
        self.columns = ORIENTATION_COLUMNS + self.error_columns
        self.samples = 0
        self._out = None
        self._tmp = None

    def __enter__(self) -> "OrientationWriter":
        if self._tmp is not None:
            raise RuntimeError("OrientationWriter is already open")
        self._tmp = temp_path(self.path)
        try:
            self._out = _OUT[self.format](self._tmp, self.columns, self.frame, self.rate_hz)
        except BaseException:
            os.unlink(self._tmp)
            raise
        return self

    def write(self, quat, t_s=None, errors=None) -> None:
        """Append samples.

        Parameters
        ----------
        quat : array_like, shape (n, 4) or (4,)
            Quaternions ``[w, x, y, z]`` sensor → earth (written as given, not normalised).
        t_s : array_like, shape (n,), optional
            Times in seconds; default from ``rate_hz`` (a ValueError without either).
        errors : mapping of str to array_like (n,), optional
            One array per name in ``error_columns`` (degrees).
        """
        if self._out is None:
            raise RuntimeError("use OrientationWriter in a with block: with OrientationWriter(...) as w: w.write(...)")
        q = np.asarray(quat, dtype=np.float64)
        if q.ndim == 1 and q.shape == (4,):
            q = q[None, :]
        if q.ndim != 2 or q.shape[1] != 4:
            raise ValueError(f"quat must have shape (n, 4); got {np.shape(quat)}")
        n = q.shape[0]
        if t_s is None:
            if self.rate_hz is None:
                raise ValueError("give t_s or, when opening the writer, rate_hz")
            t = (self.samples + np.arange(n)) / self.rate_hz
        else:
            t = np.asarray(t_s, dtype=np.float64).reshape(-1)
            if t.shape != (n,):
                raise ValueError(f"t_s must have shape ({n},); got {np.shape(t_s)}")
        errors = dict(errors or {})
        if set(errors) != set(self.error_columns):
            raise ValueError(f"errors must have exactly the keys {list(self.error_columns)} given as "
                             f"error_columns; got {sorted(errors)}")
        rpy = _euler_deg(q)
        cols = {"time_s": t, "q_w": q[:, 0], "q_x": q[:, 1], "q_y": q[:, 2], "q_z": q[:, 3],
                "roll_deg": rpy[:, 0], "pitch_deg": rpy[:, 1], "yaw_deg": rpy[:, 2]}
        for c in self.error_columns:
            e = np.asarray(errors[c], dtype=np.float64).reshape(-1)
            if e.shape != (n,):
                raise ValueError(f"errors[{c!r}] must have shape ({n},); got {np.shape(errors[c])}")
            cols[c] = e
        self._out.append({c: np.ascontiguousarray(cols[c]) for c in self.columns})
        self.samples += n

    def __exit__(self, exc_type, exc, tb):
        out, tmp = self._out, self._tmp
        self._out = self._tmp = None
        if exc_type is None:
            try:
                out.close()
            except BaseException:
                os.unlink(tmp)
                raise
            os.replace(tmp, self.path)
        else:
            try:
                out.close()
            except Exception:
                pass
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        return False


_WRITE_CHUNK = 100_000


def write_orientation(path, *, quat, frame, t_s=None, rate_hz=None, errors=None, format="auto") -> None:
    """Write orientations (and errors) to one file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Target file; ``.csv``, ``.parquet``, ``.h5``/``.hdf5`` (or ``format``).
    quat : array_like, shape (N, 4)
        Quaternions ``[w, x, y, z]`` sensor → earth in ``frame``.
    frame : {"NED", "ENU", "NWU"}
        Earth frame, stored in the file.
    t_s : array_like, shape (N,), optional
        Times in seconds; default ``arange(N) / rate_hz``.
    rate_hz : float, optional
        Sampling rate (stored; needed without ``t_s``).
    errors : mapping of str to array_like (N,), optional
        Error columns in degrees, e.g. ``{"err_total_deg": ..., "err_heading_deg": ...,
        "err_inclination_deg": ...}``.
    format : {"auto", "csv", "parquet", "hdf5"}, default "auto"

    Notes
    -----
    Columns and file layout as for :class:`OrientationWriter`, which this uses (in chunks of
    100 000 rows).  Read back with :func:`read_orientation`.
    """
    q = np.asarray(quat, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f"quat must have shape (N, 4); got {np.shape(quat)}")
    n = q.shape[0]
    if t_s is not None:
        t_s = np.asarray(t_s, dtype=np.float64)
        if t_s.shape != (n,):
            raise ValueError(f"t_s must have shape ({n},); got {t_s.shape}")
    elif rate_hz is None:
        raise ValueError("give t_s or rate_hz")
    errors = {str(k): np.asarray(v, dtype=np.float64) for k, v in (errors or {}).items()}
    for k, v in errors.items():
        if v.shape != (n,):
            raise ValueError(f"errors[{k!r}] must have shape ({n},); got {v.shape}")
    with OrientationWriter(path, frame=frame, rate_hz=rate_hz, format=format, error_columns=tuple(errors)) as w:
        for i in range(0, n, _WRITE_CHUNK):
            sl = slice(i, i + _WRITE_CHUNK)
            w.write(q[sl], t_s=None if t_s is None else t_s[sl], errors={k: v[sl] for k, v in errors.items()})


def _require_orientation_columns(path, names):
    missing = [c for c in ("time_s", "q_w", "q_x", "q_y", "q_z") if c not in names]
    if missing:
        raise RecordingError(path, f"not an orientation file: no column {', '.join(missing)} "
                                   f"(found: {_found(names)})")


def read_orientation(path) -> dict:
    """Read an orientation file written by :func:`write_orientation` / :class:`OrientationWriter`.

    Parameters
    ----------
    path : str or os.PathLike
        ``.csv`` (also one without the ``# coahrs orientation`` line), ``.parquet``, ``.h5`` or
        ``.hdf5``.

    Returns
    -------
    dict
        ``time_s`` (N,), ``quat`` (N, 4), ``euler_deg`` (N, 3) (computed from ``quat`` when the
        file has no angles), ``frame`` (str, or None where the file does not say), ``rate_hz``
        (float or None), and every other column (the ``err_*`` columns) as an (N,) array.

    Raises
    ------
    RecordingError
        For a file that is not an orientation file (missing columns, text in a number column...).
    """
    path = os.fspath(path)
    suffix = Path(path).suffix.lower()
    if not os.path.exists(path):
        raise RecordingError(path, "no such file")
    if os.path.isdir(path):
        raise RecordingError(path, "is a folder, not a file")
    lines = None
    if suffix in (".csv", ".tsv", ".txt"):
        frame, rate, cols, lines = _read_orientation_text(path, suffix)
    elif suffix in (".parquet", ".pq"):
        frame, rate, cols = _read_orientation_parquet(path)
    elif suffix in (".h5", ".hdf5"):
        import h5py

        try:
            f = h5py.File(path, "r")
        except OSError as exc:
            raise RecordingError(path, f"not a readable HDF5 file ({exc})") from None
        try:
            with f:
                frame, rate, cols = _read_orientation_hdf5(path, f, h5py)
        except RecordingError:
            raise
        except _HDF5_ERRORS as exc:
            raise RecordingError(path, f"not a readable HDF5 file ({_one_line(exc)})") from None
    else:
        raise RecordingError(path, f"unknown orientation file type {suffix or '(no suffix)'!r} "
                                   f"(.csv, .parquet, .h5, .hdf5)")
    n = cols["time_s"].shape[0]
    for name, v in cols.items():
        if v.shape != (n,):
            raise RecordingError(path, f"{v.shape[0]} values, but time_s has {n}", column=name)
    bad = ~np.isfinite(cols["time_s"])
    if bad.any():
        j = int(np.argmax(bad))
        if lines is not None:
            raise RecordingError(path, "time is missing or not finite", line=int(lines[j]), column="time_s")
        raise RecordingError(path, f"time is missing or not finite at sample {j + 1}", column="time_s")
    quat = np.column_stack([cols.pop(c) for c in ("q_w", "q_x", "q_y", "q_z")])
    if all(c in cols for c in ("roll_deg", "pitch_deg", "yaw_deg")):
        euler = np.column_stack([cols.pop(c) for c in ("roll_deg", "pitch_deg", "yaw_deg")])
    else:
        euler = _euler_deg(quat)
    out = {"time_s": cols.pop("time_s"), "quat": quat, "euler_deg": euler, "frame": frame, "rate_hz": rate}
    out.update(cols)
    return out


def _orientation_frame(path, frame, line=None):
    """``frame`` as stored in an orientation file: None, or one of FRAMES (else RecordingError)."""
    if isinstance(frame, bytes):
        frame = frame.decode("utf-8", errors="replace")
    if frame is None or (isinstance(frame, str) and frame.upper() in FRAMES):
        return None if frame is None else frame.upper()
    raise RecordingError(path, f"the frame must be one of {', '.join(FRAMES)}; got {_short(frame)}", line=line)


def _read_orientation_text(path, suffix):
    import csv

    import pandas as pd

    frame, rate, comments = None, None, []
    with _open_text(path) as fh:
        head = fh.read(1 << 16)
    if not head.strip():
        raise RecordingError(path, "empty file")
    for line in head.split("\n"):
        if line.startswith("#"):
            comments.append(line)
        else:
            break
    for i, c in enumerate(comments):
        m = re.search(r"frame\s*=\s*(\w+)", c)
        if m:
            frame = _orientation_frame(path, m.group(1), line=i + 1)
        m = re.search(r"rate_hz\s*=\s*([0-9.eE+-]+)", c)
        if m:
            try:
                rate = float(m.group(1))
            except ValueError:
                rate = math.nan
            if not (math.isfinite(rate) and rate > 0):
                raise RecordingError(path, f"rate_hz in the header is not a positive number: {m.group(1)!r}",
                                     line=i + 1)
    csv_file = suffix == ".csv"
    kw = dict(sep="," if csv_file else None, index_col=False, skip_blank_lines=False,
              engine="c" if csv_file else "python")
    try:
        with _open_text(path) as fh:
            for _ in comments:
                fh.readline()
            names = [str(c) for c in pd.read_csv(fh, nrows=0, **kw).columns]
    except (pd.errors.ParserError, ValueError, csv.Error) as exc:
        raise RecordingError(path, f"cannot parse the file: {_one_line(exc)}") from None
    _require_orientation_columns(path, names)
    try:
        with _open_text(path) as fh:
            for _ in comments:
                fh.readline()
            df = pd.read_csv(fh, **kw)
    except (pd.errors.ParserError, ValueError, csv.Error) as exc:
        raise RecordingError(path, f"cannot parse the file: {_one_line(exc)}") from None
    df = df[~df.isna().all(axis=1).to_numpy()]              # blank lines
    header_line = len(comments) + 1
    lines = header_line + 1 + df.index.to_numpy()
    if csv_file and len(df.columns):
        # pandas fills the fields missing from a short (cut) row with NaN, as if they were empty.
        want = len(df.columns)
        with _LineCursor(path, "utf-8-sig") as cursor:
            for line_no in lines[df[df.columns[-1]].isna().to_numpy()]:
                got = _count_fields(cursor.line(int(line_no)).rstrip("\r\n"), ",")
                if got < want:
                    raise RecordingError(path, f"too few fields ({got}; the header has {want})", line=int(line_no))
    cols = {}
    for c in df.columns:
        s = df[c]
        if s.dtype.kind not in "fiub":
            v = pd.to_numeric(s, errors="coerce")
            bad = v.isna().to_numpy() & s.notna().to_numpy()
            if bad.any():
                j = int(np.argmax(bad))
                raise RecordingError(path, f"not a number: {str(s.iloc[j]).strip()!r}",
                                     line=int(lines[j]), column=str(c))
            s = v
        cols[str(c)] = s.to_numpy(dtype=np.float64)
    return frame, rate, cols, lines


def _read_orientation_parquet(path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        _require_orientation_columns(path, pq.read_schema(path).names)
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise RecordingError(path, f"not a readable Parquet file ({_one_line(exc)})") from None
    frame, rate, cols = None, None, {}
    meta = _coahrs_meta(table.schema.metadata)
    if meta:
        frame = _orientation_frame(path, meta.get("frame"))
        rate = None if meta.get("rate_hz") is None else _file_rate(path, meta["rate_hz"], "rate_hz in the metadata")
    for name in table.column_names:
        col = table.column(name)
        if not (pa.types.is_floating(col.type) or pa.types.is_integer(col.type)):
            raise RecordingError(path, f"not a number column ({col.type})", column=name)
        cols[name] = _arrow_np(col.combine_chunks() if col.num_chunks != 1 else col.chunk(0))
    return frame, rate, cols


def _read_orientation_hdf5(path, f, h5py):
    frame = _orientation_frame(path, f.attrs.get("frame"))
    rate = _file_rate(path, f.attrs["rate_hz"], "attribute rate_hz") if "rate_hz" in f.attrs else None
    if "columns" in f.attrs:
        try:
            order = json.loads(f.attrs["columns"])
        except (ValueError, TypeError):
            order = None
        if not (isinstance(order, list) and all(isinstance(c, str) for c in order)):
            raise RecordingError(path, f"attribute columns is not a JSON list of column names: "
                                       f"{_short(f.attrs['columns'])}")
    else:
        order = list(f.keys())
    _require_orientation_columns(path, [k for k in order if k in f])
    cols = {}
    for name in order:
        if name not in f:
            continue
        obj = f[name]
        if isinstance(obj, h5py.Dataset) and obj.ndim == 1 and obj.dtype.kind in "iuf":
            cols[name] = np.asarray(obj[:], dtype=np.float64)
        elif name in ORIENTATION_COLUMNS[:5]:
            raise RecordingError(path, "not a 1-D dataset of numbers", column=name)
    return frame, rate, cols
