"""Writing files safely: atomic replacement and strict JSON.

The lowest layer of the package (it imports nothing of coahrs): every module that writes a file
(recordings, orientations, figures, reports, calibrations, parameter files, batch sidecars) writes
it through :class:`AtomicPath` or :func:`atomic_write`, so that a reader never sees a half-written
file and a failed write leaves nothing behind; every JSON document goes through :func:`json_safe`.
"""

from __future__ import annotations

import math
import os
import secrets
from pathlib import Path

import numpy as np

__all__ = ["json_safe", "temp_path", "AtomicPath", "atomic_write", "same_file"]


def json_safe(obj):
    """A value ready for strict JSON (``allow_nan=False``).

    NaN and infinities become ``None`` (null), NumPy scalars and arrays Python numbers and lists,
    tuples lists, mapping keys strings; anything else is returned unchanged.
    """
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, np.generic):
        return json_safe(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj


def temp_path(path) -> Path:
    """Create an empty temporary file next to ``path`` (same folder, so that a rename onto ``path``
    is atomic; permissions as for a normal new file) and return its path.

    Raises
    ------
    FileNotFoundError
        If the folder of ``path`` does not exist.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise FileNotFoundError(f"{path}: folder {folder} does not exist")
    for _ in range(100):
        tmp = folder / f".{path.name}.{secrets.token_hex(4)}.tmp"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return tmp
    raise FileExistsError(f"{path}: cannot create a temporary file in {folder}")


class AtomicPath:
    """``with AtomicPath(path) as tmp:`` write the file ``tmp``; on success it is renamed onto
    ``path`` (``os.replace``: atomic on POSIX and Windows), on an exception it is removed."""

    def __init__(self, path):
        self.path = Path(path)
        self.tmp = None

    def __enter__(self) -> Path:
        self.tmp = temp_path(self.path)
        return self.tmp

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            os.replace(self.tmp, self.path)
        else:
            try:
                os.unlink(self.tmp)
            except FileNotFoundError:
                pass
        return False


def atomic_write(path, write) -> Path:
    """Call ``write(binary_file)`` on a temporary file next to ``path``, then rename it onto
    ``path``; nothing is left behind on error. Returns ``Path(path)``."""
    path = Path(path)
    with AtomicPath(path) as tmp:
        with open(tmp, "wb") as fh:
            write(fh)
    return path


def same_file(a, b) -> bool:
    """Whether the paths ``a`` and ``b`` name the same file (after resolving links); False where
    either cannot be resolved. Writing an output over its own input is refused with this."""
    try:
        return Path(a).resolve() == Path(b).resolve()
    except OSError:
        return False
