"""Which file column plays which role, in which unit: the column-name and unit detection.

A column name maps to a role of :data:`ROLES` (``Gyr_X``, ``gyro_x``, ``gx``, ``wx`` → ``gyr_x``;
``time``, ``timestamp``, ``t`` → ``time``...) and may carry a unit (``gyr_x_deg_s``,
``acc_x [g]``, ``time_ms``).  :func:`detect` turns the names of a file (and the ``columns``,
``gyr_unit``, ``acc_unit``, ``time_unit`` options) into a :class:`Layout`, which every reader
of a table (text, Parquet) uses.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Dict, Optional, Sequence, Tuple

from ..frames import STANDARD_GRAVITY
from .errors import RecordingError

__all__ = ["ROLES", "TIME_SCALE", "GYR_SCALE", "ACC_SCALE", "GROUP_TITLE", "LOOKED_FOR", "canon_unit",
           "name_key", "is_unit", "recognised", "role_and_unit", "name_rank", "found", "Layout", "detect"]

#: Roles a file column can play (keys of the ``columns`` option of :func:`read_recording`).
ROLES = ("time",
         "gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z", "mag_x", "mag_y", "mag_z",
         "quat_w", "quat_x", "quat_y", "quat_z", "mask", "date")

#: Seconds per unit of a time column.
TIME_SCALE = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
#: rad/s per unit of a gyroscope column, m/s² per unit of an accelerometer column.
GYR_SCALE = {"rad/s": 1.0, "deg/s": math.pi / 180.0, "mrad/s": 1e-3}
ACC_SCALE = {"m/s2": 1.0, "g": STANDARD_GRAVITY, "mg": STANDARD_GRAVITY * 1e-3}

_GROUP_WORDS = {
    "gyr": ("gyr", "gyro", "gyros", "gyroscope", "g", "w", "omega", "angvel", "angularvelocity",
            "angularrate"),
    "acc": ("acc", "accel", "accl", "accelerometer", "acceleration", "a"),
    "mag": ("mag", "magn", "magnetometer", "magnetic", "magneticfield", "m"),
}
_QUAT_WORDS = ("quat", "q", "quaternion", "quatq", "refquat", "optquat", "orientation")
_QUAT_PARTS = {"w": "w", "x": "x", "y": "y", "z": "z", "0": "w", "1": "x", "2": "y", "3": "z"}
_TIME_WORDS = ("time", "timestamp", "timestamps", "t", "times", "sampletime", "datetime")
_MASK_WORDS = ("mask", "movement")
# Columns of Xsens exports that play their role in Xsens files only (name keys).
_XSENS_SPECIAL = ("packetcounter", "sampletimefine", "roll", "pitch", "yaw", "eulerx", "eulery", "eulerz")
_DATE_WORDS = ("date", "day")

LOOKED_FOR = {
    "gyr": "gyr_x/Gyr_X/gyro_x/gx/GyrX/wx/omega_x/gyr_x_deg_s/...",
    "acc": "acc_x/Acc_X/accel_x/ax/AccX/acc_x_g/...",
    "mag": "mag_x/Mag_X/magn_x/mx/...",
    "time": "time/timestamp/t/time_s/time_ms/timestamp_us/...",
}
GROUP_TITLE = {"gyr": "gyroscope", "acc": "accelerometer", "mag": "magnetometer", "quat": "reference quaternion"}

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
for _w in _DATE_WORDS:
    _NAME_TO_ROLE[_w] = "date"

# Vendors' names that the word lists above do not cover.  Shimmer (Consensys): "<Device>_<Signal>
# _CAL", calibrated values; "_RAW"/"_UNCAL" columns are ADC counts and stay unrecognised (extra).
# Shimmer3 has a low-noise and a wide-range accelerometer: the low-noise one is taken, the
# wide-range one goes to extra (rank 1); of the time stamps the Unix one is taken, then the one
# synchronised between devices, then the one counting from the start.
_SHIMMER = re.compile(r"^(?:.+?_)?(?P<sig>timestamp_unix|timestampsync_unix|timestamp|accel_ln|accel_wr|accel|gyro|mag)"
                      r"(?:_(?P<axis>[xyz]))?_cal$", re.IGNORECASE)
_SHIMMER_ROLE = {"accel_ln": ("acc", 0), "accel_wr": ("acc", 1), "accel": ("acc", 0), "gyro": ("gyr", 0),
                 "mag": ("mag", 0)}
# EuRoC/ASL (Kalibr): w_RS_S_x is the angular velocity of S relative to R in S, a_RS_S_x the
# specific force.
_EUROC = re.compile(r"^(?P<q>[wa])_[a-z]+_[a-z]+_(?P<axis>[xyz])$", re.IGNORECASE)

# Unit suffixes written as name tokens (gyr_x_deg_s, acc_x_g, time_ms), longest first.
_SUFFIX_UNITS = [
    (("deg", "per", "s"), "deg/s"), (("rad", "per", "s"), "rad/s"), (("m", "s", "2"), "m/s2"),
    (("deg", "s"), "deg/s"), (("deg", "sec"), "deg/s"), (("rad", "s"), "rad/s"), (("rad", "sec"), "rad/s"),
    (("m", "s2"), "m/s2"), (("m", "ss"), "m/s2"),
    (("mrad", "s"), "mrad/s"), (("mrads",), "mrad/s"),
    (("degs",), "deg/s"), (("dps",), "deg/s"), (("degps",), "deg/s"), (("rads",), "rad/s"), (("radps",), "rad/s"),
    (("ms2",), "m/s2"), (("mps2",), "m/s2"), (("g",), "g"), (("mg",), "mg"),
    (("ut",), "uT"), (("nt",), "nT"), (("gauss",), "G"), (("mgauss",), "mG"), (("au",), "a.u."),
    (("s",), "s"), (("sec",), "s"), (("ms",), "ms"), (("us",), "us"), (("ns",), "ns"),
]
_UNIT_ALIASES = {
    "deg/s": "deg/s", "deg/sec": "deg/s", "dps": "deg/s", "degs": "deg/s", "degps": "deg/s", "degs-1": "deg/s",
    "mrad/s": "mrad/s", "mrads": "mrad/s", "mrads-1": "mrad/s", "mrad/sec": "mrad/s",
    "rad/s": "rad/s", "rad/sec": "rad/s", "rads": "rad/s", "radps": "rad/s", "rads-1": "rad/s",
    "m/s2": "m/s2", "m/s/s": "m/s2", "ms-2": "m/s2", "m/sec2": "m/s2", "mps2": "m/s2", "ms2": "m/s2",
    "g": "g", "mg": "mg", "ut": "uT", "microtesla": "uT", "nt": "nT", "mt": "mT", "gauss": "G", "mgauss": "mG",
    "a.u.": "a.u.", "au": "a.u.", "arb": "a.u.", "arb.u.": "a.u.",
    "s": "s", "sec": "s", "secs": "s", "second": "s", "seconds": "s", "ms": "ms", "msec": "ms",
    "us": "us", "usec": "us", "ns": "ns", "nsec": "ns",
}
_KNOWN_UNITS = frozenset(_UNIT_ALIASES.values())
# A unit in brackets at the end of a name: "acc_x [g]", "Time (s)", Shimmer's "... (m/(s^2))".
_UNIT_TAIL = re.compile(r"^(?P<base>.*?)\s*[\[\(\{](?P<unit>(?:[^\]\)\}\(]|\([^\)]*\))*)[\]\)\}]\s*$")
_GROUP_UNITS = {"gyr": ("rad/s", "deg/s", "mrad/s"), "acc": ("m/s2", "g", "mg"), "time": tuple(TIME_SCALE),
                "quat": (), "mask": ()}
_MAG_FROM_ACC_UNIT = {"g": "G", "mg": "mG"}   # mag_x_g is gauss, not g
_UNIT_EXAMPLE = {"gyr": "deg/s", "acc": "g"}    # for the fix of a unit error: a value the option takes


def canon_unit(text: str) -> str:
    """The canonical spelling of a unit (``"°/s"``, ``"deg/sec"`` → ``"deg/s"``); unknown text unchanged."""
    t = (text.strip().lower().replace(" ", "").replace("°", "deg").replace("µ", "u").replace("μ", "u")
         .replace("²", "2").replace("^", "").replace("**", "").replace("(", "").replace(")", ""))
    return _UNIT_ALIASES.get(t, text.strip())


def name_key(text: str) -> str:
    """A column name reduced for matching: lower case, letters and digits only, no ``imu`` prefix."""
    key = re.sub(r"[^0-9a-z]", "", text.lower())
    if key.startswith("imu") and key[3:] in _NAME_TO_ROLE:
        key = key[3:]
    return key


def is_unit(text: str) -> bool:
    """Whether ``text`` is a unit coahrs knows (``"deg/s"``, ``"m/(s^2)"``, ``"ms"``, ``"µT"``...)."""
    return canon_unit(text) in _KNOWN_UNITS


def recognised(name: str) -> bool:
    """Whether the column name ``name`` plays a role of :data:`ROLES`."""
    return _parse_name(name) is not None


def role_and_unit(name: str) -> Optional[Tuple[str, Optional[str]]]:
    """``(role, unit)`` of the column name ``name`` (``"Gyroscope X (deg/s)"`` → ``("gyr_x",
    "deg/s")``), unit None where the name has none; None where the name plays no role."""
    return _parse_name(name)


def _group_of(role: str) -> str:
    return role.split("_")[0] if role not in ("time", "mask", "date") else role


def _vendor_role(base: str) -> Optional[Tuple[str, Optional[str], int]]:
    """``(role, unit, rank)`` of a vendor's column name (Shimmer, EuRoC), else None."""
    m = _SHIMMER.match(base)
    if m:
        sig, axis = m.group("sig").lower(), m.group("axis")
        if sig.startswith("timestamp"):
            # Shimmer's calibrated time stamps are milliseconds (Consensys user manual)
            rank = {"timestamp_unix": 0, "timestampsync_unix": 1}.get(sig, 2)
            return ("time", "ms", rank) if axis is None else None
        if axis is None:
            return None
        group, rank = _SHIMMER_ROLE[sig]
        return f"{group}_{axis.lower()}", None, rank
    m = _EUROC.match(base)
    if m:
        return f"{'gyr' if m.group('q').lower() == 'w' else 'acc'}_{m.group('axis').lower()}", None, 0
    return None


def _role_of(base: str) -> Optional[str]:
    role = _NAME_TO_ROLE.get(name_key(base))
    if role is None:
        v = _vendor_role(base)
        role = v[0] if v else None
    return role


def name_rank(name: str) -> int:
    """0, or 1 for a column that gives way to another of the same role (Shimmer's wide-range
    accelerometer, its time stamp from the start)."""
    m = _UNIT_TAIL.match(str(name).strip())                 # without "(ms)"
    v = _vendor_role(m.group("base") if m and m.group("base") else str(name).strip())
    return v[2] if v else 0


def _parse_name(name: str) -> Optional[Tuple[str, Optional[str]]]:
    """``(role, unit)`` of a column name, or None; unit None where the name has none."""
    text = str(name).strip()
    m = _UNIT_TAIL.match(text)
    if m and m.group("base"):
        role = _role_of(m.group("base"))
        if role is not None:
            unit = canon_unit(m.group("unit"))
            if role.startswith("mag"):
                unit = _MAG_FROM_ACC_UNIT.get(unit, unit)
            return role, unit
    tokens = [t for t in re.split(r"[_\s\-.]+", text.lower()) if t]
    for suffix, unit in _SUFFIX_UNITS:
        k = len(suffix)
        if len(tokens) > k and tuple(tokens[-k:]) == suffix:
            role = _NAME_TO_ROLE.get(name_key("".join(tokens[:-k])))
            if role is None:
                continue
            group = _group_of(role)
            if group == "mag":
                return role, _MAG_FROM_ACC_UNIT.get(unit, unit)
            if unit in _GROUP_UNITS.get(group, ()):
                return role, unit
    role = _NAME_TO_ROLE.get(name_key(text))
    if role is None:
        v = _vendor_role(text)
        return v[:2] if v else None
    return role, None


def found(names) -> str:
    """The column names of a file for an error message (the first 40), on one line: a quoted name
    may hold a line break, which the message shows as ``\\n``."""
    names = [str(n).replace("\r", "\\r").replace("\n", "\\n") for n in names]
    if not names:
        return "no columns"
    shown = ", ".join(names[:40])
    return shown + (f", ... ({len(names)} in all)" if len(names) > 40 else "")


@dataclass
class Layout:
    """Where a reader finds each role in a file's columns, and the units in effect."""

    roles: Dict[str, str]                          # role -> column name
    units: Dict[str, Tuple[Optional[str], str]]    # group -> (unit in the file, where it comes from)
    time: Optional[Tuple[str, str, float]] = None  # (column, kind "plain"/"datetime"/"stf"/"packet", scale)
    euler: Optional[Tuple[str, str, str]] = None   # Xsens Roll, Pitch, Yaw (degrees)
    time_from: str = "file"                        # where the time unit comes from ("assumed": no unit given)
    extra: Dict[str, str] = field(default_factory=dict)   # extra key -> column name
    date: Optional[str] = None                     # the date column of a "datetime" time column


def _one_sensor(path, names, roles):
    """RecordingError for a file that holds one sensor only, else None: phyphox writes one file
    per sensor, ``Time (s),X (rad/s),Y (rad/s),Z (rad/s)`` (older versions) or ``Time (s),
    Gyroscope x (rad/s),...`` (newer ones).  ``roles``: the roles found so far."""
    axes = {}
    for n in names:
        # phyphox "X (rad/s)", MetaWear "x-axis (deg/s)"
        m = re.match(r"^\s*([xyz])(?:-axis)?\s*[\[\(\{](?P<unit>[^\]\)\}]*)[\]\)\}]\s*$", n, re.IGNORECASE)
        if m:
            axes[m.group(1).lower()] = canon_unit(m.group("unit"))
    bare = {n.strip().lower() for n in names}
    if {"time", "seconds_elapsed", "x", "y", "z"} <= bare:
        held = "time, seconds_elapsed, x, y, z: one sensor of a Sensor Logger export"
    elif sorted(axes) == ["x", "y", "z"]:
        unit = axes["x"]
        what = next((GROUP_TITLE[g] for g, units in (("gyr", _GROUP_UNITS["gyr"]), ("acc", _GROUP_UNITS["acc"]),
                                                     ("mag", ("uT", "nT", "mT", "G", "mG")))
                     if unit in units), "one sensor")
        held = f"X, Y, Z in {unit}: {what}"
    else:
        # phyphox's own time column and units in brackets: another file with three axes only
        # keeps the "no ... columns found" message and its fix (columns=...)
        groups = {_group_of(r) for r in roles} - {"time"}
        # phyphox adds the norm: "Absolute (rad/s)", "Absolute acceleration (m/s^2)"
        others = [n for n in names if n not in roles.values() and not n.strip().lower().startswith("absolute")]
        if (len(groups) != 1 or others or len(roles) != 4 or roles.get("time", "").strip() != "Time (s)"
                or not all(_UNIT_TAIL.match(c) for r, c in roles.items() if r != "time")):
            return None
        held = f"{', '.join(roles[r] for r in sorted(roles) if r != 'time')}: {GROUP_TITLE[groups.pop()]}"
    return RecordingError(path, f"holds one sensor only ({held}); give it together with the files of the other "
                                f"sensors (gyroscope, accelerometer, optionally magnetometer) or their folder: "
                                f"coahrs.io.read_session, coahrs run FILE FILE [FILE]")


def detect(path, names: Sequence[str], opts: dict, *, xsens: bool = False,
           numeric: Optional[set] = None, empty: Optional[set] = None,
           defaults: Optional[dict] = None, row_units: Optional[dict] = None,
           datetimes: Optional[set] = None, stf_tick_s: float = 1e-4) -> Layout:
    """Roles of the columns ``names`` (explicit ``columns`` option first, by name or by position
    counted from 0, then by name).

    ``xsens``: look for the Xsens counters ``PacketCounter`` and ``SampleTimeFine`` (ticks of
    ``stf_tick_s`` seconds: 100 µs in MT Manager exports, 1 µs in Xsens DOT ones) and for Euler
    angles in degrees (MT Manager ``Roll, Pitch, Yaw``, DOT ``Euler_X, Euler_Y, Euler_Z``).
    ``row_units``: ``{column: unit}`` from a row of units under the header, for names without
    one.  ``datetimes``: the columns whose text is a date or a time of day (``2016-07-27T16:29:38``,
    ``27.07.2016``, ``16:29:38.0025``): a time column among them is read as date and time.
    """
    names = [str(n) for n in names]
    row_units = row_units or {}
    datetimes = datetimes or set()
    explicit = {role: _by_position(path, role, col, names) for role, col in (opts.get("columns") or {}).items()}
    roles: Dict[str, str] = {}
    name_units: Dict[str, Optional[str]] = {}
    for role, col in explicit.items():
        if col not in names:
            raise RecordingError(path, f"column {col!r} (given for {role}) is not in the file; found: {found(names)}")
        roles[role] = col
        parsed = _parse_name(col)
        name_units[role] = (parsed[1] if parsed else None) or _row_unit(row_units, col)
    taken = set(roles.values())
    special = {}
    for col in names:
        if col in taken:
            continue
        key = name_key(col)
        if xsens and key in _XSENS_SPECIAL:
            special[key] = col
            continue
        parsed = _parse_name(col)
        if parsed is None:
            continue
        role, unit = parsed
        if role in explicit:
            continue
        if role in roles:
            if name_rank(col) > name_rank(roles[role]):
                continue
            if name_rank(col) == name_rank(roles[role]):
                raise RecordingError(path, f"columns {roles[role]!r} and {col!r} both look like {role}",
                                     option=("columns", f"{role}=NAME"))
        roles[role] = col
        name_units[role] = unit or _row_unit(row_units, col)

    units: Dict[str, Tuple[Optional[str], str]] = {}
    for group in ("gyr", "acc", "mag", "quat"):
        parts = ("w", "x", "y", "z") if group == "quat" else ("x", "y", "z")
        have = [f"{group}_{p}" for p in parts if f"{group}_{p}" in roles]
        if not have:
            if group in ("gyr", "acc"):
                one = _one_sensor(path, names, roles)
                if one is not None:
                    raise one
                raise RecordingError(path, f"no {GROUP_TITLE[group]} columns found (looked for "
                                           f"{LOOKED_FOR[group]}, any case; found: {found(names)})",
                                     option=("columns", f"{group}_x=NAME"))
            continue
        if len(have) < len(parts):
            missing = [f"{group}_{p}" for p in parts if f"{group}_{p}" not in roles]
            raise RecordingError(path, f"incomplete {GROUP_TITLE[group]}: found "
                                       f"{', '.join(roles[r] for r in have)} but nothing for {', '.join(missing)}",
                                 option=("columns", f"{missing[0]}=NAME"))
        if group == "quat":
            continue
        option = opts.get(f"{group}_unit") if group in ("gyr", "acc") else None
        if option is not None:
            units[group] = (option, "option")
            continue
        named = {roles[r]: name_units.get(r) for r in have if name_units.get(r) is not None}
        distinct = sorted(set(named.values()))
        if len(distinct) > 1:
            raise RecordingError(path, f"the {GROUP_TITLE[group]} columns disagree on the unit ("
                                       + ", ".join(f"{c}: {u}" for c, u in named.items()) + ")",
                                 option=(f"{group}_unit", _UNIT_EXAMPLE[group]) if group in _UNIT_EXAMPLE else None)
        if distinct:
            unit = distinct[0]
            if group in ("gyr", "acc") and unit not in _GROUP_UNITS[group]:
                col = next(c for c, u in named.items() if u == unit)
                raise RecordingError(path, f"unknown {GROUP_TITLE[group]} unit {unit!r}", column=col,
                                     option=(f"{group}_unit", _UNIT_EXAMPLE[group])) from None
            from_row = all(_parse_name(c) is None or _parse_name(c)[1] is None for c in named)
            units[group] = (unit, "units row" if from_row else "column name")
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
    layout_time, time_from, date = None, "file", None
    if time is not None:
        kind, col = time
        roles.pop("time", None)
        if kind == "plain" and col in datetimes:
            # text dates and times: seconds since 1970 (UTC where the text has no zone)
            layout_time = (col, "datetime", 1.0)
            date = roles.get("date")
            if date is not None and date not in datetimes:
                # a time of day without its date would silently start every day at 1970-01-01
                raise RecordingError(path, f"the date column {date!r} is not in a date format coahrs reads "
                                           f"(2016-07-27, 27.07.2016)", column=date)
        elif kind == "plain":
            unit, time_from = opts.get("time_unit"), "option"
            if unit is None:
                parsed = _parse_name(col)
                unit = parsed[1] if parsed and parsed[0] == "time" else None
                time_from = "column name" if unit else "assumed"
                if unit is None and _row_unit(row_units, col):
                    unit, time_from = _row_unit(row_units, col), "units row"
                unit = unit or "s"
                if unit not in TIME_SCALE:
                    raise RecordingError(path, f"unknown time unit {unit!r} (known: {', '.join(TIME_SCALE)})",
                                         column=col, option=("time_unit", "s"))
            layout_time = (col, "plain", TIME_SCALE[unit])
        else:
            layout_time = (col, kind, stf_tick_s if kind == "stf" else 1.0)
    else:
        roles.pop("time", None)
    roles.pop("date", None)

    euler = None
    if xsens and "quat_w" not in roles:
        for names_rpy in (("roll", "pitch", "yaw"), ("eulerx", "eulery", "eulerz")):
            if all(k in special for k in names_rpy):
                euler = tuple(special[k] for k in names_rpy)
                break
    used = (set(roles.values()) | ({layout_time[0]} if layout_time else set()) | set(euler or ())
            | ({date} if date else set()))
    extra = {}
    for col in names:
        if col in used or col.startswith("Unnamed: "):
            continue
        if numeric is not None and col not in numeric:
            continue
        extra[col] = col
    return Layout(roles=roles, units=units, time=layout_time, euler=euler, extra=extra, time_from=time_from,
                  date=date)


def _by_position(path, role, col, names) -> str:
    """The column name for the ``columns`` entry ``role: col``: ``col`` itself, or the name at the
    position ``col`` (an int, counted from 0)."""
    if not isinstance(col, int):
        return col
    if col >= len(names):
        raise RecordingError(path, f"column index {col} (given for {role}; counted from 0) is past the last "
                                   f"column: the file has {len(names)} (0 to {len(names) - 1})")
    return names[col]


def _row_unit(row_units, col) -> Optional[str]:
    """The canonical unit of ``col`` in the units row, None where there is none."""
    text = (row_units.get(col) or "").strip()
    return canon_unit(text) if text else None
