"""Xsens MT Manager text/CSV exports: a flavour of the text reader (:mod:`coahrs.io.text`).

A block of ``//`` header lines (``// Update Rate: 100.0Hz``, ``// Coordinate system: ENU``...),
then ``PacketCounter  SampleTimeFine  Acc_X ... Quat_q3``.  What differs from generic text: the
rate and earth frame come from the header, time from the ``SampleTimeFine`` or ``PacketCounter``
counters, the reference from ``Quat_*`` or ``Roll, Pitch, Yaw``, and the units (m/s², rad/s,
arbitrary units for the field) are those of the export.
"""

from __future__ import annotations

import math
import re

from ..frames import FRAMES
from .columns import name_key
from .errors import RecordingError
from .preamble import split_fields
from .text import SUFFIXES, TextSource, sniff_text, text_encoding

__all__ = ["NAME", "SUFFIXES", "DOT_INFO_KEYS", "DOT_MIN_STEP", "flavour", "ticks_per_sample", "device_id",
           "claims", "open_source", "XsensSource"]

NAME = "xsens"
#: The columns are the file's own: ``columns=`` may name them.
TAKES_COLUMNS = True


#: Lines of device information above the columns of an Xsens DOT export (name keys of their first
#: field): the DOT app's and the DOT SDK's (``DeviceTag:,bei``, ``OutputRate:,60Hz``...), and the
#: Movella DOT app's (``DOT Identifier:``, ``Tag name:``, ``Filter profile:``...).
DOT_INFO_KEYS = frozenset({"devicetag", "dotidentifier", "tagname", "firmwareversion", "appversion", "syncstatus",
                           "outputrate", "filterprofile", "measurementmode", "starttime", "recordingtime",
                           "payloadmode"})
# Column names that one of the two exporters writes and the other does not (name keys): DOT writes
# its Euler angles as Euler_X..Z, MT Manager as Roll, Pitch, Yaw, its quaternion as Quat_q0..q3,
# its rotation matrix as Mat[1][1]..., its free acceleration in the earth frame as FreeAcc_E/N/U.
_DOT_NAMES = frozenset({"eulerx", "eulery", "eulerz", "calfreeaccx", "freeacccomparedresult"})
_MT_NAMES = frozenset({"quatq0", "roll", "pitch", "yaw", "mat11", "statusword", "freeacce", "utcnano",
                       "utcyear"})
#: SampleTimeFine steps per sample of at least this many ticks are DOT microseconds (DOT records at
#: 120 Hz or slower: 8333 µs and up); MT Manager's 100 µs ticks give 10000 / rate, under 5000 at
#: the 2 Hz and faster that MTi and MTw devices record at.
DOT_MIN_STEP = 5000


def flavour(path):
    """Which Xsens exporter wrote a text file: ``"mt"`` (MT Manager), ``"dot"`` (Xsens DOT app or
    SDK) or None (no Xsens export).

    ``//`` header lines are MT Manager's, a block of DOT information lines (:data:`DOT_INFO_KEYS`)
    DOT's.  Without either, a file with Xsens counter columns is told by the column names both
    exporters do not share and by the step of ``SampleTimeFine`` per sample (:data:`DOT_MIN_STEP`);
    where these disagree or say nothing, a RecordingError: the two differ in the time unit (µs
    or 100 µs) and the gyroscope unit (deg/s or rad/s), which a guess would get wrong silently.
    """
    sn = sniff_text(path, text_encoding(path))
    if any(c.startswith("//") for c in sn.comments):
        return "mt"
    names = [n.strip() for n in split_fields(sn.header, sn.sep)]
    keys = {name_key(n) for n in names}
    if not keys & {"packetcounter", "sampletimefine"}:
        return None
    info = {name_key(split_fields(c, sn.sep)[0]) for c in sn.comments if c.strip()}
    if info & DOT_INFO_KEYS:
        return "dot"
    by_name = "dot" if keys & _DOT_NAMES else "mt" if keys & _MT_NAMES else None
    step = ticks_per_sample(names, sn)
    by_step = None if step is None else "dot" if step >= DOT_MIN_STEP else "mt"
    if by_name and by_step and by_name != by_step:
        told = (f"the columns say {_EXPORTER[by_name]}, the SampleTimeFine step of {step:g} per sample says "
                f"{_EXPORTER[by_step]}")
    elif by_name or by_step:
        return by_name or by_step
    else:
        told = "no column or SampleTimeFine step tells them apart"
    raise RecordingError(path, f"cannot tell an Xsens DOT export (SampleTimeFine in µs, Gyr in deg/s) from an MT "
                               f"Manager one (SampleTimeFine in 100 µs ticks, Gyr in rad/s) without its header "
                               f"lines: {told}", option=("format", "xsens_dot"))


_EXPORTER = {"dot": "Xsens DOT", "mt": "MT Manager"}


def ticks_per_sample(names, sn):
    """Median SampleTimeFine step per PacketCounter step over the first data rows, None where
    they do not give one (no SampleTimeFine, empty cells, not counters)."""
    keys = [name_key(n) for n in names]
    if "sampletimefine" not in keys:
        return None
    i_stf = keys.index("sampletimefine")
    i_pc = keys.index("packetcounter") if "packetcounter" in keys else None
    rows = []
    for line in sn.data_lines:
        fields = split_fields(line.rstrip("\r"), sn.sep)
        stf, pc = _counter(fields, i_stf), _counter(fields, i_pc) if i_pc is not None else 0
        if stf is not None and pc is not None:
            rows.append((stf, pc))
    steps = []
    for (s0, p0), (s1, p1) in zip(rows, rows[1:]):
        d_pc = (p1 - p0) % 2 ** 16 if i_pc is not None else 1
        if 0 < d_pc < 2 ** 15:
            steps.append(((s1 - s0) % 2 ** 32) / d_pc)
    return float(sorted(steps)[len(steps) // 2]) if steps else None


def _counter(fields, i):
    """The integer in field ``i``, None where it holds none."""
    text = fields[i].strip() if i < len(fields) else ""
    return int(text) if text.isascii() and text.isdigit() and len(text) < 16 else None


def device_id(path):
    """The device ID of an MT Manager export from its header (``// Device ID: 00B421E6``, the
    longer header's ``//  DeviceId: 00B4D6D1``), else None."""
    sn = sniff_text(path, text_encoding(path))
    for c in sn.comments:
        key, colon, value = c.lstrip("/").partition(":")
        if colon and name_key(key) == "deviceid" and value.strip():
            return value.strip()
    return None


def claims(path) -> bool:
    """Whether a text file is an MT Manager export (see :func:`flavour`)."""
    return flavour(path) == "mt"


def open_source(path, opts) -> "XsensSource":
    """The source of an Xsens export (see :mod:`coahrs.io.registry`)."""
    return XsensSource(path, opts)


class XsensSource(TextSource):
    """An Xsens MT Manager export, read as text with the Xsens header and columns."""

    format = NAME
    xsens = True
    unit_defaults = {"gyr": ("rad/s", "Xsens export"), "acc": ("m/s2", "Xsens export"),
                     "mag": ("a.u.", "Xsens export")}

    def header_meta(self, comments, lines) -> dict:
        """``rate_hz`` from ``// Update Rate:``, ``frame`` from ``// Coordinate system:``."""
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
