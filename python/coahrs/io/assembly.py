"""Assembly: a source's raw chunks become Recording chunks (units, time stamps and their repeats,
nominal rate, gaps).

A raw chunk is a dict in the file's units: ``n`` (samples), ``start`` (index of its first
sample), ``lines`` (1-based line of each sample in a text file, else None), ``gyr``, ``acc``
(n, 3), ``mag`` (n, 3) or None, ``reference`` (n, 4) or None, ``mask`` (n,) bool or None,
``time`` (n,) raw time values or None, ``extra`` (dict of (n,) arrays).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from typing import Iterator, List

import numpy as np

from .clock import Clock
from .columns import ACC_SCALE, GROUP_TITLE, GYR_SCALE, LOOKED_FOR, found
from .errors import RATE_OPTION, RecordingError, UnitWarning
from .recording import Recording, find_gaps
from .repeats import Repeats
from .unit_policy import settle_units

__all__ = ["RATE_STEPS", "MAX_IMU_STEP_S", "RATE_TOLERANCE", "Assembler", "concat"]

#: Without a rate from an option or from the file, the nominal rate is 1 / median of the first
#: this many time steps, so that :func:`coahrs.io.iter_recording` finds the same rate as
#: :func:`coahrs.io.read_recording` without reading the whole file first.
RATE_STEPS = 100_000
#: Time steps longer than this (s) are too slow for an IMU recording made for orientation (5 Hz:
#: the slowest loggers that carry a gyroscope sample at 10 Hz or more); where the time unit is only
#: assumed, the reader warns that the time column may be in ms or µs.
MAX_IMU_STEP_S = 0.2
#: A rate that the file states or an option gives contradicts the time stamps beyond this relative
#: difference of step × rate from 1 (clock drift and jitter stay far below 10 %).
RATE_TOLERANCE = 0.1


class Assembler:
    """Turns a source's raw chunks into Recordings: units, time stamps, nominal rate, gaps."""

    def __init__(self, src, opts, strict=True):
        self.src, self.opts, self.strict = src, opts, strict
        self.problems: List[RecordingError] = []     # what a strict Assembler would have raised
        self.unit_evidence: dict = {}
        L = src.layout
        self.gyr_unit, self.gyr_from = L.units.get("gyr", ("rad/s", "assumed"))
        self.acc_unit, self.acc_from = L.units.get("acc", ("m/s2", "assumed"))
        self.gyr_unit = self.gyr_unit or "rad/s"
        self.acc_unit = self.acc_unit or "m/s2"
        mag_declared = L.units.get("mag", (None, ""))
        mag_unit = mag_declared[0] or getattr(src, "mag_unit", None) or "unknown"
        self.mag_from = mag_declared[1] if mag_declared[0] else "file"
        self.units = {"gyr": "rad/s", "acc": "m/s2", "mag": mag_unit}
        self.rate = opts.get("rate_hz") or src.rate_hz
        self.rate_from = "option" if opts.get("rate_hz") else ("file" if src.rate_hz else "time stamps")
        self.clock = self.repeats = None
        if L.time is not None:
            col, kind, scale = L.time
            if kind in ("plain", "datetime"):
                self.repeats = Repeats(src.path, col, opts.get("repeated_times"))
            self.clock = Clock(src.path, col, kind, scale, rate_hz=self.rate, ordered=self.repeats is None)
        elif not self.rate:
            names = found(src.names) if hasattr(src, "names") else None
            raise RecordingError(src.path, "no time column (looked for " + LOOKED_FOR["time"]
                                 + (f"; found: {names}" if names else "") + ") and no sampling rate in the file",
                                 option=RATE_OPTION)

    def _convert(self, raw) -> dict:
        g = np.asarray(raw["gyr"], dtype=np.float64)
        a = np.asarray(raw["acc"], dtype=np.float64)
        if self.gyr_unit != "rad/s":
            g = g * GYR_SCALE[self.gyr_unit]
        if self.acc_unit != "m/s2":
            a = a * ACC_SCALE[self.acc_unit]
        part = dict(raw)
        part["gyr"] = np.ascontiguousarray(g)
        part["acc"] = np.ascontiguousarray(a)
        if raw.get("mag") is not None:
            part["mag"] = np.ascontiguousarray(raw["mag"], dtype=np.float64)
        part["t_s"] = self.clock(raw) if self.clock is not None else None
        return part

    def _record(self, part, t_before) -> Recording:
        t = part["t_s"]
        gaps = find_gaps(t, self.rate, t_before) if t is not None else []
        return Recording(gyr=part["gyr"], acc=part["acc"], mag=part["mag"], rate_hz=float(self.rate),
                         reference=part["reference"], reference_frame=self.src.reference_frame,
                         mask=part["mask"], name=self.src.name, extra=part["extra"], t_s=t,
                         units={k: v for k, v in self.units.items() if k != "mag" or part["mag"] is not None},
                         source=str(self.src.path), gaps=gaps, unit_evidence=self.unit_evidence,
                         format=self.src.format, rate_from=self.rate_from)

    def _parts(self, chunk_samples) -> Iterator[dict]:
        """The converted chunks, after the ``repeated_times`` policy (none of them empty)."""
        for raw in self.src.chunks(chunk_samples):
            if raw["n"] == 0:
                continue
            part = self._convert(raw)
            if self.repeats is not None:
                part = self.repeats(part)
            if part["n"]:
                yield part
        if self.repeats is not None:
            tail = self.repeats.finish()
            if tail is not None and tail["n"]:
                yield tail

    def iterate(self, chunk_samples, warn_prefix) -> Iterator[Recording]:
        buffer, nbuf = [], 0
        streaming = False
        t_before = None
        seen = 0
        for part in self._parts(chunk_samples):
            seen += part["n"]
            if not streaming:
                buffer.append(part)
                nbuf += part["n"]
                if nbuf <= RATE_STEPS:
                    continue
                streaming = True
                for rec in self._flush(buffer, warn_prefix, whole=False):
                    yield rec
                    t_before = rec.t_s[-1] if rec.t_s is not None else None
                buffer = []
                continue
            rec = self._record(part, t_before)
            t_before = rec.t_s[-1] if rec.t_s is not None else None
            yield rec
        if not streaming:
            if not seen:
                raise self.src.no_data()
            for rec in self._flush(buffer, warn_prefix, whole=True):
                yield rec

    def _flush(self, buffer, warn_prefix, whole) -> List[Recording]:
        if not self.rate:
            t = np.concatenate([p["t_s"] for p in buffer])[: RATE_STEPS + 1]
            if t.size < 2:
                raise RecordingError(self.src.path, "a single sample: cannot infer the sampling rate from the time "
                                                    "stamps", option=RATE_OPTION)
            step = float(np.median(np.diff(t)))
            col, kind, scale = self.src.layout.time
            if kind == "plain" and scale != 1.0:
                # From the stamps as written: Unix time in ns or ms (1.4e18 ns) loses the last digits
                # in float64 seconds, which put a 200 Hz EuRoC file at 199.995 Hz.
                raw = np.concatenate([np.asarray(p["time"]) for p in buffer])[: RATE_STEPS + 1]
                with np.errstate(over="ignore", invalid="ignore"):
                    exact = float(np.median(np.diff(raw))) * scale     # int64 stamps: exact steps
                if math.isfinite(exact) and exact > 0:
                    step = exact
            with np.errstate(over="ignore", divide="ignore"):
                self.rate = float(1.0 / step)
            if not (math.isfinite(self.rate) and self.rate > 0):
                raise RecordingError(self.src.path, f"cannot infer the sampling rate from the time stamps (median "
                                                    f"step {step:.3g} s)", option=RATE_OPTION)
        out, t_before = [], None
        for part in buffer:
            rec = self._record(part, t_before)
            t_before = rec.t_s[-1] if rec.t_s is not None else None
            out.append(rec)
        self._settle_units(out, stacklevel=4)
        if warn_prefix:
            self.check_time_unit(np.concatenate([r.t_s for r in out]) if out[0].t_s is not None else None, stacklevel=4)
        return out

    def _settle_units(self, out, stacklevel):
        """Checks the units in effect against the evidence of the first :data:`RATE_STEPS` samples
        (:func:`coahrs.io.unit_policy.settle_units`, whose policy it applies), infers the
        undeclared ones, rescales ``out`` where that changes a unit and sets every Recording's
        ``unit_evidence``.  A non-strict Assembler (:func:`coahrs.io.inspect_recording`) collects
        the errors in :attr:`problems` and reads on in the defaults, whose ``source`` stays
        "assumed".
        """
        cut = RATE_STEPS
        gyr = np.concatenate([r.gyr for r in out])[:cut] / GYR_SCALE[self.gyr_unit]
        acc = np.concatenate([r.acc for r in out])[:cut] / ACC_SCALE[self.acc_unit]
        mag = np.concatenate([r.mag for r in out])[:cut] if out[0].mag is not None else None
        t = np.concatenate([r.t_s for r in out])[:cut] if out[0].t_s is not None else None
        old = {"gyr": self.gyr_unit, "acc": self.acc_unit}
        declared = {"gyr": (self.gyr_unit, self.gyr_from), "acc": (self.acc_unit, self.acc_from),
                    "mag": (self.units["mag"], self.mag_from)}
        path = str(self.src.path)
        settled, evidence = settle_units(gyr, acc, self.rate, t, mag, declared, dict.fromkeys(declared, path),
                                         problems=None if self.strict else self.problems, stacklevel=stacklevel)
        (self.gyr_unit, self.gyr_from), (self.acc_unit, self.acc_from) = settled["gyr"], settled["acc"]
        for rec in out:
            if self.gyr_unit != old["gyr"]:
                rec.gyr = rec.gyr * (GYR_SCALE[self.gyr_unit] / GYR_SCALE[old["gyr"]])
            if self.acc_unit != old["acc"]:
                rec.acc = rec.acc * (ACC_SCALE[self.acc_unit] / ACC_SCALE[old["acc"]])
        self.unit_evidence = evidence
        for rec in out:
            rec.unit_evidence = evidence

    def check_time_unit(self, t_s, stacklevel=3):
        """UnitWarning where the time steps are implausible: too slow for an IMU under the time
        unit in effect (assumed, not declared), or contradicting a rate that the file states or the
        ``rate_hz`` option gives; its ``option`` is the likely fix.

        (The sensors' units are settled by the evidence of :mod:`coahrs.io.units` as the first
        samples are read.)
        """
        path = self.src.path
        if t_s is None or t_s.size < 2:
            return
        step = float(np.median(np.diff(t_s[: RATE_STEPS + 1])))
        if not (math.isfinite(step) and step > 0):
            return
        if self.src.layout.time_from == "assumed" and step > MAX_IMU_STEP_S:
            # The example unit is the one that makes the step one an IMU could have.
            unit = next((u for u, k in (("ms", 1e3), ("us", 1e6)) if step / k <= MAX_IMU_STEP_S), "ns")
            warnings.warn(UnitWarning(path, f"the median time step is {step:.3g} s ({1.0 / step:.3g} Hz), too slow "
                                            f"for an IMU (under {1.0 / MAX_IMU_STEP_S:g} Hz), if the time column "
                                            f"{self.clock.column!r} is in seconds",
                                      option=("time_unit", unit)), stacklevel=stacklevel)
        elif self.rate_from in ("option", "file") and self.rate and abs(step * self.rate - 1.0) > RATE_TOLERANCE:
            said = "the rate_hz option gives" if self.rate_from == "option" else "the file states"
            warnings.warn(UnitWarning(path, f"the time stamps step {step:.4g} s ({1.0 / step:.4g} Hz), but "
                                            f"{said} {self.rate:.4g} Hz; the time steps are taken from the time "
                                            f"stamps: check the time unit of column {self.clock.column!r} or the "
                                            f"rate", option=("rate_hz", f"{1.0 / step:.4g}")),
                          stacklevel=stacklevel)


def concat(parts: List[Recording]) -> Recording:
    """The consecutive chunks ``parts`` of one recording as one Recording (``gaps`` re-indexed)."""
    if len(parts) == 1:
        return parts[0]
    first = parts[0]

    def cat(key):
        vals = [getattr(p, key) for p in parts]
        return None if vals[0] is None else np.concatenate(vals)

    gaps, offset = [], 0
    for p in parts:
        gaps.extend((i + offset, dt) for i, dt in p.gaps)
        offset += len(p)
    extra = {k: np.concatenate([p.extra[k] for p in parts]) for k in first.extra}
    return replace(first, gyr=cat("gyr"), acc=cat("acc"), mag=cat("mag"), reference=cat("reference"),
                   mask=cat("mask"), t_s=cat("t_s"), extra=extra, gaps=gaps, units=dict(first.units),
                   unit_evidence=parts[-1].unit_evidence)
