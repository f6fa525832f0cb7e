"""Errors and warnings of the readers, and the phrasing of their messages.

Every problem with a file is a :class:`RecordingError` whose message starts with the place
(``path:line:column:``); data that contradict the declared or assumed unit give a
:class:`UnitWarning`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RecordingError", "UnitWarning", "one_line", "short", "HDF5_ERRORS"]

# What h5py raises for a damaged file once it is open (KeyError: an object header that does not
# decode; OSError: a chunk that does not decompress; RuntimeError, ValueError: other damage).
HDF5_ERRORS = (KeyError, OSError, RuntimeError, ValueError, TypeError)


class RecordingError(ValueError):
    """A file that cannot be read as a recording (or orientation file).

    The message starts with the place of the problem: ``"{path}:{line}:{column}: {problem}"``,
    where ``line`` (1-based, as in a text editor, header lines counted) and ``column`` (the
    column's name) appear only where known, e.g. ``data.csv:17:gyr_y: not a number: 'abc'``.

    Parameters
    ----------
    path : str or os.PathLike
        The file (or, with ``problem`` left out, the whole message).
    problem : str, optional
        What is wrong.
    line : int, optional
        1-based line number.
    column : str, optional
        Column name.
    """

    def __init__(self, path, problem=None, *, line=None, column=None):
        if problem is None:
            self.path, self.problem = None, str(path)
            super().__init__(str(path))
        else:
            self.path, self.problem = str(path), problem
            loc = self.path
            if line is not None:
                loc += f":{line}"
            if column is not None:
                loc += f":{column}"
            super().__init__(f"{loc}: {problem}")
        self.line, self.column = line, column

    def __reduce__(self):
        if self.path is None:
            return (type(self), (self.problem,))
        return (_rebuild_error, (type(self), self.path, self.problem, self.line, self.column))


def _rebuild_error(cls, path, problem, line, column):
    return cls(path, problem, line=line, column=column)


class UnitWarning(UserWarning):
    """The data look like another unit than the declared or assumed one."""


def one_line(exc) -> str:
    """The message of a library's exception on one line (a KeyError's without its repr quotes)."""
    text = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
    return " ".join(text.split()) or type(exc).__name__


def short(value) -> str:
    """``repr(value)`` cut to 60 characters, for quoting a bad value from a file."""
    text = repr(value.tolist() if isinstance(value, (np.ndarray, np.generic)) else value)
    return text if len(text) <= 60 else text[:57] + "..."
