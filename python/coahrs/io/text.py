"""Generic CSV/TSV/whitespace text: one header line (after optional comment and hint lines, with
optional unit rows under it: :mod:`coahrs.io.preamble`), columns found by their names
(:mod:`coahrs.io.columns`).

The helpers for reading text by line numbers (:func:`open_text`, :func:`count_fields`,
:class:`LineCursor`) serve the Xsens flavour and the orientation reader too.
"""

from __future__ import annotations

import math

import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, List, Tuple

import numpy as np

from ..frames import quat_from_euler
from .columns import detect
from .errors import RecordingError
from .preamble import find_header, split_fields
from .recording import DEFAULT_CHUNK
from .timestamps import TimeOfDay, looks_like_datetime, to_seconds

__all__ = ["NAME", "SUFFIXES", "open_source", "Sniff", "open_text", "text_encoding", "sniff_text",
           "count_fields", "LineCursor", "TextSource"]

NAME = "csv"
#: The columns are the file's own: ``columns=`` may name them.
TAKES_COLUMNS = True
SUFFIXES = (".csv", ".tsv", ".txt", ".dat")


def open_source(path, opts) -> "TextSource":
    """The source of a generic text file (see :mod:`coahrs.io.registry`)."""
    return TextSource(path, opts)


@dataclass
class Sniff:
    """What the start of a text file says about its layout."""

    skip: int                  # lines before the column header
    comments: List[str]        # the comment lines among them
    comment_lines: List[int]   # their 1-based line numbers
    header: str                # the column header line (a "#" header without its "#")
    sep: str                   # delimiter for pandas
    decimal: str
    data_lines: List[str]      # a few data lines after the header
    unit_rows: List[str] = field(default_factory=list)   # unit/format rows under the header
    hashed: bool = False       # the header is a "#" comment line (EuRoC)
    headerless: bool = False   # no column names: ``header`` is the first data row


_COMMA_NUMBER = re.compile(r"^[-+]?\d*,\d+([eE][-+]?\d+)?$")
_POINT_NUMBER = re.compile(r"^[-+]?\d*\.\d+([eE][-+]?\d+)?$")


def open_text(path, encoding="utf-8-sig"):
    return open(path, "r", encoding=encoding, errors="replace", newline=None)


def text_encoding(path) -> str:
    """UTF-8 (with or without BOM) where the start of the file decodes as such, else Latin-1."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(1 << 18)
    except OSError as exc:
        raise RecordingError(path, f"cannot read the file ({exc.strerror or exc})") from None
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:          # not just a character cut at the end of the block
            return "latin-1"
    return "utf-8-sig"


def sniff_text(path, encoding) -> Sniff:
    try:
        size = os.path.getsize(path)
        with open_text(path, encoding) as fh:
            head = fh.read(1 << 18)
    except OSError as exc:
        raise RecordingError(path, f"cannot read the file ({exc.strerror or exc})") from None
    if size == 0 or not head.strip():
        raise RecordingError(path, "empty file")
    lines = head.split("\n")          # as readline() and pandas split (newlines are translated)
    pre = find_header(lines)
    if pre is None:
        if len(head) < (1 << 18):
            raise RecordingError(path, "empty file (no column header, only comment lines)")
        raise RecordingError(path, "no column header in the first 256 KiB")
    skip, header = pre.header_index, pre.header
    first = skip + 1 + len(pre.unit_rows)
    data = [ln for ln in lines[first: first + 5] if ln.strip()]
    if pre.sep is not None:                 # declared by a "sep=" line: Excel's and the exporter's
        sep = pre.sep
    elif "\t" in header:
        sep = "\t"
    elif ";" in header:
        sep = ";"
    elif "," in header:
        sep = ","
    else:
        sep = r"\s+"
    comments, comment_lines = pre.comments, pre.comment_lines
    decimal = "."
    if pre.headerless:
        data = [ln for ln in lines[skip: skip + 5] if ln.strip()]
    if sep != "," and data:
        # a decimal comma where the numbers of the first row have one and none has a point (a date
        # "27.07.2016" or a time "16:29:38.0025" is no number with a point)
        fields = [f.strip() for f in split_fields(data[0], sep)]
        if any(_COMMA_NUMBER.match(f) for f in fields) and not any(_POINT_NUMBER.match(f) for f in fields):
            decimal = ","
    return Sniff(skip=skip, comments=comments, comment_lines=comment_lines, header=header, sep=sep,
                 decimal=decimal, data_lines=data, unit_rows=pre.unit_rows, hashed=pre.hashed,
                 headerless=pre.headerless)


def headerless_names(width: int) -> List[str]:
    """The names coahrs gives the columns of a file without column names: ``column 0``, ..."""
    return [f"column {i}" for i in range(width)]


def count_fields(line: str, sep: str) -> int:
    return len(split_fields(line, sep)) if sep == r"\s+" else line.count(sep) + 1


def _last_line(path) -> Tuple[bytes, int]:
    """The last non-blank line of a file (bytes) and the byte offset where it starts."""
    with open(path, "rb") as fh:
        fh.seek(0, os.SEEK_END)
        pos = fh.tell()
        block = b""
        while pos > 0:
            step = min(1 << 16, pos)
            pos -= step
            fh.seek(pos)
            block = fh.read(step) + block
            if b"\n" in block.rstrip():
                break
    stripped = block.rstrip()
    cut = stripped.rfind(b"\n")
    # the line as written: a trailing tab is a (trailing) empty field, not white space to strip
    return block[cut + 1:].split(b"\n", 1)[0].rstrip(b"\r"), pos + cut + 1


def _line_number(path, offset) -> int:
    """1-based number of the line starting at byte ``offset``."""
    newlines, read = 0, 0
    with open(path, "rb") as fh:
        while read < offset:
            buf = fh.read(min(1 << 22, offset - read))
            if not buf:
                break
            newlines += buf.count(b"\n")
            read += len(buf)
    return newlines + 1


class LineCursor:
    """The lines of a text file by their 1-based number, read forward (numbers must not decrease)."""

    def __init__(self, path, encoding):
        self.path, self.encoding = path, encoding
        self.fh, self.number, self.text = None, 0, ""

    def line(self, number) -> str:
        if self.fh is None:
            self.fh = open_text(self.path, self.encoding)
        while self.number < number:
            self.text = self.fh.readline()
            self.number += 1
            if not self.text:
                break
        return self.text

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.fh is not None:
            self.fh.close()
        return False


class TextSource:
    """A generic CSV/TSV/whitespace text file, read with pandas in chunks.

    A flavour of text (:class:`coahrs.io.xsens.XsensSource`) changes the class attributes and
    :meth:`header_meta`.
    """

    format = NAME
    #: Whether the detection looks for Xsens counters (``PacketCounter``, ``SampleTimeFine``)
    #: and ``Roll``/``Pitch``/``Yaw`` columns.
    xsens = False
    #: ``{group: (unit, where it comes from)}`` for columns whose name has no unit; None: rad/s, m/s².
    unit_defaults = None
    #: Seconds per tick of an Xsens ``SampleTimeFine`` column.
    stf_tick_s = 1e-4

    def __init__(self, path, opts):
        import pandas as pd

        self.path = path
        self.opts = opts
        self.encoding = text_encoding(path)
        sn = sniff_text(path, self.encoding)
        self.sniff = sn
        #: What sets the number of fields of a row, for messages.
        self.row_word = "first row" if sn.headerless else "header"
        #: The line of the column names (for a file without: the line before the first row).
        self.header_line = sn.skip + (0 if sn.headerless else 1)
        #: The line of the first data row (after the unit rows).
        self.first_line = self.header_line + 1 + len(sn.unit_rows)
        self.read_kw = dict(sep=sn.sep, decimal=sn.decimal, header=0, index_col=False,
                            skip_blank_lines=False)
        if sn.headerless:
            if not opts.get("columns"):
                raise RecordingError(path, "no column names (the line holds numbers only); give the columns by "
                                           "their position, counted from 0", line=self.first_line,
                                     option=("columns", "gyr_x=0"))
            self.read_kw.update(header=None, names=headerless_names(count_fields(sn.header, sn.sep)))
        if sn.unit_rows:
            self.read_kw["skiprows"] = list(range(1, 1 + len(sn.unit_rows)))
        try:
            with open_text(path, self.encoding) as fh:
                for _ in range(sn.skip):
                    fh.readline()
                with warnings.catch_warnings():       # rows longer than the header: see chunks()
                    warnings.simplefilter("ignore", pd.errors.ParserWarning)
                    sample = pd.read_csv(fh, nrows=1000, **self.read_kw)
        except (pd.errors.ParserError, ValueError) as exc:
            raise self._parser_error(exc) from None
        except pd.errors.EmptyDataError:
            raise RecordingError(path, "empty file") from None
        if sn.hashed:        # "#timestamp [ns]": the "#" marks the header, it is no part of the name
            sample = sample.rename(columns={sample.columns[0]: str(sample.columns[0]).lstrip().lstrip("#").strip()})
        names = [str(c) for c in sample.columns]
        self.names = names
        numeric = {str(c) for c in sample.columns if sample[c].dtype.kind in "fiub"}
        empty = {str(c) for c in sample.columns if len(sample) and sample[c].isna().all()}
        datetimes = set()
        for c in sample.columns:
            if str(c) not in numeric and str(c) not in empty:
                filled = sample[c].dropna()
                if len(filled) and looks_like_datetime(filled.iloc[0]):
                    datetimes.add(str(c))
        self.meta = self.header_meta(sn.comments, sn.comment_lines)
        self.layout = detect(path, names, opts, xsens=self.xsens, numeric=numeric, empty=empty,
                             defaults=self.unit_defaults, row_units=self._row_units(names),
                             datetimes=datetimes, stf_tick_s=self.stf_tick_s)
        self.rate_hz = self.meta.get("rate_hz")
        self.reference_frame = self.meta.get("frame", "ENU")
        self.name = Path(path).stem
        L = self.layout
        self.width = self._width(names, empty)
        if self.width < len(names):        # the phantom last column is no extra column
            L.extra.pop(names[-1], None)
        used = (set(L.roles.values()) | set(L.extra.values()) | set(L.euler or ())
                | ({L.time[0]} if L.time else set()) | ({L.date} if L.date else set()))
        # Fields a row needs: pandas fills the fields missing from a short row with NaN, as if empty.
        self.need = max((i + 1 for i, n in enumerate(names) if n in used), default=0)
        self._check_last_line()

    # -- header and errors ------------------------------------------------------------------
    def _row_units(self, names) -> dict:
        """``{column: unit text}`` from the unit rows under the header (not their ``CAL``/``RAW``)."""
        units = {}
        for row in self.sniff.unit_rows:
            for name, text in zip(names, split_fields(row, self.sniff.sep)):
                text = text.strip()
                if text and text.lower() not in ("cal", "raw", "uncal"):
                    units.setdefault(name, text)
        return units

    def _width(self, names, empty) -> int:
        """Fields a full row has: the header's, or one fewer where every row of the start of the
        file is one short, so that the header's last column is empty and plays no role: an
        exporter that drops a trailing empty cell, as some loggers do, rather than truncated rows."""
        sep = self.sniff.sep
        want = count_fields(self.sniff.header, sep)
        rows = self.sniff.data_lines
        L = self.layout
        roles = set(L.roles.values()) | set(L.euler or ()) | ({L.time[0]} if L.time else set()) | {L.date}
        if (rows and names and names[-1] in empty and names[-1] not in roles
                and all(count_fields(r.rstrip("\r"), sep) == want - 1 for r in rows)):
            return want - 1
        return want

    def header_meta(self, comments, lines) -> dict:
        """``rate_hz`` and ``frame`` from the comment lines before the column header (none here)."""
        return {}

    def _parser_error(self, exc) -> RecordingError:
        msg = str(exc).strip()
        m = re.search(r"Expected (\d+) fields in line (\d+), saw (\d+)", msg)
        if m:
            return RecordingError(self.path, f"too many fields ({m.group(3)}; the {self.row_word} has "
                                             f"{m.group(1)})",
                                  line=self.sniff.skip + int(m.group(2)))
        m = re.search(r"line (\d+)", msg)
        line = self.sniff.skip + int(m.group(1)) if m else None
        m = re.search(r"starting at row (\d+)", msg)           # an unclosed quote: rows count from 0
        if m and line is None:
            line = self.sniff.skip + int(m.group(1)) + 1
        return RecordingError(self.path, f"cannot parse the file: {msg.splitlines()[-1] if msg else exc!r}",
                              line=line)

    def _check_short_rows(self, df, lines, cursor):
        """RecordingError for a row with fewer fields than the columns in use (pandas fills them with
        NaN): only the rows whose last column in use is empty are looked at again in the file."""
        cand = df[self.names[self.need - 1]].isna().to_numpy()
        for line_no in lines[cand]:
            self._check_fields(cursor.line(int(line_no)), int(line_no), long=False)

    def _check_fields(self, text, line_no, long=True):
        """RecordingError for a line with fewer fields than the columns in use or (``long``) with more
        fields than the header, beyond empty ones (a trailing delimiter)."""
        sep = self.sniff.sep
        text = text.rstrip("\r\n")
        got = count_fields(text, sep)
        want = count_fields(self.sniff.header, sep)
        if got < self.need and text:
            raise RecordingError(self.path, f"too few fields ({got}; the {self.row_word} has {want})", line=line_no)
        if long and got > want and (sep == r"\s+" or count_fields(text.rstrip(sep + " "), sep) > want):
            if sep != r"\s+":                      # count again, minding quotes
                fields = split_fields(text, sep)
                got = len(fields)
                if not any(f.strip() for f in fields[want:]):
                    return
            raise RecordingError(self.path, f"too many fields ({got}; the {self.row_word} has {want})", line=line_no)

    def _lost_fields(self, reader) -> Iterator[tuple]:
        """``(chunk, lost)`` for the chunks of a pandas reader; ``lost``: pandas warned that it dropped
        fields beyond the header's, which ``index_col=False`` does, silently but for a ParserWarning,
        in every row once a row is longer than the header (made for a trailing delimiter)."""
        import pandas as pd

        it = iter(reader)
        while True:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                df = next(it, None)
            lost = False
            for w in caught:
                if issubclass(w.category, pd.errors.ParserWarning) and "index_col=False" in str(w.message):
                    lost = True
                else:
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
            if df is None:
                return
            yield df, lost

    def _check_last_line(self):
        last, offset = _last_line(self.path)
        want = self.width
        got = count_fields(last.decode(self.encoding, errors="replace").strip("\r\ufeff"), self.sniff.sep)
        if got < want:
            line_no = _line_number(self.path, offset)
            if line_no > self.header_line:
                raise RecordingError(self.path, f"truncated last line ({got} of {want} fields)", line=line_no)

    # -- data -------------------------------------------------------------------------------
    def _cell(self, line_no: int, col: str) -> str:
        """The text of one cell, read again from the file (for an error message only)."""
        with LineCursor(self.path, self.encoding) as cursor:
            text = cursor.line(line_no).rstrip("\r\n")
        fields = split_fields(text, self.sniff.sep)
        i = self.names.index(col)
        return fields[i].strip() if i < len(fields) else ""

    def _num(self, series, col, lines, *, allow_bool=False) -> np.ndarray:
        """A column of a chunk as float64; RecordingError at the first cell that is not a number.

        pandas reads TRUE/False/... as booleans: a column of them alone in its chunk becomes a bool
        column, among numbers an object column holding bools. Both are 0/1 only where a flag
        belongs (the mask, extra columns); elsewhere they are "not a number", as the same cell is
        when pandas keeps it as text, so that a file reads alike whole and in chunks."""
        import pandas as pd

        if series.dtype.kind in "fiu" or (series.dtype.kind == "b" and allow_bool):
            return series.to_numpy(dtype=np.float64)
        if series.dtype.kind == "b":
            vals, bad = series, np.ones(len(series), dtype=bool)
        else:
            try:
                vals = pd.to_numeric(series, errors="coerce")
            except OverflowError:
                # an integer of hundreds of digits: pandas cannot make it a float, Python makes it
                # ±inf, as it does "1e999"
                vals = pd.Series([_to_float(v) for v in series], index=series.index, dtype=np.float64)
            bad = vals.isna().to_numpy() & series.notna().to_numpy()
            if not allow_bool and series.dtype == object:
                bad |= np.fromiter((isinstance(v, (bool, np.bool_)) for v in series), dtype=bool, count=len(series))
        if bad.any():
            j = int(np.argmax(bad))
            value = series.iloc[j]
            text = self._cell(int(lines[j]), col) if isinstance(value, (bool, np.bool_)) else str(value).strip()
            raise RecordingError(self.path, f"not a number: {text!r}", line=int(lines[j]), column=col)
        return vals.to_numpy(dtype=np.float64)

    def chunks(self, chunk_samples) -> Iterator[dict]:
        import pandas as pd

        L = self.layout
        cursor = LineCursor(self.path, self.encoding)
        days = TimeOfDay()
        with open_text(self.path, self.encoding) as fh, cursor:
            for _ in range(self.sniff.skip):
                fh.readline()
            try:
                reader = pd.read_csv(fh, chunksize=chunk_samples or DEFAULT_CHUNK, **self.read_kw)
                start = 0
                for df, lost in self._lost_fields(reader):
                    if self.sniff.hashed:
                        df.columns = self.names
                    if lost and len(df):              # every line again: too long, or too short
                        for line_no in range(self.first_line + int(df.index[0]),
                                             self.first_line + 1 + int(df.index[-1])):
                            self._check_fields(cursor.line(line_no), line_no)
                    blank = df.isna().all(axis=1).to_numpy()
                    if blank.any():
                        df = df[~blank]
                    if len(df) == 0:
                        continue
                    lines = self.first_line + df.index.to_numpy()
                    if self.need and not lost:
                        self._check_short_rows(df, lines, cursor)
                    raw = {"n": len(df), "lines": lines, "start": start}
                    start += len(df)

                    def get(col, df=df, lines=lines, allow_bool=False):
                        return self._num(df[col], col, lines, allow_bool=allow_bool)

                    def group(cols):
                        return np.column_stack([get(L.roles[c]) for c in cols])

                    raw["gyr"] = group(("gyr_x", "gyr_y", "gyr_z"))
                    raw["acc"] = group(("acc_x", "acc_y", "acc_z"))
                    raw["mag"] = group(("mag_x", "mag_y", "mag_z")) if "mag_x" in L.roles else None
                    if "quat_w" in L.roles:
                        raw["reference"] = group(("quat_w", "quat_x", "quat_y", "quat_z"))
                    elif L.euler is not None:
                        raw["reference"] = _quat_from_euler_deg(np.column_stack([get(c) for c in L.euler]))
                    else:
                        raw["reference"] = None
                    if "mask" in L.roles:
                        m = get(L.roles["mask"], allow_bool=True)
                        raw["mask"] = np.nan_to_num(m, nan=0.0) != 0
                    else:
                        raw["mask"] = None
                    if L.time and L.time[1] == "datetime":
                        raw["time"] = to_seconds(self.path, df[L.time[0]], df[L.date] if L.date else None,
                                                 lines=lines, column=L.time[0], date_column=L.date, days=days)
                    elif L.time and df[L.time[0]].dtype.kind == "i":
                        raw["time"] = df[L.time[0]].to_numpy(dtype=np.int64)   # exact, for the rate
                    else:
                        raw["time"] = get(L.time[0]) if L.time else None
                    raw["extra"] = {k: get(c, allow_bool=True) for k, c in L.extra.items()}
                    yield raw
            except (pd.errors.ParserError, UnicodeDecodeError) as exc:
                raise self._parser_error(exc) from None
            except ValueError as exc:
                if isinstance(exc, RecordingError):
                    raise
                raise self._parser_error(exc) from None

    def no_data(self) -> RecordingError:
        return RecordingError(self.path, f"no data rows after the column header (line {self.header_line})")


def _to_float(value) -> float:
    """``float(value)``, NaN where it is not a number, ±inf for an integer beyond the float range."""
    try:
        return float(value)
    except OverflowError:                 # an int of hundreds of digits (pandas parses some as int)
        return math.inf if value > 0 else -math.inf
    except (TypeError, ValueError):
        return math.nan


def _quat_from_euler_deg(rpy: np.ndarray) -> np.ndarray:
    q = np.full((rpy.shape[0], 4), np.nan)
    ok = np.all(np.isfinite(rpy), axis=1)
    if ok.any():
        q[ok] = np.atleast_2d(quat_from_euler(rpy[ok], degrees=True))
    return q
