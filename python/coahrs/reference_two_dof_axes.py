"""The Python twin of ``core/src/two_dof_axes.c``'s window and schedule: a 2-DoF joint's axes
fitted on the last ``window_s`` of the two sensors' rates and own attitudes, the fit itself
:func:`coahrs.body.two_dof_axes_laidig2022` (the C fit's twin). Same names as the C structs'
fields; tested against the core (``tests/test_two_dof_axes.py``): the fit within the solver's own
tolerance, a chain fitting its 2-DoF axes as it goes equal to :class:`ReferenceChain` with these.
"""

from __future__ import annotations

import math

import numpy as np

from .body.alignment import CalibrationError
from .body.two_dof_axes import two_dof_axes_laidig2022

__all__ = ["ReferenceTwoDofAxes", "DEFAULTS", "KEPT", "DUE", "ACCEPTED", "FIRST"]

#: coahrs_two_dof_axes_params_default (angles in rad).
DEFAULTS = {"window_s": 30.0, "rate_hz": 25.0, "first_fit_s": 2.0, "fit_period_s": 10.0, "min_excitation": 0.04,
            "max_residual_tilt": math.radians(15.0), "max_axis_std": math.radians(3.0), "iterations": 25,
            "delta_sigma": math.radians(5.0)}

KEPT, DUE, ACCEPTED, FIRST = 1, 2, 4, 8


class ReferenceTwoDofAxes:
    """``CoahrsTwoDofAxes`` for the joint to chain sensor ``sensor``: :meth:`update` per sample,
    :meth:`solve` when it says a fit is due."""

    KEPT, DUE, ACCEPTED, FIRST = KEPT, DUE, ACCEPTED, FIRST   # the flag bits, for callers holding one

    def __init__(self, sensor, params=None):
        self.p = dict(DEFAULTS, **dict(params or {}))
        self.sensor = int(sensor)
        self.reset()

    def reset(self):
        self.restart()
        self.fit = None             # the latest accepted (parent_axis, child_axis, heading_offset, axes_angle, std)

    def restart(self):
        """A fault at either sensor: the window emptied, the latest fit kept as the next start."""
        self.rows = []              # the window, oldest first
        self.since_kept = 0.0
        self.elapsed = 0.0
        self.since_fit = 0.0
        self.refused = 0
        self.pending = True         # until a fit is accepted

    def update(self, gyr_parent, gyr_child, quat_parent, quat_child, dt):
        """One sample (rad/s, own attitudes); returns KEPT | DUE bits."""
        step = float(dt) if dt > 0.0 and math.isfinite(dt) else 0.0
        self.since_kept += step
        self.since_fit += step
        self.elapsed += step
        flags = 0
        if self.since_kept >= 1.0 / self.p["rate_hz"]:
            self.since_kept = 0.0
            row = np.concatenate([gyr_parent, gyr_child, quat_parent, quat_child]).astype(float)
            if np.all(np.isfinite(row)):
                if len(self.rows) == math.ceil(self.p["window_s"] * self.p["rate_hz"] - 1e-9):
                    self.rows.pop(0)
                self.rows.append(row)
                flags |= KEPT
        # until a fit is accepted (since the reset or a restart) at first_fit_s, then at twice the
        # data each time, then every fit_period_s
        period = (self.p["fit_period_s"] if not self.pending
                  else min(self.p["first_fit_s"] * 2.0 ** max(self.refused - 1, 0), self.p["window_s"]))
        if self.since_fit >= period and self.elapsed >= self.p["first_fit_s"]:
            flags |= DUE
        return flags

    def solve(self, heading_offset):
        """Fit on the window; returns ACCEPTED | FIRST bits."""
        first = self.pending
        self.since_fit = 0.0
        r = np.array(self.rows).reshape(-1, 14)
        start = None if self.fit is None else (self.fit[0], self.fit[1], math.degrees(self.fit[2]), math.degrees(self.fit[3]))
        try:
            f = two_dof_axes_laidig2022(r[:, 0:3], r[:, 3:6], r[:, 6:10], r[:, 10:14], heading_offset=heading_offset,
                                        strict=False, start=start, min_excitation=self.p["min_excitation"],
                                        max_residual_tilt_deg=math.degrees(self.p["max_residual_tilt"]),
                                        max_axis_std_deg=math.degrees(self.p["max_axis_std"]),
                                        iterations=self.p["iterations"])
        except CalibrationError:
            f = None
        if f is None or f.problems:
            self.refused += first
            return 0
        q = f.quality
        self.pending = False
        self.fit = (np.asarray(f.parent_axis, float), np.asarray(f.child_axis, float),
                    math.radians(q["heading_offset_deg"]), math.radians(q["axes_angle_deg"]),
                    math.radians(max(q["axis_std_deg_parent"], q["axis_std_deg_child"])))
        return ACCEPTED | (FIRST if first else 0)
