"""Writing orientation files: :class:`OrientationWriter` (chunk by chunk) and
:func:`write_orientation`, in CSV, Parquet or HDF5, always atomically."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..files import AtomicPath, atomic_write, json_safe
from ..frames import FRAMES
from .orientation import ORIENTATION_COLUMNS, SIDECAR_FORMAT, euler_deg, file_sha256, sidecar_path

__all__ = ["BACKENDS", "WRITE_CHUNK", "OrientationWriter", "write_orientation"]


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


class CsvOut:
    """CSV through pyarrow's writer: shortest round-trip float text, ``nan`` for missing values."""

    def __init__(self, tmp, columns, frame, rate_hz):
        import pyarrow as pa
        import pyarrow.csv as pcsv

        self.pa = pa
        self.fh = open(tmp, "wb")
        # The header row first: frame and rate go to the sidecar (see coahrs.io.orientation).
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


class ParquetOut:
    """Parquet through pyarrow: float64 columns, frame and rate in the schema metadata ``coahrs``."""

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


class Hdf5Out:
    """HDF5 through h5py: one growing 1-D dataset per column, frame, rate and order as attributes."""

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


#: The backend of each format: ``cls(tmp, columns, frame, rate_hz)``, ``.append(cols)``, ``.close()``.
BACKENDS = {"csv": CsvOut, "parquet": ParquetOut, "hdf5": Hdf5Out}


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
        "auto" goes by the suffix (``.csv``, ``.parquet``, ``.h5``/``.hdf5``).  CSV: the header
        row as the first line, then the rows (full precision, ``nan`` for missing); frame, rate,
        columns, row count and SHA-256 in the sidecar ``PATH.json`` (see
        :mod:`coahrs.io.orientation`), put in place just before the CSV.  Parquet: float64
        columns, frame and rate in the schema metadata ``coahrs``.  HDF5: one 1-D dataset per column, attributes ``frame``,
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
        self._atomic = None
        self._tmp = None

    def __enter__(self) -> "OrientationWriter":
        if self._atomic is not None:
            raise RuntimeError("OrientationWriter is already open")
        atomic = AtomicPath(self.path)
        tmp = atomic.__enter__()
        try:
            self._out = BACKENDS[self.format](tmp, self.columns, self.frame, self.rate_hz)
        except BaseException as error:
            atomic.__exit__(type(error), error, error.__traceback__)
            raise
        self._atomic, self._tmp = atomic, tmp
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
        rpy = euler_deg(q)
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
        out, atomic, tmp = self._out, self._atomic, self._tmp
        self._out = self._atomic = self._tmp = None
        try:
            if exc_type is None:
                out.close()
                if self.format == "csv":
                    self._write_sidecar(tmp)
            else:
                try:
                    out.close()
                except Exception:       # the exception of the with block is the one to report
                    pass
        except BaseException as error:
            atomic.__exit__(type(error), error, error.__traceback__)
            raise
        atomic.__exit__(exc_type, exc, tb)
        return False

    def _write_sidecar(self, tmp) -> None:
        """The sidecar of the complete CSV ``tmp``, put in place before the CSV itself: a crash
        between the two renames leaves a sidecar whose ``sha256`` is not the CSV's, which
        :func:`coahrs.io.read_orientation` reports, never a pair that looks whole but is not."""
        doc = {"format": SIDECAR_FORMAT, "version": 1, "file": self.path.name, "frame": self.frame,
               "rate_hz": self.rate_hz, "columns": list(self.columns), "rows": self.samples,
               "sha256": file_sha256(tmp)}
        text = json.dumps(json_safe(doc), indent=2, allow_nan=False) + "\n"
        atomic_write(sidecar_path(self.path), lambda fh: fh.write(text.encode()))


#: Rows per :meth:`OrientationWriter.write` in :func:`write_orientation`.
WRITE_CHUNK = 100_000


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
        for i in range(0, n, WRITE_CHUNK):
            sl = slice(i, i + WRITE_CHUNK)
            w.write(q[sl], t_s=None if t_s is None else t_s[sl], errors={k: v[sl] for k, v in errors.items()})
