"""Xsens DOT (Movella DOT) CSV exports: a flavour of the Xsens reader (:mod:`coahrs.io.xsens`).

The DOT app and the DOT SDK write ``sep=,``, lines of device information (``DeviceTag:,bei``,
``FirmwareVersion:,1.6.0``, ``OutputRate:,60Hz``, ``FilterProfile:,General``, ``StartTime:,...``;
the Movella DOT app ``DOT Identifier:``, ``Tag name:``, ``Firmware version:``, ``Filter
profile:``), a copyright line, a blank line, then ``PacketCounter,SampleTimeFine,`` and the
measurement mode's columns: ``Quat_W..Z`` or ``Euler_X..Z``, ``FreeAcc_X..Z``, ``Acc_X..Z``,
``Gyr_X..Z``, ``Mag_X..Z``, ``dq_W..Z``, ``dv[1]..[3]``, ``Status``.  Units (Xsens DOT user
manual; the SDK's export): ``SampleTimeFine`` in µs (32-bit, wraps at 2³² µs, about 71.6 min),
``Acc`` m/s² (specific force), ``Gyr`` deg/s, ``Mag`` arbitrary units, the quaternion and Euler
angles (degrees, ZYX) sensor → ENU.  What differs from MT Manager exports: the time tick (µs,
not 100 µs) and the gyroscope unit (deg/s, not rad/s); :func:`coahrs.io.xsens.flavour` tells the
two apart, also where the header lines were removed.

Delta quantities.  In the DOT's "delta quantities" measurement modes (and custom modes with
them) the export has no ``Gyr``/``Acc`` columns but ``dq_W, dq_X, dq_Y, dq_Z``, the orientation
increment over one sample period (a unit quaternion, scalar first, sensor frame), and ``dv[1],
dv[2], dv[3]`` (``dv_1``... in some loggers), the velocity increment over it (m/s, specific
force integrated).  They are read as the gyroscope ω = 2·log(dq) / Δt (the rotation vector of
dq over Δt, rad/s) and the accelerometer a = dv / Δt (m/s²), Δt being the sample period: 1 /
the ``rate_hz`` option, else 1 / ``OutputRate:``, else the step of ``SampleTimeFine`` (µs) per
``PacketCounter`` step.  ω is exact where the angular velocity is constant over the interval,
a is the mean specific force over it (exact where the specific force is constant in the sensor
frame); both belong to the interval that ends at the sample's time stamp, which is coahrs'
convention for a rate sample too (zero-order hold).  ``Gyr``/``Acc`` columns, where the file
has them, are taken instead.
"""

from __future__ import annotations

import math
import re

import numpy as np

from ..quaternion import quat_to_rotvec
from .columns import name_key
from .errors import RATE_OPTION, RecordingError
from .preamble import split_fields
from .text import sniff_text, text_encoding
from .xsens import SUFFIXES, XsensSource, flavour, ticks_per_sample

__all__ = ["NAME", "SUFFIXES", "DELTA_KEYS", "DQ_NORM_TOLERANCE", "claims", "open_source", "DotSource"]

NAME = "xsens_dot"
#: The columns are the file's own: ``columns=`` may name them.
TAKES_COLUMNS = True

#: Name keys (:func:`coahrs.io.columns.name_key`) of the delta quantities: the orientation
#: increment ``dq_W..dq_Z`` and the velocity increment ``dv[1]..dv[3]`` (``dv_1``...).
DELTA_KEYS = {"gyr": ("dqw", "dqx", "dqy", "dqz"), "acc": ("dv1", "dv2", "dv3")}
#: ``|dq| - 1`` beyond this is no orientation increment (DOT writes dq to 6 or more decimals).
DQ_NORM_TOLERANCE = 1e-2


def claims(path) -> bool:
    """Whether a text file is an Xsens DOT export (see :func:`coahrs.io.xsens.flavour`)."""
    return flavour(path) == "dot"


def open_source(path, opts) -> "DotSource":
    """The source of an Xsens DOT export (see :mod:`coahrs.io.registry`)."""
    return DotSource(path, opts)


class DotSource(XsensSource):
    """An Xsens DOT export: SampleTimeFine in µs, Gyr in deg/s, the rate from ``OutputRate:``."""

    format = NAME
    stf_tick_s = 1e-6
    unit_defaults = {"gyr": ("deg/s", "Xsens DOT export"), "acc": ("m/s2", "Xsens DOT export"),
                     "mag": ("a.u.", "Xsens DOT export")}

    def __init__(self, path, opts):
        sn = sniff_text(path, text_encoding(path))
        names = [n.strip() for n in split_fields(sn.header, sn.sep)]
        by_key = {name_key(n): n for n in names}
        given = opts.get("columns") or {}
        #: ``{group: [columns]}`` of the delta quantities read in place of Gyr / Acc.
        self.delta = {}
        for group, rate_key in (("gyr", "gyrx"), ("acc", "accx")):
            if rate_key not in by_key and f"{group}_x" not in given and all(k in by_key for k in DELTA_KEYS[group]):
                self.delta[group] = [by_key[k] for k in DELTA_KEYS[group]]
        if "gyrx" not in by_key and "gyr_x" not in given and "gyr" not in self.delta:
            # the sensor fusion modes export orientation and free acceleration only; no column
            # option can help, unlike the generic "no gyroscope columns found"
            mode = next((f[1].strip() for f in (split_fields(c, sn.sep) for c in sn.comments)
                         if len(f) > 1 and name_key(f[0]) == "measurementmode"), None)
            raise RecordingError(path, "an Xsens DOT export without Gyr_X, Gyr_Y, Gyr_Z or dq_W..dq_Z"
                                 + (f" (measurement mode {mode!r})" if mode else "")
                                 + ": coahrs needs the angular velocity; record in a measurement mode that "
                                   "outputs it (rate quantities, delta quantities, or a custom mode with angular "
                                   "velocity)",
                                 line=sn.skip + 1)
        for group, option in (("gyr", "gyr_unit"), ("acc", "acc_unit")):
            if group in self.delta and opts.get(option) is not None:
                raise ValueError(f"{path}: {option}={opts[option]!r} does not apply: the file has no "
                                 f"{'Gyr' if group == 'gyr' else 'Acc'} columns, and its "
                                 f"{'dq' if group == 'gyr' else 'dv'} columns are read in "
                                 f"{'rad/s' if group == 'gyr' else 'm/s2'}")
        if self.delta:
            # the increments take the rates' roles; dq_W stays an extra column, read with them
            roles = {f"{g}_{a}": c for g in self.delta for a, c in zip("xyz", self.delta[g][-3:])}
            opts = dict(opts, columns={**roles, **given})
        super().__init__(path, opts)
        if self.delta:
            self.dt_s = self._sample_period(names)
            if "gyr" in self.delta:
                self.layout.units["gyr"] = ("rad/s", "Xsens DOT dq over the sample period")
                self.layout.extra.setdefault(self.delta["gyr"][0], self.delta["gyr"][0])
            if "acc" in self.delta:
                self.layout.units["acc"] = ("m/s2", "Xsens DOT dv over the sample period")

    def _sample_period(self, names) -> float:
        """Δt of the delta quantities (s): the rate option's, the header's, or the counters' step."""
        rate = self.opts.get("rate_hz") or self.meta.get("rate_hz")
        if rate:
            return 1.0 / float(rate)
        ticks = ticks_per_sample(names, self.sniff)
        if ticks is None or not ticks > 0:
            raise RecordingError(self.path, "delta quantities (dq, dv) need the sample period, and the file has "
                                            "no OutputRate line and no SampleTimeFine steps to tell it",
                                 option=RATE_OPTION)
        return ticks * self.stf_tick_s

    def chunks(self, chunk_samples):
        """The text reader's chunks, the delta quantities made rates (see the module)."""
        for raw in super().chunks(chunk_samples):
            if "gyr" in self.delta:
                w_col = self.delta["gyr"][0]
                dq = np.column_stack([raw["extra"].pop(w_col), raw["gyr"]])
                norm = np.linalg.norm(dq, axis=1)
                bad = np.isfinite(norm) & (np.abs(norm - 1.0) > DQ_NORM_TOLERANCE)
                if bad.any():
                    j = int(np.argmax(bad))
                    raise RecordingError(self.path, f"dq is no orientation increment: |dq| = {norm[j]:.6g}, not 1 "
                                                    f"(dq_W..dq_Z: {', '.join(f'{v:g}' for v in dq[j])})",
                                         line=int(raw["lines"][j]), column=w_col)
                raw["gyr"] = quat_to_rotvec(dq) / self.dt_s
            if "acc" in self.delta:
                raw["acc"] = raw["acc"] / self.dt_s
            yield raw

    def header_meta(self, comments, lines) -> dict:
        """``rate_hz`` from ``OutputRate:,60Hz`` (``Output rate:`` in newer apps); the earth frame
        is ENU, the only one DOT has."""
        meta = {}
        for c, line in zip(comments, lines):
            fields = [f.strip() for f in split_fields(c, self.sniff.sep)]
            if len(fields) < 2 or name_key(fields[0]) != "outputrate":
                continue
            m = re.fullmatch(r"([0-9]*\.?[0-9]+(?:[eE][-+]?\d+)?)\s*(?:hz)?", fields[1], re.I)
            rate = float(m.group(1)) if m else math.nan
            if not (math.isfinite(rate) and rate > 0):
                raise RecordingError(self.path, f"the output rate in the header is not a positive number: "
                                                f"{fields[1]!r}", line=line)
            meta["rate_hz"] = rate
        return meta
