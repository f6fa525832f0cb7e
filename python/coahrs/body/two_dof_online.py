"""A 2-DoF joint's axes on the fly, for a chain run causally: :class:`ChainAxesObserver`.

A hinge's axes are estimated inside the C chain from the two gyroscopes (``estimate_axes``,
``core/src/hinge_axes.c``: the constraint squared is a quadratic form of 91 numbers). A 2-DoF
joint's are not: their fit (Laidig, Weygers, Seel 2022; :func:`coahrs.body.two_dof_axes_laidig2022`)
needs the two sensors' orientations over tens of seconds and a heading offset, which no fixed-size
form summarises. So the C chain's 2-DoF joints with ``estimate_axes`` measure nothing until the
caller sets their axes (``coahrs_chain_set_joint_axes``), and this module is that caller, in
Python: it keeps the last :data:`FIT_WINDOW_S` of the two sensors' rates and own orientations
(decimated to :data:`FIT_RATE_HZ`), fits the axes at 2, 4, 8, 16 s of data... until the movement
has determined them, then every :data:`FIT_PERIOD_S` from the last fit, and hands the chain the
latest fit without :attr:`TwoDofAxes.problems` (in 6D the first one's heading offset as the
joint's δ too).

Everything is decided from the samples so far and from the time steps, accumulated one sample at a
time, so a recording processed in one call, in chunks or one step at a time gives the same result
bit for bit, and :attr:`ChainAxesObserver.state` (the chain's bytes and each fit's buffer) resumes
bit for bit. On a microcontroller the same split holds: the chain runs per sample, the fit (about a
second of a desktop core for a 30-s window) runs elsewhere or seldom, and sets the axes when done.
"""

from __future__ import annotations

import math
from typing import List

import numpy as np

from ..joint_heading import (ChainEstimate, ChainObserver, apply_heading, axes_set_by_caller, chain_inputs,
                             estimate_chain)
from .alignment import CalibrationError
from .two_dof_axes import two_dof_axes_laidig2022

__all__ = ["ChainAxesObserver", "estimate_chain_fitting_axes", "FIT_WINDOW_S", "FIT_RATE_HZ",
           "FIT_MIN_S", "FIT_PERIOD_S", "DELTA_SIGMA_DEG"]

#: The fit's window (s): the heading offset between two 6D orientations is taken as constant over
#: it, which holds for tens of seconds (the batch fit's windows, joint_constraints.AXES_WINDOW_S).
FIT_WINDOW_S = 30.0
#: The window's samples are kept at this rate (Hz): the fit's cost grows with the samples, its
#: accuracy does not at rates well above the movement's (simulated elbow, 30 s: the axes within
#: 0.1-1.7° at 25 Hz, as at 100 Hz).
FIT_RATE_HZ = 25.0
#: The first fit once this much data is in (s), and until one the movement determined is had (a fit
#: whose movement left the axes undetermined is refused by its own quality figures) the next ones
#: at twice the data each time, then every FIT_WINDOW_S: the simulated elbow's axes were within
#: 0.8-2.1° after 2 s (one of three seeds refused there, accepted at 4 s), so the joint's heading
#: is acquired 4-6 s into the recording; a movement that never determines them costs a search
#: every 30 s, not every 2 s.
FIT_MIN_S = 2.0
#: Then a fit every so often (s), each from the last one (about 0.1 s of a desktop core for a full
#: window; the first, which searches a grid of starting points, about 1 s).
FIT_PERIOD_S = 10.0


#: The first fit's heading offset, taken as the joint's δ, is the mean over its window (a few
#: seconds) while δ drifts with the gyroscopes' unobserved vertical bias: this standard deviation
#: (deg) lets the constraint correct it within a second.
DELTA_SIGMA_DEG = 5.0


class _Fit:
    """The window and the fit in use of one 2-DoF joint (child sensor ``child`` of ``parent``)."""

    def __init__(self, parent: int, child: int):
        self.parent, self.child = parent, child
        size = int(math.ceil(FIT_WINDOW_S * FIT_RATE_HZ))
        self.rows = np.zeros((size, 14))   # gyr_p (3), gyr_c (3), q_p (4), q_c (4), oldest first
        self.count = 0                     # rows in use
        self.since_kept = 0.0              # s since the last row kept (a row every 1/FIT_RATE_HZ)
        self.elapsed = 0.0                 # s of data since the start
        self.since_fit = 0.0               # s since the last fit
        self.refused = 0                   # fits refused before the first one had
        self.spread_deg = math.inf         # the fit in use: its larger axis standard deviation
        self.last = None                   # the fit in use, the latest without problems, and the next
                                           # one's start: (j1, j2, heading offset deg, axis angle deg)

    def step(self, dt: float) -> tuple:
        """One sample's time step: (keep this sample, fit after it)."""
        self.since_kept += dt
        self.since_fit += dt
        self.elapsed += dt
        keep = self.since_kept >= 1.0 / FIT_RATE_HZ
        if keep:
            self.since_kept = 0.0
        # until a fit is had, at 2, 4, 8, 16 s of data..., then every FIT_WINDOW_S
        period = (FIT_PERIOD_S if self.last is not None
                  else min(FIT_MIN_S * 2.0 ** max(self.refused - 1, 0), FIT_WINDOW_S))
        return keep, self.since_fit >= period and self.elapsed >= FIT_MIN_S

    def keep(self, row: np.ndarray) -> None:
        """A kept sample's row (one not finite is left out: a sensor's fault)."""
        if not np.all(np.isfinite(row)):
            return
        if self.count == len(self.rows):
            self.rows[:-1] = self.rows[1:]
            self.count -= 1
        self.rows[self.count] = row
        self.count += 1

    def fit(self, sixd: bool) -> bool:
        """Fit on the window; True when the chain is to take the new axes."""
        self.since_fit = 0.0
        r = self.rows[: self.count]
        try:
            fit = two_dof_axes_laidig2022(r[:, 0:3], r[:, 3:6], r[:, 6:10], r[:, 10:14], heading_offset=sixd,
                                          strict=False, start=self.last)
        except CalibrationError:
            fit = None
        if fit is None or fit.problems:
            self.refused += self.last is None
            return False
        self.last = (np.asarray(fit.parent_axis, dtype=float), np.asarray(fit.child_axis, dtype=float),
                     float(fit.quality["heading_offset_deg"]), float(fit.quality["axes_angle_deg"]))
        self.spread_deg = float(max(fit.quality["axis_std_deg_parent"], fit.quality["axis_std_deg_child"]))
        return True

    def state(self) -> dict:
        return {"rows": self.rows[: self.count].copy(), "since_kept": self.since_kept, "elapsed": self.elapsed,
                "since_fit": self.since_fit, "refused": self.refused, "spread_deg": self.spread_deg,
                "last": None if self.last is None else (self.last[0].copy(), self.last[1].copy()) + self.last[2:]}

    def restore(self, st: dict) -> None:
        rows = np.asarray(st["rows"], dtype=float)
        self.rows[:] = 0.0
        self.rows[: len(rows)] = rows
        self.count = len(rows)
        self.since_kept, self.elapsed, self.since_fit = (float(st["since_kept"]), float(st["elapsed"]),
                                                         float(st["since_fit"]))
        self.spread_deg = float(st["spread_deg"])
        self.refused = int(st["refused"])
        b = st["last"]
        self.last = None if b is None else (np.asarray(b[0], dtype=float), np.asarray(b[1], dtype=float),
                                            float(b[2]), float(b[3]))


class ChainAxesObserver:
    """:class:`coahrs.joint_heading.ChainObserver` whose 2-DoF joints without axes
    (``estimate_axes=1``) get them fitted on the fly from the samples so far (this module's notes).

    Parameters and methods as for :class:`~coahrs.joint_heading.ChainObserver`; :meth:`process`
    returns its :class:`~coahrs.joint_heading.ChainEstimate`, whose ``axes_sigma_deg`` holds, for
    such a joint, the larger axis standard deviation of the fit in use (inf before one).
    """

    def __init__(self, parents, joints, rate_hz=None, *, frame="NED", variant="extended", **params):
        self._chain = ChainObserver(parents, joints, rate_hz, frame=frame, variant=variant, **params)
        self._dt = None if rate_hz is None else 1.0 / float(rate_hz)
        self._fits: List[_Fit] = [_Fit(int(parents[i]), i) for i in axes_set_by_caller(parents, joints)]

    def process(self, gyr, acc, mag=None, *, dt_s=None) -> ChainEstimate:
        """A block of steps, continuing from the current state (as ``ChainObserver.process``)."""
        if not self._fits:
            return self._chain.process(gyr, acc, mag, dt_s=dt_s)
        g = np.asarray(gyr, dtype=np.float64)
        a = np.asarray(acc, dtype=np.float64)
        m = None if mag is None else np.asarray(mag, dtype=np.float64)
        n = g.shape[0] if g.ndim == 3 else 0
        dt = self._dt if dt_s is None else dt_s
        if dt is None:
            raise ValueError("give dt_s (or rate_hz when making the observer)")
        dt = np.broadcast_to(np.asarray(dt, dtype=np.float64), (n,))
        steps = [float(d) if d > 0.0 and math.isfinite(d) else 0.0 for d in dt]
        keep = np.zeros((n, len(self._fits)), dtype=bool)
        due = np.zeros((n, len(self._fits)), dtype=bool)
        # the schedule depends on the time steps alone: each fit's counters step sample by sample
        # until a fit is due, then the chain runs up to it, the fit is made, and so on
        parts, start = [], 0
        for k in range(n):
            for f_i, f in enumerate(self._fits):
                keep[k, f_i], due[k, f_i] = f.step(steps[k])
            if due[k].any() or k == n - 1:
                est = self._chain.process(g[start:k + 1], a[start:k + 1], None if m is None else m[start:k + 1],
                                          dt_s=dt[start:k + 1])
                self._keep_rows(est, g[start:k + 1], keep[start:k + 1])
                for f_i, f in enumerate(self._fits):
                    first = f.last is None
                    if due[k, f_i] and f.fit(sixd=m is None):
                        pa, ca, offset_deg, angle = f.last
                        self._chain.set_joint_axes(f.child, pa, ca, angle)
                        if first and m is None:
                            # 6D: the fit's heading offset is δ, the window's mean; the joint need not
                            # gather its own acquisition window first (the chain's δ of the parent
                            # plus the child's own heading's offset from the parent's)
                            parent_delta = float(est.delta_rad[-1, f.parent])
                            self._chain.set_joint_delta(f.child, parent_delta + math.radians(offset_deg),
                                                        DELTA_SIGMA_DEG)
                parts.append(est)
                start = k + 1
        est = self._chain.process(g, a, m, dt_s=dt) if not parts else _concatenate(parts)
        return self._with_fit_sigma(est)

    def _with_fit_sigma(self, est: ChainEstimate) -> ChainEstimate:
        sigma = np.array(est.axes_sigma_deg, dtype=float)
        for f in self._fits:
            sigma[f.child] = f.spread_deg
        est.axes_sigma_deg = sigma
        return est

    def _keep_rows(self, est: ChainEstimate, gyr, keep) -> None:
        """Append the kept samples' rates and own attitudes (the chain's turned back by each δ)."""
        for f_i, f in enumerate(self._fits):
            rows = np.flatnonzero(keep[:, f_i])
            if not len(rows):
                continue
            own = [apply_heading(est.quat[rows, s], -est.delta_rad[rows, s]) for s in (f.parent, f.child)]
            for r, k in enumerate(rows):
                f.keep(np.concatenate([gyr[k, f.parent], gyr[k, f.child], own[0][r], own[1][r]]))


    @property
    def quat(self) -> np.ndarray:
        return self._chain.quat

    @property
    def axes(self) -> list:
        return self._chain.axes

    def update(self, gyr, acc, mag=None, dt_s=None) -> np.ndarray:
        """One step (as ``ChainObserver.update``)."""
        self.process(np.asarray(gyr, dtype=np.float64)[None], np.asarray(acc, dtype=np.float64)[None],
                     None if mag is None else np.asarray(mag, dtype=np.float64)[None],
                     dt_s=None if dt_s is None else [dt_s])
        return self.quat.copy()

    @property
    def state(self):
        """The chain's bytes, and with 2-DoF axes fitted here each fit's window; assigning it back
        resumes bit for bit."""
        if not self._fits:
            return self._chain.state
        return {"chain": self._chain.state, "two_dof_fits": [f.state() for f in self._fits]}

    @state.setter
    def state(self, value) -> None:
        if not self._fits:
            self._chain.state = value
            return
        if not isinstance(value, dict) or "chain" not in value or len(value.get("two_dof_fits", ())) != len(self._fits):
            raise ValueError("state must be a ChainAxesObserver.state of the same chain")
        self._chain.state = value["chain"]
        for f, st in zip(self._fits, value["two_dof_fits"]):
            f.restore(st)

    def reset(self) -> None:
        self._chain.reset()
        self._fits = [_Fit(f.parent, f.child) for f in self._fits]


def _concatenate(parts: List[ChainEstimate]) -> ChainEstimate:
    if len(parts) == 1:
        return parts[0]
    cat = {name: np.concatenate([getattr(p, name) for p in parts]) for name in
           ("quat", "delta_rad", "residual_deg", "joint_flags", "sensor_flags", "delta_sigma_deg")}
    return ChainEstimate(**cat, axes=parts[-1].axes, axes_sigma_deg=parts[-1].axes_sigma_deg)


def estimate_chain_fitting_axes(sensors, parents, joints, *, rate_hz=None, timestamps_s=None, frame="NED",
                                variant="extended", **params) -> ChainEstimate:
    """:func:`coahrs.joint_heading.estimate_chain` in one call, with the axes of 2-DoF joints given
    ``estimate_axes=1`` fitted on the fly (:class:`ChainAxesObserver`: the same as streaming the
    recording through it, bit for bit). Arguments as for ``estimate_chain``."""
    if not axes_set_by_caller(parents, joints):
        return estimate_chain(sensors, parents, joints, rate_hz=rate_hz, timestamps_s=timestamps_s, frame=frame,
                              variant=variant, **params)
    gyr, acc, mag, dt = chain_inputs(sensors, rate_hz=rate_hz, timestamps_s=timestamps_s)
    return ChainAxesObserver(parents, joints, frame=frame, variant=variant, **params).process(gyr, acc, mag, dt_s=dt)
