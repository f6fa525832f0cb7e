"""The layout of orientation files, shared by their writer and their reader.

Columns :data:`ORIENTATION_COLUMNS`, then any error columns.  Parquet and HDF5 files keep the
frame and the rate in their own metadata.  A CSV file is a plain table whose first line is the
header row (so that ``pandas.read_csv``, R's ``read.csv``, MATLAB's ``readtable`` and
spreadsheets read it as is); its metadata are in the **sidecar** ``NAME.csv.json`` next to it
(:func:`sidecar_path`), a JSON object::

    {"format": "coahrs orientation", "version": 1, "file": "out.csv",
     "frame": "ENU", "rate_hz": 100.0,            (null where the writer had no rate)
     "columns": ["time_s", "q_w", ...], "rows": 6000,
     "sha256": "..."}                             (of the CSV file: the pair belongs together)
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from ..frames import euler_from_quat

__all__ = ["ORIENTATION_COLUMNS", "SIDECAR_SUFFIX", "SIDECAR_FORMAT", "sidecar_path", "file_sha256",
           "euler_deg"]

#: Columns of an orientation file, in order (error columns follow).
ORIENTATION_COLUMNS = ("time_s", "q_w", "q_x", "q_y", "q_z", "roll_deg", "pitch_deg", "yaw_deg")

#: Added to the name of a CSV orientation file for its sidecar: ``out.csv`` → ``out.csv.json``.
SIDECAR_SUFFIX = ".json"

#: The ``format`` field of a sidecar.
SIDECAR_FORMAT = "coahrs orientation"


def sidecar_path(path) -> Path:
    """The sidecar of the CSV orientation file ``path``: ``path`` + ``".json"``."""
    return Path(str(path) + SIDECAR_SUFFIX)


def file_sha256(path) -> str:
    """The SHA-256 of a file's bytes, hex."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def euler_deg(quat: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (degrees, ZYX) of each row; NaN where the quaternion is not finite or zero."""
    out = np.full((quat.shape[0], 3), np.nan)
    with np.errstate(invalid="ignore"):
        ok = np.all(np.isfinite(quat), axis=1) & (np.linalg.norm(quat, axis=1) > 1e-12)
    if ok.any():
        out[ok] = np.atleast_2d(euler_from_quat(quat[ok]))
    return out
