"""Writing recordings losslessly: :func:`write_recording` (``.npz``, ``.parquet``) and
:func:`write_npz`, read back by :func:`coahrs.io.read_recording`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Dict

import numpy as np

from ..files import AtomicPath
from ..frames import FRAMES
from .recording import Recording

__all__ = ["write_recording", "write_npz"]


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
