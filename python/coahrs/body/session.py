"""Several sensors of one body on one time base: :class:`Session`.

A session holds one :class:`coahrs.io.Recording` per sensor, all sampled at the time stamps of one
of them (the *reference* sensor: by default the fastest). :func:`session_from_recordings` builds it
from recordings read elsewhere, :func:`read_sensors` from files: one file per sensor, one text file
whose columns carry a prefix per sensor (``thigh_gyr_x, ..., shank_gyr_x, ...``; a Shimmer
Consensys export of several devices), or a folder of Xsens MT Manager exports, one per device
(:mod:`coahrs.body.device_exports`).

Putting the sensors on one time base, stated once:

- rates, specific forces and fields are interpolated **linearly** at the reference's stamps
  (:func:`coahrs.io.timebase.interpolate`); quaternions (a recording's ``reference``) by **slerp**
  (:func:`coahrs.io.timebase.slerp`); nothing is extrapolated: the session covers the time all
  sensors share;
- a gap in a sensor's stamps (a step over 1.5 of its nominal steps) is not bridged: the reference
  samples inside it are missing (NaN) for that sensor;
- clocks: ``clock="shared"`` takes the stamps as they are (one clock, or clocks synchronised by
  the system); ``clock="estimate"`` estimates a constant offset of each sensor's clock against the
  reference's from their angular rates (:func:`coahrs.body.clock_offset.estimate_clock_offset`);
  a dict gives the offsets (s, each sensor's clock minus the reference's);
- recordings without time stamps need one rate and one length under a shared clock (sample *i* of
  each is one instant); with ``clock="estimate"`` they may differ.

A sensor missing for a stretch (NaN rows of gyroscope or accelerometer inside the shared time, from
the file or from a gap) is refused unless ``missing="keep"``: the observer skips such rows, and the
heading it holds meanwhile is the gyroscope's memory only.
"""

from __future__ import annotations

import numbers
import os
from dataclasses import dataclass, replace
from typing import Dict, List, Mapping, Optional, Tuple

import numpy as np

from ..io.columns import name_rank, role_and_unit
from ..io.errors import RecordingError
from ..io.preamble import split_fields
from ..io.reading import read_recording
from ..io.recording import GAP_FACTOR, Recording
from ..io.text import sniff_text, text_encoding
from ..io.timebase import interpolate, slerp
from ..observer import estimate
from .relative import relative_orientation
from .clock_offset import ClockOffset, ClockOffsetError, estimate_clock_offset
from .device_exports import pick_sensors, read_xsens_folder

__all__ = ["SessionError", "Session", "session_from_recordings", "read_sensors", "sensor_prefixes", "CLOCKS",
           "MISSING"]

#: ``clock`` of :func:`session_from_recordings` (or a dict of offsets).
CLOCKS = ("shared", "estimate")
#: ``missing`` of :func:`session_from_recordings`.
MISSING = ("refuse", "keep")

_SENSORS = ("gyr", "acc", "mag")


class SessionError(ValueError):
    """Recordings that do not make one session: no common time, clocks that cannot be matched,
    a sensor missing for a stretch, recordings that cannot be lined up; the message says which
    and what to do."""


@dataclass
class Session:
    """Several sensors' recordings on one time base.

    Attributes
    ----------
    t_s : ndarray (N,)
        The session's time stamps: the reference sensor's, on its clock (s).
    rate_hz : float
        The reference sensor's nominal rate.
    recordings : dict of str → Recording
        Each sensor's recording at ``t_s`` (gyr, acc, mag interpolated linearly, ``reference`` by
        slerp; ``extra`` columns are not carried over).
    reference_sensor : str
        The sensor whose stamps ``t_s`` are.
    clock_offsets_s : dict of str → float
        Each sensor's clock minus the reference's, as subtracted from its stamps (0 for a shared
        clock).
    clock_estimates : dict of str → ClockOffset
        With ``clock="estimate"``: each other sensor's estimate (its correlation, the runner-up).
    """

    t_s: np.ndarray
    rate_hz: float
    recordings: Dict[str, Recording]
    reference_sensor: str
    clock_offsets_s: Dict[str, float]
    clock_estimates: Dict[str, ClockOffset]

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def sensors(self) -> Tuple[str, ...]:
        return tuple(self.recordings)

    def _recording(self, sensor: str) -> Recording:
        if sensor not in self.recordings:
            raise ValueError(f"no sensor {sensor!r} in the session (sensors: {', '.join(self.recordings)})")
        return self.recordings[sensor]

    def inputs(self, sensor: str):
        """``(gyr, acc, mag_or_None)`` of ``sensor``, the tuple form of :func:`coahrs.relative_orientation`."""
        rec = self._recording(sensor)
        return rec.gyr, rec.acc, rec.mag

    def missing(self) -> List[Tuple[str, int, int]]:
        """``(sensor, start, stop)`` for every stretch of rows ``start:stop`` where a sensor's
        gyroscope or accelerometer is missing."""
        out = []
        for name, rec in self.recordings.items():
            out += [(name, a, b) for a, b in _stretches(~_usable(rec))]
        return out

    def estimate(self, **kwargs) -> Dict[str, np.ndarray]:
        """Each sensor's attitude ``(N, 4)`` by :func:`coahrs.estimate` at the session's stamps
        (``kwargs``: its variant, frame and parameters, the same for all)."""
        return {name: estimate(*self.inputs(name), timestamps_s=self.t_s, **kwargs) for name in self.recordings}

    def relative_orientation(self, parent: str, child: str, **kwargs) -> np.ndarray:
        """:func:`coahrs.relative_orientation` of the sensors ``parent`` and ``child`` at the session's stamps."""
        return relative_orientation(self.inputs(parent), self.inputs(child), timestamps_s=self.t_s, **kwargs)


def _usable(rec) -> np.ndarray:
    return np.all(np.isfinite(rec.gyr), axis=1) & np.all(np.isfinite(rec.acc), axis=1)


def _stretches(mask) -> List[Tuple[int, int]]:
    """``(start, stop)`` of each run of True in ``mask``."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def _span(t) -> str:
    return f"{float(t[0]):.3f} s to {float(t[-1]):.3f} s"


def _check_recordings(recordings) -> Dict[str, Recording]:
    if not isinstance(recordings, Mapping) or not recordings:
        raise ValueError(f"recordings must be a non-empty dict of sensor name → Recording, got "
                         f"{type(recordings).__name__}")
    out = {}
    for name, rec in recordings.items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"recordings must be keyed by sensor names (non-empty str), got {name!r}")
        if not isinstance(rec, Recording):
            raise ValueError(f"recordings[{name!r}] must be a coahrs.io.Recording, got {type(rec).__name__}")
        if len(rec) < 2:
            raise SessionError(f"{name} has {len(rec)} sample(s): a session needs at least 2 per sensor")
        out[name] = rec
    return out


def _own_times(recs: Dict[str, Recording], clock) -> Dict[str, np.ndarray]:
    """Each sensor's stamps on its own clock: its ``t_s``, or ``i / rate`` where none has any."""
    stamped = [n for n, r in recs.items() if r.t_s is not None]
    if stamped and len(stamped) < len(recs):
        bare = [n for n in recs if n not in stamped]
        raise SessionError(f"{', '.join(stamped)} {'has' if len(stamped) == 1 else 'have'} time stamps and "
                           f"{', '.join(bare)} none: there is no telling how they line up; give every sensor's "
                           f"time stamps (a time column), or none")
    if stamped:
        return {n: np.asarray(r.t_s, dtype=np.float64) for n, r in recs.items()}
    if clock == "shared":
        names = list(recs)
        first = recs[names[0]]
        for n in names[1:]:
            r = recs[n]
            if r.rate_hz != first.rate_hz:
                raise SessionError(f"{names[0]} is sampled at {first.rate_hz:g} Hz and {n} at {r.rate_hz:g} Hz, and "
                                   f"neither has time stamps: sample i of each is not one instant; give their time "
                                   f"stamps, or clock='estimate' to match them by their angular rates")
            if len(r) != len(first):
                raise SessionError(f"{names[0]} has {len(first)} samples and {n} {len(r)}, and neither has time "
                                   f"stamps: whether they started or stopped together is unknown; give their time "
                                   f"stamps, trim them to one length, or clock='estimate' to match them by their "
                                   f"angular rates")
    return {n: np.arange(len(r)) / float(r.rate_hz) for n, r in recs.items()}


def _offsets(recs, times, reference, clock, max_offset_s):
    """``(offsets, estimates)``: each sensor's clock minus the reference's."""
    if isinstance(clock, Mapping):
        unknown = sorted(set(clock) - set(recs))
        if unknown:
            raise ValueError(f"clock names {', '.join(map(repr, unknown))}, not a sensor of the session "
                             f"({', '.join(recs)})")
        offsets = {}
        for n in recs:
            v = clock.get(n, 0.0)
            if not isinstance(v, numbers.Real) or not np.isfinite(v):
                raise ValueError(f"clock[{n!r}] must be a finite number of seconds, got {v!r}")
            offsets[n] = float(v) - float(clock.get(reference, 0.0))
        return offsets, {}
    if not isinstance(clock, str) or clock not in CLOCKS:
        raise ValueError(f"clock must be 'shared', 'estimate' or a dict of sensor → offset (s), got clock={clock!r}")
    offsets, estimates = {n: 0.0 for n in recs}, {}
    if clock == "estimate":
        for n in recs:
            if n == reference:
                continue
            try:
                est = estimate_clock_offset(times[reference], recs[reference].gyr, times[n], recs[n].gyr,
                                            max_offset_s=max_offset_s, names=(reference, n))
            except ClockOffsetError as exc:
                raise SessionError(f"clock='estimate': {exc}") from None
            offsets[n], estimates[n] = est.offset_s, est
    return offsets, estimates


def _not_bridged(t_at, t, rate_hz) -> np.ndarray:
    """The instants of ``t_at`` strictly inside a gap of ``t`` (a step over GAP_FACTOR nominal steps)."""
    d = np.diff(t)
    big = np.flatnonzero(d > GAP_FACTOR / float(rate_hz))
    out = np.zeros(len(t_at), dtype=bool)
    for i in big:
        out |= (t_at > t[i]) & (t_at < t[i + 1])
    return out


def _on(t_at, t, rec: Recording) -> Recording:
    """``rec`` (stamps ``t`` on the session's clock) at the instants ``t_at``."""
    hole = _not_bridged(t_at, t, rec.rate_hz)
    arrays = {}
    for key in _SENSORS:
        v = getattr(rec, key)
        if v is None:
            arrays[key] = None
            continue
        out = interpolate(t_at, t, v)
        out[hole] = np.nan
        arrays[key] = out
    ref = None
    if rec.reference is not None:
        ref = slerp(t_at, t, rec.reference)
        ref[hole] = np.nan
    mask = None
    if rec.mask is not None:
        # a sample counts where both neighbours count
        m = np.asarray(rec.mask, dtype=float)
        mask = interpolate(t_at, t, m) >= 1.0
    return replace(rec, gyr=arrays["gyr"], acc=arrays["acc"], mag=arrays["mag"], reference=ref, mask=mask,
                   t_s=np.asarray(t_at, dtype=np.float64).copy(), extra={}, gaps=None)


def session_from_recordings(recordings, *, reference: Optional[str] = None, clock="shared", max_offset_s=None,
                            missing: str = "refuse") -> Session:
    """Put several sensors' recordings on one time base.

    Parameters
    ----------
    recordings : dict of str → Recording
        Sensor name → its recording (:func:`coahrs.io.read_recording`; gyr rad/s, acc m/s²).
    reference : str, optional
        The sensor whose time stamps the session takes; default the one of the highest rate (the
        first of them), so that no sensor is sampled more coarsely than it was recorded.
    clock : "shared", "estimate" or dict of str → float
        How the sensors' clocks relate (see the module): one clock, an offset per sensor estimated
        from the angular rates, or the offsets given (s, each sensor's clock minus the
        reference's; sensors not named: 0).
    max_offset_s : float, optional
        With ``clock="estimate"``: search offsets within this much of lining up the starts.
    missing : {"refuse", "keep"}
        A sensor missing for a stretch: a SessionError naming it (the default), or NaN rows kept
        (the observer skips them).

    Returns
    -------
    Session

    Raises
    ------
    SessionError
        Recordings that do not overlap in time, recordings without time stamps of different rates
        or lengths under a shared clock, a mix of recordings with and without time stamps, a clock
        offset that cannot be estimated (no movement, a flat or ambiguous correlation), a sensor
        missing for a stretch; each message names the sensors and what to do.
    ValueError
        Malformed arguments.
    """
    recs = _check_recordings(recordings)
    if missing not in MISSING:
        raise ValueError(f"missing must be 'refuse' or 'keep', got missing={missing!r}")
    if reference is None:
        reference = max(recs, key=lambda n: recs[n].rate_hz)
    elif reference not in recs:
        raise ValueError(f"reference must name a sensor of the session ({', '.join(recs)}), "
                         f"got reference={reference!r}")
    times = _own_times(recs, clock if isinstance(clock, str) else "given")
    offsets, estimates = _offsets(recs, times, reference, clock, max_offset_s)
    times = {n: t - offsets[n] for n, t in times.items()}
    lo = max(float(t[0]) for t in times.values())
    hi = min(float(t[-1]) for t in times.values())
    t_ref = times[reference]
    start, stop = int(np.searchsorted(t_ref, lo, side="left")), int(np.searchsorted(t_ref, hi, side="right"))
    if not (lo <= hi and stop - start >= 2):
        spans = "; ".join(f"{n}: {_span(t)}" for n, t in times.items())
        hint = ("; if their clocks are not one, clock='estimate' matches them by their angular rates"
                if clock == "shared" else "")
        raise SessionError(f"the recordings do not overlap in time ({spans}, on {reference}'s clock): a session "
                           f"covers the time all sensors share{hint}")
    t_at = t_ref[start:stop]
    out = {}
    for n, rec in recs.items():
        if n == reference:
            cut = {k: None if getattr(rec, k) is None else np.array(getattr(rec, k)[start:stop])
                   for k in ("gyr", "acc", "mag", "reference", "mask")}
            out[n] = replace(rec, **cut, t_s=t_at.copy(), extra={}, gaps=None)
        else:
            out[n] = _on(t_at, times[n], rec)
    session = Session(t_s=t_at.copy(), rate_hz=float(recs[reference].rate_hz), recordings=out,
                      reference_sensor=reference, clock_offsets_s=offsets, clock_estimates=estimates)
    holes = session.missing()
    if holes and missing == "refuse":
        n, a, b = holes[0]
        more = f" ({len(holes)} stretches in all)" if len(holes) > 1 else ""
        raise SessionError(f"{n} is missing from {t_at[a]:.3f} s to {t_at[b - 1]:.3f} s (rows {a}..{b - 1} of the "
                           f"session){more}: its attitude would rest on the gyroscope's memory across it; trim the "
                           f"recordings, or pass missing='keep' (the observer skips those rows)")
    return session


def sensor_prefixes(path) -> Dict[str, Dict[str, str]]:
    """The sensors of a text file whose columns carry a prefix per sensor: prefix → {role: column}.

    A column ``<prefix>_<name>`` (or ``<prefix> <name>``) belongs to sensor ``<prefix>`` where
    ``<name>`` is a gyroscope, accelerometer, magnetometer or time column name the readers know
    (``gyr_x``, ``Gyr_X``, ``acc_x_g``, ``time_ms``, ...), the longest such prefix where there are
    several; a sensor needs its three gyroscope and three accelerometer axes. A sensor's own time
    column (``thigh_time``) is its time; else the file's time column is every sensor's.  Of two
    columns of one role and prefix, a vendor's ranking decides (Shimmer: the low-noise
    accelerometer before the wide-range one, the Unix time stamp before the synchronised one
    and the one from the start), as in a file of one sensor.

    Raises
    ------
    RecordingError
        Where two columns of one prefix play one role and nothing ranks them (``thigh_gyr_x``
        and ``thigh_Gyr_X``)."""
    sniff = sniff_text(path, text_encoding(path))
    names = [f.strip() for f in split_fields(sniff.header, sniff.sep)] if not sniff.headerless else []
    found: Dict[str, Dict[str, str]] = {}
    for name in names:
        for k in range(len(name) - 1, 0, -1):           # the longest prefix first
            if name[k] not in "_ ":
                continue
            hit = role_and_unit(name[k + 1:])
            if hit is None or hit[0].split("_")[0] not in _SENSORS + ("time",):
                continue
            roles = found.setdefault(name[:k], {})
            if hit[0] in roles and name_rank(name) != name_rank(roles[hit[0]]):
                if name_rank(name) < name_rank(roles[hit[0]]):
                    roles[hit[0]] = name
                break
            if hit[0] in roles:
                raise RecordingError(path, f"columns {roles[hit[0]]!r} and {name!r} are both {hit[0]} of sensor "
                                           f"{name[:k]!r}; read it with coahrs.io.read_recording(..., columns=...) "
                                           f"and use session_from_recordings")
            roles[hit[0]] = name
            break
    need = [f"{s}_{a}" for s in ("gyr", "acc") for a in "xyz"]
    return {p: roles for p, roles in found.items() if all(r in roles for r in need)}


def _prefixed(path, sensors, read_options) -> Dict[str, Recording]:
    found = sensor_prefixes(path)
    chosen = pick_sensors(sensors, list(found), "prefix")
    missing = [s for s in chosen if s not in found]
    if not found or missing:
        raise RecordingError(path, f"no columns of sensor {missing[0]!r} (looked for {missing[0]}_gyr_x, ...)"
                             if missing else "no columns with a sensor prefix (thigh_gyr_x, ..., shank_gyr_x, ...): "
                             "give one file per sensor as a dict {sensor: path}")
    for key in ("columns", "gyr_unit", "acc_unit"):
        if key in read_options:
            raise ValueError(f"{key} is taken from the prefixed column names of a file of several sensors; "
                             f"read each sensor with coahrs.io.read_recording(..., {key}=...) and use "
                             f"session_from_recordings instead")
    out = {}
    for s, sensor in chosen.items():
        roles = found[s]
        opts = dict(read_options)
        for group in ("gyr", "acc"):
            units = {role_and_unit(roles[f"{group}_{a}"][len(s) + 1:])[1] for a in "xyz"}
            if len(units) == 1 and None not in units:
                opts[f"{group}_unit"] = units.pop()
        if "time" in roles:
            unit = role_and_unit(roles["time"][len(s) + 1:])[1]
            if unit is not None:
                opts["time_unit"] = unit        # the name says it, as for any time column
        out[sensor] = read_recording(path, columns=dict(roles), **opts)
    return out


def read_sensors(files, *, sensors=None, reference=None, clock="shared", max_offset_s=None, missing="refuse",
                 **read_options) -> Session:
    """Read a session of several sensors.

    Parameters
    ----------
    files : dict of str → path, or path
        One file per sensor (sensor name → file, each read by :func:`coahrs.io.read_recording`);
        one text file whose columns carry a prefix per sensor (``time, thigh_gyr_x, ...,
        shank_acc_z``; a unit in the name as for any column: ``thigh_gyr_x_deg_s``), a Shimmer
        Consensys export of several devices included (``Shimmer_8665_Gyro_X_CAL``, ...,
        ``Shimmer_8A2B_Gyro_X_CAL``, with its ``sep=`` line and units row: sensors
        ``Shimmer_8665``, ``Shimmer_8A2B``, each on its own ``Timestamp_Unix_CAL``); or a folder
        of Xsens MT Manager exports of one recording, one file per device
        (``MT_012005D6_009-001_00B421E6.txt``, ...): one sensor per device, named by its device
        ID (:mod:`coahrs.body.device_exports`).
    sensors : list of str or dict of str → str, optional
        With one file: the prefixes to read; with a folder: the device IDs (default: every
        prefix with gyroscope and accelerometer columns, every device).  A dict reads its keys
        and names the sensors by its values (``{"00B421E6": "pelvis", "00B421ED": "thigh"}``).
    reference, clock, max_offset_s, missing
        As for :func:`session_from_recordings`.
    **read_options
        Passed to :func:`coahrs.io.read_recording` for every file (``rate_hz``, ``time_unit``, ...).

    Raises
    ------
    RecordingError
        A problem with a file (naming it); a folder without MT Manager exports, with exports of
        several recordings (file names that differ before the device ID, or different update
        rates), two exports of one device, an export without a device ID.
    SessionError
        Recordings that do not make one session (see :func:`session_from_recordings`).
    """
    if isinstance(files, Mapping):
        if sensors is not None:
            raise ValueError("sensors names the prefixes of a file of several sensors; with a dict of files the "
                             "keys name the sensors")
        recs = {name: read_recording(path, **read_options) for name, path in files.items()}
    elif isinstance(files, (str, os.PathLike)) and os.path.isdir(files):
        recs = read_xsens_folder(files, sensors, read_options)
    else:
        recs = _prefixed(files, sensors, read_options)
    return session_from_recordings(recs, reference=reference, clock=clock, max_offset_s=max_offset_s,
                                   missing=missing)
