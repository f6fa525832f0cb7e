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
from .text import SUFFIXES, TextSource, sniff_text, text_encoding

__all__ = ["NAME", "SUFFIXES", "claims", "open_source", "XsensSource"]

NAME = "xsens"
#: The columns are the file's own: ``columns=`` may name them.
TAKES_COLUMNS = True


def claims(path) -> bool:
    """Whether a text file is an Xsens export: ``//`` header lines or Xsens counter columns."""
    sn = sniff_text(path, text_encoding(path))
    keys = {name_key(n) for n in re.split(r"[\t;,\s]+", sn.header)}
    return any(c.startswith("//") for c in sn.comments) or bool(keys & {"packetcounter", "sampletimefine"})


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
