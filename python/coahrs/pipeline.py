"""Recordings in, orientation files out: what ``coahrs run`` does, for Python.

>>> from coahrs.pipeline import EstimationOptions, run_file
>>> result = run_file("trial.hdf5", "orientation.parquet",
...                   estimation=EstimationOptions(variant="extended"))   # doctest: +SKIP
>>> print(result.text)                                                   # doctest: +SKIP

:func:`run_file` reads a recording in chunks, runs the observer over them with its state carried
from chunk to chunk (the result does not depend on the chunk size), and writes time, quaternion,
roll/pitch/yaw, the errors against the recording's reference where it has one and the extra
columns asked for, atomically (the file appears only once complete). :func:`load_estimate` gives
a recording (estimated in memory) or an orientation file as an estimate with its reference, and
:func:`evaluate_estimate` its errors. The options are three dataclasses, :class:`ReadOptions`,
:class:`EstimationOptions` and :class:`OutputOptions`, each checked when made.

Errors are those of :mod:`coahrs.errors`: a :class:`~coahrs.errors.UsageError` for bad options
(nothing is read), a :class:`~coahrs.errors.InputError` or :class:`coahrs.io.RecordingError` for a
file or data that cannot be used; :func:`coahrs.errors.classify` gives their exit status.
"""

from __future__ import annotations

import itertools
import math
import numbers
import sys
import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Optional

import numpy as np

from .errors import InputError, UsageError, one_line
from .files import same_file
from .io.registry import FORMAT_NAMES
from .io.repeats import POLICIES as REPEAT_POLICIES

__all__ = ["ReadOptions", "EstimationOptions", "OutputOptions", "RunSummary", "RunResult", "LoadedEstimate",
           "run_file", "load_estimate", "evaluate_estimate", "read_input", "iter_input", "require_file",
           "is_orientation_file",
           "EXTRA_OUTPUTS", "ERROR_COLUMNS", "ORIENTATION_SUFFIXES", "FAULT_FLAGS", "STATE_FLAGS",
           "DEFAULT_CHUNK_SAMPLES"]

#: Error columns written where the recording has a reference (BROAD definitions).
ERROR_COLUMNS = ("err_total_deg", "err_heading_deg", "err_inclination_deg")
#: ``ReadOptions.format``: the formats of the reader registry (``coahrs.io.registry``), and ``auto``.
INPUT_FORMATS = FORMAT_NAMES
#: Suffixes of the orientation files :func:`run_file` writes (the format follows the suffix).
ORIENTATION_SUFFIXES = (".csv", ".parquet", ".pq", ".h5", ".hdf5")
DEFAULT_CHUNK_SAMPLES = 1_000_000

#: Flag bits (``coahrs.FLAG_<NAME>``) that say something is wrong with the data: missing or
#: unusable samples, a saturated sensor, a gap or a bad time step.
FAULT_FLAGS = ("NO_ACC", "NO_MAG", "BAD_GYR", "BAD_DT", "GYR_SATURATED", "GAP", "UNINITIALISED")
#: Flag bits of the observer's normal operation: (re)initialisation, the sliding-mode term
#: inside its saturation, rest, a disturbance rejected, a new field adopted, the heading set, the
#: gyro bias converged.
STATE_FLAGS = ("INITIALISED", "SATURATED", "REST", "ACC_DISTURBED", "MAG_DISTURBED", "MAG_NEW_FIELD",
               "HEADING_SET", "BIAS_CONVERGED")


def _dba(est, kind):
    from . import motion

    dba = est.linear_acceleration("sensor")
    return motion.odba(dba) if kind == "odba" else motion.vedba(dba)


#: ``OutputOptions.extra``: name -> (columns, function of a block's :class:`coahrs.Estimate`).
EXTRA_OUTPUTS = {
    "bias": (("gyr_bias_x_dps", "gyr_bias_y_dps", "gyr_bias_z_dps"), lambda e: np.degrees(e.gyr_bias)),
    "flags": (("flags",), lambda e: e.flags.astype(float)),
    "rest": (("rest",), lambda e: e.rest.astype(float)),
    "disturbance": (("acc_disturbed", "mag_disturbed"),
                    lambda e: np.column_stack([e.acc_disturbed, e.mag_disturbed]).astype(float)),
    "lin_acc_earth": (("lin_acc_earth_x", "lin_acc_earth_y", "lin_acc_earth_z"),
                      lambda e: e.linear_acceleration("earth")),
    "lin_acc_sensor": (("lin_acc_sensor_x", "lin_acc_sensor_y", "lin_acc_sensor_z"),
                       lambda e: e.linear_acceleration("sensor")),
    "odba": (("odba",), lambda e: _dba(e, "odba")),
    "vedba": (("vedba",), lambda e: _dba(e, "vedba")),
}


# ------------------------------------------------------------------------------------------------
# Options
# ------------------------------------------------------------------------------------------------


def _bad(keyword, value, problem):
    return UsageError("{option}: " + problem, option=(keyword, value))


@dataclass(frozen=True)
class ReadOptions:
    """How to read a recording: the keywords of :func:`coahrs.io.read_recording`.

    Parameters
    ----------
    format : {"auto", "csv", "xsens", "xsens_dot", "broad", "apdm", "cwa", "parquet", "npz", "skdh", "mind_monitor"}
        File format; ``"auto"``: from the suffix and the contents.
    rate_hz : float, optional
        Nominal sampling rate (Hz), for files with neither timestamps nor a rate; overrides the
        file's (timestamps, where present, still give the time steps).
    gyr_unit : str, optional
        Gyroscope unit in the file (``"rad/s"``, ``"deg/s"``, ``"mrad/s"``); default: from the
        column names.
    acc_unit : str, optional
        Accelerometer unit in the file (``"m/s2"``, ``"g"``, ``"mg"``); default: from the column
        names, else what the data show (:mod:`coahrs.io.units`).
    time_unit : str, optional
        Unit of the time column (``"s"``, ``"ms"``, ``"us"``, ``"ns"``); default: from its name.
    columns : mapping, optional
        ``{role: column name}``, e.g. ``{"gyr_x": "GyroX"}``, or ``{role: position}`` counted
        from 0, e.g. ``{"gyr_x": 3}`` (roles: time, gyr_x..gyr_z, acc_x..acc_z, mag_x..mag_z,
        quat_w..quat_z, mask, date).
    repeated_times : {"first", "mean", "refuse"}, optional
        Samples whose time stamp repeats or goes back: keep the first of a repeated stamp,
        average them, or refuse the file; default: keep the first where they are at most 0.1 %
        of the rows, else refuse (see :func:`coahrs.io.read_recording`).
    sensor : str, optional
        The sensor to read, by its label or ID, in a file of several sensors (APDM).

    Raises
    ------
    UsageError
        (a ValueError) naming the field and the value, for a bad format, rate or column mapping.
    """

    format: str = "auto"
    rate_hz: Optional[float] = None
    gyr_unit: Optional[str] = None
    acc_unit: Optional[str] = None
    time_unit: Optional[str] = None
    columns: Optional[Mapping[str, str]] = None
    repeated_times: Optional[str] = None
    sensor: Optional[str] = None

    def __post_init__(self):
        if self.sensor is not None and not (isinstance(self.sensor, str) and self.sensor.strip()):
            raise _bad("sensor", self.sensor, "must be the label or ID of a sensor of the file")
        if self.format not in INPUT_FORMATS:
            raise _bad("format", self.format, f"choose from {', '.join(INPUT_FORMATS)}")
        if self.repeated_times is not None and self.repeated_times not in REPEAT_POLICIES:
            raise _bad("repeated_times", self.repeated_times, f"choose from {', '.join(REPEAT_POLICIES)}")
        if self.rate_hz is not None:
            ok = isinstance(self.rate_hz, numbers.Real) and not isinstance(self.rate_hz, bool)
            if not (ok and math.isfinite(self.rate_hz) and self.rate_hz > 0):
                raise _bad("rate_hz", self.rate_hz, "must be a positive number of Hz")
        if self.columns is not None:
            if not isinstance(self.columns, Mapping):
                raise _bad("columns", self.columns, "must map roles to column names, e.g. gyr_x=GyroX")
            for role, name in self.columns.items():
                position = isinstance(name, numbers.Integral) and not isinstance(name, bool) and name >= 0
                named = isinstance(name, str) and name.strip()
                if not (isinstance(role, str) and role.strip() and (position or named)):
                    raise _bad("columns", {role: name},
                               "must map roles to column names or positions counted from 0, e.g. gyr_x=GyroX")
            from .io import ROLES

            unknown = [r for r in self.columns if r.strip() not in ROLES]
            if unknown:
                raise _bad("columns", {unknown[0]: self.columns[unknown[0]]},
                           f"unknown role; the roles are {', '.join(ROLES)}")
            object.__setattr__(self, "columns", {r.strip(): n.strip() if isinstance(n, str) else int(n)
                                                for r, n in self.columns.items()} or None)

    def reader_kwargs(self) -> dict:
        """The keyword arguments of :func:`coahrs.io.read_recording` (the options given)."""
        opts = {"format": self.format}
        for key in ("rate_hz", "gyr_unit", "acc_unit", "time_unit", "columns", "repeated_times", "sensor"):
            value = getattr(self, key)
            if value is not None:
                opts[key] = dict(value) if key == "columns" else value
        return opts


@dataclass(frozen=True)
class EstimationOptions:
    """How to estimate: the observer, its parameters and the chunking.

    Parameters
    ----------
    variant : {"extended", "paper", "offline"}
        Algorithm variant (see :data:`coahrs.VARIANTS`; default ``"extended"``); ``"paper"``
        reproduces Fourati et al. 2014.
    frame : {"NED", "ENU"}, optional
        Earth frame of the estimate; default: the reference's frame where the recording has
        one, else NED.
    params : mapping
        Algorithm parameters (see :func:`coahrs.default_params`).
    initial_quat : sequence of 4 floats, optional
        Initial attitude ``[w, x, y, z]``; default: from the first accelerometer/magnetometer sample.
    initial_gyr_bias_dps : sequence of 3 floats, optional
        The gyroscope's bias to start from (deg/s, sensor axes; extended and offline variants), e.g.
        a previous run's or a datasheet calibration; the estimate goes on learning from it.
    use_mag : bool
        Use the magnetometer where the recording has one (False: inclination only).
    mag_calibration : MagCalibration, path or dict, optional
        Hard/soft-iron calibration applied to the magnetometer first (``coahrs calibrate-mag``).
    chunk_samples : int
        Samples read and processed at a time; the result does not depend on it.

    Raises
    ------
    UsageError
        (a ValueError) naming the field and the value, or the parameter, for a bad option.
    """

    variant: str = "extended"
    frame: Optional[str] = None
    params: Mapping = field(default_factory=dict)
    initial_quat: Optional[tuple] = None
    initial_gyr_bias_dps: Optional[tuple] = None
    use_mag: bool = True
    mag_calibration: object = None
    chunk_samples: int = DEFAULT_CHUNK_SAMPLES

    def __post_init__(self):
        from .observer import FRAMES, VARIANTS, Observer

        if self.variant not in VARIANTS:
            raise _bad("variant", self.variant, f"choose from {', '.join(VARIANTS)}")
        if self.frame is not None:
            if not isinstance(self.frame, str) or self.frame.upper() not in FRAMES:
                raise _bad("frame", self.frame, f"choose from {', '.join(FRAMES)}")
            object.__setattr__(self, "frame", self.frame.upper())
        n = self.chunk_samples
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
            raise _bad("chunk_samples", n, "must be a positive integer")
        if self.initial_quat is not None:
            object.__setattr__(self, "initial_quat", _initial_quat(self.initial_quat))
        if self.initial_gyr_bias_dps is not None:
            object.__setattr__(self, "initial_gyr_bias_dps", _initial_bias(self.initial_gyr_bias_dps))
            if self.variant == "paper":
                raise _bad("initial_gyr_bias_dps", self.initial_gyr_bias_dps,
                           "belongs to the extended and offline variants (the paper's observer has no gyro bias "
                           "estimate)")
        if not isinstance(self.params, Mapping):
            raise _bad("params", self.params, "must be a mapping {name: value}")
        object.__setattr__(self, "params", dict(self.params))
        if self.mag_calibration is not None:
            from .calibration import as_calibration

            object.__setattr__(self, "mag_calibration", as_calibration(self.mag_calibration))
        _check_variant_takes(self.variant, self.params)
        try:                                   # the parameters, as the observer checks them
            Observer(None, frame=self.frame or "NED", variant="extended" if self.variant == "offline" else self.variant,
                     initial_quat=self.initial_quat, initial_gyr_bias_dps=self.initial_gyr_bias_dps, **self.params)
        except (ValueError, TypeError) as exc:
            raise UsageError(one_line(exc)) from exc


def _check_variant_takes(variant: str, params: Mapping) -> None:
    """A parameter of another variant is a usage error naming the variant as an option (the
    observer's own message names the keyword)."""
    from .observer import PARAM_DOC, default_params

    takes = set(default_params(variant))
    other = sorted(n for n in params if n in PARAM_DOC and n not in takes)
    if not other:
        return
    if variant == "paper":
        raise UsageError(f"parameter {other[0]!r} belongs to the extended and offline variants, not to {{option}}",
                         option=("variant", "paper"))
    raise UsageError(f"parameter {other[0]!r} belongs to {{option}}; the {variant} variant takes k_sat_incl, "
                     f"k_sat_head, k_lin_incl, k_lin_head (1/s) and has no mag_weight", option=("variant", "paper"))


def _initial_bias(value) -> tuple:
    try:
        b = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        b = ()
    if len(b) != 3 or not all(math.isfinite(v) for v in b):
        raise _bad("initial_gyr_bias_dps", value, "expected three finite numbers X,Y,Z (deg/s)")
    return b


def _initial_quat(value) -> tuple:
    try:
        q = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        q = ()
    if len(q) != 4 or not all(math.isfinite(v) for v in q) or not any(q):
        raise _bad("initial_quat", value, "expected four finite numbers W,X,Y,Z, not all zero")
    return q


@dataclass(frozen=True)
class OutputOptions:
    """What to write besides time, quaternion and roll/pitch/yaw (and the errors where the
    recording has a reference).

    Parameters
    ----------
    extra : sequence of str
        Extra columns, by name (see :data:`EXTRA_OUTPUTS`): ``bias`` (gyro bias, deg/s),
        ``flags``, ``rest``, ``disturbance``, ``lin_acc_earth``, ``lin_acc_sensor`` (m/s²),
        ``odba``, ``vedba``; repeats are dropped.

    Raises
    ------
    UsageError
        (a ValueError) naming the first unknown name.
    """

    extra: tuple = ()

    def __post_init__(self):
        names = (self.extra,) if isinstance(self.extra, str) else tuple(self.extra)
        bad = [n for n in names if n not in EXTRA_OUTPUTS]
        if bad:
            raise _bad("extra", bad[0], f"choose from {', '.join(EXTRA_OUTPUTS)}")
        object.__setattr__(self, "extra", tuple(dict.fromkeys(names)))

    @property
    def columns(self) -> tuple:
        """The extra columns' names, in order."""
        return tuple(c for o in self.extra for c in EXTRA_OUTPUTS[o][0])


# ------------------------------------------------------------------------------------------------
# Reading
# ------------------------------------------------------------------------------------------------


def require_file(path) -> Path:
    """``path`` as a Path, where it is an existing file (not a folder).

    Raises
    ------
    InputError
        ``"PATH: no such file"``, or ``"PATH: is a folder, not a file"``.
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such file")
    if p.is_dir():
        raise InputError(f"{p}: is a folder, not a file (give the files in it, e.g. {p / '*.csv'})")
    return p


def _open_reader(fn, path, **kwargs):
    """``fn(path, **kwargs)`` (a reader of :mod:`coahrs.io`); a ValueError about an option (not a
    RecordingError about the file) is a usage error."""
    from .io import RecordingError

    try:
        return fn(path, **kwargs)
    except RecordingError:
        raise
    except (ValueError, TypeError) as exc:
        raise UsageError(one_line(exc)) from exc


def iter_input(path, reading: ReadOptions | None = None, *, chunk_samples: int = DEFAULT_CHUNK_SAMPLES):
    """The recording at ``path`` in chunks of ``chunk_samples`` (:func:`coahrs.io.iter_recording`),
    read with ``reading``; raises as :func:`read_input` (when the first chunk is read)."""
    from .io import iter_recording

    require_file(path)
    return _open_reader(iter_recording, path, chunk_samples=chunk_samples,
                        **(reading or ReadOptions()).reader_kwargs())


def read_input(path, reading: ReadOptions | None = None):
    """The recording at ``path`` (a :class:`coahrs.io.Recording`), read with ``reading``.

    Raises
    ------
    InputError
        The path does not exist or is a folder.
    RecordingError
        The file cannot be read as a recording.
    UsageError
        The reading options do not fit the file.
    """
    from .io import read_recording

    require_file(path)
    return _open_reader(read_recording, path, **(reading or ReadOptions()).reader_kwargs())


def _looks_like_orientation(names) -> bool:
    """All the columns ``coahrs run`` writes, and no sensor column."""
    from .io import ORIENTATION_COLUMNS

    names = [str(n).strip().strip('"') for n in names]
    sensors = any(n.lower().startswith(("gyr", "acc", "mag")) for n in names)
    return all(c in names for c in ORIENTATION_COLUMNS) and not sensors


def is_orientation_file(path) -> bool:
    """Whether ``path`` is an orientation file written by :func:`run_file` rather than a recording,
    judged from its header: the writer's mark, or its columns (time_s, q_w..q_z, roll_deg,
    pitch_deg, yaw_deg) without sensor columns. False for a file it cannot read."""
    suffix = Path(path).suffix.lower()
    try:
        if suffix in (".csv", ".tsv", ".txt"):
            with open(path, encoding="utf-8-sig", errors="replace") as fh:
                for _ in range(50):
                    line = fh.readline()
                    if not line:
                        return False
                    if line.startswith("# coahrs orientation"):
                        return True
                    if line.startswith("#") or not line.strip():
                        continue
                    return _looks_like_orientation(line.replace("\t", ",").split(","))
            return False
        if suffix in (".parquet", ".pq"):
            import pyarrow.parquet as pq

            schema = pq.read_schema(path)
            meta = (schema.metadata or {}).get(b"coahrs")
            if meta is not None and b'"orientation"' in meta:
                return True
            return _looks_like_orientation(schema.names)
        if suffix in (".h5", ".hdf5"):
            import h5py

            with h5py.File(path, "r") as f:
                kind = f.attrs.get("kind")
                if isinstance(kind, bytes):
                    kind = kind.decode(errors="replace")
                return kind == "coahrs orientation" or _looks_like_orientation(list(f.keys()))
    except Exception:                        # unreadable: the recording reader says why
        return False
    return False


# ------------------------------------------------------------------------------------------------
# The engine: Observer.process block after block, the state carried across
# ------------------------------------------------------------------------------------------------


@dataclass
class _Block:
    """The part of a recording chunk the engine uses (so that chunks can be joined)."""

    gyr: np.ndarray
    acc: np.ndarray
    mag: np.ndarray | None
    t_s: np.ndarray | None
    reference: np.ndarray | None
    mask: np.ndarray | None
    rate_hz: float
    reference_frame: str
    gaps: list

    def __len__(self):
        return int(self.gyr.shape[0])

    @classmethod
    def of(cls, rec, start=0, stop=None, gaps=()):
        sl = slice(start, stop)

        def cut(a):
            return None if a is None else np.asarray(a)[sl]

        return cls(gyr=cut(rec.gyr), acc=cut(rec.acc), mag=cut(rec.mag), t_s=cut(getattr(rec, "t_s", None)),
                   reference=cut(rec.reference), mask=cut(rec.mask), rate_hz=float(rec.rate_hz),
                   reference_frame=str(getattr(rec, "reference_frame", "ENU")).upper(), gaps=list(gaps))

    def join(self, other: "_Block") -> "_Block":
        def cat(a, b):
            return None if a is None or b is None else np.concatenate([a, b])

        return _Block(gyr=cat(self.gyr, other.gyr), acc=cat(self.acc, other.acc), mag=cat(self.mag, other.mag),
                      t_s=cat(self.t_s, other.t_s), reference=cat(self.reference, other.reference),
                      mask=cat(self.mask, other.mask), rate_hz=self.rate_hz,
                      reference_frame=self.reference_frame, gaps=self.gaps + other.gaps)


def _blocks_of_chunks(chunks):
    """Recording chunks from ``iter_recording`` as blocks; a one-sample first chunk joins the next
    (its time step is the first interval, as in ``estimate(timestamps_s=...)``)."""
    offset = 0
    pending = None
    for chunk in chunks:
        # A chunk's gap indices count from its first sample (index 0: the step from the previous
        # chunk); the engine keeps them counted from the start of the recording.
        gaps = [(int(i) + offset, float(dt)) for i, dt in (getattr(chunk, "gaps", None) or [])]
        blk = _Block.of(chunk, gaps=gaps)
        offset += len(blk)
        if pending is not None:
            blk = pending.join(blk)
            pending = None
        if len(blk) == 0:
            continue
        if offset == len(blk) and len(blk) < 2 and blk.t_s is not None:
            pending = blk
            continue
        yield blk
    if pending is not None:
        yield pending


#: In-memory recordings go through the engine in blocks of at most this many samples, for the
#: progress bar (the result does not depend on the block size).
_MEMORY_BLOCK = 100_000


def _blocks_of_recording(rec, chunk_samples: int):
    chunk_samples = min(chunk_samples, _MEMORY_BLOCK)
    n = len(rec)
    gaps = [(int(i), float(dt)) for i, dt in (getattr(rec, "gaps", None) or [])]
    for start in range(0, n, chunk_samples):
        stop = min(n, start + chunk_samples)
        yield _Block.of(rec, start, stop, gaps=[g for g in gaps if start <= g[0] < stop])


def _whole(blocks, variant: str):
    """The blocks as they come, or, for the offline variant (which needs every sample at once),
    joined into one."""
    if variant != "offline":
        yield from blocks
        return
    whole = None
    for blk in blocks:
        whole = blk if whole is None else whole.join(blk)
    if whole is not None:
        yield whole


def _flag_bits() -> dict:
    """``{"INITIALISED": 1, ...}``: the package's ``FLAG_*`` bits, in bit order."""
    import coahrs

    flags = {name[len("FLAG_"):]: getattr(coahrs, name) for name in coahrs.__all__ if name.startswith("FLAG_")}
    return dict(sorted(flags.items(), key=lambda item: item[1]))


class _Estimator:
    """Runs the observer block after block, keeping the state and the counts."""

    def __init__(self, opts: EstimationOptions):
        self.opts = opts
        self.obs = None
        self.frame = None
        self.rate_hz = None
        self.n = 0
        self.t_first = None
        self.t_last = None
        self.timestamps = None
        self.has_mag = None
        self.bits = _flag_bits()
        self.flag_counts = {name: 0 for name in self.bits}
        self.gaps = []

    def start(self, blk: _Block):
        import coahrs

        self.frame = self.opts.frame or (blk.reference_frame if blk.reference is not None else "NED")
        self.rate_hz = blk.rate_hz
        self.timestamps = blk.t_s is not None
        self.has_mag = self.opts.use_mag and blk.mag is not None
        if self.opts.variant == "offline":
            return
        try:
            self.obs = coahrs.Observer(blk.rate_hz, frame=self.frame, variant=self.opts.variant,
                                       initial_quat=self.opts.initial_quat,
                                       initial_gyr_bias_dps=self.opts.initial_gyr_bias_dps, **self.opts.params)
        except ValueError as exc:            # the rate (the parameters were checked already)
            raise InputError(one_line(exc)) from exc

    def _offline(self, blk: _Block, mag):
        """The offline variant on the whole recording (one block; ``_whole`` joined them)."""
        import coahrs

        if self.n:
            raise UsageError("{option} needs the whole recording in one block", option=("variant", "offline"))
        timing = {"timestamps_s": blk.t_s} if blk.t_s is not None else {"rate_hz": blk.rate_hz}
        try:
            return coahrs.estimate(blk.gyr, blk.acc, mag, frame=self.frame, variant="offline",
                                   initial_quat=self.opts.initial_quat,
                                   initial_gyr_bias_dps=self.opts.initial_gyr_bias_dps, full_output=True,
                                   **timing, **self.opts.params)
        except ValueError as exc:
            raise InputError(one_line(exc)) from exc

    def process(self, blk: _Block):
        """``(quat, flags, t_s)`` of one block; ``self.last`` is its :class:`coahrs.Estimate`."""
        if self.frame is None:
            self.start(blk)
        n = len(blk)
        mag = blk.mag if self.has_mag else None
        if self.has_mag and mag is None:
            raise InputError("the magnetometer columns stop part-way through the recording")
        if mag is not None and self.opts.mag_calibration is not None:
            mag = self.opts.mag_calibration.apply(mag)     # sample by sample: any chunking gives the same
        if blk.t_s is not None:
            from .observer import time_steps

            t = np.asarray(blk.t_s, dtype=np.float64)
            dt = time_steps(t, t_before=self.t_last)
            if n:
                if self.t_last is None:
                    self.t_first = float(t[0])
                self.t_last = float(t[-1])
        else:
            t = np.arange(self.n, self.n + n) / self.rate_hz
            dt = None
        if self.opts.variant == "offline":
            self.last = self._offline(blk, mag)
        else:
            self.last = self.obs.process(blk.gyr, blk.acc, mag, dt_s=dt, full_output=True)
        quat, flags = self.last.quat, self.last.flags
        for name, bit in self.bits.items():
            self.flag_counts[name] += int(np.count_nonzero(flags & bit))
        self.gaps.extend(blk.gaps)
        self.n += n
        return quat, flags, t

    def summary(self, source: str) -> "RunSummary":
        if self.timestamps and self.t_first is not None:
            duration = self.t_last - self.t_first + 1.0 / self.rate_hz     # as Recording.duration_s
        else:
            duration = self.n / self.rate_hz if self.rate_hz else 0.0
        return RunSummary(source=source, samples=self.n, duration_s=duration, rate_hz=self.rate_hz,
                          timestamps=bool(self.timestamps), gaps=list(self.gaps), frame=self.frame,
                          with_mag=bool(self.has_mag),
                          mag_calibrated=bool(self.has_mag and self.opts.mag_calibration is not None),
                          flag_counts=dict(self.flag_counts))


@dataclass
class RunSummary:
    """What an estimation went through.

    Attributes
    ----------
    source : str
        The recording (its path, or its name).
    samples : int
        Samples estimated.
    duration_s : float
        Duration (s): from the timestamps where the recording has them, else samples / rate.
    rate_hz : float
        Nominal sampling rate (Hz).
    timestamps : bool
        Whether the time steps came from timestamps (else from the rate).
    gaps : list of (int, float)
        ``(sample index, seconds)`` of each gap in the timestamps.
    frame : str
        Earth frame of the estimate.
    with_mag : bool
        Whether the magnetometer was used.
    mag_calibrated : bool
        Whether a magnetometer calibration was applied.
    flag_counts : dict
        ``{flag name: samples}`` for every ``coahrs.FLAG_<NAME>``.
    """

    source: str
    samples: int
    duration_s: float
    rate_hz: float
    timestamps: bool
    gaps: list
    frame: str
    with_mag: bool
    mag_calibrated: bool
    flag_counts: dict

    def _counted(self, names) -> dict:
        return {n: self.flag_counts[n] for n in self.flag_counts if n in names and self.flag_counts[n]}

    @property
    def faults(self) -> dict:
        """``{name: samples}`` of the fault flags (:data:`FAULT_FLAGS`) raised at least once; NO_MAG
        only where the magnetometer was used (without one it is the mode chosen, not a fault)."""
        names = [n for n in FAULT_FLAGS if self.with_mag or n != "NO_MAG"]
        return self._counted(names)

    @property
    def states(self) -> dict:
        """``{name: samples}`` of the normal-operation flags (:data:`STATE_FLAGS`) raised at least once."""
        return self._counted(STATE_FLAGS)

    def text(self, written: str | None = None) -> str:
        """One paragraph: samples, duration, rate, gaps, faults, normal states, what was written."""
        parts = [f"{self.source}: {self.samples} samples, {self.duration_s:.2f} s at {self.rate_hz:.6g} Hz "
                 f"(time steps from the {'timestamps' if self.timestamps else 'sampling rate'})"]
        if self.gaps:
            i, dt = max(self.gaps, key=lambda g: g[1])
            parts.append(f"{len(self.gaps)} gap{'s' if len(self.gaps) != 1 else ''} in the timestamps "
                         f"(longest {dt:.3g} s at sample {i})")
        else:
            parts.append("no gaps")
        calibrated = "calibrated " if self.mag_calibrated else ""
        parts.append(f"estimated in {self.frame}, {'with ' + calibrated if self.with_mag else 'without '}magnetometer")

        def listed(counts):
            return ", ".join(f"{name} {count} ({100.0 * count / max(self.samples, 1):.1f}%)"
                             for name, count in counts.items()) or "none"

        parts.append("faults: " + listed(self.faults))
        parts.append("normal states: " + listed(self.states))
        text = "; ".join(parts) + "."
        if written:
            text += f" Wrote {written}."
        return textwrap.fill(text, width=100)


def _progress(enabled: bool, total=None, desc=None, unit="sample"):
    """A tqdm bar on stderr where ``enabled``, shown only after the first second."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, unit_scale=True, file=sys.stderr, disable=not enabled,
                delay=1.0, leave=False, dynamic_ncols=True)


def _in_frame(quat, from_frame: str, to_frame: str) -> np.ndarray:
    """``quat`` re-expressed in ``to_frame``; untouched (same bits) when the frames are equal."""
    if from_frame == to_frame:
        return quat
    from .frames import change_frame

    return change_frame(quat, from_frame, to_frame, keep_invalid=True)


def _errors_deg(quat, frame: str, reference, reference_frame: str) -> dict:
    """Per-sample BROAD errors (deg) of the estimate against the reference, in the reference's frame."""
    from .metrics import attitude_errors

    e = attitude_errors(_in_frame(quat, frame, reference_frame), reference)
    return {"err_total_deg": np.degrees(e.total), "err_heading_deg": np.degrees(e.heading),
            "err_inclination_deg": np.degrees(e.inclination)}


# ------------------------------------------------------------------------------------------------
# One recording to one orientation file
# ------------------------------------------------------------------------------------------------


@dataclass
class RunResult:
    """What :func:`run_file` did.

    Attributes
    ----------
    output : str
        The orientation file written.
    columns : tuple of str
        The columns written after time, quaternion and roll/pitch/yaw.
    summary : RunSummary
        Samples, timing, gaps, faults and normal states.
    text : str
        The paragraph ``coahrs run`` prints.
    reading : str
        The line ``coahrs run`` prints first: the format, rate and units read and where each came
        from (:func:`coahrs.io.inspection.reading_line`), for a recording in memory too where it
        was read from files (:func:`coahrs.io.read_session`); "" for one not read from a file.
    """

    output: str
    columns: tuple
    summary: RunSummary
    text: str
    reading: str = ""


def run_file(source, output_path, *, reading: ReadOptions | None = None,
             estimation: EstimationOptions | None = None, outputs: OutputOptions | None = None,
             progress: bool = False) -> RunResult:
    """Estimate the orientation of one recording and write it to one orientation file.

    What ``coahrs run`` does: the recording is read and estimated chunk by chunk (any size, the
    result independent of ``estimation.chunk_samples``) and written atomically: time (s),
    quaternion ``[w, x, y, z]`` (sensor → earth), roll/pitch/yaw (deg, ZYX), the errors
    :data:`ERROR_COLUMNS` (deg, BROAD definitions) where the recording has a reference, and the
    extra columns of ``outputs``. The same bytes as ``coahrs run SOURCE -o OUTPUT_PATH`` with the
    same options.

    Parameters
    ----------
    source : str, os.PathLike or coahrs.io.Recording
        The recording file (any format :func:`coahrs.io.read_recording` reads), or a recording
        already in memory (then ``reading`` must be left out).
    output_path : str or os.PathLike
        The orientation file; its suffix gives the format (``.csv``, ``.parquet``/``.pq``,
        ``.h5``/``.hdf5``). It appears only once complete; it must not be ``source``.
    reading : ReadOptions, optional
        How to read ``source`` (default: everything from the file).
    estimation : EstimationOptions, optional
        Variant, parameters, frame, initial attitude, magnetometer use and calibration, chunking.
    outputs : OutputOptions, optional
        Extra columns.
    progress : bool
        Draw a progress bar on stderr (after the first second).

    Returns
    -------
    RunResult

    Raises
    ------
    UsageError
        Bad options, an output suffix that is no orientation format, the output being the input
        (nothing is read or written).
    InputError, coahrs.io.RecordingError, OSError
        The recording cannot be read or has no samples (no output is left behind).
    """
    from . import io as cio

    estimation = estimation if estimation is not None else EstimationOptions()
    outputs = outputs if outputs is not None else OutputOptions()
    if Path(output_path).suffix.lower() not in ORIENTATION_SUFFIXES:
        raise UsageError(f"{{option}}: an orientation file is written as .csv, .parquet or .h5/.hdf5 "
                         f"(by its suffix)", option=("output", str(output_path)))
    seen = []
    if isinstance(source, (str, bytes)) or hasattr(source, "__fspath__"):
        path = require_file(source)
        if same_file(path, output_path):
            raise UsageError("{option}: the output would replace the input", option=("output", str(output_path)))
        chunks = _noting_first(iter_input(path, reading, chunk_samples=estimation.chunk_samples), seen)
        name, blocks = str(path), _blocks_of_chunks(chunks)
    else:
        if reading is not None:
            raise UsageError("{option} applies to a file; this recording is already read", option=("reading", None))
        name, blocks = str(source.name or "the recording"), _blocks_of_recording(source, estimation.chunk_samples)
    blocks = _whole(blocks, estimation.variant)
    first = next(blocks, None)
    if first is None:
        raise InputError(f"{name}: the recording has no samples")
    est = _Estimator(estimation)
    est.start(first)
    has_ref = first.reference is not None
    columns = (ERROR_COLUMNS if has_ref else ()) + outputs.columns
    with _progress(progress, desc="run") as bar, \
            cio.OrientationWriter(output_path, frame=est.frame, rate_hz=first.rate_hz, error_columns=columns) as writer:
        for blk in itertools.chain([first], blocks):
            quat, _, t = est.process(blk)
            values = {}
            if has_ref:
                values.update(_errors_deg(quat, est.frame, blk.reference, blk.reference_frame))
            for o in outputs.extra:
                names, fn = EXTRA_OUTPUTS[o]
                values.update(zip(names, np.asarray(fn(est.last), dtype=float).reshape(len(blk), -1).T))
            writer.write(quat, t_s=t, errors=values or None)
            bar.update(len(blk))
    summary = est.summary(name)
    written = f"{output_path} (time, quaternion, roll/pitch/yaw" + "".join(", " + c for c in columns) + ")"
    if not seen and getattr(source, "format", ""):
        from .io.inspection import line_of

        seen.append(line_of(source))
    return RunResult(output=str(output_path), columns=columns, summary=summary, text=summary.text(written=written),
                     reading=seen[0] if seen else "")


def _noting_first(chunks, seen):
    """``chunks``; the line of what was read (:func:`coahrs.io.inspection.line_of`) of the first
    of them appended to ``seen``."""
    from .io.inspection import line_of

    for chunk in chunks:
        if not seen:
            seen.append(line_of(chunk))
        yield chunk


# ------------------------------------------------------------------------------------------------
# A recording or an orientation file, as an estimate with its reference
# ------------------------------------------------------------------------------------------------


@dataclass
class LoadedEstimate:
    """An estimate with what evaluating, plotting and reporting it needs.

    Attributes
    ----------
    name : str
        The recording's name (or the orientation file's stem).
    quat : ndarray, shape (N, 4)
        ``[w, x, y, z]`` sensor → earth, in ``frame``.
    frame : str
        Earth frame of ``quat``.
    t_s : ndarray, shape (N,)
        Time (s).
    rate_hz : float or None
        Nominal sampling rate (Hz).
    recording : coahrs.io.Recording or None
        The recording (estimated, or the reference's), for the sensor figures.
    reference, reference_frame, mask
        The reference attitude (or None), its earth frame and the samples to evaluate.
    summary : RunSummary or None
        The estimation's summary, where a recording was estimated.
    reference_name : str or None
        Where the reference came from.
    """

    name: str
    quat: np.ndarray
    frame: str
    t_s: np.ndarray
    rate_hz: float | None
    recording: object | None = None
    reference: np.ndarray | None = None
    reference_frame: str | None = None
    mask: np.ndarray | None = None
    summary: RunSummary | None = None
    reference_name: str | None = None

    def in_reference_frame(self):
        """``(quat, frame)``: the estimate in the reference's frame (as it is without a reference)."""
        if self.reference is None:
            return self.quat, self.frame
        return _in_frame(self.quat, self.frame, self.reference_frame), self.reference_frame


def _estimate_recording(rec, opts: EstimationOptions, name: str, progress: bool) -> LoadedEstimate:
    est = _Estimator(opts)
    parts_q, parts_t = [], []
    with _progress(progress, total=len(rec), desc="estimate") as bar:
        for blk in _whole(_blocks_of_recording(rec, opts.chunk_samples), opts.variant):
            q, _, t = est.process(blk)
            parts_q.append(q)
            parts_t.append(t)
            bar.update(len(blk))
    if est.frame is None:
        raise InputError(f"{rec.name or 'the recording'}: no samples")
    return LoadedEstimate(name=rec.name, quat=np.concatenate(parts_q), frame=est.frame, t_s=np.concatenate(parts_t),
                          rate_hz=rec.rate_hz, recording=rec, reference=rec.reference,
                          reference_frame=str(rec.reference_frame).upper(), mask=rec.mask, summary=est.summary(name))


def load_estimate(source, *, reading: ReadOptions | None = None, estimation: EstimationOptions | None = None,
                  reference=None, need_reference: bool = False, progress: bool = False) -> LoadedEstimate:
    """An orientation file, or a recording estimated in memory, with its reference.

    Parameters
    ----------
    source : str, os.PathLike or coahrs.io.Recording
        An orientation file written by :func:`run_file`, a recording file, or a recording in
        memory.
    reading : ReadOptions, optional
        How to read the recordings (``source`` and ``reference``).
    estimation : EstimationOptions, optional
        How to estimate a recording (its frame, by default, that of ``reference``); not used
        for an orientation file (a warning says so where some were given).
    reference : str or os.PathLike, optional
        A recording holding the reference attitude (and mask) of the same samples; default:
        the recording's own reference, if any.
    need_reference : bool
        Raise where there is no reference.
    progress : bool
        Draw a progress bar on stderr (after the first second).

    Returns
    -------
    LoadedEstimate
    """
    import warnings

    from . import io as cio

    given = estimation
    estimation = estimation if estimation is not None else EstimationOptions()
    is_file = isinstance(source, (str, bytes)) or hasattr(source, "__fspath__")
    if is_file:
        require_file(source)
    orient = cio.read_orientation(source) if is_file and is_orientation_file(source) else None
    if orient is not None and need_reference and reference is None:
        raise UsageError(f"{source} is an orientation file: give the recording that holds the reference "
                         f"with {{option}}", option=("reference", None))
    ref_rec = None
    if reference is not None:
        ref_rec = read_input(reference, reading)
        if ref_rec.reference is None:
            raise InputError(f"{reference}: the recording has no reference attitude")
    if orient is not None:
        if given is not None and (given.params or given.initial_quat is not None or not given.use_mag
                                  or given.frame or given.mag_calibration is not None):
            warnings.warn(f"{source} is an orientation file: the estimation options are not used", UserWarning)
        quat = np.asarray(orient["quat"], dtype=float)
        t = orient.get("time_s")
        t = np.arange(len(quat), dtype=float) if t is None else np.asarray(t, dtype=float)
        if orient.get("frame") is None:
            raise InputError(f"{source}: the orientation file does not say its earth frame")
        est = LoadedEstimate(name=Path(source).stem, quat=quat, frame=str(orient["frame"]).upper(), t_s=t,
                             rate_hz=orient.get("rate_hz"))
    else:
        if ref_rec is not None and estimation.frame is None:
            from dataclasses import replace

            estimation = replace(estimation, frame=str(ref_rec.reference_frame).upper())   # where the reference is
        rec = read_input(source, reading) if is_file else source
        est = _estimate_recording(rec, estimation, str(source) if is_file else str(rec.name), progress)
    if ref_rec is not None:
        if len(ref_rec) != len(est.quat):
            raise InputError(f"{source} has {len(est.quat)} samples but the reference {reference} has "
                             f"{len(ref_rec)}: they must be the same samples")
        est.reference = np.asarray(ref_rec.reference, dtype=float)
        est.reference_frame = str(ref_rec.reference_frame).upper()
        est.mask = ref_rec.mask
        est.reference_name = str(reference)
        if est.recording is None:
            est.recording = ref_rec                # for the sensor figure
            est.rate_hz = est.rate_hz or ref_rec.rate_hz
    elif est.reference is not None:
        est.reference_name = str(source)
    if need_reference and est.reference is None:
        raise InputError(f"{source}: the recording has no reference attitude; give {{option}}",
                         option=("reference", None))
    return est


def evaluate_estimate(est: LoadedEstimate, *, convergence_deg: float = 5.0):
    """The errors of ``est`` against its reference (:func:`coahrs.evaluation.evaluate`), in the
    reference's frame: an :class:`coahrs.evaluation.Evaluation`.

    Raises
    ------
    InputError
        ``est`` has no reference, or the library rejects the data.
    """
    from .evaluation import evaluate

    if est.reference is None:
        raise InputError(f"{est.name}: the estimate has no reference attitude; give {{option}}",
                         option=("reference", None))
    quat, _ = est.in_reference_frame()
    try:
        return evaluate(quat, est.reference, mask=est.mask, t_s=est.t_s, convergence_deg=convergence_deg)
    except ValueError as exc:
        raise InputError(one_line(exc)) from exc
