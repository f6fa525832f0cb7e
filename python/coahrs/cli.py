"""The ``coahrs`` command: recordings in, orientations out.

A thin layer over the Python API (:mod:`coahrs.observer`, :mod:`coahrs.io`,
:mod:`coahrs.evaluation`, :mod:`coahrs.plotting`, :mod:`coahrs.report`)::

    coahrs run RECORDING -o ORIENTATION     estimate, write time/quaternion/Euler (and errors)
    coahrs eval ESTIMATE [--reference REF]  BROAD errors, Euler and quaternion errors, convergence
    coahrs plot INPUT [-o OUTDIR]           figures (quaternions, Euler angles, errors, sensors)
    coahrs report INPUT -o REPORT.html      one self-contained HTML report
    coahrs bode [--set NAME=VALUE ...]      crossover frequencies and Bode plot of F1, F2
    coahrs demo [-o OUTDIR]                 the whole job on the example recording shipped with coahrs
    coahrs calibrate-mag INPUT -o CAL.json  magnetometer hard-/soft-iron calibration (ellipsoid fit)
    coahrs tune DATA... -o PARAMS.json      fit the parameters to recordings with a reference
    coahrs batch INPUT... -o OUTDIR         coahrs run on many recordings, in parallel on Dask

Exit status: 0 success, 1 failed input (unreadable or malformed file, data the library rejects;
for ``batch``: any file failed), 2 usage error (bad options, parameter names or values). Errors
print one line ``coahrs: error: ...`` on stderr; ``--debug`` adds the traceback.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import sys
import textwrap
import traceback
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .files import json_safe

__all__ = ["main", "build_parser"]

PROG = "coahrs"
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2

#: Error columns written by ``coahrs run`` where the recording has a reference (BROAD definitions).
ERROR_COLUMNS = ("err_total_deg", "err_heading_deg", "err_inclination_deg")
INPUT_FORMATS = ("auto", "csv", "xsens", "broad", "parquet", "npz")
FRAME_CHOICES = ("NED", "ENU")
DEFAULT_CHUNK = 1_000_000


class UsageError(Exception):
    """Bad options, parameter names or values: exit status 2."""


class InputError(Exception):
    """A file that cannot be read or data the library rejects: exit status 1."""


# ------------------------------------------------------------------------------------------------
# Small helpers
# ------------------------------------------------------------------------------------------------


def _one_line(msg) -> str:
    return " ".join(str(msg).split())


def _stderr_is_tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def _progress(total=None, desc=None, unit="sample"):
    """A tqdm bar on stderr, shown only on a terminal and only after the first second."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, unit_scale=True, file=sys.stderr,
                disable=not _stderr_is_tty(), delay=1.0, leave=False, dynamic_ncols=True)


def _flag_names() -> dict:
    """``{"INITIALISED": 1, ...}``: the package's ``FLAG_*`` bits, in bit order."""
    import coahrs

    flags = {name[len("FLAG_"):]: getattr(coahrs, name) for name in coahrs.__all__ if name.startswith("FLAG_")}
    return dict(sorted(flags.items(), key=lambda item: item[1]))


def _require_file(path) -> Path:
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such file")
    return p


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
# Options: parameters, initial attitude, reader options
# ------------------------------------------------------------------------------------------------


def _load_params(args) -> dict:
    """``--params FILE.json`` overridden by ``--set NAME=VALUE`` (values parsed as JSON)."""
    return _params_and_variant(args)[1]


def _params_and_variant(args):
    """``(variant named by the --params file or None, parameters)``: the file (a plain JSON object
    or a parameter file of ``coahrs tune``) overridden by ``--set NAME=VALUE``."""
    from .tuning import ParamsFileError, load_params

    variant, params = None, {}
    if getattr(args, "params", None):
        path = Path(args.params)
        try:
            variant, data = load_params(path)
        except FileNotFoundError:
            raise InputError(f"{path}: no such file (--params)") from None
        except ParamsFileError as exc:
            raise (InputError if exc.syntax else UsageError)(str(exc)) from None
        except OSError as exc:
            raise InputError(f"{path}: cannot read the parameter file: {exc}") from exc
        params.update(data)
    for item in getattr(args, "set", None) or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UsageError(f"--set {item!r}: expected NAME=VALUE, e.g. --set k_lin=0.5")
        try:
            params[name] = json.loads(value)
        except json.JSONDecodeError:
            raise UsageError(f"--set {item}: the value must be a JSON number, list or null "
                             f"(e.g. 0.5, [0.5,0.5,1], null)") from None
    return variant, params


def _parse_quat(text):
    if text is None:
        return None
    parts = [p for p in text.replace(" ", ",").split(",") if p]
    try:
        q = [float(p) for p in parts]
    except ValueError:
        q = []
    if len(q) != 4:
        raise UsageError(f"--initial-quat {text!r}: expected four numbers W,X,Y,Z")
    return q


@dataclass
class _EstimationOptions:
    frame: str | None
    params: dict
    initial_quat: list | None
    use_mag: bool
    chunk_samples: int
    variant: str = "paper"
    mag_calibration: object = None          # a coahrs.calibration.MagCalibration (--mag-calibration)


def _resolve_variant(args, file_variant) -> str:
    """``--variant``, else the variant the --params file names, else "paper"."""
    variant = getattr(args, "variant", None)
    if variant and file_variant and variant != file_variant:
        warnings.warn(f"{args.params} holds parameters of variant {file_variant!r}; running --variant {variant}",
                      UserWarning)
    return variant or file_variant or "paper"


def _estimation_options(args) -> _EstimationOptions:
    """Parse and validate the estimation options (a ValueError of the library is a usage error)."""
    import coahrs

    file_variant, params = _params_and_variant(args)
    variant = _resolve_variant(args, file_variant)
    params.update(_model_inclination(args))
    q0 = _parse_quat(getattr(args, "initial_quat", None))
    frame = getattr(args, "frame", None)
    try:
        coahrs.Observer(None, frame=frame or "NED", variant="extended" if variant == "offline" else variant,
                        initial_quat=q0, **params)
    except (ValueError, TypeError) as exc:
        raise UsageError(_one_line(exc)) from exc
    return _EstimationOptions(frame=frame, params=params, initial_quat=q0, variant=variant,
                              use_mag=not getattr(args, "no_mag", False),
                              chunk_samples=getattr(args, "chunk_samples", None) or DEFAULT_CHUNK,
                              mag_calibration=_mag_calibration(args))


def _model_inclination(args) -> dict:
    """``{"mag_inclination_deg": ...}`` from ``--mag-location``/``--mag-date`` (IGRF), or ``{}``."""
    location = getattr(args, "mag_location", None)
    date = getattr(args, "mag_date", None)
    if location is None and date is None:
        return {}
    if location is None or date is None:
        raise UsageError("--mag-location and --mag-date go together (the model field depends on both)")
    try:
        parts = [float(v) for v in location.split(",")]
    except ValueError:
        parts = []
    if len(parts) not in (2, 3):
        raise UsageError(f"--mag-location {location!r}: expected LAT,LON or LAT,LON,ALT_KM in degrees and km")
    from .magnetic import geomagnetic_field

    try:
        field = geomagnetic_field(parts[0], parts[1], date, altitude_km=parts[2] if len(parts) == 3 else 0.0)
    except ImportError as exc:
        raise UsageError(f"--mag-location needs the ppigrf package (pip install ppigrf): {exc}") from None
    except ValueError as exc:
        raise UsageError(f"--mag-location/--mag-date: {_one_line(exc)}") from None
    return {"mag_inclination_deg": field.inclination_deg}


def _mag_calibration(args):
    """The calibration of ``--mag-calibration CAL.json``, or None; a bad file is an input error
    (a CalibrationError, "CAL.json: problem")."""
    path = getattr(args, "mag_calibration", None)
    if not path:
        return None
    from .calibration import load_mag_calibration

    if getattr(args, "no_mag", False):
        warnings.warn("--no-mag: the magnetometer is not used, so --mag-calibration has no effect", UserWarning)
    return load_mag_calibration(path)


def _reader_options(args) -> dict:
    """Keyword arguments of ``read_recording`` / ``iter_recording`` from the reading options."""
    opts = {"format": getattr(args, "format", "auto") or "auto"}
    for key, attr in (("rate_hz", "rate"), ("gyr_unit", "gyr_unit"), ("acc_unit", "acc_unit"),
                      ("time_unit", "time_unit")):
        value = getattr(args, attr, None)
        if value is not None:
            opts[key] = value
    columns = {}
    for item in getattr(args, "column", None) or []:
        role, sep, name = item.partition("=")
        if not sep or not role.strip() or not name.strip():
            raise UsageError(f"--column {item!r}: expected ROLE=NAME, e.g. --column gyr_x=GyroX")
        columns[role.strip()] = name.strip()
    if columns:
        opts["columns"] = columns
    return opts


def _open_reader(fn, path, **kwargs):
    """``fn(path, **kwargs)`` (a reader of :mod:`coahrs.io`); a ValueError about an option (not a
    RecordingError about the file) is a usage error."""
    from .io import RecordingError

    try:
        return fn(path, **kwargs)
    except RecordingError:
        raise
    except (ValueError, TypeError) as exc:
        raise UsageError(_one_line(exc)) from exc


# ------------------------------------------------------------------------------------------------
# The estimation engine: Observer.process chunk by chunk, the state carried across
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


class _OfflineObserver:
    """``process`` of the offline variant: it needs the whole recording, so it takes exactly one
    block (``_whole`` joins the chunks first) and refuses a second."""

    def __init__(self, rate_hz, frame, opts):
        self.rate_hz, self.frame, self.opts, self.used = rate_hz, frame, opts, False

    def process(self, gyr, acc, mag=None, *, dt_s=None, full_output=True):
        from .observer import _offline, _quat0, _vectors

        if self.used:
            raise UsageError("--variant offline needs the whole recording in one block")
        self.used = True
        # Always the full Estimate, as Observer.process(full_output=True) gives the engine; the
        # block's own time steps go in as they are.
        g = _vectors("gyr", gyr)
        a = _vectors("acc", acc, len(g))
        m = None if mag is None else _vectors("mag", mag, len(g))
        dt = None if dt_s is None else np.ascontiguousarray(dt_s, dtype=np.float64)
        return _offline(self.rate_hz, dt, g, a, m, self.frame, _quat0(self.opts.initial_quat), self.opts.params)


def _whole(blocks, variant: str):
    """The blocks as they come, or, for the offline variant, joined into one."""
    if variant != "offline":
        yield from blocks
        return
    whole = None
    for blk in blocks:
        whole = blk if whole is None else whole.join(blk)
    if whole is not None:
        yield whole


class _Estimator:
    """Runs :meth:`coahrs.Observer.process` block after block, keeping the state and the counts."""

    def __init__(self, opts: _EstimationOptions):
        self.opts = opts
        self.obs = None
        self.frame = None
        self.rate_hz = None
        self.n = 0
        self.t_first = None
        self.t_last = None
        self.timestamps = None
        self.has_mag = None
        self.flag_counts = {name: 0 for name in _flag_names()}
        self.gaps = []

    def start(self, blk: _Block):
        import coahrs

        self.frame = self.opts.frame or (blk.reference_frame if blk.reference is not None else "NED")
        self.rate_hz = blk.rate_hz
        self.timestamps = blk.t_s is not None
        self.has_mag = self.opts.use_mag and blk.mag is not None
        if self.opts.variant == "offline":
            self.obs = _OfflineObserver(blk.rate_hz, self.frame, self.opts)
            return
        try:
            self.obs = coahrs.Observer(blk.rate_hz, frame=self.frame, variant=self.opts.variant,
                                       initial_quat=self.opts.initial_quat, **self.opts.params)
        except ValueError as exc:            # the rate (the parameters were checked already)
            raise InputError(_one_line(exc)) from exc

    def process(self, blk: _Block):
        """``(quat, flags, t_s)`` of one block."""
        if self.obs is None:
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
            self.last = self.obs.process(blk.gyr, blk.acc, mag, dt_s=dt, full_output=True)
        else:
            t = np.arange(self.n, self.n + n) / self.rate_hz
            self.last = self.obs.process(blk.gyr, blk.acc, mag, full_output=True)
        quat, flags = self.last.quat, self.last.flags
        for name, bit in _flag_names().items():
            self.flag_counts[name] += int(np.count_nonzero(flags & bit))
        self.gaps.extend(blk.gaps)
        self.n += n
        return quat, flags, t

    @property
    def duration_s(self) -> float:
        if self.timestamps and self.t_first is not None:
            return self.t_last - self.t_first + 1.0 / self.rate_hz     # as Recording.duration_s
        return self.n / self.rate_hz if self.rate_hz else 0.0

    def summary(self, source: str, written: str | None = None, extra: str | None = None) -> str:
        """One paragraph: samples, duration, rate, gaps, flags, what was written."""
        parts = [f"{source}: {self.n} samples, {self.duration_s:.2f} s at {self.rate_hz:.6g} Hz "
                 f"(time steps from the {'timestamps' if self.timestamps else 'sampling rate'})"]
        if self.gaps:
            i, dt = max(self.gaps, key=lambda g: g[1])
            parts.append(f"{len(self.gaps)} gap{'s' if len(self.gaps) != 1 else ''} in the timestamps "
                         f"(longest {dt:.3g} s at sample {i})")
        else:
            parts.append("no gaps")
        calibrated = "calibrated " if self.has_mag and self.opts.mag_calibration is not None else ""
        parts.append(f"estimated in {self.frame}, {'with ' + calibrated if self.has_mag else 'without '}magnetometer")
        flagged = [f"{name} {count} ({100.0 * count / max(self.n, 1):.1f}%)"
                   for name, count in self.flag_counts.items() if count]
        parts.append("flags: " + (", ".join(flagged) if flagged else "none"))
        text = "; ".join(parts) + "."
        if extra:
            text += " " + extra
        if written:
            text += f" Wrote {written}."
        return textwrap.fill(text, width=100)


@dataclass
class _Estimate:
    """An estimate with everything needed to evaluate, plot and report it."""

    name: str
    quat: np.ndarray
    frame: str
    t_s: np.ndarray
    rate_hz: float | None
    rec: object | None = None              # the Recording, when the input was one
    reference: np.ndarray | None = None
    reference_frame: str | None = None
    mask: np.ndarray | None = None
    estimator: _Estimator | None = None
    reference_name: str | None = None

    def in_reference_frame(self):
        if self.reference is None:
            return self.quat, self.frame
        return _in_frame(self.quat, self.frame, self.reference_frame), self.reference_frame


# ------------------------------------------------------------------------------------------------
# Reading inputs
# ------------------------------------------------------------------------------------------------


def _read_recording(path, args):
    from . import io as cio

    _require_file(path)
    return _open_reader(cio.read_recording, path, **_reader_options(args))


def _looks_like_orientation(names) -> bool:
    """All the columns ``coahrs run`` writes, and no sensor column."""
    from .io import ORIENTATION_COLUMNS

    names = [str(n).strip().strip('"') for n in names]
    sensors = any(n.lower().startswith(("gyr", "acc", "mag")) for n in names)
    return all(c in names for c in ORIENTATION_COLUMNS) and not sensors


def _is_orientation_file(path) -> bool:
    """Whether ``path`` is an orientation file written by ``coahrs run`` rather than a recording,
    judged from its header: the writer's mark, or its columns (time_s, q_w..q_z, roll_deg,
    pitch_deg, yaw_deg) without sensor columns."""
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
    except Exception:                        # unreadable: let the recording reader say why
        return False
    return False


def _read_orientation_or_none(path):
    """The orientation file at ``path`` (a dict), or None when it is a recording instead."""
    from . import io as cio

    if not _is_orientation_file(path):
        return None
    return cio.read_orientation(path)


def _estimate_recording(rec, opts: _EstimationOptions, desc=None) -> _Estimate:
    est = _Estimator(opts)
    parts_q, parts_t = [], []
    with _progress(total=len(rec), desc=desc) as bar:
        for blk in _whole(_blocks_of_recording(rec, opts.chunk_samples), opts.variant):
            q, _, t = est.process(blk)
            parts_q.append(q)
            parts_t.append(t)
            bar.update(len(blk))
    if est.obs is None:
        raise InputError(f"{rec.name or 'the recording'}: no samples")
    quat = np.concatenate(parts_q)
    t = np.concatenate(parts_t)
    return _Estimate(name=rec.name, quat=quat, frame=est.frame, t_s=t, rate_hz=rec.rate_hz, rec=rec,
                     reference=rec.reference, reference_frame=str(rec.reference_frame).upper(),
                     mask=rec.mask, estimator=est)


def _load_estimate(path, args, *, need_reference: bool) -> _Estimate:
    """INPUT as an estimate: an orientation file, or a recording estimated first; with the
    reference of ``--reference REF`` or of the recording itself."""
    opts = _estimation_options(args)          # usage errors first
    _require_file(path)
    orient = _read_orientation_or_none(path)
    ref_path = getattr(args, "reference", None)
    if orient is not None and need_reference and not ref_path:
        raise UsageError(f"{path} is an orientation file: give the recording that holds the reference "
                         f"with --reference REF")
    ref_rec = None
    if ref_path:
        ref_rec = _read_recording(ref_path, args)
        if ref_rec.reference is None:
            raise InputError(f"{ref_path}: the recording has no reference attitude")
    if orient is not None:
        if (opts.params or opts.initial_quat is not None or not opts.use_mag or opts.frame
                or opts.mag_calibration is not None):
            warnings.warn(f"{path} is an orientation file: the estimation options are not used", UserWarning)
        quat = np.asarray(orient["quat"], dtype=float)
        t = orient.get("time_s")
        t = np.arange(len(quat), dtype=float) if t is None else np.asarray(t, dtype=float)
        if orient.get("frame") is None:
            raise InputError(f"{path}: the orientation file does not say its earth frame")
        est = _Estimate(name=Path(path).stem, quat=quat, frame=str(orient["frame"]).upper(),
                        t_s=t, rate_hz=orient.get("rate_hz"))
    else:
        if ref_rec is not None and opts.frame is None:
            opts.frame = str(ref_rec.reference_frame).upper()     # estimate where the reference is
        rec = _read_recording(path, args)
        est = _estimate_recording(rec, opts, desc="estimate")
    if ref_rec is not None:
        if len(ref_rec) != len(est.quat):
            raise InputError(f"{path} has {len(est.quat)} samples but the reference {ref_path} has "
                             f"{len(ref_rec)}: they must be the same samples")
        est.reference = np.asarray(ref_rec.reference, dtype=float)
        est.reference_frame = str(ref_rec.reference_frame).upper()
        est.mask = ref_rec.mask
        est.reference_name = str(ref_path)
        if est.rec is None:
            est.rec = ref_rec                  # for the sensor figure
            est.rate_hz = est.rate_hz or ref_rec.rate_hz
    elif est.reference is not None:
        est.reference_name = str(path)
    if need_reference and est.reference is None:
        raise InputError(f"{path}: the recording has no reference attitude; give --reference REF")
    return est


def _evaluate(est: _Estimate, convergence_deg: float):
    from .evaluation import evaluate

    quat, _ = est.in_reference_frame()
    try:
        return evaluate(quat, est.reference, mask=est.mask, t_s=est.t_s, convergence_deg=convergence_deg)
    except ValueError as exc:
        raise InputError(_one_line(exc)) from exc


# ------------------------------------------------------------------------------------------------
# Subcommands
# ------------------------------------------------------------------------------------------------


#: ``run --outputs``: name -> (columns, function of the block's coahrs.Estimate).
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


def _dba(est, kind):
    from . import motion

    dba = est.linear_acceleration("sensor")
    return motion.odba(dba) if kind == "odba" else motion.vedba(dba)


def _extra_outputs(args) -> list:
    names = [n.strip() for n in (getattr(args, "outputs", None) or "").split(",") if n.strip()]
    bad = [n for n in names if n not in EXTRA_OUTPUTS]
    if bad:
        raise UsageError(f"--outputs {bad[0]!r}: choose from {', '.join(EXTRA_OUTPUTS)}")
    return list(dict.fromkeys(names))


def cmd_run(args) -> int:
    print(_run_file(args)[1])
    return EXIT_OK


def _run_file(args):
    """What ``coahrs run`` does for one INPUT/OUTPUT, without printing: ``(estimator, summary text)``.
    ``coahrs batch`` runs it for each file (in worker processes)."""
    from . import io as cio

    opts = _estimation_options(args)
    _check_output_suffix(args.output)
    path = _require_file(args.input)
    if _same_file(path, args.output):
        raise UsageError(f"-o {args.output}: the output would replace the input")
    chunks = _open_reader(cio.iter_recording, path, chunk_samples=opts.chunk_samples, **_reader_options(args))
    blocks = _whole(_blocks_of_chunks(chunks), opts.variant)
    first = next(blocks, None)
    if first is None:
        raise InputError(f"{path}: the recording has no samples")
    est = _Estimator(opts)
    est.start(first)
    has_ref = first.reference is not None
    outputs = _extra_outputs(args)
    extra_cols = tuple(c for o in outputs for c in EXTRA_OUTPUTS[o][0])
    with _progress(desc="run") as bar, \
            cio.OrientationWriter(args.output, frame=est.frame, rate_hz=first.rate_hz,
                                  error_columns=(ERROR_COLUMNS if has_ref else ()) + extra_cols) as writer:
        for blk in itertools.chain([first], blocks):
            quat, _, t = est.process(blk)
            columns = {}
            if has_ref:
                columns.update(_errors_deg(quat, est.frame, blk.reference, blk.reference_frame))
            for o in outputs:
                names, fn = EXTRA_OUTPUTS[o]
                columns.update(zip(names, np.asarray(fn(est.last), dtype=float).reshape(len(blk), -1).T))
            writer.write(quat, t_s=t, errors=columns or None)
            bar.update(len(blk))
    cols = "time, quaternion, roll/pitch/yaw" + "".join(", " + c for c in (ERROR_COLUMNS if has_ref else ()) + extra_cols)
    return est, est.summary(str(path), written=f"{args.output} ({cols})")


_ORIENTATION_SUFFIXES = (".csv", ".parquet", ".pq", ".h5", ".hdf5")


def _check_output_suffix(path):
    if Path(path).suffix.lower() not in _ORIENTATION_SUFFIXES:
        raise UsageError(f"-o {path}: an orientation file is written as .csv, .parquet or .h5/.hdf5 "
                         f"(by its suffix)")


def _same_file(a, b) -> bool:
    try:
        return Path(a).resolve() == Path(b).resolve()
    except OSError:
        return False


def cmd_eval(args) -> int:
    est = _load_estimate(args.estimate, args, need_reference=True)
    ev = _evaluate(est, args.convergence_deg)
    if args.json:
        out = {"estimate": str(args.estimate), "reference": est.reference_name, "frame": est.reference_frame}
        out.update(ev.as_dict())
        print(json.dumps(json_safe(out), allow_nan=False))
    else:
        src = str(args.estimate)
        against = est.reference_name if est.reference_name != src else "its reference"
        print(f"{src} against {against} ({est.reference_frame}; BROAD errors over the mask):")
        print(ev.format_table())
    return EXIT_OK


def _setup_matplotlib():
    os.environ.setdefault("MPLBACKEND", "Agg")


def cmd_plot(args) -> int:
    _setup_matplotlib()
    est = _load_estimate(args.input, args, need_reference=False)
    from . import plotting

    outdir = Path(args.output_dir)
    outdir.mkdir(parents=True, exist_ok=True)
    quat, frame = est.in_reference_frame()
    stem = Path(args.input).stem
    jobs = [("quaternions", lambda: plotting.plot_quaternions(est.t_s, quat, est.reference)),
            ("euler", lambda: plotting.plot_euler(est.t_s, quat, est.reference, frame=frame))]
    if est.rec is not None:
        jobs.append(("sensors", lambda: plotting.plot_sensors(est.rec)))
    written = []
    from tqdm import tqdm

    for what, make in tqdm(jobs, desc="figures", unit="figure", file=sys.stderr, disable=not _stderr_is_tty(),
                           delay=1.0, leave=False):
        fig = make()
        path = outdir / f"{stem}-{what}.{args.image_format}"
        plotting.save_figure(fig, path)
        written.append(path)
    for p in written:
        print(p)
    return EXIT_OK


def cmd_report(args) -> int:
    _setup_matplotlib()
    est = _load_estimate(args.input, args, need_reference=False)
    from .report import write_report

    ev = _evaluate(est, args.convergence_deg) if est.reference is not None else None
    quat, frame = est.in_reference_frame()
    title = args.title or f"coahrs — {est.name or Path(args.input).stem}"
    write_report(args.output, quat=quat, frame=frame, t_s=est.t_s, rate_hz=est.rate_hz,
                 reference=est.reference, rec=est.rec, evaluation=ev, title=title, max_frames=args.max_frames)
    if est.estimator is not None:
        print(est.estimator.summary(str(args.input)))
    if ev is not None:
        print(ev.format_table())
    print(f"wrote {args.output}")
    return EXIT_OK


def cmd_bode(args) -> int:
    import coahrs

    params = _load_params(args)
    inclination = args.inclination_deg
    if inclination is None:
        inclination = params.get("mag_inclination_deg")
    if inclination is None:
        inclination = 60.0
    with_mag = not args.no_mag
    try:
        coahrs.Observer(None, **params)
        gains = coahrs.loop_gains(inclination_deg=float(inclination), with_mag=with_mag, **params)
    except (ValueError, TypeError) as exc:
        raise UsageError(_one_line(exc)) from exc
    axes = ("heading", "tilt 1", "tilt 2")
    fc = [float(v) for v in gains.crossover_linear_hz]      # K = k_lin·G: the Bode plot's f_c
    fc_in = [float(v) for v in gains.crossover_hz]          # (k_sat/rho + k_lin)·G, inside the layer
    figure = None
    if args.output:
        if Path(args.output).suffix.lower() not in (".png", ".svg"):
            raise UsageError(f"-o {args.output}: the Bode plot is written as .png or .svg")
        _setup_matplotlib()
        from . import plotting

        fig = plotting.plot_bode(inclination_deg=float(inclination), with_mag=with_mag, **params)
        plotting.save_figure(fig, args.output)
        figure = str(args.output)
    if args.json:
        out = {"inclination_deg": float(inclination), "with_mag": with_mag, "axes": list(axes),
               "crossover_hz": fc, "crossover_inside_layer_hz": fc_in,
               "k_rad_s": [float(v) for v in gains.k_linear_rad_s],
               "k_inside_layer_rad_s": [float(v) for v in gains.k_rad_s],
               "max_switching_rate_rad_s": float(gains.max_switching_rate_rad_s), "figure": figure}
        print(json.dumps(json_safe(out), allow_nan=False))
        return EXIT_OK
    mag = "with magnetometer" if with_mag else "without magnetometer"
    print(f"Linearised observer (eqs. 18-21), magnetic inclination {float(inclination):g} deg, {mag}:")
    print("F1 = K/(s+K) low-pass on the LMA attitude, F2 = s/(s+K) high-pass on the integrated gyroscope,")
    print("crossover f_c = K/2pi per axis of the loop; K = k_lin*G, and (k_sat/rho + k_lin)*G inside the")
    print("boundary layer, where G is the fraction of an error one LMA step measures.")
    print(f"  {'axis':<8}  {'f_c (Hz)':>12}  {'f_c inside layer (Hz)':>22}")
    for name, a, b in zip(axes, fc, fc_in):
        print(f"  {name:<8}  {a:>12.6g}  {b:>22.6g}")
    print(f"Outside the boundary layer the switching term corrects at most "
          f"{gains.max_switching_rate_rad_s:.6g} rad/s per axis.")
    if figure:
        print(f"wrote {figure}")
    return EXIT_OK


def cmd_calibrate_mag(args) -> int:
    from . import io as cio
    from .calibration import fit_mag_calibration

    if Path(args.output).suffix.lower() != ".json":
        raise UsageError(f"-o {args.output}: the calibration is written as .json")
    path = _require_file(args.input)
    if _same_file(path, args.output):
        raise UsageError(f"-o {args.output}: the output would replace the input")
    chunks = _open_reader(cio.iter_recording, path, chunk_samples=DEFAULT_CHUNK, **_reader_options(args))
    parts, unit = [], ""
    with _progress(desc="read") as bar:
        for chunk in chunks:                  # only the magnetometer is kept: any file size
            if chunk.mag is None:
                raise InputError(f"{path}: the recording has no magnetometer columns")
            parts.append(np.asarray(chunk.mag, dtype=np.float64))
            unit = chunk.units.get("mag", "")
            bar.update(len(chunk))
    if not parts:
        raise InputError(f"{path}: the recording has no samples")
    try:
        cal = fit_mag_calibration(np.concatenate(parts), field_norm=args.field_norm,
                                  unit="" if unit == "unknown" else unit)
    except ValueError as exc:
        raise InputError(f"{path}: {_one_line(exc)}") from exc
    cal.save(args.output)
    if args.json:
        print(json.dumps(json_safe(dict(input=str(path), output=str(args.output), **cal.as_dict())),
                         allow_nan=False))
    else:
        print(f"{path}: {cal.report()}")
        print(f"wrote {args.output}")
    return EXIT_OK


def cmd_demo(args) -> int:
    _setup_matplotlib()
    from . import io as cio
    from .report import write_report

    rec = cio.example_recording()
    outdir = Path(args.output_dir)
    outdir.mkdir(parents=True, exist_ok=True)
    opts = _EstimationOptions(frame="ENU", params={}, initial_quat=None, use_mag=True, chunk_samples=DEFAULT_CHUNK)
    est = _estimate_recording(rec, opts, desc="demo")
    ev = _evaluate(est, 5.0)
    csv_path = outdir / "coahrs-demo-orientation.csv"
    html_path = outdir / "coahrs-demo-report.html"
    with cio.OrientationWriter(csv_path, frame=est.frame, rate_hz=rec.rate_hz, error_columns=ERROR_COLUMNS) as w:
        w.write(est.quat, t_s=est.t_s, errors=_errors_deg(est.quat, est.frame, rec.reference, est.reference_frame))
    write_report(html_path, quat=est.quat, frame=est.frame, t_s=est.t_s, rate_hz=rec.rate_hz,
                 reference=rec.reference, rec=rec, evaluation=ev,
                 title=f"coahrs demo — {rec.name} (BROAD excerpt)")
    print(est.estimator.summary(f"example recording {rec.name}"))
    print()
    print(f"Error against the optical reference ({est.reference_frame}; BROAD errors over the movement samples):")
    print(ev.format_table())
    print()
    print(f"wrote {csv_path}")
    print(f"wrote {html_path}")
    return EXIT_OK


def cmd_tune(args) -> int:
    import shlex

    from . import tuning

    file_variant, start = _params_and_variant(args)
    variant = _resolve_variant(args, file_variant)
    folds = None if args.folds == "none" else args.folds
    space = None
    if args.tune:
        full = tuning.search_space(variant)
        names = [n.strip() for n in args.tune.split(",") if n.strip()]
        unknown = [n for n in names if n not in full]
        if unknown or not names:
            raise UsageError(f"--tune {args.tune!r}: choose from the search space of {variant}: {', '.join(full)}")
        space = {n: full[n] for n in names}
    try:
        tuning.validate(variant, space=space, start=start, objective=args.objective, folds=folds,
                        workers=args.workers, max_evals=args.max_evals)
    except ValueError as exc:
        raise UsageError(_one_line(exc)) from exc
    if folds and len(args.data) < 2:
        raise UsageError(f"--folds {folds} needs at least 2 recordings; give more DATA or --folds none")
    paths = [str(_require_file(p)) for p in args.data]
    if any(_same_file(p, args.output) for p in paths):
        raise UsageError(f"-o {args.output}: the output would replace an input")
    with _progress(desc="tune", unit="run") as bar:
        def progress(done, total):
            bar.total = total
            bar.update(done - bar.n)

        result = tuning.tune(paths, variant=variant, space=space, start=start, workers=args.workers,
                             max_evals=args.max_evals, scheduler=_scheduler(args),
                             folds=folds, objective=args.objective, progress=progress,
                             read_options=_reader_options(args))
    command = shlex.join(str(a) for a in getattr(args, "command_line", None) or [PROG, "tune", *paths])
    tuning.save_params(args.output, result.params, variant=variant, provenance=result.provenance(command))
    print(tuning.format_summary(result))
    print(f"wrote {args.output}")
    return EXIT_OK


def _scheduler(args):
    """``--scheduler``, checked to need dask.distributed (a usage error without it), or None."""
    address = getattr(args, "scheduler", None)
    if not address:
        return None
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise UsageError("--scheduler needs dask.distributed: pip install 'dask[distributed]' "
                         "(or: pip install 'coahrs[batch]')") from None
    return address


def cmd_batch(args) -> int:
    from .batch import run_batch

    _scheduler(args)
    return run_batch(args)


# ------------------------------------------------------------------------------------------------
# The parser
# ------------------------------------------------------------------------------------------------

_MAIN_EPILOG = """\
examples:
  coahrs demo                                    the whole job on the example shipped with coahrs
  coahrs run trial.hdf5 -o orientation.csv       estimate; writes time, quaternion, roll/pitch/yaw
  coahrs run imu.csv --gyr-unit deg/s --acc-unit g --rate 100 -o out.parquet
  coahrs eval trial.hdf5                         errors against the recording's own reference
  coahrs eval orientation.csv --reference trial.hdf5 --json
  coahrs plot trial.hdf5 -o figures/             quaternion, Euler and sensor figures
  coahrs report trial.hdf5 -o report.html        estimate, errors, figures and a 3-D view in one file
  coahrs bode --set k_lin=0.5 -o bode.png        crossover frequencies and the Bode plot of F1, F2
  coahrs calibrate-mag tumble.csv -o cal.json    magnetometer calibration for run --mag-calibration
  coahrs tune trials/*.hdf5 -o tuned.json        fit the parameters; then: coahrs run X --params tuned.json
  coahrs batch trials/*.hdf5 -o out/             coahrs run on every file, in parallel (Dask), resumable

Run 'coahrs COMMAND --help' for the options of a command.
Exit status: 0 success, 1 failed input, 2 usage error. --debug shows the traceback of an error.
"""


def _param_epilog() -> str:
    from .observer import _PARAM_DOC

    lines = ["parameters (--set NAME=VALUE, or the keys of a --params JSON file):"]
    for name, doc in _PARAM_DOC.items():
        lines.append(f"  {name:<20} {doc.replace('None', 'null')}")
    return "\n".join(lines)


class _Formatter(argparse.RawDescriptionHelpFormatter):
    def __init__(self, prog):
        super().__init__(prog, max_help_position=30, width=min(100, _terminal_width()))


def _terminal_width() -> int:
    import shutil

    cols = shutil.get_terminal_size((100, 24)).columns
    return cols if cols >= 40 else 100


def _fill(text: str) -> str:
    """A description wrapped to the help width (the formatter keeps descriptions as written, so
    that the examples in the epilogs keep their layout)."""
    width = min(100, _terminal_width()) - 2
    return "\n\n".join(textwrap.fill(" ".join(par.split()), width) for par in text.split("\n\n"))


def _upper(value: str) -> str:
    return value.upper()


def _positive_int(value: str) -> int:
    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value!r}")
    return n


def _positive_float(value: str) -> float:
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {value!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {value!r}")
    return x


def _add_variant(group):
    from .observer import VARIANTS

    group.add_argument("--variant", choices=tuple(VARIANTS), default=None,
                       help="algorithm variant (default: the one the --params file names, else paper)")


def _parents():
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the traceback of an error")

    reading = argparse.ArgumentParser(add_help=False)
    g = reading.add_argument_group("reading the recording")
    g.add_argument("--format", choices=INPUT_FORMATS, default="auto",
                   help="recording format (default: from the file: suffix and contents); the reading "
                        "options apply to every recording read (INPUT and --reference REF), orientation "
                        "files are recognised by their columns")
    g.add_argument("--rate", "--rate-hz", dest="rate", type=_positive_float, metavar="HZ",
                   help="nominal sampling rate (Hz); needed for files with neither timestamps nor a rate, "
                        "overrides the file's (timestamps, where present, still give the time steps)")
    g.add_argument("--gyr-unit", choices=("rad/s", "deg/s"),
                   help="gyroscope unit in the file (default: from the column names, else rad/s)")
    g.add_argument("--acc-unit", choices=("m/s2", "g"),
                   help="accelerometer unit in the file (default: from the column names, else m/s2)")
    g.add_argument("--time-unit", choices=("s", "ms", "us", "ns"),
                   help="unit of the time column (default: from its name, else s)")
    g.add_argument("--column", action="append", metavar="ROLE=NAME", default=[],
                   help="use column NAME for ROLE (repeatable; roles: time, gyr_x..gyr_z, acc_x..acc_z, "
                        "mag_x..mag_z, quat_w..quat_z, mask)")

    estimation = argparse.ArgumentParser(add_help=False)
    g = estimation.add_argument_group("estimation")
    g.add_argument("--frame", type=_upper, choices=FRAME_CHOICES,
                   help="earth frame of the estimate (default: the reference's frame if the recording "
                        "has one, else NED)")
    g.add_argument("--no-mag", action="store_true", help="ignore the magnetometer (inclination only)")
    g.add_argument("--mag-location", metavar="LAT,LON[,ALT_KM]",
                   help="take the field's inclination from the IGRF model at this place (degrees, km; needs "
                        "--mag-date and the ppigrf package) instead of learning it from the data")
    g.add_argument("--mag-date", metavar="YYYY-MM-DD", help="date of the recording, for --mag-location")
    g.add_argument("--mag-calibration", metavar="CAL.json",
                   help="hard- and soft-iron calibration applied to the magnetometer before the estimation "
                        "(written by 'coahrs calibrate-mag')")
    _add_variant(g)
    g.add_argument("--params", metavar="FILE.json",
                   help="parameters: a JSON object {name: value}, or a file written by 'coahrs tune'")
    g.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                   help="set one parameter (repeatable; VALUE is JSON: 0.5, [1,1,2], null); "
                        "overrides --params")
    g.add_argument("--initial-quat", metavar="W,X,Y,Z",
                   help="initial attitude (default: from the first accelerometer/magnetometer sample); "
                        "write --initial-quat=-W,X,Y,Z when W is negative")
    g.add_argument("--chunk-samples", type=_positive_int, metavar="N", default=DEFAULT_CHUNK,
                   help="samples read and processed at a time (default: %(default)s); the result "
                        "does not depend on it")

    ref_help = "recording holding the reference attitude (and mask), e.g. a BROAD trial"
    evaluation = argparse.ArgumentParser(add_help=False)
    g = evaluation.add_argument_group("evaluation")
    g.add_argument("--reference", metavar="REF", help=ref_help)
    g.add_argument("--convergence-deg", type=_positive_float, default=5.0, metavar="DEG",
                   help="threshold of the convergence time (default: %(default)s deg)")
    reference = argparse.ArgumentParser(add_help=False)
    g = reference.add_argument_group("reference")
    g.add_argument("--reference", metavar="REF", help=ref_help)
    return common, reading, estimation, evaluation, reference


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    common, reading, estimation, evaluation, reference = _parents()
    parser = argparse.ArgumentParser(
        prog=PROG, formatter_class=_Formatter,
        description=_fill("Attitude and heading from gyroscope, accelerometer and magnetometer recordings, "
                    "with the complementary observer of Fourati et al. (IEEE/ASME Trans. Mechatronics, 2014)."),
        epilog=_MAIN_EPILOG)
    parser.add_argument("--debug", action="store_true", default=False, help="show the traceback of an error")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    params_epilog = _param_epilog()

    p = sub.add_parser(
        "run", parents=[common, reading, estimation], formatter_class=_Formatter,
        help="estimate the orientation of a recording and write it",
        description=_fill("Estimate the orientation of a recording, chunk by chunk, and write time, quaternion "
                    "[w, x, y, z] (sensor to earth), roll/pitch/yaw (deg, ZYX) and, where the recording has "
                    "a reference, the errors err_total_deg, err_heading_deg, err_inclination_deg (BROAD "
                    "definitions). The output format follows the suffix of OUTPUT (.csv, .parquet, .h5); "
                    "the file appears only once it is complete."),
        epilog="examples:\n"
               "  coahrs run trial.hdf5 -o orientation.parquet\n"
               "  coahrs run imu.csv --gyr-unit deg/s --acc-unit g --rate 100 --frame ENU -o out.csv\n"
               "  coahrs run trial.hdf5 --set k_lin=0.5 --set mag_inclination_deg=null -o out.h5\n"
               "  coahrs run tag.csv --variant extended --outputs bias,rest,disturbance,vedba -o out.parquet\n"
               "  coahrs run trial.hdf5 --variant offline -o smoothed.csv\n\n"
               + params_epilog)
    p.add_argument("input", metavar="INPUT", help="recording (CSV, Xsens export, BROAD HDF5, Parquet, NPZ)")
    p.add_argument("-o", "--output", required=True, metavar="OUTPUT", help="orientation file to write")
    p.add_argument("--outputs", metavar="NAME,...", default="",
                   help="extra columns, comma-separated: " + ", ".join(EXTRA_OUTPUTS) +
                        " (gyro bias in deg/s; linear acceleration, ODBA and VeDBA in m/s2 from the estimated "
                        "attitude, the accelerometer taken as m/s2)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "eval", parents=[common, evaluation, reading, estimation], formatter_class=_Formatter,
        help="errors of an estimate against a reference",
        description=_fill("Errors of an estimate against a reference: BROAD total/heading/inclination RMSE over "
                    "the mask, per-axis Euler errors, quaternion component errors, convergence time. "
                    "ESTIMATE is an orientation file written by 'coahrs run' (give --reference), or a "
                    "recording with sensor data, estimated first with the estimation options."),
        epilog="examples:\n"
               "  coahrs eval trial.hdf5                              estimate, then compare with its reference\n"
               "  coahrs eval orientation.parquet --reference trial.hdf5\n"
               "  coahrs eval trial.hdf5 --json --set k_sat=0.02\n\n" + params_epilog)
    p.add_argument("estimate", metavar="ESTIMATE", help="orientation file, or a recording with a reference")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser(
        "plot", parents=[common, reference, reading, estimation], formatter_class=_Formatter,
        help="figures: quaternions, Euler angles, errors, sensors",
        description=_fill("Figures like the paper's Figs. 9-11: quaternion components against the reference and "
                    "their errors, roll/pitch/yaw against the reference and their errors, and the raw "
                    "sensors. INPUT is a recording (estimated first) or an orientation file (with "
                    "--reference to compare). Prints the paths of the files written."),
        epilog="examples:\n"
               "  coahrs plot trial.hdf5 -o figures/\n"
               "  coahrs plot orientation.parquet --reference trial.hdf5 --image-format svg\n\n"
               + params_epilog)
    p.add_argument("input", metavar="INPUT", help="recording or orientation file")
    p.add_argument("-o", "--output-dir", default=".", metavar="OUTDIR",
                   help="folder for the figures (default: the current folder)")
    p.add_argument("--image-format", choices=("png", "svg"), default="png", help="image format (default: png)")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser(
        "report", parents=[common, evaluation, reading, estimation], formatter_class=_Formatter,
        help="one self-contained HTML report",
        description=_fill("One self-contained HTML file: the estimate, its evaluation against the reference, the "
                    "figures and a 3-D view. INPUT is a recording (estimated first) or an orientation file "
                    "(with --reference to evaluate)."),
        epilog="examples:\n"
               "  coahrs report trial.hdf5 -o report.html\n"
               "  coahrs report orientation.parquet --reference trial.hdf5 -o report.html --title 'trial 35'\n\n"
               + params_epilog)
    p.add_argument("input", metavar="INPUT", help="recording or orientation file")
    p.add_argument("-o", "--output", required=True, metavar="REPORT.html", help="HTML file to write")
    p.add_argument("--title", help="title of the report (default: from the input's name)")
    p.add_argument("--max-frames", type=_positive_int, default=2000, metavar="N",
                   help="most attitudes in the 3-D view (default: %(default)s)")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser(
        "bode", parents=[common], formatter_class=_Formatter,
        help="crossover frequencies and the Bode plot of F1 and F2",
        description=_fill("Linearised observer loop (eqs. 18-21): F1 = K/(s+K), the low-pass on the LMA attitude, "
                    "and F2 = s/(s+K), the high-pass on the integrated gyroscope, with K per axis (heading "
                    "and the two tilt axes) for the given parameters. Prints the crossover frequencies and "
                    "saves the Bode plot."),
        epilog="examples:\n"
               "  coahrs bode\n"
               "  coahrs bode --set k_lin=0.5 --set lma_lambda=0.1 -o bode.svg\n"
               "  coahrs bode --params tuned.json --inclination-deg 45 --json\n\n" + params_epilog)
    g = p.add_argument_group("parameters")
    g.add_argument("--params", metavar="FILE.json", help="parameters as a JSON object {name: value}")
    g.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                   help="set one parameter (repeatable; VALUE is JSON); overrides --params")
    g.add_argument("--inclination-deg", type=float, metavar="DEG",
                   help="magnetic inclination of the reference field (default: the parameter "
                        "mag_inclination_deg if set, else 60 deg)")
    g.add_argument("--no-mag", action="store_true", help="6D operation: no magnetometer rows in the LMA")
    p.add_argument("-o", "--output", default="coahrs-bode.png", metavar="FIGURE",
                   help="Bode plot to write, .png or .svg (default: %(default)s; '' for none)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the text")
    p.set_defaults(func=cmd_bode)

    p = sub.add_parser(
        "calibrate-mag", parents=[common, reading], formatter_class=_Formatter,
        help="magnetometer hard- and soft-iron calibration (ellipsoid fit)",
        description=_fill("Fit an ellipsoid to the magnetometer readings of a recording and write the "
                    "calibration calibrated = matrix @ (raw - offset) (hard-iron offset, symmetric soft-iron "
                    "matrix) as JSON, for --mag-calibration of run, eval, plot and report. Prints the fit "
                    "quality: the norm deviation before and after, the coverage of field directions and the "
                    "condition number. Record the sensor turned through as many orientations as possible, "
                    "in a steady field, with everything that moves with it in its place. See "
                    "docs/calibration.md."),
        epilog="examples:\n"
               "  coahrs calibrate-mag tumble.csv -o cal.json\n"
               "  coahrs calibrate-mag tumble.csv -o cal.json --field-norm 49.8 --json\n"
               "  coahrs run trial.csv --mag-calibration cal.json -o orientation.csv")
    p.add_argument("input", metavar="INPUT", help="recording with magnetometer columns")
    p.add_argument("-o", "--output", required=True, metavar="CAL.json", help="calibration file to write")
    p.add_argument("--field-norm", type=_positive_float, metavar="NORM",
                   help="norm of the calibrated field, e.g. the local field in uT (default: the geometric "
                        "mean radius of the fitted ellipsoid, in the unit of the file)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the text")
    p.set_defaults(func=cmd_calibrate_mag)

    p = sub.add_parser(
        "demo", parents=[common], formatter_class=_Formatter,
        help="the whole job on the example recording shipped with coahrs",
        description=_fill("Runs the observer (paper mode, default parameters, ENU) on the 60-s excerpt of BROAD "
                    "trial 07 shipped with coahrs (Laidig et al. 2021, CC-BY-4.0), prints the errors against "
                    "the optical reference and writes coahrs-demo-orientation.csv and "
                    "coahrs-demo-report.html."),
        epilog="example:\n  coahrs demo -o demo/")
    p.add_argument("-o", "--output-dir", default=".", metavar="OUTDIR",
                   help="folder for the files (default: the current folder)")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser(
        "tune", parents=[common, reading], formatter_class=_Formatter,
        help="fit the parameters to recordings with a reference",
        description=_fill("Fit the parameters of a variant to recordings that have a reference attitude: minimises "
                    "the mean over the recordings of the BROAD total RMSE (over each recording's mask) by a "
                    "Latin-hypercube design over the search space, then Nelder-Mead from its best point. "
                    "Prints the default, fitted and held-out scores per recording and writes a parameter file "
                    "for 'coahrs run --params' (with the command line, date, recordings and scores). "
                    "See docs/tuning.md."),
        epilog="examples:\n"
               "  coahrs tune trials/*.hdf5 -o tuned.json --workers 8\n"
               "  coahrs tune a.npz b.npz c.npz --folds loo --max-evals 100 -o tuned.json\n"
               "  coahrs tune trials/*.hdf5 --set lma_lambda=0.5 --set k_lin=0.1 -o tuned.json\n"
               "  coahrs run trial.hdf5 --params tuned.json -o orientation.csv\n\n" + params_epilog)
    p.add_argument("data", nargs="+", metavar="DATA", help="recordings with a reference (BROAD HDF5, CSV, ...)")
    p.add_argument("-o", "--output", required=True, metavar="PARAMS.json", help="parameter file to write")
    g = p.add_argument_group("tuning")
    _add_variant(g)
    g.add_argument("--params", metavar="FILE.json", help="start from these parameters (a JSON object or a "
                                                          "parameter file)")
    g.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                   help="start value of a tuned parameter, or a fixed value of any other (repeatable; VALUE "
                        "is JSON); overrides --params")
    g.add_argument("--workers", type=_positive_int, default=1, metavar="N",
                   help="processes scoring recordings in parallel (default: %(default)s); the result does "
                        "not depend on it")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="score on the workers of this Dask cluster instead of local processes (--workers "
                        "is then not used; the workers need coahrs and the DATA files at the same paths); "
                        "the result does not depend on it")
    g.add_argument("--max-evals", type=_positive_int, default=200, metavar="N",
                   help="most parameter sets scored per fit (default: %(default)s)")
    g.add_argument("--folds", choices=("split-half", "loo", "none"), default="split-half",
                   help="held-out check: fit on half of the recordings and score the other half, both ways "
                        "(split-half, the default), fit on all but one for each one (loo), or none")
    g.add_argument("--objective", choices=("total", "heading", "inclination", "inclination_6d"), default="total",
                   help="which BROAD RMSE to minimise; inclination_6d: the inclination of the filter run "
                        "without magnetometer (default: %(default)s)")
    g.add_argument("--tune", metavar="NAME,...",
                   help="search only these parameters of the variant's search space (see docs/tuning.md); "
                        "the others stay at their start values")
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser(
        "batch", parents=[common, reading, estimation], formatter_class=_Formatter,
        help="coahrs run on many recordings, in parallel on Dask, resumable",
        description=_fill("Run 'coahrs run' (the same options, outputs and messages) on every INPUT, in "
                    "parallel on Dask: on a local cluster of --workers processes, or on the cluster of "
                    "--scheduler. Each INPUT is written to OUTDIR/STEM.FORMAT, atomically, with a sidecar "
                    "STEM.FORMAT.coahrs.json recording the input's size and modification time and the "
                    "options; a rerun skips the files whose output is complete and up to date, and does "
                    "again those whose input, options or output changed. A file that fails is reported "
                    "with its reason and the others go on; a worker that dies is replaced and its file "
                    "done again elsewhere. Prints a line per finished file on stderr, then a table of "
                    "every file's status (done, skipped, failed and why), samples and seconds, also "
                    "written to OUTDIR/summary.json (or --summary-json).\n\n"
                    "Exit status: 0 when every file is done or skipped, 1 when any file failed, 2 for "
                    "a usage error (then nothing is processed). Needs dask.distributed "
                    "(pip install 'coahrs[batch]')."),
        epilog="examples:\n"
               "  coahrs batch trials/*.hdf5 -o out/\n"
               "  coahrs batch tags/*.csv -o out/ --variant extended --outputs bias,vedba --workers 8\n"
               "  coahrs batch data/*/*.csv -o out/ --keep-tree --output-format csv\n"
               "  coahrs batch trials/*.hdf5 -o out/ --scheduler tcp://10.0.0.5:8786 --params tuned.json\n\n"
               + params_epilog)
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="recordings (CSV, Xsens export, BROAD HDF5, "
                                                               "Parquet, NPZ)")
    p.add_argument("-o", "--output-dir", required=True, metavar="OUTDIR", help="folder for the outputs")
    p.add_argument("--outputs", metavar="NAME,...", default="",
                   help="extra columns, as for 'coahrs run': " + ", ".join(EXTRA_OUTPUTS))
    g = p.add_argument_group("batch")
    g.add_argument("--output-format", choices=("parquet", "csv", "h5"), default="parquet",
                   help="format of the orientation files (default: %(default)s)")
    g.add_argument("--workers", type=_positive_int, metavar="N",
                   help="worker processes of the local cluster (default: the number of CPUs, at most one "
                        "per file to do)")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run on this Dask cluster instead (its workers need coahrs, and the inputs and "
                        "OUTDIR at the same paths)")
    g.add_argument("--summary-json", metavar="FILE", help="write the summary here (default: OUTDIR/summary.json)")
    g.add_argument("--force", action="store_true", help="process every file, complete or not")
    g.add_argument("--keep-tree", action="store_true",
                   help="write each output in the folders of its input below their common folder (for "
                        "inputs with the same name in several folders)")
    p.set_defaults(func=cmd_batch)
    return parser


# ------------------------------------------------------------------------------------------------
# Entry point
# ------------------------------------------------------------------------------------------------


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"{PROG}: warning: {_one_line(message)}", file=sys.stderr)


def _error(msg) -> None:
    print(f"{PROG}: error: {_one_line(msg)}", file=sys.stderr)


def _os_message(exc: OSError) -> str:
    if exc.filename is not None and exc.strerror:
        return f"{exc.filename}: {exc.strerror.lower() if exc.strerror.istitle() else exc.strerror}"
    return str(exc)


def main(argv=None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    args.command_line = [PROG, *(str(a) for a in (sys.argv[1:] if argv is None else argv))]
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    debug = bool(getattr(args, "debug", False))
    try:
        from .io import RecordingError
    except ImportError:                       # pragma: no cover - io without the reader API
        RecordingError = ValueError
    with warnings.catch_warnings():
        if not debug:
            warnings.showwarning = _show_warning
        try:
            return int(args.func(args) or EXIT_OK)
        except KeyboardInterrupt as exc:
            if debug:
                traceback.print_exception(type(exc), exc, exc.__traceback__)
            _error("interrupted")
            return 130
        except Exception as exc:
            error = exc
        status, msg = _classify(error, RecordingError)
        if debug:
            traceback.print_exception(type(error), error, error.__traceback__)
        elif status == EXIT_FAILED and msg.startswith("internal error"):
            msg += " (run with --debug for the traceback)"
        _error(msg)
        return status


def _classify(exc, recording_error):
    """``(exit status, message)`` of an exception."""
    if isinstance(exc, UsageError):
        return EXIT_USAGE, str(exc)
    if isinstance(exc, (InputError, recording_error)):
        return EXIT_FAILED, str(exc)
    if isinstance(exc, OSError):
        return EXIT_FAILED, _os_message(exc)
    if isinstance(exc, ValueError):            # the library rejects the data
        return EXIT_FAILED, str(exc)
    return EXIT_FAILED, f"internal error: {type(exc).__name__}: {exc}"


if __name__ == "__main__":                    # pragma: no cover
    sys.exit(main())
