"""Vendors' exports of one recording of several devices, as the sensors of a body session.

- **Xsens MT Manager** (MTw Awinda, MTi) writes one text file per device, named
  ``MT_<station>_<trial>-<part>_<DeviceID>.txt`` (``MT_012005D6_009-001_00B421E6.txt``, as in
  OpenSim's OpenSense example data) or ``<name>-000_<DeviceID>.txt``, with the device ID in the
  header too (``// Device ID: 00B421E6``; the longer header's ``//  DeviceId: 00B4D6D1``).
  :func:`xsens_device_files` finds them in a folder, :func:`read_xsens_folder` reads them, one
  sensor per device named by its device ID.  The devices of one Awinda recording share the
  update rate and the sample counters (one clock).
- **Shimmer Consensys** writes several devices into one CSV, each column prefixed with its
  device (``Shimmer_8665_Gyro_X_CAL``): the prefixed-columns reading of
  :func:`coahrs.body.session.read_sensors` (:func:`coahrs.body.session.sensor_prefixes`).

:func:`pick_sensors` is the ``sensors`` argument of both: which devices (or prefixes) to read and
under which names.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Dict, Mapping, Sequence

from ..io.errors import RecordingError
from ..io.reading import read_recording
from ..io.recording import Recording
from ..io.xsens import SUFFIXES, device_id, flavour

__all__ = ["pick_sensors", "xsens_device_files", "read_xsens_folder"]

# "<recording>_<DeviceID>": MT Manager's file names end in the 8 hex digits of the device ID.
_DEVICE_IN_NAME = re.compile(r"^(?P<recording>.+)_(?P<id>[0-9A-Fa-f]{8})$")
_AS_DICT = "give one recording's files as a dict {sensor: path}"


def pick_sensors(sensors, available: Sequence[str], what: str) -> Dict[str, str]:
    """``{key: sensor name}`` of the ``sensors`` argument: every key of ``available`` under its
    own name (None), the keys listed, or a dict key → sensor name (``{"00B421E6": "pelvis"}``).

    Keys that are not in ``available`` are returned too: the caller says what is missing, in the
    words of its files.  ``what`` names a key in messages ("device ID", "prefix").

    Raises
    ------
    ValueError
        ``sensors`` of another type, or two keys given one sensor name.
    """
    if sensors is None:
        return {k: k for k in available}
    if isinstance(sensors, Mapping):
        pairs = dict(sensors)
    elif isinstance(sensors, (str, bytes)) or not hasattr(sensors, "__iter__"):
        raise ValueError(f"sensors must be a list of {what}s or a dict {what} → sensor name, got {sensors!r}")
    else:
        pairs = {k: k for k in sensors}
    for key, name in pairs.items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"sensors[{key!r}] must be a sensor name (a non-empty str), got {name!r}")
    names = list(pairs.values())
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"sensors gives the name {twice[0]!r} to several {what}s: "
                         f"{', '.join(k for k, n in pairs.items() if n == twice[0])}")
    return pairs


def xsens_device_files(folder) -> Dict[str, Path]:
    """``{device ID: file}`` of the MT Manager exports in ``folder`` (``*.txt``, ``*.csv``...;
    other files are skipped).

    The device ID is the header's (``// Device ID:``), else the one that ends the file name.

    Raises
    ------
    RecordingError
        A folder without MT Manager exports (listing what it holds); an export without a device
        ID; two exports of one device; exports of several recordings (file names that differ
        before the device ID: ``MT_012005D6_009-001_...`` and ``MT_012005D6_010-001_...``).
    """
    folder = Path(folder)
    files, skipped = {}, []
    recordings: Dict[str, list] = {}
    for p in sorted(q for q in folder.iterdir()
                    if q.is_file() and q.suffix.lower() in SUFFIXES and not q.name.startswith(".")):
        try:
            kind = flavour(p)
        except RecordingError as exc:
            skipped.append(f"{p.name} ({exc.problem})")
            continue
        if kind != "mt":
            skipped.append(f"{p.name} ({'an Xsens DOT export' if kind == 'dot' else 'no MT Manager export'})")
            continue
        named = _DEVICE_IN_NAME.match(p.stem)
        dev = device_id(p) or (named.group("id") if named else None)
        if dev is None:
            raise RecordingError(p, "an MT Manager export without a device ID (no '// Device ID:' line in the "
                                    f"header, no _<DeviceID> at the end of the name); {_AS_DICT}")
        if dev in files:
            raise RecordingError(folder, f"holds two exports of device {dev} ({files[dev].name}, {p.name}); "
                                         f"{_AS_DICT}, or one folder per recording")
        files[dev] = p
        if named and named.group("id").upper() == dev.upper():
            recordings.setdefault(named.group("recording"), []).append(dev)
    if not files:
        raise RecordingError(folder, "no Xsens MT Manager export in it (looked at "
                                     + (", ".join(skipped) or "no *.txt or *.csv file")
                                     + "); give other files, one per sensor, as a dict {sensor: path}")
    if len(recordings) > 1:
        told = "; ".join(f"{r}: {', '.join(d)}" for r, d in recordings.items())
        raise RecordingError(folder, f"holds the exports of several recordings ({told}); {_AS_DICT}, or one folder "
                                     f"per recording")
    return files


def read_xsens_folder(folder, sensors=None, read_options=None) -> Dict[str, Recording]:
    """The recordings of the MT Manager exports in ``folder``, one per device: ``{sensor name:
    Recording}``, named by device ID or by ``sensors`` (see :func:`pick_sensors`).

    Raises
    ------
    RecordingError
        See :func:`xsens_device_files`; a device of ``sensors`` that has no file; devices of
        different update rates (the devices of one recording share it: files of different
        recordings); a file that cannot be read.
    """
    files = xsens_device_files(folder)
    chosen = pick_sensors(sensors, list(files), "device ID")
    missing = [k for k in chosen if k not in files]
    if missing:
        raise RecordingError(folder, f"no export of device {missing[0]!r} (devices: {', '.join(files)})")
    recs = {name: read_recording(files[key], **(read_options or {})) for key, name in chosen.items()}
    rates = {name: rec.rate_hz for name, rec in recs.items()}
    if len(set(rates.values())) > 1:
        told = ", ".join(f"{name}: {rate:g} Hz" for name, rate in rates.items())
        raise RecordingError(folder, f"its exports have different update rates ({told}), where the devices of one "
                                     f"recording share one: files of different recordings? {_AS_DICT}")
    return recs
